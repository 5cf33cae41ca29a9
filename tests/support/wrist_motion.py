"""A wrist for the watch page in Chromium: a loop in the page dispatches W3C devicemotion
events at 50 Hz by itself, so the stream never stops while the test thinks, polls or
waits (the server's dead man would stop the robot after 0.5 s of silence).

What it streams is set from the test: rows to play first (a Circle from
tests/support/streams.py, say) and then a wrist attitude (roll, pitch) that the page
moves to at a wrist's pace, as accelerometer and gyroscope readings that agree with each
other. Roll and pitch are the watch's own rotations from face up, pitch about its y axis
then roll about its x axis (server/sensing/wrist.py): the accelerometer then reads
g (-sin p, sin r cos p, cos r cos p) and the gyroscope (r', p' cos r, -p' sin r), plus a
watch's sensor noise.

    wrist = Wrist(page)           # streaming face up, still
    wrist.play(circle_stream())   # a Circle, then still again
    wrist.tilt(roll, pitch)       # radians; the page gets there at SLEW_RATE
"""

from __future__ import annotations

import math

import numpy as np
from playwright.sync_api import Page

RATE_HZ = 50.0
# rad/s: how fast the page's wrist turns to a new attitude; a slow, deliberate tilt, far
# from the flick of a gesture, so the recognizer never takes driving for one.
SLEW_RATE = 1.5
ACCEL_NOISE = 0.05  # m/s^2, as tests/support/streams.py's streams
GYRO_NOISE = 0.01  # rad/s
STANDARD_GRAVITY = 9.80665

WRIST_LOOP = """
([periodMs, slew, g, accelNoise, gyroNoise]) => {
  if (window.__wrist) clearInterval(window.__wrist.timer);
  const deg = 180 / Math.PI;
  const noise = (sigma) => sigma * (Math.random() + Math.random() + Math.random() - 1.5) * 2;
  const w = {target: [0, 0], attitude: [0, 0], rows: [], rowsFrom: 0, played: 0, playTimes: [],
             dispatched: 0, last: performance.now()};
  const dispatch = (ax, ay, az, gx, gy, gz) => {
    window.dispatchEvent(new DeviceMotionEvent('devicemotion', {
      accelerationIncludingGravity: {x: ax, y: ay, z: az},
      acceleration: {x: 0, y: 0, z: 0},
      rotationRate: {alpha: gz * deg, beta: gx * deg, gamma: gy * deg},
      interval: periodMs}));
    w.dispatched += 1;
  };
  w.timer = setInterval(() => {
    const now = performance.now();
    const dt = Math.max(1e-3, (now - w.last) / 1000);
    w.last = now;
    // Rows play by the clock, not one a tick: a loaded page's timer fires late, and the
    // motion must keep its speed (the page stamps each event with its own time). What
    // is dispatched is the motion at this moment, between two rows.
    const at = (now - w.rowsFrom) / periodMs;
    if (w.rows.length && at < w.rows.length - 1) {
      const i = Math.max(0, Math.floor(at)), f = Math.max(0, at - i);
      const a = w.rows[i], b = w.rows[i + 1];
      dispatch(...a.map((x, k) => x + f * (b[k] - x)));
      w.played = i + 1;
      w.playTimes.push(now);
      return;
    }
    if (w.rows.length) { w.played = w.rows.length; w.rows = []; }
    // Towards the target at the slew rate; the gyroscope reads the turn actually made.
    const [r0, p0] = w.attitude;
    const step = (from, to) => from + Math.max(-slew * dt, Math.min(slew * dt, to - from));
    const r = step(r0, w.target[0]), p = step(p0, w.target[1]);
    w.attitude = [r, p];
    const dr = (r - r0) / dt, dp = (p - p0) / dt;
    dispatch(g * -Math.sin(p) + noise(accelNoise),
             g * Math.sin(r) * Math.cos(p) + noise(accelNoise),
             g * Math.cos(r) * Math.cos(p) + noise(accelNoise),
             dr + noise(gyroNoise),
             dp * Math.cos(r) + noise(gyroNoise),
             -dp * Math.sin(r) + noise(gyroNoise));
  }, periodMs);
  window.__wrist = w;
}
"""


class Wrist:
    """The page's wrist loop (started on construction) and the test's hold on it."""

    def __init__(self, page: Page) -> None:
        self.page = page
        page.evaluate(WRIST_LOOP, [1000.0 / RATE_HZ, SLEW_RATE, STANDARD_GRAVITY,
                                   ACCEL_NOISE, GYRO_NOISE])

    def play(self, rows: np.ndarray) -> None:
        """Play (n, 6) rows (ax, ay, az in m/s^2, gx, gy, gz in rad/s) sampled at RATE_HZ,
        at their own speed however late the page's timer fires; then the attitude loop
        goes on from face up, still: rows that start and end there."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != 6 or not np.isfinite(rows).all():
            raise ValueError(f"rows: need an (n, 6) array of finite numbers, got shape "
                             f"{rows.shape}")
        if len(rows) < 2:
            raise ValueError(f"rows: need at least 2 rows to play, got {len(rows)}")
        self.page.evaluate("""(rows) => { const w = window.__wrist;
                                          w.rows = rows; w.played = 0; w.playTimes = [];
                                          w.rowsFrom = performance.now();
                                          w.attitude = [0, 0]; w.target = [0, 0]; }""",
                           rows.round(5).tolist())

    def tilt(self, roll: float, pitch: float) -> None:
        """Move the wrist to (roll, pitch), radians from face up, within +-pi/2."""
        for name, angle in (("roll", roll), ("pitch", pitch)):
            if not (math.isfinite(angle) and abs(angle) <= math.pi / 2):
                raise ValueError(f"{name}: must be a finite angle within +-pi/2 rad, "
                                 f"got {angle!r}")
        self.page.evaluate("(t) => { window.__wrist.target = t; }", [roll, pitch])

    def progress(self) -> dict:
        """{"playing": rows are playing, "played": rows played of the last play(),
        "dispatched": devicemotion events so far, "play_events": events the last play()
        took, "play_max_gap_ms": the longest the page's timer left between two of them}
        (how late a loaded page's timer fired, for a failure's message)."""
        return self.page.evaluate(
            "() => { const w = window.__wrist; const t = w.playTimes; "
            "const gaps = t.slice(1).map((x, i) => x - t[i]); "
            "return {playing: w.rows.length > 0, played: w.played, dispatched: w.dispatched, "
            "play_events: t.length, play_max_gap_ms: gaps.length ? Math.max(...gaps) : null}; }")


def wrist_angle(fraction: float, dead_band: float, max_angle: float) -> float:
    """The wrist angle (rad) that commands `fraction` (-1..1) of the maximum speed under
    server/control/mapping.py's mapping: past the dead band, linear up to max_angle."""
    if not -1.0 <= fraction <= 1.0:
        raise ValueError(f"fraction: must be within -1..1, got {fraction!r}")
    if fraction == 0.0:
        return 0.0
    return math.copysign(dead_band + abs(fraction) * (max_angle - dead_band), fraction)
