"""Failure limits counted before the check, and the cap on concurrent work
(server/limits.py)."""

from __future__ import annotations

import asyncio

import pytest

from server.limits import Attempt, Busy, ConcurrencyCap, FailureLimiter


def test_attempts_count_before_they_are_checked():
    # Forty at once: only the first five are let through to be checked.
    limiter = FailureLimiter(max_failures=5, window=60.0)
    outcomes = [limiter.attempt("address:a", "user:x") for _ in range(40)]
    let_through = [o for o in outcomes if isinstance(o, Attempt)]
    assert len(let_through) == 5
    assert all(isinstance(o, float) and o > 0 for o in outcomes[5:])


def test_a_right_attempt_is_uncounted():
    limiter = FailureLimiter(max_failures=2, window=60.0)
    for _ in range(10):
        attempt = limiter.attempt("k")
        assert isinstance(attempt, Attempt)
        attempt.succeeded()
    assert limiter.blocked("k") == 0.0
    limiter.attempt("k")
    limiter.attempt("k")
    assert limiter.blocked("k") > 0.0


def test_the_cap_lets_a_few_through_and_turns_the_rest_away():
    async def scenario() -> tuple[int, int, int]:
        cap = ConcurrencyCap(limit=2, wait=0.2)
        running = peak = busy = 0
        release = asyncio.Event()

        async def work() -> None:
            nonlocal running, peak, busy
            try:
                async with cap.slot():
                    running += 1
                    peak = max(peak, running)
                    await release.wait()
                    running -= 1
            except Busy:
                busy += 1

        tasks = [asyncio.create_task(work()) for _ in range(6)]
        await asyncio.sleep(0.5)  # past the wait: the four without a slot gave up
        release.set()
        await asyncio.gather(*tasks)
        return peak, busy, running

    peak, busy, running = asyncio.run(scenario())
    assert (peak, busy, running) == (2, 4, 0)


def test_a_slot_is_given_back_when_the_work_fails():
    async def scenario() -> None:
        cap = ConcurrencyCap(limit=1, wait=0.1)
        with pytest.raises(RuntimeError):
            async with cap.slot():
                raise RuntimeError("boom")
        async with cap.slot():  # not Busy: the slot came back
            pass

    asyncio.run(scenario())
