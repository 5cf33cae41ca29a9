"""Soak: one rig driven for a long time with random valid and invalid input while a
study runs, then: did the server's memory stay put, did the dead man trip only when it
should, is every trial row intact?

One `wristpilot serve --http` process with the default sim rig; this process plays the
watch (tests/support/watch.py: the real protocol over a real WebSocket) and the
experimenter (the REST API). Cycle after cycle, in random order from a seed:

- the next planned trial of the current participant starts (new participants, with
  consent, as the run sheets are used up; SUS and NASA-TLX forms, and one refused bad
  form, after each participant);
- the watch connects and streams a drive (tests/support/streams.py drive_stream: a
  Circle to Teleoperated, then a wrist roll of random size held for a random time), with
  random invalid frames interleaved (bad numbers, NaN, stale seq and times, too many
  samples, times beyond any clock, garbage, binary, deep nesting, oversize frames, a
  second hello...), each of which must be answered with one error frame;
- it ends at random: the watch disconnects right after its last batch (Autonomous, no
  trip), goes silent for a second while teleoperated (a deliberate dead-man trip,
  counted), or drops mid-drive and reconnects for a second drive;
- the trial is stopped with random pins and notes, or aborted with a reason and redone.

At the end: the server's resident memory (VmRSS) at start, after the first cycle and at
the end (and its peak over the run); dead-man trips counted by the server against the
deliberate ones (any more is a false trip); every trial started is completed or
aborted as it was left, with pins, penalty and total consistent, telemetry recorded,
and the same in the long CSV export.

    python bench/bench_soak.py --minutes 30 [--seed 1]
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import io
import json
import math
import random
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402

from tests.support.server import ADMIN_TOKEN, ServerProcess  # noqa: E402
from tests.support.streams import drive_stream  # noqa: E402
from tests.support.watch import WatchClient  # noqa: E402

G = 9.80665
INVALID_PER_BATCH = 0.05  # about one bad frame a second at 25 batches a second
PENALTY_PER_PIN_S = 5.0
SUS = {"items": [4, 2, 4, 2, 5, 1, 4, 2, 4, 2]}
TLX = {"ratings": {"mental": 40, "physical": 20, "temporal": 35, "performance": 25,
                   "effort": 50, "frustration": 15},
       "tallies": {"mental": 4, "physical": 0, "temporal": 3, "performance": 2, "effort": 5,
                   "frustration": 1}}


# The soak's trials start before its watch connects and keep running while the watch
# drops and comes back: interfaces for which Start needs neither a watch nor the remote
# (server/study/trial_runner.py), timed Start to Stop, since the robot is not always
# driven out of the start zone.
INTERFACES = ("keyboard", "mouse")


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for process {pid}")


def invalid_frame(rng: random.Random, watch: WatchClient) -> str | bytes:
    """A frame the server must refuse with one error frame, whatever the session's
    state (the watch has sent at least one batch)."""
    seq, t = watch.seq + 1, round(time.monotonic() * 1000.0, 3)
    imu = {"type": "imu", "seq": seq}
    makers = [
        lambda: json.dumps({**imu, "samples": [[math.nan, 0, 0, G, 0, 0, 0]]}),  # NaN
        lambda: json.dumps({**imu, "seq": watch.seq, "samples": [[t, 0, 0, G, 0, 0, 0]]}),
        lambda: json.dumps({**imu, "samples": [[0.0, 0, 0, G, 0, 0, 0]]}),
        lambda: json.dumps({**imu, "samples": [[t, 0, 0, G, 0, 0, 0]] * 51}),
        lambda: json.dumps({**imu, "samples": [[t, 0, 0, 500.0, 0, 0, 0]]}),
        lambda: json.dumps({**imu, "samples": [[t, 0, 0, G, 0, 40.0, 0]]}),
        lambda: json.dumps({**imu, "samples": [[5e17, 0, 0, G, 0, 0, 0]]}),
        lambda: json.dumps({**imu, "samples": [[t, 0, 0, G, 0, 0]]}),
        lambda: json.dumps({**imu, "samples": "rest"}),
        lambda: json.dumps({"type": "imu", "seq": -1, "samples": [[t, 0, 0, G, 0, 0, 0]]}),
        lambda: "{not json",
        lambda: b"\x00\x01 binary",
        lambda: json.dumps({"type": "teleport", "x": 1}),
        lambda: json.dumps({"type": "ping"}),
        lambda: "[" * 5000 + "]" * 5000,
        lambda: json.dumps({"type": "ping", "t": 1, "pad": "x" * 20000}),
        lambda: '{"type": "ping", "t": 1, "device": "\\ud800"}',
        lambda: json.dumps({"type": "hello", "protocol": 1, "token": "again"}),
        lambda: json.dumps([1, 2, 3]),
    ]
    return rng.choice(makers)()


@dataclass
class SoakResult:
    seconds: float
    cycles: int = 0
    teleoperated_drives: int = 0
    reconnects: int = 0
    invalid_sent: int = 0
    invalid_answered: int = 0
    deliberate_trips: int = 0
    server_trips: float = 0.0
    rss_start_kib: int = 0
    rss_warm_kib: int = 0
    rss_end_kib: int = 0
    rss_peak_kib: int = 0
    trials_completed: int = 0
    trials_aborted: int = 0
    questionnaires: int = 0
    problems: list[str] = field(default_factory=list)  # broken trial rows, lost answers


class Soak:
    def __init__(self, server: ServerProcess, seconds: float, seed: int) -> None:
        self.server = server
        self.seconds = seconds
        self.rng = random.Random(seed)
        self.result = SoakResult(seconds)
        self.expected: dict[int, dict] = {}  # trial id -> how it was left
        self.participants: list[int] = []
        self.queue: list[dict] = []  # the current participant's planned trials

    # REST -----------------------------------------------------------------------

    async def setup(self, api: httpx.AsyncClient) -> None:
        response = await api.post("/api/study/studies", json={
            "name": "soak", "penalty_per_pin_s": PENALTY_PER_PIN_S,
            "interfaces": list(INTERFACES), "timing": "manual"})
        response.raise_for_status()
        self.study = response.json()["id"]

    async def next_trial(self, api: httpx.AsyncClient) -> dict:
        while not self.queue:
            added = await api.post(f"/api/study/studies/{self.study}/participants",
                                   json={"consent": True})
            added.raise_for_status()
            self.participants.append(added.json()["id"])
            # Answered at once: the runner holds the second block's Start until the
            # first block's forms are in (saved ahead of time is accepted).
            await self.questionnaires(api, self.participants[-1])
            await self.refresh_queue(api)
        return self.queue.pop(0)

    async def refresh_queue(self, api: httpx.AsyncClient) -> None:
        sheet = (await api.get(f"/api/study/participants/{self.participants[-1]}/run-sheet"))
        sheet.raise_for_status()
        self.queue = [t for t in sheet.json()["trials"] if t["state"] == "planned"]

    async def questionnaires(self, api: httpx.AsyncClient, participant: int) -> None:
        url = f"/api/study/participants/{participant}/questionnaires"
        bad = await api.post(url, json={"interface": INTERFACES[0], "instrument": "sus",
                                        "answers": {"items": [9] * 10}})
        if bad.status_code != 422:
            self.result.problems.append(f"a bad SUS form got {bad.status_code}")
        for interface in INTERFACES:
            for instrument, answers in (("sus", SUS), ("tlx", TLX)):
                saved = await api.post(url, json={"interface": interface,
                                                  "instrument": instrument,
                                                  "answers": answers})
                if saved.status_code != 201:
                    self.result.problems.append(f"questionnaire: {saved.text}")
                self.result.questionnaires += 1

    # The watch ------------------------------------------------------------------

    async def drive(self, api: httpx.AsyncClient, token: str, drop_midway: bool) -> str:
        """One connection: a drive with bad frames interleaved; how it ended."""
        rng = self.rng
        samples, _ = drive_stream(seed=rng.randrange(10**6),
                                       roll_angle=math.radians(rng.uniform(15.0, 35.0)),
                                       hold=rng.uniform(1.5, 4.0))
        if drop_midway:
            samples = samples[: int(len(samples) * rng.uniform(0.3, 0.9))]
        sent_invalid = 0

        async with WatchClient(self.server.ws_url, token) as watch:
            async def interleave(_done: int) -> None:
                nonlocal sent_invalid
                if rng.random() < INVALID_PER_BATCH:
                    await watch.send_raw(invalid_frame(rng, watch))
                    sent_invalid += 1

            await watch.stream(samples, on_batch=interleave)
            marker = float(self.result.cycles * 1000 + rng.randrange(1000))
            await watch.send_raw(json.dumps({"type": "ping", "t": marker}))
            pong = await watch.wait_for(lambda m: m.get("type") == "pong"
                                        and m.get("t") == marker, 5.0)
            if pong is None:
                self.result.problems.append("no pong: the watch's frames were not all read")
            teleoperated = any(m.get("type") == "ack" and m.get("mode") == "teleoperated"
                               for m in watch.received)
            self.result.teleoperated_drives += teleoperated
            ending = "drop" if drop_midway else rng.choice(["disconnect", "silence"])
            if ending == "silence":
                state = (await api.get("/api/rigs/sim")).json()
                if state["mode"] == "teleoperated":
                    self.result.deliberate_trips += 1
                    await asyncio.sleep(1.0)  # the dead man trips after 0.5 s
                    stale = await watch.wait_for(lambda m: m.get("type") == "state"
                                                 and m.get("stale"), 2.0)
                    if stale is None:
                        self.result.problems.append("silent watch: no stale state seen")
        errors = [m for m in watch.received if m.get("type") == "error"]
        self.result.invalid_sent += sent_invalid
        self.result.invalid_answered += len(errors)
        if len(errors) != sent_invalid:
            self.result.problems.append(f"{sent_invalid} bad frames sent, {len(errors)} "
                                        f"error frames: {errors[:3]}")
        return ending

    async def wait_detached(self, api: httpx.AsyncClient) -> None:
        for _ in range(250):
            if not (await api.get("/api/rigs/sim")).json()["watch"]["connected"]:
                return
            await asyncio.sleep(0.02)
        self.result.problems.append("the watch stayed attached after closing")

    # One cycle ------------------------------------------------------------------

    async def cycle(self, api: httpx.AsyncClient, token: str) -> None:
        rng = self.rng
        trial = await self.next_trial(api)
        started = await api.post(f"/api/study/trials/{trial['id']}/start",
                                 json={"rig": "sim"})
        if started.status_code != 200:
            self.result.problems.append(f"start {trial['id']}: {started.text}")
            return
        ending = await self.drive(api, token, drop_midway=rng.random() < 0.2)
        await self.wait_detached(api)
        if ending == "drop":
            self.result.reconnects += 1
            await self.drive(api, token, drop_midway=False)
            await self.wait_detached(api)
        if rng.random() < 0.1:
            reason = f"soak abort {self.result.cycles}"
            done = await api.post(f"/api/study/trials/{trial['id']}/abort",
                                  json={"reason": reason})
            self.expected[trial["id"]] = {"state": "aborted", "abort_reason": reason}
            redo = await api.post(f"/api/study/trials/{trial['id']}/redo")
            if redo.status_code != 201:
                self.result.problems.append(f"redo {trial['id']}: {redo.text}")
            await self.refresh_queue(api)
            self.result.trials_aborted += 1
        else:
            pins, notes = rng.randrange(5), f"soak cycle {self.result.cycles}"
            done = await api.post(f"/api/study/trials/{trial['id']}/stop",
                                  json={"pins": pins, "notes": notes})
            self.expected[trial["id"]] = {"state": "completed", "pins": pins,
                                          "notes": notes}
            self.result.trials_completed += 1
        if done.status_code != 200:
            self.result.problems.append(f"end of trial {trial['id']}: {done.text}")
        self.result.cycles += 1

    # Checks ---------------------------------------------------------------------

    async def check_trials(self, api: httpx.AsyncClient) -> None:
        problems = self.result.problems
        export = await api.get(f"/api/study/studies/{self.study}/export",
                               params={"format": "long"})
        rows = {(r["participant"], int(r["trial"])): r
                for r in csv.DictReader(io.StringIO(export.text))}
        for trial_id, expected in self.expected.items():
            trial = (await api.get(f"/api/study/trials/{trial_id}")).json()
            for key, value in expected.items():
                if trial.get(key) != value:
                    problems.append(f"trial {trial_id}: {key} is {trial.get(key)!r}, "
                                    f"was left {value!r}")
            row = rows.get((trial["participant"], trial["number"]))
            if row is None:
                problems.append(f"trial {trial_id}: no row in the long export")
                continue
            if row["state"] != trial["state"]:
                problems.append(f"trial {trial_id}: export says {row['state']}")
            if trial["state"] != "completed":
                continue
            travel, penalty, total = (trial["travel_time_s"], trial["penalty_s"],
                                      trial["total_time_s"])
            if not (travel and travel > 0 and penalty == PENALTY_PER_PIN_S * trial["pins"]
                    and math.isclose(total, travel + penalty, abs_tol=1e-6)
                    and trial["ended_at"] > trial["started_at"]):
                problems.append(f"trial {trial_id}: inconsistent totals {trial}")
            for key in ("travel_time_s", "penalty_s", "total_time_s", "pins"):
                if not math.isclose(float(row[key]), float(trial[key]), rel_tol=1e-6,
                                    abs_tol=1e-3):
                    problems.append(f"trial {trial_id}: export {key} {row[key]} != "
                                    f"{trial[key]}")
            telemetry = (await api.get(f"/api/study/trials/{trial_id}/telemetry")).json()
            if telemetry["rows"] <= 0:
                problems.append(f"trial {trial_id}: no telemetry")
        planned = sum(1 for r in rows.values() if r["state"] == "planned")
        if len(rows) != len(self.expected) + planned:
            problems.append(f"the export has {len(rows)} rows, {len(self.expected)} trials "
                            f"were run and {planned} are planned")

    # The run ----------------------------------------------------------------------

    async def run(self) -> SoakResult:
        pid = self.server.process.pid
        result = self.result
        result.rss_start_kib = result.rss_peak_kib = rss_kib(pid)
        headers = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
        async with httpx.AsyncClient(base_url=self.server.base_url, headers=headers,
                                     timeout=30.0) as api:
            await self.setup(api)
            token = self.server.pair()
            deadline = time.monotonic() + self.seconds
            while time.monotonic() < deadline:
                await self.cycle(api, token)
                rss = rss_kib(pid)
                result.rss_peak_kib = max(result.rss_peak_kib, rss)
                if result.cycles == 1:
                    result.rss_warm_kib = rss
            result.rss_end_kib = rss_kib(pid)
            await self.check_trials(api)
            metrics = (await api.get("/api/metrics")).text
        result.server_trips = sum(float(line.rsplit(" ", 1)[1]) for line in metrics.splitlines()
                                  if line.startswith("wristpilot_dead_man_trips_total"))
        log = self.server.log()
        if "Traceback" in log:
            result.problems.append("the server logged a traceback: "
                                   + log[log.index("Traceback"):][:2000])
        return result


def run_soak(seconds: float, seed: int = 1, data_dir: Path | None = None) -> SoakResult:
    """Soak a fresh server for `seconds` of driving; the server is stopped again."""
    with tempfile.TemporaryDirectory(prefix="wp-soak-") as tmp:
        server = ServerProcess(data_dir or Path(tmp) / "data").start()
        try:
            return asyncio.run(Soak(server, seconds, seed).run())
        finally:
            server.stop()


def mib(kib: int) -> str:
    return f"{kib / 1024:.1f} MiB"


def main(minutes: float = 30.0, seed: int = 1) -> None:
    print(f"Soak: one sim rig, {minutes:g} min of drives with bad frames, reconnects and "
          f"trials (seed {seed})", flush=True)
    r = run_soak(minutes * 60.0, seed)
    print(f"  cycles {r.cycles} (teleoperated drives {r.teleoperated_drives}, reconnects "
          f"{r.reconnects}); bad frames sent {r.invalid_sent}, error frames "
          f"{r.invalid_answered}")
    print(f"  server RSS: start {mib(r.rss_start_kib)}, after the first cycle "
          f"{mib(r.rss_warm_kib)}, end {mib(r.rss_end_kib)}, peak {mib(r.rss_peak_kib)}; "
          f"growth after warm-up {mib(r.rss_end_kib - r.rss_warm_kib)}")
    print(f"  dead-man trips: {r.server_trips:.0f} counted by the server, "
          f"{r.deliberate_trips} deliberate (false trips: "
          f"{r.server_trips - r.deliberate_trips:.0f})")
    print(f"  trials: {r.trials_completed} completed, {r.trials_aborted} aborted and redone; "
          f"questionnaires {r.questionnaires}; problems: {len(r.problems)}")
    for problem in r.problems[:10]:
        print(f"    {problem}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    options = parser.parse_args()
    main(options.minutes, options.seed)
