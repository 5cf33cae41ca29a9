"""The motion segmenter's cuts on a stored recording, for the Training page: where the
segmenter opened and closed segments against the recording's labelled epochs, so that
an experimenter sees why a gesture went unfound (segmented.recording_cuts computes them).

The thresholds are a segmented template set's, when one is named (what its rig cuts
with), else fitted from this recording alone as a segmented build of it would fit them
(segmenter.fit_settings: its labelled epochs and its non-gesture stretches). Labelled
epochs are those not rejected. Synchronous; callers run it in a worker thread.
"""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

from server.db.models import Recording, TemplateSet
from server.recognition.datasets import resample_rows
from server.recognition.replay import Labelled
from server.recognition.segmented import METHOD as SEGMENTED
from server.recognition.segmented import recording_cuts
from server.recognition.segmenter import SegmenterSettings, fit_settings
from server.training.recordings import RecordingError, RecordingNotFound, unpack
from server.training.template_sets import RATE_HZ, null_stretches


def _set_settings(session: Session, set_id: int) -> tuple[SegmenterSettings, float, str]:
    row = session.get(TemplateSet, set_id)
    if row is None:
        raise RecordingNotFound(f"set: template set {set_id} not found")
    if row.method != SEGMENTED:
        raise RecordingError(f"set: template set {set_id} uses the {row.method} method, "
                             "which does not segment the stream; leave set out for the "
                             "cuts with thresholds fitted from this recording")
    try:
        first = row.templates[0]
        settings = SegmenterSettings.from_json(first["meta"]["segmenter"])
        rate_hz = float(first["rate_hz"])
    except (IndexError, KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"set: template set {set_id} carries no segmenter settings "
                             f"this version reads ({type(exc).__name__}: {exc})") from None
    return settings, rate_hz, f"template set {set_id}"


def segmenter_cuts(sessions: sessionmaker[Session], recording_id: int,
                   set_id: int | None = None) -> dict:
    """recording_cuts of the recording, with "recording", "source" (whose thresholds),
    and times in s on the recording's clock (its t_ms / 1000, the epochs' clock)."""
    with sessions.begin() as session:
        recording = session.get(Recording, recording_id)
        if recording is None:
            raise RecordingNotFound(f"recording {recording_id}: not found")
        samples = unpack(recording.samples)
        labelled = [e for e in recording.epochs if e.status != "rejected"]
        spans = [(e.start_ms, e.end_ms) for e in recording.epochs]
        if set_id is not None:
            settings, rate_hz, source = _set_settings(session, set_id)
    if set_id is None:
        rate_hz = RATE_HZ
        epochs = []
        for e in labelled:
            inside = samples[(samples[:, 0] >= e.start_ms) & (samples[:, 0] <= e.end_ms)]
            if len(inside) >= 3:
                epochs.append(resample_rows(inside.tolist(), rate_hz))
        if not epochs:
            raise RecordingError(f"recording {recording_id}: no labelled epoch (with 3 "
                                 "samples or more) to fit the segmenter's thresholds to; "
                                 "accept some, or give set= a segmented template set")
        try:
            settings = fit_settings(epochs, null_stretches(samples, spans), rate_hz)
        except ValueError as exc:
            raise RecordingError(f"recording {recording_id}: {exc}") from None
        source = f"fitted from recording {recording_id}"
    stream = (samples[:, 0] / 1000.0, samples[:, 1:7],
              [Labelled(e.gesture, e.start_ms / 1000.0, e.end_ms / 1000.0) for e in labelled])
    out = recording_cuts(stream, rate_hz, settings)
    out["epochs"] = [{**epoch, "id": e.id} for epoch, e in zip(out["epochs"], labelled,
                                                                strict=True)]
    return {"recording": recording_id, "source": source,
            "t0_s": float(samples[0, 0]) / 1000.0 if len(samples) else 0.0, **out}

