"""The envs' constructor arguments, declared once: each one's name, type, default and the row it
gets in the docs' Arguments table. The single env, the circle env and the vector env take them
as ``**kwargs: Unpack[EnvKwargs]``, so a type checker still checks every keyword."""

# No ``from __future__ import annotations``: the ``Annotated`` specs below are read at run time.

import os
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Annotated, Any, TypedDict, get_args, get_origin, get_type_hints

from gymnasium.vector import AutoresetMode

from tactile_gym.config import DomainRandomization
from tactile_gym.errors import config_error
from tactile_gym.estimators import ESTIMATOR_OBS_MODES

if sys.version_info >= (3, 11):
    from typing import Unpack
else:  # pragma: no cover - Python 3.10 (typing_extensions comes with gymnasium)
    from typing_extensions import Unpack

__all__ = [
    "ACTION_MODES",
    "Arg",
    "EnvKwargs",
    "OBS_MODES",
    "RENDER_MODES",
    "TACTILE_LAYOUTS",
    "TRACKS",
    "Unpack",
    "VECTOR_ENVS",
    "VECTOR_RENDER_MODES",
    "VecEnvKwargs",
    "VectorKwargs",
    "arguments_table",
    "resolve_kwargs",
    "spec_of",
    "with_arguments_table",
]

OBS_MODES: tuple[str, ...] = ("oracle", "ft", "image", *ESTIMATOR_OBS_MODES)
ACTION_MODES: tuple[str, ...] = ("velocity", "residual")
#: How a trainer steps its envs: the Rust-batched vector env, or one Python env each.
VECTOR_ENVS: tuple[str, ...] = ("native", "python")
TRACKS: tuple[str, ...] = ("line", "circle")
TACTILE_LAYOUTS: tuple[str, ...] = ("frames", "channels")
#: The single env also opens a matplotlib window; the vector env draws pictures only.
RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")
VECTOR_RENDER_MODES: tuple[str, ...] = ("rgb_array",)
MAX_FRAMES = 32


def _alternatives(values: Sequence[str]) -> str:
    quoted = [f'``"{v}"``' for v in values]
    return ", ".join(quoted[:-1]) + f" or {quoted[-1]}" if len(quoted) > 1 else quoted[0]


@dataclass(frozen=True)
class Arg:
    """One constructor argument: its default and its Arguments-table description."""

    default: Any
    doc: str
    #: The table's Default cell where the effective default is not the literal one.
    default_doc: str | None = None

    def default_cell(self) -> str:
        if self.default_doc is not None:
            return self.default_doc
        if isinstance(self.default, str):
            return f'``"{self.default}"``'
        if isinstance(self.default, AutoresetMode):
            return f"``AutoresetMode.{self.default.name}``"
        return f"``{self.default!r}``"


class EnvKwargs(TypedDict, total=False):
    """The keyword arguments of ``TactileForceEnv`` and ``CircleSlideEnv`` (all optional)."""

    speed_pct: Annotated[
        float | None,
        Arg(None, "Tangential speed in % of 1000 mm/s, in [0.1, 30]", "``None`` (2.0)"),
    ]
    speed_mm_s: Annotated[
        float | None, Arg(None, "The speed in mm/s, in [1, 300] (give one of the two)")
    ]
    desired_force_n: Annotated[float, Arg(2.0, "Force to hold, N (the episode also starts at it)")]
    obs_mode: Annotated[str, Arg("oracle", f"{_alternatives(OBS_MODES)} (see above)")]
    action_mode: Annotated[
        str, Arg("velocity", f"{_alternatives(ACTION_MODES)} (on top of PID-VA)")
    ]
    render_mode: Annotated[
        str | None,
        Arg(
            None,
            '``"rgb_array"``: ``render()`` returns the tactile frame beside a force chart; '
            '``"human"``: the same picture in a matplotlib window, redrawn on reset and on each '
            "camera frame",
        ),
    ]
    roughness_rms_m: Annotated[
        float | None, Arg(None, "RMS roughness of the plate, m, in [0, 5e-4]", "``None`` (1e-4)")
    ]
    nut_positions_m: Annotated[
        Sequence[Sequence[float]] | None,
        Arg(None, "Nut centres [(x, y), ...], m (``[]``: no nuts)"),
    ]
    domain_randomization: Annotated[
        bool,
        Arg(
            False,
            "Per reset: speed, nut positions and yaw, roughness, F/T noise, plate, and a new "
            "sensor unit (skin stiffness +-15 %, the camera's pin jitter, focal length, "
            "principal point, tilt and offset, lens distortion, LED ring)",
        ),
    ]
    randomization: Annotated[DomainRandomization | None, Arg(None, "The ranges for the above")]
    frames: Annotated[
        int, Arg(4, f'T, frames in the ``"image"`` observation, in [1, {MAX_FRAMES}]')
    ]
    tactile_layout: Annotated[
        str, Arg("frames", '``"frames"``: (T, 3, H, W); ``"channels"``: (3T, H, W)')
    ]
    config: Annotated[
        Mapping[str, Any] | None,
        Arg(
            None,
            "Overrides merged over the full Rust config (see "
            "``tactile_gym.config.default_config()``); applied last",
        ),
    ]
    track: Annotated[str, Arg("line", _alternatives(TRACKS))]
    suite_split: Annotated[
        str | None,
        Arg(
            None,
            'Every reset plays a track of a benchmark split, ``"nut_track_v1:train"`` (path, '
            "speed, nuts, plate and sensor unit as the suite defines them; ``config`` overrides "
            "still apply over them); the speed, track, nut and randomisation arguments are then "
            "not used. Not the test split",
        ),
    ]
    suite_band_weights: Annotated[
        Mapping[str, float] | None,
        Arg(
            None,
            "With ``suite_split``: each speed band's relative chance at a reset, e.g. "
            '``{"2": 2, "5": 5, "10": 10, "15": 15}``, about the same env steps per band (a '
            "band's episodes last in inverse proportion to its speed); default every track "
            "of the split equally often",
        ),
    ]
    ffpm_model: Annotated[
        str | os.PathLike[str] | None,
        Arg(None, 'FFPM model of the ``"ffpm"`` modes (default ``models/ffpm_t4.onnx``)'),
    ]
    ewrc: Annotated[
        Mapping[str, Any] | None,
        Arg(
            None,
            'EWRC settings of ``"ffpm_ewrc"`` over the defaults, e.g. ``{"alpha": 0.75, '
            '"horizon": 3}`` as ``tactile-gym ewrc-eval`` tunes them (the keys of '
            "``tactile_gym.config.default_ewrc()``; other modes ignore them)",
        ),
    ]


class VectorKwargs(TypedDict, total=False):
    """What the vector env takes beside ``num_envs`` and the single env's arguments."""

    threads: Annotated[
        int,
        Arg(
            0,
            "Worker threads of the Rust pool (0: one per core), also the lanes the batched FFPM "
            'call of the ``"ffpm"`` modes is split over (one ONNX Runtime thread each); the pool '
            "is rebuilt after a ``fork``",
        ),
    ]
    autoreset_mode: Annotated[
        AutoresetMode | str,
        Arg(
            AutoresetMode.NEXT_STEP,
            "``NEXT_STEP``: the step after an episode ended returns that env's reset observation "
            "with reward 0 and ignores its action; ``SAME_STEP``: the reset happens within the "
            'ending step, the final observation and info are in ``infos["final_obs"]`` / '
            '``infos["final_info"]``; ``DISABLED``: reset ended envs with '
            '``reset(options={"reset_mask": mask})``',
        ),
    ]


class VecEnvKwargs(EnvKwargs, VectorKwargs, total=False):
    """The keyword arguments of ``TactileForceVectorEnv`` after ``num_envs``."""


@cache
def spec_of(kwargs_type: type) -> dict[str, tuple[Any, Arg]]:
    """``name -> (type, Arg)`` of a kwargs ``TypedDict``, in declaration order."""
    out: dict[str, tuple[Any, Arg]] = {}
    for name, hint in get_type_hints(kwargs_type, include_extras=True).items():
        if get_origin(hint) is not Annotated:
            raise TypeError(f"{kwargs_type.__name__}.{name} has no Arg spec")
        tp, *meta = get_args(hint)
        out[name] = (tp, next(m for m in meta if isinstance(m, Arg)))
    return out


def resolve_kwargs(kwargs_type: type, given: Mapping[str, Any]) -> dict[str, Any]:
    """Every argument of ``kwargs_type``: ``given`` over the defaults; an unknown name raises
    ``ConfigError`` naming it (a typo must not be ignored)."""
    spec = spec_of(kwargs_type)
    for name in given:
        if name not in spec:
            raise config_error(name, f"unknown argument; expected some of {', '.join(spec)}")
    return {name: given.get(name, arg.default) for name, (_, arg) in spec.items()}


def _type_cell(tp: Any) -> str:
    text = tp.__name__ if isinstance(tp, type) else str(tp)
    # Module paths (``collections.abc.``, ``os.``, ...) say nothing to a reader of the table.
    return re.sub(r"\b[a-z_][a-z0-9_]*\.", "", text).replace("|", "\\|")


def arguments_table(kwargs_type: type) -> str:
    """The Markdown Arguments table of ``kwargs_type``, one row per argument."""
    rows = [
        "| Parameter | Type | Default | Description |",
        "|-----------|------|---------|-------------|",
    ]
    for name, (tp, arg) in spec_of(kwargs_type).items():
        rows.append(f"| ``{name}`` | {_type_cell(tp)} | {arg.default_cell()} | {arg.doc} |")
    return "\n".join(rows)


#: The line of a docstring that :func:`with_arguments_table` replaces.
TABLE_MARKER = "<arguments table>"


def with_arguments_table(doc: str | None, kwargs_type: type) -> str:
    """``doc`` with its :data:`TABLE_MARKER` line replaced by the table, at that line's indent."""
    if doc is None or TABLE_MARKER not in doc:
        raise ValueError(f"the docstring has no {TABLE_MARKER!r} line")
    lines = doc.split("\n")
    at = next(i for i, line in enumerate(lines) if TABLE_MARKER in line)
    indent = lines[at][: len(lines[at]) - len(lines[at].lstrip())]
    table = [indent + row for row in arguments_table(kwargs_type).split("\n")]
    return "\n".join([*lines[:at], *table, *lines[at + 1 :]])
