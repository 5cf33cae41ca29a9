"""The trial runner: the study's timing rule, both clocks of every trial (and which one
counted), and the wrist a participant wears the watch on.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-21
"""

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # Nullable throughout: trials run before this have one clock only (Start to Stop,
    # or the course's), and studies before it keep the default rule ("course").
    op.add_column("studies", sa.Column("timing", sa.String(16), nullable=True))
    op.add_column("participants", sa.Column("hand", sa.String(8), nullable=True))
    op.add_column("trials", sa.Column("course_time_s", sa.Float, nullable=True))
    op.add_column("trials", sa.Column("manual_time_s", sa.Float, nullable=True))
    op.add_column("trials", sa.Column("timing", sa.String(16), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials") as batch:
        batch.drop_column("timing")
        batch.drop_column("manual_time_s")
        batch.drop_column("course_time_s")
    with op.batch_alter_table("participants") as batch:
        batch.drop_column("hand")
    with op.batch_alter_table("studies") as batch:
        batch.drop_column("timing")
