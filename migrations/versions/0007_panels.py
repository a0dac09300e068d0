"""Panels: the members of a session beside its owner, and who gave each answer.

* ``session_members``: an account on a session's panel, as ``expert`` (answers) or
  ``observer`` (reads); one row per session and account.
* ``answers.answered_by``: the name of the account that gave the answer.  Null in
  every row stored before: such an answer reads as given by the session's owner.

Revision ID: 0007
Revises: 0006

"""
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

# revision identifiers, used by Alembic.
revision: str = '0007'
down_revision: str | Sequence[str] | None = '0006'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Upgrade schema."""
    op.create_table(
        'session_members',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('session_id', sa.String(length=32), nullable=False),
        sa.Column('user_id', sa.Integer(), nullable=False),
        sa.Column('role', sa.String(length=16), nullable=False),
        sa.Column('added_at', sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("role IN ('expert', 'observer')",
                           name=op.f('ck_session_members_role')),
        sa.ForeignKeyConstraint(['session_id'], ['sessions.id'],
                                name=op.f('fk_session_members_session_id_sessions'),
                                ondelete='CASCADE'),
        sa.ForeignKeyConstraint(['user_id'], ['users.id'],
                                name=op.f('fk_session_members_user_id_users'),
                                ondelete='CASCADE'),
        sa.PrimaryKeyConstraint('id', name=op.f('pk_session_members')),
        sa.UniqueConstraint('session_id', 'user_id',
                            name=op.f('uq_session_members_session_id_user_id')),
    )
    op.create_index(op.f('ix_session_members_user_id'), 'session_members', ['user_id'],
                    unique=False)
    with op.batch_alter_table('answers', schema=None) as batch_op:
        batch_op.add_column(sa.Column('answered_by', sa.String(length=100), nullable=True))


def downgrade() -> None:
    """Downgrade schema."""
    # The answers table has no dependents: batch mode recreates it with its rows.
    with op.batch_alter_table('answers', schema=None) as batch_op:
        batch_op.drop_column('answered_by')
    op.drop_index(op.f('ix_session_members_user_id'), table_name='session_members')
    op.drop_table('session_members')
