"""Policy cards (v2) as force controllers, run with onnxruntime (no torch).

A policy ``NAME`` is a card ``NAME.json`` and its ONNX actor ``NAME.onnx`` (the format:
``tactile_gym.benchmarks.entrants``, docs/benchmark.md "Policy cards"). The card says how the
policy observes and acts (``env_id``, ``env_kwargs`` with ``obs_mode`` and ``action_mode``,
``frame_stack``); the actor maps the env's (stacked, flattened) observation to the action. A
policy sees the env's Gymnasium observation and nothing else: no nut positions, no timing.

Version-1 cards (inputs ``state8+speed+nut_timing``, computed from the env's config) are
refused: that timing is map knowledge the observation does not hold.

Policy folders, searched in order: ``$TACTILE_GYM_POLICY_DIR``, ``./models/policies`` and the
``models/policies`` shipped inside the package.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from tactile_gym.benchmarks.entrants import (
    Entrant,
    OnnxActor,
    PolicyCard,
    card_entrant,
    load_card,
)
from tactile_gym.errors import StateError, config_error
from tactile_gym.forwarding import Forwarded
from tactile_gym.shipped import shipped_models_dir

__all__ = [
    "CARD_FIELDS",
    "PolicyController",
    "is_v2_card",
    "list_policies",
    "load_controller",
    "policy_dirs",
    "resolve_policy",
]

#: What a v2 card's ``"policy"`` section holds beyond a v1 one.
CARD_FIELDS = ("env_id", "env_kwargs", "frame_stack")
#: Where a v1 policy's owner is sent.
RETRAIN_HINT = (
    "v1 policies took state8+speed+nut_timing (map knowledge the observation does not hold) "
    "and are no longer run; train a v2 card with `tactile-gym train-baseline` (or "
    "`tactile-gym train-policy`)"
)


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


def _policy_section(card_path: Path) -> dict[str, Any] | None:
    """The ``"policy"`` section of a JSON file, or None if it is not a readable card."""
    try:
        meta = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    pol = meta.get("policy") if isinstance(meta, dict) else None
    return pol if isinstance(pol, dict) else None


def is_v2_card(card_path: Path) -> bool:
    """A JSON file whose ``"policy"`` names ``CARD_FIELDS``, with its ``.onnx`` beside it."""
    pol = _policy_section(card_path)
    return (
        pol is not None
        and set(CARD_FIELDS) <= set(pol)
        and card_path.with_suffix(".onnx").is_file()
    )


def list_policies() -> dict[str, Path]:
    """Policy names and their v2 cards (``NAME.json``; first folder wins), sorted by name."""
    found: dict[str, Path] = {}
    for d in policy_dirs():
        for p in sorted(d.glob("*.json")):
            if p.stem not in found and is_v2_card(p):
                found[p.stem] = p
    return dict(sorted(found.items()))


def resolve_policy(name_or_path: str | os.PathLike[str]) -> Path:
    """The card of a policy name (see ``list_policies()``) or of a ``.json`` / ``.onnx`` path."""
    text = os.fspath(name_or_path)
    p = Path(text)
    if p.suffix in (".json", ".onnx") or os.sep in text or p.exists():
        card = p.with_suffix(".json")
        if not card.is_file():
            raise config_error("controller", f"no policy card at {card}")
        return card
    shipped = list_policies()
    if text in shipped:
        return shipped[text]
    known = ", ".join(shipped) or "none found"
    raise config_error(
        "controller",
        f"{text!r} is not a shipped policy ({known}) or a policy card / .onnx path",
    )


def _refuse_v1(card_path: Path) -> None:
    """A v1 card (its ``"policy"`` lacks ``env_kwargs`` / ``frame_stack``): ConfigError."""
    pol = _policy_section(card_path)
    if pol is None:
        return  # load_card names what is wrong with it
    missing = [k for k in CARD_FIELDS if k not in pol]
    if missing:
        raise config_error(
            "controller",
            f'policy card {card_path} is a v1 card: its "policy" lacks '
            f"{', '.join(missing)}; {RETRAIN_HINT}",
        )


@dataclass
class PolicyController:
    """A v2 policy card as a controller: ``make_env()`` builds the env it observes (its
    obs mode, action mode, frame stack) and binds the actor to that env's observation space;
    ``ctrl(obs) -> action`` (float32, in [-1, 1]) then maps that env's observation."""

    card: PolicyCard
    entrant: Entrant
    actor: OnnxActor | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.card.name

    @property
    def path(self) -> Path:
        return self.card.card_path

    obs_mode = Forwarded[str]("entrant")
    action_mode = Forwarded[str]("entrant")
    frame_stack = Forwarded[int]("entrant")
    meta = Forwarded[dict[str, Any]]("card")

    @property
    def algo(self) -> str:
        return str(self.meta["policy"].get("algo", "unknown"))

    def env_kwargs(self, **track_kwargs: Any) -> dict[str, Any]:
        """``gymnasium.make`` kwargs: the track's, with the card's observation and action."""
        return self.entrant.env_kwargs(track_kwargs)

    def make_env(self, env_id: str | None = None, **track_kwargs: Any) -> gym.Env[Any, Any]:
        """The env this policy runs on (``FrameStackObservation`` when ``frame_stack`` > 1),
        with the actor bound to its observation space (checked: a ``ModelError`` if the
        actor's inputs do not match)."""
        env: gym.Env[Any, Any] = gym.make(
            env_id or self.card.env_id, **self.env_kwargs(**track_kwargs)
        )
        if self.frame_stack > 1:
            env = gym.wrappers.FrameStackObservation(env, self.frame_stack)
        self.actor = OnnxActor(self.card, env.observation_space)
        return env

    def __call__(self, obs: Any) -> npt.NDArray[np.float32]:
        if self.actor is None:
            raise StateError(f"policy {self.name}: call make_env() before acting")
        return self.actor(obs)


def load_controller(name_or_path: str | os.PathLike[str]) -> PolicyController:
    """A policy by name (see ``list_policies()``) or by card / ONNX path, as a controller.

    A v1 card, a malformed card or a missing actor: ``ConfigError`` naming the problem."""
    card_path = resolve_policy(name_or_path)
    _refuse_v1(card_path)
    card = load_card(card_path)
    return PolicyController(card, card_entrant(card))
