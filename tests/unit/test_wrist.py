"""Wrist angles relative to neutral (server/sensing/wrist.py).

Attitudes are built with scipy rotations taking the watch frame to the world frame: the
accelerometer at rest reads the world 'up' in the watch frame, R^T z (docs/design.md: rolled
by +phi about x it reads (0, sin phi, cos phi) g).
"""

import math

import pytest
from scipy.spatial.transform import Rotation

from server.sensing.wrist import WristAngles, WristSettings

FLAT = Rotation.identity()


def up_of(rotation):
    return tuple(float(c) for c in rotation.inv().apply([0.0, 0.0, 1.0]))


def about(axis, degrees):
    return Rotation.from_euler(axis, degrees, degrees=True)


def relative_deg(angles, rotation):
    roll, pitch = angles.relative(up_of(rotation))
    return math.degrees(roll), math.degrees(pitch)


@pytest.mark.parametrize("neutral", [FLAT, about("y", 30), about("x", -25),
                                     Rotation.from_euler("xy", [20, -35], degrees=True)])
def test_relative_is_zero_at_neutral(neutral):
    angles = WristAngles()
    angles.set_neutral(up_of(neutral))
    assert angles.relative(up_of(neutral)) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_default_neutral_is_flat():
    angles = WristAngles()
    assert angles.relative(up_of(FLAT)) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert relative_deg(angles, about("x", 20)) == pytest.approx((20.0, 0.0), abs=1e-9)


def test_neutral_need_not_be_normalised():
    angles = WristAngles()
    up = up_of(about("y", 30))
    angles.set_neutral(tuple(9.81 * c for c in up))
    assert angles.relative(up) == pytest.approx((0.0, 0.0), abs=1e-9)


@pytest.mark.parametrize("neutral", [about("y", 30), about("x", 30), about("y", -40)],
                         ids=["pitched30", "rolled30", "pitched-40"])
@pytest.mark.parametrize("axis, degrees", [("x", 20), ("x", -20), ("x", 45),
                                           ("y", 20), ("y", -30)])
def test_motion_about_one_watch_axis_from_a_tilted_neutral_reads_on_that_axis_only(
        neutral, axis, degrees):
    """From a non-flat neutral, rolling about the watch's own x axis is pure roll and
    pitching about its own y axis is pure pitch (docs/design.md: roll is the rotation about
    the watch's x axis, measured from neutral; no coupling)."""
    angles = WristAngles()
    angles.set_neutral(up_of(neutral))
    roll, pitch = relative_deg(angles, neutral * about(axis, degrees))  # intrinsic: watch axis
    expected = (degrees, 0.0) if axis == "x" else (0.0, degrees)
    assert (roll, pitch) == pytest.approx(expected, abs=0.5)


def test_pitched_neutral_then_roll_20_degrees_reads_roll_20_pitch_0():
    """The issue's example: neutral pitched 30 deg, then rolled 20 deg about the watch x
    axis."""
    angles = WristAngles()
    neutral = about("y", 30)
    angles.set_neutral(up_of(neutral))
    roll, pitch = relative_deg(angles, neutral * about("x", 20))
    assert roll == pytest.approx(20.0, abs=0.5)
    assert pitch == pytest.approx(0.0, abs=0.5)


@pytest.mark.parametrize("degrees", [5, 20, 45, 70])
def test_right_hand_positive_roll_and_pitch_are_positive(degrees):
    angles = WristAngles(WristSettings(hand="right"))
    assert relative_deg(angles, about("x", degrees)) == pytest.approx((degrees, 0.0), abs=1e-9)
    assert relative_deg(angles, about("y", degrees)) == pytest.approx((0.0, degrees), abs=1e-9)
    assert relative_deg(angles, about("x", -degrees)) == pytest.approx((-degrees, 0.0),
                                                                       abs=1e-9)
    assert relative_deg(angles, about("y", -degrees)) == pytest.approx((0.0, -degrees),
                                                                       abs=1e-9)


@pytest.mark.parametrize("degrees", [10, -35])
def test_left_hand_keeps_roll_and_flips_pitch(degrees):
    right = WristAngles(WristSettings(hand="right"))
    left = WristAngles(WristSettings(hand="left"))
    for rotation in (about("x", degrees), about("y", degrees),
                     Rotation.from_euler("yx", [degrees, 15], degrees=True)):
        r_roll, r_pitch = relative_deg(right, rotation)
        l_roll, l_pitch = relative_deg(left, rotation)
        assert l_roll == pytest.approx(r_roll, abs=1e-9)
        assert l_pitch == pytest.approx(-r_pitch, abs=1e-9)
    assert relative_deg(left, about("y", degrees)) == pytest.approx((0.0, -degrees), abs=1e-9)


@pytest.mark.parametrize("hand", ["right", "left"])
@pytest.mark.parametrize("invert_roll, invert_pitch", [(False, False), (True, False),
                                                       (False, True), (True, True)])
def test_inversion_flips_each_axis(hand, invert_roll, invert_pitch):
    plain = WristAngles(WristSettings(hand=hand))
    inverted = WristAngles(WristSettings(hand=hand, invert_roll=invert_roll,
                                         invert_pitch=invert_pitch))
    rotation = Rotation.from_euler("yx", [-22, 31], degrees=True)
    p_roll, p_pitch = relative_deg(plain, rotation)
    i_roll, i_pitch = relative_deg(inverted, rotation)
    assert abs(p_roll) > 10 and abs(p_pitch) > 10
    assert i_roll == pytest.approx(-p_roll if invert_roll else p_roll, abs=1e-9)
    assert i_pitch == pytest.approx(-p_pitch if invert_pitch else p_pitch, abs=1e-9)


def test_settings_signs():
    assert (WristSettings().roll_sign, WristSettings().pitch_sign) == (1.0, 1.0)
    assert WristSettings(hand="left").pitch_sign == -1.0
    assert WristSettings(hand="left", invert_pitch=True).pitch_sign == 1.0
    assert WristSettings(invert_roll=True).roll_sign == -1.0


@pytest.mark.parametrize("hand", ["Right", "both", "", "l", None])
def test_invalid_hand_raises_naming_hand(hand):
    with pytest.raises(ValueError, match="hand"):
        WristSettings(hand=hand)


def test_upside_down_neutral_is_handled():
    angles = WristAngles()
    neutral = about("x", 180)
    angles.set_neutral(up_of(neutral))
    assert angles.relative(up_of(neutral)) == pytest.approx((0.0, 0.0), abs=1e-9)
    roll, pitch = relative_deg(angles, neutral * about("x", 15))
    assert abs(roll) == pytest.approx(15.0, abs=1e-6)
    assert pitch == pytest.approx(0.0, abs=1e-6)
