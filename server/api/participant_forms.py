"""Questionnaires as the run sheet gives them, and the participant's own view of one.

For the experimenter (signed in, or the admin token; under /api/study): the forms as a
participant is shown them (their NASA-TLX pair order), where each form stands (later,
due, answered, skipped), saving a form and skipping one with a reason (both audited with
the account), and making a participant link.

For the participant (no account; under /api/form and the page /form/): a link's code,
sent in the X-Form-Code header, reads that one form and submits it once. The code is
random (60 bits), kept only as a hash, closed once submitted (or saved or skipped from
the console, or replaced by a newer link) and void after its time. It opens nothing
else: every other route still wants the console's credentials. A missing or unknown
code is 401, a closed or expired one 403; wrong codes from one address are rate limited
(429). The page is served from the server, with no way on to the console."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Header, HTTPException, Request
from fastapi.responses import FileResponse, RedirectResponse
from pydantic import BaseModel, Field

from server.api.auth import Principal, require_admin
from server.api.rest import app_state
from server.api.study_responses import (
    FormLink,
    FormSubmitted,
    LinkedForm,
    ParticipantForms,
    QuestionnaireAnswer,
    QuestionnaireSkipView,
    QuestionnaireStatus,
)
from server.app import WristPilot
from server.limits import Attempt, FailureLimiter
from server.study.questionnaire_records import (
    LINK_LIFETIME_RANGE_S,
    LINK_LIFETIME_S,
    LinkRefused,
)

router = APIRouter()
PAGE = Path(str(resources.files("server"))) / "web" / "participant_form.html"
CODE_HEADER = "X-Form-Code"
# Wrong codes per client address: a participant mistypes a few times; a guesser stops.
CODE_FAILURES = 20
CODE_WINDOW_S = 300.0

State = Annotated[WristPilot, Depends(app_state)]
Experimenter = Annotated[Principal, Depends(require_admin)]
FormCode = Annotated[str | None, Header(alias=CODE_HEADER, description=(
    "the participant link's code (as shown, dashes optional)"))]


class AnswerRequest(BaseModel):
    interface: str = Field(max_length=32)
    instrument: Literal["sus", "tlx"]
    answers: dict


class SkipRequest(BaseModel):
    interface: str = Field(max_length=32)
    instrument: Literal["sus", "tlx"]
    reason: str = Field(max_length=1000, description="why the form is not given (kept)")


class LinkRequest(BaseModel):
    interface: str = Field(max_length=32)
    instrument: Literal["sus", "tlx"]
    expires_in_s: int = Field(default=LINK_LIFETIME_S, ge=LINK_LIFETIME_RANGE_S[0],
                              le=LINK_LIFETIME_RANGE_S[1])


class FormSubmission(BaseModel):
    answers: dict


# The experimenter's side ----------------------------------------------------------

@router.get("/api/study/participants/{participant_id}/questionnaires/forms",
            response_model=ParticipantForms, response_model_exclude_unset=True)
async def participant_forms(participant_id: int, state: State, _: Experimenter) -> dict:
    """The SUS and NASA-TLX forms as this participant is shown them: the TLX pairs in
    the participant's own random order and sides (drawn once, then kept)."""
    return await asyncio.to_thread(state.study.participant_forms, participant_id)


@router.get("/api/study/participants/{participant_id}/questionnaires/status",
            response_model=QuestionnaireStatus, response_model_exclude_unset=True)
async def questionnaire_status(participant_id: int, state: State, _: Experimenter) -> dict:
    """After each interface block, its SUS and NASA-TLX: later, due, answered or skipped
    (with the reason)."""
    return {"questionnaires": await asyncio.to_thread(state.study.questionnaire_status,
                                                      participant_id)}


@router.post("/api/study/participants/{participant_id}/questionnaires/answers",
             status_code=201, response_model=QuestionnaireAnswer, response_model_exclude_unset=True)
async def save_questionnaire(participant_id: int, body: AnswerRequest, state: State,
                             principal: Experimenter) -> dict:
    """Score and save a form, audited with the signed-in account."""
    return await asyncio.to_thread(lambda: state.study.answer_questionnaire(
        participant_id, body.interface, body.instrument, body.answers,
        account=principal.name))


@router.post("/api/study/participants/{participant_id}/questionnaires/skips",
             status_code=201, response_model=QuestionnaireSkipView,
             response_model_exclude_unset=True)
async def skip_questionnaire(participant_id: int, body: SkipRequest, state: State,
                             principal: Experimenter) -> dict:
    """Skip a form with a reason: the next Start no longer waits for it."""
    return await asyncio.to_thread(lambda: state.study.skip_questionnaire(
        participant_id, body.interface, body.instrument, body.reason,
        account=principal.name))


@router.post("/api/study/participants/{participant_id}/questionnaires/links",
             status_code=201, response_model=FormLink, response_model_exclude_unset=True)
async def create_link(participant_id: int, body: LinkRequest, state: State,
                      principal: Experimenter) -> dict:
    """A code (and the page's path with it) that opens this one form on the
    participant's tablet and submits it once; shown here only."""
    return await asyncio.to_thread(lambda: state.study.create_questionnaire_link(
        participant_id, body.interface, body.instrument, account=principal.name,
        expires_in_s=body.expires_in_s))


# The participant's side -----------------------------------------------------------

def _limiter(request: Request) -> FailureLimiter:
    limiter = getattr(request.app.state, "form_code_failures", None)
    if limiter is None:
        limiter = request.app.state.form_code_failures = FailureLimiter(
            CODE_FAILURES, CODE_WINDOW_S)
    return limiter


async def _with_code(request: Request, code: str | None,
                     work: Callable[[str], dict]) -> dict:
    """Run work(code) in a worker thread as the code allows: 401 without a code or with
    a wrong one (counted against the address), 403 for a closed or expired one."""
    if not code:
        raise HTTPException(401, detail=f"{CODE_HEADER}: the form's code is missing")
    address = f"address:{request.client.host if request.client else 'unknown'}"
    attempt = _limiter(request).attempt(address)
    if not isinstance(attempt, Attempt):
        raise HTTPException(429, detail=f"form code: too many wrong codes; wait "
                                        f"{math.ceil(attempt)} s",
                            headers={"Retry-After": str(math.ceil(attempt))})
    try:
        result = await asyncio.to_thread(work, code)
    except LinkRefused as exc:
        if exc.status != 401:
            attempt.succeeded()  # a real code, only closed: no guess
        raise HTTPException(exc.status, detail=str(exc)) from None
    except Exception:
        attempt.succeeded()  # a real code whose answers were refused, or the database
        raise
    attempt.succeeded()
    return result


@router.get("/api/form", response_model=LinkedForm, response_model_exclude_unset=True)
async def read_form(request: Request, state: State, code: FormCode = None) -> dict:
    """The one form the code opens, as the participant is to see it."""
    return await _with_code(request, code, state.study.questionnaire_link)


@router.post("/api/form", status_code=201, response_model=FormSubmitted,
             response_model_exclude_unset=True)
async def submit_form(request: Request, body: FormSubmission, state: State,
                      code: FormCode = None) -> dict:
    """Save the form (audited as "participant"); the code is then closed. Answers that
    are refused (422, naming the field) leave it open, to be corrected."""
    return await _with_code(request, code, lambda c: state.study.submit_questionnaire_link(
        c, body.answers))


@router.get("/form", include_in_schema=False)
def form_redirect() -> RedirectResponse:
    return RedirectResponse("/form/")


@router.get("/form/", include_in_schema=False)
def form_page() -> FileResponse:
    # no-store: a shared tablet's back button or cache must not show a submitted form.
    return FileResponse(PAGE, media_type="text/html",
                        headers={"Cache-Control": "no-store"})
