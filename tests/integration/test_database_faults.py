"""The database locked during a running trial (another program holding SQLite's write
lock, as a backup tool might), the disk filling up (a real small filesystem filled to
ENOSPC), or the PostgreSQL server going down and coming back: requests that change the
study get 503 and change nothing, the robot keeps being controlled, and once the lock
goes, space is freed or the server is back, the telemetry that could not be written is
written, with no gap."""

from __future__ import annotations

import errno
import shutil
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import in_ci, started_postgres
from tests.support.postgres import PostgresCluster
from tests.support.server import InProcessServer, ServerProcess

# Interfaces for which Start needs neither a watch nor the remote (server/study/
# trial_runner.py), timed Start to Stop: what a crash or fault keeps does not depend on
# them, and the robot is never driven out of the course's start zone here.
NO_DEVICE_STUDY = {"interfaces": ["keyboard", "mouse"], "timing": "manual"}


def start_a_trial(api, study_name: str) -> dict:
    """A new study's first trial, started on the sim rig and running for 1.5 s."""
    study = api.post("/api/study/studies", json={"name": study_name, **NO_DEVICE_STUDY}).json()
    participant = api.post(f"/api/study/studies/{study['id']}/participants",
                           json={"consent": True}).json()
    trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                    ).json()["trials"][0]
    api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
    time.sleep(1.5)
    return trial


def stop_and_check_telemetry(api, trial: dict) -> None:
    """After the fault: the pins set since are kept, and the telemetry has no gap."""
    time.sleep(1.5)  # the next flush writes what was kept
    done = api.post(f"/api/study/trials/{trial['id']}/stop", json={}).json()
    assert done["state"] == "completed" and done["pins"] == 3
    data = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()
    t = data["data"]["t"]
    gaps = [b - a for a, b in zip(t, t[1:], strict=False)]
    assert data["rows"] >= 0.7 * 50 * done["travel_time_s"]
    assert max(gaps) < 0.5, max(gaps)  # sampled throughout, written later


def test_a_locked_database_mid_trial_loses_nothing(tmp_path, migrated_sqlite):
    server = InProcessServer(tmp_path / "data", template=migrated_sqlite).start()
    try:
        with server.client(admin=True) as api:
            trial = start_a_trial(api, "Locked")
            locker = sqlite3.connect(tmp_path / "data" / "wristpilot.db", timeout=10)
            locker.execute("BEGIN EXCLUSIVE")
            try:
                refused = api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3},
                                    timeout=30)
                assert refused.status_code == 503, refused.text
                assert "nothing was changed" in refused.json()["detail"]
                assert server.rig()["driver"]["status"] == "connected"  # the loop runs on
                time.sleep(1.0)
            finally:
                locker.rollback()
                locker.close()
            assert api.get(f"/api/study/trials/{trial['id']}").json()["pins"] == 0
            assert api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3}
                             ).status_code == 200
            stop_and_check_telemetry(api, trial)
        assert "Traceback" not in server.log()
    finally:
        server.stop()


@pytest.fixture
def small_disk(tmp_path) -> Iterator[Path]:
    """A real 16 MiB filesystem (tmpfs) for the data directory, so that it can be filled
    to ENOSPC. Mounting needs root, which CI has."""
    mount_point = tmp_path / "small-disk"
    mount_point.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs",
                              str(mount_point)], capture_output=True, text=True)
    if mounted.returncode != 0:
        problem = f"cannot mount a tmpfs ({mounted.stderr.strip() or 'not root?'})"
        if in_ci():
            pytest.fail(f"the disk-full test needs a small filesystem in CI: {problem}",
                        pytrace=False)
        pytest.skip(f"disk-full test skipped: {problem}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], check=False)


def fill_disk(directory: Path) -> Path:
    """Write a file until the filesystem has no byte left."""
    filler = directory / "filler"
    with filler.open("wb", buffering=0) as out:
        for block in (1 << 20, 1 << 12, 1):
            while True:
                try:
                    out.write(b"\0" * block)
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC, exc
                    break
    assert shutil.disk_usage(directory).free < 4096
    return filler


def test_a_full_disk_mid_trial_loses_nothing(tmp_path, small_disk, migrated_sqlite):
    data_dir = small_disk / "data"
    server = InProcessServer(data_dir, template=migrated_sqlite, log_dir=tmp_path).start()
    try:
        with server.client(admin=True) as api:
            trial = start_a_trial(api, "Full disk")
            filler = fill_disk(small_disk)
            try:
                refused = api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3})
                assert refused.status_code == 503, refused.text
                assert "full" in refused.json()["detail"]
                assert "nothing was changed" in refused.json()["detail"]
                assert server.rig()["driver"]["status"] == "connected"  # the loop runs on
                time.sleep(2.5)  # flushes fail and keep their rows
                assert api.get(f"/api/study/trials/{trial['id']}").json()["pins"] == 0
            finally:
                filler.unlink()
            assert api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3}
                             ).status_code == 200
            stop_and_check_telemetry(api, trial)
        log = server.log()
        assert "telemetry not written yet" in log and "full" in log
        assert "Traceback" not in log
    finally:
        server.stop()
    # The database is whole after a full disk: SQLite's own check, on the file.
    with sqlite3.connect(data_dir / "wristpilot.db") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


@pytest.fixture
def own_postgres() -> Iterator[PostgresCluster]:
    """A PostgreSQL server of the test's own, which it may halt."""
    cluster = started_postgres()
    try:
        yield cluster
    finally:
        cluster.stop()


def test_postgresql_going_down_mid_trial_loses_nothing(tmp_path, own_postgres):
    """The database server crashes (or is restarted) during a trial: while it is down,
    requests that change the study get 503 and the robot keeps being controlled; once
    it is back, the server reconnects by itself and writes the telemetry it kept."""
    url = own_postgres.create_database("study")
    # A process: in process, the ticks' telemetry showed a 0.77 s gap once under the full
    # parallel run while the database reconnected; the gap check is the point here.
    server = ServerProcess(tmp_path / "data", extra_args=["--database-url", url]).start()
    try:
        with server.client(admin=True) as api:
            trial = start_a_trial(api, "Database down")
            own_postgres.halt()
            try:
                refused = api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3})
                assert refused.status_code == 503, refused.text
                assert "nothing was changed" in refused.json()["detail"]
                assert refused.headers["retry-after"] == "2"
                assert server.rig()["driver"]["status"] == "connected"  # the loop runs on
                time.sleep(2.5)  # flushes fail and keep their rows
                assert api.get(f"/api/study/trials/{trial['id']}").status_code == 503
            finally:
                own_postgres.resume()
            assert api.get(f"/api/study/trials/{trial['id']}").json()["pins"] == 0
            assert api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 3}
                             ).status_code == 200
            stop_and_check_telemetry(api, trial)
        log = server.log()
        assert "telemetry not written yet" in log
        assert "Traceback" not in log
    finally:
        server.stop()
