"""Golden tests: the report formatters give, byte for byte, the text they gave before the
reporting refactor (inputs and texts made by ``tests/fixtures/golden/make_golden.py``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "fixtures" / "golden"
sys.path.insert(0, str(GOLDEN))

import make_golden  # noqa: E402


def test_ewrc_eval_report_text_is_unchanged() -> None:
    from tactile_gym.ffpm import ewrc_eval as E

    result = json.loads((GOLDEN / "ewrc_result.json").read_text())
    assert E.format_report(result) == (GOLDEN / "ewrc_report.md").read_text()


def test_ewrc_shift_report_text_is_the_committed_one() -> None:
    from tactile_gym.ffpm import ewrc_shift as S

    result = json.loads((ROOT / "docs" / "results" / "ewrc_shift.json").read_text())
    assert S.format_report(result) == (ROOT / "docs" / "results" / "ewrc_shift.md").read_text()


def test_ffpm_report_text_is_unchanged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("onnxruntime")
    text = make_golden.ffpm_report_text(tmp_path, monkeypatch)
    assert text == (GOLDEN / "ffpm_report.md").read_text()
