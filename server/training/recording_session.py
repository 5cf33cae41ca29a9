"""A prompted gesture recording in progress on a rig: the plan, the prompt schedule and
what has been captured so far. The rig runs the prompts and feeds the samples; this
holds the state and turns it into epoch proposals at the end.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import numpy as np

from server.recognition.epochs import EpochProposal, propose_epochs
from server.sensing.resample import FixedRateResampler

RATE_HZ = 50.0


@dataclass(frozen=True)
class RecordingPlan:
    gestures: tuple[str, ...]
    repetitions: int
    period_s: float = 2.5
    lead_in_s: float = 2.0
    participant: str | None = None
    seed: int = 0

    def schedule(self) -> list[str]:
        """Rounds of every gesture once, each round in a fresh random order, so that
        fatigue and habituation spread over all gestures alike."""
        rng = random.Random(self.seed)
        order: list[str] = []
        for _ in range(self.repetitions):
            round_ = list(self.gestures)
            rng.shuffle(round_)
            order += round_
        return order


@dataclass
class RecordingSession:
    recording_id: int
    plan: RecordingPlan
    rows: list[list[float]] = field(default_factory=list)  # t_ms and six channels
    prompts: list[list] = field(default_factory=list)  # [gesture, t_ms device clock]
    state: str = "running"  # running, complete, aborted

    def __post_init__(self) -> None:
        self.order = self.plan.schedule()

    @property
    def total(self) -> int:
        return len(self.order)

    def add(self, rows: list[list[float]]) -> None:
        self.rows.extend(rows)

    def samples(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, 7)

    def proposals(self) -> list[EpochProposal]:
        if len(self.rows) < 3 or not self.prompts:
            return []
        resampler = FixedRateResampler(RATE_HZ, 6, max_gap=float("inf"))
        grid = [(t, v) for row in self.rows for t, v in resampler.push(row[0] / 1000.0,
                                                                         row[1:])]
        times = np.array([t * 1000.0 for t, _ in grid])
        values = np.array([v for _, v in grid])
        return propose_epochs(times, values, [(g, float(t)) for g, t in self.prompts],
                              RATE_HZ)

    def progress(self) -> dict:
        return {"recording": self.recording_id, "state": self.state,
                "done": len(self.prompts), "total": self.total,
                "gesture": self.prompts[-1][0] if self.prompts else None,
                "participant": self.plan.participant}
