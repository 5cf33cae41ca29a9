"""Limits that hold under concurrency, against a real server on loopback (the app served
from this process, fresh for each test; a `wristpilot serve` process where its memory is
measured): sign-in attempts counted before their password is checked and password hashes
two at a time; pairing guesses limited per rig across addresses, the code not replaced by
them and spent only by a pairing that succeeded; a flooding console socket closed as a
watch's is; connection churn from one address refused early; security headers on every
answer; a chunked oversized import refused with 413.

Floods are bounded in count and time; other addresses are other loopback addresses
(127.0.0.x), as real clients come from their own.
"""

from __future__ import annotations

import asyncio
import json
import sqlite3

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from tests.integration.test_limits_and_metrics import metric
from tests.support.pages import add_account
from tests.support.server import (
    ADMIN_TOKEN,
    FIRST_PAIRING_CODE,
    InProcessServer,
    ServerProcess,
)

MIB = 2**20


@pytest.fixture
def server(tmp_path, migrated_sqlite):
    # A fresh server per test: its limits and counters start from nothing.
    running = InProcessServer(tmp_path / "data", template=migrated_sqlite).start()
    yield running
    running.stop()


@pytest.fixture
def server_process(tmp_path):
    # A process of its own: its memory is measured.
    process = ServerProcess(tmp_path / "data").start(timeout=120)
    yield process
    process.stop()


def from_address(server, address: str, **kwargs) -> httpx.Client:  # noqa: ANN001
    return httpx.Client(base_url=server.base_url, timeout=30.0,
                        transport=httpx.HTTPTransport(local_address=address), **kwargs)


def peak_memory(pid: int) -> int:
    """The process's peak resident memory so far (VmHWM), in bytes."""
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmHWM")


async def sign_in_at_once(server, attempts: list[tuple[str, str, str]]) -> list[httpx.Response]:  # noqa: ANN001
    """(address, username, password) attempts sent all at once."""
    clients = {address: httpx.AsyncClient(
        base_url=server.base_url, timeout=60.0,
        transport=httpx.AsyncHTTPTransport(local_address=address))
        for address in {a for a, _, _ in attempts}}
    try:
        return await asyncio.gather(*(
            clients[address].post("/api/auth/login", json={"username": user, "password": pw})
            for address, user, pw in attempts))
    finally:
        for client in clients.values():
            await client.aclose()


# Sign-in -------------------------------------------------------------------------------

def test_forty_simultaneous_wrong_passwords_get_five_checks(server):
    username, password = add_account(server)
    responses = asyncio.run(sign_in_at_once(
        server, [("127.0.0.1", username, f"wrong password {i}") for i in range(40)]))
    statuses = [r.status_code for r in responses]
    assert statuses.count(401) <= 5, statuses
    assert set(statuses) <= {401, 429, 503}, statuses
    assert statuses.count(429) >= 35 - statuses.count(503), statuses
    for response in responses:
        if response.status_code in (429, 503):
            assert int(response.headers["retry-after"]) > 0
    # Five were checked and failed (a 503 found no hash slot in time and is not counted,
    # as nothing was checked): the limit then holds for the right password too.
    with from_address(server, "127.0.0.1") as client:
        right = client.post("/api/auth/login", json={"username": username,
                                                     "password": password})
    if statuses.count(401) == 5:
        assert right.status_code == 429, right.text
    else:
        assert right.status_code in (200, 429), right.text


def test_password_hashes_run_two_at_a_time(server_process):
    server = server_process
    # Eight addresses, five attempts each, each for its own (unknown) username: the
    # limits let all forty be checked, and each check is an argon2 hash of 64 MiB. Run
    # all at once (six worker threads) they would take six of those together.
    add_account(server)
    attempts = [(f"127.0.0.{2 + i % 8}", f"nobody{i}", "not the password") for i in range(40)]
    before = peak_memory(server.process.pid)
    responses = asyncio.run(sign_in_at_once(server, attempts))
    grown = peak_memory(server.process.pid) - before
    statuses = [r.status_code for r in responses]
    assert set(statuses) <= {401, 503}, statuses
    assert statuses.count(401) >= 2, statuses
    # Two hashes at once (one of them was already counted in the peak, at start-up).
    assert grown < 2.5 * 64 * MIB, f"peak memory grew by {grown / MIB:.0f} MiB"
    assert "Traceback" not in server.log()


# Pairing ------------------------------------------------------------------------------

def test_wrong_codes_from_four_addresses_lock_pairing_instead_of_replacing_the_code(server):
    wrong = f"{(int(FIRST_PAIRING_CODE) + 1) % 10**6:06d}"
    statuses = []
    for i in range(20):
        with from_address(server, f"127.0.0.{2 + i % 4}") as client:
            statuses.append(client.post("/api/pair", json={"code": wrong}).status_code)
    assert statuses == [401] * 20
    with server.client(admin=True) as admin:
        shown = admin.get("/api/rigs/sim/pairing").json()
    assert shown["code"] == FIRST_PAIRING_CODE  # the code being typed was not replaced
    assert shown["locked_for"] > 0
    # Pairing with the rig is locked for everyone now, the right code included; a new
    # address buys no more guesses.
    with from_address(server, "127.0.0.9") as client:
        locked = client.post("/api/pair", json={"code": FIRST_PAIRING_CODE})
    assert locked.status_code == 429
    assert "pairing: locked for" in locked.json()["detail"]
    assert "too many wrong codes" in locked.json()["detail"]
    assert int(locked.headers["retry-after"]) > 0
    with server.client(admin=True) as admin:
        assert admin.get("/api/rigs/sim/pairing").json()["code"] == FIRST_PAIRING_CODE


def test_a_pairing_the_database_refused_has_not_used_its_code(server):
    locker = sqlite3.connect(server.data_dir / "wristpilot.db", timeout=10)
    locker.execute("BEGIN EXCLUSIVE")
    try:
        with server.client() as client:
            refused = client.post("/api/pair", json={"code": FIRST_PAIRING_CODE},
                                  timeout=60)
        assert refused.status_code == 503, refused.text
    finally:
        locker.rollback()
        locker.close()
    with server.client() as client:
        again = client.post("/api/pair", json={"code": FIRST_PAIRING_CODE})
    assert again.status_code == 200, again.text
    assert again.json()["rig"] == "sim"
    with server.client() as client:  # and now it is spent
        assert client.post("/api/pair", json={"code": FIRST_PAIRING_CODE}).status_code == 401


# Sockets ------------------------------------------------------------------------------

def test_a_console_socket_flood_is_disconnected(server):
    async def scenario() -> tuple[int | None, list[dict]]:
        received: list[dict] = []
        async with connect(f"{server.ws_url}/ws/console/sim", max_size=None) as ws:
            await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))

            async def read() -> None:
                async for raw in ws:
                    received.append(json.loads(raw))

            reader = asyncio.create_task(read())
            try:
                for k in range(5000):
                    await ws.send("{junk")
                    if k % 200 == 0:
                        await asyncio.sleep(0)
            except ConnectionClosed:
                pass
            await asyncio.wait_for(ws.wait_closed(), 15)
            reader.cancel()
            return ws.close_code, received

    async def reconnect(address: str) -> tuple[dict, int | None]:
        """The first frame a new console socket from this address gets, and its close."""
        async with connect(f"{server.ws_url}/ws/console/sim",
                           local_addr=(address, 0)) as ws:
            try:  # refused at once, before its hello
                first = json.loads(await asyncio.wait_for(ws.recv(), 2))
                await asyncio.wait_for(ws.wait_closed(), 10)
            except TimeoutError:  # waiting for its hello
                await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))
                first = json.loads(await asyncio.wait_for(ws.recv(), 10))
            return first, ws.close_code

    code, received = asyncio.run(scenario())
    assert code == 1008
    closing = [m for m in received if m.get("code") == "rate_limited"
               and "disconnected" in m.get("detail", "")]
    assert len(closing) == 1, received[-3:]
    # Far fewer answers than frames: the flood was not answered frame by frame.
    assert len(received) < 1500
    # Its address may not come straight back to flood again; another address may.
    again, again_code = asyncio.run(reconnect("127.0.0.1"))
    assert again["code"] == "rate_limited" and "flooded" in again["detail"], again
    assert again_code == 1008
    other, other_code = asyncio.run(reconnect("127.0.0.5"))
    assert other["type"] == "state" and other_code is None, other
    engaged = server.post("/api/rigs/sim/estop", {"engaged": True})
    assert engaged.status_code == 200 and engaged.json()["estop"] is True


UPGRADE = (b"GET /ws/watch HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
           b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
           b"Sec-WebSocket-Version: 13\r\n\r\n")


async def upgrade_once(port: int) -> tuple[int, dict[str, str], bytes]:
    """One WebSocket upgrade request, raw: (status, headers, body), then disconnect."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        writer.write(UPGRADE)
        head = (await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 30)).decode()
        status = int(head.split(" ", 2)[1])
        headers = {k.strip().lower(): v.strip() for k, _, v in
                   (line.partition(":") for line in head.split("\r\n")[1:] if line)}
        body = b""
        if "content-length" in headers:
            body = await asyncio.wait_for(
                reader.readexactly(int(headers["content-length"])), 30)
        return status, headers, body
    finally:
        writer.close()


def test_connection_churn_from_one_address_is_refused_early(server):
    async def churn(max_attempts: int) -> tuple[int, int, dict]:
        """Four churners (connect, upgrade, disconnect) at once, until one is refused."""
        counts = {"accepted": 0, "refused": 0}
        refusal: dict = {}

        async def churner() -> None:
            while not refusal and sum(counts.values()) < max_attempts:
                status, headers, body = await upgrade_once(server.port)
                if status == 101:
                    counts["accepted"] += 1
                else:
                    counts["refused"] += 1
                    refusal.update(status=status, retry_after=headers.get("retry-after"),
                                   body=json.loads(body or b"{}"))

        await asyncio.gather(*(churner() for _ in range(4)))
        return counts["accepted"], counts["refused"], refusal

    async def elsewhere() -> str:
        async with connect(f"{server.ws_url}/ws/watch",
                           local_addr=("127.0.0.7", 0)) as ws:
            await ws.send(json.dumps({"type": "hello", "protocol": 1, "token": "nope",
                                      "hand": "right"}))
            return json.loads(await asyncio.wait_for(ws.recv(), 10))["code"]

    accepted, refused, refusal = asyncio.run(churn(3000))
    assert refused > 0 and accepted >= 100, (accepted, refused)
    assert refusal["status"] == 429 and int(refusal["retry_after"]) > 0
    assert "connections a second" in refusal["body"]["detail"]
    # Another address is not affected: its hello is read and answered.
    assert asyncio.run(elsewhere()) == "unauthorized"
    with server.client(admin=True) as admin:
        body = admin.get("/api/metrics").text
    assert metric(body, "wristpilot_errors_total", code="connect_rate_limited") == refused


# HTTP ---------------------------------------------------------------------------------

SECURITY_HEADERS = {"x-frame-options": "DENY", "x-content-type-options": "nosniff",
                    "referrer-policy": "no-referrer"}


def test_every_page_and_api_answer_carries_the_security_headers(server):
    with server.client() as client:
        answers = [client.get("/console/"), client.get("/watch/"),
                   client.get("/console/console.js"), client.get("/watch/app.js"),
                   client.get("/api/health"), client.get("/api/rigs"),
                   client.get("/no/such/page"), client.post("/api/pair", json={"code": "x"}),
                   client.post("/api/pair", content=b"x" * (65 * 1024))]
    assert [a.status_code for a in answers] == [200, 200, 200, 200, 200, 401, 404, 422, 413]
    for answer in answers:
        for name, value in SECURITY_HEADERS.items():
            assert answer.headers.get(name) == value, (answer.url, name, answer.headers)
        policy = answer.headers["content-security-policy"]
        assert "script-src 'self'" in policy and "frame-ancestors 'none'" in policy
        assert "object-src 'none'" in policy


def test_a_chunked_import_over_the_limit_gets_413(server):
    def body():  # noqa: ANN202
        chunk = b"example,label,t_ms,ax,ay,az,gx,gy,gz\n" * 1724  # about 64 KiB
        sent = 0
        while sent <= 20 * MIB:
            yield chunk
            sent += len(chunk)

    with httpx.Client(base_url=server.base_url, timeout=120.0,
                      headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}) as client:
        response = client.post("/api/recordings/import", content=body(),
                               headers={"content-type": "text/csv"})
        assert response.status_code == 413, response.text[:500]
        assert "over the limit" in response.json()["detail"]
    with server.client(admin=True) as client:  # the server is fine
        assert client.get("/api/health").status_code == 200
    assert "Traceback" not in server.log()
