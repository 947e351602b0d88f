"""The TSLIP model: physical parameters (Table 2.2), stance controls and their constraints.

Constraints are declared as data (``PARAMETER_CONSTRAINTS``) and checked by one function,
``validate``; one common test walks every declared constraint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np

MODELS = ("cpp", "embedded")
MODEL_CODE = {"cpp": 0, "embedded": 1}


class ConfigError(ValueError):
    """A configuration or input value that cannot be used; reported as one line, exit code 2."""


@dataclass(frozen=True)
class Interval:
    """A real interval constraint on one parameter."""

    low: float = -math.inf
    high: float = math.inf
    closed_low: bool = True
    closed_high: bool = True

    def contains(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        lo_ok = v >= self.low if self.closed_low else v > self.low
        hi_ok = v <= self.high if self.closed_high else v < self.high
        return lo_ok and hi_ok

    def describe(self) -> str:
        lo = "[" if self.closed_low else "("
        hi = "]" if self.closed_high and math.isfinite(self.high) else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


POSITIVE = Interval(0.0, math.inf, closed_low=False)
NON_NEGATIVE = Interval(0.0, math.inf)
REAL = Interval()

#: Every model parameter with its unit and constraint (Table 2.2, chapters 3-4).
PARAMETER_CONSTRAINTS: dict[str, tuple[Interval, str]] = {
    "m": (POSITIVE, "kg"),
    "J": (POSITIVE, "kg m^2"),
    "g": (POSITIVE, "m/s^2"),
    "d_hip": (NON_NEGATIVE, "m"),
    "r0": (POSITIVE, "m"),
    "k": (POSITIVE, "N/m"),
    "damping": (REAL, "N s/m"),
    "kp": (NON_NEGATIVE, "N m/rad"),
    "kd": (NON_NEGATIVE, "N m s/rad"),
    "theta_ref": (Interval(-math.pi / 2, math.pi / 2), "rad"),
    "kv": (POSITIVE, "N/m"),
}

#: Constraints that tie two parameters together: (predicate, message).
CROSS_CONSTRAINTS = (
    (("r0", "d_hip"), lambda p: p["r0"] > p["d_hip"], "model.r0 must be larger than model.d_hip"),
)


@dataclass(frozen=True)
class Model:
    """Physical parameters and default stance controls of one TSLIP model.

    Parameters
    ----------
    name : {"cpp", "embedded"}
        ``cpp``: the physical spring-damper leg with the CPP + PD hip torque (chapter 3).
        ``embedded``: the same torque plus the radial embedding of an undamped spring-mass
        template of stiffness ``kv`` (chapter 4).
    m, J, g, d_hip, r0, k : float
        Mass, pitch inertia, gravity, hip-COM distance, leg rest length, leg stiffness
        (Table 2.2).
    damping, kp, kd, theta_ref : float
        Leg damping d (eq. 2.3) and the PD pitch law (eq. 3.2), active in stance only.
    kv : float
        Virtual (template) stiffness k_v of the embedded model (eq. 4.4).
    """

    name: str = "embedded"
    m: float = 80.0
    J: float = 5.0
    g: float = 9.8
    d_hip: float = 0.1
    r0: float = 1.0
    k: float = 20000.0
    damping: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    theta_ref: float = 0.0
    kv: float = 20000.0

    def __post_init__(self) -> None:
        validate(asdict(self))

    @property
    def code(self) -> int:
        return MODEL_CODE[self.name]

    def physical(self) -> np.ndarray:
        """The physical parameter vector (m, J, g, d_hip, r0, k) used by the kernels."""
        return np.array([self.m, self.J, self.g, self.d_hip, self.r0, self.k], dtype=np.float64)

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> Model:
        """Build from a config mapping; an unknown key is a ``ConfigError``."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ConfigError(f"unknown model parameter(s): {', '.join(unknown)}")
        values = {}
        for key, value in cfg.items():
            if key == "name":
                values[key] = str(value)
                continue
            try:
                values[key] = float(value)
            except (TypeError, ValueError):
                raise ConfigError(f"model.{key} must be a number, got {value!r}") from None
        return cls(**values)


def validate(params: Mapping) -> None:
    """Check every declared constraint; raise ``ConfigError`` with a one-line message."""
    name = params.get("name", "embedded")
    if name not in MODELS:
        raise ConfigError(f"model name must be one of {', '.join(MODELS)}, got {name!r}")
    for key, (interval, unit) in PARAMETER_CONSTRAINTS.items():
        if key not in params:
            continue
        v = params[key]
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise ConfigError(f"model.{key} must be a number, got {v!r}")
        if not interval.contains(float(v)):
            raise ConfigError(
                f"model.{key} = {v:g} {unit} is outside its allowed range {interval.describe()}"
            )
    for keys, predicate, message in CROSS_CONSTRAINTS:
        if all(k in params for k in keys) and not predicate(params):
            raise ConfigError(message)
