"""Wrist angles relative to a neutral attitude, with hand and per-axis inversion settings.

Roll and pitch are measured from the neutral attitude captured when Teleoperated is
entered: the current 'up' vector is expressed in a frame in which the neutral 'up' is
straight up (the smallest rotation that takes one to the other), so a neutral that is
not flat does not couple roll into pitch. With the right-wrist setting positive roll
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

from server.sensing.attitude import roll_pitch_from_up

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


def _rotation_taking_to_z(n: Vector3) -> tuple[Vector3, Vector3, Vector3]:
    """Rows of the smallest rotation matrix taking unit vector n to (0, 0, 1) (Rodrigues)."""
    nx, ny, nz = n
    # axis = n x z = (ny, -nx, 0), sin = |axis|, cos = nz
    c = nz
    if c < -1.0 + 1e-9:
        # Upside down neutral: rotate by pi about x.
        return (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)
    kx, ky = ny, -nx
    f = 1.0 / (1.0 + c)
    return (
        (c + kx * kx * f, kx * ky * f, ky),
        (kx * ky * f, c + ky * ky * f, -kx),
        (-ky, kx, c),
    )


class WristAngles:
    """Turns the filter's 'up' vector into control roll and pitch, relative to neutral."""

    def __init__(self, settings: WristSettings | None = None) -> None:
        self.settings = settings or WristSettings()
        self._to_neutral = _rotation_taking_to_z((0.0, 0.0, 1.0))
        self.neutral_up: Vector3 = (0.0, 0.0, 1.0)

    def set_neutral(self, up: Vector3) -> None:
        norm = math.sqrt(up[0] ** 2 + up[1] ** 2 + up[2] ** 2)
        self.neutral_up = (up[0] / norm, up[1] / norm, up[2] / norm)
        self._to_neutral = _rotation_taking_to_z(self.neutral_up)

    def relative(self, up: Vector3) -> tuple[float, float]:
        """Control (roll, pitch) in radians: signed per the settings, from neutral."""
        r0, r1, r2 = self._to_neutral
        ux = r0[0] * up[0] + r0[1] * up[1] + r0[2] * up[2]
        uy = r1[0] * up[0] + r1[1] * up[1] + r1[2] * up[2]
        uz = r2[0] * up[0] + r2[1] * up[1] + r2[2] * up[2]
        roll, pitch = roll_pitch_from_up(ux, uy, uz)
        return roll * self.settings.roll_sign, pitch * self.settings.pitch_sign
