"""CPU-heavy pure work (encoding a large JSON response, parsing a large CSV) run in a
worker process of its own, off the server's interpreter lock, at a lower priority.

A worker thread is no help for such work: Python code, and C calls that keep the lock
(json.dumps, ndarray.tolist), hold the one interpreter lock of the server, and the web
event loop (the watch's samples) and every rig's control thread wait for it at each
wake-up and each system call. A process has its own lock; and its nice value
(OFFLOAD_NICE) makes it yield the CPU to the server's own threads on a busy machine: the
export waits, not the robot.

`await run(fn, *args)` from the event loop, or `call(fn, *args)` (`call_list` for a long
list) from a worker thread:
fn(*args) in the pool, fn a module-level function, args, result and exceptions picklable
(arrays rather than long lists: unpickling runs in the server, holding the lock). One
worker: pieces of concurrent requests queue and interleave rather than take both cores.
If the pool cannot be started, or its worker died, the work runs in a thread as before
(logged), so a request is answered either way.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
import os
import pickle
import threading
import time
from collections.abc import Callable
from concurrent.futures import BrokenExecutor, ProcessPoolExecutor
from typing import TypeVar

from server.control.priority import base_nice

log = logging.getLogger(__name__)
T = TypeVar("T")

# Added to the worker's nice value: a third of the CPU weight of the server's threads when
# they compete (not 19: the machine may be busy with others too, and an export that never
# ends is a failure of its own).
OFFLOAD_NICE = 5
WORKERS = 1
PIECE_ITEMS = 500  # a list's items per piece in call_list: a few ms to unpickle each
PARENT_CHECK_S = 1.0  # how often the worker looks whether its server is still there

_pool: ProcessPoolExecutor | None = None
_pool_lock = threading.Lock()
_unavailable = False  # the pool could not be started here: threads from now on


def _start_worker(nice: int) -> None:
    """In the worker: its priority, and its end with the server's. A pool's worker
    outlives a server killed outright (kill -9, out of memory), waiting on its queue for
    good, and keeps the resource tracker alive with it."""
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    server = os.getppid()

    def end_with_server() -> None:
        while os.getppid() == server:
            time.sleep(PARENT_CHECK_S)
        os._exit(0)

    threading.Thread(target=end_with_server, name="end-with-server", daemon=True).start()


def _get_pool() -> ProcessPoolExecutor | None:
    global _pool, _unavailable
    with _pool_lock:
        if _pool is None and not _unavailable:
            try:
                # spawn, not fork: the server has threads (and their locks) by now. The
                # nice value absolute, not relative: the process is started from the web
                # loop's thread, which may run ahead of the rest and would pass that on.
                # Never ahead of the server's normal work, even in a process that was
                # started ahead of it (base_nice() is then the raised value).
                nice = min(19, max(base_nice(), 0) + OFFLOAD_NICE)
                _pool = ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context(
                    "spawn"), initializer=_start_worker, initargs=(nice,))
            except (OSError, ValueError, NotImplementedError) as exc:
                _unavailable = True
                log.warning("no worker process for heavy work (%s): it runs in threads", exc)
        return _pool


def _discard(pool: ProcessPoolExecutor) -> None:
    global _pool
    with _pool_lock:
        if _pool is pool:
            _pool = None
    pool.shutdown(wait=False, cancel_futures=True)


def _worker_died(pool: ProcessPoolExecutor) -> None:
    """The worker died (killed, out of memory): this piece runs in a thread, and the next
    one gets a new worker."""
    log.warning("the worker process for heavy work died; this piece runs in a thread")
    _discard(pool)


async def run(fn: Callable[..., T], *args: object) -> T:
    """fn(*args) in the worker process (a thread if there is none)."""
    pool = _get_pool()
    if pool is not None:
        try:
            return await asyncio.wrap_future(pool.submit(fn, *args))
        except BrokenExecutor:
            _worker_died(pool)
        except RuntimeError:  # shut down under us (interpreter exit)
            pass
    return await asyncio.to_thread(fn, *args)


def call(fn: Callable[..., T], *args: object) -> T:
    """fn(*args) in the worker process, from a worker thread of the server (a request's
    database work, say, that must parse a large file first): the thread waits without the
    interpreter lock. In the calling thread if there is no worker."""
    pool = _get_pool()
    if pool is not None:
        try:
            return pool.submit(fn, *args).result()
        except BrokenExecutor:
            _worker_died(pool)
        except RuntimeError:  # shut down under us (interpreter exit)
            pass
    return fn(*args)


def call_list(fn: Callable[..., list[T]], *args: object) -> list[T]:
    """call() for work that returns a long list (a parsed file's rows): the list comes
    back pickled in pieces of PIECE_ITEMS, each unpickled on its own. Unpickling is one
    C call that keeps the interpreter lock throughout: 20,000 parsed trials in one piece
    held it for 0.3 to 0.4 s, and the web loop and the control threads with it."""
    pieces = call(_in_pieces, fn, *args)
    return [item for piece in pieces for item in pickle.loads(piece)]


def _in_pieces(fn: Callable[..., list[T]], *args: object) -> list[bytes]:
    items = fn(*args)
    return [pickle.dumps(items[start:start + PIECE_ITEMS], pickle.HIGHEST_PROTOCOL)
            for start in range(0, len(items), PIECE_ITEMS)]


def shutdown() -> None:
    """Stop the worker (tests; the interpreter stops it at exit by itself)."""
    global _pool
    with _pool_lock:
        pool, _pool = _pool, None
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)
