"""The recorder's driver mixes: each driver reaches the states it promises, mixes are checked,
the manifest says how a dataset was driven, and the legacy mix is the old recorder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_gym import _core
from tactile_gym.config import deep_merge
from tactile_gym.errors import ConfigError
from tactile_gym.ffpm import record
from tactile_gym.ffpm import record_drivers as rd
from tactile_gym.ffpm.dataset import DatasetError, load_dataset

PROFILE = {"min_force_n": 0.5, "max_force_n": 6.0, "segment_s": 0.6}
#: 3 s of track at 100 mm/s: room for a few scripted events, ~150 frames.
TRACK = {"trajectory": {"kind": "line", "speed_mm_s": 100.0}}


def _cfg(resolution: int = 32) -> dict:
    return deep_merge(record.base_config(None, resolution=resolution), TRACK)


@pytest.fixture(scope="module")
def episodes():
    return {d: rd.drive_episode(_cfg(), d, 11, PROFILE) for d in rd.DRIVERS}


def test_every_driver_records_whole_episodes_of_frames(episodes):
    for name, d in episodes.items():
        n = len(d["time_s"])
        assert d["frames"].shape == (n, 3, 32, 32) and d["frames"].dtype == np.uint8, name
        assert d["force_true"].shape == (n, 3) and d["ft_measured"].shape == (n, 6), name
        assert np.allclose(np.diff(d["time_s"]), 0.02), name
        # No driver ends its episode early: the track (3 s + ramp) is done.
        assert d["time_s"][-1] > 2.9, name


def test_drivers_reach_the_states_they_promise(episodes):
    fz = {k: d["force_true"][:, 2] for k, d in episodes.items()}
    out = {k: float(np.mean(f < 0.05)) for k, f in fz.items()}
    # Lift-offs, hovers and impacts leave contact; the legacy recorder barely does.
    assert out["lift-off"] > 0.05 and out["light-contact"] > 0.05 and out["impact"] > 0.05
    light = fz["light-contact"]
    assert np.mean((light >= 0.05) & (light < 1.0)) > 0.2
    assert fz["impact"].max() > 10.0 and fz["impact"].max() < 35.0
    # Re-contacts: the force goes from out of contact back above 0.5 N.
    for name in ("lift-off", "impact", "light-contact"):
        contact = fz[name] > 0.5
        assert np.sum(~contact[:-1] & contact[1:]) >= 1, name
    # The impact driver's force changes fast (> 50 N/s) more often than the legacy recorder's.
    fast = {k: np.mean(np.abs(np.diff(f)) / 0.02 > 50.0) for k, f in fz.items()}
    assert fast["impact"] > 2 * fast["pid-va-profile"]
    # Random velocity has no force target; the force-tracking drivers have one.
    assert np.all(np.isnan(episodes["random-velocity"]["desired_n"]))
    assert np.all(np.isfinite(episodes["p-high"]["desired_n"]))


def test_a_high_gain_p_law_bounces():
    # No nuts: the bouncing is the law's own, not a nut's.
    cfg = deep_merge(_cfg(), {"task": rd.RECORDING_TASK, "nuts": {"nuts": []}})
    flat = rd.SmoothProfile(np.random.default_rng(0), 5.0, 2.0, 2.0, 0.6)
    low = rd.law_rollout(cfg, rd._PiLaw(flat, 0.02), 3).frame_record()["force_true"][:, 2]
    high = rd.law_rollout(cfg, rd._PiLaw(flat, 0.12), 3).frame_record()["force_true"][:, 2]
    assert np.mean(high[10:] < 0.05) > 0.05 and np.mean(low[10:] < 0.05) == 0.0
    assert high[10:].std() > 2 * low[10:].std()


def test_drivers_are_deterministic_in_the_seed():
    a = rd.drive_episode(_cfg(), "impact", 4, PROFILE)
    b = rd.drive_episode(_cfg(), "impact", 4, PROFILE)
    c = rd.drive_episode(_cfg(), "impact", 5, PROFILE)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert not np.array_equal(a["force_true"], c["force_true"])


def test_legacy_driver_is_the_rust_recorder():
    d = rd.drive_episode(_cfg(), "pid-va-profile", 9, PROFILE)
    ref = _core.record_episode(json.dumps(_cfg()), 9, **PROFILE)
    for k, v in ref.items():
        assert np.array_equal(d[k], np.asarray(v)), k


def test_policy_driver_ends_at_the_envs_safety_limit(monkeypatch):
    # The F/T card presses through a nut at 150 mm/s: the episode ends on the first control row
    # above the env's 25 N (the laws' recording limit, 60 N, would let it press on).
    cfg = deep_merge(_cfg(64), {"trajectory": {"speed_mm_s": 150.0}})
    seen = {}
    real = rd.policy_rollout

    def spy(config, card, seed, **kw):
        seen["rollout"] = real(config, card, seed, **kw)
        return seen["rollout"]

    monkeypatch.setattr(rd, "policy_rollout", spy)
    rd.drive_episode(cfg, "policy:ppo-residual-fs4-ft", 0, PROFILE)
    r = seen["rollout"]
    fz = r.rows["force_true"][:, 2]
    assert r.terminated and 25.0 < fz[-1] < 60.0 and np.all(fz[:-1] <= 25.0)


def test_policy_driver_runs_a_shipped_card_on_its_own_observation():
    cfg = deep_merge(_cfg(64), {"trajectory": {"line_length_m": 0.06, "line_start_m": [-0.03, 0]}})
    d = rd.drive_episode(cfg, "policy:ppo-residual-fs4-oracle", 2, PROFILE)
    assert len(d["time_s"]) > 20 and d["frames"].shape[2:] == (64, 64)
    assert np.all(d["desired_n"] == 2.0)


def test_parse_mix_presets_and_weights():
    assert rd.parse_mix("legacy") == {"pid-va-profile": 1.0}
    cov = rd.parse_mix("coverage")
    assert set(rd.DRIVERS) <= set(cov) and abs(sum(cov.values()) - 1.0) < 1e-12
    assert {k for k in cov if k.startswith("policy:")} == {
        f"policy:{n}" for n in rd.COVERAGE_POLICIES
    }
    assert set(rd.COVERAGE_POLICIES) <= set(rd.shipped_policy_cards())
    assert rd.parse_mix("impact=3, p-high") == {"impact": 0.75, "p-high": 0.25}
    assert rd.parse_mix(rd.format_mix(cov)) == pytest.approx(cov)


@pytest.mark.parametrize(
    ("spec", "names"),
    [
        ("bogus", "'bogus'"),
        ("impact=0", "'impact'"),
        ("impact=-1", "'impact'"),
        ("impact=nan", "'impact'"),
        ("impact=x", "'x'"),
        ("impact,impact", "twice"),
        ("impact,,p-high", "empty"),
        ("policy:nope", "'policy:nope'"),
        ({}, "no drivers"),
    ],
)
def test_bad_mixes_are_named_errors(spec, names):
    with pytest.raises(DatasetError, match=names):
        rd.parse_mix(spec)


def test_assign_drivers_follows_the_shares_at_every_prefix():
    rng = np.random.default_rng(0)
    mix = {"a": 0.5, "b": 0.3, "c": 0.2}
    got = rd.assign_drivers(mix, 100, rng)
    for n in range(1, 101):
        for k, w in mix.items():
            assert abs(got[:n].count(k) - w * n) <= 1.0, (n, k)


def test_every_split_gets_the_mix_even_with_one_episode_per_condition():
    # 4 speeds x 1 episode per split: a per-group rule would give every test episode the
    # heaviest driver; the round robin spreads the split over the mix.
    plan = [("line", v, s) for v in (20.0, 50.0, 100.0, 150.0) for s in ("train", "val", "test")]
    got = rd.plan_drivers(
        {"a": 0.25, "b": 0.25, "c": 0.25, "d": 0.25}, plan, np.random.default_rng(1)
    )
    for split in ("train", "val", "test"):
        assert sorted(d for d, e in zip(got, plan, strict=True) if e[2] == split) == list("abcd")


SHORT = {"trajectory": {"line_length_m": 0.12, "line_start_m": [-0.06, 0.0]}}


def test_manifest_names_the_mix_and_each_episodes_driver(tmp_path):
    out = tmp_path / "d"
    record.record_dataset(
        out, ("line",), (150,), episodes=4, seed=3, resolution=32, config=SHORT,
        drivers="impact=1,lift-off=1", command="test", progress=False,
    )  # fmt: skip
    m = load_dataset(out, verify=True).manifest
    rec = m["extra"]["recorder"]
    assert rec["driver_mix"] == {"impact": 0.5, "lift-off": 0.5}
    assert rec["driver_mix_spec"] == "impact=0.5,lift-off=0.5"
    per = rec["episodes_per_driver"]
    assert set(per) == {"impact", "lift-off"} and sum(per.values()) == 4 and min(per.values()) >= 1
    assert rec["recording_task"]["laws"]["safety_force_n"] == rd.RECORDING_TASK["safety_force_n"]
    drivers = [e["extra"]["driver"] for e in m["episodes"]]
    assert {d: drivers.count(d) for d in per} == per
    # The two-episode train split holds one of each.
    assert sorted(e["extra"]["driver"] for e in m["episodes"] if e["split"] == "train") == [
        "impact",
        "lift-off",
    ]


def test_legacy_mix_records_what_the_old_recorder_did(tmp_path):
    out = tmp_path / "d"
    record.record_dataset(
        out, ("line",), (150,), episodes=3, seed=5, resolution=32, config=SHORT, command="t",
        progress=False,
    )  # fmt: skip
    ds = load_dataset(out)
    m = ds.manifest
    assert m["extra"]["recorder"]["driver_mix"] == {"pid-va-profile": 1.0}
    assert m["extra"]["recorder"]["recording_task"] is None
    for e in m["episodes"]:
        assert e["extra"]["driver"] == "pid-va-profile"
        ref = _core.record_episode(json.dumps(record.episode_config(m, e)), e["seed"], **PROFILE)
        assert np.array_equal(ds.episode(e["episode_id"]).frames, ref["frames"])


def test_a_policy_that_cannot_see_the_recording_is_refused_before_recording(tmp_path):
    # The FFPM observation needs 64x64 frames: refused at planning, nothing written.
    with pytest.raises(DatasetError, match="policy:ppo-residual-fs4-ffpm_ewrc"):
        record.record_dataset(
            tmp_path / "d", ("line",), (150,), episodes=1, resolution=32, config=SHORT,
            drivers="policy:ppo-residual-fs4-ffpm_ewrc", progress=False,
        )  # fmt: skip
    assert not (tmp_path / "d").exists()


def test_cli_refuses_a_bad_mix(tmp_path, capsys):
    code = record.main(["--out", str(tmp_path / "d"), "--drivers", "impact=2,warp=1", "--quiet"])
    assert code != 0
    assert "'warp'" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    ("option", "value"), [("min_force_n", 0.0), ("max_force_n", 0.2), ("segment_s", 0.0)]
)
def test_bad_profile_options_are_refused_for_every_mix(tmp_path, option, value):
    with pytest.raises(ConfigError, match=f"record.{option}"):
        record.record_dataset(
            tmp_path / "d", ("line",), (150,), episodes=1, resolution=32, config=SHORT,
            drivers="impact", progress=False, **{option: value},
        )  # fmt: skip
    assert not (tmp_path / "d").exists()


def test_a_mixed_recording_is_bit_identical_from_the_same_seed(tmp_path):
    from tactile_gym.ffpm.dataset import content_sha256

    def rec(out, seed):
        record.record_dataset(
            out, ("line",), (150,), episodes=3, seed=seed, resolution=32, config=SHORT,
            drivers="p-high,lift-off,policy:ppo-residual-fs4-oracle", command="t",
            progress=False,
        )  # fmt: skip
        return content_sha256(out)

    a, b, c = rec(tmp_path / "a", 7), rec(tmp_path / "b", 7), rec(tmp_path / "c", 8)
    assert a == b and a != c


def test_the_per_episode_function_is_picklable_and_pure():
    import pickle

    plan = record.plan_recording(
        ("line",), (150,), 3, 4, 32, 50, balance=True, config=SHORT, val_frac=0.15,
        test_frac=0.15, mix="impact,p-high",
    )  # fmt: skip
    again = pickle.loads(pickle.dumps((plan, record.episode_record)))
    a, b = record.episode_record(plan, 1), again[1](again[0], 1)
    assert a["extra"] == b["extra"] and np.array_equal(a["frames"], b["frames"])
    assert a["extra"]["driver"] == plan.drivers[1]
