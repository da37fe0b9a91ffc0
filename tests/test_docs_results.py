"""The README's results table is the benchmark report's headline, not a hand copy of it."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _table_after(text: str, marker: str) -> list[str]:
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if marker in line)
    rows = []
    for line in lines[start + 1 :]:
        if line.startswith("|"):
            rows.append(line)
        elif rows:
            break
    return rows


def test_readme_headline_is_the_benchmark_reports() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    report = (ROOT / "docs" / "results" / "benchmark_v1.md").read_text(encoding="utf-8")
    quoted = _table_after(readme, "benchmark_v1 headline: start")
    made = _table_after(report, "## Headline")
    assert quoted and quoted == made
