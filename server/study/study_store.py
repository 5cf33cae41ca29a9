"""The usability study in the database: studies, participants, run sheets, trials and
their life cycle, questionnaires, telemetry, the report, and CSV import and export.

Every state change of a trial is its own committed transaction, the moment it happens;
nothing is ever overwritten: an aborted, interrupted or redone trial stays as it was and
a new attempt is added. Synchronous; the API calls it in a worker thread.
"""

from __future__ import annotations

import random
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from datetime import UTC, datetime, timedelta
from typing import TypeVar, cast

import numpy as np
from sqlalchemy import Dialect, Executable, Table, bindparam, case, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from server.db.engine import TextError
from server.db.models import (
    Participant,
    ParticipantIdentity,
    QuestionnaireResponse,
    Study,
    StudySession,
    TelemetryChunk,
    Trial,
)
from server.study import telemetry
from server.study.counterbalance import plan_trials
from server.study.csv_format import (
    IDENTITY_COLUMNS,
    MAX_COURSES,
    MAX_INTERFACES,
    MAX_PARTICIPANTS,
    STUDY_COLUMNS,
    CsvImportError,
    ImportedTrial,
    parse_long_csv,
    write_long_csv,
    write_wide_csv,
)
from server.study.questionnaires import score_sus, score_tlx, tally_from_choices
from server.study.statistics import QuestionnaireResult, TrialResult, study_report

TRIAL_STATES = ("planned", "running", "completed", "aborted", "interrupted")
ENDED_STATES = ("completed", "aborted", "interrupted")
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.\-]{0,99}$")
CONDITION_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,31}$")
CODE_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,31}$")
WRITE_ATTEMPTS = 8
TIMING_RULES = ("course", "manual")  # which clock a study counts (see finish_trial)
DEFAULT_TIMING = "course"
HANDS = ("left", "right")
T = TypeVar("T")
RowT = TypeVar("RowT")  # a mapped model class (see _get)


class StudyError(ValueError):
    """Bad input for the study: the message names the problem (HTTP 422)."""


class StudyNotFound(StudyError):
    """A study, participant or trial that does not exist (HTTP 404)."""


class StudyConflict(StudyError):
    """An action the current state does not allow, e.g. starting a trial while another
    runs on the same rig (HTTP 409)."""


def _now() -> datetime:
    return datetime.now(UTC)


def _iso(at: datetime | None) -> str | None:
    return None if at is None else at.isoformat()


def _get(session: Session, model: type[RowT], row_id: int) -> RowT:
    """The row of that id, or StudyNotFound naming it ("trial 12 not found")."""
    row = session.get(model, row_id)
    if row is None:
        raise StudyNotFound(f"{model.__name__.lower()} {row_id} not found")
    return row


def check_penalty(penalty_per_pin_s: float) -> float:
    if not 0 <= penalty_per_pin_s <= 600:  # also refuses NaN
        raise StudyError(f"penalty_per_pin_s: {penalty_per_pin_s} is outside 0..600 s")
    return float(penalty_per_pin_s)


def check_conditions(kind: str, names: Sequence[str]) -> list[str]:
    """Interfaces or courses: at least one (two interfaces), lower-case identifiers, no
    repeats."""
    names = [str(name).strip() for name in names]
    if kind == "interfaces" and len(names) < 2:
        raise StudyError("interfaces: a comparison needs at least two interfaces")
    if kind == "courses" and not names:
        raise StudyError("courses: at least one course is needed")
    limit = MAX_INTERFACES if kind == "interfaces" else MAX_COURSES
    if len(names) > limit:
        raise StudyError(f"{kind}: {len(names)} {kind}; a study has at most {limit}")
    for name in names:
        if not CONDITION_PATTERN.match(name):
            raise StudyError(f"{kind}: {name!r} is not a valid name (lower-case letters, "
                             "digits, - and _, up to 32 characters)")
    if len(set(names)) != len(names):
        raise StudyError(f"{kind}: names must be different, got {names}")
    return names


@dataclass
class StudyStore:
    sessions: sessionmaker[Session]

    def _write(self, work: Callable[[Session], T]) -> T:
        """Run work in a transaction of its own, again from the start if it collides
        with another one committed meanwhile (two participants added at once both take
        the next number; the database refuses the second, whose retry then sees the
        first). Past WRITE_ATTEMPTS, a StudyConflict: nothing of it was saved."""
        attempt = 1
        while True:
            try:
                with self.sessions.begin() as session:
                    return work(session)
            except IntegrityError as exc:
                if attempt >= WRITE_ATTEMPTS:
                    raise StudyConflict("the change collided with others made at the same "
                                        "time and was not saved; try again") from exc
                # apart, at random: writers that collided would collide again in step
                time.sleep(random.uniform(0.0, 0.01 * attempt))
                attempt += 1

    # Studies --------------------------------------------------------------------------

    def create_study(self, name: str, interfaces: Sequence[str], courses: Sequence[str],
                     penalty_per_pin_s: float = 5.0, counterbalancing: str = "blocked",
                     notes: str = "", timing: str = DEFAULT_TIMING) -> dict:
        if timing not in TIMING_RULES:
            raise StudyError(f"timing: {timing!r} is not a timing rule; one of "
                             f"{', '.join(TIMING_RULES)}")

        def work(session: Session) -> dict:
            study = self._insert_study(session, name, interfaces, courses, penalty_per_pin_s,
                                       counterbalancing, notes)
            study.timing = timing
            return self._describe_study(session, study)
        return self._write(work)

    @staticmethod
    def _insert_study(session: Session, name: str, interfaces: Sequence[str],
                      courses: Sequence[str], penalty_per_pin_s: float = 5.0,
                      counterbalancing: str = "blocked", notes: str = "") -> Study:
        name = name.strip()
        if not NAME_PATTERN.match(name):
            raise StudyError(f"name: {name!r} is not a valid study name (letters, digits, "
                             "space, - _ and ., up to 100 characters)")
        interfaces = check_conditions("interfaces", interfaces)
        courses = check_conditions("courses", courses)
        penalty_per_pin_s = check_penalty(penalty_per_pin_s)
        try:
            plan_trials(1, interfaces, courses, counterbalancing)
        except ValueError as exc:
            raise StudyError(f"counterbalancing: {exc}") from None
        if session.scalar(select(Study.id).where(Study.name == name)) is not None:
            raise StudyConflict(f"name: a study called {name!r} exists already")
        study = Study(name=name, interfaces=interfaces, courses=courses,
                      penalty_per_pin_s=float(penalty_per_pin_s),
                      counterbalancing=counterbalancing, notes=notes)
        session.add(study)
        session.flush()
        return study

    def list_studies(self) -> list[dict]:
        with self.sessions.begin() as session:
            return [self._describe_study(session, study)
                    for study in session.scalars(select(Study).order_by(Study.id))]

    def get_study(self, study_id: int) -> dict:
        with self.sessions.begin() as session:
            return self._describe_study(session, self._study(session, study_id))

    def find_study(self, name: str) -> dict | None:
        with self.sessions.begin() as session:
            study = session.scalar(select(Study).where(Study.name == name))
            return None if study is None else self._describe_study(session, study)

    def update_study(self, study_id: int, *, notes: str | None = None,
                     penalty_per_pin_s: float | None = None) -> dict:
        """Notes may change at any time; the penalty only while no trial has a result
        (it would silently change the scores already given)."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            if notes is not None:
                study.notes = notes
            if penalty_per_pin_s is not None and penalty_per_pin_s != study.penalty_per_pin_s:
                scored = session.scalar(
                    select(func.count(Trial.id)).join(Participant)
                    .where(Participant.study_id == study.id, Trial.total_time_s.is_not(None)))
                if scored:
                    raise StudyConflict("penalty_per_pin_s: the study already has scored "
                                        "trials; create a new study to change the penalty")
                study.penalty_per_pin_s = check_penalty(penalty_per_pin_s)
            return self._describe_study(session, study)

    @staticmethod
    def _study(session: Session, study_id: int) -> Study:
        return _get(session, Study, study_id)

    @staticmethod
    def _lock_study(session: Session, study_id: int) -> Study:
        """The study, its row locked until the transaction ends, before anything of it is
        read: writers that number its participants take turns instead of all reading
        the same highest number and all but one colliding (a retry would only collide
        again with the next writer, until the retries ran out). A write, because SQLite
        locks only on writing (and then the whole database), PostgreSQL the row."""
        session.execute(update(Study).where(Study.id == study_id)
                        .values(id=Study.id).execution_options(synchronize_session=False))
        return _get(session, Study, study_id)

    @staticmethod
    def _describe_study(session: Session, study: Study) -> dict:
        participants = session.scalar(select(func.count(Participant.id))
                                      .where(Participant.study_id == study.id))
        return {"id": study.id, "name": study.name, "interfaces": list(study.interfaces),
                "courses": list(study.courses), "penalty_per_pin_s": study.penalty_per_pin_s,
                "counterbalancing": study.counterbalancing, "notes": study.notes,
                "timing": study.timing or DEFAULT_TIMING,
                "created_at": _iso(study.created_at), "participants": participants}

    # Participants -------------------------------------------------------------------

    def add_participant(self, study_id: int, code: str | None = None, *,
                        age_band: str | None = None, handedness: str | None = None,
                        prior_experience: str | None = None, consent: bool = False,
                        name: str = "", contact: str = "", notes: str = "") -> dict:
        """A participant with the next free number (code P01, P02, ... unless given) and
        the run sheet planned from the counterbalancing scheme."""
        def work(session: Session) -> dict:
            study = self._lock_study(session, study_id)
            participant = self._new_participant(session, study, code)
            participant.age_band = age_band or None
            participant.handedness = handedness or None
            participant.prior_experience = prior_experience or None
            participant.notes = notes
            if consent:
                participant.consent_at = _now()
            if name or contact:
                session.add(ParticipantIdentity(participant_id=participant.id, name=name,
                                                contact=contact))
            for planned in plan_trials(participant.number, study.interfaces, study.courses,
                                       study.counterbalancing):
                session.add(Trial(participant_id=participant.id,
                                  number=planned.order_index + 1,
                                  order_index=planned.order_index,
                                  interface=planned.interface, course=planned.course,
                                  attempt=1, state="planned"))
            session.flush()
            return self._describe_participant(session, participant)
        return self._write(work)

    @staticmethod
    def _new_participant(session: Session, study: Study, code: str | None) -> Participant:
        taken = session.execute(select(Participant.number, Participant.code)
                                .where(Participant.study_id == study.id)).all()
        code, number = _number_participant(code, {number for number, _ in taken},
                                           {existing.lower() for _, existing in taken})
        participant = Participant(study_id=study.id, code=code, number=number, notes="")
        session.add(participant)
        session.flush()
        return participant

    def list_participants(self, study_id: int) -> list[dict]:
        with self.sessions.begin() as session:
            self._study(session, study_id)
            rows = session.scalars(select(Participant).where(Participant.study_id == study_id)
                                   .order_by(Participant.number))
            return [self._describe_participant(session, p) for p in rows]

    def update_participant(self, participant_id: int, **changes: object) -> dict:
        """Edit the participant's details; consent=True records the consent time (once),
        consent=False withdraws it (trials already run are kept)."""
        allowed = {"age_band", "handedness", "prior_experience", "notes", "consent", "name",
                   "contact"}
        unknown = set(changes) - allowed
        if unknown:
            raise StudyError(f"participant: unknown fields {sorted(unknown)}")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            for field in ("age_band", "handedness", "prior_experience"):
                if field in changes:
                    setattr(participant, field, changes[field] or None)
            if "notes" in changes:
                participant.notes = str(changes["notes"] or "")
            if "consent" in changes:
                if changes["consent"] and participant.consent_at is None:
                    participant.consent_at = _now()
                elif not changes["consent"]:
                    participant.consent_at = None
            if "name" in changes or "contact" in changes:
                identity = session.get(ParticipantIdentity, participant.id)
                if identity is None:
                    identity = ParticipantIdentity(participant_id=participant.id, name="",
                                                   contact="")
                    session.add(identity)
                if "name" in changes:
                    identity.name = str(changes["name"] or "")
                if "contact" in changes:
                    identity.contact = str(changes["contact"] or "")
            session.flush()
            return self._describe_participant(session, participant)

    def identity(self, participant_id: int) -> dict:
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            identity = session.get(ParticipantIdentity, participant.id)
            return {"participant": participant.code,
                    "name": identity.name if identity else "",
                    "contact": identity.contact if identity else ""}

    @staticmethod
    def _participant(session: Session, participant_id: int) -> Participant:
        return _get(session, Participant, participant_id)

    @staticmethod
    def _describe_participant(session: Session, participant: Participant) -> dict:
        counts = dict(session.execute(select(Trial.state, func.count(Trial.id))
                                      .where(Trial.participant_id == participant.id)
                                      .group_by(Trial.state)).all())
        return {"id": participant.id, "study_id": participant.study_id,
                "code": participant.code, "number": participant.number,
                "age_band": participant.age_band, "handedness": participant.handedness,
                "hand": participant.hand,
                "prior_experience": participant.prior_experience,
                "consent_at": _iso(participant.consent_at), "notes": participant.notes,
                "trials": {state: counts.get(state, 0) for state in TRIAL_STATES}}

    # Run sheet ----------------------------------------------------------------------

    def run_sheet(self, participant_id: int) -> dict:
        """The participant's trials in run order, the questionnaires due after each
        interface block, and the open session."""
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            trials = self._trials_of(session, participant.id)
            answered = {(r.interface, r.instrument) for r in session.scalars(
                select(QuestionnaireResponse)
                .where(QuestionnaireResponse.participant_id == participant.id))}
            questionnaires = []
            for interface in study.interfaces:
                block = [t for t in trials if t.interface == interface]
                block_done = bool(block) and all(
                    any(t2.state == "completed" and t2.course == t.course for t2 in block)
                    for t in block)
                for instrument in ("sus", "tlx"):
                    questionnaires.append({"interface": interface, "instrument": instrument,
                                           "due": block_done,
                                           "answered": (interface, instrument) in answered})
            open_session = session.scalar(
                select(StudySession).where(StudySession.participant_id == participant.id,
                                           StudySession.ended_at.is_(None))
                .order_by(StudySession.id.desc()))
            return {"participant": self._describe_participant(session, participant),
                    "study": self._describe_study(session, study),
                    "trials": [self._describe_trial(t, participant.code) for t in trials],
                    "questionnaires": questionnaires,
                    "session": None if open_session is None else {
                        "id": open_session.id, "started_at": _iso(open_session.started_at)},
                    "server_time": _iso(_now())}

    @staticmethod
    def _trials_of(session: Session, participant_id: int) -> list[Trial]:
        return list(session.scalars(select(Trial).where(Trial.participant_id == participant_id)
                                    .order_by(Trial.order_index, Trial.number)))

    def reorder(self, participant_id: int, trial_ids: Sequence[int], reason: str) -> dict:
        """A new run order for the participant's trials. Only trials still planned may
        move, and the experimenter must say why; the reason is kept on every trial that
        moved."""
        reason = (reason or "").strip()
        if not reason:
            raise StudyError("reason: say why the order changes (it is kept with the trials)")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            trials = self._trials_of(session, participant.id)
            by_id = {t.id: t for t in trials}
            if sorted(trial_ids) != sorted(by_id):
                raise StudyError("trial_ids: give every trial of the participant exactly once")
            for new_index, trial_id in enumerate(trial_ids):
                trial = by_id[trial_id]
                if trial.order_index != new_index and trial.state != "planned":
                    raise StudyConflict(f"trial {trial.number}: only planned trials can "
                                        f"move, this one is {trial.state}")
            for new_index, trial_id in enumerate(trial_ids):
                trial = by_id[trial_id]
                if trial.order_index != new_index:
                    trial.order_index = new_index
                    trial.reorder_reason = reason
        return self.run_sheet(participant_id)

    # Trial life cycle ---------------------------------------------------------------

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

    @staticmethod
    def _check_result(pins: int | None, travel_time_s: float | None) -> None:
        if pins is not None and (isinstance(pins, bool) or not isinstance(pins, int)
                                 or not 0 <= pins <= 1000):
            raise StudyError(f"pins: {pins!r} must be a whole number from 0 to 1000")
        if travel_time_s is not None and not (0 <= travel_time_s < 86400):
            raise StudyError(f"travel_time_s: {travel_time_s} must be from 0 to 86400 s")

    @staticmethod
    def _score(trial: Trial, study: Study, travel_time_s: float | None) -> None:
        trial.travel_time_s = travel_time_s
        trial.penalty_s = study.penalty_per_pin_s * trial.pins
        trial.total_time_s = None if travel_time_s is None else travel_time_s + trial.penalty_s

    @staticmethod
    def _recount(session: Session, trial: Trial) -> None:
        """The latest completed attempt of an interface and course is the counted one."""
        cell = list(session.scalars(select(Trial).where(
            Trial.participant_id == trial.participant_id, Trial.interface == trial.interface,
            Trial.course == trial.course)))
        completed = [t for t in cell if t.state == "completed"]
        latest = max(completed, key=lambda t: (t.attempt, t.number), default=None)
        for t in cell:
            t.counted = t is latest

    def _study_of(self, session: Session, trial: Trial) -> Study:
        return self._study(session, _get(session, Participant, trial.participant_id).study_id)

    @staticmethod
    def _trial(session: Session, trial_id: int) -> Trial:
        return _get(session, Trial, trial_id)

    @staticmethod
    def _describe_trial(trial: Trial, participant_code: str) -> dict:
        return {"id": trial.id, "participant_id": trial.participant_id,
                "participant": participant_code, "number": trial.number,
                "order_index": trial.order_index, "interface": trial.interface,
                "course": trial.course, "attempt": trial.attempt, "state": trial.state,
                "rig": trial.rig, "session_id": trial.session_id,
                "started_at": _iso(trial.started_at), "ended_at": _iso(trial.ended_at),
                "travel_time_s": trial.travel_time_s, "pins": trial.pins,
                "penalty_s": trial.penalty_s, "total_time_s": trial.total_time_s,
                "counted": trial.counted, "abort_reason": trial.abort_reason,
                "reorder_reason": trial.reorder_reason, "notes": trial.notes,
                "source": trial.source, "course_time_s": trial.course_time_s,
                "manual_time_s": trial.manual_time_s, "timing": trial.timing}

    # Telemetry ----------------------------------------------------------------------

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

    # Questionnaires -----------------------------------------------------------------

    def answer_questionnaire(self, participant_id: int, interface: str, instrument: str,
                             answers: dict) -> dict:
        """Score and save a SUS form ({"items": [10 answers 1..5]}) or a NASA-TLX form
        ({"ratings": {subscale: 0..100}, "pairs": {pair: winner}} or "tallies")."""
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            if interface not in study.interfaces:
                raise StudyError(f"interface: {interface!r} is not one of the study's "
                                 f"interfaces {list(study.interfaces)}")
            weighted = None
            stored: dict[str, object]
            if instrument == "sus":
                items = answers.get("items")
                if not isinstance(items, list):
                    raise StudyError("items: the SUS needs its 10 answers as a list")
                score = score_sus(items)
                stored = {"items": items}
            elif instrument == "tlx":
                ratings = answers.get("ratings")
                if not isinstance(ratings, dict):
                    raise StudyError("ratings: NASA-TLX needs a rating for each subscale")
                tallies = answers.get("tallies")
                pairs = answers.get("pairs")
                if pairs is not None:
                    if not isinstance(pairs, dict):
                        raise StudyError("pairs: the 15 pairwise choices, as an object")
                    tallies = tally_from_choices(pairs)
                result = score_tlx(ratings, tallies)
                score, weighted = result.raw, result.weighted
                stored = {"ratings": ratings, "pairs": pairs, "tallies": tallies}
            else:
                raise StudyError(f"instrument: {instrument!r} is not sus or tlx")
            response = QuestionnaireResponse(participant_id=participant.id,
                                             interface=interface, instrument=instrument,
                                             answers=stored, score=score,
                                             weighted_score=weighted)
            session.add(response)
            session.flush()
            return self._describe_response(response, participant.code)

    def questionnaires(self, participant_id: int) -> list[dict]:
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            rows = session.scalars(select(QuestionnaireResponse)
                                   .where(QuestionnaireResponse.participant_id
                                          == participant.id)
                                   .order_by(QuestionnaireResponse.id))
            return [self._describe_response(r, participant.code) for r in rows]

    @staticmethod
    def _describe_response(response: QuestionnaireResponse, code: str) -> dict:
        return {"id": response.id, "participant": code, "interface": response.interface,
                "instrument": response.instrument, "created_at": _iso(response.created_at),
                "answers": response.answers, "score": response.score,
                "weighted_score": response.weighted_score}

    # Report and exchange ------------------------------------------------------------

    def report(self, study_id: int) -> dict:
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            trials, responses = self._results(session, study)
            interfaces, courses = list(study.interfaces), list(study.courses)
            name, timing = study.name, study.timing or DEFAULT_TIMING
        report = study_report(interfaces, courses, trials, responses)
        # Which clock the travel times are (a trial on a rig without a course model is
        # counted Start to Stop even so: its own `timing` says so).
        return {"study": name, "timing": timing, **report}

    @staticmethod
    def _results(session: Session, study: Study
                 ) -> tuple[list[TrialResult], list[QuestionnaireResult]]:
        rows = session.execute(
            select(Trial, Participant.code).join(Participant)
            .where(Participant.study_id == study.id, Trial.counted.is_(True),
                   Trial.state == "completed")).all()
        trials: list[TrialResult] = []
        for t, code in rows:
            # A completed trial has both times: stop_trial and finish_trial give them, and
            # the import refuses a completed row without a travel time.
            assert t.travel_time_s is not None and t.total_time_s is not None
            trials.append(TrialResult(participant=code, interface=t.interface,
                                      course=t.course, travel_time_s=t.travel_time_s,
                                      pins=t.pins, total_time_s=t.total_time_s))
        latest: dict[tuple[str, str, str], QuestionnaireResponse] = {}
        responses = session.execute(
            select(QuestionnaireResponse, Participant.code).join(Participant)
            .where(Participant.study_id == study.id)
            .order_by(QuestionnaireResponse.id)).all()
        for response, code in responses:
            latest[(code, response.interface, response.instrument)] = response
        results = []
        for (code, interface, instrument), response in sorted(latest.items()):
            if instrument == "sus":
                results.append(QuestionnaireResult(code, interface, "sus", response.score))
            else:
                results.append(QuestionnaireResult(code, interface, "tlx_raw", response.score))
                if response.weighted_score is not None:
                    results.append(QuestionnaireResult(code, interface, "tlx_weighted",
                                                       response.weighted_score))
        return trials, results

    def export_long(self, study_id: int, include_identities: bool = False) -> str:
        """One row per trial, every field; names and contacts only when asked for."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            rows = session.execute(
                select(Trial, Participant).join(Participant)
                .where(Participant.study_id == study.id)
                .order_by(Participant.number, Trial.order_index, Trial.number)).all()
            definition = dict(zip(STUDY_COLUMNS, (
                " ".join(study.interfaces), " ".join(study.courses), study.penalty_per_pin_s,
                study.counterbalancing), strict=True))
            out = []
            for trial, participant in rows:
                record = {"study": study.name, "participant": participant.code,
                          "trial": trial.number, "interface": trial.interface,
                          "course": trial.course, "state": trial.state,
                          "attempt": trial.attempt, "started_at": trial.started_at,
                          "ended_at": trial.ended_at,
                          "travel_time_s": trial.travel_time_s, "pins": trial.pins,
                          "penalty_s": trial.penalty_s, "total_time_s": trial.total_time_s,
                          "counted": trial.counted, "abort_reason": trial.abort_reason,
                          "reorder_reason": trial.reorder_reason, "notes": trial.notes,
                          **definition}
                if include_identities:
                    identity = session.get(ParticipantIdentity, participant.id)
                    record["name"] = identity.name if identity else ""
                    record["contact"] = identity.contact if identity else ""
                out.append(record)
        return write_long_csv(out, (*STUDY_COLUMNS,
                                    *(IDENTITY_COLUMNS if include_identities else ())))

    def export_wide(self, study_id: int) -> str:
        report = self.report(study_id)
        return write_wide_csv(report, report["interfaces"], report["course_names"])

    def import_long(self, text: str, study_name: str) -> dict:
        """Import trials from a long CSV into a study, all or nothing. A new study takes
        its definition from the file's study columns (an export's), else the interfaces
        and courses in order of first appearance; an existing one refuses unknown ones.
        Unknown participants are created; a trial that is already there (same participant
        and trial number) is not added again. A trial exported while it ran comes in
        interrupted: it did not end where it ran, and cannot end here.

        Linear in the rows. The file is read and checked before the transaction; inside
        it the study's trials are read once and the new ones written in bulk, so other
        writers (pairing, a running trial's telemetry) wait a moment, not the import."""
        existing = self.find_study(study_name)
        penalty = existing["penalty_per_pin_s"] if existing is not None else 5.0
        imported = parse_long_csv(text, penalty)
        if not imported:
            raise StudyError("the file has no trials")
        named = list(dict.fromkeys(row.study for row in imported if row.study))
        if len(named) > 1:
            raise StudyError(f"column study: the file holds trials of several studies "
                             f"({', '.join(named)}); import them one at a time")
        new_study: dict | None = None
        if existing is None:
            definition = _study_definition(imported)
            new_study = {
                "interfaces": (definition["study_interfaces"].split()
                               if "study_interfaces" in definition
                               else list(dict.fromkeys(row.interface for row in imported))),
                "courses": (definition["study_courses"].split()
                            if "study_courses" in definition
                            else list(dict.fromkeys(row.course for row in imported))),
                "counterbalancing": definition.get("study_counterbalancing", "blocked")}
            if "study_penalty_per_pin_s" in definition:
                penalty = check_penalty(float(definition["study_penalty_per_pin_s"]))
                imported = parse_long_csv(text, penalty)
            new_study["penalty_per_pin_s"] = penalty
            # The definition is checked now, not under the lock.
            check_conditions("interfaces", new_study["interfaces"])
            check_conditions("courses", new_study["courses"])
            interfaces, courses = new_study["interfaces"], new_study["courses"]
        else:
            interfaces, courses = existing["interfaces"], existing["courses"]
        for row in imported:
            for kind, value, known in (("interface", row.interface, interfaces),
                                       ("course", row.course, courses)):
                if value not in known:
                    raise CsvImportError(row.row, kind, f"{value!r} is not one of the "
                                         f"study's {kind}s {list(known)}")

        def work(session: Session) -> dict:
            study = session.scalar(select(Study).where(Study.name == study_name))
            if (study is None) != (existing is None) or (
                    study is not None and (study.penalty_per_pin_s != penalty
                                           or list(study.interfaces) != interfaces
                                           or list(study.courses) != courses)):
                raise StudyConflict(f"study {study_name!r} changed while the file was "
                                    "read; nothing was imported, import it again")
            # Planned from what the study holds now, before any lock: other writers wait
            # only for the writes (a collision with one of them plans again).
            plan = _plan_import(session, None if study is None else study.id, imported)
            if study is None:
                assert new_study is not None  # no study before either: checked above
                study = self._insert_study(session, study_name, **new_study)
            else:
                study = self._lock_study(session, study.id)
            return self._apply_import(session, study, plan)
        return self._write(work)

    def _apply_import(self, session: Session, study: Study, plan: _ImportPlan) -> dict:
        """An import's plan written into the locked study in a few bulk statements:
        participants created, planned trials filled in, new trials added."""
        ids = dict(plan.participant_ids)
        if plan.created:
            names = ("study_id", "code", "number", "notes", "created_at")
            bind = _bound(session.get_bind().dialect, names, PARTICIPANTS_TABLE)
            now = _now()
            _execute_many(session, PARTICIPANTS_TABLE.insert(),
                          f"INSERT INTO participants ({', '.join(names)}) VALUES "
                          "({}, {}, {}, {}, {})", names,
                          [bind((study.id, code, number, "", now))
                           for code, number, _ in plan.created])
            ids.update(session.execute(select(Participant.code, Participant.id).where(
                Participant.study_id == study.id)).all())
            for code, _, identity in plan.created:
                if any(identity.values()):  # an export made with identities
                    session.add(ParticipantIdentity(participant_id=ids[code], **identity))
            session.flush()
        trials = TRIALS_TABLE
        if plan.fills:
            fill_ids = [fill[-1] for fill in plan.fills]
            for start in range(0, len(fill_ids), 500):
                # Still planned, and locked for the update (PostgreSQL; SQLite's lock is
                # the whole database, taken already): a trial started meanwhile is not
                # overwritten.
                changed = session.scalars(
                    select(Trial.id).where(Trial.id.in_(fill_ids[start:start + 500]),
                                           Trial.state != "planned")
                    .with_for_update()).first()
                if changed is not None:
                    raise IntegrityError("trial changed during the import", None,
                                         ValueError(changed))
            _execute_many(session, trials.update()
                          .where(trials.c.id == bindparam("fill_id"))
                          .values({name: bindparam(name) for name in FILLED_COLUMNS}),
                          f"UPDATE trials SET {', '.join(f'{n} = {{}}' for n in FILLED_COLUMNS)}"
                          " WHERE id = {}", (*FILLED_COLUMNS, "fill_id"),
                          plan.fills)
        if plan.additions:
            _execute_many(session, trials.insert(),
                          f"INSERT INTO trials ({', '.join(ADDED_COLUMNS)}) VALUES "
                          f"({', '.join('{}' for _ in ADDED_COLUMNS)})", ADDED_COLUMNS,
                          [(ids[addition[0]], *addition[1:]) for addition in plan.additions])
        self._check_counted(session, study)
        return {"study": self._describe_study(session, study),
                "added": len(plan.fills) + len(plan.additions), "skipped": plan.skipped,
                "participants_created": len(plan.created)}

    @staticmethod
    def _check_counted(session: Session, study: Study) -> None:
        """At most one counted completed trial per participant, interface and course."""
        seen: set[tuple[str, str, str]] = set()
        for code, interface, course in session.execute(
                select(Participant.code, Trial.interface, Trial.course).join(Participant)
                .where(Participant.study_id == study.id, Trial.counted.is_(True))
                .order_by(Participant.number, Trial.id)):
            if (code, interface, course) in seen:
                raise StudyError(f"counted: {code} has more than one counted trial for "
                                 f"{interface}/{course}")
            seen.add((code, interface, course))

    # The trial runner (server/study/trial_runner.py) ---------------------------------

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

    def set_timing(self, study_id: int, timing: str) -> dict:
        """The study's timing rule; only while no trial has a result (the times already
        counted were counted by the other rule)."""
        if timing not in TIMING_RULES:
            raise StudyError(f"timing: {timing!r} is not a timing rule; one of "
                             f"{', '.join(TIMING_RULES)}")
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            if timing != (study.timing or DEFAULT_TIMING):
                scored = session.scalar(
                    select(func.count(Trial.id)).join(Participant)
                    .where(Participant.study_id == study.id,
                           Trial.total_time_s.is_not(None)))
                if scored:
                    raise StudyConflict("timing: the study already has scored trials; "
                                        "create a new study to time by another rule")
                study.timing = timing
            return self._describe_study(session, study)

    def set_hand(self, participant_id: int, hand: str | None) -> dict:
        """The wrist the participant wears the watch on (None: not said)."""
        if hand not in (*HANDS, None):
            raise StudyError(f"hand: {hand!r} is not a wrist; left or right")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            participant.hand = hand
            return self._describe_participant(session, participant)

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


def _number_participant(code: str | None, numbers: set[int],
                        codes: set[str]) -> tuple[str, int]:
    """A new participant of the study: the code given, or the next free P01, P02, ...;
    the number from the code's digits unless taken, else the next free one. `numbers`
    and `codes` (lower case) are those taken, and get the new ones."""
    if code is None or not code.strip():
        number = max(numbers, default=0) + 1
        code = f"P{number:02d}"
        while code.lower() in codes:
            number += 1
            code = f"P{number:02d}"
    else:
        code = code.strip()
        if not CODE_PATTERN.match(code):
            raise StudyError(f"code: {code!r} is not a valid participant code (letters, "
                             "digits, - and _, up to 32 characters)")
        if code.lower() in codes:
            raise StudyConflict(f"code: participant {code} exists already in this study")
        digits = re.search(r"(\d+)$", code)
        number = int(digits.group(1)) if digits else 0
        if number < 1 or number in numbers:
            number = max(numbers, default=0) + 1
    numbers.add(number)
    codes.add(code.lower())
    return code, number


def _imported_values(row: ImportedTrial) -> dict:
    """The columns an imported row sets on its trial. A trial that was running when
    exported comes in interrupted."""
    values = {name: getattr(row, name) for name in (
        "attempt", "started_at", "ended_at", "travel_time_s", "pins", "penalty_s",
        "total_time_s", "counted")}
    for name in ("abort_reason", "reorder_reason", "notes"):
        values[name] = getattr(row, name) or ""
    values["state"] = row.state
    if row.state == "running":
        values["state"] = "interrupted"
        values["abort_reason"] = (row.abort_reason
                                  or "running when exported; imported as interrupted")
    values["source"] = "import"
    return values


FILLED_COLUMNS = ("attempt", "started_at", "ended_at", "travel_time_s", "pins", "penalty_s",
                  "total_time_s", "counted", "abort_reason", "reorder_reason", "notes",
                  "state", "source")
DRIVER_PLACEHOLDERS = {"qmark": "?", "format": "%s", "pyformat": "%s"}
ADDED_COLUMNS = ("participant_id", "number", "order_index", "interface", "course",
                 *FILLED_COLUMNS)
# The models' tables, for the bulk statements. Declarative typing gives __table__ as a
# FromClause; a model declared with __tablename__ has a Table.
TRIALS_TABLE = cast(Table, Trial.__table__)
PARTICIPANTS_TABLE = cast(Table, Participant.__table__)


@dataclass
class _ImportPlan:
    """What an import writes: participants to create (code, number, identity), the ids
    of those there already, planned trials to fill in and trials to add (keyed by
    participant code until the new participants have ids)."""

    participant_ids: dict[str, int]
    created: list[tuple[str, int, dict[str, str]]]
    fills: list[tuple]  # FILLED_COLUMNS, then the trial's id
    additions: list[tuple]  # ADDED_COLUMNS, the participant's code first
    skipped: int


def _execute_many(session: Session, statement: Executable, driver_sql: str,
                  names: Sequence[str], rows: list[tuple]) -> None:
    """One statement for many rows of bound values (in the order of `names`, already
    through the columns' bind processors), handed to the driver as they are: SQLAlchemy's
    own executemany costs as much per row again, and the import holds the write lock
    meanwhile. `driver_sql` has {} for each value; other paramstyles take `statement`."""
    dialect = session.get_bind().dialect
    placeholder = DRIVER_PLACEHOLDERS.get(dialect.paramstyle)
    if placeholder is None:
        session.execute(statement, [dict(zip(names, row, strict=True)) for row in rows])
        return
    session.connection().exec_driver_sql(
        driver_sql.format(*(placeholder for _ in names)), rows)


def _bound(dialect: Dialect, names: Sequence[str],
           table: Table = TRIALS_TABLE) -> Callable[[Sequence], tuple]:
    """Values for the driver, in the order of `names`: each through its column's bind
    processor (timestamps, booleans), as SQLAlchemy would."""
    processors = ([table.c[name].type.bind_processor(dialect) for name in names]
                  if dialect.paramstyle in DRIVER_PLACEHOLDERS else [None] * len(names))

    def bind(values: Sequence) -> tuple:
        return tuple(value if process is None else process(value)
                     for process, value in zip(processors, values, strict=True))
    return bind


def _plan_import(session: Session, study_id: int | None,
                 imported: Sequence[ImportedTrial]) -> _ImportPlan:
    """Where each row of an import goes, from the study's participants and trials read
    once (None: a new study), in time linear in the rows. Trials to fill in and to add
    come as rows of values for the driver (see _execute_many)."""
    dialect = session.get_bind().dialect
    bind_fill = _bound(dialect, (*FILLED_COLUMNS, "id"))
    bind_added = _bound(dialect, ADDED_COLUMNS[1:])
    taken = [] if study_id is None else session.execute(
        select(Participant.id, Participant.code, Participant.number)
        .where(Participant.study_id == study_id)).all()
    ids = {code: participant_id for participant_id, code, _ in taken}
    numbers = {number for _, _, number in taken}
    codes = {code.lower() for code in ids}
    sheets: dict[str, _Sheet] = {code: _Sheet() for code in ids}
    created: list[tuple[str, int, dict[str, str]]] = []
    for row in imported:
        if row.participant in sheets:
            continue
        if len(sheets) >= MAX_PARTICIPANTS:
            raise CsvImportError(row.row, "participant", f"{len(sheets) + 1} participants; "
                                 f"a study has at most {MAX_PARTICIPANTS}")
        try:
            code, number = _number_participant(row.participant, numbers, codes)
        except StudyError as exc:
            raise CsvImportError(row.row, "participant", str(exc)) from None
        sheets[row.participant] = _Sheet()
        created.append((code, number, {key: row.extra.get(key) or ""
                                       for key in IDENTITY_COLUMNS}))
    if study_id is not None:
        by_id = {participant_id: code for code, participant_id in ids.items()}
        for trial in session.execute(
                select(Trial.id, Trial.participant_id, Trial.number, Trial.order_index,
                       Trial.interface, Trial.course, Trial.attempt, Trial.state,
                       Trial.source).join(Participant)
                .where(Participant.study_id == study_id).order_by(Trial.id)):
            sheets[by_id[trial.participant_id]].add(_SheetTrial(
                trial.id, trial.number, trial.order_index, trial.interface, trial.course,
                trial.attempt, trial.state, trial.source))
    fills: list[tuple] = []
    additions: list[tuple] = []
    skipped = 0
    for row in imported:
        sheet = sheets[row.participant]
        target = sheet.target(row)
        if target is None:
            skipped += 1
            continue
        values = _imported_values(row)
        for name, value in values.items():
            # The bulk statements bypass the flush that refuses these.
            if isinstance(value, str) and "\x00" in value:
                raise TextError(f"{name}: text may not contain the NUL character (\\x00)")
        sheet.filled(target, values["attempt"], values["state"])
        if target.id is None:
            additions.append((row.participant, *bind_added(
                (target.number, target.order_index, row.interface, row.course,
                 *(values[name] for name in FILLED_COLUMNS)))))
        else:
            fills.append(bind_fill((*(values[name] for name in FILLED_COLUMNS), target.id)))
    return _ImportPlan(ids, created, fills, additions, skipped)


@dataclass
class _SheetTrial:
    id: int | None  # None: added by this import
    number: int
    order_index: int
    interface: str
    course: str
    attempt: int
    state: str
    source: str


@dataclass
class _Sheet:
    """A participant's trials during an import, indexed so that each row finds its
    trial in constant time (a query per row made long imports quadratic)."""

    by_number: dict[int, _SheetTrial] = dataclass_field(default_factory=dict)
    by_cell: dict[tuple[str, str, int], _SheetTrial] = dataclass_field(
        default_factory=dict)
    max_number: int = 0
    max_order: int = -1

    def add(self, trial: _SheetTrial) -> None:
        self.by_number.setdefault(trial.number, trial)
        self.by_cell.setdefault((trial.interface, trial.course, trial.attempt), trial)
        self.max_number = max(self.max_number, trial.number)
        self.max_order = max(self.max_order, trial.order_index)

    def target(self, row: ImportedTrial) -> _SheetTrial | None:
        """Where an imported row goes: a new trial, a planned one it fills in, or None
        when the trial is there already. A row with a trial number is that trial of the
        participant; a row without one is the attempt of its interface and course (so a
        file of results can fill in run sheets planned in the console)."""
        if row.numbered:
            same = self.by_number.get(row.trial)
            if same is not None:
                if (same.interface, same.course) != (row.interface, row.course):
                    raise StudyError(
                        f"row {row.row}, column trial: {row.participant} trial {row.trial} "
                        f"exists already as {same.interface}/{same.course}, the file says "
                        f"{row.interface}/{row.course}")
                return same if same.state == "planned" and same.source != "import" else None
            number = row.trial
        else:
            same = self.by_cell.get((row.interface, row.course, row.attempt))
            if same is not None:
                return same if same.state == "planned" else None
            number = self.max_number + 1
        trial = _SheetTrial(None, number, self.max_order + 1, row.interface, row.course,
                            row.attempt, "planned", "import")
        self.add(trial)
        return trial

    def filled(self, trial: _SheetTrial, attempt: int, state: str) -> None:
        """The row's values are now the trial's: later rows see them."""
        cell = (trial.interface, trial.course, trial.attempt)
        if self.by_cell.get(cell) is trial and attempt != trial.attempt:
            del self.by_cell[cell]
        trial.attempt, trial.state, trial.source = attempt, state, "import"
        self.by_cell.setdefault((trial.interface, trial.course, attempt), trial)


def _study_definition(imported: Sequence[ImportedTrial]) -> dict[str, str]:
    """The study columns of a file (an export's), which every row that has them must
    agree on: a file holds one study."""
    found: dict[str, tuple[int, str]] = {}
    for row in imported:
        for column in STUDY_COLUMNS:
            value = row.extra.get(column, "")
            if not value:
                continue
            first = found.setdefault(column, (row.row, value))
            if first[1] != value:
                raise CsvImportError(row.row, column, f"{value!r} differs from row "
                                     f"{first[0]}'s {first[1]!r}: a file holds one study")
    definition = {column: value for column, (_, value) in found.items()}
    if "study_penalty_per_pin_s" in definition:
        first_row, value = found["study_penalty_per_pin_s"]
        try:
            float(value.replace(",", "."))
        except ValueError:
            raise CsvImportError(first_row, "study_penalty_per_pin_s",
                                 f"{value!r} is not a number") from None
        definition["study_penalty_per_pin_s"] = value.replace(",", ".")
    return definition
