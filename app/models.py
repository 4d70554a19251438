"""The database schema (SQLAlchemy 2.0 typed models). Change it only through a migration.

Invariants live in the schema: one answer per presentation (a second tab cannot answer a trial
twice), one row per idempotency key (a retried answer is stored once), one presentation per
(participant, sequence number), tokens unique.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from flask_login import UserMixin
from sqlalchemy.orm import Mapped, mapped_column, relationship

from app.extensions import db


def utcnow() -> datetime:
    """Return the current time in UTC (timezone-aware)."""
    return datetime.now(UTC)


class UTCDateTime(sa.types.TypeDecorator):
    """A timestamp stored as naive UTC and always read back timezone-aware.

    SQLite has no time zones; normalising here means every timestamp avlab handles is aware.
    """

    impl = sa.DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given; use timezone-aware UTC")
        return value.astimezone(UTC).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.replace(tzinfo=UTC)


class User(UserMixin, db.Model):
    """An experimenter account; each experiment is owned by one user."""

    __tablename__ = "user"
    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(sa.String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(sa.String(256))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # Manages accounts in the console; the first account and `create-user --admin` get it.
    is_admin: Mapped[bool] = mapped_column(default=False)
    # A disabled account cannot log in; its studies stay (an admin can re-enable it).
    disabled: Mapped[bool] = mapped_column(default=False)
    # Bumped at logout and password change: a session cookie carrying an older value is refused,
    # so sessions are invalidated on the server and not only by the browser dropping its cookie.
    session_version: Mapped[int] = mapped_column(default=0)
    failed_logins: Mapped[int] = mapped_column(default=0)  # since the last successful login
    locked_until: Mapped[datetime | None] = mapped_column(UTCDateTime)

    experiments: Mapped[list[Experiment]] = relationship(back_populates="owner")


class Experiment(db.Model):
    """An imported definition; ``definition_yaml`` is the text exactly as imported."""

    __tablename__ = "experiment"
    id: Mapped[int] = mapped_column(primary_key=True)
    slug: Mapped[str] = mapped_column(sa.String(63), unique=True)
    title: Mapped[str] = mapped_column(sa.String(300))
    language: Mapped[str] = mapped_column(sa.String(8))
    owner_id: Mapped[int] = mapped_column(sa.ForeignKey("user.id"), index=True)
    definition_yaml: Mapped[str] = mapped_column(sa.Text)
    definition_sha256: Mapped[str] = mapped_column(sa.String(64))
    is_open: Mapped[bool] = mapped_column(default=True)
    # Counters moved atomically (UPDATE ... SET n = n + 1) so that concurrent joins and starts
    # never draw the same public number or participant index.
    participants_made: Mapped[int] = mapped_column(default=0, server_default="0")
    sessions_started: Mapped[int] = mapped_column(default=0, server_default="0")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # Raised by an edit once participants have started (the previous texts are kept in
    # ExperimentVersion); participants.csv tags each participant with the version they ran.
    definition_version: Mapped[int] = mapped_column(default=1)
    # Read-only and hidden from the studies list; recruitment is closed.
    archived_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    # Recruiting-service settings of the study (Prolific codes, the SONA credit URL).
    recruitment_settings: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)

    owner: Mapped[User] = relationship(back_populates="experiments")
    clips: Mapped[list[ClipRecord]] = relationship(
        back_populates="experiment", cascade="all, delete-orphan"
    )
    participants: Mapped[list[Participant]] = relationship(back_populates="experiment")


class MediaFile(db.Model):
    """A stored file, named by the SHA-256 of its content (so it is stored once)."""

    __tablename__ = "media_file"
    id: Mapped[int] = mapped_column(primary_key=True)
    sha256: Mapped[str] = mapped_column(sa.String(64), unique=True)
    extension: Mapped[str] = mapped_column(sa.String(10))
    mime_type: Mapped[str] = mapped_column(sa.String(64))
    size: Mapped[int] = mapped_column(sa.BigInteger)
    duration_s: Mapped[float | None]
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

    @property
    def filename(self) -> str:
        """Return the public file name (content hash plus extension)."""
        return self.name_of(self.sha256, self.extension)

    @staticmethod
    def name_of(sha256: str, extension: str) -> str:
        """Return the public file name of a stored file's hash and extension."""
        return f"{sha256}.{extension}"


class ClipRecord(db.Model):
    """A clip of an experiment's library, resolved to stored files at import."""

    __tablename__ = "clip"
    __table_args__ = (sa.UniqueConstraint("experiment_id", "clip_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id", ondelete="CASCADE"))
    clip_id: Mapped[str] = mapped_column(sa.String(128))
    clip_type: Mapped[str] = mapped_column(sa.String(16))  # video | audio | head
    media_id: Mapped[int] = mapped_column(sa.ForeignKey("media_file.id"))  # what is played
    track_id: Mapped[int | None] = mapped_column(sa.ForeignKey("media_file.id"))  # head only

    experiment: Mapped[Experiment] = relationship(back_populates="clips")
    media: Mapped[MediaFile] = relationship(foreign_keys=[media_id])
    track: Mapped[MediaFile | None] = relationship(foreign_keys=[track_id])


class RecruitmentLink(db.Model):
    """An open link that mints a new participant per visitor, up to an optional quota."""

    __tablename__ = "recruitment_link"
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id"), index=True)
    token: Mapped[str] = mapped_column(sa.String(64), unique=True)
    quota: Mapped[int | None]
    # Participants minted so far; raised by a conditional UPDATE that also checks the quota,
    # so that the quota holds exactly under concurrent joins on every backend.
    minted: Mapped[int] = mapped_column(default=0, server_default="0")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # answers 404 after

    experiment: Mapped[Experiment] = relationship()


class ExperimentVersion(db.Model):
    """A definition text a study ran under; a new one is kept for each edit after a start."""

    __tablename__ = "experiment_version"
    __table_args__ = (sa.UniqueConstraint("experiment_id", "version"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id", ondelete="CASCADE"))
    version: Mapped[int]
    definition_yaml: Mapped[str] = mapped_column(sa.Text)
    definition_sha256: Mapped[str] = mapped_column(sa.String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class ExperimentShare(db.Model):
    """Another experimenter's access to a study: ``editor`` (may change it) or ``viewer``."""

    __tablename__ = "experiment_share"
    __table_args__ = (sa.UniqueConstraint("experiment_id", "user_id"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id", ondelete="CASCADE"))
    user_id: Mapped[int] = mapped_column(sa.ForeignKey("user.id", ondelete="CASCADE"), index=True)
    role: Mapped[str] = mapped_column(sa.String(16))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

    user: Mapped[User] = relationship()


class UploadedMedia(db.Model):
    """A file uploaded in the console for a study, under the name its definition uses."""

    __tablename__ = "uploaded_media"
    __table_args__ = (sa.UniqueConstraint("experiment_id", "name"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(sa.String(255))
    media_id: Mapped[int] = mapped_column(sa.ForeignKey("media_file.id"))
    probe: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)  # container, codecs, size...
    warnings: Mapped[list[str] | None] = mapped_column(sa.JSON)
    uploaded_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

    media: Mapped[MediaFile] = relationship()


class Participant(db.Model):
    """One participant's session: token, pseudonymous id, seed, list, state and demographics.

    ``status`` goes invited -> consented -> started -> completed, or -> screened_out when the
    hearing check is failed with ``on_fail: screen_out``. ``public_id`` is the
    pseudonymous id of the export (never the token, a name or an e-mail).
    """

    __tablename__ = "participant"
    __table_args__ = (
        sa.UniqueConstraint("experiment_id", "participant_index"),
        sa.UniqueConstraint("experiment_id", "public_id"),
    )
    id: Mapped[int] = mapped_column(primary_key=True)
    experiment_id: Mapped[int] = mapped_column(sa.ForeignKey("experiment.id"), index=True)
    token: Mapped[str] = mapped_column(sa.String(64), unique=True)
    # Assigned when the session starts, in starting order: counterbalancing rotates over it.
    participant_index: Mapped[int | None]
    public_id: Mapped[str] = mapped_column(sa.String(32))
    recruitment_link_id: Mapped[int | None] = mapped_column(sa.ForeignKey("recruitment_link.id"))
    external_id: Mapped[str | None] = mapped_column(sa.String(128))
    # The recruiting service (prolific, sona, mturk...) and its study and session ids.
    recruitment: Mapped[str | None] = mapped_column(sa.String(16))
    study_id: Mapped[str | None] = mapped_column(sa.String(128))
    session_id: Mapped[str | None] = mapped_column(sa.String(128))
    # Pilot and preview sessions of the experimenters: left out of the export by default.
    pilot: Mapped[bool] = mapped_column(default=False)
    status: Mapped[str] = mapped_column(sa.String(16), default="invited")
    list_id: Mapped[str | None] = mapped_column(sa.String(128))
    seed: Mapped[int | None] = mapped_column(sa.BigInteger)
    block_order: Mapped[list[str] | None] = mapped_column(sa.JSON)
    choice_orders: Mapped[dict[str, list[str]] | None] = mapped_column(sa.JSON)
    demographics: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)
    user_agent: Mapped[str | None] = mapped_column(sa.String(512))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    consented_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    completed_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    last_seen_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    # Answers are stored strictly in plan order, so ``answered`` is also the next seq to answer;
    # an answer is stored only by the request whose UPDATE moves it from seq to seq + 1.
    answered: Mapped[int] = mapped_column(default=0, server_default="0")
    items: Mapped[int] = mapped_column(default=0, server_default="0")  # size of the stored plan
    # SHA-256 chained over the participant's answers in order (``app.integrity``): the head
    # tells a deleted last answer, each answer's ``chain`` an edited or deleted earlier one.
    answer_chain: Mapped[str | None] = mapped_column(sa.String(64))
    # The id of the integrity key (``app.keys``) that chains this participant's answers and
    # seals their demographics; None for chains stored before keys (plain SHA-256).
    chain_key: Mapped[str | None] = mapped_column(sa.String(16))
    demographics_mac: Mapped[str | None] = mapped_column(sa.String(64))  # HMAC, app.integrity
    anonymised_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # by `avlab retention`
    # The hearing check's result: "pass", "fail" or empty (no check, or not reached yet).
    hearing_check: Mapped[str | None] = mapped_column(sa.String(8))
    # The SHA-256 of the definition text the session started under: it is the one shown and
    # checked to the end, through resume, whatever version is newer (None before the start).
    definition_sha256: Mapped[str | None] = mapped_column(sa.String(64))
    # The viewing-distance estimate (``requirements.viewing_distance``): CSS pixels per mm of
    # the screen, and the eye's distance from it (None with method card, or not measured).
    px_per_mm: Mapped[float | None] = mapped_column(sa.Double)
    viewing_distance_cm: Mapped[float | None] = mapped_column(sa.Double)

    experiment: Mapped[Experiment] = relationship(back_populates="participants")
    presentations: Mapped[list[Presentation]] = relationship(
        back_populates="participant", order_by="Presentation.seq"
    )


class Presentation(db.Model):
    """One item of a participant's stored plan, in the order drawn before the first trial."""

    __tablename__ = "presentation"
    __table_args__ = (
        sa.UniqueConstraint("participant_id", "seq"),
        sa.UniqueConstraint("participant_id", "block", "trial"),
    )
    id: Mapped[int] = mapped_column(primary_key=True)
    participant_id: Mapped[int] = mapped_column(sa.ForeignKey("participant.id"), index=True)
    seq: Mapped[int]  # 0-based over the whole session
    block: Mapped[str] = mapped_column(sa.String(128))
    trial: Mapped[str] = mapped_column(sa.String(128))
    kind: Mapped[str] = mapped_column(sa.String(16))  # a kind of avlab_core.kinds
    position: Mapped[int]  # 0-based within the block (practice counted on its own)
    practice: Mapped[bool] = mapped_column(default=False)
    # What the kind drew for this participant and trial, kept from the browser (the pairwise
    # stimulus shown first, the discrimination interval of X); None for most kinds.
    drawn: Mapped[str | None] = mapped_column(sa.String(128))
    # The file avlab made for this participant's trial alone (the hearing check's sound, from
    # the seed in ``drawn``), once its attempt is due (``app.services.own_clips``).
    media_id: Mapped[int | None] = mapped_column(sa.ForeignKey("media_file.id"))

    participant: Mapped[Participant] = relationship(back_populates="presentations")
    answer: Mapped[Answer | None] = relationship(back_populates="presentation")


class Answer(db.Model):
    """One answer and its trial's playback log; written in its own transaction on arrival."""

    __tablename__ = "answer"
    id: Mapped[int] = mapped_column(primary_key=True)
    presentation_id: Mapped[int] = mapped_column(sa.ForeignKey("presentation.id"), unique=True)
    idempotency_key: Mapped[str] = mapped_column(sa.String(64), unique=True)
    response: Mapped[str | None] = mapped_column(sa.Text)
    rt_ms: Mapped[float | None]
    replays: Mapped[int] = mapped_column(default=0)
    timed_out: Mapped[bool] = mapped_column(default=False)
    presented_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    answered_at: Mapped[datetime] = mapped_column(UTCDateTime)
    received_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    onset_lag_ms: Mapped[float | None]
    played_to_end: Mapped[bool | None]
    stalls: Mapped[int | None]
    autoplay_blocked: Mapped[bool | None]
    media_error: Mapped[str | None] = mapped_column(sa.String(256))
    playback: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)  # the full client log
    chain: Mapped[str | None] = mapped_column(sa.String(64))  # see Participant.answer_chain
    # How many times the target began to play before the answer (every page load and replay).
    exposures: Mapped[int | None]
    # True when the page was reloaded or resumed while this trial was under way.
    interrupted: Mapped[bool | None]
    # Milliseconds of the trial (presented_at to answered_at) the page was hidden, under an
    # overlay or waiting for a stalled clip; the part after answering was allowed is not in
    # rt_ms. NULL: not measured (answers stored before migration 0010).
    paused_ms: Mapped[float | None]

    presentation: Mapped[Presentation] = relationship(back_populates="answer")


class ClientEvent(db.Model):
    """Something the browser reported outside an answer (a clip that failed to play...)."""

    __tablename__ = "client_event"
    id: Mapped[int] = mapped_column(primary_key=True)
    participant_id: Mapped[int] = mapped_column(sa.ForeignKey("participant.id"), index=True)
    seq: Mapped[int | None]
    kind: Mapped[str] = mapped_column(sa.String(32))
    detail: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # When it happened (the browser's time moved onto the server's clock); events queued
    # offline arrive later than they happened.
    at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    # The browser's key for the event: a retried event is stored once.
    key: Mapped[str | None] = mapped_column(sa.String(64), unique=True)


class AuditEntry(db.Model):
    """Who did what, when: logins, and every console or CLI action that changes a study.

    ``actor_name`` is kept beside ``actor_id`` so the log still reads after an account is gone;
    ``actor_id`` is empty for the command line (which acts as the instance's administrator) and
    for failed logins of unknown names. ``experiment_slug`` likewise outlives a deleted study.
    """

    __tablename__ = "audit_entry"
    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    actor_id: Mapped[int | None] = mapped_column(sa.ForeignKey("user.id", ondelete="SET NULL"))
    actor_name: Mapped[str] = mapped_column(sa.String(64))
    action: Mapped[str] = mapped_column(sa.String(64))
    experiment_slug: Mapped[str | None] = mapped_column(sa.String(63), index=True)
    detail: Mapped[dict[str, Any] | None] = mapped_column(sa.JSON)
    ip: Mapped[str | None] = mapped_column(sa.String(64))
