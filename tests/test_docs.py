"""The env's docstring follows Gymnasium's env-doc format and quotes the current defaults."""

from __future__ import annotations

import re

import numpy as np

from tactile_gym.config import default_config
from tactile_gym.envs import CircleSlideEnv, TactileForceEnv
from tactile_gym.envs._common import OBS_HIGH, OBS_LOW, OBS_NAMES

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
    for i, (name, lo, hi) in enumerate(zip(OBS_NAMES, OBS_LOW, OBS_HIGH)):
        row = re.search(
            rf"^\s*\| {i} \| ``{name}``[^|]*\| ([^|]+) \| ([^|]+) \| ([^|]+) \|$", doc, re.M
        )
        assert row, name
        assert np.float32(row.group(1)) == lo and np.float32(row.group(2)) == hi, name
        assert row.group(3).strip(), name


def test_every_init_argument_is_documented() -> None:
    import inspect

    doc = TactileForceEnv.__doc__ or ""
    for name in inspect.signature(TactileForceEnv.__init__).parameters:
        if name != "self":
            assert f"| ``{name}`` |" in doc, name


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
