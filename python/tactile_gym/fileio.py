"""Writing outputs without losing the old ones, and reading only inside the folder one names.

Every output goes to a temporary name beside its destination and is renamed into place only
when it is complete (``os.replace`` is atomic on one file system), so a run that fails or is
killed leaves the previous file as it was. Output paths are checked before long work starts.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from tactile_gym.errors import TactileGymError

__all__ = [
    "OutputError",
    "StagedDir",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_writable",
    "free_run_dir",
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
    reason = _unwritable_folder(p.parent)
    if reason:
        raise OutputError(f"{what} `{p}` cannot be written: {reason}")
    return p


def _unwritable_folder(folder: Path) -> str | None:
    """Why no file could be made in ``folder`` (or the folders it would need), else None."""
    parent = folder
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        return f"`{parent}` is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK) or not _can_create_in(parent):
        return f"`{parent}` is not writable"
    return None


def _can_create_in(folder: Path) -> bool:
    # os.access says yes to root everywhere; creating (and removing) a file is the real test
    # (read-only mounts, /proc, folders made immutable).
    try:
        fd, name = tempfile.mkstemp(prefix=".tactile_gym-probe.", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block ends
    without an exception, removed otherwise (the old ``path`` is untouched until then)."""
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp makes 0o600; the file that replaces ``path`` keeps its mode, a new one the usual.
    if dest.is_file():
        shutil.copymode(dest, tmp)
    else:
        os.chmod(tmp, 0o666 & ~_umask())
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


def free_run_dir(base: str | os.PathLike[str]) -> Path:
    """The folder for a new run's checkpoints: ``base`` if it is absent or empty, else the first
    of ``base-2``, ``base-3``, ... that is. A second run under the same name so never writes
    over the first one's checkpoints, which the first one's card names for resuming. Creates
    nothing: a run refused before it starts leaves no folder behind."""
    base = Path(base)
    for k in range(1, 10_000):
        folder = base if k == 1 else base.with_name(f"{base.name}-{k}")
        if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
            return folder
    raise OutputError(f"no free run folder beside `{base}` (`{base.name}-2` ... are all taken)")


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


class StagedDir:
    """A new version of folder ``dest``, built in a temporary folder beside it and swapped in by
    :meth:`commit` only when complete; until then (and after :meth:`abort`, or a crash) ``dest``
    is as it was.

    ``owned(name)`` says which entries of the old ``dest`` the new version replaces (a dataset's
    manifest and shards); the others (a user's notes, other outputs) are moved over into the new
    folder. Commit is two renames and the moves: a crash inside it leaves the old folder's
    entries in ``.NAME.old-*`` beside ``dest``, never deleted.
    """

    def __init__(self, dest: str | os.PathLike[str], owned: Callable[[str], bool]) -> None:
        dest = Path(dest)
        # A link to a folder: replace the folder it points to, keep the link.
        self.dest = dest.resolve() if dest.is_symlink() else dest
        if self.dest.exists() and not self.dest.is_dir():
            raise OutputError(f"output folder `{self.dest}` is a file")
        reason = _unwritable_folder(self.dest.parent)
        if reason:
            raise OutputError(f"output folder `{self.dest}` cannot be written: {reason}")
        self.dest.parent.mkdir(parents=True, exist_ok=True)
        self.owned = owned
        self.path = Path(
            tempfile.mkdtemp(prefix=f".{self.dest.name}.staging-", dir=self.dest.parent)
        )
        if self.dest.is_dir():
            shutil.copymode(self.dest, self.path)
        else:  # mkdtemp makes 0o700; a new folder gets the usual mode.
            os.chmod(self.path, 0o777 & ~_umask())

    def commit(self) -> Path:
        """Puts the staged folder at ``dest``; returns ``dest``."""
        if self.dest.is_dir() and not any(self.dest.iterdir()):
            self.dest.rmdir()
        if not self.dest.exists():
            os.rename(self.path, self.dest)
            return self.dest
        old = Path(tempfile.mkdtemp(prefix=f".{self.dest.name}.old-", dir=self.dest.parent))
        os.rename(self.dest, old)  # onto the empty folder mkdtemp made
        os.rename(self.path, self.dest)
        for entry in old.iterdir():
            if not self.owned(entry.name):
                os.rename(entry, self.dest / entry.name)
        shutil.rmtree(old)
        return self.dest

    def abort(self) -> None:
        """Removes the staged folder; ``dest`` is untouched."""
        shutil.rmtree(self.path, ignore_errors=True)
