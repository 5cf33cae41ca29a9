"""A burst of HTTP requests cannot hold the web event loop for one long turn
(server/api/http_guard.py): at most REQUESTS_PER_TURN start per turn, in arrival order,
so what else is ready on the loop (the watch's frames) runs between them; the robot's
safety requests (E-stop, mode, control, revoke) are never queued behind the burst.
Orders, no timing.
"""

from __future__ import annotations

import asyncio

from server.api.http_guard import REQUESTS_PER_TURN, HttpGuard, PerTurnGate
from server.metrics import Metrics


def test_a_burst_passes_a_few_a_turn_in_order_and_the_loop_turns_between() -> None:
    order: list[str] = []

    async def request(gate: PerTurnGate, k: int) -> None:
        await gate.enter()
        order.append(f"request{k}")

    async def watch() -> None:  # another socket's work, one step per turn of the loop
        for step in range(6):
            await asyncio.sleep(0)
            order.append(f"watch{step}")

    async def burst() -> None:
        gate = PerTurnGate(REQUESTS_PER_TURN)
        await asyncio.gather(*(request(gate, k) for k in range(24)), watch())

    asyncio.run(burst())
    requests = [item for item in order if item.startswith("request")]
    assert requests == [f"request{k}" for k in range(24)]  # all of them, in order
    # The watch's steps are interleaved with the burst: not one turn for all 24.
    assert order.index("watch2") < order.index("request23"), order
    first_turn = order[:order.index("watch0")]
    assert len(first_turn) <= REQUESTS_PER_TURN, order


def test_a_caller_that_gave_up_is_passed_over() -> None:
    async def scenario() -> list[int]:
        gate = PerTurnGate(1)
        passed: list[int] = []

        async def request(k: int) -> None:
            await gate.enter()
            passed.append(k)

        tasks = [asyncio.create_task(request(k)) for k in range(4)]
        await asyncio.sleep(0)
        tasks[1].cancel()  # waiting for its turn when its client went away
        await asyncio.gather(*tasks, return_exceptions=True)
        return passed

    assert asyncio.run(scenario()) == [0, 2, 3]


def test_the_estop_is_not_queued_behind_a_burst() -> None:
    answered: list[str] = []

    async def app(scope, receive, send) -> None:  # noqa: ANN001
        answered.append(scope["path"])
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"{}"})

    async def receive() -> dict:
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message: dict) -> None:
        pass

    def scope(path: str) -> dict:
        return {"type": "http", "path": path, "method": "POST", "headers": [],
                "client": ("127.0.0.1", 5000)}

    async def burst() -> None:
        guard = HttpGuard(app, Metrics())
        await asyncio.gather(*(guard(scope("/api/auth/login"), receive, send)
                               for _ in range(40)),
                             guard(scope("/api/rigs/sim/estop"), receive, send))

    asyncio.run(burst())
    assert len(answered) == 41
    assert answered.index("/api/rigs/sim/estop") <= REQUESTS_PER_TURN, answered
