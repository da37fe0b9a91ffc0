"""A versioned benchmark definition and the tracks it generates, split by seed range.

A suite (``nut_track_v1.json`` beside this module) fixes the distribution of tracks: path,
nuts (count, ISO size, place and yaw along the path), plate roughness and pores, the
sliding-speed band, the sensor unit's skin stiffness and the F/T noise. A track is drawn from
its seed alone, so the three splits are disjoint seed ranges: **train** (what training
samples), **validation** (checkpoint and hyperparameter selection) and **test** (reporting
only). The test tracks are frozen in ``<version>.test.json``, whose sha256 the definition
records: a benchmark refuses to report against a test set that differs.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from tactile_gym.config import ROBOT_MAX_SPEED_MM_S, default_config
from tactile_gym.errors import config_error

__all__ = [
    "FIG8_TRACK_PREFIX",
    "SPLITS",
    "Suite",
    "Track",
    "available_suites",
    "load_suite",
]

SPLITS = ("train", "validation", "test")
#: Track ids of the paper's Fig. 8 row: the nominal NutTrack (two M8 nuts at 1/3 and 2/3).
FIG8_TRACK_PREFIX = "fig8"
_HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Track:
    """One benchmark episode: the env, its ``gymnasium.make`` kwargs and the reset seed."""

    track_id: str
    split: str
    band: str
    env_id: str
    env_kwargs: dict[str, Any]
    episode_seed: int
    nut_count: int
    nut_size: str | None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Track:
        return cls(**d)


@dataclass(frozen=True)
class Suite:
    """A benchmark definition (``nut_track_v1.json``); ``tracks(split)`` generates its tracks."""

    version: str
    spec: dict[str, Any] = field(repr=False)

    @property
    def bands(self) -> list[str]:
        """Speed-band names in order (``"2"``, ``"5"``, ...: % of the robot's top speed)."""
        return list(self.spec["speed_bands_pct"])

    @property
    def desired_force_n(self) -> float:
        return float(self.spec["desired_force_n"])

    def seeds(self, split: str) -> range:
        """The seed range of ``split``; disjoint from the other splits' (checked at load)."""
        if split not in SPLITS:
            raise config_error("split", f"{split!r} is not one of {list(SPLITS)}")
        s = self.spec["splits"][split]
        return range(int(s["first_seed"]), int(s["first_seed"]) + int(s["count"]))

    def band_weights(self, value: object, name: str = "band_weights") -> list[float] | None:
        """``value`` (a mapping of this suite's band names to relative chances, or None) checked
        and normalised to one probability per band in ``bands`` order; None stays None. A bad
        value raises ``ConfigError`` under ``name``."""
        if value is None:
            return None
        if not isinstance(value, Mapping) or set(value) != set(self.bands):
            raise config_error(name, f"{value!r}: expected a weight for each band {self.bands}")
        weights = []
        for band in self.bands:
            w = value[band]
            if isinstance(w, bool) or not isinstance(w, int | float) or not 0 <= w < math.inf:
                raise config_error(name, f"band {band!r}: {w!r} is not a finite weight >= 0")
            weights.append(float(w))
        total = sum(weights)
        if total <= 0.0:
            raise config_error(name, "the weights sum to 0: no band could be drawn")
        return [w / total for w in weights]

    def draw_seed(
        self, split: str, rng: np.random.Generator, band_p: Sequence[float] | None = None
    ) -> int:
        """A track seed of ``split`` drawn with ``rng``: uniformly over the split (so every band
        equally often), or a band by the probabilities ``band_p`` (``band_weights``' output)
        first, then uniformly over that band's seeds. Training uses the weights because a band's
        episodes last in inverse proportion to its speed: drawn equally often, the 15 % band
        gets about 8 % of the env steps and the 2 % band 57 %."""
        seeds = self.seeds(split)
        if band_p is None:
            return int(seeds[int(rng.integers(len(seeds)))])
        n = len(self.bands)
        k = int(rng.choice(n, p=np.asarray(band_p)))
        # A seed's band is bands[seed % n] (`_draw_track`).
        of_band = range(seeds.start + (k - seeds.start) % n, seeds.stop, n)
        return int(of_band[int(rng.integers(len(of_band)))])

    def track(self, seed: int, split: str | None = None) -> Track:
        """The track drawn from ``seed`` (its split is the one whose range holds it)."""
        split = split or self.split_of(seed)
        return _draw_track(self.spec, int(seed), split)

    def split_of(self, seed: int) -> str:
        for name in SPLITS:
            if seed in self.seeds(name):
                return name
        raise config_error("seed", f"{seed} is in none of the suite's seed ranges")

    def tracks(self, split: str, count: int | None = None) -> list[Track]:
        """The first ``count`` tracks of ``split`` (all of it by default). The test split is
        read from the frozen file, after its hash is checked."""
        if split == "test":
            frozen = self.frozen_test_tracks()
            return frozen if count is None else frozen[:count]
        seeds = self.seeds(split)
        n = len(seeds) if count is None else min(count, len(seeds))
        return [self.track(seeds[i], split) for i in range(n)]

    def generate_test_tracks(self) -> list[Track]:
        """The test split drawn afresh from the definition (what the frozen file must hold)."""
        return [self.track(s, "test") for s in self.seeds("test")]

    def fig8_tracks(self, episodes: int) -> list[Track]:
        """The paper's Fig. 8 track (nominal NutTrack) in every band, reset with the first
        ``episodes`` test seeds (only the F/T and camera noise differ between them)."""
        out = []
        for band, (lo, hi) in self.spec["speed_bands_pct"].items():
            speed = 0.5 * (lo + hi) * ROBOT_MAX_SPEED_MM_S / 100.0
            for i, seed in enumerate(self.seeds("test")[:episodes]):
                out.append(
                    Track(
                        track_id=f"{FIG8_TRACK_PREFIX}-{band}-{i:02d}",
                        split="test",
                        band=band,
                        env_id=self.spec["paths"]["line"],
                        env_kwargs={"speed_mm_s": speed},
                        episode_seed=seed,
                        nut_count=2,
                        nut_size="M8",
                    )
                )
        return out

    @property
    def test_path(self) -> Path:
        return _HERE / f"{self.version}.test.json"

    def frozen_test_tracks(self) -> list[Track]:
        """The committed test split; refused with ``ConfigError`` when its sha256 is not the
        one the definition records (someone changed the test set)."""
        path = self.test_path
        if not path.is_file():
            raise config_error("suite", f"the frozen test set {path} is missing")
        data = path.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        expected = self.spec.get("test_sha256", "")
        if digest != expected:
            raise config_error(
                "suite",
                f"the test set {path.name} has sha256 {digest[:16]}..., but {self.version} "
                f"was frozen with {str(expected)[:16] or 'none'}...: refusing to report on it",
            )
        return [Track.from_json(d) for d in json.loads(data)["tracks"]]


def frozen_text(tracks: list[Track], version: str) -> str:
    """The frozen test file's text (stable key order, one track per line block)."""
    body = {"version": version, "tracks": [t.to_json() for t in tracks]}
    return json.dumps(body, indent=1, sort_keys=True) + "\n"


def available_suites() -> list[str]:
    return sorted(p.stem for p in _HERE.glob("*.json") if not p.name.endswith(".test.json"))


@cache
def _spec_text(version: str) -> str:
    path = _HERE / f"{version}.json"
    if not path.is_file():
        raise config_error(
            "suite", f"unknown benchmark suite {version!r} (known: {', '.join(available_suites())})"
        )
    return path.read_text(encoding="utf-8")


def load_suite(version: str = "nut_track_v1") -> Suite:
    """The suite ``version``; an unknown one raises ``ConfigError`` listing the known ones."""
    if not isinstance(version, str) or "/" in version or version.startswith("."):
        raise config_error("suite", f"{version!r} is not a suite name")
    spec = json.loads(_spec_text(version))
    suite = Suite(version=version, spec=spec)
    ranges = sorted((suite.seeds(s).start, suite.seeds(s).stop, s) for s in SPLITS)
    for (_, stop, a), (start, _, b) in zip(ranges, ranges[1:], strict=False):
        if start < stop:
            raise config_error("suite", f"the {a} and {b} seed ranges overlap")
    return suite


# -- drawing one track ------------------------------------------------------------------------


def _uniform(rng: np.random.Generator, bounds: list[float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _path_geometry(path: str) -> tuple[float, Any]:
    """Length of the default path of ``path`` and its arc-length → (x, y) map."""
    traj = default_config()["trajectory"]
    if path == "line":
        (x0, y0), length = traj["line_start_m"], float(traj["line_length_m"])
        return length, lambda s: (x0 + s, y0)
    (cx, cy), r = traj["circle_centre_m"], float(traj["circle_radius_m"])
    # CircleSlide starts at the circle's -y point and runs counter-clockwise.
    return 2.0 * math.pi * r, lambda s: (
        cx + r * math.cos(-math.pi / 2 + s / r),
        cy + r * math.sin(-math.pi / 2 + s / r),
    )


def _nut_arcs(spec: dict[str, Any], rng: np.random.Generator, n: int, length: float) -> list[float]:
    """``n`` arc positions along the path with the suite's margins and minimum spacing."""
    lo, hi = spec["nut_start_margin_m"], length - spec["nut_end_margin_m"]
    gap = float(spec["nut_min_spacing_m"])
    for _ in range(1000):
        arcs = sorted(float(a) for a in rng.uniform(lo, hi, size=n))
        if all(b - a >= gap for a, b in zip(arcs, arcs[1:], strict=False)):
            return arcs
    raise config_error("suite", f"cannot place {n} nuts {gap} m apart on a {length} m path")


def _draw_track(spec: dict[str, Any], seed: int, split: str) -> Track:
    rng = np.random.default_rng([seed, 0x7AC71E])
    bands = list(spec["speed_bands_pct"])
    band = bands[seed % len(bands)]  # every band equally often in any run of seeds
    path = "line" if rng.random() < 0.5 else "circle"
    n_nuts = int(rng.integers(spec["nut_count"][0], spec["nut_count"][1] + 1))
    size = str(rng.choice(sorted(spec["nut_sizes"])))
    length, point = _path_geometry(path)
    nuts = [
        {"position_m": list(point(s)), "yaw_rad": float(rng.uniform(0.0, math.pi / 3))}
        for s in _nut_arcs(spec, rng, n_nuts, length)
    ]
    scale = _uniform(rng, spec["skin_stiffness_scale"])
    tactip = default_config()["tactip"]
    config = {
        "plate": {
            "roughness_rms_m": _uniform(rng, spec["roughness_rms_m"]),
            "pore_density_per_m2": _uniform(rng, spec["pore_density_per_m2"]),
            "surface_seed": int(rng.integers(0, 2**31)),
        },
        "nuts": {"nuts": nuts, **spec["nut_sizes"][size]},
        "tactip": {
            "calib_force_n": tactip["calib_force_n"] * scale,
            "shear_stiffness_n_m": tactip["shear_stiffness_n_m"] * scale,
        },
        "ft": {"noise_std_n": _uniform(rng, spec["ft_noise_std_n"])},
    }
    speed_pct = _uniform(rng, spec["speed_bands_pct"][band])
    return Track(
        track_id=f"{split}-{seed}",
        split=split,
        band=band,
        env_id=spec["paths"][path],
        env_kwargs={
            "speed_mm_s": speed_pct * ROBOT_MAX_SPEED_MM_S / 100.0,
            "desired_force_n": float(spec["desired_force_n"]),
            "config": config,
        },
        episode_seed=seed,
        nut_count=n_nuts,
        nut_size=size if n_nuts else None,
    )


def freeze_test_split(version: str = "nut_track_v1") -> Path:
    """Maintainers only, when a new suite version is made: writes ``<version>.test.json`` from
    the definition and records its sha256 in the definition (a released version never changes;
    a changed distribution is a new version)."""
    suite = Suite(version=version, spec=json.loads(_spec_text(version)))
    text = frozen_text(suite.generate_test_tracks(), version)
    suite.test_path.write_text(text, encoding="utf-8")
    spec_path = _HERE / f"{version}.json"
    spec = json.loads(spec_path.read_text(encoding="utf-8"))
    spec["test_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    spec_path.write_text(json.dumps(spec, indent=2) + "\n", encoding="utf-8")
    _spec_text.cache_clear()
    return suite.test_path
