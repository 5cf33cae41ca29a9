"""A rig: one robot with its driver, its controller and at most one controlling watch.

The async shell around the synchronous core: imu batches from the watch socket go
through the SamplePipeline (attitude, gestures) into the Controller; the control loop
ticks at the control rate, and at once whenever a fresh batch arrives (so a sample
reaches the driver within a millisecond instead of waiting for the next tick), and
sends the command to the driver. State goes to the watch and to consoles at up to
10 Hz, and at once on every change of mode. A driver that cannot drive its robot (not
connected yet, or a fault) holds the rig in Autonomous with a zero command, and the
reason goes to the watch and the consoles.

The control loop and the driver run on the rig's own thread and event loop
(control_thread.py), the sockets and requests on the web side's: a web loop that is
busy or stuck only stops the samples, and the dead man, on its own clock, stops the
robot. The controller is shared between the two, behind a lock held only for the
synchronous core's calls; what goes out to sockets is handed back to the web loop. Both
loops run ahead of the machine's other work where that is permitted (priority.py), and
/api/metrics shows how late each ran and how far apart the watch's batches came.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, replace
from typing import Any

from server.control.control_thread import ControlThread
from server.control.controller import Controller, ControllerSettings
from server.control.modes import Mode, Transition
from server.control.pipeline import SamplePipeline
from server.control.rig_publisher import RigPublisher, Sender, send_quietly
from server.metrics import Metrics
from server.recognition.methods import make_spotter
from server.recognition.spotter import SpotterSettings
from server.recognition.starters import load_starters
from server.recognition.template import Template
from server.robots.base import DriverStatus, RobotDriver
from server.sensing.clock import DeviceClock
from server.sim.course_run import CourseRun
from server.training.recording_session import RecordingPlan, RecordingSession
from server.training.recordings import RecordingStore

log = logging.getLogger(__name__)
STALL_TIMEOUT = 1.0  # s a wheel may stay stalled while teleoperated before the rig stops

ACK_PATTERN = [80]
REFUSED_PATTERN = [40, 40, 40, 40, 40]
PROMPT_PATTERN = [200]
SAVE_EVERY_S = 1.0  # a recording's stream is committed this often while it runs
STOP_WAIT_S = 1.0  # the most a request waits for the driver to take a stop


class RigBusy(Exception):
    """Another watch controls this rig."""


class RecordingRefused(Exception):
    """A recording cannot start (or is not running); the message says why."""


@dataclass
class WatchSession:
    send: Sender
    hand: str
    device: str
    device_id: int | None
    clock: DeviceClock
    pipeline: SamplePipeline
    last_seq: int = 0
    lost_batches: int = 0
    last_arrival: float | None = None  # server monotonic time of the last imu batch
    leaving: bool = False  # being detached: its samples no longer count


@dataclass
class GestureRecord:
    rig: str
    gesture: str
    score: float
    action: str
    mode: str
    refused: str | None
    device_id: int | None


class Rig:
    def __init__(self, name: str, driver: RobotDriver, control_rate: float = 50.0,
                 settings: ControllerSettings | None = None,
                 templates: dict[str, list[Template]] | None = None,
                 spotter_settings: SpotterSettings | None = None,
                 on_gesture: Callable[[GestureRecord], Coroutine[Any, Any, None]] | None = None,
                 recordings: RecordingStore | None = None,
                 metrics: Metrics | None = None) -> None:
        self.name = name
        self.metrics = metrics or Metrics()
        self._latency = self.metrics.latency.labels(rig=name)
        self._overruns = self.metrics.overruns.labels(rig=name)
        self._dead_man_trips = self.metrics.dead_man_trips.labels(rig=name)
        self._sample_age = self.metrics.sample_age.labels(rig=name)
        self._last_trip = self.metrics.last_trip.labels(rig=name)
        self._batch_arrived: float | None = None  # the oldest batch not yet acted upon
        self.driver = driver
        self.period = 1.0 / control_rate
        self.controller = Controller(driver.max_linear, driver.max_angular, settings)
        self._templates = templates
        self.spotter_settings = spotter_settings
        self.on_gesture = on_gesture
        self.watch: WatchSession | None = None
        self.publisher = RigPublisher()
        self.last_gesture: dict | None = None
        self._wake = asyncio.Event()  # set on the control loop only (see _notify)
        self._task: asyncio.Task | None = None
        self._control: ControlThread | None = None  # None until start(): all on one loop
        # Guards the controller and what attaches to it: taken on both threads, for the
        # synchronous core's calls only, never across an await.
        self._lock = threading.RLock()
        self.recordings = recordings
        self.participant: str | None = None  # whose template set the rig uses
        self.template_source = "starters"
        self.template_problems: list[str] = []
        self.recording: RecordingSession | None = None
        self._recording_task: asyncio.Task | None = None
        self.remote_owner: object | None = None  # the console driving by remote control
        self.course: CourseRun | None = None  # set up by server/study/auto_scoring.py
        self.trial: dict | None = None  # the study trial running on the rig, if any
        # The driver as last seen by the loop: its status, why the robot cannot be
        # driven (None when it can), and the fault that holds the rig in Autonomous.
        self._driver_seen: str | None = None
        self._stalled_since: float | None = None
        self.robot_reason: str | None = None
        self.fault: dict | None = None

    def templates_for(self, hand: str) -> list[Template]:
        if self._templates and hand in self._templates:
            return self._templates[hand]
        return list(load_starters(hand))

    def use_templates(self, hand: str, templates: list[Template] | None, source: str,
                      problems: list[str] | None = None) -> None:
        """Recognise with these templates for this hand from now on (None: the starters);
        a connected watch of that hand switches at once. problems: why the sets before
        them in line could not be used (shown in the rig's state)."""
        self._templates = dict(self._templates or {})
        if templates is None:
            self._templates.pop(hand, None)
        else:
            self._templates[hand] = templates
        self.template_source = source
        self.template_problems = list(problems or [])
        watch = self.watch
        if watch is not None and watch.hand == hand:
            watch.pipeline.spotter = make_spotter(self.templates_for(hand),
                                                  watch.pipeline.rate_hz, self.spotter_settings)

    # Life cycle ---------------------------------------------------------------------

    async def start(self) -> None:
        """Start the rig's control thread, then the driver and the loop on it."""
        self.publisher.bind(asyncio.get_running_loop())
        self._control = ControlThread(f"rig-{self.name}")
        self._control.start()
        await self._control.run(self._start_on_control())

    async def _start_on_control(self) -> None:
        await self.driver.start()
        self.metrics.probe_loop(f"rig-{self.name}")
        self._task = asyncio.create_task(self._loop(), name=f"rig-{self.name}")

    async def close(self) -> None:
        """Stop the robot first, then the loop, then the driver, then the thread."""
        with self._lock:
            self.controller.set_estop(True)
        with contextlib.suppress(Exception):
            await self._on_control(self.driver.stop())
        if self._recording_task is not None:
            with contextlib.suppress(Exception):
                await self.stop_recording()
        try:
            await self._on_control(self._close_on_control(), timeout=None)
        finally:
            if self._control is not None:
                await asyncio.to_thread(self._control.stop)
            self.publisher.cancel_all()

    async def _close_on_control(self) -> None:
        self.metrics.stop_probe(f"rig-{self.name}")
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        await self.driver.close()

    # Between the web side and the control thread ------------------------------------

    async def _on_control(self, coroutine: Coroutine[Any, Any, object],
                          timeout: float | None = STOP_WAIT_S) -> object:
        """Driver work, from either side, done on the control loop where the driver
        lives (directly before start(), as in unit tests). A stop asked for from the web
        side is waited for at most STOP_WAIT_S: the controller already holds the zero,
        and a request must answer even if the robot's link hangs."""
        if self._control is None:
            return await coroutine
        try:
            return await self._control.run(coroutine, timeout)
        except TimeoutError:
            log.warning("rig %s: the driver did not take the stop within %.1f s; the "
                        "control loop sends the zero", self.name, timeout)
            return None

    def _notify(self) -> None:
        """Wake the control loop for a tick now, from either side."""
        if self._control is None:
            self._wake.set()
        else:
            self._control.call_soon(self._wake.set)


    # The watch ----------------------------------------------------------------------

    def attach_watch(self, send: Sender, hand: str, device: str,
                     device_id: int | None) -> WatchSession:
        with self._lock:
            if self.watch is not None or self.remote_owner is not None:
                raise RigBusy(self.name)
            self.controller.settings.wrist.hand = hand
            session = WatchSession(send, hand, device, device_id, DeviceClock(),
                                   SamplePipeline(self.templates_for(hand),
                                                  spotter_settings=self.spotter_settings))
            self.watch = session
            self.controller.set_watch_connected(True)
        self._notify()
        return session

    async def detach_watch(self, session: WatchSession) -> None:
        """Watch gone: Autonomous, and the robot told to stop before the rig shows the
        watch as gone (a state that says 'not connected' never shows the robot driven by
        it); the zero is also pending for the next tick should the driver not take it."""
        with self._lock:
            if self.watch is not session or session.leaving:
                return
            session.leaving = True
            self.controller.set_watch_connected(False)
        try:
            await self._on_control(self.driver.stop())  # now, not at the next tick
        finally:
            with self._lock:
                self.watch = None
            self._notify()
        if self.recording is not None and self._recording_task is not None:
            self._recording_task.cancel()  # saved as aborted, nothing lost
        self._broadcast_state(force=True)

    async def handle_imu(self, session: WatchSession, seq: int,
                         rows: list[list[float]]) -> None:
        """A validated batch: rows (t_ms, ax, ay, az, gx, gy, gz), in time order."""
        now = time.monotonic()
        if self._batch_arrived is None:
            self._batch_arrived = now
        if session.last_arrival is not None:
            self.metrics.observe_watch_gap(self.name, now - session.last_arrival)
        session.last_arrival = now
        if session.last_seq and seq > session.last_seq + 1:
            session.lost_batches += seq - session.last_seq - 1
        session.last_seq = seq
        newest = rows[-1][0] / 1000.0
        # The newest sample of a batch is the least delayed: it bounds the clock offset.
        session.clock.observe(newest, now)
        self._sample_age.observe(max(0.0, now - session.clock.to_server(newest)))
        if session.clock.runs_fast:
            # Its samples' ages cannot be told: none is acted upon (the dead man stops the
            # robot), none is recorded.
            self.metrics.error("clock_fast")
            await session.send({"type": "error", "code": "clock_fast", "detail": (
                f"t_ms: the watch's clock has gained {session.clock.gain:.1f} s on the "
                "server's since it connected (milliseconds expected); samples are not "
                "acted upon")})
            return
        transitions: list[tuple[Transition, float]] = []
        pipeline = session.pipeline
        recording = self.recording
        if recording is not None and recording.state == "running":
            recording.add(rows)
        for t, *row in rows:
            for event in pipeline.push(t / 1000.0, row):
                if recording is not None:
                    continue  # while recording, gestures are performed, not commands
                with self._lock:
                    transition = self.controller.on_gesture(
                        event.gesture, session.clock.to_server(event.t), now)
                    if transition is not None:
                        transitions.append((self._without_robot(transition), event.score))
        with self._lock:
            if self.watch is not session or session.leaving:
                return  # detached meanwhile: its samples no longer count
            self.controller.on_attitude(session.clock.to_server(newest), pipeline.up,
                                        pipeline.angular_rate, pipeline.attitude_error, now)
        self._notify()
        for transition, score in transitions:
            await self._acknowledge(session, transition, score)

    async def _acknowledge(self, session: WatchSession, transition: Transition,
                           score: float) -> None:
        self.last_gesture = {"gesture": transition.gesture, "at": time.time(),
                             "score": round(score, 3)}
        ack = {"type": "ack", "gesture": transition.gesture, "mode": str(transition.mode),
               "vibrate": REFUSED_PATTERN if transition.refused else ACK_PATTERN}
        if transition.refused:
            ack["refused"] = transition.refused
        await session.send(ack)
        event = {"type": "gesture", "gesture": transition.gesture, "score": round(score, 3),
                 "mode": str(transition.mode), "at": self.last_gesture["at"]}
        if transition.refused:
            event["refused"] = transition.refused
        self.publisher.publish(event)
        if transition.changed:
            self._broadcast_state(force=True)
        if self.on_gesture is not None:
            record = GestureRecord(self.name, transition.gesture, score, str(transition.action),
                                   str(transition.mode), transition.refused, session.device_id)
            self.publisher.spawn(self.on_gesture(record))

    # Experimenter -------------------------------------------------------------------

    # The remote control ----------------------------------------------------------

    async def claim_remote(self, owner: object) -> None:
        """A console drives the rig by remote control (the study's baseline): the watch
        must be off (the caller takes control from it first); Teleoperated, no motion
        until the dead-man button is held with the stick centred."""
        with self._lock:
            if self.remote_owner is not None and self.remote_owner is not owner:
                raise RigBusy(self.name)
            if self.watch is not None:
                raise RigBusy(self.name)
            if self.recording is not None:
                raise RecordingRefused("a gesture recording is running on this rig")
            self.remote_owner = owner
            self.controller.set_remote_active(True)
        self._notify()
        self._broadcast_state(force=True)

    async def release_remote(self, owner: object) -> None:
        with self._lock:
            if self.remote_owner is not owner:
                return
            self.remote_owner = None
            self.controller.set_remote_active(False)
        await self._on_control(self.driver.stop())  # now, not at the next tick
        self._notify()
        self._broadcast_state(force=True)

    def handle_remote(self, owner: object, forward: float, turn: float, held: bool) -> None:
        """The remote's stick (-1..1 each; turn +1 to the left) and dead-man button."""
        with self._lock:
            if self.remote_owner is not owner:
                return
            now = time.monotonic()
            self.controller.on_remote(forward, turn, held, now, now)
        self._notify()

    async def request_mode(self, mode: Mode) -> bool:
        if mode is Mode.TELEOPERATED and self.recording is not None:
            return False
        with self._lock:
            before = self.controller.mode
            ok = self.controller.request_mode(mode)
            stopped = before is Mode.TELEOPERATED and self.controller.mode is Mode.AUTONOMOUS
        if stopped:
            await self._on_control(self.driver.stop())  # now, not at the next tick
        self._notify()
        self._broadcast_state(force=True)
        return ok

    async def set_estop(self, engaged: bool) -> None:
        with self._lock:
            self.controller.set_estop(engaged)
        if engaged:
            await self._on_control(self.driver.emergency_stop())  # now, not at the next tick
        self._notify()
        self._broadcast_state(force=True)

    # Recording ----------------------------------------------------------------------

    async def start_recording(self, plan: RecordingPlan) -> RecordingSession:
        if self.recordings is None:
            raise RecordingRefused("this server keeps no recordings")
        if self.recording is not None:
            raise RecordingRefused("a recording is already running on this rig")
        if self.watch is None:
            raise RecordingRefused("no watch is connected")
        if self.watch.clock.offset is None:
            raise RecordingRefused("the watch is not streaming yet: press Start on it")
        if self.controller.mode is not Mode.AUTONOMOUS:
            raise RecordingRefused("switch to Autonomous first: gestures are not commands "
                                   "while recording")
        recording_id = await asyncio.to_thread(
            self.recordings.create, self.name, plan.participant, self.watch.hand,
            list(plan.gestures), plan.repetitions, plan.period_s)
        self.recording = RecordingSession(recording_id, plan)
        self._recording_task = asyncio.create_task(self._run_recording(self.recording),
                                                   name=f"recording-{recording_id}")
        return self.recording

    async def stop_recording(self) -> RecordingSession:
        if self.recording is None or self._recording_task is None:
            raise RecordingRefused("no recording is running on this rig")
        recording = self.recording
        self._recording_task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._recording_task
        return recording

    async def _save_recording(self, recording: RecordingSession, final: bool) -> None:
        # Snapshot on the loop (cheap: list copies); convert, propose and write in a
        # worker thread, so a long recording never stalls the control loop.
        snapshot = RecordingSession(recording.recording_id, recording.plan,
                                    list(recording.rows), [list(p) for p in recording.prompts],
                                    recording.state)

        store = self.recordings
        assert store is not None  # start_recording refuses without one

        def save() -> None:
            store.save_progress(
                snapshot.recording_id, snapshot.samples(), snapshot.prompts,
                snapshot.state if final else "recording",
                snapshot.proposals() if final else None)

        await asyncio.to_thread(save)

    async def _run_recording(self, recording: RecordingSession) -> None:
        plan = recording.plan
        try:
            await self._tell_watch({"type": "recording", "state": "running",
                                    "recording": recording.recording_id})
            self.publisher.publish({"type": "recording", **recording.progress()})
            await asyncio.sleep(plan.lead_in_s)
            last_save = time.monotonic()
            for k, gesture in enumerate(recording.order):
                watch = self.watch
                if watch is None or watch.clock.offset is None:
                    recording.state = "aborted"
                    break
                device_ms = (time.monotonic() - watch.clock.offset) * 1000.0
                recording.prompts.append([gesture, round(device_ms, 3)])
                await self._tell_watch({"type": "prompt", "gesture": gesture,
                                        "repetition": k // len(plan.gestures) + 1,
                                        "of": plan.repetitions, "vibrate": PROMPT_PATTERN})
                self.publisher.publish({"type": "recording", **recording.progress()})
                await asyncio.sleep(plan.period_s)
                if time.monotonic() - last_save >= SAVE_EVERY_S:
                    await self._save_recording(recording, final=False)
                    last_save = time.monotonic()
            else:
                recording.state = "complete"
        except asyncio.CancelledError:
            recording.state = "aborted"
        finally:
            self.recording = None
            self._recording_task = None
            await asyncio.shield(self._save_recording(recording, final=True))
            self.publisher.publish({"type": "recording", **recording.progress()})
            await self._tell_watch({"type": "recording", "state": recording.state,
                                    "recording": recording.recording_id})

    async def _tell_watch(self, frame: dict) -> None:
        if self.watch is not None:
            await send_quietly(self.watch.send, frame)

    # The loop -----------------------------------------------------------------------

    async def _loop(self) -> None:
        last = time.monotonic()
        while True:
            timeout = max(0.0, self.period - (time.monotonic() - last))
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), timeout)
            self._wake.clear()
            now = time.monotonic()
            dt, last = now - last, now
            try:
                await self._tick(now, dt)
            except Exception:  # a driver fault must not end the loop that stops the robot
                log.exception("rig %s: control tick failed", self.name)
            if dt > 2 * self.period or time.monotonic() - now > self.period:
                self._overruns.inc()

    async def _tick(self, now: float, dt: float) -> None:
        with self._lock:
            was_stale = self.controller.stale
            driver_changed = self._check_driver()
            command = self.controller.tick(now, dt)
        if command.stop:
            await self.driver.stop()
        elif command.send:
            await self.driver.send(command.v, command.omega, stamp=now)
        arrived, self._batch_arrived = self._batch_arrived, None
        if arrived is not None and (command.send or command.stop):
            self._latency.observe(time.monotonic() - arrived)
        if (self.controller.stale and not was_stale
                and self.controller.mode is Mode.TELEOPERATED):
            self._dead_man_trips.inc()  # the robot was being driven when input stopped
            self._last_trip.set(now)
        self._broadcast_state(force=self.controller.stale != was_stale or driver_changed)

    # The driver ---------------------------------------------------------------------

    def drive_refusal(self) -> str | None:
        """Why the robot cannot be driven, from the driver's status as of now (robot_reason
        is the last tick's, which may not have seen a change of a moment ago); None when
        it can be."""
        return self._reason(self.driver.status)

    @staticmethod
    def _reason(status: DriverStatus) -> str | None:
        """Why the robot cannot be driven, in words for the watch and the console."""
        if status.ready:
            return None
        what = {"connecting": "robot not connected yet", "fault": "robot fault",
                "disconnected": "robot disconnected"}.get(status.status,
                                                          f"robot {status.status}")
        return f"{what}: {status.detail}" if status.detail else what

    def _check_driver(self) -> bool:
        """Once per tick: a driver that cannot drive the robot puts the rig in Autonomous
        (the controller then sends the zero) and its reason goes out. True when the
        status changed."""
        status = self.driver.status
        changed = status.status != self._driver_seen
        self._driver_seen = status.status
        self.robot_reason = reason = self._reason(status)
        if status.status == "fault":
            since = time.time() if self.fault is None or changed else self.fault["since"]
            self.fault = {"reason": reason, "since": since}
        else:
            self.fault = None
        stall = status.stall or {}
        # Counted only while teleoperated, so that after a stop the operator gets the
        # whole STALL_TIMEOUT again to back off.
        if any(stall.values()) and self.controller.mode is Mode.TELEOPERATED:
            self._stalled_since = self._stalled_since or time.monotonic()
            if time.monotonic() - self._stalled_since >= STALL_TIMEOUT and reason is None:
                # Pushing against something it cannot move: stop rather than strain.
                wheels = " and ".join(side for side, on in stall.items() if on)
                reason = f"the robot's {wheels} wheel stalled: it is pushing against " \
                         "something; Circle again and back off"
                self.robot_reason = reason
        else:
            self._stalled_since = None
        if reason is not None and self.controller.mode is Mode.TELEOPERATED:
            self.controller.request_mode(Mode.AUTONOMOUS)
            log.warning("rig %s: Autonomous and stop: %s", self.name, reason)
            changed = True
        return changed

    def _without_robot(self, transition: Transition) -> Transition:
        """A gesture may not switch to Teleoperated while the robot cannot be driven."""
        if transition.mode is not Mode.TELEOPERATED or not transition.changed:
            return transition
        status = self.driver.status
        if status.ready:
            return transition
        self.controller.request_mode(Mode.AUTONOMOUS)
        refused = "robot_fault" if status.status == "fault" else "robot_not_connected"
        return replace(transition, mode=Mode.AUTONOMOUS, changed=False, refused=refused)

    # State out ----------------------------------------------------------------------

    def state(self) -> dict:
        driver = self.driver.status
        fault = None
        if driver.status == "fault":  # as of now, not of the last tick
            fault = self.fault or {"reason": self._reason(driver), "since": time.time()}
        pose = self.driver.pose
        v, omega = self.driver.velocity
        status = self.controller.status()
        watch = self.watch
        return {
            "rig": self.name,
            "mode": status["mode"],
            "v": round(v, 4),
            "omega": round(omega, 4),
            "pose": {"x": round(pose.x, 4), "y": round(pose.y, 4),
                     "theta": round(pose.theta, 5)},
            "watch": {"connected": watch is not None,
                      "device": watch.device if watch else None,
                      "hand": watch.hand if watch else self.controller.settings.wrist.hand},
            "stale": status["stale"],
            "estop": status["estop"],
            "input": self.controller.source,
            "remote": {"held": self.controller.remote_held,
                       "armed": self.controller.remote_armed}
            if self.remote_owner is not None else None,
            "armed": status["armed"],
            "arming": status["arming"],
            "wrist": {"roll": round(status["roll"], 4), "pitch": round(status["pitch"], 4)},
            "driver": driver.to_json(),
            "fault": fault,
            "limits": {"v_max": round(self.controller.mapping.max_linear, 4),
                       "omega_max": round(self.controller.mapping.max_angular, 4)},
            "last_gesture": self.last_gesture,
            "templates": {"source": self.template_source, "participant": self.participant,
                          "problems": self.template_problems},
            "recording": self.recording.progress() if self.recording else None,
            "course": self.course.summary() if self.course is not None else None,
            "trial": self.trial,
            "t": time.time(),
        }

    def set_trial(self, trial: dict | None) -> None:
        """The study trial now running on the rig (None: none), in its state, so the
        pages see a trial start (REC, the trail cleared) in the same frame as its start
        pose."""
        self.trial = None if trial is None else {
            key: trial.get(key) for key in ("id", "number", "participant", "interface",
                                            "course", "started_at")}
        self._broadcast_state(force=True)

    def _broadcast_state(self, force: bool = False) -> None:
        if not self.publisher.state_due(force):
            return
        watch = self.watch
        self.publisher.push_state(self.state(), watch.send if watch else None,
                                  self.robot_reason)

    def subscribe(self) -> asyncio.Queue:
        return self.publisher.subscribe()

    def unsubscribe(self, queue: asyncio.Queue) -> None:
        self.publisher.unsubscribe(queue)
