"""The v2 policy card ``train-policy`` writes beside its ONNX actor (the format read by
``tactile_gym.benchmarks.entrants.load_card``; docs/benchmark.md "Policy cards")."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactile_gym.benchmarks.entrants import ACTION_CONFIG_KEYS
from tactile_gym.fileio import atomic_write_text

__all__ = ["CardSpec", "action_config", "write_card"]


@dataclass(frozen=True)
class CardSpec:
    """How a trained policy observes and acts: what its card's ``"policy"`` section holds."""

    name: str
    algo: str
    env_id: str
    obs_mode: str
    action_mode: str
    frame_stack: int = 1
    #: ``config.task`` entries of the action's scale (``ACTION_CONFIG_KEYS``).
    action_config: Mapping[str, float] = field(default_factory=dict)

    def policy_section(self) -> dict[str, Any]:
        kwargs: dict[str, Any] = {"obs_mode": self.obs_mode, "action_mode": self.action_mode}
        if self.action_config:
            kwargs["config"] = {"task": dict(self.action_config)}
        stacked = f", stacked over {self.frame_stack} steps" if self.frame_stack > 1 else ""
        return {
            "env_id": self.env_id,
            "env_kwargs": kwargs,
            "frame_stack": self.frame_stack,
            "algo": self.algo,
            "observation": "the env's Gymnasium observation only" + stacked,
        }

    def card(self, training: Mapping[str, Any]) -> dict[str, Any]:
        """The whole card: format, name, ``"policy"`` and the ``"training"`` record."""
        return {
            "format_version": 2,
            "kind": "tactile_gym.policy",
            "name": self.name,
            "policy": self.policy_section(),
            "training": dict(training),
        }


def action_config(env_config: Mapping[str, Any] | None) -> dict[str, float]:
    """The action-scale entries of a config (its ``task`` section), which a card carries."""
    task = (env_config or {}).get("task") or {}
    return {k: float(task[k]) for k in ACTION_CONFIG_KEYS if k in task}


def write_card(spec: CardSpec, training: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """Writes the card to ``path`` (atomically); returns it."""
    import json

    body = spec.card(training)
    atomic_write_text(path, json.dumps(body, indent=2, default=str) + "\n")
    return body
