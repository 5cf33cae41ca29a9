"""The study API under /api/study: studies, participants, run sheets, the trial runner
(start, stop, pins, abort, redo, corrections), questionnaires, telemetry, the audit
trail, the report and CSV export and import. Bad input is a 422 naming the problem, a
missing thing a 404, an action the state does not allow a 409 (the app's handlers for
StudyError and its kinds). Every change is audited under the signed-in account
(`Principal.name`: "admin" for the admin token); the trail is read-only here: no route
changes or removes an entry."""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Request
from fastapi.responses import PlainTextResponse, StreamingResponse
from pydantic import BaseModel, Field

from server.api.auth import Principal, require_admin
from server.api.json_stream import columns_response
from server.api.response_types import streamed_json
from server.api.rest import app_state, get_rig, rig_of
from server.api.study_responses import (
    AuditTrail,
    Identity,
    ImportResult,
    ParticipantList,
    ParticipantView,
    QuestionnaireAnswer,
    QuestionnaireAnswers,
    QuestionnaireForms,
    RunningTrial,
    RunSheet,
    StudyList,
    StudyReport,
    StudyView,
    TrialNow,
    TrialStarted,
    TrialTelemetry,
    TrialView,
)
from server.api.uploads import read_text_body
from server.app import WristPilot
from server.control.rig import Rig
from server.study import telemetry
from server.study.questionnaires import form_spec
from server.study.study_store import StudyError

router = APIRouter(prefix="/api/study", dependencies=[Depends(require_admin)])


class StudyRequest(BaseModel):
    name: str = Field(min_length=1, max_length=100)
    interfaces: list[str] = Field(default=["smartwatch", "remote"], min_length=2,
                                  max_length=6)
    courses: list[str] = Field(default=["slalom", "targets", "building"], min_length=1,
                               max_length=12)
    penalty_per_pin_s: float = Field(default=5.0, ge=0, le=600)
    counterbalancing: str = Field(default="blocked", max_length=32)
    notes: str = Field(default="", max_length=5000)
    timing: Literal["course", "manual"] = Field(
        default="course", description="the clock that counts: course (left the start "
                                      "zone to the goal) or manual (Start to Stop)")


class StudyChange(BaseModel):
    notes: str | None = Field(default=None, max_length=5000)
    penalty_per_pin_s: float | None = Field(default=None, ge=0, le=600)


class ParticipantRequest(BaseModel):
    code: str | None = Field(default=None, max_length=32)
    age_band: str | None = Field(default=None, max_length=16)
    handedness: Literal["right", "left", "ambidextrous", ""] | None = None
    prior_experience: str | None = Field(default=None, max_length=200)
    consent: bool = False
    name: str = Field(default="", max_length=200)
    contact: str = Field(default="", max_length=200)
    notes: str = Field(default="", max_length=5000)


class ParticipantChange(BaseModel):
    age_band: str | None = Field(default=None, max_length=16)
    handedness: Literal["right", "left", "ambidextrous", ""] | None = None
    prior_experience: str | None = Field(default=None, max_length=200)
    consent: bool | None = None
    name: str | None = Field(default=None, max_length=200)
    contact: str | None = Field(default=None, max_length=200)
    notes: str | None = Field(default=None, max_length=5000)


class ReorderRequest(BaseModel):
    trial_ids: list[int] = Field(min_length=1, max_length=500)
    reason: str = Field(min_length=1, max_length=1000)


class StartRequest(BaseModel):
    rig: str = Field(default="sim", max_length=64)
    at_start_confirmed: bool = Field(
        default=False, description="a real robot: the experimenter placed it at the "
                                   "course's start (the sim robot is put there)")


class StopRequest(BaseModel):
    pins: int | None = Field(default=None, ge=0, le=1000)
    notes: str | None = Field(default=None, max_length=5000)


class AbortRequest(BaseModel):
    reason: str = Field(min_length=1, max_length=1000)


class TrialChange(BaseModel):
    pins: int | None = Field(default=None, ge=0, le=1000)
    add_pins: int | None = Field(default=None, ge=-1000, le=1000,
                                 description="count pins on from the stored count (+1, -1)")
    notes: str | None = Field(default=None, max_length=5000)
    travel_time_s: float | None = Field(default=None, ge=0, lt=86400)
    reason: str | None = Field(default=None, max_length=1000,
                               description="why an ended trial's pins or travel time are "
                                           "corrected (required for that)")


class RedoRequest(BaseModel):
    reason: str = Field(default="", max_length=1000,
                        description="why the trial is run again (required for a completed "
                                    "trial; an aborted one's defaults to its abort reason)")


class QuestionnaireRequest(BaseModel):
    interface: str = Field(max_length=32)
    instrument: Literal["sus", "tlx"]
    answers: dict


State = Annotated[WristPilot, Depends(app_state)]
# Who is calling (the router's own dependency, which FastAPI runs once per request).
Caller = Annotated[Principal, Depends(require_admin)]


# Studies ----------------------------------------------------------------------------

@router.post("/studies", status_code=201, response_model=StudyView,
             response_model_exclude_unset=True)
async def create_study(body: StudyRequest, state: State, caller: Caller) -> dict:
    return await asyncio.to_thread(lambda: state.study.create_study(
        body.name, body.interfaces, body.courses, body.penalty_per_pin_s,
        body.counterbalancing, body.notes, body.timing, account=caller.name))


@router.get("/studies", response_model=StudyList, response_model_exclude_unset=True)
async def list_studies(state: State) -> dict:
    return {"studies": await asyncio.to_thread(state.study.list_studies)}


@router.get("/studies/{study_id}", response_model=StudyView, response_model_exclude_unset=True)
async def get_study(study_id: int, state: State) -> dict:
    return await asyncio.to_thread(state.study.get_study, study_id)


@router.patch("/studies/{study_id}", response_model=StudyView, response_model_exclude_unset=True)
async def update_study(study_id: int, body: StudyChange, state: State,
                       caller: Caller) -> dict:
    return await asyncio.to_thread(lambda: state.study.update_study(
        study_id, notes=body.notes, penalty_per_pin_s=body.penalty_per_pin_s,
        account=caller.name))


@router.get("/studies/{study_id}/audit", response_model=AuditTrail,
            response_model_exclude_unset=True)
async def study_audit(study_id: int, state: State, participant_id: int | None = None) -> dict:
    """The study's audit trail, oldest first: {at, account, action, target, before,
    after} per change; with participant_id, that participant's entries and its
    trials'."""
    return {"entries": await asyncio.to_thread(state.study.audit, study_id,
                                               participant_id)}


@router.get("/studies/{study_id}/report", response_model=StudyReport,
            response_model_exclude_unset=True)
async def study_report(study_id: int, state: State) -> dict:
    return await asyncio.to_thread(state.study.report, study_id)


@router.get("/studies/{study_id}/export", response_class=PlainTextResponse,
            responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}}})
async def export_study(study_id: int, state: State,
                       format: Literal["long", "wide", "items", "audit", "codebook"] = "long",
                       identities: bool = False) -> PlainTextResponse:
    study = await asyncio.to_thread(state.study.get_study, study_id)
    if identities and format != "long":
        raise StudyError("identities: only the long format has names and contacts")
    text = await asyncio.to_thread(state.study.export, study_id, format, identities)
    filename = f"{study['name'].replace(' ', '_')}-{format}.csv"
    return PlainTextResponse(text, media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="{filename}"'})


@router.post("/import", status_code=201, response_model=ImportResult,
             response_model_exclude_unset=True)
async def import_study(request: Request, state: State, caller: Caller, study: str) -> dict:
    """A long CSV into the named study (created when new), all or nothing."""
    text = await read_text_body(request)
    return await asyncio.to_thread(
        lambda: state.study.import_long(text, study, account=caller.name))


@router.get("/questionnaire-forms", response_model=QuestionnaireForms,
            response_model_exclude_unset=True)
async def questionnaire_forms() -> dict:
    """What the console needs to draw the SUS and NASA-TLX forms: the item texts, the
    subscales with their questions and scale ends, and the 15 pairwise comparisons keyed
    as the questionnaire route expects them (see server.study.questionnaires), in their
    canonical order (a participant's own order: the participant forms route). The
    response model keeps the keys this route has always given."""
    return form_spec()


# Participants -----------------------------------------------------------------------

@router.post("/studies/{study_id}/participants", status_code=201, response_model=ParticipantView,
             response_model_exclude_unset=True)
async def add_participant(study_id: int, body: ParticipantRequest, state: State,
                          caller: Caller) -> dict:
    return await asyncio.to_thread(
        lambda: state.study.add_participant(
            study_id, body.code, age_band=body.age_band, handedness=body.handedness,
            prior_experience=body.prior_experience, consent=body.consent, name=body.name,
            contact=body.contact, notes=body.notes, account=caller.name))


@router.get("/studies/{study_id}/participants", response_model=ParticipantList,
            response_model_exclude_unset=True)
async def list_participants(study_id: int, state: State) -> dict:
    return {"participants": await asyncio.to_thread(state.study.list_participants,
                                                    study_id)}


@router.patch("/participants/{participant_id}", response_model=ParticipantView,
              response_model_exclude_unset=True)
async def update_participant(participant_id: int, body: ParticipantChange,
                             state: State, caller: Caller) -> dict:
    changes = body.model_dump(exclude_unset=True)
    return await asyncio.to_thread(lambda: state.study.update_participant(
        participant_id, account=caller.name, **changes))


@router.get("/participants/{participant_id}/identity", response_model=Identity,
            response_model_exclude_unset=True)
async def participant_identity(participant_id: int, state: State) -> dict:
    return await asyncio.to_thread(state.study.identity, participant_id)


@router.get("/participants/{participant_id}/run-sheet", response_model=RunSheet,
            response_model_exclude_unset=True)
async def run_sheet(participant_id: int, state: State) -> dict:
    return await asyncio.to_thread(state.study.run_sheet, participant_id)


@router.post("/participants/{participant_id}/order", response_model=RunSheet,
             response_model_exclude_unset=True)
async def reorder(participant_id: int, body: ReorderRequest, state: State,
                  caller: Caller) -> dict:
    return await asyncio.to_thread(lambda: state.study.reorder(
        participant_id, body.trial_ids, body.reason, account=caller.name))


@router.post("/participants/{participant_id}/questionnaires", status_code=201,
             response_model=QuestionnaireAnswer, response_model_exclude_unset=True)
async def answer_questionnaire(participant_id: int, body: QuestionnaireRequest,
                               state: State, caller: Caller) -> dict:
    return await asyncio.to_thread(lambda: state.study.answer_questionnaire(
        participant_id, body.interface, body.instrument, body.answers,
        account=caller.name))


@router.get("/participants/{participant_id}/questionnaires", response_model=QuestionnaireAnswers,
            response_model_exclude_unset=True)
async def list_questionnaires(participant_id: int, state: State) -> dict:
    return {"responses": await asyncio.to_thread(state.study.questionnaires,
                                                 participant_id)}


# Trials -----------------------------------------------------------------------------

@router.get("/trials/{trial_id}", response_model=TrialNow, response_model_exclude_unset=True)
async def get_trial(trial_id: int, state: State) -> dict:
    return await asyncio.to_thread(state.study.get_trial, trial_id)


@router.post("/trials/{trial_id}/start", response_model=TrialStarted,
             response_model_exclude_unset=True)
async def start_trial(trial_id: int, body: StartRequest, state: State,
                      caller: Caller) -> dict:
    rig = rig_of(state, body.rig)
    return await state.start_trial(trial_id, rig, body.at_start_confirmed,
                                   account=caller.name)


class TimingRequest(BaseModel):
    timing: Literal["course", "manual"]


class HandRequest(BaseModel):
    hand: Literal["left", "right"] | None


@router.put("/studies/{study_id}/timing", response_model=StudyView,
            response_model_exclude_unset=True)
async def set_study_timing(study_id: int, body: TimingRequest, state: State,
                           caller: Caller) -> dict:
    """The study's timing rule: `course` (left the start zone to the goal) or `manual`
    (Start to Stop)."""
    return await asyncio.to_thread(lambda: state.study.set_timing(
        study_id, body.timing, account=caller.name))


@router.put("/participants/{participant_id}/hand", response_model=ParticipantView,
            response_model_exclude_unset=True)
async def set_participant_hand(participant_id: int, body: HandRequest,
                               state: State, caller: Caller) -> dict:
    """The wrist the participant wears the watch on (null: not said)."""
    return await asyncio.to_thread(lambda: state.study.set_hand(
        participant_id, body.hand, account=caller.name))


@router.post("/trials/{trial_id}/stop", response_model=TrialView, response_model_exclude_unset=True)
async def stop_trial(trial_id: int, body: StopRequest, state: State,
                     caller: Caller) -> dict:
    return await state.stop_trial(trial_id, body.pins, body.notes, account=caller.name)


@router.post("/trials/{trial_id}/abort", response_model=TrialView,
             response_model_exclude_unset=True)
async def abort_trial(trial_id: int, body: AbortRequest, state: State,
                      caller: Caller) -> dict:
    return await state.abort_trial(trial_id, body.reason, account=caller.name)


@router.post("/trials/{trial_id}/redo", status_code=201, response_model=TrialView,
             response_model_exclude_unset=True)
async def redo_trial(trial_id: int, state: State, caller: Caller,
                     body: RedoRequest | None = None) -> dict:
    reason = body.reason if body is not None else ""
    return await asyncio.to_thread(lambda: state.study.redo_trial(
        trial_id, reason, account=caller.name))


@router.patch("/trials/{trial_id}", response_model=TrialView, response_model_exclude_unset=True)
async def update_trial(trial_id: int, body: TrialChange, state: State,
                       caller: Caller) -> dict:
    """Pins and notes while the trial runs, notes at any time; after it ended, its pins
    and travel time only as a correction with a `reason` (rescored; the original is kept
    in the audit trail and shown as the trial's `original`)."""
    return await asyncio.to_thread(lambda: state.study.update_trial(
        trial_id, pins=body.pins, notes=body.notes, travel_time_s=body.travel_time_s,
        add_pins=body.add_pins, reason=body.reason, account=caller.name))


@router.get("/trials/{trial_id}/telemetry", responses=streamed_json(
    TrialTelemetry, "The trial's telemetry as columns, and its events (streamed)."))
async def trial_telemetry(trial_id: int, state: State) -> StreamingResponse:
    # An hour at the control rate is megabytes of JSON: streamed, a piece at a time.
    document, array, events = await asyncio.to_thread(state.study.telemetry_array,
                                                      trial_id)
    return columns_response(document, "data", telemetry.COLUMNS, array,
                            after={"events": events})


@router.get("/rigs/{rig}/running", response_model=RunningTrial, response_model_exclude_unset=True)
async def running_trial(rig: Annotated[Rig, Depends(get_rig)], state: State) -> dict:
    """The trial running on the rig ({"trial": null} if none): a reloaded console
    restores its timer from it."""
    return {"trial": await asyncio.to_thread(state.study.running_trial, rig.name)}
