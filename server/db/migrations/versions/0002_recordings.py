"""Gesture recordings and their epochs.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "recordings",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("rig", sa.String(64), nullable=False),
        sa.Column("participant", sa.String(64)),
        sa.Column("hand", sa.String(8), nullable=False),
        sa.Column("gestures", sa.JSON, nullable=False),
        sa.Column("repetitions", sa.Integer, nullable=False),
        sa.Column("period_s", sa.Float, nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("samples", sa.LargeBinary, nullable=False),
        sa.Column("prompts", sa.JSON, nullable=False),
    )
    op.create_index("ix_recordings_participant", "recordings", ["participant"])
    op.create_table(
        "epochs",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("recording_id", sa.Integer,
                  sa.ForeignKey("recordings.id", ondelete="CASCADE"), nullable=False),
        sa.Column("index", sa.Integer, nullable=False),
        sa.Column("gesture", sa.String(32), nullable=False),
        sa.Column("start_ms", sa.Float, nullable=False),
        sa.Column("end_ms", sa.Float, nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("found", sa.Boolean, nullable=False),
    )
    op.create_index("ix_epochs_recording_id", "epochs", ["recording_id"])


def downgrade() -> None:
    op.drop_index("ix_epochs_recording_id", "epochs")
    op.drop_table("epochs")
    op.drop_index("ix_recordings_participant", "recordings")
    op.drop_table("recordings")
