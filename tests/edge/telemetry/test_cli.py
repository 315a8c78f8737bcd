"""`linewalk robot ...` / `linewalk ground ...` as processes against a real broker, and the
command line's help and bad-input handling."""

from __future__ import annotations

import argparse
import os
import stat
import subprocess
import time
from pathlib import Path

import pytest

from linewalk.core.mission import load_mission
from linewalk.edge.cli.main import build_parser, main
from linewalk.edge.ground import provision
from linewalk.edge.ground.auth import UsersFile, verify_password
from linewalk.edge.ground.station import GroundStation

from .conftest import REFERENCE, Broker, needs_broker, python_cli, start_robot, wait_for


def _run(*args: str, stdin: bytes = b"") -> subprocess.CompletedProcess[bytes]:
    proc = python_cli(*args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = proc.communicate(stdin, timeout=60)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


@pytest.mark.slow
@needs_broker
def test_init_users_and_bad_input(tmp_path: Path) -> None:
    station = tmp_path / "station"
    done = _run("ground", "init", str(station), "--robot", "r1", "--robot", "r2")
    assert done.returncode == 0, done.stderr.decode()
    config = str(station / "ground.toml")
    # the bundle holds the robot's own secrets and the CA, nothing else
    assert sorted(p.name for p in (station / "robots" / "r1").iterdir()) == sorted(
        provision.BUNDLE_FILES
    )
    assert (station / "robots" / "r1" / "command.key").read_text() == (
        station / "secrets" / "r1.key"
    ).read_text()
    for private in (
        "tls/ca.key",
        "tls/broker.key",
        "tls/https.key",
        "secrets/ground.password",
        "robots/r1/mqtt.password",
        "robots/r1/command.key",
        "broker/passwords",
        "users",
    ):
        mode = stat.S_IMODE(os.stat(station / private).st_mode)
        assert mode == 0o600, (private, oct(mode))
    again = _run("ground", "init", str(station), "--robot", "r3")  # adds, changes nothing else
    assert again.returncode == 0 and (station / "robots" / "r3").is_dir()
    assert (station / "robots" / "r1" / "mqtt.password").exists()
    added = _run(
        "ground",
        "user",
        "add",
        "--config",
        config,
        "--user",
        "op",
        "--role",
        "operator",
        stdin=b"a long password\n",
    )
    assert added.returncode == 0, added.stderr.decode()
    users = UsersFile(station / "users")
    assert verify_password("a long password", users.read()["op"].password_hash)
    twice = _run(
        "ground", "user", "add", "--config", config, "--user", "op", stdin=b"another password\n"
    )
    assert twice.returncode == 2 and b"exists already" in twice.stderr
    assert verify_password("a long password", users.read()["op"].password_hash)
    assert (
        _run(
            "ground",
            "user",
            "passwd",
            "--config",
            config,
            "--user",
            "op",
            stdin=b"a new long password\n",
        ).returncode
        == 0
    )
    assert verify_password("a new long password", users.read()["op"].password_hash)
    listed = _run("ground", "user", "list", "--config", config)
    assert listed.stdout.decode().split() == ["op", "operator"]
    short = _run("ground", "user", "add", "--config", config, "--user", "x", stdin=b"short\n")
    assert short.returncode == 2 and b"password of 5 characters" in short.stderr
    assert _run("ground", "user", "remove", "--config", config, "--user", "op").returncode == 0
    assert users.read() == {}
    gone = _run("ground", "user", "remove", "--config", config, "--user", "op")
    assert gone.returncode == 2 and b"no user 'op'" in gone.stderr
    # a config with a misspelt key: the key, the closest valid one, exit code 2, no traceback
    bad = station / "bad.toml"  # beside it: its relative paths resolve
    bad.write_text((station / "ground.toml").read_text().replace("max_body_bytes", "max_body_byte"))
    refused = _run("ground", "serve", "--config", str(bad))
    assert refused.returncode == 2 and b"unknown key 'http.max_body_byte'" in refused.stderr
    assert b"did you mean 'max_body_bytes'" in refused.stderr and b"Traceback" not in refused.stderr
    bad.write_text((station / "ground.toml").read_text().replace("port = 8443", "port = -4"))
    refused = _run("ground", "serve", "--config", str(bad))
    assert refused.returncode == 2 and b"http.port = -4" in refused.stderr
    bad.write_text(
        (station / "ground.toml").read_text().replace('"tls/https.crt"', '"tls/nothing.crt"')
    )
    refused = _run("ground", "serve", "--config", str(bad))
    assert refused.returncode == 2 and b"http.certificate_file" in refused.stderr
    missing = _run("ground", "serve", "--config", str(tmp_path / "nowhere.toml"))
    assert missing.returncode == 2 and b"file not found" in missing.stderr
    broken_users = station / "users"
    broken_users.write_text("op:superuser:scrypt$1$2$3$4$5\n")
    listed = _run("ground", "user", "list", "--config", config)
    assert listed.returncode == 2 and b"line 1: role = 'superuser'" in listed.stderr
    bad_port = _run("ground", "init", str(station), "--broker-port", "99999")
    assert bad_port.returncode == 2 and b"99999': expected 0 to 65535" in bad_port.stderr
    assert (
        main(
            [
                "robot",
                "--backend",
                "sim",
                "--mission",
                str(tmp_path / "missing.toml"),
                "--bundle",
                str(station / "robots" / "r1"),
            ]
        )
        == 2
    )
    assert (
        main(
            [
                "robot",
                "--backend",
                "sim",
                "--mission",
                str(REFERENCE),
                "--robot-id",
                "Bad/Id",
                "--bundle",
                str(station / "robots" / "r1"),
            ]
        )
        == 2
    )
    assert (
        main(
            [
                "robot",
                "--backend",
                "sim",
                "--mission",
                str(REFERENCE),
                "--bundle",
                str(tmp_path / "no-bundle"),
            ]
        )
        == 2
    )
    assert main(["fly"]) == 2


Option = tuple[str, argparse.ArgumentParser, argparse.Action]


def _options(parser: argparse.ArgumentParser, path: str = "") -> list[Option]:
    out: list[Option] = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _options(sub, f"{path} {name}".strip())
        elif action.option_strings and not isinstance(
            action,
            (argparse._HelpAction, argparse._VersionAction),  # no value, no default
        ):
            out.append((f"{path} {action.option_strings[-1]}".strip(), parser, action))
    return out


def test_every_option_has_help_with_its_default(capsys: pytest.CaptureFixture[str]) -> None:
    """`linewalk --help` lists every command; each option of each command says what it does and
    its default (or is required)."""
    assert main(["--help"]) == 0
    listed = capsys.readouterr().out
    for command in (
        "simulate",
        "compare",
        "derating",
        "heating",
        "plan",
        "presets",
        "robot",
        "ground",
    ):
        assert command in listed, command
    options = _options(build_parser())
    assert len(options) > 40
    assert any(name.startswith("robot ") for name, _, _ in options)
    assert any(name.startswith("ground user add ") for name, _, _ in options)
    for name, parser, action in options:
        assert action.help, f"{name} has no help"
        if action.required:
            continue
        # what `--help` prints for it, with the formatter its own parser uses
        formatted = parser._get_formatter()._get_help_string(action) or ""
        assert "(default" in formatted, f"{name}: no default in {formatted!r}"
    for argv in (
        ["robot", "--help"],
        ["ground", "init", "--help"],
        ["ground", "user", "add", "--help"],
    ):
        assert main(argv) == 0
        text = capsys.readouterr().out
        assert "(default:" in text, argv


@pytest.mark.slow
def test_simulator_run_published_through_the_same_path(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    proc = python_cli(
        "robot",
        "--backend",
        "simulator",
        "--mission",
        str(REFERENCE),
        "--speedup",
        "0",
        "--telemetry-period-s",
        "10",
        "--bundle",
        str(broker.bundle("r2")),
        "--broker-port",
        str(broker.port),
        "--outbox",
        str(tmp_path / "sim.db"),
        "--fsync",
        "normal",
        stderr=subprocess.PIPE,
    )
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()[-2000:]
    assert b"0 records left in the outbox" in err
    telemetry = ground.store.history("r2", "telemetry")
    assert len(telemetry) > 100
    assert telemetry[-1]["position_m"] > 0.99 * load_mission(REFERENCE).line.total_arc_length_m
    assert ground.store.profile("r2") is not None


@pytest.mark.slow
def test_ground_command_cli_reaches_the_robot(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    link, rt, worker = start_robot(broker, tmp_path / "rt.db")
    box = rt.outbox
    wait_for(lambda: link.connected, 10, "the robot link")
    time.sleep(0.3)
    common = ["--config", str(broker.layout.config), "--robot", "r1"]
    proc = python_cli(
        "ground", "command", *common, "set-temperature-difference-limit", "--value-k", "12"
    )
    assert proc.wait(30) == 0
    wait_for(
        lambda: rt.controller.policy.params.temperature_difference_limit_k == 12.0,  # type: ignore[union-attr]
        10,
        "ΔT_max = 12 K at the robot",
    )
    refused = python_cli(
        "ground",
        "command",
        *common,
        "set-temperature-difference-limit",
        "--value-k",
        "-5",
        stderr=subprocess.PIPE,
    )
    _, err = refused.communicate(timeout=30)
    assert refused.returncode == 2 and b"expected a number from 2 to 20 K" in err
    proc = python_cli("ground", "command", *common, "stop")
    assert proc.wait(30) == 0
    wait_for(lambda: rt.gate.stopped, 10, "the stop at the robot")
    rt.stop()
    worker.join(10)
    wait_for(lambda: len(box) == 0, 20, "the outbox to drain")
    link.stop()
    # the command-only client never subscribed, so it acknowledged nothing the station lacks
    held = {(b, s) for _, b, s in ground.store.keys("r1")}
    assert held == {(box.boot_id, s) for s in range(box.next_sequence)}
    # the command line's commands are in the station's audit log (its database), by shell user
    from linewalk.edge.ground.store import GroundStore

    audit = GroundStore(broker.layout.root / "ground.db").commands("r1")
    assert [(c["command"], c["source"], c["outcome"]) for c in audit] == [
        ("stop", "cli", "accepted"),
        ("set_temperature_difference_limit", "cli", "refused_at_ground"),
        ("set_temperature_difference_limit", "cli", "accepted"),
    ], audit


def test_robot_cli_on_the_linux_backend(
    broker: Broker, ground: GroundStation, tmp_path: Path
) -> None:
    from .test_hardware import fake_sysfs

    config = fake_sysfs(tmp_path)
    board = tmp_path / "board.toml"
    lines = []
    for key, value in config.model_dump(exclude_none=True).items():
        if isinstance(value, dict):
            inner = ", ".join(
                f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"'
                for k, v in value.items()
            )
            lines.append(f"{key} = {{ {inner} }}")
        elif isinstance(value, str):
            lines.append(f'{key} = "{value}"')
        else:
            lines.append(f"{key} = {value!r}")
    board.write_text("\n".join(lines) + "\n")
    proc = python_cli(
        "robot",
        "--backend",
        "linux",
        "--board-config",
        str(board),
        "--mission",
        str(REFERENCE),
        "--speedup",
        "10",
        "--max-time-s",
        "20",
        "--bundle",
        str(broker.bundle("r1")),
        "--broker-port",
        str(broker.port),
        "--outbox",
        str(tmp_path / "linux.db"),
        stderr=subprocess.PIPE,
    )
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err.decode()[-2000:]
    telemetry = ground.store.history("r1", "telemetry")
    assert len(telemetry) >= 40
    assert telemetry[-1]["measured_flange_temperature_front_c"] == 41.25
