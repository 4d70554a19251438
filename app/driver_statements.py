"""Core statements compiled once and run on the DBAPI cursor of a session's connection.

For the answer path only (``app.services.answers``): SQLAlchemy's execution of a compiled
statement (its execution context, parameter processing per call, the result's metadata from
``cursor.description``, which psycopg builds column by column) cost about a third of an
answer's CPU in the app, more than the database driver's own work (``bench/profile_answer.py``;
docs/performance.md). What stays SQLAlchemy's: the statement is written and compiled by it,
for the connection's dialect, and every bind and result value goes through the column type's
own processors, so the values are the ones ``Connection.execute`` would send and return; the
statement runs in the session's transaction, on its connection; driver errors come out as
SQLAlchemy's exceptions (``IntegrityError``, ``OperationalError``...), with a connection the
database dropped invalidated, as ``Connection.execute`` does. What is given up: engine events
(``before_cursor_execute``) do not see these statements, and only plain bound parameters are
supported (no expanding ``IN``, no literal execution), which ``DriverStatement`` checks when it
compiles.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import sqlalchemy as sa
from sqlalchemy.engine import Dialect
from sqlalchemy.sql.expression import Executable

Processor = Callable[[Any], Any] | None


@dataclass(frozen=True)
class _Compiled:
    """A statement's SQL for one dialect, with its parameters' order and value processors."""

    sql: str
    names: tuple[str, ...]  # the bound parameters, in the order a positional style wants
    positional: bool
    binds: tuple[Processor, ...]  # per name
    given: dict[str, Any]  # the values the statement carries itself (``.values(status=...)``)
    results: tuple[Processor, ...]  # per result column
    returns_rows: bool


class DriverStatement:
    """A Core statement run on the DBAPI cursor; compiled once per dialect, on first use."""

    def __init__(self, statement: Executable) -> None:
        self.statement = statement
        self._compiled: dict[Dialect, _Compiled] = {}

    def _compile(self, dialect: Dialect) -> _Compiled:
        compiled = self.statement.compile(dialect=dialect)
        unplain = [
            name
            for name, bind in compiled.binds.items()
            if bind.expanding or bind.literal_execute or name in compiled.escaped_bind_names
        ]
        if unplain:
            raise ValueError(
                f"DriverStatement takes only plainly named bound parameters, not {unplain}"
            )
        positional = bool(compiled.positional)
        names = tuple(compiled.positiontup or ()) if positional else tuple(compiled.binds)
        binds = tuple(
            compiled.binds[name].type.dialect_impl(dialect).bind_processor(dialect)
            for name in names
        )
        given = {
            name: compiled.binds[name].effective_value
            for name in names
            if not compiled.binds[name].required
        }
        columns = getattr(self.statement, "exported_columns", ())
        results = tuple(
            column.type.dialect_impl(dialect).result_processor(dialect, None) for column in columns
        )
        return _Compiled(str(compiled), names, positional, binds, given, results, bool(columns))

    def _for(self, dialect: Dialect) -> _Compiled:
        compiled = self._compiled.get(dialect)
        if compiled is None:
            compiled = self._compiled[dialect] = self._compile(dialect)
        return compiled

    def sql(self, dialect: Dialect) -> str:
        """Return the SQL text this statement runs as on ``dialect``."""
        return self._for(dialect).sql

    def execute(self, connection: sa.Connection, params: Mapping[str, Any]) -> list[tuple]:
        """Run the statement with ``params`` on ``connection``'s DBAPI cursor, in its
        transaction; return its rows (empty for a statement that returns none), each value
        processed by its column's type."""
        dialect = connection.dialect
        compiled = self._for(dialect)
        if compiled.given:
            params = compiled.given | dict(params)
        values = [
            params[name] if process is None else process(params[name])
            for name, process in zip(compiled.names, compiled.binds, strict=True)
        ]
        bound: Any = (
            values if compiled.positional else dict(zip(compiled.names, values, strict=True))
        )
        dbapi_connection = connection.connection
        cursor = dbapi_connection.cursor()
        try:
            cursor.execute(compiled.sql, bound)
            rows = cursor.fetchall() if compiled.returns_rows else []
        except dialect.loaded_dbapi.Error as error:
            raise _sqlalchemy_error(connection, compiled.sql, bound, error, cursor) from error
        finally:
            cursor.close()
        if not any(compiled.results):
            return rows
        return [
            tuple(
                value if process is None else process(value)
                for value, process in zip(row, compiled.results, strict=True)
            )
            for row in rows
        ]


def _sqlalchemy_error(
    connection: sa.Connection, sql: str, params: Any, error: Exception, cursor: Any
) -> sa.exc.DBAPIError:
    """Return the SQLAlchemy exception ``Connection.execute`` would raise for a driver error,
    invalidating the connection first when the error means the database dropped it."""
    dialect = connection.dialect
    dropped = dialect.is_disconnect(error, connection.connection.dbapi_connection, cursor)
    if dropped:
        connection.invalidate(error)
    return sa.exc.DBAPIError.instance(
        sql,
        params,
        error,
        dialect.loaded_dbapi.Error,
        connection_invalidated=dropped,
        dialect=dialect,
    )
