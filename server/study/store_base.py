"""What the study store's sections share: its errors, the checks of names and
conditions, and the base class with the transaction runner and the lookups and
descriptions of studies, participants and trials that every section uses.
Synchronous; the API calls the store in a worker thread."""

from __future__ import annotations

import random
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TypeVar

from sqlalchemy import ColumnElement, func, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from server.db.models import AuditEntry, Participant, Study, Trial
from server.study.counterbalance import SCHEMES, PlannedTrial, plan_trials
from server.study.csv_format import MAX_COURSES, MAX_INTERFACES

TRIAL_STATES = ("planned", "running", "completed", "aborted", "interrupted")
ENDED_STATES = ("completed", "aborted", "interrupted")
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.\-]{0,99}$")
CONDITION_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,31}$")
CODE_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,31}$")
WRITE_ATTEMPTS = 8
TIMING_RULES = ("course", "manual")  # which clock a study counts (see finish_trial)
DEFAULT_TIMING = "course"
HANDS = ("left", "right")
# A study's counterbalancing: a scheme of counterbalance.py, whose blocks a reorder keeps
# together, or `free`: planned as `blocked`, and its trials may move anywhere.
FREE_ORDER = "free"
ORDERS = (*SCHEMES, FREE_ORDER)
# Who made a change nobody signed in made: the server itself (crash recovery, shutdown),
# or the simulated course counting pins and finishing a trial.
SERVER_ACCOUNT = "server"
COURSE_ACCOUNT = "course"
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


def plan_for(participant_number: int, study: Study) -> list[PlannedTrial]:
    """The participant's planned trials under the study's counterbalancing."""
    scheme = study.counterbalancing
    return plan_trials(participant_number, study.interfaces, study.courses,
                       "blocked" if scheme == FREE_ORDER else scheme)


def account_of(account: str | None, default: str = SERVER_ACCOUNT) -> str:
    """The account a change is recorded under: the one given, else `default` (a call
    from the server itself: crash recovery, shutdown, the course's own count)."""
    return account or default


def check_reason(reason: str | None, why: str) -> str:
    """A reason, stripped; StudyError naming `reason` and saying `why` without one."""
    reason = (reason or "").strip()
    if not reason:
        raise StudyError(f"reason: {why}")
    if len(reason) > 1000:
        raise StudyError("reason: at most 1000 characters")
    return reason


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
class StoreBase:
    """The session factory, the transaction runner, and the lookups and descriptions
    of studies, participants and trials that the sections share."""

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

    @staticmethod
    def _audit(session: Session, study_id: int, account: str, action: str, target: str,
               before: dict | None = None, after: dict | None = None) -> None:
        """Append an entry to the study's audit trail, in the transaction of the change
        it records: both are saved, or neither."""
        session.add(AuditEntry(study_id=study_id, at=_now(), account=account,
                               action=action, target=target, before=before, after=after))

    @staticmethod
    def _participant_target(participant: Participant) -> str:
        """An audit entry's target for a participant: "participant P01" (codes are
        unique in a study, case aside)."""
        return f"participant {participant.code}"

    @staticmethod
    def _trial_target(trial: Trial, participant_code: str) -> str:
        """An audit entry's target for a trial: "participant P01 trial 3", the trial's
        number (the one on the run sheet, which never changes; its place may)."""
        return f"participant {participant_code} trial {trial.number}"

    @staticmethod
    def _study_target(study: Study) -> str:
        return f"study {study.id}"

    def audit(self, study_id: int, participant_id: int | None = None) -> list[dict]:
        """The study's audit trail, oldest first; with participant_id, only the entries
        of that participant and its trials."""
        with self.sessions.begin() as session:
            self._study(session, study_id)
            query = select(AuditEntry).where(AuditEntry.study_id == study_id)
            if participant_id is not None:
                participant = self._participant(session, participant_id)
                if participant.study_id != study_id:
                    raise StudyNotFound(f"participant {participant_id} not found in study "
                                        f"{study_id}")
                target = self._participant_target(participant)
                query = query.where(or_(AuditEntry.target == target,
                                        AuditEntry.target.startswith(target + " ",
                                                                     autoescape=True)))
            return [{"id": entry.id, "at": _iso(entry.at), "account": entry.account,
                     "action": entry.action, "target": entry.target,
                     "before": entry.before, "after": entry.after}
                    for entry in session.scalars(query.order_by(AuditEntry.id))]

    def _trial_marks(self, session: Session, study_id: int, participant_code: str,
                     number: int | None = None) -> dict[int, dict]:
        """What the audit trail says about a participant's trials (one, with number),
        by trial number: corrections (the original result, from the first correction's
        `before`, and the last reason) and the reason a redo was asked for."""
        prefix = f"participant {participant_code} trial "
        target = (AuditEntry.target == f"{prefix}{number}" if number is not None
                  else AuditEntry.target.startswith(prefix, autoescape=True))
        return {trial: mark for (_, trial), mark
                in self._marks_where(session, study_id, target).items()}

    def _study_trial_marks(self, session: Session, study_id: int
                           ) -> dict[tuple[str, int], dict]:
        """_trial_marks of every trial of the study, by (participant code, trial
        number), in one query."""
        return self._marks_where(session, study_id,
                                 AuditEntry.target.startswith("participant ",
                                                              autoescape=True))

    @staticmethod
    def _marks_where(session: Session, study_id: int, target: ColumnElement[bool]
                     ) -> dict[tuple[str, int], dict]:
        marks: dict[tuple[str, int], dict] = {}
        for entry in session.scalars(select(AuditEntry).where(
                AuditEntry.study_id == study_id, AuditEntry.action.in_(("correct", "redo")),
                target).order_by(AuditEntry.id)):
            code, _, digits = entry.target.removeprefix("participant ").rpartition(" trial ")
            if not code or not digits.isdigit():
                continue
            mark = marks.setdefault((code, int(digits)), {})
            after = entry.after or {}
            if entry.action == "redo":
                mark["redo_reason"] = after.get("reason", "")
            else:
                before = entry.before or {}
                mark.setdefault("original", {"travel_time_s": before.get("travel_time_s"),
                                             "pins": before.get("pins")})
                mark["correction_reason"] = after.get("reason", "")
                mark["corrections"] = mark.get("corrections", 0) + 1
        return marks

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
        if counterbalancing not in ORDERS:
            raise StudyError(f"counterbalancing: {counterbalancing!r} is not one of "
                             f"{', '.join(ORDERS)}")
        if session.scalar(select(Study.id).where(Study.name == name)) is not None:
            raise StudyConflict(f"name: a study called {name!r} exists already")
        study = Study(name=name, interfaces=interfaces, courses=courses,
                      penalty_per_pin_s=float(penalty_per_pin_s),
                      counterbalancing=counterbalancing, notes=notes)
        session.add(study)
        session.flush()
        return study

    def find_study(self, name: str) -> dict | None:
        with self.sessions.begin() as session:
            study = session.scalar(select(Study).where(Study.name == name))
            return None if study is None else self._describe_study(session, study)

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

    @staticmethod
    def _trials_of(session: Session, participant_id: int) -> list[Trial]:
        return list(session.scalars(select(Trial).where(Trial.participant_id == participant_id)
                                    .order_by(Trial.order_index, Trial.number)))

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
    def _describe_trial(trial: Trial, participant_code: str, marks: dict | None = None) -> dict:
        """A trial as the API gives it; `marks` (its entry of _trial_marks) adds what
        the audit trail keeps of it: whether it was corrected, its original result and
        the reason, and the reason its redo was asked for."""
        marks = marks or {}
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
                "manual_time_s": trial.manual_time_s, "timing": trial.timing,
                "corrected": "original" in marks, "original": marks.get("original"),
                "correction_reason": marks.get("correction_reason", ""),
                "redo_reason": marks.get("redo_reason", "")}

    def _trial_view(self, session: Session, trial: Trial,
                    participant: Participant | None = None) -> dict:
        """_describe_trial with the trial's marks from the audit trail."""
        if participant is None:
            participant = _get(session, Participant, trial.participant_id)
        marks = self._trial_marks(session, participant.study_id, participant.code,
                                  trial.number)
        return self._describe_trial(trial, participant.code, marks.get(trial.number))

    @staticmethod
    def _result(trial: Trial) -> dict:
        """A trial's result, as audit entries keep it."""
        return {"travel_time_s": trial.travel_time_s, "pins": trial.pins,
                "penalty_s": trial.penalty_s, "total_time_s": trial.total_time_s}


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

