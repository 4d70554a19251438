"""viewing distance: the screen's pixels per mm and the eye's distance, per session

Revision ID: 0011_viewing_distance
Revises: 0010_paused_ms
Create Date: 2026-12-22 15:10:00

Measured before the first trial of a study with requirements.viewing_distance (the card,
then the blind spot). Sessions stored before have none (NULL: not measured).
"""
import sqlalchemy as sa
from alembic import op


# revision identifiers, used by Alembic.
revision = '0011_viewing_distance'
down_revision = '0010_paused_ms'
branch_labels = None
depends_on = None


def upgrade():
    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.add_column(sa.Column('px_per_mm', sa.Double(), nullable=True))
        batch_op.add_column(sa.Column('viewing_distance_cm', sa.Double(), nullable=True))


def downgrade():
    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.drop_column('viewing_distance_cm')
        batch_op.drop_column('px_per_mm')
