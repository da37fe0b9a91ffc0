"""Finish a train-baseline run that was stopped before its end: score the checkpoints it had
exported on the validation tracks (the same selection train-baseline runs) and write its card,
saying where it stopped. Made the shipped ``ppo-residual-fs4-ffpm_ewrc`` (see
scripts/benchmark_runs.sh).

    python scripts/select_checkpoints.py RUN_DIR --out runs/baselines/NAME --obs ffpm_ewrc \
        --timesteps 1200000 --config '{"task": {"residual_velocity_m_s": 0.1}}'
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tactile_gym.benchmarks.training import BaselineSpec, ship_selected


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--obs", default="oracle")
    p.add_argument("--action-mode", default="residual")
    p.add_argument("--frame-stack", type=int, default=4)
    p.add_argument("--timesteps", type=int, required=True, help="the run's planned budget")
    p.add_argument("--config", type=json.loads, default={})
    p.add_argument("--validation-tracks", type=int, default=48)
    a = p.parse_args()
    spec = BaselineSpec(
        name=a.out.name,
        obs_mode=a.obs,
        action_mode=a.action_mode,
        frame_stack=a.frame_stack,
        timesteps=a.timesteps,
        checkpoints=6,
        validation_tracks=a.validation_tracks,
        config=a.config,
    )
    cards = sorted((int(c.stem.split("_")[1]), c) for c in a.run_dir.glob("ckpt_*.json"))
    stopped = (
        f"stopped by hand at {cards[-1][0]} of {a.timesteps} steps (session time); the "
        "checkpoints it had exported were scored on validation as usual"
    )
    best = ship_selected(spec, cards, a.run_dir, a.out, None, stopped_early=stopped, curve=None)
    print("selected", best)


if __name__ == "__main__":
    main()
