"""Saves TacTip camera frame sequences from the simulator as PNG strips under docs/images/.

Sequences: at rest (out of contact), pressing from 0.3 N to about 6 N, steady sliding at 20
and 150 mm/s holding 2 N, and crossing a nut at 50 mm/s. Run: python scripts/sensor_images.py
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tactile_gym import _core

FRAMES = 6
# Larger than the 64 px the force model trains on, so that a person can see the pins move.
RESOLUTION = 128


def make_env(speed_mm_s: float, initial_force_n: float, nuts: bool = True) -> _core.Env:
    cfg = json.loads(_core.Env.default_config_json())
    cfg["camera"]["width_px"] = cfg["camera"]["height_px"] = RESOLUTION
    cfg["trajectory"]["speed_mm_s"] = speed_mm_s
    cfg["task"]["initial_force_n"] = initial_force_n
    cfg["task"]["max_contact_loss_s"] = 100.0
    if not nuts:
        cfg["nuts"]["nuts"] = []
    env = _core.Env(json.dumps(cfg), "oracle", "velocity")
    env.set_render_camera(True)
    return env


def collect(
    env: _core.Env, seed: int, policy, keep, every: int = 1
) -> list[tuple[np.ndarray, dict]]:
    """Steps `env` with `policy(obs, info) -> action` and keeps every `every`-th camera frame
    where `keep(info)`."""
    obs, info = env.reset(seed)
    frames = []
    done, k = False, 0
    while not done and len(frames) < FRAMES:
        obs, _, term, trunc, info = env.step(policy(obs, info))
        done = term or trunc
        if info["camera_ticked"] and keep(info):
            if k % every == 0:
                frames.append((env.image().transpose(1, 2, 0).copy(), info))
            k += 1
    return frames


def pid(desired: float = 2.0):
    law = _core.Controller("pid-va")
    return lambda obs, info: float(
        np.clip(law.command(info["force_true"][2], desired, 0.005) / 0.1, -1, 1)
    )


def strip(frames: list[tuple[np.ndarray, dict]], title: str, path: Path) -> None:
    fig, axes = plt.subplots(1, len(frames), figsize=(2.0 * len(frames), 2.4))
    for ax, (img, info) in zip(np.atleast_1d(axes), frames, strict=True):
        ax.imshow(img, interpolation="nearest")
        f = info["force_true"]
        ax.set_title(f"t={info['time_s']:.2f} s\nFz={f[2]:.2f} N Fx={f[0]:.2f} N", fontsize=7)
        ax.axis("off")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    s = args.seed

    rest = collect(make_env(20.0, 0.0), s, lambda o, i: 0.0, lambda i: True)
    strip(rest, "at rest: out of contact", args.out / "sequence_rest.png")

    press = collect(make_env(1.0, 0.3, nuts=False), s, lambda o, i: -0.04, lambda i: True, every=6)
    strip(
        press,
        "pressing at 4 mm/s while creeping along at 1 mm/s",
        args.out / "sequence_pressing.png",
    )

    for speed in (20.0, 150.0):
        env = make_env(speed, 2.0, nuts=False)
        frames = collect(env, s, pid(), lambda i: i["progress"] > 0.3)
        strip(
            frames,
            f"sliding at {speed:.0f} mm/s, PID-VA holding 2 N",
            args.out / f"sequence_sliding_{speed:.0f}mm_s.png",
        )

    env = make_env(50.0, 2.0)
    frames = collect(env, s, pid(), lambda i: i["in_nut_region"], every=4)
    strip(frames, "crossing a nut at 50 mm/s (PID-VA, 2 N)", args.out / "sequence_nut.png")
    print(f"wrote 5 sequences to {args.out}")


if __name__ == "__main__":
    main()
