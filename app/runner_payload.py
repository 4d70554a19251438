"""The document the participant runner works from: blocks, the stored plan, media URLs.

Read-only. The browser gets only what it needs to present trials: no trial ids, factor
levels or clip names (they would tell the participant the condition), only sequence numbers
and content-addressed media URLs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import sqlalchemy as sa
from sqlalchemy.orm import Session

from app.models import Answer, ClipRecord, MediaFile, Participant, Presentation
from app.services.adaptive import outcomes
from app.services.definitions import definition_for
from app.services.participants import seconds_left
from app.services.recruitment import completion_for, screen_out_for, timed_out_for
from avlab_core.adaptive.levels import block_track
from avlab_core.adaptive.spec import rule_of
from avlab_core.definition import Definition, Trial
from avlab_core.kinds import Context, kind_of, kind_of_block, question_doc

__all__ = ["question_doc", "runner_document"]

MediaUrl = Callable[[str], str]  # a stored file's name -> its URL
PROBE_MAX_BYTES = 4_000_000  # the connection-speed probe's largest file (_speed_probe)
CLIP = ClipRecord.__table__
MEDIA = MediaFile.__table__
TRACK = MEDIA.alias("track")
# An experiment's clips with their files' names, as plain rows: a study of a few hundred clips
# (a speech-in-noise study's mixes) cost a few milliseconds a read as ORM objects, and the
# runner reads its document after every answer of an adaptive block.
CLIPS = (
    sa.select(
        CLIP.c.clip_id,
        CLIP.c.clip_type,
        MEDIA.c.sha256,
        MEDIA.c.extension,
        MEDIA.c.mime_type,
        MEDIA.c.duration_s,
        MEDIA.c.size,
        TRACK.c.sha256.label("track_sha256"),
        TRACK.c.extension.label("track_extension"),
    )
    .join(MEDIA, MEDIA.c.id == CLIP.c.media_id)
    .outerjoin(TRACK, TRACK.c.id == CLIP.c.track_id)
    .where(CLIP.c.experiment_id == sa.bindparam("experiment"))
)
PRESENTATION = Presentation.__table__
# The files made for this participant's trials alone (the hearing check's sounds), shaped as
# the rows above, by presentation.
OWN_CLIPS = (
    sa.select(
        PRESENTATION.c.id,
        sa.literal("audio").label("clip_type"),
        MEDIA.c.sha256,
        MEDIA.c.extension,
        MEDIA.c.mime_type,
        MEDIA.c.duration_s,
        MEDIA.c.size,
        sa.null().label("track_sha256"),
        sa.null().label("track_extension"),
    )
    .join(MEDIA, MEDIA.c.id == PRESENTATION.c.media_id)
    .where(PRESENTATION.c.participant_id == sa.bindparam("participant"))
)


def _block_doc(definition: Definition, block_id: str, participant: Participant) -> dict[str, Any]:
    block = definition.block(block_id)
    kind = kind_of_block(block.kind)
    doc: dict[str, Any] = {
        "id": block.id,
        "kind": block.kind,
        "item_kind": kind.name,
        "title": block.title,
        "instructions": block.instructions,
        # How the runner treats the block's items, from the kind's declaration.
        "plays_media": kind.plays_media,
        "counts_progress": kind.counts_progress,
        "graded_attempts": kind.graded_attempts,
        "needs_headphones": kind.needs_headphones,
        # The runner waits for the server's decision after each answer of an adaptive block.
        "adaptive": rule_of(block) is not None,
    }
    choice_order = (participant.choice_orders or {}).get(block.id)
    doc.update(kind.block_doc(definition, block, choice_order))
    return doc


def _clip_doc(clip: sa.Row, media_url: MediaUrl) -> dict[str, Any]:
    doc = {
        "type": clip.clip_type,
        "url": media_url(MediaFile.name_of(clip.sha256, clip.extension)),
        "mime": clip.mime_type,
        "duration_s": clip.duration_s,
    }
    if clip.track_sha256 is not None:
        doc["track_url"] = media_url(MediaFile.name_of(clip.track_sha256, clip.track_extension))
    return doc


def _sequence(
    clip_ids: list[str], clips: dict[str, sa.Row], media_url: MediaUrl
) -> list[dict[str, Any]]:
    docs = [_clip_doc(clips[c], media_url) for c in clip_ids]
    if docs:
        docs[-1]["target"] = True  # the clip judged; answering waits for its end
    return docs


def _item_doc(
    p: Presentation,
    trial: Trial,
    definition: Definition,
    clips: dict[str, sa.Row],
    media_url: MediaUrl,
    answered: bool,
    level: float | None,
    own: sa.Row | None,
) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "seq": p.seq,
        "block": p.block,
        "kind": p.kind,
        "position": p.position,
        "practice": p.practice,
        "answered": answered,
    }
    block = definition.block(p.block)
    if rule_of(block) is not None and level is None:
        # An adaptive item other than the next one: its level is not decided yet (or it is
        # answered), and the browser learns nothing of the track but the next clip.
        doc["clips"] = []
        return doc
    ctx = Context(trial=trial, block=block, drawn=p.drawn, level=level)
    kind = kind_of(p.kind)
    mine = kind.own_clip(ctx) if kind.own_clips else None
    if mine is not None and own is None:
        # Not made until its attempt is due (app.services.own_clips): no clip to fetch yet.
        doc.update(kind.show(ctx, lambda ids: []))
        return doc
    if mine is not None:
        clips = {mine.id: own}  # the participant's own clip
    doc.update(kind.show(ctx, lambda ids: _sequence(ids, clips, media_url)))
    return doc


def _next_levels(
    definition: Definition, rows: list[tuple[Presentation, bool, str | None]]
) -> dict[int, float]:
    """Return the level of the next item of each adaptive block, by its seq.

    The track is recomputed from the block's answers in plan order, as the answer path does.
    """
    out: dict[int, float] = {}
    blocks = dict.fromkeys(p.block for p, _, _ in rows)
    for block_id in blocks:
        if rule_of(definition.block(block_id)) is None:
            continue
        mine = [(p, answered, response) for p, answered, response in rows if p.block == block_id]
        done = [(p.trial, p.kind, p.drawn, response) for p, answered, response in mine if answered]
        track = block_track(definition.block(block_id), outcomes(definition, block_id, done))
        upcoming = [p for p, answered, _ in mine if not answered]
        if track is not None and track.next is not None and upcoming:
            out[upcoming[0].seq] = track.next.level
    return out


def runner_document(
    session: Session, participant: Participant, media_url: MediaUrl
) -> dict[str, Any]:
    """Return the runner's view of a started session: blocks in order and every plan item."""
    definition = definition_for(participant)
    clips = {
        c.clip_id: c
        for c in session.connection().execute(CLIPS, {"experiment": participant.experiment_id})
    }
    rows = session.execute(
        sa.select(Presentation, Answer.id, Answer.response)
        .outerjoin(Answer)
        .where(Presentation.participant_id == participant.id)
        .order_by(Presentation.seq)
    ).all()
    levels = _next_levels(definition, [(p, aid is not None, response) for p, aid, response in rows])
    own = {}
    if any(p.media_id is not None for p, _, _ in rows):
        own = {
            r.id: r
            for r in session.connection().execute(OWN_CLIPS, {"participant": participant.id})
        }
    items = [
        _item_doc(
            p,
            definition.trial(p.block, p.trial),
            definition,
            clips,
            media_url,
            aid is not None,
            levels.get(p.seq),
            own.get(p.id),
        )
        for p, aid, _ in rows
    ]
    answered = sum(1 for i in items if i["answered"])
    return {
        "participant": participant.public_id,
        "status": participant.status,
        "language": definition.spec.language,
        "title": definition.spec.title,
        "blocks": [_block_doc(definition, b, participant) for b in participant.block_order or []],
        "items": items,
        "answered": answered,
        "total": len(items),
        "completion": completion_for(participant) if participant.status == "completed" else None,
        # Shown when a requirement is not met or the hearing check screened the participant out.
        "screen_out": screen_out_for(participant),
        "requirements": definition.spec.requirements.model_dump(),
        # Shown once requirements.time_limit_minutes have passed (status timed_out).
        "timed_out": timed_out_for(participant),
        # The runner counts down from this on its own monotonic clock (its wall clock may be
        # wrong); None with no limit.
        "time_left_s": seconds_left(
            participant.started_at, definition.spec.requirements.time_limit_minutes
        ),
        "head_name": definition.spec.head_name,
        "hearing_check": participant.hearing_check,
        "started_at": participant.started_at.isoformat() if participant.started_at else None,
        "speed_probe": _speed_probe(definition, clips, media_url),
        # The stored viewing-distance estimate (None until measured): a resumed session is
        # not measured again, and the runner sizes stimuli from it.
        "viewing": (
            {
                "px_per_mm": participant.px_per_mm,
                "viewing_distance_cm": participant.viewing_distance_cm,
            }
            if participant.px_per_mm is not None
            else None
        ),
    }


def _speed_probe(
    definition: Definition, clips: dict[str, sa.Row], media_url: MediaUrl
) -> dict[str, Any] | None:
    """Return the clip file the runner downloads to measure the connection, or None when the
    study asks for no ``requirements.min_mbps``.

    The largest file up to ``PROBE_MAX_BYTES``, so the measure is of a transfer long enough
    not to be one round trip, yet a slow connection is not kept waiting for a whole film
    (the smallest file when every one is larger).
    """
    if definition.spec.requirements.min_mbps is None or not clips:
        return None
    small = [c for c in clips.values() if c.size <= PROBE_MAX_BYTES]
    if small:
        biggest = max(small, key=lambda c: (c.size, c.clip_id))
    else:
        biggest = min(clips.values(), key=lambda c: (c.size, c.clip_id))
    return {
        "clip": biggest.clip_id,
        "url": media_url(MediaFile.name_of(biggest.sha256, biggest.extension)),
        "bytes": biggest.size,
    }
