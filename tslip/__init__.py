"""tslip: the Trunk-SLIP running model, its fast numerical apex map and the thesis' results.

Public API
----------
Model, ConfigError
    Parameters of one TSLIP model (Table 2.2) and the error bad input raises.
apex_map, apex_map_batch, controls_for, Tolerances, STATUS, FIELDS
    The numerical apex-to-apex return map (ground truth), one point or batched.
approximate, approximate_batch, METHODS
    The analytic approximate apex map (chapter 5) with its three gravity corrections.
neutral_angles
    Symmetric neutral touchdown angles alpha_n (eq. 6.2).
Grid, compute_chunk, run_sweep, load_sweep
    The Table 6.1 grids and the sweep.
Gait, gait_from, simulate
    The PD + LQR gait controller (thesis 3.3) and closed-loop runs.
geometry
    The one module for hip, leg, virtual-leg geometry, Jacobians and coordinate maps.
"""

from . import geometry
from ._version import __version__
from .approximation import METHODS, approximate, approximate_batch
from .control import Gait, gait_from, simulate
from .grid import Grid
from .model import ConfigError, Model
from .neutral import neutral_angles
from .stride import FIELDS, STATUS, Tolerances, apex_map, apex_map_batch, controls_for
from .sweep import compute_chunk, run_sweep
from .sweep import load as load_sweep

__all__ = [
    "FIELDS",
    "METHODS",
    "STATUS",
    "ConfigError",
    "Gait",
    "Grid",
    "Model",
    "Tolerances",
    "__version__",
    "apex_map",
    "apex_map_batch",
    "approximate",
    "approximate_batch",
    "compute_chunk",
    "controls_for",
    "gait_from",
    "geometry",
    "load_sweep",
    "neutral_angles",
    "run_sweep",
    "simulate",
]
