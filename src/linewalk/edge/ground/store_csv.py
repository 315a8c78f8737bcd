"""The ground store's CSV exports: cells a spreadsheet will not run as formulas, written in
chunks. Split out of :mod:`linewalk.edge.ground.store`."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

CSV_CHUNK_ROWS = 1000


def _csv_cell(value: Any) -> Any:
    """A CSV cell that a spreadsheet will not run as a formula (text from robots and users)."""
    if value is None:
        return ""
    if isinstance(value, str) and value[:1] in ("=", "+", "-", "@", "\t", "\r"):
        return "'" + value
    return value


def csv_chunks(columns: Sequence[str], rows: Iterable[dict[str, Any]]) -> Iterator[str]:
    """Rows as CSV text in chunks (header: ``columns``; other keys ignored)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    writer.writeheader()
    for i, row in enumerate(rows):
        writer.writerow({k: _csv_cell(v) for k, v in row.items()})
        if i % CSV_CHUNK_ROWS == CSV_CHUNK_ROWS - 1:
            yield buf.getvalue()
            buf.seek(0)
            buf.truncate()
    yield buf.getvalue()
