"""Questionnaires as the procedure has them: each participant's NASA-TLX pair order
(kept, so it is stable), forms skipped with a reason, and single-use links that open
one form on the participant's own tablet (only a hash of each code is kept).

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-22
"""

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def _participant() -> sa.Column:
    return sa.Column("participant_id", sa.Integer,
                     sa.ForeignKey("participants.id", ondelete="CASCADE"), nullable=False)


def upgrade() -> None:
    op.create_table(
        "tlx_pair_orders",
        sa.Column("id", sa.Integer, primary_key=True),
        _participant(),
        sa.Column("seed", sa.Integer, nullable=False),
        sa.Column("pairs", sa.JSON, nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_tlx_pair_orders_participant_id", "tlx_pair_orders",
                    ["participant_id"], unique=True)
    op.create_table(
        "questionnaire_skips",
        sa.Column("id", sa.Integer, primary_key=True),
        _participant(),
        sa.Column("interface", sa.String(32), nullable=False),
        sa.Column("instrument", sa.String(16), nullable=False),
        sa.Column("reason", sa.Text, nullable=False),
        sa.Column("account", sa.String(64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_questionnaire_skips_participant_id", "questionnaire_skips",
                    ["participant_id"])
    op.create_table(
        "questionnaire_links",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("token_hash", sa.String(64), nullable=False),
        _participant(),
        sa.Column("interface", sa.String(32), nullable=False),
        sa.Column("instrument", sa.String(16), nullable=False),
        sa.Column("account", sa.String(64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("closed_at", sa.DateTime(timezone=True), nullable=True),
    )
    op.create_index("ix_questionnaire_links_token_hash", "questionnaire_links",
                    ["token_hash"], unique=True)
    op.create_index("ix_questionnaire_links_participant_id", "questionnaire_links",
                    ["participant_id"])


def downgrade() -> None:
    op.drop_index("ix_questionnaire_links_participant_id", "questionnaire_links")
    op.drop_index("ix_questionnaire_links_token_hash", "questionnaire_links")
    op.drop_table("questionnaire_links")
    op.drop_index("ix_questionnaire_skips_participant_id", "questionnaire_skips")
    op.drop_table("questionnaire_skips")
    op.drop_index("ix_tlx_pair_orders_participant_id", "tlx_pair_orders")
    op.drop_table("tlx_pair_orders")
