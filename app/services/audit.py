"""The audit log: one row per login and per action that changes a study or an account.

``record`` only adds the row to the session: the service that performs the action commits it
together with the action, so an action and its log entry are stored together or not at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sqlalchemy as sa
from sqlalchemy.orm import Session

from app.models import AuditEntry, User

# The name written for actions of the command line, which acts as the instance's administrator.
CLI_ACTOR = "(command line)"


def record(
    session: Session,
    action: str,
    *,
    actor: User | None = None,
    actor_name: str | None = None,
    experiment_slug: str | None = None,
    detail: dict[str, Any] | None = None,
    ip: str | None = None,
) -> AuditEntry:
    """Add an audit entry to the session (the caller commits it with the action it logs).

    ``actor`` is the account acting; without one, ``actor_name`` names who acted (a login
    attempt's user name) and defaults to the command line.
    """
    entry = AuditEntry(
        actor_id=actor.id if actor is not None else None,
        actor_name=(actor.username if actor is not None else actor_name or CLI_ACTOR)[:64],
        action=action,
        experiment_slug=experiment_slug,
        detail=detail,
        ip=ip,
    )
    session.add(entry)
    return entry


def entries(
    session: Session, *, experiment_slug: str | None = None, limit: int = 200
) -> Sequence[AuditEntry]:
    """Return the newest audit entries first, optionally only those of one study."""
    query = sa.select(AuditEntry).order_by(AuditEntry.at.desc(), AuditEntry.id.desc())
    if experiment_slug is not None:
        query = query.where(AuditEntry.experiment_slug == experiment_slug)
    return session.scalars(query.limit(limit)).all()
