"""One running trial per rig, enforced by a partial unique index: two Start requests at
the same moment could both pass the store's check and run two trials on one rig.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-14
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

RUNNING = sa.text("state = 'running'")


def upgrade() -> None:
    # A database that already holds two running trials on one rig (the race this closes)
    # keeps the latest started; the others are marked interrupted, as a server start
    # marks every trial it finds running, so that the index can be built.
    op.execute(sa.text(
        "UPDATE trials SET state = 'interrupted', counted = :no, abort_reason = "
        "'another trial was running on the same rig (found when migrating to 0006)' "
        "WHERE state = 'running' AND id NOT IN "
        "(SELECT max(id) FROM trials WHERE state = 'running' GROUP BY rig)"
    ).bindparams(no=False))
    op.create_index("uq_trials_running_rig", "trials", ["rig"], unique=True,
                    sqlite_where=RUNNING, postgresql_where=RUNNING)


def downgrade() -> None:
    op.drop_index("uq_trials_running_rig", "trials")
