"""RLlib's env runner on arrays (``distributed.rllib_runner.ArrayEnvRunner``): it returns the
episodes RLlib's own ``SingleAgentEnvRunner`` returns for the same env, weights and torch seed
(observations, actions, rewards, extra model outputs, completion, ``t_started``) and the same
sampling metrics (PPO's default module through the plain actor, SAC through its own module, and
at 8 envs with the batched observation filter); an episode cut by the end of a ``sample()``
call continues under its id; and
where it cannot reproduce RLlib's runner (here: episode callbacks) it says why and leaves the
sampling to RLlib."""

from __future__ import annotations

import dataclasses
import importlib.util
import warnings
from typing import Any

import numpy as np
import pytest

if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
    pytest.skip("needs the [ray] extra (ray[rllib])", allow_module_level=True)

import torch  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # RLlib's own deprecation notices at import
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
    from ray.rllib.utils.metrics import ENV_STEP_TIMER, RLMODULE_INFERENCE_TIMER

from tactile_gym.distributed.rllib_config import algorithm_config, plan_rllib  # noqa: E402
from tactile_gym.distributed.rllib_runner import ArrayEnvRunner  # noqa: E402

#: RLlib registers its env wrapper anew for every runner, and warns of its own deprecations.
pytestmark = [
    pytest.mark.filterwarnings("ignore:.*Overriding environment:UserWarning"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning"),
]

#: 15 % speed: episodes of about 126 steps, so a few hundred steps per env see several end.
ENV = {"obs_mode": "ft", "action_mode": "residual", "speed_pct": 15.0}


def _config(algo: str = "ppo", num_envs: int = 2, normalize_obs: bool = False) -> Any:
    plan = plan_rllib(
        algo, "tactile_gym/NutTrack-v0", ENV, timesteps=1000, num_env_runners=0,
        num_envs_per_runner=num_envs, seed=0,
    )  # fmt: skip
    return algorithm_config(dataclasses.replace(plan, normalize_obs=normalize_obs))


def _key(e: Any) -> tuple[int, float]:
    return e.t_started, float(e.get_observations(0)[0])


def _assert_same(a: list[Any], b: list[Any]) -> None:
    assert len(a) == len(b)
    for x, y in zip(sorted(a, key=_key), sorted(b, key=_key), strict=True):
        assert (x.t_started, len(x), x.is_terminated, x.is_truncated) == (
            y.t_started,
            len(y),
            y.is_terminated,
            y.is_truncated,
        )
        np.testing.assert_array_equal(x.get_observations(), y.get_observations())
        np.testing.assert_array_equal(x.get_actions(), y.get_actions())
        np.testing.assert_array_equal(x.get_rewards(), y.get_rewards())
        assert set(x.extra_model_outputs) == set(y.extra_model_outputs)
        for k in x.extra_model_outputs:
            np.testing.assert_array_equal(
                x.get_extra_model_outputs(k), y.get_extra_model_outputs(k), err_msg=k
            )


@pytest.mark.parametrize(
    ("algo", "num_envs", "normalize_obs"),
    [("ppo", 2, False), ("sac", 2, False), ("ppo", 8, True)],
)
def test_the_array_runner_returns_rllibs_episodes_and_metrics(
    algo: str, num_envs: int, normalize_obs: bool
) -> None:
    config = _config(algo, num_envs, normalize_obs)
    ours, theirs = ArrayEnvRunner(config=config), SingleAgentEnvRunner(config=config)
    assert ours.uses_array_path, ours._array_refusal
    ours.set_state(theirs.get_state())  # the same module weights and filter
    done = 0
    for call in range(3):
        torch.manual_seed(call)
        a = theirs.sample(num_timesteps=150 * num_envs, explore=True)
        torch.manual_seed(call)
        b = ours.sample(num_timesteps=150 * num_envs, explore=True)
        _assert_same(a, b)
        done += sum(e.is_done for e in b)
        # PPO's default module takes the plain actor (rllib_actor.PlainActor); SAC its own
        assert (ours._actor is not None) == (algo == "ppo")
    assert done >= 4  # episodes ended inside calls, and the runners reset them alike
    m_theirs, m_ours = theirs.get_metrics(), ours.get_metrics()
    for key in ("num_env_steps_sampled", "num_episodes", "episode_return_mean", "episode_len_mean"):
        assert float(m_ours[key]) == pytest.approx(float(m_theirs[key])), key
    for timer in (ENV_STEP_TIMER, RLMODULE_INFERENCE_TIMER):  # sampled, not left out
        assert float(m_ours[timer]) > 0, timer


def test_inference_mode_returns_rllibs_episodes() -> None:
    config = _config()
    ours, theirs = ArrayEnvRunner(config=config), SingleAgentEnvRunner(config=config)
    ours.set_state(theirs.get_state())
    for _ in range(2):
        _assert_same(
            theirs.sample(num_timesteps=200, explore=False),
            ours.sample(num_timesteps=200, explore=False),
        )


def test_a_cut_episode_continues_under_its_id_and_whole_episodes_are_sampled() -> None:
    runner = ArrayEnvRunner(config=_config(num_envs=2))
    first = {e.id_: e for e in runner.sample(num_timesteps=100, explore=True)}
    assert len(first) == 2 and not any(e.is_done for e in first.values())
    second = runner.sample(num_timesteps=100, explore=True)
    assert {e.id_ for e in second} == set(first)
    for e in second:
        assert e.t_started == first[e.id_].t
        np.testing.assert_array_equal(e.get_observations(0), first[e.id_].get_observations(-1))
    whole = runner.sample(num_episodes=2, explore=True)
    assert len(whole) >= 2 and all(e.is_done and e.t_started == 0 for e in whole)
    after = runner.sample(num_timesteps=10, explore=True)  # a fresh start after whole episodes
    assert all(e.t_started == 0 for e in after)
    assert runner.sample(num_timesteps=0, explore=True) == []


def test_random_actions_are_sampled_by_rllibs_path_between_array_calls() -> None:
    runner = ArrayEnvRunner(config=_config(num_envs=2))
    runner.sample(num_timesteps=20, explore=True)
    randomly = runner.sample(num_timesteps=20, random_actions=True)
    assert sum(len(e) for e in randomly) >= 20
    again = runner.sample(num_timesteps=20, explore=True)
    assert sum(len(e) for e in again) >= 20 and all(e.t_started == 0 for e in again)


class _StepCounter(RLlibCallback):
    def on_episode_step(self, **kwargs: Any) -> None:
        pass


def test_episode_callbacks_leave_the_sampling_to_rllibs_runner() -> None:
    config = _config().callbacks(_StepCounter)
    runner = ArrayEnvRunner(config=config)
    assert not runner.uses_array_path
    assert runner._array_refusal == "episode callbacks"
    assert sum(len(e) for e in runner.sample(num_timesteps=20, explore=True)) >= 20
