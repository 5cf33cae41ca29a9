"""Limits at the door, as pure ASGI middleware:

- HTTP request bodies over a size limit are refused with 413 (CSV imports get a larger
  one), whether the size is declared (Content-Length) or only seen while reading a
  chunked body;
- every HTTP answer, pages and API alike, carries the security headers (a Content
  Security Policy fit for the console and the watch page: scripts and styles from this
  server only, inline style attributes allowed, no framing; nosniff; no referrer);
- WebSocket connections per client address are capped (close 4429), and so is the rate
  of connection attempts from one address (connect, hello, disconnect churn): beyond it
  the upgrade is refused with 429 before the app sees the socket;
- every HTTP error answered is counted by status in the metrics;
- at most REQUESTS_PER_TURN HTTP requests start in one turn of the event loop, the
  others the turns after (PerTurnGate), except the robot's safety requests (E-stop, mode,
  take and give back control, revoke). A request runs to its first wait in one go, so a
  burst of a hundred (40 simultaneous sign-ins from each of three addresses) ran in one
  turn of about half a second, and the watch's samples, arriving on the same loop,
  waited behind all of it, past the dead-man time.

For WebSockets it also gives the app (scope extension socket_io.ABORT_EXTENSION) a way
to drop a connection whose peer does not read, which a close handshake cannot do, and
keeps the socket's send buffer small so that such a peer is noticed soon.
"""

from __future__ import annotations

import asyncio
import json
import re
import time
from collections import Counter as Tally
from collections import deque

from server.api.socket_io import (
    ABORT_EXTENSION,
    TokenBucket,
    keep_buffers_small,
    transport_of,
)
from server.metrics import Metrics

MAX_BODY_BYTES = 64 * 1024
MAX_UPLOAD_BYTES = 20 * 1024 * 1024  # the CSV imports (paths ending in /import)
MAX_SOCKETS_PER_CLIENT = 8
CLOSE_TOO_MANY_CONNECTIONS = 4429
# WebSocket connection attempts per client address: a watch or console reconnects about
# once a second at most; bursts cover a console page opening, tests and fuzzers.
CONNECT_RATE = 30.0  # per second, sustained
CONNECT_BURST = 120.0
MAX_TRACKED_CLIENTS = 10_000  # connection-attempt buckets kept before the idle ones go

REQUESTS_PER_TURN = 4  # HTTP requests started per turn of the loop (a few ms each)
# Requests that act on the robot's safety: never queued behind a burst of others.
SAFETY_PATHS = re.compile(r"^/api/(rigs/[^/]+/(estop|mode|control)|devices/[^/]+/revoke)$")

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; connect-src 'self'{sockets}; object-src 'none'; "
    "base-uri 'none'; form-action 'self'; frame-ancestors 'none'")
SECURITY_HEADERS = [
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
]
# A Host header fit to be named in the policy (anything else gets 'self' alone).
_HOST = re.compile(rb"^[A-Za-z0-9.\-]+(:[0-9]{1,5})?$|^\[[0-9A-Fa-f:.]+\](:[0-9]{1,5})?$")


class BodyTooLarge(Exception):
    """Raised into the app when a body goes over its limit while being read."""


def security_headers(scope: dict) -> list[tuple[bytes, bytes]]:
    host = dict(scope.get("headers") or ()).get(b"host", b"")
    # Old Safari does not count ws:/wss: to this host as 'self'; name them.
    sockets = f" ws://{host.decode()} wss://{host.decode()}" if _HOST.match(host) else ""
    policy = CONTENT_SECURITY_POLICY.format(sockets=sockets).encode()
    return [(b"content-security-policy", policy), *SECURITY_HEADERS]


class PerTurnGate:
    """Lets at most `per_turn` callers through in one turn of the running event loop; the
    others wait, in order, for the turns after. Between turns the loop runs everything
    else that is ready (sockets, timers)."""

    def __init__(self, per_turn: int) -> None:
        self.per_turn = per_turn
        self._passed = 0  # this turn
        self._waiting: deque[asyncio.Future[None]] = deque()
        self._turn_scheduled = False

    async def enter(self) -> None:
        if self._passed < self.per_turn and not self._waiting:
            self._passed += 1
            self._next_turn_soon()
            return
        waiter = asyncio.get_running_loop().create_future()
        self._waiting.append(waiter)
        self._next_turn_soon()
        await waiter

    def _next_turn_soon(self) -> None:
        if not self._turn_scheduled:
            self._turn_scheduled = True
            # Run at the next turn: callbacks scheduled during a turn wait for the next.
            asyncio.get_running_loop().call_soon(self._new_turn)

    def _new_turn(self) -> None:
        self._turn_scheduled = False
        self._passed = 0
        while self._waiting and self._passed < self.per_turn:
            waiter = self._waiting.popleft()
            if not waiter.done():  # a caller that gave up (cancelled) is passed over
                waiter.set_result(None)
                self._passed += 1
        if self._waiting or self._passed:
            self._next_turn_soon()


class HttpGuard:
    def __init__(self, app, metrics: Metrics, max_body: int = MAX_BODY_BYTES,  # noqa: ANN001
                 max_upload: int = MAX_UPLOAD_BYTES,
                 max_sockets: int = MAX_SOCKETS_PER_CLIENT,
                 connect_rate: float = CONNECT_RATE,
                 connect_burst: float = CONNECT_BURST) -> None:
        self.app = app
        self.metrics = metrics
        self.max_body = max_body
        self.max_upload = max_upload
        self.max_sockets = max_sockets
        self.connect_rate = connect_rate
        self.connect_burst = connect_burst
        self.sockets: Tally[str] = Tally()
        self.attempts: dict[str, TokenBucket] = {}
        self.gate = PerTurnGate(REQUESTS_PER_TURN)

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001
        if scope["type"] == "websocket":
            await self._websocket(scope, receive, send)
        elif scope["type"] == "http":
            await self._http(scope, receive, send)
        else:
            await self.app(scope, receive, send)

    def _attempt(self, client: str) -> bool:
        """Whether a connection attempt from client is within the rate."""
        bucket = self.attempts.get(client)
        if bucket is None:
            if len(self.attempts) >= MAX_TRACKED_CLIENTS:
                now = time.monotonic()  # forget the buckets that have refilled
                for key in [k for k, b in self.attempts.items()
                            if now - b.last >= b.burst / b.rate]:
                    del self.attempts[key]
            bucket = self.attempts[client] = TokenBucket(self.connect_rate,
                                                          self.connect_burst)
        return bucket.take()

    async def _websocket(self, scope, receive, send) -> None:  # noqa: ANN001
        client = (scope.get("client") or ("unknown", 0))[0]
        if not self._attempt(client):
            await self._refuse_upgrade(scope, receive, send, client)
            return
        if self.sockets[client] >= self.max_sockets:
            self.metrics.error("too_many_connections")
            await receive()  # websocket.connect
            await send({"type": "websocket.accept"})
            await send({"type": "websocket.send", "text": json.dumps({
                "type": "error", "code": "too_many_connections",
                "detail": f"more than {self.max_sockets} sockets from {client}"})})
            await send({"type": "websocket.close", "code": CLOSE_TOO_MANY_CONNECTIONS,
                        "reason": "too_many_connections"})
            return
        transport = transport_of(send)
        if transport is not None:
            keep_buffers_small(transport)
            scope = {**scope, "extensions": {**(scope.get("extensions") or {}),
                                             ABORT_EXTENSION: transport.abort}}
        self.sockets[client] += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.sockets[client] -= 1
            if self.sockets[client] <= 0:
                del self.sockets[client]

    async def _refuse_upgrade(self, scope, receive, send, client: str) -> None:  # noqa: ANN001
        """429 to the upgrade request itself: no socket, no app, nothing to read."""
        self.metrics.error("connect_rate_limited")
        await receive()  # websocket.connect
        wait = max(1, round(1.0 / self.connect_rate))
        if "websocket.http.response" not in (scope.get("extensions") or {}):
            await send({"type": "websocket.close", "code": CLOSE_TOO_MANY_CONNECTIONS})
            return
        body = json.dumps({"detail": f"connect: more than {self.connect_rate:.0f} WebSocket "
                                     f"connections a second from {client}; wait {wait} s"}
                          ).encode()
        await send({"type": "websocket.http.response.start", "status": 429,
                    "headers": [(b"content-type", b"application/json"),
                                (b"retry-after", str(wait).encode()),
                                *security_headers(scope)]})
        await send({"type": "websocket.http.response.body", "body": body})

    async def _http(self, scope, receive, send) -> None:  # noqa: ANN001
        if not SAFETY_PATHS.match(scope["path"]):
            await self.gate.enter()
        limit = self.max_upload if scope["path"].endswith("/import") else self.max_body
        declared = dict(scope.get("headers") or ()).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            await self._refuse(scope, send, limit)
            return
        seen = 0
        too_large = False
        started = False

        async def bounded_receive() -> dict:
            nonlocal seen, too_large
            if too_large:
                raise BodyTooLarge()
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    too_large = True
                    # The app stops reading here; the 413 is answered below, whatever the
                    # app makes of it (a disconnect, an error).
                    raise BodyTooLarge()
            return message

        headers = security_headers(scope)

        async def guarded_send(message: dict) -> None:
            nonlocal started
            if too_large:
                return  # the app's answer to a body it could not read; 413 goes instead
            if message["type"] == "http.response.start":
                started = True
                if message["status"] >= 400:
                    self.metrics.error(f"http_{message['status']}")
                present = {name.lower() for name, _ in message.get("headers") or ()}
                message = {**message, "headers": [
                    *(message.get("headers") or ()),
                    *((name, value) for name, value in headers if name not in present)]}
            await send(message)

        try:
            await self.app(scope, bounded_receive, guarded_send)
        except Exception:
            if not too_large:
                raise
        if too_large and not started:
            await self._refuse(scope, send, limit)

    async def _refuse(self, scope, send, limit: int) -> None:  # noqa: ANN001
        self.metrics.error("http_413")
        body = json.dumps({"detail": f"body: over the limit of {limit} bytes"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close"), *security_headers(scope)]})
        await send({"type": "http.response.body", "body": body})
