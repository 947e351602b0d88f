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

from . import _cache  # noqa: E402

_cache.refresh()  # before any kernel is loaded from numba's cache

from . import geometry  # noqa: E402
from ._version import __version__  # noqa: E402
from .approximation import METHODS, approximate, approximate_batch  # noqa: E402
from .control import Gait, gait_from, simulate  # noqa: E402
from .grid import Grid  # noqa: E402
from .model import ConfigError, Model  # noqa: E402
from .neutral import neutral_angles  # noqa: E402
from .stride import FIELDS, STATUS, Tolerances, apex_map, apex_map_batch, controls_for  # noqa: E402
from .sweep import compute_chunk, run_sweep  # noqa: E402
from .sweep import load as load_sweep  # noqa: E402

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
