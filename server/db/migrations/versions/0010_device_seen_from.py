"""What each paired watch says it is and where it last connected from: the `device` text
of its hello (model, browser) and the address of its last connection, both shown on the
console's Devices page. Nullable: a device paired before has neither until it connects.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-23
"""

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("devices", sa.Column("device", sa.String(200), nullable=True))
    op.add_column("devices", sa.Column("last_address", sa.String(64), nullable=True))


def downgrade() -> None:
    # SQLite drops a column only by copying the table: batch mode does that.
    with op.batch_alter_table("devices") as batch:
        batch.drop_column("last_address")
        batch.drop_column("device")
