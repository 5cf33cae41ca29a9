"""Experimenter accounts: `wristpilot user add`, sign-in with a session cookie (HttpOnly,
SameSite=Strict, Secure over HTTPS), CSRF on state changes, sign-in rate limiting,
sign-out, cookie-authenticated console sockets from this origin only, and CORS closed
unless an origin is named."""

from __future__ import annotations

import asyncio
import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from websockets.asyncio.client import connect

from tests.support.cli import run_process
from tests.support.server import ADMIN_TOKEN, InProcessServer, ServerProcess, copy_sqlite

PASSWORD = "correct horse battery"


@pytest.fixture
def add_user(cli) -> Callable[..., subprocess.CompletedProcess[str]]:
    """add_user(data_dir, username, password): `wristpilot user add --password-stdin` in
    this process, the password on its stdin (the HTTPS test runs the real command)."""
    def add(data_dir: Path, username: str = "alice", password: str = PASSWORD
            ) -> subprocess.CompletedProcess[str]:
        return cli("user", "add", username, "--password-stdin", "--data-dir", str(data_dir),
                   input=password + "\n")
    return add


@pytest.fixture
def accounts_server(tmp_path, add_user, migrated_sqlite):
    """The app served from this process, over a migrated database to which `wristpilot
    user add` added alice."""
    data_dir = tmp_path / "data"
    copy_sqlite(migrated_sqlite, data_dir / "wristpilot.db")
    created = add_user(data_dir)
    assert created.returncode == 0, created.stderr
    server = InProcessServer(data_dir).start()
    yield server
    server.stop()


def sign_in(server, password: str = PASSWORD) -> tuple[httpx.Client, httpx.Response]:
    client = httpx.Client(base_url=server.base_url, timeout=10)
    return client, client.post("/api/auth/login", json={"username": "alice",
                                                        "password": password})


def test_user_add_refuses_bad_choices(tmp_path, add_user):
    short = add_user(tmp_path / "d", password="short")
    assert short.returncode == 2 and "at least 10" in short.stderr
    assert add_user(tmp_path / "d").returncode == 0
    again = add_user(tmp_path / "d")
    assert again.returncode == 2 and "exists already" in again.stderr
    bad_name = add_user(tmp_path / "d", username="no spaces please")
    assert bad_name.returncode == 2 and "username" in bad_name.stderr


def test_session_cookie_csrf_and_sign_out(accounts_server):
    client, response = sign_in(accounts_server)
    try:
        assert response.status_code == 200, response.text
        cookie = response.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie
        assert "secure" not in cookie  # plain HTTP here; see the HTTPS test
        csrf = response.json()["csrf_token"]
        assert client.get("/api/study/studies").status_code == 200
        no_csrf = client.post("/api/study/studies", json={"name": "A"})
        assert no_csrf.status_code == 403 and "X-CSRF-Token" in no_csrf.json()["detail"]
        wrong = client.post("/api/study/studies", json={"name": "A"},
                            headers={"X-CSRF-Token": "x" + csrf})
        assert wrong.status_code == 403
        made = client.post("/api/study/studies", json={"name": "A"},
                           headers={"X-CSRF-Token": csrf})
        assert made.status_code == 201
        me = client.get("/api/auth/me").json()
        assert me["name"] == "alice" and me["csrf_token"] == csrf
        token = response.cookies["wristpilot_session"]
        client.post("/api/auth/logout")
        assert client.get("/api/study/studies").status_code == 401
        # The session is gone on the server, not only from this client's cookie jar.
        replay = httpx.get(f"{accounts_server.base_url}/api/study/studies",
                           headers={"Cookie": f"wristpilot_session={token}"})
        assert replay.status_code == 401
    finally:
        client.close()
    # The admin token still works, with no CSRF header (it is not a cookie).
    with accounts_server.client(admin=True) as admin:
        assert admin.post("/api/study/studies", json={"name": "B"}).status_code == 201
        assert admin.get("/api/study/studies",
                         headers={"Authorization": "Bearer wrong"}).status_code == 401


def test_sign_in_failures_are_rate_limited(accounts_server):
    for _ in range(5):
        client, response = sign_in(accounts_server, password="wrong password")
        client.close()
        assert response.status_code == 401
        assert response.json()["detail"] == "sign-in: wrong username or password"
    client, response = sign_in(accounts_server)  # even the right password must wait
    client.close()
    assert response.status_code == 429 and int(response.headers["retry-after"]) > 0
    unknown = httpx.post(f"{accounts_server.base_url}/api/auth/login",
                         json={"username": "nobody", "password": "x" * 12})
    assert unknown.status_code in (401, 429)


def test_console_socket_takes_the_cookie_from_this_origin_only(accounts_server):
    client, response = sign_in(accounts_server)
    client.close()
    token = response.cookies["wristpilot_session"]
    url = f"{accounts_server.ws_url}/ws/console/sim"
    host = url.split("/")[2]

    async def hello(origin: str) -> tuple[str, int | None]:
        async with connect(url, origin=origin,
                           additional_headers={"Cookie": f"wristpilot_session={token}"}
                           ) as ws:
            await ws.send(json.dumps({"type": "hello"}))
            try:
                first = json.loads(await asyncio.wait_for(ws.recv(), 5))
            except Exception:
                return "closed", ws.close_code
            if first.get("type") == "state":
                return "state", None
            await asyncio.sleep(0.2)
            return first.get("type", "?"), ws.close_code

    kind, _ = asyncio.run(hello(f"http://{host}"))
    assert kind == "state"
    kind, code = asyncio.run(hello("http://evil.example"))
    assert kind != "state" and code in (4401, None)


def test_cors_is_closed_unless_an_origin_is_named(tmp_path, migrated_sqlite):
    preflight = {"Origin": "http://tablet.example", "Access-Control-Request-Method": "POST",
                 "Access-Control-Request-Headers": "content-type"}
    closed = InProcessServer(tmp_path / "a", template=migrated_sqlite).start()
    try:
        response = httpx.options(f"{closed.base_url}/api/pair", headers=preflight)
        assert "access-control-allow-origin" not in response.headers
    finally:
        closed.stop()
    opened = InProcessServer(tmp_path / "b", template=migrated_sqlite,
                             cors_origins=("http://tablet.example",)).start()
    try:
        response = httpx.options(f"{opened.base_url}/api/pair", headers=preflight)
        assert response.headers["access-control-allow-origin"] == "http://tablet.example"
        other = httpx.options(f"{opened.base_url}/api/pair",
                              headers={**preflight, "Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in other.headers
    finally:
        opened.stop()


def test_cookie_is_secure_over_https(tmp_path):
    # A process of its own: HTTPS with the certificate `serve` makes; and the account is
    # added by the real command, its password read from its stdin.
    data_dir = tmp_path / "data"
    added = run_process("user", "add", "alice", "--password-stdin", "--data-dir",
                        str(data_dir), input=PASSWORD + "\n")
    assert added.returncode == 0, added.stderr
    server = ServerProcess(data_dir, http=False)
    original = server.client
    server.client = lambda admin=False, **kw: original(admin, verify=False, **kw)
    server.start()
    try:
        with server.client() as client:
            response = client.post("/api/auth/login",
                                   json={"username": "alice", "password": PASSWORD})
            assert response.status_code == 200
            assert "secure" in response.headers["set-cookie"].lower()
            assert ADMIN_TOKEN not in response.text
    finally:
        server.stop()
