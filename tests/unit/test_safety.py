"""The safety layer's parts (server/control/safety.py): dead man and interlock."""

import pytest

from server.control.safety import Arming, DeadMan, Interlock, SafetySettings


def test_dead_man_is_stale_until_fed():
    dm = DeadMan(0.5)
    assert dm.stale(0.0)
    dm.feed(10.0)
    assert not dm.stale(10.0)
    assert not dm.stale(10.5)
    assert dm.stale(10.51)


def test_dead_man_keeps_the_newest_stamp():
    dm = DeadMan(0.5)
    dm.feed(10.0)
    dm.feed(9.0)  # an older sample arriving late does not rewind it
    assert dm.last_fresh == 10.0
    assert not dm.stale(10.4)


@pytest.mark.parametrize("age, fresh", [(0.0, True), (0.3, True), (0.5, True), (0.51, False),
                                        (5.0, False)])
def test_dead_man_freshness(age, fresh):
    assert DeadMan(0.5).is_fresh(100.0, 100.0 + age) is fresh


def test_dead_man_reset():
    dm = DeadMan(0.5)
    dm.feed(1.0)
    dm.reset()
    assert dm.stale(1.0)


def test_interlock_captures_only_after_settle_time_of_stillness():
    lock = Interlock(SafetySettings(settle_time=0.3, still_rate=0.4))
    assert lock.state is Arming.OFF and not lock.armed
    lock.engage()
    assert lock.state is Arming.SETTLING
    t = 0.0
    # Moving: never captures.
    for _ in range(50):
        assert not lock.settle(t, 2.0)
        t += 0.02
    # Still: captures once 0.3 s have passed.
    start = t
    while not lock.settle(t, 0.1):
        t += 0.02
        assert t - start < 1.0
    assert t - start == pytest.approx(0.3, abs=0.021)
    assert lock.armed


def test_interlock_motion_restarts_the_stillness_count():
    lock = Interlock(SafetySettings(settle_time=0.3, still_rate=0.4))
    lock.engage()
    assert not lock.settle(0.0, 0.0)
    assert not lock.settle(0.25, 0.0)
    assert not lock.settle(0.26, 1.0)  # a twitch
    assert not lock.settle(0.3, 0.0)
    assert not lock.settle(0.55, 0.0)
    assert lock.settle(0.6, 0.0)


def test_interlock_after_stale_waits_for_neutral():
    lock = Interlock(SafetySettings())
    lock.engage()
    lock.settle(0.0, 0.0)
    lock.settle(1.0, 0.0)
    assert lock.armed
    lock.on_stale()
    assert lock.state is Arming.WAIT_NEUTRAL
    lock.check_neutral(False)
    assert not lock.armed
    lock.check_neutral(True)
    assert lock.armed


def test_interlock_stale_while_settling_does_not_arm():
    lock = Interlock(SafetySettings())
    lock.engage()
    lock.on_stale()
    lock.check_neutral(True)
    assert lock.state is Arming.SETTLING


def test_interlock_disengage():
    lock = Interlock(SafetySettings())
    lock.engage()
    lock.settle(0.0, 0.0)
    lock.settle(1.0, 0.0)
    lock.disengage()
    assert lock.state is Arming.OFF
    lock.check_neutral(True)
    assert not lock.armed
