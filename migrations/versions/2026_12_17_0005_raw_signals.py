"""sample_chunks.gyro and sample_chunks.acc: the sensors' raw rate of turn and specific force
(for stride length, speed and clearance of recorded trials)

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-17 15:00:00+00:00

(written beside revision 0004, the pooled visit, on another branch; revises it since
both were merged.)

Both columns are optional BLOBs (``storage.arrays.to_blob``) of float32 (n, len(sensors), 3)
in the sensor frame: gyroscope in rad/s, accelerometer in m/s² (gravity included), NaN rows
where a sensor had none, NULL for a chunk without any (every chunk stored before this
revision: those trials load and analyse as before, without the foot trajectory).

Size: 7 sensors x 3 values x 4 bytes x 100 Hz x 3600 s = 30 MB per signal per hour, 60 MB
for both (the float64 quaternions take 81 MB). float64 would double that to 121 MB for no
benefit: float32 keeps 24 bits (1e-7 relative, e.g. 1e-6 rad/s at 10 rad/s), three orders
of magnitude below a MEMS gyroscope's noise (about 1e-3 rad/s per sample at 100 Hz) or an
accelerometer's (about 1e-2 m/s²).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("sample_chunks", schema=None) as batch_op:
        batch_op.add_column(sa.Column("gyro", sa.LargeBinary(), nullable=True))
        batch_op.add_column(sa.Column("acc", sa.LargeBinary(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("sample_chunks", schema=None) as batch_op:
        batch_op.drop_column("acc")
        batch_op.drop_column("gyro")
