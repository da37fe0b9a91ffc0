"""Runs every speed benchmark of the project in one go and writes docs/benchmarks.md.

- Rust (criterion): the control step of one scene (physics + contact, with and without the
  camera), one camera frame, VecEnv throughput at N = 1, 8, 64 (`cargo bench -p env_core`).
- Python (`tactile-gym bench`): single env through gymnasium.make, vector env at 8 and 64 envs,
  per observation mode, beside the raw Rust VecEnv.
- A soak: 10^6 vector-env steps with random actions and resets; resident memory at start and end.

Run: .venv/bin/python scripts/benchmarks.py [--quick]. Medians of one run on a shared machine:
compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.reporting import machine_info

ROOT = Path(__file__).resolve().parents[1]
CRITERION = ROOT / "target" / "criterion"


def _verdict(bench: dict, mode: str, target: float) -> str:
    rate = next(
        r["steps_per_s"]
        for r in bench["results"]
        if r["envs"] == 1 and r["obs"] == mode and r["target"].startswith("single")
    )
    return (
        f"{rate:,.0f}: met"
        if rate >= target
        else f"{rate:,.0f}: missed, {target / rate:.2f}× short"
    )


def criterion_median_us(*path: str) -> float:
    est = json.loads(CRITERION.joinpath(*path, "new", "estimates.json").read_text())
    return est["median"]["point_estimate"] / 1000.0


def run_criterion(quick: bool) -> None:
    times = ["--warm-up-time", "1", "--measurement-time", "2" if quick else "5"]
    for bench in ("scene", "camera"):
        subprocess.run(
            ["cargo", "bench", "-p", "env_core", "--bench", bench, "--", *times],
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
        )


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def soak(steps: int, n: int = 64) -> tuple[float, float, float]:
    """Random actions on the SB3-style vector env with autoresets; RSS before and after (MiB)."""
    from tactile_gym.vector import TactileForceVectorEnv

    env = TactileForceVectorEnv(n, obs_mode="ft", speed_pct=15, action_mode="velocity")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):  # warm up allocators before the first reading
        env.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
    start = rss_mib()
    t0 = time.perf_counter()
    for _ in range(steps // n):
        env.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
    rate = (steps // n) * n / (time.perf_counter() - t0)
    return start, rss_mib(), rate


@dataclass
class Measured:
    """Everything one run of this script measured; :func:`format_benchmarks` writes it up."""

    quick: bool
    load0: float
    bench: dict[str, Any]
    soak_steps: int
    rss0: float
    rss1: float
    soak_rate: float
    step: dict[str, float]
    frame: dict[str, float]
    vec: dict[int, float]
    peak_mib: float = 0.0


def measure(quick: bool) -> Measured:
    """Criterion benches, ``tactile-gym bench`` and the soak."""
    load0 = os.getloadavg()[0]
    run_criterion(quick)
    py = subprocess.run(
        [sys.executable, "-m", "tactile_gym", "bench", "--json", "--steps"]
        + ["2000" if quick else "9000"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    bench = json.loads(py.stdout.strip().splitlines()[-1])
    soak_steps = 100_000 if quick else 1_000_000
    rss0, rss1, soak_rate = soak(soak_steps)
    step = {
        k: criterion_median_us("control_step", k)
        for k in ("flat_no_camera", "nut_track_no_camera", "nut_track_with_camera")
    }
    frame = {
        k: criterion_median_us(k)
        for k in ("render_64x64_127pins", "render_128x128_127pins", "render_64x64_331pins")
    }
    vec = {n: criterion_median_us("vec_env_step", str(n)) for n in (1, 8, 64)}
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return Measured(quick, load0, bench, soak_steps, rss0, rss1, soak_rate, step, frame, vec, peak)


def _header_lines(m: Measured) -> list[str]:
    info = machine_info()
    return [
        "# Benchmarks",
        "",
        f"Made by `.venv/bin/python scripts/benchmarks.py{' --quick' if m.quick else ''}` on "
        f"{datetime.date.today().isoformat()}: {info.cpu}, {info.logical_cores} cores, "
        f"{info.system} {info.release}; load average {m.load0:.1f} at the start (the machine is "
        "shared, so compare rows of this one run). Medians; release builds.",
        "",
    ]


def _core_lines(m: Measured) -> list[str]:
    step, frame, vec = m.step, m.frame, m.vec
    flat = step["flat_no_camera"]
    verdict = "met" if flat <= 50 else f"missed, {flat / 50:.2f}× the 50 µs budget"
    return [
        "## Simulation core (Rust, criterion, one core)",
        "",
        "| what | median | per second | target |",
        "|---|---:|---:|---|",
        "| control step, flat plate, no camera (5 physics ticks + contact) | "
        f"{step['flat_no_camera']:.1f} µs | {1e6 / step['flat_no_camera']:,.0f} | ≥ 20,000 "
        f"steps/s: {verdict} |",
        f"| control step, nut track (lap average), no camera | {step['nut_track_no_camera']:.1f} "
        f"µs | {1e6 / step['nut_track_no_camera']:,.0f} | |",
        f"| control step, nut track, with the 50 Hz camera | {step['nut_track_with_camera']:.1f} "
        f"µs | {1e6 / step['nut_track_with_camera']:,.0f} | |",
        f"| one camera frame, 64 × 64, 127 pins | {frame['render_64x64_127pins']:.1f} µs | | ≤ 50 "
        f"µs: {'met' if frame['render_64x64_127pins'] <= 50 else 'missed'} |",
        f"| one camera frame, 128 × 128, 127 pins | {frame['render_128x128_127pins']:.1f} µs | | |",
        f"| one camera frame, 64 × 64, 331 pins | {frame['render_64x64_331pins']:.1f} µs | | |",
        "",
        "| VecEnv (ft source, residual actions, nut track, all cores) | median per vector step | "
        "env steps/s |",
        "|---|---:|---:|",
        *[f"| N = {n} | {vec[n]:.1f} µs | {n * 1e6 / vec[n]:,.0f} |" for n in (1, 8, 64)],
        "",
        "What bounds the control step (`perf record` of `cargo run --release --example hot [-- "
        "nuts]`):",
        "`Tactip::tick`, about 70 %: per physics tick (5 per control step) the ~210 dome points",
        "in contact each take a heightfield lookup (its normal's square root and divide are the",
        "largest single cost), the sqrt-law with its band average and the standard linear solid;",
        "rapier's own `step` of the kinematic end-effector, about 15 % (some 1.2 µs per physics",
        "tick, most of it resetting its solver buffers); the LuGre skin patch, about 5 %. "
        "Untouched",
        "skin costs nothing: a point out of contact with no elastic load only decays, and that",
        "decay is applied lazily, in one power, when the point is next touched or the pins are "
        "read;",
        "a nut only adds the rings that can reach its footprint.",
        "",
    ]


def _python_lines(m: Measured) -> list[str]:
    bench = m.bench
    return [
        "## From Python (`tactile-gym bench`)",
        "",
        "| target | obs | envs | steps/s |",
        "|---|---|---:|---:|",
        *[
            f"| {r['target']} | {r['obs']} | {r['envs']} | {r['steps_per_s']:,.0f} |"
            for r in bench["results"]
        ],
        "",
        "Every env runs PID-VA (residual action mode, zero residual) so the sensor stays in "
        "contact",
        "along the whole 2 % nut track, and episodes reset when they end.",
        "",
        "Targets from Python: ≥ 20,000 steps/s for one env in `ft` mode "
        f"({_verdict(bench, 'ft', 20_000)}), "
        f"≥ 5,000 in `image` mode ({_verdict(bench, 'image', 5_000)}).",
        "For scale: Tactile Gym (PyBullet) ran about 22 steps/s with 128 × 128 tactile images and",
        "about 830 steps/s state-only on this kind of machine, at 10 Hz control and with no force",
        "ground truth.",
        "",
    ]


def _soak_lines(m: Measured) -> list[str]:
    return [
        "## Soak",
        "",
        f"{m.soak_steps:,} vector-env steps (64 envs, `ft`, random actions, autoreset at 15 % "
        f"speed) at {m.soak_rate:,.0f} env steps/s: resident memory {m.rss0:.1f} MiB after "
        f"warm-up, {m.rss1:.1f} MiB at the end (peak {m.peak_mib:.1f} MiB).",
        "",
        "The FFPM inference benchmarks are in [results/ffpm_bench.md](results/ffpm_bench.md).",
    ]


def format_benchmarks(m: Measured) -> str:
    lines = _header_lines(m) + _core_lines(m) + _python_lines(m) + _soak_lines(m)
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick", action="store_true", help="shorter measurements, 10^5 soak steps"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks.md")
    args = parser.parse_args()
    args.out.write_text(format_benchmarks(measure(args.quick)))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
