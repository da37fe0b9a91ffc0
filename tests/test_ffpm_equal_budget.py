"""``report equal-budget``: rows scored on one test split, their budgets, paired intervals."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from tactile_gym.ffpm import train
from tactile_gym.ffpm.equal_budget import (
    ROWS,
    TABLE2,
    build_equal_budget_report,
    paired_episode_mae,
)
from tactile_gym.ffpm.report import Scored, _Data
from tactile_gym.ffpm.synthetic import make_synthetic_dataset

torch.set_num_threads(1)  # torch's spinning worker threads stall on a shared 2-core machine

FAST = {"epochs": 1, "batch_size": 8, "seed": 0, "threads": 1, "progress": False}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("equal_budget")
    make_synthetic_dataset(
        root / "data", n_episodes=6, frames_per_episode=20, resolution=32, seed=1
    )
    make_synthetic_dataset(
        root / "other", n_episodes=6, frames_per_episode=20, resolution=32, seed=2
    )
    models = root / "models"
    train.train_ffpm(root / "data", models / "ffpm_t4.onnx", frames=4, **FAST)
    train.train_ffpm(root / "data", models / "cnn.onnx", frames=1, arch="cnn", **FAST)
    # A row trained on another dataset: refused, not scored on this one.
    train.train_ffpm(root / "other", models / "cnn_gru.onnx", frames=4, arch="cnn-gru", **FAST)
    return root, models


def test_the_report_scores_the_rows_here_and_names_the_rest(trained):
    root, models = trained
    out = root / "docs" / "table1.md"
    build_equal_budget_report(
        models, root / "data", out, reference=models / "cnn_gru.onnx", latency_runs=3,
        command="tactile-gym report equal-budget (test)", progress=False,
    )  # fmt: skip
    text = out.read_text()
    assert "Produced by `tactile-gym report equal-budget (test)` (seed 0)" in text
    lines = {ln.split(" | ")[0].lstrip("| "): ln for ln in text.splitlines() if ln.startswith("| ")}
    assert "not run (no record)" in lines["Mamba-Sea (T=4, mambapy scan)"]
    assert "dataset hash differs" in lines["CNN-GRU (T=4)"]
    cnn = lines["CNN, single frame"]
    assert cnn.rstrip(" |").endswith(("FFPM better", "row better", "tie"))
    t2 = text.split("## Table II")[1].split("## Table III")[0]
    assert "| 4 | " in t2 and "| 1 | not run (no record)" in t2  # T = 4 is Table I's FFPM
    t3 = text.split("## Table III")[1]
    assert "| yes | yes | " in t3 and "| no | no | not run (no record)" in t3
    fig1c = text.split("## Fig. 1c")[1].split("## Targets")[0]
    assert "| all | " in fig1c and "CNN F_z SSIM at" in fig1c
    # Both of fig1c_check's SSIM windows: 25 frames, and 75 mm of sliding (a frame rate known).
    assert "CNN SSIM F_z, 75 mm" in fig1c and fig1c.count("over 75 mm windows, ") == 2
    all_row = next(ln for ln in fig1c.splitlines() if ln.startswith("| all | "))
    assert "nan" not in all_row
    assert "FFPM beats 0 of the 1 baselines" in text or "FFPM beats 1 of the 1 baselines" in text
    assert "reference: `" in text and (out.parent / "table1" / "per_speed_mae.png").exists()
    j = json.loads(out.with_suffix(".json").read_text())
    keys = [r["key"] for r in j["models"]]
    assert keys[: len(ROWS)] == [k for k, _ in ROWS] and set(TABLE2.values()) <= set(keys)
    scored = {r["key"]: r for r in j["models"] if r["error"] is None}
    assert set(scored) == {"ffpm_t4", "cnn"}
    assert scored["cnn"]["metrics"]["mae_n"] > 0 and scored["ffpm_t4"]["windows_seen"] > 0
    assert j["reference"]["metrics"]["n_samples"] > 0
    assert not list(out.parent.glob("*.partial"))  # written beside, then renamed into place


def test_paired_episode_mae_is_per_episode_on_common_frames(trained):
    root, _ = trained
    data = _Data(root / "data")
    n = len(data.test)
    true = data.test.force_true
    a_pred = true + 0.1  # MAE 0.1 on every frame
    b_pred = true + 0.3
    b_pred[: n // 2] = np.nan  # b scored only the second half: a is judged on the same frames
    a = Scored("a", "a", root, {}, pred=a_pred.astype(np.float32))
    b = Scored("b", "b", root, {}, pred=b_pred.astype(np.float32))
    d = paired_episode_mae(data, a, b)
    assert d.mean == pytest.approx(-0.2, abs=1e-5) and d.high < 0
    assert d.n == len(np.unique(data.ep_of_sample[n // 2 :]))  # episodes with common frames


@pytest.mark.parametrize(
    ("report_name", "models", "later"),
    [
        # The CNN's second seed is a row added to ROWS after ffpm_v2.md was made.
        ("ffpm_v2.json", "v2", {"cnn_seed1"}),
        ("ffpm_v2_pidva.json", "fig1c", set()),
        # Table I on the tactip-v3 rough recipe: one seed per row but the single-frame CNN.
        ("ffpm_v3_rough.json", "fig1c_v3", {"ffpm_t4_seed1", "ffpm_t4_seed2", "cnn_gru_seed1"}),
        # The v2 recipe on tactip-v3 frames: every row but the CNN's second seed.
        ("ffpm_v3.json", "v3", {"cnn_seed1"}),
    ],
)
def test_the_committed_equal_budget_reports_agree_with_the_training_records(
    report_name, models, later
):
    """A committed report's test scores (onnxruntime, by the report) are the ones each model's
    train-ffpm record measured on the same test split right after export."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    report = json.loads((root / "docs" / "results" / report_name).read_text())
    scored = [m for m in report["models"] if m["error"] is None]
    assert {k for k, _ in ROWS} - later <= {m["key"] for m in scored}  # every Table I row ran
    for m in scored:
        record = json.loads((root / "models" / models / f"{m['key']}.json").read_text())
        assert record["dataset"]["manifest_sha256"] == report["manifest_sha256"], m["key"]
        assert m["metrics"]["mae_n"] == pytest.approx(record["test_metrics"]["mae_n"], abs=1e-4)
        assert record["args"]["max_minutes"] == 15 and record["args"]["threads"] == 1
