"""Every command block of the README runs, in order, on a fresh clone (issue 26, item 1).

The clone is ``git clone`` of this work tree's HEAD (plus its uncommitted changes to tracked
files, so that the README being edited is the one tested; a file never added is missing, as on
a fresh clone). Its ``.venv`` is made, not installed: a venv without pip whose site-packages
holds a ``.pth`` with the clone's ``src/`` first and then the shared environment's
site-packages (the interpreter running these tests), a ``linewalk`` script from the clone's own
``[project.scripts]``, and the install stamps of the Makefile, so that ``make demo`` installs
nothing. Why not a symlink to the shared ``.venv/bin`` (tests/edge/telemetry/test_readme.py): its
``linewalk`` is an editable install of the checkout that made it, so a branch's README would
run main's code; why not ``--system-site-packages``: that is the base interpreter's
site-packages, not the shared environment's.

Every fenced ``sh``, ``bash`` and ``python`` block runs in one bash session, in the README's
order (the activation of the first block holds for the rest), each line exactly as written and
expected to exit 0, or N where its comment says ``# exit N``. Only what cannot run here is left
out or reduced, each with its reason below (``SKIPPED_BLOCKS``, ``SKIPPED_LINES``,
``REDUCED_LINES``); a key the README no longer has fails the plan's test, so a reduction cannot
outlive the line it was written for."""

from __future__ import annotations

import itertools
import os
import re
import shlex
import subprocess
import sys
import sysconfig
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.DOTALL | re.MULTILINE)
RUN_LANGUAGES = ("sh", "bash", "python")
#: a line's trailing comment: `# ...` after whitespace
COMMENT = re.compile(r"\s+#\s.*$")
EXPECTED_EXIT = re.compile(r"#\s*exit (\d+)\b")

#: blocks not run here, by their first line
SKIPPED_BLOCKS = {
    "make broker": "needs Mosquitto on the fixed ports 8883 and 8443 and starts background jobs; "
    "tests/edge/telemetry/test_readme.py runs this block as written",
}
#: lines not run here, by their command (the line without its comment)
SKIPPED_LINES = {
    "linewalk sweep examples/network-sweep.toml --out out/network-sweep --scheduler "
    "tcp://HOST:8786": "needs a running Dask scheduler at HOST",
}
#: lines run with reduced inputs, as the README says next to them: command -> (run, reason)
REDUCED_LINES = {
    "make test": (
        "make -n test",
        "the whole suite, which is what runs this test (CI runs it, .ci/run): a dry run shows "
        "the target and its install are in place",
    ),
    "linewalk sweep examples/network-sweep.toml --out out/network-sweep --workers 2": (
        "linewalk sweep examples/network-sweep.toml --out out/network-sweep --workers 2 --limit 2",
        "the README's own reduction (`--limit 2`, the first two of 720 scenarios); the whole "
        "sweep is `python benchmarks/network_sweep.py`",
    ),
}


@dataclass(frozen=True)
class Step:
    """One thing the README asks to run: a shell line or a python block."""

    readme_line: int  # 1-based line of README.md
    language: str
    command: str  # what runs (a reduced line's reduction)
    expected_exit: int
    skipped: str | None = None  # the reason, if it does not run
    reduced: str | None = None  # the reason, if it runs reduced


def command_of(line: str) -> str:
    """A shell line without its trailing comment."""
    return COMMENT.sub("", line).strip()


def readme_steps(text: str) -> list[Step]:
    """Every fenced sh/bash/python block of ``text``, in order, as steps (skips included)."""
    steps: list[Step] = []
    for block in FENCE.finditer(text):
        language, body = block.group(1), block.group(2)
        if language not in RUN_LANGUAGES:
            continue
        first = text.count("\n", 0, block.start(2)) + 1
        if language == "python":
            steps.append(Step(first, language, body, 0))
            continue
        lines = body.splitlines()
        reason = SKIPPED_BLOCKS.get(command_of(lines[0]) if lines else "")
        for offset, line in enumerate(lines):
            if line.strip() and not line.lstrip().startswith("#"):
                steps.append(shell_step(first + offset, line, reason))
    return steps


def shell_step(readme_line: int, line: str, block_skipped: str | None) -> Step:
    command = command_of(line)
    expected = EXPECTED_EXIT.search(line[len(command) :])
    code = int(expected.group(1)) if expected else 0
    if block_skipped is not None or command in SKIPPED_LINES:
        return Step(readme_line, "sh", line, code, skipped=block_skipped or SKIPPED_LINES[command])
    if command in REDUCED_LINES:
        run, reason = REDUCED_LINES[command]
        return Step(readme_line, "sh", run, code, reduced=reason)
    return Step(readme_line, "sh", line, code)


def session_script(steps: list[Step]) -> str:
    """One bash script running the steps in order; it stops at the first unexpected exit."""
    out = []
    for step in steps:
        if step.skipped is not None:
            continue
        shown = step.command if step.language == "sh" else "python - (the block)"
        out.append(
            f"printf '\\n@@ %s README:{step.readme_line} $ %s\\n' \"$EPOCHREALTIME\" "
            f"{shlex.quote(shown)}"
        )
        if step.language == "python":
            out.append(f"python - <<'README_PYTHON_BLOCK'\n{step.command}README_PYTHON_BLOCK")
        else:
            out.append(step.command)
        out.append(
            f"__rc=$?; if [ $__rc -ne {step.expected_exit} ]; then printf '\\n@@ FAILED "
            f"README:{step.readme_line}: exit %d, the README expects {step.expected_exit}\\n' "
            "$__rc; exit 1; fi"
        )
    out.append("printf '\\n@@ %s done\\n' \"$EPOCHREALTIME\"")
    return "\n".join(out) + "\n"


def clean_env() -> dict[str, str]:
    """The environment of a new shell: no active virtualenv, nothing of this interpreter's on
    PATH (a bare ``linewalk`` before the README's activation fails as it would for a newcomer)."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("VIRTUAL_ENV", "PYTHON", "CONDA", "PYTEST", "HYPOTHESIS"))
    }
    prefix = Path(sys.prefix).resolve()
    path = [p for p in env.get("PATH", "").split(os.pathsep) if p]
    env["PATH"] = os.pathsep.join(p for p in path if not Path(p).resolve().is_relative_to(prefix))
    return env


def run_session(steps: list[Step], cwd: Path, timeout_s: float) -> tuple[int, str]:
    """(exit code, transcript) of the steps run in one bash session in ``cwd``."""
    done = subprocess.run(
        ["bash", "-c", session_script(steps)],
        cwd=cwd,
        env=clean_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        timeout=timeout_s,
        check=False,
    )
    return done.returncode, done.stdout.decode(errors="replace")


def step_times(transcript: str) -> list[tuple[str, float]]:
    """(step, wall seconds) from the transcript's markers."""
    marks = re.findall(r"^@@ (\d+\.\d+) (.*)$", transcript, re.MULTILINE)
    return [(name, float(t1) - float(t0)) for (t0, name), (t1, _) in itertools.pairwise(marks)]


def fresh_clone(target: Path) -> Path:
    """``git clone`` of this work tree's HEAD, with its uncommitted changes to tracked files."""
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(target)], check=True)
    diff = subprocess.run(
        ["git", "diff", "HEAD", "--binary"], cwd=ROOT, capture_output=True, check=True
    ).stdout
    if diff:
        subprocess.run(
            ["git", "apply", "--whitespace=nowarn", "-"], cwd=target, input=diff, check=True
        )
    return target


def shared_venv(clone: Path) -> None:
    """The clone's ``.venv``: the clone's sources on the shared environment's packages."""
    venv = clone / ".venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    names = {"base": str(venv), "platbase": str(venv)}
    site = Path(sysconfig.get_path("purelib", vars=names))
    (site / "00-linewalk-clone.pth").write_text(f"{clone / 'src'}\n")
    shared = sysconfig.get_path("purelib")
    (site / "zz-shared-venv.pth").write_text(f"import site; site.addsitedir({shared!r})\n")
    project = tomllib.loads((clone / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    for name, target in project["scripts"].items():
        module, function = target.split(":")
        script = venv / "bin" / name
        script.write_text(  # as pip writes it: a process the script spawns imports it again
            f"#!{venv / 'bin' / 'python'}\nimport sys\nfrom {module} import {function}\n\n"
            f"if __name__ == '__main__':\n    sys.exit({function}())\n"
        )
        script.chmod(0o755)
    for stamp in (".installed-demo", ".installed"):  # newer than pyproject.toml: no install
        (venv / stamp).touch()


# -- the runner can fail ------------------------------------------------------------------------


def probe(tmp_path: Path, text: str) -> tuple[int, str]:
    return run_session(readme_steps(text), tmp_path, 60)


def test_a_broken_command_stops_the_run_and_names_its_line(tmp_path):
    text = "# probe\n\n```sh\necho one\nlinewalk chek examples/steep-spur.toml\necho never\n```\n"
    code, log = probe(tmp_path, text)
    assert code != 0
    assert "@@ FAILED README:5: exit 127, the README expects 0" in log  # not on PATH: no .venv
    assert "one" in log and "never" not in log


def test_an_exit_code_is_what_the_line_says():
    assert (
        readme_steps("```sh\nlinewalk check x.toml   # exit 4: not feasible\n```\n")[
            0
        ].expected_exit
        == 4
    )


def test_a_command_that_exits_otherwise_than_its_comment_says_fails(tmp_path):
    assert probe(tmp_path, "```sh\n(exit 4)   # exit 4: not feasible\n```\n")[0] == 0
    code, log = probe(tmp_path, "```sh\n(exit 0)   # exit 4: not feasible\n```\n")
    assert code != 0 and "exit 0, the README expects 4" in log


def test_blocks_share_one_shell_in_order_and_python_blocks_run(tmp_path):
    text = (
        '```sh\nexport PROBE=1\n```\nprose\n```bash\ntest "$PROBE" = 1\n```\n'
        "```toml\nnot = 'run'\n```\n```python\nimport os\nassert os.environ['PROBE'] == '1'\n```\n"
    )
    steps = readme_steps(text)
    assert [s.language for s in steps] == ["sh", "sh", "python"]
    assert probe(tmp_path, text)[0] == 0
    code, log = probe(tmp_path, "```python\nimport sys\nsys.exit(3)\n```\n")
    assert code != 0 and "exit 3" in log


def test_a_skipped_block_is_not_run_and_says_why(tmp_path):
    text = "```sh\nmake broker\nfalse\n```\n```sh\ntrue\n```\n"
    steps = readme_steps(text)
    assert [s.skipped is not None for s in steps] == [True, True, False]
    assert "Mosquitto" in (steps[0].skipped or "")
    assert probe(tmp_path, text)[0] == 0


def test_every_skip_and_reduction_names_a_line_the_readme_has():
    """A stale key fails: a reduction never outlives the README line it was written for."""
    steps = readme_steps((ROOT / "README.md").read_text(encoding="utf-8"))
    commands = {command_of(s.command) for s in steps if s.reduced is None}
    reduced = {s.command for s in steps if s.reduced is not None}
    firsts = {command_of(s.command) for s in steps if s.skipped in SKIPPED_BLOCKS.values()}
    assert set(SKIPPED_BLOCKS) <= firsts
    assert set(SKIPPED_LINES) <= commands
    assert {run for run, _ in REDUCED_LINES.values()} == reduced
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "`--limit 2`" in text  # the README says where its test reduces a command
    runnable = [s for s in steps if s.skipped is None]
    assert len(runnable) >= 8 and any(s.expected_exit == 4 for s in runnable)


# -- the README itself --------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.skipif(sys.prefix == sys.base_prefix, reason="needs the tests run from a virtualenv")
@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="needs a git work tree to clone")
def test_every_readme_block_runs_in_order_on_a_fresh_clone(tmp_path):
    clone = fresh_clone(tmp_path / "clone")
    shared_venv(clone)
    found = subprocess.run(
        [
            str(clone / ".venv" / "bin" / "python"),
            "-c",
            "import linewalk; print(linewalk.__file__)",
        ],
        capture_output=True,
        text=True,
        env=clean_env(),
        check=True,
    ).stdout.strip()
    assert Path(found).is_relative_to(clone / "src"), found  # the clone's code, not main's
    steps = readme_steps((clone / "README.md").read_text(encoding="utf-8"))
    code, log = run_session(steps, clone, timeout_s=1800)
    (tmp_path / "readme.log").write_text(log)
    assert code == 0, log[-4000:]
    for step in steps:
        if step.skipped or step.reduced:
            what = "skipped" if step.skipped else "reduced"
            print(f"README:{step.readme_line} {what}: {step.skipped or step.reduced}")
    for name, seconds in step_times(log):
        print(f"{seconds:7.1f} s  {name}")
