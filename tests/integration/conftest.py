"""Fixtures: a fresh real server per test, on a free port, over real HTTP/WebSockets."""

from __future__ import annotations

import pytest

from tests.support.server import ServerProcess


@pytest.fixture
def server(tmp_path):
    process = ServerProcess(tmp_path / "data").start()
    yield process
    process.stop()
