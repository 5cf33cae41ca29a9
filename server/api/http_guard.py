"""Limits at the door, as pure ASGI middleware: HTTP request bodies over a size limit
are refused with 413 before anything reads them (CSV imports get a larger one), WebSocket
connections per client address are capped (close 4429), and every HTTP error answered
is counted by status in the metrics."""

from __future__ import annotations

import json
from collections import Counter as Tally

from server.metrics import Metrics

MAX_BODY_BYTES = 64 * 1024
MAX_UPLOAD_BYTES = 20 * 1024 * 1024  # the CSV imports (paths ending in /import)
MAX_SOCKETS_PER_CLIENT = 8
CLOSE_TOO_MANY_CONNECTIONS = 4429


class HttpGuard:
    def __init__(self, app, metrics: Metrics, max_body: int = MAX_BODY_BYTES,  # noqa: ANN001
                 max_upload: int = MAX_UPLOAD_BYTES,
                 max_sockets: int = MAX_SOCKETS_PER_CLIENT) -> None:
        self.app = app
        self.metrics = metrics
        self.max_body = max_body
        self.max_upload = max_upload
        self.max_sockets = max_sockets
        self.sockets: Tally[str] = Tally()

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001
        if scope["type"] == "websocket":
            await self._websocket(scope, receive, send)
        elif scope["type"] == "http":
            await self._http(scope, receive, send)
        else:
            await self.app(scope, receive, send)

    async def _websocket(self, scope, receive, send) -> None:  # noqa: ANN001
        client = (scope.get("client") or ("unknown", 0))[0]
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
        self.sockets[client] += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.sockets[client] -= 1
            if self.sockets[client] <= 0:
                del self.sockets[client]

    async def _http(self, scope, receive, send) -> None:  # noqa: ANN001
        limit = self.max_upload if scope["path"].endswith("/import") else self.max_body
        declared = dict(scope.get("headers") or ()).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            await self._refuse(send, limit)
            return
        seen = 0
        too_large = False

        async def bounded_receive() -> dict:
            nonlocal seen, too_large
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    too_large = True
                    # The app sees a disconnect instead of the rest of a body too large.
                    return {"type": "http.disconnect"}
            return message

        started = False

        async def counted_send(message: dict) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                if message["status"] >= 400:
                    self.metrics.error(f"http_{message['status']}")
            await send(message)

        await self.app(scope, bounded_receive, counted_send)
        if too_large and not started:
            await self._refuse(send, limit)

    async def _refuse(self, send, limit: int) -> None:  # noqa: ANN001
        self.metrics.error("http_413")
        body = json.dumps({"detail": f"body: over the limit of {limit} bytes"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
