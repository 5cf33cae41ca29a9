"""A throwaway PostgreSQL server for the tests, from the machine's own binaries.

initdb and pg_ctl are looked up on the PATH, then in /usr/lib/postgresql/*/bin (where
Debian's `postgresql` package puts them). The cluster lives in a new temporary directory,
listens on 127.0.0.1 on a free port with its unix socket in that directory, trusts every
local connection, and is stopped and removed by stop(). initdb refuses to run as root, so
as root every server program runs as the `postgres` system user (runuser), which owns the
directory.
"""

from __future__ import annotations

import atexit
import contextlib
import glob
import os
import pwd
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import psycopg
from psycopg import sql

from tests.support.server import free_port

SYSTEM_USER = "postgres"  # who runs the server when the tests run as root
ROLE = "wristpilot"  # the superuser role made by initdb, the one tests connect as
SERVER_TIME_ZONE = "America/New_York"
INSTALL_HINT = "sudo apt-get update && sudo apt-get install -y postgresql"


class PostgresUnavailable(RuntimeError):
    """This machine cannot run a PostgreSQL server for the tests; the message says why."""


def find_binaries() -> Path:
    """The directory holding initdb, pg_ctl and postgres."""
    on_path = shutil.which("initdb")
    candidates = [Path(on_path).resolve().parent] if on_path else []
    # Newest version first: /usr/lib/postgresql/15/bin before .../9.6/bin.
    debian = glob.glob("/usr/lib/postgresql/*/bin")
    candidates += sorted((Path(d) for d in debian),
                         key=lambda d: _version_key(d.parent.name), reverse=True)
    for directory in candidates:
        if all((directory / name).is_file() for name in ("initdb", "pg_ctl", "postgres")):
            return directory
    raise PostgresUnavailable(
        "the PostgreSQL server programs (initdb, pg_ctl, postgres) were not found on the "
        f"PATH or in /usr/lib/postgresql/*/bin; install them: {INSTALL_HINT} "
        "(`make test` does it when run as root)")


def _version_key(name: str) -> tuple[int, ...]:
    return tuple(int(part) for part in name.split(".") if part.isdigit())


@dataclass
class PostgresCluster:
    """start() it, create databases on it, stop() it. Safe to stop more than once."""

    bin_dir: Path = field(default_factory=find_binaries)
    port: int = 0
    root: Path | None = None
    _run_as: list[str] = field(default_factory=list)
    _running: bool = False
    _databases: int = 0

    @property
    def data_dir(self) -> Path:
        assert self.root is not None
        return self.root / "data"

    @property
    def log_path(self) -> Path:
        assert self.root is not None
        return self.root / "server.log"

    def url(self, database: str = "postgres") -> str:
        """The URL a user would give --database-url (the driver is db.py's business)."""
        return f"postgresql://{ROLE}@127.0.0.1:{self.port}/{database}"

    def start(self, timeout: float = 60.0, attempts: int = 3) -> PostgresCluster:
        self.root = Path(tempfile.mkdtemp(prefix="wristpilot-pg-"))
        atexit.register(self.stop)  # the fixture stops it; this is for a crashed session
        try:
            if os.geteuid() == 0:
                try:
                    owner = pwd.getpwnam(SYSTEM_USER)
                except KeyError:
                    raise PostgresUnavailable(
                        f"running as root, and initdb refuses root, but there is no "
                        f"`{SYSTEM_USER}` user to run it as (Debian's postgresql package "
                        "makes one)") from None
                if shutil.which("runuser") is None:
                    raise PostgresUnavailable("running as root, and runuser is missing")
                os.chown(self.root, owner.pw_uid, owner.pw_gid)
                self._run_as = ["runuser", "-u", SYSTEM_USER, "--"]
            self._run("initdb", "-D", str(self.data_dir), "-A", "trust", "-U", ROLE,
                      "-E", "UTF8", "--no-locale")
            # A port taken between free_port() and the server's bind: try another one.
            for attempt in range(attempts):
                self.port = free_port()
                try:
                    self._pg_ctl_start(timeout)
                    break
                except PostgresUnavailable:
                    if attempt == attempts - 1 or "could not bind" not in self._log():
                        raise
            self._running = True
            self._wait_ready(timeout)
        except BaseException:
            self.stop()
            raise
        return self

    def _pg_ctl_start(self, timeout: float) -> None:
        # fsync and friends off: a throwaway cluster need not survive a power cut. A time
        # zone other than UTC, as many servers have: what the app returns must not depend
        # on it.
        options = (f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 "
                   "-c fsync=off -c synchronous_commit=off -c full_page_writes=off "
                   f"-c timezone={SERVER_TIME_ZONE}")
        self._running = True  # pg_ctl may leave a server up even when it reports failure
        self._run("pg_ctl", "-D", str(self.data_dir), "-o", options, "-l",
                  str(self.log_path), "-w", "-t", str(int(timeout)), "start")

    def _wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                with psycopg.connect(self._conninfo("postgres"), connect_timeout=5):
                    return
            except psycopg.OperationalError as exc:
                if time.monotonic() > deadline:
                    raise PostgresUnavailable(f"PostgreSQL did not accept connections: "
                                              f"{exc}\n{self._log()}") from None
                time.sleep(0.1)

    def _conninfo(self, database: str) -> str:
        return f"host=127.0.0.1 port={self.port} user={ROLE} dbname={database}"

    def create_database(self, name: str | None = None) -> str:
        """A new empty database; its URL."""
        if name is None:
            self._databases += 1
            name = f"test_{self._databases}"
        with psycopg.connect(self._conninfo("postgres"), autocommit=True) as conn:
            conn.execute(sql.SQL("CREATE DATABASE {}").format(sql.Identifier(name)))
        return self.url(name)

    def drop_database(self, name: str) -> None:
        """Drop it even if a test left connections open (PostgreSQL 13 and newer)."""
        with psycopg.connect(self._conninfo("postgres"), autocommit=True) as conn:
            conn.execute(sql.SQL("DROP DATABASE IF EXISTS {} WITH (FORCE)")
                         .format(sql.Identifier(name)))

    def halt(self) -> None:
        """Stops the server at once, as a crash or a power cut would, keeping its data."""
        self._run("pg_ctl", "-D", str(self.data_dir), "-m", "immediate", "-w", "stop")

    def resume(self, timeout: float = 60.0) -> None:
        """Starts the halted server again on its port (crash recovery runs first)."""
        self._pg_ctl_start(timeout)
        self._wait_ready(timeout)

    def stop(self) -> None:
        if self._running:
            self._running = False
            with contextlib.suppress(PostgresUnavailable):
                self._run("pg_ctl", "-D", str(self.data_dir), "-m", "immediate", "-w",
                          "stop")
        if self.root is not None:
            shutil.rmtree(self.root, ignore_errors=True)
            self.root = None
        atexit.unregister(self.stop)

    def _run(self, program: str, *args: str) -> None:
        command = [*self._run_as, str(self.bin_dir / program), *args]
        # stdin and output not inherited: pg_ctl's server must not hold the test's pipes.
        result = subprocess.run(command, stdin=subprocess.DEVNULL, capture_output=True,
                                text=True, cwd=self.root, timeout=120)
        if result.returncode != 0:
            raise PostgresUnavailable(f"{program} failed ({result.returncode}): "
                                      f"{result.stdout}{result.stderr}\n{self._log()}")

    def _log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except (OSError, AssertionError):
            return ""
