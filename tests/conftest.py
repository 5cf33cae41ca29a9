"""Fixtures for every test directory: the database backends.

`database_url` runs a test once per backend, "sqlite" and "postgresql", each time with a
new empty database (not migrated). The PostgreSQL server is started once per session,
only when a test asks for it, from the machine's own binaries (tests/support/postgres.py),
and stopped at the end of the session. Without those binaries the PostgreSQL tests fail
under CI and are skipped, with the reason, elsewhere.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.postgres import PostgresCluster, PostgresUnavailable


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
