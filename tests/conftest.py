"""Fixtures and settings for every test directory: the database backends, a migrated
SQLite template, and the Hypothesis profiles.

`database_url` runs a test once per backend, "sqlite" and "postgresql", each time with a
new empty database (not migrated). The PostgreSQL server is started once per session
(under pytest-xdist: once per worker, each in its own directory on its own port), only
when a test asks for it, from the machine's own binaries (tests/support/postgres.py), and
stopped at the end of the session. Without those binaries the PostgreSQL tests fail under
CI and are skipped, with the reason, elsewhere.

Hypothesis profiles: "ci" (derandomized, a fixed number of examples, no example
database: the same examples on every run and every machine) is the default, used by CI
and `make test`; "fuzz" (random, many more examples, with the local example database so
that a failure found once is replayed first) is for open-ended search, `make fuzz`;
"dev" is random with the usual number of examples and the example database, for a quick
search while working on the fuzz tests.
Choose one with `pytest --hypothesis-profile=NAME` or WRISTPILOT_HYPOTHESIS_PROFILE.
Neither has a deadline: a round trip to a real server is not a unit of computation.

Counting server starts: with WRISTPILOT_COUNT_STARTS=FILE, every `python -m server.cli`
subprocess (a `serve` or any other command) and every InProcessServer start appends one
line to FILE: the kind ("process" or "in-process"), the command, and the test's node id
(each xdist worker appends to the same file). `python -m tests.support.server_starts FILE`
sums them per test file.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests.support.postgres import PostgresCluster, PostgresUnavailable
from tests.support.server import InProcessServer, migrate_sqlite

SUPPRESSED = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
              HealthCheck.data_too_large]
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          max_examples=100, print_blob=True,
                          suppress_health_check=SUPPRESSED)
settings.register_profile("fuzz", derandomize=False, deadline=None, max_examples=2000,
                          print_blob=True, suppress_health_check=SUPPRESSED)
settings.register_profile("dev", derandomize=False, deadline=None, print_blob=True,
                          suppress_health_check=SUPPRESSED)
settings.load_profile(os.environ.get("WRISTPILOT_HYPOTHESIS_PROFILE", "ci"))


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def started_postgres() -> PostgresCluster:
    """A PostgreSQL server of its own; a test without one fails in CI, else is skipped."""
    problem = None
    try:
        return PostgresCluster().start()
    except PostgresUnavailable as exc:
        problem = str(exc)
    # Outside the except block: no chained traceback in the report.
    if in_ci():
        pytest.fail(f"PostgreSQL is required in CI: {problem}", pytrace=False)
    pytest.skip(f"PostgreSQL tests skipped: {problem}")


@pytest.fixture(scope="session")
def postgres_cluster() -> Iterator[PostgresCluster]:
    """The session's PostgreSQL server."""
    cluster = started_postgres()
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.fixture(scope="session")
def postgres_url(postgres_cluster: PostgresCluster) -> str:
    """One database shared by the whole session (use database_url to get a fresh one)."""
    return postgres_cluster.create_database("wristpilot")


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A new empty database of each backend; the URL as a user would give it."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'test.db'}"
        return
    cluster: PostgresCluster = request.getfixturevalue("postgres_cluster")
    url = cluster.create_database()
    try:
        yield url
    finally:
        cluster.drop_database(url.rsplit("/", 1)[1])


@pytest.fixture(scope="session")
def migrated_sqlite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A SQLite database with every migration applied, made once per session (per
    worker); InProcessServer copies it, so no test pays for the migrations."""
    return migrate_sqlite(tmp_path_factory.mktemp("template") / "wristpilot.db")


def _note_start(kind: str, command: str) -> None:
    test = os.environ.get("PYTEST_CURRENT_TEST", "(no test)").rsplit(" ", 1)[0]
    with open(os.environ["WRISTPILOT_COUNT_STARTS"], "a") as f:
        f.write(f"{kind}\t{command}\t{test}\n")


def _count_starts() -> None:
    """Wraps Popen and InProcessServer.start to log each start (see the docstring)."""
    popen_init = subprocess.Popen.__init__
    in_process_start = InProcessServer.start

    def counting_init(self, args, *rest, **kwargs):  # type: ignore[no-untyped-def]
        argv = [str(a) for a in args] if isinstance(args, (list, tuple)) else [str(args)]
        if "server.cli" in argv:
            after = argv[argv.index("server.cli") + 1:]
            _note_start("process", after[0] if after else "")
        popen_init(self, args, *rest, **kwargs)

    def counting_start(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        _note_start("in-process", "serve")
        return in_process_start(self, *args, **kwargs)

    subprocess.Popen.__init__ = counting_init  # type: ignore[method-assign]
    InProcessServer.start = counting_start  # type: ignore[method-assign]


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("WRISTPILOT_COUNT_STARTS"):
        _count_starts()


# The test files that take longest (seconds of one worker, measured on this 2-core machine
# on 2026-12-21), run first: pytest-xdist hands out files in collection order, one at a
# time as a worker becomes free, and the longest last left one worker alone for a minute
# or more at the end (the soak and the watch's slalom were the last two files).
LONGEST_FIRST = (
    "tests/browser/test_remote.py",  # 205
    "tests/integration/test_soak.py",  # 85
    "tests/browser/test_watch_slalom.py",  # 76
    "tests/unit/test_verified_recognition.py",  # 60
    "tests/integration/test_p2os_driver.py",  # 50
    "tests/unit/test_spotter.py",  # 45
    "tests/integration/test_watch_protocol.py",  # 44
    "tests/integration/test_cli.py",  # 43
    "tests/integration/test_template_sets.py",  # 42
    "tests/integration/test_trial_setup.py",  # 39
)


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    rank = {path: k for k, path in enumerate(LONGEST_FIRST)}
    root = config.rootpath

    def key(item: pytest.Item) -> int:
        path = item.path.relative_to(root).as_posix() if item.path.is_relative_to(root) \
            else str(item.path)
        return rank.get(path, len(rank))

    items.sort(key=key)  # stable: the rest keep their order, and each file its own
