"""Hostile files and paths for the training commands: no pickle runs from a user's file, a bad
checkpoint is a ModelError naming it, an unwritable --out fails before any training."""

from __future__ import annotations

import io
import os
import pickle
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from tactile_gym.errors import ConfigError, ModelError, TactileGymError

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")


class _Boom:
    """Unpickling this runs ``os.system``: the attack the refusal guards against."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (f"touch {self.marker}",))


def _crafted_checkpoint(tmp_path: Path) -> tuple[Path, Path]:
    """``runs/x/last``'s SB3 files only, both crafted pickles; the marker they would create."""
    marker = tmp_path / "pwned"
    stem = tmp_path / "runs" / "x" / "last"
    stem.parent.mkdir(parents=True)
    for suffix in ("_vecnormalize.pkl", "_model.zip"):
        stem.with_name(stem.name + suffix).write_bytes(pickle.dumps(_Boom(marker)))
    return stem, marker


@pytest.mark.parametrize("normalize", [True, False])
def test_init_from_pickle_files_is_refused_without_the_flag(
    tmp_path: Path, normalize: bool
) -> None:
    from tactile_gym.rl.train import train

    stem, marker = _crafted_checkpoint(tmp_path)
    hp = tmp_path / "ppo.yml"
    norm = "\"{'norm_obs': True, 'norm_reward': True}\"" if normalize else "False"
    hp.write_text(
        f"tactile_gym/NutTrack-v0:\n  n_envs: 1\n  n_timesteps: 8\n  normalize: {norm}\n"
        "  n_steps: 8\n  batch_size: 8\n"
    )
    with pytest.raises(ConfigError) as err:
        train(
            "ppo",
            out=tmp_path / "out" / "ppo",
            hyperparams=hp,
            run_dir=tmp_path / "run",
            init_from=stem,
            tensorboard_log=None,
            progress=False,
        )
    msg = str(err.value)
    bad = "last_vecnormalize.pkl" if normalize else "last_model.zip"
    assert bad in msg and "--trust-pickle" in msg and "arbitrary code" in msg
    assert err.value.field == "init_from"
    assert not marker.exists()


def test_train_policy_help_says_pickle_can_run_code() -> None:
    from tactile_gym.commands import train_policy

    out = io.StringIO()
    with redirect_stdout(out), pytest.raises(SystemExit):
        train_policy.main(["--help"])
    text = " ".join(out.getvalue().split())
    assert "--trust-pickle" in text and "ARBITRARY CODE" in text


def _vec_env(n: int = 2) -> object:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(n)])


def test_normalisation_statistics_round_trip_exactly(tmp_path: Path) -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    from tactile_gym.rl import checkpoint as C

    vn = VecNormalize(_vec_env(), gamma=0.95, clip_obs=7.0, epsilon=1e-6)
    vn.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        vn.step(rng.uniform(-2, 2, size=(2, 1)).astype(np.float32))
    path = C.write_norm_stats(vn, tmp_path / "s.json")
    stats = C.read_norm_stats(path)
    obs = rng.normal(size=(5, 3))
    assert np.array_equal(stats.normalize_obs(obs), vn.normalize_obs(obs))
    again = C.vecnormalize_from_stats(_vec_env(), stats, training=True)
    for name in ("obs_rms", "ret_rms"):
        a, b = getattr(vn, name), getattr(again, name)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.var, b.var)
        assert a.count == b.count
    assert (again.gamma, again.clip_obs, again.epsilon) == (0.95, 7.0, 1e-6)


@pytest.mark.parametrize(
    "text", ["not json", '{"format": "other"}', '{"format": "tactile_gym.vecnormalize/1"}']
)
def test_bad_statistics_file_is_a_config_error_naming_it(tmp_path: Path, text: str) -> None:
    from tactile_gym.rl import checkpoint as C

    path = tmp_path / "bad_vecnormalize.json"
    path.write_text(text)
    with pytest.raises(ConfigError, match="bad_vecnormalize.json"):
        C.read_norm_stats(path)


def test_params_round_trip_and_random_bytes(tmp_path: Path) -> None:
    from stable_baselines3 import SAC

    from tactile_gym.rl import checkpoint as C

    a = SAC("MlpPolicy", _vec_env(1), seed=1, device="cpu", learning_starts=0)
    with torch.no_grad():
        a.log_ent_coef.fill_(0.25)
    path = C.write_params(a, tmp_path / "a_params.pt")
    b = SAC("MlpPolicy", _vec_env(1), seed=2, device="cpu", learning_starts=0)
    C.load_params(b, path)
    for k, v in a.policy.state_dict().items():
        assert torch.equal(v, b.policy.state_dict()[k])
    assert float(b.log_ent_coef.detach()) == 0.25
    junk = tmp_path / "junk_params.pt"
    junk.write_bytes(os.urandom(256))
    with pytest.raises(ModelError, match="junk_params.pt"):
        C.load_params(b, junk)


def test_ffpm_checkpoint_of_random_bytes_is_a_model_error(tmp_path: Path) -> None:
    from tactile_gym.ffpm.model import load_checkpoint

    junk = tmp_path / "junk.pt"
    junk.write_bytes(os.urandom(512))
    with pytest.raises(ModelError, match="junk.pt"):
        load_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(ModelError, match="other.pt"):
        load_checkpoint(other)
    with pytest.raises(ModelError, match="missing.pt"):
        load_checkpoint(tmp_path / "missing.pt")


def test_train_ffpm_unwritable_out_fails_before_reading_data(tmp_path: Path) -> None:
    from tactile_gym.ffpm.train import train_ffpm

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(TactileGymError, match="a_file"):
        # The dataset does not exist either: the --out check must come first.
        train_ffpm(tmp_path / "no_data", blocker / "m.onnx", epochs=1, progress=False)


def test_train_ffpm_cli_unwritable_out_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tactile_gym.cli import main

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc = main(["train-ffpm", "--data", str(tmp_path), "--out", str(blocker / "m.onnx")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "--out" in err and "a_file" in err


def test_init_from_the_safe_files_continues_without_the_flag(tmp_path: Path) -> None:
    from tactile_gym.rl import checkpoint as C
    from tactile_gym.rl.train import train

    common = dict(n_envs=4, eval_freq=10**9, tensorboard_log=None, progress=False)
    first = train(
        "ppo",
        "NutTrack-v0",
        "ft",
        "velocity",
        256,
        0,
        tmp_path / "a",
        **common,
        run_dir=tmp_path / "run_a",
    )
    last = tmp_path / "run_a" / "last"
    assert C.params_path(last).is_file() and C.stats_path(last).is_file()
    for suffix in ("_model.zip", "_vecnormalize.pkl"):  # no pickle is needed to go on
        (tmp_path / "run_a" / f"last{suffix}").unlink()
    second = train(
        "ppo",
        "NutTrack-v0",
        "ft",
        "velocity",
        256,
        0,
        tmp_path / "b",
        **common,
        run_dir=tmp_path / "run_b",
        init_from=last,
    )
    assert second["training"]["train"]["init_from"] == str(last) and first["name"] == "a"
    assert (
        second["training"]["parent"]["train"]["timesteps"]
        == first["training"]["train"]["timesteps"]
    )
    stats_a = C.read_norm_stats(C.stats_path(last))
    stats_b = C.read_norm_stats(C.stats_path(tmp_path / "run_b" / "last"))
    # Continued: the second run's counts start from the first run's.
    assert stats_b.obs_rms.count > stats_a.obs_rms.count
