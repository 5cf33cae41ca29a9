"""The watch's WebSocket, /ws/watch: handshake, imu batches, pings (protocol version 1).

hello must come first (within HELLO_TIMEOUT) with a device token from pairing; then
imu batches go to the rig. Bad frames are answered with an error frame and dropped,
the connection stays; a bad token, a wrong protocol version, a missing hello or a rig
another watch controls end it with the documented close codes. More than
RATE_LIMIT frames per second (sustained) are dropped, and answered rate_limited once a
second; a client that goes on far beyond it (DROP_BURST dropped frames, then more than
RATE_LIMIT dropped a second) is disconnected, which stops the robot: answering it would
starve the event loop that runs the dead man and the E-stop (socket_io.FrameRateLimit).

Every send has the rig's dead-man timeout as its deadline: a watch that stops reading its
socket is dropped then (the rig goes Autonomous and stops), and the console's take-control
and revoke close the socket without waiting on it (socket_io.FrameSender).
"""

from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.api.protocol import (
    CLOSE_CONTROL_TAKEN,
    CLOSE_HELLO_TIMEOUT,
    CLOSE_PROTOCOL,
    CLOSE_RIG_BUSY,
    CLOSE_UNAUTHORIZED,
    PROTOCOL_VERSION,
    ProtocolError,
    parse_frame,
    parse_hello,
    parse_imu,
    parse_ping,
)
from server.api.socket_io import (
    Flood,
    FrameRateLimit,
    FrameSender,
    TurnTaking,
    close_flood,
    receive_text,
    refuse,
)
from server.app import WristPilot
from server.control.rig import RigBusy

log = logging.getLogger(__name__)
router = APIRouter()

HELLO_TIMEOUT = 10.0
# Frames of the controlling watch taken in one turn of the loop: a backlog of a third of
# a second (8 batches at 25 a second) is caught up at once, and a flooding watch still
# lets every other socket and request run between each 8 frames.
WATCH_FRAMES_PER_TURN = 8
KNOWN_TYPES = frozenset({"imu", "ping", "hello"})


@router.websocket("/ws/watch")
async def watch_socket(websocket: WebSocket) -> None:
    state: WristPilot = websocket.app.state.wristpilot
    await websocket.accept()
    rig = None
    # Before the rig is known, a default dead-man time; then the rig's own (it may change).
    sender = FrameSender(websocket, lambda: rig.controller.settings.safety.timeout
                         if rig is not None else 0.5)
    send = sender.send

    # Handshake.
    try:
        first = await asyncio.wait_for(receive_text(websocket), HELLO_TIMEOUT)
        hello = parse_hello(parse_frame(first))
    except TimeoutError:
        await refuse(websocket, ProtocolError("invalid_message", "no hello within "
                                               f"{HELLO_TIMEOUT:.0f} s"), CLOSE_HELLO_TIMEOUT)
        return
    except WebSocketDisconnect:
        return
    except ProtocolError as error:
        code = CLOSE_UNAUTHORIZED if error.code == "unauthorized" else CLOSE_PROTOCOL
        await refuse(websocket, error, code)
        return
    found = await state.find_device(
        hello.token, device=hello.device,
        address=websocket.client.host if websocket.client else None)
    if found is None:
        await refuse(websocket, ProtocolError("unauthorized", "token: unknown or revoked; "
                                               "pair again"), CLOSE_UNAUTHORIZED)
        return
    device_id, rig_name = found
    rig = state.rigs.get(rig_name)
    if rig is None:
        await refuse(websocket, ProtocolError("unauthorized", f"token: paired with rig "
                                               f"{rig_name!r}, which this server does not "
                                               "run; pair again"), CLOSE_UNAUTHORIZED)
        return
    if state.locked_out.get(rig_name) == device_id:
        await refuse(websocket, ProtocolError("control_taken", "the console took control "
                                               f"of rig {rig_name!r}; ask the experimenter"),
                      CLOSE_CONTROL_TAKEN)
        return
    if rig.watch is None:
        await state.load_templates(rig, hello.hand)
    try:
        session = rig.attach_watch(send, hello.hand, hello.device, device_id)
    except RigBusy:
        await refuse(websocket, ProtocolError("rig_busy", f"another watch controls rig "
                                               f"{rig_name!r}"), CLOSE_RIG_BUSY)
        return
    log.info("watch %s connected to rig %s (%s)", device_id, rig_name, hello.device)

    async def close(why: str) -> None:
        """Within socket_io.CLOSE_GRACE, whatever the watch does: the console waits on it."""
        await rig.detach_watch(session)  # the robot stops now, not when the socket is gone
        if why == "control_taken":
            kind, code, reason = ("control_taken", CLOSE_CONTROL_TAKEN,
                                  "the console took control of the rig")
        else:
            kind, code, reason = ("unauthorized", CLOSE_UNAUTHORIZED,
                                  "token revoked by the console")
        await sender.close(code, reason, ProtocolError(kind, reason).frame())

    state.watch_connections[rig.name] = (device_id, close)
    watches = state.metrics.watches.labels(rig=rig.name)
    watches.inc()
    try:
        await send({"type": "welcome", "protocol": PROTOCOL_VERSION, "rig": rig.name,
                    "mode": str(rig.controller.mode)})
        await _serve(websocket, sender, rig, session)
    except (WebSocketDisconnect, RuntimeError, OSError):  # the watch went away
        pass
    finally:
        watches.dec()
        if state.watch_connections.get(rig.name, (None,))[0] == device_id:
            del state.watch_connections[rig.name]
        await rig.detach_watch(session)
        log.info("watch %s disconnected from rig %s", device_id, rig_name)


async def _serve(websocket: WebSocket, sender: FrameSender, rig, session) -> None:  # noqa: ANN001
    limit = FrameRateLimit()
    send = sender.send
    last_t_ms = float("-inf")
    metrics = rig.metrics
    # The watch's frames that queued up while the loop was busy are taken a few per turn:
    # one per turn, behind every other socket and request each time, a backlog of batches
    # drained so slowly on a crowded loop that the newest sample aged past the dead-man
    # time although the watch sent on time.
    frames = TurnTaking(websocket, WATCH_FRAMES_PER_TURN)
    while True:
        raw = await frames.receive()
        try:
            try:
                if not limit.admit():
                    metrics.dropped.labels(socket="watch").inc()
                    continue
            except Flood as flood:
                await close_flood(sender, flood, metrics.error)
                return
            except ProtocolError:
                metrics.dropped.labels(socket="watch").inc()
                raise
            message = parse_frame(raw)
            kind = message["type"]
            metrics.messages.labels(socket="watch", type=kind if kind in KNOWN_TYPES
                                    else "other").inc()
            if kind == "imu":
                imu = parse_imu(message, session.last_seq, last_t_ms)
                last_t_ms = imu.rows[-1][0]
                await rig.handle_imu(session, imu.seq, imu.rows)
            elif kind == "ping":
                ping = parse_ping(message)
                await send({"type": "pong", "t": ping.t})
            elif kind == "hello":
                raise ProtocolError("invalid_message", "type: hello was already received")
            else:
                raise ProtocolError("invalid_message", f"type: unknown message type {kind!r}")
        except ProtocolError as error:
            metrics.error(error.code)
            await send(error.frame())
