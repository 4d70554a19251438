"""Configuration objects. Nothing here reads the environment: ``create_app`` does, once."""

from __future__ import annotations


class Config:
    """Defaults for a real deployment (the embedded SQLite database unless DATABASE_URL is set)."""

    SECRET_KEY: str | None = None  # create_app fills it from SECRET_KEY or the instance folder
    SQLALCHEMY_DATABASE_URI: str | None = None  # None -> sqlite file in the instance folder
    SQLALCHEMY_ENGINE_OPTIONS: dict = {"pool_pre_ping": True}
    MAX_CONTENT_LENGTH = 512 * 1024 * 1024  # media uploads; API bodies are checked separately
    MAX_ANSWER_BYTES = 64 * 1024
    SESSION_COOKIE_HTTPONLY = True
    SESSION_COOKIE_SAMESITE = "Lax"
    SESSION_COOKIE_SECURE = False  # set AVLAB_SECURE_COOKIES=1 behind HTTPS
    WTF_CSRF_TIME_LIMIT = None  # a participant may read the consent text for a long time
    RATELIMIT_STORAGE_URI = "memory://"
    RATELIMIT_HEADERS_ENABLED = True
    RATELIMIT_JOIN = "30 per minute"  # open recruitment links: guessing and minting abuse
    RATELIMIT_TOKEN_PAGES = "120 per minute"
    # A started, unfinished session counts for list assignment for this long (psiTurk's cutoff).
    ASSIGNMENT_RECENT_MINUTES = 60
    MEDIA_FOLDER: str | None = None  # None -> <instance>/media
    MAX_UPLOAD_MB = 200  # per file uploaded in the console (AVLAB_MAX_UPLOAD_MB)
    ABANDONED_MINUTES = 30  # the monitor counts a session without activity this long abandoned
    TESTING = False


class TestingConfig(Config):
    """In-memory SQLite unless a test passes its own URL; no rate limits; CSRF kept on."""

    TESTING = True
    SECRET_KEY = "testing-secret-key-not-for-production"
    SQLALCHEMY_DATABASE_URI = "sqlite://"
    RATELIMIT_ENABLED = False
