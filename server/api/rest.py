"""The REST API under /api: health, pairing, rigs (state, mode, e-stop, settings)."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST
from pydantic import AfterValidator, BaseModel, Field, WithJsonSchema
from pydantic_core import PydanticCustomError

from server import __version__
from server.api.auth import require_admin
from server.api.rig_responses import (
    ControlTaken,
    DeviceList,
    GestureLog,
    Health,
    PairingCode,
    RigList,
    RigState,
)
from server.app import WristPilot
from server.control.controller import ControllerSettings
from server.control.mapping import MappingSettings
from server.control.modes import DEFAULT_GESTURE_ACTIONS, Action, Mode
from server.control.rig import Rig
from server.sensing.wrist import WristSettings
from server.settings import BY_NAME, SettingError, check_dead_band

router = APIRouter(prefix="/api")
# Handlers that touch a rig are async: they then run on the event loop that runs the rigs,
# never in a worker thread beside it.
admin = [Depends(require_admin)]


# The dependencies are coroutines: FastAPI runs a plain def one in a worker thread, a hop
# per request (and a thread that starts from the web loop's thread inherits its raised
# priority, server/control/priority.py).
async def app_state(request: Request) -> WristPilot:
    return request.app.state.wristpilot


def rig_of(state: WristPilot, rig: str) -> Rig:
    """The rig of that name; 404 naming it if the server runs none."""
    if rig not in state.rigs:
        raise HTTPException(404, detail=f"rig: no rig called {rig!r}")
    return state.rigs[rig]


async def get_rig(rig: str, state: Annotated[WristPilot, Depends(app_state)]) -> Rig:
    return rig_of(state, rig)


class PairRequest(BaseModel):
    code: str = Field(pattern=r"^[0-9]{6}$", description="the 6-digit pairing code")
    rig: str | None = None
    device: str = Field(default="", max_length=200)


class PairResponse(BaseModel):
    token: str
    rig: str


class ModeRequest(BaseModel):
    mode: Literal["autonomous", "teleoperated"]


class EstopRequest(BaseModel):
    engaged: bool


def _bounded(name: str) -> object:
    """A float field of the settings API checked by server/settings.py's table (SI
    units), refused with the table's message; its bounds are in the OpenAPI schema."""
    setting = BY_NAME[name]

    def check(value: float) -> float:
        try:
            return setting.check_si(value)
        except SettingError as exc:
            raise PydanticCustomError("setting", exc.reason) from None

    return Annotated[float, AfterValidator(check),
                     WithJsonSchema({"type": "number", **setting.si_bounds()})]


class RigSettings(BaseModel):
    """Operator settings of a rig; angles in radians, speeds in m/s and rad/s."""

    hand: Literal["right", "left"] = "right"
    invert_roll: bool = False
    invert_pitch: bool = False
    max_roll: _bounded("max_roll")  # type: ignore[valid-type]
    max_pitch: _bounded("max_pitch")  # type: ignore[valid-type]
    dead_band: _bounded("dead_band")  # type: ignore[valid-type]
    max_linear: _bounded("max_linear") | None = None  # type: ignore[valid-type]
    max_angular: _bounded("max_angular") | None = None  # type: ignore[valid-type]
    max_linear_accel: _bounded("max_linear_accel")  # type: ignore[valid-type]
    max_angular_accel: _bounded("max_angular_accel")  # type: ignore[valid-type]
    dead_man_timeout: _bounded("dead_man_timeout")  # type: ignore[valid-type]
    gesture_actions: dict[str, Action] = Field(
        default_factory=lambda: dict(DEFAULT_GESTURE_ACTIONS),
        description="what each recognised gesture does: toggle_mode, teleoperate, "
                    "autonomous or none")


def settings_of(rig: Rig) -> RigSettings:
    s = rig.controller.settings
    # Not validated again: a rig's settings were checked when they were set, and a GET
    # must answer whatever they are.
    return RigSettings.model_construct(
        hand=s.wrist.hand, invert_roll=s.wrist.invert_roll,
        invert_pitch=s.wrist.invert_pitch, max_roll=s.mapping.max_roll,
        max_pitch=s.mapping.max_pitch, dead_band=s.mapping.dead_band,
        max_linear=s.max_linear, max_angular=s.max_angular,
        max_linear_accel=s.mapping.max_linear_accel,
        max_angular_accel=s.mapping.max_angular_accel, dead_man_timeout=s.safety.timeout,
        gesture_actions=dict(rig.controller.modes.actions))


@router.get("/health", response_model=Health, response_model_exclude_unset=True)
def health() -> dict:
    return {"status": "ok", "version": __version__}


@router.post("/pair", response_model=PairResponse)
async def pair(body: PairRequest, request: Request,
               state: Annotated[WristPilot, Depends(app_state)]) -> PairResponse:
    """A code pairs the watch with the rig it was shown for (each rig has its own). The
    code is spent only once the device is saved: a pairing the database refused (503)
    can be tried again with the same code."""
    client = request.client.host if request.client else "unknown"
    if body.rig is not None and body.rig not in state.pairing:
        raise HTTPException(404, detail=f"rig: no rig called {body.rig!r}")
    names = [body.rig] if body.rig is not None else list(state.pairing)
    for name in names:
        locked = state.pairing[name].locked_for()
        if locked > 0:
            wait = max(1, round(locked + 0.5))
            raise HTTPException(429, detail=f"pairing: locked for {wait} s after too many "
                                            f"wrong codes (rig {name}); wait",
                                headers={"Retry-After": str(wait)})
    if any(state.pairing[name].rate_limited(client) for name in names):
        raise HTTPException(429, detail="code: too many wrong codes; wait a minute",
                            headers={"Retry-After": "60"})
    for name in names:
        codes = state.pairing[name]
        async with codes.lock:
            if codes.matches(body.code):
                token = await state.create_device(name, body.device)
                codes.spend(body.code)
                return PairResponse(token=token, rig=name)
    for name in names:  # a wrong code counts against every rig it could have been for
        state.pairing[name].fail(client)
    raise HTTPException(401, detail="code: wrong or expired pairing code")


@router.get("/rigs", dependencies=admin, response_model=RigList, response_model_exclude_unset=True)
async def list_rigs(state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    return {"rigs": [rig.state() for rig in state.rigs.values()]}


@router.get("/rigs/{rig}", dependencies=admin, response_model=RigState,
            response_model_exclude_unset=True)
async def rig_state(rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    return rig.state()


@router.get("/rigs/{rig}/pairing", dependencies=admin, response_model=PairingCode,
            response_model_exclude_unset=True)
async def pairing_code(rig: Annotated[Rig, Depends(get_rig)],
                 state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    """The rig's pairing code; locked_for: the seconds pairing stays locked after too
    many wrong codes (0 when it is not)."""
    codes = state.pairing[rig.name]
    current = codes.peek()
    return {"code": current.code, "expires_in": round(current.expires_at - time.monotonic(), 1),
            "locked_for": round(codes.locked_for(), 1)}


@router.post("/rigs/{rig}/mode", dependencies=admin, response_model=RigState,
             response_model_exclude_unset=True)
async def set_mode(body: ModeRequest, rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    mode = Mode(body.mode)
    refusal = rig.drive_refusal() if mode is Mode.TELEOPERATED else None
    if refusal is not None:
        raise HTTPException(409, detail=f"mode: cannot switch to {mode}: {refusal}")
    if not await rig.request_mode(mode):
        reason = ("the e-stop is engaged" if rig.controller.modes.estop
                  else "a gesture recording is running on this rig" if rig.recording
                  is not None else "no watch is connected")
        raise HTTPException(409, detail=f"mode: cannot switch to {mode}: {reason}")
    return rig.state()


@router.post("/rigs/{rig}/estop", dependencies=admin, response_model=RigState,
             response_model_exclude_unset=True)
async def set_estop(body: EstopRequest, rig: Annotated[Rig, Depends(get_rig)]) -> dict:
    await rig.set_estop(body.engaged)
    return rig.state()


@router.get("/rigs/{rig}/settings", dependencies=admin, response_model=RigSettings)
async def get_settings(rig: Annotated[Rig, Depends(get_rig)]) -> RigSettings:
    return settings_of(rig)


@router.put("/rigs/{rig}/settings", dependencies=admin, response_model=RigSettings)
async def put_settings(body: RigSettings, rig: Annotated[Rig, Depends(get_rig)]) -> RigSettings:
    current = rig.controller.settings
    try:
        check_dead_band(body.dead_band, body.max_roll, body.max_pitch)
    except SettingError as exc:
        raise HTTPException(422, detail=str(exc)) from None
    settings = ControllerSettings(
        mapping=MappingSettings(max_roll=body.max_roll, max_pitch=body.max_pitch,
                                dead_band=body.dead_band,
                                max_linear_accel=body.max_linear_accel,
                                max_angular_accel=body.max_angular_accel),
        safety=replace(current.safety, timeout=body.dead_man_timeout),
        wrist=WristSettings(hand=body.hand, invert_roll=body.invert_roll,
                            invert_pitch=body.invert_pitch),
        max_linear=body.max_linear, max_angular=body.max_angular)
    known = {t.name for t in rig.templates_for(body.hand)}
    unknown = sorted(set(body.gesture_actions) - known)
    if unknown:
        raise HTTPException(422, detail=f"gesture_actions.{unknown[0]}: no such gesture; "
                                        f"known: {', '.join(sorted(known))}")
    rig.controller.apply_settings(settings)
    rig.controller.modes.actions = {**rig.controller.modes.actions, **body.gesture_actions}
    return settings_of(rig)


@router.get("/rigs/{rig}/gestures", dependencies=admin, response_model=GestureLog,
            response_model_exclude_unset=True)
async def gesture_log(rig: Annotated[Rig, Depends(get_rig)],
                      state: Annotated[WristPilot, Depends(app_state)],
                      limit: int = 50) -> dict:
    if not 1 <= limit <= 1000:
        raise HTTPException(422, detail="limit: must be 1 to 1000")
    return {"gestures": await state.recent_gestures(rig.name, limit)}


# Devices and control --------------------------------------------------------------

@router.get("/devices", dependencies=admin, response_model=DeviceList,
            response_model_exclude_unset=True)
async def list_devices(state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    """Paired watches: revoked ones stay listed, marked."""
    return {"devices": await state.list_devices()}


@router.post("/devices/{device_id}/revoke", dependencies=admin, response_model=DeviceList,
             response_model_exclude_unset=True)
async def revoke_device(device_id: int, state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    if not await state.revoke_device(device_id):
        raise HTTPException(404, detail=f"device: no device {device_id}")
    return {"devices": await state.list_devices()}


@router.post("/rigs/{rig}/control", dependencies=admin, response_model=ControlTaken,
             response_model_exclude_unset=True)
async def take_control(rig: Annotated[Rig, Depends(get_rig)],
                       state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    """The console takes control: the watch is disconnected (Autonomous, robot stopped)
    and may not control the rig again until DELETE /api/rigs/{rig}/control."""
    taken_from = await state.take_control(rig.name)
    return {"taken_from": taken_from, **rig.state()}


@router.delete("/rigs/{rig}/control", dependencies=admin, response_model=RigState,
               response_model_exclude_unset=True)
async def allow_control(rig: Annotated[Rig, Depends(get_rig)],
                        state: Annotated[WristPilot, Depends(app_state)]) -> dict:
    """Let the watch the console took control from connect again."""
    state.allow_control(rig.name)
    return rig.state()


@router.get("/metrics", dependencies=admin, include_in_schema=False)
async def metrics(state: Annotated[WristPilot, Depends(app_state)]) -> Response:
    """Prometheus text format (scrape with the admin token as a bearer token)."""
    return Response(state.metrics.render(), media_type=CONTENT_TYPE_LATEST)
