"""Wrist angles relative to a neutral attitude, with hand and per-axis inversion settings.

Roll and pitch are measured from the neutral attitude captured when Teleoperated is
entered, as the watch's own rotations (pitch about its y axis, then roll about its x
axis) that take the neutral 'up' vector to the current one, so a neutral that is not
flat does not couple roll into pitch. With the right-wrist setting positive roll
drives forward and positive pitch turns left; each axis can be inverted on top.

The left-wrist setting mirrors the body, so that the same anatomical motion gives the
same command on either wrist. A watch is read with its screen upright on either wrist,
so its x axis points to the elbow on the right wrist and to the hand on the left, and
its y axis to the little-finger side on both. Pronation (little finger up) is then a
positive roll on both wrists, while raising the hand is a positive pitch on the right
wrist and a negative one on the left: the left setting flips pitch only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vector3 = tuple[float, float, float]


@dataclass
class WristSettings:
    hand: str = "right"
    invert_roll: bool = False
    invert_pitch: bool = False

    def __post_init__(self) -> None:
        if self.hand not in ("right", "left"):
            raise ValueError(f"hand: must be 'right' or 'left', not {self.hand!r}")

    @property
    def roll_sign(self) -> float:
        return -1.0 if self.invert_roll else 1.0

    @property
    def pitch_sign(self) -> float:
        sign = 1.0 if self.hand == "right" else -1.0
        return -sign if self.invert_pitch else sign


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def relative_pitch_roll(neutral: Vector3, up: Vector3) -> tuple[float, float]:
    """(pitch, roll) of the rotation from neutral to now: pitch p about the watch's y axis,
    then roll r about its (new) x axis, from the unit 'up' vectors at neutral and now.

    With the watch turned by R = R_y(p) R_x(r) from neutral, up reads u = R^T n. Its x
    component is n_x cos p - n_z sin p = rho sin(beta - p), which gives p; the remaining
    rotation about x turns (n_y, m_z) into (u_y, u_z), which gives r. A motion about one
    watch axis so reads on that axis only, whatever the neutral's tilt.
    """
    nx, ny, nz = neutral
    ux, uy, uz = up
    rho = math.hypot(nx, nz)
    if rho < 1e-9:
        # Neutral on its side (up along y): pitch is unobservable from gravity.
        return 0.0, _wrap(math.atan2(uy, uz) - math.atan2(ny, nz))
    beta = math.atan2(nx, nz)
    a = math.asin(max(-1.0, min(1.0, ux / rho)))
    first, second = _wrap(beta - a), _wrap(beta - math.pi + a)
    pitch = first if abs(first) <= abs(second) else second
    mz = math.sin(pitch) * nx + math.cos(pitch) * nz
    roll = _wrap(math.atan2(uy, uz) - math.atan2(ny, mz))
    return pitch, roll


class WristAngles:
    """Turns the filter's 'up' vector into control roll and pitch, relative to neutral."""

    def __init__(self, settings: WristSettings | None = None) -> None:
        self.settings = settings or WristSettings()
        self.neutral_up: Vector3 = (0.0, 0.0, 1.0)

    def set_neutral(self, up: Vector3) -> None:
        norm = math.sqrt(up[0] ** 2 + up[1] ** 2 + up[2] ** 2)
        self.neutral_up = (up[0] / norm, up[1] / norm, up[2] / norm)

    def relative(self, up: Vector3) -> tuple[float, float]:
        """Control (roll, pitch) in radians: signed per the settings, from neutral."""
        pitch, roll = relative_pitch_roll(self.neutral_up, up)
        return roll * self.settings.roll_sign, pitch * self.settings.pitch_sign
