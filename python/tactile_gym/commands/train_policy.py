"""``tactile-gym train-policy``: train a force-tracking policy with Stable-Baselines3 and export
its deterministic actor to ONNX.

Hyperparameters: ``hyperparams/<algo>.yml``, keyed by env id (rl-baselines3-zoo style). The
policy sees the env's observation only (``--frame-stack K``: the last K, stacked as
``gymnasium.wrappers.FrameStackObservation`` stacks them). Training randomises every episode
(speed 10-150 mm/s in strata, nut positions and yaw, roughness, F/T noise, plate surface) on the
natively batched env; checkpoints are ranked on the benchmark suite's validation tracks (never
its test tracks), run by the benchmark's own runner. Writes ``OUT.onnx`` and ``OUT.json`` (a v2
policy card, which ``tactile-gym run``, ``compare`` and ``benchmark`` accept), the weights as
``OUT_params.pt`` and the normalisation statistics as ``OUT_vecnormalize.json``, and SB3's own
``OUT.zip`` and ``OUT_vecnormalize.pkl``; TensorBoard logs under ``runs/tb/``. Needs the
``[train]`` extra.

Files from elsewhere: ``--init-from runs/NAME/last`` continues a checkpoint from its
``_params.pt`` (read with ``torch.load(weights_only=True)``) and ``_vecnormalize.json``, which
run no code. SB3's ``.zip`` and ``_vecnormalize.pkl`` files hold pickles, and loading a crafted
pickle runs arbitrary code: they are read only for a checkpoint without the safe files, and
only with ``--trust-pickle``; without it such a checkpoint is refused.

``--engine rllib`` trains PPO or SAC with Ray RLlib instead (needs ``[ray]``): ``--num-env-runners``
runners, each stepping one native vector env of ``--num-envs-per-runner`` envs, on a local Ray
or the cluster of ``--address`` / ``RAY_ADDRESS``; it writes the same ``OUT.onnx`` + ``OUT.json``
card, keeps RLlib's checkpoint in ``runs/NAME/rllib_checkpoint`` (``--resume`` continues it) and
ships the last policy (``--eval-*``, ``--select*``, ``--frame-stack`` and ``--init-from`` are
SB3-only).

Either engine's checkpoints go to ``runs/NAME/``; a run never writes over an earlier run's: when
``runs/NAME/`` holds files, it uses ``runs/NAME-2/`` (and so on), records it in the card
(``training.train.run_dir``, RLlib's ``training.export.rllib_checkpoint``) and prints it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tactile_gym.commands.options import non_negative_int, positive_int, recorded_args
from tactile_gym.commands.subcommand import entry_points
from tactile_gym.envs.args import ACTION_MODES

__all__ = ["add_parser", "main", "run"]


def _add_arguments(p: argparse.ArgumentParser) -> None:
    _add_task_arguments(p)
    _add_output_arguments(p)
    _add_continue_arguments(p)
    _add_selection_arguments(p)
    _add_rllib_arguments(p)
    p.set_defaults(func=run)


def _add_rllib_arguments(p: argparse.ArgumentParser) -> None:
    """Which trainer, and RLlib's runners and cluster."""
    p.add_argument(
        "--engine",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3: Stable-Baselines3 in this process (the default); rllib: Ray RLlib's new API "
        "stack, env runners stepping the native vector env (ppo, sac; needs [ray])",
    )
    p.add_argument(
        "--num-env-runners",
        type=non_negative_int,
        default=2,
        help="rllib: env runners (one CPU each; 0: sample in the driver) (default 2)",
    )
    p.add_argument(
        "--num-envs-per-runner",
        type=positive_int,
        default=8,
        help="rllib: envs of each runner's native vector env (default 8)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="rllib: the Ray cluster to join, HOST:PORT (default: RAY_ADDRESS, else start Ray "
        "locally)",
    )
    p.add_argument(
        "--resume",
        type=Path,
        default=None,
        help="rllib: continue RLlib's checkpoint (runs/NAME/rllib_checkpoint) for --timesteps "
        "more steps",
    )
    p.add_argument(
        "--checkpoint-every",
        type=non_negative_int,
        default=10,
        help="rllib: save RLlib's checkpoint every N training iterations (0: at the end only; "
        "default 10)",
    )


def _add_task_arguments(p: argparse.ArgumentParser) -> None:
    """What is trained: algorithm, env, observations, actions, budget."""
    p.add_argument("--algo", choices=("ppo", "sac", "td3"), required=True)
    p.add_argument(
        "--env",
        default="NutTrack-v0",
        help="env id, with or without 'tactile_gym/' (default NutTrack-v0)",
    )
    p.add_argument(
        "--obs",
        default="ft",
        help="observation mode to train on: oracle, ft, ffpm_ewrc, or a comma list (each speed "
        "stratum's envs split evenly over them) (default ft)",
    )
    p.add_argument(
        "--action-mode",
        choices=ACTION_MODES,
        default="velocity",
        help="velocity: a*0.1 m/s; residual: PID-VA + a*0.02 m/s (default velocity)",
    )
    p.add_argument(
        "--timesteps", type=int, help="env steps (default: the hyperparams' n_timesteps)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--hyperparams", type=Path, help="hyperparameter file (default hyperparams/<algo>.yml)"
    )
    p.add_argument("--n-envs", type=int, help="override n_envs of the hyperparams")
    p.add_argument(
        "--residual-velocity-m-s",
        type=float,
        help="residual mode: the velocity of |a| = 1, m/s (default: the env's "
        "task.residual_velocity_m_s, 0.02); recorded with the policy and applied wherever it runs",
    )
    p.add_argument(
        "--frame-stack",
        type=int,
        default=1,
        help="observe the last K observations, stacked (FrameStackObservation order; default 1)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument(
        "--suite-split",
        metavar="VERSION:SPLIT",
        help="train on a benchmark split's tracks, e.g. nut_track_v1:train (both engines; the "
        "hyperparams' speed strata and randomisation are then not used) (default: the env's "
        "own randomised track)",
    )


def _add_output_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output path without suffix (default models/policies/<algo>[-residual])",
    )
    p.add_argument("--tensorboard-log", type=Path, default=Path("runs/tb"))
    p.add_argument("--no-progress", action="store_true")


def _add_continue_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="continue from a checkpoint: runs/NAME/last or runs/NAME/best (its _params.pt and "
        "_vecnormalize.json); --timesteps more steps",
    )
    p.add_argument(
        "--trust-pickle",
        action="store_true",
        help="let --init-from load SB3's pickle-based _model.zip / _vecnormalize.pkl where the "
        "safe files are missing; a pickle CAN RUN ARBITRARY CODE: only for files you made",
    )


def _add_selection_arguments(p: argparse.ArgumentParser) -> None:
    """How checkpoints are evaluated and which one is shipped."""
    p.add_argument(
        "--eval-freq",
        type=int,
        default=50_000,
        help="env steps between evaluations (default 50000)",
    )
    p.add_argument(
        "--validation-tracks",
        type=int,
        default=8,
        help="validation tracks of the suite each checkpoint is run on, split evenly over the "
        "speed bands (default 8)",
    )
    p.add_argument(
        "--ship",
        choices=("best", "last"),
        default="best",
        help="export the best evaluated checkpoint or the last one (default best)",
    )
    p.add_argument(
        "--eval-obs",
        help="observation mode(s) of the checkpoint evaluations, a comma list (default: --obs)",
    )
    p.add_argument(
        "--select",
        choices=("mean", "worst-ratio"),
        default="mean",
        help="best checkpoint: lowest mean RMSE track over the validation tracks, or lowest worst "
        "per-track ratio to PID-VA's RMSE track (default mean); fewest early-ended episodes "
        "first either way",
    )
    p.add_argument(
        "--select-obs",
        default=None,
        help="worst-ratio: the eval obs modes the ratio is taken over, a comma list (default all "
        "of --eval-obs; early-ended episodes count on all)",
    )


def run(args: argparse.Namespace) -> int:
    if args.engine == "rllib":
        from tactile_gym.commands.train_rllib import run_rllib

        return run_rllib(args)
    try:
        from tactile_gym.rl.train import train
    except ImportError as exc:
        print(f"tactile-gym train-policy: needs the [train] extra: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("models/policies") / (
        args.algo + ("-residual" if args.action_mode == "residual" else "")
    )
    record_args = recorded_args(args)
    try:
        rec = train(
            args.algo,
            args.env,
            args.obs,
            args.action_mode,
            args.timesteps,
            args.seed,
            out,
            hyperparams=args.hyperparams,
            n_envs=args.n_envs,
            eval_freq=args.eval_freq,
            tensorboard_log=args.tensorboard_log,
            ship=args.ship,
            residual_velocity_m_s=args.residual_velocity_m_s,
            init_from=args.init_from,
            trust_pickle=args.trust_pickle,
            frame_stack=args.frame_stack,
            validation_tracks=args.validation_tracks,
            eval_obs_mode=args.eval_obs,
            select=args.select,
            select_obs=args.select_obs,
            suite_split=args.suite_split,
            progress=not args.no_progress,
            torch_threads=args.threads,
            args=record_args,
        )
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"tactile-gym train-policy: error: {exc}", file=sys.stderr)
        return 2
    t, exp = rec["training"]["train"], rec["training"]["export"]
    print(
        f"train-policy: {rec['name']}: {args.algo} {args.action_mode} on obs {args.obs}, "
        f"frame stack {args.frame_stack}, {t['timesteps']:,} steps in {t['wall_s']:.0f} s "
        f"({t['steps_per_s']:.0f} steps/s); shipped the {exp['shipped_checkpoint']} checkpoint "
        f"(ranked on validation tracks); ONNX {exp['bytes'] / 1024:.0f} KiB, max |onnx - sb3| "
        f"{exp['max_abs_diff']:.2g}"
    )
    print(f"  {out}.onnx, {out}.json (policy card); checkpoints in {t['run_dir']}/")
    return 0


add_parser, main = entry_points(
    "train-policy",
    "train an SB3 force-tracking policy and export it to ONNX (needs [train])",
    __doc__,
    _add_arguments,
    "tactile_gym.commands.train_policy",
)


if __name__ == "__main__":
    raise SystemExit(main())
