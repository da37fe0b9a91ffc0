"""The plain actor of RLlib's default PPO module (``distributed.rllib_actor.PlainActor``): it
gives the module's distribution inputs, the actions ``TorchDiagGaussian`` draws from them and
their log-probabilities bit for bit, for the layouts it takes (separate or shared encoder,
log-std clipping, head layers, other activations, several action dims, a whole chunk of steps
in one pass); and it refuses what it would not reproduce (a free log-std, layer norm, SAC, a
subclass with its own forward pass)."""

from __future__ import annotations

import importlib.util
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
    pytest.skip("needs the [ray] extra (ray[rllib])", allow_module_level=True)

import torch  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # RLlib's own deprecation notices at import
    from ray.rllib.algorithms.ppo.ppo_catalog import PPOCatalog
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
        DefaultPPOTorchRLModule,
    )
    from ray.rllib.algorithms.sac.sac_catalog import SACCatalog
    from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import (
        DefaultSACTorchRLModule,
    )
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian

from tactile_gym.distributed.rllib_actor import PlainActor  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

OBS = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)


def _ppo(action_dim: int = 1, cls: type = DefaultPPOTorchRLModule, **model: Any) -> Any:
    torch.manual_seed(0)
    space = gym.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
    config = {"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh", **model}
    return cls(
        observation_space=OBS, action_space=space, inference_only=True,
        model_config=config, catalog_class=PPOCatalog,
    )  # fmt: skip


def _obs(n: int = 8, seed: int = 1) -> torch.Tensor:
    return torch.from_numpy(np.random.default_rng(seed).normal(0, 2, (n, 8)).astype(np.float32))


def _equal(a: torch.Tensor, b: torch.Tensor) -> None:
    np.testing.assert_array_equal(a.numpy(), b.numpy())


LAYOUTS = [
    {"vf_share_layers": False},
    {"vf_share_layers": True},
    {"vf_share_layers": False, "fcnet_activation": "relu", "head_fcnet_hiddens": [32]},
    {"vf_share_layers": False, "fcnet_activation": "silu", "log_std_clip_param": 0.01},
]


@pytest.mark.parametrize("model", LAYOUTS)
@pytest.mark.parametrize("action_dim", [1, 3])
def test_the_plain_actor_gives_the_modules_distribution_actions_and_logp(
    model: dict[str, Any], action_dim: int
) -> None:
    module = _ppo(action_dim, **model)
    actor = PlainActor.of(module, module.get_exploration_action_dist_cls())
    assert actor is not None
    with torch.inference_mode():
        for n in (1, 8, 64):
            obs = _obs(n)
            inputs = module._forward_exploration({Columns.OBS: obs}, t=0)
            inputs = inputs[Columns.ACTION_DIST_INPUTS]
            _equal(actor.dist_inputs(obs), inputs)
            torch.manual_seed(n)
            dist = TorchDiagGaussian.from_logits(inputs)
            actions = dist.sample()
            torch.manual_seed(n)
            means, log_stds, ours = actor.explore(obs)
            _equal(torch.cat((means, log_stds), dim=-1), inputs)
            _equal(ours, actions)
            _equal(PlainActor.logp(inputs, actions), dist.logp(actions))


def test_one_pass_over_a_chunk_of_steps_gives_each_steps_logp() -> None:
    module = _ppo(2)
    actor = PlainActor.of(module, module.get_exploration_action_dist_cls())
    assert actor is not None
    steps = []
    with torch.inference_mode():
        for k in range(40):
            means, log_stds, actions = actor.explore(_obs(8, seed=k))
            inputs = torch.cat((means, log_stds), dim=-1)
            steps.append((inputs, actions, TorchDiagGaussian.from_logits(inputs).logp(actions)))
        chunk = PlainActor.logp(
            torch.stack([s[0] for s in steps]), torch.stack([s[1] for s in steps])
        )
    _equal(chunk, torch.stack([s[2] for s in steps]))


class _OwnForward(DefaultPPOTorchRLModule):
    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        out = super()._forward(batch, **kwargs)
        return {Columns.ACTION_DIST_INPUTS: 2 * out[Columns.ACTION_DIST_INPUTS]}


@pytest.mark.parametrize(
    "module",
    [
        pytest.param(lambda: _ppo(free_log_std=True), id="free log-std"),
        pytest.param(lambda: _ppo(fcnet_use_layernorm=True), id="layer norm"),
        pytest.param(lambda: _ppo(cls=_OwnForward), id="own forward pass"),
        pytest.param(
            lambda: DefaultSACTorchRLModule(
                observation_space=OBS,
                action_space=gym.spaces.Box(-1.0, 1.0, (1,), np.float32),
                inference_only=True,
                model_config={"fcnet_hiddens": [16], "twin_q": True},
                catalog_class=SACCatalog,
            ),  # fmt: skip
            id="SAC",
        ),
    ],
)
def test_what_it_would_not_reproduce_keeps_rllibs_module(module: Any) -> None:
    m = module()
    assert PlainActor.of(m, m.get_exploration_action_dist_cls()) is None


def test_another_distribution_keeps_rllibs_module() -> None:
    module = _ppo()
    assert PlainActor.of(module, object) is None
