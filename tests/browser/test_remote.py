"""The Remote page (#/remote) in real Chromium at tablet size against a server started with
`--course slalom`: the keyboard drives the simulated robot from the start zone through
the slalom (weaving between the seven pins) into the goal, closed loop on the pose read
back from the REST API; releasing the keys (the dead man) stops it. A synthetic gamepad
(navigator.getGamepads replaced in the page) drives it through the slalom too, and
letting go of its dead-man button, or unplugging it, stops the robot. A second console
is refused with rig_busy. On the building course the robot's-eye view renders walls, and
while a building trial runs the page shows only that view.

No timed assertions: expect() auto-waits, and loops poll with generous deadlines. On a
loaded machine the remote's frames can arrive late enough for the dead man to trip (the
robot stops; the server re-arms only a press with the stick centred): the server has the
longest dead-man timeout it allows, and the closed-loop pilot lets go and presses again
when that happened, as an operator would, and says so in a warning."""

from __future__ import annotations

import math
import time
import warnings

import pytest
from playwright.sync_api import expect

from tests.support.held_input import held_input
from tests.support.pages import WAIT_MS, WAIT_S, open_console
from tests.support.server import ADMIN_TOKEN, ServerProcess

# A fake gamepad: tests change window.__pad's axes and buttons; __padPresent = false
# unplugs it (getGamepads then reports no pad, as a browser does).
FAKE_GAMEPAD = """
(() => {
  const buttons = Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 }));
  window.__pad = { id: 'Test pad (STANDARD GAMEPAD)', index: 0, connected: true,
                   mapping: 'standard', axes: [0, 0, 0, 0], buttons, timestamp: 0 };
  window.__padPresent = true;
  Object.defineProperty(navigator, 'getGamepads', {
    configurable: true,
    value: () => [window.__padPresent ? window.__pad : null, null, null, null],
  });
})();
"""

PIN_Y = 1.65
# The slalom's pins stand at x = 1.5 .. 7.5 on y = 1.65. The path passes each pin at
# 0.7 m to one side, alternately left and right, heading along the course (a waypoint
# just before and just after the pin), and crosses the centre line between two pins.
SIDE = 0.7
# The longest dead-man timeout the server takes (--dead-man): these tests stop the robot
# by letting go, never by silence, and a loaded machine delays the page's frames.
DEAD_MAN_S = 2.0


def slalom_waypoints() -> list[tuple[float, float]]:
    points = []
    for k, x in enumerate([1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]):
        y = PIN_Y + (SIDE if k % 2 == 0 else -SIDE)
        points += [(x - 0.2, y), (x + 0.2, y)]
    return points + [(8.55, PIN_Y)]


@pytest.fixture(scope="module")
def slalom_server(tmp_path_factory):
    """One server for the module; each test puts the course back first (reset_course).
    A process of its own, not the app in this one: the closed-loop pilots poll it at
    50 Hz while the browser drives, and the robot's control loop must not wait on this
    process's interpreter lock for its turn."""
    process = ServerProcess(tmp_path_factory.mktemp("remote") / "data",
                            extra_args=["--course", "slalom",
                                        "--dead-man", str(DEAD_MAN_S)]).start()
    yield process
    process.stop()


def open_remote(browser, server, gamepad: bool = False):
    """(context, page): the console's Remote page at 1024x768, signed in, live."""
    context = browser.new_context(viewport={"width": 1024, "height": 768})
    if gamepad:
        context.add_init_script(FAKE_GAMEPAD)
    page = context.new_page()
    page.goto(f"{server.base_url}/console/")
    page.click("#token-fields summary")
    page.fill("#admin-token", ADMIN_TOKEN)
    page.click("#sign-in")
    page.wait_for_selector("#live[data-state='live']", timeout=WAIT_MS)
    page.goto(f"{server.base_url}/console/#/remote")
    expect(page.locator("#live")).to_have_attribute("data-state", "live", timeout=WAIT_MS)
    return context, page


def take_control(page) -> None:
    page.click("#rm-claim")
    expect(page.locator(".remote")).to_have_attribute("data-claimed", "true")
    expect(page.locator("#rm-release")).to_be_enabled()


def wait_for(fetch, predicate, timeout: float, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    value = fetch()
    while not predicate(value) and time.monotonic() < deadline:
        time.sleep(interval)
        value = fetch()
    return value


def reset_course(server, name: str = "slalom") -> dict:
    """The course afresh and the robot on its start pose (it must stand still)."""
    wait_for(server.rig, lambda s: s["v"] == 0.0 and s["omega"] == 0.0, WAIT_S)
    with server.client(admin=True) as api:
        answer = api.put("/api/rigs/sim/course", json={"course": name})
    assert answer.status_code == 200, answer.text
    assert answer.json()["robot_reset"] is True
    return answer.json()


def driving_forward(speed: float, past: float = 0.0):
    """A predicate of the rig's state: driving forward faster than speed (m/s) beyond x =
    past, or already past x = 1 m, half a metre down the course from the start. On a loaded
    machine the robot can cover the metre to the first pin between two polls, and stand
    there, stopped by the pin: its pose tells that it drove."""
    return lambda s: (s["v"] > speed and s["pose"]["x"] > past) or s["pose"]["x"] > 1.0


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class Pilot:
    """Steers toward waypoints from the pose the REST API reports (closed loop)."""

    ANGULAR_ACCEL = 3.0  # rad/s^2, the server's default limit: how far a turn coasts

    def __init__(self, server) -> None:
        self.server = server
        self.api = server.client(admin=True)
        self.state: dict = {}
        self.rearms = 0

    def close(self) -> None:
        self.api.close()

    def read(self) -> dict:
        response = self.api.get("/api/rigs/sim")
        response.raise_for_status()
        self.state = response.json()
        return self.state

    def errors(self, target: tuple[float, float]) -> tuple[float, float]:
        """(distance, heading error) to the target, the heading error taken where the
        robot's turn would end if it stopped turning now."""
        s = self.state
        x, y, theta = s["pose"]["x"], s["pose"]["y"], s["pose"]["theta"]
        omega = s["omega"]
        coast = omega * abs(omega) / (2 * self.ANGULAR_ACCEL)
        heading = math.atan2(target[1] - y, target[0] - x)
        return math.hypot(target[0] - x, target[1] - y), wrap(heading - theta - coast)

    def fly(self, waypoints, steer, tolerance: float, timeout: float, rearm) -> dict:
        """Calls steer(distance, heading_error) until every waypoint is reached, or the
        course is finished; the last state. When the dead man tripped (held, not armed),
        calls rearm() first: let go, and press again with the stick centred."""
        deadline = time.monotonic() + timeout
        remaining = list(waypoints)
        while remaining and time.monotonic() < deadline:
            state = self.read()
            if state["course"]["finished"]:
                break
            remote = state["remote"] or {}
            if remote.get("held") and not remote.get("armed"):
                self.rearms += 1
                warnings.warn(f"the remote's dead man tripped mid-course (a late frame on "
                              f"a loaded machine?); pressed again (#{self.rearms})",
                              stacklevel=2)
                rearm()
                continue
            distance, error = self.errors(remaining[0])
            if distance < tolerance:
                remaining.pop(0)
                continue
            steer(distance, error)
            time.sleep(0.02)
        return self.read()


class Keys:
    """Holds and releases keys on the page, remembering which are down."""

    def __init__(self, page) -> None:
        self.page = page
        self.down: set[str] = set()

    def set(self, wanted: set[str]) -> None:
        for key in sorted(self.down - wanted):
            self.page.keyboard.up(key)
            self.down.discard(key)
        for key in sorted(wanted - self.down):
            self.page.keyboard.down(key)
            self.down.add(key)

    def release(self) -> None:
        self.set(set())

    def steer(self, distance: float, error: float) -> None:
        """A Pilot's steer on the arrow keys: turn toward the heading, forward when
        nearly on it (or when not turning)."""
        wanted = set()
        if error > 0.1:
            wanted.add("ArrowLeft")
        elif error < -0.1:
            wanted.add("ArrowRight")
        if abs(error) < 0.45 or not wanted:
            wanted.add("ArrowUp")
        self.set(wanted)

    def rearm(self, server) -> None:  # noqa: ANN001
        """A Pilot's rearm: let go (held keys re-arm with the next press)."""
        self.release()
        server.wait_for(lambda s: not (s["remote"] or {}).get("held"), WAIT_S)


def test_keyboard_drives_the_robot_through_the_slalom_and_the_dead_man_stops_it(
        browser, slalom_server):
    server = slalom_server
    reset_course(server)
    context, page = open_remote(browser, server)
    try:
        # The course is drawn; the remote is not in control yet: the keys do nothing.
        world = page.locator("#rm-world")
        expect(world).to_have_attribute("data-course", "slalom")
        expect(world).to_have_attribute("data-pins", "7")
        expect(page.locator("#rm-hold")).to_be_disabled()
        page.keyboard.down("ArrowUp")
        page.keyboard.up("ArrowUp")
        assert server.rig()["v"] == 0.0

        take_control(page)
        state = server.rig()
        assert state["input"] == "remote" and state["mode"] == "teleoperated"

        # Hold ArrowUp: the key is the dead man and drives forward.
        page.keyboard.down("ArrowUp")
        moving = server.wait_for(driving_forward(0.2, past=0.6), WAIT_S)
        assert driving_forward(0.2, past=0.6)(moving), moving
        expect(page.locator(".remote")).to_have_attribute("data-held", "true")
        page.keyboard.up("ArrowUp")
        stopped = server.wait_for(lambda s: s["v"] == 0.0 and s["omega"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0, stopped
        expect(page.locator(".remote")).to_have_attribute("data-held", "false")

        # A second console cannot take the rig meanwhile.
        other_context, other = open_remote(browser, server)
        try:
            other.click("#rm-claim")
            expect(other.locator("#rm-error")).to_contain_text("Rig busy")
            expect(other.locator(".remote")).to_have_attribute("data-claimed", "false")
        finally:
            other_context.close()

        # Back to the start, then the whole slalom with the arrow keys, closed loop.
        page.click("#rm-release")
        expect(page.locator(".remote")).to_have_attribute("data-claimed", "false")
        reset_course(server)
        take_control(page)
        keys = Keys(page)
        pilot = Pilot(server)
        try:
            final = pilot.fly(slalom_waypoints(), keys.steer, tolerance=0.1, timeout=150.0,
                              rearm=lambda: keys.rearm(server))
        finally:
            keys.release()
            pilot.close()
        summary = final["course"]
        assert summary["finished"] is True, (summary, final["pose"], final["remote"],
                                             pilot.rearms)
        assert summary["pins_touched"] == 0, summary
        assert final["pose"]["x"] >= 8.0  # in the goal
        stopped = server.wait_for(lambda s: s["v"] == 0.0 and s["omega"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0
        expect(page.locator("#cc-timer")).to_have_attribute("data-state", "finished")
        expect(page.locator("#rm-world")).to_have_attribute("data-pins-touched", "0")
    finally:
        context.close()


def set_pad(page, axes=None, a: bool | None = None, present: bool | None = None) -> None:
    page.evaluate(
        """([axes, a, present]) => {
             if (axes) window.__pad.axes = axes;
             if (a !== null) window.__pad.buttons[0] = { pressed: a, touched: a, value: a ? 1 : 0 };
             if (present !== null) window.__padPresent = present;
             window.__pad.timestamp += 1;
           }""", [axes, a, present])


def fly_slalom_by_gamepad(page, server) -> tuple[dict, int]:
    """The slalom on the fake gamepad's left stick, closed loop on the REST pose, the
    dead-man button held (pressed again if the dead man tripped): (the last state, how
    many times it was pressed again)."""
    pilot = Pilot(server)

    def steer(distance: float, error: float) -> None:
        # A gentle turn gain: the loop (this poll, the page's pad poll and frame, the
        # server) can lag half a second on a loaded machine, and a stiffer gain then
        # overshoots around and around instead of settling on the heading.
        turn = max(-0.5, min(0.5, 0.8 * error))
        forward = 0.75 * max(0.0, math.cos(error)) ** 4 if abs(error) < 0.6 else 0.0
        forward = min(forward, 0.25 + distance)
        # the left stick: x to the right, y down
        set_pad(page, axes=[-turn, -forward, 0, 0])

    def rearm() -> None:
        set_pad(page, axes=[0, 0, 0, 0], a=False)
        server.wait_for(lambda s: not (s["remote"] or {}).get("held"), WAIT_S)
        set_pad(page, a=True)
        server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)

    try:
        final = pilot.fly(slalom_waypoints(), steer, tolerance=0.12, timeout=150.0,
                          rearm=rearm)
    finally:
        set_pad(page, axes=[0, 0, 0, 0])
        pilot.close()
    return final, pilot.rearms


def test_a_gamepad_drives_the_robot_through_the_slalom_and_its_dead_man_stops_it(
        browser, slalom_server):
    server = slalom_server
    reset_course(server)
    context, page = open_remote(browser, server, gamepad=True)
    try:
        expect(page.locator(".remote")).to_have_attribute("data-gamepad", "connected")
        take_control(page)

        # Stick forward without the button: nothing moves.
        set_pad(page, axes=[0, -0.8, 0, 0])
        expect(page.locator(".remote")).to_have_attribute("data-forward", "0.773")
        assert server.rig()["v"] == 0.0
        # Pressed with the stick deflected: held, not armed (the server's rule).
        set_pad(page, a=True)
        held = server.wait_for(lambda s: (s["remote"] or {}).get("held") is True, WAIT_S)
        assert held["remote"] == {"held": True, "armed": False} and held["v"] == 0.0
        expect(page.locator("#rm-drive-state")).to_contain_text("centre the stick")
        # Centre it: armed; forward: it drives.
        set_pad(page, axes=[0, 0, 0, 0])
        server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        set_pad(page, axes=[0, -0.8, 0, 0])
        moving = server.wait_for(driving_forward(0.2), WAIT_S)
        assert driving_forward(0.2)(moving), moving
        # Let go of the dead-man button: it stops, the stick still forward.
        set_pad(page, a=False)
        stopped = server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0, stopped

        # Unplugging the pad while held stops it too (from the start again: room to drive).
        reset_course(server)
        set_pad(page, axes=[0, 0, 0, 0], a=True)
        server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        set_pad(page, axes=[0, -0.6, 0, 0])
        assert driving_forward(0.1)(server.wait_for(driving_forward(0.1), WAIT_S))
        set_pad(page, present=False)
        stopped = server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0, stopped
        expect(page.locator(".remote")).to_have_attribute("data-gamepad", "none")

        # Plugged in again, from the start: the slalom on the left stick, closed loop.
        set_pad(page, axes=[0, 0, 0, 0], a=False, present=True)
        expect(page.locator(".remote")).to_have_attribute("data-gamepad", "connected")
        reset_course(server)
        set_pad(page, a=True)  # pressed with the stick centred: armed
        server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        final, rearms = fly_slalom_by_gamepad(page, server)
        summary = final["course"]
        assert summary["finished"] is True, (summary, final["pose"], final["remote"], rearms)
        assert summary["pins_touched"] == 0, summary
        set_pad(page, a=False)
        stopped = server.wait_for(lambda s: s["v"] == 0.0 and s["omega"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0
    finally:
        context.close()


def test_a_remote_trial_on_the_full_slalom_ends_itself_at_the_goal_with_its_times(
        browser, slalom_server):
    """The study's baseline end to end: a course-timed remote trial started while the
    Remote page holds control, the whole slalom driven on the gamepad, and the trial
    ended by the course at the goal, with its clocks and pins stored."""
    server = slalom_server
    reset_course(server)
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Full slalom", "interfaces": ["remote", "smartwatch"],
            "courses": ["slalom"], "penalty_per_pin_s": 5.0}).json()
        assert study["timing"] == "course"
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                        ).json()["trials"][0]
    assert (trial["interface"], trial["course"]) == ("remote", "slalom")
    context, page = open_remote(browser, server, gamepad=True)
    try:
        expect(page.locator(".remote")).to_have_attribute("data-gamepad", "connected")
        take_control(page)
        with server.client(admin=True) as api:
            started = api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
        assert started.status_code == 200, started.text
        set_pad(page, axes=[0, 0, 0, 0], a=True)  # pressed with the stick centred: armed
        server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        final, rearms = fly_slalom_by_gamepad(page, server)
        summary = final["course"]
        assert summary["finished"] is True, (summary, final["pose"], rearms)
        set_pad(page, a=False)
    finally:
        context.close()
    with server.client(admin=True) as api:
        stored = wait_for(lambda: api.get(f"/api/study/trials/{trial['id']}").json(),
                          lambda t: t["state"] == "completed", WAIT_S)
    assert stored["state"] == "completed", stored
    assert stored["timing"] == "course" and stored["travel_time_s"] == stored["course_time_s"]
    # The course's clock runs from leaving the start zone; Start to the goal is longer.
    assert 0 < stored["course_time_s"] < stored["manual_time_s"]
    assert stored["pins"] == summary["pins_touched"]
    assert stored["total_time_s"] == pytest.approx(stored["travel_time_s"]
                                                   + 5.0 * stored["pins"])


def test_robots_eye_view_and_only_it_during_a_building_trial(browser, slalom_server):
    server = slalom_server
    reset_course(server, "building")
    context, page = open_remote(browser, server)
    trial_id = None
    try:
        eye = page.locator("#rm-eye")
        # From the start pose the corridor's walls are in view (the area's edges count).
        page.wait_for_function(
            "() => Number(document.querySelector('#rm-eye').dataset.visibleWalls) >= 3")
        expect(page.locator("#rm-topdown")).to_be_visible()
        expect(eye).to_be_visible()
        page.click(".rm-view-pick button[data-view='topdown']")
        expect(page.locator("#rm-eye-pane")).to_be_hidden()
        page.click(".rm-view-pick button[data-view='both']")
        expect(eye).to_be_visible()

        # A building trial starts on the rig: only the robot's eye is shown.
        with server.client(admin=True) as api:
            study = api.post("/api/study/studies", json={"name": "Building view",
                                                         "courses": ["building"]})
            assert study.status_code == 201, study.text
            participant = api.post(f"/api/study/studies/{study.json()['id']}/participants",
                                   json={"consent": True}).json()
            trials = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                             ).json()["trials"]
            trial_id = trials[0]["id"]
            with held_input(server, trials[0]["interface"]):  # its input must be on
                started = api.post(f"/api/study/trials/{trial_id}/start",
                                   json={"rig": "sim"})
            assert started.status_code == 200, started.text
        expect(page.locator(".remote")).to_have_attribute("data-building-trial", "true",
                                                          timeout=WAIT_MS)
        expect(page.locator("#rm-topdown")).to_be_hidden()
        expect(eye).to_be_visible()
        expect(page.locator(".rm-view-pick button[data-view='topdown']")).to_be_disabled()
        expect(page.locator("#rm-view-note")).to_contain_text("only the robot's eye")

        # Driving turns the view: it renders again, still with walls in it.
        take_control(page)
        frames = int(eye.get_attribute("data-frames"))
        page.keyboard.down("ArrowLeft")
        turned = server.wait_for(lambda s: s["pose"]["theta"] > 0.5, WAIT_S)
        page.keyboard.up("ArrowLeft")
        assert turned["pose"]["theta"] > 0.5, turned
        page.wait_for_function(
            f"() => Number(document.querySelector('#rm-eye').dataset.frames) > {frames}")
        assert int(eye.get_attribute("data-visible-walls")) >= 1
        assert server.wait_for(lambda s: s["omega"] == 0.0, WAIT_S)["omega"] == 0.0
        page.click("#rm-release")

        # The trial ends: the top-down view comes back.
        with server.client(admin=True) as api:
            aborted = api.post(f"/api/study/trials/{trial_id}/abort",
                               json={"reason": "view test"})
            assert aborted.status_code == 200, aborted.text
            trial_id = None
        expect(page.locator(".remote")).to_have_attribute("data-building-trial", "false",
                                                          timeout=WAIT_MS)
        expect(page.locator("#rm-topdown")).to_be_visible()
    finally:
        if trial_id is not None:
            with server.client(admin=True) as api:
                api.post(f"/api/study/trials/{trial_id}/abort", json={"reason": "cleanup"})
        context.close()
        reset_course(server, "slalom")


def test_hold_button_joystick_and_losing_focus(browser, slalom_server):
    server = slalom_server
    reset_course(server)
    context, page = open_remote(browser, server)
    try:
        take_control(page)
        root = page.locator(".remote")

        # HOLD TO DRIVE: held while the pointer presses it, and the server sees it.
        hold = page.locator("#rm-hold").bounding_box()
        page.mouse.move(hold["x"] + hold["width"] / 2, hold["y"] + hold["height"] / 2)
        page.mouse.down()
        expect(root).to_have_attribute("data-held", "true")
        expect(page.locator("#rm-hold")).to_have_attribute("aria-pressed", "true")
        held = server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        assert held["remote"] == {"held": True, "armed": True}
        page.mouse.up()
        expect(root).to_have_attribute("data-held", "false")
        released = server.wait_for(lambda s: (s["remote"] or {}).get("held") is False, WAIT_S)
        assert released["remote"]["held"] is False

        # Space holds while the mouse drags the joystick's knob forward: it drives; the
        # knob springs back to the centre when let go, and the robot stops.
        page.keyboard.down("Space")
        armed = server.wait_for(lambda s: (s["remote"] or {}).get("armed") is True, WAIT_S)
        assert armed["remote"] == {"held": True, "armed": True}, armed
        pad = page.locator(".joystick").bounding_box()
        cx, cy = pad["x"] + pad["width"] / 2, pad["y"] + pad["height"] / 2
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx, cy - pad["height"], steps=5)  # beyond the rim: full forward
        expect(root).to_have_attribute("data-forward", "1")
        moving = server.wait_for(driving_forward(0.3), WAIT_S)
        assert driving_forward(0.3)(moving), moving
        page.mouse.up()
        expect(page.locator(".joystick")).to_have_attribute("data-forward", "0.000")
        stopped = server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0, stopped
        page.keyboard.up("Space")

        # Driving on a key, the window loses focus: held false at once, the robot stops.
        x = stopped["pose"]["x"]
        page.keyboard.down("ArrowDown")
        backing = server.wait_for(lambda s: s["v"] < -0.1 or s["pose"]["x"] < x - 0.3, WAIT_S)
        assert backing["v"] < -0.1 or backing["pose"]["x"] < x - 0.3, backing
        page.evaluate("() => window.dispatchEvent(new Event('blur'))")
        expect(root).to_have_attribute("data-held", "false")
        stopped = server.wait_for(lambda s: s["v"] == 0.0, WAIT_S)
        assert stopped["v"] == 0.0, stopped
        expect(page.locator("#rm-error")).to_contain_text("Dead man released")
        page.keyboard.up("ArrowDown")

        # Give back: the rig is the watch's again.
        page.click("#rm-release")
        given = server.wait_for(lambda s: s["input"] == "watch", WAIT_S)
        assert given["input"] == "watch" and given["mode"] == "autonomous"
    finally:
        context.close()


def test_course_and_experimenter_pins_add_up_on_the_run_sheet_and_stop_keeps_them(
        browser, slalom_server):
    server = slalom_server
    reset_course(server)
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Auto pins", "interfaces": ["remote", "smartwatch"],
            "courses": ["slalom", "targets"]}).json()
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
    sheet = open_console(browser, server)
    sheet.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
    expect(sheet.locator("#sr-trials tr.sr-next")).to_contain_text("Slalom")
    with held_input(server, "remote"):  # a remote trial starts with the remote held
        sheet.click("#sr-start")
        expect(sheet.locator("#sr-rec")).to_have_text("REC")
    trial_id = sheet.locator("#sr-runner").get_attribute("data-trial-id")
    sheet.click("#sr-pin-plus")  # the experimenter saw one the course will not
    expect(sheet.locator("#sr-pins")).to_have_text("1")
    context, remote = open_remote(browser, server)
    try:
        take_control(remote)
        remote.keyboard.down("ArrowUp")  # straight down the centre line: into pin 0
        touched = server.wait_for(lambda s: (s.get("course") or {}).get("pins_touched"), WAIT_S)
        remote.keyboard.up("ArrowUp")
        assert touched["course"]["pins_touched"] == 1, touched["course"]
        expect(sheet.locator("#sr-pins")).to_have_text("2", timeout=WAIT_MS)
        remote.click("#rm-release")
    finally:
        context.close()
    sheet.click("#sr-stop")
    expect(sheet.locator("#sr-result")).to_be_visible()
    with server.client(admin=True) as api:
        trial = api.get(f"/api/study/trials/{trial_id}").json()
    assert (trial["state"], trial["pins"], trial["penalty_s"]) == ("completed", 2, 10.0)
    sheet.close()
