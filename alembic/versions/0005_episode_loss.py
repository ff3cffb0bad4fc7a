"""episodes record the last gradient step's loss (TensorBoard's loss curve); an evaluation's mean
return may be null (a closed loop on the rig computes no reward)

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


def upgrade() -> None:
    with op.batch_alter_table("episode_metrics") as batch:
        batch.add_column(sa.Column("loss", sa.Float(), nullable=True))
    with op.batch_alter_table("evaluations") as batch:
        batch.alter_column("mean_return", existing_type=sa.Float(), nullable=True)


def downgrade() -> None:
    with op.batch_alter_table("evaluations") as batch:
        batch.alter_column("mean_return", existing_type=sa.Float(), nullable=False)
    with op.batch_alter_table("episode_metrics") as batch:
        batch.drop_column("loss")
