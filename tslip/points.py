"""Point tables for ``tslip stride``: validation, one batched run, nested and flat results.

Input columns: model, z, xd, theta_deg, thetadot_deg, alpha_deg, kv, damping, kp, kd; an empty
kv/damping/kp/kd means the model's default. Every row is validated before any stride runs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd

from .approximation import APPROX_STATUS, METHODS, approximate_batch, field_index
from .dynamics import C_ALPHA, C_KV, C_MODEL, N_CONTROLS
from .geometry import touchdown_com
from .model import MODEL_CODE, MODELS, ConfigError, Model, Tolerances
from .stride import FIELD, STATUS, apex_map_batch, controls_for

INPUT_COLUMNS = ("model", "z", "xd", "theta_deg", "thetadot_deg", "alpha_deg", "kv", "damping",
                 "kp", "kd")
OPTIONAL = ("kv", "damping", "kp", "kd")

_STATE6 = ("x", "z", "xd", "zd", "theta", "thetadot")
#: Nested result layout: group -> (field prefix, state names).
GROUPS = {
    "touchdown": ("td_", _STATE6),
    "bottom": ("b_", _STATE6),
    "liftoff": ("lo_", _STATE6),
    "apex": ("apex_", ("x", "z", "xd", "theta", "thetadot")),
}
SCALARS = ("t_descent", "t_bottom", "t_stance", "t_ascent", "x_toe", "compression_v",
           "compression", "td_rv", "td_thv", "lo_thv")
#: The approximations have no bottom state and no compression.
APPROX_GROUPS = {k: v for k, v in GROUPS.items() if k != "bottom"}
APPROX_SCALARS = ("t_descent", "t_bottom", "t_stance", "x_toe", "td_rv", "td_thv", "lo_thv")


def _number(row: int, column: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"row {row}: {column} is not a number: {value!r}") from None
    if math.isnan(v) and column not in OPTIONAL:
        raise ConfigError(f"row {row}: {column} is missing")
    if math.isinf(v):
        raise ConfigError(f"row {row}: {column} is not finite")
    return v


def prepare(frame: pd.DataFrame, models: dict[str, Model]) -> tuple[np.ndarray, np.ndarray]:
    """Validate a point table; return (apex (n, 4), controls (n, 7)) in SI units and radians.

    ``models`` maps a model name to its configured ``Model`` (defaults for empty cells).
    """
    missing = [c for c in INPUT_COLUMNS if c not in frame.columns]
    if missing:
        raise ConfigError(f"points table lacks column(s): {', '.join(missing)}")
    if len(frame) == 0:
        raise ConfigError("points table has no rows")
    apex = np.empty((len(frame), 4))
    ctrl = np.empty((len(frame), N_CONTROLS))
    for i, rec in enumerate(frame.to_dict("records")):
        row = i + 1
        name = str(rec["model"]).strip()
        if name not in MODELS:
            raise ConfigError(f"row {row}: model must be one of {', '.join(MODELS)}, got {name!r}")
        vals = {c: _number(row, c, rec[c]) for c in INPUT_COLUMNS if c != "model"}
        overrides = {c: vals[c] for c in OPTIONAL if not math.isnan(vals[c])}
        try:
            model = replace(models[name], **overrides)
        except ConfigError as exc:
            raise ConfigError(f"row {row}: {exc}") from None
        apex[i] = check_apex(model, vals["z"], vals["xd"], math.radians(vals["theta_deg"]),
                             math.radians(vals["thetadot_deg"]), math.radians(vals["alpha_deg"]),
                             where=f"row {row}: ")
        ctrl[i] = controls_for(model, math.radians(vals["alpha_deg"]))
    return apex, ctrl


def check_apex(model: Model, z, xd, theta, thetadot, alpha, where: str = "") -> list[float]:
    """Reject an apex state the stride cannot start from; return it as a list."""
    for name, v in (("z", z), ("xd", xd), ("theta", theta), ("thetadot", thetadot),
                    ("alpha", alpha)):
        if not math.isfinite(v):
            raise ConfigError(f"{where}{name} must be finite")
    if not 0.0 < alpha < math.pi:
        raise ConfigError(f"{where}alpha must lie in (0, 180) deg, got {math.degrees(alpha):g}")
    if abs(theta) >= math.pi / 2:
        raise ConfigError(f"{where}theta must lie in (-90, 90) deg")
    z_td = float(touchdown_com(alpha, theta, model.r0, model.d_hip)[1])
    if z <= z_td:
        raise ConfigError(
            f"{where}z = {z:g} m is at or below the touchdown height {z_td:.4f} m "
            f"(r0 sin(alpha) + d_hip cos(theta))"
        )
    return [z, xd, theta, thetadot]


def run(apex: np.ndarray, controls: np.ndarray, model: Model, tol: Tolerances):
    """The numerical map over prepared points; returns (out, status) as ``apex_map_batch``."""
    return apex_map_batch(apex, controls, model.physical(), tol)


def _clean(v: float):
    return None if not math.isfinite(v) else v


def _approx_getter(out_row: np.ndarray, method: str):
    def get(name):
        try:
            return float(out_row[field_index(name)])
        except ValueError:
            return float(out_row[field_index(name, method)])
    return get


def _record(get, status: str, groups: dict, scalars: tuple) -> dict:
    rec: dict = {"status": status}
    for key in scalars:
        rec[key] = _clean(get(key))
    for group, (prefix, names) in groups.items():
        rec[group] = {n: _clean(get(prefix + n)) for n in names}
    return rec


def nested(out_row: np.ndarray, status: int) -> dict:
    """One numerical stride as the JSON layout of ``tslip stride --json``."""
    return _record(lambda k: float(out_row[FIELD[k]]), STATUS[int(status)], GROUPS, SCALARS)


def nested_approx(out_row: np.ndarray, status: int, method: str) -> dict:
    """One approximate stride (``method`` of ``METHODS``) in the same layout."""
    return _record(_approx_getter(out_row, method), APPROX_STATUS[int(status)], APPROX_GROUPS,
                   APPROX_SCALARS)


def _flat(prefix: str, n: int, status_names, get, groups: dict, scalars: tuple) -> dict:
    cols: dict = {f"{prefix}_status": list(status_names)}
    for key in scalars:
        cols[f"{prefix}_{key}"] = get(key)
    for group, (fp, names) in groups.items():
        for name in names:
            cols[f"{prefix}_{group}_{name}"] = get(fp + name)
    return cols


def flat(out: np.ndarray, status: np.ndarray, approx=None) -> pd.DataFrame:
    """Flat columns ``numerical_status``, ``numerical_t_stance``, ``numerical_liftoff_x`` ...

    With ``approx = (out, status)`` of ``approximate_batch``, columns ``none_...``,
    ``saranli_...`` and ``arslan_...`` follow (NaN and status "-" for cpp rows).
    """
    n = len(status)
    cols = _flat("numerical", n, [STATUS[int(s)] for s in status], lambda k: out[:, FIELD[k]],
                 GROUPS, SCALARS)
    if approx is not None:
        a_out, a_status = approx
        for method in METHODS:
            def get(name, method=method):
                try:
                    return a_out[:, field_index(name)]
                except ValueError:
                    return a_out[:, field_index(name, method)]
            names = ["-" if s < 0 else APPROX_STATUS[int(s)] for s in a_status]
            cols.update(_flat(method, n, names, get, APPROX_GROUPS, APPROX_SCALARS))
    return pd.DataFrame(cols)


def approximate_points(apex: np.ndarray, controls: np.ndarray, model: Model):
    """The three approximations for the embedded rows of prepared points (status -1 for cpp)."""
    out, status = approximate_batch(apex, controls[:, C_ALPHA], controls[:, C_KV],
                                    model.physical())
    cpp = controls[:, C_MODEL] != MODEL_CODE["embedded"]
    out[cpp] = np.nan
    status = status.astype(np.int16)
    status[cpp] = -1
    return out, status
