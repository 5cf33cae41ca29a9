"""Trial telemetry, packed compactly: one row per control tick of (t, mode, v, omega, x,
y, theta, roll, pitch), stored as little-endian float32 columns compressed with zlib.

t is seconds since the trial started (float32 keeps 0.1 ms resolution past an hour);
mode is 1.0 when teleoperated, else 0.0; v in m/s, omega in rad/s, pose in m and rad,
wrist roll and pitch in rad. About 1.8 kB/s before compression at 50 Hz.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

COLUMNS = ("t", "mode", "v", "omega", "x", "y", "theta", "roll", "pitch")
_DTYPE = np.dtype("<f4")


def pack(rows: Sequence[Sequence[float]]) -> bytes:
    """Rows of len(COLUMNS) floats -> compressed column-major float32 bytes."""
    array = np.asarray(rows, dtype=_DTYPE).reshape(-1, len(COLUMNS))
    return zlib.compress(np.ascontiguousarray(array.T).tobytes(), 6)


def unpack(data: bytes) -> np.ndarray:
    """The inverse of pack: an (n, len(COLUMNS)) float32 array."""
    flat = np.frombuffer(zlib.decompress(data), dtype=_DTYPE)
    if flat.size % len(COLUMNS):
        raise ValueError(f"telemetry chunk of {flat.size} values is not a multiple of "
                         f"{len(COLUMNS)} columns")
    return flat.reshape(len(COLUMNS), -1).T


def concatenate(chunks: Sequence[bytes]) -> np.ndarray:
    """A trial's chunks, in order, as one array."""
    if not chunks:
        return np.zeros((0, len(COLUMNS)), dtype=_DTYPE)
    return np.concatenate([unpack(chunk) for chunk in chunks])
