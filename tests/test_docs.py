"""The env's docstring follows Gymnasium's env-doc format and quotes the current defaults."""

from __future__ import annotations

import inspect
import re

import numpy as np

from tactile_gym import _core
from tactile_gym.config import default_config
from tactile_gym.envs import CircleSlideEnv, TactileForceEnv, args
from tactile_gym.envs._common import OBS_HIGH, OBS_LOW, OBS_NAMES
from tactile_gym.envs.args import (
    OBS_MODES,
    RENDER_MODES,
    EnvKwargs,
    VectorKwargs,
    arguments_table,
    resolve_kwargs,
)
from tactile_gym.vector import TactileForceVectorEnv

SECTIONS = (
    "## Description",
    "## Action Space",
    "## Observation Space",
    "## Rewards",
    "## Starting State",
    "## Episode End",
    "## Arguments",
    "## Version History",
)


def test_sections_in_order() -> None:
    doc = TactileForceEnv.__doc__ or ""
    positions = [doc.find(s) for s in SECTIONS]
    assert all(p >= 0 for p in positions) and positions == sorted(positions)
    assert "## Version History" in (CircleSlideEnv.__doc__ or "")


def test_observation_table_lists_every_entry_with_bounds_and_unit() -> None:
    doc = TactileForceEnv.__doc__ or ""
    for i, (name, lo, hi) in enumerate(zip(OBS_NAMES, OBS_LOW, OBS_HIGH, strict=True)):
        row = re.search(
            rf"^\s*\| {i} \| ``{name}``[^|]*\| ([^|]+) \| ([^|]+) \| ([^|]+) \|$", doc, re.M
        )
        assert row, name
        assert np.float32(row.group(1)) == lo and np.float32(row.group(2)) == hi, name
        assert row.group(3).strip(), name


def test_every_argument_is_documented_from_the_one_spec() -> None:
    """The Arguments tables are the spec's rows, verbatim, and the spec is what the envs take."""
    doc = inspect.cleandoc(TactileForceEnv.__doc__ or "")
    assert arguments_table(EnvKwargs) in doc
    assert args.TABLE_MARKER not in doc
    assert list(resolve_kwargs(EnvKwargs, {})) == list(EnvKwargs.__annotations__)
    for name in EnvKwargs.__annotations__:
        assert doc.count(f"| ``{name}`` |") == 1, name
    vdoc = inspect.cleandoc(TactileForceVectorEnv.__doc__ or "")
    assert arguments_table(VectorKwargs) in vdoc and "num_envs" in vdoc
    # The env and the vector env hold the same resolved arguments.
    env, venv = TactileForceEnv(speed_pct=3), TactileForceVectorEnv(2, speed_pct=3, threads=1)
    env_args = env.__getstate__()["kwargs"]
    assert env_args == {k: venv.__getstate__()["kwargs"][k] for k in env_args}


def test_obs_mode_row_lists_every_mode() -> None:
    doc = TactileForceEnv.__doc__ or ""
    row = next(line for line in doc.splitlines() if "| ``obs_mode`` |" in line)
    assert OBS_MODES == ("oracle", "ft", "image", "ffpm", "ffpm_ewrc")
    for mode in OBS_MODES:
        assert f'``"{mode}"``' in row, mode
    for mode in RENDER_MODES:
        assert f'``"{mode}"``' in next(
            line for line in doc.splitlines() if "| ``render_mode`` |" in line
        ), mode


def test_info_section_lists_every_info_key() -> None:
    doc = " ".join((TactileForceEnv.__doc__ or "").split("## Info", 1)[1].split("##")[0].split())
    for key in _core.INFO_KEYS:
        assert f"``{key}``" in doc, key


def test_quoted_defaults_match_the_config() -> None:
    doc = " ".join((TactileForceEnv.__doc__ or "").split())
    task, ft = default_config()["task"], default_config()["ft"]
    for text in (
        f"``a * {task['max_action_velocity_m_s']:g}`` m/s",
        f"``a * {task['residual_velocity_m_s']:g}`` m/s",
        f"``Fz > {task['safety_force_n']:g} N``",
        f"``Fz < {task['contact_threshold_n']:g} N``",
        f"``reward_contact_loss = -{task['contact_loss_penalty']:g}``",
        f"``reward_safety = -{task['safety_penalty']:g}``",
        f"``reward_unfinished = -{task['unfinished_step_penalty']:g}``",
        f"``task.safety_force_n`` ({task['safety_force_n']:g} N)",
        f"``task.max_contact_loss_s`` ({task['max_contact_loss_s']:g} s)",
        f"({ft['delay_camera_frames']} camera frames",
        f"low-passed at {ft['bandwidth_hz']:g} Hz, {ft['noise_std_n']:g} N noise",
    ):
        assert text in doc, text


def test_effective_defaults_in_the_table_match_the_config() -> None:
    """The Default cells that quote what ``None`` means are the config's numbers."""
    spec = args.spec_of(EnvKwargs)
    cfg = default_config()
    quoted = {name: arg.default_cell() for name, (_, arg) in spec.items() if arg.default_doc}
    assert set(quoted) == {"speed_pct", "roughness_rms_m"}
    pct = float(re.findall(r"\(([\d.e-]+)\)", quoted["speed_pct"])[0])
    assert pct * _core.ROBOT_MAX_SPEED_MM_S / 100 == cfg["trajectory"]["speed_mm_s"]
    rough = float(re.findall(r"\(([\d.e-]+)\)", quoted["roughness_rms_m"])[0])
    assert rough == cfg["plate"]["roughness_rms_m"]
