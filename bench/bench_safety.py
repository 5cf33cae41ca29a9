"""Safety under load: how soon the robot stops after its watch goes silent while the
server is kept busy by everything a user or an attacker on the lab network can send.

Setup, on this 2-core machine: one `wristpilot serve --http` process with a sim rig;
this process streams a realistic drive from a watch (rest, a Circle, a neutral hold,
then a wrist roll held: the rig drives forward), then stops sending with the socket left
open, so only the dead man can stop the robot. The stop time is the sim's `stopped_at`
(server monotonic time) minus the watch's last send (this machine's monotonic clock,
the same clock).

Each case runs the same drive, first quiet, then with every load below at once, each in
a process of its own (so that making the load never slows this process's watch) and from
loopback addresses of its own, all through the drive and the silence:
- export: GET /api/recordings/{id} of a large imported recording (about 16 MB of JSON),
  over and over;
- import: a study CSV of 20,000 rows POSTed to /api/study/import, over and over;
- sign-in: bursts of 40 simultaneous wrong passwords from each of 3 addresses;
- flood: an authenticated console socket sending junk frames as fast as it can,
  reconnecting when the server closes it.

Figures: the stop delay per run; dead-man trips while the watch still streamed (false
trips: any is a failure); control-loop overruns during the run (from /api/metrics); and
how much load each kind got through. Target: stop <= 0.6 s after the last sample in
every run, 0 false trips.

    python bench/bench_safety.py [--runs 3] [--load-seconds 14]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
import numpy as np  # noqa: E402

from tests.support.server import ADMIN_TOKEN, ServerProcess  # noqa: E402
from tests.support.streams import drive_stream  # noqa: E402
from tests.support.watch import WatchClient  # noqa: E402

TARGET_S = 0.6
LOADS = ("export", "import", "signin", "flood")


# The load generators (each run as `bench_safety.py --load KIND`) -------------------

def _client(base: str, address: str, timeout: float = 30.0) -> httpx.Client:
    transport = httpx.HTTPTransport(local_address=address)
    return httpx.Client(base_url=base, transport=transport, timeout=timeout,
                        headers={"Authorization": f"Bearer {ADMIN_TOKEN}"})


def load_export(base: str, until: float, recording: int) -> dict:
    done = failed = 0
    size = 0
    with _client(base, "127.0.2.1", timeout=60.0) as client:
        while time.monotonic() < until:
            try:
                response = client.get(f"/api/recordings/{recording}")
                size = len(response.content)
                done += response.status_code == 200
                failed += response.status_code != 200
            except httpx.HTTPError:
                failed += 1
    return {"requests": done, "failed": failed, "bytes": size}


def study_csv(rows: int, seed: int) -> str:
    lines = ["participant,interface,course,travel_time_s,pins"]
    rng = np.random.default_rng(seed)
    for k in range(rows):
        participant = f"P{k // 6:04d}"  # each: both interfaces on the three courses
        interface = ("watch", "remote")[(k // 3) % 2]
        course = ("slalom", "targets", "building")[k % 3]
        lines.append(f"{participant},{interface},{course},{rng.uniform(20, 90):.3f},"
                     f"{int(rng.integers(0, 4))}")
    return "\r\n".join(lines) + "\r\n"


def load_import(base: str, until: float) -> dict:
    done = failed = 0
    text = study_csv(20_000, 1)
    with _client(base, "127.0.2.2", timeout=120.0) as client:
        while time.monotonic() < until:
            try:
                response = client.post("/api/study/import", params={
                    "study": f"bench-{os.getpid()}-{done + failed}"},
                    content=text.encode(), headers={"Content-Type": "text/csv"})
                done += response.status_code == 201
                failed += response.status_code != 201
            except httpx.HTTPError:
                failed += 1
    return {"requests": done, "failed": failed, "rows_each": 20_000}


async def _signin_burst(base: str, address: str, n: int) -> list[int]:
    transport = httpx.AsyncHTTPTransport(local_address=address)
    async with httpx.AsyncClient(base_url=base, transport=transport, timeout=60.0) as client:
        async def one(k: int) -> int:
            try:
                response = await client.post("/api/auth/login", json={
                    "username": f"nobody{k}", "password": "wrong password"})
                return response.status_code
            except httpx.HTTPError:
                return 0
        return list(await asyncio.gather(*(one(k) for k in range(n))))


def load_signin(base: str, until: float) -> dict:
    codes: dict[int, int] = {}
    bursts = 0
    while time.monotonic() < until:
        async def round_() -> list[list[int]]:
            return await asyncio.gather(*(_signin_burst(base, f"127.0.3.{a}", 40)
                                          for a in (1, 2, 3)))
        for burst in asyncio.run(round_()):
            for code in burst:
                codes[code] = codes.get(code, 0) + 1
        bursts += 3
        time.sleep(0.2)
    return {"bursts": bursts, "answers": {str(k): v for k, v in sorted(codes.items())}}


def load_flood(ws_url: str, until: float) -> dict:
    import websockets

    async def flood() -> dict:
        frames = connections = 0
        junk = json.dumps({"type": "junk", "pad": "x" * 64})
        while time.monotonic() < until:
            try:
                async with websockets.connect(f"{ws_url}/ws/console/sim",
                                              max_queue=None) as ws:
                    connections += 1
                    await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))
                    while time.monotonic() < until:
                        await ws.send(junk)
                        frames += 1
                        if frames % 200 == 0:
                            await asyncio.sleep(0)
            except (OSError, websockets.WebSocketException):
                await asyncio.sleep(0.05)
        return {"frames": frames, "connections": connections}

    return asyncio.run(flood())


def generator_main(kind: str, base: str, seconds: float, recording: int) -> None:
    until = time.monotonic() + seconds
    if kind == "export":
        result = load_export(base, until, recording)
    elif kind == "import":
        result = load_import(base, until)
    elif kind == "signin":
        result = load_signin(base, until)
    else:
        result = load_flood(base.replace("http", "ws", 1), until)
    print(json.dumps(result), flush=True)


# The measurement ---------------------------------------------------------------------

def recording_csv(megabytes: float) -> str:
    """A long recording in the import format, of about this size."""
    rng = np.random.default_rng(5)
    header = "example,label,t_ms,ax,ay,az,gx,gy,gz"
    rows_per_mb = 1_000_000 // 75
    n = int(megabytes * rows_per_mb)
    t = np.arange(n) * 20.0
    data = rng.normal(0.0, 1.0, (n, 6))
    lines = [header] + [
        f"{k // 500},circle,{t[k]:.3f},{a:.5f},{b:.5f},{c + 9.81:.5f},{d:.5f},{e:.5f},{f:.5f}"
        for k, (a, b, c, d, e, f) in enumerate(data)]
    return "\n".join(lines) + "\n"


def metric(text: str, name: str) -> float:
    total = 0.0
    for line in text.splitlines():
        if line.startswith(name) and not line.startswith("#"):
            head, _, value = line.rpartition(" ")
            if head.split("{")[0] in (name, f"{name}_total"):
                total += float(value)
    return total


def admin_client(server: ServerProcess, timeout: float) -> httpx.Client:
    return httpx.Client(base_url=server.base_url, timeout=timeout,
                        headers={"Authorization": f"Bearer {ADMIN_TOKEN}"})


def admin_get(server: ServerProcess, path: str) -> httpx.Response:
    """Patient: the server is busy on purpose."""
    with admin_client(server, 60.0) as client:
        return client.get(path)


def wait_until_stopped(server: ServerProcess, timeout: float = 30.0) -> dict | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = admin_get(server, "/api/rigs/sim").json()
        if state["v"] == 0.0 and state["stale"]:
            return state
        time.sleep(0.05)
    return None


def metrics(server: ServerProcess) -> dict:
    text = admin_get(server, "/api/metrics").text
    return {"trips": metric(text, "wristpilot_dead_man_trips_total"),
            "overruns": metric(text, "wristpilot_control_overruns_total")}


async def drive_then_fall_silent(server: ServerProcess, token: str) -> tuple[float, float]:
    """(stop delay s, dead-man trips while the watch still streamed)."""
    samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=3.0)
    async with WatchClient(server.ws_url, token) as watch:
        before = await asyncio.to_thread(metrics, server)
        await watch.stream(samples)
        last_sent = watch.last_send_monotonic
        streaming = await asyncio.to_thread(metrics, server)
        stopped = await asyncio.to_thread(wait_until_stopped, server)
    if stopped is None or stopped["driver"].get("stopped_at") is None:
        return math.inf, streaming["trips"] - before["trips"]
    return stopped["driver"]["stopped_at"] - last_sent, streaming["trips"] - before["trips"]


def start_loads(server: ServerProcess, seconds: float, recording: int) -> list:
    return [subprocess.Popen([sys.executable, __file__, "--load", kind, "--base",
                              server.base_url, "--seconds", str(seconds), "--recording",
                              str(recording)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
            for kind in LOADS]


def main(runs: int = 3, load_seconds: float = 14.0, recording_mb: float = 16.0) -> None:
    print("Safety under load: stop delay after the watch falls silent "
          f"(target <= {TARGET_S} s, 0 false dead-man trips)")
    with tempfile.TemporaryDirectory() as tmp:
        server = ServerProcess(Path(tmp) / "data", extra_args=["--robot", "sim"]).start(60.0)
        try:
            with admin_client(server, 300.0) as client:
                imported = client.post("/api/recordings/import",
                                       content=recording_csv(recording_mb).encode(),
                                       headers={"Content-Type": "text/csv"})
            imported.raise_for_status()
            recording = imported.json()["id"]
            token = server.pair()
            rows = []
            for case in ("quiet", "loaded"):
                for run in range(1, runs + 1):
                    loads = start_loads(server, load_seconds, recording) \
                        if case == "loaded" else []
                    if loads:
                        time.sleep(1.5)  # the loads are going before the drive starts
                    at_start = metrics(server)
                    delay, false_trips = asyncio.run(drive_then_fall_silent(server, token))
                    done = [json.loads(p.communicate(timeout=load_seconds + 180)[0] or "{}")
                            for p in loads]
                    at_end = metrics(server)
                    rows.append((case, run, delay, false_trips,
                                 at_end["overruns"] - at_start["overruns"],
                                 dict(zip(LOADS, done, strict=False))))
        finally:
            server.stop()
    print(f"{'case':8} {'run':>3} {'stop delay':>11} {'false trips':>12} {'overruns':>9}"
          "  load served")
    for case, run, delay, false_trips, overruns, done in rows:
        served = "; ".join(f"{kind} {summary(result)}" for kind, result in done.items())
        print(f"{case:8} {run:>3} {delay:>9.3f} s {false_trips:>12.0f} {overruns:>9.0f}  "
              f"{served or '-'}")
    worst = max(r[2] for r in rows)
    trips = sum(r[3] for r in rows)
    verdict = "meets" if worst <= TARGET_S and trips == 0 else "MISSES"
    print(f"worst stop delay {worst:.3f} s, false trips {trips:.0f}: {verdict} the target")


def summary(result: dict) -> str:
    if "frames" in result:
        return f"{result['frames']} frames/{result['connections']} sockets"
    if "bursts" in result:
        return f"{result['bursts']}x40 sign-ins {result['answers']}"
    if "rows_each" in result:
        return f"{result['requests']} imports ({result['failed']} refused)"
    return f"{result.get('requests', 0)} x {result.get('bytes', 0) / 1e6:.1f} MB " \
           f"({result.get('failed', 0)} failed)"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--load-seconds", type=float, default=14.0)
    parser.add_argument("--recording-mb", type=float, default=16.0)
    parser.add_argument("--load", choices=LOADS, help=argparse.SUPPRESS)
    parser.add_argument("--base", help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--recording", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.load:
        generator_main(args.load, args.base, args.seconds, args.recording)
    else:
        main(args.runs, args.load_seconds, args.recording_mb)
