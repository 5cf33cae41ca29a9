"""Fixtures and settings of the fuzz suite: one real server per test module, checked
after every example, and reproducible Hypothesis settings.

Profiles: "ci" (derandomized, no example database: the same examples on every run) is
loaded when the CI environment variable is set; "dev" (random, with the local example
database, so that a failure found once is replayed first) otherwise. Both have no
deadline: a round trip to a real server over a socket is not a unit of computation.
Select one explicitly with `pytest --hypothesis-profile=ci`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests.support.server import ServerProcess

SUPPRESSED = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
              HealthCheck.data_too_large]

settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True, suppress_health_check=SUPPRESSED)
settings.register_profile("dev", deadline=None, print_blob=True,
                          suppress_health_check=SUPPRESSED)
settings.load_profile("ci" if os.environ.get("CI", "").strip().lower()
                      not in ("", "0", "false", "no") else "dev")


class ServerLog:
    """Reads a server's log incrementally: what was written since the last look."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0

    def new_text(self) -> str:
        with self.path.open("rb") as f:
            f.seek(self.offset)
            data = f.read()
        self.offset += len(data)
        return data.decode("utf-8", "replace")


class FuzzedServer:
    """A running server under fuzzing: its process, its log, and the checks that must
    hold after every example (up, no traceback logged)."""

    def __init__(self, process: ServerProcess) -> None:
        self.process = process
        self.log = ServerLog(process.log_path)
        self.tracebacks: list[str] = []
        # One client each for all the requests (making an httpx client is slow).
        self.client = process.client(admin=True)
        self.anonymous = process.client()

    def close(self) -> None:
        self.client.close()
        self.anonymous.close()
        self.process.stop()

    def rig(self, rig: str = "sim") -> dict:
        response = self.client.get(f"/api/rigs/{rig}")
        assert response.status_code == 200, response.text
        return response.json()

    def check_healthy(self) -> None:
        assert self.process.process is not None
        assert self.process.process.poll() is None, "the server died:\n" + \
            self.process.log()[-4000:]
        text = self.log.new_text()
        if "Traceback" in text:
            self.tracebacks.append(text)
        assert not self.tracebacks, "the server logged a traceback:\n" + \
            self.tracebacks[0][-4000:]
        assert self.client.get("/api/health").status_code == 200


    def at_rest(self, rig: str = "sim", timeout: float = 5.0) -> dict:
        """Wait until no watch and no remote control is on the rig; then its state."""
        deadline = time.monotonic() + timeout
        while True:
            state = self.rig(rig)
            if not state["watch"]["connected"] and state["remote"] is None:
                return state
            assert time.monotonic() < deadline, f"the rig is still in use: {state}"
            time.sleep(0.02)

    def assert_unmoved(self, pose: dict, rig: str = "sim") -> None:
        """Zero robot motion: the rig at rest, where it was, and commanded nothing."""
        state = self.at_rest(rig)
        assert state["pose"] == pose, f"the robot moved: {pose} -> {state['pose']}"
        assert state["v"] == 0.0 and state["omega"] == 0.0, state
        assert state["mode"] == "autonomous", state


def start_server(directory: Path, *extra: str) -> ServerProcess:
    return ServerProcess(directory, extra_args=list(extra)).start()


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FuzzedServer]:
    """A fresh server for the module (one rig, `sim`), stopped at the end; a traceback
    in its log fails the test that was running when it appeared, and its teardown."""
    process = start_server(tmp_path_factory.mktemp("fuzz") / "data")
    server = FuzzedServer(process)
    try:
        yield server
    finally:
        server.close()
    text = server.log.new_text()
    assert "Traceback" not in text, "the server logged a traceback:\n" + text[-4000:]
