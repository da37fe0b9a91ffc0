"""What holds the learned `ffpm_ewrc` policies back at the nuts: the estimate's rate and
latency, or its accuracy? A diagnostic study for issue 13, not a leaderboard entrant.

Arms of one recipe (SAC, residual actions, 4 stacked observations, the shipped
`sac-residual-fs4-oracle` card's budget and settings), trained on the suite's train tracks and
scored on its first validation tracks, with the same code:

- `oracle`: the true contact force, fresh every control step (200 Hz);
- `stale-dN` (`--arm stale --delay N`): the same true force, but seen only at the camera's
  rate (every `--period` control steps: 50 Hz) and N control steps late, about the lag of the
  `ffpm_ewrc` estimate behind the true force (`report` measures it on the same tracks: the
  cross-correlation peak of F_z under PID-VA). Everything else in the observation is current.

If `stale` still gets near `oracle`'s nut RMSE, what the `ffpm_ewrc` policies lack is accuracy
(the force model), not the camera's rate; if it falls to the `ffpm_ewrc` policies' level, no
force model on 50 Hz frames closes the gap. Run each arm in its own process (side by side on
two cores), then the report:

    python scripts/information_limit.py train --arm oracle --out runs/info_limit &
    python scripts/information_limit.py train --arm stale --delay 1 --out runs/info_limit &
    wait
    python scripts/information_limit.py train --arm stale --delay 2 --out runs/info_limit
    python scripts/information_limit.py report --out runs/info_limit \
        --md docs/results/information_limit.md
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from tactile_gym.benchmarks.entrants import resolve_entrant
from tactile_gym.benchmarks.runner import run_episode
from tactile_gym.benchmarks.stats import mean_ci, paired_difference
from tactile_gym.benchmarks.suite import Track, load_suite
from tactile_gym.benchmarks.training import _DEFAULTS, SuiteTrackEnv
from tactile_gym.config import deep_merge
from tactile_gym.controllers import TraceRecorder, run_controller
from tactile_gym.fileio import atomic_write_text
from tactile_gym.rl.evaluate import score_trace

#: The shipped residual cards' action scale and training-only safety penalty.
RESIDUAL = {"task": {"safety_penalty": 200.0, "residual_velocity_m_s": 0.1}}
FRAME_STACK = 4
FORCE_ENTRIES = 4  # force x, y, z and the force error (the env's observation table)


class StaleForce(gym.ObservationWrapper[Any, Any, Any]):
    """The observation's force entries as a sensor sampling every ``period`` control steps
    with ``delay`` steps of latency would give them (held between samples); the rest of the
    observation stays current. At the start of an episode the reset's force stands in."""

    def __init__(self, env: gym.Env[Any, Any], period: int, delay: int) -> None:
        super().__init__(env)
        self.period, self.delay = int(period), int(delay)
        self.history: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.history = []
        return super().reset(**kwargs)

    def observation(self, observation: Any) -> Any:
        self.history.append(np.array(observation[:FORCE_ENTRIES]))
        sample = sample_index(len(self.history) - 1, self.period, self.delay)
        out = np.array(observation)
        out[:FORCE_ENTRIES] = self.history[sample]
        return out


def sample_index(now: Any, period: int, delay: int) -> Any:
    """The step whose force a ``StaleForce`` observation at step ``now`` (or an array of
    steps) carries: the latest sample, every ``period`` steps, that is ``delay`` steps old."""
    return np.maximum(0, (np.asarray(now) - delay) // period * period)


def wrap(env: gym.Env[Any, Any], arm: str, period: int, delay: int) -> gym.Env[Any, Any]:
    if arm == "stale":
        env = StaleForce(env, period, delay)
    stacked = gym.wrappers.FrameStackObservation(env, FRAME_STACK)
    return gym.wrappers.FlattenObservation(stacked)


def train(args: argparse.Namespace) -> None:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    # Small MLPs: one thread each (as train-baseline), or two arms side by side fight over cores.
    torch.set_num_threads(1)

    def make() -> gym.Env[Any, Any]:
        inner = SuiteTrackEnv("train", obs_mode="oracle", action_mode="residual", config=RESIDUAL)
        return Monitor(wrap(inner, args.arm, args.period, args.delay))

    venv = VecNormalize(DummyVecEnv([make] * args.n_envs), gamma=0.99)
    venv.seed(args.seed)
    model = SAC("MlpPolicy", venv, seed=args.seed, verbose=0, device="cpu", **_DEFAULTS["sac"])
    bar = tqdm(total=args.timesteps, desc=f"train {args.arm}", unit="step")

    class Progress(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            bar.update(self.num_timesteps - bar.n)
            return True

    t0 = time.perf_counter()
    model.learn(args.timesteps, callback=Progress())
    bar.close()
    train_s = time.perf_counter() - t0
    venv.training = False
    tracks = load_suite().tracks("validation", args.tracks)

    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
        return np.asarray(action[0], dtype=np.float32)

    rows = [
        {"track_id": t.track_id, "band": t.band, **_play(t, act, args)}
        for t in tqdm(tracks, desc=f"validate {args.arm}")
    ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = _arm_name(args.arm, args.delay)
    record = {
        "arm": name,
        "args": _args(args),
        "torch_threads": torch.get_num_threads(),
        "train_s": train_s,
        "episodes": rows,
    }
    atomic_write_text(out / f"{name}.json", json.dumps(record, indent=1))


def _arm_name(arm: str, delay: int) -> str:
    return arm if arm == "oracle" else f"stale-d{delay}"


def _play(track: Track, act: Callable[[np.ndarray], np.ndarray], args: argparse.Namespace) -> Any:
    """One validation episode of a trained arm, scored as the benchmark scores it."""
    kw = dict(track.env_kwargs)
    kw["config"] = deep_merge(kw.get("config") or {}, {"task": {"residual_velocity_m_s": 0.1}})
    env = wrap(
        gym.make(track.env_id, obs_mode="oracle", action_mode="residual", **kw),
        args.arm,
        args.period,
        args.delay,
    )
    obs, info = env.reset(seed=track.episode_seed)
    rec = TraceRecorder()
    rec.record(info, 0.0)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(act(obs))
        rec.record(info, float(reward))
    base: Any = env.unwrapped
    trace = rec.arrays(base.nut_regions())
    trace.update(
        terminated=bool(terminated),
        desired_force_n=float(base.episode_config["task"]["desired_force_n"]),
    )
    env.close()
    s = score_trace(trace)
    return {k: s.get(k) for k in ("rmse_track_n", "rmse_nut_n", "terminated")}


def _lag(true: np.ndarray, seen: np.ndarray, max_lag: int = 12) -> int:
    """Control steps by which ``seen`` lags ``true`` (the cross-correlation peak)."""
    n = len(true)
    corr = [np.corrcoef(true[: n - k], seen[k:])[0, 1] for k in range(max_lag + 1)]
    return int(np.argmax(corr))


def _signals(track: Track, period: int, delays: list[int]) -> dict[str, tuple[int, float]]:
    """On PID-VA's ``ffpm_ewrc`` episode of ``track``: the lag (steps) and F_z MAE (N) behind
    the true F_z of the ``ffpm_ewrc`` estimate and of each stale arm's view of the true F_z."""
    t = run_controller(
        track.env_id, "pid-va", seed=track.episode_seed, obs_mode="ffpm_ewrc", **track.env_kwargs
    )
    true = np.asarray(t["force_true"])[:, 2]
    seen = {"ffpm_ewrc": np.asarray(t["force_estimate"])[:, 2]}
    steps = np.arange(len(true))
    seen.update({f"stale-d{d}": true[sample_index(steps, period, d)] for d in delays})
    return {k: (_lag(true, v), float(np.mean(np.abs(v - true)))) for k, v in seen.items()}


def _signal_lines(tracks: list[Track], period: int, delays: list[int]) -> list[str]:
    per_track = [_signals(t, period, delays) for t in tqdm(tracks, desc="ffpm_ewrc lag")]
    bands = load_suite().bands
    lines = [
        "What each arm's force looks like next to the `ffpm_ewrc` estimate, on PID-VA's "
        "`ffpm_ewrc` episodes of the same tracks: the lag behind the true F_z (the "
        "cross-correlation peak, control steps of 5 ms; median over the band's tracks) and "
        "the F_z MAE (N, mean):",
        "",
        "| force seen | " + " | ".join(f"{b} % lag, MAE" for b in bands) + " |",
        "|---|" + "---:|" * len(bands),
    ]
    for name in per_track[0]:
        cells = []
        for b in bands:
            vals = [s[name] for s, t in zip(per_track, tracks, strict=True) if t.band == b]
            cells.append(
                f"{np.median([v[0] for v in vals]):g}, {np.mean([v[1] for v in vals]):.3f}"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _args(args: argparse.Namespace) -> dict[str, Any]:
    return {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if k != "func"}


def _cell(values: list[float | None]) -> str:
    e = mean_ci(values)
    return "–" if e.n == 0 else f"{e.mean:.3f} [{e.low:.3f}, {e.high:.3f}]"


def _cell_of(e: Any) -> str:
    return "–" if e.n == 0 else f"{e.mean:+.3f} [{e.low:+.3f}, {e.high:+.3f}]"


def report(args: argparse.Namespace) -> None:
    out = Path(args.out)
    files = [out / "oracle.json", *sorted(out.glob("stale-d*.json"))]
    arms = {f.stem: json.loads(f.read_text()) for f in files}
    n = len(arms["oracle"]["episodes"])
    tracks = load_suite().tracks("validation", n)
    pid = resolve_entrant("pid-va", "oracle")
    pid_rows = []
    for t in tqdm(tracks, desc="pid-va"):
        pid_rows.append({"band": t.band, **run_episode(pid, t).scores})
    period = int(arms[files[-1].stem]["args"]["period"])
    delays = [int(arms[f.stem]["args"]["delay"]) for f in files[1:]]
    rows = {"PID-VA on `oracle`": pid_rows, **{f"SAC `{a}`": arms[a]["episodes"] for a in arms}}
    bands = load_suite().bands
    lines = [
        "# What holds the `ffpm_ewrc` policies back at the nuts: rate and latency, or accuracy",
        "",
        f"Made by `python scripts/information_limit.py train --arm ARM [--delay N] --out {out}` "
        "(one arm per process, two side by side on the two cores) and "
        f"`report --out {out} --md {args.md}` "
        f"at {_commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, on "
        f"{_cpu()}, 2 cores, no GPU. Seed {arms['oracle']['args']['seed']}; SAC (the shipped "
        f"`sac-residual-fs4-oracle` recipe: residual actions at 0.1 m/s, "
        f"{FRAME_STACK} stacked observations, 8 envs, "
        f"{arms['oracle']['args']['timesteps']:,} steps, the final model, no checkpoint "
        f"selection) on the suite's train tracks; scored on the first {n} validation tracks "
        "(every band alike). A diagnostic: the `stale` wrapper is no env observation mode, so "
        "neither arm is a leaderboard entrant. Train wall time and torch threads: "
        + ", ".join(f"{a} {arms[a]['train_s'] / 60:.0f} min, {_threads(arms[a])}" for a in arms)
        + ".",
        "",
        f"`stale-dN` sees the true force only every {period} control steps (the camera's "
        "50 Hz) and N steps late.",
        "",
        *_signal_lines(tracks, period, delays),
        "",
        "Mean over the band's tracks with its 95 % bootstrap CI; RMSE over the track counts an "
        "early stop as lost contact; the nut column covers the tracks with nuts.",
        "",
        "Δ: the paired difference against SAC `oracle` on the same tracks.",
        "",
        "| arm | band (%) | tracks | RMSE track (N) | RMSE nuts (N) | Δ nuts (N) | stopped |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    ref = rows["SAC `oracle`"]
    for name, eps in rows.items():
        for band in bands:
            pick = [i for i, t in enumerate(tracks) if t.band == band]
            cell = [eps[i] for i in pick]
            nuts = [e["rmse_nut_n"] for e in cell]
            delta = paired_difference(nuts, [ref[i]["rmse_nut_n"] for i in pick])
            d = "(reference)" if eps is ref else _cell_of(delta)
            lines.append(
                f"| {name} | {band} | {len(cell)} | {_cell([e['rmse_track_n'] for e in cell])} "
                f"| {_cell(nuts)} | {d} | {sum(bool(e['terminated']) for e in cell)} |"
            )
    atomic_write_text(args.md, "\n".join(lines) + "\n")
    print(f"wrote {args.md}")


def _threads(arm: dict[str, Any]) -> str:
    """An arm's torch threads; records made before the one-thread line ran torch's default,
    which is the core count (2 here): the same algorithm, only slower beside another arm."""
    n = arm.get("torch_threads")
    return f"{n} thread" + ("s" if n != 1 else "") if n else "torch's default threads (2)"


def _commit() -> str:
    return subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
    ).stdout.strip()


def _cpu() -> str:
    info: dict[str, str] = {}
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        key, _, value = line.partition(":")
        info.setdefault(key.strip(), value.strip())
    if "model name" not in info:
        return platform.processor()
    return f"{info['model name']} (family {info.get('cpu family')} model {info.get('model')})"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train and validate one arm")
    t.add_argument("--arm", choices=["oracle", "stale"], required=True)
    t.add_argument("--out", type=Path, required=True, help="folder of the arms' JSON")
    t.add_argument("--timesteps", type=int, default=300_000, help="env steps (300k)")
    t.add_argument("--n-envs", type=int, default=8)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--period", type=int, default=4, help="control steps per force sample (4)")
    t.add_argument("--delay", type=int, default=2, help="control steps of latency (2)")
    t.add_argument("--tracks", type=int, default=48, help="validation tracks (48)")
    t.set_defaults(func=train)
    r = sub.add_parser("report", help="PID-VA on the same tracks, the lag, the table")
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--md", type=Path, required=True)
    r.set_defaults(func=report)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
