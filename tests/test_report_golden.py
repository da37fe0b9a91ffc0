"""Golden tests: the report formatters give, byte for byte, the text they gave before the
reporting refactor (inputs and texts made by ``tests/fixtures/golden/make_golden.py``).

The ``report ffpm`` text scores the committed ONNX models, and ONNX Runtime picks its kernels by
CPU (AVX2 or AVX-512), whose last float bits differ: there a printed number may differ from the
golden one by one unit in its last digit, and nothing else may (``_same_but_last_digits``)."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "fixtures" / "golden"
sys.path.insert(0, str(GOLDEN))

import make_golden  # noqa: E402

_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def _same_but_last_digits(text: str, golden: str) -> list[str]:
    """Where ``text`` and ``golden`` differ other than by one unit in a number's last printed
    digit (same digits after the point): a line per place, empty when they agree."""
    parts, gold = _NUMBER.split(text), _NUMBER.split(golden)
    nums, gold_nums = _NUMBER.findall(text), _NUMBER.findall(golden)
    if parts != gold or len(nums) != len(gold_nums):
        return ["the text around the numbers differs"]
    bad = []
    for a, b in zip(nums, gold_nums, strict=True):
        decimals = len(a.partition(".")[2])
        same_format = decimals == len(b.partition(".")[2])
        if not same_format or abs(float(a) - float(b)) > 1.5 * 10.0**-decimals:
            bad.append(f"{a} where the golden text has {b}")
    return bad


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
    assert _same_but_last_digits(text, (GOLDEN / "ffpm_report.md").read_text()) == []


def test_the_golden_comparison_allows_only_last_digit_flips() -> None:
    assert _same_but_last_digits("| 20.3636 | -1.25 |", "| 20.3637 | -1.25 |") == []
    assert _same_but_last_digits("| 20.3635 |", "| 20.3637 |") == [
        "20.3635 where the golden text has 20.3637"
    ]
    assert _same_but_last_digits("| 20.364 |", "| 20.3637 |") != []
    assert _same_but_last_digits("| 20.3637 N |", "| 20.3637 |") != []
    assert _same_but_last_digits("| 1 | 2 |", "| 1 |") != []
