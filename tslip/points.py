"""Point tables for ``tslip stride``: validation, one batched run, nested and flat results.

Input columns: model, z, xd, theta_deg, thetadot_deg, alpha_deg, kv, damping, kp, kd; an empty
kv/damping/kp/kd means the model's default. Every row is validated before any stride runs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd

from .model import MODEL_CODE, MODELS, ConfigError, Model
from .stride import FIELD, STATUS, Tolerances, apex_map_batch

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
    ctrl = np.empty((len(frame), 7))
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
        ctrl[i] = [MODEL_CODE[name], math.radians(vals["alpha_deg"]), model.kv, model.damping,
                   model.kp, model.kd, model.theta_ref]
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
    z_td = model.r0 * math.sin(alpha) + model.d_hip * math.cos(theta)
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


def nested(out_row: np.ndarray, status: int) -> dict:
    """One stride's result as the JSON layout of ``tslip stride --json``."""
    rec: dict = {"status": STATUS[int(status)]}
    for key in SCALARS:
        rec[key] = _clean(float(out_row[FIELD[key]]))
    for group, (prefix, names) in GROUPS.items():
        rec[group] = {n: _clean(float(out_row[FIELD[prefix + n]])) for n in names}
    return rec


def flat(method: str, out: np.ndarray, status: np.ndarray) -> pd.DataFrame:
    """Flat columns ``<method>_status``, ``<method>_t_stance``, ``<method>_liftoff_x`` ..."""
    cols: dict = {f"{method}_status": [STATUS[int(s)] for s in status]}
    for key in SCALARS:
        cols[f"{method}_{key}"] = out[:, FIELD[key]]
    for group, (prefix, names) in GROUPS.items():
        for n in names:
            cols[f"{method}_{group}_{n}"] = out[:, FIELD[prefix + n]]
    return pd.DataFrame(cols)
