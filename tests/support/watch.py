"""A watch client that speaks the real protocol over a real WebSocket (websockets)."""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
from websockets.asyncio.client import ClientConnection, connect

from tests.support.streams import rest_stream


class WatchClient:
    def __init__(self, ws_url: str, token: str, hand: str = "right") -> None:
        self.url = f"{ws_url}/ws/watch"
        self.token = token
        self.hand = hand
        self.ws: ClientConnection | None = None
        self.seq = 0
        self.received: list[dict] = []
        self._reader: asyncio.Task | None = None
        self.last_send_monotonic = 0.0

    async def __aenter__(self) -> WatchClient:
        self.ws = await connect(self.url, max_size=None)
        await self.ws.send(json.dumps({"type": "hello", "protocol": 1, "token": self.token,
                                       "hand": self.hand, "device": "pytest watch"}))
        welcome = json.loads(await asyncio.wait_for(self.ws.recv(), 5))
        if welcome.get("type") != "welcome":
            raise AssertionError(f"expected welcome, got {welcome}")
        self.welcome = welcome
        self._reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc) -> None:
        if self._reader:
            self._reader.cancel()
        if self.ws:
            await self.ws.close()

    async def _read(self) -> None:
        async for raw in self.ws:
            self.received.append(json.loads(raw))

    def of_type(self, kind: str) -> list[dict]:
        return [m for m in self.received if m.get("type") == kind]

    async def wait_for(self, predicate, timeout: float = 5.0, start: int = 0) -> dict | None:
        """The first message from index `start` on that satisfies predicate, or None."""
        deadline = time.monotonic() + timeout
        seen = start
        while time.monotonic() < deadline:
            for message in self.received[seen:]:
                if predicate(message):
                    return message
            seen = len(self.received)
            await asyncio.sleep(0.01)
        return None

    async def send_raw(self, frame: str | bytes) -> None:
        await self.ws.send(frame)

    async def send_samples(self, rows: list[list[float]]) -> None:
        self.seq += 1
        await self.ws.send(json.dumps({"type": "imu", "seq": self.seq, "samples": rows}))
        self.last_send_monotonic = time.monotonic()

    async def stream(self, samples: np.ndarray, rate_hz: float = 50.0, per_batch: int = 2,
                     on_batch=None, poll=None, poll_every: int = 10) -> None:
        """Send (n, 6) samples in real time, stamped with this machine's monotonic clock
        as performance.now() would stamp them, per_batch samples a batch.

        on_batch(sent) is awaited after each batch, holding the stream meanwhile (for a
        fault injected at a given sample). poll(sent), a plain function, runs in a
        thread every poll_every samples sent, one at a time, and never holds the stream:
        a poll that waits on a busy server must not make the watch fall silent, or the
        dead man stops the drive the poll is watching for."""
        period = 1.0 / rate_hz
        start = time.monotonic()
        polling: asyncio.Task | None = None
        for i in range(0, len(samples), per_batch):
            chunk = samples[i: i + per_batch]
            due = start + (i + len(chunk) - 1) * period
            delay = due - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            rows = [[round((start + (i + k) * period) * 1000.0, 3), *map(float, row)]
                    for k, row in enumerate(chunk)]
            await self.send_samples(rows)
            sent = i + len(chunk)
            if on_batch is not None:
                await on_batch(sent)
            if poll is not None and sent % poll_every == 0 and (
                    polling is None or polling.done()):
                if polling is not None:
                    polling.result()  # a poll's failure is the test's
                polling = asyncio.create_task(asyncio.to_thread(poll, sent))
        if polling is not None:
            await polling


async def arm_at_rest(watch: WatchClient, server) -> None:
    """Teleoperated (switched from the console) and armed at a flat neutral."""
    await watch.stream(rest_stream(0.3))
    response = await asyncio.to_thread(server.post, "/api/rigs/sim/mode",
                                       {"mode": "teleoperated"})
    assert response.status_code == 200, response.text
    await watch.stream(rest_stream(0.6))
    state = await asyncio.to_thread(server.rig)
    assert state["armed"] is True, state
