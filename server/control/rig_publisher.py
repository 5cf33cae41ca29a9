"""What a rig tells the outside: its state to every console at up to 10 Hz (at once on
a change), its events (gestures, recording progress), and the state frame to its watch.

The consoles' queues and the sockets belong to the web side's event loop, while a rig
publishes from its control thread too: whatever is published from another thread is
handed over to the web loop, in order, and never blocks the publisher. A slow console
loses its oldest messages rather than hold the rig up.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any

Sender = Callable[[dict], Awaitable[None]]

STATE_PERIOD_S = 0.1  # state goes out at most this often, unless forced by a change
CONSOLE_QUEUE = 64  # messages a console may fall behind before it loses the oldest
# What of the rig's state its watch is sent (the rest is for consoles).
WATCH_STATE_KEYS = ("mode", "v", "omega", "stale", "estop", "armed")


class RigPublisher:
    def __init__(self) -> None:
        self.consoles: set[asyncio.Queue] = set()
        self._web_loop: asyncio.AbstractEventLoop | None = None
        self._web_thread: int | None = None
        self._background: set[asyncio.Task] = set()
        self._last_state_push = 0.0

    def bind(self, web_loop: asyncio.AbstractEventLoop) -> None:
        """The loop the sockets run on (the caller's, at the rig's start)."""
        self._web_loop = web_loop
        self._web_thread = threading.get_ident()

    def _on_web(self) -> bool:
        return self._web_thread is None or threading.get_ident() == self._web_thread

    def subscribe(self) -> asyncio.Queue:
        queue: asyncio.Queue = asyncio.Queue(maxsize=CONSOLE_QUEUE)
        self.consoles.add(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue) -> None:
        self.consoles.discard(queue)

    def publish(self, message: dict) -> None:
        """To every console."""
        if not self._on_web():
            self._hand_over(self.publish, message)
            return
        for queue in list(self.consoles):
            if queue.full():
                with contextlib.suppress(asyncio.QueueEmpty):
                    queue.get_nowait()
            queue.put_nowait(message)

    def state_due(self, force: bool) -> bool:
        """Whether a state push is due now (and, if so, counts it as made)."""
        now = time.monotonic()
        if not force and now - self._last_state_push < STATE_PERIOD_S:
            return False
        self._last_state_push = now
        return True

    def push_state(self, state: dict, watch_send: Sender | None, reason: str | None) -> None:
        """The state to the consoles, and its short form to the watch."""
        self.publish({"type": "state", **state})
        if watch_send is not None:
            frame = {"type": "state", **{key: state[key] for key in WATCH_STATE_KEYS}}
            if reason:
                frame["reason"] = reason
            self.spawn(send_quietly(watch_send, frame))

    def spawn(self, coroutine: Coroutine[Any, Any, None]) -> None:
        """Run on the web loop, where the sockets are, whichever side asks."""
        if not self._on_web():
            if not self._hand_over(self.spawn, coroutine):
                coroutine.close()
            return
        task = asyncio.ensure_future(coroutine)
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    def _hand_over(self, callback: Callable[[Any], None], argument: object) -> bool:
        if self._web_loop is None:
            return False
        try:
            self._web_loop.call_soon_threadsafe(callback, argument)
        except RuntimeError:  # the web loop has closed: the server is shutting down
            return False
        return True

    def cancel_all(self) -> None:
        for task in list(self._background):
            task.cancel()


async def send_quietly(send: Sender, frame: dict) -> None:
    """State frames are best effort: a watch that just went away is not an error."""
    with contextlib.suppress(Exception):
        await send(frame)
