"""users.username casefolded, as logins look them up ("Straße" could not log in)

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-22 09:10:00+00:00

Names were stored lower-cased while logins casefold them: "Straße" was stored as "straße"
and looked up as "strasse", so that account could never log in. Every stored name becomes
its casefold; a name whose casefold another account already holds is left as it is (and
said in the log), since two accounts cannot share a name. Downgrade leaves the names (the
original spelling is not kept).
"""

import logging
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

log = logging.getLogger("alembic.runtime.migration")


def upgrade() -> None:
    if op.get_context().as_sql:  # offline SQL script: no rows to read; casefold is Python's
        return
    conn = op.get_bind()
    users = sa.table("users", sa.column("id", sa.Integer), sa.column("username", sa.String))
    rows = conn.execute(sa.select(users.c.id, users.c.username)).all()
    taken = {name for _, name in rows}
    for uid, name in rows:
        folded = name.casefold()
        if folded == name:
            continue
        if folded in taken:
            log.warning("user %s: %r kept, its casefold %r is another account's", uid, name, folded)
            continue
        conn.execute(users.update().where(users.c.id == uid).values(username=folded))
        taken.discard(name)
        taken.add(folded)


def downgrade() -> None:
    pass
