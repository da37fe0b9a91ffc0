"""EWRC on a second sensor unit: the shipped FFPM on TacTips whose skin is stiffer or softer.

Why this study: on the sensor it was trained on, the simulator's FFPM error is fast, nearly
white next to the F/T sensor's 80 ms delay, so Eq. 14's delayed residuals can remove little of
it (``docs/results/ewrc.md``, its residual ceiling). On a real bench the error also has slow
parts (skins differ cast to cast, wear, drift), and those are what EWRC is for. A skin stiffer by
a factor ``1 + shift`` deforms less under the same load, so a model trained on the nominal skin
under-reads every axis in proportion to the load: an error that changes as slowly as the load
does, which the delayed F/T residuals can see.

For each shift this records one dataset (the ``ffpm_sim64`` recipe at a fresh master seed, the
same seed for every shift, so the units slide the same episodes; ``tactip.calib_force_n`` and
``tactip.shear_stiffness_n_m`` scaled by ``1 + shift``) and runs ewrc_eval's frame-rate study on
it: α and K tuned on that unit's val split, raw / default / tuned EWRC scored on its test split,
the free-weight residual ceiling and the lag-d error autocorrelation. Shift 0 is the nominal
sensor on fresh episodes. The train split of each unit is recorded but not used.

    tactile-gym ewrc-shift --model models/ffpm_t4.onnx --out docs/results/ewrc_shift.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.options import add_quiet_option
from tactile_gym.commands.subcommand import entry_points, recorded_command
from tactile_gym.errors import config_error
from tactile_gym.fileio import atomic_write_text
from tactile_gym.reporting import command_line, sha256_file, utc_now

from . import ewrc_eval as E
from .dataset import TRAJECTORIES, manifest_sha256
from .record import DEFAULT_SPEEDS_MM_S, record_dataset

__all__ = [
    "DEFAULT_SHIFTS",
    "skin_overrides",
    "record_unit",
    "shift_study",
    "format_report",
    "main",
]

DEFAULT_SHIFTS = (-0.15, -0.10, -0.05, 0.0, 0.05, 0.10, 0.15)
#: The skin stiffnesses a shift scales (normal: the calibration force at the calibration depth).
SCALED_FIELDS = ("calib_force_n", "shear_stiffness_n_m")


def skin_overrides(shift: float) -> dict[str, Any]:
    """Rust config overrides of a unit whose skin is ``1 + shift`` times as stiff (normal and
    shear)."""
    from tactile_gym.config import default_config

    if not -0.5 < shift < 1.0:
        raise config_error(
            "shift", f"{shift} is outside (-0.5, 1.0) (a skin 1 + shift times as stiff)"
        )
    tactip = default_config()["tactip"]
    return {"tactip": {k: float(tactip[k]) * (1.0 + shift) for k in SCALED_FIELDS}}


def record_unit(
    out_dir: str | os.PathLike[str],
    shift: float,
    *,
    episodes: int = 3,
    seed: int = 10,
    resolution: int = 64,
    trajectories: Sequence[str] = TRAJECTORIES,
    speeds_mm_s: Sequence[float] = DEFAULT_SPEEDS_MM_S,
    progress: bool = False,
) -> Path:
    """Records (or re-records) one unit's dataset into ``out_dir``; returns the folder.

    Val and test get a third of the episodes each (at least one per speed and trajectory)."""
    record_dataset(
        out_dir,
        trajectories,
        speeds_mm_s,
        episodes=episodes,
        seed=seed,
        resolution=resolution,
        fps=50,
        config=skin_overrides(shift),
        val_frac=1 / 3,
        test_frac=1 / 3,
        overwrite=True,
        progress=progress,
        command=f"ewrc_shift.record_unit(shift={shift:+.3f}, episodes={episodes}, seed={seed})",
    )
    return Path(out_dir)


def _row(shift: float, study: Mapping[str, Any], data_dir: Path) -> dict[str, Any]:
    fd, ft, ceil = study["frame_default"], study["frame_tuned"], study["ceiling"]
    return {
        "shift": shift,
        "data": str(data_dir),
        "manifest_sha256": manifest_sha256(data_dir),
        "n_test_frames": fd["raw"]["n_frames"],
        "raw_mae_n": fd["raw"]["per_axis_mae_n"],
        "raw_max_n": fd["raw"]["per_axis_max_abs_n"],
        "default": {
            "mae_n": fd["ewrc"]["per_axis_mae_n"],
            "cut_pct": fd["reduction_pct"]["per_axis"],
            "max_change_n": fd["max_abs_change_n"],
            "target_met": fd["target_met"],
        },
        "tuned": {
            "alpha": ft["ewrc_config"]["alpha"],
            "horizon": ft["ewrc_config"]["horizon"],
            "mae_n": ft["ewrc"]["per_axis_mae_n"],
            "cut_pct": ft["reduction_pct"]["per_axis"],
            "max_change_n": ft["max_abs_change_n"],
            "target_met": ft["target_met"],
        },
        "ceiling_cut_pct": ceil["measured"]["mae_cut_pct"],
        "autocorr_lag_d": ceil["autocorr_lag_d"],
    }


@dataclass(frozen=True)
class ShiftStudy:
    """What one study records and scores: the units' skin shifts and each unit's dataset.
    Checked when built, so a bad value fails before the first unit is recorded."""

    shifts: Sequence[float] = DEFAULT_SHIFTS
    episodes: int = 3
    seed: int = 10
    threads: int = 1
    trajectories: Sequence[str] = TRAJECTORIES
    speeds_mm_s: Sequence[float] = DEFAULT_SPEEDS_MM_S

    def __post_init__(self) -> None:
        episodes = self.episodes
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 3:
            raise config_error(
                "episodes", f"{episodes!r}: need >= 3 (one val and one test episode per speed)"
            )
        for shift in self.shifts:
            skin_overrides(shift)


def shift_study(
    model_path: str | os.PathLike[str],
    work_dir: str | os.PathLike[str],
    study: ShiftStudy | None = None,
    *,
    say: Callable[[str], None] = lambda msg: None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """One row per shift (see the module docstring); datasets go to ``work_dir/unit_<shift>``;
    ``study`` defaults to ``ShiftStudy()``."""
    study = study or ShiftStudy()
    from tqdm.auto import tqdm

    rows = []
    for shift in tqdm(list(study.shifts), desc="sensor units", unit="unit", disable=not progress):
        data_dir = record_unit(
            Path(work_dir) / f"unit_{shift:+.3f}",
            shift,
            episodes=study.episodes,
            seed=study.seed,
            trajectories=study.trajectories,
            speeds_mm_s=study.speeds_mm_s,
        )
        scores = E.frame_rate_study(data_dir, model_path, threads=study.threads)
        rows.append(_row(shift, scores, data_dir))
        r = rows[-1]
        say(
            f"shift {shift:+.2f}: raw MAE {'/'.join(f'{x:.3f}' for x in r['raw_mae_n'])} N, "
            "default EWRC cut "
            f"{'/'.join(f'{x:.1f}' for x in r['default']['cut_pct'])} %"
        )
    return rows


def _plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shifts = [100.0 * r["shift"] for r in rows]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.8))
    for a, (name, colour) in enumerate(
        zip("xyz", ("tab:blue", "tab:orange", "tab:green"), strict=True)
    ):
        ax0.plot(
            shifts, [r["raw_mae_n"][a] for r in rows], "o-", color=colour, label=f"raw FFPM, {name}"
        )
        ax0.plot(
            shifts,
            [r["default"]["mae_n"][a] for r in rows],
            "s--",
            color=colour,
            alpha=0.7,
            label=f"default EWRC, {name}",
        )
        ax1.plot(
            shifts,
            [r["default"]["cut_pct"][a] for r in rows],
            "s-",
            color=colour,
            label=f"default EWRC, {name}",
        )
        ax1.plot(
            shifts,
            [r["tuned"]["cut_pct"][a] for r in rows],
            "^:",
            color=colour,
            label=f"tuned on val, {name}",
        )
    ax1.axhline(E.TARGET_CUT_PCT, color="k", lw=0.8, ls="--")
    ax1.text(shifts[0], E.TARGET_CUT_PCT + 1, "target: 10 % cut", fontsize=8)
    ax0.set(
        xlabel="skin stiffness vs training sensor (%)",
        ylabel="test MAE (N)",
        title="FFPM on another sensor unit",
    )
    ax1.set(
        xlabel="skin stiffness vs training sensor (%)",
        ylabel="MAE cut by EWRC (%)",
        title="EWRC (Eq. 14) MAE cut",
    )
    ax0.legend(fontsize=7, ncol=2)
    ax1.legend(fontsize=7, ncol=2)
    for ax in (ax0, ax1):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _xyz(values: Sequence[float], fmt: str) -> str:
    return " / ".join(format(v, fmt) for v in values)


def _reading(rows: Sequence[Mapping[str, Any]]) -> str:
    """How the default EWRC cut goes with the error's lag-d autocorrelation, over units and axes."""
    ac = np.array([r["autocorr_lag_d"] for r in rows], float).ravel()
    cut = np.array([r["default"]["cut_pct"] for r in rows], float).ravel()
    if len(ac) < 3 or np.ptp(ac) == 0 or np.ptp(cut) == 0:
        return "- Too few units to relate the EWRC cut to the error's autocorrelation."
    r = float(np.corrcoef(ac, cut)[0, 1])
    lo, hi = int(np.argmin(ac)), int(np.argmax(ac))
    return (
        f"- Over the {len(rows)} units × 3 axes, the default EWRC cut and the raw error's lag-d "
        "autocorrelation "
        f"correlate with r = {r:.2f}: from {cut[lo]:+.1f} % at autocorrelation {ac[lo]:.2f} to "
        f"{cut[hi]:+.1f} % at "
        f"{ac[hi]:.2f}. EWRC removes the part of FFPM's error that persists over the F/T sensor's "
        "delay."
    )


def format_report(result: Mapping[str, Any]) -> str:
    h, rows = result["header"], result["rows"]
    lines = [
        "# EWRC on other sensor units (skin stiffness shifted)",
        "",
        "Generated by `tactile_gym.ffpm.ewrc_shift`; every number below comes from this run.",
        "",
        f"- Command: `{h['command']}`",
        f"- Model: `{h['model']}` (sha256 `{h['model_sha256'][:16]}…`), Rust `FfpmEstimator`, "
        "streaming, "
        f"{h['threads']} ONNX Runtime thread(s)",
        f"- Data: one dataset per unit, recorded by this command (master seed {h['seed']} for "
        "every unit, "
        f"{h['episodes']} episodes per trajectory ({', '.join(h['trajectories'])}) at "
        f"{min(h['speeds_mm_s']):g} mm/s and proportionally more at faster speeds "
        f"({' / '.join(format(v, 'g') for v in h['speeds_mm_s'])} mm/s), "
        "64 × 64 px at 50 fps; val and test a third each). A unit's skin is `1 + shift` times as "
        "stiff: "
        "`tactip.calib_force_n` and `tactip.shear_stiffness_n_m` scaled.",
        f"- Machine: {h['machine']}; load average at start "
        f"{', '.join(f'{x:.2f}' for x in h['loadavg_start'])}",
        f"- Date (UTC): {h['date']}; wall time {result['wall_s']:.0f} s",
        "",
        "Per unit: α and K tuned on that unit's val split (the ewrc-eval grid), everything scored "
        "on its test split "
        "(frames from the T-th of each episode, vs `force_true`; per axis x / y / z). `default`: "
        "the Rust default "
        f"EwrcConfig (α {E.DEFAULT_EWRC['alpha']}, K {E.DEFAULT_EWRC['horizon']}). Target (issue "
        "5): MAE cut ≥ "
        f"{E.TARGET_CUT_PCT:g} % on every axis, max error not raised.",
        "",
        "| skin stiffness | test frames | raw FFPM MAE (N) | default EWRC cut | target met? | "
        "tuned α, K | tuned cut | target met? "
        "| ceiling cut | lag-d error autocorr. |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d, t = r["default"], r["tuned"]
        lines.append(
            f"| {100 * r['shift']:+.0f} % | {r['n_test_frames']} | {_xyz(r['raw_mae_n'], '.3f')} | "
            f"{_xyz(d['cut_pct'], '+.1f')} % | "
            f"{'yes' if d['target_met'] else 'no'} | {t['alpha']:g}, {t['horizon']} | "
            f"{_xyz(t['cut_pct'], '+.1f')} % | "
            f"{'yes' if t['target_met'] else 'no'} | {_xyz(r['ceiling_cut_pct'], '+.1f')} % | "
            f"{_xyz(r['autocorr_lag_d'], '.2f')} |"
        )
    lines += [
        "",
        "Cuts are 100 · (1 − MAE_EWRC / MAE_raw) (positive is better). `ceiling`: the free-weight "
        "least-squares "
        "correction from the same delayed residuals (fitted on val, scored on test), a guide to "
        "what any Eq. 14 "
        "weighting could remove. `lag-d error autocorr.`: correlation of the raw FFPM error with "
        "itself d = 4 frames "
        "earlier, on test.",
        "",
        "Max |error| change (N, x / y / z; positive means EWRC raised the largest error):",
        "",
        "| skin stiffness | raw max | default EWRC Δmax | tuned Δmax |",
        "|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {100 * r['shift']:+.0f} % | {_xyz(r['raw_max_n'], '.2f')} | "
            f"{_xyz(r['default']['max_change_n'], '+.2f')} | "
            f"{_xyz(r['tuned']['max_change_n'], '+.2f')} |"
        )
    met = [f"{100 * r['shift']:+.0f} %" for r in rows if r["default"]["target_met"]]
    lines += [
        "",
        f"![FFPM and EWRC on other sensor units]({result['figure']})",
        "",
        "- Default EWRC meets the target on the units: "
        + (", ".join(met) if met else "none")
        + ".",
        _reading(rows),
        "",
    ]
    return "\n".join(lines)


def build_report(
    model_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    work_dir: str | os.PathLike[str],
    study: ShiftStudy | None = None,
    *,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Runs :func:`shift_study` and writes ``out`` (markdown), ``out``'s ``.json`` and ``<out
    stem>/ewrc_shift.png``."""
    study = study or ShiftStudy()
    t0 = time.perf_counter()
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    out = Path(out)
    fig_dir = out.parent / out.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    header = {
        "command": command or command_line(),
        "seed": study.seed,
        "episodes": study.episodes,
        "model": str(model_path),
        "model_sha256": sha256_file(model_path),
        "machine": E.machine_description(),
        "date": utc_now().isoformat(timespec="seconds"),
        "loadavg_start": list(os.getloadavg()),
        "threads": study.threads,
        "trajectories": list(study.trajectories),
        "speeds_mm_s": [float(v) for v in study.speeds_mm_s],
    }
    rows = shift_study(model_path, work_dir, study, say=say, progress=progress)
    _plot(rows, fig_dir / "ewrc_shift.png")
    result = {
        "header": header,
        "rows": rows,
        "figure": f"{fig_dir.name}/ewrc_shift.png",
        "wall_s": time.perf_counter() - t0,
    }
    atomic_write_text(
        out.with_suffix(".json"), json.dumps(result, indent=1, allow_nan=False) + "\n"
    )
    atomic_write_text(out, format_report(result))
    say(f"wrote {out} ({result['wall_s']:.0f} s)")
    return result


def _shifts(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"{text!r}: comma-separated numbers, e.g. -0.1,0,0.1"
        ) from exc
    bad = [v for v in values if not -0.5 < v < 1.0]
    if not values or bad:
        raise argparse.ArgumentTypeError(f"{text!r}: each shift must be in (-0.5, 1.0)")
    return values


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        type=Path,
        default=Path("models/ffpm_t4.onnx"),
        help="full model NAME.onnx (parts beside it)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("docs/results/ewrc_shift.md"),
        help="report (figure goes to <stem>/)",
    )
    p.add_argument(
        "--work-dir",
        type=Path,
        default=Path("data/ewrc_shift"),
        help="where the units' datasets are recorded",
    )
    p.add_argument(
        "--shifts",
        type=_shifts,
        default=list(DEFAULT_SHIFTS),
        help="skin stiffness shifts, comma separated (0.1: 10 %% stiffer; a list that starts with "
        "a minus needs --shifts=...; default -0.15 … 0.15)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=3,
        help="episodes per trajectory at 20 mm/s (>= 3; default 3)",
    )
    p.add_argument(
        "--seed", type=int, default=10, help="master seed of every unit's episodes (default 10)"
    )
    p.add_argument(
        "--threads", type=int, default=1, help="ONNX Runtime intra-op threads (default 1)"
    )
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    study = ShiftStudy(args.shifts, args.episodes, args.seed, args.threads)
    command = recorded_command(args)
    build_report(
        args.model, args.out, args.work_dir, study, command=command, progress=args.progress
    )
    return 0


add_parser, main = entry_points(
    "ewrc-shift",
    "EWRC on other sensor units (skin stiffness shifted); writes docs/results/ewrc_shift.md",
    __doc__,
    _add_arguments,
    "tactile_gym.ffpm.ewrc_shift",
)


if __name__ == "__main__":
    raise SystemExit(main())
