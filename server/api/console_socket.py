"""The console's WebSocket, /ws/console/{rig}: live state of a rig at up to 10 Hz, and
the remote control (the study's baseline): {"type": "remote_claim"} takes the rig from
its watch, then {"type": "remote", "forward", "turn", "held"} frames drive it while the
dead-man button is held, until {"type": "remote_release"} or the socket closes (the
robot stops, and the watch may come back).

Browsers cannot set headers on a WebSocket, so the admin token comes in the first
frame, {"type": "hello", "token": "..."}; a signed-in console sends {"type": "hello"}
and its session cookie authenticates it, provided the page is one of this server's
(browsers open WebSockets cross-site without asking, cookies included).

Frames beyond the rate limit are dropped and a flood is disconnected (1008), as on the
watch's socket (socket_io.FrameRateLimit), and its address is refused a new console
socket for FLOOD_COOLDOWN_S (1008 again, saying how long); every send has a deadline
(SEND_TIMEOUT), past which a console that does not read is dropped.
"""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.api.auth import SESSION_COOKIE, is_admin_token, same_origin, session_of
from server.api.protocol import (
    CLOSE_PROTOCOL,
    CLOSE_UNAUTHORIZED,
    ProtocolError,
    parse_frame,
    parse_remote,
)
from server.api.socket_io import (
    CLOSE_FLOOD,
    Flood,
    FrameRateLimit,
    FrameSender,
    close_flood,
    receive_text,
    refuse,
)
from server.api.watch_socket import HELLO_TIMEOUT
from server.app import WristPilot
from server.control.rig import RecordingRefused, Rig, RigBusy

router = APIRouter()
CLOSE_NO_SUCH_RIG = 4404
SEND_TIMEOUT = 2.0  # s; state goes out at 10 Hz, so a console this far behind is not reading
CONSOLE_TYPES = frozenset({"remote", "remote_claim", "remote_release"})
FLOOD_COOLDOWN_S = 10.0  # an address that flooded its console socket waits this long


def _address(websocket: WebSocket) -> str:
    return websocket.client.host if websocket.client else "unknown"


def _cooling(state: WristPilot, address: str) -> float:
    """Seconds this address must still wait after its flood (0: none)."""
    now = time.monotonic()
    for known, until in list(state.console_floods.items()):
        if until <= now:
            del state.console_floods[known]
    return max(0.0, state.console_floods.get(address, now) - now)


@router.websocket("/ws/console/{rig_name}")
async def console_socket(websocket: WebSocket, rig_name: str) -> None:
    state: WristPilot = websocket.app.state.wristpilot
    await websocket.accept()
    wait = _cooling(state, _address(websocket))
    if wait > 0:
        await refuse(websocket, ProtocolError("rate_limited", f"this address flooded a "
                                               f"console socket: wait {wait:.0f} s"),
                     CLOSE_FLOOD)
        return
    rig = state.rigs.get(rig_name)
    if rig is None:
        await refuse(websocket, ProtocolError("invalid_message", f"rig: no rig called "
                                               f"{rig_name!r}"), CLOSE_NO_SUCH_RIG)
        return
    try:
        hello = parse_frame(await asyncio.wait_for(receive_text(websocket), HELLO_TIMEOUT))
    except (TimeoutError, ProtocolError):
        await refuse(websocket, ProtocolError("invalid_message", "the first frame must be "
                                               '{"type": "hello", "token": ...}'),
                      CLOSE_PROTOCOL)
        return
    except WebSocketDisconnect:
        return
    if not await _authorized(state, websocket, hello):
        await refuse(websocket, ProtocolError("unauthorized", "token: wrong admin token, "
                                               "or not signed in"), CLOSE_UNAUTHORIZED)
        return
    queue = rig.subscribe()
    state.metrics.consoles.inc()
    sender = FrameSender(websocket, SEND_TIMEOUT)
    send = sender.send

    owner = object()  # this connection, as the remote control's owner
    reader = asyncio.create_task(_read(websocket, sender, state, rig, owner))
    try:
        await send({"type": "state", **rig.state()})
        while not reader.done():
            getter = asyncio.create_task(queue.get())
            done, _ = await asyncio.wait({getter, reader}, return_when=asyncio.FIRST_COMPLETED)
            if getter in done:
                await send(getter.result())
            else:
                getter.cancel()
    except (WebSocketDisconnect, RuntimeError, OSError):  # the console went away
        pass
    finally:
        state.metrics.consoles.dec()
        rig.unsubscribe(queue)
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect):
            await reader
        if rig.remote_owner is owner:  # the remote's console went away: stop
            await rig.release_remote(owner)
            state.allow_control(rig.name)


async def _authorized(state: WristPilot, websocket: WebSocket, hello: dict) -> bool:
    if hello.get("type") != "hello":
        return False
    if "token" in hello:
        return is_admin_token(state, hello["token"])
    if not same_origin(websocket.headers.get("origin"), websocket.headers.get("host")):
        return False
    return await session_of(state, websocket.cookies.get(SESSION_COOKIE)) is not None


async def _read(websocket: WebSocket, sender: FrameSender, state: WristPilot, rig: Rig,
                owner: object) -> None:
    """What the console sends: remote-control frames; anything else is answered with an
    error frame and moves nothing. A flood ends the connection."""
    limit = FrameRateLimit()
    send = sender.send
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            raw = await receive_text(websocket)
            try:
                try:
                    if not limit.admit():
                        state.metrics.dropped.labels(socket="console").inc()
                        continue
                except Flood as flood:
                    state.console_floods[_address(websocket)] = (time.monotonic()
                                                                 + FLOOD_COOLDOWN_S)
                    await close_flood(sender, flood, state.metrics.error)
                    return
                except ProtocolError:
                    state.metrics.dropped.labels(socket="console").inc()
                    raise
                message = parse_frame(raw)
                kind = message["type"]
                state.metrics.messages.labels(
                    socket="console", type=kind if kind in CONSOLE_TYPES else "other").inc()
                if kind == "remote":
                    if rig.remote_owner is not owner:
                        raise ProtocolError("invalid_message", "remote: claim the rig first "
                                            '({"type": "remote_claim"})')
                    remote = parse_remote(message)
                    rig.handle_remote(owner, remote.forward, remote.turn, remote.held)
                elif kind == "remote_claim":
                    await _claim(state, rig, owner)
                    await send({"type": "remote", "claimed": True})
                elif kind == "remote_release":
                    await rig.release_remote(owner)
                    state.allow_control(rig.name)
                    await send({"type": "remote", "claimed": False})
                else:
                    raise ProtocolError("invalid_message", f"type: unknown message type "
                                                           f"{kind!r}")
            except ProtocolError as error:
                state.metrics.error(error.code)
                await send(error.frame())


async def _claim(state: WristPilot, rig: Rig, owner: object) -> None:
    if rig.remote_owner is not None and rig.remote_owner is not owner:
        raise ProtocolError("rig_busy", "another console drives this rig by remote control")
    if rig.recording is not None:
        raise ProtocolError("rig_busy", "a gesture recording is running on this rig")
    await state.take_control(rig.name)  # the watch is disconnected and kept out
    try:
        await rig.claim_remote(owner)
    except (RigBusy, RecordingRefused) as exc:
        state.allow_control(rig.name)
        raise ProtocolError("rig_busy", f"remote: {exc}") from None
