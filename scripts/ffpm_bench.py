"""FFPM inference benchmark: writes docs/results/ffpm_bench.md (one run, side by side, medians).

Per camera frame, one env, the shipped model (``models/ffpm_t4.onnx``), real 64 × 64 frames of a
test episode of ``data/ffpm_sim64``:

- Rust full stack: ``FfpmEstimator(..., streaming=False)`` (the T-frame window through the full
  model at every frame), measured through ``run_sequence`` on N frames: time / N;
- Rust streaming: ``FfpmEstimator(..., streaming=True)`` (one encoder pass on the new frame pair
  + the head on the T cached features), same measurement;
- Python onnxruntime, full model, batch 1 (one T-window per frame), and its streaming parts
  (encoder on the new pair + head);
- PyTorch eager on the same weights (the ``.pt`` checkpoint via ``build_from_config``), batch 1,
  ``torch.inference_mode``.

All on one thread (ONNX Runtime intra-op 1, ``torch.set_num_threads(1)``). Each figure is the
median over ``--repeats`` runs of N frames. Then vector env steps/s,
``TactileForceVectorEnv(n, obs_mode=...)`` at n = 8 and 64, residual actions of zero (PID-VA on the
estimate), default threads
(the Rust pool: one worker per core), in ``ffpm_ewrc`` and, for reference, ``ft`` mode.

Run: ``.venv/bin/python scripts/ffpm_bench.py``. The machine may be shared: the load average at
the start and the end is in the header; compare rows of one run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shlex
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.reporting import git_commit, machine_info

ROOT = Path(__file__).resolve().parents[1]
TARGET_STREAM_MS = 0.5
#: env steps/s at 64 envs in ``ffpm_ewrc`` on 2 cores: issue 17's target (the first one was 5,000)
TARGET_VEC_64 = 15000.0
FIRST_TARGET_VEC_64 = 5000.0
PAPER_MS = 4.17  # the paper's FFPM latency on an RTX 3090


def median_ms_per_frame(fn, n: int, repeats: int) -> tuple[float, list[float]]:
    """fn() processes n frames; median over repeats of its wall time / n, in ms. The process
    CPU time / n of each run goes to CPU_RUNS (the caller files it under its name)."""
    fn()  # warm-up
    runs = []
    CPU_RUNS.clear()
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        runs.append((time.perf_counter() - t0) * 1e3 / n)
        CPU_RUNS.append((time.process_time() - c0) * 1e3 / n)
    return statistics.median(runs), runs


CPU_RUNS: list[float] = []
CPU: dict[str, float] = {}


MINS: dict[str, float] = {}


def training_graph_head(model: Path, tmp: Path) -> Path:
    """A copy of ``model`` whose head file is ``model.head`` exported as trained (the graph the
    shipped ``StreamingHead`` re-parameterises): the before/after of the head's export form."""
    import shutil

    import torch

    from tactile_gym.ffpm.export import _export
    from tactile_gym.ffpm.model import load_checkpoint

    net = load_checkpoint(model.with_suffix(".pt"))
    copy = tmp / model.name
    shutil.copyfile(model, copy)
    shutil.copyfile(
        model.with_name(model.stem + ".encoder.onnx"), tmp / (model.stem + ".encoder.onnx")
    )
    feats = torch.zeros(1, net.config.frames, net.feature_dim)
    _export(net.head, (feats,), tmp / (model.stem + ".head.onnx"), "features", "force_n")
    return copy


def encoder_without_layout_rewrite(model: Path, tmp: Path) -> Path:
    """A copy of ``model`` whose encoder is exported without ``onnx_layout``'s rewrite (the
    squeeze-excitation broadcasts left as they are), with the shipped head: the before/after of
    the rewrite on the batch-1 sessions a single env compiles."""
    import shutil

    from tactile_gym.ffpm.export import export_onnx
    from tactile_gym.ffpm.model import load_checkpoint

    net = load_checkpoint(model.with_suffix(".pt"))
    folder = tmp / "no_layout_rewrite"
    folder.mkdir(exist_ok=True)
    export_onnx(net, folder / model.name, layout_rewrite=False)
    shutil.copyfile(
        model.with_name(model.stem + ".head.onnx"), folder / (model.stem + ".head.onnx")
    )
    return folder / model.name


def bench_rust(
    model: Path, frames: np.ndarray, ft: np.ndarray, repeats: int, tmp: Path
) -> dict[str, float]:
    """The Rust estimators, their runs interleaved (A, B, C, A, B, C, ...) so that a load change
    on the shared machine hits every row alike."""
    from tactile_gym import _core
    from tactile_gym.ffpm_runtime import onnxruntime_library

    lib = onnxruntime_library()
    variants = {
        "rust_full": (model, False),
        "rust_streaming": (model, True),
        "rust_streaming_training_head": (training_graph_head(model, tmp), True),
        "rust_streaming_no_layout_rewrite": (encoder_without_layout_rewrite(model, tmp), True),
    }
    ests = {
        k: _core.FfpmEstimator(str(p), 1, lib, correction="ewrc", streaming=s, threads=1)
        for k, (p, s) in variants.items()
    }
    wall: dict[str, list[float]] = {k: [] for k in ests}
    cpu: dict[str, list[float]] = {k: [] for k in ests}
    for est in ests.values():
        est.run_sequence(frames, ft)  # warm-up
    for _ in range(repeats):
        for k, est in ests.items():
            c0, t0 = time.process_time(), time.perf_counter()
            est.run_sequence(frames, ft)
            wall[k].append((time.perf_counter() - t0) * 1e3 / len(frames))
            cpu[k].append((time.process_time() - c0) * 1e3 / len(frames))
    out = {}
    for k in ests:
        out[k] = statistics.median(wall[k])
        MINS[k] = min(wall[k])
        CPU[k] = statistics.median(cpu[k])
    return out


def bench_ort(model: Path, frames: np.ndarray, repeats: int) -> dict[str, float]:
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.log_severity_level = 3
    full = ort.InferenceSession(str(model), so, providers=["CPUExecutionProvider"])
    t = full.get_inputs()[0].shape[1]
    n = len(frames) - t + 1
    windows = [frames[i : i + t][None] for i in range(n)]

    def run_full() -> None:
        for w in windows:
            full.run(["force_n"], {"frames": w})

    out = {}
    out["ort_full"], runs = median_ms_per_frame(run_full, n, repeats)
    MINS["ort_full"] = min(runs)
    CPU["ort_full"] = statistics.median(CPU_RUNS)
    enc_path = model.with_name(model.stem + ".encoder.onnx")
    head_path = model.with_name(model.stem + ".head.onnx")
    if enc_path.exists() and head_path.exists():
        enc = ort.InferenceSession(str(enc_path), so, providers=["CPUExecutionProvider"])
        head = ort.InferenceSession(str(head_path), so, providers=["CPUExecutionProvider"])
        pairs = [np.stack([frames[i], frames[i - 1]])[None] for i in range(1, len(frames))]
        d = enc.get_outputs()[0].shape[1]
        feats = np.zeros((1, t, d), np.float32)

        def run_stream() -> None:
            for p in pairs:
                f = enc.run(None, {"frame_pair": p})[0]
                feats[0, :-1] = feats[0, 1:]
                feats[0, -1] = f[0]
                head.run(None, {"features": feats})

        out["ort_streaming"], runs = median_ms_per_frame(run_stream, len(pairs), repeats)
        MINS["ort_streaming"] = min(runs)
        CPU["ort_streaming"] = statistics.median(CPU_RUNS)

        # The two parts alone: where a streaming frame's time goes.
        def run_encoder() -> None:
            for p in pairs:
                enc.run(None, {"frame_pair": p})

        def run_head() -> None:
            for _ in pairs:
                head.run(None, {"features": feats})

        for name, fn in (("ort_encoder", run_encoder), ("ort_head", run_head)):
            out[name], runs = median_ms_per_frame(fn, len(pairs), repeats)
            MINS[name] = min(runs)
            CPU[name] = statistics.median(CPU_RUNS)
    return out


def kernel_counts(path: Path, tmp: Path, batch_of_one: bool = True) -> dict[str, int]:
    """Node counts of the graph ONNX Runtime actually runs (after its level-3 optimisations, as
    the env's sessions use them), by op type; ``batch_of_one``: compiled for batch 1, as the
    single-env estimator does (the Rust ``ModelOptions::batch_of_one``), else dynamic (the
    vector env's sessions)."""
    import collections

    import onnx
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.log_severity_level = 3
    so.optimized_model_filepath = str(tmp / (path.stem + ".optimized.onnx"))
    if batch_of_one:
        so.add_free_dimension_override_by_name("batch", 1)
    ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    return dict(
        collections.Counter(n.op_type for n in onnx.load(so.optimized_model_filepath).graph.node)
    )


def bench_batched_encoder(
    encoder: Path, plain_encoder: Path, frames: np.ndarray, repeats: int
) -> dict[int, tuple[float, float]]:
    """Python onnxruntime, dynamic-batch sessions (what the vector env runs): ms per frame pair
    at batch 8 and 64 for the shipped encoder and the one without the layout rewrite,
    interleaved; returns {batch: (rewritten, plain)} medians of process CPU time."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.log_severity_level = 3
    sess = [
        ort.InferenceSession(str(p), so, providers=["CPUExecutionProvider"])
        for p in (encoder, plain_encoder)
    ]
    out = {}
    for b in (8, 64):
        cur = frames[1 : b + 1]
        prev = frames[:b]
        pairs = np.ascontiguousarray(np.stack([cur, prev], axis=1))
        runs: list[list[float]] = [[], []]
        for s in sess:
            s.run(["features"], {"frame_pair": pairs})
        for _ in range(repeats):
            for k, s in enumerate(sess):
                c0 = time.process_time()
                for _ in range(5):
                    s.run(["features"], {"frame_pair": pairs})
                runs[k].append((time.process_time() - c0) * 1e3 / (5 * b))
        out[b] = (statistics.median(runs[0]), statistics.median(runs[1]))
    return out


def _reorders(counts: dict[str, int]) -> int:
    return counts.get("ReorderInput", 0) + counts.get("ReorderOutput", 0)


def bench_torch(model: Path, frames: np.ndarray, repeats: int) -> dict[str, float]:
    import torch

    from tactile_gym.ffpm.model import load_checkpoint

    torch.set_num_threads(1)
    net = load_checkpoint(model.with_suffix(".pt"))
    t = net.config.frames
    x = torch.from_numpy(frames)
    n = len(frames) - t + 1

    def run() -> None:
        with torch.inference_mode():
            for i in range(n):
                net(x[i : i + t].unsqueeze(0))

    # Parity with the ONNX model on one window (a sanity check of the loaded weights).
    import onnxruntime as ort

    sess = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    with torch.inference_mode():
        a = net(x[:t].unsqueeze(0)).numpy()
    b = sess.run(["force_n"], {"frames": frames[:t][None]})[0]
    med, runs = median_ms_per_frame(run, n, repeats)
    MINS["torch_eager"] = min(runs)
    CPU["torch_eager"] = statistics.median(CPU_RUNS)
    return {"torch_eager": med, "torch_vs_onnx_max_abs_n": float(np.max(np.abs(a - b)))}


def bench_vector(
    n_envs: int, mode: str, steps: int, repeats: int, threads: int = 0
) -> tuple[float, float]:
    """(median env steps/s, median process CPU µs per env step, all threads) on ``threads``
    (0, the env's default: one per core)."""
    from tactile_gym.vector import TactileForceVectorEnv

    # Residual mode with a zero residual: PID-VA on the estimate holds contact along the track.
    env = TactileForceVectorEnv(n_envs, obs_mode=mode, action_mode="residual", threads=threads)
    env.reset(seed=0)
    a = np.zeros((n_envs, 1), np.float32)
    for _ in range(20):
        env.step(a)
    rates, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            env.step(a)
        rates.append(n_envs * steps / (time.perf_counter() - t0))
        cpu.append((time.process_time() - c0) * 1e6 / (n_envs * steps))
    env.close()
    return statistics.median(rates), statistics.median(cpu)


@dataclass
class BenchRun:
    """What one run of this script measured; :func:`format_bench` writes it up."""

    command: str
    date: str
    load0: tuple[float, ...]
    load1: tuple[float, ...]
    model: str
    data_name: str
    test_id: int
    n_frames: int
    torch_frames: int
    repeats: int
    vec_steps: int
    per_frame: dict[str, float]
    kernels: dict[str, Any]
    batched: dict[int, tuple[float, float]]
    torch_res: dict[str, float]
    vec: dict[tuple[str, int], tuple[float, float]]
    mins: dict[str, float]
    cpu: dict[str, float]


def measure(args: argparse.Namespace) -> BenchRun:
    """Every path on the same frames of one test episode, then the vector env."""
    load0 = os.getloadavg()
    date = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    command = shlex.join([".venv/bin/python", "scripts/ffpm_bench.py", *sys.argv[1:]])
    from tactile_gym.ffpm.dataset import load_dataset

    ds = load_dataset(args.data)
    test_id = ds.episode_ids("test")[0]
    ep = ds.episode(test_id)
    frames = np.ascontiguousarray(ep.frames[: args.frames])
    ft = np.ascontiguousarray(ep.ft_measured[: len(frames), :3], dtype=np.float64)
    print(f"{len(frames)} frames of test episode {test_id}", file=sys.stderr)

    per_frame = {}
    with tempfile.TemporaryDirectory() as tmp:
        per_frame.update(bench_rust(args.model, frames, ft, args.repeats, Path(tmp)))
        kernels = {
            role: kernel_counts(args.model.with_name(args.model.stem + f".{role}.onnx"), Path(tmp))
            for role in ("encoder", "head")
        }
        kernels["training_head"] = kernel_counts(
            Path(tmp) / (args.model.stem + ".head.onnx"), Path(tmp)
        )
        kernels["encoder_dynamic"] = kernel_counts(
            args.model.with_name(args.model.stem + ".encoder.onnx"), Path(tmp), False
        )
        kernels["encoder_no_rewrite"] = kernel_counts(
            Path(tmp) / "no_layout_rewrite" / (args.model.stem + ".encoder.onnx"), Path(tmp)
        )
        batched = bench_batched_encoder(
            args.model.with_name(args.model.stem + ".encoder.onnx"),
            Path(tmp) / "no_layout_rewrite" / (args.model.stem + ".encoder.onnx"),
            frames,
            args.repeats,
        )
    print("rust", per_frame, file=sys.stderr)
    per_frame.update(bench_ort(args.model, frames, args.repeats))
    print("ort", per_frame, file=sys.stderr)
    torch_res = bench_torch(
        args.model, np.ascontiguousarray(frames[: args.torch_frames]), args.repeats
    )
    per_frame["torch_eager"] = torch_res["torch_eager"]
    print("torch", per_frame, file=sys.stderr)

    vec = {}
    for mode in ("ffpm_ewrc", "ft"):
        for n in (8, 64):
            vec[(mode, n)] = bench_vector(n, mode, args.vec_steps, 3)
            print("vec", mode, n, vec[(mode, n)], file=sys.stderr)
    load1 = os.getloadavg()

    model = args.model.relative_to(ROOT) if args.model.is_relative_to(ROOT) else args.model
    return BenchRun(
        command,
        date,
        tuple(load0),
        tuple(load1),
        str(model),
        args.data.name,
        int(test_id),
        len(frames),
        args.torch_frames,
        args.repeats,
        args.vec_steps,
        per_frame,
        kernels,
        batched,
        torch_res,
        vec,
        dict(MINS),
        dict(CPU),
    )


#: The per-frame rows, in table order, and what each measures.
NAMES = {
    "rust_full": "Rust `FfpmEstimator(streaming=False)`: full model on the T = 4 window",
    "rust_streaming": "Rust `FfpmEstimator(streaming=True)`: encoder on the new pair + head",
    "rust_streaming_training_head": (
        "Rust streaming, the head exported as trained (before `StreamingHead`)"
    ),
    "rust_streaming_no_layout_rewrite": (
        "Rust streaming, the encoder without the `onnx_layout` rewrite"
    ),
    "ort_full": "Python onnxruntime, full model, batch 1",
    "ort_streaming": "Python onnxruntime, encoder + head (streaming), batch 1",
    "ort_encoder": "… of which the encoder alone (one frame pair)",
    "ort_head": "… of which the head alone (T cached features)",
    "torch_eager": "PyTorch eager (`.pt` checkpoint), batch 1",
}


def _header_lines(r: BenchRun) -> list[str]:
    load0, load1 = r.load0, r.load1
    info = machine_info()
    return [
        "# FFPM inference benchmark",
        "",
        f"- Command: `{r.command}`",
        f"- Machine: {info.cpu}, {info.logical_cores} logical cores, {info.platform}",
        f"- Commit: `{git_commit()}`; date (UTC): {r.date}",
        f"- Load average at start: {', '.join(f'{x:.2f}' for x in load0)} (1, 5, 15 min); at the "
        f"end: {', '.join(f'{x:.2f}' for x in load1)}. On a shared machine other jobs can only "
        "slow a run down, so absolute times are upper bounds; compare rows of this one run.",
        f"- Model: `{r.model}`, frames: {r.n_frames} real 64 × 64 frames of test episode "
        f"{r.test_id} (`{r.data_name}`), PyTorch on the first {min(r.torch_frames, r.n_frames)}; "
        f"one thread everywhere; median of {r.repeats} runs.",
        "",
    ]


def _frame_table_lines(r: BenchRun) -> list[str]:
    per_frame, ref = r.per_frame, r.per_frame["rust_streaming"]
    L = [
        "## Per camera frame, one env",
        "",
        "| path | median ms / frame (wall) | frames / s | × Rust streaming | fastest run, ms / "
        "frame | median CPU ms / frame |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k in (
        "rust_streaming",
        "rust_streaming_training_head",
        "rust_streaming_no_layout_rewrite",
        "rust_full",
        "ort_streaming",
        "ort_encoder",
        "ort_head",
        "ort_full",
        "torch_eager",
    ):
        if k in per_frame:
            v = per_frame[k]
            L.append(
                f"| {NAMES[k]} | {v:.3f} | {1000 / v:,.0f} | {v / ref:.2f} | "
                f"{r.mins.get(k, float('nan')):.3f} | {r.cpu.get(k, float('nan')):.3f} |"
            )
    L += [
        f"| paper: FFPM on an RTX 3090 | {PAPER_MS:.2f} | {1000 / PAPER_MS:,.0f} | "
        f"{PAPER_MS / ref:.2f} | | |",
        "",
        f"PyTorch eager vs the ONNX model on one window: max |Δ| = "
        f"{r.torch_res['torch_vs_onnx_max_abs_n']:.1e} N.",
        "The Rust figures are measured through `run_sequence` (one env, EWRC on, F/T fed): time / "
        "N "
        "frames, so they include the per-frame observer and EWRC work and the frame copy. CPU ms / "
        "frame is this process's CPU time (`time.process_time`) over the same runs: every path "
        "here "
        "runs on one thread, so it is close to the wall time the same run would take on an idle "
        "core, while the wall time also holds the time the process waited for a core the other "
        "jobs "
        "held.",
        "",
    ]
    return L


def _target_lines(r: BenchRun) -> list[str]:
    per_frame, ref, cpu = r.per_frame, r.per_frame["rust_streaming"], r.cpu["rust_streaming"]
    where = (
        "within" if cpu <= TARGET_STREAM_MS else "also above" if ref > TARGET_STREAM_MS else "above"
    )
    return [
        f"- Target ≤ {TARGET_STREAM_MS} ms per frame, Rust streaming, one core: "
        f"**{'met' if ref <= TARGET_STREAM_MS else 'missed'}** (median {ref:.3f} ms"
        + ("" if ref <= TARGET_STREAM_MS else f", {ref / TARGET_STREAM_MS:.2f}× the target")
        + f"; fastest run {r.mins['rust_streaming']:.3f} ms; CPU time {cpu:.3f} ms per frame, "
        + where
        + " the target). This shared machine's load moves the median by several per cent between "
        "runs of this command, so a result within a few per cent of the target is not a robust "
        "pass or miss.",
        f"- Streaming vs full stack (Rust): {per_frame['rust_full'] / ref:.2f}× faster.",
        f"- The shipped head file (`streaming_export.StreamingHead`: composed weights, fused Gemm "
        f"kernels, implicit LSTM state) against the same head exported as trained: "
        f"{per_frame['rust_streaming_training_head'] - ref:+.3f} ms per frame saved "
        f"({per_frame['rust_streaming_training_head'] / ref:.2f}×). The Rust rows were measured "
        "interleaved, run by run.",
    ]


def _kernel_lines(r: BenchRun) -> list[str]:
    per_frame, ref, batched, kernels = (
        r.per_frame,
        r.per_frame["rust_streaming"],
        r.batched,
        r.kernels,
    )
    saved = per_frame["rust_streaming_no_layout_rewrite"]
    return [
        f"- The squeeze-excitation rewrite (`ffpm/onnx_layout.py`: the broadcast written out as a "
        f"nearest Resize, so ONNX Runtime keeps the multiply in its blocked NCHWc layout once the "
        f"single env compiles its sessions for batch 1): {saved - ref:+.3f} ms per frame saved "
        f"({saved / ref:.2f}×). Dynamic-batch sessions (the vector env's) cannot keep the multiply "
        f"blocked and run more kernels (below), but per frame pair they cost the same or less: "
        f"Python onnxruntime, encoder alone, CPU ms per pair with / without the rewrite, batch 8: "
        f"{batched[8][0]:.3f} / {batched[8][1]:.3f}, batch 64: {batched[64][0]:.3f} / "
        f"{batched[64][1]:.3f} (interleaved, median of {r.repeats}).",
        f"- Kernels ONNX Runtime runs per streaming frame (after its graph optimisations; batch-1 "
        f"sessions, as one env runs them): encoder {sum(kernels['encoder'].values())} "
        f"({kernels['encoder'].get('Conv', 0)} convolutions, {_reorders(kernels['encoder'])} NCHWc "
        f"layout conversions; without the rewrite {sum(kernels['encoder_no_rewrite'].values())} "
        f"with {_reorders(kernels['encoder_no_rewrite'])}; the vector env's dynamic-batch sessions "
        f"{sum(kernels['encoder_dynamic'].values())} with "
        f"{_reorders(kernels['encoder_dynamic'])}), "
        f"head {sum(kernels['head'].values())} (the head exported as trained: "
        f"{sum(kernels['training_head'].values())}). At 64 × 64 px input most of the encoder's "
        "kernels work on 16 × 16 px or smaller maps, so fixed per-kernel costs weigh about as much "
        "as arithmetic. The conversions left sit at the pooling of channel counts that are not a "
        "multiple of the CPU's block size (16 with AVX-512), and at the graph's ends.",
        "",
    ]


def _vector_lines(r: BenchRun) -> list[str]:
    vec = r.vec
    L = [
        "## Vector env steps / s (PID-VA on the estimate: residual mode, zero residual; default "
        "threads, autoreset)",
        "",
        "| obs_mode | 8 envs: env steps/s | 64 envs: env steps/s | 8 envs: CPU µs / env step | "
        "64 envs: CPU µs / env step |",
        "|---|---:|---:|---:|---:|",
    ]
    for mode in ("ffpm_ewrc", "ft"):
        L.append(
            f"| `{mode}` | {vec[(mode, 8)][0]:,.0f} | {vec[(mode, 64)][0]:,.0f} | "
            f"{vec[(mode, 8)][1]:.1f} | {vec[(mode, 64)][1]:.1f} |"
        )
    v64, cpu64 = vec[("ffpm_ewrc", 64)]
    cores = machine_info().logical_cores
    L += [
        "",
        f"Median of 3 runs of {r.vec_steps} vector steps after 20 warm-up steps; `ffpm_ewrc` runs "
        "the Rust FFPM (streaming) + EWRC inside the step, batched over the envs whose camera "
        "ticked "
        "(every 4th control step).",
        "",
        f"- Target ≥ {TARGET_VEC_64:,.0f} env steps/s at 64 envs in `ffpm_ewrc` on 2 cores: "
        f"**{'met' if v64 >= TARGET_VEC_64 else 'missed'}** ({v64:,.0f}; `ft` mode on the same "
        f"run: {vec[('ft', 64)][0]:,.0f}; the first target, {FIRST_TARGET_VEC_64:,.0f}: "
        f"{'met' if v64 >= FIRST_TARGET_VEC_64 else 'missed'}).",
        f"- CPU time per `ffpm_ewrc` env step at 64 envs: {cpu64:.1f} µs (all threads of this "
        f"process). With every one of the {cores} cores free and perfectly parallel work that "
        f"would allow at most {1e6 * (cores or 1) / cpu64:,.0f} env steps/s, on one free core "
        f"{1e6 / cpu64:,.0f} (upper bounds from CPU time, not measurements; the batched FFPM call "
        "inside the step is split over the vector env's `threads` lanes, one ONNX Runtime thread "
        "each, by default one lane per core).",
        "",
    ]
    return L


def format_bench(r: BenchRun) -> str:
    L = _header_lines(r) + _frame_table_lines(r) + _target_lines(r) + _kernel_lines(r)
    return "\n".join(L + _vector_lines(r))


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--model", type=Path, default=ROOT / "models" / "ffpm_t4.onnx")
    p.add_argument("--data", type=Path, default=ROOT / "data" / "ffpm_sim64")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "ffpm_bench.md")
    p.add_argument(
        "--frames", type=int, default=400, help="frames per timed run (Rust, onnxruntime)"
    )
    p.add_argument("--torch-frames", type=int, default=100, help="frames per timed PyTorch run")
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--vec-steps", type=int, default=200, help="vector steps per timed run")
    args = p.parse_args()
    os.chdir(ROOT)  # the vector env finds models/ffpm_t4.onnx from here
    r = measure(args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(format_bench(r))
    print(
        json.dumps(
            {
                "per_frame_ms": r.per_frame,
                "per_frame_cpu_ms": r.cpu,
                "vector_steps_per_s": {f"{m}/{n}": v[0] for (m, n), v in r.vec.items()},
                "vector_cpu_us_per_step": {f"{m}/{n}": v[1] for (m, n), v in r.vec.items()},
            }
        )
    )
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
