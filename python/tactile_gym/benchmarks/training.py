"""Learned baselines for the benchmark: trained on the suite's **train** tracks, selected on
its **validation** tracks, shipped as a policy card + ONNX actor. Needs the ``[train]`` extra.

The policy sees the env's observation and nothing else (optionally stacked over the last
``frame_stack`` control steps, which is how it can tell speed and the force's rise). Each
training episode draws a new train track (path, nuts, plate, speed, sensor unit), so a policy
cannot learn one track by heart. Checkpoints are exported during training; each is scored on
the validation tracks with the benchmark's own runner, and the best one is shipped.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from tactile_gym.benchmarks.entrants import card_entrant, load_card
from tactile_gym.benchmarks.runner import run_episodes
from tactile_gym.benchmarks.suite import load_suite
from tactile_gym.config import deep_merge
from tactile_gym.envs.args import VECTOR_ENVS
from tactile_gym.errors import config_error
from tactile_gym.fileio import atomic_path, atomic_write_text, check_writable

__all__ = ["BaselineSpec", "SuiteTrackEnv", "ship_selected", "train_baseline"]


class SuiteTrackEnv(gym.Env[Any, Any]):
    """A fresh track of ``split`` at every reset; the inner env is the suite's own
    (``gymnasium.make`` of the track's id and kwargs) with this env's observation settings.

    ``env_kwargs`` hold what the learner observes and how it acts (``obs_mode``,
    ``action_mode``, ``ewrc``, ...) and may add ``config`` entries (e.g. reward shaping) that
    are merged over each track's config. ``band_weights``: each speed band's relative chance
    at a reset, as the env's ``suite_band_weights`` (default every track equally often)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        split: str = "train",
        suite: str = "nut_track_v1",
        frame_stack: int = 1,
        band_weights: Mapping[str, float] | None = None,
        **env_kwargs: Any,
    ) -> None:
        self.suite = load_suite(suite)
        self.split = split
        self.seeds = self.suite.seeds(split)
        self.band_p = self.suite.band_weights(band_weights, "band_weights")
        self.frame_stack = int(frame_stack)
        self.env_kwargs = env_kwargs
        self.inner = self._make(self.seeds[0])
        self.observation_space = self.inner.observation_space
        self.action_space = self.inner.action_space
        self.track_seed: int | None = None

    def _make(self, seed: int) -> gym.Env[Any, Any]:
        track = self.suite.track(seed, self.split)
        extra = dict(self.env_kwargs)
        cfg = deep_merge(track.env_kwargs.get("config") or {}, extra.pop("config", None) or {})
        kw = {**track.env_kwargs, **extra, "config": cfg}
        env: gym.Env[Any, Any] = gym.make(track.env_id, disable_env_checker=True, **kw)
        if self.frame_stack > 1:
            env = gym.wrappers.FlattenObservation(
                gym.wrappers.FrameStackObservation(env, self.frame_stack)
            )
        return env

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self.track_seed = self.suite.draw_seed(self.split, self.np_random, self.band_p)
        self.inner.close()
        self.inner = self._make(self.track_seed)
        return self.inner.reset(seed=self.track_seed)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        return self.inner.step(action)  # type: ignore[return-value]

    def close(self) -> None:
        self.inner.close()


@dataclass
class BaselineSpec:
    """One learned baseline: algorithm, what it sees and does, and its budget."""

    name: str
    algo: str = "ppo"
    obs_mode: str = "oracle"
    action_mode: str = "residual"
    frame_stack: int = 1
    timesteps: int = 200_000
    n_envs: int = 8
    seed: int = 0
    checkpoints: int = 5
    validation_tracks: int = 48
    suite: str = "nut_track_v1"
    #: Action scale and training-only reward shaping, merged into every track's config.
    config: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    #: Each speed band's relative chance at a training reset (``suite_band_weights``); None:
    #: every train track equally often (every card trained before this field).
    band_weights: dict[str, float] | None = None
    #: Training-only reward shaping on nut spikes, ``rl.vec.OvershootPenalty``'s weight: the
    #: env's tracking reward is linear in the error, the benchmark's RMSE squares it. 0: off.
    overshoot_penalty: float = 0.0
    #: ``"native"``: the natively batched vector env on ``suite_split`` (the same episodes,
    #: stepped in Rust threads); ``"python"``: one ``SuiteTrackEnv`` per env in SB3's
    #: ``DummyVecEnv``, how the first three shipped cards were trained (a card's spec
    #: without this field).
    vector_env: str = "native"


_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 512,
        "batch_size": 256,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "policy_kwargs": {"log_std_init": -1.0, "net_arch": {"pi": [64, 64], "vf": [64, 64]}},
    },
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "learning_starts": 2_000,
        "gamma": 0.99,
        "tau": 0.005,
        "train_freq": 8,
        "gradient_steps": 8,
        "policy_kwargs": {"net_arch": [64, 64]},
    },
}


def _env_kwargs(spec: BaselineSpec) -> dict[str, Any]:
    kw = {"obs_mode": spec.obs_mode, "action_mode": spec.action_mode, "config": spec.config}
    # The CNN takes the frames on the channel axis (the native vector env's default for SB3).
    return {**kw, "tactile_layout": "channels"} if spec.obs_mode == "image" else kw


def _make_model(spec: BaselineSpec, venv: Any) -> Any:
    import stable_baselines3 as sb3

    if spec.algo not in _DEFAULTS:
        raise config_error("algo", f"{spec.algo!r} is not one of {sorted(_DEFAULTS)}")
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[spec.algo]
    hp = deep_merge(_DEFAULTS[spec.algo], spec.hyperparams)
    if spec.obs_mode != "image":
        return cls("MlpPolicy", venv, seed=spec.seed, verbose=0, device="cpu", **hp)
    from tactile_gym.rl.tactile_cnn import TactileExtractor

    hp["policy_kwargs"] = {
        **hp.get("policy_kwargs", {}),
        "features_extractor_class": TactileExtractor,
    }
    return cls("MultiInputPolicy", venv, seed=spec.seed, verbose=0, device="cpu", **hp)


def _card_body(spec: BaselineSpec, training: Mapping[str, Any]) -> dict[str, Any]:
    from tactile_gym.rl.card import CardSpec, action_config

    card = CardSpec(
        name=spec.name,
        algo=spec.algo,
        env_id="tactile_gym/NutTrack-v0",  # the suite's tracks set the path; see SuiteTrackEnv
        obs_mode=spec.obs_mode,
        action_mode=spec.action_mode,
        frame_stack=spec.frame_stack,
        action_config=action_config(spec.config),
    )
    return card.card(training)


class _Checkpoints:
    """An SB3 callback that exports the actor (normalisation folded in) every ``every`` steps
    and drives a tqdm progress bar."""

    def __init__(self, spec: BaselineSpec, run_dir: Path, every: int) -> None:
        from stable_baselines3.common.callbacks import BaseCallback
        from tqdm import tqdm

        outer = self
        bar = tqdm(total=spec.timesteps, desc=f"train {spec.name}", unit="step")

        class Callback(BaseCallback):  # type: ignore[misc]
            def _on_step(self) -> bool:
                bar.update(self.num_timesteps - bar.n)
                if self.num_timesteps >= outer.next_at:
                    outer.export(self.model, self.num_timesteps)
                    outer.next_at += every
                return True

            def _on_training_end(self) -> None:
                bar.close()

        self.spec, self.run_dir, self.next_at = spec, run_dir, every
        self.callback = Callback()
        self.cards: list[tuple[int, Path]] = []
        self.curve: list[dict[str, float]] = []

    def export(self, model: Any, steps: int) -> Path:
        from tactile_gym.rl.export import export_actor

        onnx_path = self.run_dir / f"ckpt_{steps:09d}.onnx"
        export_actor(model, model.get_vec_normalize_env(), onnx_path)
        card = onnx_path.with_suffix(".json")
        body = _card_body(self.spec, {"timesteps": steps})
        card.write_text(json.dumps(body, indent=1) + "\n", encoding="utf-8")
        self.cards.append((steps, card))
        buf = [e["r"] for e in model.ep_info_buffer] if model.ep_info_buffer else []
        self.curve.append({"timesteps": steps, "mean_episode_reward": float(np.mean(buf or [0]))})
        return card


def _select(cards: Sequence[tuple[int, Path]], spec: BaselineSpec, jobs: int | None) -> list[dict]:
    """Each checkpoint's mean RMSE over the validation tracks (every band equally)."""
    suite = load_suite(spec.suite)
    per_band = max(1, spec.validation_tracks // len(suite.bands))
    pool = suite.tracks("validation", count=per_band * len(suite.bands))
    entrants = [card_entrant(load_card(c)) for _, c in cards]
    results = run_episodes(entrants, pool, jobs=jobs, progress=False)
    rows = []
    for (steps, card), e in zip(cards, entrants, strict=True):
        vals = [r.scores["rmse_track_n"] for r in results if r.entrant == e.name]
        rows.append(
            {"timesteps": steps, "card": card.name, "val_rmse_track_n": float(np.mean(vals))}
        )
    return rows


def _train_env(spec: BaselineSpec) -> Any:
    """``spec.n_envs`` envs on the train split's tracks, with episode statistics and
    ``spec.frame_stack`` observations stacked as ``FrameStackObservation`` and flattening give."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    if spec.vector_env == "native":
        from tactile_gym.rl.train_envs import make_train_env

        return make_train_env(
            "tactile_gym/NutTrack-v0",
            spec.n_envs,
            spec.obs_mode,
            spec.action_mode,
            strata=[],
            env_kwargs={
                "suite_split": f"{spec.suite}:train",
                "suite_band_weights": spec.band_weights,
                "config": spec.config,
            },
            frame_stack=spec.frame_stack,
            overshoot_penalty=spec.overshoot_penalty,
        )
    from tactile_gym.rl.vec import OvershootPenalty

    kw = _env_kwargs(spec)

    def make() -> Any:
        return Monitor(
            SuiteTrackEnv("train", spec.suite, spec.frame_stack, spec.band_weights, **kw)
        )

    venv = DummyVecEnv([make for _ in range(spec.n_envs)])
    if spec.overshoot_penalty > 0:
        desired = load_suite(spec.suite).desired_force_n
        return OvershootPenalty(venv, spec.overshoot_penalty, desired)
    return venv


def train_baseline(spec: BaselineSpec, out: str | Path, *, jobs: int | None = None) -> Path:
    """Trains ``spec`` on train tracks, selects a checkpoint on validation tracks, writes
    ``out.onnx`` and ``out.json`` (the card, with the budget, seed, curve and selection)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    if spec.vector_env not in VECTOR_ENVS:
        raise config_error("vector_env", f"{spec.vector_env!r} is not one of {VECTOR_ENVS}")
    load_suite(spec.suite).band_weights(spec.band_weights, "band_weights")  # before any file
    if not 0.0 <= spec.overshoot_penalty < float("inf"):
        raise config_error("overshoot_penalty", f"{spec.overshoot_penalty!r} is not a finite >= 0")
    if spec.obs_mode == "image" and spec.frame_stack != 1:
        raise config_error(
            "frame_stack", "the image observation holds its own frames (env argument 'frames')"
        )
    # Small MLPs: one thread is faster than two fighting over tiny matrix products.
    torch.set_num_threads(1)

    out = Path(out).with_suffix("")
    for suffix in (".json", ".onnx"):
        check_writable(out.with_suffix(suffix), "--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    # Checkpoints go to a new folder beside the output; it is kept (for inspection, resuming).
    run_dir = Path(tempfile.mkdtemp(prefix=f".{out.name}.run-", dir=out.parent))

    # The tactile frames are pixels (SB3 scales them); only the state vector is normalised.
    keys = ["state"] if spec.obs_mode == "image" else None
    venv = VecNormalize(_train_env(spec), gamma=0.99, norm_obs_keys=keys)
    venv.seed(spec.seed)
    model = _make_model(spec, venv)
    ckpt = _Checkpoints(spec, run_dir, max(1, spec.timesteps // spec.checkpoints))
    t0 = time.perf_counter()
    model.learn(spec.timesteps, callback=ckpt.callback)
    if not ckpt.cards or ckpt.cards[-1][0] < model.num_timesteps:
        ckpt.export(model, model.num_timesteps)
    train_s = time.perf_counter() - t0
    ship_selected(spec, ckpt.cards, run_dir, out, jobs, wall_s=train_s, curve=ckpt.curve)
    venv.close()
    return out.with_suffix(".json")


def ship_selected(
    spec: BaselineSpec,
    cards: Sequence[tuple[int, Path]],
    run_dir: Path,
    out: Path,
    jobs: int | None,
    **training_notes: Any,
) -> dict[str, Any]:
    """Scores the checkpoint ``cards`` (step, card path) on the suite's validation tracks,
    ships the lowest mean track RMSE as ``out``'s ``.onnx`` and card (its ``training`` record
    holds ``training_notes``, e.g. the wall time and the curve) and returns the selected row."""
    rows = _select(cards, spec, jobs)
    best = min(rows, key=lambda r: r["val_rmse_track_n"])
    training = {
        "suite": spec.suite,
        "trained_on": "train split",
        "selected_on": f"validation split, first {spec.validation_tracks} tracks",
        "spec": asdict(spec),
        "hyperparams": deep_merge(_DEFAULTS[spec.algo], spec.hyperparams),
        **training_notes,
        "validation": rows,
        "selected": best,
    }
    with atomic_path(out.with_suffix(".onnx")) as tmp:
        shutil.copyfile(run_dir / best["card"].replace(".json", ".onnx"), tmp)
    atomic_write_text(out.with_suffix(".json"), json.dumps(_card_body(spec, training), indent=1))
    return best
