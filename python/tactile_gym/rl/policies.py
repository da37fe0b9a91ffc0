"""The shipped learned policies as force controllers, run with onnxruntime (no torch).

A policy ``NAME`` is two files in a policy folder: ``NAME.onnx``, its deterministic actor with
the observation normalisation folded in (input ``"obs"`` float32 [batch, obs_dim], output
``"action"`` float32 [batch, 1] in [-1, 1]), and ``NAME.json``, the training run's record
(``tactile-gym train-policy``). Names: ``<algo>`` for the ``velocity`` action mode and
``<algo>-residual`` for the ``residual`` mode (``ppo``, ``sac``, ``ppo-residual``,
``sac-residual``, ...).

The actor's input (``policy_features``, 11 entries) is the env's 8-entry state observation, then
the episode's tangential speed in units of 100 mm/s, then the time (s, clipped to [0, 1]) until
the dome reaches the next nut region and the time since it entered the last one. The robot
program knows the speed it slides at and where the fixture puts the nuts along its path; with
the F/T reading 80 ms late, lifting ahead of a nut needs both (``progress`` alone would do in
principle, but the timing makes it learnable in minutes of training). The built-in laws use
none of this.

Policy folders, searched in order: ``$TACTILE_GYM_POLICY_DIR``, ``./models/policies`` and the
``models/policies`` shipped inside the package.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from tactile_gym.config import deep_merge
from tactile_gym.errors import ConfigError, ModelError
from tactile_gym.shipped import shipped_models_dir

__all__ = [
    "OBS_DIM",
    "SPEED_SCALE_MM_S",
    "PolicyController",
    "list_policies",
    "load_controller",
    "policy_dirs",
    "policy_features",
    "resolve_policy",
    "track_length_m",
]

#: The speed entry of the actor's input is ``speed_mm_s / SPEED_SCALE_MM_S``.
SPEED_SCALE_MM_S = 100.0
#: The layout of the actor's input, recorded in each policy's JSON.
FEATURES = "state8+speed+nut_timing"
STATE_DIM = 8
OBS_DIM = STATE_DIM + 3
#: The nut timing entries are clipped to [0, clip] seconds; the default clip (a policy's JSON
#: may record another, ``policy.timing_clip_s``).
TIMING_CLIP_S = 1.0
_PROGRESS = 6


def track_length_m(config: dict[str, Any]) -> float:
    """Length of the episode's path (m) from its config: the line, or once around the circle."""
    traj = config["trajectory"]
    if traj.get("kind", "line") == "circle":
        return float(2.0 * np.pi * traj["circle_radius_m"])
    return float(traj["line_length_m"])


def nut_timing(
    progress: npt.ArrayLike,
    speed_mm_s: npt.ArrayLike,
    nut_starts: npt.ArrayLike,
    track_length_m: npt.ArrayLike,
    clip_s: float = TIMING_CLIP_S,
) -> npt.NDArray[np.float64]:
    """(N, 2): seconds until the next nut region starts and since the last one started, each
    clipped to [0, clip_s]. ``nut_starts``: (K,) progress values shared by all rows, or
    (N, K) with NaN padding."""
    p = np.asarray(progress, dtype=np.float64).reshape(-1)
    v = np.broadcast_to(np.asarray(speed_mm_s, dtype=np.float64).reshape(-1), p.shape) / 1000.0
    length = np.broadcast_to(np.asarray(track_length_m, dtype=np.float64).reshape(-1), p.shape)
    starts = np.asarray(nut_starts, dtype=np.float64)
    starts = (
        np.broadcast_to(starts.reshape(1, -1), (p.size, starts.size))
        if starts.ndim <= 1
        else starts
    )
    out = np.full((p.size, 2), float(clip_s))
    if starts.shape[1] == 0:
        return out
    dt = (starts - p[:, None]) * length[:, None] / np.maximum(v[:, None], 1e-6)
    with np.errstate(invalid="ignore"):
        ahead = np.where(dt >= 0.0, dt, np.inf).min(axis=1)
        behind = np.where(dt < 0.0, -dt, np.inf).min(axis=1)
    out[:, 0] = np.minimum(ahead, clip_s)
    out[:, 1] = np.minimum(behind, clip_s)
    return out


def policy_features(
    state: npt.ArrayLike,
    speed_mm_s: npt.ArrayLike,
    nut_starts: npt.ArrayLike = (),
    track_length_m: npt.ArrayLike = 0.3,
    clip_s: float = TIMING_CLIP_S,
) -> npt.NDArray[np.float32]:
    """The actor's input: the state observation(s) (8,) or (N, 8), the speed, the nut timing."""
    s = np.asarray(state, dtype=np.float32)
    batched = s.ndim == 2
    s = s.reshape(-1, STATE_DIM)
    v = np.broadcast_to(np.asarray(speed_mm_s, dtype=np.float64).reshape(-1, 1), (s.shape[0], 1))
    timing = nut_timing(s[:, _PROGRESS], v[:, 0], nut_starts, track_length_m, clip_s)
    out = np.concatenate(
        [s, (v / SPEED_SCALE_MM_S).astype(np.float32), timing.astype(np.float32)], axis=1
    )
    return out if batched else out[0]


def policy_dirs() -> list[Path]:
    """Folders searched for shipped policies, in order (existing ones only)."""
    dirs: list[Path] = []
    env = os.environ.get("TACTILE_GYM_POLICY_DIR")
    if env:
        dirs.append(Path(env))
    dirs.append(Path.cwd() / "models" / "policies")
    dirs.append(shipped_models_dir() / "policies")
    seen: list[Path] = []
    for d in dirs:
        r = d.resolve()
        if r.is_dir() and r not in seen:
            seen.append(r)
    return seen


def list_policies() -> dict[str, Path]:
    """Shipped policy names and their ONNX files (first folder wins), sorted by name."""
    found: dict[str, Path] = {}
    for d in policy_dirs():
        for p in sorted(d.glob("*.onnx")):
            found.setdefault(p.stem, p)
    return dict(sorted(found.items()))


def resolve_policy(name_or_path: str | Path) -> Path:
    """The ONNX file of a policy name (``ppo``, ``sac-residual``) or a path to one."""
    p = Path(name_or_path)
    if p.suffix == ".onnx" or p.exists() or os.sep in str(name_or_path):
        candidate = p if p.suffix == ".onnx" else p.with_suffix(".onnx")
        if candidate.is_file():
            return candidate
        raise ConfigError(f"invalid config field `controller`: no exported actor at {candidate}")
    shipped = list_policies()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    known = ", ".join(shipped) or "none shipped"
    raise ConfigError(
        f"invalid config field `controller`: {str(name_or_path)!r} is not a shipped policy "
        f"({known}) or an .onnx path"
    )


@dataclass
class PolicyController:
    """A learned policy as a controller: ``ctrl(obs) -> action`` (float32, in [-1, 1]).

    ``obs`` is the env's state observation, (8,) or (N, 8); the result is (1,) or (N, 1). Call
    ``reset(speed_mm_s=..., nut_regions=env.nut_regions(), track_length_m=...)`` at each episode
    start (``tactile_gym.rl.evaluate.run_episode`` does). Without the speed it is estimated from
    how fast ``progress`` advances, starting from ``default_speed_mm_s``; without the nut
    regions and track length those of the benchmark track (recorded at training) are used.
    ``action_mode`` says which env action mode the policy drives (``velocity`` or ``residual``).
    """

    name: str
    path: Path
    meta: dict[str, Any]
    session: Any = field(repr=False)
    speed_mm_s: float | None = None
    default_speed_mm_s: float = 50.0
    nut_regions: list[tuple[float, float]] | None = None
    track_length_m: float | None = None
    _last_progress: float | None = field(default=None, repr=False)
    _max_step: float = field(default=0.0, repr=False)

    @property
    def action_mode(self) -> str:
        return str(self.meta.get("policy", {}).get("action_mode", "velocity"))

    @property
    def trained_obs_mode(self) -> str:
        return str(self.meta.get("policy", {}).get("obs_mode", "unknown"))

    @property
    def algo(self) -> str:
        return str(self.meta.get("policy", {}).get("algo", "unknown"))

    @property
    def timing_clip_s(self) -> float:
        """The clip of the nut timing inputs this policy was trained with, s."""
        return float(self.meta.get("policy", {}).get("timing_clip_s", TIMING_CLIP_S))

    @property
    def env_config(self) -> dict[str, Any]:
        """Config overrides the policy must run with (its action scale, e.g. a residual mode
        with ``task.residual_velocity_m_s`` other than the env's default); merge them into the
        env's ``config`` argument."""
        return dict(self.meta.get("policy", {}).get("env_config") or {})

    def env_kwargs(self, **kwargs: Any) -> dict[str, Any]:
        """``kwargs`` for ``gym.make`` with this policy's ``action_mode`` and ``env_config`` merged
        in."""
        out = dict(kwargs)
        out["action_mode"] = self.action_mode
        if self.env_config:
            out["config"] = deep_merge(out.get("config") or {}, self.env_config)
        return out

    def reset(
        self,
        speed_mm_s: float | None = None,
        nut_regions: Any | None = None,
        track_length_m: float | None = None,
    ) -> None:
        self.speed_mm_s = None if speed_mm_s is None else float(speed_mm_s)
        self.nut_regions = (
            None if nut_regions is None else [(float(a), float(b)) for a, b in nut_regions]
        )
        self.track_length_m = None if track_length_m is None else float(track_length_m)
        self._last_progress = None
        self._max_step = 0.0

    def act(self, features: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The actor on ready-made inputs (N, OBS_DIM) -> actions (N, 1)."""
        x = np.ascontiguousarray(np.asarray(features, dtype=np.float32).reshape(-1, OBS_DIM))
        (a,) = self.session.run(["action"], {"obs": x})
        return np.asarray(a, dtype=np.float32)

    def __call__(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        s = np.asarray(obs, dtype=np.float32)
        batched = s.ndim == 2
        speed = (
            self.speed_mm_s
            if self.speed_mm_s is not None
            else self._estimate_speed(s.reshape(-1, STATE_DIM)[0])
        )
        info = self.meta.get("policy", {})
        regions = self.nut_regions if self.nut_regions is not None else info.get("nut_regions", [])
        length = (
            self.track_length_m
            if self.track_length_m is not None
            else float(info.get("track_length_m", 0.3))
        )
        starts = [float(r[0]) for r in regions]
        a = self.act(
            policy_features(s.reshape(-1, STATE_DIM), speed, starts, length, self.timing_clip_s)
        )
        return a if batched else a[0]

    def _estimate_speed(self, state: npt.NDArray[np.float32]) -> float:
        progress = float(state[_PROGRESS])
        if self._last_progress is not None and progress < self._last_progress:
            self._max_step = 0.0  # a new episode
        elif self._last_progress is not None:
            self._max_step = max(self._max_step, progress - self._last_progress)
        self._last_progress = progress
        env = self.meta.get("policy", {})
        length, dt = float(env.get("track_length_m", 0.3)), float(env.get("control_dt", 0.005))
        if self._max_step <= 0.0:
            return self.default_speed_mm_s
        return self._max_step * length / dt * 1000.0


def _session(path: Path) -> Any:
    import onnxruntime as ort

    opts = ort.SessionOptions()
    # A 2-layer MLP: a second thread only adds overhead (and the machine may be shared).
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types
        raise ModelError(f"cannot load the policy {path}: {exc}") from exc


def load_controller(
    name_or_path: str | Path, *, speed_mm_s: float | None = None
) -> PolicyController:
    """A shipped policy by name (see ``list_policies()``) or an exported actor by path, as a
    callable controller ``ctrl(obs) -> action``; its JSON record is read from beside the file."""
    path = resolve_policy(name_or_path)
    meta_path = path.with_suffix(".json")
    meta: dict[str, Any] = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    dim = int(meta.get("policy", {}).get("obs_dim", OBS_DIM))
    if dim != OBS_DIM:
        raise ModelError(
            f"{path}: the actor takes {dim} inputs; this version feeds {OBS_DIM} ({FEATURES})"
        )
    ctrl = PolicyController(name=path.stem, path=path, meta=meta, session=_session(path))
    ctrl.reset(speed_mm_s)
    return ctrl
