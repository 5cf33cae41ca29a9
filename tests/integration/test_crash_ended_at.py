"""After a real kill -9 during a trial, the restarted server marks the trial interrupted
with `ended_at` at its last recorded telemetry: when it last ran, not when the server
came back."""

from __future__ import annotations

import asyncio
import time
from datetime import UTC, datetime

from tests.support.server import InProcessServer, ServerProcess
from tests.support.watch import WatchClient


def test_an_interrupted_trial_ends_at_its_last_telemetry_not_at_the_restart(tmp_path):
    data_dir = tmp_path / "data"
    first = ServerProcess(data_dir).start(timeout=120)  # a process, to kill -9
    try:
        with first.client(admin=True) as api:
            study = api.post("/api/study/studies", json={"name": "Killed"}).json()
            participant = api.post(f"/api/study/studies/{study['id']}/participants",
                                   json={"consent": True}).json()
            trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                            ).json()["trials"][0]
            token = first.pair()

            async def start_with_the_watch_on() -> dict:
                async with WatchClient(first.ws_url, token):
                    response = await asyncio.to_thread(
                        api.post, f"/api/study/trials/{trial['id']}/start",
                        json={"rig": "sim"})
                assert response.status_code == 200, response.text
                return response.json()

            started = asyncio.run(start_with_the_watch_on())
            deadline = time.monotonic() + 60
            rows = 0
            while time.monotonic() < deadline and rows < 60:  # two flushes or more
                rows = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()["rows"]
                time.sleep(0.2)
            assert rows >= 60
    finally:
        first.kill()
    killed_at = datetime.now(UTC)

    # The restart needs no process of its own: the app over the same data directory.
    second = InProcessServer(data_dir).start(timeout=120)
    try:
        with second.client(admin=True) as api:
            after = api.get(f"/api/study/trials/{trial['id']}").json()
            telemetry = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()
        assert after["state"] == "interrupted"
        begun = datetime.fromisoformat(started["started_at"])
        ended = datetime.fromisoformat(after["ended_at"])
        last = max([telemetry["data"]["t"][-1], *(e["t"] for e in telemetry["events"])])
        assert ended <= killed_at
        assert abs((ended - begun).total_seconds() - last) < 0.01
    finally:
        second.stop()
