"""A real `wristpilot serve` in a subprocess on a free port, and small API helpers."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

ADMIN_TOKEN = "test-admin-token"
FIRST_PAIRING_CODE = "246810"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class ServerProcess:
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

    def start(self, timeout: float = 30.0) -> ServerProcess:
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

    def client(self, admin: bool = False, **kwargs) -> httpx.Client:
        headers = {"Authorization": f"Bearer {ADMIN_TOKEN}"} if admin else {}
        verify = kwargs.pop("verify", True)
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=10.0,
                            verify=verify, **kwargs)

    # API helpers ----------------------------------------------------------------------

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
