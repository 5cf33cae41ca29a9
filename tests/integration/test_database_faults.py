"""The database locked during a running trial (another program holding SQLite's write
lock, as a backup tool might): requests that change the study get 503 and change
nothing, the robot keeps being controlled, and once the lock goes the telemetry that
could not be written is written, with no gap."""

from __future__ import annotations

import sqlite3
import time

from tests.support.server import ServerProcess


def test_a_locked_database_mid_trial_loses_nothing(tmp_path):
    server = ServerProcess(tmp_path / "data").start()
    try:
        with server.client(admin=True) as api:
            study = api.post("/api/study/studies", json={"name": "Locked"}).json()
            participant = api.post(f"/api/study/studies/{study['id']}/participants",
                                   json={"consent": True}).json()
            trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                            ).json()["trials"][0]
            api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
            time.sleep(1.5)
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
            time.sleep(1.5)  # the next flush writes what was kept
            done = api.post(f"/api/study/trials/{trial['id']}/stop", json={}).json()
            assert done["state"] == "completed" and done["pins"] == 3
            data = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()
            t = data["data"]["t"]
            gaps = [b - a for a, b in zip(t, t[1:], strict=False)]
            assert data["rows"] >= 0.7 * 50 * done["travel_time_s"]
            assert max(gaps) < 0.5, max(gaps)  # sampled throughout, written later
        assert "Traceback" not in server.log()
    finally:
        server.stop()
