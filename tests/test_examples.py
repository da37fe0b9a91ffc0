"""Each example runs in a subprocess and ends with its one-line result (rapier's test_examples)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
LAST_LINE = re.compile(r"^mean \|F - Fd\| = (\d+\.\d{3}) N$")


@pytest.mark.parametrize(
    ("script", "args"), [("random_agent.py", ["--steps", "300"]), ("pid_admittance.py", [])]
)
def test_example(script: str, args: list[str]) -> None:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    m = LAST_LINE.match(last)
    assert m, f"last line {last!r} is not 'mean |F - Fd| = X.XXX N'"
    err = float(m.group(1))
    assert 0.0 < err < 20.0
    if script == "pid_admittance.py":
        assert err < 0.5, (
            "the PID-VA baseline should track 2 N well at 2 % speed with the oracle force"
        )


def test_every_example_is_tested() -> None:
    assert {p.name for p in EXAMPLES.glob("*.py")} == {"random_agent.py", "pid_admittance.py"}
