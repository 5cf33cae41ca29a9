"""The course on the console in real Chromium at tablet size, against a server started
with `--course slalom`: the Live page draws the course (pins, then a touched pin in
amber) with its summary, its picker switches the course between trials and shows the
server's reason while a trial runs; after a trial driven on the Remote page, the run
sheet's Replay shows the recorded path on the course, its slider moves the robot, the
course events are marks on the slider, and it plays.

The checks read what the views expose for tests (data attributes), never pixels; no
timed assertions."""

from __future__ import annotations

import re
import warnings

import pytest
from playwright.sync_api import expect

from tests.support.held_input import held_input
from tests.support.pages import WAIT_MS, WAIT_S
from tests.support.server import ADMIN_TOKEN, InProcessServer


@pytest.fixture(scope="module")
def slalom_server(tmp_path_factory, migrated_sqlite):
    """The app of `wristpilot serve --course slalom`, served from this process."""
    running = InProcessServer(tmp_path_factory.mktemp("course-view") / "data",
                              template=migrated_sqlite, course="slalom").start()
    yield running
    running.stop()


def open_console(browser, server):
    """The console at tablet size in a context of its own (a second page of it, e.g. the
    Remote page, signs in with the stored token), signed in, live."""
    context = browser.new_context(viewport={"width": 1024, "height": 768})
    page = context.new_page()
    page.goto(f"{server.base_url}/console/")
    page.click("#token-fields summary")
    page.fill("#admin-token", ADMIN_TOKEN)
    page.click("#sign-in")
    page.wait_for_selector("#live[data-state='live']", timeout=WAIT_MS)
    return page


def attr(locator, name: str) -> float:
    return float(locator.get_attribute(name))


def drive_forward_until(remote, server, reached, presses: int = 4) -> dict:  # noqa: ANN001
    """Hold ArrowUp on the Remote page until reached(state). If the remote's dead man
    trips meanwhile (held but no longer armed: a frame came late on a loaded machine),
    let go and press again, as an operator would, and say so."""
    def tripped(s: dict) -> bool:
        return bool((s["remote"] or {}).get("held")) and not (s["remote"] or {}).get("armed")

    state: dict = {}
    for press in range(presses):
        remote.keyboard.down("ArrowUp")
        state = server.wait_for(lambda s: reached(s) or tripped(s), WAIT_S)
        remote.keyboard.up("ArrowUp")
        if reached(state) or not tripped(state):
            return state
        warnings.warn(f"the remote's dead man tripped on the way (press {press + 1}); "
                      "pressed again", stacklevel=2)
        server.wait_for(lambda s: not (s["remote"] or {}).get("held"), WAIT_S)
    return state


def test_live_page_course_picker_and_the_replay_of_a_trial(browser, slalom_server):
    server = slalom_server
    page = open_console(browser, server)

    # The Live page draws the rig's course with its summary.
    world = page.locator("#world")
    expect(world).to_have_attribute("data-course", "slalom")
    expect(world).to_have_attribute("data-pins", "7")
    expect(world).to_have_attribute("data-pins-standing", "7")
    expect(world).to_have_attribute("data-pins-touched", "0")
    expect(world).to_have_attribute("data-robot-x", "0.500")
    expect(page.locator("#cc-title")).to_have_text("Slalom")
    expect(page.locator("#cc-pins")).to_have_text("0")
    expect(page.locator("#cc-timer")).to_have_attribute("data-state", "idle")

    # The picker switches the course between trials.
    page.select_option("#cc-select", "targets")
    page.click("#cc-apply")
    expect(world).to_have_attribute("data-course", "targets")
    expect(page.locator("#cc-title")).to_have_text("Targets")
    expect(page.locator("#cc-targets")).to_have_text("7 of 7")
    page.select_option("#cc-select", "slalom")
    page.click("#cc-apply")
    expect(world).to_have_attribute("data-course", "slalom")
    expect(world).to_have_attribute("data-robot-x", "0.500")

    # A trial of the slalom starts: switching is refused, with the server's reason.
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={"name": "Replay", "courses": ["slalom"]})
        assert study.status_code == 201, study.text
        study_id = study.json()["id"]
        participant = api.post(f"/api/study/studies/{study_id}/participants",
                               json={"consent": True}).json()
        trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                        ).json()["trials"][0]
        with held_input(server, trial["interface"]):  # the trial's input must be on
            started = api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
        assert started.status_code == 200, started.text
    page.select_option("#cc-select", "targets")
    page.click("#cc-apply")
    expect(page.locator("#cc-error")).to_contain_text(f"trial {trial['id']} is running")
    expect(world).to_have_attribute("data-course", "slalom")

    # Drive it on the Remote page straight into the first pin: out of the start zone
    # (the course's timer starts), then the pin is touched.
    remote = page.context.new_page()
    remote.goto(f"{server.base_url}/console/#/remote")
    expect(remote.locator("#live")).to_have_attribute("data-state", "live", timeout=WAIT_MS)
    remote.click("#rm-claim")
    expect(remote.locator(".remote")).to_have_attribute("data-claimed", "true")
    touched = drive_forward_until(remote, server, lambda s: s["course"]["pins_touched"] == 1)
    assert touched["course"]["pins_touched"] == 1, (touched["remote"], touched)
    assert server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)["v"] == 0.0
    remote.click("#rm-release")
    remote.close()

    # The Live page shows the touched pin and the running timer.
    page.bring_to_front()
    expect(world).to_have_attribute("data-pins-touched", "1")
    expect(page.locator("#cc-pins")).to_have_text("1")
    expect(page.locator("#cc-timer")).to_have_attribute("data-state", "running")
    assert attr(world, "data-robot-x") > 1.0

    with server.client(admin=True) as api:
        stopped = api.post(f"/api/study/trials/{trial['id']}/stop", json={})
        assert stopped.status_code == 200, stopped.text
        assert stopped.json()["pins"] == 1

    # The run sheet: Replay on the completed trial.
    page.goto(f"{server.base_url}/console/#/study/{study_id}/p/{participant['id']}")
    row = page.locator(f"#sr-trials tr[data-trial-id='{trial['id']}']")
    expect(row).to_have_attribute("data-state", "completed")
    row.locator(".sr-replay").click()
    dialog = page.locator("#replay")
    expect(dialog).to_be_visible()
    expect(dialog).to_have_attribute("data-loaded", "true")
    assert attr(dialog, "data-duration") > 1.0
    replay_world = page.locator("#rp-world")
    expect(replay_world).to_have_attribute("data-course", "slalom")
    expect(replay_world).to_have_attribute("data-pins", "7")

    # The slider moves the robot: the start pose at 0, at the pin at the end.
    slider = page.locator("#rp-slider")
    slider.focus()
    page.keyboard.press("Home")
    expect(dialog).to_have_attribute("data-t", "0.000")
    assert abs(attr(replay_world, "data-robot-x") - 0.5) < 0.02
    expect(replay_world).to_have_attribute("data-pins-touched", "0")
    page.keyboard.press("End")
    expect(dialog).to_have_attribute("data-t", dialog.get_attribute("data-duration"))
    assert attr(replay_world, "data-robot-x") > 1.0
    expect(replay_world).to_have_attribute("data-pins-touched", "1")
    assert int(replay_world.get_attribute("data-trail-points")) > 10
    expect(page.locator("#rp-mode")).to_have_text("Autonomous")  # the remote was given back

    # The course's events are marks on the slider and entries to jump to.
    expect(page.locator(".rp-mark.kind-left_start")).to_have_count(1)
    expect(page.locator(".rp-mark.kind-pin_touched")).to_have_count(1)
    page.locator(".rp-event.kind-pin_touched").click()
    expect(replay_world).to_have_attribute("data-pins-touched", "1")
    expect(page.locator("#rp-mode")).to_have_text("Teleoperated")  # driven by remote control
    touched_at = attr(dialog, "data-t")
    page.locator(".rp-event.kind-left_start").click()
    left_at = attr(dialog, "data-t")
    assert 0 < left_at < touched_at
    expect(replay_world).to_have_attribute("data-pins-touched", "0")
    assert abs(attr(replay_world, "data-robot-x") - 1.0) < 0.1  # the zone's edge

    # Play from the start: time runs and the robot moves; Pause stops it.
    slider.focus()
    page.keyboard.press("Home")
    page.click("#rp-play")
    expect(page.locator("#rp-play")).to_have_attribute("aria-pressed", "true")
    page.wait_for_function("() => Number(document.querySelector('#replay').dataset.t) > 0.5")
    page.click("#rp-play")
    expect(page.locator("#rp-play")).to_have_attribute("aria-pressed", "false")
    expect(page.locator("#rp-time")).to_have_text(re.compile(r"^0:\d\d\.\d / 0:\d\d\.\d$"))

    page.click("#rp-close")
    expect(dialog).to_have_count(0)
