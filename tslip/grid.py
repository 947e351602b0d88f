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

from .settings import Interval, axis_count, check, register
from .settings import axis as axis_spec

#: Axis order (slowest first), config units, SI factor and constraints (declared as data).
AXES = ("z", "xd", "theta", "thetadot", "kv", "alpha_rel")
AXIS_SPEC: dict[str, tuple[str, float, Interval]] = {
    "z": ("m", 1.0, Interval(0.0, 100.0, closed_low=False)),
    "xd": ("m/s", 1.0, Interval(-50.0, 50.0)),
    "theta": ("deg", math.pi / 180.0, Interval(-89.0, 89.0)),
    "thetadot": ("deg/s", math.pi / 180.0, Interval(-3600.0, 3600.0)),
    "kv": ("kN/m", 1000.0, Interval(0.0, 1e5, closed_low=False)),
    "alpha_rel": ("rad", 1.0, Interval(-1.5, 1.5)),
}
#: Most values one axis may have (a billion-value axis is refused before it is made).
MAX_AXIS_VALUES = 1_000_000
GRID_SETTINGS = register("grid", {
    name: axis_spec(interval, unit, max_count=MAX_AXIS_VALUES)
    for name, (unit, _, interval) in AXIS_SPEC.items()}, config="sweep", node="grid")


def grid_size(raw: Mapping) -> int:
    """The number of points of a grid config, from its axes' counts, making no values."""
    return math.prod(axis_count(raw[a]) for a in AXES)


@dataclass(frozen=True)
class Axis:
    """One grid axis: its values in config units."""

    name: str
    values: tuple[float, ...]

    def si(self):
        import numpy as np  # here, so that checking a grid config loads no numpy

        return np.asarray(self.values) * AXIS_SPEC[self.name][1]


@dataclass(frozen=True)
class Grid:
    """The product of the six axes, in ``AXES`` order."""

    axes: tuple[Axis, ...]

    @classmethod
    def from_config(cls, cfg: Mapping) -> Grid:
        values = check(cfg, GRID_SETTINGS, "grid")
        return cls(tuple(Axis(a, values[a]) for a in AXES))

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

    def points(self, start: int, stop: int) -> dict:
        """Columns of flat indices [start, stop): ``idx`` and each axis in SI units."""
        import numpy as np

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
