"""Keep participant tokens out of every log line, whoever writes it.

A log record factory (process-wide, so it covers Flask's, waitress's, gunicorn's access log
and SQLAlchemy's loggers alike) formats each message once and replaces the tokens in it:
personal and open-link paths, the API's token header, the join cookie. Answers, demographics
and SQL parameters are kept out at their source instead: avlab never logs a request body, and
the database engine is created with ``hide_parameters`` so a failing statement is logged
without its values.
"""

from __future__ import annotations

import logging
import re
import traceback
from typing import Any

REDACTED = "[redacted]"
PATTERNS = (
    re.compile(r"(/(?:p|join)/)[A-Za-z0-9_-]{6,}"),
    re.compile(r"((?:X-Avlab-Token|avlab_join_\d+)[\"']?\s*[:=]\s*[\"']?)[A-Za-z0-9_-]+", re.I),
    re.compile(r"(\btoken[\"']?\s*[:=]\s*[\"']?)[A-Za-z0-9_-]{6,}", re.I),
)
_installed = False


def redact(text: str) -> str:
    """Return the text with every participant token replaced by ``[redacted]``."""
    for pattern in PATTERNS:
        text = pattern.sub(lambda m: m.group(1) + REDACTED, text)
    return text


def install() -> None:
    """Redact every log record created from now on in this process (once)."""
    global _installed
    if _installed:
        return
    _installed = True
    previous = logging.getLogRecordFactory()

    def factory(*args: Any, **kwargs: Any) -> logging.LogRecord:
        record = previous(*args, **kwargs)
        try:
            message = record.getMessage()
        except Exception:  # a malformed call: leave it to logging to report
            return record
        record.msg, record.args = redact(message), None
        if record.exc_info and not record.exc_text:
            text = "".join(traceback.format_exception(*record.exc_info))
            record.exc_text = redact(text).rstrip("\n")
            record.exc_info = None
        return record

    logging.setLogRecordFactory(factory)
