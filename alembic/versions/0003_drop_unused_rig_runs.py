"""drop rig_runs: migrated in 0001 but never written (closed-loop runs are "deploy" runs)

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15 05:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("audit_log") as batch:  # SQLite rebuilds the table to drop a column
        batch.drop_column("rig_run_id")
    with op.batch_alter_table("rig_runs") as batch:
        batch.drop_index("ix_rig_runs_run_id")
    op.drop_table("rig_runs")


def downgrade() -> None:
    op.create_table(
        "rig_runs",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("rig", sa.String(length=40), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="SET NULL"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("rig_runs") as batch:
        batch.create_index("ix_rig_runs_run_id", ["run_id"], unique=False)
    with op.batch_alter_table("audit_log") as batch:
        batch.add_column(sa.Column("rig_run_id", sa.Integer(), nullable=True))
        batch.create_foreign_key(
            "fk_audit_log_rig_run_id", "rig_runs", ["rig_run_id"], ["id"], ondelete="SET NULL"
        )
