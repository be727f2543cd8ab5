"""trials.condition: the condition of a walk (walks pool per condition)

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-22 08:00:00+00:00

One nullable JSON column ``{footwear, walking_aid, speed, note}`` (``core/conditions.py``
checks its values: footwear barefoot / shoes / orthosis, walking aid none / stick / crutches
/ frame / other, speed self-selected / slow / fast, a free-text note). NULL for every walk
stored before this revision: "condition not given", pooled together as before.

(written beside revision 0006, trials.analysis_problem, on another branch; revises it since
both were merged.)
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("condition", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("condition")
