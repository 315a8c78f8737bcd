"""``linewalk ground init DIR``: everything a ground station needs, made on its own machine.

    DIR/ground.toml                 the station's configuration (kept if it exists)
    DIR/users                       dashboard users (empty at first; `linewalk ground user add`)
    DIR/tls/ca.{key,crt}            the station's own certificate authority (EC P-256)
    DIR/tls/broker.{key,crt}        Mosquitto's server certificate, signed by the CA
    DIR/tls/https.{key,crt}         the dashboard's certificate, signed by the CA
    DIR/secrets/                    ground.password, ground-cli.password, <robot>.key
    DIR/broker/                     mosquitto.conf, acl, passwords (hashed by mosquitto_passwd)
    DIR/robots/<robot>/             the robot's bundle: mqtt.password, command.key, ca.crt,
                                    broker.toml (the broker's port)

Run again with more robot ids, it adds them and changes nothing that exists (a robot's broker
password is kept in the hashed password file; its bundle may be moved off this machine). Keys,
passwords and the databases are 0600, their folders 0700. Nothing here is ever committed.
Certificates and keys are made with the ``cryptography`` package; robots verify the broker's
certificate against ``ca.crt`` (host name included), browsers the dashboard's.
"""

from __future__ import annotations

import datetime
import getpass
import ipaddress
import secrets as random_secrets
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from linewalk.edge.ground.config import render_config
from linewalk.edge.telemetry.bundle import BROKER_FILE, render_broker_file
from linewalk.edge.telemetry.private import private_dir, private_file, write_private
from linewalk.edge.telemetry.schema import GROUND_CLI_USER, GROUND_USER, check_robot_id

CA_LIFETIME_DAYS = 3650
CERT_LIFETIME_DAYS = 825
DEFAULT_HOSTS = ("localhost", "127.0.0.1", "::1")
#: the files of a robot's bundle, and nothing else
BUNDLE_FILES = ("mqtt.password", "command.key", "ca.crt", BROKER_FILE)


@dataclass(frozen=True, slots=True)
class Layout:
    """Where ``init`` puts everything under one folder."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "ground.toml"

    @property
    def users(self) -> Path:
        return self.root / "users"

    @property
    def tls(self) -> Path:
        return self.root / "tls"

    @property
    def secrets(self) -> Path:
        return self.root / "secrets"

    @property
    def broker(self) -> Path:
        return self.root / "broker"

    def bundle(self, robot_id: str) -> Path:
        return self.root / "robots" / robot_id


def _new_key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    write_private(
        path,
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        ),
    )


def _load_key(path: Path) -> ec.EllipticCurvePrivateKey:
    key = serialization.load_pem_private_key(path.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise TypeError(f"{path}: expected an EC private key")
    return key


def _names(hosts: Iterable[str]) -> list[x509.GeneralName]:
    out: list[x509.GeneralName] = []
    for host in hosts:
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            out.append(x509.DNSName(host))
    return out


def _make_ca(tls: Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key_path, cert_path = tls / "ca.key", tls / "ca.crt"
    if key_path.exists() and cert_path.exists():
        return _load_key(key_path), x509.load_pem_x509_certificate(cert_path.read_bytes())
    key = _new_key()
    name = x509.Name(
        [
            x509.NameAttribute(
                NameOID.COMMON_NAME, f"linewalk ground CA {random_secrets.token_hex(4)}"
            )
        ]
    )
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=CA_LIFETIME_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(key_path, key)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return key, cert


def _make_server_cert(
    tls: Path,
    name: str,
    hosts: Sequence[str],
    ca: tuple[ec.EllipticCurvePrivateKey, x509.Certificate],
) -> None:
    key_path, cert_path = tls / f"{name}.key", tls / f"{name}.crt"
    if key_path.exists() and cert_path.exists():
        return
    ca_key, ca_cert = ca
    key = _new_key()
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, hosts[0])]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=CERT_LIFETIME_DAYS))
        .add_extension(x509.SubjectAlternativeName(_names(hosts)), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(key_path, key)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _secret(path: Path, make: str) -> str:
    if not path.exists():
        write_private(path, make + "\n")
    return path.read_text().strip()


def _hashed_users(password_file: Path) -> set[str]:
    if not password_file.exists():
        return set()
    return {line.split(":", 1)[0] for line in password_file.read_text().splitlines() if ":" in line}


def _add_broker_user(password_file: Path, user: str, password: str) -> None:
    tool = shutil.which("mosquitto_passwd")
    if tool is None:
        raise RuntimeError("mosquitto_passwd not found: install Debian's mosquitto package")
    private_file(password_file)
    subprocess.run(
        [tool, "-b", str(password_file), user, password], check=True, capture_output=True
    )


def render_broker_config(layout: Layout, port: int, bind: str) -> str:
    template = (
        resources.files("linewalk.edge.ground").joinpath("broker/mosquitto.conf.in").read_text()
    )
    return (
        template.replace("@DIR@", str(layout.broker))
        .replace("@TLS@", str(layout.tls))
        .replace("@PORT@", str(int(port)))
        .replace("@BIND@", bind)
        .replace("@USER@", getpass.getuser())
    )


def _make_users(layout: Layout, robots: Sequence[str]) -> None:
    """The broker's users: the station's two, and each new robot with its bundle (password,
    command key, CA); a robot already known keeps its password (its bundle may be on it)."""
    hashed = _hashed_users(layout.broker / "passwords")
    for user in (GROUND_USER, GROUND_CLI_USER):
        password = _secret(layout.secrets / f"{user}.password", random_secrets.token_urlsafe(24))
        if user not in hashed:
            _add_broker_user(layout.broker / "passwords", user, password)
    for robot in robots:
        key = _secret(layout.secrets / f"{robot}.key", random_secrets.token_hex(32))
        if robot in hashed:
            continue  # its bundle exists (or was moved to the robot): keep its password
        bundle = private_dir(layout.bundle(robot))
        password = _secret(bundle / "mqtt.password", random_secrets.token_urlsafe(24))
        _secret(bundle / "command.key", key)
        shutil.copyfile(layout.tls / "ca.crt", bundle / "ca.crt")
        _add_broker_user(layout.broker / "passwords", robot, password)


def init(
    directory: str | Path,
    robots: Sequence[str],
    *,
    broker_port: int = 8883,
    http_port: int = 8443,
    broker_bind: str = "127.0.0.1",
    hosts: Sequence[str] = DEFAULT_HOSTS,
) -> Layout:
    """Create or extend a ground-station folder (see the module docstring); its layout."""
    for robot in robots:
        check_robot_id(robot)
    if not hosts:
        raise ValueError("hosts: expected at least one host name or address for the certificates")
    layout = Layout(private_dir(Path(directory).resolve()))
    for folder in (layout.tls, layout.secrets, layout.broker, layout.root / "robots"):
        private_dir(folder)
    ca = _make_ca(layout.tls)
    _make_server_cert(layout.tls, "broker", hosts, ca)
    _make_server_cert(layout.tls, "https", hosts, ca)
    _make_users(layout, robots)
    for robot in robots:  # the port, in every bundle still here (a new port reaches them too)
        if layout.bundle(robot).is_dir():
            write_private(layout.bundle(robot) / BROKER_FILE, render_broker_file(broker_port))
    (layout.broker / "acl").write_text(
        resources.files("linewalk.edge.ground").joinpath("broker/acl").read_text()
    )
    (layout.broker / "mosquitto.conf").write_text(
        render_broker_config(layout, broker_port, broker_bind)
    )
    if not layout.config.exists():
        layout.config.write_text(render_config(broker_port, http_port))
    private_file(layout.users)
    return layout


def config_mismatch(layout: Layout, broker_port: int) -> str:
    """Why an existing ground.toml does not match the broker just configured ('' if it does)."""
    from linewalk.edge.ground.config import load_config

    port = load_config(layout.config).config.broker.port
    if port != broker_port:
        return (
            f"{layout.config} (kept) names broker port {port}, mosquitto.conf now "
            f"{broker_port}: edit [broker] port there"
        )
    return ""


def robots_in(layout: Layout) -> list[str]:
    """Robot ids the station holds a command key for."""
    return sorted(p.stem for p in layout.secrets.glob("*.key"))
