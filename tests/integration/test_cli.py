"""The `wristpilot` command: HTTPS by default with its own certificate, what it prints,
a clean Ctrl-C, `db upgrade`, and the Tizen package. `serve` runs as a real process here
(TLS, Ctrl-C, exit status, the process's log format); the commands whose output and
files are tested run in this process."""

from __future__ import annotations

import asyncio
import json
import ssl
import zipfile

import httpx
from cryptography import x509
from websockets.asyncio.client import connect

from tests.support.server import ADMIN_TOKEN, FIRST_PAIRING_CODE, ServerProcess


def test_serve_defaults_to_https_with_a_self_signed_certificate(tmp_path):
    server = ServerProcess(tmp_path / "data", http=False)
    cert = tmp_path / "data" / "cert.pem"
    # Until the certificate exists nothing can verify against it: wait without verifying.
    original = server.client
    server.client = lambda admin=False, **kw: original(admin, verify=False, **kw)
    server.start()
    try:
        assert cert.exists() and (tmp_path / "data" / "key.pem").exists()
        # The certificate names 127.0.0.1: a client that trusts it verifies the server.
        with httpx.Client(verify=ssl.create_default_context(cafile=str(cert)),
                          base_url=server.base_url) as c:
            assert c.get("/api/health").status_code == 200
        names = x509.load_pem_x509_certificate(cert.read_bytes()).extensions \
            .get_extension_for_class(x509.SubjectAlternativeName).value
        assert "localhost" in names.get_values_for_type(x509.DNSName)
        # wss works too.

        async def hello() -> dict:
            context = ssl.create_default_context(cafile=str(cert))
            async with connect(f"{server.ws_url}/ws/watch", ssl=context) as ws:
                await ws.send(json.dumps({"type": "hello", "protocol": 1, "token": "x"}))
                return json.loads(await ws.recv())

        assert asyncio.run(hello())["code"] == "unauthorized"
    finally:
        code = server.stop()
    log = server.log()
    assert f"https://127.0.0.1:{server.port}/watch/" in log
    assert f"https://127.0.0.1:{server.port}/console/" in log
    assert f"admin token:  {ADMIN_TOKEN}" in log
    assert f"pairing code: {FIRST_PAIRING_CODE}" in log
    assert code == 0, log
    assert "Application shutdown complete" in log


def test_certificate_is_kept_across_restarts(tmp_path):
    data = tmp_path / "data"
    for _ in range(2):
        server = ServerProcess(data, http=False)
        original = server.client
        server.client = lambda admin=False, _o=original, **kw: _o(admin, verify=False, **kw)
        server.start()
        server.stop()
        if _ == 0:
            first = (data / "cert.pem").read_bytes()
    assert (data / "cert.pem").read_bytes() == first


def test_ctrl_c_stops_a_moving_robot_and_exits_cleanly(tmp_path):
    from tests.support.streams import drive_stream
    from tests.support.watch import WatchClient

    server = ServerProcess(tmp_path / "data").start()
    token = server.pair()
    samples, _ = drive_stream(hold=3.0)

    async def drive_then_interrupt() -> int:
        async with WatchClient(server.ws_url, token) as watch:
            streaming = asyncio.create_task(watch.stream(samples))
            await asyncio.sleep(4.0)
            assert (await asyncio.to_thread(server.rig))["v"] > 0.1
            code = await asyncio.to_thread(server.stop)
            streaming.cancel()
            return code

    try:
        code = asyncio.run(drive_then_interrupt())
    except Exception:
        code = server.stop()
    log = server.log()
    assert code == 0, log
    assert "Application shutdown complete" in log
    # The robot is stopped first, before the server waits for sockets or shuts down.
    stopped = log.index("rig sim: robot stopped for shutdown")
    assert stopped < log.index("Waiting for application shutdown")
    assert stopped < log.index("watch 1 disconnected")


def test_unknown_robot_is_a_clear_error(tmp_path, cli):
    result = cli("serve", "--robot", "tank", "--data-dir", str(tmp_path))
    assert result.returncode == 2
    assert "--robot 'tank'" in result.stderr


def test_db_upgrade_creates_the_database(tmp_path, cli):
    result = cli("db", "upgrade", "--data-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "wristpilot.db").exists()


def test_watch_package_writes_a_tizen_widget_with_the_server_url(tmp_path, cli):
    out = tmp_path / "wp.wgt"
    result = cli("watch-package", "--server-url", "https://192.0.2.10:8443/ignored", "--out",
                 str(out))
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(out) as wgt:
        names = set(wgt.namelist())
        assert {"config.xml", "index.html", "app.js", "config.js", "icon.png"} <= names
        assert "https://192.0.2.10:8443" in wgt.read("config.js").decode()
        config = wgt.read("config.xml").decode()
    assert 'tizen:profile name="wearable"' in config
    assert '<content src="index.html"' in config
    bad = cli("watch-package", "--server-url", "192.0.2.10")
    assert bad.returncode == 2 and "--server-url" in bad.stderr


def test_json_logs_are_one_object_per_line(tmp_path):
    server = ServerProcess(tmp_path / "data", extra_args=["--log-format", "json"]).start()
    try:
        with server.client() as c:
            c.get("/api/health")
    finally:
        server.stop()
    records = []
    for line in server.log().splitlines():
        if line.startswith("{"):
            records.append(json.loads(line))
    assert records, server.log()
    assert all({"ts", "level", "logger", "message"} <= set(r) for r in records)
    assert any(r["logger"].startswith("uvicorn") for r in records)
