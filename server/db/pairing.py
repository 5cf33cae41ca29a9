"""Pairing: a 6-digit code, single use and short-lived, exchanged for a device token.

The code is shown on the console and printed at start-up (or set by
WRISTPILOT_PAIRING_CODE for automation, as the first code). A used or expired code is
replaced by a fresh random one. Wrong guesses are limited per client address, and
after too many the current code is replaced too, so it cannot be brute-forced.
Device tokens are random; only their SHA-256 is stored.
"""

from __future__ import annotations

import hashlib
import secrets
import time
from dataclasses import dataclass

from server.limits import FailureLimiter


def new_code() -> str:
    return f"{secrets.randbelow(10**6):06d}"


def new_token() -> str:
    return secrets.token_urlsafe(32)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass
class PairingCode:
    code: str
    expires_at: float


class PairingCodes:
    """The current pairing code of one rig."""

    def __init__(self, ttl: float = 300.0, initial: str | None = None,
                 max_failures: int = 5, failure_window: float = 60.0) -> None:
        self.ttl = ttl
        self.max_failures = max_failures
        self.limiter = FailureLimiter(max_failures, failure_window)
        self._total_failures = 0
        self.current = PairingCode(initial or new_code(), time.monotonic() + ttl)

    def _rotate(self) -> None:
        self.current = PairingCode(new_code(), time.monotonic() + self.ttl)
        self._total_failures = 0

    def peek(self) -> PairingCode:
        if time.monotonic() >= self.current.expires_at:
            self._rotate()
        return self.current

    def rate_limited(self, client: str) -> bool:
        return self.limiter.blocked(client) > 0

    def matches(self, code: str) -> bool:
        """Whether code is the current one (nothing is used up or counted)."""
        return secrets.compare_digest(code.encode(), self.peek().code.encode())

    def redeem(self, code: str, client: str) -> bool:
        """True if code is the current one (which is then used up)."""
        current = self.peek()
        if secrets.compare_digest(code.encode(), current.code.encode()):
            self._rotate()
            return True
        self.limiter.fail(client)
        self._total_failures += 1
        if self._total_failures >= self.max_failures * 4:
            self._rotate()  # many guesses from many addresses: the code is spent
        return False
