"""The benchmark protocol: a versioned suite, disjoint seed splits, a frozen test set that is
refused when changed, policy cards checked before any episode, paired bootstrap statistics."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tactile_gym  # noqa: F401  (registers the ids)
from tactile_gym.benchmarks import callable_entrant, load_suite, run_benchmark, write_outputs
from tactile_gym.benchmarks import suite as suite_mod
from tactile_gym.benchmarks.entrants import load_card, resolve_entrant
from tactile_gym.benchmarks.runner import run_episodes
from tactile_gym.benchmarks.stats import mean_ci, paired_difference
from tactile_gym.errors import ConfigError, ModelError


@pytest.fixture(scope="module")
def suite() -> suite_mod.Suite:
    return load_suite("nut_track_v1")


def test_unknown_suite_is_refused_naming_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="nut_track_v9.*known: nut_track_v1"):
        load_suite("nut_track_v9")
    with pytest.raises(ConfigError, match="not a suite name"):
        load_suite("../nut_track_v1")


def test_splits_are_disjoint_and_a_track_is_its_seed(suite: suite_mod.Suite) -> None:
    ranges = [suite.seeds(s) for s in suite_mod.SPLITS]
    for i, a in enumerate(ranges):
        for b in ranges[i + 1 :]:
            assert a.stop <= b.start or b.stop <= a.start
    seed = suite.seeds("validation")[3]
    assert suite.track(seed) == suite.track(seed)
    assert suite.track(seed).split == "validation"
    assert suite.track(seed) != suite.track(seed + 1)
    with pytest.raises(ConfigError, match="none of the suite's seed ranges"):
        suite.track(-5)


def test_frozen_test_set_is_what_the_definition_generates(suite: suite_mod.Suite) -> None:
    frozen = suite.frozen_test_tracks()
    assert frozen == suite.generate_test_tracks()
    per_band = {b: sum(t.band == b for t in frozen) for b in suite.bands}
    assert set(per_band) == {"2", "5", "10", "15"}
    assert min(per_band.values()) >= 20, "at least 20 test episodes per cell"


def test_changed_test_set_is_refused(suite: suite_mod.Suite, tmp_path: Path) -> None:
    copy = tmp_path / "nut_track_v1.test.json"
    shutil.copy(suite.test_path, copy)
    data = json.loads(copy.read_text())
    data["tracks"][0]["episode_seed"] += 1
    copy.write_text(json.dumps(data))
    tampered = suite_mod.Suite(suite.version, suite.spec)
    object.__setattr__(tampered, "spec", dict(suite.spec))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(suite_mod.Suite, "test_path", property(lambda self: copy))
        with pytest.raises(ConfigError, match="refusing to report"):
            tampered.frozen_test_tracks()


def test_tracks_follow_the_definition(suite: suite_mod.Suite) -> None:
    spec = suite.spec
    for t in suite.tracks("train", count=40):
        nuts = t.env_kwargs["config"]["nuts"]["nuts"]
        assert spec["nut_count"][0] <= len(nuts) <= spec["nut_count"][1]
        lo, hi = spec["speed_bands_pct"][t.band]
        assert lo * 10 <= t.env_kwargs["speed_mm_s"] <= hi * 10
        rough = t.env_kwargs["config"]["plate"]["roughness_rms_m"]
        assert spec["roughness_rms_m"][0] <= rough <= spec["roughness_rms_m"][1]
        xy = np.array([n["position_m"] for n in nuts]).reshape(-1, 2)
        if len(xy) > 1:
            gaps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
            # Chords are no longer than arcs; on the 50 mm circle the chord of 45 mm is ~44 mm.
            assert gaps.min() >= 0.95 * spec["nut_min_spacing_m"]
    t = suite.tracks("train", count=1)[0]
    env = gym.make(t.env_id, obs_mode="oracle", **t.env_kwargs)
    env.reset(seed=t.episode_seed)
    env.close()


def test_bootstrap_intervals() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 0.3, 40)
    e = mean_ci(x)
    assert e.low < e.mean < e.high and e.n == 40
    assert e.high - e.low < 0.4
    assert mean_ci([1.0, None, math.nan]).n == 1
    d = paired_difference(x - 0.2 + rng.normal(0, 0.01, 40), x)
    assert d.excludes_zero and d.mean < 0
    assert not paired_difference(x + rng.normal(0, 0.1, 40), x).excludes_zero
    # Too few tracks for a claim, however clear the difference: one track is a point, not a CI.
    assert not paired_difference([1.0], [2.0]).excludes_zero
    assert not paired_difference(x[:4] - 1.0, x[:4]).excludes_zero
    assert paired_difference(x[:5] - 1.0 + rng.normal(0, 0.01, 5), x[:5]).excludes_zero
    with pytest.raises(ValueError, match="differ in length"):
        paired_difference([1.0], [1.0, 2.0])


def _linear_actor(path: Path, inputs: dict[str, int], gain: float = 0.0) -> Path:
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    nodes, graph_inputs, inits, partial = [], [], [], []
    for name, n in inputs.items():
        graph_inputs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, ["batch", n]))
        w = helper.make_tensor(f"w_{name}", TensorProto.FLOAT, [n, 1], [gain] * n)
        inits.append(w)
        nodes.append(helper.make_node("MatMul", [name, f"w_{name}"], [f"y_{name}"]))
        partial.append(f"y_{name}")
    nodes.append(helper.make_node("Sum", partial, ["pre"]))
    nodes.append(helper.make_node("Tanh", ["pre"], ["action"]))
    out = helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 1])
    graph = helper.make_graph(nodes, "actor", graph_inputs, [out], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.save(model, str(path))
    return path


def _card(
    tmp_path: Path, env_kwargs: dict, frame_stack: int = 1, drop: tuple[str, ...] = ()
) -> Path:
    pol = {
        "env_id": "tactile_gym/NutTrack-v0",
        "env_kwargs": env_kwargs,
        "frame_stack": frame_stack,
    }
    for k in drop:
        pol.pop(k)
    card = tmp_path / "lin.json"
    card.write_text(json.dumps({"format_version": 2, "policy": pol}))
    return card


def test_card_fields_are_checked(tmp_path: Path) -> None:
    _linear_actor(tmp_path / "lin.onnx", {"obs": 8})
    kw = {"obs_mode": "oracle", "action_mode": "residual"}
    with pytest.raises(ConfigError, match="lacks frame_stack"):
        load_card(_card(tmp_path, kw, drop=("frame_stack",)))
    with pytest.raises(ConfigError, match="obs_mode and action_mode"):
        load_card(_card(tmp_path, {"obs_mode": "oracle"}))
    with pytest.raises(ConfigError, match="frame_stack"):
        load_card(_card(tmp_path, kw, frame_stack=0))
    (tmp_path / "lin.onnx").unlink()
    with pytest.raises(ConfigError, match="lin.onnx is missing"):
        load_card(_card(tmp_path, kw))


def test_actor_that_does_not_fit_the_observation_is_refused_before_running(
    tmp_path: Path,
) -> None:
    _linear_actor(tmp_path / "lin.onnx", {"obs": 7})
    card = _card(tmp_path, {"obs_mode": "oracle", "action_mode": "residual"})
    entrant = resolve_entrant(str(card), "oracle")
    track = load_suite().tracks("validation", count=1)[0]
    with pytest.raises(ModelError, match="do not match the observation"):
        run_episodes([entrant], [track], jobs=1, progress=False)


def test_zero_residual_card_and_callable_reproduce_pid_va(tmp_path: Path) -> None:
    """A card whose actor outputs 0 in residual mode is exactly PID-VA: the plain gymnasium +
    onnxruntime loop and the Rust rollout agree, so the runner adds nothing of its own."""
    _linear_actor(tmp_path / "lin.onnx", {"obs": 4 * 8})
    card = _card(tmp_path, {"obs_mode": "oracle", "action_mode": "residual"}, frame_stack=4)
    tracks = load_suite().tracks("validation", count=3)
    entrants = [
        resolve_entrant("pid-va", "oracle"),
        resolve_entrant(str(card), "oracle"),
        callable_entrant("zero", lambda obs: np.zeros(1, np.float32), "oracle", "residual"),
    ]
    res = run_episodes(entrants, tracks, jobs=2, progress=False)
    by = {(r.entrant, r.track.track_id): r.scores["rmse_track_n"] for r in res}
    for t in tracks:
        base = by[("pid-va", t.track_id)]
        assert by[("lin", t.track_id)] == pytest.approx(base, abs=1e-9)
        assert by[("zero", t.track_id)] == pytest.approx(base, abs=1e-9)


def test_benchmark_outputs_and_determinism(tmp_path: Path) -> None:
    kw = {"obs_modes": ["oracle"], "episodes": 1, "fig8_episodes": 1, "jobs": 1, "progress": False}
    a = run_benchmark(["pid-va", "force-pi"], **kw)
    b = run_benchmark(["pid-va", "force-pi"], **{**kw, "jobs": 2})  # workers change nothing
    assert [r.scores for r in a.results] == [r.scores for r in b.results]
    cells = {(c.row, c.entrant, c.band): c for c in a.cells}
    assert ("suite", "force-pi", "15") in cells and ("fig8", "pid-va", "2") in cells
    assert "rmse_track_n" in cells[("suite", "force-pi", "15")].vs_baseline
    paths = write_outputs(a, tmp_path, 2.0)
    md = paths["md"].read_text()
    assert "Δ vs PID-VA" in md and "Fig. 8 track" in md
    assert "## Generated test tracks" in md and "generated test tracks" in md
    assert len(paths["csv"].read_text().splitlines()) == 1 + len(a.results)
    assert json.loads(paths["json"].read_text())["suite"] == "nut_track_v1"
    assert (tmp_path / "benchmark" / "force_2.png").stat().st_size > 10_000


def test_a_validation_run_says_validation_in_its_report(tmp_path: Path) -> None:
    run = run_benchmark(
        ["pid-va"], split="validation", episodes=1, fig8_episodes=0, jobs=1, progress=False
    )
    md = write_outputs(run, tmp_path, 2.0)["md"].read_text()
    assert "validation split" in md and "## Generated validation tracks" in md
    assert "test tracks" not in md


def test_training_split_is_never_reported() -> None:
    with pytest.raises(ConfigError, match="split"):
        run_benchmark(["pid-va"], split="train", episodes=1, fig8_episodes=0, progress=False)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).parent / "tactile-gym"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)


def test_cli_refuses_bad_input_in_one_line_before_any_episode(tmp_path: Path) -> None:
    bad = _cli("benchmark", "--suite", "nut_track_v0", "--out", str(tmp_path))
    assert bad.returncode == 2 and "unknown benchmark suite" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = _cli("benchmark", "--out", str(blocker / "sub"), "--episodes", "1")
    assert out.returncode == 2 and "cannot be written" in out.stderr
    card = _cli("benchmark", "--controllers", str(tmp_path / "none.json"), "--out", str(tmp_path))
    assert card.returncode == 2 and "no policy card" in card.stderr


def test_cli_writes_the_leaderboard(tmp_path: Path) -> None:
    args = ["--obs", "oracle", "--episodes", "1", "--fig8-episodes", "1", "--no-progress"]
    ok = _cli("benchmark", "--controllers", "pid-va,force-pi", *args, "--out", str(tmp_path))
    assert ok.returncode == 0, ok.stderr
    md = (tmp_path / "benchmark.md").read_text()
    assert "`force-pi` | `oracle` | 15 | 1 |" in md
    assert "tactile-gym benchmark --controllers pid-va,force-pi" in md


def test_all_means_the_laws_and_every_shipped_card() -> None:
    from tactile_gym.benchmarks import LAWS, expand_controllers
    from tactile_gym.rl.policies import list_policies

    shipped = list(list_policies())
    assert shipped, "the package ships policy cards"
    assert expand_controllers(["all"]) == [*LAWS, *shipped]
    assert expand_controllers(["pid-va", "laws"]) == list(LAWS)


def test_best_is_the_lowest_validation_score_per_observation_mode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tactile_gym.benchmarks import best_policies, expand_controllers
    from tactile_gym.rl.policies import list_policies

    shipped = list_policies()
    src = shipped["ppo-residual-fs4-oracle"]
    folder = tmp_path / "policies"
    folder.mkdir()
    # Two oracle cards and one ft card of this folder; the first folder wins over shipped names.
    for name, obs, score in [("a-oracle", "oracle", 0.1), ("b-oracle", "oracle", 0.05),
                             ("c-ft", "ft", 1.0), ("d-ft", "ft", None)]:  # fmt: skip
        card = json.loads(src.read_text())
        card["name"] = name
        card["policy"]["env_kwargs"]["obs_mode"] = obs
        card["training"]["selected"]["val_rmse_track_n"] = score
        (folder / f"{name}.json").write_text(json.dumps(card))
        (folder / f"{name}.onnx").write_bytes(src.with_suffix(".onnx").read_bytes())
    monkeypatch.setenv("TACTILE_GYM_POLICY_DIR", str(folder))
    best = best_policies()
    assert "b-oracle" in best and "a-oracle" not in best
    assert "c-ft" in best and "ppo-residual-fs4-ft" not in best  # 1.0 < the shipped 1.45
    assert "d-ft" not in best  # no validation score: never chosen
    modes = [
        json.loads(list_policies()[b].read_text())["policy"]["env_kwargs"]["obs_mode"] for b in best
    ]
    assert len(modes) == len(set(modes))  # one card per observation mode
    assert expand_controllers(["laws", "best"])[3:] == best


def test_the_report_says_how_each_learned_entrant_was_trained(tmp_path: Path) -> None:
    kw = {"obs_modes": ["oracle"], "episodes": 1, "fig8_episodes": 0, "jobs": 1, "progress": False}
    run = run_benchmark(["pid-va", "ppo-residual-fs4-oracle"], **kw)
    cards = run.provenance["cards"]
    assert list(cards) == ["ppo-residual-fs4-oracle"]  # the law has no card
    card = cards["ppo-residual-fs4-oracle"]
    assert card["trained_on"] == "train split" and card["timesteps"] == 600_000
    assert card["selected_timesteps"] <= card["timesteps"] + 8 * 512
    md = write_outputs(run, tmp_path, 2.0)["md"].read_text()
    assert "## Learned entrants" in md
    assert "| `ppo-residual-fs4-oracle` | ppo | `oracle` | residual | 4 | 600,000 |" in md
