"""tslip: the Trunk-SLIP running model, its fast numerical apex map and the thesis' results.

Public API
----------
Model, ConfigError
    Parameters of one TSLIP model (Table 2.2) and the error bad input raises.
apex_map, apex_map_batch, Tolerances, STATUS, FIELDS
    The numerical apex-to-apex return map (ground truth), one point or batched.
geometry
    The one module for hip, leg, virtual-leg geometry, Jacobians and coordinate maps.
"""

from . import geometry
from ._version import __version__
from .model import ConfigError, Model
from .stride import FIELDS, STATUS, Tolerances, apex_map, apex_map_batch, controls_for

__all__ = [
    "FIELDS",
    "STATUS",
    "ConfigError",
    "Model",
    "Tolerances",
    "__version__",
    "apex_map",
    "apex_map_batch",
    "controls_for",
    "geometry",
]
