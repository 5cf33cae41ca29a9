"""A smartwatch trial on the full slalom, driven with the watch page in real Chromium
(issue #19; the remote's is test_remote.py's
test_a_remote_trial_on_the_full_slalom_ends_itself_at_the_goal_with_its_times).

A real server process on the slalom, a study with course timing, its first participant's
first trial (smartwatch, slalom) started from the run sheet with the watch page paired
and streaming; then the participant's part, as synthetic W3C devicemotion at 50 Hz from
a loop in the page (tests/support/wrist_motion.py): a clockwise Circle from the wrist
model switches to Teleoperated, the wrist held still captures neutral, and a closed-loop
pilot on the pose the REST API reports rolls the wrist (forward) and pitches it (turns)
through the slalom's weave into the goal. The course ends the trial by itself there, and
the stored trial and the run sheet show the course's time (which leaves out the Circle
and the hold), Start to Stop, and the pins the course counted.

No timed assertions: the pilot and the waits poll with generous deadlines. The pilot is
gentle (low gains, speed capped) because on a loaded machine the loop from the pose to
the wrist to the robot can lag half a second; if the dead man trips all the same (a late
batch), the wrist goes back to neutral until the server re-arms, as a participant's
would, and the test says so in a warning."""

from __future__ import annotations

import collections
import math
import time
import warnings

import pytest
from playwright.sync_api import expect

from tests.browser.test_remote import Pilot, slalom_waypoints, wait_for, wrap
from tests.support.pages import WAIT_MS, WAIT_S, open_console, open_paired_watch
from tests.support.server import ServerProcess
from tests.support.streams import circle_stream
from tests.support.wrist_motion import RATE_HZ, Wrist, wrist_angle

PENALTY_PER_PIN_S = 5.0
# The safety layer's stillness before it captures neutral (server/control/safety.py's
# settle_time): the least the wrist is held after the Circle before anything moves.
SETTLE_S = 0.3
# Fractions of the maximum speeds (0.7 m/s, 3.5 rad/s): gentler than the gamepad pilot's,
# since a wrist also takes its time to tilt (wrist_motion.SLEW_RATE) and the loop from
# the pose to the page to the robot can lag half a second. The robot turns nearly on
# the spot and drives only when nearly facing the next waypoint: an overshoot then
# swings its heading, not its body into a pin.
TURN_GAIN, TURN_MAX, FORWARD_MAX, FORWARD_WITHIN = 0.5, 0.25, 0.5, 0.3
# s: how far ahead the pilot takes the heading, at the turn rate measured now.
LAG_S = 0.4
# The pilot gives up (and says where it is) when the robot has not moved for this long
# while armed and told to: stuck (a pin, a wall) rather than slow.
STUCK_S = 30.0


@pytest.fixture(scope="module")
def slalom_server(tmp_path_factory):
    """A process of its own, not the app in this one: the pilot polls it at 50 Hz while
    the browser drives, and the robot's control loop must not wait on this process's
    interpreter lock. The default dead man (0.5 s): the page streams by itself."""
    process = ServerProcess(tmp_path_factory.mktemp("watch-slalom") / "data",
                            extra_args=["--course", "slalom"]).start()
    yield process
    process.stop()


class WristPilot(Pilot):
    """test_remote.py's Pilot on the wrist: pitch toward the heading, roll forward when
    nearly on it; back to neutral while the rig is not armed (the dead man tripped), as
    a participant would. Keeps the last states for a failure's message."""

    def __init__(self, server: ServerProcess, wrist: Wrist, settings: dict) -> None:
        super().__init__(server)
        self.wrist = wrist
        self.settings = settings
        self.trace: collections.deque = collections.deque(maxlen=40)
        self._waiting = False
        self._moved_at = time.monotonic()
        self._last_pose: dict | None = None

    def errors(self, target: tuple[float, float]) -> tuple[float, float]:
        distance, error = super().errors(target)
        return distance, wrap(error - self.state["omega"] * LAG_S)

    def steer(self, distance: float, error: float) -> None:
        state = self.state
        pose = state["pose"]
        now = time.monotonic()
        if self._last_pose is None or math.hypot(
                pose["x"] - self._last_pose["x"], pose["y"] - self._last_pose["y"]) > 0.01 \
                or abs(wrap(pose["theta"] - self._last_pose["theta"])) > 0.02:
            self._last_pose, self._moved_at = pose, now
        self.trace.append((round(now, 2), pose, state["v"], state["omega"], state["arming"],
                           round(distance, 3), round(error, 3)))
        if state["mode"] != "teleoperated":
            raise AssertionError(f"the rig left Teleoperated mid-course (a gesture taken "
                                 f"for a Circle?): {state['mode']}, last gesture "
                                 f"{state['last_gesture']}; {self.describe()}")
        if now - self._moved_at > STUCK_S:
            raise AssertionError(f"the robot has not moved for {STUCK_S} s: stuck; "
                                 f"{self.describe()}")
        if not state["armed"]:
            if not self._waiting:
                self.rearms += 1
                warnings.warn(f"the watch's dead man tripped mid-course (a late batch on a "
                              f"loaded machine?): wrist back to neutral to re-arm "
                              f"(#{self.rearms}); arming {state['arming']}", stacklevel=1)
            self._waiting = True
            self._moved_at = now
            self.wrist.tilt(0.0, 0.0)
            return
        self._waiting = False
        turn = max(-TURN_MAX, min(TURN_MAX, TURN_GAIN * error))
        forward = 0.0
        if abs(error) < FORWARD_WITHIN:
            forward = min(FORWARD_MAX * math.cos(error) ** 4, 0.25 + distance)
        s = self.settings
        # Right wrist: positive roll drives forward, positive pitch turns left.
        self.wrist.tilt(wrist_angle(forward, s["dead_band"], s["max_roll"]),
                        wrist_angle(turn, s["dead_band"], s["max_pitch"]))

    def describe(self) -> str:
        """The course, the dead-man trips and the last states, for a failure."""
        return (f"course {self.state.get('course')}, {self.rearms} dead-man trip(s), "
                f"the last states (t, pose, v, omega, arming, distance, heading error): "
                f"{list(self.trace)}")


def test_a_watch_trial_on_the_full_slalom_ends_itself_at_the_goal_with_its_times(
        browser, slalom_server):
    server = slalom_server
    with server.client(admin=True) as api:
        study = api.post("/api/study/studies", json={
            "name": "Watch slalom", "interfaces": ["smartwatch", "remote"],
            "courses": ["slalom"], "penalty_per_pin_s": PENALTY_PER_PIN_S})
        assert study.status_code == 201, study.text
        study = study.json()
        assert study["timing"] == "course"
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        trial = api.get(f"/api/study/participants/{participant['id']}/run-sheet"
                        ).json()["trials"][0]
        settings = api.get("/api/rigs/sim/settings").json()
    assert (trial["interface"], trial["course"]) == ("smartwatch", "slalom")

    sheet = open_console(browser, server)
    code = sheet.text_content("#pairing-code").strip()
    context, watch = open_paired_watch(browser, server, code)
    try:
        # The watch streams a still wrist, face up: connected, fresh, the robot still.
        wrist = Wrist(watch)
        fresh = server.wait_for(lambda s: s["watch"]["connected"] and not s["stale"], WAIT_S)
        assert fresh["watch"]["connected"] and not fresh["stale"], fresh
        assert fresh["mode"] == "autonomous"

        sheet.goto(f"{server.base_url}/console/#/study/{study['id']}/p/{participant['id']}")
        expect(sheet.locator("#sr-trials tr.sr-next")).to_contain_text("Slalom")
        sheet.click("#sr-start")
        expect(sheet.locator("#sr-rec")).to_have_text("REC")
        assert sheet.locator("#sr-runner").get_attribute("data-trial-id") == str(trial["id"])
        start = server.rig()
        assert start["pose"] == {"x": 0.5, "y": 1.65, "theta": 0.0}, start["pose"]

        # The Circle: Teleoperated, acknowledged on the watch with a buzz; then the wrist
        # held still until neutral is captured and the rig is armed.
        circle = circle_stream()
        wrist.play(circle)
        mode = server.wait_for(lambda s: s["mode"] == "teleoperated", WAIT_S)
        assert mode["mode"] == "teleoperated", (mode["last_gesture"], mode["stale"],
                                                wrist.progress())
        expect(watch.locator("#mode")).to_have_text("Teleoperated")
        watch.wait_for_function("() => window.__vibrations.some((p) => "
                                "JSON.stringify(p) === '[80]')", timeout=WAIT_MS)
        armed = server.wait_for(lambda s: s["armed"], WAIT_S)
        assert armed["armed"] and armed["mode"] == "teleoperated", armed
        assert armed["course"]["timer"]["running"] is False  # still in the start zone

        # The slalom, closed loop on the pose, with the wrist.
        pilot = WristPilot(server, wrist, settings)
        try:
            final = pilot.fly(slalom_waypoints(), pilot.steer, tolerance=0.15,
                              timeout=300.0, rearm=lambda: None)
        finally:
            wrist.tilt(0.0, 0.0)  # the participant stops at the goal
            pilot.close()
        summary = final["course"]
        assert summary["finished"] is True, pilot.describe()
        assert final["pose"]["x"] >= 8.0  # in the goal
        stopped = server.wait_for(lambda s: s["v"] == 0.0 and s["omega"] == 0.0, WAIT_S)
        assert (stopped["v"], stopped["omega"]) == (0.0, 0.0), stopped

        # Finishing at the goal ended the trial by itself, with its clocks and pins.
        with server.client(admin=True) as api:
            stored = wait_for(lambda: api.get(f"/api/study/trials/{trial['id']}").json(),
                              lambda t: t["state"] != "running", WAIT_S)
        assert stored["state"] == "completed", stored
        assert stored["timing"] == "course"
        assert stored["course_time_s"] is not None and stored["course_time_s"] > 0, stored
        assert stored["travel_time_s"] == stored["course_time_s"]
        # The course's clock starts on leaving the start zone, after the Circle (its rows
        # play at their own speed) and the hold that Start to Stop counts too.
        circle_and_hold_s = (len(circle) - 1) / RATE_HZ + SETTLE_S
        assert stored["course_time_s"] + circle_and_hold_s <= stored["manual_time_s"], stored
        assert stored["pins"] == summary["pins_touched"], (stored, summary)
        assert stored["penalty_s"] == pytest.approx(PENALTY_PER_PIN_S * stored["pins"])
        assert stored["total_time_s"] == pytest.approx(stored["travel_time_s"]
                                                       + stored["penalty_s"])

        # The run sheet shows it: the saved result and the trial's row.
        result = sheet.locator("#sr-result")
        expect(result).to_contain_text(f"Saved: trial {trial['number']}", timeout=WAIT_MS)
        expect(result).to_contain_text("course clock")
        expect(result.locator("[data-role='travel']")).to_have_text(
            f"{stored['course_time_s']:.2f} s")
        expect(result.locator("[data-role='clocks']")).to_have_text(
            f"course {stored['course_time_s']:.2f} s · "
            f"Start → Stop {stored['manual_time_s']:.2f} s")
        expect(result.locator("[data-role='pins']")).to_have_text(str(stored["pins"]))
        expect(result.locator("[data-role='total']")).to_have_text(
            f"{stored['total_time_s']:.2f} s")
        row = sheet.locator(f"#sr-trials tr[data-trial-id='{trial['id']}']")
        expect(row).to_have_attribute("data-state", "completed")
        expect(row.locator("td").nth(5)).to_have_text(f"{stored['travel_time_s']:.2f} s")
        expect(row.locator("td").nth(6)).to_have_text(str(stored["pins"]))
    finally:
        context.close()
        sheet.close()
