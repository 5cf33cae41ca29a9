"""Questionnaires in the database, as the procedure has them: a SUS or NASA-TLX form
scored and saved per participant and interface; a form skipped with a reason; where
each form stands on the run sheet (later, due, answered, skipped), and the forms a
trial's Start waits for; each participant's NASA-TLX pair order, drawn once and kept;
and single-use links that open one form on the participant's own tablet.

Every save and skip appends an audit entry, in the same transaction, naming the account
(an experimenter's, "admin" for the admin token, "participant" for a link)."""

from __future__ import annotations

import hashlib
import re
import secrets
from datetime import timedelta
from typing import cast

from sqlalchemy import CursorResult, select, update
from sqlalchemy.orm import Session

from server.db.models import (
    Participant,
    QuestionnaireLink,
    QuestionnaireResponse,
    QuestionnaireSkip,
    Study,
    TlxPairOrder,
    Trial,
)
from server.study.questionnaires import (
    TLX_SUBSCALES,
    form_spec,
    score_sus,
    score_tlx,
    tally_from_choices,
)
from server.study.store_base import (
    StoreBase,
    StudyConflict,
    StudyError,
    _get,
    _iso,
    _now,
    account_of,
    check_reason,
)
from server.study.tlx_order import check_pair_order, new_seed, pair_order

INSTRUMENTS = ("sus", "tlx")
INSTRUMENT_TITLES = {"sus": "SUS", "tlx": "NASA-TLX"}
PARTICIPANT_ACCOUNT = "participant"  # who saved a form through a participant's link
# A link's code: 12 characters of Crockford's base32 (no I, L, O, U: nothing to misread
# when typed from the experimenter's screen), 60 random bits. Guessing one is hopeless
# within its life (minutes, single use), and the address is rate limited on top.
CODE_ALPHABET = "0123456789ABCDEFGHJKMNPQRSTVWXYZ"
CODE_LENGTH = 12
_CODE = re.compile(rf"^[{CODE_ALPHABET}]{{{CODE_LENGTH}}}$")
_MISREAD = str.maketrans({"O": "0", "I": "1", "L": "1"})
LINK_LIFETIME_S = 1800  # default
LINK_LIFETIME_RANGE_S = (60, 4 * 3600)


class LinkRefused(StudyError):
    """A participant link that does not open a form: `status` 401 (no such code) or 403
    (expired, or used: submitted, saved or skipped from the console, or replaced)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def new_code() -> str:
    return "".join(secrets.choice(CODE_ALPHABET) for _ in range(CODE_LENGTH))


def normalise_code(text: object) -> str | None:
    """The code as stored (upper case, without the dashes and spaces it is shown with,
    O read as 0 and I, L as 1), or None if it cannot be one."""
    if not isinstance(text, str) or len(text) > 64:
        return None
    code = re.sub(r"[\s\-]", "", text).upper().translate(_MISREAD)
    return code if _CODE.match(code) else None


def code_hash(code: str) -> str:
    return hashlib.sha256(code.encode()).hexdigest()


def show_code(code: str) -> str:
    """ABCD-EFGH-JKMN: as the experimenter reads it out or types it."""
    return "-".join(code[i:i + 4] for i in range(0, len(code), 4))


def _check_form(study: Study, interface: str, instrument: str) -> None:
    if instrument not in INSTRUMENTS:
        raise StudyError(f"instrument: {instrument!r} is not sus or tlx")
    if interface not in study.interfaces:
        raise StudyError(f"interface: {interface!r} is not one of the study's "
                         f"interfaces {list(study.interfaces)}")


def _form_name(entry: dict) -> str:
    return f"{INSTRUMENT_TITLES[entry['instrument']]} for {entry['interface']}"


def questionnaire_entries(session: Session, participant: Participant,
                          study: Study) -> list[dict]:
    """The run sheet's questionnaires: after each interface's block, its SUS and
    NASA-TLX, each {"interface", "instrument", "due" (the block is done, so the form is
    owed), "answered", "skipped", "skip_reason", "status"}; status is "later" (the
    block is not done), "due" (done, neither answered nor skipped: the next Start of
    another interface waits for it), "answered" or "skipped". An answer counts over a
    skip; of several skips the latest reason is given."""
    trials = list(session.scalars(select(Trial).where(Trial.participant_id == participant.id)))
    answered = {(interface, instrument) for interface, instrument in session.execute(
        select(QuestionnaireResponse.interface, QuestionnaireResponse.instrument)
        .where(QuestionnaireResponse.participant_id == participant.id))}
    skips: dict[tuple[str, str], str] = {}
    for skip in session.scalars(select(QuestionnaireSkip)
                                .where(QuestionnaireSkip.participant_id == participant.id)
                                .order_by(QuestionnaireSkip.id)):
        skips[(skip.interface, skip.instrument)] = skip.reason
    entries = []
    for interface in study.interfaces:
        block = [t for t in trials if t.interface == interface]
        # Done once every course of the block has a completed attempt (a redo planned
        # after it does not reopen the block).
        block_done = bool(block) and all(
            any(other.state == "completed" and other.course == t.course for other in block)
            for t in block)
        for instrument in INSTRUMENTS:
            key = (interface, instrument)
            is_answered = key in answered
            is_skipped = not is_answered and key in skips
            status = ("answered" if is_answered else "skipped" if is_skipped
                      else "due" if block_done else "later")
            entries.append({"interface": interface, "instrument": instrument,
                            "due": block_done, "answered": is_answered,
                            "skipped": is_skipped,
                            "skip_reason": skips[key] if is_skipped else None,
                            "status": status})
    return entries


class QuestionnaireRecords(StoreBase):
    """The SUS and NASA-TLX forms of each participant, their skips, pair orders and
    participant links."""

    # Answers and skips -------------------------------------------------------------

    def answer_questionnaire(self, participant_id: int, interface: str, instrument: str,
                             answers: dict, *, account: str | None = None) -> dict:
        """Score and save a SUS form ({"items": [10 answers 1..5]}) or a NASA-TLX form
        ({"ratings": {subscale: 0..100}, "pairs": {pair: winner}} or "tallies"), and
        audit it under `account` (see store_base.account_of). A TLX form's pair
        choices are kept as given, with the order the participant was shown them in
        (`pair_order`, [[left, right], ...])."""
        def work(session: Session) -> dict:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            return self._save(session, participant, study, interface, instrument, answers,
                              account_of(account))
        return self._write(work)

    def _save(self, session: Session, participant: Participant, study: Study,
              interface: str, instrument: str, answers: object, account: str) -> dict:
        _check_form(study, interface, instrument)
        if not isinstance(answers, dict):
            raise StudyError("answers: the form's answers, as an object")
        weighted = None
        stored: dict[str, object]
        if instrument == "sus":
            items = answers.get("items")
            if not isinstance(items, list):
                raise StudyError("items: the SUS needs its 10 answers as a list")
            score = score_sus(items)
            stored = {"items": items}
        else:
            ratings = answers.get("ratings")
            if not isinstance(ratings, dict):
                raise StudyError("ratings: NASA-TLX needs a rating for each subscale "
                                 f"({', '.join(TLX_SUBSCALES)})")
            tallies = answers.get("tallies")
            pairs = answers.get("pairs")
            if pairs is not None:
                if not isinstance(pairs, dict):
                    raise StudyError("pairs: the 15 pairwise choices, as an object")
                tallies = tally_from_choices(pairs)
            result = score_tlx(ratings, tallies)
            score, weighted = result.raw, result.weighted
            stored = {"ratings": ratings, "pairs": pairs, "tallies": tallies}
            if pairs is not None:
                # What the participant was shown (only once a form was drawn for them).
                order = session.scalar(select(TlxPairOrder).where(
                    TlxPairOrder.participant_id == participant.id))
                stored["pair_order"] = None if order is None else order.pairs
                stored["pair_seed"] = None if order is None else order.seed
        response = QuestionnaireResponse(participant_id=participant.id, interface=interface,
                                         instrument=instrument, answers=stored, score=score,
                                         weighted_score=weighted)
        session.add(response)
        session.flush()
        self._close_links(session, participant.id, interface, instrument)
        self._audit(session, participant.study_id, account, "questionnaire",
                    f"participant {participant.code}", None,
                    {"id": response.id, "interface": interface, "instrument": instrument,
                     "answers": stored, "score": score, "weighted_score": weighted})
        return self._describe_response(response, participant.code)

    def skip_questionnaire(self, participant_id: int, interface: str, instrument: str,
                           reason: str, *, account: str | None = None) -> dict:
        """Record that a form is not given (with why): it no longer holds up the next
        Start. Refused for a form already answered (its answers count)."""
        def work(session: Session) -> dict:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            _check_form(study, interface, instrument)
            text = check_reason(reason, "say why the form is skipped (it is kept with the "
                                        "run sheet and in the audit trail)")
            who = account_of(account)
            answered = session.scalar(select(QuestionnaireResponse.id).where(
                QuestionnaireResponse.participant_id == participant.id,
                QuestionnaireResponse.interface == interface,
                QuestionnaireResponse.instrument == instrument))
            if answered is not None:
                raise StudyConflict(f"{INSTRUMENT_TITLES[instrument]} for {interface}: "
                                    "answered already; its answers count, nothing to skip")
            skip = QuestionnaireSkip(participant_id=participant.id, interface=interface,
                                     instrument=instrument, reason=text, account=who,
                                     created_at=_now())
            session.add(skip)
            session.flush()
            self._close_links(session, participant.id, interface, instrument)
            self._audit(session, participant.study_id, who, "skip_questionnaire",
                        f"participant {participant.code}", None,
                        {"id": skip.id, "interface": interface, "instrument": instrument,
                         "reason": text})
            return {"id": skip.id, "participant": participant.code, "interface": interface,
                    "instrument": instrument, "reason": text, "account": who,
                    "created_at": _iso(skip.created_at)}
        return self._write(work)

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

    # Where the forms stand ---------------------------------------------------------

    def questionnaire_status(self, participant_id: int) -> list[dict]:
        """The run sheet's questionnaire entries (see questionnaire_entries)."""
        with self.sessions.begin() as session:
            participant = self._participant(session, participant_id)
            return questionnaire_entries(session, participant,
                                         self._study(session, participant.study_id))

    def questionnaires_holding(self, trial_id: int) -> list[dict]:
        """The forms the trial's Start waits for: those due after the block of another
        interface (a trial of the block itself, a redo, is not held up)."""
        with self.sessions.begin() as session:
            trial = self._trial(session, trial_id)
            participant = _get(session, Participant, trial.participant_id)
            entries = questionnaire_entries(session, participant,
                                            self._study(session, participant.study_id))
            return [e for e in entries
                    if e["status"] == "due" and e["interface"] != trial.interface]

    @staticmethod
    def holding_message(trial_number: int, holding: list[dict]) -> str:
        names = ", ".join(_form_name(e) for e in holding)
        return (f"questionnaires: {names} {'is' if len(holding) == 1 else 'are'} due after "
                f"the block; save or skip {'it' if len(holding) == 1 else 'them'} (with a "
                f"reason) before trial {trial_number} starts")

    # NASA-TLX pair order -----------------------------------------------------------

    def _pair_order_row(self, session: Session, participant: Participant) -> TlxPairOrder:
        row = session.scalar(select(TlxPairOrder)
                             .where(TlxPairOrder.participant_id == participant.id))
        if row is None:
            seed = new_seed()
            row = TlxPairOrder(participant_id=participant.id, seed=seed,
                               pairs=[list(pair) for pair in pair_order(seed)],
                               created_at=_now())
            session.add(row)
            session.flush()  # two first loads at once: the second retries and reads this
        return row

    def tlx_pair_order(self, participant_id: int) -> dict:
        """The participant's pair order ({"seed", "pairs": [[left, right], ...]}), drawn
        and kept the first time it is asked for."""
        def work(session: Session) -> dict:
            participant = self._participant(session, participant_id)
            row = self._pair_order_row(session, participant)
            return {"participant": participant.code, "seed": row.seed,
                    "pairs": [list(pair) for pair in row.pairs]}
        return self._write(work)

    def participant_forms(self, participant_id: int) -> dict:
        """The SUS and NASA-TLX forms as this participant is shown them (the TLX pairs in
        their order, see tlx_pair_order)."""
        order = self.tlx_pair_order(participant_id)
        return {"participant": order["participant"],
                **form_spec(check_pair_order(order["pairs"]))}

    # Participant links -------------------------------------------------------------

    def create_questionnaire_link(self, participant_id: int, interface: str,
                                  instrument: str, *, account: str | None = None,
                                  expires_in_s: int = LINK_LIFETIME_S) -> dict:
        """A code that opens this one form on another device and submits it once; an
        earlier open link to the same form is closed. The code is returned here only:
        the database keeps its hash."""
        low, high = LINK_LIFETIME_RANGE_S
        if isinstance(expires_in_s, bool) or not isinstance(expires_in_s, int) or not (
                low <= expires_in_s <= high):
            raise StudyError(f"expires_in_s: {expires_in_s!r} is outside {low}..{high} s")
        code = new_code()
        who = account_of(account)

        def work(session: Session) -> dict:
            participant = self._participant(session, participant_id)
            study = self._study(session, participant.study_id)
            _check_form(study, interface, instrument)
            if participant.consent_at is None:
                raise StudyConflict(f"participant {participant.code}: record consent "
                                    "first")
            if instrument == "tlx":
                self._pair_order_row(session, participant)
            self._close_links(session, participant.id, interface, instrument)
            now = _now()
            link = QuestionnaireLink(token_hash=code_hash(code), participant_id=participant.id,
                                     interface=interface, instrument=instrument,
                                     account=who, created_at=now,
                                     expires_at=now + timedelta(seconds=expires_in_s))
            session.add(link)
            session.flush()
            self._audit(session, participant.study_id, who, "questionnaire_link",
                        f"participant {participant.code}", None,
                        {"id": link.id, "interface": interface, "instrument": instrument,
                         "expires_at": _iso(link.expires_at)})
            return {"id": link.id, "participant": participant.code, "interface": interface,
                    "instrument": instrument, "code": show_code(code),
                    "path": f"/form/#{code}", "expires_at": _iso(link.expires_at)}
        return self._write(work)

    @staticmethod
    def _close_links(session: Session, participant_id: int, interface: str,
                     instrument: str) -> None:
        session.execute(update(QuestionnaireLink).where(
            QuestionnaireLink.participant_id == participant_id,
            QuestionnaireLink.interface == interface,
            QuestionnaireLink.instrument == instrument,
            QuestionnaireLink.closed_at.is_(None)).values(closed_at=_now())
            .execution_options(synchronize_session=False))

    @staticmethod
    def _open_link(session: Session, code: object) -> QuestionnaireLink:
        normal = normalise_code(code)
        link = None if normal is None else session.scalar(
            select(QuestionnaireLink).where(QuestionnaireLink.token_hash == code_hash(normal)))
        if link is None:
            raise LinkRefused(401, "form code: not a valid code; check it, or ask the "
                                   "experimenter for a new one")
        if link.closed_at is not None:
            raise LinkRefused(403, "form code: this form was submitted or closed; ask the "
                                   "experimenter if another form is due")
        if link.expires_at <= _now():
            raise LinkRefused(403, "form code: expired; ask the experimenter for a new one")
        return link

    def questionnaire_link(self, code: object) -> dict:
        """The one form a code opens: the participant's code, interface, instrument, the
        form (TLX pairs in the participant's order) and when the code expires."""
        with self.sessions.begin() as session:
            link = self._open_link(session, code)
            participant = _get(session, Participant, link.participant_id)
            order = session.scalar(select(TlxPairOrder)
                                   .where(TlxPairOrder.participant_id == participant.id))
            spec = form_spec(None if order is None else check_pair_order(order.pairs))
            return {"participant": participant.code, "participant_id": participant.id,
                    "interface": link.interface, "instrument": link.instrument,
                    "form": spec[link.instrument], "expires_at": _iso(link.expires_at)}

    def submit_questionnaire_link(self, code: object, answers: object) -> dict:
        """Save the code's form as the participant gave it, and close the code: used
        once. Bad answers are refused with the code still open, to be corrected."""
        def work(session: Session) -> dict:
            link = self._open_link(session, code)
            # Claimed by a conditional update: of two submits at once, one saves.
            claimed = cast(CursorResult, session.execute(
                update(QuestionnaireLink).where(QuestionnaireLink.id == link.id,
                                                QuestionnaireLink.closed_at.is_(None))
                .values(closed_at=_now()).execution_options(synchronize_session=False)))
            if claimed.rowcount != 1:
                raise LinkRefused(403, "form code: this form was submitted already")
            participant = _get(session, Participant, link.participant_id)
            study = self._study(session, participant.study_id)
            saved = self._save(session, participant, study, link.interface,
                               link.instrument, answers, PARTICIPANT_ACCOUNT)
            return {"interface": saved["interface"], "instrument": saved["instrument"],
                    "saved": True}
        return self._write(work)
