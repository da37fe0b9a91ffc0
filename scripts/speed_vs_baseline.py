"""Side-by-side speed of this tree against a baseline commit, in one run on one machine.

Runs, alternating baseline and new so that both see the same machine load: the criterion scene
benches (``control_step/*``, ``vec_env_step/*``) of each tree, then ``tactile-gym bench`` from
each tree's virtual environment. Prints markdown tables of the medians over the rounds and the
ratios new / baseline (speed-up: > 1 is faster).

Setup (the baseline in its own worktree, target dir and venv; see docs/benchmarks.md)::

    git worktree add /tmp/base cc7de32
    cd /tmp/base && export CARGO_TARGET_DIR=/tmp/base/target
    cargo bench -p env_core --bench scene --no-run && maturin build --release -o /tmp/base/wheels
    python -m venv /tmp/basevenv  # + a .pth naming this venv's site-packages, then
    /tmp/basevenv/bin/pip install --no-deps /tmp/base/wheels/tactile_gym-*.whl
    cargo bench -p env_core --bench scene --no-run
    .venv/bin/python scripts/speed_vs_baseline.py --base /tmp/base --base-venv /tmp/basevenv
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TIME = re.compile(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]")
UNITS = {"ns": 1e-3, "µs": 1.0, "us": 1.0, "ms": 1e3, "s": 1e6}


def bench_binary(tree: Path) -> Path:
    """The newest criterion ``scene`` bench executable built in ``tree``'s target dir."""
    found = [p for p in (tree / "target" / "release" / "deps").glob("scene-*") if p.suffix != ".d"]
    if not found:
        sys.exit(f"no scene bench in {tree}/target: build it with cargo bench --no-run")
    return max(found, key=lambda p: p.stat().st_mtime)


def criterion(tree: Path, seconds: float) -> dict[str, float]:
    """Median time (µs) of every scene bench of ``tree``."""
    cmd = [str(bench_binary(tree)), "--bench", "--noplot", "--warm-up-time", "1"]
    cmd += ["--measurement-time", str(seconds)]
    out = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, check=True).stdout
    rows, name = {}, None
    for line in out.splitlines():
        if re.match(r"^[a-z_]+/\S+\s*$", line.strip()) or re.match(r"^[a-z_]+/\S+\s+time:", line):
            name = line.split()[0]
        m = TIME.search(line)
        if m and name:
            rows[name] = float(m.group(1)) * UNITS[m.group(2)]
            name = None
    return rows


def python_bench(venv: Path, steps: int) -> dict[str, float]:
    """Steps/s of every ``tactile-gym bench`` row, keyed target/obs/envs."""
    cmd = [str(venv / "bin" / "tactile-gym"), "bench", "--steps", str(steps), "--json"]
    out = subprocess.run(cmd, cwd="/tmp", capture_output=True, text=True, check=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    rows = result["results"]
    return {f"{r['target']}, {r['obs']}, {r['envs']}": r["steps_per_s"] for r in rows}


def medians(runs: list[dict[str, float]]) -> dict[str, float]:
    return {k: statistics.median(r[k] for r in runs if k in r) for k in runs[0]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", type=Path, required=True, help="the baseline worktree")
    p.add_argument("--base-venv", type=Path, required=True, help="the baseline's venv")
    p.add_argument("--venv", type=Path, default=ROOT / ".venv", help="this tree's venv")
    p.add_argument("--rounds", type=int, default=3, help="alternations of each measurement")
    p.add_argument("--seconds", type=float, default=3.0, help="criterion measurement time")
    p.add_argument("--steps", type=int, default=3000, help="tactile-gym bench --steps")
    p.add_argument("--skip-python", action="store_true", help="criterion benches only")
    a = p.parse_args()
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()), flush=True)
    crit: dict[str, list[dict[str, float]]] = {"base": [], "new": []}
    py: dict[str, list[dict[str, float]]] = {"base": [], "new": []}
    for k in range(a.rounds):
        print(f"round {k + 1}/{a.rounds}: criterion", flush=True)
        crit["base"].append(criterion(a.base, a.seconds))
        crit["new"].append(criterion(ROOT, a.seconds))
    if not a.skip_python:
        for k in range(a.rounds):
            print(f"round {k + 1}/{a.rounds}: tactile-gym bench", flush=True)
            py["base"].append(python_bench(a.base_venv, a.steps))
            py["new"].append(python_bench(a.venv, a.steps))
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()), flush=True)
    base, new = medians(crit["base"]), medians(crit["new"])
    print("\n| criterion bench | baseline median | new median | speed-up |")
    print("|---|---:|---:|---:|")
    for name in base:
        b, n = base[name], new[name]
        print(f"| {name} | {b:.1f} µs | {n:.1f} µs | {b / n:.2f}x |")
    if py["base"]:
        base, new = medians(py["base"]), medians(py["new"])
        print("\n| tactile-gym bench: target, obs, envs | baseline steps/s | new | speed-up |")
        print("|---|---:|---:|---:|")
        for name in base:
            b, n = base[name], new[name]
            print(f"| {name} | {b:,.0f} | {n:,.0f} | {n / b:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
