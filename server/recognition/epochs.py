"""Automatic epoch proposals in a prompted recording: where each repetition begins and
ends, from the onset and offset of motion energy after its prompt.

The experimenter then accepts, rejects or adjusts each proposal (the original selected
epochs by hand). Motion energy per fixed-rate sample: the angular rate's magnitude plus
the accelerometer's deviation from its slow (gravity) component, in g, smoothed over
0.1 s. Within each prompt's slot the noise floor is the slot's 20th percentile; the
epoch spans from the first to the last sample above floor + 15 % of (peak - floor)
(a flick's energy dips where it turns back, so not just the longest run), widened by a
margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.sensing.attitude import STANDARD_GRAVITY


@dataclass(frozen=True)
class EpochProposal:
    gesture: str
    start_ms: float
    end_ms: float
    found: bool  # False: no motion stood out in the slot; the whole slot is proposed


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return values
    kernel = np.ones(width) / width
    return np.convolve(values, kernel, mode="same")


def motion_energy(samples: np.ndarray, rate_hz: float) -> np.ndarray:
    """(n,) motion energy of (n, 6) fixed-rate samples (accel m/s^2, gyro rad/s)."""
    accel, gyro = samples[:, :3], samples[:, 3:6]
    slow = np.column_stack([_smooth(accel[:, c], max(1, int(0.5 * rate_hz)))
                            for c in range(3)])
    dynamic = np.linalg.norm(accel - slow, axis=1) / STANDARD_GRAVITY
    return _smooth(np.linalg.norm(gyro, axis=1) + dynamic, max(1, int(0.1 * rate_hz)))


def propose_epochs(times_ms: np.ndarray, samples: np.ndarray,
                   prompts: list[tuple[str, float]], rate_hz: float = 50.0,
                   margin_ms: float = 150.0, min_rise: float = 0.5) -> list[EpochProposal]:
    """One proposal per prompt (gesture, prompt time in ms), within the prompt's slot (up
    to the next prompt, or the end of the recording)."""
    if len(times_ms) != len(samples):
        raise ValueError("times and samples differ in length")
    energy = motion_energy(samples, rate_hz)
    proposals = []
    for i, (gesture, at) in enumerate(prompts):
        slot_end = prompts[i + 1][1] if i + 1 < len(prompts) else float(times_ms[-1])
        slot_end = max(slot_end, at)  # stopped right after a prompt: an empty slot
        inside = np.nonzero((times_ms >= at) & (times_ms < slot_end))[0]
        if inside.size < 3:
            proposals.append(EpochProposal(gesture, at, slot_end, False))
            continue
        slot = energy[inside]
        floor, peak = float(np.percentile(slot, 20)), float(slot.max())
        if peak - floor < min_rise:
            proposals.append(EpochProposal(gesture, at, slot_end, False))
            continue
        above = np.nonzero(slot > floor + 0.15 * (peak - floor))[0]
        start = max(at, float(times_ms[inside[above[0]]]) - margin_ms)
        end = min(slot_end, float(times_ms[inside[above[-1]]]) + margin_ms)
        proposals.append(EpochProposal(gesture, start, end, True))
    return proposals
