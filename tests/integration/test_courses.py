"""Courses over a real server started with `--course slalom`: the catalogue, the course in
the rig's state, switching courses between trials, and a study trial on the simulated
rig scored by the course itself (pins as they are touched, the travel time at the goal)
while a watch stream drives the robot."""

from __future__ import annotations

import asyncio
import json
import math
import time
from datetime import datetime

import pytest

from server.sim.course import BUILTIN_DIR
from tests.support.server import ServerProcess
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient

# A lab's own course beside the built-in ones: a short slalom lane with its pins at the
# sides, so that a straight drive reaches the goal.
LANE = {**json.loads((BUILTIN_DIR / "slalom.json").read_text()),
        "title": "Straight lane", "area": {"min": [0, 0], "max": [5.0, 3.3]},
        "goal": {"min": [3.0, 0.0], "max": [5.0, 3.3]}, "pins": [[2.0, 0.3], [2.0, 3.0]]}


@pytest.fixture(scope="module")
def slalom_server(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("courses") / "data"
    (data_dir / "courses").mkdir(parents=True)
    (data_dir / "courses" / "lane.json").write_text(json.dumps(LANE))
    # A process: in process (the app sharing the test's interpreter) the drive into the
    # first pin fell short once under the full parallel run; the module shares it anyway.
    process = ServerProcess(data_dir, extra_args=["--course", "slalom"]).start()
    yield process
    process.stop()


def planned_trial(api, course: str) -> dict:
    """A planned trial on `course` of a new study's new participant (with consent)."""
    study = api.post("/api/study/studies", json={"name": f"Courses {time.monotonic()}",
                                                 "courses": [course]})
    assert study.status_code == 201, study.text
    participant = api.post(f"/api/study/studies/{study.json()['id']}/participants",
                           json={"consent": True}).json()
    trials = api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()["trials"]
    return trials[0]


def wait_for(fetch, predicate, timeout: float):
    """Poll fetch() until predicate holds; the last value otherwise (generous deadlines,
    no timing asserted)."""
    deadline = time.monotonic() + timeout
    value = fetch()
    while time.monotonic() < deadline and not predicate(value):
        time.sleep(0.1)
        value = fetch()
    return value


def drive(server: ServerProcess, roll_deg: float, hold: float, on_connected=None) -> None:
    """Pair a watch, Circle into Teleoperated, roll forward and hold it. on_connected()
    runs once the watch is on, before it streams (a smartwatch trial starts only with
    its watch connected)."""
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(roll_deg), hold=hold)

    async def scenario() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            if on_connected is not None:
                await asyncio.to_thread(on_connected)
            await watch.stream(samples)

    asyncio.run(scenario())


def test_courses_are_listed_and_the_rig_shows_its_course(slalom_server):
    with slalom_server.client() as anonymous:
        assert anonymous.get("/api/courses").status_code == 401
    with slalom_server.client(admin=True) as api:
        courses = {c["name"]: c for c in api.get("/api/courses").json()["courses"]}
        assert sorted(courses) == ["building", "lane", "slalom", "targets"]
        assert courses["lane"]["source"] == "lab" and courses["slalom"]["source"] == "builtin"
        slalom = courses["slalom"]
        assert slalom["area"] == {"min": [0.0, 0.0], "max": [9.0, 3.3]}
        assert len(slalom["pins"]) == 7 and slalom["goal"] is not None
        assert len(courses["building"]["walls"]) >= 4 and courses["building"]["gates"]

        state = slalom_server.rig()
        assert state["course"] == {"name": "slalom", "kind": "slalom", "scoring": "auto",
                                   "pins_touched": 0, "targets_left": None,
                                   "gates_passed": 0,
                                   "timer": {"running": False, "elapsed_s": 0.0},
                                   "finished": False}
        assert state["pose"] == {"x": 0.5, "y": 1.65, "theta": 0.0}  # the start pose
        detail = api.get("/api/rigs/sim/course").json()
        assert detail["course"]["name"] == "slalom" and detail["scoring"] == "auto"
        assert detail["robot"] == {"length": 0.508, "width": 0.497}
        assert detail["state"]["touched_pins"] == [] and detail["state"]["finished"] is False

        unknown = api.put("/api/rigs/sim/course", json={"course": "maze"})
        assert unknown.status_code == 422
        assert "available: building, lane, slalom, targets" in unknown.json()["detail"]
        switched = api.put("/api/rigs/sim/course", json={"course": "targets"}).json()
        assert switched["course"]["name"] == "targets" and switched["robot_reset"] is True
        assert slalom_server.rig()["pose"] == {"x": 0.6, "y": 1.65, "theta": 0.0}
        assert slalom_server.rig()["course"]["targets_left"] == 7
        none = api.put("/api/rigs/sim/course", json={"course": None}).json()
        assert none["course"] is None and slalom_server.rig()["course"] is None


def test_pins_touched_go_into_the_running_trial_and_the_course_is_locked(slalom_server):
    with slalom_server.client(admin=True) as api:
        assert api.put("/api/rigs/sim/course", json={"course": "slalom"}).status_code == 200
        trial = planned_trial(api, "slalom")

        def start_and_try_to_switch() -> None:
            started = api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
            assert started.status_code == 200, started.text
            locked = api.put("/api/rigs/sim/course", json={"course": "targets"})
            assert locked.status_code == 409 and "running" in locked.json()["detail"]

        # Straight ahead from the start pose: out of the start zone, into the first pin.
        drive(slalom_server, roll_deg=30.0, hold=2.5, on_connected=start_and_try_to_switch)

        def get_trial() -> dict:
            return api.get(f"/api/study/trials/{trial['id']}").json()

        touched = wait_for(get_trial, lambda t: t["pins"] == 1, 10.0)
        assert touched["pins"] == 1 and touched["state"] == "running"
        course = api.get("/api/rigs/sim/course").json()["state"]
        assert course["touched_pins"] == [0]
        assert course["timer"]["running"] is True and course["finished"] is False
        pose = slalom_server.rig()["pose"]
        assert pose["x"] == pytest.approx(1.5 - 0.05 - 0.254, abs=0.02)  # stopped at it

        stopped = api.post(f"/api/study/trials/{trial['id']}/stop", json={}).json()
        assert stopped["state"] == "completed" and stopped["pins"] == 1
        assert stopped["penalty_s"] == 5.0

        # Between trials the course can change; the robot, now still, goes to its start.
        wait_for(slalom_server.rig, lambda s: s["v"] == 0.0, 5.0)
        switched = api.put("/api/rigs/sim/course", json={"course": "slalom"})
        assert switched.status_code == 200 and switched.json()["robot_reset"] is True
        assert switched.json()["state"]["touched_pins"] == []
        assert slalom_server.rig()["pose"] == {"x": 0.5, "y": 1.65, "theta": 0.0}


def test_a_trial_driven_into_the_goal_ends_by_itself_with_the_course_time(slalom_server):
    server = slalom_server
    with server.client(admin=True) as api:
        wait_for(server.rig, lambda s: s["v"] == 0.0, 5.0)
        assert api.put("/api/rigs/sim/course", json={"course": "lane"}).status_code == 200
        trial = planned_trial(api, "lane")

        def start() -> None:
            assert api.post(f"/api/study/trials/{trial['id']}/start",
                            json={"rig": "sim"}).status_code == 200

        drive(server, roll_deg=45.0, hold=5.0, on_connected=start)

        done = wait_for(lambda: api.get(f"/api/study/trials/{trial['id']}").json(),
                        lambda t: t["state"] != "running", 20.0)
        assert done["state"] == "completed", (done, server.rig())
        assert done["pins"] == 0 and done["penalty_s"] == 0.0
        travel = done["travel_time_s"]
        # The course's timer ran from leaving the start zone (x = 1.0) to the goal
        # (x = 3.0): 2 m, shorter than the trial's wall-clock span, which began with the
        # robot waiting in the zone for the Circle.
        span = (datetime.fromisoformat(done["ended_at"])
                - datetime.fromisoformat(done["started_at"])).total_seconds()
        assert 2.0 / 0.7 <= travel < span - 1.0, (travel, span)
        assert done["total_time_s"] == pytest.approx(travel)
        summary = server.rig()["course"]
        assert summary["name"] == "lane" and summary["finished"] is True
        assert summary["timer"]["running"] is False
        assert summary["timer"]["elapsed_s"] == pytest.approx(travel, abs=1e-3)
        assert api.get("/api/study/rigs/sim/running").json()["trial"] is None


def test_the_course_cannot_be_switched_under_a_moving_robot(slalom_server):
    """Walls laid across a moving robot would not hold it: the switch waits for it."""
    with slalom_server.client(admin=True) as api:
        wait_for(slalom_server.rig, lambda s: s["v"] == 0.0, 5.0)
        assert api.put("/api/rigs/sim/course", json={"course": "slalom"}).status_code == 200
    token = slalom_server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(20.0), hold=3.0)
    answers = []

    def switch():
        with slalom_server.client(admin=True) as api:
            return api.put("/api/rigs/sim/course", json={"course": "building"})

    async def scenario() -> None:
        async with WatchClient(slalom_server.ws_url, token) as watch:
            def look(sent: int) -> None:
                state = slalom_server.rig()
                if not answers and state["v"] > 0.1:
                    answers.append((state, switch()))

            await watch.stream(samples, poll=look)

    asyncio.run(scenario())
    assert answers, "the robot never drove"
    state, answer = answers[0]
    assert answer.status_code == 409 and "is moving" in answer.json()["detail"]
    assert slalom_server.rig()["course"]["name"] == "slalom"
