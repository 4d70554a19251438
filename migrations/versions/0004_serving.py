"""serving: atomic counters for quota, numbers and starts; answer counters and hash chain;
retention stamp

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-12 03:30:00

The counters are filled from the rows already there, and the answers already stored are
chained in their order, so that `avlab verify` holds for data older than this migration.
"""
from alembic import op
import sqlalchemy as sa


# revision identifiers, used by Alembic.
revision = '0004'
down_revision = '0003'
branch_labels = None
depends_on = None


def upgrade():
    with op.batch_alter_table('experiment', schema=None) as batch_op:
        batch_op.add_column(sa.Column('participants_made', sa.Integer(), nullable=False, server_default='0'))
        batch_op.add_column(sa.Column('sessions_started', sa.Integer(), nullable=False, server_default='0'))
    with op.batch_alter_table('recruitment_link', schema=None) as batch_op:
        batch_op.add_column(sa.Column('minted', sa.Integer(), nullable=False, server_default='0'))
    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.add_column(sa.Column('answered', sa.Integer(), nullable=False, server_default='0'))
        batch_op.add_column(sa.Column('items', sa.Integer(), nullable=False, server_default='0'))
        batch_op.add_column(sa.Column('answer_chain', sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column('anonymised_at', sa.DateTime(), nullable=True))
    with op.batch_alter_table('answer', schema=None) as batch_op:
        batch_op.add_column(sa.Column('chain', sa.String(length=64), nullable=True))

    op.execute(
        'UPDATE experiment SET participants_made = (SELECT count(*) FROM participant p '
        'WHERE p.experiment_id = experiment.id), sessions_started = (SELECT '
        'coalesce(max(p.participant_index), -1) + 1 FROM participant p '
        'WHERE p.experiment_id = experiment.id)'
    )
    op.execute(
        'UPDATE recruitment_link SET minted = (SELECT count(*) FROM participant p '
        'WHERE p.recruitment_link_id = recruitment_link.id)'
    )
    op.execute(
        'UPDATE participant SET items = (SELECT count(*) FROM presentation s '
        'WHERE s.participant_id = participant.id), answered = (SELECT count(*) FROM answer a '
        'JOIN presentation s ON a.presentation_id = s.id WHERE s.participant_id = participant.id)'
    )
    _chain_existing_answers()


def _chain_existing_answers():
    from app.integrity import CHAINED_FIELDS, link

    conn = op.get_bind()
    meta = sa.MetaData()
    answer = sa.Table('answer', meta, autoload_with=conn)
    presentation = sa.Table('presentation', meta, autoload_with=conn)
    participant = sa.Table('participant', meta, autoload_with=conn)
    own = [c for c in CHAINED_FIELDS if c not in ('seq', 'block', 'trial')]
    rows = conn.execute(
        sa.select(
            answer.c.id, presentation.c.participant_id, presentation.c.seq,
            presentation.c.block, presentation.c.trial, *[answer.c[c] for c in own],
        )
        .join(presentation, answer.c.presentation_id == presentation.c.id)
        .order_by(presentation.c.participant_id, presentation.c.seq)
    ).mappings().all()
    heads = {}
    for row in rows:
        chain = link(heads.get(row['participant_id']), row)
        heads[row['participant_id']] = chain
        conn.execute(sa.update(answer).where(answer.c.id == row['id']).values(chain=chain))
    for participant_id, chain in heads.items():
        conn.execute(
            sa.update(participant).where(participant.c.id == participant_id).values(answer_chain=chain)
        )


def downgrade():
    with op.batch_alter_table('answer', schema=None) as batch_op:
        batch_op.drop_column('chain')
    with op.batch_alter_table('participant', schema=None) as batch_op:
        batch_op.drop_column('anonymised_at')
        batch_op.drop_column('answer_chain')
        batch_op.drop_column('items')
        batch_op.drop_column('answered')
    with op.batch_alter_table('recruitment_link', schema=None) as batch_op:
        batch_op.drop_column('minted')
    with op.batch_alter_table('experiment', schema=None) as batch_op:
        batch_op.drop_column('sessions_started')
        batch_op.drop_column('participants_made')
