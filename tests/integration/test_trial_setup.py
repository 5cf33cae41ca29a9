"""The trial runner at Start, against a real server on a real port: the sim robot is put
on the trial's course at its start pose, Autonomous, with the participant's wrist;
a start the rig cannot run (busy, moving, faulted, no watch for a smartwatch trial, no
remote for a remote trial, a real robot not confirmed at the start) is a 409 naming
why, and the trial stays planned. The study's timing rule picks the clock that counts
(`course`: left the start zone to the goal; `manual`: Start to Stop); both are kept."""

from __future__ import annotations

import asyncio
import json
import math
import time
from datetime import datetime

import pytest

from server.sim.course import BUILTIN_DIR, load_courses
from tests.integration.test_remote_control import Console
from tests.support.arcos_emulator import ArcosEmulator
from tests.support.server import InProcessServer, free_port
from tests.support.streams import drive_stream, rest_stream
from tests.support.watch import WatchClient, arm_at_rest

COURSES = load_courses()
# A straight lane (pins at the sides) whose goal a straight drive reaches.
LANE = {**json.loads((BUILTIN_DIR / "slalom.json").read_text()),
        "title": "Straight lane", "area": {"min": [0, 0], "max": [5.0, 3.3]},
        "goal": {"min": [3.0, 0.0], "max": [5.0, 3.3]}, "pins": [[2.0, 0.3], [2.0, 3.0]]}


@pytest.fixture
def server(tmp_path, migrated_sqlite):
    data_dir = tmp_path / "data"
    (data_dir / "courses").mkdir(parents=True)
    (data_dir / "courses" / "lane.json").write_text(json.dumps(LANE))
    running = InProcessServer(data_dir, template=migrated_sqlite).start()
    yield running
    running.stop()


def new_participant(api, courses: list[str], interfaces: list[str] | None = None,
                    timing: str | None = None, hand: str | None = None) -> list[dict]:
    """A new study's consenting participant; their run sheet's trials."""
    study = api.post("/api/study/studies", json={
        "name": f"Setup {time.monotonic_ns()}", "courses": courses,
        "interfaces": interfaces or ["smartwatch", "remote"]})
    assert study.status_code == 201, study.text
    if timing is not None:
        changed = api.put(f"/api/study/studies/{study.json()['id']}/timing",
                          json={"timing": timing})
        assert changed.status_code == 200 and changed.json()["timing"] == timing
    participant = api.post(f"/api/study/studies/{study.json()['id']}/participants",
                           json={"consent": True}).json()
    if hand is not None:
        assert api.put(f"/api/study/participants/{participant['id']}/hand",
                       json={"hand": hand}).status_code == 200
    return api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()["trials"]


def trial_of(trials: list[dict], interface: str, course: str | None = None) -> dict:
    return next(t for t in trials if t["interface"] == interface
                and (course is None or t["course"] == course))


def start(api, trial: dict, rig: str = "sim", **body):
    return api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": rig, **body})


def assert_refused(api, response, trial: dict, *words: str) -> None:
    """A 409 whose detail says why, and nothing recorded: the trial is still planned."""
    assert response.status_code == 409, response.text
    detail = response.json()["detail"]
    for word in words:
        assert word in detail, detail
    again = api.get(f"/api/study/trials/{trial['id']}").json()
    assert again["state"] == "planned" and again["started_at"] is None, again


def start_pose(course: str) -> dict:
    pose = COURSES[course].start()
    return {"x": pose.x, "y": pose.y, "theta": pose.theta}


def wait_for(fetch, predicate, timeout: float):
    deadline = time.monotonic() + timeout
    value = fetch()
    while time.monotonic() < deadline and not predicate(value):
        time.sleep(0.05)
        value = fetch()
    return value


def test_start_puts_the_sim_robot_at_the_trial_course_start_autonomous(server):
    token = server.pair()
    with server.client(admin=True) as api:
        # The rig stands on another course, in Teleoperated with the watch armed.
        assert api.put("/api/rigs/sim/course", json={"course": "slalom"}).status_code == 200
        trials = new_participant(api, ["targets"], hand="left")
        trial = trial_of(trials, "smartwatch")
        assert_refused(api, start(api, trial), trial, "no watch is connected", "sim")

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token, hand="left") as watch:
                await arm_at_rest(watch, server)
                assert (await asyncio.to_thread(server.rig))["mode"] == "teleoperated"
                started = await asyncio.to_thread(start, api, trial)
                assert started.status_code == 200, started.text
                assert started.json()["state"] == "running"
                assert started.json()["setup"]["at_start"] == "placed"
                assert started.json()["setup"]["hand"] == "left"
                state = await asyncio.to_thread(server.rig)
                assert state["course"]["name"] == "targets"
                assert state["course"]["targets_left"] == len(COURSES["targets"].pins)
                assert state["pose"] == start_pose("targets")
                assert state["mode"] == "autonomous"
                assert state["templates"]["participant"] == started.json()["participant"]
                assert state["watch"]["hand"] == "left"
                assert api.post(f"/api/study/trials/{trial['id']}/abort",
                                json={"reason": "set-up test"}).status_code == 200

        asyncio.run(scenario())


def test_a_watch_on_the_other_wrist_than_the_participant_s_is_refused(server):
    token = server.pair()
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["slalom"], hand="left"), "smartwatch")

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token, hand="right"):
                refused = await asyncio.to_thread(start, api, trial)
                assert_refused(api, refused, trial, "left wrist", "says right")

        asyncio.run(scenario())


def test_a_remote_trial_needs_the_remote_page_holding_control(server):
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["building"]), "remote")
        assert_refused(api, start(api, trial), trial, "remote page does not hold control")

        async def scenario() -> None:
            async with Console(server) as console:
                await console.send({"type": "remote_claim"})
                assert (await console.reply("remote"))["claimed"] is True
                started = await asyncio.to_thread(start, api, trial)
                assert started.status_code == 200, started.text
                state = await asyncio.to_thread(server.rig)
                assert state["course"]["name"] == "building"
                assert state["pose"] == start_pose("building")
                # The remote keeps the rig: it drives this trial.
                assert state["input"] == "remote" and state["mode"] == "teleoperated"

        asyncio.run(scenario())


def test_a_start_on_a_busy_rig_is_refused(server):
    with server.client(admin=True) as api:
        first = trial_of(new_participant(api, ["slalom"]), "remote")
        other = trial_of(new_participant(api, ["slalom"]), "remote")

        async def scenario() -> None:
            async with Console(server) as console:
                await console.send({"type": "remote_claim"})
                await console.reply("remote")
                assert (await asyncio.to_thread(start, api, first)).status_code == 200
                busy = await asyncio.to_thread(start, api, other)
                assert_refused(api, busy, other, f"trial {first['id']} is running")

        asyncio.run(scenario())


def test_a_start_while_the_robot_moves_is_refused(server):
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(20.0), hold=3.0)
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["slalom"]), "smartwatch")
        answers = []

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token) as watch:
                def look(sent: int) -> None:
                    if not answers and server.rig()["v"] > 0.1:
                        answers.append(start(api, trial))

                await watch.stream(samples, poll=look)

        asyncio.run(scenario())
        assert answers, "the robot never drove"
        assert_refused(api, answers[0], trial, "the robot is moving")


def test_a_start_on_a_faulted_robot_is_refused_with_the_reason(tmp_path, migrated_sqlite):
    port = free_port()  # nothing listens there: the driver cannot reach the robot
    server = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                             robots=(f"p2os:socket://127.0.0.1:{port}",)).start()
    try:
        with server.client(admin=True) as api:
            trial = trial_of(new_participant(api, ["slalom"], ["keyboard", "mouse"]),
                             "keyboard")
            refused = start(api, trial, rig="robot", at_start_confirmed=True)
            assert_refused(api, refused, trial, "rig robot: the robot cannot run the trial")
    finally:
        server.stop()


def test_a_real_robot_starts_only_once_the_experimenter_confirms_it_is_at_the_start(
        tmp_path, migrated_sqlite):
    with ArcosEmulator("tcp", name="setup", subclass="p3at") as emu:
        server = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                                 robots=(f"p2os:{emu.url}",)).start()
        try:
            server.wait_for(lambda s: s["driver"]["status"] == "connected", 15.0,
                            rig="robot")
            with server.client(admin=True) as api:
                trial = trial_of(new_participant(api, ["slalom"], ["keyboard", "mouse"],
                                                 timing="manual"), "keyboard")
                refused = start(api, trial, rig="robot")
                assert_refused(api, refused, trial, "place it at the start", "confirm")
                before = server.rig("robot")["pose"]
                started = start(api, trial, rig="robot", at_start_confirmed=True)
                assert started.status_code == 200, started.text
                assert started.json()["setup"]["at_start"] == "confirmed"
                course = api.get("/api/rigs/robot/course").json()
                assert course["course"]["name"] == "slalom" and course["scoring"] == "manual"
                # Not moved: the course frame is zeroed where the robot stands.
                assert server.rig("robot")["pose"] == before
                assert course["frame"]["origin"] == before
                stopped = api.post(f"/api/study/trials/{trial['id']}/stop", json={}).json()
                assert stopped["timing"] == "manual" and stopped["course_time_s"] is None
                assert stopped["travel_time_s"] == stopped["manual_time_s"] > 0
        finally:
            server.stop()


def test_a_manual_study_counts_start_to_stop_and_keeps_the_course_time(server):
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=1.5)
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["slalom"], timing="manual"), "smartwatch")

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token) as watch:
                assert (await asyncio.to_thread(start, api, trial)).status_code == 200
                await watch.stream(samples)  # Circle, hold, out of the start zone
                await watch.stream(rest_stream(0.5))

        asyncio.run(scenario())
        wait_for(server.rig, lambda s: s["v"] == 0.0, 5.0)
        stopped = api.post(f"/api/study/trials/{trial['id']}/stop", json={})
        assert stopped.status_code == 200, stopped.text
        done = stopped.json()
        span = (datetime.fromisoformat(done["ended_at"])
                - datetime.fromisoformat(done["started_at"])).total_seconds()
        assert done["timing"] == "manual"
        assert done["travel_time_s"] == done["manual_time_s"]
        assert done["manual_time_s"] == pytest.approx(span, abs=0.01)
        # The course's clock ran too, from leaving the start zone: shorter.
        assert 0 < done["course_time_s"] < done["manual_time_s"] - 1.0
        assert api.get(f"/api/study/trials/{trial['id']}").json()["state"] == "completed"


def test_a_course_study_counts_the_course_time_which_stops_with_the_trial(server):
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=4.0)
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["slalom"]), "smartwatch")
        stops = []

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token) as watch:
                assert (await asyncio.to_thread(start, api, trial)).status_code == 200
                # Before the robot leaves the start zone there is no course time.
                early = await asyncio.to_thread(
                    api.post, f"/api/study/trials/{trial['id']}/stop", json={})
                assert early.status_code == 409, early.text
                assert "has not left the start zone" in early.json()["detail"]

                def look(sent: int) -> None:
                    state = server.rig()
                    if not stops and state["course"]["timer"]["running"] and state["v"] > 0.1:
                        stops.append(api.post(f"/api/study/trials/{trial['id']}/stop",
                                              json={}))

                await watch.stream(samples, poll=look)  # drives on after the Stop

        asyncio.run(scenario())
        assert stops, "the robot never left the start zone"
        assert stops[0].status_code == 200, stops[0].text
        done = stops[0].json()
        assert done["timing"] == "course" and done["travel_time_s"] == done["course_time_s"]
        # The Circle and the neutral hold in the start zone are not counted.
        assert 0 < done["course_time_s"] < done["manual_time_s"] - 1.0
        assert done["total_time_s"] == pytest.approx(done["travel_time_s"]
                                                     + 5.0 * done["pins"])
        # The robot drove on after the Stop; the course's timer did not.
        wait_for(server.rig, lambda s: s["v"] == 0.0, 5.0)
        timer = server.rig()["course"]["timer"]
        assert timer["running"] is False
        assert timer["elapsed_s"] == pytest.approx(done["course_time_s"], abs=1e-3)


def test_a_course_trial_driven_to_the_goal_ends_itself_with_both_times(server):
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(45.0), hold=5.0)
    with server.client(admin=True) as api:
        trial = trial_of(new_participant(api, ["lane"]), "smartwatch")

        async def scenario() -> None:
            async with WatchClient(server.ws_url, token) as watch:
                assert (await asyncio.to_thread(start, api, trial)).status_code == 200
                await watch.stream(samples)

        asyncio.run(scenario())
        done = wait_for(lambda: api.get(f"/api/study/trials/{trial['id']}").json(),
                        lambda t: t["state"] != "running", 20.0)
        assert done["state"] == "completed", done
        assert done["timing"] == "course" and done["travel_time_s"] == done["course_time_s"]
        assert 2.0 / 0.7 <= done["course_time_s"] < done["manual_time_s"] - 1.0
