"""SQLAlchemy models: paired watch devices, the log of recognised gestures, and gesture
recordings with their epochs."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Integer, LargeBinary, String
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    pass


class Device(Base):
    """A paired watch. Only a hash of its token is kept."""

    __tablename__ = "devices"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    rig: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    last_seen_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    description: Mapped[str] = mapped_column(String(200), default="")
    revoked: Mapped[bool] = mapped_column(default=False)


class GestureLog(Base):
    """Every recognised gesture, acted upon or not."""

    __tablename__ = "gesture_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow, index=True)
    rig: Mapped[str] = mapped_column(String(64))
    device_id: Mapped[int | None] = mapped_column(ForeignKey("devices.id"))
    gesture: Mapped[str] = mapped_column(String(32))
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
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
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
    gesture: Mapped[str] = mapped_column(String(32))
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
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    participant: Mapped[str | None] = mapped_column(String(64), index=True)
    hand: Mapped[str] = mapped_column(String(8))
    method: Mapped[str] = mapped_column(String(16))
    active: Mapped[bool] = mapped_column(default=False)
    recordings: Mapped[list] = mapped_column(JSON)  # the recording ids it was built from
    templates: Mapped[list] = mapped_column(JSON)  # Template.to_json() of each gesture
    report: Mapped[dict] = mapped_column(JSON)
