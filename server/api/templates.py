"""Template sets: build from recordings with a recognition method (with the quality
report, both methods' figures for the verified one), list, fetch, draw the confusion
matrix as SVG, activate, and choose the participant whose set a rig uses."""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, HTTPException, Query
from fastapi.responses import Response
from pydantic import BaseModel, Field

from server.api.auth import require_admin
from server.api.rest import app_state, get_rig
from server.api.rig_responses import RigState
from server.api.training_responses import TemplateSetList, TemplateSetView
from server.app import WristPilot
from server.control.rig import Rig
from server.recognition.figures import confusion_svg
from server.recognition.methods import ready_set

router = APIRouter(prefix="/api", dependencies=[Depends(require_admin)])


class BuildRequest(BaseModel):
    recordings: list[int] = Field(min_length=1, max_length=50)
    participant: str | None = Field(default=None, max_length=64)
    hand: Literal["right", "left"] = "right"
    method: Literal["paper", "verified", "segmented"] = "paper"


class ParticipantRequest(BaseModel):
    participant: str | None = Field(default=None, max_length=64)


@router.post("/template-sets", status_code=201, response_model=TemplateSetView,
             response_model_exclude_unset=True)
async def build_set(body: BuildRequest, state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    return await asyncio.to_thread(state.template_sets.build, body.recordings,
                                   body.participant, body.hand, body.method)


@router.get("/template-sets", response_model=TemplateSetList, response_model_exclude_unset=True)
async def list_sets(state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    return {"template_sets": await asyncio.to_thread(state.template_sets.all)}


@router.get("/template-sets/{set_id}", response_model=TemplateSetView,
            response_model_exclude_unset=True)
async def get_set(set_id: int, state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    return await asyncio.to_thread(state.template_sets.get, set_id)


@router.get("/template-sets/{set_id}/confusion.svg", response_class=Response,
            responses={200: {"content": {"image/svg+xml": {"schema": {"type": "string"}}}}})
async def confusion_picture(set_id: int, state: Annotated[WristPilot, Depends(app_state)],
                            method: str | None = Query(default=None, max_length=16)
                            ) -> Response:
    """The leave-one-out confusion matrix of one method in the set's report (default:
    the set's own), as an SVG file."""
    described = await asyncio.to_thread(state.template_sets.get, set_id)
    report = described["report"]
    methods = report.get("methods") or {described["method"]: report}
    chosen = method or described["method"]
    if chosen not in methods:
        raise HTTPException(422, detail=f"method: set {set_id} has figures for "
                                        f"{', '.join(methods)}, not {chosen!r}")
    figures = methods[chosen]
    accuracy = figures.get("loo_accuracy")
    who = described["participant"] or "shared"
    subtitle = (f"leave-one-out accuracy {accuracy * 100:.1f} % · {who} · {described['hand']} hand"
                if accuracy is not None else f"{who} · {described['hand']} hand")
    svg = confusion_svg(figures["labels"], figures["confusion"],
                        f"Template set #{set_id}: {chosen} method", figures.get("rejected"),
                        subtitle)
    name = f"template-set-{set_id}-{chosen}-confusion.svg"
    return Response(svg, media_type="image/svg+xml",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})


@router.post("/template-sets/{set_id}/activate", response_model=TemplateSetView,
             response_model_exclude_unset=True)
async def activate_set(set_id: int, state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    stored = await asyncio.to_thread(state.template_sets.stored, set_id)
    try:
        await asyncio.to_thread(ready_set, stored.templates, stored.method)
    except ValueError as exc:  # left as it was: the rigs keep what they recognise with
        raise HTTPException(422, detail=f"template set {set_id}: this version cannot "
                                        f"recognise with it: {exc}") from None
    described = await asyncio.to_thread(state.template_sets.activate, set_id)
    for rig in state.rigs.values():  # connected watches switch at once
        if rig.watch is not None:
            await state.load_templates(rig, rig.watch.hand)
    return described


@router.put("/rigs/{rig}/participant", response_model=RigState, response_model_exclude_unset=True)
async def set_participant(body: ParticipantRequest, rig: Annotated[Rig, Depends(get_rig)],
                          state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    rig.participant = body.participant
    await state.load_templates(rig, rig.watch.hand if rig.watch else "right")
    return rig.state()
