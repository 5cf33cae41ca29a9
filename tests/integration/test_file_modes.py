"""Private files: a real server's data directory is 0700 and its database (with its WAL
files) and TLS key 0600, whatever the umask; they are created so, never open to others
even for a moment; an older data directory made with looser modes is closed up."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from server.api.tls import ensure_self_signed
from server.db.engine import default_url, make_engine, upgrade
from tests.support.server import ServerProcess


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_a_served_data_directory_is_private(tmp_path):
    data_dir = tmp_path / "data"
    server = ServerProcess(data_dir, http=False)
    original = server.client
    server.client = lambda admin=False, **kw: original(admin, verify=False, **kw)
    server.start(timeout=120)
    try:
        with server.client(admin=True) as c:
            assert c.post("/api/study/studies", json={"name": "Private"}).status_code == 201
        assert mode(data_dir) == 0o700
        assert mode(data_dir / "wristpilot.db") == 0o600
        assert mode(data_dir / "key.pem") == 0o600
        wal = data_dir / "wristpilot.db-wal"
        if wal.exists():
            assert mode(wal) & 0o077 == 0
    finally:
        server.stop()


def test_files_are_created_private_under_a_permissive_umask(tmp_path, monkeypatch):
    # Created private, not made so afterwards: with chmod doing nothing, a file created
    # with the defaults would stay open to everyone.
    monkeypatch.setattr(Path, "chmod", lambda self, mode: None)
    old = os.umask(0o000)  # every file would be world-writable if made with defaults
    try:
        data_dir = tmp_path / "fresh"
        url = default_url(data_dir)
        assert mode(data_dir) == 0o700
        upgrade(url)
        assert mode(data_dir / "wristpilot.db") == 0o600
        make_engine(url).dispose()
        ensure_self_signed(data_dir, "127.0.0.1")
        assert mode(data_dir / "key.pem") == 0o600
        assert not list(data_dir.glob(".key.pem*")), "no partial key left behind"
    finally:
        os.umask(old)


def test_an_older_data_directory_is_closed_up(tmp_path):
    data_dir = tmp_path / "old"
    data_dir.mkdir(mode=0o755)
    data_dir.chmod(0o755)
    database = data_dir / "wristpilot.db"
    database.touch()
    database.chmod(0o644)
    upgrade(default_url(data_dir))
    assert mode(data_dir) == 0o700
    assert mode(database) == 0o600
