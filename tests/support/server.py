"""Real servers for the tests, on free ports, and small API helpers.

ServerProcess is a real `wristpilot serve` in a subprocess: for what needs a process
(Ctrl-C, TLS, kill -9, the command line, its memory, drivers end to end). InProcessServer
is the same app, built by create_app, served as `serve` serves it (RobotFirstServer, the
same uvicorn options) on a real port from a thread of the test process: real HTTP and
WebSockets without a process's start-up (about 5 s of imports), over a copy of an already
migrated SQLite database (or a database URL it migrates). Its stop() is the Ctrl-C path
of `serve` without the signal: robots stopped first, then the app shut down. Both have
the same helpers.

Ports: each pytest-xdist worker takes its ports from its own block below the kernel's
ephemeral range, so two workers can never be handed the same port, and an outgoing
connection's ephemeral port never lands on one either.
"""

from __future__ import annotations

import functools
import itertools
import logging
import os
import random
import signal
import socket
import sqlite3
import ssl
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

ADMIN_TOKEN = "test-admin-token"
FIRST_PAIRING_CODE = "246810"

# Below Linux's default ephemeral range (32768-60999), above the well-known ports.
PORT_RANGE = (12000, 32000)


def _worker_block() -> range:
    """This worker's share of PORT_RANGE: gw0 the first, gw1 the second, ...; the whole
    range without xdist."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    index = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    size = (PORT_RANGE[1] - PORT_RANGE[0]) // max(count, 1)
    start = PORT_RANGE[0] + (index % max(count, 1)) * size
    return range(start, start + size)


_BLOCK = _worker_block()
# A random starting point, so that two test sessions run side by side (two checkouts on
# one machine) do not walk the same ports in step; then each port in turn, so a port
# just released (perhaps in TIME_WAIT) is not handed out again soon.
_OFFSET = random.randrange(len(_BLOCK))
_NEXT = itertools.cycle([*_BLOCK[_OFFSET:], *_BLOCK[:_OFFSET]])
_PORT_LOCK = threading.Lock()


def free_port() -> int:
    """A port of this worker's block that nothing is bound to now."""
    with _PORT_LOCK:
        for _ in range(len(_BLOCK)):
            port = next(_NEXT)
            with socket.socket() as s:
                try:
                    s.bind(("127.0.0.1", port))
                except OSError:
                    continue
                return port
    raise RuntimeError(f"no free port in {_BLOCK}")


@functools.cache
def _tls_context(verify: bool) -> ssl.SSLContext:
    """httpx's own context for verify, made once: making it loads the CA bundle, about
    0.2 s, which every new client paid (and helpers make a client per request)."""
    return httpx.create_ssl_context(verify=verify)


class ServerApi:
    """The helpers both kinds of server have; needs base_url (and ws_url for sockets)."""

    base_url: str

    def client(self, admin: bool = False, **kwargs) -> httpx.Client:
        headers = {"Authorization": f"Bearer {ADMIN_TOKEN}"} if admin else {}
        verify = kwargs.pop("verify", True)
        if isinstance(verify, bool):
            verify = _tls_context(verify)
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=10.0,
                            verify=verify, **kwargs)

    def rig(self, name: str = "sim") -> dict:
        with self.client(admin=True) as c:
            response = c.get(f"/api/rigs/{name}")
            response.raise_for_status()
            return response.json()

    def pairing_code(self, rig: str = "sim") -> str:
        with self.client(admin=True) as c:
            return c.get(f"/api/rigs/{rig}/pairing").json()["code"]

    def pair(self, rig: str = "sim") -> str:
        with self.client() as c:
            response = c.post("/api/pair", json={"code": self.pairing_code(rig)})
            response.raise_for_status()
            return response.json()["token"]

    def post(self, path: str, body: dict) -> httpx.Response:
        with self.client(admin=True) as c:
            return c.post(path, json=body)

    def wait_for(self, predicate, timeout: float = 5.0, interval: float = 0.05,
                 rig: str = "sim") -> dict:
        """Poll the rig's state until predicate(state) holds; the last state otherwise."""
        deadline = time.monotonic() + timeout
        state = self.rig(rig)
        while time.monotonic() < deadline:
            state = self.rig(rig)
            if predicate(state):
                return state
            time.sleep(interval)
        return state


@dataclass
class ServerProcess(ServerApi):
    data_dir: Path
    http: bool = True
    extra_args: list[str] = field(default_factory=list)
    port: int = field(default_factory=free_port)
    process: subprocess.Popen | None = None
    log_path: Path | None = None
    log_dir: Path | None = None  # the data directory unless given

    @property
    def scheme(self) -> str:
        return "http" if self.http else "https"

    @property
    def base_url(self) -> str:
        return f"{self.scheme}://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"{'ws' if self.http else 'wss'}://127.0.0.1:{self.port}"

    def start(self, timeout: float = 120.0) -> ServerProcess:
        # A long timeout: the server is up as soon as /api/health answers, but on a loaded
        # machine its imports alone can take half a minute.
        env = dict(os.environ, WRISTPILOT_ADMIN_TOKEN=ADMIN_TOKEN,
                   WRISTPILOT_PAIRING_CODE=FIRST_PAIRING_CODE)
        args = [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1",
                "--port", str(self.port), "--data-dir", str(self.data_dir), "--no-qr",
                *self.extra_args]
        if self.http:
            args.append("--http")
        self.log_path = (self.log_dir or self.data_dir) / f"server-{self.port}.log"
        self.data_dir.mkdir(parents=True, exist_ok=True)
        log = self.log_path.open("w")
        self.process = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env,
                                        stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited early:\n{self.log()}")
            try:
                with self.client() as client:
                    if client.get("/api/health").status_code == 200:
                        return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server did not come up:\n{self.log()}")

    def log(self) -> str:
        return self.log_path.read_text() if self.log_path and self.log_path.exists() else ""

    def stop(self) -> int | None:
        if self.process is None or self.process.poll() is not None:
            return self.process.returncode if self.process else None
        self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(5)

    def kill(self) -> None:
        """SIGKILL: the server gets no chance to clean up, as in a crash or power cut."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(5)


def migrate_sqlite(path: Path) -> Path:
    """A SQLite database at path with every migration applied (to copy per test)."""
    from server.db.engine import upgrade

    path.parent.mkdir(parents=True, exist_ok=True)
    upgrade(f"sqlite:///{path.resolve()}")
    return path


def copy_sqlite(source: Path, target: Path) -> None:
    """A consistent copy, whatever journal mode left beside the source (SQLite's backup)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    src, dst = sqlite3.connect(source), sqlite3.connect(target)
    try:
        src.backup(dst)
    finally:
        src.close()
        dst.close()


@dataclass
class InProcessServer(ServerApi):
    """The app of `wristpilot serve --http` served by uvicorn from a thread of this
    process, on a real port. The database is a copy of `template` (already migrated) or,
    without one, migrated here; with a database_url in settings, that database, migrated
    here as `serve` migrates it. settings are more ServerConfig fields (header_timeout,
    trusted_proxies, dead_man_timeout, ...). Warnings and errors logged meanwhile go to
    log_path, in log_dir (the data directory unless given)."""

    data_dir: Path
    template: Path | None = None
    robots: tuple[str, ...] = ("sim",)
    course: str | None = None
    cors_origins: tuple[str, ...] = ()
    settings: dict[str, object] = field(default_factory=dict)
    log_dir: Path | None = None
    port: int = 0
    log_path: Path | None = None
    http: bool = True
    _server: object | None = None
    _thread: threading.Thread | None = None
    _handler: logging.Handler | None = None

    scheme = "http"

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    @property
    def database(self) -> Path:
        return self.data_dir / "wristpilot.db"

    def _prepare_database(self) -> str:
        """The database URL to serve, migrated."""
        from server.db.engine import upgrade

        url = self.settings.get("database_url")
        if url is not None:
            if not isinstance(url, str):
                raise TypeError(f"settings['database_url'] must be a str, not {url!r}")
            upgrade(url)
            return url
        if not self.database.exists():
            if self.template is not None:
                copy_sqlite(self.template, self.database)
            else:
                migrate_sqlite(self.database)
        return f"sqlite:///{self.database.resolve()}"

    def start(self, timeout: float = 120.0, attempts: int = 3) -> InProcessServer:
        from server.api.app import RobotFirstServer, create_app
        from server.config import ServerConfig, rig_specs
        from server.serving import uvicorn_config

        self.data_dir.mkdir(parents=True, exist_ok=True)
        database_url = self._prepare_database()
        self.log_path = (self.log_dir or self.data_dir) / "server.log"
        self._handler = logging.FileHandler(self.log_path)
        self._handler.setLevel(logging.WARNING)
        self._handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logging.getLogger().addHandler(self._handler)
        settings = {"cors_origins": tuple(self.cors_origins), **self.settings,
                    "database_url": database_url}
        for attempt in range(attempts):
            self.port = free_port()
            config = ServerConfig(host="127.0.0.1", port=self.port, http=True,
                                  robots=rig_specs(list(self.robots)), course=self.course,
                                  data_dir=self.data_dir, admin_token=ADMIN_TOKEN,
                                  pairing_code=FIRST_PAIRING_CODE,
                                  **settings)  # type: ignore[arg-type]
            app = create_app(config)
            # uvicorn configured as `wristpilot serve` configures it (header timeout,
            # proxies believed, frame limit, robots stopped first), only quieter.
            server = RobotFirstServer(uvicorn_config(
                app, config, log_level="warning", log_config=None,
                timeout_graceful_shutdown=3), app)
            thread = threading.Thread(target=server.run, name=f"server-{self.port}",
                                      daemon=True)
            thread.start()
            deadline = time.monotonic() + timeout
            while not server.started and thread.is_alive() and time.monotonic() < deadline:
                time.sleep(0.01)
            if server.started:
                self._server, self._thread = server, thread
                return self
            server.should_exit = True
            thread.join(timeout)
            if attempt == attempts - 1:
                self.stop()
                raise RuntimeError(f"the in-process server did not start:\n{self.log()}")
        raise AssertionError("unreachable")

    def log(self) -> str:
        return self.log_path.read_text() if self.log_path and self.log_path.exists() else ""

    def stop(self) -> None:
        """Shuts the app down as Ctrl-C shuts `serve` down (RobotFirstServer's handler:
        every robot stopped first, then the sockets closed and trials interrupted)."""
        if self._server is not None and self._thread is not None:
            self._server.handle_exit(signal.SIGINT, None)  # type: ignore[attr-defined]
            self._thread.join(30)
            alive = self._thread.is_alive()
            self._server = self._thread = None
            assert not alive, "the in-process server did not shut down within 30 s"
        if self._handler is not None:
            logging.getLogger().removeHandler(self._handler)
            self._handler.close()
            self._handler = None
