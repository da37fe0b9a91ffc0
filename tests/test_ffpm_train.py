"""A 1-epoch training run on a tiny synthetic dataset: ONNX + JSON out, parity, eval-ffpm CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

import tactile_gym.ffpm
from tactile_gym.cli import main as cli_main
from tactile_gym.ffpm import evaluate, metrics, train
from tactile_gym.ffpm.dataset import DatasetError, concat_splits, load_dataset, manifest_sha256
from tactile_gym.ffpm.export import onnx_io, streaming_paths
from tactile_gym.ffpm.model import ModelConfig, build_from_config
from tactile_gym.ffpm.synthetic import make_synthetic_dataset
from tactile_gym.ffpm.train_loop import cosine_lr

torch.set_num_threads(1)  # torch's spinning worker threads stall on a shared 2-core machine

#: One seeded epoch of a 4-frame model: the settings every run here trains with.
FAST = {"frames": 4, "epochs": 1, "batch_size": 8, "seed": 0, "threads": 1, "progress": False}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("ffpm_train")
    make_synthetic_dataset(
        root / "data", n_episodes=6, frames_per_episode=20, resolution=32, seed=1
    )
    out = root / "models" / "tiny.onnx"
    record = train.train_ffpm(root / "data", out, **FAST)
    return root, out, record


def _sess(path: Path) -> ort.InferenceSession:
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def test_files_and_json_record(run):
    root, out, record = run
    enc, head = streaming_paths(out)
    for p in (out, enc, head, out.with_suffix(".json"), out.with_suffix(".pt")):
        assert p.exists(), p
    j = json.loads(out.with_suffix(".json").read_text())
    assert j["test_metrics"]["mae_n"] == pytest.approx(record["test_metrics"]["mae_n"])
    assert j["epochs_run"] == 1 and j["best_epoch"] == 1 and j["args"]["arch"] == "ffpm"
    assert j["dataset"]["manifest_sha256"] == manifest_sha256(root / "data")
    assert {"platform", "cpu_count", "torch", "device"} <= set(j["machine"])
    assert j["wall_time_s"] > 0 and j["seconds_per_1000_train_windows"] > 0
    split = load_dataset(root / "data").manifest["split"]
    assert j["dataset"]["split"]["test"] == split["test"]
    # Test metrics come from the exported ONNX file, on test episodes only (never training data).
    t = j["test_metrics"]
    assert t["model"] == str(out) and t["split"] == "test" and t["episode_ids"] == split["test"]
    assert not set(t["episode_ids"]) & set(split["train"])
    assert t["n_samples"] == len(split["test"]) * (20 - 4 + 1)
    for k in ("mae_n", "mse_n2", "mape_pct", "mape_magnitude_pct", "r2", "per_axis", "per_speed"):
        assert k in t
    assert np.isfinite(t["mae_n"]) and t["mae_n"] > 0


def test_onnx_io_names_and_shapes(run):
    _, out, _ = run
    enc, head = streaming_paths(out)
    full = onnx_io(out)
    assert full["inputs"] == [
        {"name": "frames", "type": "tensor(uint8)", "shape": ["batch", 4, 3, 32, 32]}
    ]
    assert full["outputs"] == [
        {"name": "force_n", "type": "tensor(float)", "shape": ["batch", 4, 3]}
    ]
    e = onnx_io(enc)
    d = int(e["metadata"]["tactile_gym.feature_dim"])
    assert e["inputs"] == [
        {"name": "frame_pair", "type": "tensor(uint8)", "shape": ["batch", 2, 3, 32, 32]}
    ]
    assert e["outputs"] == [{"name": "features", "type": "tensor(float)", "shape": ["batch", d]}]
    h = onnx_io(head)
    assert h["inputs"] == [{"name": "features", "type": "tensor(float)", "shape": ["batch", 4, d]}]
    assert h["outputs"] == [{"name": "force_n", "type": "tensor(float)", "shape": ["batch", 4, 3]}]
    assert (
        full["metadata"]["tactile_gym.frames"] == "4"
        and h["metadata"]["tactile_gym.role"] == "head"
    )
    assert e["metadata"]["tactile_gym.frame_pair_order"] == "current,previous"


def test_onnx_matches_pytorch_on_dataset_sequences(run):
    root, out, _ = run
    ckpt = torch.load(out.with_suffix(".pt"), weights_only=True)
    model = build_from_config(ModelConfig.from_dict(ckpt["model_config"]))
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    arrays = load_dataset(root / "data").load_split("test")
    index = arrays.index(4)
    frames = arrays.frames[index.frame_indices(np.arange(len(index)))]
    with torch.no_grad():
        ref = model(torch.from_numpy(frames)).numpy()
    got = _sess(out).run(["force_n"], {"frames": frames})[0]
    assert np.max(np.abs(got - ref)) <= 1e-4
    # Streaming: the ONNX encoder over a whole episode, then the ONNX head over each window.
    enc_path, head_path = streaming_paths(out)
    ep = arrays.frames[arrays.offsets[0] : arrays.offsets[1]]
    pairs = np.stack([ep, np.concatenate([ep[:1], ep[:-1]])], axis=1)  # (current, previous)
    feats = _sess(enc_path).run(["features"], {"frame_pair": pairs})[0]
    windows = np.stack([feats[s : s + 4] for s in range(len(ep) - 3)])
    streamed = _sess(head_path).run(["force_n"], {"features": windows})[0]
    assert np.max(np.abs(streamed - got[: len(ep) - 3])) <= 1e-4


def test_eval_ffpm_json_last_line(run, capsys):
    root, out, record = run
    assert (
        evaluate.main(
            ["--data", str(root / "data"), "--model", str(out), "--json", "--threads", "1"]
        )
        == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) > 1  # a human-readable summary precedes the JSON
    r = json.loads(lines[-1])
    for k in (
        "mae_n",
        "mse_n2",
        "mape_pct",
        "r2",
        "mape_magnitude_pct",
        "per_axis",
        "per_speed",
        "n_samples",
    ):
        assert k in r
    assert r["mae_n"] == pytest.approx(record["test_metrics"]["mae_n"], rel=1e-6)
    direct = evaluate.eval_ffpm(root / "data", out, "val", threads=1)
    assert direct["split"] == "val" and direct["mae_n"] == pytest.approx(
        record["val_metrics"]["mae_n"], rel=1e-6
    )


def test_predict_every_frame_leaves_each_episodes_first_frames_unscored(run):
    root, out, record = run
    arrays = load_dataset(root / "data").load_split("test")
    pred = evaluate.predict_every_frame(out, arrays, threads=1)
    assert pred.shape == (len(arrays), 3)
    t = FAST["frames"]
    unscored = np.zeros(len(arrays), bool)
    for lo in arrays.offsets[:-1]:
        unscored[lo : lo + t - 1] = True
    assert np.array_equal(np.isnan(pred[:, 0]), unscored)
    scored = ~unscored
    m = metrics.force_metrics(pred[scored], arrays.force_true[scored])
    assert m["mae_n"] == pytest.approx(record["test_metrics"]["mae_n"], rel=1e-6)


def _train_cli(root: Path, out: Path, *extra: str) -> int:
    """``train-ffpm`` on the fixture data, batch 8, a tiny time cap, one thread, quiet."""
    common = ["--batch-size", "8", "--max-minutes", "0.0001", "--threads", "1", "--quiet"]
    return train.main(["--data", str(root / "data"), "--out", str(out), *extra, *common])


def test_train_cli_baseline_with_time_limit(run):
    root, _, _ = run
    out = root / "models" / "gru.onnx"
    rc = _train_cli(root, out, "--arch", "cnn-gru", "--epochs", "3")
    assert rc == 0
    j = json.loads(out.with_suffix(".json").read_text())
    assert (
        j["args"]["arch"] == "cnn-gru"
        and j["stopped_by_time_limit"]
        and j["epochs_run"] == 1
        and j["steps"] == 1
    )
    assert "encoder" not in j["files"] and not streaming_paths(out)[0].exists()
    assert onnx_io(out)["inputs"][0]["name"] == "frames" and j["test_metrics"]["n_samples"] > 0


def test_train_cli_efficientvit_baseline(run):
    root, _, _ = run
    out = root / "models" / "evit.onnx"
    rc = _train_cli(
        root, out, "--arch", "efficientvit", "--frames", "1", "--efficientvit", "efficientvit_m0",
        "--epochs", "1",
    )  # fmt: skip
    assert rc == 0
    j = json.loads(out.with_suffix(".json").read_text())
    assert (
        j["model_config"]["arch"] == "efficientvit"
        and j["model_config"]["efficientvit"] == "efficientvit_m0"
    )
    assert max(j["export"]["max_abs_diff"].values()) < 1e-4 and j["test_metrics"]["n_samples"] > 0
    with pytest.raises(SystemExit, match="needs --arch efficientvit"):
        train.main(
            [
                "--data",
                str(root / "data"),
                "--out",
                str(out),
                "--efficientvit",
                "efficientvit_m1",
                "--quiet",
            ]
        )


def test_train_cli_mamba_sea_baseline(run):
    """Table I's Mamba-Sea trains, exports (the sequential scan) and matches PyTorch in ONNX."""
    root, _, _ = run
    out = root / "models" / "mamba.onnx"
    assert _train_cli(root, out, "--arch", "mamba-sea", "--frames", "4", "--epochs", "1") == 0
    j = json.loads(out.with_suffix(".json").read_text())
    assert j["model_config"]["arch"] == "mamba-sea" and j["model_config"]["mamba_dim"] == 64
    assert max(j["export"]["max_abs_diff"].values()) < 1e-4 and j["test_metrics"]["n_samples"] > 0
    assert "encoder" not in j["files"]


def test_exported_head_has_no_run_time_shape_arithmetic(run):
    """The head file is the lean StreamingHead: the LSTM's zero state is implicit, no Shape ops."""
    import onnx

    _, out, _ = run
    g = onnx.load(str(streaming_paths(out)[1])).graph
    ops = [n.op_type for n in g.node]
    assert "Shape" not in ops and "ConstantOfShape" not in ops
    (lstm,) = [n for n in g.node if n.op_type == "LSTM"]
    assert len(lstm.input) == 4
    assert (
        onnx_io(streaming_paths(out)[1])["metadata"]["tactile_gym.head_form"]
        == "streaming_export.StreamingHead"
    )


def test_export_ffpm_reexports_a_checkpoint(run, tmp_path, capsys):
    root, out, _ = run
    for suffix in (".onnx", ".encoder.onnx", ".head.onnx", ".json", ".pt"):
        (tmp_path / ("tiny" + suffix)).write_bytes(out.with_name("tiny" + suffix).read_bytes())
    new = tmp_path / "tiny.onnx"
    assert (
        cli_main(
            [
                "export-ffpm",
                "--checkpoint",
                str(tmp_path / "tiny.pt"),
                "--out",
                str(new),
                "--data",
                str(root / "data"),
            ]
        )
        == 0
    )
    assert "largest difference from PyTorch" in capsys.readouterr().out
    j = json.loads(new.with_suffix(".json").read_text())
    assert (
        j["reexports"][-1]["checkpoint"] == str(tmp_path / "tiny.pt")
        and max(j["export"]["max_abs_diff"].values()) <= 1e-4
    )
    # Same weights, same exporter: the full model and the encoder come out byte for byte the same.
    assert new.read_bytes() == out.read_bytes()
    assert streaming_paths(new)[0].read_bytes() == streaming_paths(out)[0].read_bytes()
    assert (
        cli_main(["export-ffpm", "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(new)])
        == 2
    )
    assert "missing.pt does not exist" in capsys.readouterr().err


def test_extra_train_adds_windows_but_keeps_val_and_test(run, tmp_path):
    root, _, record = run
    extra = tmp_path / "extra"
    make_synthetic_dataset(
        extra,
        n_episodes=3,
        frames_per_episode=20,
        resolution=32,
        seed=9,
        val_frac=0.0,
        test_frac=0.0,
    )
    rec = train.train_ffpm(
        root / "data",
        tmp_path / "more.onnx",
        **FAST,
        extra_train=[extra],
    )
    assert rec["dataset"]["train_windows"] == record["dataset"]["train_windows"] + 3 * (20 - 4 + 1)
    assert rec["dataset"]["extra_train"][0]["manifest_sha256"] == manifest_sha256(extra)
    assert rec["dataset"]["split"] == record["dataset"]["split"] and rec["args"]["extra_train"] == [
        str(extra)
    ]
    assert rec["test_metrics"]["episode_ids"] == record["test_metrics"]["episode_ids"]
    small = tmp_path / "small"
    make_synthetic_dataset(
        small,
        n_episodes=2,
        frames_per_episode=8,
        resolution=16,
        seed=2,
        val_frac=0.0,
        test_frac=0.0,
    )
    with pytest.raises(DatasetError, match="resolution"):
        train.train_ffpm(
            root / "data",
            tmp_path / "bad.onnx",
            epochs=1,
            threads=1,
            progress=False,
            extra_train=[small],
        )


def test_init_from_continues_the_checkpoint_and_keeps_its_provenance(run, tmp_path):
    root, out, record = run
    ckpt = out.with_suffix(".pt")
    # Zero epochs' worth of learning (lr 0): the fine-tuned model must equal its parent exactly.
    rec = train.train_ffpm(
        root / "data",
        tmp_path / "tuned.onnx",
        **FAST,
        init_from=ckpt,
        lr=0.0,
        lr_min=0.0,
        weight_decay=0.0,
    )
    assert rec["init_from"]["checkpoint"] == str(ckpt)
    assert rec["init_from"]["parent_record"]["history"] == record["history"]
    assert rec["windows_seen_total"] == rec["windows_seen"] + record["windows_seen"]
    assert rec["normalisation"]["force_offset_n"] == pytest.approx(
        record["normalisation"]["force_offset_n"]
    )
    # BatchNorm running statistics still move in train mode, so compare the weights, not the
    # outputs.
    parent = torch.load(ckpt, weights_only=True)["state_dict"]
    child = torch.load(tmp_path / "tuned.pt", weights_only=True)["state_dict"]
    for k, v in parent.items():
        if "running_" not in k and "num_batches" not in k:
            torch.testing.assert_close(child[k], v, rtol=0, atol=0, msg=k)
    with pytest.raises(ValueError, match="use_attention"):
        train.train_ffpm(
            root / "data",
            tmp_path / "bad.onnx",
            epochs=1,
            threads=1,
            progress=False,
            init_from=ckpt,
            use_attention=False,
        )
    with pytest.raises(FileNotFoundError, match="no such checkpoint"):
        train.train_ffpm(
            root / "data",
            tmp_path / "bad.onnx",
            epochs=1,
            threads=1,
            progress=False,
            init_from=tmp_path / "missing.pt",
        )


def test_fine_tune_on_an_imported_recording(run, tmp_path):
    """docs/force_model.md's workflow at toy scale: a real-sensor recording (frames + F/T CSV)
    imported, the trained checkpoint continued on it, the result scored by eval-ffpm."""
    from PIL import Image

    from tactile_gym.ffpm.dataset import import_recording
    from tactile_gym.ffpm.evaluate import eval_ffpm

    root, out, record = run
    frames_dir = tmp_path / "frames"
    frames_dir.mkdir()
    rng = np.random.default_rng(0)
    for k in range(60):  # 3 s at 20 fps, a frame index in each name
        Image.fromarray(rng.integers(0, 255, (40, 48, 3), dtype=np.uint8)).save(
            frames_dir / f"f_{k}.png"
        )
    with open(tmp_path / "ft.csv", "w") as f:
        f.write("t,fx,fy,fz,tx,ty,tz\n")
        for t in np.arange(0, 3.01, 0.01):
            f.write(f"{t:.2f},{0.1 * np.sin(t)},{0.0},{2 + np.sin(3 * t)},0,0,0\n")
    data = tmp_path / "mine"
    import_recording(
        frames_dir,
        tmp_path / "ft.csv",
        data,
        resolution=32,
        names="index",
        fps=20.0,
        chunk_s=0.6,
        split="auto",
    )
    tuned = train.train_ffpm(
        data,
        tmp_path / "mine.onnx",
        frames=4,
        epochs=1,
        batch_size=4,
        seed=0,
        threads=1,
        progress=False,
        init_from=out.with_suffix(".pt"),
        lr=3e-4,
    )
    assert tuned["init_from"]["parent_record"]["dataset"]["path"] == record["dataset"]["path"]
    assert tuned["dataset"]["path"] == str(data) and tuned["test_metrics"]["n_samples"] > 0
    again = eval_ffpm(data, tmp_path / "mine.onnx", "test")
    assert again["mae_n"] == pytest.approx(tuned["test_metrics"]["mae_n"])


def test_concat_splits_keeps_episodes_apart(run):
    root, _, _ = run
    a = load_dataset(root / "data").load_split("train")
    both = concat_splits([a, a])
    assert len(both) == 2 * len(a) and len(set(both.episode_ids.tolist())) == 2 * len(a.episode_ids)
    assert len(both.index(4)) == 2 * len(a.index(4))  # no window crosses the seam
    np.testing.assert_array_equal(both.frames[len(a) :], a.frames)


def test_same_seed_same_run(run):
    root, out, record = run
    again = train.train_ffpm(
        root / "data",
        root / "models" / "again.onnx",
        **FAST,
    )
    assert again["history"][0]["train_loss_total"] == record["history"][0]["train_loss_total"]
    assert again["test_metrics"]["mae_n"] == record["test_metrics"]["mae_n"]


def test_default_run_is_capped_to_fit_a_small_machine(monkeypatch):
    seen = {}
    monkeypatch.setattr(
        train,
        "train_ffpm",
        lambda *a, **kw: (
            seen.update(kw)
            or {
                "test_metrics": {},
                "files": {"full": "x.onnx"},
                "epochs_run": 0,
                "train_time_s": 0.0,
                "best_epoch": None,
            }
        ),
    )
    train.main(["--data", "d", "--out", "m.onnx"])
    assert seen["max_minutes"] == train.DEFAULT_MAX_MINUTES == 45.0 and seen["epochs"] == 200
    train.main(["--data", "d", "--out", "m.onnx", "--max-minutes", "0"])
    assert seen["max_minutes"] is None
    assert (
        train.main(["--data", "d", "--out", "m.onnx", "--init-from", "missing.pt"]) == 2
    )  # refused before training


def test_cosine_schedule():
    assert cosine_lr(1e-3, 1e-7, 0.0) == pytest.approx(1e-3)
    assert cosine_lr(1e-3, 1e-7, 0.5) == pytest.approx((1e-3 + 1e-7) / 2)
    assert cosine_lr(1e-3, 1e-7, 1.0) == pytest.approx(1e-7)


def test_environment_modules_import_no_torch():
    pkg_root = Path(tactile_gym.ffpm.__file__).absolute().parents[2]
    code = (
        "import sys\n"
        "import tactile_gym.ffpm, tactile_gym.ffpm.dataset, tactile_gym.ffpm.metrics, "
        "tactile_gym.ffpm.evaluate\n"
        "import tactile_gym.ffpm.synthetic, tactile_gym.ffpm.train\n"
        "import argparse\n"
        "p = argparse.ArgumentParser(); s = p.add_subparsers()\n"
        "tactile_gym.ffpm.train.add_parser(s); tactile_gym.ffpm.evaluate.add_parser(s); "
        "tactile_gym.ffpm.dataset.add_parser(s)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "print('ok')\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(pkg_root), os.environ.get("PYTHONPATH", "")]),
    }
    res = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_fig1c_check_scores_a_time_window_and_a_distance_window(run):
    """`fig1c_check` per speed: the SSIM over `report`'s 25-frame window and over the frames
    that span 75 mm of sliding at that speed, each the mean of `ssim_1d` over test episodes."""
    from tactile_gym.ffpm.fig1c_check import WINDOW_MM, distance_window, fig1c
    from tactile_gym.ffpm.report import ssim_1d

    root, out, _ = run
    res = fig1c(str(root / "data"), {"m": str(out)})
    ds = load_dataset(root / "data")
    arrays = ds.load_split("test")
    pred = evaluate.predict_every_frame(out, arrays, threads=1)
    assert ds.fps is not None and set(res) == {f"{v:g}" for v in arrays.speed_mm_s}
    for v, row in res.items():
        window = distance_window(WINDOW_MM, float(v), ds.fps)
        assert row["m"]["distance_window_frames"] == window
        sims, far = [], []
        for k in np.flatnonzero(arrays.speed_mm_s == float(v)):
            lo, hi = int(arrays.offsets[k]), int(arrays.offsets[k + 1])
            p, t = (
                pred[lo + FAST["frames"] - 1 : hi, 2],
                arrays.force_true[lo + FAST["frames"] - 1 : hi, 2],
            )
            sims.append(ssim_1d(p, t))
            far.append(ssim_1d(p, t, window=window))
        assert row["m"]["ssim_fz"] == pytest.approx(np.mean(sims))
        assert row["m"]["ssim_fz_distance"] == pytest.approx(np.mean(far))
