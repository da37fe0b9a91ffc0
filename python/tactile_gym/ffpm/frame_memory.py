"""Model-free check of how much one camera frame tells about the normal force, next to a short
frame stack, per sliding speed (issue 16; paper Fig. 1c without a CNN).

Why: the paper's case for FFPM is that a single TacTip frame loses the force at high sliding
speed because the gel remembers its load history. This check measures that property of the
simulated sensor directly, in seconds, so the skin's memory (``tactip.skin_memory``) can be tuned
without training networks.

Method. Episodes are recorded with the force-model recorder (``_core.record_episode``: a PID
variable-admittance law tracks a random smooth force profile along the line track), at each
speed with ``episodes * speed / min(speed)`` episodes so every speed has about as many frames;
episode ``k`` of master seed ``S`` has seed ``S * 1_000_003 + k`` (also its plate's surface
seed). Frames are averaged over colour, and projected onto the first ``components`` principal
components of the training frames. The estimator (ridge regression on the components and their
squares, or k nearest neighbours) is fitted on the first ``train_frac`` of each speed's
episodes, pooled over speeds (as the CNN is), and scored on the rest, per speed: R², MAE and
the F_z trace SSIM (``report.ssim_1d``), for one frame and for a stack of ``stack`` frames (the
newest last), on the same frames (each episode's frames from the ``stack``-th on).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tactile_gym.commands.options import (
    comma_list,
    json_object,
    positive_float,
    positive_int,
    recorded_args,
)
from tactile_gym.commands.options import seed as seed_option
from tactile_gym.config import deep_merge, default_config

__all__ = ["Recording", "SpeedScore", "record_speed", "score_speeds", "main"]


@dataclass
class Recording:
    """One speed's episodes: grey frames (N, H·W) float32 and true F_z (N,) per episode."""

    speed_mm_s: float
    frames: list[np.ndarray]
    fz: list[np.ndarray]


@dataclass
class SpeedScore:
    """Test-split scores of one estimator input (one frame or a stack) at one speed."""

    speed_mm_s: float
    stack: int
    r2: float
    mae_n: float
    ssim_fz: float
    frames: int
    #: Autocorrelation of the error at 4 frames (80 ms at 50 fps, the F/T delay EWRC works
    #: across), mean over test episodes: a slow error part is what a delayed residual can remove.
    error_acf4: float
    #: F_z trace SSIM over windows of ``window_mm`` of sliding (``score_speeds``), else None.
    ssim_fz_distance: float | None = None


def record_speed(
    config: Mapping[str, Any],
    speed_mm_s: float,
    episodes: int,
    seed: int,
    first_index: int,
    segment_mm: float | None = None,
) -> Recording:
    """Records ``episodes`` episodes at ``speed_mm_s`` (seeds from ``first_index`` on). The
    recorder's target force changes every 0.6 s, or, with ``segment_mm``, every ``segment_mm``
    of sliding (so its bandwidth grows with speed, as a surface's features would make it)."""
    from tactile_gym import _core
    from tactile_gym.ffpm.record import segment_s_for

    timing = {} if segment_mm is None else {"segment_s": segment_s_for(segment_mm, speed_mm_s)}

    frames, fz = [], []
    for k in range(first_index, first_index + episodes):
        ep_seed = seed * 1_000_003 + k
        cfg = deep_merge(
            dict(config),
            {
                "trajectory": {"kind": "line", "speed_mm_s": speed_mm_s},
                "plate": {"surface_seed": ep_seed},
            },
        )
        d = _core.record_episode(json.dumps(cfg), ep_seed, **timing)
        img = np.asarray(d["frames"], dtype=np.float32).mean(axis=1)
        frames.append(img.reshape(len(img), -1) / 255.0)
        fz.append(np.asarray(d["force_true"])[:, 2])
    return Recording(speed_mm_s, frames, fz)


def _stacked(z: np.ndarray, stack: int) -> np.ndarray:
    """Rows t = stack−1 … N−1 of the per-frame features z, each with its stack−1 predecessors."""
    n = len(z) - stack + 1
    return np.concatenate([z[j : j + n] for j in range(stack)], axis=1)


def _design(z: np.ndarray, stack: int, model: str) -> np.ndarray:
    x = _stacked(z, stack)
    return np.concatenate([x, x * x], axis=1) if model == "ridge" else x


def _fit_predict(
    x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, model: str, ridge: float
) -> np.ndarray:
    mu, sd = x_train.mean(axis=0), x_train.std(axis=0) + 1e-9
    a, b = (x_train - mu) / sd, (x_test - mu) / sd
    if model == "knn":
        k = 8
        d2 = (b * b).sum(1)[:, None] - 2.0 * b @ a.T + (a * a).sum(1)[None, :]
        idx = np.argpartition(d2, k, axis=1)[:, :k]
        return y_train[idx].mean(axis=1)
    ym = y_train.mean()
    w = np.linalg.solve(a.T @ a + ridge * len(a) * np.eye(a.shape[1]), a.T @ (y_train - ym))
    return b @ w + ym


def score_speeds(
    recordings: Sequence[Recording],
    *,
    stacks: Sequence[int] = (1, 4),
    train_frac: float = 0.6,
    components: int = 32,
    model: str = "ridge",
    ridge: float = 1e-3,
    window_mm: float | None = None,
    fps: float = 50.0,
) -> list[SpeedScore]:
    """Fits one estimator per stack length on every speed's training episodes and scores it on
    each speed's test episodes (module docstring). With ``window_mm``, also the SSIM over windows
    of that much sliding at ``fps`` frames per second (``fig1c_check.distance_window``), so
    that every speed's window holds the same stretch of a distance-spaced force profile."""
    from tactile_gym.ffpm.fig1c_check import distance_window
    from tactile_gym.ffpm.report import ssim_1d

    deepest = max(stacks)
    split = {r.speed_mm_s: max(1, int(round(train_frac * len(r.frames)))) for r in recordings}
    train = [
        (r.speed_mm_s, f, y)
        for r in recordings
        for f, y in list(zip(r.frames, r.fz, strict=True))[: split[r.speed_mm_s]]
    ]
    test = [
        (r.speed_mm_s, f, y)
        for r in recordings
        for f, y in list(zip(r.frames, r.fz, strict=True))[split[r.speed_mm_s] :]
    ]
    train_frames = np.concatenate([f for _, f, _ in train])
    mean = train_frames.mean(axis=0)
    _, _, vt = np.linalg.svd(train_frames[:: max(1, len(train_frames) // 4000)] - mean, False)

    scores = []
    for stack in stacks:
        # Every input gets the same number of features (a frame `components * deepest / stack`
        # components), so a stack's gain is not mere capacity; all score the same frames.
        basis = vt[: components * deepest // stack].T

        def design(f: np.ndarray, stack: int = stack, basis: np.ndarray = basis) -> np.ndarray:
            return _design((f - mean) @ basis, stack, model)[deepest - stack :]

        x_tr = np.concatenate([design(f) for _, f, _ in train])
        y_tr = np.concatenate([y[deepest - 1 :] for _, _, y in train])
        for r in recordings:
            eps = [(design(f), y[deepest - 1 :]) for v, f, y in test if v == r.speed_mm_s]
            preds = [_fit_predict(x_tr, y_tr, x, model, ridge) for x, _ in eps]
            p, y = np.concatenate(preds), np.concatenate([y for _, y in eps])
            ss = 1.0 - float(((p - y) ** 2).sum() / ((y - y.mean()) ** 2).sum())
            sims = [ssim_1d(q, t) for q, (_, t) in zip(preds, eps, strict=True)]
            mae = float(np.abs(p - y).mean())
            acf = float(np.mean([_acf(q - t, 4) for q, (_, t) in zip(preds, eps, strict=True)]))
            sim = float(np.mean(sims))
            by_distance = None
            if window_mm is not None:
                w = distance_window(window_mm, r.speed_mm_s, fps)
                pairs = zip(preds, eps, strict=True)
                by_distance = float(np.mean([ssim_1d(q, t, window=w) for q, (_, t) in pairs]))
            scores.append(SpeedScore(r.speed_mm_s, stack, ss, mae, sim, len(y), acf, by_distance))
    return scores


def _acf(e: np.ndarray, lag: int) -> float:
    e = e - e.mean()
    return float((e[lag:] * e[:-lag]).sum() / max((e * e).sum(), 1e-12))


def _table(scores: Sequence[SpeedScore]) -> str:
    by_distance = any(s.ssim_fz_distance is not None for s in scores)
    extra = " SSIM F_z by distance (1) | SSIM F_z by distance (stack) |" if by_distance else ""
    rows = [
        "| speed mm/s | frames | R² (1) | R² (stack) | MAE N (1) | MAE N (stack) "
        "| SSIM F_z (1) | SSIM F_z (stack) | error ACF(4) (1) | error ACF(4) (stack) |" + extra,
        "|---|---|---|---|---|---|---|---|---|---|" + "---|---|" * by_distance,
    ]
    for v in sorted({s.speed_mm_s for s in scores}):
        one = next(s for s in scores if s.speed_mm_s == v and s.stack == 1)
        st = next(s for s in scores if s.speed_mm_s == v and s.stack > 1)
        cells = f" {one.ssim_fz_distance:.3f} | {st.ssim_fz_distance:.3f} |" if by_distance else ""
        rows.append(
            f"| {v:g} | {one.frames} | {one.r2:.3f} | {st.r2:.3f} | {one.mae_n:.3f} | "
            f"{st.mae_n:.3f} | {one.ssim_fz:.3f} | {st.ssim_fz:.3f} | "
            f"{one.error_acf4:.2f} | {st.error_acf4:.2f} |" + cells
        )
    return "\n".join(rows)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed-mm-s",
        type=comma_list(positive_float),
        default=[20.0, 150.0],
        help="comma-separated sliding speeds (default 20,150)",
    )
    p.add_argument("--episodes", type=positive_int, default=5, help="episodes at the slowest speed")
    p.add_argument(
        "--equal-episodes",
        action="store_true",
        help="the same number of episodes at every speed (default: more at higher speeds, for "
        "about equal frames; the verdict at low speed depends on how many episodes it sees)",
    )
    p.add_argument(
        "--segment-mm",
        type=positive_float,
        default=None,
        help="change the target force every this many mm of sliding (default: every 0.6 s)",
    )
    p.add_argument("--seed", type=seed_option, default=0, help="master seed")
    p.add_argument("--resolution", type=int, default=32, help="camera width = height, px")
    p.add_argument("--stack", type=positive_int, default=4, help="frames in the stack")
    p.add_argument(
        "--components", type=positive_int, default=32, help="principal components per frame"
    )
    p.add_argument("--model", choices=("ridge", "knn"), default="ridge")
    p.add_argument(
        "--config",
        type=json_object("--config"),
        default={},
        help="JSON config overrides, inline or a .json file (e.g. tactip.skin_memory)",
    )
    p.add_argument(
        "--window-mm",
        type=positive_float,
        default=None,
        help="also score the F_z SSIM over windows of this many mm of sliding (with --segment-mm)",
    )
    p.add_argument("--json", default=None, help="write the scores here as JSON")
    p.set_defaults(func=_run)


def _run(a: argparse.Namespace) -> int:
    speeds = a.speed_mm_s
    cfg = deep_merge(default_config(), a.config)
    cfg = deep_merge(cfg, {"camera": {"width_px": a.resolution, "height_px": a.resolution}})
    t0 = time.perf_counter()
    recs, index = [], 0
    for v in speeds:
        n = a.episodes if a.equal_episodes else int(round(a.episodes * v / min(speeds)))
        recs.append(record_speed(cfg, v, n, a.seed, index, a.segment_mm))
        index += n
    fps = float(cfg["rates"]["camera_hz"])
    scores = score_speeds(
        recs,
        stacks=(1, a.stack),
        components=a.components,
        model=a.model,
        window_mm=a.window_mm,
        fps=fps,
    )
    print(_table(scores))
    print(f"({time.perf_counter() - t0:.1f} s)")
    if a.json:
        from tactile_gym.fileio import atomic_write_text

        doc = {"args": recorded_args(a), "scores": [asdict(s) for s in scores]}
        atomic_write_text(a.json, json.dumps(doc, indent=1))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tactile_gym.ffpm.frame_memory ...``: a bad input is one ``error:`` line."""
    from tactile_gym.cli import module_main

    return module_main(
        "tactile_gym.ffpm.frame_memory", _add_arguments, argv, __doc__.split("\n\n")[0]
    )


if __name__ == "__main__":
    raise SystemExit(main())
