"""The environment and the CLI's help work without torch (or SB3) installed."""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import sys

    BLOCKED = {"torch", "torchvision", "stable_baselines3", "tensorboard", "onnx"}

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"No module named {name!r} (blocked by the test)")
            return None

    sys.meta_path.insert(0, Block())

    import gymnasium as gym
    import numpy as np
    import tactile_gym
    from tactile_gym.cli import main

    env = gym.make("tactile_gym/NutTrack-v0", obs_mode="image")
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    venv = gym.make_vec(
        "tactile_gym/CircleSlide-v0", num_envs=2, vectorization_mode="vector_entry_point"
    )
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1), np.float32))
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    assert main(["run", "--json"]) == 0
    try:
        import tactile_gym.sb3
    except ImportError as e:
        assert "stable-baselines3" in str(e) or "Stable-Baselines3" in str(e), e
    else:
        raise AssertionError("tactile_gym.sb3 imported without SB3")
    loaded = BLOCKED & set(m.split(".")[0] for m in sys.modules)
    assert not loaded, sorted(loaded)
    print("OK")
    """
)


def test_env_and_cli_without_torch() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "OK"
