"""The TSLIP model: physical parameters (Table 2.2), stance controls and their constraints.

Constraints are declared as data (``MODEL_SETTINGS``, ``TOLERANCE_SETTINGS``, see
``tslip.settings``) and checked by one function; one common test walks every declared table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

from .settings import ConfigError, Interval, check, choice, real, register

__all__ = ["MODELS", "MODEL_CODE", "ConfigError", "Interval", "Model", "Tolerances",
           "MODEL_SETTINGS", "TOLERANCE_SETTINGS", "validate"]

MODELS = ("cpp", "embedded")
MODEL_CODE = {"cpp": 0, "embedded": 1}

#: Every model parameter with its unit and the range it can be integrated in (Table 2.2,
#: chapters 3-4). The bounds are physical, far beyond a runner on either side (a 10 g to 10 t
#: body, gravity from a comet's to 10 g), so that no finite input reaches a kernel that cannot
#: integrate it: every stride inside them ends with a status, in microseconds.
MODEL_SETTINGS = register("model", {
    "name": choice(*MODELS, help="cpp: chapter 3; embedded: chapter 4"),
    "m": real(0.01, 1e4, "kg", help="body mass"),
    "J": real(1e-6, 1e4, "kg m^2", help="pitch inertia"),
    "g": real(0.01, 100.0, "m/s^2", help="gravity"),
    "d_hip": real(0.0, 10.0, "m", help="hip-COM distance"),
    "r0": real(0.01, 10.0, "m", help="leg rest length"),
    "k": real(1.0, 1e8, "N/m", help="leg stiffness"),
    "damping": real(-1e5, 1e5, "N s/m", help="leg damping d (eq. 2.3)"),
    "kp": real(0.0, 1e7, "N m/rad", help="PD pitch gain (eq. 3.2)"),
    "kd": real(0.0, 1e6, "N m s/rad", help="PD pitch damping (eq. 3.2)"),
    "theta_ref": real(-math.pi / 2, math.pi / 2, "rad", help="PD pitch reference"),
    "kv": real(1.0, 1e8, "N/m", help="virtual stiffness k_v (eq. 4.4)"),
}, config="stride", node="model", cross=(
    lambda p: None if p["r0"] > p["d_hip"] else "model.r0 must be larger than model.d_hip",))

#: Integrator settings of the ground truth (``conf/integrator``).
TOLERANCE_SETTINGS = register("integrator", {
    "rtol": real(1e-14, 1e-3, help="relative tolerance of the compiled DOP853"),
    "atol": real(0.0, 1e-3, closed_low=False, help="absolute tolerance"),
    "t_max": real(0.0, 100.0, "s", closed_low=False, help="longest stance before no_liftoff"),
}, config="stride", node="integrator")


@dataclass(frozen=True)
class Tolerances:
    """Integrator settings of the ground truth (``conf/integrator``).

    The defaults keep the next apex, liftoff state and stance time within about 2e-9
    (relative) of solve_ivp DOP853 at rtol 1e-11 (``experiments/bench_stride.py``).
    """

    rtol: float = 3e-10
    atol: float = 1e-12
    t_max: float = 5.0

    def __post_init__(self) -> None:
        check(asdict(self), TOLERANCE_SETTINGS, "integrator")

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> Tolerances:
        return cls(**check(cfg, TOLERANCE_SETTINGS, "integrator"))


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

    def physical(self):
        """The physical parameter vector (m, J, g, d_hip, r0, k) used by the kernels."""
        import numpy as np  # here, so that checking settings loads no numpy

        return np.array([self.m, self.J, self.g, self.d_hip, self.r0, self.k], dtype=np.float64)

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> Model:
        """Build from a config mapping; an unknown key or a bad value is a ``ConfigError``."""
        return cls(**check(cfg, MODEL_SETTINGS, "model"))


def at_mass(model: Mapping, mass: float) -> dict:
    """Model settings ``model`` for a body of mass ``mass``: J scaled with m (the body keeps
    its shape; ``tslip mass-sweep``)."""
    return {**model, "m": mass, "J": model["J"] * mass / model["m"]}


def validate(params: Mapping) -> None:
    """Check every declared constraint; raise ``ConfigError`` with a one-line message."""
    from .settings import check_table

    check_table("model", params)
