"""The thread a rig's control loop and robot driver run on: an asyncio event loop of its
own, with its own clock, so that nothing handled on the web side's event loop (a large
response being encoded, an import, a burst of sign-ins, a socket flood) can delay a
control tick or the dead man's stop. The web side reaches it only through run() (a
coroutine to run there, awaited from the web side) and call_soon() (a callback, FIFO).
The thread runs ahead of the machine's other work where that is permitted (priority.py).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sys
import threading
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from server.control.priority import raise_this_thread

log = logging.getLogger(__name__)
T = TypeVar("T")


class ControlThread:
    def __init__(self, name: str) -> None:
        self.name = name
        self.loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        # Python hands the interpreter lock between threads every switch interval (5 ms
        # by default): a control tick waits for it at each wake-up and each I/O, so under
        # load from the web side's threads a tick could come tens of ms late. 1 ms keeps
        # it within a few, at a cost the server's threads do not notice.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        self._thread.start()
        self._ready.wait()

    def _run(self) -> None:
        raise_this_thread(f"control thread {self.name}")
        asyncio.set_event_loop(self.loop)
        self.loop.call_soon(self._ready.set)
        try:
            self.loop.run_forever()
        finally:
            pending = [task for task in asyncio.all_tasks(self.loop) if not task.done()]
            for task in pending:
                task.cancel()
            with contextlib.suppress(Exception):
                self.loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            self.loop.close()

    @property
    def running(self) -> bool:
        return self._thread.is_alive() and not self.loop.is_closed()

    def in_thread(self) -> bool:
        return threading.get_ident() == self._thread.ident

    async def run(self, coroutine: Coroutine[Any, Any, T], timeout: float | None = None) -> T:
        """Run a coroutine on the control loop and wait for it from any other loop (or
        directly when already there). timeout: TimeoutError past it, the work going on."""
        if self.in_thread() or not self.running:
            return await coroutine
        future = asyncio.run_coroutine_threadsafe(coroutine, self.loop)
        wrapped = asyncio.wrap_future(future)
        if timeout is None:
            return await wrapped
        return await asyncio.wait_for(asyncio.shield(wrapped), timeout)

    def call_soon(self, callback: Callable[..., object], *args: object) -> None:
        """callback(*args) on the control loop, in the order of the calls."""
        if self.in_thread() or not self.running:
            callback(*args)
            return
        with contextlib.suppress(RuntimeError):  # the loop closed under us: shutting down
            self.loop.call_soon_threadsafe(callback, *args)

    def stop(self, timeout: float = 5.0) -> None:
        if not self._thread.is_alive():
            return
        with contextlib.suppress(RuntimeError):
            self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.warning("control thread %s did not stop within %.0f s", self.name, timeout)
