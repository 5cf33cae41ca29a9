"""Paired devices and the gesture log.

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "devices",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("token_hash", sa.String(64), nullable=False),
        sa.Column("rig", sa.String(64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_seen_at", sa.DateTime(timezone=True)),
        sa.Column("description", sa.String(200), nullable=False),
        sa.Column("revoked", sa.Boolean, nullable=False),
    )
    op.create_index("ix_devices_token_hash", "devices", ["token_hash"], unique=True)
    op.create_table(
        "gesture_log",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("rig", sa.String(64), nullable=False),
        sa.Column("device_id", sa.Integer, sa.ForeignKey("devices.id")),
        sa.Column("gesture", sa.String(32), nullable=False),
        sa.Column("score", sa.Float, nullable=False),
        sa.Column("action", sa.String(32), nullable=False),
        sa.Column("mode_after", sa.String(16), nullable=False),
        sa.Column("refused", sa.String(32)),
    )
    op.create_index("ix_gesture_log_at", "gesture_log", ["at"])


def downgrade() -> None:
    op.drop_index("ix_gesture_log_at", "gesture_log")
    op.drop_table("gesture_log")
    op.drop_index("ix_devices_token_hash", "devices")
    op.drop_table("devices")
