"""What can enter the benchmark, and what it is allowed to see.

An entrant acts on the env's Gymnasium observation and nothing else: a built-in law (it reads
the observed normal force, ``obs`` force entries), a **policy card** with its ONNX actor, an
ONNX path with a card beside it, or, from Python, any callable ``act(obs) -> action`` or an SB3
model. From a card the benchmark takes only what defines the observation and the action
(``OBSERVATION_KWARGS``); the track (path, nuts, plate, speed, sensor unit) always comes from
the suite, so no entrant can bring knowledge of the track ahead.

A policy card (``NAME.json``) holds, under ``"policy"``: ``env_id``, ``env_kwargs`` (everything
passed to ``gymnasium.make``, ``obs_mode`` and ``action_mode`` included) and ``frame_stack``
(1: none, else the ``FrameStackObservation`` length). Its actor ``NAME.onnx`` takes the
(stacked) observation flattened to float32, batch first: input ``obs`` for a Box observation,
one input per key (named by the key) for a Dict one; it outputs the action in [-1, 1].
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from tactile_gym.config import deep_merge
from tactile_gym.controllers import CONTROLLER_NAMES
from tactile_gym.errors import ConfigError, ModelError, config_error

__all__ = ["OBSERVATION_KWARGS", "Entrant", "PolicyCard", "load_card", "resolve_entrant"]

#: The env kwargs an entrant brings: how it observes and acts. Everything else is the track's.
OBSERVATION_KWARGS = ("obs_mode", "action_mode", "frames", "ewrc", "ffpm_model")
#: The config entries an entrant brings: the scale of its action (``config.task``). The rest of
#: a card's ``config`` (e.g. training-only reward shaping) is not used by the benchmark.
ACTION_CONFIG_KEYS = ("max_action_velocity_m_s", "residual_velocity_m_s")
_CARD_FIELDS = ("env_id", "env_kwargs", "frame_stack")


@dataclass(frozen=True)
class PolicyCard:
    """A shipped or user policy: its card (``NAME.json``) and ONNX actor (``NAME.onnx``)."""

    name: str
    card_path: Path
    onnx_path: Path
    env_id: str
    env_kwargs: dict[str, Any]
    frame_stack: int
    meta: dict[str, Any] = field(repr=False)


def _card_error(path: Path, msg: str) -> ConfigError:
    return config_error("controller", f"policy card {path}: {msg}")


def load_card(path: str | os.PathLike[str]) -> PolicyCard:
    """Reads and checks a policy card (``NAME.json``, or ``NAME.onnx`` with the card beside it).

    A missing or malformed field raises ``ConfigError`` naming it, before any episode runs."""
    p = Path(path)
    card_path = p.with_suffix(".json") if p.suffix == ".onnx" else p
    if not card_path.is_file():
        raise config_error("controller", f"no policy card at {card_path}")
    try:
        meta = json.loads(card_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise _card_error(card_path, f"not JSON ({e})") from e
    pol = meta.get("policy") if isinstance(meta, dict) else None
    if not isinstance(pol, dict):
        raise _card_error(card_path, 'no "policy" section')
    missing = [k for k in _CARD_FIELDS if k not in pol]
    if missing:
        raise _card_error(card_path, f'"policy" lacks {", ".join(missing)}')
    kwargs, stack = pol["env_kwargs"], pol["frame_stack"]
    if not isinstance(kwargs, dict) or not {"obs_mode", "action_mode"} <= set(kwargs):
        raise _card_error(card_path, '"policy.env_kwargs" must name obs_mode and action_mode')
    if isinstance(stack, bool) or not isinstance(stack, int) or not 1 <= stack <= 64:
        raise _card_error(
            card_path, f'"policy.frame_stack" must be an int in [1, 64], not {stack!r}'
        )
    onnx_path = card_path.with_suffix(".onnx")
    if not onnx_path.is_file():
        raise _card_error(card_path, f"its actor {onnx_path.name} is missing")
    return PolicyCard(
        card_path.stem, card_path, onnx_path, str(pol["env_id"]), dict(kwargs), stack, meta
    )


@dataclass
class Entrant:
    """One controller under test. ``law``: a built-in law's name (run in Rust where the mode
    allows); otherwise ``act`` maps the (stacked) observation to an action in [-1, 1]."""

    name: str
    obs_mode: str
    action_mode: str = "velocity"
    law: str | None = None
    act: Callable[[Any], Any] | None = field(default=None, repr=False)
    frame_stack: int = 1
    env_overrides: dict[str, Any] = field(default_factory=dict)
    #: ``config.task`` entries of the action's scale (``ACTION_CONFIG_KEYS``).
    action_config: dict[str, float] = field(default_factory=dict)
    #: How to rebuild this entrant in a worker process (None: not rebuildable, run in-process).
    spec: str | None = None

    def env_kwargs(self, track_kwargs: Mapping[str, Any]) -> dict[str, Any]:
        """The track's kwargs with this entrant's observation and action settings."""
        kw = {**track_kwargs, **self.env_overrides}
        kw["obs_mode"], kw["action_mode"] = self.obs_mode, self.action_mode
        if self.action_config:
            kw["config"] = deep_merge(kw.get("config") or {}, {"task": self.action_config})
        return kw


class OnnxActor:
    """The ONNX actor of a card as ``act(obs) -> action``; its inputs are checked against the
    env's observation space once, at construction."""

    def __init__(self, card: PolicyCard, observation_space: gym.Space[Any]) -> None:
        import onnxruntime as ort

        try:
            self.session = ort.InferenceSession(
                str(card.onnx_path), providers=["CPUExecutionProvider"]
            )
        except Exception as e:  # onnxruntime raises its own types for corrupt files
            raise ModelError(f"policy actor {card.onnx_path}: cannot be loaded ({e})") from e
        self.keys = _observation_keys(observation_space)
        expected = {k: int(np.prod(s.shape or ())) for k, s in self.keys.items()}
        got = {i.name: i.shape[-1] for i in self.session.get_inputs()}
        if set(got) != set(expected) or any(
            isinstance(got[k], int) and got[k] != n for k, n in expected.items()
        ):
            raise ModelError(
                f"policy actor {card.onnx_path}: inputs {got} do not match the observation "
                f"{expected} of env_kwargs {card.env_kwargs} with frame_stack {card.frame_stack}"
            )
        self.output = self.session.get_outputs()[0].name

    def __call__(self, obs: Any) -> np.ndarray:
        feeds = {
            name: np.asarray(obs if name == "obs" else obs[name], np.float32).reshape(1, -1)
            for name in self.keys
        }
        out = self.session.run([self.output], feeds)[0]
        return np.clip(np.asarray(out, np.float32).reshape(-1), -1.0, 1.0)


def _observation_keys(space: gym.Space[Any]) -> dict[str, gym.Space[Any]]:
    if isinstance(space, gym.spaces.Dict):
        return dict(space.spaces)
    return {"obs": space}


def card_entrant(card: PolicyCard) -> Entrant:
    kw = card.env_kwargs
    overrides = {k: kw[k] for k in OBSERVATION_KWARGS[2:] if k in kw}
    task = ((kw.get("config") or {}).get("task")) or {}
    return Entrant(
        name=card.name,
        obs_mode=str(kw["obs_mode"]),
        action_mode=str(kw["action_mode"]),
        frame_stack=card.frame_stack,
        env_overrides=overrides,
        action_config={k: float(task[k]) for k in ACTION_CONFIG_KEYS if k in task},
        spec=str(card.card_path),
    )


def resolve_entrant(spec: str, obs_mode: str) -> Entrant:
    """A built-in law (``pid-va``, ``admittance``, ``force-pi``) observing ``obs_mode``, or a
    policy card / ONNX actor by path or shipped name (the card fixes its own ``obs_mode``)."""
    if spec in CONTROLLER_NAMES:
        return Entrant(name=spec, obs_mode=obs_mode, law=spec, spec=spec)
    path = Path(spec)
    if path.suffix not in (".json", ".onnx"):
        from tactile_gym.rl.policies import list_policies

        shipped = list_policies()
        if spec not in shipped:
            known = ", ".join([*CONTROLLER_NAMES, *shipped])
            raise config_error("controller", f"{spec!r} is not a law, card or ONNX path ({known})")
        path = shipped[spec]
    return card_entrant(load_card(path))


def callable_entrant(
    name: str, act: Callable[[Any], Any], obs_mode: str, action_mode: str = "velocity"
) -> Entrant:
    """A Python callable, or an SB3 model (anything with ``predict``), as an entrant."""
    predict = getattr(act, "predict", None)
    if predict is not None:

        def fn(obs: Any) -> Any:
            return predict(obs, deterministic=True)[0]

        return Entrant(name=name, obs_mode=obs_mode, action_mode=action_mode, act=fn)
    if not callable(act):
        raise config_error("controller", f"{name}: expected a callable or an SB3 model")
    return Entrant(name=name, obs_mode=obs_mode, action_mode=action_mode, act=act)
