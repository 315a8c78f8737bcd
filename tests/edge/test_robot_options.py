"""`linewalk robot`'s options that a newcomer trips over (issue 26): backends named so that they
cannot be confused (the old names kept, with a deprecation message), and the broker port taken
from the robot's bundle, so that `make broker BROKER_PORT=8884` reaches the robot."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pytest

from linewalk.edge.cli.backends import BACKENDS, DEPRECATED_BACKENDS, backend_name
from linewalk.edge.cli.main import build_parser
from linewalk.edge.cli.robot import broker_port_of
from linewalk.edge.telemetry.bundle import (
    BROKER_FILE,
    DEFAULT_BROKER_PORT,
    read_broker_port,
    render_broker_file,
)

MISSION = Path(__file__).resolve().parents[2] / "examples" / "reference-114-119.toml"


def _parse(tmp_path: Path, *extra: str) -> argparse.Namespace:
    return build_parser().parse_args(
        ["robot", "--mission", str(MISSION), "--bundle", str(tmp_path), *extra]
    )


def test_the_backends_names_share_no_prefix_and_the_old_names_still_work(tmp_path, capsys):
    names = list(BACKENDS)
    assert not [(a, b) for a in names for b in names if a != b and b.startswith(a)]
    for new in names:
        assert _parse(tmp_path, "--backend", new).backend == new
    assert capsys.readouterr().err == ""
    for old, new in DEPRECATED_BACKENDS.items():
        assert _parse(tmp_path, "--backend", old).backend == new
        assert f"--backend {old} is deprecated" in capsys.readouterr().err
    assert DEPRECATED_BACKENDS == {"sim": "simulated-hardware", "simulator": "mission-simulator"}


def test_an_unknown_backend_is_refused_with_the_closest_name(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        _parse(tmp_path, "--backend", "simulated-hardwar")
    assert done.value.code == 2
    assert "did you mean 'simulated-hardware'" in capsys.readouterr().err
    with pytest.raises(argparse.ArgumentTypeError, match="expected one of"):
        backend_name("plant")


def test_the_broker_port_comes_from_the_bundle_unless_given(tmp_path):
    bundle = tmp_path
    args = _parse(bundle, "--backend", "simulated-hardware")
    assert broker_port_of(args) == DEFAULT_BROKER_PORT  # a bundle made before broker.toml
    (bundle / BROKER_FILE).write_text(render_broker_file(8884), encoding="utf-8")
    assert read_broker_port(bundle) == 8884
    assert broker_port_of(args) == 8884
    given = _parse(bundle, "--backend", "simulated-hardware", "--broker-port", "9000")
    assert broker_port_of(given) == 9000


@pytest.mark.parametrize("text", ["port = 0\n", "port = '8883'\n", "port = true\n", "port = [\n"])
def test_a_bundles_broken_broker_file_is_named(tmp_path, text):
    from linewalk.edge.cli.common import BadInput

    (tmp_path / BROKER_FILE).write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=BROKER_FILE):
        read_broker_port(tmp_path)
    with pytest.raises(BadInput, match=f"--bundle: .*{BROKER_FILE}"):
        broker_port_of(_parse(tmp_path, "--backend", "simulated-hardware"))


@pytest.mark.skipif(shutil.which("mosquitto_passwd") is None, reason="needs mosquitto_passwd")
def test_ground_init_writes_the_broker_port_into_every_bundle(tmp_path):
    from linewalk.edge.ground import provision

    provision.init(tmp_path / "station", ["r1", "r2"], broker_port=8884)
    for robot in ("r1", "r2"):
        assert read_broker_port(tmp_path / "station" / "robots" / robot) == 8884
    # run again with another port: the bundles still here follow it
    provision.init(tmp_path / "station", ["r1"], broker_port=8890)
    assert read_broker_port(tmp_path / "station" / "robots" / "r1") == 8890
    bundle = sorted(p.name for p in (tmp_path / "station" / "robots" / "r1").iterdir())
    assert bundle == sorted(provision.BUNDLE_FILES)
