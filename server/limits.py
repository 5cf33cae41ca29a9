"""Failure rate limiting: at most N failures per key (a client address, a username) in a
sliding window. Used by pairing and by sign-in, so that codes and passwords cannot be
guessed at speed."""

from __future__ import annotations

import time
from collections import deque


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
