"""Response models of the training routes (recordings.py, templates.py): a prompted
recording's progress, stored recordings with their epochs and samples, the segmenter's
cuts on a recording, and template sets. Each declares every key of the dict the store
builds (server/training/recording_session.py `progress`, recordings.py `_summary` and
`get_with_samples`, cuts.py with segmented.recording_cuts, template_sets.py
`_describe`), in its order. Times on a recording's clock: ms for epochs and samples
(the watch's t_ms), s for the segmenter's cuts."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from server.api.response_types import Number


class RecordingProgress(BaseModel):
    """A prompted recording on a rig, as it goes."""

    recording: int = Field(description="the recording's id")
    state: str = Field(description="running, complete or aborted")
    done: int = Field(description="prompts shown so far")
    total: int = Field(description="prompts in the plan (gestures x repetitions)")
    gesture: str | None = Field(description="the gesture last prompted; null before the "
                                            "first prompt")
    participant: str | None = Field(description="participant code; null for the shared "
                                                "set")


class RecordingStatus(BaseModel):
    """What GET /api/rigs/{rig}/recording answers: {"running": false} while no recording
    runs on the rig (the Training page asks whenever it opens), else the running
    recording's progress with "running": true."""

    running: bool = Field(description="whether a prompted recording runs on the rig now")
    recording: int | None = Field(default=None, description="the recording's id; absent "
                                                            "while none runs")
    state: str | None = Field(default=None, description="running, complete or aborted; "
                                                        "absent while none runs")
    done: int | None = Field(default=None, description="prompts shown so far")
    total: int | None = Field(default=None, description="prompts in the plan (gestures x "
                                                        "repetitions)")
    gesture: str | None = Field(default=None, description="the gesture last prompted; null "
                                                          "before the first prompt")
    participant: str | None = Field(default=None, description="participant code; null for "
                                                              "the shared set")


class RecordingSummary(BaseModel):
    """A stored recording as the list gives it."""

    id: int
    created_at: str = Field(description="ISO 8601, UTC")
    rig: str
    participant: str | None = Field(description="participant code; null for the shared set")
    hand: str = Field(description="the wrist it was recorded on: right or left")
    gestures: list[str]
    repetitions: int = Field(description="repetitions of each gesture asked for (0 for an "
                                         "imported recording)")
    status: str = Field(description="recording, complete, aborted or imported")
    samples: int = Field(description="samples stored")
    epochs: int = Field(description="epochs (repetitions) found or imported")


class RecordingList(BaseModel):
    recordings: list[RecordingSummary] = Field(description="newest first")


class EpochView(BaseModel):
    """One repetition in a recording."""

    id: int
    index: int = Field(description="0-based place in the recording")
    gesture: str
    start_ms: Number = Field(description="start on the recording's clock, ms")
    end_ms: Number = Field(description="end on the recording's clock, ms")
    status: str = Field(description="proposed, accepted or rejected")
    found: bool = Field(description="whether motion was found for the prompt (an epoch "
                                    "not found is a guess at where it should be)")


class RecordingDetail(BaseModel):
    """A recording with its prompts and epochs, without the samples (GET
    /api/recordings/{id}?samples=false, and what an import or an epoch change answers)."""

    id: int
    created_at: str = Field(description="ISO 8601, UTC")
    rig: str
    participant: str | None = Field(description="participant code; null for the shared set")
    hand: str = Field(description="the wrist it was recorded on: right or left")
    gestures: list[str]
    repetitions: int = Field(description="repetitions of each gesture asked for (0 for an "
                                         "imported recording)")
    status: str = Field(description="recording, complete, aborted or imported")
    samples: int = Field(description="samples stored")
    epochs: list[EpochView]
    period_s: Number = Field(description="time between prompts, s (0 for an import)")
    prompts: list[list[Any]] = Field(description="[gesture, t_ms] of each prompt, on the "
                                                 "watch's clock (ms)")


class RecordingDocument(RecordingDetail):
    """GET /api/recordings/{id}: the recording with its samples (streamed); with
    samples=false, without `columns` and `data` (RecordingDetail)."""

    columns: list[str] = Field(default_factory=list, description=(
        "the names of each sample's values: t_ms (ms), ax, ay, az (m/s²), gx, gy, gz "
        "(rad/s); only with samples=true"))
    data: list[list[Number | None]] = Field(default_factory=list, description=(
        "the samples, one row each in `columns` order, rounded to 5 decimals (null: not a "
        "finite number); only with samples=true"))


class SegmenterSettingsView(BaseModel):
    """The motion segmenter's thresholds (server/recognition/segmenter.py)."""

    on: Number = Field(description="motion energy that opens a segment")
    off: Number = Field(description="motion energy under which a segment closes")
    quiet_s: Number = Field(description="quiet time that closes a segment, s")
    min_s: Number = Field(description="shortest segment kept, s")
    max_s: Number = Field(description="longest segment kept, s")
    pre_s: Number = Field(description="context kept before the onset, s")
    post_s: Number = Field(description="context kept after the end, s")
    hold_s: Number = Field(description="a segment stays open at least this long, s")
    energy: Literal["posture", "jerk"] = Field(
        default="posture", description="what the segmenter measures: the change of posture "
                                       "from rest, or the jerk (sharp motion) of every "
                                       "channel; chosen at the build from the recordings")
    chain_s: Number = Field(default=0.0, description="segments this close may be one "
                                                     "gesture, s")


class CutSegment(BaseModel):
    start_s: Number = Field(description="first sample of the segment, s on the "
                                        "recording's clock")
    end_s: Number = Field(description="last sample of the segment, s")
    epoch: int | None = Field(description="index of the epoch it performs; null: none")
    gesture: str | None = Field(description="that epoch's gesture")


class CutEpoch(BaseModel):
    index: int = Field(description="index among the labelled (not rejected) epochs")
    gesture: str
    start_s: Number = Field(description="s on the recording's clock")
    end_s: Number = Field(description="s on the recording's clock")
    segment: int | None = Field(description="index of the segment that performs it")
    why: str | None = Field(description="why it has no segment: none (no motion over the "
                                        "thresholds), late or merged; null when it has one")
    id: int = Field(description="the epoch's id")


class SegmenterCuts(BaseModel):
    """Where the segmenter opens and closes segments on a recording, against its
    labelled epochs."""

    recording: int = Field(description="the recording's id")
    source: str = Field(description="whose thresholds: a template set's, or fitted from "
                                    "this recording")
    t0_s: Number = Field(description="the recording's first sample, s")
    rate_hz: Number = Field(description="the rate the stream is resampled to, Hz")
    settings: SegmenterSettingsView
    segments: list[CutSegment]
    epochs: list[CutEpoch]
    found: int = Field(description="segments found")
    labelled: int = Field(description="labelled epochs")
    matched: int = Field(description="labelled epochs a segment performs")


class TemplateSetView(BaseModel):
    """A template set with its quality report."""

    id: int
    created_at: str = Field(description="ISO 8601, UTC")
    participant: str | None = Field(description="participant code; null for the shared set")
    hand: str = Field(description="right or left")
    method: str = Field(description="recognition method: paper, verified or segmented")
    active: bool = Field(description="the set its participant and hand recognise with")
    recordings: list[int] = Field(description="the recordings it was built from")
    gestures: list[str]
    templates: int = Field(description="number of templates")
    # Open-ended: each method's build writes its own figures (and sets stored by an
    # earlier version keep theirs), so the report is passed on whole.
    report: dict[str, Any] = Field(description=(
        "the build's quality report as stored: method, labels, confusion (rows: true "
        "gesture), loo_accuracy (leave-one-out, 0..1), gestures, k, and `methods` "
        "(each method's figures: labels, confusion, rejected, loo_accuracy, replay); "
        "more keys by method"))


class TemplateSetList(BaseModel):
    template_sets: list[TemplateSetView] = Field(description="newest first")
