"""A sweep's results table, ``OUT/results.sqlite`` (table ``runs``, one row per run), and its
Parquet copy when pyarrow is installed.

The table is the sweep's record of what finished: each run's row is committed once its files
are in place, so a killed sweep loses at most the runs in flight. Columns are added as rows
bring them (``ALTER TABLE``): the run's name, ``status`` (``ok`` or ``failed``) and ``error``,
the swept values, then the scores; every timing column ends in ``_s``.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["FIRST_COLUMNS", "ResultsTable", "write_parquet"]

#: The columns every row has, first.
FIRST_COLUMNS = ("run", "status", "error")


class ResultsTable:
    """The ``runs`` table of the SQLite file ``path`` (created if missing)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._db = sqlite3.connect(path)
        self._db.execute('CREATE TABLE IF NOT EXISTS runs ("run" PRIMARY KEY, "status", "error")')
        self._db.commit()

    def close(self) -> None:
        """Close the file (``contextlib.closing`` does it after a ``with``)."""
        self._db.close()

    def columns(self) -> list[str]:
        """The table's columns, in order."""
        return [row[1] for row in self._db.execute("PRAGMA table_info(runs)")]

    def finished(self) -> set[str]:
        """The names of the runs that finished without error."""
        return {row[0] for row in self._db.execute("SELECT run FROM runs WHERE status = 'ok'")}

    def record(self, row: Mapping[str, Any]) -> None:
        """Insert or replace ``row`` (its ``run`` is the key) and commit."""
        known = set(self.columns())
        with self._db:
            for column in row:
                if column not in known:
                    self._db.execute(f"ALTER TABLE runs ADD COLUMN {_quoted(column)}")
            names = ", ".join(_quoted(c) for c in row)
            marks = ", ".join("?" for _ in row)
            self._db.execute(
                f"INSERT OR REPLACE INTO runs ({names}) VALUES ({marks})", list(row.values())
            )

    def rows(self, runs: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Every row (or those of ``runs``, in that order) as ``{column: value}``."""
        columns = self.columns()
        query = f"SELECT {', '.join(_quoted(c) for c in columns)} FROM runs"
        found = {row[0]: dict(zip(columns, row, strict=True)) for row in self._db.execute(query)}
        if runs is None:
            return sorted(found.values(), key=lambda row: str(row["run"]))
        return [found[name] for name in runs if name in found]


def _quoted(column: str) -> str:
    """A column name as an SQL identifier (dotted configuration keys included)."""
    return '"' + column.replace('"', '""') + '"'


def write_parquet(rows: list[dict[str, Any]], path: Path) -> bool:
    """Write ``rows`` to the Parquet file ``path`` when pyarrow is installed (a column mixing
    integers and floats is written as floats, one mixing other types as text); whether it was
    written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    columns = list(dict.fromkeys(key for row in rows for key in row))
    data: dict[str, list[Any]] = {c: [row.get(c) for row in rows] for c in columns}
    for column, values in data.items():
        kinds = {type(v) for v in values if v is not None}
        if kinds == {int, float}:
            data[column] = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:  # e.g. "none" and 10 swept together: text
            data[column] = [None if v is None else str(v) for v in values]
    pq.write_table(pa.table(data), path)
    return True
