"""RLlib's default PPO actor as a handful of plain torch calls, for ``ArrayEnvRunner``.

At 8 envs a vector step of the native env costs about 650 µs of CPU, and RLlib's module
wrappers (the RLModule, its actor-critic encoder, the MLP encoder and head, each an
``nn.Module`` call with its hooks) and ``torch.distributions`` cost about half as much again
(docs/benchmarks.md, "Ray"). :class:`PlainActor` runs the same arithmetic without them: the
actor's ``nn.Linear`` layers as ``F.linear`` on the module's own parameter tensors, its
activations as their torch functions, RLlib's log-std clipping, then the diagonal Gaussian
drawn as ``torch.distributions.Normal`` draws it (one ``torch.normal``) and the
log-probability in ``Normal.log_prob``'s own expression. Same ops in the same order, so the
same bits (``tests/test_rllib_actor.py``, and against RLlib's runner
``tests/test_rllib_runner.py``).

It is built only for what it reproduces: RLlib's ``DefaultPPOTorchRLModule`` (not a subclass
that changes its forward passes), an MLP actor encoder (shared with the critic or not), an MLP
policy head (``TorchMLPHead``, log-std clipping or not), layers from :data:`_ACTIVATIONS`, and
``TorchDiagGaussian``. For anything else (SAC, custom modules, layer norm, a free log-std)
``PlainActor.of`` returns None and the runner keeps RLlib's module calls.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["PlainActor"]

#: Activation modules and the torch function their ``forward`` is.
_ACTIVATIONS: dict[type[nn.Module], Callable[[torch.Tensor], torch.Tensor]] = {
    nn.Tanh: torch.tanh,
    nn.ReLU: torch.relu,
    nn.Sigmoid: torch.sigmoid,
    nn.SiLU: F.silu,
    nn.ELU: F.elu,
}

#: ``Normal.log_prob``'s constant term, as torch computes it.
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def _layers(mlp: Any) -> list[tuple[torch.Tensor, torch.Tensor | None] | Callable] | None:
    """The layers of an RLlib ``TorchMLP`` (its ``mlp`` ``nn.Sequential``) as (weight, bias)
    pairs and activation functions, or None if one is of another kind."""
    seq = getattr(mlp, "mlp", None)
    if type(seq) is not nn.Sequential:
        return None
    out: list[tuple[torch.Tensor, torch.Tensor | None] | Callable] = []
    for layer in seq:
        if type(layer) is nn.Linear:
            out.append((layer.weight, layer.bias))
        elif type(layer) is nn.Identity:
            continue
        elif type(layer) in _ACTIVATIONS and not getattr(layer, "inplace", False):
            if type(layer) is nn.ELU and layer.alpha != 1.0:
                return None
            out.append(_ACTIVATIONS[type(layer)])
        else:
            return None
    return out


class PlainActor:
    """The policy of a default PPO module: ``dist_inputs(obs)`` is its
    ``_forward_exploration(...)[ACTION_DIST_INPUTS]`` (= ``_forward_inference``'s),
    ``explore(obs)`` their halves and actions drawn as ``TorchDiagGaussian`` draws them, ``logp``
    their log-probabilities. Holds references to the module's parameters, so weights synced
    in place are used at once; build it again after the module is replaced."""

    def __init__(self, layers: list[Any], log_std_bound: torch.Tensor | None) -> None:
        self._layers = layers
        #: ``TorchMLPHead``'s log-std clipping range (RLlib's default for a policy head)
        self._clip = None if log_std_bound is None else (-log_std_bound, log_std_bound)

    @classmethod
    def of(cls, module: Any, dist_cls: Any) -> PlainActor | None:
        """The plain actor of ``module`` with exploration distribution ``dist_cls``, or None
        where it would not reproduce RLlib's calls (module docstring)."""
        from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
            DefaultPPOTorchRLModule,
        )
        from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian
        from ray.rllib.core.models.torch.encoder import TorchMLPEncoder
        from ray.rllib.core.models.torch.heads import TorchMLPHead
        from ray.rllib.core.rl_module.rl_module import RLModule

        kind = type(module)
        if not issubclass(kind, DefaultPPOTorchRLModule) or dist_cls is not TorchDiagGaussian:
            return None
        base = DefaultPPOTorchRLModule
        for name in ("_forward", "_forward_exploration", "_forward_inference"):
            if getattr(kind, name) is not getattr(base, name, getattr(RLModule, name)):
                return None
        encoder, head = getattr(module, "encoder", None), getattr(module, "pi", None)
        config = getattr(encoder, "config", None)
        if config is None or module.is_stateful():
            return None
        # the actor's encoder: shared with the critic (RLlib's default) or its own
        actor = getattr(encoder, "encoder" if config.shared else "actor_encoder", None)
        if type(actor) is not TorchMLPEncoder or type(head) is not TorchMLPHead:
            return None
        enc_layers, head_layers = _layers(actor.net), _layers(head.net)
        if enc_layers is None or head_layers is None:
            return None
        bound = head.log_std_clip_param_const if head.clip_log_std else None
        return cls(enc_layers + head_layers, bound)

    def _means_log_stds(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = obs
        for layer in self._layers:
            x = F.linear(x, *layer) if isinstance(layer, tuple) else layer(x)
        means, log_stds = torch.chunk(x, chunks=2, dim=-1)
        if self._clip is not None:
            log_stds = torch.clamp(log_stds, *self._clip)
        return means, log_stds

    def dist_inputs(self, obs: torch.Tensor) -> torch.Tensor:
        """The action-distribution inputs (means, then log-stds) for a batch of observations."""
        return torch.cat(self._means_log_stds(obs), dim=-1)

    def explore(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The means and log-stds (the halves of the distribution inputs) and actions drawn
        from their diagonal Gaussian, as ``TorchDiagGaussian.from_logits(inputs).sample()``
        draws them (``torch.normal``)."""
        means, log_stds = self._means_log_stds(obs)
        return means, log_stds, torch.normal(means, log_stds.exp())

    @staticmethod
    def logp(inputs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``TorchDiagGaussian.from_logits(inputs).logp(actions)`` for any leading dims, so
        a whole ``sample()`` call's steps take one pass (elementwise: the same bits as step
        by step)."""
        loc, log_std = inputs.chunk(2, dim=-1)
        scale = log_std.exp()
        logp = -((actions - loc) ** 2) / (2 * scale**2) - scale.log() - _LOG_SQRT_2PI
        return logp.sum(-1)
