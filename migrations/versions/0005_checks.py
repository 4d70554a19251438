"""checks: exposures and interrupted on answers, hearing check result, client event time and key

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-12 03:30:00

"""
from alembic import op
import sqlalchemy as sa


# revision identifiers, used by Alembic.
revision = '0005'
down_revision = '0004'
branch_labels = None
depends_on = None


def upgrade():
    with op.batch_alter_table('answer', schema=None) as batch_op:
        batch_op.add_column(sa.Column('exposures', sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column('interrupted', sa.Boolean(), nullable=True))

    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.add_column(sa.Column('hearing_check', sa.String(length=8), nullable=True))

    with op.batch_alter_table('client_event', schema=None) as batch_op:
        batch_op.add_column(sa.Column('at', sa.DateTime(), nullable=True))
        batch_op.add_column(sa.Column('key', sa.String(length=64), nullable=True))
        batch_op.create_unique_constraint(batch_op.f('uq_client_event_key'), ['key'])


def downgrade():
    with op.batch_alter_table('client_event', schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f('uq_client_event_key'), type_='unique')
        batch_op.drop_column('key')
        batch_op.drop_column('at')

    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.drop_column('hearing_check')

    with op.batch_alter_table('answer', schema=None) as batch_op:
        batch_op.drop_column('interrupted')
        batch_op.drop_column('exposures')
