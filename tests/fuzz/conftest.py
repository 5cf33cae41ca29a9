"""Fixtures of the fuzz suite: one real server per test module, checked after every
example, and the number of examples per test.

The Hypothesis profiles are tests/conftest.py's: "ci" (derandomized, the same examples
on every run) unless another is chosen; `make fuzz` chooses "fuzz", under which every
test here draws FUZZ_SCALE times its usual number of examples, at random.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from tests.support.server import ServerProcess

FUZZ_SCALE = 10


def examples(usual: int) -> int:
    """A test's max_examples: its usual number, or FUZZ_SCALE times it under "fuzz"."""
    return usual * FUZZ_SCALE if settings.get_current_profile_name() == "fuzz" else usual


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
