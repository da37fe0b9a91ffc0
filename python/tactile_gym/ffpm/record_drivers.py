"""How the FFPM recorder moves the sensor: a *driver mix*, one driver per recorded episode.

The shipped model was trained on one driver only (``pid-va-profile``: PID-VA on the true force
tracking a smooth random profile, 0.5–6 N), so it never saw the states other controllers reach
(issue 17). The other drivers fill those in; each runs one episode through ``_core.Env`` (the
same physics as the env; the camera renders every frame) and every camera frame is kept:

=================  ==============================================================================
driver             what it does (normal axis; the track speed is the episode's)
=================  ==============================================================================
pid-va-profile     the Rust recorder (``_core.record_episode``), today's data, bit for bit
pid-va-gains       PID-VA with kp, ki, kd and damping each scaled by 0.5–2 (log-uniform), profile
p-high             a P law ``v = kp (F - F_d)`` with kp 0.01–0.12 m/s/N: oscillation, bouncing
pi-high            a PI law, kp 0.008–0.06 m/s/N, ki 0.05–0.3 m/s²/N: overshoot, limit cycles
random-velocity    smooth random velocity knots (±25 mm/s) on a weak force spring, guarded
lift-off           PID-VA on a profile with random lift-offs (up 5–30 mm/s for 0.1–0.4 s) and
                   re-contacts (down 5–50 mm/s)
impact             cycles of lift, descent at 10–80 mm/s until F nears 3–22 N, hold 0.3–1 s
light-contact      PID-VA on a 0.05–1 N profile with hovers out of contact (0.1–0.5 s)
policy:NAME        a shipped policy card (``models/policies/NAME.json``) on its own observation
=================  ==============================================================================

Every driver but ``pid-va-profile`` records with ``task.max_contact_loss_s`` = 100 s, and the
laws with ``task.safety_force_n`` = 60 N (:data:`RECORDING_TASK`), so lift-offs and impacts near
the 25 N limit do not end the episode (the physics does not depend on them; a policy's episode
ends at the env's 25 N, as in the benchmark). Above :data:`GUARD_FORCE_N` (20 N) an env-driven
law is overridden by a full-speed lift (100 mm/s); a nut crossed at speed raises the force by
~1 N per ms, so a law that does not lift in time still reaches 30–55 N there at 150 mm/s (the
legacy recorder's PID-VA reaches 29 N). No law descends faster than :data:`MAX_DESCENT_M_S`
(80 mm/s). When a scripted event (lift-off, impact, hover) ends, the base law is reset, as a
controller re-engaging would be.
A driver's random choices come from ``numpy.random.default_rng([seed, 0x5EED])``, apart from
the Rust seed, so an episode is a pure function of (config, driver, seed).

Mixes
=====

A mix is ``name=weight,name=weight,...`` (weights > 0, relative) or a preset of
:data:`MIX_PRESETS`: ``legacy`` (``pid-va-profile`` alone, the old recorder) and ``coverage``.
The episodes of the recording plan, ordered by split, trajectory and speed, get their drivers
from one smooth weighted round robin (:func:`plan_drivers`), so each split, and each condition
in it, holds the mix as closely as its size allows (a one-episode split holds one driver).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.config import deep_merge

from .dataset import DatasetError

__all__ = [
    "DRIVERS",
    "MIX_PRESETS",
    "RECORDING_TASK",
    "Rollout",
    "assign_drivers",
    "check_drivers",
    "drive_episode",
    "format_mix",
    "mix_record",
    "parse_mix",
    "plan_drivers",
]

#: The drivers, in the order the docstring describes them (``policy:NAME`` aside).
DRIVERS = (
    "pid-va-profile",
    "pid-va-gains",
    "p-high",
    "pi-high",
    "random-velocity",
    "lift-off",
    "impact",
    "light-contact",
)
POLICY_PREFIX = "policy:"
#: ``task`` overrides of every env-driven episode: lift-offs and impacts must not end it.
RECORDING_TASK = {"max_contact_loss_s": 100.0, "safety_force_n": 60.0}
#: ... of a policy's episode: it ends at the env's safety limit (25 N), as in the benchmark.
POLICY_RECORDING_TASK = {"max_contact_loss_s": 100.0}
#: Above this true normal force an env-driven law is overridden by a lift (``GUARD_LIFT_M_S``).
GUARD_FORCE_N = 20.0
GUARD_LIFT_M_S = 0.1
#: The fastest descent an env-driven law may command, m/s (the impact driver's top speed).
MAX_DESCENT_M_S = 0.08


def shipped_policy_cards() -> dict[str, Path]:
    """The package's own policy cards by name (not a user's ``TACTILE_GYM_POLICY_DIR``), so a
    mix means the same on every machine."""
    from tactile_gym.rl.policies import is_v2_card
    from tactile_gym.shipped import shipped_models_dir

    folder = shipped_models_dir() / "policies"
    return {p.stem: p for p in sorted(folder.glob("*.json")) if is_v2_card(p)}


#: The policies of the ``coverage`` mix: the cards shipped when the preset was made, named so
#: that a card shipped later does not change what the preset records.
COVERAGE_POLICIES = ("ppo-residual-fs4-ffpm_ewrc", "ppo-residual-fs4-ft", "ppo-residual-fs4-oracle")


def _coverage_preset() -> dict[str, float]:
    mix = {"pid-va-profile": 2.0, **{d: 1.0 for d in DRIVERS[1:]}}
    mix.update({f"{POLICY_PREFIX}{name}": 0.5 for name in COVERAGE_POLICIES})
    return mix


#: Named mixes: ``legacy`` is the recorder before driver mixes (the default).
MIX_PRESETS: dict[str, Callable[[], dict[str, float]]] = {
    "legacy": lambda: {"pid-va-profile": 1.0},
    "coverage": _coverage_preset,
}


def _check_driver(name: str) -> None:
    if name in DRIVERS:
        return
    if name.startswith(POLICY_PREFIX):
        shipped = shipped_policy_cards()
        if name[len(POLICY_PREFIX) :] in shipped:
            return
        raise DatasetError(
            f"driver {name!r}: no shipped policy of that name (shipped: {sorted(shipped)})"
        )
    raise DatasetError(
        f"driver {name!r}: not one of {list(DRIVERS)} or policy:NAME, nor a preset "
        f"({', '.join(MIX_PRESETS)})"
    )


def parse_mix(spec: str | Mapping[str, float]) -> dict[str, float]:
    """A driver mix from ``"name=weight,..."``, a preset name or a mapping; weights are
    normalised to sum to 1. Bad text is a ``DatasetError`` naming the part at fault."""
    if isinstance(spec, str):
        text = spec.strip()
        if text in MIX_PRESETS:
            return parse_mix(MIX_PRESETS[text]())
        raw: dict[str, float] = {}
        for part in (p.strip() for p in text.split(",")):
            name, eq, weight = part.partition("=")
            name = name.strip()
            if not name:
                raise DatasetError(f"driver mix {spec!r}: an empty entry")
            if name in raw:
                raise DatasetError(f"driver mix {spec!r}: {name!r} appears twice")
            try:
                raw[name] = float(weight) if eq else 1.0
            except ValueError:
                raise DatasetError(
                    f"driver mix {spec!r}: weight {weight!r} of {name!r} is not a number"
                ) from None
    else:
        raw = {str(k): v for k, v in spec.items()}
    if not raw:
        raise DatasetError("driver mix: no drivers")
    for name, w in raw.items():
        _check_driver(name)
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w <= 0:
            raise DatasetError(f"driver mix: weight of {name!r} must be a number > 0, not {w!r}")
    total = float(sum(raw.values()))
    return {name: float(w) / total for name, w in raw.items()}


def format_mix(mix: Mapping[str, float]) -> str:
    """The mix as the CLI spells it (weights normalised)."""
    return ",".join(f"{name}={w:.6g}" for name, w in mix.items())


def assign_drivers(mix: Mapping[str, float], n: int, rng: np.random.Generator) -> list[str]:
    """``n`` driver names in the shares of ``mix`` by smooth weighted round robin (each driver
    within one of its exact share ``n * w`` at every prefix; the start drawn from ``rng``)."""
    names = list(mix)
    w = np.array([mix[k] for k in names], float)
    current = rng.uniform(0.0, 1.0, len(names)) * w
    out = []
    for _ in range(n):
        current += w
        i = int(np.argmax(current))
        current[i] -= 1.0
        out.append(names[i])
    return out


def plan_drivers(
    mix: Mapping[str, float], episodes: Sequence[tuple[str, float, str]], rng: np.random.Generator
) -> list[str]:
    """The driver of each planned (trajectory, speed, split) episode: one round-robin sequence
    (:func:`assign_drivers`) over the episodes ordered by split, trajectory and speed, so every
    split as a whole, and every condition within it, holds the mix as closely as its size
    allows; shuffled within each (trajectory, speed, split) group."""
    from .dataset import SPLITS

    order = sorted(
        range(len(episodes)),
        key=lambda i: (SPLITS.index(episodes[i][2]), episodes[i][0], episodes[i][1], i),
    )
    names = assign_drivers(mix, len(order), rng)
    groups: dict[tuple[str, float, str], list[int]] = {}
    for pos, i in enumerate(order):
        groups.setdefault(episodes[i], []).append(pos)
    out = [""] * len(episodes)
    for positions in groups.values():
        picked = [names[p] for p in positions]
        for p, k in zip(positions, rng.permutation(len(positions)), strict=True):
            out[order[p]] = picked[int(k)]
    return out


def check_drivers(mix: Mapping[str, float], config: Mapping[str, Any]) -> None:
    """Refuses, before anything runs, a policy driver whose env cannot be built over
    ``config`` (e.g. an FFPM observation on frames of another size), naming the driver."""
    from tactile_gym.errors import TactileGymError

    for name in mix:
        if not name.startswith(POLICY_PREFIX):
            continue
        try:
            _policy_env(config, shipped_policy_cards()[name[len(POLICY_PREFIX) :]]).close()
        except TactileGymError as e:
            raise DatasetError(f"driver {name!r} cannot run on this recording: {e}") from e


def mix_record(mix: Mapping[str, float], drivers: Sequence[str]) -> dict[str, Any]:
    """The manifest's record of how the episodes were driven."""
    cards = shipped_policy_cards()
    policies = {
        name: _sha256(cards[name[len(POLICY_PREFIX) :]].with_suffix(".onnx"))
        for name in mix
        if name.startswith(POLICY_PREFIX)
    }
    return {
        "driver_mix": dict(mix),
        "driver_mix_spec": format_mix(mix),
        "episodes_per_driver": {name: int(sum(d == name for d in drivers)) for name in mix},
        "driver_rule": "one smooth weighted round robin over the episodes ordered by split, "
        "trajectory and speed (start and in-group order from numpy default_rng([master_seed, "
        "1])); each driver's own draws from default_rng([episode_seed, 0x5EED]); see "
        "tactile_gym.ffpm.record_drivers",
        "recording_task": (
            {
                "laws": {**RECORDING_TASK, "guard_force_n": GUARD_FORCE_N},
                "policies": POLICY_RECORDING_TASK,
            }
            if any(d != "pid-va-profile" for d in mix)
            else None
        ),
        "policy_onnx_sha256": policies,
    }


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


# ----------------------------------------------------------------------------------------------
# One episode under one driver


@dataclass
class Rollout:
    """One driven episode: per control row (row 0 = the reset) ``rows`` of ``info`` fields and
    ``desired_n`` (NaN where the driver tracks no force); ``frames`` the camera frames of the
    rows where ``rows["camera_ticked"]``."""

    rows: dict[str, np.ndarray]
    frames: np.ndarray
    terminated: bool
    truncated: bool

    def frame_record(self) -> dict[str, np.ndarray]:
        """The camera-frame samples, as ``_core.record_episode`` returns them."""
        tick = self.rows["camera_ticked"]
        return {
            "frames": self.frames,
            "force_true": self.rows["force_true"][tick],
            "ft_measured": self.rows["wrench_measured"][tick],
            "time_s": self.rows["time_s"][tick],
            "desired_n": self.rows["desired_n"][tick],
            "in_nut_region": self.rows["in_nut_region"][tick],
        }


#: The ``info`` fields a rollout keeps per control row.
ROW_FIELDS = (
    "time_s",
    "force_true",
    "force_estimate",
    "wrench_measured",
    "camera_ticked",
    "in_nut_region",
    "command_m_s",
    "normal_velocity_m_s",
    "position_m",
)


class RowRecorder:
    """Collects a rollout's ``ROW_FIELDS`` per control row and its camera frames."""

    def __init__(self) -> None:
        self.rows: dict[str, list[Any]] = {k: [] for k in (*ROW_FIELDS, "desired_n")}
        self.frames: list[np.ndarray] = []

    def add(self, info: Mapping[str, Any], desired_n: float, image: Callable[[], Any]) -> None:
        for k in ROW_FIELDS:
            self.rows[k].append(np.array(info[k]))
        self.rows["desired_n"].append(desired_n)
        if info["camera_ticked"]:
            self.frames.append(np.asarray(image(), np.uint8))

    def rollout(self, terminated: bool, truncated: bool) -> Rollout:
        rows = {k: np.array(v) for k, v in self.rows.items()}
        rows["camera_ticked"] = rows["camera_ticked"].astype(bool)
        rows["in_nut_region"] = rows["in_nut_region"].astype(bool)
        frames = np.stack(self.frames) if self.frames else np.zeros((0, 3, 1, 1), np.uint8)
        return Rollout(rows, frames, bool(terminated), bool(truncated))


class SmoothProfile:
    """A smooth random signal: knots every ``segment_s`` in [lo, hi], cosine-blended (the Rust
    recorder's ``ForceProfile``, drawn from a numpy generator)."""

    def __init__(
        self, rng: np.random.Generator, duration_s: float, lo: float, hi: float, segment_s: float
    ) -> None:
        self.segment_s = float(segment_s)
        self.knots = rng.uniform(lo, hi, int(math.ceil(duration_s / segment_s)) + 2)

    def at(self, t: float) -> float:
        x = max(t / self.segment_s, 0.0)
        k = min(int(x), len(self.knots) - 2)
        w = 0.5 - 0.5 * math.cos(math.pi * min(max(x - k, 0.0), 1.0))
        return float(self.knots[k] * (1.0 - w) + self.knots[k + 1] * w)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


class _Law:
    """A driver on the normal axis: ``command(t, fz_true, dt) -> v`` (m/s, + lifts) and the force
    it tracks at ``t`` (NaN: none)."""

    def desired(self, t: float) -> float:
        return math.nan

    def reset(self) -> None:
        """Forget the law's state (integral, filters)."""

    def command(self, t: float, fz: float, dt: float) -> float:
        raise NotImplementedError


class _PidVa(_Law):
    """The Rust PID-VA law on a force profile; ``scale`` multiplies kp, ki, kd and damping."""

    def __init__(
        self, task: Mapping[str, Any], profile: SmoothProfile, scale: Sequence[float] = ()
    ) -> None:
        from tactile_gym import _core

        c = dict(task["controller"])
        for key, f in zip(("kp", "ki", "kd", "damping_n_s_m"), scale, strict=False):
            # kp enters as (kp + 1): scale the whole proportional gain, not the offset.
            c[key] = (c[key] + 1.0) * f - 1.0 if key == "kp" else c[key] * f
        self.law = _core.Controller("pid-va", json.dumps(c))
        self.profile = profile

    def reset(self) -> None:
        self.law.reset()

    def desired(self, t: float) -> float:
        return self.profile.at(t)

    def command(self, t: float, fz: float, dt: float) -> float:
        return float(self.law.command(fz, self.profile.at(t), dt))


class _PiLaw(_Law):
    """``v = kp e + ki ∫e``, e = F - F_d (ki = 0: a plain P law); the integral term clamped to
    ±30 mm/s, else it winds up out of contact and slams the sensor down at full speed."""

    def __init__(self, profile: SmoothProfile, kp: float, ki: float = 0.0) -> None:
        self.profile, self.kp, self.ki, self.integral = profile, kp, ki, 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def desired(self, t: float) -> float:
        return self.profile.at(t)

    def command(self, t: float, fz: float, dt: float) -> float:
        e = fz - self.profile.at(t)
        bound = 0.03 / self.ki if self.ki > 0 else 0.0
        self.integral = min(max(self.integral + e * dt, -bound), bound)
        return self.kp * e + self.ki * self.integral


class RandomVelocity(_Law):
    """Smooth random velocity on a weak force spring (2 mm/s per N toward 3 N), lifted above
    20 N and pressed down after 0.3 s out of contact, so it stays near the plate."""

    def __init__(self, rng: np.random.Generator, duration_s: float) -> None:
        self.v = SmoothProfile(rng, duration_s, -0.025, 0.025, float(rng.uniform(0.1, 0.5)))
        self.air_s = 0.0

    def command(self, t: float, fz: float, dt: float) -> float:
        self.air_s = self.air_s + dt if fz < 0.05 else 0.0
        if fz > 20.0:
            return 0.02
        if self.air_s > 0.3:
            return -0.01
        return self.v.at(t) + 0.002 * (fz - 3.0)


class _Episodes(_Law):
    """A base law interrupted by scripted events: ``events(t)`` gives the velocity of the event
    running at ``t`` or None (the base law acts)."""

    def __init__(self, base: _Law) -> None:
        self.base = base
        self.in_event = False

    def desired(self, t: float) -> float:
        return self.base.desired(t)

    def event(self, t: float, fz: float) -> float | None:
        raise NotImplementedError

    def command(self, t: float, fz: float, dt: float) -> float:
        v = self.event(t, fz)
        if v is not None:
            self.in_event = True
            return v
        if self.in_event:
            self.in_event = False
            self.base.reset()
        return self.base.command(t, fz, dt)


class _LiftOff(_Episodes):
    """Lift-offs (up 5–30 mm/s for 0.1–0.4 s) every 0.8–2.5 s, then a descent at 5–50 mm/s
    until contact (F ≥ 0.05 N), then the base law again."""

    def __init__(self, base: _Law, rng: np.random.Generator) -> None:
        super().__init__(base)
        self.rng, self.phase, self.until = rng, "base", float(rng.uniform(0.8, 2.5))
        self.v_up = self.v_down = 0.0

    def event(self, t: float, fz: float) -> float | None:
        rng = self.rng
        if self.phase == "base" and t >= self.until:
            self.phase, self.v_up = "up", float(rng.uniform(0.005, 0.03))
            self.until = t + float(rng.uniform(0.1, 0.4))
        elif self.phase == "up" and t >= self.until:
            self.phase, self.v_down = "down", -float(rng.uniform(0.005, 0.05))
        elif self.phase == "down" and fz >= 0.05:
            self.phase, self.until = "base", t + float(rng.uniform(0.8, 2.5))
        return {"up": self.v_up, "down": self.v_down}.get(self.phase)


class _Impact(_Episodes):
    """Cycles: lift 20 mm/s for 0.1–0.3 s, descend at 10–80 mm/s until F, 30 ms ahead at its
    current rate, reaches a peak drawn in 3–22 N (servo lag overshoots it), then the base law
    (PID-VA) holds for 0.3–1 s."""

    def __init__(self, base: _Law, rng: np.random.Generator) -> None:
        super().__init__(base)
        self.rng, self.phase, self.until = rng, "base", float(rng.uniform(0.2, 0.6))
        self.v_down = self.peak = 0.0
        self.last = (0.0, 0.0)

    def event(self, t: float, fz: float) -> float | None:
        rng = self.rng
        (t0, f0), self.last = self.last, (t, fz)
        ahead = fz + 0.03 * (fz - f0) / (t - t0) if t > t0 else fz
        if self.phase == "base" and t >= self.until:
            self.phase, self.until = "up", t + float(rng.uniform(0.1, 0.3))
        elif self.phase == "up" and t >= self.until:
            self.phase, self.v_down = "down", -float(rng.uniform(0.01, 0.08))
            self.peak = float(rng.uniform(3.0, 22.0))
        elif self.phase == "down" and ahead >= self.peak:
            self.phase, self.until = "base", t + float(rng.uniform(0.3, 1.0))
        return {"up": 0.02, "down": self.v_down}.get(self.phase)


class _Hover(_Episodes):
    """Hovers: every 1.5–4 s lift at 5 mm/s for 0.1–0.4 s, hold still 0.1–0.5 s (out of contact
    or nearly), then descend at 2–10 mm/s to contact and hand back to the base law."""

    def __init__(self, base: _Law, rng: np.random.Generator) -> None:
        super().__init__(base)
        self.rng, self.phase, self.until = rng, "base", float(rng.uniform(1.5, 4.0))
        self.v_down = 0.0

    def event(self, t: float, fz: float) -> float | None:
        rng = self.rng
        if self.phase == "base" and t >= self.until:
            self.phase, self.until = "up", t + float(rng.uniform(0.1, 0.4))
        elif self.phase == "up" and t >= self.until:
            self.phase, self.until = "hover", t + float(rng.uniform(0.1, 0.5))
        elif self.phase == "hover" and t >= self.until:
            self.phase, self.v_down = "down", -float(rng.uniform(0.002, 0.01))
        elif self.phase == "down" and fz >= 0.05:
            self.phase, self.until = "base", t + float(rng.uniform(1.5, 4.0))
        return {"up": 0.005, "hover": 0.0, "down": self.v_down}.get(self.phase)


def make_law(
    driver: str,
    rng: np.random.Generator,
    task: Mapping[str, Any],
    duration_s: float,
    profile: Mapping[str, float],
) -> _Law:
    """The law of an env-driven ``driver`` (not ``pid-va-profile`` or a policy); ``profile``
    holds the recorder's ``min_force_n``, ``max_force_n`` and ``segment_s``."""
    lo, hi, seg = profile["min_force_n"], profile["max_force_n"], profile["segment_s"]

    def forces(a: float = lo, b: float = hi) -> SmoothProfile:
        return SmoothProfile(rng, duration_s, a, b, seg)

    if driver == "pid-va-gains":
        return _PidVa(task, forces(), [_log_uniform(rng, 0.5, 2.0) for _ in range(4)])
    if driver == "p-high":
        return _PiLaw(forces(), _log_uniform(rng, 0.01, 0.12))
    if driver == "pi-high":
        return _PiLaw(forces(), _log_uniform(rng, 0.008, 0.06), _log_uniform(rng, 0.05, 0.3))
    if driver == "random-velocity":
        return RandomVelocity(rng, duration_s)
    if driver == "lift-off":
        return _LiftOff(_PidVa(task, forces()), rng)
    if driver == "impact":
        return _Impact(_PidVa(task, forces()), rng)
    if driver == "light-contact":
        return _Hover(_PidVa(task, forces(0.05, 1.0)), rng)
    raise DatasetError(f"driver {driver!r}: not an env-driven law")


def law_rollout(
    config: Mapping[str, Any], law: _Law, seed: int, *, max_steps: int | None = None
) -> Rollout:
    """One episode of ``config`` (velocity actions, oracle force) driven by ``law`` on the TRUE
    normal force; the camera renders every frame."""
    from tactile_gym import _core

    env = _core.Env(json.dumps(dict(config)), "oracle", "velocity")
    env.set_render_camera(True)
    task = config["task"]
    vmax, dt = float(task["max_action_velocity_m_s"]), env.control_dt
    rows = RowRecorder()
    _, info = env.reset(int(seed))
    rows.add(info, law.desired(float(info["time_s"])), env.image)
    terminated = truncated = False
    steps, limit = 0, max_steps if max_steps is not None else 10**9
    while not (terminated or truncated) and steps < limit:
        t, fz = float(info["time_s"]), float(info["force_true"][2])
        v = max(law.command(t, fz, dt), -MAX_DESCENT_M_S)
        if fz > GUARD_FORCE_N:
            v = max(v, GUARD_LIFT_M_S)
        _, _, terminated, truncated, info = env.step(min(max(v / vmax, -1.0), 1.0))
        rows.add(info, law.desired(float(info["time_s"])), env.image)
        steps += 1
    return rows.rollout(terminated, truncated)


def policy_rollout(
    config: Mapping[str, Any], card_path: str | Path, seed: int, *, max_steps: int | None = None
) -> Rollout:
    """One episode of a policy card on its own observation (``gymnasium.make`` with the card's
    env kwargs, its frame stack, its ONNX actor) over ``config``'s track; camera on."""
    import gymnasium as gym

    from tactile_gym.benchmarks.entrants import OnnxActor, load_card

    card = load_card(card_path)
    env = _policy_env(config, card_path)
    base: Any = env.unwrapped
    core = base.core
    core.set_render_camera(True)
    if card.frame_stack > 1:
        env = gym.wrappers.FrameStackObservation(env, card.frame_stack)
    act = OnnxActor(card, env.observation_space)
    desired = float(base.desired_force_n)
    rows = RowRecorder()
    obs, info = env.reset(seed=int(seed))
    rows.add(info, desired, core.image)
    terminated = truncated = False
    steps, limit = 0, max_steps if max_steps is not None else 10**9
    while not (terminated or truncated) and steps < limit:
        obs, _, terminated, truncated, info = env.step(act(obs))
        rows.add(info, desired, core.image)
        steps += 1
    env.close()
    return rows.rollout(terminated, truncated)


def _policy_env(config: Mapping[str, Any], card_path: str | Path) -> Any:
    """The card's env (its obs and action modes, its task settings) over ``config``'s track."""
    import gymnasium as gym

    import tactile_gym  # noqa: F401  (registers the ids)
    from tactile_gym.benchmarks.entrants import load_card

    card = load_card(card_path)
    kwargs = dict(card.env_kwargs)
    kwargs["config"] = deep_merge(dict(config), kwargs.get("config") or {})
    kwargs["track"] = config["trajectory"]["kind"]
    return gym.make(card.env_id, **kwargs)


def _driver_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), 0x5EED])


def drive_episode(
    config: Mapping[str, Any],
    driver: str,
    seed: int,
    profile: Mapping[str, float],
    *,
    max_steps: int | None = None,
) -> dict[str, np.ndarray]:
    """One recorded episode of ``driver`` over ``config`` (its track, speed and plate) from
    ``seed``: the arrays of ``_core.record_episode`` (frames, force_true, ft_measured, time_s,
    desired_n, in_nut_region), one per camera frame."""
    if driver == "pid-va-profile":
        from tactile_gym import _core

        d = _core.record_episode(json.dumps(dict(config)), int(seed), **profile)
        return {k: np.asarray(v) for k, v in d.items()}
    if driver.startswith(POLICY_PREFIX):
        cfg = deep_merge(dict(config), {"task": POLICY_RECORDING_TASK})
        card = shipped_policy_cards()[driver[len(POLICY_PREFIX) :]]
        return policy_rollout(cfg, card, seed, max_steps=max_steps).frame_record()
    cfg = deep_merge(dict(config), {"task": RECORDING_TASK})
    duration = _track_duration_s(cfg)
    law = make_law(driver, _driver_rng(seed), cfg["task"], duration, profile)
    return law_rollout(cfg, law, seed, max_steps=max_steps).frame_record()


def _track_duration_s(config: Mapping[str, Any]) -> float:
    from tactile_gym import _core

    return float(_core.Env(json.dumps(dict(config)), "oracle", "velocity").track_duration_s)
