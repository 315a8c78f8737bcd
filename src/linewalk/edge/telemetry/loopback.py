"""Loopback helpers shared by the telemetry tests, the benchmark and local runs."""

from __future__ import annotations

import socket
import time
from typing import Any

LOOPBACK = "127.0.0.1"


def free_port() -> int:
    """A TCP port on the loopback interface that nothing listens on right now."""
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def wait_port(port: int, timeout_s: float = 10.0) -> None:
    """Block until something accepts connections on the loopback port; TimeoutError if not."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection((LOOPBACK, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.02)
    raise TimeoutError(f"nothing listening on {LOOPBACK}:{port}")


def spki_sha256_b64(certificate_pem: bytes) -> str:
    """Base64 SHA-256 of a certificate's public key: what Chromium's
    ``--ignore-certificate-errors-spki-list`` pins (trust that one key, nothing else)."""
    import base64
    import hashlib

    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    key = x509.load_pem_x509_certificate(certificate_pem).public_key()
    der = key.public_bytes(
        serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    return base64.b64encode(hashlib.sha256(der).digest()).decode()


def headless_chromium(
    user_data_dir: str,
    certificate_pem: bytes,
    chromium: str,
    chromedriver: str,
    window: str = "1280,1100",
) -> Any:
    """A Selenium driver for Debian's headless Chromium that trusts exactly the dashboard's
    certificate (pinned by its key), with the browser's console log readable."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-dev-shm-usage",
        f"--user-data-dir={user_data_dir}",
        f"--window-size={window}",
        f"--ignore-certificate-errors-spki-list={spki_sha256_b64(certificate_pem)}",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(executable_path=chromedriver), options=options)
