"""A tiny synthetic FFPM dataset whose frames encode a known force (numpy only).

Not a tactile simulation: it exists so that tests and smoke runs of the training, export and
evaluation pipeline need neither the simulator nor a recording. Each frame shows a bright
Gaussian blob on a shaded background: its centre moves with the shear force (Fx, Fy), its
brightness and size grow with the normal force Fz, plus per-pixel noise. Forces vary smoothly
over an episode, faster at higher speeds. ``ft_measured`` is the force delayed by two frames plus
noise, with small torques, like the simulated F/T sensor.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .dataset import DatasetWriter


def synthetic_episode(
    rng: np.random.Generator,
    n: int,
    resolution: int,
    speed_mm_s: float,
    trajectory: str,
    fps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(frames uint8 [n,3,R,R], force_true [n,3], ft_measured [n,6], time_s [n]) for one episode."""
    t = np.arange(n) / fps
    w = 2 * np.pi * (0.5 + speed_mm_s / 50.0)
    phase = rng.uniform(0, 2 * np.pi, size=3)
    fz = -(2.0 + 1.0 * np.sin(w * t + phase[2]))
    shear = 0.3 + speed_mm_s / 200.0
    if trajectory == "circle":
        fx, fy = shear * np.cos(w * t + phase[0]), shear * np.sin(w * t + phase[0])
    else:
        fx, fy = shear * np.sin(w * t + phase[0]), 0.3 * shear * np.sin(2 * w * t + phase[1])
    force = np.stack([fx, fy, fz], axis=1).astype(np.float32)

    r = resolution
    yy, xx = np.mgrid[0:r, 0:r].astype(np.float64) / (r - 1)
    tint = rng.uniform(0.8, 1.0, size=3)
    frames = np.empty((n, 3, r, r), np.uint8)
    for k in range(n):
        cx, cy = 0.5 + 0.25 * force[k, 0] / 1.1, 0.5 + 0.25 * force[k, 1] / 1.1
        sigma = 0.10 + 0.03 * (-force[k, 2] - 1.0)
        blob = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * sigma**2))
        amp = 90.0 + 40.0 * (-force[k, 2])
        base = 30.0 + 40.0 * yy
        img = (
            base[None] * tint[:, None, None]
            + amp * blob[None] * np.array([1.0, 0.8, 0.6])[:, None, None]
        )
        img += rng.normal(0.0, 2.0, size=img.shape)
        frames[k] = np.clip(np.rint(img), 0, 255).astype(np.uint8)

    delayed = np.concatenate([np.repeat(force[:1], 2, axis=0), force[:-2]])[:n]
    torques = 0.01 * delayed[:, [1, 0, 2]] * np.array([1.0, -1.0, 0.1])
    ft = np.concatenate([delayed, torques], axis=1) + rng.normal(0.0, 0.02, size=(n, 6))
    return frames, force, ft.astype(np.float32), t


def make_synthetic_dataset(
    out_dir: str | os.PathLike[str],
    *,
    n_episodes: int = 6,
    frames_per_episode: int = 24,
    resolution: int = 32,
    fps: float = 50.0,
    seed: int = 0,
    speeds_mm_s: tuple[float, ...] = (20.0, 50.0, 100.0, 150.0),
    episodes_per_shard: int = 2,
    val_frac: float = 0.2,
    test_frac: float = 0.2,
    overwrite: bool = False,
) -> Path:
    """Writes a synthetic dataset (episodes cycle through speeds and line/circle); returns the
    manifest path."""
    config = {
        "generator": "tactile_gym.ffpm.synthetic",
        "n_episodes": n_episodes,
        "frames_per_episode": frames_per_episode,
        "resolution": resolution,
        "speeds_mm_s": list(speeds_mm_s),
        "rates": {"camera_hz": fps},
    }
    command = (
        f"make_synthetic_dataset({str(out_dir)!r}, n_episodes={n_episodes}, "
        f"frames_per_episode={frames_per_episode}, "
        f"resolution={resolution}, fps={fps}, seed={seed})"
    )
    with DatasetWriter(
        out_dir,
        config,
        seed,
        command,
        fps=fps,
        episodes_per_shard=episodes_per_shard,
        val_frac=val_frac,
        test_frac=test_frac,
        overwrite=overwrite,
    ) as writer:
        for k in range(n_episodes):
            speed = float(speeds_mm_s[k % len(speeds_mm_s)])
            trajectory = ("line", "circle")[(k // len(speeds_mm_s)) % 2]
            ep_seed = seed * 100_003 + k
            frames, force, ft, t = synthetic_episode(
                np.random.default_rng(ep_seed),
                frames_per_episode,
                resolution,
                speed,
                trajectory,
                fps,
            )
            writer.add_episode(
                frames, force, ft, t, speed_mm_s=speed, trajectory=trajectory, seed=ep_seed
            )
    return Path(out_dir) / "manifest.json"
