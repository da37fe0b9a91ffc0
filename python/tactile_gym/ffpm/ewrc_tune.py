"""``tactile-gym ewrc-tune``: the Rust EWRC's settings tuned on validation data, scored on test
data and in the loop (issue 17 item 4). The Rust EWRC is the only implementation: every
number comes from ``_core.ewrc_correct`` (frame rate), ``_core.ewrc_observe`` (control rate)
or the Rust streaming estimator.

1. **α and K** (``alpha``, ``horizon``: F_c(t) = F_p(t) + Σ_{k=d}^{d+K} α^k e(t − k)) on the
   dataset's **val** split at frame rate, by overall MAE
   (:func:`tactile_gym.ffpm.ewrc_frame.tune_frame_rate`, one raw model pass, offline Rust EWRC).
2. **β and the prediction horizon** (``beta``, ``prediction_steps``: how F_c is carried
   forward over the control ticks between frames; 0 holds F_c) at control rate, on loop
   rollouts of the tuning controllers with **validation seeds** (``seed + 1000 + i``, apart from
   the evaluation seeds ``seed + i``), by overall MAE of the replayed Rust observer.
3. **Scores**: the dataset's **test** split at frame rate through the streaming Rust estimator
   (raw, default EWRC, tuned EWRC; per-axis MAE and max |error|, and issue 17's target: a cut of
   at least 10 % on every axis without a higher maximum), and the loop
   (:mod:`tactile_gym.ffpm.loop_eval`'s controllers on the evaluation seeds, raw vs default vs
   tuned, from the same rollouts).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.options import (
    add_seed_option,
    add_speeds_pct_option,
    comma_list,
    positive_float,
    positive_int,
)
from tactile_gym.commands.subcommand import entry_points, recorded_command
from tactile_gym.reporting import produced_by

from . import loop_eval as le
from .ewrc_common import (
    ALPHA_GRID,
    BETA_GRID,
    DEFAULT_EWRC,
    HORIZON_GRID,
    ewrc_config,
    ewrc_observe,
    study_estimator,
)

PREDICTION_GRID = (0, 1, 2, 3)
VALIDATION_SEED_OFFSET = 1000


def frame_rate_tuning(
    data_dir: Path, model: Path, alphas: Sequence[float], horizons: Sequence[int]
) -> dict[str, Any]:
    """Step 1: (α, K) on val; the chosen config and the test scores of raw, default, tuned."""
    from .ewrc_frame import (
        _model_frames,
        load_episodes,
        run_sequences,
        tune_frame_rate,
    )

    skip = _model_frames(model) - 1
    raw_est = study_estimator(model, "raw")
    val = load_episodes(data_dir, "val")
    tuning = tune_frame_rate(
        run_sequences(raw_est, val), val, skip, alphas, horizons, DEFAULT_EWRC["delay_frames"]
    )
    del val
    return {
        "skip_frames": skip,
        "grid": tuning["grid"],
        "best": tuning["best"],
        "raw_mae_n": tuning["raw_mae_n"],
    }


def _test_frame_rate(data_dir: Path, model: Path, tuned: Mapping[str, Any]) -> dict[str, Any]:
    from .ewrc_frame import evaluate_frame_rate, load_episodes, run_sequences

    test = load_episodes(data_dir, "test")
    raw = run_sequences(study_estimator(model, "raw"), test)
    out = {}
    for name, cfg in (("default", None), ("tuned", tuned)):
        r = evaluate_frame_rate(data_dir, model, "test", cfg, raw_preds=raw, episodes=test)
        r.pop("_preds")
        out[name] = r
    return out


def _rollouts(
    controllers: Sequence[str],
    speeds: Sequence[float],
    tracks: Sequence[str],
    episodes: int,
    seed: int,
    raw: Any,
    sensor: str | None = None,
) -> list[dict[str, Any]]:
    """Loop rollouts with their raw held estimates, one dict per (controller, track, speed), on
    sensor build ``sensor`` (default the env's)."""
    from . import loop_controllers as lc

    out = []
    for c in controllers:
        for t in tracks:
            for v in speeds:
                rolls = [lc.rollout(c, t, v, seed + i, sensor=sensor) for i in range(episodes)]
                ests = [le.estimates(r, raw) for r in rolls]
                out.append(
                    {"controller": c, "track": t, "speed_pct": float(v), "rolls": rolls,
                     "raw": [e["ffpm"] for e in ests]}
                )  # fmt: skip
    return out


def _replay_errors(cells: Sequence[Mapping[str, Any]], cfg: Mapping[str, Any] | None) -> np.ndarray:
    """|estimate − true| of every scored row of ``cells``: raw (``cfg`` None) or EWRC."""
    errs = []
    for cell in cells:
        for r, held in zip(cell["rolls"], cell["raw"], strict=True):
            measured = np.ascontiguousarray(r.rows["wrench_measured"][:, :3])
            est = (
                held if cfg is None else ewrc_observe(r.rows["camera_ticked"], held, measured, cfg)
            )
            errs.append(np.abs(est[1:] - r.rows["force_true"][1:]))
    return np.concatenate(errs)


def control_rate_tuning(
    cells: Sequence[Mapping[str, Any]],
    base: Mapping[str, Any],
    betas: Sequence[float],
    steps: Sequence[int],
) -> dict[str, Any]:
    """Step 2: (β, prediction_steps) by the overall MAE of the replayed observer."""
    grid = []
    for p in steps:
        for b in betas if p > 0 else [DEFAULT_EWRC["beta"]]:
            cfg = ewrc_config(**base, beta=float(b), prediction_steps=int(p))
            e = _replay_errors(cells, cfg)
            grid.append(
                {"beta": float(b), "prediction_steps": int(p), "mae_n": float(e.mean()),
                 "per_axis_mae_n": e.mean(axis=0).tolist()}
            )  # fmt: skip
    return {"grid": grid, "best": min(grid, key=lambda g: g["mae_n"])}


def loop_scores(
    cells: Sequence[Mapping[str, Any]], configs: Mapping[str, Mapping[str, Any] | None]
) -> list[dict[str, Any]]:
    """Per cell and config (None: raw FFPM): per-axis MAE and max |error| of the loop rows."""
    out = []
    for cell in cells:
        row: dict[str, Any] = {k: cell[k] for k in ("controller", "track", "speed_pct")}
        for name, cfg in configs.items():
            e = _replay_errors([cell], cfg)
            row[name] = {
                "per_axis_mae_n": e.mean(axis=0).tolist(),
                "per_axis_max_abs_n": e.max(axis=0).tolist(),
                "n_steps": int(e.shape[0]),
            }
        out.append(row)
    return out


def tune(args: argparse.Namespace) -> dict[str, Any]:
    """The whole study (module docstring) for ``args``."""
    from . import loop_controllers as lc

    t0 = time.perf_counter()
    model = args.model or le._default_model()
    controllers = args.controllers or lc.default_controllers()
    for c in controllers:
        lc.parse_controller(c)
    if args.sensor is not None:
        from tactile_gym.config import sensor_preset

        sensor_preset(args.sensor)  # an unknown build is refused before any work
    frame = frame_rate_tuning(args.data, model, args.alphas, args.horizons)
    base = {"alpha": frame["best"]["alpha"], "horizon": frame["best"]["horizon"]}
    raw = study_estimator(model, "raw")
    val_cells = _rollouts(
        controllers, args.speeds_pct, args.tracks, args.val_episodes,
        args.seed + VALIDATION_SEED_OFFSET, raw, args.sensor,
    )  # fmt: skip
    control = control_rate_tuning(val_cells, base, args.betas, args.prediction_steps)
    del val_cells
    best = control["best"]
    tuned = ewrc_config(**base, beta=best["beta"], prediction_steps=best["prediction_steps"])
    test_frame = _test_frame_rate(args.data, model, tuned)
    test_cells = _rollouts(
        controllers, args.speeds_pct, args.tracks, args.episodes, args.seed, raw, args.sensor
    )
    configs = {"ffpm": None, "ewrc_default": ewrc_config(), "ewrc_tuned": tuned}
    loop = loop_scores(test_cells, configs)
    pooled = {
        name: _replay_errors(test_cells, cfg).mean(axis=0).tolist() for name, cfg in configs.items()
    }
    return {
        "tuned": tuned,
        "default": ewrc_config(),
        "frame_tuning": frame,
        "control_tuning": control,
        "test_frame": test_frame,
        "loop": loop,
        "loop_pooled_per_axis_mae_n": pooled,
        "wall_s": time.perf_counter() - t0,
        "model": str(model),
        "sensor": args.sensor or "tactip-v1",
        "command": recorded_command(args),
    }


def _axes(v: Sequence[float], digits: int = 3) -> str:
    return " / ".join(f"{x:.{digits}f}" for x in v)


def _settings(cfg: Mapping[str, Any]) -> str:
    keys = ("alpha", "horizon", "beta", "prediction_steps", "delay_frames", "printed_form")
    return ", ".join(f"{k} {cfg[k]}" for k in keys)


def _test_section(tf: Mapping[str, Any]) -> list[str]:
    lines = [
        "| estimate | MAE x / y / z (N) | max abs x / y / z (N) | MAE cut x / y / z (%) | "
        "target met |",
        "|---|---|---|---|---|",
        f"| FFPM | {_axes(tf['default']['raw']['per_axis_mae_n'], 4)} | "
        f"{_axes(tf['default']['raw']['per_axis_max_abs_n'], 2)} | – | – |",
    ]
    for name in ("default", "tuned"):
        r = tf[name]
        lines.append(
            f"| EWRC {name} | {_axes(r['ewrc']['per_axis_mae_n'], 4)} | "
            f"{_axes(r['ewrc']['per_axis_max_abs_n'], 2)} | "
            f"{_axes(r['reduction_pct']['per_axis'], 1)} | {'yes' if r['target_met'] else 'no'} |"
        )
    return lines


def format_report(r: Mapping[str, Any]) -> str:
    """The markdown report of an ``ewrc-tune`` result."""
    fr, cr, h = r["frame_tuning"], r["control_tuning"], r["header"]
    top = sorted(fr["grid"], key=lambda g: g["mae_n"])[:5]
    lines = [
        "# EWRC tuned on validation, scored on test and in the loop",
        "",
        f"{produced_by(r['command'], h, r['wall_s'])} Model `{r['model']}`; loop rollouts on "
        f"sensor build `{r.get('sensor', 'tactip-v1')}`.",
        "",
        *h.get("notes", []),
        "",
        "How (`tactile_gym.ffpm.ewrc_tune`): α and K on the dataset's val split at frame rate; β "
        "and the prediction steps on loop rollouts with validation seeds (seed + 1000 + i); "
        "test split and loop (evaluation seeds seed + i) scored with every number from the Rust "
        "EWRC.",
        "",
        "## Parameters",
        "",
        f"- tuned: {_settings(r['tuned'])}",
        f"- Rust default (`ffpm_ewrc` today): {_settings(r['default'])}",
        "",
        "Best (α, K) on val by overall frame MAE (raw FFPM: "
        f"{fr.get('raw_mae_n', float('nan')):.4f} N):",
        "",
        "| α | K | MAE (N) | MAE x / y / z (N) |",
        "|---|---|---|---|",
        *[
            f"| {g['alpha']:g} | {g['horizon']} | {g['mae_n']:.4f} | "
            f"{_axes(g['per_axis_mae_n'], 4)} |"
            for g in top
        ],
        "",
        "(β, prediction steps) on the validation rollouts, overall MAE of every control row:",
        "",
        "| β | prediction steps | MAE (N) |",
        "|---|---|---|",
        *[f"| {g['beta']:g} | {g['prediction_steps']} | {g['mae_n']:.4f} |" for g in cr["grid"]],
        "",
        "## Test split (frame rate)",
        "",
        *_test_section(r["test_frame"]),
        "",
        "## In the loop (evaluation seeds), MAE x / y / z (N)",
        "",
        "| controller | track | speed % | FFPM | EWRC default | EWRC tuned |",
        "|---|---|---|---|---|---|",
        *[
            f"| {c['controller']} | {c['track']} | {c['speed_pct']:g} | "
            f"{_axes(c['ffpm']['per_axis_mae_n'])} | {_axes(c['ewrc_default']['per_axis_mae_n'])} "
            f"| {_axes(c['ewrc_tuned']['per_axis_mae_n'])} |"
            for c in r["loop"]
        ],
        "| all cells pooled | | | "
        + " | ".join(
            _axes(r["loop_pooled_per_axis_mae_n"][k])
            for k in ("ffpm", "ewrc_default", "ewrc_tuned")
        )
        + " |",
    ]
    return "\n".join(lines) + "\n"


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", type=Path, required=True, help="dataset with val and test splits")
    p.add_argument("--model", type=Path, default=None, help="FFPM NAME.onnx (default shipped)")
    p.add_argument("--alphas", type=comma_list(positive_float), default=list(ALPHA_GRID))
    p.add_argument("--horizons", type=comma_list(int), default=list(HORIZON_GRID))
    p.add_argument("--betas", type=comma_list(float), default=list(BETA_GRID))
    p.add_argument("--prediction-steps", type=comma_list(int), default=list(PREDICTION_GRID))
    p.add_argument("--controllers", type=comma_list(str), default=None)
    p.add_argument(
        "--sensor",
        default=None,
        help="sensor build of the loop rollouts (tactip-v1, tactip-v2, tactip-v3; default the "
        "env's, tactip-v1): the build the model and the dataset are of",
    )
    add_speeds_pct_option(p)
    p.add_argument("--tracks", type=comma_list(str, ("line", "circle")), default=["line"])
    p.add_argument("--val-episodes", type=positive_int, default=1, help="per cell, tuning")
    p.add_argument("--episodes", type=positive_int, default=2, help="per cell, scoring")
    add_seed_option(p, "evaluation seeds seed + i; tuning seeds seed + 1000 + i")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--report", type=Path, default=None, help="write the markdown report here")
    p.add_argument("--note", action="append", default=[], help="a line for the report header")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tactile_gym.reporting import git_commit, machine_info, utc_now

    from .metrics import json_safe

    r = tune(args)
    m = machine_info()
    r["header"] = {
        "seed": args.seed,
        "commit": git_commit(),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": utc_now().strftime("%Y-%m-%d %H:%M UTC"),
        "notes": list(args.note),
    }
    for path, text in (
        (args.json, lambda: json.dumps(json_safe(r), indent=1, allow_nan=False) + "\n"),
        (args.report, lambda: format_report(r)),
    ):
        if path is not None:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(text(), encoding="utf-8")
            tmp.replace(path)
    tf = r["test_frame"]
    print(f"tuned EWRC: {r['tuned']}")
    print(
        "test frame MAE x/y/z: raw "
        + " / ".join(f"{x:.4f}" for x in tf["default"]["raw"]["per_axis_mae_n"])
        + ", default "
        + " / ".join(f"{x:.4f}" for x in tf["default"]["ewrc"]["per_axis_mae_n"])
        + ", tuned "
        + " / ".join(f"{x:.4f}" for x in tf["tuned"]["ewrc"]["per_axis_mae_n"])
    )
    for name, v in r["loop_pooled_per_axis_mae_n"].items():
        print(f"loop {name:13s} MAE x/y/z " + " / ".join(f"{x:.3f}" for x in v))
    return 0


add_parser, main = entry_points(
    "ewrc-tune",
    "tune the Rust EWRC (alpha, K on val frames; beta, prediction steps on validation loop "
    "seeds) and score it on test and in the loop",
    __doc__,
    _add_arguments,
    "tactile_gym.ffpm.ewrc_tune",
)

if __name__ == "__main__":
    raise SystemExit(main())
