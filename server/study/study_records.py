"""Studies, participants and their run sheets in the database: creating and
editing them, numbering participants, planning and reordering their trials (a reorder
keeps the study's blocks together unless its order is `free`), the study's timing rule
and the participant's wrist. Every change appends its audit entry (store_base's _audit)
in its own transaction, under the account given (`account`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from server.db.models import (
    Participant,
    ParticipantIdentity,
    Study,
    StudySession,
    Trial,
)
from server.study.questionnaire_records import questionnaire_entries
from server.study.store_base import (
    DEFAULT_TIMING,
    FREE_ORDER,
    HANDS,
    TIMING_RULES,
    StoreBase,
    StudyConflict,
    StudyError,
    _iso,
    _now,
    _number_participant,
    account_of,
    check_penalty,
    check_reason,
    plan_for,
)

# What an audit entry keeps of a participant (never the identity: see _describe_details).
DETAILS = ("age_band", "handedness", "prior_experience", "notes", "consent_at", "hand")


class StudyRecords(StoreBase):
    """Studies, participants and run sheets."""

    def create_study(self, name: str, interfaces: Sequence[str], courses: Sequence[str],
                     penalty_per_pin_s: float = 5.0, counterbalancing: str = "blocked",
                     notes: str = "", timing: str = DEFAULT_TIMING, *,
                     account: str | None = None) -> dict:
        if timing not in TIMING_RULES:
            raise StudyError(f"timing: {timing!r} is not a timing rule; one of "
                             f"{', '.join(TIMING_RULES)}")

        def work(session: Session) -> dict:
            study = self._insert_study(session, name, interfaces, courses, penalty_per_pin_s,
                                       counterbalancing, notes)
            study.timing = timing
            described = self._describe_study(session, study)
            self._audit(session, study.id, account_of(account), "create_study",
                        self._study_target(study), None,
                        {key: described[key] for key in (
                            "name", "interfaces", "courses", "penalty_per_pin_s",
                            "counterbalancing", "timing", "notes")})
            return described
        return self._write(work)

    def list_studies(self) -> list[dict]:
        with self.sessions.begin() as session:
            return [self._describe_study(session, study)
                    for study in session.scalars(select(Study).order_by(Study.id))]

    def get_study(self, study_id: int) -> dict:
        with self.sessions.begin() as session:
            return self._describe_study(session, self._study(session, study_id))

    def update_study(self, study_id: int, *, notes: str | None = None,
                     penalty_per_pin_s: float | None = None,
                     account: str | None = None) -> dict:
        """Notes may change at any time; the penalty only while no trial has a result
        (it would silently change the scores already given)."""
        with self.sessions.begin() as session:
            study = self._study(session, study_id)
            before = {"notes": study.notes, "penalty_per_pin_s": study.penalty_per_pin_s}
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
            after = {"notes": study.notes, "penalty_per_pin_s": study.penalty_per_pin_s}
            self._audit_changes(session, study.id, account, "edit_study",
                                self._study_target(study), before, after)
            return self._describe_study(session, study)

    def add_participant(self, study_id: int, code: str | None = None, *,
                        age_band: str | None = None, handedness: str | None = None,
                        prior_experience: str | None = None, consent: bool = False,
                        name: str = "", contact: str = "", notes: str = "",
                        account: str | None = None) -> dict:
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
            planned = plan_for(participant.number, study)
            for trial in planned:
                session.add(Trial(participant_id=participant.id,
                                  number=trial.order_index + 1,
                                  order_index=trial.order_index,
                                  interface=trial.interface, course=trial.course,
                                  attempt=1, state="planned"))
            session.flush()
            after = {"code": participant.code, "number": participant.number,
                     **self._describe_details(participant),
                     "order": [trial.order_index + 1 for trial in planned]}
            if name or contact:
                after["identity"] = "recorded"
            self._audit(session, study.id, account_of(account), "add_participant",
                        self._participant_target(participant), None, after)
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

    def update_participant(self, participant_id: int, account: str | None = None,
                           **changes: object) -> dict:
        """Edit the participant's details; consent=True records the consent time (once),
        consent=False withdraws it (trials already run are kept). What changed is audited:
        consent as an entry of its own, the identity only as "changed" (its values stay
        in their own table, out of the trail and its exports)."""
        allowed = {"age_band", "handedness", "prior_experience", "notes", "consent", "name",
                   "contact"}
        unknown = set(changes) - allowed
        if unknown:
            raise StudyError(f"participant: unknown fields {sorted(unknown)}")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            before = self._describe_details(participant)
            identity_changed = False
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
                kept = (identity.name, identity.contact)
                if "name" in changes:
                    identity.name = str(changes["name"] or "")
                if "contact" in changes:
                    identity.contact = str(changes["contact"] or "")
                identity_changed = kept != (identity.name, identity.contact)
            session.flush()
            after = self._describe_details(participant)
            target = self._participant_target(participant)
            consent_before = {"consent_at": before.pop("consent_at")}
            consent_after = {"consent_at": after.pop("consent_at")}
            if identity_changed:
                before["identity"], after["identity"] = "", "changed"
            self._audit_changes(session, participant.study_id, account, "edit_participant",
                                target, before, after)
            self._audit_changes(session, participant.study_id, account, "consent", target,
                                consent_before, consent_after)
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
            return self._run_sheet(session, participant,
                                   self._study(session, participant.study_id))

    def _run_sheet(self, session: Session, participant: Participant, study: Study) -> dict:
        trials = self._trials_of(session, participant.id)
        marks = self._trial_marks(session, study.id, participant.code)
        questionnaires = questionnaire_entries(session, participant, study)
        open_session = session.scalar(
            select(StudySession).where(StudySession.participant_id == participant.id,
                                       StudySession.ended_at.is_(None))
            .order_by(StudySession.id.desc()))
        return {"participant": self._describe_participant(session, participant),
                "study": self._describe_study(session, study),
                "trials": [self._describe_trial(t, participant.code, marks.get(t.number))
                           for t in trials],
                "questionnaires": questionnaires,
                "session": None if open_session is None else {
                    "id": open_session.id, "started_at": _iso(open_session.started_at)},
                "server_time": _iso(_now())}

    def reorder(self, participant_id: int, trial_ids: Sequence[int], reason: str, *,
                account: str | None = None) -> dict:
        """A new run order for the participant's trials. Only trials still planned may
        move, the experimenter must say why, and the study's blocks stay together (see
        _check_blocks). The last reason is kept on every trial that moved, and every
        reorder in the audit trail (the order before and after, the reason, who)."""
        reason = check_reason(reason, "say why the order changes (it is kept with the "
                                      "trials)")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            trials = self._trials_of(session, participant.id)
            by_id = {t.id: t for t in trials}
            if len(trial_ids) != len(by_id) or set(trial_ids) != set(by_id):
                raise StudyError("trial_ids: give every trial of the participant exactly once")
            for new_index, trial_id in enumerate(trial_ids):
                trial = by_id[trial_id]
                if trial.order_index != new_index and trial.state != "planned":
                    raise StudyConflict(f"trial {trial.number}: only planned trials can "
                                        f"move, this one is {trial.state}")
            # The stored indexes may have gaps (imports), so compare positions, not indexes.
            old_order = [t.id for t in trials]
            if list(trial_ids) == old_order:
                return self._run_sheet(session, participant, study)
            _check_blocks(study, trials, [by_id[i] for i in trial_ids])
            moved = []
            for new_index, trial_id in enumerate(trial_ids):
                trial = by_id[trial_id]
                if trial.order_index != new_index or old_order[new_index] != trial_id:
                    trial.order_index = new_index
                    trial.reorder_reason = reason
                    moved.append(trial.number)
            self._audit(session, study.id, account_of(account), "reorder",
                        self._participant_target(participant),
                        {"order": [t.number for t in trials]},
                        {"order": [by_id[i].number for i in trial_ids], "moved": moved,
                         "reason": reason})
            session.flush()
            return self._run_sheet(session, participant, study)

    def set_timing(self, study_id: int, timing: str, *, account: str | None = None) -> dict:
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
                self._audit(session, study.id, account_of(account), "timing",
                            self._study_target(study),
                            {"timing": study.timing or DEFAULT_TIMING}, {"timing": timing})
                study.timing = timing
            return self._describe_study(session, study)

    def set_hand(self, participant_id: int, hand: str | None, *,
                 account: str | None = None) -> dict:
        """The wrist the participant wears the watch on (None: not said)."""
        if hand not in (*HANDS, None):
            raise StudyError(f"hand: {hand!r} is not a wrist; left or right")
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            self._audit_changes(session, participant.study_id, account, "hand",
                                self._participant_target(participant),
                                {"hand": participant.hand}, {"hand": hand})
            participant.hand = hand
            return self._describe_participant(session, participant)

    @staticmethod
    def _describe_details(participant: Participant) -> dict:
        """The participant's details an audit entry keeps (no name, no contact)."""
        return {"age_band": participant.age_band, "handedness": participant.handedness,
                "prior_experience": participant.prior_experience,
                "notes": participant.notes, "consent_at": _iso(participant.consent_at),
                "hand": participant.hand}

    def _audit_changes(self, session: Session, study_id: int, account: str | None,
                       action: str, target: str, before: dict, after: dict) -> None:
        """An audit entry of the fields that changed; none if nothing did (a form saved
        as it was is no change)."""
        changed = [key for key in after if before.get(key) != after[key]]
        if changed:
            self._audit(session, study_id, account_of(account), action, target,
                        {key: before.get(key) for key in changed},
                        {key: after[key] for key in changed})


def _check_blocks(study: Study, old: Sequence[Trial], new: Sequence[Trial]) -> None:
    """StudyConflict naming the block if the new order splits one the old order kept
    together: the trials of one interface in a `blocked` study, of one course in an
    `abba` one. A `free` study may put its trials in any order; a block already split
    (an imported run sheet) does not hold a reorder up."""
    scheme = study.counterbalancing
    if scheme == FREE_ORDER:
        return
    kind = "course" if scheme == "abba" else "interface"
    key: Callable[[Trial], str] = ((lambda t: t.course) if kind == "course"
                                   else (lambda t: t.interface))
    for name in dict.fromkeys(key(t) for t in old):
        if not _together(old, name, key):
            continue
        positions = [i for i, t in enumerate(new) if key(t) == name]
        if positions[-1] - positions[0] + 1 == len(positions):
            continue
        between = next(t for t in new[positions[0]:positions[-1] + 1] if key(t) != name)
        raise StudyConflict(
            f"order: the {name} block would be split (trial {between.number}, "
            f"{between.interface} on {between.course}, would run between its trials); a "
            f"{scheme} study runs each {kind}'s trials together. Keep the block together, "
            f"or run a study of {FREE_ORDER} order")


def _together(trials: Sequence[Trial], name: str, key: Callable[[Trial], str]) -> bool:
    positions = [i for i, t in enumerate(trials) if key(t) == name]
    return positions[-1] - positions[0] + 1 == len(positions)


