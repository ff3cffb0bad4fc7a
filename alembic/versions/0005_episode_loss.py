"""episodes record the last gradient step's loss (TensorBoard's loss curve); a closed loop's
episodes are recorded too, so an episode's return, average return, Q0 and epsilon and an
evaluation's mean return may be null (the rig computes none of them)

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-17 14:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None
NULLABLE_EPISODE_COLUMNS = ("episode_return", "average_return", "q0", "epsilon")


def upgrade() -> None:
    with op.batch_alter_table("episode_metrics") as batch:
        batch.add_column(sa.Column("loss", sa.Float(), nullable=True))
        for column in NULLABLE_EPISODE_COLUMNS:
            batch.alter_column(column, existing_type=sa.Float(), nullable=True)
    with op.batch_alter_table("evaluations") as batch:
        batch.alter_column("mean_return", existing_type=sa.Float(), nullable=True)


def downgrade() -> None:
    with op.batch_alter_table("evaluations") as batch:
        batch.alter_column("mean_return", existing_type=sa.Float(), nullable=False)
    with op.batch_alter_table("episode_metrics") as batch:
        batch.drop_column("loss")
        for column in NULLABLE_EPISODE_COLUMNS:
            batch.alter_column(column, existing_type=sa.Float(), nullable=False)
