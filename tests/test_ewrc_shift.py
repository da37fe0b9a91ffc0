"""EWRC on other sensor units (tactile_gym.ffpm.ewrc_shift): overrides, CLI, and a small study."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from tactile_gym.config import default_config
from tactile_gym.errors import ConfigError
from tactile_gym.ffpm import ewrc_shift as S
from tactile_gym.ffpm.dataset import load_dataset

TINY = Path(__file__).parent / "fixtures" / "ffpm" / "ffpm_t4.onnx"


def test_skin_overrides_scale_normal_and_shear_stiffness() -> None:
    nominal = default_config()["tactip"]
    got = S.skin_overrides(0.15)["tactip"]
    assert set(got) == set(S.SCALED_FIELDS)
    for k in S.SCALED_FIELDS:
        assert got[k] == pytest.approx(1.15 * nominal[k])
    assert S.skin_overrides(0.0)["tactip"] == {k: float(nominal[k]) for k in S.SCALED_FIELDS}
    with pytest.raises(ConfigError, match="shift"):
        S.skin_overrides(-0.6)


def test_bad_study_arguments_fail_before_recording(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="episodes"):
        S.shift_study(TINY, tmp_path, S.ShiftStudy([0.0], episodes=2))
    with pytest.raises(ConfigError, match="shift"):
        S.shift_study(TINY, tmp_path, S.ShiftStudy([0.0, 2.0]))
    assert not any(tmp_path.iterdir())


def test_cli_parses_and_refuses_bad_shifts() -> None:
    parser = argparse.ArgumentParser()
    S.add_parser(parser.add_subparsers(dest="cmd"))
    a = parser.parse_args(["ewrc-shift", "--shifts=-0.1,0,0.2"])  # = : the list starts with a minus
    assert (
        a.func is S.run
        and a.shifts == [-0.1, 0.0, 0.2]
        and a.out == Path("docs/results/ewrc_shift.md")
    )
    for bad in ("x", "0.1,2", ""):
        with pytest.raises(SystemExit):
            parser.parse_args(["ewrc-shift", "--shifts", bad])


def test_small_study_records_each_unit_and_writes_the_report(tmp_path: Path) -> None:
    out = tmp_path / "ewrc_shift.md"
    result = S.build_report(
        TINY,
        out,
        tmp_path / "units",
        S.ShiftStudy([0.0, 0.2], episodes=3, seed=4, trajectories=("line",), speeds_mm_s=(150.0,)),
        progress=False,
        command="test",
    )
    rows = result["rows"]
    assert [r["shift"] for r in rows] == [0.0, 0.2]
    nominal = default_config()["tactip"]["calib_force_n"]
    for r in rows:
        ds = load_dataset(r["data"])
        assert ds.manifest["config"]["tactip"]["calib_force_n"] == pytest.approx(
            nominal * (1 + r["shift"])
        )
        assert len(list(ds.episodes("val"))) >= 1 and len(list(ds.episodes("test"))) >= 1
        assert r["n_test_frames"] > 0 and len(r["default"]["cut_pct"]) == 3
    # Same seed for every unit: the same episodes (force profiles), so only the skin differs.
    a, b = (next(load_dataset(r["data"]).episodes("test")) for r in rows)
    assert a.seed == b.seed
    assert (a.frames != b.frames).any()
    text = out.read_text()
    assert "| +20 % |" in text and "| +0 % |" in text and "Command: `test`" in text
    assert (tmp_path / "ewrc_shift" / "ewrc_shift.png").stat().st_size > 0
    assert json.loads(out.with_suffix(".json").read_text())["rows"][1]["shift"] == 0.2
