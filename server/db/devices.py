"""Paired watches in the database: a device row per pairing (only the SHA-256 of its
token is kept), looked up at every connection, listed and revoked from the console;
and the gesture log, one row per recognised gesture. Synchronous: callers run these
in a worker thread so the event loop never waits on a disk."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from server.db.models import Device, GestureLog
from server.db.pairing import new_token, token_hash

DEVICE_TEXT_MAX = 200  # the column's width, and the watch protocol's cap on the hello's text
ADDRESS_MAX = 64  # an IPv6 address with a zone fits


def _check_text(name: str, value: str | None, limit: int) -> None:
    if value is None:
        return
    if not isinstance(value, str):
        raise ValueError(f"{name}: must be text, not {type(value).__name__}")
    if len(value) > limit:
        raise ValueError(f"{name}: at most {limit} characters, not {len(value)}")


class DeviceStore:
    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self.sessions = sessions

    def create(self, rig: str, description: str) -> str:
        """A new device for the rig; its token (shown once, never stored)."""
        token = new_token()
        with self.sessions.begin() as session:
            session.add(Device(token_hash=token_hash(token), rig=rig, description=description))
        return token

    def find(self, token: str, device: str | None = None,
             address: str | None = None) -> tuple[int, str] | None:
        """(device id, rig) for a valid, unrevoked token; marks the device seen, and keeps
        what the watch says it is (its hello's `device` text) and the address it connects
        from, when given (None leaves the stored one)."""
        _check_text("device", device, DEVICE_TEXT_MAX)
        _check_text("address", address, ADDRESS_MAX)
        with self.sessions.begin() as session:
            row = session.scalar(select(Device).where(Device.token_hash == token_hash(token),
                                                      Device.revoked.is_(False)))
            if row is None:
                return None
            row.last_seen_at = datetime.now(UTC)
            if device is not None:
                row.device = device
            if address is not None:
                row.last_address = address
            return row.id, row.rig

    def all(self) -> list[dict]:
        with self.sessions.begin() as session:
            rows = session.scalars(select(Device).order_by(Device.id)).all()
            return [{"id": d.id, "rig": d.rig, "description": d.description,
                     "created_at": d.created_at.isoformat(),
                     "last_seen_at": d.last_seen_at.isoformat() if d.last_seen_at else None,
                     "revoked": d.revoked, "device": d.device,
                     "last_address": d.last_address}
                    for d in rows]

    def revoke(self, device_id: int) -> str | None:
        """Revoke a device; its rig, or None if there is no such device."""
        with self.sessions.begin() as session:
            device = session.get(Device, device_id)
            if device is None:
                return None
            device.revoked = True
            return device.rig

    def log_gesture(self, rig: str, device_id: int | None, gesture: str, score: float,
                    action: str, mode_after: str, refused: str | None) -> None:
        with self.sessions.begin() as session:
            session.add(GestureLog(rig=rig, device_id=device_id, gesture=gesture, score=score,
                                   action=action, mode_after=mode_after, refused=refused))

    def recent_gestures(self, rig: str, limit: int) -> list[dict]:
        with self.sessions.begin() as session:
            rows = session.scalars(select(GestureLog).where(GestureLog.rig == rig)
                                   .order_by(GestureLog.id.desc()).limit(limit)).all()
            return [{"at": row.at.isoformat(), "gesture": row.gesture, "score": row.score,
                     "action": row.action, "mode": row.mode_after, "refused": row.refused}
                    for row in rows]
