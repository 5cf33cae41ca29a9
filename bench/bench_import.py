"""Study CSV import: how long a big long-format file takes, and how long other writers
wait while it runs.

Setup: a fresh SQLite database (WAL, as `wristpilot serve` has it) in a temporary
directory, the real StudyStore. Files, generated: --rows valid rows over participants
of 2 interfaces x 3 courses x attempts (an export's shape), and one participant with
--one-participant trials (the case that was quadratic). While the big file imports, a
second thread adds a participant to another study every 50 ms (a write like pairing's
or a trial's) and records how long each took: the import must not lock them out (the
server gives 503 after SQLite's 5 s busy timeout).

Figures: seconds per import and rows per second; the writer's worst and median wait and
how many writes failed.

    python bench/bench_import.py [--rows 100000] [--one-participant 2000]

To compare with an earlier version, run the same file from that version's tree, e.g.
`git archive <rev> | tar -x -C /tmp/old && cp bench/bench_import.py /tmp/old/bench/ &&
(cd /tmp/old && python bench/bench_import.py)`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from server.db.engine import make_engine, session_factory, upgrade  # noqa: E402
from server.study.study_store import StudyStore  # noqa: E402

INTERFACES = ("smartwatch", "remote")
COURSES = ("slalom", "targets", "building")
HEADER = "participant,trial,interface,course,attempt,travel_time_s,pins,counted,notes"


def many_participants(rows: int) -> str:
    """`rows` rows: participants of 24 trials each (2 interfaces x 3 courses x 4
    attempts, the last attempt counted)."""
    lines = [HEADER]
    per = len(INTERFACES) * len(COURSES) * 4
    for n in range(rows):
        participant, k = divmod(n, per)
        cell, attempt = divmod(k, 4)
        interface, course = INTERFACES[cell % 2], COURSES[cell // 2]
        counted = int(attempt == 3)
        lines.append(f"P{participant + 1:04d},{k + 1},{interface},{course},{attempt + 1},"
                     f"{30 + n % 17 + 0.25},{n % 3},{counted},run {n}")
    return "\n".join(lines) + "\n"


def one_participant(trials: int) -> str:
    """One participant's `trials` trials, none counted twice (attempts count up)."""
    lines = ["participant,trial,interface,course,attempt,state,travel_time_s"]
    for n in range(trials):
        cell = n % 6
        lines.append(f"P01,{n + 1},{INTERFACES[cell % 2]},{COURSES[cell // 2]},"
                     f"{n // 6 + 1},aborted,{20 + n % 7}")
    return "\n".join(lines) + "\n"


def timed_import(store: StudyStore, text: str, study: str) -> tuple[float, dict]:
    start = time.perf_counter()
    result = store.import_long(text, study)
    return time.perf_counter() - start, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=100_000)
    parser.add_argument("--one-participant", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'bench.db'}"
        upgrade(url)
        engine = make_engine(url)
        store = StudyStore(session_factory(engine))

        text = one_participant(args.one_participant)
        seconds, result = timed_import(store, text, "One")
        print(f"one participant, {args.one_participant} trials "
              f"({len(text) / 2**20:.2f} MiB): {seconds:.2f} s "
              f"({result['added']} added)")

        other = store.create_study("Other", list(INTERFACES), list(COURSES))
        waits: list[float] = []
        failures: list[str] = []
        done = threading.Event()

        def writer() -> None:
            while not done.is_set():
                start = time.perf_counter()
                try:
                    store.add_participant(other["id"])
                except Exception as exc:  # noqa: BLE001 - reported, the figure
                    failures.append(type(exc).__name__ + ": " + str(exc)[:80])
                waits.append(time.perf_counter() - start)
                done.wait(0.05)

        text = many_participants(args.rows)
        thread = threading.Thread(target=writer)
        thread.start()
        try:
            seconds, result = timed_import(store, text, "Many")
        finally:
            done.set()
            thread.join()
        print(f"{args.rows} rows, {result['participants_created']} participants "
              f"({len(text) / 2**20:.2f} MiB): {seconds:.2f} s, "
              f"{args.rows / seconds:,.0f} rows/s ({result['added']} added)")
        if waits:
            print(f"a concurrent writer, {len(waits)} writes: worst {max(waits):.3f} s, "
                  f"median {statistics.median(waits):.3f} s, {len(failures)} failed"
                  + (f" (first: {failures[0]})" if failures else ""))
        engine.dispose()
    return 0


if __name__ == "__main__":
    sys.exit(main())
