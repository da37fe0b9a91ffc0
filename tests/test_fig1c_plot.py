"""ffpm.fig1c_plot: the Fig. 1c figure from fig1c_check JSON, and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tactile_gym.errors import ConfigError
from tactile_gym.ffpm.fig1c_plot import load_series, main


def _check_json(tmp_path: Path) -> Path:
    rows = {
        str(v): {
            "true_fz": {"std_n": 1.3},
            "cnn": {"mae_fz_n": 0.3 + v / 1e3, "ssim_fz": 0.8, "ssim_fz_distance": 0.95 - v / 1e3},
            "ffpm_t4": {"mae_fz_n": 0.2, "ssim_fz": 0.9, "ssim_fz_distance": 0.97},
        }
        for v in (150, 20, 50)
    }
    path = tmp_path / "fig1c.json"
    path.write_text(json.dumps(rows))
    return path


def test_series_are_read_per_speed_in_order(tmp_path: Path) -> None:
    src = _check_json(tmp_path)
    s = load_series(f"CNN={src}:cnn")
    assert s.label == "CNN" and s.speeds == [20.0, 50.0, 150.0]
    assert s.ssim == pytest.approx([0.93, 0.90, 0.80]) and s.mae_n[-1] == pytest.approx(0.45)
    assert load_series(f"CNN={src}:cnn", time_window=True).ssim == [0.8, 0.8, 0.8]


def test_the_figure_is_written_and_not_overwritten(tmp_path: Path) -> None:
    src, out = _check_json(tmp_path), tmp_path / "fig.png"
    main(["--out", str(out), "--series", f"CNN={src}:cnn", "--series", f"FFPM={src}:ffpm_t4"])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = out.read_bytes()
    assert main(["--out", str(out), "--series", f"CNN={src}:cnn"]) == 2
    assert out.read_bytes() == before


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("no-equals-sign", "LABEL=PATH:MODEL"),
        ("CNN=path-without-model", "LABEL=PATH:MODEL"),
        ("CNN=/no/such/file.json:cnn", "cannot read"),
        ("CNN={src}:mamba", "no model 'mamba'"),
    ],
)
def test_bad_series_name_the_problem(
    tmp_path: Path, spec: str, match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _check_json(tmp_path)
    with pytest.raises(ConfigError, match=match) as err:
        load_series(spec.format(src=src))
    assert err.value.field == "series"  # type: ignore[attr-defined]
    out = tmp_path / "never.png"
    capsys.readouterr()
    assert main(["--out", str(out), "--series", spec.format(src=src)]) == 2
    # One line naming the problem, no traceback.
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("python -m tactile_gym.ffpm.fig1c_plot: error: ") and match in line
    assert not out.exists()
