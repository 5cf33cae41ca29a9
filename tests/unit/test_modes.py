"""The mode state machine (server/control/modes.py)."""

import pytest

from server.control.modes import Action, Mode, ModeMachine

OTHERS = ["up", "down", "left", "right"]


def test_starts_autonomous():
    machine = ModeMachine()
    assert machine.mode is Mode.AUTONOMOUS
    assert not machine.estop


def test_circle_toggles():
    machine = ModeMachine()
    first = machine.on_gesture("circle")
    assert first.mode is Mode.TELEOPERATED
    assert first.changed
    assert first.action is Action.TOGGLE_MODE
    assert first.refused is None
    second = machine.on_gesture("circle")
    assert second.mode is Mode.AUTONOMOUS
    assert second.changed
    assert machine.mode is Mode.AUTONOMOUS


@pytest.mark.parametrize("gesture", OTHERS + ["wave", ""])
@pytest.mark.parametrize("start", [Mode.AUTONOMOUS, Mode.TELEOPERATED])
def test_other_gestures_keep_the_mode(gesture, start):
    machine = ModeMachine()
    machine.request(start)
    transition = machine.on_gesture(gesture)
    assert transition.gesture == gesture
    assert transition.action is Action.NONE
    assert transition.mode is start
    assert not transition.changed
    assert transition.refused is None
    assert machine.mode is start


def test_estop_forces_autonomous():
    machine = ModeMachine()
    machine.on_gesture("circle")
    assert machine.mode is Mode.TELEOPERATED
    machine.set_estop(True)
    assert machine.mode is Mode.AUTONOMOUS
    assert machine.estop


def test_estop_refuses_a_gesture_that_would_leave_autonomous():
    machine = ModeMachine()
    machine.set_estop(True)
    transition = machine.on_gesture("circle")
    assert transition.refused == "estop"
    assert not transition.changed
    assert transition.mode is Mode.AUTONOMOUS
    assert machine.mode is Mode.AUTONOMOUS


def test_estop_refuses_the_experimenter_request():
    machine = ModeMachine()
    machine.set_estop(True)
    assert machine.request(Mode.TELEOPERATED) is False
    assert machine.mode is Mode.AUTONOMOUS
    assert machine.request(Mode.AUTONOMOUS) is True
    assert machine.mode is Mode.AUTONOMOUS


def test_estop_refuses_a_custom_teleoperate_gesture():
    machine = ModeMachine(actions={"up": Action.TELEOPERATE})
    machine.set_estop(True)
    transition = machine.on_gesture("up")
    assert transition.refused == "estop"
    assert machine.mode is Mode.AUTONOMOUS


@pytest.mark.parametrize("gesture", OTHERS)
def test_estop_does_not_refuse_gestures_that_stay_autonomous(gesture):
    machine = ModeMachine()
    machine.set_estop(True)
    assert machine.on_gesture(gesture).refused is None


def test_releasing_the_estop_allows_teleoperation_again():
    machine = ModeMachine()
    machine.set_estop(True)
    machine.set_estop(False)
    assert not machine.estop
    assert machine.mode is Mode.AUTONOMOUS  # releasing does not switch by itself
    assert machine.on_gesture("circle").mode is Mode.TELEOPERATED


def test_custom_action_map():
    machine = ModeMachine(actions={"up": Action.TELEOPERATE, "down": Action.AUTONOMOUS,
                                   "circle": Action.NONE})
    t = machine.on_gesture("up")
    assert (t.action, t.mode, t.changed) == (Action.TELEOPERATE, Mode.TELEOPERATED, True)
    t = machine.on_gesture("up")  # already there
    assert (t.mode, t.changed) == (Mode.TELEOPERATED, False)
    t = machine.on_gesture("circle")
    assert (t.action, t.mode, t.changed) == (Action.NONE, Mode.TELEOPERATED, False)
    t = machine.on_gesture("down")
    assert (t.action, t.mode, t.changed) == (Action.AUTONOMOUS, Mode.AUTONOMOUS, True)


def test_default_action_maps_are_independent():
    a, b = ModeMachine(), ModeMachine()
    a.actions["up"] = Action.TELEOPERATE
    assert b.on_gesture("up").mode is Mode.AUTONOMOUS


def test_request_switches_both_ways():
    machine = ModeMachine()
    assert machine.request(Mode.TELEOPERATED)
    assert machine.mode is Mode.TELEOPERATED
    assert machine.request(Mode.AUTONOMOUS)
    assert machine.mode is Mode.AUTONOMOUS


def test_modes_serialise_as_the_wire_strings():
    assert str(Mode.AUTONOMOUS) == "autonomous"
    assert str(Mode.TELEOPERATED) == "teleoperated"
