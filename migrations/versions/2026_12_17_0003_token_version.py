"""users.token_version: signed into every token; logout moves it on, so the tokens issued
before are refused

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-17 13:15:00+00:00

(0003, not 0002: branch h-page adds 0002; once both are merged, this one revises 0002.)
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("users", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("token_version", sa.Integer(), server_default="0", nullable=False)
        )


def downgrade() -> None:
    with op.batch_alter_table("users", schema=None) as batch_op:
        batch_op.drop_column("token_version")
