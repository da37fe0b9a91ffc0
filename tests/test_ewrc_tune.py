"""`tactile-gym ewrc-tune`: picks the best grid point on validation, scores on test and in the
loop with the same numbers `ffpm-loop` gives for the same rollouts."""

from __future__ import annotations

import json

import pytest

from tactile_gym.ffpm import ewrc_tune, loop_eval, record
from tactile_gym.ffpm.ewrc_common import DEFAULT_EWRC

SHORT = {"trajectory": {"line_length_m": 0.12, "line_start_m": [-0.06, 0.0]}}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    data = tmp_path_factory.mktemp("tune") / "d"
    record.record_dataset(
        data, ("line",), (150,), episodes=3, seed=2, resolution=64, config=SHORT,
        command="t", progress=False,
    )  # fmt: skip
    out = data.parent / "tune.json"
    code = ewrc_tune.main(
        [
            "--data", str(data), "--alphas", "0.4,0.6", "--horizons", "0,2", "--betas", "0.2,0.6",
            "--prediction-steps", "0,3", "--controllers", "p-law", "--speeds-pct", "15",
            "--episodes", "1", "--json", str(out), "--report", str(data.parent / "tune.md"),
        ]
    )  # fmt: skip
    assert code == 0
    return json.loads(out.read_text())


def test_tuning_picks_the_best_grid_points(tuned):
    frame, control = tuned["frame_tuning"], tuned["control_tuning"]
    assert len(frame["grid"]) == 4 and frame["best"]["mae_n"] == min(
        g["mae_n"] for g in frame["grid"]
    )
    # prediction_steps 0 ignores beta: one point; 3 steps: one per beta.
    assert len(control["grid"]) == 3
    assert control["best"]["mae_n"] == min(g["mae_n"] for g in control["grid"])
    t = tuned["tuned"]
    assert (t["alpha"], t["horizon"]) == (frame["best"]["alpha"], frame["best"]["horizon"])
    assert (t["beta"], t["prediction_steps"]) == (
        control["best"]["beta"],
        control["best"]["prediction_steps"],
    )
    assert tuned["default"] == DEFAULT_EWRC


def test_test_split_scores_default_and_tuned(tuned):
    tf = tuned["test_frame"]
    assert tf["default"]["ewrc_config"] == DEFAULT_EWRC
    assert tf["tuned"]["ewrc_config"] == tuned["tuned"]
    # Both are scored against the same raw pass.
    assert tf["default"]["raw"] == tf["tuned"]["raw"]


def test_loop_scores_match_ffpm_loop(tuned):
    (row,) = tuned["loop"]
    (cell,) = loop_eval.run_cells(["p-law"], [15], episodes=1, progress=False)
    assert row["ffpm"]["per_axis_mae_n"] == pytest.approx(cell["ffpm"]["per_axis_mae_n"], abs=1e-12)
    assert row["ewrc_default"]["per_axis_mae_n"] == pytest.approx(
        cell["ffpm_ewrc"]["per_axis_mae_n"], abs=1e-12
    )
    assert row["ewrc_tuned"]["n_steps"] == cell["n_steps"]


def test_report_names_the_parameters(tuned, tmp_path_factory):
    from tactile_gym.ffpm.ewrc_tune import format_report

    md = format_report(tuned)
    t = tuned["tuned"]
    assert f"- tuned: alpha {t['alpha']}, horizon {t['horizon']}, beta {t['beta']}" in md
    assert "| p-law | line | 15 |" in md and "all cells pooled" in md


def test_committed_report_is_its_json_formatted():
    from pathlib import Path

    from tactile_gym.ffpm.ewrc_tune import format_report

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    r = json.loads((root / "ewrc_tune.json").read_text(encoding="utf-8"))
    assert format_report(r) == (root / "ewrc_tune.md").read_text(encoding="utf-8")


def test_an_unknown_sensor_build_is_refused_before_any_work(tmp_path, capsys):
    code = ewrc_tune.main(["--data", str(tmp_path / "none"), "--sensor", "tactip-v9"])
    assert code == 2
    err = capsys.readouterr().err
    assert "tactip-v9" in err and "tactip-v2" in err
    assert not any(tmp_path.iterdir())
