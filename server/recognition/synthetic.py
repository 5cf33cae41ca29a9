"""A physical model of a forearm wearing a watch, for synthetic IMU streams.

No watch recordings exist yet, so the starter templates (and the recognizer's tests) use
this model. It is rigid-body kinematics, not a statistical guess:

- The forearm is a rod of length `forearm` (0.28 m, elbow to watch) pivoting at the
  elbow; its orientation is azimuth a (about world z, positive left), elevation e
  (positive raises the hand) and forearm roll rho (about its own axis). World frame:
  x forward, y left, z up. The elbow itself may move (walking): body(t).
- The watch sits on the back of the wrist, face up. On the right wrist its x axis
  points back along the forearm and y to the right; on the left wrist x points towards
  the hand and y to the left (both: z out of the face). So on either wrist x is the
  forearm axis, as docs/design.md assumes.
- The accelerometer reads R^T (p'' + g z) and the gyroscope R^T-expressed body rates,
  computed at 500 Hz by finite differences and sampled at the output rate; white sensor
  noise is added (0.05 m/s^2, 0.01 rad/s by default).

Gestures (sharp movements with the forearm, returning to the start, minimum-jerk
profiles): Up / Down raise or lower the hand by about 30 degrees of elevation; Left /
Right swing it by about 30 degrees of azimuth; Circle draws a clockwise circle (as the
wearer sees it) of about 12 cm radius in the frontal plane. Distractors: slow driving
tilts (the roll and pitch of teleoperation), walking (step bob and sway), and both.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from server.sensing.attitude import STANDARD_GRAVITY

GESTURES = ("up", "down", "left", "right", "circle")
SIM_RATE_HZ = 500.0
FOREARM = 0.28


def min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def out_and_back(t: np.ndarray, t0: float, rise: float, hold: float, fall: float) -> np.ndarray:
    """0 -> 1 -> 0 with minimum-jerk transitions."""
    up = min_jerk((t - t0) / rise)
    down = min_jerk((t - t0 - rise - hold) / fall)
    return up - down


def imu_from_motion(t: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray,
                    roll: np.ndarray, body: np.ndarray | None = None, hand: str = "right",
                    forearm: float = FOREARM) -> np.ndarray:
    """(N, 6) accelerometer (m/s^2) and gyroscope (rad/s) readings for a forearm motion."""
    arm = Rotation.from_euler("ZYX", np.column_stack([azimuth, -elevation, roll]))
    mount = Rotation.from_euler("z", np.pi) if hand == "right" else Rotation.identity()
    watch = arm * mount
    position = arm.apply(np.array([forearm, 0.0, 0.0]))
    if body is not None:
        position = position + body
    dt = t[1] - t[0]
    accel_world = np.gradient(np.gradient(position, dt, axis=0), dt, axis=0)
    specific = accel_world + np.array([0.0, 0.0, STANDARD_GRAVITY])
    accel = watch.inv().apply(specific)
    # Body rates: the relative rotation between neighbours, as a rotation vector per time.
    step = (watch[:-1].inv() * watch[1:]).as_rotvec() / dt
    gyro = np.empty_like(accel)
    gyro[1:-1] = 0.5 * (step[:-1] + step[1:])
    gyro[0], gyro[-1] = step[0], step[-1]
    return np.column_stack([accel, gyro])


def sample_at_rate(t_fine: np.ndarray, imu: np.ndarray, rate_hz: float, rng: np.random.Generator,
            accel_noise: float, gyro_noise: float) -> np.ndarray:
    every = int(round(SIM_RATE_HZ / rate_hz))
    out = imu[::every].copy()
    out[:, :3] += rng.normal(0.0, accel_noise, (len(out), 3))
    out[:, 3:] += rng.normal(0.0, gyro_noise, (len(out), 3))
    return out


def gesture_angles(name: str, t: np.ndarray, t0: float, amplitude: float = 1.0,
                   speed: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Azimuth, elevation and forearm roll offsets (rad) of one gesture starting at t0."""
    zeros = np.zeros_like(t)
    angle = np.radians(30.0) * amplitude
    rise, hold, fall = 0.22 / speed, 0.06 / speed, 0.30 / speed
    if name in ("up", "down", "left", "right"):
        bump = out_and_back(t, t0, rise, hold, fall) * angle
        # Real flicks are not pure: a little forearm roll goes with them.
        roll = 0.15 * bump
        if name == "up":
            return zeros, bump, roll
        if name == "down":
            return zeros, -bump, -roll
        if name == "left":
            return bump, zeros, roll
        return -bump, zeros, -roll
    if name == "circle":
        radius = 0.12 * amplitude
        period = 1.0 / speed
        phase = 2.0 * np.pi * min_jerk((t - t0) / period)
        # Clockwise as the wearer sees it, starting at the top: top, right, bottom, left.
        lateral_left = -radius * np.sin(phase)
        up = radius * (np.cos(phase) - 1.0)
        return np.arctan2(lateral_left, FOREARM), np.arctan2(up, FOREARM), zeros
    raise ValueError(f"unknown gesture {name!r}; known: {', '.join(GESTURES)}")


def gesture_duration(name: str, speed: float = 1.0) -> float:
    return (1.0 if name == "circle" else 0.58) / speed


def synth_gesture(name: str, rate_hz: float = 50.0, hand: str = "right",
                  rng: np.random.Generator | None = None, amplitude: float = 1.0,
                  speed: float = 1.0, margin: float = 0.1, accel_noise: float = 0.05,
                  gyro_noise: float = 0.01,
                  posture: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """One gesture epoch, (samples, 6), with `margin` seconds of stillness either side.

    posture: the resting (azimuth, elevation, roll) of the forearm, radians.
    """
    rng = rng or np.random.default_rng(0)
    duration = gesture_duration(name, speed) + 2 * margin
    t = np.arange(0.0, duration, 1.0 / SIM_RATE_HZ)
    da, de, dr = gesture_angles(name, t, margin, amplitude, speed)
    imu = imu_from_motion(t, posture[0] + da, posture[1] + de, posture[2] + dr, hand=hand)
    return sample_at_rate(t, imu, rate_hz, rng, accel_noise, gyro_noise)


def _smooth_random(t: np.ndarray, rng: np.random.Generator, amplitude: float,
                   max_hz: float) -> np.ndarray:
    """Band-limited random signal: a sum of sinusoids below max_hz, peak about amplitude."""
    out = np.zeros_like(t)
    for _ in range(6):
        f = rng.uniform(0.02, max_hz)
        out += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return amplitude * out / 3.0


def distractor_motion(kind: str, t: np.ndarray, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Azimuth, elevation, roll (rad) and elbow position (m) of motion that is not a
    gesture: 'rest', 'tilting', 'walking' or 'walking+tilting'."""
    if kind not in ("rest", "tilting", "walking", "walking+tilting"):
        raise ValueError(f"unknown distractor {kind!r}")
    zeros = np.zeros_like(t)
    azimuth, elevation, roll = zeros.copy(), zeros.copy(), zeros.copy()
    body = None
    if "tilting" in kind:
        # Driving: roll and pitch held and changed slowly, up to about 45 degrees.
        roll = _smooth_random(t, rng, np.radians(40.0), 0.3)
        elevation = _smooth_random(t, rng, np.radians(30.0), 0.3)
        azimuth = _smooth_random(t, rng, np.radians(10.0), 0.15)
    if "walking" in kind:
        step_hz = rng.uniform(1.6, 2.1)
        phase = rng.uniform(0, 2 * np.pi)
        bob = rng.uniform(0.015, 0.03) * np.sin(2 * np.pi * step_hz * t + phase)
        sway = rng.uniform(0.01, 0.02) * np.sin(np.pi * step_hz * t + phase)
        forward = 1.2 * t  # walking behind the robot at about 1.2 m/s
        body = np.column_stack([forward, sway, bob])
        elevation = elevation + np.radians(4.0) * np.sin(np.pi * step_hz * t + 1.0)
        roll = roll + np.radians(3.0) * np.sin(2 * np.pi * step_hz * t)
    return azimuth, elevation, roll, body


def synth_stream(duration: float, kind: str = "rest",
                 gestures: list[tuple[str, float]] | None = None, rate_hz: float = 50.0,
                 hand: str = "right", rng: np.random.Generator | None = None,
                 accel_noise: float = 0.05, gyro_noise: float = 0.01,
                 vary: bool = True) -> np.ndarray:
    """A continuous (samples, 6) stream of distractor motion with gestures performed on
    top at the given start times (s). With vary, each gesture gets a random amplitude
    (0.8..1.2) and speed (0.85..1.15)."""
    rng = rng or np.random.default_rng(1)
    t = np.arange(0.0, duration, 1.0 / SIM_RATE_HZ)
    azimuth, elevation, roll, body = distractor_motion(kind, t, rng)
    for name, t0 in gestures or []:
        amplitude = rng.uniform(0.8, 1.2) if vary else 1.0
        speed = rng.uniform(0.85, 1.15) if vary else 1.0
        da, de, dr = gesture_angles(name, t, t0, amplitude, speed)
        azimuth, elevation, roll = azimuth + da, elevation + de, roll + dr
    imu = imu_from_motion(t, azimuth, elevation, roll, body=body, hand=hand)
    return sample_at_rate(t, imu, rate_hz, rng, accel_noise, gyro_noise)


def starter_templates(rate_hz: float = 50.0, hand: str = "right", repetitions: int = 30,
                      seed: int = 2017) -> list:
    """Build the synthetic starter templates the way real ones are built: from epochs.

    Each gesture is 'performed' `repetitions` times with varied amplitude, speed and
    posture, then aligned and averaged by template.build_template.
    """
    from server.recognition.template import build_template

    rng = np.random.default_rng(seed)
    templates = []
    for name in GESTURES:
        epochs = []
        for _ in range(repetitions):
            posture = (rng.normal(0, 0.1), rng.normal(0, 0.1), rng.normal(0, 0.15))
            epochs.append(synth_gesture(name, rate_hz, hand, rng,
                                        amplitude=rng.uniform(0.8, 1.2),
                                        speed=rng.uniform(0.85, 1.15),
                                        margin=rng.uniform(0.08, 0.2), posture=posture))
        template = build_template(name, epochs, rate_hz)
        template.meta = {"source": "synthetic wrist model (server/recognition/synthetic.py)",
                         "hand": hand, "replace_with": "recordings of the operator"}
        templates.append(template)
    return templates
