"""A trial's life cycle in the database: start, finish (both clocks, the study's
timing rule), stop, abort, redo, corrections, interrupted trials after a crash, and
its telemetry.

Every state change of a trial is its own committed transaction, the moment it happens;
nothing is ever overwritten: an aborted, interrupted or redone trial stays as it was and
a new attempt is added."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timedelta

import numpy as np
from sqlalchemy import case, func, select, update
from sqlalchemy.orm import Session

from server.db.models import (
    Participant,
    StudySession,
    TelemetryChunk,
    Trial,
)
from server.study import telemetry
from server.study.store_base import (
    DEFAULT_TIMING,
    ENDED_STATES,
    StoreBase,
    StudyConflict,
    StudyError,
    _get,
    _iso,
    _now,
)


class TrialRecords(StoreBase):
    """Trials from Start to their end, and their telemetry."""

    def get_trial(self, trial_id: int) -> dict:
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            code = _get(session, Participant, trial.participant_id).code
            return {**self._describe_trial(trial, code), "server_time": _iso(_now())}

    def running_trial(self, rig: str) -> dict | None:
        """The trial running on this rig, if any: a reloaded console restores its timer
        from started_at and server_time."""
        with self.sessions.begin() as session:
            trial = session.scalar(select(Trial).where(Trial.rig == rig,
                                                       Trial.state == "running"))
            if trial is None:
                return None
            participant = _get(session, Participant, trial.participant_id)
            return {**self._describe_trial(trial, participant.code),
                    "server_time": _iso(_now())}

    def trial_setup(self, trial_id: int) -> dict:
        """What the runner needs to set a trial up: the trial, its participant's code,
        consent and wrist, and the study's timing rule."""
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            participant = _get(session, Participant, trial.participant_id)
            study = self._study(session, participant.study_id)
            return {"trial": self._describe_trial(trial, participant.code),
                    "participant": {"id": participant.id, "code": participant.code,
                                    "hand": participant.hand,
                                    "consent": participant.consent_at is not None},
                    "study": {"id": study.id, "timing": study.timing or DEFAULT_TIMING}}

    def start_trial(self, trial_id: int, rig: str) -> dict:
        def work(session: Session) -> dict:
            trial = self._trial(session, trial_id)
            participant = _get(session, Participant, trial.participant_id)
            if trial.state != "planned":
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}; only a "
                                    "planned trial can start (use redo for another attempt)")
            if participant.consent_at is None:
                raise StudyConflict(f"participant {participant.code}: record consent before "
                                    "running trials")
            busy = session.scalar(select(Trial).where(Trial.state == "running",
                                                      Trial.rig == rig))
            if busy is not None:
                raise StudyConflict(f"rig {rig}: trial {busy.id} is running on it; stop or "
                                    "abort it first")
            open_session = session.scalar(
                select(StudySession).where(StudySession.participant_id == participant.id,
                                           StudySession.ended_at.is_(None)))
            if open_session is None:
                open_session = StudySession(participant_id=participant.id, notes="")
                session.add(open_session)
                session.flush()
            trial.state = "running"
            trial.rig = rig
            trial.session_id = open_session.id
            trial.started_at = _now()
            session.flush()
            return {**self._describe_trial(trial, participant.code),
                    "server_time": _iso(_now())}
        return self._write(work)

    def finish_trial(self, trial_id: int, pins: int | None = None, notes: str | None = None,
                     course_time_s: float | None = None, course_timed: bool = False) -> dict:
        """Complete a running trial with both clocks: manual_time_s from Start to now, and
        course_time_s from the course (course_timed: the rig scored the course; None: the
        timer never started). The counted travel time follows the study's rule; on a rig
        without a course model a `course` study counts the manual clock, and the trial's
        `timing` says which one counted. A `course` trial whose robot never left the start
        zone has no time to count: refused (abort it instead)."""
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            if trial.state != "running":
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}, not running")
            study = self._study_of(session, trial)
            rule = study.timing or DEFAULT_TIMING
            if rule == "course" and course_timed and course_time_s is None:
                raise StudyConflict(
                    f"trial {trial.number}: no course time, the robot has not left the start "
                    "zone; drive the course, or abort the trial with a reason")
            ended = _now()
            started = trial.started_at
            assert started is not None  # every running trial has started
            manual_time_s = (ended - started).total_seconds()
            timing = "course" if rule == "course" and course_timed else "manual"
            counted = course_time_s if timing == "course" else manual_time_s
            self._check_result(pins, counted)
            trial.ended_at = ended
            trial.state = "completed"
            if pins is not None:
                trial.pins = pins
            if notes is not None:
                trial.notes = notes
            trial.manual_time_s = manual_time_s
            trial.course_time_s = course_time_s
            trial.timing = timing
            self._score(trial, study, counted)
            self._recount(session, trial)
            participant = _get(session, Participant, trial.participant_id)
            return self._describe_trial(trial, participant.code)

    def stop_trial(self, trial_id: int, pins: int | None = None,
                   travel_time_s: float | None = None, notes: str | None = None) -> dict:
        """Complete a running trial from a caller that knows no rig: travel_time_s is the
        course's time where one was measured, else the time since Start counts. One way
        to complete a trial: finish_trial, which applies the study's timing rule."""
        return self.finish_trial(trial_id, pins, notes, travel_time_s,
                                 course_timed=travel_time_s is not None)

    def abort_trial(self, trial_id: int, reason: str) -> dict:
        reason = (reason or "").strip()
        if not reason:
            raise StudyError("reason: say why the trial is aborted (it is kept with it)")
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            if trial.state not in ("running", "planned"):
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}; only a "
                                    "planned or running trial can be aborted")
            trial.state = "aborted"
            trial.abort_reason = reason
            trial.ended_at = _now() if trial.started_at is not None else None
            trial.counted = False
            participant = _get(session, Participant, trial.participant_id)
            return self._describe_trial(trial, participant.code)

    def redo_trial(self, trial_id: int) -> dict:
        """A new planned attempt of the same interface and course, right after this one
        on the run sheet; the earlier attempt is kept as it is."""
        def work(session: Session) -> dict:
            trial = self._trial(session, trial_id)
            if trial.state not in ENDED_STATES:
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}; only an "
                                    "ended trial can be redone")
            siblings = self._trials_of(session, trial.participant_id)
            for other in siblings:
                if other.order_index > trial.order_index:
                    other.order_index += 1
            attempt = max(t.attempt for t in siblings
                          if t.interface == trial.interface and t.course == trial.course)
            redo = Trial(participant_id=trial.participant_id,
                         number=max(t.number for t in siblings) + 1,
                         order_index=trial.order_index + 1, interface=trial.interface,
                         course=trial.course, attempt=attempt + 1, state="planned")
            session.add(redo)
            session.flush()
            participant = _get(session, Participant, trial.participant_id)
            return self._describe_trial(redo, participant.code)
        return self._write(work)

    def update_trial(self, trial_id: int, *, pins: int | None = None,
                     notes: str | None = None, travel_time_s: float | None = None,
                     add_pins: int | None = None) -> dict:
        """The pin counter while a trial runs; pins, notes and a corrected travel time
        after it ended. Each change is committed at once. add_pins counts pins on from
        the stored count, in the database itself, so that the experimenter's taps and the
        course's automatic count never overwrite each other."""
        if add_pins is not None and (pins is not None or isinstance(add_pins, bool)
                                     or not isinstance(add_pins, int)):
            raise StudyError("add_pins: a whole number, and not together with pins")
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            stored_pins = trial.pins
            if add_pins is not None:
                counted = Trial.pins + add_pins
                session.execute(update(Trial).where(Trial.id == trial.id).values(
                    pins=case((counted < 0, 0), (counted > 1000, 1000), else_=counted))
                    .execution_options(synchronize_session=False))
                session.refresh(trial)
                pins = trial.pins
            self._check_result(pins, travel_time_s)
            if travel_time_s is not None and trial.state != "completed":
                raise StudyConflict(f"trial {trial.number}: only a completed trial's travel "
                                    "time can be corrected")
            rescore = trial.state == "completed" and (
                (pins is not None and pins != stored_pins) or travel_time_s is not None)
            if pins is not None:
                trial.pins = pins
            if notes is not None:
                trial.notes = notes
            # Notes alone leave the score as it is: an imported total may hold penalties
            # of its own, and the study's penalty may not be the one it was scored with.
            if rescore:
                self._score(trial, self._study_of(session, trial),
                            travel_time_s if travel_time_s is not None else trial.travel_time_s)
            participant = _get(session, Participant, trial.participant_id)
            return self._describe_trial(trial, participant.code)

    def recover_interrupted(self) -> list[int]:
        """At server start: trials left running by a server that died are marked
        interrupted (their telemetry is kept up to the last flush); their sessions stay
        open so that the participant's run can resume."""
        with self.sessions.begin() as session:
            running = list(session.scalars(select(Trial).where(Trial.state == "running")))
            for trial in running:
                last = session.scalar(select(func.max(TelemetryChunk.index))
                                      .where(TelemetryChunk.trial_id == trial.id))
                trial.state = "interrupted"
                # It ended when the server died, as far as anyone knows: at its last
                # recorded telemetry, not now (the restart may come days later).
                trial.ended_at = self._last_recorded(session, trial, last)
                note = "server stopped while the trial was running"
                if last is not None:
                    note += f"; telemetry kept up to chunk {last}"
                trial.abort_reason = note
                trial.counted = False
            return [trial.id for trial in running]

    @staticmethod
    def _last_recorded(session: Session, trial: Trial, last_index: int | None
                       ) -> datetime | None:
        """The time of a trial's last telemetry row or event (its start without any)."""
        if trial.started_at is None or last_index is None:
            return trial.started_at
        chunk = session.scalar(select(TelemetryChunk).where(
            TelemetryChunk.trial_id == trial.id, TelemetryChunk.index == last_index))
        assert chunk is not None  # last_index is the highest index of this trial's chunks
        rows = telemetry.unpack(chunk.data)
        times = [float(rows[-1, 0])] if len(rows) else []
        times += [float(e["t"]) for e in chunk.events
                  if isinstance(e, dict) and isinstance(e.get("t"), int | float)]
        return trial.started_at + timedelta(seconds=max(times, default=0.0))

    def interrupt_running(self, rig: str, reason: str) -> int | None:
        """A trial running on a rig that is going away (server shutdown) is interrupted."""
        with self.sessions.begin() as session:
            trial = session.scalar(select(Trial).where(Trial.rig == rig,
                                                       Trial.state == "running"))
            if trial is None:
                return None
            trial.state = "interrupted"
            trial.ended_at = _now()
            trial.abort_reason = reason
            return trial.id

    def append_telemetry(self, trial_id: int, index: int, rows: Sequence[Sequence[float]],
                         events: Sequence[dict] = ()) -> None:
        with self.sessions.begin() as session:
            session.add(TelemetryChunk(trial_id=trial_id, index=index,
                                       data=telemetry.pack(rows), events=list(events)))

    def telemetry(self, trial_id: int) -> dict:
        """A trial's telemetry as columns, and its gesture events."""
        document, array, events = self.telemetry_array(trial_id)
        return {**document,
                "data": {name: np.round(array[:, i].astype(float), 5).tolist()
                         for i, name in enumerate(telemetry.COLUMNS)},
                "events": events}

    def telemetry_array(self, trial_id: int) -> tuple[dict, np.ndarray, list]:
        """What telemetry() gives, in pieces: the document without "data" and "events",
        the (n, len(COLUMNS)) array and the events, for a response that encodes the
        columns a piece at a time."""
        with self.sessions.begin() as session:
            self._trial(session, trial_id)
            chunks = list(session.scalars(select(TelemetryChunk)
                                          .where(TelemetryChunk.trial_id == trial_id)
                                          .order_by(TelemetryChunk.index)))
            array = telemetry.concatenate([chunk.data for chunk in chunks])
            events = [event for chunk in chunks for event in chunk.events]
        return ({"trial_id": trial_id, "columns": list(telemetry.COLUMNS),
                 "rows": int(len(array))}, array, events)


