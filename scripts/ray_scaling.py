"""RLlib on the native vector env, measured in one run: RLlib's sampling env steps/s with 1 and
2 env runners x 8 and 64 envs per runner, per observation filter (none, RLlib's per-observation
``MeanStdFilter`` with RLlib's action clipping as before, the project's batched filter), the
raw vector env on one core for the same env counts (the overhead), the PPO learner's
throughput, and benchmark episodes on a local process pool, a local Ray and a two-node Ray
cluster simulated on this machine. Writes a JSON file and prints the tables of
docs/benchmarks.md's "Ray" section.

    .venv/bin/python scripts/ray_scaling.py --out docs/results/ray_scaling.json
    # shorter: one runner, sampling only
    .venv/bin/python scripts/ray_scaling.py --steps 4096 --runners 1 --no-learner --no-benchmark

Every env is ``NutTrack-v0``, obs ``ft``, residual actions, domain randomisation, seed 0; the
raw env and every runner's vector env use one Rust thread (``threads=1``), so "per core" is one
runner (or one raw env) on one CPU.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

ENV_KW: dict[str, Any] = {
    "obs_mode": "ft",
    "action_mode": "residual",
    "domain_randomization": True,
    "threads": 1,
}


def raw_vector_env(num_envs: int, steps: int, action_std: float) -> tuple[float, float]:
    """Env steps per second of wall time and per CPU second of ``TactileForceVectorEnv``
    alone, one Rust thread; actions 0 (``action_std=0``) or N(0, ``action_std``) clipped to
    [-1, 1], drawn before the clock. An untrained RLlib PPO policy samples about N(0, 1),
    which ends episodes early (the safety limit) and a reset costs far more than a step, so
    the zero-action env does less work per env step than the env inside the runner."""
    import gymnasium as gym

    import tactile_gym  # noqa: F401

    env = gym.make_vec(
        "tactile_gym/NutTrack-v0", num_envs, vectorization_mode="vector_entry_point", **ENV_KW
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = (20 + steps // num_envs, num_envs, 1)
    actions = np.clip(rng.normal(0.0, action_std, shape), -1, 1).astype(np.float32)
    for a in actions[:20]:
        env.step(a)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions[20:]:
        env.step(a)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    n = (steps // num_envs) * num_envs
    return n / wall, n / cpu


def _runner_sample(steps: int) -> Any:
    """What each env runner does: sample ``steps`` env steps with the policy, timed inside
    (wall time and the runner process's CPU time: the machine is shared, so CPU seconds are
    the steadier measure of "per core"), and the CPU time spent inside the vector env's own
    ``step`` (autoresets included): the same env work without RLlib around it."""

    def sample(runner: Any) -> tuple[int, float, float, float]:
        base = getattr(runner.env, "env", runner.env)  # inside RLlib's DictInfoToList
        env_cpu = [0.0]
        step = base.step

        def timed_step(actions: Any) -> Any:
            c = time.process_time()
            try:
                return step(actions)
            finally:
                env_cpu[0] += time.process_time() - c

        base.step = timed_step
        try:
            runner.sample(num_timesteps=256, explore=True)  # warm-up (resets, first forward)
            env_cpu[0] = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            episodes = runner.sample(num_timesteps=steps, explore=True)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            del base.step
        return sum(len(e) for e in episodes), wall, cpu, env_cpu[0]

    return sample


#: The sampling setups compared, the first three on RLlib's own ``SingleAgentEnvRunner``:
#: no observation filter; RLlib's ``MeanStdFilter`` (one observation at a time) with RLlib's
#: per-action clipping, as the project ran before; ``BatchedMeanStdFilter`` (the env clips
#: actions). ``arrays``: the batched filter on ``rllib_runner.ArrayEnvRunner``, which
#: ``train-policy`` uses.
FILTERS = ("none", "rllib", "batched", "arrays")


def _rllib_mean_std_filter(env: Any, spaces: Any, device: Any) -> Any:
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter()


def _algo(runners: int, envs: int, obs_filter: str = "batched") -> Any:
    import dataclasses

    from tactile_gym.distributed.rllib_config import algorithm_config, plan_rllib

    plan = plan_rllib(
        "ppo", "tactile_gym/NutTrack-v0", ENV_KW, timesteps=0, num_env_runners=runners,
        num_envs_per_runner=envs, seed=0,
    )  # fmt: skip
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    config = algorithm_config(dataclasses.replace(plan, normalize_obs=obs_filter != "none"))
    if obs_filter != "arrays":
        config.env_runners(env_runner_cls=SingleAgentEnvRunner)
    if obs_filter == "rllib":
        config.environment(normalize_actions=True)
        config.env_runners(env_to_module_connector=_rllib_mean_std_filter)
    return config.build_algo()


def rllib_sampling(
    runners: int, envs: int, steps: int, filters: list[str], rounds: int
) -> tuple[list[dict[str, Any]], list[tuple[float, ...]]]:
    """One algorithm per filter, built side by side, then ``rounds`` rounds of: every filter's
    runners sample ``steps`` env steps each (a filter's runners at once), then the raw vector
    env of ``envs`` envs in the driver; alternating, so a drifting load hits all alike. The
    rows (medians over rounds and runners) and the raw env's (wall, CPU) rates per round,
    zero actions then N(0, 1) actions."""
    algos: dict[str, Any] = {}
    timed: dict[str, list[list[tuple[int, float, float]]]] = {f: [] for f in filters}
    raw: list[tuple[float, ...]] = []
    try:
        for f in filters:
            algos[f] = _algo(runners, envs, f)
        for _ in range(rounds):
            for f, algo in algos.items():
                sample = _runner_sample(steps)
                timed[f].append(
                    algo.env_runner_group.foreach_env_runner(sample, local_env_runner=False)
                )
            raw.append(raw_vector_env(envs, steps, 0.0) + raw_vector_env(envs, steps, 1.0))
    finally:
        for algo in algos.values():
            algo.stop()
    return [_sampling_row(f, runners, envs, timed[f]) for f in filters], raw


def _sampling_row(
    obs_filter: str, runners: int, envs: int, rounds: list[list[tuple[int, float, float, float]]]
) -> dict[str, Any]:
    wall = [n / w for r in rounds for n, w, _, _ in r]
    cpu = [n / c for r in rounds for n, _, c, _ in r]
    env_share = [e / c for r in rounds for _, _, c, e in r]
    total = [sum(x[0] for x in r) / max(x[1] for x in r) for r in rounds]
    return {
        "obs_filter": obs_filter,
        "env_runners": runners,
        "envs_per_runner": envs,
        "rounds": [
            [{"steps": n, "wall_s": w, "cpu_s": c, "env_cpu_s": e} for n, w, c, e in r]
            for r in rounds
        ],
        "per_runner_steps_per_s": float(np.median(wall)),
        "per_runner_steps_per_cpu_s": float(np.median(cpu)),
        #: the vector env's own CPU time over the runner's: the share of the raw env's rate
        #: per core that sampling keeps, on exactly the env work the runner did
        "env_share_of_cpu": float(np.median(env_share)),
        "total_steps_per_s": float(np.median(total)),
    }


def learner_throughput(runners: int, envs: int, iterations: int) -> dict[str, Any]:
    """PPO ``algo.train()`` on hyperparams/ppo.yml's settings: the learner's env steps/s
    (one batch of ``n_steps`` per env, 10 epochs of 256-step minibatches) and the iteration's,
    on today's config (the array runner, as ``train-policy --engine rllib`` runs it)."""
    algo = _algo(runners, envs, "arrays")
    try:
        rows = [algo.train() for _ in range(iterations)]
    finally:
        algo.stop()
    batch = int(algo.config.train_batch_size_per_learner)
    last = rows[-1]
    learner_s = float(last["timers"]["learner_update_timer"])
    sampling_s = float(last["timers"]["env_runner_sampling_timer"])
    return {
        "env_runners": runners,
        "envs_per_runner": envs,
        "batch": batch,
        "learner_s": learner_s,
        "sampling_s": sampling_s,
        "learner_env_steps_per_s": batch / learner_s,
        "iteration_env_steps_per_s": batch / float(last["time_this_iter_s"]),
    }


def benchmark_engines(tracks_per_band: int) -> list[dict[str, Any]]:
    """The same benchmark episodes (PID-VA and the shipped ppo-residual-fs4-ft card on ``ft``)
    on a 2-process pool, a local 2-CPU Ray, and a 2-node x 1-CPU simulated cluster."""
    import ray
    from ray.cluster_utils import Cluster

    from tactile_gym.benchmarks import load_suite, select_tracks
    from tactile_gym.benchmarks.entrants import resolve_entrant
    from tactile_gym.distributed import ProcessEngine, RayEngine

    tracks = select_tracks(load_suite("nut_track_v1"), "test", tracks_per_band, 0)
    entrants = [resolve_entrant("pid-va", "ft"), resolve_entrant("ppo-residual-fs4-ft", "ft")]
    out: list[dict[str, Any]] = []
    local = [
        ("process pool, 2 workers", ProcessEngine(2)),
        ("local Ray, 2 CPUs", RayEngine(num_cpus=2)),
    ]
    for name, engine in local:  # before the cluster: a local ray.init() would join it
        out.append(_bench_row(name, engine, entrants, tracks))
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1}, enable_token_auth=False)
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        engine = RayEngine(address=cluster.address)
        out.append(_bench_row("simulated cluster, 2 nodes x 1 CPU", engine, entrants, tracks))
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()
    reference = out[0]["scores"]
    for row in out:
        row["identical_to_process_pool"] = row.pop("scores") == reference
    return out


def _bench_row(name: str, engine: Any, entrants: list, tracks: list) -> dict[str, Any]:
    from tactile_gym.benchmarks.runner import run_episodes

    t0 = time.perf_counter()
    res = run_episodes(entrants, tracks, progress=False, engine=engine)
    wall = time.perf_counter() - t0
    nodes = len(set(getattr(engine, "node_ids", None) or ["this machine"]))
    return {
        "engine": name,
        "episodes": len(res),
        "wall_s": wall,
        "nodes_used": nodes,
        "scores": [r.scores for r in res],
    }


def _tables(r: dict[str, Any]) -> str:
    """Rates per runner: wall time, and CPU seconds against the raw env on zero actions (the
    earlier runs' reference) and on N(0, 1) actions, and against the env's own CPU time inside
    the runner (exactly the runner's env work: its policy ends episodes at its own rate)."""
    lines = [
        "| setup | env runners | envs / runner | env steps/s | / raw, zero actions | "
        "env steps per CPU s | / raw, zero actions | / raw, N(0, 1) actions | "
        "/ raw, same env work | total env steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in r["sampling"]:
        e = str(s["envs_per_runner"])
        wall, cpu = s["per_runner_steps_per_s"], s["per_runner_steps_per_cpu_s"]
        lines.append(
            f"| {s['obs_filter']} | {s['env_runners']} | {e} | {wall:,.0f} | "
            f"{wall / r['raw'][e]:.0%} | {cpu:,.0f} | {cpu / r['raw_per_cpu_s'][e]:.0%} | "
            f"{cpu / r['raw_gauss_per_cpu_s'][e]:.0%} | {s['env_share_of_cpu']:.0%} | "
            f"{s['total_steps_per_s']:,.0f} |"
        )
    for e in ("8", "64"):
        for name, k in (("zero actions", "raw"), ("N(0, 1) actions", "raw_gauss")):
            lines.append(
                f"| raw vector env, {name} | - | {e} | {r[k][e]:,.0f} | - | "
                f"{r[k + '_per_cpu_s'][e]:,.0f} | - | - | - | - |"
            )
    lines.append(
        f"\nload average (1 min) at start / end: {r['load_avg_start']} / {r['load_avg_end']}"
    )
    if r.get("learner"):
        lines += _learner_line(r["learner"])
    if r.get("benchmark"):
        lines += _bench_table(r["benchmark"])
    return "\n".join(lines)


def _learner_line(lr: dict[str, Any]) -> list[str]:
    return [
        "",
        f"Learner (PPO, batch {lr['batch']:,}, 10 epochs x 256-step minibatches, in the driver): "
        f"{lr['learner_env_steps_per_s']:,.0f} env steps/s of batch; a whole iteration "
        f"{lr['iteration_env_steps_per_s']:,.0f} env steps/s (sampling {lr['sampling_s']:.1f} s, "
        f"learning {lr['learner_s']:.1f} s).",
    ]


def _bench_table(bench: list[dict[str, Any]]) -> list[str]:
    lines = [
        "",
        "| engine | episodes | wall s | nodes used | identical to the process pool |",
        "|---|---|---|---|---|",
    ]
    for b in bench:
        lines.append(
            f"| {b['engine']} | {b['episodes']} | {b['wall_s']:.1f} | {b['nodes_used']} | "
            f"{b['identical_to_process_pool']} |"
        )
    return lines


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/ray_scaling.json"))
    p.add_argument("--steps", type=int, default=8192, help="env steps per runner / raw env")
    p.add_argument("--tracks-per-band", type=int, default=2)
    p.add_argument("--runners", type=int, nargs="+", default=[1, 2], help="env runner counts")
    p.add_argument("--filters", nargs="+", choices=FILTERS, default=list(FILTERS))
    p.add_argument("--rounds", type=int, default=3, help="alternating rounds per row (median)")
    p.add_argument("--no-learner", action="store_true", help="skip the learner's throughput")
    p.add_argument("--no-benchmark", action="store_true", help="skip the benchmark engines")
    return p.parse_args()


def _command(args: argparse.Namespace) -> str:
    parts = []
    for k, v in vars(args).items():
        flag = "--" + k.replace("_", "-")
        if isinstance(v, bool):
            parts += [flag] if v else []
        else:
            parts += [flag, *(map(str, v) if isinstance(v, list) else [str(v)])]
    return "python scripts/ray_scaling.py " + " ".join(parts)


def _measure(args: argparse.Namespace, bar: Any) -> dict[str, Any]:
    """Every runners x envs block (filters and the raw env alternating inside), the learner."""
    import ray

    filters = list(args.filters)
    ray.init(num_cpus=max(2, len(filters) * max(args.runners)), include_dashboard=False,
             logging_level="ERROR")  # fmt: skip
    sampling: list[dict[str, Any]] = []
    raw_rounds: dict[str, list[tuple[float, ...]]] = {"8": [], "64": []}
    try:
        for n in args.runners:
            for e in (8, 64):
                rows, raw = rllib_sampling(n, e, args.steps, filters, args.rounds)
                sampling += rows
                raw_rounds[str(e)] += raw
                bar.update()
        learner = None if args.no_learner else learner_throughput(2, 8, iterations=2)
        bar.update()
    finally:
        ray.shutdown()
    keys = ("raw", "raw_per_cpu_s", "raw_gauss", "raw_gauss_per_cpu_s")
    med = {
        k: {e: float(np.median([x[i] for x in r])) for e, r in raw_rounds.items()}
        for i, k in enumerate(keys)
    }
    return {
        **med,
        "raw_rounds": {
            e: [dict(zip(med, x, strict=True)) for x in r] for e, r in raw_rounds.items()
        },
        "sampling": sampling,
        "learner": learner,
    }


def main() -> None:
    import os

    from tactile_gym.fileio import atomic_write_text
    from tactile_gym.reporting import run_header

    args = _args()
    load_start = os.getloadavg()[0]
    bar = tqdm(total=len(args.runners) * 2 + 3, desc="ray scaling", unit="part")
    measured = _measure(args, bar)
    bench = None if args.no_benchmark else benchmark_engines(args.tracks_per_band)
    bar.update(2)
    bar.close()
    result = {
        **run_header(_command(args)),
        "load_avg_start": round(load_start, 2),
        "load_avg_end": round(os.getloadavg()[0], 2),
        "env": ENV_KW,
        **measured,
        "benchmark": bench,
    }
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(_tables(result))


if __name__ == "__main__":
    main()
