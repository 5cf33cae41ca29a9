"""Big JSON responses (a long recording's samples, a long trial's telemetry) against a
real server: they come in many bounded chunks, encoded a piece at a time, so the event
loop that answers the watch is never held by one 16 MB json.dumps; and the body is the
same JSON the console's Training and Replay pages read."""

from __future__ import annotations

import json
import socket

import httpx
import numpy as np

from server.db.engine import make_engine, session_factory, upgrade
from server.study.study_store import StudyStore
from tests.support.server import ADMIN_TOKEN, ServerProcess

MAX_CHUNK_BYTES = 1_000_000  # a whole 16 MB document in one piece is what must not happen


def chunked_get(server: ServerProcess, path: str) -> tuple[dict[str, str], list[bytes]]:
    """GET over a plain socket, returning the headers and the body's HTTP chunks as the
    server framed them (httpx would hide the framing)."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=60) as sock:
        sock.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer "
                     f"{ADMIN_TOKEN}\r\nConnection: close\r\n\r\n".encode())
        reader = sock.makefile("rb")
        status = reader.readline()
        assert b" 200 " in status, status
        headers = {}
        while (line := reader.readline().rstrip(b"\r\n")):
            name, _, value = line.decode().partition(":")
            headers[name.strip().lower()] = value.strip()
        if headers.get("transfer-encoding") != "chunked":
            return headers, [reader.read(int(headers["content-length"]))]
        chunks = []
        while True:
            size = int(reader.readline().split(b";")[0], 16)
            if size == 0:
                break
            chunks.append(reader.read(size))
            assert reader.read(2) == b"\r\n"
        return headers, chunks


def test_a_big_recording_streams_in_bounded_chunks_and_reads_back_whole(tmp_path):
    rng = np.random.default_rng(7)
    examples, rows_each = 400, 300  # 120,000 samples, about 6 MB of CSV
    lines = ["example,label,t_ms,ax,ay,az,gx,gy,gz"]
    for n in range(examples):
        values = rng.normal(size=(rows_each, 6)).round(6)
        for k, row in enumerate(values):
            lines.append(f"e{n},{'circle' if n % 2 else 'up'},{k * 20.0},"
                         + ",".join(repr(float(v)) for v in row))
    server = ServerProcess(tmp_path / "data").start(timeout=120)
    try:
        with server.client(admin=True) as c:
            c.timeout = httpx.Timeout(120.0)
            imported = c.post("/api/recordings/import", content="\n".join(lines).encode())
            assert imported.status_code == 201, imported.text
            recording_id = imported.json()["id"]
            small = c.get(f"/api/recordings/{recording_id}?samples=false").json()
        headers, chunks = chunked_get(server, f"/api/recordings/{recording_id}")
        assert headers["content-type"] == "application/json"
        assert headers.get("transfer-encoding") == "chunked"
        assert len(chunks) >= 20
        assert max(len(chunk) for chunk in chunks) < MAX_CHUNK_BYTES
        document = json.loads(b"".join(chunks))
        assert len(document["data"]) == examples * rows_each
        assert document["columns"] == ["t_ms", "ax", "ay", "az", "gx", "gy", "gz"]
        assert {k: v for k, v in document.items() if k not in ("data", "columns")} == small
        assert document["data"][1][1:] == np.round(
            [float(v) for v in lines[2].split(",")[3:]], 5).tolist()
    finally:
        server.stop()


def test_a_long_trials_telemetry_streams_in_bounded_chunks_and_reads_back_whole(tmp_path):
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    url = f"sqlite:///{data_dir / 'wristpilot.db'}"
    upgrade(url)
    engine = make_engine(url)
    store = StudyStore(session_factory(engine))
    study = store.create_study("Long", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    trial_id = store.run_sheet(participant["id"])["trials"][0]["id"]
    rng = np.random.default_rng(3)
    for index in range(60):  # 60 chunks of 1,000 ticks: 20 minutes at 50 Hz
        rows = rng.normal(size=(1000, 9))
        rows[:, 0] = (index * 1000 + np.arange(1000)) / 50.0
        store.append_telemetry(trial_id, index, rows.tolist(),
                               [{"t": index * 20.0, "gesture": "circle"}])
    expected = store.telemetry(trial_id)
    engine.dispose()
    server = ServerProcess(data_dir).start(timeout=120)
    try:
        headers, chunks = chunked_get(server, f"/api/study/trials/{trial_id}/telemetry")
        assert headers.get("transfer-encoding") == "chunked"
        assert len(chunks) >= 20
        assert max(len(chunk) for chunk in chunks) < MAX_CHUNK_BYTES
        assert json.loads(b"".join(chunks)) == expected
        assert expected["rows"] == 60_000 and len(expected["events"]) == 60
    finally:
        server.stop()
