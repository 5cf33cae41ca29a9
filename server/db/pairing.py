"""Pairing: a 6-digit code, single use and short-lived, exchanged for a device token.

The code is shown on the console and printed at start-up (or set by
WRISTPILOT_PAIRING_CODE for automation, as the first code). A code is spent only when a
pairing with it has succeeded (its device is in the database); an expired code is
replaced by a fresh random one. Wrong guesses are limited per client address (5 a
minute) and per rig from all addresses together (RIG_MAX_FAILURES in RIG_WINDOW): past
that, pairing with the rig is locked for a while, and the console says so. The code the
user is typing is never replaced by someone else's wrong guesses, and more addresses do
not buy more guesses.
Device tokens are random; only their SHA-256 is stored.
"""

from __future__ import annotations

import asyncio
import hashlib
import secrets
import time
from dataclasses import dataclass

from server.limits import FailureLimiter

RIG_MAX_FAILURES = 20
RIG_WINDOW = 120.0  # s
_RIG = "rig"  # the rig's key in its own limiter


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
    """The current pairing code of one rig, and the limits on guessing it."""

    def __init__(self, ttl: float = 300.0, initial: str | None = None,
                 max_failures: int = 5, failure_window: float = 60.0,
                 rig_max_failures: int = RIG_MAX_FAILURES,
                 rig_window: float = RIG_WINDOW) -> None:
        self.ttl = ttl
        self.max_failures = max_failures
        self.limiter = FailureLimiter(max_failures, failure_window)  # per client address
        self.rig_limiter = FailureLimiter(rig_max_failures, rig_window)  # all addresses
        self.current = PairingCode(initial or new_code(), time.monotonic() + ttl)
        # Held from a code's check until it is spent or the pairing failed, so that one
        # code pairs one device even when two pairings with it arrive at once.
        self.lock = asyncio.Lock()

    def _rotate(self) -> None:
        self.current = PairingCode(new_code(), time.monotonic() + self.ttl)

    def peek(self) -> PairingCode:
        if time.monotonic() >= self.current.expires_at:
            self._rotate()
        return self.current

    def rate_limited(self, client: str) -> bool:
        return self.limiter.blocked(client) > 0

    def locked_for(self) -> float:
        """Seconds pairing with this rig stays locked after too many wrong codes (0: not
        locked)."""
        return self.rig_limiter.blocked(_RIG)

    def matches(self, code: str) -> bool:
        """Whether code is the current one (nothing is used up or counted)."""
        return secrets.compare_digest(code.encode(), self.peek().code.encode())

    def spend(self, code: str) -> None:
        """A pairing with code succeeded: the code is used up (if it is still current)."""
        if self.matches(code):
            self._rotate()

    def fail(self, client: str) -> None:
        """A wrong code from client, counted against it and against the rig."""
        self.limiter.fail(client)
        self.rig_limiter.fail(_RIG)

    def redeem(self, code: str, client: str) -> bool:
        """True if code is the current one (which is then used up), else a failure."""
        if self.matches(code):
            self.spend(code)
            return True
        self.fail(client)
        return False
