"""``tactile-gym train-baseline``: a learned benchmark baseline, trained on the suite's train
tracks and selected on its validation tracks (needs the ``[train]`` extra).

The policy acts on the env's Gymnasium observation alone (``--frame-stack K``: the last K
observations, as ``FrameStackObservation`` gives them), so it can enter ``tactile-gym benchmark``
like any other entrant. Writes ``OUT.json`` (the policy card: env kwargs, frame stack, budget,
seed, learning curve, every checkpoint's validation score and the one selected) and
``OUT.onnx`` (the actor, observation normalisation inside the graph). Checkpoints stay in a
``.OUT.run-*`` folder beside them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tactile_gym.commands.options import json_object, positive_int, seed
from tactile_gym.envs.args import ACTION_MODES, VECTOR_ENVS

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "train-baseline",
        help="train a benchmark baseline on the suite's train split (needs [train])",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, required=True, help="output path without suffix")
    p.add_argument("--algo", choices=["ppo", "sac"], default="ppo", help="default ppo")
    p.add_argument(
        "--obs",
        default="oracle",
        choices=["oracle", "ft", "ffpm", "ffpm_ewrc", "image"],
        help="default oracle; image: a CNN policy on the tactile frames beside the state vector",
    )
    p.add_argument("--action-mode", choices=ACTION_MODES, default="residual")
    p.add_argument("--frame-stack", type=positive_int, default=1, help="observations stacked (1)")
    p.add_argument("--timesteps", type=positive_int, default=200_000, help="env steps (200k)")
    p.add_argument("--n-envs", type=positive_int, default=8, help="parallel training envs (8)")
    p.add_argument("--seed", type=seed, default=0, help="training seed (0)")
    p.add_argument("--checkpoints", type=positive_int, default=5, help="checkpoints scored (5)")
    p.add_argument(
        "--validation-tracks", type=positive_int, default=48, help="validation tracks (48)"
    )
    p.add_argument(
        "--config",
        type=json_object("--config"),
        default={},
        help="JSON merged into every track's config: the action scale (task.*_velocity_m_s) "
        "and training-only reward shaping (task.safety_penalty, ...)",
    )
    p.add_argument(
        "--hyperparams",
        type=json_object("--hyperparams"),
        default={},
        help="JSON over the defaults",
    )
    p.add_argument(
        "--band-weights",
        type=json_object("--band-weights"),
        default=None,
        help="JSON: each speed band's relative chance at a training reset, e.g. '{\"2\": 2, "
        '"5": 5, "10": 10, "15": 15}\' for about equal env steps per band (default: every '
        "train track equally often, so the slow bands get most steps)",
    )
    p.add_argument(
        "--overshoot-penalty",
        type=float,
        default=0.0,
        help="weight w of a training-only reward term -w ((Fz - F_d)+ / F_d)^2 on the true "
        "force, so a nut spike costs what it costs the RMSE (default 0: off)",
    )
    p.add_argument(
        "--vector-env",
        choices=VECTOR_ENVS,
        default="native",
        help="native: the Rust-batched vector env on the train split (default); python: one "
        "SuiteTrackEnv per env in a DummyVecEnv, as the first three shipped cards were trained",
    )
    p.add_argument("--jobs", type=positive_int, default=None, help="validation workers (cores)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from tactile_gym.benchmarks.training import BaselineSpec, train_baseline

    spec = BaselineSpec(
        name=args.out.name,
        algo=args.algo,
        obs_mode=args.obs,
        action_mode=args.action_mode,
        frame_stack=args.frame_stack,
        timesteps=args.timesteps,
        n_envs=args.n_envs,
        seed=args.seed,
        checkpoints=args.checkpoints,
        validation_tracks=args.validation_tracks,
        config=args.config,
        hyperparams=args.hyperparams,
        band_weights=args.band_weights,
        overshoot_penalty=args.overshoot_penalty,
        vector_env=args.vector_env,
    )
    card = train_baseline(spec, args.out, jobs=args.jobs)
    selected = json.loads(card.read_text())["training"]["selected"]
    print(
        f"wrote {card} (selected {selected['card']}: val RMSE {selected['val_rmse_track_n']:.3f} N)"
    )
    return 0
