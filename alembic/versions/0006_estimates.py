"""the online estimator's snapshots per deploy run: each leg's parts over the fires, beside the
model in use (a robot's ageing, docs/adaptation.md)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-17 23:40:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "estimates",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("run_id", sa.Integer(), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("fire", sa.Integer(), nullable=False),
        sa.Column("plan", sa.Integer(), nullable=False),
        sa.Column("leg", sa.String(length=8), nullable=False),
        sa.Column("part", sa.String(length=16), nullable=False),
        sa.Column("mean", sa.Float(), nullable=True),
        sa.Column("sd", sa.Float(), nullable=True),
        sa.Column("ci_low", sa.Float(), nullable=True),
        sa.Column("ci_high", sa.Float(), nullable=True),
        sa.Column("weight", sa.Float(), nullable=False),
        sa.Column("in_use_mean", sa.Float(), nullable=False),
        sa.Column("in_use_sd", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(["run_id"], ["runs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("estimates") as batch:
        batch.create_index("ix_estimates_run_id", ["run_id"], unique=False)
        batch.create_index("ix_estimates_leg_part_at", ["leg", "part", "at"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("estimates") as batch:
        batch.drop_index("ix_estimates_leg_part_at")
        batch.drop_index("ix_estimates_run_id")
    op.drop_table("estimates")
