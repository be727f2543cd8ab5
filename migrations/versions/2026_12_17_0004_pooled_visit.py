"""the visit, pooled: every cycle of every analysis (its curves and parameters),
walk labels and "leave this walk out of reports", the session's choice of walks to report

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-17 15:00:00+00:00

Existing analyses get no cycle rows here: the analysis service recomputes them from the
trial's stored samples the first time the pooled analysis needs them (the samples, the
calibration and the analysis's own settings are all stored), so the upgrade stays fast on
a large database and needs no application code.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "analysis_cycles",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("analysis_id", sa.Integer(), nullable=False),
        sa.Column("side", sa.String(length=8), nullable=False),
        sa.Column("cycle_index", sa.Integer(), nullable=False),
        sa.Column("start_s", sa.Float(), nullable=False),
        sa.Column("end_s", sa.Float(), nullable=False),
        sa.Column("accepted", sa.Boolean(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("angles", sa.JSON(), nullable=False),
        sa.Column("curves", sa.LargeBinary(), nullable=False),
        sa.Column("parameters", sa.JSON(), nullable=False),
        sa.CheckConstraint("side IN ('right', 'left')", name=op.f("ck_analysis_cycles_side")),
        sa.CheckConstraint("cycle_index >= 0", name=op.f("ck_analysis_cycles_index_not_negative")),
        sa.ForeignKeyConstraint(
            ["analysis_id"],
            ["analyses.id"],
            name=op.f("fk_analysis_cycles_analysis_id_analyses"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_analysis_cycles")),
        sa.UniqueConstraint(
            "analysis_id",
            "side",
            "cycle_index",
            name=op.f("uq_analysis_cycles_analysis_id_side_cycle_index"),
        ),
    )
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("label", sa.String(length=80), nullable=True))
        batch_op.add_column(
            sa.Column(
                "excluded_from_reports", sa.Boolean(), server_default=sa.false(), nullable=False
            )
        )
        batch_op.add_column(sa.Column("excluded_reason", sa.Text(), nullable=True))
    with op.batch_alter_table("sessions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("report_trials", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("sessions", schema=None) as batch_op:
        batch_op.drop_column("report_trials")
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_column("excluded_reason")
        batch_op.drop_column("excluded_from_reports")
        batch_op.drop_column("label")
    op.drop_table("analysis_cycles")
