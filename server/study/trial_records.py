"""A trial's life cycle in the database: start, finish (both clocks, the study's
timing rule), stop, abort, redo, corrections, interrupted trials after a crash, and
its telemetry.

Every state change of a trial is its own committed transaction, the moment it happens,
with its audit entry in the same transaction; nothing is ever overwritten: an aborted,
interrupted or redone trial stays as it was and a new attempt is added, and a corrected
result keeps the original in the audit trail (shown on the trial as `original`).
`account` names who made the change (see store_base.account_of)."""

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
    COURSE_ACCOUNT,
    DEFAULT_TIMING,
    ENDED_STATES,
    SERVER_ACCOUNT,
    StoreBase,
    StudyConflict,
    StudyError,
    _get,
    _iso,
    _now,
    account_of,
    check_reason,
)


class TrialRecords(StoreBase):
    """Trials from Start to their end, and their telemetry."""

    def get_trial(self, trial_id: int) -> dict:
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            return {**self._trial_view(session, trial), "server_time": _iso(_now())}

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

    def start_trial(self, trial_id: int, rig: str, *, account: str | None = None) -> dict:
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
            self._audit(session, participant.study_id, account_of(account), "start",
                        self._trial_target(trial, participant.code), {"state": "planned"},
                        {"state": "running", "rig": rig,
                         "started_at": _iso(trial.started_at)})
            return {**self._trial_view(session, trial, participant),
                    "server_time": _iso(_now())}
        return self._write(work)

    def finish_trial(self, trial_id: int, pins: int | None = None, notes: str | None = None,
                     course_time_s: float | None = None, course_timed: bool = False, *,
                     account: str | None = None) -> dict:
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
            before = {"state": trial.state, "pins": trial.pins, "notes": trial.notes}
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
            after = {"state": "completed", "pins": trial.pins, "notes": trial.notes,
                     "timing": timing, "course_time_s": course_time_s,
                     "manual_time_s": manual_time_s, "travel_time_s": trial.travel_time_s,
                     "penalty_s": trial.penalty_s, "total_time_s": trial.total_time_s}
            if after["notes"] == before["notes"]:  # the usual Stop: no notes in the entry
                del before["notes"], after["notes"]
            self._audit(session, study.id, account_of(account), "finish",
                        self._trial_target(trial, participant.code), before, after)
            return self._trial_view(session, trial, participant)

    def stop_trial(self, trial_id: int, pins: int | None = None,
                   travel_time_s: float | None = None, notes: str | None = None, *,
                   account: str | None = None) -> dict:
        """Complete a running trial from a caller that knows no rig: travel_time_s is the
        course's time where one was measured, else the time since Start counts. One way
        to complete a trial: finish_trial, which applies the study's timing rule."""
        return self.finish_trial(trial_id, pins, notes, travel_time_s,
                                 course_timed=travel_time_s is not None, account=account)

    def abort_trial(self, trial_id: int, reason: str, *, account: str | None = None) -> dict:
        reason = check_reason(reason, "say why the trial is aborted (it is kept with it)")
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            if trial.state not in ("running", "planned"):
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}; only a "
                                    "planned or running trial can be aborted")
            before = {"state": trial.state}
            trial.state = "aborted"
            trial.abort_reason = reason
            trial.ended_at = _now() if trial.started_at is not None else None
            trial.counted = False
            participant = _get(session, Participant, trial.participant_id)
            self._audit(session, participant.study_id, account_of(account), "abort",
                        self._trial_target(trial, participant.code), before,
                        {"state": "aborted", "reason": reason,
                         "ended_at": _iso(trial.ended_at)})
            return self._trial_view(session, trial, participant)

    def redo_trial(self, trial_id: int, reason: str | None = None, *,
                   account: str | None = None) -> dict:
        """A new planned attempt of the same interface and course, right after this one
        on the run sheet; the earlier attempt is kept as it is. The reason is kept on the
        new attempt (`redo_reason`, from the audit trail): needed to redo a completed
        trial (its result stops counting once the new attempt completes); an aborted or
        interrupted one's reason is its abort reason unless another is given."""
        def work(session: Session) -> dict:
            trial = self._trial(session, trial_id)
            if trial.state not in ENDED_STATES:
                raise StudyConflict(f"trial {trial.number}: it is {trial.state}; only an "
                                    "ended trial can be redone")
            why = reason
            if not (why or "").strip() and trial.state != "completed":
                why = trial.abort_reason or trial.state
            why = check_reason(why, f"say why trial {trial.number} is redone: it is "
                                    "completed, and the new attempt's result will count "
                                    "instead (the reason is kept with it)")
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
            self._audit(session, participant.study_id, account_of(account), "redo",
                        self._trial_target(redo, participant.code), None,
                        {"redo_of": trial.number, "redone_state": trial.state,
                         "attempt": redo.attempt, "interface": redo.interface,
                         "course": redo.course, "reason": why})
            return self._trial_view(session, redo, participant)
        return self._write(work)

    def update_trial(self, trial_id: int, *, pins: int | None = None,
                     notes: str | None = None, travel_time_s: float | None = None,
                     add_pins: int | None = None, reason: str | None = None,
                     account: str | None = None) -> dict:
        """The pin counter and notes while a trial runs; notes at any time; after the
        trial ended, its pins and (completed) travel time only as a correction, with a
        reason: the trial is rescored, and the audit entry keeps the result before it
        (the trial shows `corrected` and its `original`). Each change is committed at
        once, with its audit entry. add_pins counts pins on from the stored count, in
        the database itself, so that the experimenter's taps and the course's automatic
        count never overwrite each other; without an account it is the course's."""
        if add_pins is not None and (pins is not None or isinstance(add_pins, bool)
                                     or not isinstance(add_pins, int)):
            raise StudyError("add_pins: a whole number, and not together with pins")
        who = account_of(account, COURSE_ACCOUNT if add_pins is not None else SERVER_ACCOUNT)
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            participant = _get(session, Participant, trial.participant_id)
            target = self._trial_target(trial, participant.code)
            stored = self._result(trial)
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
            changes_result = ((pins is not None and pins != stored["pins"])
                              or (travel_time_s is not None
                                  and travel_time_s != stored["travel_time_s"]))
            correction = trial.state in ENDED_STATES and changes_result
            if correction:
                why = check_reason(reason, f"trial {trial.number} has ended: a change of "
                                           "its pins or travel time is a correction and "
                                           "needs a reason (kept with it)")
            if pins is not None:
                trial.pins = pins
            # Notes alone leave the score as it is: an imported total may hold penalties
            # of its own, and the study's penalty may not be the one it was scored with.
            if correction and trial.state == "completed":
                self._score(trial, self._study_of(session, trial),
                            travel_time_s if travel_time_s is not None else trial.travel_time_s)
            if correction:
                self._audit(session, participant.study_id, who, "correct", target, stored,
                            {**self._result(trial), "reason": why})
            elif changes_result:
                after = {"pins": trial.pins}
                if add_pins is not None:
                    after["added"] = add_pins
                self._audit(session, participant.study_id, who, "pins", target,
                            {"pins": stored["pins"]}, after)
            if notes is not None and notes != trial.notes:
                self._audit(session, participant.study_id, who, "notes", target,
                            {"notes": trial.notes}, {"notes": notes})
                trial.notes = notes
            return self._trial_view(session, trial, participant)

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
                self._audit_interrupt(session, trial, note)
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
            self._audit_interrupt(session, trial, reason)
            return trial.id

    def _audit_interrupt(self, session: Session, trial: Trial, reason: str) -> None:
        """The server's entry for a trial it interrupted (no one signed in did)."""
        participant = _get(session, Participant, trial.participant_id)
        self._audit(session, participant.study_id, SERVER_ACCOUNT, "interrupt",
                    self._trial_target(trial, participant.code), {"state": "running"},
                    {"state": "interrupted", "reason": reason,
                     "ended_at": _iso(trial.ended_at)})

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


