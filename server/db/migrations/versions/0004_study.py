"""The usability study: studies, participants (identities apart), sessions, trials,
questionnaire responses and trial telemetry.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("name", sa.String(100), nullable=False, unique=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("interfaces", sa.JSON, nullable=False),
        sa.Column("courses", sa.JSON, nullable=False),
        sa.Column("penalty_per_pin_s", sa.Float, nullable=False),
        sa.Column("counterbalancing", sa.String(32), nullable=False),
        sa.Column("notes", sa.Text, nullable=False),
    )
    op.create_table(
        "participants",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("study_id", sa.Integer,
                  sa.ForeignKey("studies.id", ondelete="CASCADE"), nullable=False),
        sa.Column("code", sa.String(32), nullable=False),
        sa.Column("number", sa.Integer, nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("age_band", sa.String(16)),
        sa.Column("handedness", sa.String(16)),
        sa.Column("prior_experience", sa.String(200)),
        sa.Column("consent_at", sa.DateTime(timezone=True)),
        sa.Column("notes", sa.Text, nullable=False),
        sa.UniqueConstraint("study_id", "code", name="uq_participants_study_code"),
        sa.UniqueConstraint("study_id", "number", name="uq_participants_study_number"),
    )
    op.create_index("ix_participants_study_id", "participants", ["study_id"])
    op.create_table(
        "participant_identities",
        sa.Column("participant_id", sa.Integer,
                  sa.ForeignKey("participants.id", ondelete="CASCADE"), primary_key=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("contact", sa.String(200), nullable=False),
    )
    op.create_table(
        "study_sessions",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("participant_id", sa.Integer,
                  sa.ForeignKey("participants.id", ondelete="CASCADE"), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("ended_at", sa.DateTime(timezone=True)),
        sa.Column("notes", sa.Text, nullable=False),
    )
    op.create_index("ix_study_sessions_participant_id", "study_sessions", ["participant_id"])
    op.create_table(
        "trials",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("participant_id", sa.Integer,
                  sa.ForeignKey("participants.id", ondelete="CASCADE"), nullable=False),
        sa.Column("session_id", sa.Integer, sa.ForeignKey("study_sessions.id")),
        sa.Column("number", sa.Integer, nullable=False),
        sa.Column("order_index", sa.Integer, nullable=False),
        sa.Column("interface", sa.String(32), nullable=False),
        sa.Column("course", sa.String(32), nullable=False),
        sa.Column("attempt", sa.Integer, nullable=False),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("rig", sa.String(64)),
        sa.Column("started_at", sa.DateTime(timezone=True)),
        sa.Column("ended_at", sa.DateTime(timezone=True)),
        sa.Column("travel_time_s", sa.Float),
        sa.Column("pins", sa.Integer, nullable=False),
        sa.Column("penalty_s", sa.Float),
        sa.Column("total_time_s", sa.Float),
        sa.Column("counted", sa.Boolean, nullable=False),
        sa.Column("abort_reason", sa.Text, nullable=False),
        sa.Column("reorder_reason", sa.Text, nullable=False),
        sa.Column("notes", sa.Text, nullable=False),
        sa.Column("source", sa.String(16), nullable=False),
        sa.UniqueConstraint("participant_id", "number", name="uq_trials_participant_number"),
    )
    op.create_index("ix_trials_participant_id", "trials", ["participant_id"])
    op.create_table(
        "questionnaire_responses",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("participant_id", sa.Integer,
                  sa.ForeignKey("participants.id", ondelete="CASCADE"), nullable=False),
        sa.Column("interface", sa.String(32), nullable=False),
        sa.Column("instrument", sa.String(16), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("answers", sa.JSON, nullable=False),
        sa.Column("score", sa.Float, nullable=False),
        sa.Column("weighted_score", sa.Float),
    )
    op.create_index("ix_questionnaire_responses_participant_id", "questionnaire_responses",
                    ["participant_id"])
    op.create_table(
        "telemetry_chunks",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("trial_id", sa.Integer,
                  sa.ForeignKey("trials.id", ondelete="CASCADE"), nullable=False),
        sa.Column("index", sa.Integer, nullable=False),
        sa.Column("data", sa.LargeBinary, nullable=False),
        sa.Column("events", sa.JSON, nullable=False),
        sa.UniqueConstraint("trial_id", "index", name="uq_telemetry_chunks_trial_index"),
    )
    op.create_index("ix_telemetry_chunks_trial_id", "telemetry_chunks", ["trial_id"])


def downgrade() -> None:
    op.drop_index("ix_telemetry_chunks_trial_id", "telemetry_chunks")
    op.drop_table("telemetry_chunks")
    op.drop_index("ix_questionnaire_responses_participant_id", "questionnaire_responses")
    op.drop_table("questionnaire_responses")
    op.drop_index("ix_trials_participant_id", "trials")
    op.drop_table("trials")
    op.drop_index("ix_study_sessions_participant_id", "study_sessions")
    op.drop_table("study_sessions")
    op.drop_table("participant_identities")
    op.drop_index("ix_participants_study_id", "participants")
    op.drop_table("participants")
    op.drop_table("studies")
