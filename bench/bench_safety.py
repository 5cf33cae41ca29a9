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
trips: any is a failure; the trip after the last send, however late /api/metrics answers,
is the stop measured, told apart by the server's wristpilot_dead_man_last_trip_seconds);
control-loop overruns during the run (from /api/metrics); and how much load each kind got
through. Then where the time went while the watch streamed: this process's longest gap
between two sends (if it fell silent for longer than the dead-man time, a trip may be
true, and the run is named), and from /api/metrics the longest gap between two batches as
the server took them, the oldest a batch was when taken, and how late the web event loop
and the rig's control loop ran their timers. Target: stop <= 0.6 s after the last sample
in every run, 0 false trips.

Priorities: this process (the watch) runs at nice WATCH_NICE when permitted, being a
device of its own on the lab network; the server and the load generators at the nice
this process was started with. The server raises its own web loop and control threads
when permitted (server/control/priority.py); their nice values are printed.

    python bench/bench_safety.py [--runs 3] [--load-seconds 14] [--loads export,flood]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402
import numpy as np  # noqa: E402

from tests.support.server import ADMIN_TOKEN, ServerProcess  # noqa: E402
from tests.support.streams import drive_stream  # noqa: E402
from tests.support.watch import WatchClient  # noqa: E402

TARGET_S = 0.6
DEAD_MAN_S = 0.5  # s, the server's default --dead-man
WATCH_NICE = -10  # as the server's web loop and control thread, when permitted
LOAD_NICE = os.getpriority(os.PRIO_PROCESS, 0)  # the server's and the generators'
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


def generator_main(kind: str, base: str, seconds: float, recording: int, nice: int) -> None:
    # At the server's priority, not the watch's (main() may have raised this process's,
    # and the generators inherit it).
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, nice)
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


def histogram(text: str, name: str, label: str = "") -> dict[float, float]:
    """A histogram's cumulative bucket counts, {le: count} (le inf for +Inf), summed over
    the samples whose labels include `label`."""
    buckets: dict[float, float] = {}
    for line in text.splitlines():
        if line.startswith(f"{name}_bucket{{") and label in line:
            head, _, value = line.rpartition(" ")
            le = head.split('le="', 1)[1].split('"', 1)[0]
            key = math.inf if le == "+Inf" else float(le)
            buckets[key] = buckets.get(key, 0.0) + float(value)
    return buckets


def worst_between(before: dict[float, float], after: dict[float, float]) -> float:
    """The upper bound of the largest value observed between two readings of a
    histogram (the smallest bucket bound that holds every new observation); 0 if none."""
    total = after.get(math.inf, 0.0) - before.get(math.inf, 0.0)
    if total <= 0:
        return 0.0
    for le in sorted(after):
        if after[le] - before.get(le, 0.0) >= total:
            return le
    return math.inf


def metrics(server: ServerProcess) -> dict:
    text = admin_get(server, "/api/metrics").text
    lag = "wristpilot_event_loop_lag_seconds"
    return {"trips": metric(text, "wristpilot_dead_man_trips_total"),
            "last_trip": metric(text, "wristpilot_dead_man_last_trip_seconds"),
            "overruns": metric(text, "wristpilot_control_overruns_total"),
            "gap": histogram(text, "wristpilot_watch_frame_gap_seconds"),
            "age": histogram(text, "wristpilot_sample_age_seconds"),
            "web_lag": histogram(text, lag, 'loop="web"'),
            "rig_lag": histogram(text, lag, 'loop="rig-sim"')}


class TimedWatch(WatchClient):
    """The bench's watch, noting when each batch actually left: if this process is itself
    kept from sending for longer than the dead-man time, a trip is true, not false."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # noqa: ANN401
        super().__init__(*args, **kwargs)
        self.sent_at: list[float] = []

    async def send_samples(self, rows: list[list[float]]) -> None:
        await super().send_samples(rows)
        self.sent_at.append(self.last_send_monotonic)

    def send_gaps(self) -> np.ndarray:
        return np.diff(self.sent_at) if len(self.sent_at) > 1 else np.zeros(1)


@dataclass
class Drive:
    delay: float  # s from the watch's last send to the robot's stop
    false_trips: float  # dead-man trips while the watch still streamed
    send_gap: float  # s, the longest this process took between two batches
    silent_sends: int  # gaps between this process's sends longer than the dead-man time
    receive_gap: float  # s, the longest the server saw between two batches (bucket bound)
    sample_age: float  # s, the oldest a batch's newest sample was when taken (bound)
    web_lag: float  # s, the web loop's longest lateness (bound)
    rig_lag: float  # s, the control loop's (bound)


async def drive_then_fall_silent(server: ServerProcess, token: str) -> Drive:
    samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=3.0)
    async with TimedWatch(server.ws_url, token) as watch:
        before = await asyncio.to_thread(metrics, server)
        await watch.stream(samples)
        last_sent = watch.last_send_monotonic
        streaming = await asyncio.to_thread(metrics, server)
        stopped = await asyncio.to_thread(wait_until_stopped, server)
        after = await asyncio.to_thread(metrics, server)
    # The trips that came before the last send: the one after it (there is at most one,
    # the watch being silent) is the stop measured, however late /api/metrics answered.
    trips = after["trips"] - before["trips"] - (after["last_trip"] > last_sent)
    gaps = watch.send_gaps()
    if stopped is None or stopped["driver"].get("stopped_at") is None:
        delay = math.inf
    else:
        delay = stopped["driver"]["stopped_at"] - last_sent
    return Drive(delay, trips, float(gaps.max()),
                 int((gaps > DEAD_MAN_S).sum()),
                 worst_between(before["gap"], streaming["gap"]),
                 worst_between(before["age"], streaming["age"]),
                 worst_between(before["web_lag"], streaming["web_lag"]),
                 worst_between(before["rig_lag"], streaming["rig_lag"]))


def watch_priority() -> str:
    """Run this process (the watch, and the polls) ahead of the server and the loads: on
    the lab network the watch is a device of its own, and a send it missed because this
    machine was busy would be a true trip. The server started before this, at the
    priority this process had (LOAD_NICE); the generators set theirs back to it."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, WATCH_NICE)
    except OSError:
        return (f"note: the bench's watch could not be given nice {WATCH_NICE} (not "
                "permitted): it runs at the load's priority; its send gaps are shown")
    return (f"the bench's watch runs at nice {WATCH_NICE}; the server and the load "
            f"generators at nice {LOAD_NICE}")


def server_priorities(pid: int) -> str:
    """How many of the server's threads run at which nice value, from /proc (Linux)."""
    count: dict[int, int] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            # The fields after the command name (which may hold spaces): nice is the 19th.
            nice = int((task / "stat").read_text().rsplit(")", 1)[1].split()[16])
            count[nice] = count.get(nice, 0) + 1
    return ", ".join(f"{n} at nice {nice}" for nice, n in sorted(count.items())) or "unknown"


def start_loads(server: ServerProcess, seconds: float, recording: int,
                kinds: tuple[str, ...] = LOADS) -> list:
    return [subprocess.Popen([sys.executable, __file__, "--load", kind, "--base",
                              server.base_url, "--seconds", str(seconds), "--recording",
                              str(recording), "--nice", str(LOAD_NICE)],
                             stdout=subprocess.PIPE, text=True, cwd=ROOT)
            for kind in kinds]


def main(runs: int = 3, load_seconds: float = 14.0, recording_mb: float = 16.0,
         kinds: tuple[str, ...] = LOADS) -> None:
    print("Safety under load: stop delay after the watch falls silent "
          f"(target <= {TARGET_S} s, 0 false dead-man trips)")
    if kinds != LOADS:
        print(f"loads: {', '.join(kinds)} only (the target is for all of them at once)")
    with tempfile.TemporaryDirectory() as tmp:
        server = ServerProcess(Path(tmp) / "data", extra_args=["--robot", "sim"]).start(60.0)
        print(watch_priority())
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
                    loads = start_loads(server, load_seconds, recording, kinds) \
                        if case == "loaded" else []
                    if loads:
                        time.sleep(1.5)  # the loads are going before the drive starts
                    at_start = metrics(server)
                    drive = asyncio.run(drive_then_fall_silent(server, token))
                    done = [json.loads(p.communicate(timeout=load_seconds + 180)[0] or "{}")
                            for p in loads]
                    at_end = metrics(server)
                    if case == "loaded" and run == 1 and server.process is not None:
                        print("server threads (the web loop and the control thread ahead "
                              f"when permitted): {server_priorities(server.process.pid)}")
                    rows.append((case, run, drive,
                                 at_end["overruns"] - at_start["overruns"],
                                 dict(zip(kinds, done, strict=False))))
        finally:
            server.stop()
    print(f"{'case':8} {'run':>3} {'stop delay':>11} {'false trips':>12} {'overruns':>9}"
          "  load served")
    for case, run, drive, overruns, done in rows:
        served = "; ".join(f"{kind} {summary(result)}" for kind, result in done.items())
        print(f"{case:8} {run:>3} {drive.delay:>9.3f} s {drive.false_trips:>12.0f} "
              f"{overruns:>9.0f}  {served or '-'}")
    print("Where the time went while the watch streamed (s; the server's figures are "
          "histogram bucket bounds, <=):")
    print(f"{'case':8} {'run':>3} {'bench send gap':>15} {'server recv gap':>16} "
          f"{'sample age':>11} {'web loop lag':>13} {'rig loop lag':>13}")
    for case, run, drive, _, _ in rows:
        print(f"{case:8} {run:>3} {drive.send_gap:>15.3f} {drive.receive_gap:>16.3f} "
              f"{drive.sample_age:>11.3f} {drive.web_lag:>13.3f} {drive.rig_lag:>13.3f}")
    worst = max(r[2].delay for r in rows)
    trips = sum(r[2].false_trips for r in rows)
    # A trip in a run where this process itself fell silent longer than the dead-man
    # time may be true; such runs are named, and they do not meet the target either.
    bench_silent = [f"{case} {run}" for case, run, drive, _, _ in rows
                    if drive.silent_sends and drive.false_trips]
    verdict = "meets" if worst <= TARGET_S and trips == 0 else "MISSES"
    print(f"worst stop delay {worst:.3f} s, false trips {trips:.0f}: {verdict} the target")
    if bench_silent:
        print(f"  note: in run(s) {', '.join(bench_silent)} the bench's own watch fell "
              f"silent for more than {DEAD_MAN_S} s: those trips may be true")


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
    parser.add_argument("--loads", default=",".join(LOADS),
                        help="the loads to run together, comma-separated (default: all; "
                        "one at a time tells which one costs the dead man)")
    parser.add_argument("--load", choices=LOADS, help=argparse.SUPPRESS)
    parser.add_argument("--base", help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--recording", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.load:
        generator_main(args.load, args.base, args.seconds, args.recording, args.nice)
    else:
        kinds = tuple(k for k in LOADS if k in args.loads.split(","))
        unknown = set(args.loads.split(",")) - set(LOADS)
        if unknown or not kinds:
            parser.error(f"--loads: {', '.join(sorted(unknown)) or 'none given'}; "
                         f"choose from {', '.join(LOADS)}")
        main(args.runs, args.load_seconds, args.recording_mb, kinds)
