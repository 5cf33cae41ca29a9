"""Small WebSocket helpers shared by the watch and console sockets."""

from __future__ import annotations

import contextlib

from fastapi import WebSocket, WebSocketDisconnect

from server.api.protocol import ProtocolError


async def receive_text(websocket: WebSocket) -> str | bytes:
    message = await websocket.receive()
    if message["type"] == "websocket.disconnect":
        raise WebSocketDisconnect(message.get("code", 1000))
    return message.get("text") if message.get("text") is not None else message.get("bytes", b"")


async def refuse(websocket: WebSocket, error: ProtocolError, close_code: int) -> None:
    """Answer with the error frame, then close with the code; counted in the metrics."""
    websocket.app.state.wristpilot.metrics.error(error.code)
    with contextlib.suppress(Exception):
        await websocket.send_json(error.frame())
        await websocket.close(close_code, error.code)
