"""Installs the dependencies that ``pip install ARGS`` would install, the large wheels one at a
time (the project itself is left to ``pip install ARGS``, e.g. ``make develop``).

pip downloads every wheel of a resolution before it installs any, so torch's CUDA libraries
(about 4 GB of wheels, 5 GB installed) need both at once. Resolving once (``--dry-run
--report``) and then installing the exact pins in turn, each large wheel on its own, keeps the
peak near the installed size; ``pip install ARGS`` then finds every dependency satisfied.
Measured on 2026-12-18 for ``-e ".[train,dev,ray]"`` into a new venv, pip's cache off: 10.7 GB
of disk at the peak in one ``pip install``, 7.1 GB this way (6.8 GB installed).

Usage (what ``make develop`` runs): python scripts/pip_install_lean.py -e ".[train,dev,ray]"
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

PIP = [sys.executable, "-m", "pip"]
#: Wheels of a few hundred MB and more (by name: the report does not carry sizes).
LARGE_PREFIXES = ("nvidia", "torch", "triton", "cuda", "ray", "pyarrow")


def resolved_pins(args: list[str]) -> list[str]:
    """``name==version`` of every package the resolution would install, the project excluded."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        cmd = [*PIP, "install", "--quiet", "--dry-run", "--report", str(report), *args]
        subprocess.run(cmd, check=True)
        items = json.loads(report.read_text(encoding="utf-8"))["install"]
    return [
        f"{item['metadata']['name']}=={item['metadata']['version']}"
        for item in items
        if "dir_info" not in item.get("download_info", {})
    ]


def main(args: list[str]) -> None:
    pins = resolved_pins(args)
    large = [p for p in pins if p.lower().startswith(LARGE_PREFIXES)]
    small = [p for p in pins if p not in large]
    print(f"pip_install_lean: {len(pins)} packages, {len(large)} of them one at a time", flush=True)
    for batch in [[p] for p in large] + ([small] if small else []):
        subprocess.run([*PIP, "install", "--quiet", "--no-deps", *batch], check=True)


if __name__ == "__main__":
    main(sys.argv[1:])
