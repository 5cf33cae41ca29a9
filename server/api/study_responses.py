"""Response models of the study routes (study.py, participant_forms.py): studies,
participants, trials and run sheets, the audit trail, the report, imports,
questionnaire forms, answers, skips and participant links, and a trial's telemetry
(streamed, so documented rather than validated).

Every key of the store's dicts is declared, in their order: server/study/store_base.py
(`_describe_study`, `_describe_participant`, `_describe_trial`, `audit`),
study_records.py (`_run_sheet`, `identity`), trial_records.py (`get_trial`,
`running_trial`, `telemetry_array`), trial_runner.py (`prepare_trial`'s setup),
questionnaire_records.py (entries, responses, skips, links, forms), questionnaires.py
(`form_spec`), study_exchange.py (`report`, `_apply_import`) and statistics.py
(`study_report`). Times are in s; timestamps are ISO 8601 strings in UTC."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from server.api.response_types import Number

Timestamp = str | None  # ISO 8601, UTC (null only for a time not recorded)


# Studies ------------------------------------------------------------------------------

class StudyView(BaseModel):
    id: int
    name: str
    interfaces: list[str] = Field(description="in order; the first is A, the second B in "
                                              "the comparison")
    courses: list[str]
    penalty_per_pin_s: Number = Field(description="time added per pin touched, s")
    counterbalancing: str = Field(description="the order scheme: blocked, abba, ... or free")
    notes: str
    timing: str = Field(description="the clock that counts: course or manual")
    created_at: Timestamp = Field(description="ISO 8601, UTC")
    participants: int = Field(description="number of participants")


class StudyList(BaseModel):
    studies: list[StudyView]


# Participants -------------------------------------------------------------------------

class TrialCounts(BaseModel):
    """The participant's trials by state."""

    planned: int
    running: int
    completed: int
    aborted: int
    interrupted: int


class ParticipantView(BaseModel):
    """A pseudonymous participant (no name or contact: see the identity route)."""

    id: int
    study_id: int
    code: str = Field(description="P01, P02, ... unless given")
    number: int = Field(description="drives the counterbalancing")
    age_band: str | None
    handedness: str | None
    hand: str | None = Field(description="the wrist the watch is worn on; null: not said")
    prior_experience: str | None
    consent_at: Timestamp = Field(description="when consent was recorded (ISO 8601, UTC); "
                                              "null: none")
    notes: str
    trials: TrialCounts


class ParticipantList(BaseModel):
    participants: list[ParticipantView] = Field(description="by number")


class Identity(BaseModel):
    participant: str = Field(description="the participant's code")
    name: str
    contact: str


# Trials -------------------------------------------------------------------------------

class OriginalResult(BaseModel):
    """A corrected trial's result before its first correction."""

    travel_time_s: Number | None = Field(description="s")
    pins: int | None


class TrialView(BaseModel):
    """A trial, with what the audit trail keeps of it (corrections, redo reason)."""

    id: int
    participant_id: int
    participant: str = Field(description="the participant's code")
    number: int = Field(description="1-based number on the run sheet (never changes)")
    order_index: int = Field(description="0-based place in the run order")
    interface: str
    course: str
    attempt: int = Field(description="1 for the first attempt, +1 per redo")
    state: str = Field(description="planned, running, completed, aborted or interrupted")
    rig: str | None
    session_id: int | None
    started_at: Timestamp = Field(description="ISO 8601, UTC")
    ended_at: Timestamp = Field(description="ISO 8601, UTC")
    travel_time_s: Number | None = Field(description="the counted clock's time, s")
    pins: int = Field(description="pins touched")
    penalty_s: Number | None = Field(description="pins x the study's penalty, s")
    total_time_s: Number | None = Field(description="travel time + penalty, s")
    counted: bool = Field(description="the attempt the analysis uses (the latest "
                                      "completed one)")
    abort_reason: str
    reorder_reason: str
    notes: str
    source: str = Field(description="console or import")
    course_time_s: Number | None = Field(description="the course's clock (left the start "
                                                     "zone to the goal), s")
    manual_time_s: Number | None = Field(description="Start to Stop, s")
    timing: str | None = Field(description="which clock travel_time_s is: course or manual")
    corrected: bool = Field(description="the result was corrected after the trial ended")
    original: OriginalResult | None = Field(description="the result before the first "
                                                        "correction")
    correction_reason: str
    redo_reason: str


class TrialNow(TrialView):
    """A trial with the server's clock, from which a console runs its timer."""

    server_time: Timestamp = Field(description="the server's time now, ISO 8601, UTC")


class TrialSetup(BaseModel):
    """What the runner set up on the rig for the trial."""

    course: str
    hand: str = Field(description="the wrist recognised for: left or right")
    at_start: str = Field(description="placed (the sim robot was put at the start) or "
                                      "confirmed (a real robot, by the experimenter)")
    estop: bool = Field(description="the e-stop was engaged at the start")
    timing: str = Field(description="the study's timing rule: course or manual")


class TrialStarted(TrialNow):
    setup: TrialSetup


class RunningTrial(BaseModel):
    trial: TrialNow | None = Field(description="the trial running on the rig; null if none")


class QuestionnaireEntry(BaseModel):
    """A form after an interface's block, and where it stands."""

    interface: str
    instrument: str = Field(description="sus or tlx")
    due: bool = Field(description="the block is done, so the form is owed")
    answered: bool
    skipped: bool
    skip_reason: str | None
    status: str = Field(description="later, due, answered or skipped")


class OpenSession(BaseModel):
    id: int
    started_at: Timestamp = Field(description="ISO 8601, UTC")


class RunSheet(BaseModel):
    """The participant's trials in run order, the forms due after each block and the
    open session."""

    participant: ParticipantView
    study: StudyView
    trials: list[TrialView] = Field(description="in run order")
    questionnaires: list[QuestionnaireEntry]
    session: OpenSession | None = Field(description="the participant's open session")
    server_time: Timestamp = Field(description="the server's time now, ISO 8601, UTC")


class QuestionnaireStatus(BaseModel):
    questionnaires: list[QuestionnaireEntry]


# The audit trail ----------------------------------------------------------------------

class AuditEntryView(BaseModel):
    id: int
    at: Timestamp = Field(description="ISO 8601, UTC")
    account: str = Field(description="who: an account, admin (the admin token), "
                                     "participant, server or course")
    action: str
    target: str = Field(description='e.g. "study 1", "participant P01 trial 3"')
    # Open-ended: each action keeps the fields it changed.
    before: dict[str, Any] | None = Field(description="the changed fields before")
    after: dict[str, Any] | None = Field(description="the changed fields after")


class AuditTrail(BaseModel):
    entries: list[AuditEntryView] = Field(description="oldest first")


# The report (server/study/statistics.py) ----------------------------------------------

class Comparison(BaseModel):
    a: str = Field(description="interface A (the first)")
    b: str = Field(description="interface B (the second)")


class TableCell(BaseModel):
    travel_time_s: Number | None = Field(description="s")
    pins: int | None
    total_time_s: Number | None = Field(description="s")


class TableRow(BaseModel):
    participant: str
    interfaces: dict[str, TableCell] = Field(description="by interface")


class MeanCell(BaseModel):
    travel_time_s: Number | None = Field(description="mean, s")
    pins: Number | None = Field(description="mean")
    total_time_s: Number | None = Field(description="mean, s")


class ResultTable(BaseModel):
    rows: list[TableRow] = Field(description="in participant order")
    mean: dict[str, MeanCell] = Field(description="by interface")


class InterfaceFigures(BaseModel):
    n: int
    mean_travel_s: Number | None = Field(description="s")
    mean_pins: Number | None
    mean_total_s: Number | None = Field(description="s")
    sd_total_s: Number | None = Field(description="s")
    median_total_s: Number | None = Field(description="s")


class PairedT(BaseModel):
    t: Number | None
    p: Number | None
    df: int | None


class Wilcoxon(BaseModel):
    statistic: Number | None
    p: Number | None


class CourseReport(BaseModel):
    """One course: the table, each interface's figures, and A against B (paired by
    participant, total times)."""

    table: ResultTable
    interfaces: dict[str, InterfaceFigures] = Field(description="by interface")
    n_pairs: int = Field(description="participants with both A and B on the course")
    pairs: list[str] = Field(description="their codes")
    paired_mean_total_s: dict[str, Number | None] = Field(description="A's and B's mean "
                                                                      "over the pairs, s")
    mean_difference_s: Number | None = Field(description="mean of A - B, s")
    reduction: Number | None = Field(description="1 - mean A / mean B")
    share_faster: dict[str, Number | None] = Field(description="share of pairs each was "
                                                               "faster in, 0..1")
    faster_count: dict[str, int]
    ci95: list[Number] | None = Field(description="95 % confidence interval of A - B, s")
    paired_t: PairedT
    wilcoxon: Wilcoxon
    cohen_dz: Number | None
    rank_biserial: Number | None
    note: str | None = Field(description="why a figure is missing")


class OverallFigures(BaseModel):
    n_pairs: int
    share_faster: dict[str, Number | None] = Field(description="0..1")
    faster_count: dict[str, int]


class ScoreFigures(BaseModel):
    n: int
    mean: Number | None
    sd: Number | None
    median: Number | None
    scores: dict[str, Number] = Field(description="by participant code")


class PairedScores(BaseModel):
    n_pairs: int
    mean_difference: Number | None = Field(description="mean of A - B")
    t: Number | None
    t_p: Number | None
    df: int | None
    wilcoxon_statistic: Number | None
    wilcoxon_p: Number | None
    note: str | None


class InstrumentReport(BaseModel):
    interfaces: dict[str, ScoreFigures] = Field(description="by interface")
    paired: PairedScores


class StudyReport(BaseModel):
    study: str = Field(description="the study's name")
    timing: str = Field(description="the clock the travel times are: course or manual")
    interfaces: list[str]
    course_names: list[str]
    comparison: Comparison | None = Field(description="null with one interface")
    courses: dict[str, CourseReport] = Field(description="by course")
    overall: OverallFigures
    questionnaires: dict[str, InstrumentReport] = Field(description="sus, tlx_raw and "
                                                                    "tlx_weighted")


class ImportResult(BaseModel):
    study: StudyView
    added: int = Field(description="trials added or filled in")
    skipped: int = Field(description="trials already there")
    participants_created: int


# Questionnaires -----------------------------------------------------------------------

class Anchors(BaseModel):
    min: str
    max: str


class SusForm(BaseModel):
    items: list[str] = Field(description="the 10 statements")
    min: int = Field(description="the lowest answer")
    max: int = Field(description="the highest answer")
    anchors: Anchors


class TlxSubscale(BaseModel):
    key: str
    label: str
    description: str = Field(description="the question")
    low: str = Field(description="the low end's label")
    high: str = Field(description="the high end's label")


class TlxPair(BaseModel):
    key: str = Field(description="the key the answers give the choice under")
    first: str
    second: str


class TlxForm(BaseModel):
    subscales: list[TlxSubscale]
    min: int
    max: int
    step: int
    pairs: list[TlxPair] = Field(description="the 15 pairwise comparisons")


class ShownTlxPair(BaseModel):
    position: int = Field(description="1-based place in the participant's order")
    key: str = Field(description="the key the answers give the choice under")
    first: str = Field(description="the subscale shown first (left)")
    second: str


class ShownTlxForm(BaseModel):
    """NASA-TLX as a participant is shown it: pairs in their order and sides."""

    subscales: list[TlxSubscale]
    min: int
    max: int
    step: int
    default: None = Field(description="ratings have no default: each slider is unset "
                                      "until moved")
    pairs: list[ShownTlxPair]


class QuestionnaireForms(BaseModel):
    sus: SusForm
    tlx: TlxForm


class ParticipantForms(BaseModel):
    participant: str = Field(description="the participant's code")
    sus: SusForm
    tlx: ShownTlxForm


class QuestionnaireAnswer(BaseModel):
    """A saved, scored form."""

    id: int
    participant: str = Field(description="the participant's code")
    interface: str
    instrument: str = Field(description="sus or tlx")
    created_at: Timestamp = Field(description="ISO 8601, UTC")
    # Open-ended: the answers as given (SUS items; TLX ratings, pairs or tallies, and
    # the pair order shown).
    answers: dict[str, Any]
    score: Number = Field(description="SUS 0..100, or raw TLX 0..100")
    weighted_score: Number | None = Field(description="weighted TLX 0..100")


class QuestionnaireAnswers(BaseModel):
    responses: list[QuestionnaireAnswer]


class QuestionnaireSkipView(BaseModel):
    id: int
    participant: str = Field(description="the participant's code")
    interface: str
    instrument: str
    reason: str
    account: str
    created_at: Timestamp = Field(description="ISO 8601, UTC")


class FormLink(BaseModel):
    """A participant link: shown here only."""

    id: int
    participant: str = Field(description="the participant's code")
    interface: str
    instrument: str
    code: str = Field(description="the code, as read out (ABCD-EFGH-JKMN)")
    path: str = Field(description="the page's path with the code")
    expires_at: Timestamp = Field(description="ISO 8601, UTC")


class LinkedForm(BaseModel):
    """The one form a participant link opens."""

    participant: str = Field(description="the participant's code")
    participant_id: int
    interface: str
    instrument: str = Field(description="sus or tlx: which form `form` is")
    form: SusForm | ShownTlxForm
    expires_at: Timestamp = Field(description="ISO 8601, UTC")


class FormSubmitted(BaseModel):
    interface: str
    instrument: str
    saved: bool


# Telemetry (streamed) -----------------------------------------------------------------

class TrialTelemetry(BaseModel):
    """A trial's telemetry at the control rate, as columns, and its events."""

    trial_id: int
    columns: list[str] = Field(description=(
        "t (s since the trial started), mode (0 autonomous, 1 teleoperated), v (m/s), "
        "omega (rad/s), x, y (m), theta (rad), roll, pitch (wrist, rad)"))
    rows: int = Field(description="samples per column")
    data: dict[str, list[Number | None]] = Field(description=(
        "each column's samples, rounded to 5 decimals (null: not a finite number)"))
    # Open-ended: gesture events and the course's events, each with its own fields.
    events: list[dict[str, Any]] = Field(description=(
        'what happened during the trial, each with "t" (s since the start)'))
