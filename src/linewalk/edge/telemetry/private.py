"""Files only their owner may read: databases, secrets, certificates' keys, users files.

SQLite gives a database's ``-wal`` and ``-shm`` files the mode of the database file, so creating
the database 0600 first keeps all three private.
"""

from __future__ import annotations

import os
from pathlib import Path

PRIVATE_FILE_MODE = 0o600
PRIVATE_DIR_MODE = 0o700


def private_file(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` empty with mode 0600 if it does not exist; make it 0600 if it does."""
    p = Path(path)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, PRIVATE_FILE_MODE)
        os.close(fd)
    except FileExistsError:
        os.chmod(p, PRIVATE_FILE_MODE)
    return p


def private_dir(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` (and its parents) if needed; the folder itself is made 0700."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    os.chmod(p, PRIVATE_DIR_MODE)
    return p


def write_private(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Replace ``path`` atomically by a 0600 file holding ``data`` (a reader sees the old or the
    new content, never a half-written file)."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, PRIVATE_FILE_MODE)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, p)
    return p
