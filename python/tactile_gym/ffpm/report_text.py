"""The markdown of ``docs/results/ffpm.md`` from :class:`tactile_gym.ffpm.report.FfpmStudy`
(no scoring here: the numbers are the study's; a golden test keeps the text unchanged)."""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tactile_gym.reporting import fixed, table

from .dataset import SPLITS
from .report_records import (
    _budget,
    _commands,
    _epochs,
    _seen,
    _threads_used,
    _train_data,
    _training_data_key,
)

if TYPE_CHECKING:
    from .report import FfpmStudy, Scored, _Data

#: The paper's targets for FFPM (Table I, Sec. IV-B).
PAPER_MAPE_PCT = 12.54


PAPER_R2 = 0.99


PAPER_MAE_N = 0.08


MAX_COMMITTED_MB = 20.0


def _f(x: Any, digits: int = 4) -> str:
    return fixed(x, digits, missing="—")


_table = table


def _budgets(runs: Sequence[Scored]) -> str:
    """The distinct (epochs, cap) budgets of some runs, in words."""
    seen: list[str] = []
    runs = list({s.key: s for s in runs}.values())
    for s in runs:
        if s.record:
            args = s.record.get("args", {})
            cap = args.get("max_minutes")
            b = (
                f"`--epochs {s.record.get('epochs_requested')} --batch-size "
                f"{args.get('batch_size')}" + (f" --max-minutes {cap:g}`" if cap else "`")
            )
            if b not in seen:
                seen.append(b)
    capped = [s.key for s in runs if s.record.get("stopped_by_time_limit")]
    done = [s for s in runs if s.record]
    which = (
        "all stopped by the cap"
        if capped and len(capped) == len(done)
        else (f"stopped by the cap: {', '.join(capped)}" if capped else "")
    )
    return (" / ".join(seen) or "no runs") + (f" ({which})" if which else "")


def _dataset_section(d: _Data, name: str) -> list[str]:
    m = d.ds.manifest
    rows: dict[str, dict[str, list[int]]] = {}
    for e in m["episodes"]:
        cell = rows.setdefault(f"{e['speed_mm_s']:g}", {s: [0, 0] for s in SPLITS})
        cell[e["split"]][0] += 1
        cell[e["split"]][1] += e["n_samples"]
    lines = [
        f"**{name}** `{d.path}` — {len(m['episodes'])} episodes, {m['n_samples']} frames at "
        f"{m['resolution'][0]}×{m['resolution'][1]} px, {m['fps']:g} fps, master seed {m['seed']}, "
        f"manifest sha256 `{d.sha[:16]}…`; made by `{m['command']}`.",
        "",
    ]
    lines += _table(
        ["speed (mm/s)", *[f"{s} episodes / frames" for s in SPLITS]],
        [
            [v, *[f"{c[s][0]} / {c[s][1]}" for s in SPLITS]]
            for v, c in sorted(rows.items(), key=lambda kv: float(kv[0]))
        ],
    )
    return lines


def _intro_lines(st: FfpmStudy, command: str | None) -> list[str]:
    """Title, provenance and the datasets."""
    main, small = st.main, st.small
    table1, table2, table3 = st.table1, st.table2, st.table3
    cpu, now, latency_runs = st.cpu, st.now, st.latency_runs
    L: list[str] = []
    L += [
        "# FFPM results on the simulator",
        "",
        f"Generated {now} by `{command or 'build_report()'}` — do not edit by hand; rerun the "
        "command "
        "(every training command is in `scripts/ffpm_runs.sh`).",
        "",
        "## Provenance",
        "",
        f"- Report machine (latency measured here, now): {cpu['cpu_model']}, "
        f"{cpu['logical_cores']} logical cores, "
        f"{cpu['platform']}, Python {cpu['python']}, onnxruntime {cpu['onnxruntime']}; latency "
        "with 1 onnxruntime "
        f"thread, batch 1, median of {latency_runs} runs. The machine is shared with other jobs, "
        "so latency is indicative.",
        f"- Training: CPU only (no GPU), torch on {_threads_used([*table1, *table2])} thread(s), "
        "one training at a time, each with a wall-clock cap "
        "(`--max-minutes`); the cosine learning-rate schedule follows whichever of steps or wall "
        "time is further "
        "along, so a capped run still ends at the low rate. Far below the paper's 200 epochs: "
        "every number here "
        "is from a short, CPU-budgeted run.",
        "- Every number below is computed by this command from the **test split** (episodes with "
        "their own seeds "
        "and plates, never trained on or used for model selection), by running the exported ONNX "
        "files; "
        "each T-window's last frame is scored (the causal estimate a controller would get).",
        "",
    ]
    L += _dataset_section(main, "Table I / Fig. 1c dataset")
    if small is not None:
        L += ["", *_dataset_section(small, "Table II / III dataset (reduced budget)")]
    L += ["", "Training runs (command, seed, budget, training machine):", ""]
    runs = [*table1, *table2, *[s for s, _, _ in table3 if s.key.startswith("table3/")]]
    rows = []
    for s in runs:
        if not s.record:
            rows.append([f"`{s.key}`", "not run", "—", "—", "—"])
            continue
        mach = s.record.get("machine", {})
        rows.append(
            [
                f"`{s.key}`",
                _commands(s.record),
                str(s.record.get("args", {}).get("seed")),
                _budget(s.record),
                _train_data(s.record),
                f"{mach.get('processor')}, {mach.get('cpu_count')} cores, torch "
                f"{mach.get('torch')} on "
                f"{mach.get('torch_threads', '?')} thread(s) ({mach.get('device')})",
            ]
        )
    L += _table(["model", "command", "seed", "budget", "training data", "machine"], rows)

    return L


def _table1_lines(st: FfpmStudy) -> list[str]:
    """Table I: every model on the test split."""
    table1 = st.table1
    L: list[str] = []
    # Table I
    L += ["", "## Table I — force estimation on the simulated test split", ""]
    rows = []
    for s in table1:
        if not s.ok:
            rows.append([s.label, "—", "—", "—", "—", "—", "—", "—", "—", "—", "—", f"{s.error}"])
            continue
        m = s.metrics
        size = _f(s.size_mb, 2) + (
            f" (+{s.stream_size_mb:.2f} enc+head)" if s.stream_size_mb else ""
        )
        lat = _f(s.latency_ms, 2) + (
            f" ({s.stream_latency_ms:.2f} streaming)" if s.stream_latency_ms else ""
        )
        rows.append(
            [
                s.label + (" †" if s.from_record else ""),
                str(s.frames),
                _epochs(s.record),
                size,
                lat,
                _f(s.latency_cpu_ms, 2),
                _f(m["mae_n"]),
                _f(m["mse_n2"]),
                _f(m["mape_pct"], 2),
                _f(m["mape_magnitude_pct"], 2),
                _f(m["r2"]),
                str(m["n_samples"]),
            ]
        )
    L += _table(
        [
            "model",
            "T",
            "epochs",
            "ONNX MB",
            "latency ms/sample",
            "CPU ms/sample",
            "MAE N",
            "MSE N²",
            "MAPE %",
            "‖F‖ MAPE %",
            "R²",
            "scored frames",
        ],
        rows,
    )
    L += [
        "",
        "Latency: one estimate (batch 1, a full T-frame window), median wall-clock time; in "
        "parentheses FFPM's "
        "streaming cost per new frame (encoder on one frame pair + head on T features), what a "
        "live loop pays. CPU "
        "ms: median process CPU time of the same runs, which other jobs on a shared machine do not "
        "inflate. MAPE % is over (frame, axis) "
        "pairs with |F| ≥ 0.1 N, so near-zero shear components weigh heavily; ‖F‖ MAPE % is the "
        "force magnitude's.",
    ]

    return L


def _table1_warning_lines(st: FfpmStudy) -> list[str]:
    """Table I: short budgets, records that disagree, files too big."""
    head = st.head
    table1 = st.table1
    short, seen = st.short, _seen
    L: list[str] = []
    if short:
        L += [
            "",
            "⚠ "
            + ", ".join(
                f"{s.label} ({_budget(s.record)}; {seen(s) / 1e3:.0f}k windows)" for s in short
            )
            + f" had far less training than FFPM ({_epochs(head.record)} epochs, "
            f"{seen(head) / 1e3:.0f}k training "
            "windows seen): their rows understate what "
            "those architectures can do and rank them only under this budget"
            + (
                "; R² < 0.5 means a model is still near its untrained plateau."
                if any(s.metrics["r2"] < 0.5 for s in short)
                else "."
            ),
        ]
    for s in table1:
        if s.ok and not s.from_record and s.record.get("test_metrics", {}).get("mae_n") is not None:
            j = s.record["test_metrics"]["mae_n"]
            if abs(j - s.metrics["mae_n"]) > 1e-4:
                L += [
                    "",
                    f"⚠ `{s.key}`: the training record's test MAE {j:.4f} N differs from this "
                    f"command's {s.metrics['mae_n']:.4f} N.",
                ]
        if s.ok and s.size_mb > MAX_COMMITTED_MB:
            L += [
                "",
                f"⚠ `{s.key}.onnx` is {s.size_mb:.1f} MB (> {MAX_COMMITTED_MB:g} MB): do not "
                "commit it.",
            ]

    return L


def _target_lines(st: FfpmStudy) -> list[str]:
    """The headline model against the paper's targets."""
    head, cnn = st.head, st.cnn
    L: list[str] = []
    # Paper targets
    L += ["", "### Against the paper's targets (FFPM, T = 4)", ""]
    if head.ok:
        m = head.metrics
        targets = [
            ("MAPE %", f"< {PAPER_MAPE_PCT}", m["mape_pct"], m["mape_pct"] < PAPER_MAPE_PCT, 2),
            ("R²", f"≥ {PAPER_R2}", m["r2"], m["r2"] >= PAPER_R2, 4),
            ("MAE N", f"≤ {PAPER_MAE_N}", m["mae_n"], m["mae_n"] <= PAPER_MAE_N, 4),
        ]
        L += _table(
            ["metric", "paper", "here", "met?"],
            [[n, t, _f(v, d), "yes" if ok else "**no**"] for n, t, v, ok, d in targets],
        )
        if cnn.ok and st.cmp is not None:
            al = st.cmp["all"]
            L += [
                "",
                "- FFPM vs the single-frame CNN on the same test frames: MAE "
                f"{_f(al['b']['mae_n'])} vs "
                f"{_f(al['a']['mae_n'])} N, R² {_f(al['b']['r2'])} vs {_f(al['a']['r2'])} — FFPM "
                "is "
                + ("**better**" if al["b"]["mae_n"] < al["a"]["mae_n"] else "**not better**")
                + " (per speed below).",
            ]
    else:
        L += [f"FFPM: {head.error}"]

    return L


def _fig1c_head_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: which CNN, on which data."""
    head, cnn = st.head, st.cnn
    L: list[str] = []
    # Fig. 1c
    L += ["", "## Fig. 1c — single-frame CNN vs FFPM per sliding speed", ""]
    same_data = bool(cnn.record and head.record) and _training_data_key(
        cnn.record
    ) == _training_data_key(head.record)
    L += [
        f"The CNN is `{cnn.key}`, trained on "
        + (_train_data(cnn.record) if cnn.record else "—")
        + (
            " (the same data as FFPM)."
            if same_data
            else " — ⚠ not the same data as FFPM "
            f"({_train_data(head.record) if head.record else '—'}), so the gap mixes model and "
            "data."
        ),
        "",
    ]
    return L


def _fig1c_table_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: per-speed metrics and trace similarity."""
    cmp = st.cmp
    assert cmp is not None
    L: list[str] = []
    rows, rows_sim = [], []
    for v, r in cmp.items():
        a, b = r["a"], r["b"]
        rows.append(
            [
                v,
                str(r["n_frames"]),
                str(a["episodes"]),
                _f(a["mae_n"]),
                _f(b["mae_n"]),
                _f(a["mae_n"] - b["mae_n"]),
                _f(a["r2"]),
                _f(b["r2"]),
                _f(a["mape_pct"], 2),
                _f(b["mape_pct"], 2),
            ]
        )
        rows_sim.append(
            [
                v,
                *[
                    _f(x[k], 3)
                    for k in ("ssim_fz", "ssim_fxy", "pearson_fz", "pearson_fxy")
                    for x in (a, b)
                ],
            ]
        )
    L += _table(
        [
            "speed mm/s",
            "frames",
            "episodes",
            "MAE CNN",
            "MAE FFPM",
            "gap (CNN − FFPM)",
            "R² CNN",
            "R² FFPM",
            "MAPE % CNN",
            "MAPE % FFPM",
        ],
        rows,
    )
    L += ["", "Trace similarity per speed (mean over the speed's test episodes):", ""]
    L += _table(
        [
            "speed mm/s",
            "SSIM F_z CNN",
            "SSIM F_z FFPM",
            "SSIM ‖F_xy‖ CNN",
            "SSIM ‖F_xy‖ FFPM",
            "r F_z CNN",
            "r F_z FFPM",
            "r ‖F_xy‖ CNN",
            "r ‖F_xy‖ FFPM",
        ],
        rows_sim,
    )
    L += [
        "",
        "Both models on the same test frames (each episode's frames from the 4th on). SSIM: the "
        "1-D "
        "structural similarity of the predicted vs true trace over 0.5 s windows, with constants "
        "scaled to the "
        "true trace's range in the episode; r: Pearson correlation; F_z the normal force, ‖F_xy‖ "
        "the shear "
        "magnitude (definitions: module docstring of `tactile_gym.ffpm.report`). The paper's Fig. "
        "1c reports "
        "> 95 % similarity at low speed falling to about 60 % at high speed for its CNN.",
        "",
        "![per-speed comparison](ffpm/per_speed.png)",
        "",
    ]
    return L


def _fig1c_gap_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: where FFPM is better, and what that says about the simulator."""
    cmp = st.cmp
    assert cmp is not None
    L: list[str] = []
    gaps = {v: r["a"]["mae_n"] - r["b"]["mae_n"] for v, r in cmp.items() if v != "all"}
    widest = max(gaps, key=lambda v: gaps[v])
    al = cmp["all"]
    ratio = al["a"]["mae_n"] / al["b"]["mae_n"] if al["b"]["mae_n"] > 0 else float("nan")
    better_all = all(g > 0 for g in gaps.values())
    L += [
        f"- On these common frames the CNN's MAE is {ratio:.2f}× FFPM's. FFPM is better at "
        + (
            "every speed"
            if better_all
            else f"{sum(g > 0 for g in gaps.values())} of {len(gaps)} speeds"
        )
        + f"; the gap is widest at {widest} mm/s ({_f(gaps[widest])} N)"
        + (
            " — as in the paper (widest at 150 mm/s)."
            if widest == "150"
            else " — the paper has it widest at 150 mm/s; here it is not."
        )
    ]
    if ratio < 1.1:
        how = (
            f"the CNN's MAE is within {100 * (ratio - 1):.0f} % of FFPM's"
            if ratio >= 1.0
            else f"the CNN's MAE is {100 * (1 - ratio):.0f} % *lower* than FFPM's"
        )
        L += [
            "- **Finding about the simulator:** a single frame is about as informative as a "
            "4-frame stack here "
            f"({how}): the rendered tactile image at one instant determines the force about as "
            "well as its "
            "recent history, so the simulator does not reproduce the paper's motivation (a static, "
            "single-frame "
            "estimate degrading with slip speed) to the same degree."
        ]
    else:
        L += [
            f"- FFPM does better: the single-frame CNN's error is {100 * (ratio - 1):.0f} % larger "
            "than FFPM's on "
            "this simulator (FFPM differs from the CNN in its frame stack *and* in its flow branch "
            "and LSTM; Table II's "
            "T = 1 row separates the two at a reduced budget)."
        ]
    lo_v, hi_v = sorted(gaps, key=float)[0], sorted(gaps, key=float)[-1]
    a_lo, a_hi = cmp[lo_v]["a"], cmp[hi_v]["a"]
    trend = "rises" if a_hi["mae_n"] > a_lo["mae_n"] else "falls"
    L += [
        f"- The single-frame CNN's MAE {trend} from {_f(a_lo['mae_n'])} N at {lo_v} mm/s to "
        f"{_f(a_hi['mae_n'])} N at "
        f"{hi_v} mm/s, and its F_z trace SSIM goes from {_f(a_lo['ssim_fz'], 3)} to "
        f"{_f(a_hi['ssim_fz'], 3)} "
        "(the paper: above 0.95 at low speed, about 0.6 at high speed). "
        + (
            "So here a static estimate does **not** degrade with slip speed the way the paper "
            "reports: the "
            "simulator's speed-dependent effects on the image are weaker than the real sensor's, "
            "or a short "
            "fast episode is easier (a higher SSIM also follows from its larger force range, which "
            "sets SSIM's constants)."
            if a_hi["mae_n"] <= a_lo["mae_n"] or a_hi["ssim_fz"] >= a_lo["ssim_fz"]
            else "So the static estimate degrades with slip speed, as in the paper."
        )
    ]
    return L


def _fig1c_trace_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: Table II's frame-stack row and the trace figures."""
    table2 = st.table2
    L: list[str] = []
    t2 = {s.frames: s for s in table2 if s.ok}
    if 1 in t2 and 4 in t2:
        L += [
            "- Frame stack alone (Table II, reduced budget, same architecture): FFPM T = 1 MAE "
            f"{_f(t2[1].metrics['mae_n'])} N "
            f"vs T = 4 {_f(t2[4].metrics['mae_n'])} N."
        ]
    for v in ("20", "150"):
        desc = st.traces.get(v)
        if desc:
            L += [
                "",
                f"Test {desc} at {v} mm/s, predicted vs true force:",
                "",
                f"![{v} mm/s trace](ffpm/trace_{v}mm_s.png)",
            ]
    return L


def _table2_row(s: Scored) -> list[str]:
    if not s.ok:
        return [str(s.key.rsplit("_t", 1)[-1]), *["—"] * 9, s.error or ""]
    fps = _f(1000.0 / s.latency_ms, 0)
    sfps = f"{1000.0 / s.stream_latency_ms:.0f}" if s.stream_latency_ms else "—"
    return [
        str(s.frames) + (" †" if s.from_record else ""),
        _f(s.metrics["mae_n"]),
        _f(s.metrics["mape_pct"], 2),
        _f(s.metrics["r2"]),
        _f(s.latency_ms, 2),
        _f(s.latency_cpu_ms, 2),
        fps,
        sfps,
        _f(s.test_loss),
        str(s.record.get("steps")),
        _budget(s.record),
    ]


def _table2_lines(st: FfpmStudy) -> list[str]:
    """Table II: frames per window."""
    small = st.small
    table2 = st.table2
    table2_data, small_res = st.table2_data, st.small_res
    L: list[str] = []
    # Table II
    L += ["", "## Table II — frames per window (reduced budget)", ""]
    if small is None:
        L += [f"Not run: no dataset at {table2_data}."]
    else:
        rows = [_table2_row(s) for s in table2]
        L += _table(
            [
                "T",
                "MAE N",
                "MAPE %",
                "R²",
                "latency ms",
                "CPU ms",
                "FPS (window)",
                "FPS (streaming)",
                "test loss",
                "steps",
                "budget",
            ],
            rows,
        )
        plateau = [s for s in table2 if s.ok and s.metrics["r2"] < 0.5]
        if plateau:
            L += [
                "",
                "⚠ "
                + ", ".join(f"T = {s.frames}" for s in plateau)
                + ": R² < 0.5, still near the untrained "
                "plateau — in the same wall-clock cap a longer window gets fewer optimiser steps "
                "(the steps column), "
                "so this row says the budget was too small for it, not that the setting is worse.",
            ]
        L += [
            "",
            f"{small_res} frames, {_budgets(table2)}; the paper trains 200 epochs at full "
            "resolution. These "
            "rows rank the settings under a small equal budget, they do not reproduce Table II's "
            "numbers. Test loss: Eq. 9 "
            "on the last frame of each window, in normalised units (module docstring).",
        ]

    return L


def _table3_lines(st: FfpmStudy) -> list[str]:
    """Table III: flow extractor × temporal attention."""
    table3 = st.table3
    small_res = st.small_res
    L: list[str] = []
    # Table III
    L += ["", "## Table III — flow extractor × temporal attention (MAPE %, reduced budget)", ""]
    if not table3:
        L += ["Not run."]
    else:
        cell = {(e, a): s for s, e, a in table3}

        def c(e: bool, a: bool) -> str:
            s = cell[(e, a)]
            mark = " †" if s.from_record else ""
            return (
                f"{_f(s.metrics['mape_pct'], 2)} (MAE {_f(s.metrics['mae_n'])}){mark}"
                if s.ok
                else f"— ({s.error})"
            )

        L += _table(
            ["", "attention", "no attention"],
            [
                ["extractor", c(True, True), c(True, False)],
                ["no extractor", c(False, True), c(False, False)],
            ],
        )
        L += [
            "",
            f'T = 4, {small_res}, {_budgets([x for x, _, _ in table3])}; "extractor" is Eq. 1\'s '
            "frame differences feeding the flow "
            'encoder (off: the raw frame), "attention" Eq. 5–6 (off: identity).',
        ]

    return L


def _not_run_lines(st: FfpmStudy) -> list[str]:
    """What was not run or not scored, and why."""
    small = st.small
    table1, table2, table3 = st.table1, st.table2, st.table3
    short, small_res = st.short, st.small_res
    L: list[str] = []
    # Not run
    recs = [
        x.key
        for x in {y.key: y for y in [*table1, *table2, *[z for z, _, _ in table3]]}.values()
        if x.from_record
    ]
    if recs:
        L += [
            "",
            "† ONNX file not here ("
            + ", ".join(f"`{k}`" for k in recs)
            + "): metrics from the model's training "
            "record — the same `eval_ffpm` on the same test split, run by `train-ffpm` right after "
            "export — and no "
            "latency or test loss; `scripts/ffpm_runs.sh` rebuilds the file.",
        ]
    missing = list(
        {s.key: s for s in [*table1, *table2, *[x for x, _, _ in table3]] if not s.ok}.values()
    )
    L += ["", "## Not run or not scored", ""]
    L += [f"- `{s.key}`: {s.error}" for s in missing] or [
        "- Every model listed above was run and scored."
    ]
    L += [f"- `{s.key}` at FFPM's budget: not run (only {_budget(s.record)} here)." for s in short]
    L += [
        "- Nothing at the paper's budget (200 epochs, GPU)"
        + (
            f"; Tables II–III only at {small_res} with "
            f"{_budgets([*table2, *[x for x, _, _ in table3]])}."
            if small
            else "."
        ),
        "- Mamba-Sea (Table I's fourth baseline): not in this report's history. Its reference "
        "code builds on the CUDA-only `mamba-ssm` kernels; `train-ffpm --arch mamba-sea` is our "
        "reading of it on the pure-PyTorch `mambapy` scan (`tactile_gym.ffpm.model`), scored "
        "beside every other Table I model at one budget by `report equal-budget` "
        "(docs/results/ffpm_v2.md).",
        "- EfficientViT at the paper's size: the row above is `efficientvit_m0` (2.2 M "
        "parameters), sized for the "
        "CPU budget; the paper's 49.42 MB matches `efficientvit_m5` (`train-ffpm --arch "
        "efficientvit "
        "--efficientvit efficientvit_m5`, about 3× the training time per window).",
        "- No real-sensor data: every number is on the simulator.",
    ]

    return L


def _superseded_lines(models: Path) -> list[str]:
    """Earlier runs replaced by the ones above."""
    L: list[str] = []
    attempts = sorted((models / "attempts").glob("**/*.json"))
    if attempts:
        L += [
            "",
            "## Superseded runs",
            "",
            "Earlier runs replaced by the ones above (their ONNX files are not kept; the numbers "
            "are from each run's "
            "own record, i.e. its test split scored by `train-ffpm` through ONNX right after "
            "training).",
        ]
        for folder in sorted({jp.parent for jp in attempts}):
            why = folder / "README.md"
            L += [
                "",
                f"`{folder.relative_to(models)}/`"
                + (": " + why.read_text().strip().split("\n\n")[0] if why.exists() else ""),
                "",
            ]
            rows = []
            for jp in (x for x in attempts if x.parent == folder):
                r = json.loads(jp.read_text())
                t = r.get("test_metrics", {})
                rows.append(
                    [
                        f"`{jp.name}`",
                        f"`{r.get('command')}`",
                        _budget(r),
                        _f(t.get("mae_n")),
                        _f(t.get("r2")),
                    ]
                )
            L += _table(["record", "command", "budget", "test MAE N", "test R²"], rows)
    return L


def _fig1c_lines(st: FfpmStudy) -> list[str]:
    """Fig. 1c: the single-frame CNN against FFPM per sliding speed."""
    L = _fig1c_head_lines(st)
    if st.cmp is None:
        return L + [
            "Not available: "
            + "; ".join(f"{s.key}: {s.error}" for s in (st.cnn, st.head) if not s.ok)
        ]
    return L + _fig1c_table_lines(st) + _fig1c_gap_lines(st) + _fig1c_trace_lines(st)


def format_report(st: FfpmStudy, command: str | None, ewrc_dir: Path) -> str:
    """The markdown of ``ffpm.md`` from :func:`score_models`' study; the EWRC sections from
    ``ewrc.json`` / ``ewrc_shift.json`` in ``ewrc_dir`` where they are for the headline model."""
    L = _intro_lines(st, command) + _table1_lines(st) + _table1_warning_lines(st)
    L += _target_lines(st) + _fig1c_lines(st) + _table2_lines(st) + _table3_lines(st)
    L += _not_run_lines(st) + _superseded_lines(st.models)
    L += _ewrc_section(ewrc_dir / "ewrc.json", st.head.onnx)
    L += _ewrc_shift_section(ewrc_dir / "ewrc_shift.json", st.head.onnx)
    L += [""]
    L += [f"_Report built in {time.perf_counter() - st.t_start:.0f} s._", ""]
    return "\n".join(L)


def _made_for(header: Mapping[str, Any], model: Path) -> bool:
    """Whether a result's header names this very model file (by sha256)."""
    import hashlib

    return (
        model.exists()
        and header.get("model_sha256") == hashlib.sha256(model.read_bytes()).hexdigest()
    )


def _ewrc_section(summary_json: Path, model: Path) -> list[str]:
    """EWRC against raw FFPM on the test split, from ``ewrc-eval``'s summary (``ewrc.json``), if it
    is for this model file (by sha256); the full analysis stays in ``ewrc.md``."""
    L = ["", "## EWRC (Eq. 13–21) on the test split", ""]
    if not summary_json.exists():
        return L + [
            f"Not measured yet: run `tactile-gym ewrc-eval --data DATA --model {model}` (writes "
            f"`{summary_json.with_suffix('.md').name}` and `{summary_json.name}`), then this "
            "report again."
        ]
    s = json.loads(summary_json.read_text())
    if not _made_for(s["header"], model):
        return L + [
            f"⚠ `{summary_json.name}` was made for another model file than the current "
            f"`{model.name}` "
            "(sha256 differs): rerun `tactile-gym ewrc-eval` before quoting it."
        ]
    h = s["header"]
    L += [
        f"From `{h['command']}` ({h['date']}, {h['machine']}); details, tuning and the "
        "control-rate "
        "prediction (Eq. 16–21) in "
        f"[{summary_json.with_suffix('.md').name}]({summary_json.with_suffix('.md').name}). "
        "MAE per axis vs the true force, N; the F/T residual arrives 4 frames (80 ms) late, "
        "filtered and noisy.",
        "",
    ]
    paper = s["paper_mae_n"]
    rows = [
        ["paper FFPM (real bench)", *[f"{v:.2f}" for v in paper["ffpm"]], "", ""],
        ["paper FFPM + EWRC", *[f"{v:.2f}" for v in paper["ewrc"]], "", ""],
        ["FFPM raw", *[f"{v:.3f}" for v in s["raw"]["per_axis_mae_n"]], "", ""],
    ]
    for name in ("default", "tuned"):
        e, c = s[name], s[name]["config"]
        cut = e["reduction_pct"]["per_axis"]
        rows.append(
            [
                f"EWRC {name} (α {c['alpha']:g}, K {c['horizon']})",
                *[f"{v:.3f}" for v in e["per_axis_mae_n"]],
                " / ".join(f"{-v:+.1f} %" for v in cut),
                "yes" if e["target_met"] else "no",
            ]
        )
    L += _table(
        [
            "estimate",
            "MAE x",
            "MAE y",
            "MAE z",
            "change x / y / z",
            f"target (≥ {s['target_mae_cut_pct']:g} % every axis, max not raised)",
        ],
        rows,
    )
    c = s.get("ceiling")
    if c:
        L += [
            "",
            "The best linear correction from the same delayed residuals (free weights, fitted on "
            "val) changes test MAE "
            "by "
            + " / ".join(f"{-v:+.1f} %" for v in c["measured"]["mae_cut_pct"])
            + " (x / y / z); the FFPM error's "
            "correlation with itself 4 frames earlier is "
            + " / ".join(f"{v:.2f}" for v in c["autocorr_lag_d"])
            + ".",
        ]
    figs = [f for f in s["figures"] if "fig6" in f or "fig7" in f]
    if figs:
        L += [""] + [f"![{Path(f).stem}]({f})" for f in figs]
    return L


def _ewrc_shift_section(result_json: Path, model: Path) -> list[str]:
    """EWRC on other sensor units, from ``ewrc-shift``'s result (``ewrc_shift.json``), if it is for
    this model file; nothing if the study was not run."""
    if not result_json.exists():
        return []
    r = json.loads(result_json.read_text())
    h = r["header"]
    L = ["", "### EWRC on other sensor units (skin stiffness shifted)", ""]
    if not _made_for(h, model):
        return L + [
            f"⚠ `{result_json.name}` was made for another model file than the current "
            f"`{model.name}`: "
            "rerun `tactile-gym ewrc-shift` before quoting it."
        ]
    L += [
        f"From `{h['command']}` ({h['date']}); details in [{result_json.with_suffix('.md').name}]"
        f"({result_json.with_suffix('.md').name}). Each unit's own test split; α, K tuned on its "
        "val split.",
        "",
    ]
    rows = []
    for u in r["rows"]:
        d, t = u["default"], u["tuned"]
        rows.append(
            [
                f"{100 * u['shift']:+.0f} %",
                " / ".join(f"{v:.3f}" for v in u["raw_mae_n"]),
                " / ".join(f"{-v:+.1f} %" for v in d["cut_pct"]),
                "yes" if d["target_met"] else "no",
                " / ".join(f"{-v:+.1f} %" for v in t["cut_pct"]),
                "yes" if t["target_met"] else "no",
                " / ".join(f"{v:.2f}" for v in u["autocorr_lag_d"]),
            ]
        )
    L += _table(
        [
            "skin stiffness",
            "raw FFPM MAE x / y / z (N)",
            "default EWRC change",
            "target met?",
            "tuned EWRC change",
            "target met?",
            "lag-4 error autocorr.",
        ],
        rows,
    )
    return L
