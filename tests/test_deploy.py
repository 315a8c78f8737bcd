"""The compose file's documented start command works in bash (issue 26: `UID=$(id -u) …` does
not, bash's UID is read-only) and sets every variable the file uses; the file and the guide
document the same command."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "deploy" / "compose" / "compose.yaml"
GUIDE = ROOT / "docs" / "ground-station.md"
START = re.compile(r"(LINEWALK_STATION=\S+\s.*?docker\s+compose\s+up\s+-d)", re.DOTALL)


def start_command(text: str) -> str:
    """The documented start command in ``text`` (comment signs and line breaks taken out)."""
    found = START.search(text)
    assert found, "no `LINEWALK_STATION=… docker compose up -d` command"
    return " ".join(found.group(1).replace("#", " ").split())


def compose_variables() -> set[str]:
    """Every ${VAR} compose.yaml interpolates (its services parsed as YAML)."""
    services = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))["services"]
    return set(re.findall(r"\$\{([A-Z_][A-Z0-9_]*)", repr(services)))


def environment_of(command: str) -> tuple[dict[str, str], str]:
    """What `docker compose up -d` would see of ``command`` run in bash (docker replaced by a
    function that prints its environment), and what bash said on stderr."""
    script = f"docker() {{ env; }}\n{command}\n"
    done = subprocess.run(
        ["bash", "--norc", "--noprofile", "-c", script],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    seen = dict(line.split("=", 1) for line in done.stdout.splitlines() if "=" in line)
    return seen, done.stderr.strip()


def unset_variables(command: str, used: set[str]) -> tuple[list[str], str]:
    """The variables of ``used`` that ``command`` leaves unset or empty, and bash's stderr."""
    seen, said = environment_of(command)
    return sorted(name for name in used if not seen.get(name)), said


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_the_documented_start_command_runs_in_bash_and_sets_every_variable():
    command = start_command(COMPOSE.read_text(encoding="utf-8"))
    assert command == start_command(GUIDE.read_text(encoding="utf-8"))
    used = compose_variables()
    assert {"LINEWALK_STATION", "LINEWALK_UID", "LINEWALK_GID"} <= used
    assert unset_variables(command, used) == ([], "")
    seen, _ = environment_of(command)
    assert seen["LINEWALK_UID"].isdigit() and seen["LINEWALK_GID"].isdigit()


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_the_check_sees_the_old_command_fail():
    """The command documented before: bash refuses the assignment, runs compose without UID."""
    old = "LINEWALK_STATION=/srv/x UID=$(id -u) GID=$(id -g) docker compose up -d"
    unset, said = unset_variables(old, {"LINEWALK_STATION", "UID", "GID"})
    assert unset == ["UID"] and "UID: readonly variable" in said


def test_each_service_runs_as_the_folders_owner_on_the_hosts_network():
    services = yaml.safe_load(COMPOSE.read_text(encoding="utf-8"))["services"]
    assert set(services) == {"broker", "ground"}
    for name, service in services.items():
        assert service["network_mode"] == "host", name
        assert re.fullmatch(r"\$\{LINEWALK_UID[^}]*\}:\$\{LINEWALK_GID[^}]*\}", service["user"])
        assert service["volumes"] == ["${LINEWALK_STATION}:${LINEWALK_STATION}"]
