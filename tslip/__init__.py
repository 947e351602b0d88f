"""tslip: the Trunk-SLIP running model, its fast numerical apex map and the thesis' results.

Public API (loaded on first use, so that ``import tslip`` and ``tslip --help`` stay fast)
----------------------------------------------------------------------------------------
Model, Tolerances, ConfigError
    Parameters of one TSLIP model (Table 2.2), the integrator settings, and the error bad
    input raises.
apex_map, apex_map_batch, controls_for, control_rows, CONTROLS, STATUS, FIELDS
    The numerical apex-to-apex return map (ground truth), one point or batched.
approximate, approximate_batch, METHODS
    The analytic approximate apex map (chapter 5) with its gravity corrections.
neutral_angles
    Symmetric neutral touchdown angles alpha_n (eq. 6.2).
Grid, compute_chunk, load_sweep
    The Table 6.1 grids and the sweep.
step, central_jacobian, fixed_speed
    The return map as a function of state and inputs (``tslip.return_map``).
Gait, gait_from, simulate
    The PD + LQR gait controller (thesis 3.3) and closed-loop runs.
geometry
    The one module for hip, leg, virtual-leg geometry, Jacobians and coordinate maps.
"""

from __future__ import annotations

import importlib

#: Public name -> the module that defines it (imported on first access; even the version,
#: whose lookup in the installed metadata costs a command's start-up 30 ms).
_EXPORTS = {
    "__version__": "_version",
    "Model": "model", "Tolerances": "model", "ConfigError": "settings",
    "apex_map": "stride", "apex_map_batch": "stride", "controls_for": "stride",
    "control_rows": "stride", "STATUS": "stride", "FIELDS": "stride", "CONTROLS": "dynamics",
    "approximate": "approximation", "approximate_batch": "approximation",
    "METHODS": "approximation", "neutral_angles": "neutral", "Grid": "grid",
    "compute_chunk": "sweep", "load_sweep": ("sweep", "load"),
    "step": "return_map", "central_jacobian": "return_map", "fixed_speed": "return_map",
    "Gait": "control", "gait_from": "control", "simulate": "control",
}
_MODULES = ("geometry",)

__all__ = sorted([*_EXPORTS, *_MODULES])


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f".{name}", __name__)
    where = _EXPORTS.get(name)
    if where is None:
        raise AttributeError(f"module 'tslip' has no attribute {name!r}")
    module, attr = where if isinstance(where, tuple) else (where, name)
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__():
    return __all__
