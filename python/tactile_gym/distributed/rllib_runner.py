"""An RLlib env runner that keeps a vector step's data as arrays.

RLlib's ``SingleAgentEnvRunner`` turns every vector step into per-env Python work: it unbatches
the module's outputs, adds each env's step to its episode object, runs the per-episode
callbacks and the env-to-module connectors, which read the newest observation back out of
every episode. On the native vector env that bookkeeping costs more than the envs' physics
(docs/benchmarks.md, "Ray"). :class:`ArrayEnvRunner` does the same sampling on whole
``[num_envs, ...]`` arrays: the observation filter (``BatchedMeanStdFilter``) on the batch, one
forward pass, actions and log-probabilities drawn from the batched action distribution as
RLlib's ``GetActions`` connector draws them, one ``env.step``. It records every step in
arrays and builds the ``SingleAgentEpisode`` chunks once, at the end of ``sample()``, with the
ids, ``t_started``, rewards, actions, extra model outputs and completion flags RLlib's runner
gives them, so the learner, the metrics and the replay buffers read them unchanged.

For RLlib's default PPO module the forward pass and the draw are ``rllib_actor.PlainActor``'s
plain torch calls (the same bits without the module wrappers), and the log-probabilities of a
call's steps are computed in one pass at its end. RLlib's step timers are fed every
``TIMER_EVERY``-th step and its counter of env steps once per call: at 8 envs each of these
costs a few percent of the env's own time.

It takes this path only where it does what RLlib's runner does: one agent, Box spaces, a
stateless module, the default connector pipelines (optionally with the batched filter), no
action normalisation or clipping in RLlib, no episode callbacks, gymnasium's next-step
autoreset. Anything else (and ``random_actions``) is sampled by RLlib's own runner. The
episodes' ``infos`` are empty dicts: nothing in PPO or SAC reads them.
"""

from __future__ import annotations

import contextlib
import logging
import time
import uuid
from typing import Any

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.connectors.env_to_module import (
    AddObservationsFromEpisodesToBatch,
    AddStatesFromEpisodesToBatch,
    AddTimeDimToBatchAndZeroPad,
    BatchIndividualItems,
    NumpyToTensor,
)
from ray.rllib.core.columns import Columns
from ray.rllib.env.env_runner import ENV_STEP_FAILURE
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.metrics import ENV_STEP_TIMER, RLMODULE_INFERENCE_TIMER, WEIGHTS_SEQ_NO

from tactile_gym.distributed.rllib_actor import PlainActor
from tactile_gym.distributed.rllib_filter import BatchedMeanStdFilter

__all__ = ["ArrayEnvRunner", "array_path_refusal"]

logger = logging.getLogger(__name__)

#: Env-to-module connectors the array path reproduces: RLlib's defaults for a stateless,
#: single-agent module (they batch the newest observations into a tensor) and the batched
#: observation filter.
_DEFAULT_ENV_TO_MODULE = (
    AddObservationsFromEpisodesToBatch,
    AddTimeDimToBatchAndZeroPad,
    AddStatesFromEpisodesToBatch,
    BatchIndividualItems,
    NumpyToTensor,
)

#: RLlib's step timers (an EMA of step durations) are fed every this many vector steps: one
#: timing costs about 28 µs, as much as 4 % of an 8-env step, and a sampled EMA estimates
#: the same mean duration.
TIMER_EVERY = 16

#: A plain actor's two halves of the action-distribution inputs, kept apart step by step and
#: joined once per ``sample()`` (``_Chunk.stacked``): one torch call fewer per step.
_MEANS, _LOG_STDS = "_plain_means", "_plain_log_stds"

_CALLBACK_HOOKS = (
    "on_episode_created",
    "on_episode_start",
    "on_episode_step",
    "on_episode_end",
)


def _has_episode_callbacks(config: Any) -> bool:
    classes = config.callbacks_class
    classes = classes if isinstance(classes, list | tuple) else [classes]
    for cls in classes:
        if not isinstance(cls, type) or not issubclass(cls, RLlibCallback):
            return True
        if any(getattr(cls, hook) is not getattr(RLlibCallback, hook) for hook in _CALLBACK_HOOKS):
            return True
    return any(getattr(config, f"callbacks_{hook}", None) for hook in _CALLBACK_HOOKS)


def _new_id() -> str:
    """A new episode id, made as RLlib makes them."""
    return uuid.uuid4().hex


def _connectors(runner: Any) -> list[Any]:
    return list(getattr(runner._env_to_module, "connectors", []))


def array_path_refusal(runner: Any) -> str | None:
    """Why ``runner`` (a built env runner) cannot sample on arrays, or None if it can."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    config = runner.config
    env = runner.env
    if env is None or runner.module is None:
        return "no env or no module"
    if config.is_multi_agent:
        return "multi-agent"
    if not isinstance(env.single_observation_space, gym.spaces.Box) or not isinstance(
        env.single_action_space, gym.spaces.Box
    ):
        return "observation and action spaces must be Box"
    base = getattr(env, "env", env)
    if getattr(base, "metadata", {}).get("autoreset_mode") != AutoresetMode.NEXT_STEP:
        return "the vector env must autoreset on the next step"
    if runner.module.is_stateful():
        return "a stateful (recurrent) module"
    if config.normalize_actions or config.clip_actions:
        return "RLlib's action normalisation or clipping"
    if config._module_to_env_connector is not None:
        return "a custom module-to-env connector"
    if not (
        config.add_default_connectors_to_env_to_module_pipeline
        and config.add_default_connectors_to_module_to_env_pipeline
    ):
        return "non-default connector pipelines"
    for connector in _connectors(runner):
        if not isinstance(connector, (BatchedMeanStdFilter, *_DEFAULT_ENV_TO_MODULE)):
            return f"env-to-module connector {type(connector).__name__}"
        if isinstance(connector, BatchedMeanStdFilter) and connector.single_agent_filter() is None:
            return "the observation filter takes RLlib's per-observation path"
    if _has_episode_callbacks(config):
        return "episode callbacks"
    return None


class _Chunk:
    """One ``sample()`` call's steps as ``[steps, num_envs, ...]`` arrays. Row k of every
    array is vector step k; ``obs[k]`` is what the action of row k saw, ``obs[k + 1]`` what
    came back. ``reset[k, i]``: env i's row k was its autoreset (a new episode's first
    observation, no step)."""

    def __init__(self, obs0: np.ndarray, t0: float, *, plain: bool = False) -> None:
        #: the steps come from a ``PlainActor`` exploring: the extras hold the distribution
        #: inputs' halves, and ``stacked`` joins them and computes the log-probabilities
        #: (``PlainActor.logp``), once for all steps
        self.plain = plain
        self.obs = [obs0]
        self.times = [t0]
        self.actions: list[np.ndarray] = []
        self.rewards: list[np.ndarray] = []
        self.terminated: list[np.ndarray] = []
        self.truncated: list[np.ndarray] = []
        self.reset: list[np.ndarray] = []
        self.extras: dict[str, list[np.ndarray]] = {}

    def add(self, obs: Any, action: Any, reward: Any, term: Any, trunc: Any, reset: Any) -> None:
        self.obs.append(obs)
        self.times.append(time.perf_counter())
        self.actions.append(action)
        self.rewards.append(reward)
        self.terminated.append(term)
        self.truncated.append(trunc)
        self.reset.append(reset)

    def stacked(self) -> dict[str, np.ndarray]:
        out = {
            "obs": np.stack(self.obs),
            "times": np.asarray(self.times),
            "actions": np.stack(self.actions),
            "rewards": np.stack(self.rewards).astype(np.float64),
            "terminated": np.stack(self.terminated).astype(bool),
            "truncated": np.stack(self.truncated).astype(bool),
            "reset": np.stack(self.reset),
        }
        for key, rows in self.extras.items():
            out["extra:" + key] = np.stack(rows)
        if self.plain:
            import torch

            halves = out.pop("extra:" + _MEANS), out.pop("extra:" + _LOG_STDS)
            out["extra:" + Columns.ACTION_DIST_INPUTS] = np.concatenate(halves, axis=-1)
            inputs = torch.from_numpy(out["extra:" + Columns.ACTION_DIST_INPUTS])
            logp = PlainActor.logp(inputs, torch.from_numpy(out["actions"]))
            out["extra:" + Columns.ACTION_LOGP] = logp.numpy()
        return out


class ArrayEnvRunner(SingleAgentEnvRunner):
    """``SingleAgentEnvRunner`` sampling on ``[num_envs, ...]`` arrays (module docstring).
    Set by ``config.env_runners(env_runner_cls=ArrayEnvRunner)``."""

    def __init__(self, *, config: Any, **kwargs: Any) -> None:
        super().__init__(config=config, **kwargs)
        self._array_refusal = array_path_refusal(self)
        self._filter = next(
            (c for c in _connectors(self) if isinstance(c, BatchedMeanStdFilter)),
            None,
        )
        self._array_state: dict[str, Any] | None = None
        self._actor: PlainActor | None = None

    @property
    def uses_array_path(self) -> bool:
        """Whether this runner samples on arrays (else RLlib's own ``_sample`` runs)."""
        return self._array_refusal is None

    @property
    def _spaces(self) -> tuple[Any, Any]:
        """One env's observation and action spaces."""
        env: Any = self.env
        return env.single_observation_space, env.single_action_space

    def make_env(self) -> None:
        super().make_env()
        self._array_state = None

    def _sample(
        self,
        *,
        num_timesteps: int | None = None,
        num_episodes: int | None = None,
        explore: bool,
        random_actions: bool = False,
        force_reset: bool = False,
    ) -> list[SingleAgentEpisode]:
        if not self.uses_array_path or random_actions:
            if self._array_state is not None:
                # RLlib's path keeps its own episodes: start them from fresh resets (unseeded,
                # as RLlib's runner resets after an env failure)
                self._array_state = None
                self._reset_envs_and_episodes(explore)
            return super()._sample(
                num_timesteps=num_timesteps,
                num_episodes=num_episodes,
                explore=explore,
                random_actions=random_actions,
                force_reset=force_reset,
            )
        if force_reset or num_episodes is not None or self._array_state is None:
            self._array_reset()
        state = self._array_state
        assert state is not None
        chunk = _Chunk(state["obs"], state["time"])
        fresh = state["fresh"]
        # Once per call instead of every step: RLlib's ``forward_exploration`` puts the torch
        # module in eval mode and back (a walk over all its submodules, twice a step), and
        # torch checks the action distribution's arguments at every construction (the env
        # refuses a NaN action itself).
        import torch

        module: Any = self.module
        self._actor = PlainActor.of(module, module.get_exploration_action_dist_cls())
        training, validate = module.training, torch.distributions.Distribution._validate_args
        module.eval()
        torch.distributions.Distribution.set_default_validate_args(False)
        try:  # one inference-mode block for the call (entering it costs as much as a layer)
            with torch.inference_mode():
                chunk, fresh, ts, eps = self._run(
                    chunk, fresh, num_timesteps, num_episodes, explore
                )
        finally:
            torch.distributions.Distribution.set_default_validate_args(validate)
            if training:
                module.train()
        done_eps, ongoing = self._episodes(chunk, fresh, keep_ongoing=num_timesteps is not None)
        self._done_episodes_for_metrics.extend(done_eps)
        self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=ts)
        self._increase_sampled_metrics(ts, len(done_eps))
        if num_episodes is not None:
            self._array_state = None
            self._needs_initial_reset = True
        return done_eps + ongoing

    # -- helpers --------------------------------------------------------------------------------

    def _run(
        self,
        chunk: _Chunk,
        fresh: np.ndarray,
        num_timesteps: int | None,
        num_episodes: int | None,
        explore: bool,
    ) -> tuple[_Chunk, np.ndarray, int, int]:
        """Steps the envs until ``num_timesteps`` steps or ``num_episodes`` episodes are done;
        the chunk, which envs are between episodes, and the counts."""
        ts = eps = k = 0
        plain = chunk.plain = self._actor is not None and explore
        try:
            while (
                (ts < num_timesteps) if num_timesteps is not None else (eps < (num_episodes or 0))
            ):
                obs = chunk.obs[-1]
                timed = k % TIMER_EVERY == 0
                actions, extras = self._act(obs, explore, ts, timed=timed)
                results = self._step(actions, timed=timed)
                if results is ENV_STEP_FAILURE:  # the env was rebuilt: start over, as RLlib does
                    self._array_reset()
                    state = self._array_state
                    assert state is not None
                    chunk = _Chunk(state["obs"], state["time"], plain=plain)
                    fresh, ts = state["fresh"], 0
                    continue
                k += 1
                new_obs, rewards, terminated, truncated, _ = results
                done = np.logical_or(terminated, truncated)
                done &= ~fresh
                chunk.add(self._normalised(new_obs), actions, rewards, terminated, truncated, fresh)
                for key, value in extras.items():
                    chunk.extras.setdefault(key, []).append(value)
                ts += len(fresh) - int(np.count_nonzero(fresh))
                eps += int(np.count_nonzero(done))
                fresh = done
        finally:  # RLlib's Prometheus counter of env.step calls, once per call, not per step
            if k:
                self._log_env_steps(metric=self._metrics_num_try_env_step, num_steps=k)
        return chunk, fresh, ts, eps

    def _normalised(self, obs: Any) -> np.ndarray:
        dtype = self._spaces[0].dtype
        obs = np.asarray(obs)
        if self._filter is not None:
            obs = self._filter.normalise_batch(obs)
        return np.asarray(obs, dtype=dtype)

    def _timer(self, key: str, timed: bool) -> Any:
        """RLlib's timer ``key`` around a block, or nothing (``TIMER_EVERY``)."""
        return self.metrics.log_time(key) if timed else contextlib.nullcontext()

    def _step(self, actions: np.ndarray, *, timed: bool = True) -> Any:
        """RLlib's ``_try_env_step`` on the vector env inside RLlib's ``DictInfoToList``
        wrapper, which would turn the info dict into one dict per env for nothing (its
        counter of steps is fed by ``_run``)."""
        base: Any = getattr(self.env, "env", self.env)
        try:
            with self._timer(ENV_STEP_TIMER, timed):
                results = base.step(actions)
        except Exception:
            if not self.config.restart_failed_sub_environments:
                raise
            logger.exception("env step failed: the env is rebuilt and reset")
            self.make_env()
            return ENV_STEP_FAILURE
        return results

    def _array_reset(self) -> None:
        self._ongoing_episodes_for_metrics.clear()
        obs, _ = self._try_env_reset(seed=self._seed if self._needs_initial_reset else None)
        self._needs_initial_reset = False
        n = self.num_envs
        self._array_state = {
            "obs": self._normalised(obs),
            "time": time.perf_counter(),
            "fresh": np.zeros(n, bool),
            "ids": [_new_id() for _ in range(n)],
            "t": np.zeros(n, np.int64),
        }

    def _act(
        self, obs: np.ndarray, explore: bool, ts: int, *, timed: bool = True
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """The module's actions on the batch and the extra outputs RLlib's ``GetActions``
        connector keeps (action-distribution inputs and log-probabilities, as numpy; with a
        plain actor exploring, the distribution inputs' halves, joined with the
        log-probabilities in ``_Chunk.stacked``)."""
        import torch

        obs_t = torch.from_numpy(obs).to(self._device)
        actor = self._actor
        if actor is not None and explore:
            with torch.inference_mode(), self._timer(RLMODULE_INFERENCE_TIMER, timed):
                means, log_stds, actions = actor.explore(obs_t)
            return actions.cpu().numpy(), {
                _MEANS: means.cpu().numpy(),
                _LOG_STDS: log_stds.cpu().numpy(),
            }
        batch = {Columns.OBS: obs_t}
        module: Any = self.module
        with torch.inference_mode(), self._timer(RLMODULE_INFERENCE_TIMER, timed):
            dist_cls = (
                module.get_exploration_action_dist_cls()
                if explore
                else module.get_inference_action_dist_cls()
            )
            if actor is not None:
                out = {Columns.ACTION_DIST_INPUTS: actor.dist_inputs(obs_t)}
            elif explore:
                runners = self.config.num_env_runners or 1
                t = (self.num_env_steps_sampled_lifetime // runners + ts) * runners
                out = module._forward_exploration(batch, t=t)
            else:
                out = module._forward_inference(batch)
            out = dict(out)
            if Columns.ACTIONS not in out:
                dist = dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
                if not explore:
                    dist = dist.to_deterministic()
                actions = dist.sample()
                out[Columns.ACTIONS] = actions
                if Columns.ACTION_LOGP not in out:
                    out[Columns.ACTION_LOGP] = dist.logp(actions)
        arrays = {
            k: v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)
            for k, v in out.items()
        }
        actions_np = arrays.pop(Columns.ACTIONS)
        arrays.pop(Columns.ACTIONS_FOR_ENV, None)
        return actions_np, arrays

    def _episodes(
        self, chunk: _Chunk, fresh: np.ndarray, *, keep_ongoing: bool
    ) -> tuple[list[SingleAgentEpisode], list[SingleAgentEpisode]]:
        """The chunk's episodes: each env's finished ones and (``keep_ongoing``) the part of
        its running one, continued by the next call under the same id."""
        state = self._array_state
        assert state is not None
        if not chunk.actions:  # no step asked for
            return [], []
        data = chunk.stacked()
        rows = data["actions"].shape[0]
        done_rows = (data["terminated"] | data["truncated"]) & ~data["reset"]
        done_eps: list[SingleAgentEpisode] = []
        ongoing: list[SingleAgentEpisode] = []
        extras = [k for k in data if k.startswith("extra:")]
        seq = np.full(rows, self._weights_seq_no)
        for i in range(self.num_envs):
            # the running episode's first observation: obs row `start` (None: env i is between
            # episodes, its next row is a reset)
            start: int | None = None if state["fresh"][i] else 0
            ep_id, t0 = state["ids"][i], int(state["t"][i])
            events = np.flatnonzero(done_rows[:, i] | data["reset"][:, i])
            for k in events:
                if data["reset"][k, i]:
                    start, ep_id, t0 = int(k) + 1, _new_id(), 0
                    continue
                assert start is not None
                done_eps.append(self._episode(data, extras, seq, i, start, int(k), ep_id, t0))
                start = None
            last = rows - 1
            if start is None:
                state["ids"][i], state["t"][i] = _new_id(), 0
                continue
            steps = last - start + 1
            if keep_ongoing and steps > 0:
                episode = self._episode(data, extras, seq, i, start, last, ep_id, t0)
                self._ongoing_episodes_for_metrics[ep_id].append(episode)
                ongoing.append(episode)
            state["ids"][i], state["t"][i] = ep_id, t0 + steps
        state["obs"], state["time"], state["fresh"] = data["obs"][-1], data["times"][-1], fresh
        return done_eps, ongoing

    def _episode(
        self,
        data: dict[str, np.ndarray],
        extras: list[str],
        seq: np.ndarray,
        i: int,
        start: int,
        end: int,
        ep_id: str,
        t0: int,
    ) -> SingleAgentEpisode:
        """Env ``i``'s episode (chunk) from observation row ``start`` through step row ``end``.
        With ``episodes_to_numpy`` (RLlib's default) its buffers are handed numpy arrays, as
        ``to_numpy`` would stack them; otherwise lists, as RLlib's runner keeps them."""
        steps = slice(start, end + 1)
        if self.episodes_to_numpy:
            rows: Any = np.ascontiguousarray
        else:
            rows = list
        outputs = {k[len("extra:") :]: rows(data[k][steps, i]) for k in extras}
        outputs[WEIGHTS_SEQ_NO] = rows(seq[steps])
        episode = SingleAgentEpisode(
            ep_id,
            observations=rows(data["obs"][start : end + 2, i]),
            observation_space=self._spaces[0],
            infos=[{} for _ in range(end + 2 - start)],
            actions=rows(data["actions"][steps, i]),
            action_space=self._spaces[1],
            rewards=rows(data["rewards"][steps, i]),
            terminated=bool(data["terminated"][end, i]),
            truncated=bool(data["truncated"][end, i]),
            extra_model_outputs=outputs,
            t_started=t0,
            len_lookback_buffer=0,
        )
        timed: Any = episode  # RLlib's step clock, which its own runner sets step by step
        timed._start_time = float(data["times"][start])
        timed._last_step_time = float(data["times"][end + 1])
        episode.validate()
        return episode.to_numpy() if self.episodes_to_numpy else episode
