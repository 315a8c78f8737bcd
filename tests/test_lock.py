"""The constraints file (issue 26, item 5): every package the project's extras need is pinned
in requirements/constraints.txt, each pin within pyproject.toml's bounds, every install of the
Makefile takes it, and ``make lock`` regenerates it; an API used beyond its public surface
(uvicorn's h11 protocol) is bounded above."""

from __future__ import annotations

import importlib.util
import re
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "requirements" / "constraints.txt"


def lock_module():
    spec = importlib.util.spec_from_file_location("lock", ROOT / "requirements" / "lock.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pins(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            out[canonicalize_name(name)] = version.strip()
    return out


def unpinned(requirements: list[Requirement], pinned: dict[str, str]) -> list[str]:
    """The requirements whose package is not pinned, or pinned outside their specifier."""
    bad = []
    for req in requirements:
        version = pinned.get(canonicalize_name(req.name))
        if version is None or not req.specifier.contains(Version(version), prereleases=True):
            bad.append(f"{req} (pinned: {version})")
    return bad


def test_every_requirement_of_every_extra_is_pinned_within_its_bounds():
    lock = lock_module()
    requirements = [req for _, req in lock.project_requirements(ROOT / "pyproject.toml")]
    pinned = pins(CONSTRAINTS.read_text(encoding="utf-8"))
    assert {"docs", "xarray", "ground", "test", "dev"} <= {
        e for e, _ in lock.project_requirements(ROOT / "pyproject.toml")
    }
    assert unpinned(requirements, pinned) == []
    assert "linewalk" not in pinned


def test_the_check_sees_a_missing_pin_and_one_out_of_bounds():
    pinned = pins("# header\nuvicorn==0.59.0\n")
    assert unpinned([Requirement("uvicorn>=0.30,<0.59"), Requirement("h11>=0.14")], pinned) == [
        "uvicorn<0.59,>=0.30 (pinned: 0.59.0)",
        "h11>=0.14 (pinned: None)",
    ]


def test_every_installed_package_the_extras_need_is_pinned_at_its_installed_version():
    """The closure followed through the installed packages' own requirements: a dependency of
    a dependency counts, and this environment holds the locked versions (else `make lock`)."""
    lock = lock_module()
    roots = [r for e, r in lock.project_requirements(ROOT / "pyproject.toml") if lock.applies(r, e)]
    installed, missing = lock.installed_closure(roots)
    pinned = pins(CONSTRAINTS.read_text(encoding="utf-8"))
    installed.pop("linewalk", None)
    assert len(installed) > 50  # the test extra and its closure are installed where tests run
    assert {n for n in installed if n not in pinned} == set()
    drift = {n: (v, pinned[n]) for n, v in installed.items() if pinned[n] != v}
    assert drift == {}, "this environment is not the locked one: reinstall, or `make lock`"
    for req in missing:  # an extra not installed here is pinned all the same
        assert canonicalize_name(req.name) in pinned, req


def test_the_closure_follows_a_dependency_of_a_dependency():
    lock = lock_module()
    found, _ = lock.installed_closure([Requirement("pydantic>=2.6")])
    assert "pydantic-core" in found and "annotated-types" in found
    assert found["pydantic"] == metadata.version("pydantic")
    assert lock.installed_closure([Requirement("no-such-package-here")])[1]


def test_every_install_of_the_makefile_takes_the_constraints_and_make_lock_regenerates_them():
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    installs = re.findall(r"^\t(.*(?:pip install|\$\(PIP_INSTALL\)).*)$", text, re.MULTILINE)
    assert len(installs) >= 4
    for line in installs:
        if "--upgrade pip" in line:
            continue  # pip itself, before anything else
        assert line.startswith("$(PIP_INSTALL) "), line
    assert "PIP_INSTALL := $(PY) -m pip install --quiet -c $(CONSTRAINTS)" in text
    assert "CONSTRAINTS := requirements/constraints.txt" in text
    assert re.search(
        r"^lock:.*\n\t\$\(PY\) requirements/lock.py --out \$\(CONSTRAINTS\)$", text, re.MULTILINE
    )


def test_uvicorns_internals_are_bounded_above():
    """The station subclasses uvicorn's H11Protocol (not a public API): uvicorn and h11 carry
    an upper bound, and the lock is inside it."""
    source = (ROOT / "src" / "linewalk" / "edge" / "ground" / "web_limits.py").read_text()
    if "uvicorn.protocols.http.h11_impl" not in source:
        pytest.skip("the station no longer uses uvicorn's internals")
    lock = lock_module()
    bounded = {
        canonicalize_name(r.name): r
        for _, r in lock.project_requirements(ROOT / "pyproject.toml")
        if any(s.operator in ("<", "<=", "~=", "==") for s in r.specifier)
    }
    assert {"uvicorn", "h11"} <= set(bounded)
