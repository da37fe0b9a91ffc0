"""Where a result came from: the machine, the git commit, package versions, input hashes, the
command line and the time, collected one way for every report and training record."""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .machine import cpu_model

__all__ = [
    "MachineInfo",
    "command_line",
    "git_commit",
    "machine_info",
    "package_versions",
    "run_header",
    "sha256_file",
    "utc_now",
]

#: A checkout of this project has this file; a git repository without it is another project's.
_MARKER = Path("python") / "tactile_gym" / "__init__.py"


@dataclass(frozen=True)
class MachineInfo:
    """The facts a report prints about the machine it ran on (each report keeps its own layout)."""

    cpu: str
    logical_cores: int | None
    platform: str
    system: str
    release: str
    python: str
    processor: str


def machine_info() -> MachineInfo:
    return MachineInfo(
        cpu=cpu_model(),
        logical_cores=os.cpu_count(),
        platform=platform.platform(),
        system=platform.system(),
        release=platform.release(),
        python=platform.python_version(),
        processor=platform.processor() or platform.machine(),
    )


def _git(root: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5, check=True
    ).stdout.strip()


def git_commit(roots: Sequence[Path] | None = None, *, short: bool = True) -> str:
    """The (short) commit of the project checkout (``-dirty`` with uncommitted changes), else
    ``"unknown"``.

    The working directory first: a non-editable install lives in site-packages, so the package's
    own folder says nothing about the checkout it is run from. A repository counts only when it
    is this project's (it has ``python/tactile_gym``)."""
    candidates = [Path.cwd(), Path(__file__).resolve().parent] if roots is None else list(roots)
    for root in candidates:
        try:
            top = Path(_git(root, "rev-parse", "--show-toplevel"))
            if not (top / _MARKER).is_file():
                continue
            sha = _git(top, "rev-parse", *(["--short"] if short else []), "HEAD")
            dirty = _git(top, "status", "--porcelain", "--untracked-files=no")
        except (OSError, subprocess.SubprocessError):
            continue
        return sha + ("-dirty" if dirty else "")
    return "unknown"


def package_versions(names: Iterable[str]) -> dict[str, str]:
    """``{name: __version__}`` of each importable module in ``names`` (missing ones left out)."""
    out: dict[str, str] = {}
    for name in names:
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        out[name] = str(getattr(module, "__version__", "unknown"))
    return out


def sha256_file(path: str | os.PathLike[str]) -> str:
    """The hex sha256 of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command line as a shell would take it back (``sys.argv`` by default)."""
    return shlex.join(sys.argv if argv is None else argv)


def utc_now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def run_header(command: str) -> dict[str, str]:
    """The fields a benchmark script's JSON starts with: the command that reruns it, the full
    git commit (``-dirty`` when the tree had changes), the machine and the UTC time."""
    m = machine_info()
    return {
        "command": command,
        "git_commit": git_commit(short=False),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": utc_now().strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
