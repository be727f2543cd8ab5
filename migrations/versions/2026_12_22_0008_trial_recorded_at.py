"""trials.recorded_at: when an imported recording was recorded, as its file says
("recorded: unknown, imported on ..." when the file does not say)

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-22 08:20:00+00:00

Nullable: every trial stored before (and every live trial) has none; a live trial's time is
its ``started_at``, an imported one's ``started_at`` is the upload.

(written beside revisions 0006 and 0007 on other branches; revises them since all were
merged.)
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("recorded_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("recorded_at")
