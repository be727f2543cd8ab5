"""trials.analysis_problem: why a walk could not be analysed, in words

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-22 08:40:00+00:00

NULL while the walk analyses (or was never tried); set when its analysis fails, cleared by
the next analysis that succeeds. The trial list, the visit, the results page and the PDF
show it, so a walk that cannot be analysed is never shown as merely "Recorded".
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("analysis_problem", sa.Text(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("analysis_problem")
