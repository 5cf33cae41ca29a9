"""The console's WebSocket, /ws/console/{rig}: live state of a rig at up to 10 Hz.

Browsers cannot set headers on a WebSocket, so the admin token comes in the first
frame, {"type": "hello", "token": "..."}; a signed-in console sends {"type": "hello"}
and its session cookie authenticates it, provided the page is one of this server's
(browsers open WebSockets cross-site without asking, cookies included).
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.api.auth import SESSION_COOKIE, is_admin_token, same_origin, session_of
from server.api.protocol import CLOSE_PROTOCOL, CLOSE_UNAUTHORIZED, ProtocolError, parse_frame
from server.api.socket_io import receive_text, refuse
from server.api.state import AppState
from server.api.watch_socket import HELLO_TIMEOUT

router = APIRouter()
CLOSE_NO_SUCH_RIG = 4404


@router.websocket("/ws/console/{rig_name}")
async def console_socket(websocket: WebSocket, rig_name: str) -> None:
    state: AppState = websocket.app.state.wristpilot
    await websocket.accept()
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
    reader = asyncio.create_task(_drain(websocket))
    try:
        await websocket.send_json({"type": "state", **rig.state()})
        while not reader.done():
            getter = asyncio.create_task(queue.get())
            done, _ = await asyncio.wait({getter, reader}, return_when=asyncio.FIRST_COMPLETED)
            if getter in done:
                await websocket.send_json(getter.result())
            else:
                getter.cancel()
    except (WebSocketDisconnect, RuntimeError, OSError):  # the console went away
        pass
    finally:
        rig.unsubscribe(queue)
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect):
            await reader


async def _authorized(state: AppState, websocket: WebSocket, hello: dict) -> bool:
    if hello.get("type") != "hello":
        return False
    if "token" in hello:
        return is_admin_token(state, hello["token"])
    if not same_origin(websocket.headers.get("origin"), websocket.headers.get("host")):
        return False
    return await session_of(state, websocket.cookies.get(SESSION_COOKIE)) is not None


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) what the console sends, to notice when it goes away."""
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            await receive_text(websocket)
