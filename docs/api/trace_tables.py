"""The trace page's tables (docs/api/trace.md), generated from the code's own tables
(:mod:`linewalk.running.sim.record`: ``SIGNAL_UNITS``, ``SIGNAL_DESCRIPTIONS``, ``CODE_NAMES``),
so that the page says what the simulator writes. The tables are in the page (readable without
building the docs); ``tests/test_api.py`` fails when they drift, and

    PYTHONPATH=src python docs/api/trace_tables.py

writes them again between their markers.
"""

from __future__ import annotations

import re
from pathlib import Path

from linewalk.running.sim.record import CODE_NAMES, SIGNAL_DESCRIPTIONS, SIGNAL_UNITS

PAGE = Path(__file__).with_name("trace.md")
#: each table's name → (begin marker, end marker) in the page
MARKERS = {
    "columns": ("<!-- trace-columns: begin -->", "<!-- trace-columns: end -->"),
    "codes": ("<!-- trace-codes: begin -->", "<!-- trace-codes: end -->"),
}


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def columns_table() -> str:
    """One row per trace column, in the order of trace.csv: name, unit, meaning."""
    rows = ["| column | unit | meaning |", "|---|---|---|"]
    for name, unit in SIGNAL_UNITS.items():
        shown = "code, below" if name in CODE_NAMES else unit
        rows.append(f"| `{name}` | {_cell(shown)} | {_cell(SIGNAL_DESCRIPTIONS[name])} |")
    return "\n".join(rows)


def codes_table() -> str:
    """One row per code of each integer-coded column: column, code, name."""
    rows = ["| column | code | name |", "|---|---:|---|"]
    for signal, names in CODE_NAMES.items():
        rows += [f"| `{signal}` | {code} | `{name}` |" for code, name in sorted(names.items())]
    return "\n".join(rows)


TABLES = {"columns": columns_table, "codes": codes_table}


def with_tables(page: str) -> str:
    """``page`` with each table written afresh between its markers."""
    for name, (begin, end) in MARKERS.items():
        pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
        if not pattern.search(page):
            raise ValueError(f"{PAGE}: no {begin} … {end} markers")
        text = f"{begin}\n{TABLES[name]()}\n{end}"
        page = pattern.sub(lambda _, text=text: text, page)
    return page


if __name__ == "__main__":
    PAGE.write_text(with_tables(PAGE.read_text(encoding="utf-8")), encoding="utf-8")
    print(f"wrote {PAGE}")
