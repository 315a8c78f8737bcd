"""The Makefile's targets a newcomer runs first (issue 26): `make demo` installs the lean demo
extra only, `make test-fast` leaves out the tests marked slow, `make test` runs everything, and
the marker is registered strictly (a misspelt `@pytest.mark.slwo` is an error, not a fast test)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def recipe(target: str) -> tuple[str, str]:
    """(prerequisites, recipe lines) of ``target`` in the Makefile."""
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    found = re.search(rf"^{re.escape(target)}:([^\n]*)\n((?:\t[^\n]*\n)*)", text, re.MULTILINE)
    assert found, f"no target {target}"
    return found.group(1).strip(), found.group(2)


def test_make_demo_installs_the_demo_extra_and_not_the_tests():
    needs, _ = recipe("demo")
    assert needs == "$(DEMO_STAMP)"
    _, install = recipe("$(DEMO_STAMP)")
    assert "-e '.[demo]'" in install and "test" not in install
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    demo = " ".join(extras["demo"])
    for heavy in ("pyarrow", "casadi", "numba", "dask", "pytest", "selenium"):
        assert heavy not in demo, heavy


def test_make_test_fast_leaves_out_the_slow_tests_and_make_test_runs_all():
    _, fast = recipe("test-fast")
    _, everything = recipe("test")
    assert '-m "not slow"' in fast
    # no marker expression: every test (on two workers, pytest-xdist)
    assert everything.strip() == "$(PY) -m pytest -q -n 2"
    pytest_options = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "pytest"
    ]["ini_options"]
    assert any(m.startswith("slow:") for m in pytest_options["markers"])
    assert "--strict-markers" in pytest_options["addopts"]


def test_the_recipe_reader_sees_a_missing_target():
    import pytest

    with pytest.raises(AssertionError, match="no target test-slowest"):
        recipe("test-slowest")
