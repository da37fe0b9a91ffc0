"""`tactile-gym dataset`: a tiny simulated recording round-trips, and the command parses."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.ffpm import dataset as dsmod
from tactile_gym.ffpm import record
from tactile_gym.ffpm.dataset import SPLITS, DatasetError, load_dataset

#: A short line (~40 frames at 150 mm/s) keeps the whole module to a few seconds.
SHORT = {"trajectory": {"line_length_m": 0.12, "line_start_m": [-0.06, 0.0]}}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "d"
    path = record.record_dataset(
        out,
        trajectories=("line",),
        speeds_mm_s=(150,),
        episodes=3,
        seed=5,
        resolution=32,
        config=SHORT,
        command="tactile-gym dataset --test",
        progress=False,
    )
    return out, path


def test_round_trip_through_load_dataset(recorded):
    out, path = recorded
    assert path == out / "manifest.json"
    ds = load_dataset(out, verify=True)
    m = ds.manifest
    assert (
        m["source"] == "simulator"
        and m["seed"] == 5
        and m["command"] == "tactile-gym dataset --test"
    )
    assert m["resolution"] == [32, 32] and m["fps"] == 50.0
    # The manifest's config is a complete, valid Rust config, and so is each episode's.
    assert set(m["config"]) == set(json.loads(_core.Env.default_config_json()))
    assert (
        m["config"]["camera"]["width_px"] == 32
        and m["config"]["trajectory"]["line_length_m"] == 0.12
    )
    for e in m["episodes"]:
        cfg = record.episode_config(m, e)
        assert (
            cfg["plate"]["surface_seed"] == e["seed"] and cfg["trajectory"]["speed_mm_s"] == 150.0
        )
        _core.Env(json.dumps(cfg))
    assert m["extra"]["recorder"]["episodes_per_condition"] == {
        "line": {"150": {"train": 1, "val": 1, "test": 1}}
    }
    for eid in ds.episode_ids():
        ep = ds.episode(eid)
        assert ep.frames.dtype == np.uint8 and ep.frames.shape[1:] == (3, 32, 32) and len(ep) > 20
        assert ep.speed_mm_s == 150.0 and ep.trajectory == "line"
        assert np.allclose(np.diff(ep.time_s), 0.02)
        # The sensor moves and presses: frames change over time, and the force is not constant.
        assert np.abs(np.diff(ep.frames.astype(np.int16), axis=0)).mean() > 0.5
        assert not np.array_equal(ep.frames[0], ep.frames[-1])
        assert np.ptp(ep.force_true[:, 2]) > 1.0


def test_splits_disjoint_in_episodes_seeds_and_plates(recorded):
    out, _ = recorded
    m = load_dataset(out).manifest
    by_split = {s: [e for e in m["episodes"] if e["split"] == s] for s in SPLITS}
    assert all(len(v) == 1 for v in by_split.values())
    seeds = [e["seed"] for e in m["episodes"]]
    plates = [e["extra"]["config_overrides"]["plate"]["surface_seed"] for e in m["episodes"]]
    assert len(set(seeds)) == len(seeds) == len(set(plates))
    assert [record.episode_seed(5, k) for k in range(3)] == sorted(seeds)
    ids = [set(m["split"][s]) for s in SPLITS]
    assert not (ids[0] & ids[1] or ids[0] & ids[2] or ids[1] & ids[2])


def test_balanced_counts_scale_with_speed():
    c = record.episode_counts((20, 50, 100, 150), 4)
    assert c[20.0] == {"train": 2, "val": 1, "test": 1}
    assert sum(c[150.0].values()) == 30 and c[150.0]["test"] == c[150.0]["val"] == 8
    assert record.episode_counts((20, 150), 4, balance=False)[150.0] == {
        "train": 2,
        "val": 1,
        "test": 1,
    }
    # Too few episodes for three splits: everything trains.
    assert record.episode_counts((150,), 2) == {150.0: {"train": 2, "val": 0, "test": 0}}


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="tactile-gym")
    record.add_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_parses_record_and_import_recording(tmp_path):
    a = _parse(
        [
            "dataset",
            "--out",
            "d",
            "--trajectory",
            "line",
            "--trajectory",
            "circle",
            "--speed-mm-s",
            "20,150",
            "--episodes",
            "2",
            "--seed",
            "3",
            "--resolution",
            "32",
        ]
    )
    assert (
        a.func is record.run
        and a.trajectory == [["line"], ["circle"]]
        and a.speed_mm_s == [[20.0, 150.0]]
    )
    assert (a.episodes, a.seed, a.resolution, a.frames_per_second) == (2, 3, 32, 50)
    b = _parse(["dataset", "record", "--out", "d", "--trajectory", "line,circle"])
    assert b.func is record.run and b.trajectory == [["line", "circle"]]
    c = _parse(["dataset", "import-recording", "--frames", "f", "--csv", "c.csv", "--out", "d"])
    assert c.func is dsmod.run and c.dataset_action == "import-recording"
    with pytest.raises(SystemExit):
        _parse(["dataset", "--out", "d", "--trajectory", "spiral"])
    with pytest.raises(DatasetError, match="--out is required"):
        record.run(_parse(["dataset"]))


def test_main_records_with_its_command_line(tmp_path, capsys):
    out = tmp_path / "m"
    rc = record.main(
        [
            "--out",
            str(out),
            "--trajectory",
            "line",
            "--speed-mm-s",
            "150",
            "--episodes",
            "1",
            "--resolution",
            "32",
            "--config",
            json.dumps(SHORT),
            "--quiet",
        ]
    )
    assert rc == 0 and "1 episodes" in capsys.readouterr().out
    m = load_dataset(out).manifest
    assert m["command"].startswith("python -m tactile_gym.ffpm.record --out ")
    assert [e["split"] for e in m["episodes"]] == ["train"]


def test_ssim_1d():
    from tactile_gym.ffpm.report import ssim_1d

    t = np.sin(np.linspace(0, 6, 200)) * 3 + 2
    assert ssim_1d(t, t) == pytest.approx(1.0)
    assert ssim_1d(t + 0.05 * np.cos(np.arange(200)), t) > ssim_1d(np.full(200, t.mean()), t)
    assert ssim_1d(t[:10], t[:10]) == pytest.approx(1.0)  # shorter than the window: one window


def test_report_from_exported_models(recorded, tmp_path):
    """`report ffpm` on untrained (exported, not trained) models: every section, plots, EWRC
    placeholder."""
    torch = pytest.importorskip("torch")
    from tactile_gym.ffpm.export import export_onnx
    from tactile_gym.ffpm.model import build_model
    from tactile_gym.ffpm.report import main as report_main

    torch.set_num_threads(1)
    data, _ = recorded
    sha = dsmod.manifest_sha256(data)
    models = tmp_path / "models"
    for key, arch, t in (("ffpm_t4", "ffpm", 4), ("baselines/cnn", "cnn", 1)):
        m = build_model(arch, t, 32, 32)
        m.set_normalisation([0.5] * 3, [0.2] * 3, [0.0, 0.0, 2.0], [1.0, 1.0, 1.0])
        export_onnx(m.eval(), models / f"{key}.onnx")
        rec = {
            "command": f"test {key}",
            "args": {"frames": t, "seed": 0},
            "epochs_run": 1,
            "epochs_requested": 1,
            "train_time_s": 1.0,
            "wall_time_s": 1.0,
            "machine": {},
            "normalisation": {"force_scale_n": [1.0, 1.0, 1.0]},
            "dataset": {"manifest_sha256": sha, "path": str(data)},
        }
        (models / f"{key}.json").write_text(json.dumps(rec))
    out = tmp_path / "docs" / "ffpm.md"
    assert (
        report_main(
            [
                "ffpm",
                "--models",
                str(models),
                "--data",
                str(data),
                "--table2-data",
                str(data),
                "--out",
                str(out),
                "--latency-runs",
                "3",
                "--quiet",
            ]
        )
        == 0
    )
    md = out.read_text()
    for heading in (
        "## Table I",
        "## Fig. 1c",
        "## Table II",
        "## Table III",
        "## Not run",
        "## EWRC",
    ):
        assert heading in md
    assert (
        "Not measured yet: run `tactile-gym ewrc-eval" in md
        and "`baselines/cnn_gru`: not run" in md
    )
    assert "python -m tactile_gym.ffpm.report ffpm --models" in md
    assert (tmp_path / "docs" / "ffpm" / "per_speed.png").stat().st_size > 0
    assert (tmp_path / "docs" / "ffpm" / "trace_150mm_s.png").exists()


def test_report_embeds_the_ewrc_summary_of_the_same_model(tmp_path):
    import hashlib

    from tactile_gym.ffpm.report_text import _ewrc_section

    model = tmp_path / "ffpm_t4.onnx"
    model.write_bytes(b"model bytes")
    axes = {
        "mae_n": 0.1,
        "per_axis_mae_n": [0.1, 0.08, 0.2],
        "per_axis_max_abs_n": [2.0, 2.0, 4.0],
        "n_frames": 10,
    }
    ewrc = {
        **axes,
        "config": {"alpha": 0.65, "horizon": 12},
        "reduction_pct": {"per_axis": [1.0, 2.0, 12.0]},
        "max_abs_change_n": [0.0, 0.0, 0.1],
        "target_met": False,
    }
    summary = {
        "header": {
            "model_sha256": hashlib.sha256(b"model bytes").hexdigest(),
            "command": "ewrc-eval",
            "date": "d",
            "machine": "m",
        },
        "paper_mae_n": {"ffpm": [0.15, 0.12, 0.16], "ewrc": [0.13, 0.10, 0.15]},
        "raw": axes,
        "default": ewrc,
        "tuned": ewrc,
        "target_mae_cut_pct": 10.0,
        "ceiling": {
            "measured": {"mae_cut_pct": [0.3, 1.0, 12.3]},
            "autocorr_lag_d": [0.06, 0.18, 0.32],
        },
        "figures": ["ewrc/fig6_forces.png", "ewrc/fig7_errors.png", "ewrc/control.png"],
    }
    js = tmp_path / "ewrc.json"
    js.write_text(json.dumps(summary))
    md = "\n".join(_ewrc_section(js, model))
    assert (
        "| EWRC tuned (α 0.65, K 12) | 0.100 | 0.080 | 0.200 | -1.0 % / -2.0 % / -12.0 % | no |"
        in md
    )
    assert "![fig6_forces](ewrc/fig6_forces.png)" in md and "control.png" not in md
    assert "-0.3 % / -1.0 % / -12.3 %" in md
    model.write_bytes(b"another model")
    assert "⚠" in "\n".join(_ewrc_section(js, model))


def test_report_follows_a_fine_tuned_models_lineage():
    """A ``--init-from`` run: epochs, windows, commands and training data of parent and child
    both appear, and the Fig. 1c data match uses every dataset the weights have seen."""
    from tactile_gym.ffpm import report_records as report

    def rec(cmd, data, extra, epochs, windows, parent=None):
        return {
            "command": cmd,
            "args": {"lr": 1e-3, "max_minutes": 10},
            "epochs_run": epochs,
            "epochs_requested": 40,
            "train_time_s": 60.0,
            "wall_time_s": 70.0,
            "windows_seen": windows,
            "windows_seen_total": windows + (parent["windows_seen"] if parent else 0),
            "dataset": {
                "path": data,
                "manifest_sha256": data,
                "train_samples": 10,
                "extra_train": [
                    {"path": e, "manifest_sha256": e, "train_episodes": [1], "train_samples": 5}
                    for e in extra
                ],
            },
            "init_from": {"checkpoint": "p.pt", "parent_record": parent} if parent else None,
        }

    parent = rec("train A", "base", ["x1"], 16, 700)
    child = rec("train B", "base", ["x1", "x2"], 7, 500, parent)
    assert report._lineage(child) == [parent, child]
    assert report._epochs(child) == "16+7" and report._epochs(parent) == "16"
    assert report._windows_seen(child) == 1200
    assert report._commands(child) == "`train A` then `train B`"
    assert "then" in report._train_data(child) and "x2" in report._train_data(child)
    assert report._training_data_key(child) == frozenset({"base", "x1", "x2"})
    assert report._training_data_key(child) != report._training_data_key(parent)
    # A CNN fine-tuned on the same data as the child (from a parent on less) matches it; one on
    # less does not.
    cnn = rec("cnn B", "base", ["x2"], 3, 100, rec("cnn A", "base", ["x1"], 7, 300))
    assert report._training_data_key(cnn) == report._training_data_key(child)


def test_segment_mm_spaces_the_profile_in_sliding_distance(tmp_path):
    """A profile in distance is, at each speed, the profile in time of segment_mm / speed: the
    same recording bit for bit; the manifest says which spacing each speed got."""

    def rec(out, **profile):
        record.record_dataset(
            out, ("line",), (150,), episodes=1, seed=3, resolution=32, config=SHORT,
            command="t", progress=False, **profile,
        )  # fmt: skip
        return load_dataset(out)

    by_mm, by_s = rec(tmp_path / "mm", segment_mm=30.0), rec(tmp_path / "s", segment_s=0.2)
    a, b = by_mm.load_split("train"), by_s.load_split("train")
    assert np.array_equal(a.force_true, b.force_true) and np.array_equal(a.frames, b.frames)
    kept = by_mm.manifest["extra"]["recorder"]["record_episode"]
    assert kept["segment_mm"] == 30.0 and kept["segment_s_by_speed"] == {"150": 0.2}
    assert "segment_s" not in kept
    assert by_s.manifest["extra"]["recorder"]["record_episode"] == {
        "min_force_n": 0.5, "max_force_n": 6.0, "segment_s": 0.2,
    }  # fmt: skip
    by_time = {"segment_s": 0.6}
    assert record.episode_profile(by_time, 30.0, 2.0) == {"segment_s": 15.0}
    assert record.episode_profile(by_time, None, 2.0) == by_time
    assert record.segment_s_for(1.0, 150.0) == 0.05  # the recorder's shortest spacing


@pytest.mark.parametrize("mm", [0.0, -5.0, float("nan")])
def test_a_bad_segment_mm_is_refused_before_anything_is_written(tmp_path, mm):
    with pytest.raises(DatasetError, match="segment_mm"):
        record.record_dataset(
            tmp_path / "d", ("line",), (150,), episodes=1, resolution=32, config=SHORT,
            segment_mm=mm, progress=False,
        )  # fmt: skip
    assert not (tmp_path / "d").exists()


def test_segment_s_and_segment_mm_together_are_refused(tmp_path, capsys):
    out = tmp_path / "d"
    args = ["--out", str(out), "--trajectory", "line", "--speed-mm-s", "150", "--episodes", "1"]
    with pytest.raises(SystemExit) as err:
        record.main([*args, "--segment-s", "1.0", "--segment-mm", "30", "--quiet"])
    assert err.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    assert not out.exists()


def test_a_segment_mm_too_long_for_the_slowest_speed_names_the_recorder_option(tmp_path):
    with pytest.raises(_core.ConfigError, match="record.segment_s"):
        record.record_dataset(
            tmp_path / "d", ("line",), (1.0, 150.0), episodes=1, resolution=32, config=SHORT,
            segment_mm=500.0, progress=False,
        )  # fmt: skip
    assert not (tmp_path / "d").exists()


def test_fig1c_distance_window_spans_the_same_plate_length_at_every_speed():
    from tactile_gym.ffpm.fig1c_check import WINDOW_MM, distance_window

    assert distance_window(WINDOW_MM, 150.0, 50.0) == 25  # the report's window at 150 mm/s
    assert distance_window(WINDOW_MM, 20.0, 50.0) == 188
    assert distance_window(1.0, 150.0, 50.0) == 2
