"""``tactile-gym run``: one episode of a force controller (a built-in law or a learned policy's
exported ONNX actor), with its tracking metrics.

The controller acts on the OBSERVED force of the chosen observation mode (``oracle``: the true
force; ``ft``: the delayed, noisy F/T reading; ``image``: the F/T reading too); the metrics are
on the TRUE normal force against the desired force. With ``--json`` the last line printed is one
JSON object with the metrics and the run's settings.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from tactile_gym._core import CONTROLLER_NAMES
from tactile_gym.errors import TactileGymError

__all__ = ["add_parser", "run"]

OBS_CHOICES = ("oracle", "ft", "image", "ffpm", "ffpm_ewrc")


def _config(text: str | None) -> dict[str, Any] | None:
    if text is None:
        return None
    path = Path(text)
    raw = path.read_text() if path.suffix == ".json" and path.exists() else text
    value = json.loads(raw)
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("--config must be a JSON object")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "run",
        help="run one episode of a force controller or learned policy and print its metrics",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--controller",
        default="pid-va",
        help=f"a built-in law ({', '.join(CONTROLLER_NAMES)}), a shipped policy (ppo, ppo-residual, sac, "
        "sac-residual) or the path of an exported ONNX actor (default pid-va)",
    )
    p.add_argument(
        "--env",
        default="NutTrack-v0",
        help="env id, with or without 'tactile_gym/' (default NutTrack-v0)",
    )
    speed = p.add_mutually_exclusive_group()
    speed.add_argument(
        "--speed-pct", type=float, default=None, help="speed in %% of 1000 mm/s (default 2)"
    )
    speed.add_argument("--speed-mm-s", type=float, default=None, help="speed in mm/s")
    p.add_argument(
        "--obs",
        choices=OBS_CHOICES,
        default="oracle",
        help="what the controller sees (default oracle)",
    )
    p.add_argument(
        "--desired-force-n", type=float, default=2.0, help="force to hold, N (default 2)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--domain-randomization",
        action="store_true",
        help="randomise the episode (speed, nuts, plate, noise)",
    )
    p.add_argument("--config", default=None, help="config overrides: a JSON object or a .json file")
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
        "--plot", type=Path, default=None, help="write a force-vs-time plot to this file"
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from tactile_gym.controllers import run_controller
    from tactile_gym.metrics import metrics_from_trace

    try:
        config = _config(args.config)
        t0 = time.perf_counter()
        if args.controller in CONTROLLER_NAMES:
            trace = run_controller(
                args.env,
                args.controller,
                seed=args.seed,
                obs_mode=args.obs,
                engine=args.engine,
                speed_pct=args.speed_pct,
                speed_mm_s=args.speed_mm_s,
                desired_force_n=args.desired_force_n,
                domain_randomization=args.domain_randomization,
                config=config,
            )
        else:
            # A learned policy's exported actor, scored by the same metrics code below.
            from tactile_gym.rl.evaluate import run_episode
            from tactile_gym.rl.policies import load_controller

            trace = run_episode(
                load_controller(args.controller),
                env_id=args.env,
                speed_pct=args.speed_pct,
                speed_mm_s=args.speed_mm_s,
                obs_mode=args.obs,
                seed=args.seed,
                desired_force_n=args.desired_force_n,
                domain_randomization=args.domain_randomization,
                config=config,
            )
            trace.setdefault("engine", "python")
        wall_s = time.perf_counter() - t0
    except (TactileGymError, ValueError, OSError) as exc:
        print(f"tactile-gym run: error: {exc}", file=sys.stderr)
        return 2
    m = metrics_from_trace(trace, trace["desired_force_n"])
    end = (
        "terminated"
        if trace["terminated"]
        else ("end of track" if trace["truncated"] else "step limit")
    )
    print(
        f"{args.controller} on {args.env}, obs {args.obs}, {trace['speed_mm_s']:g} mm/s, seed {args.seed}: "
        f"{trace['steps']} steps ({m['duration_s']:.2f} s, {end}) in {wall_s:.2f} s [{trace['engine']}]"
    )
    print(
        f"  RMSE {m['rmse_n']:.4f} N   MAE {m['mae_n']:.4f} N   max |e| {m['max_abs_err_n']:.3f} N   "
        f"within ±0.2 N {100 * m['within_band_share']:.1f} %   contact loss {m['contact_loss_s']:.3f} s"
    )
    if m["rmse_nut_n"] is not None:
        print(
            f"  at the nuts: RMSE {m['rmse_nut_n']:.4f} N, overshoot {m['nut_max_overshoot_n']:.3f} N, "
            f"deepest drop {m['nut_deepest_drop_n']:.3f} N; off the nuts: RMSE {m['rmse_off_nut_n']:.4f} N"
        )
    if args.plot is not None:
        from tactile_gym.plotting import plot_force_trace

        out = plot_force_trace(
            trace,
            args.plot,
            title=f"{args.controller}, obs {args.obs}, {trace['speed_mm_s']:g} mm/s",
        )
        print(f"  plot: {out}")
    if args.json:
        record = {
            **m,
            "controller": args.controller,
            "env": args.env,
            "obs": args.obs,
            "seed": args.seed,
            "speed_mm_s": trace["speed_mm_s"],
            "desired_force_n": trace["desired_force_n"],
            "steps": trace["steps"],
            "terminated": trace["terminated"],
            "truncated": trace["truncated"],
            "engine": trace["engine"],
            "wall_s": wall_s,
        }
        print(json.dumps(record, allow_nan=False))
    return 0
