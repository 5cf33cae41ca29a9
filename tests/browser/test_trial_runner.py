"""The trial runner in real Chromium: a run sheet's Start on a rig with no course set up
and no remote in control is refused with the reason on the sheet (the trial stays
planned); with the Remote page holding control, Start puts the simulated robot on the
course's start pose, the remote drives it into the goal (the closed-loop pilot of
test_remote.py, on a straight slalom lane: the full slalom's weave is test_remote.py's,
and on a loaded machine its dead-man re-arms made this test about the pilot), the trial
ends by itself there, and the sheet and the stored trial show the course's time as the
counted one, shorter than Start to Stop.

No timed assertions: expect() auto-waits, and the pilot polls with generous deadlines."""

from __future__ import annotations

import json

import pytest
from playwright.sync_api import expect

from server.sim.course import BUILTIN_DIR, parse_course
from tests.browser.test_remote import DEAD_MAN_S, Keys, Pilot, open_remote, take_control
from tests.support.arcos_emulator import ArcosEmulator
from tests.support.pages import WAIT_MS, WAIT_S, open_console
from tests.support.server import ServerProcess

# A slalom lane of the lab's own: pins at the sides, the goal 2 m past the start zone.
LANE = {**json.loads((BUILTIN_DIR / "slalom.json").read_text()),
        "title": "Straight lane", "area": {"min": [0, 0], "max": [5.0, 3.3]},
        "goal": {"min": [3.0, 0.0], "max": [5.0, 3.3]}, "pins": [[2.0, 0.3], [2.0, 3.0]]}


@pytest.fixture(scope="module")
def bare_server(tmp_path_factory):
    """No --course: Start has to put the rig on the trial's course itself. A process of
    its own (the pilot polls it at 50 Hz while the browser drives)."""
    data_dir = tmp_path_factory.mktemp("runner") / "data"
    (data_dir / "courses").mkdir(parents=True)
    (data_dir / "courses" / "lane.json").write_text(json.dumps(LANE))
    process = ServerProcess(data_dir, extra_args=["--dead-man", str(DEAD_MAN_S)]).start()
    yield process
    process.stop()


def test_a_remote_trial_is_set_up_at_start_and_ends_itself_at_the_goal(
        browser, bare_server):
    server = bare_server
    assert server.rig()["course"] is None
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Runner lane", "interfaces": ["remote", "smartwatch"],
            "courses": ["lane"]}).json()
        assert study["timing"] == "course"
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        trials = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                         ).json()["trials"]
    first = trials[0]
    assert first["interface"] == "remote"  # P01 starts with the first interface

    sheet = open_console(browser, server)
    sheet.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    expect(sheet.locator("#sr-clock-rule")).to_contain_text("leaving the start zone")
    sheet.click("#sr-start")
    expect(sheet.locator("#sr-refusal")).to_contain_text(
        "the remote page does not hold control of rig sim")
    expect(sheet.locator("#sr-start")).to_be_enabled()
    with server.client(admin=True) as api:
        assert api.get(f"/api/study/trials/{first['id']}").json()["state"] == "planned"
    assert server.rig()["course"] is None  # nothing was set up either

    context, remote = open_remote(browser, server)
    try:
        take_control(remote)
        sheet.click("#sr-start")
        expect(sheet.locator("#sr-rec")).to_have_text("REC")
        expect(sheet.locator("#sr-refusal")).to_have_count(0)
        state = server.rig()
        start = parse_course(LANE, "lane").start()
        assert state["course"]["name"] == "lane"
        assert state["pose"] == {"x": start.x, "y": start.y, "theta": start.theta}
        expect(remote.locator("#rm-world")).to_have_attribute("data-course", "lane")

        keys = Keys(remote)
        pilot = Pilot(server)
        try:
            final = pilot.fly([(4.0, 1.65)], keys.steer, tolerance=0.1, timeout=120.0,
                              rearm=lambda: keys.rearm(server))
        finally:
            keys.release()
            pilot.close()
        assert final["course"]["finished"] is True, (final["course"], final["pose"])
    finally:
        context.close()

    # Finishing at the goal ended the trial: the sheet shows the saved result.
    expect(sheet.locator("#sr-result")).to_contain_text(f"Saved: trial {first['number']}",
                                                        timeout=WAIT_MS)
    expect(sheet.locator("#sr-result [data-role='travel']")).not_to_have_text("—")
    expect(sheet.locator("#sr-result")).to_contain_text("course clock")
    with server.client(admin=True) as api:
        done = api.get(f"/api/study/trials/{first['id']}").json()
    assert done["state"] == "completed" and done["timing"] == "course"
    assert done["travel_time_s"] == done["course_time_s"]
    assert 0 < done["course_time_s"] < done["manual_time_s"]
    assert done["pins"] == final["course"]["pins_touched"]
    assert done["total_time_s"] == pytest.approx(done["course_time_s"] + 5.0 * done["pins"])
    expect(sheet.locator("#sr-result [data-role='travel']")).to_have_text(
        f"{done['travel_time_s']:.2f} s")
    sheet.close()


def test_on_a_real_robot_start_waits_for_the_experimenter_to_confirm_the_start(
        browser, tmp_path):
    with ArcosEmulator("tcp", name="runner", subclass="p3at") as emu:
        server = ServerProcess(tmp_path / "data",
                               extra_args=["--robot", f"p2os:{emu.url}"]).start()
        try:
            server.wait_for(lambda s: s["driver"]["status"] == "connected", WAIT_S,
                            rig="robot")
            with server.client(admin=True) as api:
                study = api.post("/api/study/studies", json={
                    "name": "Runner real", "interfaces": ["keyboard", "mouse"],
                    "courses": ["slalom"], "timing": "manual"}).json()
                participant = api.post(f"/api/study/studies/{study['id']}/participants",
                                       json={"consent": True}).json()
            before = server.rig("robot")["pose"]
            sheet = open_console(browser, server)
            sheet.goto(f"{server.base_url}/console/#/study/{study['id']}"
                       f"/p/{participant['id']}")
            expect(sheet.locator("#sr-at-start-label")).to_contain_text(
                "The robot stands at the start of Slalom")
            expect(sheet.locator("#sr-start")).to_be_disabled()
            expect(sheet.locator("#sr-clock-rule")).to_contain_text("from Start to Stop")
            sheet.check("#sr-at-start")
            expect(sheet.locator("#sr-start")).to_be_enabled()
            sheet.click("#sr-start")
            expect(sheet.locator("#sr-rec")).to_have_text("REC")
            with server.client(admin=True) as api:
                course = api.get("/api/rigs/robot/course").json()
            assert course["course"]["name"] == "slalom"
            assert course["frame"]["origin"] == before  # zeroed where it stood, not moved
            sheet.click("#sr-stop")
            expect(sheet.locator("#sr-result")).to_contain_text("Start → Stop")
            sheet.close()
        finally:
            server.stop()
