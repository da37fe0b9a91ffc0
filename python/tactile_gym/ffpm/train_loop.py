"""The optimisation loop of ``train-ffpm``: epochs of AdamW steps on shuffled windows, a cosine
learning rate that follows steps or wall time (whichever is further along), validation after
each epoch and the best weights kept on disk. Needs torch (the ``[train]`` extra)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .dataset import SplitArrays

__all__ = ["LoopResult", "TrainLoop", "cosine_lr", "predict_last"]


def cosine_lr(lr0: float, lr_min: float, progress: float) -> float:
    """Cosine decay from ``lr0`` to ``lr_min`` as ``progress`` goes 0 → 1."""
    p = min(max(progress, 0.0), 1.0)
    return lr_min + (lr0 - lr_min) * 0.5 * (1.0 + math.cos(math.pi * p))


def predict_last(
    model: Any, arrays: SplitArrays, frames: int, batch_size: int, device: Any
) -> tuple[np.ndarray, np.ndarray, float]:
    """(pred N [W, 3], true N [W, 3], mean normalised L_force over all frames) for every window."""
    import torch

    from .losses import force_loss

    index = arrays.index(frames)
    preds, losses, weights = [], [], []
    model.eval()
    with torch.no_grad():
        for w in index.batches(batch_size):
            idx = index.frame_indices(w)
            x = torch.from_numpy(arrays.frames[idx]).to(device)
            y = torch.from_numpy(arrays.force_true[idx]).to(device)
            z, _ = model.forward_train(x)
            losses.append(float(force_loss(z, model.force_norm.normalise(y))))
            weights.append(len(w))
            preds.append(model.force_norm.to_newtons(z)[:, -1].cpu().numpy())
    if not preds:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), float("nan")
    return (
        np.concatenate(preds),
        arrays.force_true[index.last_indices()],
        float(np.average(losses, weights=weights)),
    )


@dataclass
class LoopResult:
    """What the loop did: the record's training fields."""

    history: list[dict[str, Any]] = field(default_factory=list)
    best: dict[str, Any] = field(default_factory=lambda: {"epoch": None, "val_mae_n": math.inf})
    best_state: dict[str, Any] | None = None
    step: int = 0
    windows_seen: int = 0
    #: Time in optimisation steps only (no validation), for sizing runs.
    step_time_s: float = 0.0
    stopped_early: bool = False
    train_time_s: float = 0.0


@dataclass
class TrainLoop:
    """One training run's settings; :meth:`run` trains ``model`` in place."""

    model: Any
    opt: Any
    train: SplitArrays
    train_index: Any
    val: SplitArrays
    val_windows: int
    frames: int
    epochs: int
    batch_size: int
    lr: float
    lr_min: float
    time_limit_s: float | None
    device: Any
    ckpt_path: Path
    writer: Any = None
    progress: bool = True
    steps_per_epoch: int = 0
    total_steps: int = 0
    cur_lr: float = 0.0
    t_train: float = 0.0
    res: LoopResult = field(default_factory=LoopResult)

    def run(self, rng: np.random.Generator) -> LoopResult:
        self.steps_per_epoch = sum(
            1 for b in self.train_index.batches(self.batch_size) if len(b) * self.frames >= 2
        )
        self.total_steps = self.steps_per_epoch * self.epochs
        self.cur_lr = self.lr
        self.t_train = time.perf_counter()
        self.ckpt_path.parent.mkdir(parents=True, exist_ok=True)
        for epoch in range(self.epochs):
            sums, n_batches = self._epoch(epoch, rng)
            self._end_epoch(epoch, sums, n_batches)
            if self.res.stopped_early:
                break
        self.res.train_time_s = time.perf_counter() - self.t_train
        if self.writer is not None:
            self.writer.close()
        return self.res

    def _epoch(self, epoch: int, rng: np.random.Generator) -> tuple[dict[str, float], int]:
        from tqdm.auto import tqdm

        self.model.train()
        sums = {"total": 0.0, "force": 0.0, "temporal": 0.0, "flow": 0.0}
        n_batches = 0
        bar = tqdm(
            total=self.steps_per_epoch,
            desc=f"epoch {epoch + 1}/{self.epochs}",
            disable=not self.progress,
            leave=False,
            file=sys.stderr,
        )
        for wins in self.train_index.batches(self.batch_size, shuffle=True, seed=rng):
            if len(wins) * self.frames < 2:
                continue  # BatchNorm needs two values per channel
            parts = self._step(wins)
            for k in sums:
                sums[k] += parts[k]
            n_batches += 1
            bar.update(1)
            bar.set_postfix(loss=f"{parts['total']:.4f}", lr=f"{self.cur_lr:.2e}")
            if self.time_limit_s and time.perf_counter() - self.t_train >= self.time_limit_s:
                self.res.stopped_early = True
                break
        bar.close()
        return sums, n_batches

    def _step(self, wins: Any) -> Mapping[str, float]:
        import torch

        from .losses import total_loss

        res, dev = self.res, self.device
        t_step = time.perf_counter()
        prog = res.step / max(self.total_steps, 1)
        if self.time_limit_s:
            prog = max(prog, (t_step - self.t_train) / self.time_limit_s)
        self.cur_lr = cosine_lr(self.lr, self.lr_min, prog)
        for g in self.opt.param_groups:
            g["lr"] = self.cur_lr
        idx = self.train_index.frame_indices(wins)
        x = torch.from_numpy(self.train.frames[idx]).to(dev, non_blocking=True)
        y = self.model.force_norm.normalise(
            torch.from_numpy(self.train.force_true[idx]).to(dev, non_blocking=True)
        )
        z, flow = self.model.forward_train(x)
        loss, parts = total_loss(z, y, flow)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        res.step += 1
        res.windows_seen += len(wins)
        res.step_time_s += time.perf_counter() - t_step
        if self.writer is not None:
            for k, v in parts.items():
                self.writer.add_scalar(f"train/loss_{k}", v, res.step)
            self.writer.add_scalar("train/lr", self.cur_lr, res.step)
        return parts

    def _end_epoch(self, epoch: int, sums: Mapping[str, float], n_batches: int) -> None:
        """The epoch's history row, its validation, and the best weights so far on disk."""
        res = self.res
        row: dict[str, Any] = {
            "epoch": epoch + 1,
            "steps": n_batches,
            "lr": self.cur_lr,
            "partial": res.stopped_early,
        }
        row.update({f"train_loss_{k}": v / max(n_batches, 1) for k, v in sums.items()})
        if self.val_windows:
            vp, vt, vloss = predict_last(
                self.model, self.val, self.frames, 2 * self.batch_size, self.device
            )
            row["val_loss_force"] = vloss
            row["val_mae_n"] = float(np.mean(np.abs(vp - vt)))
            is_best = row["val_mae_n"] < res.best["val_mae_n"]
        else:
            is_best = True  # no validation split: keep the latest weights
        row["elapsed_s"] = time.perf_counter() - self.t_train
        res.history.append(row)
        if self.writer is not None:
            for k in ("val_loss_force", "val_mae_n"):
                if k in row:
                    self.writer.add_scalar(f"val/{k[4:]}", row[k], epoch + 1)
        if is_best:
            self._keep_best(epoch, row)
        if self.progress:
            msg = f"epoch {epoch + 1}: loss {row['train_loss_total']:.4f}"
            if "val_mae_n" in row:
                msg += f", val MAE {row['val_mae_n']:.4f} N" + (" (best)" if is_best else "")
            print(msg, file=sys.stderr)

    def _keep_best(self, epoch: int, row: Mapping[str, Any]) -> None:
        import torch

        res = self.res
        res.best = {"epoch": epoch + 1, "val_mae_n": row.get("val_mae_n", float("nan"))}
        res.best_state = {k: v.detach().cpu().clone() for k, v in self.model.state_dict().items()}
        torch.save(
            {
                "model_config": self.model.config.to_dict(),
                "state_dict": res.best_state,
                "epoch": epoch + 1,
                "val_mae_n": res.best["val_mae_n"],
            },
            self.ckpt_path,
        )
