"""`tactile-gym dataset-coverage`: the shares are right on a synthetic case, states come from
force traces as documented, and the command runs end to end on a tiny dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_gym.ffpm import coverage as cov
from tactile_gym.ffpm import coverage_report, record


def _states(name, fz, rate=None, shear=None, speed=None):
    n = len(fz)
    return cov.StateSet(
        name,
        {
            "fz_n": np.asarray(fz, float),
            "dfz_dt_n_s": np.zeros(n) if rate is None else np.asarray(rate, float),
            "shear_n": np.zeros(n) if shear is None else np.asarray(shear, float),
            "speed_mm_s": np.full(n, 50.0) if speed is None else np.asarray(speed, float),
        },
    )


def test_shares_on_a_synthetic_case():
    data = _states("data", np.linspace(0.5, 6.0, 1000))
    # Half the visited states inside the data, half at 10-12 N where it has none.
    visited = _states("ctl", np.r_[np.linspace(1, 5, 50), np.linspace(10, 12, 50)])
    row = cov.coverage_row(data, visited)
    assert row["n_states"] == 100
    assert row["fz_n"]["in_range"] == 0.5 and row["fz_n"]["in_bins_with_data"] == 0.5
    assert row["fz_n"]["visited_range"] == [1.0, 12.0]
    assert row["speed_mm_s"]["in_range"] == 1.0
    assert row["joint_fz_rate_in_bins_with_data"] == 0.5


def test_joint_bins_need_force_and_rate_together():
    # The data has each force and each rate, but never a high force with a high rate.
    data = _states("data", [1.0] * 50 + [8.0] * 50, rate=[400.0] * 50 + [0.0] * 50)
    visited = _states("ctl", [8.0] * 10, rate=[400.0] * 10)
    row = cov.coverage_row(data, visited)
    assert row["fz_n"]["in_bins_with_data"] == 1.0
    assert row["dfz_dt_n_s"]["in_bins_with_data"] == 1.0
    assert row["joint_fz_rate_in_bins_with_data"] == 0.0


def test_min_count_and_values_beyond_the_bins():
    data = _states("data", [2.0] * 3 + [100.0])
    visited = _states("ctl", [2.0, 2.0, 200.0, 300.0])
    # 100 N and 300 N share the last bin; at min_count 2 only the 2 N bin (3 states) counts.
    assert cov.coverage_row(data, visited, 1)["fz_n"]["in_bins_with_data"] == 1.0
    assert cov.coverage_row(data, visited, 2)["fz_n"]["in_bins_with_data"] == 0.5
    assert cov.coverage_row(data, visited, 1)["fz_n"]["in_range"] == 0.5


def test_states_from_force_rates_and_shear():
    f = np.array([[0.0, 0.0, 1.0], [3.0, 4.0, 2.0], [0.0, 0.0, 1.5]])
    s = cov.states_from_force(f, np.array([0.0, 0.02, 0.04]), 20.0)
    assert s.values["fz_n"].tolist() == [2.0, 1.5]
    assert s.values["dfz_dt_n_s"] == pytest.approx([50.0, -25.0])
    assert s.values["shear_n"].tolist() == [5.0, 0.0]
    assert s.values["speed_mm_s"].tolist() == [20.0, 20.0]


def test_benchmark_controllers_are_the_benchmarks_plus_two():
    names = coverage_report.benchmark_controllers()
    assert "pid-va@ffpm_ewrc" in names and "force-pi@ft" in names and "p-law" in names
    from tactile_gym.ffpm.record_drivers import shipped_policy_cards

    cards = list(shipped_policy_cards())
    assert len(cards) >= 3 and names[9:-2] == cards
    assert len(names) == 9 + len(cards) + 2


def test_command_on_a_tiny_dataset(tmp_path):
    data = tmp_path / "d"
    record.record_dataset(
        data, ("line",), (150,), episodes=1, resolution=32, progress=False, command="t",
        config={"trajectory": {"line_length_m": 0.12, "line_start_m": [-0.06, 0.0]}},
    )  # fmt: skip
    out_md, out_json = tmp_path / "c.md", tmp_path / "c.json"
    code = coverage_report.main(
        [
            "--data", str(data), "--controllers", "p-law",
            "--speeds-pct", "15", "--report", str(out_md), "--json", str(out_json), "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    r = json.loads(out_json.read_text())
    (d,) = r["datasets"]
    assert d["name"] == "d" and d["rows"][0]["controller"] == "p-law"
    share = d["rows"][0]["fz_n"]["in_bins_with_data"]
    assert 0.0 < share <= 1.0
    assert "| p-law |" in out_md.read_text()
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_command_refuses_a_bad_controller(tmp_path, capsys):
    code = coverage_report.main(["--data", str(tmp_path), "--controllers", "warp"])
    assert code != 0 and "warp" in capsys.readouterr().err


def test_committed_report_is_its_json_formatted():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    r = json.loads((root / "dataset_coverage.json").read_text(encoding="utf-8"))
    assert coverage_report.format_report(r) == (root / "dataset_coverage.md").read_text(
        encoding="utf-8"
    )
    assert [d["name"] for d in r["datasets"]] == ["sim64_legacy", "sim64_coverage"]
    assert (root / r["figure"]).is_file()
