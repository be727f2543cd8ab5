"""trials.host_dropped_samples and trials.host_lag_max_s: what a live session saw of the
computer while it recorded (samples it dropped, how far it fell behind the sensors)

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-22 13:20:00+00:00

Nullable: trials stored before, and imported ones, have none (not measured).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("host_dropped_samples", sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column("host_lag_max_s", sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("host_lag_max_s")
        batch_op.drop_column("host_dropped_samples")
