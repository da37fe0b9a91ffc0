"""EWRC evaluation (tactile_gym.ffpm.ewrc_eval) on the tiny fixture model and a synthetic
dataset."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from tactile_gym.commands.subcommand import keyword_args
from tactile_gym.errors import ConfigError
from tactile_gym.ffpm import ewrc_eval as E
from tactile_gym.ffpm.synthetic import make_synthetic_dataset

TINY = Path(__file__).parent / "fixtures" / "ffpm" / "ffpm_t4.onnx"
D, K, ALPHA = 4, 2, 0.8


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ewrc") / "synth64"
    make_synthetic_dataset(out, n_episodes=5, frames_per_episode=20, resolution=64, seed=3)
    return out


@pytest.fixture(scope="module")
def episode(data_dir: Path) -> dict:
    return E.load_episodes(data_dir, "train")[0]


def _raw(episode: dict) -> np.ndarray:
    est = E.study_estimator(TINY, "raw")
    return np.asarray(est.run_sequence(episode["frames"], np.zeros((len(episode["frames"]), 3))))


def _delayed_plus(fp: np.ndarray, bias: float) -> np.ndarray:
    """The reading that arrives at frame t: F_p(t − 4) + bias (start-up rows: anything)."""
    ft = np.empty_like(fp)
    ft[D:] = fp[:-D] + bias
    ft[:D] = fp[0] + bias
    return ft


@pytest.mark.parametrize("bias", [0.5, 0.0])
def test_constant_bias_is_added_back(episode: dict, bias: float) -> None:
    fp = _raw(episode)
    ft = _delayed_plus(fp, bias)
    est = E.study_estimator(TINY, "ewrc", E.ewrc_config(alpha=ALPHA, horizon=K))
    fc = np.asarray(est.run_sequence(episode["frames"], ft))
    shift = fc - fp
    # No residual before frame d; all K + 1 residuals from frame d + K on.
    np.testing.assert_allclose(shift[:D], 0.0, atol=1e-12)
    full = bias * sum(ALPHA ** (D + j) for j in range(K + 1))
    np.testing.assert_allclose(shift[D + K :], full, atol=1e-9)
    assert abs(full - bias) <= 0.001 * max(bias, 1e-9) + 1e-12  # Σ 0.8^k = 0.9994: ~the whole bias
    # Partial sums while the residual history fills.
    for t in range(D, D + K):
        np.testing.assert_allclose(
            shift[t], bias * sum(ALPHA ** (D + j) for j in range(t - D + 1)), atol=1e-9
        )
    # The Rust EWRC run offline over the same series agrees with the streaming estimator.
    rep, s = E.ewrc_correct(fp, ft, E.ewrc_config(alpha=ALPHA, horizon=K))
    np.testing.assert_allclose(rep, fc, atol=1e-12)
    np.testing.assert_allclose(s, shift, atol=1e-12)


@pytest.mark.parametrize("printed", [False, True])
def test_prediction_between_frames(printed: bool) -> None:
    """Eq. 16-21 through the Rust observer: p control ticks after a frame it returns
    F_c + g(p) S, with g = 1 - β^p (consistent) or -Σ_{i<=p} β^i (printed), g(0) = 0."""
    beta, steps, bias = 0.5, 3, 0.7
    ticked = np.arange(48) % 4 == 0
    fp = np.zeros((48, 3))
    fr = np.full((48, 3), bias)
    cfg = E.ewrc_config(alpha=ALPHA, horizon=K, beta=beta, prediction_steps=steps)
    cfg["printed_form"] = printed
    est = E.ewrc_observe(ticked, fp, fr, cfg)
    s = bias * sum(ALPHA ** (D + j) for j in range(K + 1))  # S once K + 1 residuals are in
    for p in range(4):
        g = 0.0 if p == 0 else -sum(beta**i for i in range(p + 1)) if printed else 1 - beta**p
        np.testing.assert_allclose(est[40 + p], s + g * s, atol=1e-12)
    with pytest.raises(ConfigError, match="ticked"):
        E.ewrc_observe(~ticked, fp, fr, cfg)


def test_frame_rate_keys(data_dir: Path) -> None:
    r = E.evaluate_frame_rate(data_dir, TINY, "test")
    assert set(E.FRAME_RESULT_KEYS) <= set(r)
    for name in ("raw", "ewrc"):
        s = r[name]
        assert set(E.SCORE_KEYS) <= set(s)
        assert len(s["per_axis_mae_n"]) == 3 and len(s["per_axis_max_abs_n"]) == 3
        assert s["n_frames"] == sum(len(ep) - 3 for ep in r["_preds"][name])
        for sp in s["per_speed"].values():
            assert set(E.SCORE_KEYS) - {"per_speed"} <= set(sp)
    assert r["ewrc_config"] == E.DEFAULT_EWRC
    assert len(r["reduction_pct"]["per_axis"]) == 3 and len(r["max_abs_change_n"]) == 3
    assert isinstance(r["target_met"], bool)
    json.dumps({k: v for k, v in r.items() if k != "_preds"})


def test_tuning_grid(data_dir: Path) -> None:
    eps = E.load_episodes(data_dir, "val")
    raw = E.run_sequences(E.study_estimator(TINY, "raw"), eps)
    t = E.tune_frame_rate(raw, eps, 3, alphas=(0.5, 0.8), horizons=(0, 2))
    assert len(t["grid"]) == 4
    assert t["best"]["mae_n"] == min(g["mae_n"] for g in t["grid"])


def test_control_rate_replay_matches_the_rollouts() -> None:
    cfg = json.loads(E.env_config_json(150.0))
    cfg["trajectory"]["line_length_m"] = 0.02  # ~27 control steps
    text = json.dumps(cfg)
    raw = E.rollout(text, E.study_estimator(TINY, "raw"), 7, "true")
    assert raw["ticked"][0] and raw["steps"] == len(raw["true"]) - 1
    for ewrc in (
        E.ewrc_config(),
        E.ewrc_config(beta=0.2, printed_form=True),
        E.ewrc_config(prediction_steps=0),
    ):
        r = E.rollout(text, E.study_estimator(TINY, "ewrc", ewrc), 7, "true")
        np.testing.assert_array_equal(r["true"], raw["true"])  # paired: same trajectory
        np.testing.assert_allclose(
            E.ewrc_observe(raw["ticked"], raw["estimate"], raw["measured"], ewrc),
            r["estimate"],
            atol=1e-9,
        )


def test_cli_parsers() -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="cmd")
    E.add_parser(sub)
    report = sub.add_parser("report").add_subparsers(dest="report")
    E.add_report_parser(report)
    a = parser.parse_args(
        ["ewrc-eval", "--data", "d", "--model", "m.onnx", "--speeds", "20,150", "--horizons", "0,2"]
    )
    assert a.func is E.run and a.speeds == [20.0, 150.0] and a.horizons == [0, 2]
    b = parser.parse_args(["report", "ewrc", "--data", "d", "--model", "m.onnx"])
    assert b.func is E.run and b.out == Path("docs/results/ewrc.md")
    # Every keyword of build_report has an option behind it; the flags land on the right names.
    line = ["report", "ewrc", "--data", "d", "--model", "m", "--seeds", "5"]
    kw = keyword_args(E.build_report, parser.parse_args(line), command="x")
    assert kw["n_seeds"] == 5 and kw["control"] and kw["progress"] and kw["command"] == "x"
    kw = keyword_args(
        E.build_report, parser.parse_args([*line, "--quiet", "--no-control"]), command="y"
    )
    assert not kw["control"] and not kw["progress"]


def test_keyword_args_refuses_a_parameter_with_no_option() -> None:
    def work(path: str, *, seed: int = 0, extra: int = 1) -> None: ...

    args = argparse.Namespace(seed=3)
    assert keyword_args(work, args, extra=2) == {"seed": 3, "extra": 2}
    with pytest.raises(TypeError, match="extra"):
        keyword_args(work, args)


def _ceiling_episodes(
    rng: np.random.Generator, kind: str, n_eps: int = 6, n: int = 200
) -> tuple[list, list]:
    """Synthetic (F_p, episode) pairs: FFPM error a per-episode bias (slow) or white noise (fast);
    the F/T reading is the true force 4 frames late."""
    raws, eps = [], []
    for _ in range(n_eps):
        true = rng.normal(2.0, 1.0, size=(n, 3))
        err = (
            np.broadcast_to(rng.normal(0.0, 0.5, size=3), (n, 3))
            if kind == "bias"
            else rng.normal(0.0, 0.5, size=(n, 3))
        )
        ft = np.empty_like(true)
        ft[D:], ft[:D] = true[:-D], true[0]
        raws.append(true - err)
        eps.append({"force_true": true, "ft": ft})
    return raws, eps


@pytest.mark.parametrize("kind", ["bias", "white"])
def test_residual_ceiling_separates_slow_from_fast_errors(kind: str) -> None:
    rng = np.random.default_rng(11)
    vr, val = _ceiling_episodes(rng, kind)
    tr, test = _ceiling_episodes(rng, kind)
    c = E.residual_ceiling(vr, val, tr, test, skip=3, delay=D, horizon=6)
    for source in ("measured", "oracle"):
        cut = np.asarray(c[source]["mae_cut_pct"])
        assert len(c[source]["weights"]) == 3 and len(c[source]["weights"][0]) == 7
        if kind == "bias":
            assert np.all(cut > 80.0), cut  # a slow error is removed by its delayed residual
        else:
            assert np.all(np.abs(cut) < 5.0), cut  # a white error cannot be predicted from the past
    ac = np.asarray(c["autocorr_lag_d"])
    assert np.all(ac > 0.9) if kind == "bias" else np.all(np.abs(ac) < 0.1), ac


def test_python_mirror_of_the_rust_default_config(episode: dict) -> None:
    """DEFAULT_EWRC is what ``EwrcConfig::default()`` holds: both estimators give the same
    output."""
    ft = _delayed_plus(_raw(episode), 0.3)
    rust_default = E.study_estimator(TINY, "ewrc", None).run_sequence(episode["frames"], ft)
    mirror = E.study_estimator(TINY, "ewrc", E.DEFAULT_EWRC).run_sequence(episode["frames"], ft)
    np.testing.assert_array_equal(np.asarray(rust_default), np.asarray(mirror))
    other = E.study_estimator(TINY, "ewrc", E.ewrc_config(alpha=0.8)).run_sequence(
        episode["frames"], ft
    )
    assert np.abs(np.asarray(other) - np.asarray(rust_default)).max() > 1e-6  # the test can fail


def test_build_report_writes_markdown_and_summary(data_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "ewrc.md"
    r = E.build_report(
        data_dir,
        TINY,
        out,
        control=False,
        progress=False,
        command="test",
        alphas=[0.5, 0.8],
        horizons=[0, 2],
    )
    text = out.read_text()
    assert (
        "## 1. Frame rate (Eq. 14), test split" in text
        and "## 2. Tuning α and K on the validation split" in text
    )
    best = r["tuning"]["best"]
    assert (
        f'ewrc={{"alpha": {best["alpha"]:g}, "horizon": {best["horizon"]}}}' in text
    )  # the env kwarg to use them
    s = json.loads(out.with_suffix(".json").read_text())
    assert s["tuned"]["config"]["alpha"] == best["alpha"] and s["raw"]["n_frames"] > 0
    assert all((tmp_path / f).exists() for f in s["figures"])
