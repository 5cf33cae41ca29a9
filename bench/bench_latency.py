"""Sample-to-driver latency over the real WebSocket on loopback, with one watch.

The server (the real app, uvicorn, the sim driver) runs in this process; the watch is a
separate process that speaks the real protocol. For every imu batch the watch records
when it sent it (CLOCK_MONOTONIC, shared by both processes); the server records when the
driver received the first command computed with that batch. The watch streams at 50 Hz
in batches of 2 every 40 ms, teleoperated, with the wrist rolling slowly so that the
command changes all the time.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import uvicorn

ADMIN = "bench-admin"
CODE = "135790"
BATCHES = 600


async def watch_client(base: str, ws_url: str) -> dict[int, float]:
    from websockets.asyncio.client import connect

    async with httpx.AsyncClient(base_url=base) as http:
        token = (await http.post("/api/pair", json={"code": CODE})).json()["token"]
        async with connect(f"{ws_url}/ws/watch") as ws:
            await ws.send(json.dumps({"type": "hello", "protocol": 1, "token": token}))
            await ws.recv()
            seq, sent = 0, {}
            g = 9.80665

            async def batch(roll: float) -> None:
                nonlocal seq
                seq += 1
                now = time.monotonic()
                rows = [[(now - 0.02 * (1 - k)) * 1000.0, 0.0, g * math.sin(roll),
                         g * math.cos(roll), 0.0, 0.0, 0.0] for k in range(2)]
                frame = json.dumps({"type": "imu", "seq": seq, "samples": rows})
                sent[seq] = time.monotonic()
                await ws.send(frame)

            async def drain() -> None:
                async for _ in ws:
                    pass

            reader = asyncio.create_task(drain())
            for _ in range(15):
                await batch(0.0)
                await asyncio.sleep(0.04)
            await http.post("/api/rigs/sim/mode", json={"mode": "teleoperated"},
                            headers={"Authorization": f"Bearer {ADMIN}"})
            for _ in range(15):
                await batch(0.0)
                await asyncio.sleep(0.04)
            warmup = seq
            for i in range(BATCHES):
                await batch(math.radians(30.0) * (0.5 - 0.5 * math.cos(i / 40.0)))
                await asyncio.sleep(0.04)
            reader.cancel()
            return {s: t for s, t in sent.items() if s > warmup}


def run_client() -> None:
    sent = asyncio.run(watch_client(sys.argv[2], sys.argv[3]))
    print(json.dumps(sent))


def main() -> None:
    from server.api.app import create_app
    from server.config import ServerConfig
    from server.db.engine import default_url, upgrade

    data = Path(tempfile.mkdtemp(prefix="wristpilot-bench-"))
    config = ServerConfig(host="127.0.0.1", port=0, http=True, data_dir=data,
                          admin_token=ADMIN, pairing_code=CODE)
    config.database_url = default_url(data)
    upgrade(config.database_url)
    app = create_app(config)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port,
                                           log_level="warning", ws_max_size=1 << 20))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    received: list[tuple[float, int]] = []
    rig = app.state.wristpilot.rigs["sim"]
    original = rig.driver._send

    async def recording_send(v: float, omega: float) -> None:
        received.append((time.monotonic(), rig.watch.last_seq if rig.watch else 0))
        await original(v, omega)

    rig.driver._send = recording_send
    base, ws_url = f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}"
    result = subprocess.run([sys.executable, __file__, "client", base, ws_url],
                            capture_output=True, text=True, timeout=300,
                            env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1])))
    server.should_exit = True
    thread.join(10)
    if result.returncode != 0:
        raise SystemExit(result.stderr)
    sent = {int(k): v for k, v in json.loads(result.stdout).items()}
    latencies = []
    times = np.array([t for t, _ in received])
    seqs = np.array([s for _, s in received])
    for seq, t_sent in sent.items():
        later = np.nonzero(seqs >= seq)[0]
        if later.size:
            latencies.append((times[later[0]] - t_sent) * 1000.0)
    lat = np.array(latencies)
    print(f"sample-to-driver latency over a loopback WebSocket, one watch, "
          f"{len(lat)} batches of {len(sent)}, milliseconds")
    print(f"  p50 {np.percentile(lat, 50):.2f}   p90 {np.percentile(lat, 90):.2f}   "
          f"p99 {np.percentile(lat, 99):.2f}   max {lat.max():.2f}")
    print("target: p99 <= 5 ms")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "client":
        run_client()
    else:
        main()
