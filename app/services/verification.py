"""Check an experiment's stored answers against their hash chains (``avlab verify``)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import sqlalchemy as sa
from sqlalchemy.orm import Session

from app.integrity import CHAINED_FIELDS, ChainProblem, verify_chain
from app.models import Answer, Experiment, Participant, Presentation


@dataclass(frozen=True)
class ParticipantProblem:
    """A problem found in one participant's answers."""

    participant: str  # the pseudonymous public id
    seq: int | None
    problem: str


@dataclass(frozen=True)
class Verification:
    """What ``verify_experiment`` checked and found."""

    participants: int
    answers: int
    problems: list[ParticipantProblem]


def _rows(session: Session, participant_id: int) -> Iterator[dict]:
    own = [getattr(Answer, name) for name in CHAINED_FIELDS if hasattr(Answer, name)]
    query = (
        sa.select(Presentation.seq, Presentation.block, Presentation.trial, *own, Answer.chain)
        .join(Answer, Answer.presentation_id == Presentation.id)
        .where(Presentation.participant_id == participant_id)
        .order_by(Presentation.seq)
    )
    for row in session.execute(query).mappings():
        yield dict(row)


def verify_experiment(session: Session, experiment: Experiment) -> Verification:
    """Recompute every participant's answer chain; report edited and deleted answers."""
    problems: list[ParticipantProblem] = []
    participants = answers = 0
    people = session.execute(
        sa.select(
            Participant.id, Participant.public_id, Participant.answer_chain, Participant.answered
        )
        .where(Participant.experiment_id == experiment.id)
        .order_by(Participant.id)
    ).all()
    for pid, public_id, head, answered in people:
        rows = list(_rows(session, pid))
        participants += 1
        answers += len(rows)
        found: list[ChainProblem] = verify_chain(rows, head=head, answered=answered)
        problems.extend(ParticipantProblem(public_id, p.seq, p.problem) for p in found)
    return Verification(participants, answers, problems)
