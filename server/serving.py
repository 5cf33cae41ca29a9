"""How the app is served: uvicorn's options from a ServerConfig, and an HTTP/1.1
protocol that closes a connection whose request headers do not arrive in time.

uvicorn has no timeout on request headers: a client that sends half a request line and
waits (a slow-loris attack) holds its connection, and a worker's file descriptor, for as
long as it likes. `HeaderTimeoutProtocol` is uvicorn's h11 protocol plus that timeout:
from the connection's start, and from the first byte of each later request on a
kept-alive connection, the headers must be complete within `header_timeout` seconds,
or the server answers 408 and closes. Once a request's headers are in, the timer stops:
a slow upload or a long-lived WebSocket is not affected.

WebSockets go uncompressed (no permessage-deflate): the frames are small JSON on a LAN, and
compressing each one, both ways, costs the web event loop CPU that the watch's samples
wait behind; a flood of compressed junk also packs ten times the frames into every read.

Proxies: uvicorn believes X-Forwarded-For from 127.0.0.1 unless told otherwise, so any
local process could pose as any address (and escape the per-address limits on pairing
and sign-in). Here no proxy is believed unless named (--trusted-proxy).
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from server.config import ServerConfig

log = logging.getLogger(__name__)


class HeaderTimeoutProtocol(H11Protocol):
    """uvicorn's h11 protocol; a request's headers must arrive within header_timeout s."""

    header_timeout: float = 10.0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        self._header_timer: asyncio.TimerHandle | None = None
        super().connection_made(transport)
        self._arm_header_timer()

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        if self.conn.their_state is h11.IDLE:
            if self._header_timer is None and self.transport.get_protocol() is self:
                self._arm_header_timer()  # a kept-alive connection's next request begins
        else:
            self._cancel_header_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_header_timer()
        super().connection_lost(exc)

    def _arm_header_timer(self) -> None:
        self._cancel_header_timer()
        self._header_timer = self.loop.call_later(self.header_timeout, self._headers_late)

    def _cancel_header_timer(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _headers_late(self) -> None:
        self._header_timer = None
        if self.transport.is_closing() or self.conn.their_state is not h11.IDLE:
            return
        if self.transport.get_protocol() is not self:  # upgraded to a WebSocket meanwhile
            return
        client = f"{self.client[0]}:{self.client[1]}" if self.client else "unknown"
        log.warning("%s: request headers not complete within %g s: connection closed",
                    client, self.header_timeout)
        body = f"request headers not complete within {self.header_timeout:g} s\n".encode()
        # Written raw: h11 will not send a response to a request it has not received.
        self.transport.write(b"HTTP/1.1 408 Request Timeout\r\n"
                             b"content-type: text/plain; charset=utf-8\r\n"
                             b"connection: close\r\n"
                             b"content-length: " + str(len(body)).encode() + b"\r\n\r\n"
                             + body)
        self.transport.close()


def header_timeout_protocol(seconds: float) -> type[HeaderTimeoutProtocol]:
    """The protocol class for uvicorn.Config(http=...), with this header timeout."""
    return type("HeaderTimeoutProtocol", (HeaderTimeoutProtocol,),
                {"header_timeout": seconds})


def uvicorn_config(app: Any, config: ServerConfig, **options: Any) -> uvicorn.Config:  # noqa: ANN401
    """uvicorn's Config for the app of config: where to listen, the header timeout, the
    proxies believed, the WebSocket frame limit and no compression; options add to them
    (TLS, logging)."""
    trusted = list(config.trusted_proxies)
    return uvicorn.Config(app, host=config.host, port=config.port,
                          http=header_timeout_protocol(config.header_timeout),
                          proxy_headers=bool(trusted), forwarded_allow_ips=trusted or None,
                          ws_max_size=1 << 20, ws_per_message_deflate=False, **options)
