"""Scheduling priority for the two threads the robot's safety runs on: the web event loop
(it receives the watch's samples) and each rig's control thread (the dead man and the
stop), when the operating system allows it.

On a busy machine (here: 2 cores, everything a user or an attacker can send being
served, and other programs) a thread of nice 0 waits its turn behind every other
runnable one, and a watch's samples waited past the dead-man time: a false trip. With a
lower nice value (SAFETY_NICE) these threads run first when they wake; the rest of the
server's work runs in worker threads, which are kept at the process's own priority
(`keep_workers_at`), and in server/offload.py's worker process, below it.

Linux keeps a nice value per thread (setpriority(2) on a thread id), and a new thread
inherits its creator's: hence the default executor of the web loop resets its threads'.
Lowering a nice value needs CAP_SYS_NICE (root, `setcap cap_sys_nice`, systemd's
AmbientCapabilities) or an RLIMIT_NICE that allows it; without either nothing changes,
and the server says so once in its log.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import threading
from concurrent.futures import ThreadPoolExecutor

log = logging.getLogger(__name__)

SAFETY_NICE = -10  # the web loop's and the control threads' nice value, when permitted

_refused = False  # told the log once that the priority could not be raised
_base_nice: int | None = None  # the web loop's thread's, before it was raised


def thread_nice() -> int | None:
    """The calling thread's nice value; None where it cannot be read."""
    try:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    except (OSError, AttributeError):
        return None


def set_thread_nice(nice: int) -> bool:
    """Give the calling thread this nice value; False if not permitted (or not Linux)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    except (OSError, AttributeError):
        return False
    return True


def raise_this_thread(what: str, nice: int = SAFETY_NICE) -> bool:
    """Run the calling thread at `nice` (if that is ahead of where it is). True when it
    runs there now."""
    global _refused
    current = thread_nice()
    if current is None:
        return False
    if current <= nice:
        return True
    if set_thread_nice(nice):
        log.info("%s runs at nice %d", what, nice)
        return True
    if not _refused:
        _refused = True
        log.info("%s stays at nice %d: lowering it to %d is not permitted (CAP_SYS_NICE); "
                 "on a busy machine its samples may wait behind other programs",
                 what, current, nice)
    return False


def keep_workers_at(loop: asyncio.AbstractEventLoop, nice: int) -> None:
    """Give the loop a default executor (asyncio.to_thread) whose threads run at `nice`,
    not at the priority of the loop's thread that creates them."""

    def initializer() -> None:
        with contextlib.suppress(OSError, AttributeError):
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)

    # What asyncio would make (min(32, cpus + 4) threads), with the initializer; threads
    # of one it made already finish their work and go.
    old = getattr(loop, "_default_executor", None)
    loop.set_default_executor(ThreadPoolExecutor(thread_name_prefix="asyncio",
                                                 initializer=initializer))
    if isinstance(old, ThreadPoolExecutor):
        old.shutdown(wait=False)


def base_nice() -> int:
    """The priority the server's other work runs at: the web loop's thread's before it
    was raised (the calling thread's if it was not)."""
    if _base_nice is not None:
        return _base_nice
    return thread_nice() or 0


def raise_web_loop(what: str = "the web event loop") -> bool:
    """From the web loop's thread: raise it; its worker threads stay where it was."""
    global _base_nice
    before = thread_nice()
    if before is None or before <= SAFETY_NICE:
        return before is not None
    _base_nice = before
    if not raise_this_thread(what):
        return False
    keep_workers_at(asyncio.get_running_loop(), before)
    return True
