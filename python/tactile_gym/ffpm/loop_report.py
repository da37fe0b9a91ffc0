"""``tactile-gym ffpm-loop``: the force model's closed-loop accuracy, as a JSON file and a
markdown report (``docs/results/ffpm_loop.md``) with one PNG.

The scoring is :mod:`tactile_gym.ffpm.loop_eval` (how the FFPM and FFPM + EWRC estimates are
made alongside one run, what is scored); the controllers are
:mod:`tactile_gym.ffpm.loop_controllers`.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tactile_gym.commands.options import (
    add_seed_option,
    add_speeds_pct_option,
    comma_list,
    json_object,
    positive_int,
)
from tactile_gym.commands.subcommand import entry_points, recorded_command
from tactile_gym.reporting import produced_by

from . import loop_eval as le


def _f(x: float | None, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _axes(v: Sequence[float]) -> str:
    return " / ".join(f"{x:.2f}" for x in v)


def _cell_row(label: Sequence[str], c: Mapping[str, Any]) -> str:
    f, e = c["ffpm"], c["ffpm_ewrc"]
    cols = [
        *label,
        f"{c['n_steps']} ({c.get('terminated', 0)})",
        _axes(f["per_axis_mae_n"]),
        _axes(e["per_axis_mae_n"]),
        f"{_f(f['out_of_contact']['mean_estimate_z_n'], 2)} / "
        f"{_f(e['out_of_contact']['mean_estimate_z_n'], 2)}",
        f"{_f(f['light']['bias_z_n'], 2)} / {_f(e['light']['bias_z_n'], 2)}",
        f"{_f(f['above_5n']['mae_z_n'], 2)} / {_f(e['above_5n']['mae_z_n'], 2)}",
    ]
    return "| " + " | ".join(cols) + " |"


_HEAD = (
    "steps (ended early) | FFPM MAE x / y / z (N) | FFPM + EWRC MAE x / y / z (N) | "
    "out of contact: mean F_z estimate, FFPM / EWRC (N) | light load (0.05–1 N): F_z bias, "
    "FFPM / EWRC (N) | above 5 N: F_z MAE, FFPM / EWRC (N) |"
)


def _table(first: Sequence[str], rows: list[str]) -> list[str]:
    head = "| " + " | ".join(first) + " | " + _HEAD
    sep = "|" + "---|" * (len(first) + 6)
    return [head, sep, *rows]


def format_report(r: Mapping[str, Any]) -> str:
    """The markdown report of an ``ffpm-loop`` result."""
    cells = r["cells"]
    h = r["header"]
    lines = [
        "# FFPM in the loop: estimate accuracy under other controllers",
        "",
        f"{produced_by(h['command'], h, h['wall_s'])} Model: `{h['model']}` (sha256 "
        f"`{h['model_sha256'][:12]}`); sensor build `{h.get('sensor', 'tactip-v1')}`; EWRC "
        f"settings: `{h['ewrc']}`.",
        "",
        *h.get("notes", []),
        "",
        "How it is measured (`tactile_gym.ffpm.loop_eval`): each controller drives on the TRUE "
        "force (a policy on its own observation); the shipped FFPM and FFPM + EWRC estimate "
        "alongside, computed from the same run as the env computes them (the Rust streaming "
        "estimator over the episode's frames, the Rust EWRC observer replayed at control rate; "
        "checked against the env's own estimate where the controller observes it: max "
        f"difference {_f(h['replica_max_abs_diff_n'], 12)} N). Every control row after the "
        f"reset is scored. Targets (issue 17): MAE ≤ {le.TARGET_MAE_N} N on every axis, "
        f"|F_z estimate| < {le.TARGET_OUT_OF_CONTACT_N} N out of contact.",
        "",
        "## Per controller, all speeds and tracks pooled",
        "",
        *_table(
            ["controller", "observes"],
            [
                _cell_row([name, by[0]["obs_mode"]], _pooled_cell(by))
                for name, by in _by_controller(cells).items()
            ],
        ),
        "",
        f"Cells meeting the MAE target: FFPM {_count(cells, 'ffpm')} of {len(cells)}, "
        f"FFPM + EWRC {_count(cells, 'ffpm_ewrc')} of {len(cells)}.",
        "",
        "## Per cell",
        "",
        *_table(
            ["controller", "track", "speed %"],
            [_cell_row([c["controller"], c["track"], f"{c['speed_pct']:g}"], c) for c in cells],
        ),
    ]
    if r.get("figure"):
        lines += ["", f"![F_z MAE per controller and speed]({r['figure']})"]
    return "\n".join(lines) + "\n"


def _by_controller(cells: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = {}
    for c in cells:
        out.setdefault(c["controller"], []).append(c)
    return out


def _pooled_cell(cells: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return {
        "n_steps": sum(c["n_steps"] for c in cells),
        "terminated": sum(c["terminated"] for c in cells),
        **{name: le.pooled(cells, name) for name in le.ESTIMATORS},
    }


def _count(cells: Sequence[Mapping[str, Any]], name: str) -> int:
    return sum(bool(c["targets"][name]["mae"]) for c in cells)


def plot_cells(cells: Sequence[Mapping[str, Any]], path: Path) -> None:
    """F_z MAE against speed, one line per controller, FFPM solid and FFPM + EWRC dashed
    (tracks pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (name, by) in enumerate(_by_controller(cells).items()):
        speeds = sorted({c["speed_pct"] for c in by})
        for est, style in (("ffpm", "-"), ("ffpm_ewrc", "--")):
            ys = [
                le.pooled([c for c in by if c["speed_pct"] == v], est)["per_axis_mae_n"][2]
                for v in speeds
            ]
            label = name if est == "ffpm" else None
            ax.plot(speeds, ys, style, color=f"C{i % 10}", marker="o", label=label)
    ax.axhline(le.TARGET_MAE_N, color="k", lw=0.8, ls=":", label="target 0.15 N")
    ax.set(xlabel="sliding speed (% of 1000 mm/s)", ylabel="F_z MAE (N)", yscale="log")
    ax.set_title("FFPM (solid) and FFPM + EWRC (dashed) in the loop")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controllers",
        type=comma_list(str),
        default=None,
        help="comma list of controller specs (default: every built-in law on the true force, "
        "every shipped policy, p-law, random-velocity; LAW@MODE reads MODE's force)",
    )
    add_speeds_pct_option(p)
    p.add_argument(
        "--tracks",
        type=comma_list(str, ("line", "circle")),
        default=["line"],
        help="line, circle or both (default line)",
    )
    p.add_argument("--episodes", type=positive_int, default=2, help="episodes per cell")
    add_seed_option(p, "reset seed of episode i: seed + i, the same for every controller")
    p.add_argument("--model", type=Path, default=None, help="FFPM NAME.onnx (default shipped)")
    p.add_argument(
        "--sensor",
        default=None,
        help="sensor build every env runs (tactip-v1, tactip-v2, tactip-v3; default the env's, "
        "tactip-v1): score a model trained on another build's frames",
    )
    p.add_argument(
        "--ewrc", type=json_object("--ewrc"), default=None, help="EWRC settings over the defaults"
    )
    p.add_argument("--max-steps", type=positive_int, default=None, help="cap per episode")
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    p.add_argument("--report", type=Path, default=None, help="write the markdown report here")
    p.add_argument("--note", action="append", default=[], help="a line for the report header")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def build(args: argparse.Namespace) -> dict[str, Any]:
    """Runs the cells ``args`` ask for; the whole result with its provenance header."""
    from tactile_gym.reporting import git_commit, machine_info, sha256_file, utc_now

    from . import loop_controllers as lc
    from .ewrc_common import ewrc_config

    t0 = time.perf_counter()
    model = args.model or le._default_model()
    cells = le.run_cells(
        args.controllers or lc.default_controllers(),
        args.speeds_pct,
        tracks=args.tracks,
        episodes=args.episodes,
        seed=args.seed,
        model_path=model,
        ewrc=args.ewrc,
        max_steps=args.max_steps,
        sensor=args.sensor,
        progress=not args.quiet,
    )
    diffs = [c["replica_max_abs_diff_n"] for c in cells if c["replica_max_abs_diff_n"] is not None]
    m = machine_info()
    header = {
        "command": recorded_command(args),
        "seed": args.seed,
        "commit": git_commit(),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": utc_now().strftime("%Y-%m-%d %H:%M UTC"),
        "wall_s": time.perf_counter() - t0,
        "model": str(model),
        "model_sha256": sha256_file(model),
        "sensor": args.sensor or "tactip-v1",
        "ewrc": ewrc_config(**(args.ewrc or {})),
        "replica_max_abs_diff_n": max(diffs) if diffs else None,
        "notes": list(args.note),
    }
    return {"header": header, "cells": cells}


def run(args: argparse.Namespace) -> int:
    r = build(args)
    if args.report is not None:
        png = args.report.with_suffix(".png")
        plot_cells(r["cells"], png)
        r["figure"] = png.name
        tmp = args.report.with_name(args.report.name + ".tmp")
        tmp.write_text(format_report(r), encoding="utf-8")
        tmp.replace(args.report)
    if args.json is not None:
        le.save_json(args.json, r)
    by = _by_controller(r["cells"])
    for name, cells in by.items():
        p = _pooled_cell(cells)
        print(
            f"{name:30s} FFPM MAE {_axes(p['ffpm']['per_axis_mae_n'])}  "
            f"+EWRC {_axes(p['ffpm_ewrc']['per_axis_mae_n'])}  out-of-contact F_z est "
            f"{_f(p['ffpm']['out_of_contact']['mean_estimate_z_n'], 2)}"
        )
    return 0


add_parser, main = entry_points(
    "ffpm-loop",
    "closed-loop accuracy of FFPM and FFPM + EWRC under many controllers (docs/results/"
    "ffpm_loop.md)",
    __doc__,
    _add_arguments,
    "tactile_gym.ffpm.loop_report",
)

if __name__ == "__main__":
    raise SystemExit(main())
