"""Template sets in the database: built from recordings' accepted epochs with a
recognition method (server/recognition/methods.py), listed, activated, and looked up
for a rig (participant's active set, else the shared one). The `method` column names
the method; whatever else it needs travels in the templates' JSON (their meta).
Synchronous; callers run it in a worker thread. A build that fails saves nothing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from server.db.models import Recording, TemplateSet
from server.recognition.datasets import resample_rows
from server.recognition.methods import PAPER, build_set, check_method
from server.recognition.replay import Labelled
from server.training.recordings import RecordingError, RecordingNotFound, unpack

RATE_HZ = 50.0
NULL_MARGIN_MS = 300.0  # kept clear of every epoch when taking non-gesture stretches
MIN_NULL_MS = 1000.0


def null_stretches(samples: np.ndarray, spans: list[tuple[float, float]]) -> list:
    """Resampled stretches of the stream that lie clear of every epoch."""
    if len(samples) < 3:
        return []
    times = samples[:, 0]
    clear = np.ones(len(times), dtype=bool)
    for start, end in spans:
        clear &= ~((times >= start - NULL_MARGIN_MS) & (times <= end + NULL_MARGIN_MS))
    out, run = [], []
    for flag, row in zip(clear, samples, strict=True):
        if flag:
            run.append(row.tolist())
            continue
        if run and run[-1][0] - run[0][0] >= MIN_NULL_MS:
            out.append(resample_rows(run, RATE_HZ))
        run = []
    if run and run[-1][0] - run[0][0] >= MIN_NULL_MS:
        out.append(resample_rows(run, RATE_HZ))
    return out


@dataclass(frozen=True)
class StoredSet:
    """A set as stored: its templates' JSON, to be made ready (methods.ready_set)."""

    id: int
    who: str  # "participant" or "shared"
    method: str
    templates: list[dict]


@dataclass
class TemplateSetStore:
    sessions: sessionmaker[Session]

    def build(self, recording_ids: list[int], participant: str | None,
              hand: str = "right", method: str = PAPER) -> dict:
        try:
            check_method(method)
        except ValueError as exc:
            raise RecordingError(str(exc)) from None
        repeated = sorted({r for r in recording_ids if recording_ids.count(r) > 1})
        if repeated:
            # Its epochs would count twice, and leave-one-out would leave only one copy out.
            raise RecordingError(f"recordings: recording {repeated[0]} is listed more than once")
        epochs: dict[str, list[np.ndarray]] = {}
        null: list[np.ndarray] = []
        streams: list = []
        every_epoch: list = []
        with self.sessions.begin() as session:
            for recording_id in recording_ids:
                recording = session.get(Recording, recording_id)
                if recording is None:
                    raise RecordingNotFound(f"recordings: recording {recording_id} not found")
                if recording.hand != hand:
                    raise RecordingError(f"hand: recording {recording_id} was made on the "
                                         f"{recording.hand} wrist; a {hand}-wrist set is built "
                                         f"from {hand}-wrist recordings")
                samples = unpack(recording.samples)
                for epoch in recording.epochs:
                    if epoch.status != "accepted":
                        continue
                    inside = samples[(samples[:, 0] >= epoch.start_ms)
                                     & (samples[:, 0] <= epoch.end_ms)]
                    if len(inside) < 3:
                        raise RecordingError(
                            f"recording {recording_id}, epoch {epoch.index + 1} "
                            f"({epoch.gesture}): only {len(inside)} sample(s) between its "
                            "boundaries; widen it or reject it")
                    epochs.setdefault(epoch.gesture, []).append(
                        resample_rows(inside.tolist(), RATE_HZ))
                null += null_stretches(samples, [(e.start_ms, e.end_ms)
                                                  for e in recording.epochs])
                if len(samples) >= 3:
                    labelled = [(e.status, Labelled(e.gesture, e.start_ms / 1000.0,
                                                    e.end_ms / 1000.0))
                                for e in recording.epochs]
                    times = samples[:, 0] / 1000.0
                    streams.append((times, samples[:, 1:7],
                                    [x for status, x in labelled if status == "accepted"]))
                    every_epoch.append((times, samples[:, 1:7], [x for _, x in labelled]))
        if len(epochs) < 2:
            raise RecordingError("recordings: accepted epochs of at least two gestures are "
                                 f"needed, found {len(epochs)}")
        try:
            templates, report = build_set(method, epochs, RATE_HZ, null, streams, every_epoch)
        except ValueError as exc:
            raise RecordingError(str(exc)) from None
        with self.sessions.begin() as session:
            row = TemplateSet(participant=participant, hand=hand, method=method,
                              active=False, recordings=list(recording_ids),
                              templates=[t.to_json() for t in templates], report=report)
            session.add(row)
            session.flush()
            return self._describe(row)

    @staticmethod
    def _describe(row: TemplateSet) -> dict:
        return {"id": row.id, "created_at": row.created_at.isoformat(),
                "participant": row.participant, "hand": row.hand, "method": row.method,
                "active": row.active, "recordings": row.recordings,
                "gestures": list(dict.fromkeys(t["name"] for t in row.templates)),
                "templates": len(row.templates), "report": row.report}

    def get(self, set_id: int) -> dict:
        with self.sessions.begin() as session:
            row = session.get(TemplateSet, set_id)
            if row is None:
                raise RecordingNotFound(f"template set {set_id}: not found")
            return self._describe(row)

    def all(self) -> list[dict]:
        with self.sessions.begin() as session:
            rows = session.scalars(select(TemplateSet).order_by(TemplateSet.id.desc())).all()
            return [self._describe(r) for r in rows]

    def activate(self, set_id: int) -> dict:
        """Make this set the active one of its participant and hand."""
        with self.sessions.begin() as session:
            row = session.get(TemplateSet, set_id)
            if row is None:
                raise RecordingNotFound(f"template set {set_id}: not found")
            # One statement, not a loop over the rows read: two activations at once would
            # each leave their own set active (found by a review, 17 times in 40).
            session.execute(
                update(TemplateSet)
                .where(TemplateSet.hand == row.hand,
                       TemplateSet.participant.is_(None) if row.participant is None
                       else TemplateSet.participant == row.participant)
                .values(active=TemplateSet.id == row.id)
                .execution_options(synchronize_session=False))
            session.refresh(row)
            return self._describe(row)

    def active_sets(self, participant: str | None, hand: str) -> list[StoredSet]:
        """The active sets a rig of this participant and hand may recognise with, in the
        order it tries them: the participant's, then the shared one."""
        out = []
        with self.sessions.begin() as session:
            for who in ([participant, None] if participant is not None else [None]):
                query = select(TemplateSet).where(
                    TemplateSet.active.is_(True), TemplateSet.hand == hand,
                    TemplateSet.participant.is_(None) if who is None
                    else TemplateSet.participant == who)
                row = session.scalars(query).first()
                if row is not None:
                    out.append(StoredSet(row.id, "shared" if who is None else "participant",
                                         row.method, list(row.templates)))
        return out

    def stored(self, set_id: int) -> StoredSet:
        with self.sessions.begin() as session:
            row = session.get(TemplateSet, set_id)
            if row is None:
                raise RecordingNotFound(f"template set {set_id}: not found")
            return StoredSet(row.id, "shared" if row.participant is None else "participant",
                             row.method, list(row.templates))
