"""``tactile-gym compare``: the scoring on a synthetic trace with known answers, and a tiny run
that writes the markdown, CSV and plots with the expected rows."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tactile_gym.rl.evaluate import (
    aggregate,
    result_json,
    run_compare,
    score_trace,
    write_outputs,
)

OBS_DIM = 8  # the env's state observation (oracle, ft, ffpm_ewrc)

DT = 0.005


def _trace(
    force: list[float], nut: list[bool], progress_end: float = 1.0, terminated: bool = False
) -> dict:
    n = len(force)
    fz = np.asarray(force, dtype=np.float64)
    return {
        "time_s": np.arange(n) * DT,
        "force_true": np.stack([np.zeros(n), np.zeros(n), fz], axis=1),
        "in_nut_region": np.asarray(nut, dtype=bool),
        "progress": np.linspace(0.0, progress_end, n),
        "desired_force_n": 2.0,
        "terminated": terminated,
    }


def test_score_trace_known_answers() -> None:
    # Off the nuts: 2.0, 2.1, 1.9, 2.0 (errors 0, .1, -.1, 0); at the nuts: 5.0, 2.0, 0.0, 1.0
    # (errors 3, 0, -2, -1). One sample below the 0.05 N contact threshold.
    force = [2.0, 2.1, 1.9, 2.0, 5.0, 2.0, 0.0, 1.0]
    nut = [False] * 4 + [True] * 4
    s = score_trace(_trace(force, nut))
    e = np.array(force) - 2.0
    assert s["rmse_n"] == pytest.approx(math.sqrt(np.mean(e**2)))
    assert s["mae_n"] == pytest.approx(np.mean(np.abs(e)))
    assert s["rmse_nut_n"] == pytest.approx(math.sqrt((9 + 0 + 4 + 1) / 4))
    assert s["mae_nut_n"] == pytest.approx((3 + 0 + 2 + 1) / 4)
    assert s["rmse_off_nut_n"] == pytest.approx(math.sqrt(0.02 / 4))
    assert s["mae_off_nut_n"] == pytest.approx(0.05)
    assert s["nut_max_overshoot_n"] == pytest.approx(3.0)
    assert s["nut_deepest_drop_n"] == pytest.approx(2.0)
    assert s["contact_loss_s"] == pytest.approx(DT)
    # |e| <= 0.2 N: the four off-nut samples and the nut sample at 2.0 N.
    assert s["within_band_share"] == pytest.approx(5 / 8)
    assert s["track_done"] == pytest.approx(1.0) and s["terminated"] is False
    assert s["rmse_track_n"] == s["rmse_n"]


def test_score_trace_without_nuts_and_terminated() -> None:
    s = score_trace(_trace([2.0, 3.0], [False, False], progress_end=0.4, terminated=True))
    assert s["rmse_nut_n"] is None and s["nut_max_overshoot_n"] is None
    assert s["rmse_off_nut_n"] == pytest.approx(math.sqrt(0.5))
    assert s["track_done"] == pytest.approx(0.4) and s["terminated"] is True
    # The 60 % of the track it missed (3 more samples at this rate) counts as lost contact, e = -2
    # N.
    assert s["rmse_track_n"] == pytest.approx(math.sqrt((0.0 + 1.0 + 3 * 4.0) / 5))


def test_aggregate_mean_std_skips_missing() -> None:
    a = score_trace(_trace([2.0, 3.0], [False, True]))
    b = score_trace(_trace([2.0, 2.0], [False, False], terminated=True))
    row = aggregate([a, b])
    assert row["episodes"] == 2 and row["terminated"] == 1
    assert row["rmse_n_mean"] == pytest.approx((math.sqrt(0.5) + 0.0) / 2)
    assert row["rmse_n_std"] == pytest.approx(math.sqrt(0.5) / 2)
    # b has no nut samples: the nut statistics are a's alone.
    assert row["rmse_nut_n_mean"] == pytest.approx(1.0) and row["rmse_nut_n_std"] == 0.0


def _linear_policy(path: Path, gain: float) -> None:
    """A v2 card on obs ``oracle``: a = clip(gain * force_error, -1, 1) (no torch)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    w = np.zeros((OBS_DIM, 1), np.float32)
    w[3, 0] = gain
    graph = helper.make_graph(
        [
            helper.make_node("MatMul", ["obs", "w"], ["z"]),
            helper.make_node("Clip", ["z", "lo", "hi"], ["action"]),
        ],
        "linear",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", OBS_DIM])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 1])],
        [
            numpy_helper.from_array(w, "w"),
            numpy_helper.from_array(np.array(-1.0, np.float32), "lo"),
            numpy_helper.from_array(np.array(1.0, np.float32), "hi"),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))
    card = {
        "format_version": 2,
        "policy": {
            "env_id": "tactile_gym/NutTrack-v0",
            "env_kwargs": {"obs_mode": "oracle", "action_mode": "residual"},
            "frame_stack": 1,
            "algo": "linear",
        },
    }
    path.with_suffix(".json").write_text(json.dumps(card))


def test_tiny_compare_writes_md_csv_png(tmp_path: Path) -> None:
    """A card runs on its own obs mode only: its ``ft`` row stays empty, and the table says why."""
    policy = tmp_path / "lin-residual.onnx"
    _linear_policy(policy, 0.1)
    res = run_compare(
        ["pid-va", "admittance", str(policy)],
        speeds=[15.0],
        obs_modes=["oracle", "ft"],
        episodes=1,
        seed=3,
        progress=False,
        log=lambda m: None,
    )
    paths = write_outputs(res, tmp_path / "out")
    md = paths["md"].read_text()
    for name in ("pid-va", "admittance", "lin-residual"):
        assert f"| `{name}` | oracle | 15 |" in md
    assert "| `lin-residual` | ft |" not in md
    assert "`lin-residual` runs only on obs `oracle`, its card's obs_mode" in md
    with paths["csv"].open() as f:
        rows = list(csv.DictReader(f))
    expected = {(n, o) for n in ("pid-va", "admittance") for o in ("oracle", "ft")}
    assert {(r["controller"], r["obs"]) for r in rows} == expected | {("lin-residual", "oracle")}
    assert all(r["speed_pct"] == "15" and float(r["rmse_n_mean"]) > 0 for r in rows)
    assert (tmp_path / "out" / "compare" / "force_oracle.png").stat().st_size > 10_000
    assert "compare/force_oracle.png" in md and "env seeds 3" in md
    assert json.loads(result_json(res))["obs_only"]["lin-residual"].startswith("runs only")


def test_compare_card_equals_the_benchmark_runner(tmp_path: Path) -> None:
    """compare's episode of a card is the benchmark runner's loop on the same track and seed."""
    from tactile_gym.benchmarks.entrants import card_entrant, load_card
    from tactile_gym.benchmarks.runner import run_episode as runner_episode
    from tactile_gym.benchmarks.suite import Track

    policy = tmp_path / "lin.onnx"
    _linear_policy(policy, 0.2)
    res = run_compare([str(policy)], [10.0], ["oracle"], episodes=1, seed=5, progress=False)
    kw = {"speed_pct": 10.0}
    track = Track("t", "custom", "", "tactile_gym/NutTrack-v0", kw, 5, -1, None)
    ref = runner_episode(card_entrant(load_card(policy.with_suffix(".json"))), track)
    row = res.episode_scores[0]
    for key, value in ref.scores.items():
        assert row[key] == value, key


def test_same_scoring_path_for_builtin_and_policy() -> None:
    """A built-in run through the Rust rollout and the same law run step by step score alike."""
    from tactile_gym.controllers import run_controller
    from tactile_gym.rl.evaluate import run_episode

    a = run_episode("pid-va", speed_pct=15.0, obs_mode="ft", seed=1)
    b = run_controller(
        "tactile_gym/NutTrack-v0", "pid-va", seed=1, obs_mode="ft", engine="python", speed_pct=15.0
    )
    assert score_trace(a) == score_trace(b)


def test_cli_main(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tactile_gym.commands.compare import main

    rc = main(
        [
            "--controllers",
            "pid-va,force-pi",
            "--speeds",
            "15",
            "--obs",
            "ft",
            "--episodes",
            "1",
            "--out",
            str(tmp_path),
            "--no-progress",
        ]
    )
    assert rc == 0
    assert "compare: 2 rows" in capsys.readouterr().out
    assert (
        "tactile-gym compare --controllers pid-va,force-pi" in (tmp_path / "compare.md").read_text()
    )
    assert main(["--controllers", "no-such-policy", "--out", str(tmp_path), "--no-progress"]) == 2


def test_cli_env_kwargs_move_the_nuts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--env-kwargs``: a track no policy was selected on; bad JSON or keys fail with a message."""
    from tactile_gym.commands.compare import main

    base = [
        "--controllers",
        "pid-va",
        "--speeds",
        "15",
        "--obs",
        "oracle",
        "--episodes",
        "1",
        "--no-progress",
    ]
    moved = '{"nut_positions_m": [[-0.09, 0.0], [0.08, 0.0]]}'
    assert main([*base, "--env-kwargs", moved, "--out", str(tmp_path / "moved")]) == 0
    assert main([*base, "--out", str(tmp_path / "default")]) == 0
    md = (tmp_path / "moved" / "compare.md").read_text()
    assert 'env kwargs `{"nut_positions_m": [[-0.09, 0.0], [0.08, 0.0]]}`' in md
    # The nuts moved, so the scores differ from the registered track's.
    rows = {}
    for name in ("moved", "default"):
        with (tmp_path / name / "compare.csv").open() as f:
            rows[name] = next(csv.DictReader(f))
    assert rows["moved"]["rmse_nut_n_mean"] != rows["default"]["rmse_nut_n_mean"]
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main([*base, "--env-kwargs", "{nut", "--out", str(tmp_path / "bad")])
    assert "--env-kwargs is not valid JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*base, "--env-kwargs", "[1, 2]", "--out", str(tmp_path / "bad")])
    assert "must be a JSON object" in capsys.readouterr().err
    assert (
        main([*base, "--env-kwargs", '{"no_such_option": 1}', "--out", str(tmp_path / "bad")]) == 2
    )
    err = capsys.readouterr().err
    # The env's own ConfigError names the argument (older envs: gymnasium's TypeError, wrapped).
    assert "no_such_option" in err and len(err.strip().splitlines()) == 1
