"""What ``report ffpm`` reads from training records (``NAME.json``): a run's lineage (a
``--init-from`` run continues its parent's), its budget, data and commands, in words."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .report import Scored


def _lineage(record: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """A run's training records, oldest first: a ``--init-from`` run continues its parent's."""
    chain: list[Mapping[str, Any]] = []
    r: Mapping[str, Any] | None = record
    while r:
        chain.insert(0, r)
        r = (r.get("init_from") or {}).get("parent_record")
    return chain


def _run_budget(r: Mapping[str, Any]) -> str:
    a = r.get("args", {})
    cap = a.get("max_minutes")
    return (
        f"{r.get('epochs_run')}/{r.get('epochs_requested')} epochs"
        + (f", cap {cap:g} min" if cap else "")
        + (" (stopped by the cap)" if r.get("stopped_by_time_limit") else "")
        + f", train {r.get('train_time_s', float('nan')) / 60:.1f} min, wall "
        f"{r.get('wall_time_s', float('nan')) / 60:.1f} min"
    )


def _budget(record: Mapping[str, Any]) -> str:
    """A run's budget in words; a continued run's, its lineage's one after the other."""
    chain = _lineage(record)
    if len(chain) == 1:
        return _run_budget(record)
    return " then ".join(
        f"{_run_budget(r)} (lr {r.get('args', {}).get('lr', float('nan')):g})" for r in chain
    )


def _epochs(record: Mapping[str, Any]) -> str:
    """Epochs run, "16+7" for a run continued from a checkpoint."""
    return "+".join(str(r.get("epochs_run")) for r in _lineage(record))


def _windows_seen(record: Mapping[str, Any]) -> float:
    """Training windows seen over the whole lineage (epochs over datasets of different sizes do not
    compare)."""
    return float(record.get("windows_seen_total") or record.get("windows_seen") or 0)


def _commands(record: Mapping[str, Any]) -> str:
    return " then ".join(f"`{r.get('command')}`" for r in _lineage(record))


def _training_data_key(record: Mapping[str, Any]) -> frozenset[Any]:
    """The datasets whose train splits a run's weights have seen, over its whole lineage."""
    key: set[Any] = set()
    for r in _lineage(record):
        d = r.get("dataset", {})
        key.add(d.get("manifest_sha256"))
        key.update(e.get("manifest_sha256") for e in d.get("extra_train") or [])
    return frozenset(key)


def _threads_used(scored: Sequence[Scored]) -> str:
    """The torch thread counts of the training runs, e.g. "1" or "1–2"."""
    n = sorted(
        {
            int(t)
            for s in scored
            if s.record
            for t in [s.record.get("machine", {}).get("torch_threads")]
            if t
        }
    )
    return "?" if not n else str(n[0]) if len(n) == 1 else f"{n[0]}–{n[-1]}"


def _run_train_data(record: Mapping[str, Any]) -> str:
    d = record.get("dataset", {})
    text = (
        f"`{d.get('path')}` train ({d.get('train_samples')} frames in all)"
        if d.get("extra_train")
        else f"`{d.get('path')}` train"
    )
    for e in d.get("extra_train") or []:
        text += (
            f" + `{e['path']}` ({len(e['train_episodes'])} episodes, {e['train_samples']} frames)"
        )
    return text


def _train_data(record: Mapping[str, Any]) -> str:
    """The train split(s) a run used: its dataset's, plus any ``--extra-train`` datasets', and
    for a run continued from a checkpoint, its parents' first."""
    chain = _lineage(record)
    if len(chain) == 1:
        return _run_train_data(record)
    return " then ".join(f"{_run_train_data(r)}" for r in chain)


def _seen(s: Scored) -> float:
    """Training windows a scored model's weights have seen."""
    return _windows_seen(s.record)
