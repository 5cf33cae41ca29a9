"""Motion segmenter: cuts a fixed-rate sensor stream into segments of motion, one per
movement, so that each can be classified once after it has ended (segmented.py).

Energy per sample, from the channels present:

- six channels (accelerometer m/s^2, gyroscope rad/s; channels.py): the gyroscope's
  |w|^2 plus the dynamic acceleration |a - r|^2, each in the channel scale of
  channels.channel_scale (so 1 g and pi rad/s weigh the same);
- any other layout (a one- or three-axis accelerometer, in whatever units the set
  has): the dynamic acceleration alone, |x - r|^2 over all channels.

r is the rest posture: an exponential average of the accelerometer over REST_TAU_S,
updated while no segment is open, and while one is open only slowly (OPEN_TAU_S). The
energy is smoothed over SMOOTH_TAU_S. Hysteresis: a segment opens when the smoothed
energy rises above `on`, and closes once the wrist has been still below `off` for
`quiet_s`, still measured by the same energy about the posture of the last FAST_TAU_S
(wherever the wrist stopped: the driving tilt may have gone on, or the gesture ended in
another posture, which becomes the rest posture). It stays open at least `hold_s` (a
gesture's slow part may carry what tells it apart). It starts after the last sample
below ONSET x `off` before the opening (the motion's onset, at most ONSET_S before the
energy crossed `off`, and not before the previous segment's end) and ends at the last
sample in motion (jerk energy: see below). Both thresholds rise with the background
(an average of the energy while closed, over BACKGROUND_TAU_S), so that walking's
steady steps raise the bar instead of opening segment after segment. Segments shorter
than min_s are dropped; one longer than max_s is abandoned (nothing is returned for it)
and no segment opens until its motion has stopped.

Jerk energy (settings.energy == "jerk"): the squared second difference of every channel,
in the same channel scale, in place of the posture-relative energy. A posture change
(moving into a gesture's start, back to rest after it) is smooth and has little of it;
a gesture's sharp parts have much, so that its segment starts and ends where the sharp
motion does, not where the wrist began to move towards it. A segment's end is then its
last sample whose own energy is above END_SHARE of `on` (the smoothed energy trails a
sharp end by its decay), and `off` is higher (JERK_OFF) and the quiet shorter (JERK_QUIET_S), for a
decision soon after the gesture: a gesture split at a pause is joined again by
chaining. Which energy a set uses is chosen at the build, from how well each cuts the
set's own recordings (segmented.py).

The thresholds are a set's own (fit_settings: from its epochs' and its non-gesture
stretches' energies), not per data set by hand. push() is O(1) per sample: a few
float operations and one append; a closed segment's samples are copied out once.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from server.recognition.channels import IMU_CHANNEL_SCALE

REST_TAU_S = 0.5
OPEN_TAU_S = 3.0
SMOOTH_TAU_S = 0.04
BACKGROUND_TAU_S = 3.0
BACKGROUND_FACTOR = 3.0  # on and off at least this many times the background energy
ONSET = 0.25  # of `off`: a segment starts where the motion rose from this level...
ONSET_S = 0.2  # ...at most this much before it crossed `off`
FAST_TAU_S = 0.15  # the recent posture, about which an open segment's motion is measured
HOLD_SHARE = 0.8  # hold_s: of the shortest epochs' duration (their 10th percentile)
END_SHARE = 0.3  # jerk energy: a segment ends at its last sample above this of `on`
JERK_OFF = 10.0  # jerk energy: `off` is `on` over this (chaining joins what it splits)...
JERK_QUIET_S = 0.15  # ...and this quiet closes a segment: sooner decisions
ENERGIES = ("posture", "jerk")


@dataclass
class SegmenterSettings:
    on: float  # smoothed energy that opens a segment (units of the energy, notes)
    off: float  # below it the motion has stopped
    quiet_s: float = 0.25  # below `off` this long closes the segment
    min_s: float = 0.2
    max_s: float = 4.0
    pre_s: float = 0.0  # samples kept before the onset (context for the classifier)
    post_s: float = 0.0
    hold_s: float = 0.0  # a segment stays open at least this long (a gesture's slow part)
    energy: str = "posture"  # or "jerk" (module notes)
    chain_s: float = 0.0  # segments this close may be one gesture (segmented.py)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> SegmenterSettings:
        numbers = {k: float(v) for k, v in data.items() if k != "energy"}
        return cls(**numbers, energy=str(data.get("energy", "posture")))

    def __post_init__(self) -> None:
        if self.energy not in ENERGIES:
            raise ValueError(f"segmenter energy {self.energy!r}: known energies are "
                             f"{', '.join(ENERGIES)}")
        if not (0.0 < self.off <= self.on) or not math.isfinite(self.on):
            raise ValueError(f"segmenter thresholds: need 0 < off <= on, got on={self.on}, "
                             f"off={self.off}")
        if not 0.0 < self.min_s < self.max_s:
            raise ValueError(f"segmenter durations: need 0 < min_s < max_s, got "
                             f"{self.min_s}, {self.max_s}")


@dataclass(frozen=True)
class Segment:
    start: int  # index of the first sample since the last reset
    end: int  # one past the last
    t_start: float  # s
    t_end: float  # s, time of the last sample
    samples: np.ndarray  # (end - start, channels)
    # The samples since the previous segment's end, when it ended at most chain_s before
    # this one began (segmented.py joins the two into one candidate); None otherwise.
    gap: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


def _alpha(tau_s: float, rate_hz: float) -> float:
    return 1.0 - math.exp(-1.0 / (tau_s * rate_hz))


class MotionEnergy:
    """The segmenter's per-sample energy (module notes), O(1) per sample."""

    def __init__(self, channels: int, rate_hz: float, kind: str = "posture") -> None:
        self.channels = channels
        self.jerk = kind == "jerk"
        self.imu = channels == len(IMU_CHANNEL_SCALE)
        self.accel = 3 if self.imu else channels
        self.scale = (IMU_CHANNEL_SCALE if self.imu else np.ones(channels)).tolist()
        self._rest_alpha = _alpha(REST_TAU_S, rate_hz)
        self._open_alpha = _alpha(OPEN_TAU_S, rate_hz)
        self._smooth_alpha = _alpha(SMOOTH_TAU_S, rate_hz)
        self._fast_alpha = _alpha(FAST_TAU_S, rate_hz)
        self.reset()

    def reset(self) -> None:
        self.rest: list[float] | None = None
        self.fast: list[float] = []
        self._previous: list[float] | None = None  # the last two samples (jerk)
        self._before: list[float] | None = None
        self.smoothed = 0.0
        self.motion = 0.0  # the same energy about the recent posture (FAST_TAU_S)
        self.raw = 0.0  # jerk: this sample's energy, before smoothing

    def settle(self) -> None:
        """The posture now is the rest posture (a segment has just closed)."""
        if self.rest is not None:
            self.rest = list(self.fast)

    def push(self, sample: Sequence[float], moving: bool) -> float:
        """The smoothed energy after this sample; moving: a segment is open (the rest
        posture then follows only slowly)."""
        scale, accel = self.scale, self.accel
        if len(sample) != self.channels:
            raise ValueError(f"sample has {len(sample)} channels, the segmenter "
                             f"{self.channels}")
        if self.jerk:
            return self._push_jerk(sample)
        if self.rest is None:
            self.rest = [sample[c] * scale[c] for c in range(accel)]
            self.fast = list(self.rest)
        rest, fast, fast_alpha = self.rest, self.fast, self._fast_alpha
        alpha = self._open_alpha if moving else self._rest_alpha
        energy = motion = 0.0
        for c in range(accel):
            value = sample[c] * scale[c]
            d = value - rest[c]
            energy += d * d
            rest[c] += alpha * d
            d = value - fast[c]
            motion += d * d
            fast[c] += fast_alpha * d
        for c in range(accel, self.channels):
            value = sample[c] * scale[c]
            energy += value * value
            motion += value * value
        self.smoothed += self._smooth_alpha * (energy - self.smoothed)
        self.motion += self._smooth_alpha * (motion - self.motion)
        return self.smoothed

    def _push_jerk(self, sample: Sequence[float]) -> float:
        scale = self.scale
        now = [sample[c] * scale[c] for c in range(self.channels)]
        previous = self._previous if self._previous is not None else now
        before = self._before if self._before is not None else previous
        energy = 0.0
        for c in range(self.channels):
            d = now[c] - 2.0 * previous[c] + before[c]
            energy += d * d
        self._before, self._previous = previous, now
        self.raw = energy
        self.smoothed += self._smooth_alpha * (energy - self.smoothed)
        self.motion = self.smoothed
        return self.smoothed


class MotionSegmenter:
    """Push fixed-rate samples; get a Segment when one closes (module notes)."""

    def __init__(self, channels: int, rate_hz: float, settings: SegmenterSettings) -> None:
        self.channels = channels
        self.rate_hz = rate_hz
        self.settings = settings
        self.energy = MotionEnergy(channels, rate_hz, settings.energy)
        self._quiet = max(1, int(round(settings.quiet_s * rate_hz)))
        self._min = max(2, int(round(settings.min_s * rate_hz)))
        self._max = int(round(settings.max_s * rate_hz))
        self._pre = int(round(settings.pre_s * rate_hz))
        self._post = int(round(settings.post_s * rate_hz))
        self._onset = int(round(ONSET_S * rate_hz))
        self._hold = int(round(settings.hold_s * rate_hz))
        self._chain = int(round(settings.chain_s * rate_hz))
        self._background_alpha = _alpha(BACKGROUND_TAU_S, rate_hz)
        # Enough history for the longest segment with its context and quiet tail.
        self._history: deque = deque(maxlen=self._max + self._pre + self._quiet
                                     + self._post + self._chain + 2)
        self.reset()

    def reset(self) -> None:
        self.energy.reset()
        self._history.clear()
        self._count = 0
        self._open = False
        self._abandoned = False
        self._start = 0
        self._last_active = 0
        self._last_still = -1
        self._last_quiet = -1
        self._last_end = -1
        self._returned_end = -1  # one past the last segment returned
        self._last_strong = 0
        self._background = 0.0
        self.level = 0.0  # the last smoothed energy (for plots and tests)

    @property
    def count(self) -> int:
        return self._count

    @property
    def is_open(self) -> bool:
        return self._open

    def thresholds(self) -> tuple[float, float]:
        """(on, off) now, raised by the background."""
        floor = BACKGROUND_FACTOR * self._background
        return max(self.settings.on, floor), max(self.settings.off, floor)

    def push(self, sample: Sequence[float], t: float) -> Segment | None:
        """One fixed-rate sample at t (s); the segment it closes, if any."""
        index = self._count
        self._count += 1
        level = self.energy.push(sample, self._open)
        self._history.append((t, sample, level))
        self.level = level
        on, off = self.thresholds()
        if not self._open:
            if level < off:
                self._last_quiet = index
            if level < ONSET * off:
                self._last_still = index
            if level > on and not self._abandoned:
                self._open = True
                # From the onset, unless the wrist never stilled since the last segment.
                self._start = max(self._last_still, self._last_quiet - self._onset,
                                  self._last_end) + 1
                self._last_active = self._last_strong = index
                return None
            if self._abandoned and index - self._last_active >= self._quiet:
                self._abandoned = False
            if level > off:
                self._last_active = index
            self._background += self._background_alpha * (level - self._background)
            return None
        # Open, it closes when the wrist is still, wherever it is (the driving tilt may
        # have gone on, or the gesture ended in another posture).
        if self.energy.motion >= off:
            self._last_active = index
            if self.energy.raw >= END_SHARE * self.settings.on:
                self._last_strong = index
            if index - self._start + 1 > self._max:
                self._open, self._abandoned = False, True
            return None
        if index - self._last_active < self._quiet + self._post \
                or index - self._start < self._hold:
            return None
        self._open = False
        self._last_quiet = index
        self.energy.settle()
        last = self._last_strong if self.energy.jerk else self._last_active
        end = max(last + 1, self._start + self._hold)
        self._last_end = end - 1
        start = max(0, self._start - self._pre)
        end += self._post
        if end - self._start < self._min + self._post:
            return None
        return self._cut(start, end)

    def _cut(self, start: int, end: int) -> Segment:
        first = self._count - len(self._history)
        start = max(start, first)
        rows = [self._history[i - first] for i in range(start, end)]
        samples = np.array([r[1] for r in rows], dtype=float).reshape(len(rows), -1)
        gap = None
        previous = self._returned_end
        if self._chain and previous >= max(first, 0) and start - previous <= self._chain:
            between = [self._history[i - first][1] for i in range(previous, start)]
            gap = np.array(between, dtype=float).reshape(len(between), self.channels)
        self._returned_end = end
        return Segment(start, end, float(rows[0][0]), float(rows[-1][0]), samples, gap)


def segment_all(samples: np.ndarray, rate_hz: float, settings: SegmenterSettings,
                t0: float = 0.0) -> list[Segment]:
    """Every segment of a whole (n, channels) fixed-rate stream."""
    samples = np.asarray(samples, dtype=float).reshape(len(samples), -1)
    segmenter = MotionSegmenter(samples.shape[1], rate_hz, settings)
    out = []
    for i, row in enumerate(samples.tolist()):
        segment = segmenter.push(row, t0 + i / rate_hz)
        if segment is not None:
            out.append(segment)
    return out


def energy_of(samples: np.ndarray, rate_hz: float, kind: str = "posture") -> np.ndarray:
    """The smoothed energy of every sample of a stream, the rest posture tracked as
    when no segment is open."""
    samples = np.asarray(samples, dtype=float).reshape(len(samples), -1)
    energy = MotionEnergy(samples.shape[1], rate_hz, kind)
    return np.array([energy.push(row, False) for row in samples.tolist()])


def fit_settings(epochs: Sequence[np.ndarray], null_stretches: Sequence[np.ndarray],
                 rate_hz: float, energy: str = "posture", on_scale: float = 1.0
                 ) -> SegmenterSettings:
    """Thresholds from a set's data: `on` between the non-gesture stretches' high
    energy (99th percentile) and the epochs' typical peak (their 20th percentile
    peak), at their geometric mean, so that it is as far from either in ratio; `off`
    twice the non-gesture stretches' 90th percentile, within a fiftieth and a quarter
    of `on`. Durations from the epochs'
    (their longest twice over at most). energy: which (module notes); with jerk, no hold
    (a gesture's slow parts are joined by chaining, segmented.py), `off` on/JERK_OFF
    but above the non-gesture stretches' high jerk (twice their 99th percentile: still
    is then still), at most half of `on`. on_scale: `on` that many times lower or
    higher (segmented.py tries several for the jerk energy), a lower one not under
    four times the stretches' 99th percentile."""
    if energy not in ENERGIES:
        raise ValueError(f"segmenter energy {energy!r}: known energies are "
                         f"{', '.join(ENERGIES)}")
    peaks = [float(energy_of(e, rate_hz, energy).max()) for e in epochs if len(e) >= 3]
    if not peaks:
        raise ValueError("segmenter: no epochs to set its thresholds from")
    gesture = float(np.percentile(peaks, 20))
    null = np.concatenate([energy_of(s, rate_hz, energy)[int(rate_hz):] for s in null_stretches
                           if len(s) > 2 * rate_hz] or [np.zeros(0)])
    if len(null):
        high = float(np.percentile(null, 99))
        on = math.sqrt(max(high, gesture * 1e-3) * gesture)
        # Low enough to keep a gesture's slow part (its information may be there), above
        # most non-gesture motion.
        off = min(on / 4.0, max(2.0 * float(np.percentile(null, 90)), on / 50.0))
    else:
        on, off = gesture / 10.0, gesture / 40.0
    if not (on > 0 and math.isfinite(on)):
        raise ValueError("segmenter: the epochs have no motion energy")
    if on_scale < 1.0 and len(null):
        # Not into the non-gesture stretches' jerk: lower bars than this open on noise.
        on = max(on * on_scale, min(on, 4.0 * float(np.percentile(null, 99))))
    else:
        on *= on_scale
    lengths = [len(e) / rate_hz for e in epochs]
    longest = max(2.0, 2.0 * max(lengths))
    if energy == "jerk":
        noise = 2.0 * float(np.percentile(null, 99)) if len(null) else 0.0
        return SegmenterSettings(on=on, off=min(on / 2.0, max(on / JERK_OFF, noise)),
                                 quiet_s=JERK_QUIET_S,
                                 max_s=longest, energy=energy)
    return SegmenterSettings(on=on, off=min(off * on_scale, on), max_s=longest,
                             energy=energy,
                             hold_s=HOLD_SHARE * float(np.percentile(lengths, 10)))
