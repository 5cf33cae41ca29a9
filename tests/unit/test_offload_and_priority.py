"""Heavy work off the server's interpreter lock, and the safety threads ahead of the rest:

- server/offload.py runs work in a process of its own, at a lower priority than the
  server's other work, from the event loop or from a worker thread, with the worker's
  errors (a bad import file's) coming back as they were raised, and a worker that dies
  costs no answer (json_stream's pieces come out whole);
- server/control/priority.py: a rig's control thread, and the web loop that receives the
  watch's samples, run at SAFETY_NICE where the system permits it (else where they were),
  and the web loop's worker threads stay at the server's own priority.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import threading

import numpy as np
import pytest

from server import offload
from server.api.json_stream import ROWS_PER_CHUNK, rows_response
from server.control import priority
from server.control.control_thread import ControlThread


def permitted(nice: int) -> bool:
    """Whether this system lets a thread go to this nice value (tried in a thread)."""
    result: list[bool] = []

    def attempt() -> None:
        result.append(priority.set_thread_nice(nice))

    thread = threading.Thread(target=attempt)
    thread.start()
    thread.join()
    return result[0]


def test_heavy_work_runs_in_another_process_at_a_lower_priority() -> None:
    async def scenario() -> tuple[int, int]:
        pid = await offload.run(os.getpid)
        nice = await offload.run(os.getpriority, os.PRIO_PROCESS, 0)
        return pid, nice

    pid, nice = asyncio.run(scenario())
    assert pid != os.getpid()
    assert nice == min(19, max(priority.base_nice(), 0) + offload.OFFLOAD_NICE)
    assert nice > 0  # behind the server's normal work, whatever the server's own priority


def test_a_thread_parses_an_import_in_the_worker_and_gets_its_errors_whole() -> None:
    from server.study.csv_format import CsvImportError, parse_long_csv
    from server.training.recordings import parse_to_arrays

    recording = ("example,label,t_ms,ax,ay,az,gx,gy,gz\n"
                 + "".join(f"1,circle,{20 * k},0,0,9.8,0,0,0\n" for k in range(4)))

    def in_a_thread() -> tuple[int, list]:
        return offload.call(os.getpid), offload.call(parse_to_arrays, recording)

    async def scenario() -> tuple[int, list]:
        return await asyncio.to_thread(in_a_thread)

    pid, parsed = asyncio.run(scenario())
    assert pid != os.getpid()
    [(example, label, rows)] = parsed
    assert (example, label, rows.shape) == ("1", "circle", (4, 7))
    assert rows[:, 0].tolist() == [0.0, 20.0, 40.0, 60.0]

    bad = "participant,interface,course,travel_time_s\nP01,watch,slalom,fast\n"
    with pytest.raises(CsvImportError) as raised:
        offload.call(parse_long_csv, bad, 5.0)
    assert (raised.value.row, raised.value.column) == (1, "travel_time_s")
    assert "'fast' is not a number" in str(raised.value)
    assert "spreadsheet row 2" in str(raised.value)


# A server that made its worker, then died without shutting it down (kill -9).
_DYING_SERVER = """
import asyncio, os
from server import offload
print(asyncio.run(offload.run(os.getpid)), flush=True)
os._exit(0)
"""


def test_the_worker_ends_with_a_server_killed_outright() -> None:
    import subprocess
    import sys
    import time

    done = subprocess.run([sys.executable, "-c", _DYING_SERVER], capture_output=True,
                          text=True, timeout=120, check=True)
    worker = int(done.stdout.split()[-1])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    raise AssertionError(f"the worker {worker} outlived its server by 30 s")


def test_a_worker_that_dies_costs_no_answer() -> None:
    rows = np.arange(3 * ROWS_PER_CHUNK * 7, dtype=float).reshape(-1, 7) / 3

    async def scenario() -> tuple[bytes, int, int]:
        before = await offload.run(os.getpid)
        os.kill(before, signal.SIGKILL)  # killed, as by the out-of-memory killer
        body = b"".join([piece async for piece in
                         rows_response({"id": 1}, "data", rows).body_iterator])
        after = await offload.run(os.getpid)
        return body, before, after

    body, before, after = asyncio.run(scenario())
    assert json.loads(body) == {"id": 1, "data": np.round(rows, 5).tolist()}
    assert after not in (before, os.getpid())  # a new worker took over


def test_a_control_thread_runs_ahead_where_permitted() -> None:
    control = ControlThread("rig-priority-test")
    control.start()
    try:
        async def nice_there() -> int | None:
            return priority.thread_nice()

        async def ask() -> int | None:
            return await control.run(nice_there())

        nice = asyncio.run(ask())
    finally:
        control.stop()
    base = priority.thread_nice()
    assert nice == (priority.SAFETY_NICE if permitted(priority.SAFETY_NICE) else base)


def test_the_web_loop_runs_ahead_and_its_workers_stay_behind() -> None:
    found: dict[str, int | None] = {}

    def web_side() -> None:
        async def main() -> None:
            found["before"] = priority.thread_nice()
            priority.raise_web_loop("the test's loop")
            found["loop"] = priority.thread_nice()
            found["worker"] = await asyncio.to_thread(priority.thread_nice)

        asyncio.run(main())

    thread = threading.Thread(target=web_side)  # not this thread: it would stay raised
    thread.start()
    thread.join()
    raised = permitted(priority.SAFETY_NICE)
    assert found["loop"] == (priority.SAFETY_NICE if raised else found["before"])
    assert found["worker"] == found["before"]
