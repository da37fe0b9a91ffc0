"""The fine-tuned FFPMs of ``scripts/ffpm_finetune_runs.sh`` against the shipped one, per test
split, per recording driver and per speed, with paired per-episode intervals.

    python scripts/ffpm_finetune_report.py [--out docs/results/ffpm_finetune.md] [--json PATH]

Every model is run through onnxruntime on every T-window of a dataset's **test** split (episodes,
seeds and plates that no model trained or was selected on) and scored on each window's last
frame, as ``eval-ffpm`` scores (:func:`tactile_gym.ffpm.evaluate.predict_every_frame`). A model
missing here (the 15 min v2 row is not committed) is listed as such. The paired comparison is
the mean over test episodes of MAE(fine-tuned) − MAE(shipped), each on the frames both scored,
with its 95 % paired-bootstrap interval
(:func:`tactile_gym.ffpm.equal_budget.episode_mae_difference`, as ``report equal-budget`` pairs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.ffpm.dataset import SplitArrays, load_dataset, manifest_sha256
from tactile_gym.ffpm.equal_budget import episode_mae_difference
from tactile_gym.ffpm.evaluate import predict_every_frame
from tactile_gym.ffpm.metrics import force_metrics, json_safe
from tactile_gym.fileio import atomic_write_text
from tactile_gym.reporting import run_header, table

SHIPPED = "models/ffpm_t4"
#: (key, label, ONNX stem)
MODELS = (
    ("shipped", "shipped FFPM (PID-VA data, tactip-v1)", SHIPPED),
    ("v1cov", "fine-tuned on tactip-v1 coverage", "models/coverage/ffpm_t4_v1cov"),
    ("v2ft", "fine-tuned on tactip-v2 coverage", "models/coverage/ffpm_t4_v2ft"),
    ("v2_15min", "v2 equal-budget row (15 min from scratch)", "models/v2/ffpm_t4"),
)
#: (dataset folder, what it is, the models scored on it; the first is the paired reference)
DATASETS = (
    (
        "data/ffpm_sim64",
        "tactip-v1, PID-VA profiles (the shipped model's recipe)",
        ("shipped", "v1cov"),
    ),
    ("data/v1cov/sim64", "tactip-v1, coverage driver mix", ("shipped", "v1cov")),
    ("data/v2/sim64", "tactip-v2, coverage driver mix", ("shipped", "v2ft", "v2_15min")),
)


@dataclass
class _Split:
    path: str
    test: SplitArrays
    drivers: np.ndarray  # [E] the recording driver of each test episode
    sha: str


def _load(path: str) -> _Split:
    ds = load_dataset(path)
    test = ds.load_split("test")
    by_id = {e["episode_id"]: e for e in ds.manifest["episodes"]}
    drivers = np.array(
        [
            str((by_id[int(i)].get("extra") or {}).get("driver", "pid-va-profile"))
            for i in test.episode_ids
        ]
    )
    return _Split(path, test, drivers, manifest_sha256(path))


def _predict(stem: str, split: _Split) -> np.ndarray | None:
    """[N, 3] estimates over the split's frames (NaN where no window ends), None if not here."""
    onnx = Path(f"{stem}.onnx")
    return predict_every_frame(onnx, split.test) if onnx.is_file() else None


def _order(label: str) -> tuple[float, str]:
    """Speeds in numeric order, drivers by name."""
    try:
        return (float(label), "")
    except ValueError:
        return (float("inf"), label)


def _groups(
    pred: np.ndarray, split: _Split, labels: np.ndarray, ok: np.ndarray
) -> dict[str, list[float]]:
    """MAE x / y / z per group of episodes (``labels`` per episode), on the frames ``ok``."""
    ep = np.repeat(np.arange(len(split.test.episode_ids)), np.diff(split.test.offsets))
    err = np.abs(pred - split.test.force_true)
    out = {}
    for g in sorted(set(labels.tolist()), key=_order):
        sel = ok & (labels[ep] == g)
        out[str(g)] = err[sel].mean(axis=0).tolist()
    return out


def _score(split: _Split, preds: dict[str, np.ndarray]) -> dict[str, Any]:
    keys = list(preds)
    both = np.logical_and.reduce([np.isfinite(p[:, 0]) for p in preds.values()])
    true = split.test.force_true
    res: dict[str, Any] = {"models": {}, "paired": {}}
    for key, p in preds.items():
        m = force_metrics(p[both], true[both])
        m["per_driver"] = _groups(p, split, split.drivers, both)
        m["per_speed"] = _groups(p, split, split.test.speed_mm_s.astype(int).astype(str), both)
        res["models"][key] = m
    for key in keys[1:]:
        # On the frames every model scored, as the table above.
        masked = [np.where(both[:, None], preds[k], np.nan) for k in (key, keys[0])]
        d = episode_mae_difference(split.test, *masked)
        res["paired"][key] = {"mean": d.mean, "low": d.low, "high": d.high}
    res["n_frames"] = int(both.sum())
    res["n_episodes"] = int(len(split.test.episode_ids))
    return res


def _recorded(onnx: Path) -> str:
    """What a missing model's training record says of its test split, if it has a record."""
    rec = onnx.with_suffix(".json")
    if not rec.is_file():
        return ""
    r = json.loads(rec.read_text())
    t, data = r.get("test_metrics") or {}, (r.get("dataset") or {}).get("path")
    if t.get("mae_n") is None:
        return ""
    axes = [t["per_axis"][a]["mae_n"] for a in ("x", "y", "z")]
    return (
        f" (its record `{rec}`: test MAE {t['mae_n']:.4f} N, x / y / z {_xyz(axes)}, MAPE "
        f"{t['mape_pct']:.2f} %, R² {t['r2']:.4f} on `{data}`'s test split, by the same "
        "scoring right after its export)"
    )


def _xyz(v: list[float]) -> str:
    return " / ".join(f"{x:.3f}" for x in v)


def _section(path: str, what: str, split: _Split, res: dict[str, Any], labels: dict) -> list[str]:
    ms = res["models"]
    rows = []
    for key, m in ms.items():
        pd = res["paired"].get(key)
        vs = "—" if pd is None else f"{pd['mean']:+.4f} [{pd['low']:+.4f}, {pd['high']:+.4f}]"
        axes = [m["per_axis"][a]["mae_n"] for a in ("x", "y", "z")]
        rows.append(
            [
                labels[key],
                f"{m['mae_n']:.4f}",
                _xyz(axes),
                f"{m['mape_pct']:.2f}",
                f"{m['r2']:.4f}",
                vs,
            ]
        )
    lines = [
        f"## `{path}`: {what}",
        "",
        f"Test split: {res['n_episodes']} episodes, {res['n_frames']} frames scored by every "
        f"model (manifest sha256 `{split.sha[:12]}`).",
        "",
        *table(
            [
                "model",
                "MAE (N)",
                "MAE x / y / z",
                "MAPE %",
                "R²",
                "row − shipped, per-episode MAE (95 % CI)",
            ],
            rows,
        ),
        "",
    ]
    for group in ("per_driver", "per_speed"):
        names = list(next(iter(ms.values()))[group])
        head = ["driver" if group == "per_driver" else "speed (mm/s)", *(labels[k] for k in ms)]
        body = [[g, *(_xyz(ms[k][group][g]) for k in ms)] for g in names]
        lines += [f"MAE x / y / z (N) {group.replace('_', ' ')}:", "", *table(head, body), ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("docs/results/ffpm_finetune.md"))
    p.add_argument("--json", type=Path, default=Path("docs/results/ffpm_finetune.json"))
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    header = run_header(" ".join(["python", *sys.argv]))
    labels = {k: label for k, label, _ in MODELS}
    stems = {k: stem for k, _, stem in MODELS}
    result: dict[str, Any] = {**header, "datasets": {}, "missing": []}
    lines: list[str] = []
    for path, what, keys in DATASETS:
        split = _load(path)
        preds = {}
        for k in keys:
            pr = _predict(stems[k], split)
            if pr is None:
                result["missing"].append(f"{stems[k]}.onnx")
            else:
                preds[k] = pr
        res = _score(split, preds)
        result["datasets"][path] = res
        lines += _section(path, what, split, res, labels)
    wall = time.perf_counter() - t0
    top = [
        "# The shipped FFPM fine-tuned on coverage data",
        "",
        f"Produced by `{header['command']}` at commit {header['git_commit'][:12]} on "
        f"{header['machine']}, {header['date']}, in {wall:.0f} s; the models by "
        "`scripts/ffpm_finetune_runs.sh` (their training records: `models/coverage/*.json`).",
        "",
    ]
    for onnx in sorted(set(result["missing"])):
        top += [f"Not here, so not scored: `{onnx}`{_recorded(Path(onnx))}.", ""]
    atomic_write_text(args.json, json.dumps(json_safe(result), indent=1, allow_nan=False) + "\n")
    atomic_write_text(args.out, "\n".join(top + lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
