"""Built-in controllers: the Rust loop and the Python loop through the env agree bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import same
from tactile_gym import _core
from tactile_gym.controllers import TRACE_KEYS, run_controller
from tactile_gym.errors import ConfigError
from tactile_gym.metrics import metrics_from_trace


@pytest.mark.parametrize("obs_mode", ["oracle", "ft"])
@pytest.mark.parametrize("controller", ["pid-va", "admittance", "force-pi"])
def test_rust_and_python_loops_agree(controller: str, obs_mode: str) -> None:
    kw = dict(seed=4, obs_mode=obs_mode, speed_pct=5, max_steps=400)
    rust = run_controller("NutTrack-v0", controller, engine="rust", **kw)
    py = run_controller("NutTrack-v0", controller, engine="python", **kw)
    assert rust["engine"] == "rust" and py["engine"] == "python"
    assert rust["steps"] == py["steps"] > 0
    for key in (*TRACE_KEYS, "nut_regions"):
        assert same(rust[key], py[key]), key
    assert (rust["terminated"], rust["truncated"]) == (py["terminated"], py["truncated"])


def test_the_controller_sees_the_observed_force() -> None:
    oracle = run_controller("NutTrack-v0", "pid-va", obs_mode="oracle", max_steps=300)
    ft = run_controller("NutTrack-v0", "pid-va", obs_mode="ft", max_steps=300)
    image = run_controller("NutTrack-v0", "pid-va", obs_mode="image", max_steps=300)
    assert same(oracle["force_estimate"], oracle["force_true"])
    assert same(ft["force_estimate"], ft["force_measured"])
    # The image mode's state carries the F/T force: the controller acts exactly as in ft mode.
    assert image["engine"] == "python" and same(image["force_true"], ft["force_true"])
    assert not same(ft["force_true"], oracle["force_true"])


def test_pid_va_holds_two_newtons_off_the_nuts() -> None:
    trace = run_controller("NutTrack-v0", "pid-va", obs_mode="oracle")
    assert trace["truncated"] and not trace["terminated"]
    m = metrics_from_trace(trace, 2.0)
    assert m["rmse_off_nut_n"] < 0.2
    assert m["nut_max_overshoot_n"] > m["rmse_off_nut_n"]  # the nuts are felt


def test_controller_class() -> None:
    law = _core.Controller("pid-va")
    assert law.name == "pid-va" and set(_core.Controller.names()) == {
        "pid-va",
        "admittance",
        "force-pi",
    }
    # Too much force lifts (positive command), too little presses.
    assert law.command(3.0, 2.0, 0.005) > 0
    law.reset()
    assert law.command(1.0, 2.0, 0.005) < 0
    # Doubling the admittance's damping B halves the command (Eq. 26: v = drive / B).
    stiff = _core.Controller("pid-va", '{"damping_n_s_m": 200.0}')
    soft = _core.Controller("pid-va", '{"damping_n_s_m": 400.0}')
    assert soft.command(3.0, 2.0, 0.005) == pytest.approx(stiff.command(3.0, 2.0, 0.005) / 2)
    with pytest.raises(ConfigError, match=r"controller\.kp.*outside"):
        _core.Controller("pid-va", '{"kp": -5}')
    with pytest.raises(ConfigError, match="unknown field"):
        _core.Controller("pid-va", '{"gain": 1}')


def test_run_controller_argument_errors() -> None:
    with pytest.raises(ConfigError, match="controller"):
        run_controller(controller="bang-bang")
    with pytest.raises(ConfigError, match="engine"):
        run_controller(obs_mode="image", engine="rust")
    with pytest.raises(ConfigError, match="action_mode"):
        run_controller(action_mode="residual")


def test_domain_randomized_episode_runs_the_same_in_rust() -> None:
    kw = dict(seed=8, obs_mode="ft", domain_randomization=True, max_steps=200)
    rust = run_controller("NutTrack-v0", "pid-va", engine="rust", **kw)
    py = run_controller("NutTrack-v0", "pid-va", engine="python", **kw)
    assert rust["speed_mm_s"] == py["speed_mm_s"] != 20.0
    assert same(rust["force_true"], py["force_true"])
    assert np.all(np.diff(rust["time_s"]) > 0)


def test_residual_mode_with_zero_action_is_the_pid_va_law() -> None:
    import gymnasium as gym

    env = gym.make("tactile_gym/NutTrack-v0", action_mode="residual")
    _, info = env.reset(seed=0)
    residual = [info["force_true"][2]]
    for _ in range(300):  # off the nuts (the first is 4 s away at 20 mm/s)
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        residual.append(info["force_true"][2])
    velocity = run_controller("NutTrack-v0", "pid-va", seed=0, max_steps=300)
    np.testing.assert_allclose(residual, velocity["force_true"][:, 2], atol=1e-6)
    assert np.std(residual) > 0  # the law acts: the force is not frozen
