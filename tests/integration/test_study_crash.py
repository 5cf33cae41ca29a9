"""Crash safety: a server killed with SIGKILL during a running trial comes back with the
trial marked interrupted, its telemetry kept up to the last flush, and the participant's
session resumable."""

from __future__ import annotations

import time

from tests.support.server import InProcessServer, ServerProcess

# Interfaces for which Start needs neither a watch nor the remote (server/study/
# trial_runner.py), timed Start to Stop: what a crash or fault keeps does not depend on
# them, and the robot is never driven out of the course's start zone here.
NO_DEVICE_STUDY = {"interfaces": ["keyboard", "mouse"], "timing": "manual"}


def test_sigkill_during_a_trial_keeps_it_interrupted_with_telemetry_and_resumes(tmp_path):
    data_dir = tmp_path / "data"
    first = ServerProcess(data_dir).start()  # a process, to SIGKILL
    try:
        with first.client(admin=True) as api:
            study = api.post("/api/study/studies", json={"name": "Crash", **NO_DEVICE_STUDY}).json()
            participant = api.post(f"/api/study/studies/{study['id']}/participants",
                                   json={"consent": True}).json()
            sheet = api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()
            trial, following = sheet["trials"][0], sheet["trials"][1]
            started = api.post(f"/api/study/trials/{trial['id']}/start",
                               json={"rig": "sim"}).json()
            assert api.patch(f"/api/study/trials/{trial['id']}", json={"pins": 1}
                             ).status_code == 200
            # Wait for at least two flushes of telemetry (about one a second).
            deadline = time.monotonic() + 20
            flushed = 0
            while time.monotonic() < deadline and flushed < 60:
                flushed = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()["rows"]
                time.sleep(0.2)
            assert flushed >= 60
    finally:
        first.kill()

    second = InProcessServer(data_dir).start()  # the restart: the app is enough
    try:
        with second.client(admin=True) as api:
            after = api.get(f"/api/study/trials/{trial['id']}").json()
            assert after["state"] == "interrupted"
            assert "server stopped" in after["abort_reason"]
            assert after["counted"] is False
            assert after["pins"] == 1  # every committed change survived
            assert after["started_at"] == started["started_at"]
            telemetry = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()
            assert telemetry["rows"] >= flushed
            assert api.get("/api/study/rigs/sim/running").json()["trial"] is None

            # The session resumes: the same sitting, the next trial and a redo both run.
            sheet = api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()
            assert sheet["session"]["id"] == started["session_id"]
            resumed = api.post(f"/api/study/trials/{following['id']}/start",
                               json={"rig": "sim"}).json()
            assert resumed["state"] == "running"
            assert resumed["session_id"] == started["session_id"]
            api.post(f"/api/study/trials/{following['id']}/stop", json={})
            redo = api.post(f"/api/study/trials/{trial['id']}/redo").json()
            assert redo["attempt"] == 2 and redo["state"] == "planned"
    finally:
        second.stop()


def test_ctrl_c_during_a_trial_writes_its_telemetry_and_marks_it_interrupted(tmp_path):
    data_dir = tmp_path / "data"
    first = ServerProcess(data_dir).start()  # a process: Ctrl-C and its exit status
    try:
        with first.client(admin=True) as api:
            study = api.post("/api/study/studies", json={"name": "Stop", **NO_DEVICE_STUDY}).json()
            participant = api.post(f"/api/study/studies/{study['id']}/participants",
                                   json={"consent": True}).json()
            sheet = api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()
            trial = sheet["trials"][0]
            api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
            time.sleep(0.5)  # less than a flush interval: only the shutdown writes it
    finally:
        assert first.stop() == 0
    second = InProcessServer(data_dir).start()  # the restart: the app is enough
    try:
        with second.client(admin=True) as api:
            after = api.get(f"/api/study/trials/{trial['id']}").json()
            assert after["state"] == "interrupted"
            assert "shut down" in after["abort_reason"]
            assert api.get(f"/api/study/trials/{trial['id']}/telemetry").json()["rows"] > 5
    finally:
        second.stop()
