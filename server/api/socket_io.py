"""WebSocket helpers shared by the watch and console sockets: receiving frames, sending
them within a deadline, closing a socket that can always be taken back, and the frame
rate limit that ends a flood.

Every socket shares the one web event loop with the controlling watch, so none may hold
it: a frame is received one per turn of the loop (receive_text; the controlling watch's
a few per turn, its backlog being the dead man's), a socket's reads are
small (keep_buffers_small), and a frame over the rate limit is dropped without an answer
but the first in a while (FrameRateLimit). A flood read in as thousands of frames at once
was otherwise answered frame by frame before the loop turned again, and the watch's
samples waited behind it for longer than the dead-man time.

A peer that stops reading its socket (a frozen watch page, a stuck console) makes every
send wait: once the socket's buffers are full, the server's write waits for the peer,
and so would a close handshake. A FrameSender gives each send a deadline; past it, and
whenever a close cannot be sent in time, the connection is aborted (dropped without a
close handshake), so that no task, and no request that takes control or revokes a
watch, waits on a peer that does not read.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import time
from collections.abc import Callable

from fastapi import WebSocket, WebSocketDisconnect

from server.api.protocol import ProtocolError

# The scope extension under which http_guard.HttpGuard gives the app a function that
# aborts the connection's transport.
ABORT_EXTENSION = "wristpilot.abort"
CLOSE_GRACE = 0.5  # s a close (frame and handshake) may take before the connection is dropped
CLOSE_ABNORMAL = 1006  # RFC 6455: closed without a close frame
# Bytes of kernel send buffer per socket: seconds of a console's state at 10 Hz.
SOCKET_SEND_BUFFER = 64 * 1024
# Bytes read from a socket at a time (asyncio reads 256 KiB): every frame of a read is
# parsed in one callback, so this bounds how long one peer's backlog holds the loop. A
# watch's batch is at most 16 KiB.
SOCKET_READ_BYTES = 16 * 1024

RATE_LIMIT = 100.0  # frames per second, sustained; the watch sends about 25
RATE_BURST = 200.0
DROP_BURST = 400.0  # frames dropped as rate_limited before a flood ends the connection
DROP_ANSWER_EVERY = 1.0  # s: a client over the limit is told so once in this long
CLOSE_FLOOD = 1008  # policy violation (RFC 6455): the watch app reconnects after a pause


async def receive_text(websocket: WebSocket, turn: bool = True) -> str | bytes:
    """The next frame, after one turn of the event loop: a frame already queued would
    otherwise come back at once, and a peer with a backlog would be served to its end
    before anything else on the loop (the watch's samples, the E-stop) ran. turn=False
    takes a queued frame without that turn (TurnTaking: the controlling watch's, a few at a
    time, see watch_socket.WATCH_FRAMES_PER_TURN)."""
    if turn:
        await asyncio.sleep(0)
    message = await websocket.receive()
    if message["type"] == "websocket.disconnect":
        raise WebSocketDisconnect(message.get("code", 1000))
    text = message.get("text")
    return text if text is not None else message.get("bytes", b"")


class TurnTaking:
    """A socket's frames received `per_turn` at a time before the loop turns (receive_text
    with turn=True once every per_turn frames); 1 is receive_text's one per turn."""

    def __init__(self, websocket: WebSocket, per_turn: int = 1) -> None:
        self.websocket = websocket
        self.per_turn = max(1, per_turn)
        self._taken = 0

    async def receive(self) -> str | bytes:
        self._taken = (self._taken + 1) % self.per_turn
        return await receive_text(self.websocket, turn=self._taken == 0)


def transport_of(send: Callable) -> asyncio.Transport | None:
    """The asyncio transport behind an ASGI send callable, if the server exposes it:
    uvicorn's send is a method of its protocol object, which holds the transport. None
    for servers that do not (a close then only times out)."""
    transport = getattr(getattr(send, "__self__", None), "transport", None)
    return transport if callable(getattr(transport, "abort", None)) else None


def keep_buffers_small(transport: asyncio.Transport) -> None:
    """A small kernel send buffer (Linux grows it to megabytes otherwise), so that a peer
    that stops reading is noticed after SOCKET_SEND_BUFFER and the transport's own
    buffer, not after minutes of frames queued for nobody; and small reads
    (SOCKET_READ_BYTES), so that no read holds the loop for long."""
    sock = transport.get_extra_info("socket")
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_SEND_BUFFER)
    # asyncio's selector transports read max_size bytes a time (an attribute, 256 KiB);
    # others have no such attribute and are left as they are.
    if isinstance(getattr(transport, "max_size", None), int):
        transport.max_size = SOCKET_READ_BYTES  # type: ignore[attr-defined]


def abort(websocket: WebSocket) -> None:
    """Drop the connection now, without a close handshake (the peer sees 1006)."""
    dropper = (websocket.scope.get("extensions") or {}).get(ABORT_EXTENSION)
    if dropper is not None:
        with contextlib.suppress(Exception):
            dropper()


class FrameSender:
    """A socket's outgoing frames: one at a time, each within `timeout` seconds (a
    number, or a function giving it, read at each send) from the moment it is asked for.
    A send that misses its deadline aborts the connection and raises
    WebSocketDisconnect."""

    def __init__(self, websocket: WebSocket, timeout: float | Callable[[], float]) -> None:
        self.websocket = websocket
        self._timeout = timeout
        self._lock = asyncio.Lock()
        self.aborted = False

    @property
    def timeout(self) -> float:
        return self._timeout() if callable(self._timeout) else self._timeout

    async def send(self, frame: dict) -> None:
        if self.aborted:
            raise WebSocketDisconnect(CLOSE_ABNORMAL)
        try:
            async with asyncio.timeout(self.timeout), self._lock:
                await self.websocket.send_json(frame)
        except TimeoutError:
            self.abort()
            raise WebSocketDisconnect(CLOSE_ABNORMAL) from None

    async def close(self, code: int, reason: str, frame: dict | None = None,
                    grace: float = CLOSE_GRACE) -> None:
        """Send frame (if any) and close with code; if that cannot be done within grace
        seconds (the peer does not read, or a send is stuck), drop the connection.
        Never raises."""
        if self.aborted:
            return
        try:
            async with asyncio.timeout(grace), self._lock:
                if frame is not None:
                    await self.websocket.send_json(frame)
                await self.websocket.close(code, reason)
        except TimeoutError:
            self.abort()
        except (RuntimeError, OSError, WebSocketDisconnect):
            pass  # already gone

    def abort(self) -> None:
        self.aborted = True
        abort(self.websocket)


async def refuse(websocket: WebSocket, error: ProtocolError, close_code: int) -> None:
    """Answer with the error frame, then close with the code; counted in the metrics.
    A peer that does not read is dropped after CLOSE_GRACE."""
    websocket.app.state.wristpilot.metrics.error(error.code)
    await FrameSender(websocket, CLOSE_GRACE).close(close_code, error.code, error.frame())


class TokenBucket:
    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.last = burst, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class Flood(Exception):
    """A client far beyond the frame rate limit, for too long: to be disconnected."""

    def __init__(self) -> None:
        super().__init__("flood")
        self.error = ProtocolError("rate_limited", f"far more than {RATE_LIMIT:.0f} frames "
                                   "per second, for too long: disconnected")


class FrameRateLimit:
    """RATE_LIMIT frames a second sustained, in bursts of RATE_BURST. Beyond it a frame is
    dropped, and the client is told (ProtocolError rate_limited, to be answered) once
    every DROP_ANSWER_EVERY; a client that goes on far beyond it (DROP_BURST dropped
    frames, then more than RATE_LIMIT dropped a second) is a flood (Flood): answering it
    frame by frame would starve the event loop that runs the watch's samples and the
    E-stop."""

    def __init__(self) -> None:
        self.bucket = TokenBucket(RATE_LIMIT, RATE_BURST)
        self.drops = TokenBucket(RATE_LIMIT, DROP_BURST)
        self._told = -math.inf  # when the client was last told it is over the limit

    def admit(self) -> bool:
        """True: handle the frame. False: drop it, unanswered (the client was told
        lately). Raises ProtocolError (drop it and answer) or Flood (disconnect)."""
        if self.bucket.take():
            return True
        if not self.drops.take():
            raise Flood()
        now = time.monotonic()
        if now - self._told < DROP_ANSWER_EVERY:
            return False
        self._told = now
        raise ProtocolError("rate_limited", f"more than {RATE_LIMIT:.0f} frames per second; "
                                            "frames dropped")


async def close_flood(sender: FrameSender, flood: Flood, metrics_error: Callable[[str], None]
                      ) -> None:
    """End a flooding client's connection with CLOSE_FLOOD, saying why."""
    metrics_error(flood.error.code)
    await sender.close(CLOSE_FLOOD, flood.error.code, flood.error.frame())
