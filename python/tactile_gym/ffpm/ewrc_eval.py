"""EWRC evaluation (Sec. III-E): builds ``docs/results/ewrc.md`` and its figures.

Everything runs through the Rust estimator ``tactile_gym._core.FfpmEstimator``, the code behind
the env's ``ffpm`` / ``ffpm_ewrc`` observation modes (ONNX Runtime, 1 intra-op thread).

Frame rate (Eq. 14)
===================

Each episode of a split goes through ``FfpmEstimator.run_sequence(frames, ft_measured[:, :3])``
once with ``correction="raw"`` (F_p) and once with ``correction="ewrc"`` (F_c). The dataset's
``ft_measured`` at frame t is the F/T reading that *arrives* at frame t (the simulated sensor is
already 4 frames = 80 ms late, low-passed and noisy), exactly what the env hands the estimator.
Scored against ``force_true`` on every frame from the model's T-th on (the first T − 1 frames
of an episode have no full window; :mod:`tactile_gym.ffpm.evaluate` scores the same frames):
MAE per axis, overall MAE (all axes pooled), max |error| per axis, per sliding speed.

Tuning: α and K (``horizon``) are picked on the **validation** split by overall frame MAE, on a
grid. The grid is scored with :func:`ewrc_correct` (``_core.ewrc_correct``: the Rust
``ffpm::ewrc`` run offline) on the Rust raw outputs (one model pass); it is checked against the
streaming estimator's EWRC on the chosen point (``replica_max_abs_diff_n``), and every reported
test number comes from the streaming Rust path.

Control rate (Eq. 16–21)
========================

Rollouts of the NutTrack env (``_core.Env(config, "external", "velocity")`` with an attached
``FfpmEstimator``; the same code as ``gymnasium.make("tactile_gym/NutTrack-v0",
obs_mode="ffpm_ewrc")``, checked bit for bit for the default config), driven by the PID
variable-admittance law (``_core.Controller("pid-va")``, action = command / v_max clipped to
[−1, 1]), 200 Hz control, 50 Hz camera. The estimate after every control step is scored against
the true force (all steps after the reset, ticks p = 0 … 3 after a frame). Two drives:

- ``paired``: the controller reads the TRUE force, so every estimator sees the same trajectory,
  frames and F/T readings; differences are the estimator's alone. β is tuned here on separate
  seeds (``seed + 100 + i``) with the Rust observer replayed offline (``_core.ewrc_observe``,
  checked against the rollouts), then
  every config is rolled out in Rust on the evaluation seeds (``seed + i``).
- ``closed``: the controller reads the estimate (the deployed loop); trajectories differ per
  estimator, episodes may end early (safety force or contact loss), both reported.

Configs: raw FFPM held between frames; EWRC holding F_c (``prediction_steps = 0``: predict(p)
returns F_c for every p, the β → 1 limit of the consistent form, since ``validate()`` requires
β < 1); consistent form with the tuned β; printed form (Eq. 20–21 as printed) with β = 1 − α
(Remark 2) and with its own tuned β; and the Rust default config (what ``ffpm_ewrc`` runs).

Result keys
===========

:func:`evaluate_frame_rate` returns :data:`FRAME_RESULT_KEYS` (and ``_preds``, the per-episode
estimates, for plots); its ``"raw"`` and ``"ewrc"``
entries are :func:`score_frames` dicts with :data:`SCORE_KEYS` (``per_speed`` maps a speed label
to the same keys without ``per_speed``). :func:`build_report` returns the whole result dict
(``frame``, ``tuning``, ``frame_default``, ``frame_tuned``, ``control``, ``figures``, ``header``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.commands.options import add_quiet_option
from tactile_gym.commands.subcommand import add_subcommand, keyword_args, recorded_command
from tactile_gym.reporting import command_line, machine_info, sha256_file, utc_now

from .dataset import manifest_sha256
from .ewrc_common import (
    ALPHA_GRID,
    DEFAULT_EWRC,
    FRAME_RESULT_KEYS,
    HORIZON_GRID,
    PAPER_MAE,
    SCORE_KEYS,
    TARGET_CUT_PCT,
    ewrc_config,
    ewrc_correct,
    ewrc_observe,
    study_estimator,
)
from .ewrc_control import control_rate_eval, env_config_json, rollout
from .ewrc_frame import (
    _score,
    evaluate_frame_rate,
    frame_rate_study,
    load_episodes,
    residual_ceiling,
    run_sequences,
    score_frames,
    tune_frame_rate,
)
from .ewrc_plots import _plot_control, _plot_episode
from .ewrc_text import format_report

__all__ = [
    "DEFAULT_EWRC",
    "FRAME_RESULT_KEYS",
    "SCORE_KEYS",
    "TARGET_CUT_PCT",
    "add_parser",
    "add_report_parser",
    "build_report",
    "control_rate_eval",
    "env_config_json",
    "evaluate_frame_rate",
    "ewrc_config",
    "ewrc_correct",
    "ewrc_observe",
    "format_report",
    "frame_rate_study",
    "load_episodes",
    "machine_description",
    "residual_ceiling",
    "rollout",
    "run",
    "run_sequences",
    "score_frames",
    "study_estimator",
    "summary",
    "tune_frame_rate",
]


# ----------------------------------------------------------------------------------------------
# Report


def machine_description() -> str:
    m = machine_info()
    return f"{m.cpu}, {m.logical_cores} logical cores, {m.platform}"


def _header(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    seed: int,
    threads: int,
    command: str | None,
) -> dict[str, Any]:
    """The report's provenance: command, inputs by hash, machine, time."""
    return {
        "command": command or command_line(),
        "seed": seed,
        "data": str(data_dir),
        "manifest_sha256": manifest_sha256(data_dir),
        "model": str(model_path),
        "model_sha256": sha256_file(model_path),
        "machine": machine_description(),
        "date": utc_now().isoformat(timespec="seconds"),
        "loadavg_start": list(os.getloadavg()),
        "threads": threads,
    }


def _pick_episode(test: Sequence[Mapping[str, Any]], plot_episode: int | None) -> int:
    """The test episode of the figures: ``plot_episode``, else the first 50 mm/s line."""
    if plot_episode is None:
        return next(
            (
                i
                for i, ep in enumerate(test)
                if ep["speed_mm_s"] == 50.0 and ep["trajectory"] == "line"
            ),
            0,
        )
    ids = [ep["episode_id"] for ep in test]
    if plot_episode not in ids:
        raise ValueError(f"episode {plot_episode} is not in the test split ({ids})")
    return ids.index(plot_episode)


def build_report(
    data_dir: str | os.PathLike[str],
    model_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    seed: int = 0,
    n_seeds: int = 3,
    speeds: Sequence[float] = (20.0, 150.0),
    threads: int = 1,
    alphas: Sequence[float] = ALPHA_GRID,
    horizons: Sequence[int] = HORIZON_GRID,
    plot_episode: int | None = None,
    control: bool = True,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Runs everything and writes ``out`` (markdown) and ``<out stem>/*.png``; returns the
    results."""
    t_start = time.perf_counter()
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    out = Path(out)
    fig_dir = out.parent / out.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    header = _header(data_dir, model_path, seed, threads, command)
    study = frame_rate_study(
        data_dir, model_path, threads=threads, alphas=alphas, horizons=horizons, say=say
    )
    skip, test, test_raw = study["skip_frames"], study.pop("_test"), study.pop("_test_raw")
    tuning, tuned_cfg, frame_tuned = study["tuning"], study["tuned_config"], study["frame_tuned"]
    frame_default, ceiling = study["frame_default"], study["ceiling"]
    pick = _pick_episode(test, plot_episode)
    ewrc_pred = frame_tuned["_preds"]["ewrc"][pick]
    figures = _plot_episode(
        test[pick],
        test_raw[pick],
        ewrc_pred,
        skip,
        fig_dir,
        f"α {tuned_cfg['alpha']:g}, K {tuned_cfg['horizon']}",
    )
    true = test[pick]["force_true"][skip:]
    plotted = {
        "episode_id": test[pick]["episode_id"],
        "raw": _score(np.abs(test_raw[pick][skip:] - true)),
        "ewrc": _score(np.abs(ewrc_pred[skip:] - true)),
    }
    del test, test_raw

    ctrl = None
    if control:
        ctrl = control_rate_eval(
            model_path,
            tuned_cfg["alpha"],
            tuned_cfg["horizon"],
            speeds=speeds,
            seed=seed,
            n_seeds=n_seeds,
            threads=threads,
            log=say,
        )
        figures += _plot_control(ctrl, fig_dir)
    result = {
        "header": header,
        "tuning": tuning,
        "tuned_config": tuned_cfg,
        "frame_default": frame_default,
        "frame_tuned": frame_tuned,
        "ceiling": ceiling,
        "control": ctrl,
        "figures": [f"{fig_dir.name}/{f}" for f in figures],
        "plotted_episode": plotted,
        "wall_s": time.perf_counter() - t_start,
    }
    out.write_text(format_report(result))
    out.with_suffix(".json").write_text(
        json.dumps(summary(result), indent=1, allow_nan=False) + "\n"
    )
    say(f"wrote {out} and {out.with_suffix('.json').name} ({result['wall_s']:.0f} s)")
    return result


def summary(r: Mapping[str, Any]) -> dict[str, Any]:
    """The frame-rate results that ``report ffpm`` embeds (written beside the markdown as JSON)."""
    fd, ft = r["frame_default"], r["frame_tuned"]

    def scores(s: Mapping[str, Any]) -> dict[str, Any]:
        return {k: s[k] for k in ("mae_n", "per_axis_mae_n", "per_axis_max_abs_n", "n_frames")}

    return {
        "header": r["header"],
        "paper_mae_n": PAPER_MAE,
        "raw": scores(fd["raw"]),
        "default": {
            "config": fd["ewrc_config"],
            **scores(fd["ewrc"]),
            "reduction_pct": fd["reduction_pct"],
            "max_abs_change_n": fd["max_abs_change_n"],
            "target_met": fd["target_met"],
        },
        "tuned": {
            "config": ft["ewrc_config"],
            **scores(ft["ewrc"]),
            "reduction_pct": ft["reduction_pct"],
            "max_abs_change_n": ft["max_abs_change_n"],
            "target_met": ft["target_met"],
        },
        "target_mae_cut_pct": TARGET_CUT_PCT,
        "ceiling": r.get("ceiling"),
        "figures": r["figures"],
    }


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        required=True,
        type=Path,
        help="dataset folder (val split: tuning, test split: scores)",
    )
    p.add_argument(
        "--model",
        required=True,
        type=Path,
        help="full model NAME.onnx (NAME.encoder/head.onnx beside it)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("docs/results/ewrc.md"),
        help="report (figures go to <stem>/)",
    )
    p.add_argument("--seed", type=int, default=0, help="base seed of the control-rate rollouts")
    p.add_argument(
        "--seeds", dest="n_seeds", type=int, default=3, help="rollout seeds per speed (default 3)"
    )
    p.add_argument(
        "--speeds",
        type=_floats,
        default=[20.0, 150.0],
        help="control-rate speeds, mm/s (default 20,150)",
    )
    p.add_argument(
        "--alphas", type=_floats, default=list(ALPHA_GRID), help="α grid (comma separated)"
    )
    p.add_argument(
        "--horizons", type=_ints, default=list(HORIZON_GRID), help="K grid (comma separated)"
    )
    p.add_argument(
        "--threads", type=int, default=1, help="ONNX Runtime intra-op threads (default 1)"
    )
    p.add_argument(
        "--plot-episode",
        type=int,
        default=None,
        help="test episode of Fig. 6/7 (default: first 50 mm/s line)",
    )
    p.add_argument(
        "--no-control", dest="control", action="store_false", help="skip the control-rate rollouts"
    )
    add_quiet_option(p)
    p.set_defaults(func=run)


def add_parser(
    subparsers: argparse._SubParsersAction, name: str = "ewrc-eval"
) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``ewrc-eval`` (or ``name``) to ``subparsers``; imports no torch."""
    return add_subcommand(
        subparsers,
        name,
        "evaluate EWRC (Eq. 14, 16–21) on the Rust FFPM path; writes docs/results/ewrc.md",
        __doc__,
        _add_arguments,
    )


def add_report_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    """Adds ``ewrc`` to a ``report`` group's sub-parsers (``tactile-gym report ewrc``)."""
    return add_parser(subparsers, "ewrc")


def run(args: argparse.Namespace) -> int:
    options = keyword_args(build_report, args, command=recorded_command(args))
    build_report(args.data, args.model, args.out, **options)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.ewrc_eval --data DIR --model PATH --out
    docs/results/ewrc.md``."""
    from tactile_gym.cli import module_main

    return module_main("tactile_gym.ffpm.ewrc_eval", _add_arguments, argv, __doc__)


if __name__ == "__main__":
    raise SystemExit(main())
