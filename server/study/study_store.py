"""The usability study in the database, one object over its sections: studies,
participants and run sheets (study_records), trials and their telemetry
(trial_records), questionnaires (questionnaire_records), and the report and CSV
exchange (study_exchange), on the shared base (store_base). Synchronous; the API calls
it in a worker thread.
"""

from __future__ import annotations

from server.study.questionnaire_records import QuestionnaireRecords
from server.study.store_base import (
    DEFAULT_TIMING,
    ENDED_STATES,
    HANDS,
    TIMING_RULES,
    TRIAL_STATES,
    StudyConflict,
    StudyError,
    StudyNotFound,
    check_conditions,
    check_penalty,
)
from server.study.study_exchange import StudyExchange
from server.study.study_records import StudyRecords
from server.study.trial_records import TrialRecords

__all__ = ["DEFAULT_TIMING", "ENDED_STATES", "HANDS", "TIMING_RULES", "TRIAL_STATES",
           "StudyConflict", "StudyError", "StudyNotFound", "StudyStore", "check_conditions",
           "check_penalty"]


class StudyStore(StudyRecords, TrialRecords, QuestionnaireRecords, StudyExchange):
    """Every study record, through one object: `WristPilot.study`."""
