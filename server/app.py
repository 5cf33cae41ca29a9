"""The core object, WristPilot: what the running server holds (configuration, database
stores, rigs and their pairing codes, the telemetry writers of running trials, the
course catalogue and the automatic scoring of trials on simulated courses) and the
orchestration between them. The api/ package only routes requests and sockets to it.

Device-token lookups, the gesture log and the study go to the database in a worker
thread, so the event loop that runs the rigs never waits on a disk.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from sqlalchemy.orm import Session, sessionmaker

from server.config import ServerConfig
from server.control.rig import GestureRecord, Rig
from server.db.accounts import AccountStore
from server.db.devices import DeviceStore
from server.db.pairing import PairingCodes
from server.limits import FailureLimiter
from server.metrics import Metrics
from server.recognition.methods import ready_set
from server.sim.course import Course
from server.sim.course_run import CourseRun
from server.study.auto_scoring import AutoScorer, course_clock, start_auto_scoring
from server.study.store_base import COURSE_ACCOUNT
from server.study.study_store import StudyStore
from server.study.telemetry_writer import TelemetryWriter
from server.study.trial_runner import prepare_trial
from server.training.recordings import RecordingStore
from server.training.template_sets import TemplateSetStore

log = logging.getLogger(__name__)


@dataclass
class WristPilot:
    config: ServerConfig
    sessions: sessionmaker[Session]
    rigs: dict[str, Rig] = field(default_factory=dict)
    pairing: dict[str, PairingCodes] = field(default_factory=dict)
    telemetry_writers: dict[str, TelemetryWriter] = field(default_factory=dict)  # by rig
    metrics: Metrics = field(default_factory=Metrics)
    # The controlling watch of each rig: (device id, a coroutine function that closes
    # its socket, given why: "control_taken" or "revoked").
    watch_connections: dict[str, tuple[int, Callable[[str], Awaitable[None]]]] = field(
        default_factory=dict)
    # A device the console took control from may not control the rig again until the
    # console allows it.
    locked_out: dict[str, int] = field(default_factory=dict)
    # Until when (time.monotonic()) an address whose console socket flooded is refused
    # a new one: otherwise it reconnects at once and floods again, each connection
    # costing the web loop hundreds of frames before it is closed.
    console_floods: dict[str, float] = field(default_factory=dict)
    courses: dict[str, Course] = field(default_factory=dict)  # the catalogue, by name
    auto_scorers: dict[str, AutoScorer] = field(default_factory=dict)  # by rig
    start_locks: dict[str, asyncio.Lock] = field(default_factory=dict)  # by rig

    def __post_init__(self) -> None:
        self.recordings = RecordingStore(self.sessions)
        self.template_sets = TemplateSetStore(self.sessions)
        self.study = StudyStore(self.sessions)
        self.accounts = AccountStore(self.sessions)
        self.devices = DeviceStore(self.sessions)
        # Five failed sign-ins per address or username in five minutes, then a wait.
        self.login_limiter = FailureLimiter(max_failures=5, window=300.0)

    async def load_templates(self, rig: Rig, hand: str) -> None:
        """Give the rig the templates it should use for this hand: the rig participant's
        active set, else the shared active set, else the synthetic starters. A set this
        version cannot recognise with is passed over, and the rig's state says why."""
        problems = []
        for stored in await asyncio.to_thread(self.template_sets.active_sets,
                                              rig.participant, hand):
            try:
                # Off the event loop: a verified set's second opinion takes up to a second
                # to fit.
                templates = await asyncio.to_thread(ready_set, stored.templates, stored.method)
            except ValueError as exc:
                problem = f"template set {stored.id} ({stored.who}) cannot be used: {exc}"
                log.warning("rig %s: %s", rig.name, problem)
                problems.append(problem)
                continue
            rig.use_templates(hand, templates, stored.who, problems)
            return
        rig.use_templates(hand, None, "starters", problems)

    # Devices ------------------------------------------------------------------------

    async def create_device(self, rig: str, description: str) -> str:
        return await asyncio.to_thread(self.devices.create, rig, description)

    async def find_device(self, token: str, device: str | None = None,
                          address: str | None = None) -> tuple[int, str] | None:
        """(device id, rig) for a valid device token; what the watch calls itself and
        the address it connects from are kept on its row for the Devices page."""
        return await asyncio.to_thread(self.devices.find, token, device, address)

    async def list_devices(self) -> list[dict]:
        devices = await asyncio.to_thread(self.devices.all)
        for device in devices:
            device["connected"] = self.watch_connections.get(device["rig"], (None,))[0] \
                == device["id"]
        return devices

    async def _disconnect_device(self, device_id: int) -> None:
        # Each close is bounded (watch_socket's close drops a watch that does not read).
        for connected in [c for c in self.watch_connections.values() if c[0] == device_id]:
            await connected[1]("revoked")

    async def revoke_device(self, device_id: int) -> bool:
        """Revoke a device token; a watch connected with it is disconnected at once,
        before the database is asked (which may be slow), and again after, should it have
        reconnected in between."""
        await self._disconnect_device(device_id)
        rig = await asyncio.to_thread(self.devices.revoke, device_id)
        if rig is None:
            return False
        await self._disconnect_device(device_id)
        return True

    async def take_control(self, rig: str) -> int | None:
        """Disconnect the rig's watch (the rig goes Autonomous and stops) and keep that
        device out until allow_control; the device id, or None if no watch was on. The
        close is bounded: a watch that does not read is dropped, not waited for."""
        connected = self.watch_connections.get(rig)
        if connected is None:
            return None
        self.locked_out[rig] = connected[0]
        await connected[1]("control_taken")
        return connected[0]

    def allow_control(self, rig: str) -> None:
        self.locked_out.pop(rig, None)

    # Gesture log --------------------------------------------------------------------

    async def log_gesture(self, record: GestureRecord) -> None:
        writer = self.telemetry_writers.get(record.rig)
        if writer is not None:
            writer.record_event({"gesture": record.gesture, "score": round(record.score, 3),
                                   "action": record.action, "mode": record.mode,
                                   "refused": record.refused})
        await asyncio.to_thread(self.devices.log_gesture, record.rig, record.device_id,
                                record.gesture, record.score, record.action, record.mode,
                                record.refused)

    # Trials: the state change is committed first, then telemetry starts or ends ----

    async def start_trial(self, trial_id: int, rig: Rig, at_start_confirmed: bool = False,
                          account: str | None = None) -> dict:
        """The runner checks the rig and sets it up for the trial (server/study/
        trial_runner.py: refused with nothing recorded), then the start is committed.
        One start at a time per rig, so that two never set the same rig up at once."""
        lock = self.start_locks.setdefault(rig.name, asyncio.Lock())
        async with lock:
            setup = await prepare_trial(self, trial_id, rig, at_start_confirmed)
            trial = await self._begin_trial(trial_id, rig, account)
        return {**trial, "setup": setup}

    async def _begin_trial(self, trial_id: int, rig: Rig, account: str | None) -> dict:
        trial = await asyncio.to_thread(
            lambda: self.study.start_trial(trial_id, rig.name, account=account))
        rig.set_trial(trial)
        writer = TelemetryWriter(self.study, rig, trial_id)
        self.telemetry_writers[rig.name] = writer
        writer.start()
        scorer = start_auto_scoring(
            rig, trial,
            # The course's own count and finish are recorded as the course's.
            lambda touched: asyncio.to_thread(
                lambda: self.study.update_trial(trial_id, add_pins=touched,
                                                account=COURSE_ACCOUNT)),
            lambda travel: self.stop_trial(trial_id, None, travel_time_s=travel,
                                           account=COURSE_ACCOUNT),
            record_event=writer.record_event)
        if scorer is not None:
            self.auto_scorers[rig.name] = scorer
        return trial

    async def _end_recording(self, trial_id: int) -> None:
        for rig in self.rigs.values():
            if rig.trial is not None and rig.trial["id"] == trial_id:
                rig.set_trial(None)
        for rig_name, scorer in list(self.auto_scorers.items()):
            if scorer.trial_id == trial_id:
                del self.auto_scorers[rig_name]
                await scorer.stop()
        for rig_name, writer in list(self.telemetry_writers.items()):
            if writer.trial_id == trial_id:
                del self.telemetry_writers[rig_name]
                await writer.stop()

    def _course_of(self, trial_id: int) -> CourseRun | None:
        """The automatically scored course a running trial is on, if any."""
        for scorer in self.auto_scorers.values():
            if scorer.trial_id == trial_id:
                return scorer.run
        return None

    async def stop_trial(self, trial_id: int, pins: int | None = None,
                         notes: str | None = None, travel_time_s: float | None = None,
                         account: str | None = None) -> dict:
        """Complete the trial with both clocks (Start to Stop, and the course's, whose
        timer stops here); the study's timing rule says which counts. travel_time_s: the
        course's time at the finish, from the auto scorer."""
        run = self._course_of(trial_id)
        course_time = course_clock(run)
        if travel_time_s is not None:
            course_time = travel_time_s
        try:
            trial = await asyncio.to_thread(
                lambda: self.study.finish_trial(trial_id, pins, notes, course_time,
                                                run is not None, account=account))
        except Exception:
            if run is not None:  # the trial runs on: so does its course's timer
                run.resume_timer()
            raise
        await self._end_recording(trial_id)
        return trial

    async def abort_trial(self, trial_id: int, reason: str,
                          account: str | None = None) -> dict:
        run = self._course_of(trial_id)
        trial = await asyncio.to_thread(
            lambda: self.study.abort_trial(trial_id, reason, account=account))
        course_clock(run)  # aborted: the course's timer stops with it
        await self._end_recording(trial_id)
        return trial

    async def interrupt_trials(self, reason: str) -> None:
        """Server shutdown: running trials are written out and marked interrupted."""
        for rig in self.rigs.values():
            rig.set_trial(None)
        for rig_name, scorer in list(self.auto_scorers.items()):
            del self.auto_scorers[rig_name]
            await scorer.stop()
        for rig_name, writer in list(self.telemetry_writers.items()):
            del self.telemetry_writers[rig_name]
            await writer.stop()
            await asyncio.to_thread(self.study.interrupt_running, rig_name, reason)

    async def recent_gestures(self, rig: str, limit: int = 50) -> list[dict]:
        return await asyncio.to_thread(self.devices.recent_gestures, rig, limit)
