"""Questionnaire answers in the database: a SUS or NASA-TLX form scored and saved
per participant and interface, and read back."""

from __future__ import annotations

from sqlalchemy import select

from server.db.models import (
    QuestionnaireResponse,
)
from server.study.questionnaires import score_sus, score_tlx, tally_from_choices
from server.study.store_base import (
    StoreBase,
    StudyError,
    _iso,
)


class QuestionnaireRecords(StoreBase):
    """The SUS and NASA-TLX forms of each participant."""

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


