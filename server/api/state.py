"""What the running server holds: configuration, database, rigs and their pairing codes.

Device-token lookups and the gesture log go to the database in a worker thread, so the
event loop that runs the rigs never waits on a disk.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field
from datetime import UTC, datetime

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from server.api.pairing import PairingCodes, new_token, token_hash
from server.config import ServerConfig
from server.control.rig import GestureRecord, Rig
from server.study.models import Device, GestureLog
from server.study.recordings import RecordingStore
from server.study.template_sets import TemplateSetStore


@dataclass
class AppState:
    config: ServerConfig
    sessions: sessionmaker[Session]
    rigs: dict[str, Rig] = field(default_factory=dict)
    pairing: dict[str, PairingCodes] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.recordings = RecordingStore(self.sessions)
        self.template_sets = TemplateSetStore(self.sessions)

    async def load_templates(self, rig: Rig, hand: str) -> None:
        """Give the rig the templates it should use for this hand: the rig participant's
        active set, else the shared active set, else the synthetic starters."""
        found = await asyncio.to_thread(self.template_sets.active_templates,
                                        rig.participant, hand)
        if found is None:
            rig.use_templates(hand, None, "starters")
        else:
            rig.use_templates(hand, found[0], found[1])

    # Devices ------------------------------------------------------------------------

    def _create_device(self, rig: str, description: str) -> str:
        token = new_token()
        with self.sessions.begin() as session:
            session.add(Device(token_hash=token_hash(token), rig=rig, description=description))
        return token

    async def create_device(self, rig: str, description: str) -> str:
        return await asyncio.to_thread(self._create_device, rig, description)

    def _find_device(self, token: str) -> tuple[int, str] | None:
        with self.sessions.begin() as session:
            device = session.scalar(select(Device).where(Device.token_hash == token_hash(token),
                                                         Device.revoked.is_(False)))
            if device is None:
                return None
            device.last_seen_at = datetime.now(UTC)
            return device.id, device.rig

    async def find_device(self, token: str) -> tuple[int, str] | None:
        """(device id, rig) for a valid device token."""
        return await asyncio.to_thread(self._find_device, token)

    # Gesture log --------------------------------------------------------------------

    def _log_gesture(self, record: GestureRecord) -> None:
        with self.sessions.begin() as session:
            session.add(GestureLog(rig=record.rig, device_id=record.device_id,
                                   gesture=record.gesture, score=record.score,
                                   action=record.action, mode_after=record.mode,
                                   refused=record.refused))

    async def log_gesture(self, record: GestureRecord) -> None:
        await asyncio.to_thread(self._log_gesture, record)

    def _recent_gestures(self, rig: str, limit: int) -> list[dict]:
        with self.sessions.begin() as session:
            rows = session.scalars(select(GestureLog).where(GestureLog.rig == rig)
                                   .order_by(GestureLog.id.desc()).limit(limit)).all()
            return [{"at": row.at.isoformat(), "gesture": row.gesture, "score": row.score,
                     "action": row.action, "mode": row.mode_after, "refused": row.refused}
                    for row in rows]

    async def recent_gestures(self, rig: str, limit: int = 50) -> list[dict]:
        return await asyncio.to_thread(self._recent_gestures, rig, limit)
