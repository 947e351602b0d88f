"""Sweep grids (Table 6.1): six axes, expanded lazily as flat index ranges.

A grid never materializes its points: ``Grid.points(start, stop)`` turns a range of flat
indices into columns with ``numpy.unravel_index``. alpha_rel is the fastest axis, so each
block of ``len(alpha_rel)`` consecutive points shares one (z, xd, theta, thetadot, kv), and
with it one neutral angle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .model import ConfigError, Interval

#: Axis order (slowest first), config units, SI factor and constraints (declared as data).
AXES = ("z", "xd", "theta", "thetadot", "kv", "alpha_rel")
AXIS_SPEC: dict[str, tuple[str, float, Interval]] = {
    "z": ("m", 1.0, Interval(0.0, math.inf, closed_low=False)),
    "xd": ("m/s", 1.0, Interval(-50.0, 50.0)),
    "theta": ("deg", math.pi / 180.0, Interval(-89.0, 89.0)),
    "thetadot": ("deg/s", math.pi / 180.0, Interval(-3600.0, 3600.0)),
    "kv": ("kN/m", 1000.0, Interval(0.0, math.inf, closed_low=False)),
    "alpha_rel": ("rad", 1.0, Interval(-1.5, 1.5)),
}


def parse_values(where: str, spec, interval: Interval, unit: str = "") -> tuple[float, ...]:
    """Values of a range given as {start, stop, step} or {values: [...]} (or a list)."""
    if isinstance(spec, Mapping) and set(spec) == {"values"}:
        spec = spec["values"]
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"start", "stop", "step"}
        if unknown or len(spec) != 3:
            raise ConfigError(f"{where} needs start, stop and step, or values "
                              f"(got {', '.join(sorted(map(str, spec)))})")
        try:
            start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: start, stop and step must be numbers") from None
        if not step > 0:
            raise ConfigError(f"{where}.step must be positive, got {step:g}")
        if stop < start:
            raise ConfigError(f"{where} is inverted: stop {stop:g} < start {start:g}")
        count = math.floor((stop - start) / step + 1e-9) + 1
        values = [round(start + i * step, 12) for i in range(count)]
    elif isinstance(spec, (list, tuple)) or hasattr(spec, "__iter__"):
        try:
            values = [float(v) for v in spec]
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: values must be numbers") from None
    else:
        raise ConfigError(f"{where} must be start/stop/step or a list of values")
    if not values:
        raise ConfigError(f"{where} is empty")
    if len(set(values)) != len(values):
        raise ConfigError(f"{where} repeats a value")
    for v in values:
        if not interval.contains(v):
            raise ConfigError(f"{where} value {v:g} {unit} is outside {interval.describe()}"
                              .replace("  ", " "))
    return tuple(values)


@dataclass(frozen=True)
class Axis:
    """One grid axis: its values in config units."""

    name: str
    values: tuple[float, ...]

    @classmethod
    def from_config(cls, name: str, spec) -> Axis:
        unit, _, interval = AXIS_SPEC[name]
        return cls(name, parse_values(f"grid.{name}", spec, interval, unit))

    def si(self) -> np.ndarray:
        return np.asarray(self.values) * AXIS_SPEC[self.name][1]


@dataclass(frozen=True)
class Grid:
    """The product of the six axes, in ``AXES`` order."""

    axes: tuple[Axis, ...]

    @classmethod
    def from_config(cls, cfg: Mapping) -> Grid:
        unknown = sorted(set(cfg) - set(AXES))
        if unknown:
            raise ConfigError(f"unknown grid axis: {', '.join(unknown)} "
                              f"(axes: {', '.join(AXES)})")
        missing = [a for a in AXES if a not in cfg]
        if missing:
            raise ConfigError(f"grid lacks axis: {', '.join(missing)}")
        return cls(tuple(Axis.from_config(a, cfg[a]) for a in AXES))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def block(self) -> int:
        """Points sharing one neutral angle (the alpha_rel axis)."""
        return self.shape[-1]

    def points(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Columns of flat indices [start, stop): ``idx`` and each axis in SI units."""
        idx = np.arange(start, stop, dtype=np.int64)
        sub = np.unravel_index(idx, self.shape)
        cols = {"idx": idx}
        for axis, k in zip(self.axes, sub):
            cols[axis.name] = axis.si()[k]
        return cols

    def chunks(self, chunk_size: int) -> list[tuple[int, int]]:
        """Flat index ranges of at most ~chunk_size points, in whole alpha_rel blocks."""
        step = max(1, math.ceil(chunk_size / self.block)) * self.block
        return [(s, min(s + step, self.size)) for s in range(0, self.size, step)]
