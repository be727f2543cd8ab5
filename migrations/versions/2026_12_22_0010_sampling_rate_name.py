"""trials.sample_rate_hz renamed sampling_rate_hz (one name for the sampling rate)

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-22 12:00:00+00:00

The column keeps its values (samples per second per sensor, > 0); its check constraint is
renamed with it, ``ck_trials_sample_rate_positive`` -> ``ck_trials_sampling_rate_positive``.
The constraint is dropped before the rename and created after it, so that SQLite's table
rebuild never copies a check on a column that no longer exists. Downgrade reverses both.
"""

from collections.abc import Sequence

from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _rename(old: str, new: str, old_check: str, new_check: str) -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f(f"ck_trials_{old_check}"), type_="check")
        batch_op.alter_column(old, new_column_name=new, existing_nullable=False)
        batch_op.create_check_constraint(batch_op.f(f"ck_trials_{new_check}"), f"{new} > 0")


def upgrade() -> None:
    _rename("sample_rate_hz", "sampling_rate_hz", "sample_rate_positive", "sampling_rate_positive")


def downgrade() -> None:
    _rename("sampling_rate_hz", "sample_rate_hz", "sampling_rate_positive", "sample_rate_positive")
