"""A gesture recording made from a known synthetic stream, stored straight into a test
server's database (a prompted session through the watch takes a minute; the store is
what it would write): 20 s of non-gesture tilting, then fifteen gestures (three of each) 3 s
apart at rest,
each labelled with its true span, and one labelled span with no gesture in it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.db.engine import make_engine, session_factory
from server.recognition.epochs import EpochProposal
from server.recognition.synthetic import GESTURES, gesture_duration, synth_gesture, synth_stream
from server.training.recordings import RecordingStore

RATE_HZ = 50.0
CLOCK_MS = 250_000.0  # the watch's clock at the first sample (it is never 0)
BEFORE_S = 20.0
SCHEDULE = [(GESTURES[i % 5], 3.0 + 3.0 * i) for i in range(15)]  # s after the tilting
EMPTY = ("up", 48.6, 49.8)  # a labelled span with no gesture in it (s after the tilting)


@dataclass(frozen=True)
class SyntheticRecording:
    id: int
    performed: list[tuple[str, float, float]]  # (gesture, start s, end s) on the clock
    empty: tuple[str, float, float]


def store_synthetic_recording(database: Path, seed: int = 7) -> SyntheticRecording:
    rng = np.random.default_rng(seed)
    before = synth_stream(BEFORE_S, "tilting", rate_hz=RATE_HZ, rng=rng)
    rest = synth_stream(51.0, "rest", SCHEDULE, RATE_HZ, rng=rng, vary=False)
    stream = np.concatenate([before, rest])
    t_ms = CLOCK_MS + np.arange(len(stream)) * 1000.0 / RATE_HZ
    t0 = CLOCK_MS / 1000.0 + len(before) / RATE_HZ
    performed = [(name, t0 + at, t0 + at + gesture_duration(name)) for name, at in SCHEDULE]
    empty = (EMPTY[0], t0 + EMPTY[1], t0 + EMPTY[2])
    engine = make_engine(f"sqlite:///{Path(database).resolve()}")
    try:
        store = RecordingStore(session_factory(engine))
        recording_id = store.create("sim", None, "right", list(GESTURES), 2, 3.0)
        store.save_progress(
            recording_id, np.column_stack([t_ms, stream]),
            [[name, start * 1000.0] for name, start, _ in performed], "complete",
            [EpochProposal(name, start * 1000.0, end * 1000.0, True)
             for name, start, end in [*performed, empty]])
    finally:
        engine.dispose()
    return SyntheticRecording(recording_id, performed, empty)


def performances_csv(seed: int) -> str:
    """A recordings CSV of synthetic performances (the wrist model's, right wrist, 50 Hz,
    varied size and speed): up, down and circle, six each."""
    rng = np.random.default_rng(seed)
    lines = ["example,label,t_ms,ax,ay,az,gx,gy,gz"]
    for n in range(18):
        name = ("up", "down", "circle")[n % 3]
        epoch = synth_gesture(name, 50.0, "right", rng, amplitude=rng.uniform(0.85, 1.15),
                              speed=rng.uniform(0.9, 1.1), margin=0.1)
        for i, row in enumerate(epoch):
            lines.append(",".join([f"e{n}", name, f"{i * 20.0:.1f}",
                                   *(f"{v:.5f}" for v in row)]))
    return "\n".join(lines) + "\n"
