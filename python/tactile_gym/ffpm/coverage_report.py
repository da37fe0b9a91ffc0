"""``tactile-gym dataset-coverage``: how much of what each benchmark controller visits a dataset
covers, as a markdown table, a JSON file and one PNG of histograms (see
:mod:`tactile_gym.ffpm.coverage` for what is measured)."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tactile_gym.commands.options import (
    add_seed_option,
    add_speeds_pct_option,
    comma_list,
    positive_int,
)
from tactile_gym.commands.subcommand import entry_points, recorded_command
from tactile_gym.reporting import produced_by

from . import coverage as cov


def benchmark_controllers() -> list[str]:
    """What ``tactile-gym benchmark --controllers all`` runs (each law on oracle, ft and
    ffpm_ewrc; every shipped card on its own observation), plus the P law and random velocity."""
    from tactile_gym.controllers import CONTROLLER_NAMES

    from .record_drivers import shipped_policy_cards

    laws = [f"{law}@{mode}" for law in CONTROLLER_NAMES for mode in ("oracle", "ft", "ffpm_ewrc")]
    return [*laws, *shipped_policy_cards(), "p-law", "random-velocity"]


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f}"


def _dataset_section(d: Mapping[str, Any]) -> list[str]:
    r = d["ranges"]
    lines = [
        f"### {d['name']}",
        "",
        f"{d['n_states']} states; F_z {r['fz_n'][0]:.2f}…{r['fz_n'][1]:.2f} N, dF_z/dt "
        f"{r['dfz_dt_n_s'][0]:.0f}…{r['dfz_dt_n_s'][1]:.0f} N/s, shear up to "
        f"{r['shear_n'][1]:.2f} N, speeds {r['speed_mm_s'][0]:g}…{r['speed_mm_s'][1]:g} mm/s; "
        f"out of contact {_pct(d['share_out_of_contact'])} %, light load (0.05–1 N) "
        f"{_pct(d['share_light_0p05_1n'])} %, above 10 N {_pct(d['share_above_10n'])} %.",
        "",
        "Share of each controller's states (%) in the dataset's range / in bins with data:",
        "",
        "| controller | states | F_z | dF_z/dt | shear | speed | joint F_z × dF_z/dt bins |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in d["rows"]:
        cells = [
            f"{_pct(row[f]['in_range'])} / {_pct(row[f]['in_bins_with_data'])}"
            for f in cov.FEATURES
        ]
        lines.append(
            f"| {row['controller']} | {row['n_states']} | "
            + " | ".join(cells)
            + f" | {_pct(row['joint_fz_rate_in_bins_with_data'])} |"
        )
    return lines


def _controller_section(controllers: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = [
        "| controller | states | F_z range (N) | dF_z/dt range (N/s) | shear max (N) | out of "
        "contact % | light load % | above 10 N % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in controllers:
        r = c["ranges"]
        lines.append(
            f"| {c['name']} | {c['n_states']} | {r['fz_n'][0]:.2f}…{r['fz_n'][1]:.2f} | "
            f"{r['dfz_dt_n_s'][0]:.0f}…{r['dfz_dt_n_s'][1]:.0f} | {r['shear_n'][1]:.2f} | "
            f"{_pct(c['share_out_of_contact'])} | {_pct(c['share_light_0p05_1n'])} | "
            f"{_pct(c['share_above_10n'])} |"
        )
    return lines


def format_report(r: Mapping[str, Any]) -> str:
    """The markdown report of a coverage result."""
    h = r["header"]
    b = r["bins"]
    lines = [
        "# Dataset coverage: the states controllers visit vs the states a dataset holds",
        "",
        f"{produced_by(h['command'], h, h['wall_s'])} Controllers: "
        f"{h['episodes']} episode(s) each on the {h['track']} track at "
        f"{', '.join(f'{v:g}' for v in h['speeds_pct'])} % of 1000 mm/s (reset seeds "
        f"{h['seed']} + i).",
        "",
        *h.get("notes", []),
        "",
        "A state is one camera frame: true F_z, dF_z/dt between frames, shear |F_xy| and the "
        "sliding speed (`tactile_gym.ffpm.coverage`). *In range*: inside the dataset's "
        "[min, max]; *in bins with data*: in a histogram bin holding at least "
        f"{r['min_count']} dataset state(s) (bins: "
        + ", ".join(f"{f} {v[0]:g}…{v[1]:g} step {v[2]:g}" for f, v in b.items())
        + "; values beyond the ends in the end bins).",
        "",
        "## What the controllers visit",
        "",
        *_controller_section(r["controllers"]),
        "",
        "## Coverage per dataset",
        "",
    ]
    for d in r["datasets"]:
        lines += [*_dataset_section(d), ""]
    if r.get("figure"):
        lines += [f"![histograms of the states]({r['figure']})", ""]
    return "\n".join(lines)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--data",
        action="append",
        type=Path,
        required=True,
        help="dataset folder; repeatable (one table each)",
    )
    p.add_argument("--split", default=None, help="only this split of each dataset")
    p.add_argument(
        "--controllers",
        type=comma_list(str),
        default=None,
        help="controller specs (default: the benchmark's laws on oracle, ft and ffpm_ewrc, "
        "the shipped cards, p-law, random-velocity)",
    )
    add_speeds_pct_option(p)
    p.add_argument("--track", choices=("line", "circle"), default="line")
    p.add_argument("--episodes", type=positive_int, default=1, help="per controller and speed")
    add_seed_option(p, "reset seed of episode i: seed + i")
    p.add_argument("--min-count", type=positive_int, default=1, help="dataset states per bin")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--report", type=Path, default=None, help="markdown report (PNG beside it)")
    p.add_argument("--note", action="append", default=[], help="a line for the report header")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def build(args: argparse.Namespace) -> dict[str, Any]:
    from tqdm.auto import tqdm

    from tactile_gym.reporting import git_commit, machine_info, utc_now

    from . import loop_controllers as lc

    t0 = time.perf_counter()
    specs = args.controllers or benchmark_controllers()
    for s in specs:
        lc.parse_controller(s)  # every spec checked before anything runs
    datasets = [cov.dataset_states(d, args.split) for d in args.data]
    visited = [
        cov.controller_states(s, args.speeds_pct, args.episodes, args.seed, args.track)
        for s in tqdm(specs, desc="controllers", unit="controller", disable=args.quiet)
    ]
    r = cov.coverage(datasets, visited, args.min_count)
    m = machine_info()
    r["header"] = {
        "command": recorded_command(args),
        "seed": args.seed,
        "commit": git_commit(),
        "machine": f"{m.cpu}, {m.logical_cores} logical cores",
        "date": utc_now().strftime("%Y-%m-%d %H:%M UTC"),
        "wall_s": time.perf_counter() - t0,
        "episodes": args.episodes,
        "track": args.track,
        "speeds_pct": list(args.speeds_pct),
        "notes": list(args.note),
    }
    if args.report is not None:
        png = args.report.with_suffix(".png")
        cov.plot_histograms(datasets, visited, png)
        r["figure"] = png.name
    return r


def run(args: argparse.Namespace) -> int:
    from .metrics import json_safe

    r = build(args)
    for path, text in (
        (args.report, lambda: format_report(r)),
        (args.json, lambda: json.dumps(json_safe(r), indent=1, allow_nan=False) + "\n"),
    ):
        if path is not None:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(text(), encoding="utf-8")
            tmp.replace(path)
    for d in r["datasets"]:
        for row in d["rows"]:
            print(
                f"{d['name']:20s} {row['controller']:30s} F_z in bins "
                f"{_pct(row['fz_n']['in_bins_with_data'])} %  joint "
                f"{_pct(row['joint_fz_rate_in_bins_with_data'])} %"
            )
    return 0


add_parser, main = entry_points(
    "dataset-coverage",
    "how much of the states benchmark controllers visit a dataset covers",
    __doc__,
    _add_arguments,
    "tactile_gym.ffpm.coverage_report",
)

if __name__ == "__main__":
    raise SystemExit(main())
