"""The rig's controller (server/control/controller.py) with the safety layer, on a fake
clock: time is passed explicitly as `now`, nothing sleeps."""

import math

import pytest
from scipy.spatial.transform import Rotation

from server.control.controller import Command, Controller, ControllerSettings
from server.control.modes import Mode
from server.sensing.wrist import WristSettings

TICK = 0.02
MAX_V, MAX_W = 0.7, 3.5
DEAD_BAND = math.radians(6.0)
K_R = MAX_V / (math.radians(50.0) - DEAD_BAND)
K_P = MAX_W / (math.radians(50.0) - DEAD_BAND)
STILL, MOVING = 0.05, 2.0  # rad/s


def up_of(rotation):
    return tuple(float(c) for c in rotation.inv().apply([0.0, 0.0, 1.0]))


# A comfortable resting wrist, not flat: rolled 10 deg, past the dead band, so that a
# neutral that was not captured would show as motion. (Roll from here is about the same
# axis; pitch tests start from flat. Coupling between the axes from a tilted neutral is
# test_wrist.py's business.)
NEUTRAL = Rotation.from_euler("x", 10, degrees=True)
FLAT = Rotation.identity()


def rolled(degrees, base=NEUTRAL):
    return up_of(base * Rotation.from_euler("x", degrees, degrees=True))


def pitched(degrees, base=NEUTRAL):
    return up_of(base * Rotation.from_euler("y", degrees, degrees=True))


class Harness:
    """Drives a controller the way the rig loop does, every 20 ms on a fake clock."""

    def __init__(self, connect=True):
        self.ctl = Controller(MAX_V, MAX_W)
        self.now = 100.0
        self.commands: list[Command] = []
        if connect:
            self.ctl.set_watch_connected(True)

    def step(self, up=None, rate=STILL, sample_age=0.0, error=0.0):
        self.now += TICK
        if up is not None:
            self.ctl.on_attitude(self.now - sample_age, up, rate, error, self.now)
        command = self.ctl.tick(self.now, TICK)
        self.commands.append(command)
        return command

    def run(self, seconds, up=None, rate=STILL, sample_age=0.0, error=0.0):
        return [self.step(up, rate, sample_age, error)
                for _ in range(int(round(seconds / TICK)))]

    def gesture(self, name, age=0.0):
        return self.ctl.on_gesture(name, self.now - age, self.now)

    def armed(self, neutral=NEUTRAL):
        """Enter Teleoperated by circle and hold still at neutral until armed."""
        self.run(0.2, up_of(neutral))
        assert self.gesture("circle").mode is Mode.TELEOPERATED
        self.run(0.4, up_of(neutral))
        assert self.ctl.status()["armed"]
        return self


def test_circle_enters_teleoperated():
    h = Harness()
    h.run(0.1, up_of(NEUTRAL))
    transition = h.gesture("circle")
    assert transition.changed and transition.mode is Mode.TELEOPERATED
    assert h.ctl.mode is Mode.TELEOPERATED


def test_while_the_wrist_moves_it_does_not_arm_and_streams_zero():
    h = Harness()
    h.run(0.1, up_of(NEUTRAL))
    h.gesture("circle")
    for command in h.run(1.0, rolled(25), rate=MOVING):
        assert command == Command(0.0, 0.0, send=True, stop=False)
    assert not h.ctl.status()["armed"]
    assert h.ctl.status()["arming"] == "settling"


def test_after_settle_time_of_stillness_it_arms_with_the_current_attitude_as_neutral():
    h = Harness()
    h.run(0.1, up_of(NEUTRAL))
    h.gesture("circle")
    h.run(0.5, rolled(25), rate=MOVING)
    still_at = h.now + TICK
    armed_at = None
    for _ in range(40):
        h.step(up_of(NEUTRAL), STILL)
        if h.ctl.status()["armed"]:
            armed_at = h.now
            break
    assert armed_at is not None
    assert armed_at - still_at == pytest.approx(0.3, abs=TICK + 1e-9)
    assert h.ctl.wrist.neutral_up == pytest.approx(up_of(NEUTRAL))
    # At the captured neutral (rolled 10 deg, which would otherwise be past the dead band)
    # the robot does not move.
    for command in h.run(0.5, up_of(NEUTRAL)):
        assert (command.v, command.omega, command.send) == (0.0, 0.0, True)


def test_rolling_drives_forward_within_the_acceleration_limit():
    h = Harness().armed()
    target = K_R * math.radians(30.0 - 6.0)
    previous = 0.0
    commands = h.run(1.0, rolled(30), rate=STILL)
    for command in commands:
        assert command.send and not command.stop
        assert command.omega == pytest.approx(0.0, abs=1e-9)
        assert 0.0 <= command.v - previous <= 1.0 * TICK + 1e-9
        previous = command.v
    assert commands[0].v > 0.0
    assert commands[-1].v == pytest.approx(target, rel=1e-6)
    assert h.ctl.status()["roll"] == pytest.approx(math.radians(30.0), abs=1e-6)


def test_negative_roll_drives_backward():
    h = Harness().armed()
    commands = h.run(1.0, rolled(-20))
    assert commands[-1].v == pytest.approx(-K_R * math.radians(14.0), rel=1e-6)


@pytest.mark.parametrize("degrees", [25, -40])
def test_pitch_turns_within_the_acceleration_limit(degrees):
    h = Harness().armed(FLAT)
    target = math.copysign(K_P * math.radians(abs(degrees) - 6.0), degrees)
    previous = 0.0
    commands = h.run(1.5, pitched(degrees, FLAT))
    for command in commands:
        assert command.v == pytest.approx(0.0, abs=1e-9)
        assert abs(command.omega - previous) <= 3.0 * TICK + 1e-9
        previous = command.omega
    assert commands[-1].omega == pytest.approx(target, rel=1e-6)
    assert math.copysign(1.0, commands[-1].omega) == math.copysign(1.0, degrees)


def test_left_hand_setting_mirrors_pitch():
    h = Harness()
    h.ctl.apply_settings(ControllerSettings(wrist=WristSettings(hand="left")))
    h.armed(FLAT)
    commands = h.run(1.5, pitched(25, FLAT))
    assert commands[-1].omega == pytest.approx(-K_P * math.radians(19.0), rel=1e-6)


def test_dead_man_stop_then_wait_for_neutral_then_drive_again():
    h = Harness().armed()
    h.run(1.0, rolled(30))
    assert h.commands[-1].v > 0.3
    # Samples stop arriving.
    last_sample = h.now
    stale_seen = False
    for _ in range(40):
        command = h.step()
        if h.now - last_sample > 0.5:
            assert command == Command(0.0, 0.0, send=True, stop=True)
            assert h.ctl.stale and h.ctl.status()["stale"]
            stale_seen = True
        else:
            assert command.v > 0.0 and not command.stop
            assert not h.ctl.stale
    assert stale_seen
    # Samples resume with the wrist still rolled: no motion until it has been at neutral.
    for command in h.run(1.0, rolled(30)):
        assert (command.v, command.omega) == (0.0, 0.0)
        assert command.send and not command.stop
    assert not h.ctl.stale
    assert h.ctl.status()["arming"] == "wait_neutral"
    # Back at neutral: re-armed (neutral is kept), then rolling drives again.
    h.run(0.1, up_of(NEUTRAL))
    assert h.ctl.status()["armed"]
    assert h.ctl.wrist.neutral_up == pytest.approx(up_of(NEUTRAL))
    commands = h.run(1.0, rolled(30))
    assert commands[0].v == pytest.approx(1.0 * TICK)  # ramps up again from zero
    assert commands[-1].v == pytest.approx(K_R * math.radians(24.0), rel=1e-6)


def test_after_a_stall_an_estimate_that_has_not_caught_up_does_not_re_arm():
    h = Harness().armed()
    h.run(0.7)  # samples stop: stale, waiting for neutral
    assert h.ctl.status()["arming"] == "wait_neutral"
    # The estimate reads neutral but disagrees with the accelerometer's gravity (the
    # filter restarting after the gap, the wrist in fact rolled): no motion.
    for command in h.run(1.0, up_of(NEUTRAL), error=0.3):
        assert (command.v, command.omega) == (0.0, 0.0)
    assert h.ctl.status()["arming"] == "wait_neutral"
    h.run(0.1, up_of(NEUTRAL), error=0.01)  # caught up, and at neutral
    assert h.ctl.status()["armed"]


def test_no_neutral_is_taken_from_an_estimate_that_has_not_caught_up():
    h = Harness()
    h.run(0.2, up_of(NEUTRAL))
    assert h.gesture("circle").mode is Mode.TELEOPERATED
    h.run(2.0, up_of(FLAT), error=0.3)  # the gyro still, the estimate lagging
    assert h.ctl.status()["arming"] == "settling"
    h.run(0.4, up_of(NEUTRAL), error=0.0)
    assert h.ctl.status()["armed"]
    assert h.ctl.wrist.neutral_up == pytest.approx(up_of(NEUTRAL))


def test_old_samples_are_not_acted_upon():
    h = Harness().armed()
    # Samples that were 0.6 s old on arrival (a stalled network): ignored.
    for command in h.run(0.3, rolled(30), sample_age=0.6):
        assert command.v == 0.0
    assert h.ctl.status()["roll"] == pytest.approx(0.0, abs=1e-9)
    # And they do not keep the dead man happy either.
    for command in h.run(0.5, rolled(30), sample_age=0.6):
        assert command.v == 0.0
    assert h.ctl.stale
    assert h.commands[-1].stop


def test_old_gesture_is_ignored():
    h = Harness()
    h.run(0.2, up_of(NEUTRAL))
    assert h.gesture("circle", age=0.6) is None
    assert h.ctl.mode is Mode.AUTONOMOUS
    assert h.gesture("circle", age=0.4) is not None
    assert h.ctl.mode is Mode.TELEOPERATED


def test_disconnect_goes_autonomous_with_one_stop_then_idle():
    h = Harness().armed()
    h.run(0.5, rolled(30))
    h.ctl.set_watch_connected(False)
    assert h.ctl.mode is Mode.AUTONOMOUS
    first, *rest = h.run(1.0)
    assert first == Command(0.0, 0.0, send=False, stop=True)
    assert all(c == Command(0.0, 0.0, send=False, stop=False) for c in rest)
    assert not h.ctl.stale


def test_estop_during_teleoperation():
    h = Harness().armed()
    h.run(0.5, rolled(30))
    h.ctl.set_estop(True)
    assert h.ctl.mode is Mode.AUTONOMOUS
    first, *rest = h.run(1.0, rolled(30))
    assert first.stop and (first.v, first.omega) == (0.0, 0.0)
    assert all(not c.stop and not c.send and c.v == 0.0 for c in rest)
    assert h.ctl.request_mode(Mode.TELEOPERATED) is False
    assert h.gesture("circle").refused == "estop"
    assert h.ctl.mode is Mode.AUTONOMOUS
    assert h.ctl.status()["estop"]
    for command in h.run(0.5, rolled(30)):
        assert not command.send and command.v == 0.0
    # Released: teleoperation is possible again, starting with calibration.
    h.ctl.set_estop(False)
    assert h.ctl.request_mode(Mode.TELEOPERATED) is True
    assert h.ctl.status()["arming"] == "settling"


def test_estop_while_autonomous_sends_one_stop():
    h = Harness()
    h.run(0.2, up_of(NEUTRAL))
    h.ctl.set_estop(True)
    first, *rest = h.run(0.5, up_of(NEUTRAL))
    assert first.stop
    assert not any(c.stop or c.send for c in rest)


def test_request_teleoperated_needs_a_watch():
    h = Harness(connect=False)
    assert h.ctl.request_mode(Mode.TELEOPERATED) is False
    assert h.ctl.mode is Mode.AUTONOMOUS
    h.ctl.set_watch_connected(True)
    assert h.ctl.request_mode(Mode.TELEOPERATED) is True
    assert h.ctl.mode is Mode.TELEOPERATED


def test_circle_back_to_autonomous_sends_exactly_one_stop():
    h = Harness().armed()
    h.run(0.5, rolled(30))
    assert h.gesture("circle").mode is Mode.AUTONOMOUS
    commands = h.run(1.0, rolled(30))
    assert sum(c.stop for c in commands) == 1
    assert commands[0].stop and (commands[0].v, commands[0].omega) == (0.0, 0.0)
    assert not any(c.send for c in commands)


def test_idle_autonomous_sends_nothing():
    h = Harness()
    for command in h.run(1.0, rolled(30)):
        assert command == Command(0.0, 0.0, send=False, stop=False)


def test_reentering_teleoperated_recalibrates():
    h = Harness().armed()
    h.gesture("circle")  # back to autonomous
    h.run(0.2, rolled(20))
    h.gesture("circle")  # teleoperated again, now the wrist rests rolled 20 deg
    h.run(0.4, rolled(20))
    assert h.ctl.status()["armed"]
    for command in h.run(0.5, rolled(20)):
        assert command.v == pytest.approx(0.0, abs=1e-9)


def test_max_linear_setting_caps_below_the_robot():
    h = Harness()
    h.ctl.apply_settings(ControllerSettings(max_linear=0.3))
    h.armed()
    commands = h.run(2.0, rolled(80))
    assert commands[-1].v == pytest.approx(0.3)


def test_apply_settings_validates_the_mapping():
    h = Harness()
    bad = ControllerSettings()
    bad.mapping.dead_band = math.radians(40.0)
    with pytest.raises(ValueError, match="dead_band"):
        h.ctl.apply_settings(bad)
