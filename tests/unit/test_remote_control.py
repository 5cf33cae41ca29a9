"""The remote control through the controller (the study's baseline): the same limits,
acceleration limits and dead man as the watch; it drives only while its button is held,
after the stick was centred at the press. On a fake clock: nothing sleeps."""

import pytest

from server.control.controller import Controller
from server.control.modes import Mode

TICK = 0.02
MAX_V, MAX_W = 0.7, 3.5
TIMEOUT = 0.5


class Driven:
    """A remote sending a frame every tick, and the commands the controller gives."""

    def __init__(self) -> None:
        self.c = Controller(MAX_V, MAX_W)
        self.now = 100.0
        self.commands = []

    def run(self, seconds: float, forward: float = 0.0, turn: float = 0.0,
            held: bool = True, send: bool = True) -> None:
        for _ in range(round(seconds / TICK)):
            self.now += TICK
            if send:
                self.c.on_remote(forward, turn, held, self.now, self.now)
            self.commands.append(self.c.tick(self.now, TICK))

    @property
    def last(self):
        return self.commands[-1]


def active() -> Driven:
    d = Driven()
    d.c.set_remote_active(True)
    return d


def test_remote_frames_do_nothing_until_the_remote_is_active():
    d = Driven()
    d.run(1.0, forward=1.0)
    assert all(not c.send and c.v == 0.0 for c in d.commands)
    assert d.c.mode is Mode.AUTONOMOUS


def test_full_stick_reaches_the_same_top_speed_within_the_acceleration_limit():
    d = active()
    assert d.c.mode is Mode.TELEOPERATED
    d.run(0.2)  # pressed with the stick centred: armed, still
    assert d.last.send and d.last.v == 0.0
    d.run(0.1, forward=1.0)
    assert 0.0 < d.last.v <= 1.0 * 0.1 + 1e-9  # 1 m/s^2
    d.run(1.0, forward=1.0)
    assert d.last.v == pytest.approx(MAX_V)
    d.run(2.0, forward=0.0, turn=1.0)
    assert d.last.v == pytest.approx(0.0) and d.last.omega == pytest.approx(MAX_W)
    d.run(2.0, turn=-0.5)
    assert d.last.omega < 0  # right is clockwise


def test_releasing_the_button_stops_at_once():
    d = active()
    d.run(0.2)
    d.run(1.0, forward=1.0)
    d.run(TICK, forward=1.0, held=False)
    assert d.last.stop and d.last.v == 0.0
    d.run(0.5, forward=1.0, held=False)
    assert all(c.v == 0.0 and not c.stop for c in d.commands[-25:])


def test_releasing_the_button_disarms_so_a_press_with_the_stick_pushed_does_not_drive():
    d = active()
    d.run(0.2)
    d.run(0.5, forward=1.0)
    assert d.c.remote_armed
    d.run(TICK, forward=0.0, held=False)
    assert not d.c.remote_held and not d.c.remote_armed
    d.run(0.5, forward=1.0)  # pressed again with the stick already forward
    assert all(c.v == 0.0 for c in d.commands[-25:]) and not d.c.remote_armed


def test_no_motion_when_the_button_is_pressed_with_the_stick_deflected():
    d = active()
    d.run(1.0, forward=1.0)
    assert all(c.v == 0.0 for c in d.commands)
    d.run(0.1, forward=0.0)  # centred while held: armed
    d.run(0.5, forward=1.0)
    assert d.last.v > 0.2


def test_frames_that_stop_while_held_trip_the_dead_man_and_re_arm_at_centre():
    d = active()
    d.run(0.2)
    d.run(1.0, forward=1.0)
    d.run(TIMEOUT - 0.1, send=False)
    assert d.last.v > 0.0  # within the timeout the last command stands
    d.run(0.2, send=False)
    assert any(c.stop for c in d.commands[-10:]) and d.last.v == 0.0
    d.run(1.0, forward=1.0)  # frames come back with the stick still pushed
    assert all(c.v == 0.0 for c in d.commands[-50:])


def test_stale_frames_and_the_estop_never_move_the_robot():
    d = active()
    d.run(0.2)
    d.c.on_remote(1.0, 0.0, True, d.now - 2 * TIMEOUT, d.now)  # an old frame
    d.run(0.5, send=False)
    assert all(c.v == 0.0 for c in d.commands)
    d.c.set_estop(True)
    d.run(1.0, forward=1.0)
    assert d.c.mode is Mode.AUTONOMOUS and all(c.v == 0.0 for c in d.commands[-50:])


def test_giving_back_stops_and_returns_to_autonomous():
    d = active()
    d.run(0.2)
    d.run(1.0, forward=1.0)
    d.c.set_remote_active(False)
    d.run(TICK, send=False)
    assert d.c.mode is Mode.AUTONOMOUS and d.last.stop
    assert d.c.source == "watch"
