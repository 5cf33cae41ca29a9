"""The Live page during study trials, in real Chromium: a REC badge naming the trial while
one runs on the rig, gone when it stops; and at the next trial's Start (the runner puts
the simulated robot back on the course's start) the robot's trail drawn so far is
cleared, so the view shows only this trial's path. The next trial is the first one's
redo, on the same course (another course would clear the view anyway). The robot is
driven in between by the Remote page's keyboard, as an experimenter would."""

from __future__ import annotations

from playwright.sync_api import expect

from tests.browser.test_remote import open_remote, take_control
from tests.support.pages import WAIT_MS, WAIT_S, open_console


def stopped(state: dict) -> bool:
    return state["v"] == 0.0 and state["omega"] == 0.0


def trail_points(page) -> int:
    return int(page.get_attribute("#world", "data-trail-points") or 0)


def test_rec_shows_while_a_trial_runs_and_its_start_clears_the_old_trail(browser, server):
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Live REC", "interfaces": ["keyboard", "mouse"],
            "courses": ["slalom"], "timing": "manual"}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        trials = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                         ).json()["trials"]
    first = trials[0]

    live = open_console(browser, server)  # the Live page
    rec = live.locator("#live-rec")
    expect(rec).to_be_hidden()
    context, remote = open_remote(browser, server)
    try:
        with server.client(admin=True) as api:
            started = api.post(f"/api/study/trials/{first['id']}/start", json={"rig": "sim"})
        assert started.status_code == 200, started.text
        take_control(remote)  # after Start, which leaves a keyboard trial's rig Autonomous
        expect(rec).to_be_visible()
        expect(rec).to_contain_text(f"REC · trial {first['number']} · {participant['code']}")
        start_x = server.rig()["pose"]["x"]

        # Driven a little way down the course (short of the first pin): the Live page
        # draws the path.
        remote.keyboard.down("ArrowUp")
        try:
            moved = server.wait_for(lambda s: s["pose"]["x"] > start_x + 0.1, WAIT_S)
        finally:
            remote.keyboard.up("ArrowUp")
        assert moved["pose"]["x"] > start_x + 0.1, moved["pose"]
        assert server.wait_for(stopped, WAIT_S)["v"] == 0.0
        live.wait_for_function(
            "() => Number(document.querySelector('#world').dataset.trailPoints) >= 5",
            polling=100, timeout=WAIT_MS)  # not per frame: the page is in the background

        with server.client(admin=True) as api:
            ended = api.post(f"/api/study/trials/{first['id']}/stop", json={})
        assert ended.status_code == 200, ended.text
        expect(rec).to_be_hidden()
        remote.click("#rm-release")
        expect(remote.locator(".remote")).to_have_attribute("data-claimed", "false")
    finally:
        context.close()
    assert trail_points(live) >= 5  # stopping a trial keeps its path on view

    # The next trial's Start puts the robot back at the start: its trail begins there.
    with server.client(admin=True) as api:
        second = api.post(f"/api/study/trials/{first['id']}/redo",
                          json={"reason": "the participant was not ready"}).json()
        assert server.wait_for(stopped, WAIT_S)["v"] == 0.0
        started = api.post(f"/api/study/trials/{second['id']}/start", json={"rig": "sim"})
    assert started.status_code == 200, started.text
    assert server.rig()["pose"]["x"] == start_x
    expect(rec).to_contain_text(f"REC · trial {second['number']}")
    expect(live.locator("#world")).to_have_attribute("data-trail-points", "1")
    expect(live.locator("#world")).to_have_attribute("data-robot-x", f"{start_x:.3f}")
    live.close()
