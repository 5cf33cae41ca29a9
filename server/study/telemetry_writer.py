"""Writes a running trial's telemetry (named apart from the gesture recordings of
server/training): samples the rig at its control rate and appends
a chunk to the database about once a second, so that a server killed mid-trial loses at
most the last second. Part of the async shell: the database writes run in a worker
thread, and a failed write is retried with the next chunk rather than ending the trial.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time

from sqlalchemy.exc import OperationalError

from server.control.modes import Mode
from server.control.rig import Rig
from server.study.study_store import StudyStore

log = logging.getLogger(__name__)


class TelemetryWriter:
    def __init__(self, store: StudyStore, rig: Rig, trial_id: int,
                 flush_interval: float = 1.0) -> None:
        self.store = store
        self.rig = rig
        self.trial_id = trial_id
        self.flush_interval = flush_interval
        self.started = time.monotonic()
        self._rows: list[list[float]] = []
        self._events: list[dict] = []
        self._next_index = 0
        self._task: asyncio.Task | None = None
        self._flush_lock = asyncio.Lock()
        self.flush_failures = 0

    def start(self) -> None:
        self._task = asyncio.create_task(self._run(), name=f"trial-{self.trial_id}")

    def record_event(self, event: dict) -> None:
        """A gesture event during the trial, stamped with the trial's clock."""
        self._events.append({"t": round(time.monotonic() - self.started, 4), **event})

    def sample(self) -> None:
        rig = self.rig
        status = rig.controller.status()
        pose = rig.driver.pose
        v, omega = rig.driver.velocity
        self._rows.append([time.monotonic() - self.started,
                           1.0 if status["mode"] == str(Mode.TELEOPERATED) else 0.0,
                           v, omega, pose.x, pose.y, pose.theta,
                           status["roll"], status["pitch"]])

    async def _run(self) -> None:
        period = self.rig.period
        next_flush = time.monotonic() + self.flush_interval
        next_sample = time.monotonic()
        while True:
            self.sample()
            now = time.monotonic()
            if now >= next_flush:
                next_flush = now + self.flush_interval
                asyncio.ensure_future(self.flush())
            next_sample += period
            # A late loop skips ticks rather than bunching samples together.
            if next_sample < now:
                next_sample = now + period
            await asyncio.sleep(next_sample - now)

    async def flush(self) -> None:
        async with self._flush_lock:
            if not self._rows and not self._events:
                return
            rows, events = self._rows, self._events
            self._rows, self._events = [], []
            try:
                await asyncio.to_thread(self.store.append_telemetry, self.trial_id,
                                        self._next_index, rows, events)
                self._next_index += 1
            except Exception as exc:
                # Keep what was not saved: it goes with the next chunk.
                self.flush_failures += 1
                self._rows, self._events = rows + self._rows, events + self._events
                if isinstance(exc, OperationalError):  # locked or full: expected, retried
                    log.warning("trial %s: telemetry not written yet (%s); kept for the "
                                "next flush", self.trial_id, exc.orig)
                else:
                    log.exception("trial %s: telemetry flush failed (kept for the next "
                                  "one)", self.trial_id)

    async def stop(self) -> None:
        """Stop sampling and write what is left."""
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        await self.flush()
