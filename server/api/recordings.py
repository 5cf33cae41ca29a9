"""Gesture recordings: start and stop a prompted recording on a rig, list and read
recordings (the raw stream, prompts and epochs, for the Training page), the motion
segmenter's cuts on one against its epochs, accept, reject and adjust epochs, and CSV
export and import. A missing recording is a 404, a bad change
or file a 422 (the app's handlers for RecordingError and DatasetError)."""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import PlainTextResponse, StreamingResponse
from pydantic import BaseModel, Field

from server.api.auth import require_admin
from server.api.json_stream import rows_response
from server.api.response_types import streamed_json
from server.api.rest import app_state, get_rig
from server.api.training_responses import (
    RecordingDetail,
    RecordingDocument,
    RecordingList,
    RecordingProgress,
    RecordingStatus,
    SegmenterCuts,
)
from server.api.uploads import read_text_body
from server.app import WristPilot
from server.control.rig import RecordingRefused, Rig
from server.recognition.starters import load_starters
from server.training.cuts import segmenter_cuts
from server.training.recording_session import RecordingPlan

router = APIRouter(prefix="/api", dependencies=[Depends(require_admin)])


class RecordingRequest(BaseModel):
    participant: str | None = Field(default=None, max_length=64,
                                    description="participant code; none for the shared set")
    gestures: list[str] = Field(min_length=1, max_length=10)
    repetitions: int = Field(default=20, ge=1, le=60)
    period_s: float = Field(default=2.5, ge=1.5, le=6.0)


class EpochChange(BaseModel):
    id: int
    start_ms: float | None = None
    end_ms: float | None = None
    status: str | None = None


class EpochChanges(BaseModel):
    epochs: list[EpochChange]


@router.post("/rigs/{rig}/recording", status_code=201, response_model=RecordingProgress,
             response_model_exclude_unset=True)
async def start_recording(body: RecordingRequest,
                          rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    # The standard gestures can always be recorded (a participant's set may have only
    # some of them), and so can the active set's own.
    known = {t.name for t in load_starters()} | {
        t.name for t in rig.templates_for(rig.watch.hand if rig.watch else "right")}
    unknown = [g for g in body.gestures if g not in known]
    if unknown:
        raise HTTPException(422, detail=f"gestures: unknown gesture {unknown[0]!r}; known: "
                                        f"{', '.join(sorted(known))}")
    if len(set(body.gestures)) != len(body.gestures):
        raise HTTPException(422, detail="gestures: each gesture once")
    plan = RecordingPlan(tuple(body.gestures), body.repetitions, body.period_s,
                         participant=body.participant)
    try:
        session = await rig.start_recording(plan)
    except RecordingRefused as exc:
        raise HTTPException(409, detail=f"recording: {exc}") from None
    return session.progress()


@router.get("/rigs/{rig}/recording", response_model=RecordingStatus,
            response_model_exclude_unset=True)
async def recording_progress(rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    """The running recording's progress, or {"running": false}: an idle rig is the
    usual answer of a page that asks, not a missing thing."""
    recording = rig.recording
    if recording is None:
        return {"running": False}
    progress = recording.progress()
    return {"running": progress["state"] == "running", **progress}


@router.delete("/rigs/{rig}/recording", response_model=RecordingProgress,
               response_model_exclude_unset=True)
async def stop_recording(rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    try:
        session = await rig.stop_recording()
    except RecordingRefused as exc:
        raise HTTPException(404, detail=f"recording: {exc}") from None
    return session.progress()


@router.get("/recordings", response_model=RecordingList, response_model_exclude_unset=True)
async def list_recordings(state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    return {"recordings": await asyncio.to_thread(state.recordings.all)}


@router.get("/recordings/{recording_id}", response_model=None, responses=streamed_json(
    RecordingDocument, "The recording with its samples (streamed); with samples=false, "
                       "without columns and data."))
async def get_recording(recording_id: int, state: Annotated[WristPilot, Depends(app_state)],
                        samples: bool = True) -> dict | StreamingResponse:
    if not samples:
        return await asyncio.to_thread(state.recordings.get, recording_id, False)
    # Hours of samples are megabytes of JSON: streamed, a few thousand rows per step.
    document, data = await asyncio.to_thread(state.recordings.get_with_samples,
                                             recording_id)
    return rows_response(document, "data", data)


@router.get("/recordings/{recording_id}/segments", response_model=SegmenterCuts,
            response_model_exclude_unset=True)
async def recording_segments(
        recording_id: int, state: Annotated[WristPilot, Depends(app_state)],
        set_id: Annotated[int | None, Query(
            alias="set", description="a segmented template set whose thresholds to cut "
                                     "with; default: fitted from this recording")] = None
) -> dict:
    """Where the segmenter opens and closes segments on the recording (s, on the
    recording's clock), which epoch each performs, and why an epoch has none."""
    return await asyncio.to_thread(segmenter_cuts, state.sessions, recording_id,
                                   set_id)


@router.put("/recordings/{recording_id}/epochs", response_model=RecordingDetail,
            response_model_exclude_unset=True)
async def update_epochs(recording_id: int, body: EpochChanges,
                        state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    changes = [c.model_dump(exclude_none=True) for c in body.epochs]
    return await asyncio.to_thread(state.recordings.update_epochs, recording_id, changes)


@router.get("/recordings/{recording_id}/export", response_class=PlainTextResponse,
            responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}})
async def export_recording(recording_id: int,
                           state: Annotated[WristPilot, Depends(app_state)]) -> PlainTextResponse:
    text = await asyncio.to_thread(state.recordings.export_csv, recording_id)
    return PlainTextResponse(text, media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="recording-{recording_id}.csv"'})


@router.post("/recordings/import", status_code=201, response_model=RecordingDetail,
             response_model_exclude_unset=True)
async def import_recording(request: Request, state: Annotated[WristPilot, Depends(app_state)],
                           participant: Annotated[str | None, Query(max_length=64)] = None,
                           rig: str = "sim",
                           hand: Literal["right", "left"] = "right") -> dict:
    text = await read_text_body(request)
    recording_id = await asyncio.to_thread(state.recordings.import_csv, text, rig,
                                           participant, hand)
    return await asyncio.to_thread(state.recordings.get, recording_id, False)
