"""Fixtures: a fresh real server per test, on a free port, over real HTTP/WebSockets.

`server` is a `wristpilot serve` subprocess, for tests where the process matters;
`app_server` is the same app served from this process (tests/support/server.py) over a
copy of the session's migrated database: a test file whose tests need no process of its
own takes it, as `server`, with a fixture of its own. `cli` runs a `wristpilot` command
in this process (tests/support/cli.py), for tests of a command's output and effect.
"""

from __future__ import annotations

import functools
import subprocess
from collections.abc import Callable, Iterator

import pytest
from sqlalchemy import Engine

from server.db.engine import make_engine, session_factory, upgrade
from server.study.study_store import StudyStore
from tests.support.cli import run_in_process
from tests.support.server import InProcessServer, ServerProcess


@pytest.fixture
def server(tmp_path):
    process = ServerProcess(tmp_path / "data").start()
    yield process
    process.stop()


@pytest.fixture
def app_server(tmp_path, migrated_sqlite):
    running = InProcessServer(tmp_path / "data", template=migrated_sqlite).start()
    yield running
    running.stop()


@pytest.fixture
def engine(database_url: str) -> Iterator[Engine]:
    """An engine on the test's database (each backend of `database_url`), migrated."""
    upgrade(database_url)
    engine = make_engine(database_url)
    yield engine
    engine.dispose()


@pytest.fixture
def cli(capsys) -> Callable[..., subprocess.CompletedProcess[str]]:
    """cli("study", "report", ...): `wristpilot study report ...` run in this process;
    input= is its stdin, env= WRISTPILOT_* variables for the run."""
    return functools.partial(run_in_process, capsys)


@pytest.fixture
def api(server):
    """An admin client of the test's server (whichever `server` the file uses)."""
    with server.client(admin=True) as client:
        yield client


@pytest.fixture
def store(database_url):
    """The study store over a new migrated database of each backend."""
    upgrade(database_url)
    engine = make_engine(database_url)
    yield StudyStore(session_factory(engine))
    engine.dispose()
