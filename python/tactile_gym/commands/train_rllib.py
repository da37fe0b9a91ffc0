"""``train-policy --engine rllib``: the command line's options checked and turned into an RLlib
run (:mod:`tactile_gym.distributed.rllib_train`); errors are one line and exit status 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from tactile_gym.commands.options import recorded_args

__all__ = ["run_rllib"]

#: SB3-only options and their defaults: given otherwise with ``--engine rllib``, refused.
_SB3_ONLY = {
    "frame_stack": 1,
    "init_from": None,
    "trust_pickle": False,
    "eval_obs": None,
    "select": "mean",
    "select_obs": None,
    "n_envs": None,
}


def _refuse_sb3_options(args: argparse.Namespace) -> None:
    from tactile_gym.errors import config_error

    given = [k for k, default in _SB3_ONLY.items() if getattr(args, k) != default]
    if given:
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise config_error("engine", f"{flags}: SB3-only, not with --engine rllib")


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    from tactile_gym.rl.train_envs import obs_modes_of

    modes = obs_modes_of(args.obs)
    if len(modes) != 1:
        raise ValueError("--engine rllib trains on one observation mode")
    kwargs: dict[str, Any] = {"obs_mode": modes[0], "action_mode": args.action_mode}
    if args.suite_split is not None:
        kwargs["suite_split"] = args.suite_split  # the split's tracks vary the episodes
    else:
        kwargs["domain_randomization"] = True
    if args.residual_velocity_m_s is not None:
        if args.action_mode != "residual":
            raise ValueError("--residual-velocity-m-s applies to the residual action mode only")
        kwargs["config"] = {"task": {"residual_velocity_m_s": float(args.residual_velocity_m_s)}}
    return kwargs


def _plan(args: argparse.Namespace, env_id: str) -> Any:
    from tactile_gym.config import deep_merge
    from tactile_gym.distributed.rllib_config import plan_rllib
    from tactile_gym.rl.hyperparams import rl_zoo_entry

    kwargs = _env_kwargs(args)
    entry = rl_zoo_entry(args.algo, env_id, args.hyperparams) if args.algo != "td3" else {}
    config = deep_merge(
        (entry.get("env_kwargs") or {}).get("config") or {}, kwargs.pop("config", {})
    )
    if config:
        kwargs["config"] = config
    strata = entry.get("speed_strata_mm_s")
    if strata and "suite_split" not in kwargs:
        lo, hi = min(s[0] for s in strata), max(s[1] for s in strata)
        kwargs["randomization"] = {
            **dict(entry.get("randomization") or {}),
            "speed_mm_s": [float(lo), float(hi)],
        }
    return plan_rllib(
        args.algo,
        env_id,
        kwargs,
        hyperparams=args.hyperparams,
        timesteps=args.timesteps,
        num_env_runners=args.num_env_runners,
        num_envs_per_runner=args.num_envs_per_runner,
        seed=args.seed,
    )


def run_rllib(args: argparse.Namespace) -> int:
    """Trains with RLlib; prints where the card went."""
    from tactile_gym.distributed.cluster import check_reachable, require_ray, resolve_address
    from tactile_gym.distributed.rllib_train import train_rllib
    from tactile_gym.fileio import check_writable, free_run_dir
    from tactile_gym.rl.card import CardSpec, action_config

    require_ray()
    target = resolve_address(args.address)
    if target is not None:
        check_reachable(target)  # before anything is planned or written
    _refuse_sb3_options(args)
    env_id = args.env if "/" in args.env else f"tactile_gym/{args.env}"
    out = args.out or Path("models/policies") / f"rllib-{args.algo}"
    for suffix in (".json", ".onnx"):
        check_writable(out.with_suffix(suffix), "--out")
    try:
        plan = _plan(args, env_id)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"tactile-gym train-policy: error: {exc}", file=sys.stderr)
        return 2
    cfg = plan.env_config
    card = CardSpec(
        out.name,
        args.algo,
        env_id,
        cfg["obs_mode"],
        cfg["action_mode"],
        1,
        action_config(cfg.get("config")),
    )
    record_args = recorded_args(args)
    rec = train_rllib(
        plan,
        card,
        out,
        run_dir=free_run_dir(Path("runs") / out.name),  # an earlier run's checkpoint is kept
        address=args.address,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        progress=not args.no_progress,
        args=record_args,
    )
    t = rec["training"]["train"]
    print(
        f"train-policy: {out.name}: rllib {args.algo} {args.action_mode} on obs "
        f"{cfg['obs_mode']}, {t['timesteps']:,} steps in {t['wall_s']:.0f} s "
        f"({t['steps_per_s']:.0f} steps/s) on {plan.num_env_runners} env runners x "
        f"{plan.num_envs_per_runner} envs; max |onnx - rllib| "
        f"{rec['training']['export']['max_abs_diff']:.2g}"
    )
    checkpoint = rec["training"]["export"]["rllib_checkpoint"]
    print(f"  {out}.onnx, {out}.json (policy card); RLlib checkpoint in {checkpoint}/")
    return 0
