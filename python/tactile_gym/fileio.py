"""Writing outputs without losing the old ones, and reading only inside the folder one names.

Every output goes to a temporary name beside its destination and is renamed into place only
when it is complete (``os.replace`` is atomic on one file system), so a run that fails or is
killed leaves the previous file as it was. Output paths are checked before long work starts.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from tactile_gym.errors import TactileGymError

__all__ = [
    "OutputError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_writable",
    "path_inside",
]


class OutputError(TactileGymError, OSError):
    """An output path that cannot be written, or an input path that leaves its folder."""


def check_writable(path: str | os.PathLike[str], what: str = "output") -> Path:
    """``path`` if a file could be written there: its nearest existing ancestor is a writable
    folder (missing folders below it would be created). Raises ``OutputError`` naming it."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{what} `{p}` is a folder, not a file")
    parent = p.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{what} `{p}` cannot be written: `{parent}` is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} `{p}` cannot be written: `{parent}` is not writable")
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block ends
    without an exception, removed otherwise (the old ``path`` is untouched until then)."""
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Writes ``data`` to ``path`` through a temporary file beside it."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Writes ``text`` (UTF-8) to ``path`` through a temporary file beside it."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def path_inside(base: str | os.PathLike[str], relative: str, what: str = "path") -> Path:
    """``base / relative``, refused with ``OutputError`` when it is absolute or leaves ``base``
    (``../``, or a link out of it): a manifest must not point outside its own folder."""
    root = Path(base).resolve()
    if os.path.isabs(relative):
        raise OutputError(f"{what} `{relative}` is absolute; it must be inside `{root}`")
    target = (root / relative).resolve()
    if not target.is_relative_to(root):
        raise OutputError(f"{what} `{relative}` leaves `{root}`")
    return target
