"""The evaluations a run stored, for comparing runs row by row in tests."""

from __future__ import annotations

import sqlite3
from pathlib import Path

#: the columns that make two runs equal: where each design sits, the design and its outcome
COLUMNS = "generation, idx, x, f1, f2, g, status"


def stored_rows(folder: Path, columns: str = COLUMNS) -> list[tuple]:
    """``columns`` of every row of ``folder/store.sqlite``'s evaluations, in generation order."""
    db = sqlite3.connect(str(Path(folder) / "store.sqlite"))
    try:
        return db.execute(f"SELECT {columns} FROM evaluations ORDER BY generation, idx").fetchall()
    finally:
        db.close()
