"""Experimenter accounts."""

from __future__ import annotations

import re

import sqlalchemy as sa
from sqlalchemy.orm import Session
from werkzeug.security import check_password_hash, generate_password_hash

from app.models import User

USERNAME_PATTERN = re.compile(r"^[A-Za-z0-9_.@-]{2,64}$")
MIN_PASSWORD = 8


class AccountError(ValueError):
    """A refused account operation; the message says why."""


def create_user(session: Session, username: str, password: str, *, admin: bool = False) -> User:
    """Create an experimenter account with a hashed password.

    The first account of an instance is always its administrator.
    """
    if not USERNAME_PATTERN.match(username):
        raise AccountError("a user name is 2 to 64 letters, digits, '_', '.', '@' or '-'")
    if len(password) < MIN_PASSWORD:
        raise AccountError(f"the password must have at least {MIN_PASSWORD} characters")
    if session.scalar(sa.select(User).where(User.username == username)) is not None:
        raise AccountError(f"the user {username!r} exists already")
    first = session.scalar(sa.select(sa.func.count()).select_from(User)) == 0
    user = User(
        username=username, password_hash=generate_password_hash(password), is_admin=admin or first
    )
    session.add(user)
    session.commit()
    return user


def authenticate(session: Session, username: str, password: str) -> User | None:
    """Return the user when the password is right, else None."""
    user = session.scalar(sa.select(User).where(User.username == username))
    if user is None or not check_password_hash(user.password_hash, password):
        return None
    return user


def user_by_name(session: Session, username: str) -> User | None:
    """Return the user with this name, or None."""
    return session.scalar(sa.select(User).where(User.username == username))
