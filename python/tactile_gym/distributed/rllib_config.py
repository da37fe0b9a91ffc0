"""An RLlib algorithm config from the project's hyperparameter files: the same
``hyperparams/<algo>.yml`` entry SB3 training reads (rl-zoo names), translated to RLlib's new
API stack, so that an RLlib run and an SB3 run of the same entry are comparable."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tactile_gym.errors import config_error
from tactile_gym.rl.hyperparams import rl_zoo_entry

__all__ = ["RLLIB_ALGOS", "RllibPlan", "algorithm_config", "plan_rllib"]

RLLIB_ALGOS = ("ppo", "sac")

#: rl-zoo key -> RLlib ``.training()`` argument, per algorithm.
_PPO_KEYS = {
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "learning_rate": "lr",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
    "batch_size": "minibatch_size",
    "n_epochs": "num_epochs",
}
_SAC_KEYS = {
    "gamma": "gamma",
    "learning_rate": "actor_lr",
    "tau": "tau",
    "batch_size": "train_batch_size_per_learner",
    "learning_starts": "num_steps_sampled_before_learning_starts",
}


@dataclass(frozen=True)
class RllibPlan:
    """What an RLlib run trains: the env runners' env config, the algorithm's training
    arguments and network, and the budget."""

    algo: str
    env_name: str
    env_config: dict[str, Any]
    training: dict[str, Any]
    hidden: list[int]
    timesteps: int
    num_env_runners: int
    num_envs_per_runner: int
    seed: int
    hyperparams: dict[str, Any] = field(default_factory=dict)
    #: The entry's ``normalize: {norm_obs: True}``: RLlib's ``MeanStdFilter``, updated once per
    #: vector step (``rllib_filter.BatchedMeanStdFilter``), on the observation (its statistics
    #: are folded into the exported actor; rewards are not scaled).
    normalize_obs: bool = False
    #: PPO: SB3's ``log_std_init`` (the log-std's start value), from the entry's
    #: ``policy_kwargs``; set on a fresh run's module after it is built.
    log_std_init: float | None = None


def _rate(value: Any, total: int | None = None) -> float | list[list[float]]:
    """rl-zoo's ``lin_3e-4`` decays linearly from 3e-4 to 0 over the run, as SB3 does: with
    ``total`` env steps, RLlib's piecewise schedule ``[[0, 3e-4], [total, 0]]``; without (where
    the setting takes no schedule), its start value."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return start if total is None else [[0, start], [int(total), 0.0]]
    return float(value)


def _normalize_obs(entry: Mapping[str, Any]) -> bool:
    from tactile_gym.rl.hyperparams import _normalize_kwargs

    norm = _normalize_kwargs(entry.get("normalize", False), float(entry.get("gamma", 0.99)))
    return bool(norm and norm.get("norm_obs", True))


def _log_std_init(algo: str, policy_kwargs: Mapping[str, Any]) -> float | None:
    value = policy_kwargs.get("log_std_init")
    return float(value) if algo == "ppo" and value is not None else None


def _module_layout(algo: str) -> dict[str, Any]:
    """PPO's module with separate policy and value networks, as SB3's ``MlpPolicy`` has them
    (RLlib's default shares the hidden layers). The log-std stays an output of the policy head:
    RLlib's free log-std head does not export to ONNX with a dynamic batch."""
    return {"vf_share_layers": False} if algo == "ppo" else {}


def _hidden(policy_kwargs: Mapping[str, Any]) -> list[int]:
    arch = policy_kwargs.get("net_arch", [64, 64])
    if isinstance(arch, Mapping):
        arch = arch.get("pi", [64, 64])
    return [int(n) for n in arch]


def _training(algo: str, entry: Mapping[str, Any], batch: int, total: int) -> dict[str, Any]:
    keys = _PPO_KEYS if algo == "ppo" else _SAC_KEYS
    out: dict[str, Any] = {}
    for zoo, rllib in keys.items():
        if zoo in entry:
            value = entry[zoo]
            if zoo == "learning_rate":
                value = _rate(value, total if algo == "ppo" else None)
            out[rllib] = value
    if algo == "ppo":
        out["train_batch_size_per_learner"] = batch
        out["minibatch_size"] = min(int(out.get("minibatch_size", 128)), batch)
    else:
        out["critic_lr"] = out.get("actor_lr", 3e-4)
        out["replay_buffer_config"] = {
            "type": "PrioritizedEpisodeReplayBuffer",
            "capacity": int(entry.get("buffer_size", 100_000)),
        }
    return out


def plan_rllib(
    algo: str,
    env_id: str,
    env_kwargs: Mapping[str, Any],
    *,
    hyperparams: Any = None,
    timesteps: int | None,
    num_env_runners: int,
    num_envs_per_runner: int,
    seed: int,
) -> RllibPlan:
    """The run of ``algo`` on ``env_id``: ``env_kwargs`` (obs/action mode, config) over the
    hyperparameter entry's; the PPO batch is one ``n_steps`` rollout of every env, as SB3's."""
    if algo not in RLLIB_ALGOS:
        raise config_error("algo", f"{algo!r}: --engine rllib trains {list(RLLIB_ALGOS)}")
    if num_env_runners < 0 or num_envs_per_runner < 1:
        raise config_error(
            "num_env_runners", "need --num-env-runners >= 0 and --num-envs-per-runner >= 1"
        )
    entry = rl_zoo_entry(algo, env_id, hyperparams)
    envs = max(1, num_env_runners) * num_envs_per_runner
    batch = int(entry.get("n_steps", 512)) * envs
    env_config = {**entry["env_kwargs"], **dict(env_kwargs), "env_id": env_id}
    env_config.setdefault("threads", 1)
    total = timesteps if timesteps is not None else int(float(entry.get("n_timesteps", 1e5)))
    return RllibPlan(
        algo,
        "tactile_gym-rllib-" + env_id.split("/")[-1],
        env_config,
        _training(algo, entry, batch, int(total)),
        _hidden(entry.get("policy_kwargs") or {}),
        int(total),
        num_env_runners,
        num_envs_per_runner,
        seed,
        dict(entry),
        _normalize_obs(entry),
        _log_std_init(algo, entry.get("policy_kwargs") or {}),
    )


def _mean_std_filter(env: Any, spaces: Any, device: Any) -> Any:
    """The env runners' observation filter (a module-level function: it is pickled): RLlib's
    ``MeanStdFilter`` with its statistics updated once per vector step."""
    from tactile_gym.distributed.rllib_filter import BatchedMeanStdFilter

    return BatchedMeanStdFilter()


class _NoNewStackNotice(logging.Filter):
    """Drops RLlib's "You are running X on the new API stack!" notice: this project asks for
    that stack, and the notice would break the command's one-line error output."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "on the new API stack" not in record.getMessage()


def _quiet_new_stack_notice() -> None:
    for name in ("ray.rllib.algorithms.algorithm_config", "ray.rllib.algorithms.sac.sac"):
        log = logging.getLogger(name)
        if not any(isinstance(f, _NoNewStackNotice) for f in log.filters):
            log.addFilter(_NoNewStackNotice())


def algorithm_config(plan: RllibPlan) -> Any:
    """The RLlib ``AlgorithmConfig`` of ``plan`` (new API stack): ``num_env_runners`` runners
    of one CPU, each stepping one native vector env of ``num_envs_per_runner`` envs
    (``gym_env_vectorize_mode="vector_entry_point"``) and sampling it on whole arrays
    (``rllib_runner.ArrayEnvRunner``: the episodes RLlib's own runner makes, without its
    per-env loops); learning in the driver."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.algorithms.sac import SACConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    from tactile_gym.distributed.rllib_env import register
    from tactile_gym.distributed.rllib_runner import ArrayEnvRunner

    config: Any = PPOConfig() if plan.algo == "ppo" else SACConfig()
    register(plan.env_name)
    _quiet_new_stack_notice()
    fragment = int(plan.hyperparams.get("n_steps", 64)) if plan.algo == "ppo" else 1
    runners: dict[str, Any] = {}
    if plan.normalize_obs:
        runners["env_to_module_connector"] = _mean_std_filter
    activation = "tanh" if plan.algo == "ppo" else "relu"
    # normalize_actions=False: the envs' action space is Box(-1, 1), where RLlib's unsquash is
    # a clip, and the env clips every action to [-1, 1] itself (episode.rs); RLlib did it one
    # action at a time in Python, a tenth of a runner's time at 8 envs.
    return (
        config.environment(env=plan.env_name, env_config=plan.env_config, normalize_actions=False)
        .env_runners(
            num_env_runners=plan.num_env_runners,
            num_envs_per_env_runner=plan.num_envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=fragment,
            num_cpus_per_env_runner=1,
            env_runner_cls=ArrayEnvRunner,
            **runners,
        )
        .training(**plan.training)
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=plan.hidden, fcnet_activation=activation, **_module_layout(plan.algo)
            )
        )
        .learners(num_learners=0)
        .debugging(seed=plan.seed)
    )
