"""`tactile-gym ffpm-loop`: the estimates made alongside one run are the env's own, the scores
are what they say on a synthetic case, and the command runs one short episode end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_gym.errors import ConfigError
from tactile_gym.ffpm import loop_controllers as lc
from tactile_gym.ffpm import loop_eval as le
from tactile_gym.ffpm import loop_report
from tactile_gym.ffpm import record_drivers as rd
from tactile_gym.ffpm.record_drivers import Rollout


def test_replayed_estimates_are_the_envs_own():
    # A law reading the env's FFPM (raw) and FFPM + EWRC estimates: the replay from the frames
    # and F/T readings gives the same numbers, bit for bit.
    cells = le.run_cells(
        ["pid-va@ffpm", "pid-va@ffpm_ewrc"], [15], episodes=1, max_steps=120, progress=False
    )
    for c in cells:
        assert c["replica_max_abs_diff_n"] == 0.0, c["controller"]
        assert c["n_steps"] == 120
        for name in le.ESTIMATORS:
            mae = c[name]["per_axis_mae_n"]
            assert len(mae) == 3 and all(np.isfinite(mae)) and mae[2] > 0


class _Constant:
    """A stand-in raw estimator: F_p = (0, 0, frame number) after each frame."""

    def run_sequence(self, frames, ft):
        return np.column_stack([np.zeros(len(frames)), np.zeros(len(frames)), np.arange(len(ft))])


def _rollout(true_z, ticks):
    n = len(true_z)
    rows = {
        "force_true": np.column_stack([np.zeros(n), np.zeros(n), true_z]),
        "force_estimate": np.zeros((n, 3)),
        "wrench_measured": np.zeros((n, 6)),
        "camera_ticked": np.asarray(ticks, bool),
    }
    return Rollout(rows, np.zeros((int(np.sum(ticks)), 3, 2, 2), np.uint8), False, True)


def test_estimates_hold_between_frames_and_bands_score_the_true_load():
    roll = _rollout([2.0, 0.0, 0.0, 0.5, 6.0, 6.0], [1, 0, 1, 0, 1, 0])
    est = le.estimates(roll, _Constant())
    assert est["ffpm"][:, 2].tolist() == [0, 0, 1, 1, 2, 2]
    cell = le.cell_scores([roll], [{"ffpm": est["ffpm"], "ffpm_ewrc": est["ffpm"]}])
    s = cell["ffpm"]
    # Rows 1-5 are scored: errors in z are -0, 1, 0.5, -4, -4.
    assert s["per_axis_mae_n"][2] == pytest.approx((0 + 1 + 0.5 + 4 + 4) / 5)
    assert s["out_of_contact"] == {
        "n_steps": 2,
        "bias_z_n": 0.5,
        "mae_z_n": 0.5,
        "mean_estimate_z_n": 0.5,
    }
    assert s["light"]["n_steps"] == 1 and s["light"]["bias_z_n"] == 0.5
    assert s["above_5n"]["mae_z_n"] == 4.0
    assert le.targets_met(cell, "ffpm") == {"mae": False, "out_of_contact": False}
    # Pooling two copies of one cell changes nothing.
    assert le.pooled([cell, cell], "ffpm")["per_axis_mae_n"] == pytest.approx(s["per_axis_mae_n"])


def test_a_rollout_must_start_on_a_frame():
    with pytest.raises(ValueError, match="row 0"):
        le.estimates(_rollout([1.0, 1.0], [0, 1]), _Constant())


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("pid-va@warp", "warp"),
        ("p-law@ft", "only a built-in law"),
        ("nope", "'nope'"),
        ("p-law:0", "P gain"),
        ("p-law:fast", "P gain"),
        ("p-law:nan", "P gain"),
    ],
)
def test_bad_controller_specs_are_named(spec, match):
    with pytest.raises(ConfigError, match=match):
        lc.parse_controller(spec)


def test_p_law_gain_from_the_spec():
    assert lc.parse_controller("p-law").gain_m_s_n == lc.P_LAW_GAIN_M_S_N == 0.05
    assert lc.parse_controller("p-law:0.02").gain_m_s_n == 0.02


def test_default_controllers_cover_laws_policies_p_law_and_random_velocity():
    names = lc.default_controllers()
    assert {"pid-va", "admittance", "force-pi", "p-law", "random-velocity"} <= set(names)
    assert {"ppo-residual-fs4-oracle", "ppo-residual-fs4-ft"} <= set(names)
    assert all(lc.parse_controller(n) for n in names)


def test_command_runs_one_short_episode(tmp_path, capsys):
    out_json, out_md = tmp_path / "loop.json", tmp_path / "loop.md"
    code = loop_report.main(
        [
            "--controllers", "p-law,ppo-residual-fs4-oracle", "--speeds-pct", "15",
            "--episodes", "1", "--max-steps", "60", "--json", str(out_json),
            "--report", str(out_md), "--quiet", "--note", "a test note",
        ]
    )  # fmt: skip
    assert code == 0
    r = json.loads(out_json.read_text())
    assert [c["controller"] for c in r["cells"]] == ["p-law", "ppo-residual-fs4-oracle"]
    assert r["cells"][1]["obs_mode"] == "oracle" and r["cells"][0]["n_steps"] == 60
    md = out_md.read_text()
    assert "| p-law | oracle |" in md and "a test note" in md and "| 15 |" in md
    assert (tmp_path / "loop.png").stat().st_size > 1000
    assert "p-law" in capsys.readouterr().out


def test_command_refuses_a_bad_controller_before_running(tmp_path, capsys):
    code = loop_report.main(["--controllers", "warp-drive", "--json", str(tmp_path / "x.json")])
    assert code != 0 and "warp-drive" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_committed_report_is_its_json_formatted():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    r = json.loads((root / "ffpm_loop.json").read_text(encoding="utf-8"))
    assert loop_report.format_report(r) == (root / "ffpm_loop.md").read_text(encoding="utf-8")
    # Every law and reference controller is in it; the policies are those shipped when it was
    # made (cards shipped since are run by `loop_report --controllers NAME`, not yet committed).
    in_report = {c["controller"] for c in r["cells"]}
    assert in_report <= set(lc.default_controllers())
    assert set(lc.default_controllers()) - in_report <= set(rd.shipped_policy_cards())
    assert (root / r["figure"]).is_file()


def test_the_sensor_build_changes_the_images_and_nothing_else():
    v1 = lc.rollout("p-law", "line", 10, seed=3, max_steps=40)
    v2 = lc.rollout("p-law", "line", 10, seed=3, max_steps=40, sensor="tactip-v2")
    assert np.array_equal(v1.rows["force_true"], v2.rows["force_true"])
    assert np.array_equal(v1.rows["wrench_measured"], v2.rows["wrench_measured"])
    assert v1.frames.shape == v2.frames.shape and not np.array_equal(v1.frames, v2.frames)


def test_an_unknown_sensor_build_is_refused_before_any_episode():
    with pytest.raises(ConfigError, match="tactip-v9"):
        le.run_cells(["p-law"], [10], episodes=1, sensor="tactip-v9", progress=False)


def test_committed_v2_loop_report_is_its_json_formatted():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    r = json.loads((root / "ffpm_loop_v2.json").read_text(encoding="utf-8"))
    assert r["header"]["sensor"] == "tactip-v2"
    assert loop_report.format_report(r) == (root / "ffpm_loop_v2.md").read_text(encoding="utf-8")
