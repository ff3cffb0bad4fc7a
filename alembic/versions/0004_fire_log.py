"""the fire log: every fire of a leg with the pose before and after (identification's data)

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15 06:40:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "fires",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=True),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("source", sa.String(length=100), nullable=False),
        sa.Column("leg", sa.Integer(), nullable=False),
        sa.Column("hit", sa.String(length=16), nullable=True),
        sa.Column("on_time_s", sa.Float(), nullable=True),
        sa.Column("power_w", sa.Float(), nullable=True),
        sa.Column("x0", sa.Float(), nullable=False),
        sa.Column("y0", sa.Float(), nullable=False),
        sa.Column("a0", sa.Float(), nullable=False),
        sa.Column("x1", sa.Float(), nullable=False),
        sa.Column("y1", sa.Float(), nullable=False),
        sa.Column("a1", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="SET NULL"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("fires") as batch:
        batch.create_index("ix_fires_run_id", ["run_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("fires") as batch:
        batch.drop_index("ix_fires_run_id")
    op.drop_table("fires")
