"""Load: N simulated watches streaming at 50 Hz to N simulated rigs of one server.

Setup, on this 2-core machine:

- the server: one `wristpilot serve --http` process with N sim rigs (`--robot r1=sim
  ... --robot rN=sim`), each rig with its own watch, controller, 50 Hz control loop
  and simulated robot, all on the server's one event loop;
- the load: a separate generator process (this file with --generate; asyncio, real
  WebSockets, the real protocol), so that making load never steals the server's event
  loop: the server has about one core, the generator the other. Each watch connects from
  its own loopback address (127.0.1.x), as real watches come from their own addresses
  (the server caps sockets per client address);
- this process pairs the watches, starts the streams and reads /api/metrics.

Each watch streams a realistic drive (tests/support/streams.py drive_stream): rest, a
Circle (recognised by the server's spotter, which switches the rig to Teleoperated),
stillness (neutral is captured), then a wrist roll held: the rig drives forward. 50 Hz
samples in batches of 2 every 40 ms, stamped with the machine's monotonic clock (shared
by all processes, as a watch's clock is mapped onto the server's); the watches start
staggered over one batch period.

Figures, from /api/metrics read at the start and at the end of the measured window
(from WARMUP s after the start, when every rig is teleoperated, to TAIL s before the
streams end: the streams then end by closing their sockets, a disconnect -> Autonomous,
not a dead-man trip):
- latency p50, p99 of wristpilot_sample_to_driver_seconds over all rigs, interpolated
  within the histogram's buckets (as Prometheus' histogram_quantile), and the share of
  batches <= 20 ms, which is exact (20 ms is a bucket bound);
- dead-man trips in the window and over the whole run: any is a false trip, since every
  watch streams all through;
- control-loop overruns in the window; the server's CPU (utime + stime, /proc), and
  how busy the whole machine was (both cores, anyone's work; steal: taken by the host);
- the generator's send lag (how late it sent a batch after it was due): a large lag is
  the generator's limit, not the server's;
- how many rigs were teleoperated and had driven forward at the end of the window.

A size meets the target when p99 <= 20 ms, there is no dead-man trip and every rig drove.

    python bench/bench_load.py [--sizes 10,25,50,75,100] [--seconds 20]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tests.support.server import ServerProcess  # noqa: E402

RATE_HZ = 50.0
PER_BATCH = 2
BATCH_PERIOD = PER_BATCH / RATE_HZ
WARMUP = 6.0  # s from the start: the Circle, stillness and the roll's ramp are over
TAIL = 1.0  # s before the streams end: the window closes first
TARGET_P99 = 0.020
WATCHES_PER_ADDRESS = 4  # the server allows 8 sockets per client address
LATENCY = "wristpilot_sample_to_driver_seconds"


# The generator (a separate process) -------------------------------------------------

def source_address(index: int) -> str:
    return f"127.0.1.{1 + index // WATCHES_PER_ADDRESS}"


async def _generate(job: dict) -> dict:
    import numpy as np
    from websockets.asyncio.client import connect

    from tests.support.streams import drive_stream

    seconds = float(job["seconds"])
    samples, _ = drive_stream(hold=max(2.0, seconds - 3.7))
    samples = np.round(samples, 5).tolist()
    period = 1.0 / RATE_HZ
    watches = job["watches"]
    n = len(watches)
    stats = [{"rig": w["rig"], "sent": 0, "errors": [], "teleoperated": False,
              "stale_frames": 0, "lags": []} for w in watches]
    sockets = []
    for index, watch in enumerate(watches):
        ws = await connect(f"{job['ws_url']}/ws/watch", max_size=None, open_timeout=30,
                           local_addr=(source_address(index), 0), compression=None)
        await ws.send(json.dumps({"type": "hello", "protocol": 1, "token": watch["token"],
                                  "hand": "right", "device": f"load watch {index}"}))
        welcome = json.loads(await asyncio.wait_for(ws.recv(), 30))
        if welcome.get("type") != "welcome":
            raise RuntimeError(f"watch {index}: {welcome}")
        sockets.append(ws)

    async def read(index: int) -> None:
        s = stats[index]
        async for raw in sockets[index]:
            message = json.loads(raw)
            kind = message.get("type")
            if kind == "error":
                s["errors"].append(message)
            elif kind == "ack" and message.get("mode") == "teleoperated":
                s["teleoperated"] = True
            elif kind == "state" and message.get("stale"):
                s["stale_frames"] += 1

    readers = [asyncio.create_task(read(i)) for i in range(n)]
    print("ready", flush=True)
    start_at = float(await asyncio.to_thread(sys.stdin.readline))

    async def stream(index: int) -> None:
        ws, s = sockets[index], stats[index]
        start = start_at + BATCH_PERIOD * index / n  # staggered over one batch period
        for seq, i in enumerate(range(0, len(samples), PER_BATCH), start=1):
            chunk = samples[i: i + PER_BATCH]
            due = start + (i + len(chunk) - 1) * period  # when its last sample is taken
            delay = due - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            rows = [[round((start + (i + k) * period) * 1000.0, 3), *row]
                    for k, row in enumerate(chunk)]
            await ws.send(json.dumps({"type": "imu", "seq": seq, "samples": rows}))
            s["lags"].append(time.monotonic() - due)
            s["sent"] += 1
        await ws.close()  # at once: a disconnect (Autonomous), not a dead-man trip

    await asyncio.gather(*(stream(i) for i in range(n)))
    for reader in readers:
        reader.cancel()
    await asyncio.gather(*readers, return_exceptions=True)
    lags = sorted(lag for s in stats for lag in s["lags"])
    for s in stats:
        del s["lags"]
    return {"watches": stats,
            "lag_p99": lags[int(0.99 * (len(lags) - 1))] if lags else 0.0,
            "lag_max": lags[-1] if lags else 0.0}


# The generator stands in for N watches, each a device of its own: it runs ahead of the
# server's threads (which raise theirs to nice -10 when permitted) when it may, so a late
# batch is the server's doing, not the generator's.
GENERATOR_NICE = -10


def generator_main() -> None:
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, GENERATOR_NICE)
    job = json.loads(sys.stdin.readline())
    report = asyncio.run(_generate(job))
    print("report " + json.dumps(report), flush=True)


# Metrics ------------------------------------------------------------------------------

_SAMPLE = re.compile(r'^(\w+)(?:\{(.*)\})? (\S+)$')


def parse_metrics(text: str) -> dict[str, list[tuple[dict[str, str], float]]]:
    """Prometheus text -> {sample name: [(labels, value), ...]}."""
    out: dict[str, list[tuple[dict[str, str], float]]] = {}
    for line in text.splitlines():
        found = _SAMPLE.match(line)
        if line.startswith("#") or not found:
            continue
        name, labels, value = found.groups()
        out.setdefault(name, []).append(
            (dict(re.findall(r'(\w+)="([^"]*)"', labels or "")), float(value)))
    return out


def total(metrics: dict, name: str) -> float:
    return sum(value for _, value in metrics.get(name, []))


def latency_buckets(metrics: dict) -> dict[float, float]:
    """Cumulative counts of the latency histogram over all rigs, by upper bound."""
    out: dict[float, float] = {}
    for labels, value in metrics.get(f"{LATENCY}_bucket", []):
        bound = float(labels["le"])  # "+Inf" -> inf
        out[bound] = out.get(bound, 0.0) + value
    return out


def quantile(q: float, buckets: dict[float, float]) -> float:
    """histogram_quantile: the q-quantile, linear within its bucket (inf if it is in the
    last, unbounded bucket; nan with no observation)."""
    bounds = sorted(buckets)
    count = buckets[bounds[-1]] if bounds else 0.0
    if count <= 0:
        return math.nan
    rank = q * count
    lower, below = 0.0, 0.0
    for bound in bounds:
        if buckets[bound] >= rank:
            if math.isinf(bound):
                return math.inf
            inside = buckets[bound] - below
            return lower + (bound - lower) * ((rank - below) / inside if inside else 1.0)
        lower, below = bound, buckets[bound]
    return math.inf


def share_within(limit: float, buckets: dict[float, float]) -> float:
    count = buckets.get(math.inf, 0.0)
    return buckets.get(limit, math.nan) / count if count else math.nan


def machine_ticks() -> tuple[int, int, int]:
    """(all, idle + iowait, steal) jiffies of the whole machine, from /proc/stat."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return sum(values[:8]), values[3] + values[4], values[7]


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# One run ------------------------------------------------------------------------------

@dataclass
class Scrape:
    at: float
    metrics: dict
    server_cpu: float
    generator_cpu: float
    machine: tuple[int, int, int]


@dataclass
class LoadResult:
    n: int
    seconds: float
    p50: float
    p99: float
    within_target: float  # share of batches whose command reached the driver <= 20 ms
    observations: int
    trips_window: float
    trips_run: float
    overruns_window: float
    server_cpu: float  # fraction of one core over the window
    generator_cpu: float
    machine_busy: float  # share of both cores busy over the window (anyone's work)
    steal: float  # share of the cores' time the hypervisor took away
    lag_p99: float
    lag_max: float
    rigs_driving: int
    imu_messages: float
    errors: list = field(default_factory=list)
    watches: list = field(default_factory=list)

    @property
    def meets_target(self) -> bool:
        return (self.p99 <= TARGET_P99 and self.trips_run == 0 and self.rigs_driving == self.n
                and not self.errors)


def run_load(n: int, seconds: float = 20.0, data_dir: Path | None = None) -> LoadResult:
    """Start a server with n sim rigs, stream n watches for `seconds` from a generator
    process, and measure; everything started is stopped again."""
    if seconds < WARMUP + TAIL + 2.0:
        raise ValueError(f"seconds: at least {WARMUP + TAIL + 2.0:.0f}")
    with tempfile.TemporaryDirectory(prefix="wp-load-") as tmp:
        directory = data_dir or Path(tmp) / "data"
        rigs = [f"r{i + 1}" for i in range(n)]
        args = [a for rig in rigs for a in ("--robot", f"{rig}=sim")]
        server = ServerProcess(directory, extra_args=args)
        server.start(timeout=60.0 + n)
        generator = None
        try:
            with server.client(admin=True) as admin, server.client() as anonymous:
                watches = []
                for index, rig in enumerate(rigs):
                    code = admin.get(f"/api/rigs/{rig}/pairing").json()["code"]
                    paired = anonymous.post("/api/pair", json={"code": code,
                                                               "device": f"load {index}"})
                    paired.raise_for_status()
                    assert paired.json()["rig"] == rig
                    watches.append({"rig": rig, "token": paired.json()["token"]})
                generator = subprocess.Popen(
                    [sys.executable, str(Path(__file__).resolve()), "--generate"],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
                generator.stdin.write(json.dumps({"ws_url": server.ws_url, "watches": watches,
                                                  "seconds": seconds}) + "\n")
                generator.stdin.flush()
                if generator.stdout.readline().strip() != "ready":
                    raise RuntimeError("the load generator did not get ready")
                start_at = time.monotonic() + 1.0
                generator.stdin.write(f"{start_at}\n")
                generator.stdin.flush()

                def scrape(at: float) -> Scrape:
                    time.sleep(max(0.0, at - time.monotonic()))
                    text = admin.get("/api/metrics").text
                    return Scrape(time.monotonic(), parse_metrics(text),
                                  cpu_seconds(server.process.pid),
                                  cpu_seconds(generator.pid), machine_ticks())

                first = scrape(start_at + WARMUP)
                last = scrape(start_at + seconds - TAIL)
                states = admin.get("/api/rigs").json()["rigs"]
                out, _ = generator.communicate(timeout=60)
                generator = None
                time.sleep(0.3)
                final = parse_metrics(admin.get("/api/metrics").text)
        finally:
            if generator is not None:
                generator.kill()
                generator.wait(5)
            server.stop()
    report = json.loads(next(line for line in out.splitlines()
                             if line.startswith("report "))[len("report "):])
    before, after = latency_buckets(first.metrics), latency_buckets(last.metrics)
    window = {bound: after[bound] - before.get(bound, 0.0) for bound in after}
    wall = last.at - first.at
    ticks = [b - a for a, b in zip(first.machine, last.machine, strict=True)]
    driving = sum(1 for s in states if s["mode"] == "teleoperated" and s["pose"]["x"] > 0.1)
    errors = [e for w in report["watches"] for e in w["errors"]]
    return LoadResult(
        n=n, seconds=seconds, p50=quantile(0.5, window), p99=quantile(0.99, window),
        within_target=share_within(TARGET_P99, window),
        observations=int(window.get(math.inf, 0)),
        trips_window=total(last.metrics, "wristpilot_dead_man_trips_total")
        - total(first.metrics, "wristpilot_dead_man_trips_total"),
        trips_run=total(final, "wristpilot_dead_man_trips_total"),
        overruns_window=total(last.metrics, "wristpilot_control_overruns_total")
        - total(first.metrics, "wristpilot_control_overruns_total"),
        server_cpu=(last.server_cpu - first.server_cpu) / wall,
        generator_cpu=(last.generator_cpu - first.generator_cpu) / wall,
        machine_busy=1.0 - ticks[1] / ticks[0], steal=ticks[2] / ticks[0],
        lag_p99=report["lag_p99"], lag_max=report["lag_max"], rigs_driving=driving,
        imu_messages=sum(v for labels, v in final.get("wristpilot_messages_total", [])
                         if labels.get("type") == "imu"),
        errors=errors, watches=report["watches"])


# The sweep ----------------------------------------------------------------------------

def ms(seconds: float) -> str:
    return "   inf" if math.isinf(seconds) else f"{seconds * 1000.0:6.1f}"


def main(sizes: tuple[int, ...] = (10, 25, 50, 75, 100), seconds: float = 20.0) -> None:
    print(f"Load: N watches at 50 Hz (batches of 2 every 40 ms) to N sim rigs, one server "
          f"process, one load-generator process, {os.cpu_count()} cores, {seconds:.0f} s "
          f"each (window {WARMUP:.0f} s to {seconds - TAIL:.0f} s)")
    print("    N  p50 ms  p99 ms  <=20ms  trips(win/run)  overruns  server CPU  gen CPU"
          "  gen lag p99/max ms  rigs driving  machine busy/steal")
    best = None
    for n in sizes:
        r = run_load(n, seconds)
        ok = r.meets_target
        best = n if ok else best
        print(f"{r.n:5d}  {ms(r.p50)}  {ms(r.p99)}  {100 * r.within_target:5.1f}%  "
              f"{r.trips_window:6.0f}/{r.trips_run:<6.0f}  {r.overruns_window:8.0f}  "
              f"{100 * r.server_cpu:9.0f}%  {100 * r.generator_cpu:6.0f}%  "
              f"{1000 * r.lag_p99:8.1f}/{1000 * r.lag_max:<8.1f}  {r.rigs_driving:5d}/{r.n:<5d}"
              f"  {100 * r.machine_busy:5.0f}%/{100 * r.steal:.0f}%  {'ok' if ok else 'MISSES'}"
              + (f"  errors: {r.errors[:2]}" if r.errors else ""), flush=True)
    print(f"largest N meeting p99 <= 20 ms with no dead-man trip: "
          f"{best if best is not None else 'none'} (target: N >= 50)")


if __name__ == "__main__":
    if sys.argv[1:] == ["--generate"]:
        generator_main()
    else:
        parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
        parser.add_argument("--sizes", default="10,25,50,75,100",
                            help="comma-separated numbers of watches (and rigs)")
        parser.add_argument("--seconds", type=float, default=20.0,
                            help="length of each stream")
        options = parser.parse_args()
        main(tuple(int(s) for s in options.sizes.split(",")), options.seconds)
