"""The audit trail: every change to a study's data appended as an entry that the
database itself refuses to update or delete.

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-21
"""

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None

APPEND_ONLY = "audit entries are append-only: they are never updated or deleted"


def upgrade() -> None:
    op.create_table(
        "audit_entries",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("study_id", sa.Integer,
                  sa.ForeignKey("studies.id", ondelete="CASCADE"), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("account", sa.String(64), nullable=False),
        sa.Column("action", sa.String(32), nullable=False),
        sa.Column("target", sa.String(64), nullable=False),
        sa.Column("before", sa.JSON, nullable=True),
        sa.Column("after", sa.JSON, nullable=True),
    )
    op.create_index("ix_audit_entries_study_id", "audit_entries", ["study_id"])
    dialect = op.get_bind().dialect.name
    # A study deleted as a whole takes its entries with it (the foreign key's cascade);
    # no statement may change or remove one entry.
    if dialect == "sqlite":
        op.execute(f"""CREATE TRIGGER audit_entries_no_update BEFORE UPDATE ON audit_entries
                       BEGIN SELECT RAISE(ABORT, '{APPEND_ONLY}'); END""")
        op.execute(f"""CREATE TRIGGER audit_entries_no_delete BEFORE DELETE ON audit_entries
                       WHEN (SELECT COUNT(*) FROM studies WHERE id = OLD.study_id) > 0
                       BEGIN SELECT RAISE(ABORT, '{APPEND_ONLY}'); END""")
    elif dialect == "postgresql":
        op.execute(f"""CREATE FUNCTION audit_entries_append_only() RETURNS trigger AS $$
                       BEGIN
                         IF TG_OP = 'DELETE' AND NOT EXISTS
                            (SELECT 1 FROM studies WHERE id = OLD.study_id) THEN
                           RETURN OLD;
                         END IF;
                         RAISE EXCEPTION '{APPEND_ONLY}';
                       END $$ LANGUAGE plpgsql""")
        op.execute("""CREATE TRIGGER audit_entries_append_only
                      BEFORE UPDATE OR DELETE ON audit_entries
                      FOR EACH ROW EXECUTE FUNCTION audit_entries_append_only()""")


def downgrade() -> None:
    dialect = op.get_bind().dialect.name
    if dialect == "sqlite":
        op.execute("DROP TRIGGER IF EXISTS audit_entries_no_update")
        op.execute("DROP TRIGGER IF EXISTS audit_entries_no_delete")
    elif dialect == "postgresql":
        op.execute("DROP TRIGGER IF EXISTS audit_entries_append_only ON audit_entries")
        op.execute("DROP FUNCTION IF EXISTS audit_entries_append_only()")
    op.drop_index("ix_audit_entries_study_id", "audit_entries")
    op.drop_table("audit_entries")
