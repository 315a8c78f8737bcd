"""Tower ledger CSV reader: the edge between ledger files and `LineSection`.

A ledger is a CSV file with one row per tower in travel order. Lines whose first non-blank
character is `#` are comments (cite the ledger's source there); blank lines are skipped. The
accepted columns and their meaning are listed in `LEDGER_COLUMNS`. Span quantities on a row
describe the span that *starts* at that row's tower, so they must be blank on the last row, and
so must `span_length_m`: nothing in a ledger is silently ignored.

Every problem raises `LedgerError` naming the file, the line number (counting every line of the
file, comments included), the tower, the column, the value with its unit and what was expected.
"""

from __future__ import annotations

import csv
import difflib
import math
import os
from dataclasses import dataclass

from linewalk.core.line import catenary
from linewalk.core.line.section import LineSection, TowerRecord

LEDGER_COLUMNS: dict[str, tuple[str, str]] = {
    "tower_id": ("-", "tower identifier, unique in the file (required)"),
    "chainage_m": ("m", "horizontal position of the tower, strictly increasing"),
    "span_length_m": ("m", "horizontal distance to the next tower; blank on the last row"),
    "attachment_elevation_m": ("m", "elevation of the ground-wire attachment point (required)"),
    "catenary_constant_m": ("m", "catenary constant c = H/w of the span starting here"),
    "horizontal_tension_n": ("N", "horizontal tension H of the span starting here"),
    "wire_weight_n_per_m": ("N/m", "wire weight per length w of that span"),
    "wire_mass_kg_per_m": ("kg/m", "wire mass per length of that span (w = m·g)"),
}
"""Accepted column name -> (unit, meaning). Give either `chainage_m` or `span_length_m` (both
only if they agree); either `catenary_constant_m`, or `horizontal_tension_n` with exactly one of
`wire_weight_n_per_m` / `wire_mass_kg_per_m`."""

CHAINAGE_TOLERANCE_M = 1e-6
"""Largest disagreement [m] allowed between span_length_m and the chainage_m difference."""

_SPAN_COLUMNS = (
    "catenary_constant_m",
    "horizontal_tension_n",
    "wire_weight_n_per_m",
    "wire_mass_kg_per_m",
)


class LedgerError(ValueError):
    """A tower ledger that cannot be turned into a line section."""


@dataclass(frozen=True)
class _Row:
    source: str
    line: int
    cells: dict[str, str]

    @property
    def tower_id(self) -> str:
        return self.cells["tower_id"]

    def fail(self, column: str, expected: str) -> LedgerError:
        unit = LEDGER_COLUMNS[column][0]
        return LedgerError(
            f"{self.source}: line {self.line} (tower {self.tower_id!r}): column {column!r} = "
            f"{self.cells.get(column, '')!r} [{unit}]: expected {expected}"
        )

    def number(self, column: str, *, positive: bool = False) -> float:
        raw = self.cells.get(column, "")
        kind = f"a {'positive' if positive else 'finite'} number [{LEDGER_COLUMNS[column][0]}]"
        if raw == "":
            raise self.fail(column, kind + ", found an empty cell")
        try:
            value = float(raw)
        except ValueError:
            raise self.fail(column, kind) from None
        if not math.isfinite(value) or (positive and value <= 0.0):
            raise self.fail(column, kind)
        return value


def _header_problems(names: list[str]) -> list[str]:
    """What is wrong with a ledger's header: unknown (with a did-you-mean) and duplicate
    columns, the span columns' choices, missing required columns; with the columns found and
    accepted when anything is."""
    problems: list[str] = []
    for name in names:
        if name not in LEDGER_COLUMNS:
            close = difflib.get_close_matches(name, LEDGER_COLUMNS, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            problems.append(f"unknown column {name!r}{hint}")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        problems.append(f"duplicate column(s) {', '.join(map(repr, dupes))}")
    have = set(names)
    missing = [n for n in ("tower_id", "attachment_elevation_m") if n not in have]
    if not have & {"chainage_m", "span_length_m"}:
        missing.append("chainage_m or span_length_m")
    _span_column_problems(have, problems, missing)
    if missing:
        problems.append(f"missing required column(s): {'; '.join(missing)}")
    if problems:
        problems.append(
            f"columns found: {', '.join(map(repr, names))}; accepted: {', '.join(LEDGER_COLUMNS)}"
        )
    return problems


def _span_column_problems(have: set[str], problems: list[str], missing: list[str]) -> None:
    """The wire's columns: a catenary constant, or a tension with a weight or a mass (one of
    the two), not both ways (appended to ``problems`` and ``missing``)."""
    if "catenary_constant_m" in have:
        extra = [n for n in _SPAN_COLUMNS[1:] if n in have]
        if extra:
            problems.append(
                f"give either 'catenary_constant_m' or tension with weight/mass, "
                f"not both (also found {', '.join(map(repr, extra))})"
            )
        return
    if "horizontal_tension_n" not in have:
        missing.append("catenary_constant_m or horizontal_tension_n")
    weights = [n for n in _SPAN_COLUMNS[2:] if n in have]
    if not weights:
        missing.append("wire_weight_n_per_m or wire_mass_kg_per_m")
    elif len(weights) == 2:
        problems.append("give either 'wire_weight_n_per_m' or 'wire_mass_kg_per_m', not both")


def _span_constant_m(row: _Row) -> float:
    if "catenary_constant_m" in row.cells:
        return row.number("catenary_constant_m", positive=True)
    tension = row.number("horizontal_tension_n", positive=True)
    if "wire_weight_n_per_m" in row.cells:
        weight = row.number("wire_weight_n_per_m", positive=True)
        return catenary.catenary_constant_from_weight_m(tension, weight)
    mass = row.number("wire_mass_kg_per_m", positive=True)
    return catenary.catenary_constant_from_mass_m(tension, mass)


def _read_rows(text: str, source_name: str) -> list[_Row]:
    """The ledger's tower rows, each checked for its cell count and a unique tower id."""
    lines = [
        (n, ln)
        for n, ln in enumerate(text.splitlines(), start=1)
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise LedgerError(
            f"{source_name}: no header line found (the file is empty or all comments)"
        )
    header_line, header_text = lines[0]
    names = [c.strip() for c in next(csv.reader([header_text]))]
    problems = _header_problems(names)
    if problems:
        raise LedgerError(f"{source_name}: line {header_line}: " + "; ".join(problems))

    rows: list[_Row] = []
    first_line: dict[str, int] = {}
    for n, ln in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([ln]))]
        if len(cells) != len(names):
            raise LedgerError(
                f"{source_name}: line {n}: expected {len(names)} cells "
                f"({', '.join(names)}), found {len(cells)}: {ln!r}"
            )
        row = _Row(source_name, n, dict(zip(names, cells, strict=True)))
        if not row.tower_id:
            raise row.fail("tower_id", "a non-empty tower identifier")
        if row.tower_id in first_line:
            raise row.fail(
                "tower_id",
                f"a unique tower identifier; already used on line {first_line[row.tower_id]}",
            )
        first_line[row.tower_id] = n
        rows.append(row)
    if len(rows) < 2:
        raise LedgerError(
            f"{source_name}: found {len(rows)} tower row(s); a line section needs at least 2 towers"
        )
    return rows


def _next_chainage_m(rows: list[_Row], k: int, chainage: float) -> float:
    """The chainage of tower ``k + 1`` from tower ``k``'s span length (checked against the next
    tower's own chainage where the ledger has both)."""
    row, nxt = rows[k], rows[k + 1]
    length = row.number("span_length_m", positive=True)
    if "chainage_m" not in row.cells:
        return chainage + length
    nxt_chainage = nxt.number("chainage_m")
    if abs(nxt_chainage - chainage - length) > CHAINAGE_TOLERANCE_M:
        raise row.fail(
            "span_length_m",
            f"{nxt_chainage - chainage!r} m, the chainage_m"
            f" difference to tower {nxt.tower_id!r} (line {nxt.line}), "
            f"within {CHAINAGE_TOLERANCE_M} m",
        )
    return chainage


def parse_ledger(text: str, source_name: str = "<ledger>") -> LineSection:
    """Line section from ledger CSV `text`; `source_name` labels error messages."""
    rows = _read_rows(text, source_name)
    towers: list[TowerRecord] = []
    chainage = 0.0
    for k, row in enumerate(rows):
        last = k == len(rows) - 1
        if "chainage_m" in row.cells:
            value = row.number("chainage_m")
            if towers and not value > towers[-1].chainage_m:
                prev = rows[k - 1]
                raise row.fail(
                    "chainage_m",
                    f"more than {towers[-1].chainage_m!r} m (tower "
                    f"{prev.tower_id!r}, line {prev.line}); chainage "
                    f"must increase strictly in travel order",
                )
            chainage = value
        if last:
            for col in ("span_length_m", *_SPAN_COLUMNS):
                if row.cells.get(col, "") != "":
                    raise row.fail(col, "a blank cell: the last tower starts no span")
            c = None
        else:
            c = _span_constant_m(row)
        elevation = row.number("attachment_elevation_m")
        towers.append(TowerRecord(row.tower_id, chainage, elevation, c))
        if "span_length_m" in row.cells and not last:
            chainage = _next_chainage_m(rows, k, chainage)
    try:  # a span no real line has (section.span_problems), named by its towers
        return LineSection.from_towers(towers)
    except ValueError as error:
        raise LedgerError(f"{source_name}: {error}") from None


def load_ledger(path: str | os.PathLike[str]) -> LineSection:
    """Line section from the tower ledger CSV file at `path` (UTF-8, optional BOM)."""
    with open(path, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        from linewalk.core.params.presets import not_utf8

        raise LedgerError(f"{os.fspath(path)}: {not_utf8(error)}") from None
    return parse_ledger(text, os.fspath(path))
