"""The README's commands work as written (issue 26): the environment is activated before the
first bare ``linewalk`` or ``python``, and every ``linewalk`` command it names exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ACTIVATE = ". .venv/bin/activate"
#: a bare command (not `.venv/bin/…`, not `make …`) in a code block's line or an inline span
BARE = re.compile(r"(?:^|`|\(= `)(?:PYTHONPATH=\S+ )?(linewalk|python|pytest) ", re.MULTILINE)


def first_bare_command(text: str) -> int:
    """The offset of the first bare linewalk/python/pytest command in ``text`` (-1: none)."""
    found = BARE.search(text)
    return -1 if found is None else found.start()


def test_the_readme_activates_the_environment_before_its_first_bare_command():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert ACTIVATE in text
    first = first_bare_command(text)
    assert first > text.index(ACTIVATE), text[first : first + 80]


def test_the_order_check_sees_a_command_before_the_activation():
    assert first_bare_command("Run `linewalk check x.toml`.\n\n. .venv/bin/activate\n") == 4
    assert first_bare_command("```sh\npython examples/quickstart.py\n```\n") == 6
    assert first_bare_command("`.venv/bin/linewalk ground serve` and `make demo`") == -1


def readme_code(text: str) -> str:
    """The README's code: its fenced blocks and inline spans, one per line."""
    blocks = re.findall(r"^```[a-z]*\n(.*?)^```", text, re.DOTALL | re.MULTILINE)
    prose = re.sub(r"^```[a-z]*\n.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)
    return "\n".join(blocks + re.findall(r"`([^`\n]+)`", prose))


def test_every_linewalk_command_the_readme_names_exists(capsys):
    from linewalk.edge.cli.main import main

    code = readme_code((ROOT / "README.md").read_text(encoding="utf-8"))
    code = code.replace("import linewalk as", "")  # the Python API's import, not a command
    named = set(re.findall(r"(?:^|[\s/;(])linewalk ([a-z][a-z-]*)", code, re.MULTILINE))
    assert {"compare", "check", "simulate", "ground", "robot"} <= named
    for command in sorted(named):
        assert _exit_code(main, [command, "--help"]) == 0, f"no `linewalk {command}`"
    assert _exit_code(main, ["simulat", "--help"]) == 2  # the check sees a missing command
    capsys.readouterr()


def _exit_code(main, argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as done:
        return int(done.code or 0)
