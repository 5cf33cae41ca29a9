"""SQLAlchemy models: paired watch devices, the log of recognised gestures, gesture
recordings with their epochs and template sets, and the usability study (studies,
participants and their identities, sessions, trials, questionnaire responses, trial
telemetry and the audit trail of changes to study data)."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    text,
)
from sqlalchemy.engine import Dialect
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator

GESTURE_NAME_MAX = 32


def utcnow() -> datetime:
    return datetime.now(UTC)


class UtcDateTime(TypeDecorator):
    """A timezone-aware UTC datetime on every backend: SQLite keeps no offset, so what
    comes back from it is marked UTC (it was stored as UTC)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is not None and value.tzinfo is None:
            raise ValueError("naive datetime: store UTC times with a timezone")
        return value

    def process_result_value(self, value: datetime | None,
                             dialect: Dialect) -> datetime | None:
        if value is not None and value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    pass


class Device(Base):
    """A paired watch. Only a hash of its token is kept."""

    __tablename__ = "devices"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    rig: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    last_seen_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    description: Mapped[str] = mapped_column(String(200), default="")
    revoked: Mapped[bool] = mapped_column(default=False)
    # What the watch said it is in its last hello, and the address it connected from.
    device: Mapped[str | None] = mapped_column(String(200))
    last_address: Mapped[str | None] = mapped_column(String(64))


class GestureLog(Base):
    """Every recognised gesture, acted upon or not."""

    __tablename__ = "gesture_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow, index=True)
    rig: Mapped[str] = mapped_column(String(64))
    device_id: Mapped[int | None] = mapped_column(ForeignKey("devices.id"))
    gesture: Mapped[str] = mapped_column(String(GESTURE_NAME_MAX))
    score: Mapped[float] = mapped_column(Float)
    action: Mapped[str] = mapped_column(String(32))
    mode_after: Mapped[str] = mapped_column(String(16))
    refused: Mapped[str | None] = mapped_column(String(32))


class Recording(Base):
    """A prompted recording of gestures: the raw stream, the prompts and its epochs.

    samples: little-endian float64 rows (t_ms, ax, ay, az, gx, gy, gz) as received from
    the watch; prompts: [[gesture, t_ms], ...] on the watch's clock. participant is a
    participant code, or None for the shared set.
    """

    __tablename__ = "recordings"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    rig: Mapped[str] = mapped_column(String(64))
    participant: Mapped[str | None] = mapped_column(String(64), index=True)
    hand: Mapped[str] = mapped_column(String(8), default="right")
    gestures: Mapped[list] = mapped_column(JSON)
    repetitions: Mapped[int] = mapped_column(Integer)
    period_s: Mapped[float] = mapped_column(Float)
    status: Mapped[str] = mapped_column(String(16))  # recording, complete, aborted, imported
    samples: Mapped[bytes] = mapped_column(LargeBinary, default=b"")
    prompts: Mapped[list] = mapped_column(JSON, default=list)
    epochs: Mapped[list[Epoch]] = relationship(back_populates="recording",
                                               cascade="all, delete-orphan",
                                               order_by="Epoch.index")


class Epoch(Base):
    """One repetition in a recording: proposed automatically, then accepted, rejected
    or adjusted by the experimenter."""

    __tablename__ = "epochs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    recording_id: Mapped[int] = mapped_column(ForeignKey("recordings.id", ondelete="CASCADE"),
                                              index=True)
    index: Mapped[int] = mapped_column(Integer)
    gesture: Mapped[str] = mapped_column(String(GESTURE_NAME_MAX))
    start_ms: Mapped[float] = mapped_column(Float)
    end_ms: Mapped[float] = mapped_column(Float)
    status: Mapped[str] = mapped_column(String(16))  # proposed, accepted, rejected
    found: Mapped[bool] = mapped_column(default=True)
    recording: Mapped[Recording] = relationship(back_populates="epochs")


class TemplateSet(Base):
    """Gesture templates built from accepted epochs, bound to a participant (None: the
    shared set). At most one set per participant and hand is active; a rig uses the
    active participant's set, else the shared one, else the synthetic starters."""

    __tablename__ = "template_sets"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    participant: Mapped[str | None] = mapped_column(String(64), index=True)
    hand: Mapped[str] = mapped_column(String(8))
    method: Mapped[str] = mapped_column(String(16))
    active: Mapped[bool] = mapped_column(default=False)
    recordings: Mapped[list] = mapped_column(JSON)  # the recording ids it was built from
    templates: Mapped[list] = mapped_column(JSON)  # Template.to_json() of each gesture
    report: Mapped[dict] = mapped_column(JSON)


class Study(Base):
    """A within-subject study: every participant drives every course with every
    interface. interfaces and courses are ordered lists; the first interface is "A" in
    the comparison (reduction = 1 - mean A / mean B)."""

    __tablename__ = "studies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    interfaces: Mapped[list] = mapped_column(JSON)
    courses: Mapped[list] = mapped_column(JSON)
    penalty_per_pin_s: Mapped[float] = mapped_column(Float, default=5.0)
    counterbalancing: Mapped[str] = mapped_column(String(32), default="blocked")
    notes: Mapped[str] = mapped_column(Text, default="")
    # Which clock a trial's travel time is: "course" (left the start zone to the goal, by
    # the simulated course) or "manual" (Start to Stop); None is "course".
    timing: Mapped[str | None] = mapped_column(String(16))


class Participant(Base):
    """A pseudonymous participant (P01, P02, ...). Nothing identifying lives here: see
    ParticipantIdentity."""

    __tablename__ = "participants"
    __table_args__ = (UniqueConstraint("study_id", "code"),
                      UniqueConstraint("study_id", "number"))

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"),
                                          index=True)
    code: Mapped[str] = mapped_column(String(32))
    number: Mapped[int] = mapped_column(Integer)  # drives counterbalancing
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    age_band: Mapped[str | None] = mapped_column(String(16))
    handedness: Mapped[str | None] = mapped_column(String(16))
    prior_experience: Mapped[str | None] = mapped_column(String(200))
    consent_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    notes: Mapped[str] = mapped_column(Text, default="")
    hand: Mapped[str | None] = mapped_column(String(8))  # the wrist of the watch: left, right


class ParticipantIdentity(Base):
    """Identifying details, kept in their own table so that results and exports never
    carry them unless asked for."""

    __tablename__ = "participant_identities"

    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), primary_key=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    contact: Mapped[str] = mapped_column(String(200), default="")


class StudySession(Base):
    """A sitting of one participant; a session interrupted by a crash is resumed."""

    __tablename__ = "study_sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    started_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    ended_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    notes: Mapped[str] = mapped_column(Text, default="")


class Trial(Base):
    """One drive of one course with one interface. A trial is never overwritten: an
    aborted, interrupted or redone trial stays, marked, and a new attempt is added.
    counted marks the attempt the analysis uses (the latest completed one)."""

    __tablename__ = "trials"
    __table_args__ = (
        UniqueConstraint("participant_id", "number"),
        # One running trial per rig, kept by the database itself: two Starts at the same
        # moment both pass the store's check, and the second must fail, not run too.
        Index("uq_trials_running_rig", "rig", unique=True,
              sqlite_where=text("state = 'running'"),
              postgresql_where=text("state = 'running'")),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    session_id: Mapped[int | None] = mapped_column(ForeignKey("study_sessions.id"))
    number: Mapped[int] = mapped_column(Integer)  # 1-based, unique per participant
    order_index: Mapped[int] = mapped_column(Integer)  # position on the run sheet
    interface: Mapped[str] = mapped_column(String(32))
    course: Mapped[str] = mapped_column(String(32))
    attempt: Mapped[int] = mapped_column(Integer, default=1)
    state: Mapped[str] = mapped_column(String(16), default="planned")
    rig: Mapped[str | None] = mapped_column(String(64))
    started_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    ended_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    travel_time_s: Mapped[float | None] = mapped_column(Float)
    pins: Mapped[int] = mapped_column(Integer, default=0)
    penalty_s: Mapped[float | None] = mapped_column(Float)
    total_time_s: Mapped[float | None] = mapped_column(Float)
    counted: Mapped[bool] = mapped_column(default=False)
    abort_reason: Mapped[str] = mapped_column(Text, default="")
    reorder_reason: Mapped[str] = mapped_column(Text, default="")
    notes: Mapped[str] = mapped_column(Text, default="")
    source: Mapped[str] = mapped_column(String(16), default="console")  # console, import
    # Both clocks of a run; travel_time_s is the one `timing` (the study's rule when the
    # trial ended) counts. None: not measured (an import, a robot without a course).
    course_time_s: Mapped[float | None] = mapped_column(Float)
    manual_time_s: Mapped[float | None] = mapped_column(Float)
    timing: Mapped[str | None] = mapped_column(String(16))


class QuestionnaireResponse(Base):
    """A SUS or NASA-TLX form answered after an interface block. Answers are kept as
    given; the scores are computed on save. A form answered again is a new row; the
    latest one counts."""

    __tablename__ = "questionnaire_responses"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    interface: Mapped[str] = mapped_column(String(32))
    instrument: Mapped[str] = mapped_column(String(16))  # sus, tlx
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    answers: Mapped[dict] = mapped_column(JSON)
    score: Mapped[float] = mapped_column(Float)  # SUS 0..100, raw TLX 0..100
    weighted_score: Mapped[float | None] = mapped_column(Float)  # weighted TLX


class AuditEntry(Base):
    """One change to a study's data, appended as it is made and never changed: who
    (the signed-in account, "admin" for the admin token), what (action, and the target
    as "trial 12" or "participant P01"), and the values before and after. The database
    itself refuses to update or delete an entry (triggers: migration 0008)."""

    __tablename__ = "audit_entries"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"),
                                          index=True)
    at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    account: Mapped[str] = mapped_column(String(64))
    action: Mapped[str] = mapped_column(String(32))
    target: Mapped[str] = mapped_column(String(64))
    before: Mapped[dict | None] = mapped_column(JSON)
    after: Mapped[dict | None] = mapped_column(JSON)


class TelemetryChunk(Base):
    """About a second of a trial's telemetry at the control rate, appended as it is
    recorded so that a crash loses at most the last second. data: see
    server.study.telemetry for the packed layout; events: gesture events in the chunk."""

    __tablename__ = "telemetry_chunks"
    __table_args__ = (UniqueConstraint("trial_id", "index"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"),
                                          index=True)
    index: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    events: Mapped[list] = mapped_column(JSON, default=list)


class User(Base):
    """An experimenter account for the console. Only an argon2id hash of the password
    is kept."""

    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    disabled: Mapped[bool] = mapped_column(default=False)


class ConsoleSession(Base):
    """A signed-in console: the cookie carries a random token of which only the SHA-256
    is kept; csrf_token must come back in a header with every state-changing request."""

    __tablename__ = "console_sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"),
                                         index=True)
    csrf_token: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(UtcDateTime)


class TlxPairOrder(Base):
    """The order in which a participant is shown NASA-TLX's 15 pairwise comparisons,
    and which subscale of each pair is on the left: drawn once from `seed` (server/
    study/tlx_order.py) and kept, so that a reloaded form shows the same order and
    every form of the participant the same one. pairs: [[left, right], ...] as shown."""

    __tablename__ = "tlx_pair_orders"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), unique=True, index=True)
    seed: Mapped[int] = mapped_column(Integer)
    pairs: Mapped[list] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class QuestionnaireSkip(Base):
    """A SUS or NASA-TLX form the experimenter decided not to give after a block, with
    why and who: it releases the run sheet's gate as an answer would. A form answered
    later counts as answered."""

    __tablename__ = "questionnaire_skips"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    interface: Mapped[str] = mapped_column(String(32))
    instrument: Mapped[str] = mapped_column(String(16))  # sus, tlx
    reason: Mapped[str] = mapped_column(Text)
    account: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class QuestionnaireLink(Base):
    """A participant's way to one form on a tablet of their own: a random code, of which
    only the SHA-256 is kept, that reads that one form and submits it once. Closed
    (closed_at) when submitted, when the form is saved or skipped from the console, or
    when a newer link to the same form is made; void after expires_at."""

    __tablename__ = "questionnaire_links"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    participant_id: Mapped[int] = mapped_column(
        ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    interface: Mapped[str] = mapped_column(String(32))
    instrument: Mapped[str] = mapped_column(String(16))
    account: Mapped[str] = mapped_column(String(64))  # who made it
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(UtcDateTime)
    closed_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
