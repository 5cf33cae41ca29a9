"""Gesture recordings in the database: create, finish, read, edit epochs, CSV export and
import. Synchronous (callers run it in a worker thread); each call is one transaction,
so an import that fails saves nothing.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from server import offload
from server.csv_cells import safe_text
from server.db.models import GESTURE_NAME_MAX, Epoch, Recording
from server.recognition.datasets import CSV_COLUMNS, parse_recordings_csv
from server.recognition.epochs import EpochProposal

EPOCH_STATES = ("proposed", "accepted", "rejected")
IMPORT_GAP_MS = 1000.0  # imported examples are laid end to end with this gap between
ROW_BYTES = 7 * 8  # t_ms and six channels, float64


def parse_to_arrays(text: str) -> list[tuple[str, str, np.ndarray]]:
    """parse_recordings_csv's examples with their rows as (n, 7) arrays: run in the
    offload worker, whose answer the server unpickles (an array at once, where lists of
    floats would hold its interpreter lock float by float)."""
    return [(example, label, np.array(rows, dtype=float))
            for example, label, rows in parse_recordings_csv(text)]


def format_csv(recording_id: int, samples: np.ndarray,
               epochs: list[tuple[int, str, float, float]]) -> str:
    """The CSV of a recording's examples: epochs as (index, gesture, start_ms, end_ms)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for index, gesture, start_ms, end_ms in epochs:
        inside = samples[(samples[:, 0] >= start_ms) & (samples[:, 0] <= end_ms)]
        for row in inside:
            # repr: the shortest text that reads back as the same float. t_ms from
            # performance.now() is large (8e7 after a day's session): six digits would
            # round away the sample spacing.
            writer.writerow([f"{recording_id}-{index}", safe_text(gesture),
                             *(repr(float(v)) for v in row)])
    return out.getvalue()


class RecordingError(ValueError):
    """A request that the data cannot satisfy: an impossible change, too few epochs."""


class RecordingNotFound(RecordingError):
    """A request that names a recording or template set that does not exist."""


def pack(samples: np.ndarray) -> bytes:
    return np.ascontiguousarray(samples, dtype="<f8").tobytes()


def unpack(blob: bytes) -> np.ndarray:
    return np.frombuffer(blob, dtype="<f8").reshape(-1, 7) if blob else np.zeros((0, 7))


@dataclass
class RecordingStore:
    sessions: sessionmaker[Session]

    def create(self, rig: str, participant: str | None, hand: str, gestures: list[str],
               repetitions: int, period_s: float) -> int:
        with self.sessions.begin() as session:
            recording = Recording(rig=rig, participant=participant, hand=hand,
                                  gestures=gestures, repetitions=repetitions,
                                  period_s=period_s, status="recording", samples=b"",
                                  prompts=[])
            session.add(recording)
            session.flush()
            return recording.id

    def save_progress(self, recording_id: int, samples: np.ndarray, prompts: list,
                      status: str = "recording",
                      proposals: list[EpochProposal] | None = None) -> None:
        """Store the stream so far (and, at the end, the status and the proposals)."""
        with self.sessions.begin() as session:
            recording = session.get(Recording, recording_id)
            if recording is None:
                raise RecordingNotFound(f"recording {recording_id}: not found")
            recording.samples = pack(samples)
            recording.prompts = [list(p) for p in prompts]
            recording.status = status
            if proposals is not None:
                recording.epochs = [Epoch(index=i, gesture=p.gesture, start_ms=p.start_ms,
                                          end_ms=p.end_ms, status="proposed", found=p.found)
                                    for i, p in enumerate(proposals)]

    def all(self) -> list[dict]:
        with self.sessions.begin() as session:
            counts = dict(session.execute(select(Epoch.recording_id, func.count(Epoch.id))
                                          .group_by(Epoch.recording_id)).all())
            rows = session.scalars(select(Recording).order_by(Recording.id.desc())).all()
            return [self._summary(r, counts.get(r.id, 0)) for r in rows]

    @staticmethod
    def _summary(recording: Recording, epochs: int) -> dict:
        return {"id": recording.id, "created_at": recording.created_at.isoformat(),
                "rig": recording.rig, "participant": recording.participant,
                "hand": recording.hand, "gestures": recording.gestures,
                "repetitions": recording.repetitions, "status": recording.status,
                "samples": len(recording.samples) // ROW_BYTES, "epochs": epochs}

    def get(self, recording_id: int, with_samples: bool = True) -> dict:
        out, samples = self.get_with_samples(recording_id)
        if with_samples:
            out["data"] = np.round(samples, 5).tolist()
        else:
            del out["columns"]
        return out

    def get_with_samples(self, recording_id: int) -> tuple[dict, np.ndarray]:
        """The recording as get() gives it, but without "data": the samples come apart,
        as an (n, 7) array, for a response that encodes them a piece at a time."""
        with self.sessions.begin() as session:
            recording = session.get(Recording, recording_id)
            if recording is None:
                raise RecordingNotFound(f"recording {recording_id}: not found")
            out = self._summary(recording, len(recording.epochs))
            out["period_s"] = recording.period_s
            out["prompts"] = recording.prompts
            out["epochs"] = [{"id": e.id, "index": e.index, "gesture": e.gesture,
                              "start_ms": e.start_ms, "end_ms": e.end_ms,
                              "status": e.status, "found": e.found}
                             for e in recording.epochs]
            out["columns"] = list(CSV_COLUMNS[2:])
            return out, unpack(recording.samples)

    def update_epochs(self, recording_id: int, changes: list[dict]) -> dict:
        """Each change: {"id", and any of "start_ms", "end_ms", "status"}; all or none."""
        with self.sessions.begin() as session:
            recording = session.get(Recording, recording_id)
            if recording is None:
                raise RecordingNotFound(f"recording {recording_id}: not found")
            by_id = {e.id: e for e in recording.epochs}
            times = unpack(recording.samples)[:, 0]
            first, last = (float(times[0]), float(times[-1])) if len(times) else (0.0, 0.0)
            for n, change in enumerate(changes):
                epoch_id = change.get("id")
                epoch = by_id.get(epoch_id) if epoch_id is not None else None
                if epoch is None:
                    raise RecordingError(f"epochs[{n}].id: no epoch {change.get('id')} in "
                                         f"recording {recording_id}")
                start = float(change.get("start_ms", epoch.start_ms))
                end = float(change.get("end_ms", epoch.end_ms))
                status = change.get("status", epoch.status)
                if status not in EPOCH_STATES:
                    raise RecordingError(f"epochs[{n}].status: must be one of "
                                         f"{', '.join(EPOCH_STATES)}")
                moved = "start_ms" in change or "end_ms" in change
                # Boundaries are checked when they change: a status alone (rejecting an
                # empty slot's epoch, say) is always allowed.
                if moved and not first <= start < end <= last:
                    raise RecordingError(f"epochs[{n}]: start_ms < end_ms within the "
                                         f"recording ({first:.0f} to {last:.0f} ms) needed")
                epoch.start_ms, epoch.end_ms, epoch.status = start, end, status
        return self.get(recording_id, with_samples=False)

    def export_csv(self, recording_id: int) -> str:
        """The accepted epochs as examples, in the documented CSV format (written in the
        offload worker: a large recording's rows would hold the interpreter lock)."""
        with self.sessions.begin() as session:
            recording = session.get(Recording, recording_id)
            if recording is None:
                raise RecordingNotFound(f"recording {recording_id}: not found")
            samples = unpack(recording.samples)
            accepted = [(epoch.index, epoch.gesture, epoch.start_ms, epoch.end_ms)
                        for epoch in recording.epochs if epoch.status == "accepted"]
        return offload.call(format_csv, recording_id, samples, accepted)

    def import_csv(self, text: str, rig: str, participant: str | None,
                   hand: str = "right") -> int:
        """A recording of accepted epochs from CSV; a bad file saves nothing. Labels are
        gesture names, compared without case or surrounding spaces ("Circle" is the
        circle)."""
        parsed = [(example, label.strip().lower(), samples)
                  for example, label, samples in offload.call_list(parse_to_arrays, text)]
        for example, label, _ in parsed:
            if len(label) > GESTURE_NAME_MAX:
                raise RecordingError(f"label: example {example}: {label[:40]!r}... is longer "
                                     f"than {GESTURE_NAME_MAX} characters")
        rows, epochs, prompts, offset = [], [], [], 0.0
        for index, (_, label, samples) in enumerate(parsed):
            block = samples
            block[:, 0] += offset - block[0, 0]
            rows.append(block)
            epochs.append(Epoch(index=index, gesture=label, start_ms=float(block[0, 0]),
                                end_ms=float(block[-1, 0]), status="accepted", found=True))
            prompts.append([label, float(block[0, 0])])
            offset = float(block[-1, 0]) + IMPORT_GAP_MS
        gestures = list(dict.fromkeys(label for _, label, _ in parsed))
        with self.sessions.begin() as session:
            recording = Recording(rig=rig, participant=participant, hand=hand,
                                  gestures=gestures, repetitions=0, period_s=0.0,
                                  status="imported", samples=pack(np.concatenate(rows)),
                                  prompts=prompts, epochs=epochs)
            session.add(recording)
            session.flush()
            return recording.id
