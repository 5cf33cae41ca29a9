"""Studies, participants and their run sheets in the database: creating and
editing them, numbering participants, planning and reordering their trials, the
study's timing rule and the participant's wrist."""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.db.models import (
    Participant,
    ParticipantIdentity,
    QuestionnaireResponse,
    Study,
    StudySession,
    Trial,
)
from server.study.counterbalance import plan_trials
from server.study.store_base import (
    DEFAULT_TIMING,
    HANDS,
    TIMING_RULES,
    StoreBase,
    StudyConflict,
    StudyError,
    _iso,
    _now,
    _number_participant,
    check_penalty,
)


class StudyRecords(StoreBase):
    """Studies, participants and run sheets."""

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

    def list_studies(self) -> list[dict]:
        with self.sessions.begin() as session:
            return [self._describe_study(session, study)
                    for study in session.scalars(select(Study).order_by(Study.id))]

    def get_study(self, study_id: int) -> dict:
        with self.sessions.begin() as session:
            return self._describe_study(session, self._study(session, study_id))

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


