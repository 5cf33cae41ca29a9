"""Template sets: build from recordings (with the quality report), list, activate, and
choose the participant whose set a rig uses."""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Depends
from pydantic import BaseModel, Field

from server.api.auth import require_admin
from server.api.rest import app_state, get_rig
from server.api.state import AppState
from server.control.rig import Rig

router = APIRouter(prefix="/api", dependencies=[Depends(require_admin)])


class BuildRequest(BaseModel):
    recordings: list[int] = Field(min_length=1, max_length=50)
    participant: str | None = Field(default=None, max_length=64)
    hand: Literal["right", "left"] = "right"


class ParticipantRequest(BaseModel):
    participant: str | None = Field(default=None, max_length=64)


@router.post("/template-sets", status_code=201)
async def build_set(body: BuildRequest, state: Annotated[AppState, Depends(app_state)]) -> dict:
    return await asyncio.to_thread(state.template_sets.build, body.recordings,
                                   body.participant, body.hand)


@router.get("/template-sets")
async def list_sets(state: Annotated[AppState, Depends(app_state)]) -> dict:
    return {"template_sets": await asyncio.to_thread(state.template_sets.list)}


@router.post("/template-sets/{set_id}/activate")
async def activate_set(set_id: int, state: Annotated[AppState, Depends(app_state)]) -> dict:
    described = await asyncio.to_thread(state.template_sets.activate, set_id)
    for rig in state.rigs.values():  # connected watches switch at once
        if rig.watch is not None:
            await state.load_templates(rig, rig.watch.hand)
    return described


@router.put("/rigs/{rig}/participant")
async def set_participant(body: ParticipantRequest, rig: Annotated[Rig, Depends(get_rig)],
                          state: Annotated[AppState, Depends(app_state)]) -> dict:
    rig.participant = body.participant
    await state.load_templates(rig, rig.watch.hand if rig.watch else "right")
    return rig.state()
