"""An input held on a rig from a thread of its own, for tests that run study trials from
plain (synchronous) code: a smartwatch trial starts only with a watch connected, a remote
trial only with a console holding the remote (server/study/trial_runner.py).

    with held_input(server, "smartwatch"):
        api.post(f"/api/study/trials/{trial_id}/start", json={"rig": "sim"})

The watch is paired and connected (tests/support/watch.py), the remote is claimed over
the console's real WebSocket; both go away when the block ends, and the rig shows it.
An interface that needs neither holds nothing.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import Iterator

from websockets.asyncio.client import connect

from server.study.trial_runner import input_of
from tests.support.server import ADMIN_TOKEN
from tests.support.watch import WatchClient

READY_S = 10.0


async def _hold_watch(server, rig: str, ready: threading.Event,
                      done: asyncio.Event) -> None:
    token = await asyncio.to_thread(server.pair, rig)
    async with WatchClient(server.ws_url, token):
        ready.set()
        await done.wait()


async def _hold_remote(server, rig: str, ready: threading.Event,
                       done: asyncio.Event) -> None:
    async with connect(f"{server.ws_url}/ws/console/{rig}") as ws:
        await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))
        await ws.send(json.dumps({"type": "remote_claim"}))
        async for raw in ws:
            message = json.loads(raw)
            if message.get("type") == "remote" and message.get("claimed"):
                break
            if message.get("type") == "error":
                raise AssertionError(f"the remote was not claimed: {message}")
        ready.set()
        await done.wait()


@contextlib.contextmanager
def held_input(server, interface: str, rig: str = "sim") -> Iterator[None]:
    """The input `interface` needs, held on the rig for the block."""
    needs = input_of(interface)
    if needs is None:
        yield
        return
    hold = _hold_watch if needs == "watch" else _hold_remote
    ready = threading.Event()
    loop: asyncio.AbstractEventLoop | None = None
    done: asyncio.Event | None = None
    failure: list[BaseException] = []

    async def run() -> None:
        nonlocal loop, done
        loop, done = asyncio.get_running_loop(), asyncio.Event()
        await hold(server, rig, ready, done)

    def thread_main() -> None:
        try:
            asyncio.run(run())
        except BaseException as exc:  # reported by the test's thread
            failure.append(exc)
            ready.set()

    thread = threading.Thread(target=thread_main, name=f"held-{needs}", daemon=True)
    thread.start()
    if not ready.wait(READY_S) or failure:
        raise AssertionError(f"could not hold the {needs} on rig {rig}: {failure}")
    def held(s: dict) -> bool:
        return s["watch"]["connected"] if needs == "watch" else s["input"] == "remote"

    state = server.wait_for(held, READY_S, rig=rig)
    assert held(state), state
    try:
        yield
    finally:
        if loop is not None and done is not None:
            loop.call_soon_threadsafe(done.set)
        thread.join(READY_S)
        server.wait_for(lambda s: not s["watch"]["connected"] and s["input"] != "remote",
                        READY_S, rig=rig)
