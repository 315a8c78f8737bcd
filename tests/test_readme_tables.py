"""The README's tables are what the commands print (issue 26, item 7): the steep spur's check,
the start window on a day that needs a wait, and the loaded wire's table from
``benchmarks/loaded_missions.py``. Each test runs the README's own command line (its ``--out``
moved to a temporary folder) and compares the table's rows with the rows printed, both parsed;
nothing here is a copy of a figure, so a change that moves them fails until the README is
refreshed from the tool."""

from __future__ import annotations

import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from linewalk.edge.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: a stretch row of `linewalk check`: from[-to] m, span, kind, reason
CHECK_ROW = re.compile(r"^\s+(\d+(?:-\d+)?) m\s+(#\S+)\s+([a-z_]+)\s+(.+?)\s*$", re.MULTILINE)
#: a start row of `linewalk window`
WINDOW_ROW = re.compile(
    r"^\d{4}-\d\d-\d\dT(\d\d:\d\d)\S*\s+(yes|no)\s+(\d+)\s+([\d.]+) Wh\s+([\d.]+) °C"
    r"\s+([\d.]+) °C\s+(-?[\d.]+) °C\s+(\S+)\s*$",
    re.MULTILINE,
)


def readme_text() -> str:
    return README.read_text(encoding="utf-8")


def cell(text: str) -> str:
    """A table cell as the tool writes it: hyphens for en dashes, one space, no markup."""
    return " ".join(text.replace("–", "-").replace("\\|", "|").replace("`", "").split())


def table_after(text: str, marker: str) -> list[list[str]]:
    """The rows (cells) of the first markdown table after ``marker``, without its header."""
    rest = text[text.index(marker) :]
    lines = rest.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[first + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([cell(c) for c in line.strip().strip("|").split(" | ")])
    assert rows, f"no table after {marker!r}"
    return rows


def readme_command(text: str, start: str, out_dir: Path) -> list[str]:
    """The README's command line that begins with ``start``, as argv for ``main`` (without
    ``linewalk``), its ``--out`` in ``out_dir`` and no plots."""
    found = re.search(rf"^{re.escape(start)}[^\n]*$", text, re.MULTILINE)
    assert found, f"the README has no line {start!r}"
    argv = shlex.split(found.group(0), comments=True)[1:]
    argv[argv.index("--out") + 1] = str(out_dir)
    return [*argv, "--no-plots"]


def test_the_table_reader_sees_a_changed_row():
    text = "x\n\n| a | b |\n|---|---|\n| 1–2 | `c` |\n| 3 | d \\| e |\n\nafter\n| z |\n"
    assert table_after(text, "x") == [["1-2", "c"], ["3", "d | e"]]
    assert CHECK_ROW.findall("      1719 m         #S4-#S5        thermal_stop     flange limit\n")


@pytest.mark.slow
def test_the_steep_spur_table_is_what_check_prints(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    text = readme_text()
    argv = readme_command(text, "linewalk check examples/steep-spur.toml", tmp_path)
    assert main(argv) == 4
    out = capsys.readouterr().out
    printed = [list(row) for row in CHECK_ROW.findall(out)]
    rows = table_after(text, "linewalk check examples/steep-spur.toml")
    shown = [
        [span_range, span, kind.replace(" ", "_"), why] for span_range, span, kind, why in rows
    ]
    assert shown == printed
    twin = re.search(r"twin run: (.*)$", out, re.MULTILINE)
    assert twin is not None
    assert f"twin run: {twin.group(1)}" in " ".join(text.split())


@pytest.mark.slow
def test_the_window_table_is_what_window_prints_on_a_day_that_needs_a_wait(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(ROOT)
    text = readme_text()
    argv = readme_command(text, "linewalk window examples/paper-field-hot-day.toml", tmp_path)
    assert main([*argv, "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    printed = [list(row) for row in WINDOW_ROW.findall(out)]
    rows = table_after(text, "linewalk window examples/paper-field-hot-day.toml")
    shown = [[*row[:7], row[7].replace(" ", "_")] for row in rows]
    assert shown == printed
    assert {"yes", "no"} <= {row[1] for row in printed}  # a day with a wait, and a way out
    verdict = re.search(r"^(\d+ of \d+ starts need no thermal stop; [^(]*\([^)]*\))", out, re.M)
    assert verdict is not None and f"`{verdict.group(1)}`" in " ".join(text.split())


#: the README's names of the benchmark's missions
LOADED_MISSIONS = {
    "reference, 40 kg, 38 °C": "reference",
    "long descent, 58 kg, 40 °C": "long-descent-heavy",
}


def loaded_rows(out: str) -> list[list[str]]:
    """The benchmark's rows (paper's strategy) in the README's columns."""
    rows = []
    for line in out.splitlines():
        cells = [cell(c) for c in line.strip().strip("|").split(" | ")]
        if len(cells) != 13 or cells[2] != "paper":
            continue
        stops = re.fullmatch(r"(\d+) \((\d+)\)", cells[9])
        assert stops is not None, cells[9]
        count, seconds = stops.groups()
        shown_stops = count if count == "0" else f"{count} ({seconds} s)"
        rows.append(
            [cells[0], cells[1], cells[4], cells[5], cells[7], cells[8], shown_stops, cells[10]]
        )
    return rows


@pytest.mark.slow
def test_the_loaded_wire_table_is_what_the_benchmark_prints(capsys):
    spec = importlib.util.spec_from_file_location(
        "loaded_missions", ROOT / "benchmarks" / "loaded_missions.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--strategies", "paper"]) == 0
    printed = loaded_rows(capsys.readouterr().out)
    rows = table_after(readme_text(), "python benchmarks/loaded_missions.py")
    shown = [[LOADED_MISSIONS[row[0]], *row[1:]] for row in rows]
    assert shown == printed
    assert len(printed) == 4
