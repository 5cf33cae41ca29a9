"""Rate and concurrency limits for the costly things anyone may ask for.

FailureLimiter: at most N failures per key (a client address, a username, a rig) in a
sliding window. Used by pairing and by sign-in, so that codes and passwords cannot be
guessed at speed. An attempt can be counted before it is checked (`attempt`), so that
concurrent attempts cannot all read the limit before any of them has failed.

ConcurrencyCap: at most N of something at once (password hashes, 64 MiB each); the
others wait a little, then are turned away.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import deque
from collections.abc import AsyncIterator
from dataclasses import dataclass


@dataclass
class Attempt:
    """An attempt counted as a failure until it is known to have succeeded."""

    limiter: FailureLimiter
    keys: tuple[str, ...]
    stamp: float

    def succeeded(self) -> None:
        """Uncount it (it was right, or it was never checked)."""
        self.limiter._forget(self.stamp, self.keys)


class FailureLimiter:
    def __init__(self, max_failures: int = 5, window: float = 60.0) -> None:
        self.max_failures = max_failures
        self.window = window
        self._failures: dict[str, deque[float]] = {}

    def _forget_old(self, now: float) -> None:
        for key in list(self._failures):
            recent = self._failures[key]
            while recent and now - recent[0] > self.window:
                recent.popleft()
            if not recent:
                del self._failures[key]

    def blocked(self, *keys: str) -> float:
        """0 if none of the keys is over the limit, else the seconds until one frees."""
        now = time.monotonic()
        self._forget_old(now)
        wait = 0.0
        for key in keys:
            recent = self._failures.get(key)
            if recent is not None and len(recent) >= self.max_failures:
                wait = max(wait, self.window - (now - recent[0]))
        return wait

    def fail(self, *keys: str) -> None:
        now = time.monotonic()
        for key in keys:
            self._failures.setdefault(key, deque()).append(now)

    def attempt(self, *keys: str) -> Attempt | float:
        """Count an attempt as a failure now, before it is checked: the Attempt (call
        succeeded() if it was right), or, when a key is over the limit already, the
        seconds to wait (and nothing is counted)."""
        wait = self.blocked(*keys)
        if wait > 0:
            return wait
        now = time.monotonic()
        for key in keys:
            self._failures.setdefault(key, deque()).append(now)
        return Attempt(self, keys, now)

    def _forget(self, stamp: float, keys: tuple[str, ...]) -> None:
        for key in keys:
            recent = self._failures.get(key)
            if recent is not None:
                with contextlib.suppress(ValueError):
                    recent.remove(stamp)
                if not recent:
                    del self._failures[key]


class Busy(Exception):
    """No slot came free in time."""


class ConcurrencyCap:
    """At most `limit` holders at once; another waits up to `wait` seconds for a slot."""

    def __init__(self, limit: int, wait: float) -> None:
        self.limit = limit
        self.wait = wait
        self._slots = asyncio.Semaphore(limit)

    @contextlib.asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        try:
            async with asyncio.timeout(self.wait):
                await self._slots.acquire()
        except TimeoutError:
            raise Busy() from None
        try:
            yield
        finally:
            self._slots.release()
