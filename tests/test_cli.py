"""The ``tactile-gym`` CLI: ``run`` and ``bench``, and lazily mounted commands."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import types
from pathlib import Path

import pytest

import tactile_gym
from tactile_gym import cli

REQUIRED = {"rmse_n", "mae_n", "max_abs_err_n", "contact_loss_s"}


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tactile_gym", *args], capture_output=True, text=True, timeout=300
    )


def test_help_lists_every_command() -> None:
    proc = run_cli("--help")
    assert proc.returncode == 0, proc.stderr
    for name in (
        "run",
        "bench",
        "compare",
        "train-policy",
        "train-ffpm",
        "eval-ffpm",
        "dataset",
        "ewrc-eval",
        "ewrc-shift",
    ):
        assert name in proc.stdout


def test_console_script_is_installed() -> None:
    script = Path(sys.executable).parent / "tactile-gym"
    assert script.exists()
    proc = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "tactile_gym" in proc.stdout


def test_run_json_and_plot(tmp_path: Path) -> None:
    plot = tmp_path / "force.png"
    proc = run_cli(
        "run",
        "--controller",
        "admittance",
        "--env",
        "NutTrack-v0",
        "--speed-pct",
        "5",
        "--obs",
        "ft",
        "--seed",
        "1",
        "--json",
        "--plot",
        str(plot),
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    assert REQUIRED <= record.keys()
    assert (
        record["controller"] == "admittance"
        and record["speed_mm_s"] == 50.0
        and record["obs"] == "ft"
    )
    assert all(isinstance(record[k], float) for k in REQUIRED)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_engines_agree() -> None:
    lines = []
    for engine in ("rust", "python"):
        proc = run_cli(
            "run",
            "--env",
            "tactile_gym/CircleSlide-v0",
            "--speed-pct",
            "15",
            "--json",
            "--engine",
            engine,
        )
        assert proc.returncode == 0, proc.stderr
        lines.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    for key in REQUIRED | {"steps", "within_band_share"}:
        assert lines[0][key] == lines[1][key], key


def test_run_reports_bad_arguments() -> None:
    proc = run_cli("run", "--speed-pct", "80")
    assert proc.returncode == 2 and "speed_pct" in proc.stderr
    proc = run_cli("run", "--controller", "bang-bang")
    assert proc.returncode == 2 and "bang-bang" in proc.stderr and "controller" in proc.stderr


def test_project_errors_become_one_line(tmp_path: Path) -> None:
    proc = run_cli(
        "dataset", "--out", str(tmp_path / "d"), "--val-frac", "0.5", "--test-frac", "0.6"
    )
    assert proc.returncode == 2, proc.stderr
    assert (
        proc.stderr.strip()
        == "tactile-gym dataset: error: val_frac=0.5, test_frac=0.6: each in [0, 1), sum < 1"
    )
    assert not (tmp_path / "d").exists()
    # The module's own entry point (what scripts/ffpm_runs.sh calls) does the same.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "tactile_gym.ffpm.record",
            "--out",
            str(tmp_path / "d"),
            "--val-frac",
            "0.5",
            "--test-frac",
            "0.6",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and proc.stderr.strip().startswith(
        "python -m tactile_gym.ffpm.record: error: val_frac=0.5"
    )


def test_bench_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.md"
    proc = run_cli(
        "bench", "--steps", "40", "--sizes", "2", "--modes", "ft", "--json", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert "| Target | Obs | Envs | Steps/s |" in proc.stdout
    assert "| vector env (TactileForceVectorEnv) | ft | 2 |" in out.read_text()
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    targets = {(r["target"].split(" (")[0], r["envs"]) for r in record["results"]}
    assert {("single env", 1), ("vector env", 2), ("raw Rust VecEnv", 2)} <= targets
    assert all(r["steps_per_s"] > 0 for r in record["results"])


def test_lazy_command_missing_module(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ghost = cli.LazyCommand(
        "ghost", "tactile_gym.no_such_module", "a command whose module is missing"
    )
    monkeypatch.setattr(cli, "LAZY", (*cli.LAZY, ghost))
    assert cli.main(["ghost", "--anything"]) == 2
    assert "not available" in capsys.readouterr().err


def test_lazy_command_runs_its_module(monkeypatch: pytest.MonkeyPatch) -> None:
    mod = types.ModuleType("tactile_gym_fake_cmd")
    seen: dict[str, object] = {}

    def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
        p = sub.add_parser("fake")
        p.add_argument("--n", type=int, required=True)
        return p

    def run(args: argparse.Namespace) -> int:
        seen["n"] = args.n
        return 0

    mod.add_parser, mod.run = add_parser, run  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "tactile_gym_fake_cmd", mod)
    monkeypatch.setattr(
        cli, "LAZY", (*cli.LAZY, cli.LazyCommand("fake", "tactile_gym_fake_cmd", "fake"))
    )
    assert cli.main(["fake", "--n", "3"]) == 0 and seen == {"n": 3}
    # Its --help and argument errors come from the module's own parser.
    with pytest.raises(SystemExit):
        cli.main(["fake"])


def test_module_main_records_the_command_and_maps_errors(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    seen: dict[str, object] = {}

    def run(args: argparse.Namespace) -> int:
        seen["line"] = getattr(args, "command_line", None)
        if args.n < 0:
            raise tactile_gym.ConfigError("invalid config field `n`: negative")
        return 0

    def add_arguments(p: argparse.ArgumentParser) -> None:
        p.add_argument("--n", type=int, default=1)
        p.set_defaults(func=run)

    monkeypatch.setattr(sys, "argv", ["x.py", "--n", "3"])
    assert cli.module_main("pkg.mod", add_arguments, None, "doc") == 0
    assert seen["line"] == "python -m pkg.mod --n 3"
    assert cli.module_main("pkg.mod", add_arguments, ["--n", "-1"], "doc") == 2
    assert seen["line"] is None  # called with argv: no shell command line to record
    assert (
        capsys.readouterr().err.strip()
        == "python -m pkg.mod: error: invalid config field `n`: negative"
    )


def test_recorded_args_is_json_ready_without_dispatch_entries() -> None:
    from tactile_gym.commands.options import recorded_args

    ns = argparse.Namespace(
        out=Path("runs/x"), seed=3, func=print, command_line="python -m m", speeds=[20.0]
    )
    record = recorded_args(ns)
    assert record == {"out": "runs/x", "seed": 3, "speeds": [20.0]}
    json.dumps(record)  # every value serialises
