"""The OpenAPI 3.1 description of the participant API (kept true by tests/integration)."""

from __future__ import annotations

from typing import Any

from avlab_core.export_contract import EVENT_KINDS
from avlab_core.kinds import KINDS

ERROR = {"$ref": "#/components/schemas/Error"}


def _errors(*codes: int) -> dict[str, Any]:
    return {
        str(c): {"description": "refused", "content": {"application/json": {"schema": ERROR}}}
        for c in codes
    }


def openapi_document() -> dict[str, Any]:
    """Return the OpenAPI document as a dict."""
    token = [{"participantToken": []}]
    return {
        "openapi": "3.1.0",
        "info": {
            "title": "avlab participant API",
            "version": "1",
            "description": "What the participant runner talks to. Every error is "
            "`{error, message}`; nothing is changed by a refused request. A 503 "
            "(`unavailable`, with Retry-After) means the database could not be reached: "
            "send the same request again, an answer is stored once. A 410 (`study_closed`) "
            "means the study was archived (or, for a session not begun, closed): nothing more "
            "is taken; the participant's page says so in the study's language.",
        },
        "paths": {
            "/api/session": {
                "get": {
                    "operationId": "getSession",
                    "security": token,
                    "summary": "The runner's document: blocks, the stored plan, progress.",
                    "responses": {
                        "200": {
                            "description": "the session",
                            "content": {
                                "application/json": {
                                    "schema": {"$ref": "#/components/schemas/Session"}
                                }
                            },
                        },
                        **_errors(404, 409, 410, 503),
                    },
                }
            },
            "/api/answers": {
                "post": {
                    "operationId": "postAnswer",
                    "security": token,
                    "summary": "Store one answer; the same idempotency_key is stored once.",
                    "requestBody": {
                        "required": True,
                        "content": {
                            "application/json": {"schema": {"$ref": "#/components/schemas/Answer"}}
                        },
                    },
                    "responses": {
                        "201": {
                            "description": "stored now",
                            "content": {
                                "application/json": {
                                    "schema": {"$ref": "#/components/schemas/Stored"}
                                }
                            },
                        },
                        "200": {
                            "description": "stored before (a retry)",
                            "content": {
                                "application/json": {
                                    "schema": {"$ref": "#/components/schemas/Stored"}
                                }
                            },
                        },
                        **_errors(400, 403, 404, 409, 410, 413, 422, 429, 503),
                    },
                }
            },
            "/api/events": {
                "post": {
                    "operationId": "postEvent",
                    "security": token,
                    "summary": "Report a playback problem or another client event.",
                    "requestBody": {
                        "required": True,
                        "content": {
                            "application/json": {"schema": {"$ref": "#/components/schemas/Event"}}
                        },
                    },
                    "responses": {
                        "201": {
                            "description": "stored",
                            "content": {"application/json": {"schema": {"type": "object"}}},
                        },
                        **_errors(400, 403, 404, 410, 413, 422, 429, 503),
                    },
                }
            },
            "/api/viewing_distance": {
                "post": {
                    "operationId": "postViewingDistance",
                    "security": token,
                    "summary": "Store the viewing-distance estimate from the card's width and "
                    "the blind-spot sweeps (CSS pixels); the server computes it and returns it.",
                    "requestBody": {
                        "required": True,
                        "content": {
                            "application/json": {
                                "schema": {"$ref": "#/components/schemas/ViewingMeasures"}
                            }
                        },
                    },
                    "responses": {
                        "201": {
                            "description": "stored",
                            "content": {
                                "application/json": {
                                    "schema": {
                                        "type": "object",
                                        "properties": {
                                            "px_per_mm": {"type": "number"},
                                            "viewing_distance_cm": {"type": ["number", "null"]},
                                            "stored": {"type": "boolean"},
                                        },
                                    }
                                }
                            },
                        },
                        **_errors(400, 403, 404, 409, 410, 413, 422, 429, 503),
                    },
                }
            },
            "/api/openapi.json": {
                "get": {
                    "operationId": "getOpenApi",
                    "summary": "This document.",
                    "responses": {
                        "200": {
                            "description": "the document",
                            "content": {"application/json": {"schema": {"type": "object"}}},
                        }
                    },
                }
            },
        },
        "components": {
            "securitySchemes": {
                "participantToken": {"type": "apiKey", "in": "header", "name": "X-Avlab-Token"}
            },
            "schemas": {
                "ViewingMeasures": {
                    "type": "object",
                    "required": ["card_width_px"],
                    "properties": {
                        "card_width_px": {"type": "number", "exclusiveMinimum": 0},
                        "blind_spot_px": {
                            "type": "array",
                            "items": {"type": "number", "exclusiveMinimum": 0},
                        },
                    },
                },
                "Error": {
                    "type": "object",
                    "required": ["error", "message"],
                    "properties": {"error": {"type": "string"}, "message": {"type": "string"}},
                },
                "Session": {
                    "type": "object",
                    "required": ["participant", "status", "blocks", "items", "answered", "total"],
                    "properties": {
                        "participant": {"type": "string"},
                        "status": {"enum": ["started", "completed"]},
                        "language": {"type": "string"},
                        "blocks": {"type": "array", "items": {"type": "object"}},
                        "items": {"type": "array", "items": {"$ref": "#/components/schemas/Item"}},
                        "answered": {"type": "integer"},
                        "total": {"type": "integer"},
                        "completion": {"type": ["object", "null"]},
                    },
                },
                "Item": {
                    "type": "object",
                    "required": ["seq", "block", "kind", "position", "practice", "answered"],
                    "properties": {
                        "seq": {"type": "integer"},
                        "block": {"type": "string"},
                        "kind": {"enum": list(KINDS)},
                        "position": {"type": "integer"},
                        "practice": {"type": "boolean"},
                        "answered": {"type": "boolean"},
                        "clips": {"type": "array", "items": {"type": "object"}},
                        "sides": {"type": "array", "items": {"type": "object"}},
                        "question": {"type": "object"},
                    },
                },
                "Answer": {
                    "type": "object",
                    "required": ["idempotency_key", "seq"],
                    "properties": {
                        "idempotency_key": {"type": "string", "pattern": "^[A-Za-z0-9_-]{8,64}$"},
                        "seq": {"type": "integer", "minimum": 0},
                        "response": {
                            "type": ["string", "number", "object", "null"],
                            "description": "a choice id, A/B, a rating, the answer, or "
                            "(MUSHRA) an object of scores by condition id",
                        },
                        "rt_ms": {"type": ["number", "null"], "minimum": 0},
                        "replays": {"type": "integer", "minimum": 0},
                        "timed_out": {"type": "boolean"},
                        "presented_at": {"type": ["string", "null"], "format": "date-time"},
                        "answered_at": {"type": ["string", "null"], "format": "date-time"},
                        "sent_at": {"type": ["string", "null"], "format": "date-time"},
                        "playback": {"$ref": "#/components/schemas/Playback"},
                        "exposures": {
                            "type": ["integer", "null"],
                            "minimum": 0,
                            "description": "times the target began to play before the answer",
                        },
                        "interrupted": {
                            "type": ["boolean", "null"],
                            "description": "a reload or resume, the page hidden or an "
                            "overlay over the trial happened during it",
                        },
                        "paused_ms": {
                            "type": ["number", "null"],
                            "minimum": 0,
                            "description": "ms of the trial the page was hidden, under an "
                            "overlay or waiting for media (left out of rt_ms)",
                        },
                    },
                },
                "Playback": {
                    "type": "object",
                    "properties": {
                        "onset_lag_ms": {"type": ["number", "null"]},
                        "played_to_end": {"type": ["boolean", "null"]},
                        "stalls": {"type": ["integer", "null"], "minimum": 0},
                        "autoplay_blocked": {"type": ["boolean", "null"]},
                        "media_error": {"type": ["string", "null"]},
                        "events": {"type": "array"},
                    },
                },
                "Stored": {
                    "type": "object",
                    "required": [
                        "answer_id",
                        "seq",
                        "stored",
                        "duplicate",
                        "answered",
                        "total",
                        "completed",
                    ],
                    "properties": {
                        "answer_id": {"type": "integer"},
                        "seq": {"type": "integer"},
                        "stored": {"type": "boolean"},
                        "duplicate": {"type": "boolean"},
                        "answered": {"type": "integer"},
                        "total": {"type": "integer"},
                        "completed": {"type": "boolean"},
                        "completion": {"type": ["object", "null"]},
                        "status": {
                            "enum": ["started", "completed", "screened_out", "timed_out"],
                            "description": "the session's state after this answer",
                        },
                    },
                },
                "Event": {
                    "type": "object",
                    "required": ["kind"],
                    "properties": {
                        "kind": {"enum": list(EVENT_KINDS)},
                        "seq": {"type": ["integer", "null"]},
                        "detail": {"type": ["object", "null"]},
                        "key": {
                            "type": ["string", "null"],
                            "pattern": "^[A-Za-z0-9_-]{8,64}$",
                            "description": "the browser's key: an event sent again is stored once",
                        },
                        "at": {
                            "type": ["string", "null"],
                            "format": "date-time",
                            "description": "when it happened (browser clock; moved by sent_at)",
                        },
                        "sent_at": {"type": ["string", "null"], "format": "date-time"},
                    },
                },
            },
        },
    }
