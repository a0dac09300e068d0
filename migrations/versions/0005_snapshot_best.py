"""Each snapshot's best policy in a column of its own.

A session's progress (how many answers since the best policy last changed)
needs the best after every answer; read out of every snapshot's JSON summary,
that cost milliseconds per request on a long session (SQLite walks every
row's state to reach it).  The new column holds the summary's ``best``, in an
index on (session_id, seq, best) that answers the query alone; upgrade fills
it in from the summaries, and the service reads the summaries again for a
session with a row that lacks it.

Revision ID: 0005
Revises: 0004

"""
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = '0005'
down_revision: str | Sequence[str] | None = '0004'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Upgrade schema."""
    with op.batch_alter_table('snapshots', schema=None) as batch_op:
        batch_op.add_column(sa.Column('best', sa.Integer(), nullable=True))
        batch_op.create_index('ix_snapshots_progress', ['session_id', 'seq', 'best'],
                              unique=False)
    snapshots = sa.table("snapshots", sa.column("summary", sa.JSON), sa.column("best", sa.Integer))
    op.execute(sa.update(snapshots).values(best=snapshots.c.summary["best"].as_integer()))


def downgrade() -> None:
    """Downgrade schema."""
    with op.batch_alter_table('snapshots', schema=None) as batch_op:
        batch_op.drop_index('ix_snapshots_progress')
        batch_op.drop_column('best')
