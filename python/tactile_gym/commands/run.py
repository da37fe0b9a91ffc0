"""``tactile-gym run``: one episode of a force controller (a built-in law or a v2 policy card
with its ONNX actor), with its tracking metrics.

A built-in law acts on the OBSERVED force of the chosen observation mode (``oracle``: the true
force; ``ft``: the delayed, noisy F/T reading; ``image``: the F/T reading too). A policy card
runs on its own obs mode, action mode and frame stack, through the benchmark runner's loop (the
plain ``gymnasium.make`` loop a user would write); ``--obs`` may only repeat its obs mode. The
metrics are on the TRUE normal force against the desired force. With ``--json`` the last line
printed is one JSON object with the metrics and the run's settings. ``--plot FILE`` is checked
before the episode runs (a writable place, a format matplotlib writes) and does not replace an
existing file unless ``--overwrite`` is given; the plot is written through a temporary file.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from tactile_gym._core import CONTROLLER_NAMES
from tactile_gym.errors import config_error

from .options import add_command, add_env_option, add_seed_option, finite_float, json_object

__all__ = ["add_parser", "run"]

OBS_CHOICES = ("oracle", "ft", "image", "ffpm", "ffpm_ewrc")
HELP = "run one episode of a force controller or learned policy and print its metrics"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = add_command(subparsers, "run", HELP, __doc__)
    p.add_argument(
        "--controller",
        default="pid-va",
        help=f"a built-in law ({', '.join(CONTROLLER_NAMES)}), a policy card by name (the cards "
        "in $TACTILE_GYM_POLICY_DIR, ./models/policies and the package's) or the path of a card "
        "(NAME.json) or its actor (NAME.onnx) (default pid-va)",
    )
    add_env_option(p)
    speed = p.add_mutually_exclusive_group()
    speed.add_argument(
        "--speed-pct", type=finite_float, default=None, help="speed in %% of 1000 mm/s (default 2)"
    )
    speed.add_argument("--speed-mm-s", type=finite_float, default=None, help="speed in mm/s")
    p.add_argument(
        "--obs",
        choices=OBS_CHOICES,
        default=None,
        help="what the controller sees (default: oracle for a law, its card's obs mode for a "
        "policy, which runs on that mode only)",
    )
    p.add_argument(
        "--desired-force-n", type=finite_float, default=2.0, help="force to hold, N (default 2)"
    )
    add_seed_option(p, "episode seed, >= 0 (default 0)")
    p.add_argument(
        "--domain-randomization",
        action="store_true",
        help="randomise the episode (speed, nuts, plate, noise)",
    )
    p.add_argument(
        "--config",
        type=json_object("--config"),
        default=None,
        help="config overrides: a JSON object or a .json file",
    )
    p.add_argument(
        "--engine",
        choices=("auto", "rust", "python"),
        default="auto",
        help="run the loop in Rust (oracle/ft) or through the Python env (default auto)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the result as one JSON object on the last line"
    )
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="write a force-vs-time plot to this file (.png, .pdf, .svg, ...; checked first)",
    )
    p.add_argument("--overwrite", action="store_true", help="let --plot replace an existing file")
    p.set_defaults(func=run)
    return p


def env_id(name: str) -> str:
    """The registered id for ``--env`` (with or without the namespace), or a ConfigError."""
    import tactile_gym

    full = name if name.startswith("tactile_gym/") else f"tactile_gym/{name}"
    if full not in tactile_gym.ENV_IDS:
        short = ", ".join(i.split("/", 1)[1] for i in tactile_gym.ENV_IDS)
        raise config_error("env", f"{name!r} is not a tactile_gym env (one of {short})")
    return full


def _episode(args: argparse.Namespace) -> dict[str, Any]:
    """The trace of one episode of ``args.controller``; sets ``args.obs`` to what it observed."""
    common = {
        "speed_pct": args.speed_pct,
        "speed_mm_s": args.speed_mm_s,
        "desired_force_n": args.desired_force_n,
        "domain_randomization": args.domain_randomization,
        "config": args.config,
    }
    if args.controller in CONTROLLER_NAMES:
        from tactile_gym.controllers import run_controller

        args.obs = args.obs or "oracle"
        return run_controller(
            args.env,
            args.controller,
            engine=args.engine,
            seed=args.seed,
            obs_mode=args.obs,
            **common,
        )
    # A policy card, through the benchmark runner's loop, scored by the same metrics code.
    from tactile_gym.rl.evaluate import policy_trace
    from tactile_gym.rl.policies import load_controller

    ctrl = load_controller(args.controller)
    trace = policy_trace(ctrl, env_id=args.env, seed=args.seed, obs_mode=args.obs, **common)
    args.obs = ctrl.obs_mode
    return trace


def _summary(
    args: argparse.Namespace, trace: dict[str, Any], m: dict[str, Any], wall_s: float
) -> str:
    """The lines ``run`` prints about an episode and its metrics."""
    end = (
        "terminated"
        if trace["terminated"]
        else ("end of track" if trace["truncated"] else "step limit")
    )
    lines = [
        f"{args.controller} on {args.env}, obs {args.obs}, {trace['speed_mm_s']:g} mm/s, "
        f"seed {args.seed}: {trace['steps']} steps ({m['duration_s']:.2f} s, {end}) in "
        f"{wall_s:.2f} s [{trace['engine']}]",
        f"  RMSE {m['rmse_n']:.4f} N   MAE {m['mae_n']:.4f} N   max |e| {m['max_abs_err_n']:.3f} N"
        f"   within ±0.2 N {100 * m['within_band_share']:.1f} %   contact loss "
        f"{m['contact_loss_s']:.3f} s",
    ]
    if m["rmse_nut_n"] is not None:
        lines.append(
            f"  at the nuts: RMSE {m['rmse_nut_n']:.4f} N, overshoot "
            f"{m['nut_max_overshoot_n']:.3f} N, deepest drop {m['nut_deepest_drop_n']:.3f} N; "
            f"off the nuts: RMSE {m['rmse_off_nut_n']:.4f} N"
        )
    return "\n".join(lines)


def _record(
    args: argparse.Namespace, trace: dict[str, Any], m: dict[str, Any], wall_s: float
) -> str:
    """The ``--json`` line."""
    settings = {"controller": args.controller, "env": args.env, "obs": args.obs, "seed": args.seed}
    from_trace = ("speed_mm_s", "desired_force_n", "steps", "terminated", "truncated", "engine")
    record = {**m, **settings, **{k: trace[k] for k in from_trace}, "wall_s": wall_s}
    return json.dumps(record, allow_nan=False)


def run(args: argparse.Namespace) -> int:
    from tactile_gym.metrics import metrics_from_trace

    env_id(args.env)
    if args.plot is not None:
        from tactile_gym.plotting import check_plot_path

        check_plot_path(args.plot, overwrite=args.overwrite)
    t0 = time.perf_counter()
    trace = _episode(args)
    wall_s = time.perf_counter() - t0
    m = metrics_from_trace(trace, trace["desired_force_n"])
    print(_summary(args, trace, m, wall_s))
    if args.plot is not None:
        from tactile_gym.plotting import plot_force_trace

        title = f"{args.controller}, obs {args.obs}, {trace['speed_mm_s']:g} mm/s"
        print(f"  plot: {plot_force_trace(trace, args.plot, title=title)}")
    if args.json:
        print(_record(args, trace, m, wall_s))
    return 0
