"""The neutral touchdown angle alpha_n (eq. 6.2, NOTES §3).

``symmetric``: the alpha that makes the numerically integrated stance symmetric,
theta_v,lo = -theta_v,td, for a given apex state and k_v, by bracketed root finding on the
compiled apex map. Strides whose template leg pulls at touchdown count here: their stance is
well defined, and at the thesis' fixed point the symmetric stride sits on that boundary.
``fixed``: one angle for every point. A point with no neutral angle gets NaN (and its own
status in the sweep).
"""

from __future__ import annotations

import numpy as np

from .dynamics import C_ALPHA, C_KV, P_M, P_R0
from .geometry import jit, natural_frequency
from .integrator import illinois_update
from .stride import (
    FIELD,
    LIFTOFF_DOWNWARD,
    N_FIELDS,
    OK,
    PULL_AT_TOUCHDOWN,
    apex_map_point,
    make_workspace,
)

_TD_THV = FIELD["td_thv"]
_LO_THV = FIELD["lo_thv"]
STEP = 0.04  # rad, bracket search step
MAX_STEPS = 20
# Stop when alpha moves less than XTOL or |asymmetry| < FTOL (rad): both sit just above the
# noise of the integrated asymmetry at the default tolerances.
XTOL = 1e-11
FTOL = 1e-11
ALPHA_MIN = np.deg2rad(60.0)
ALPHA_MAX = np.deg2rad(170.0)


@jit
def _asymmetry(alpha, apex, ctrl, phys, rtol, atol, t_max, out, ws):
    ctrl[C_ALPHA] = alpha
    status = apex_map_point(apex, ctrl, phys, rtol, atol, t_max, out, ws)
    if status != OK and status != LIFTOFF_DOWNWARD and status != PULL_AT_TOUCHDOWN:
        return np.nan
    return out[_LO_THV] + out[_TD_THV]


@jit
def neutral_angle(apex, ctrl, phys, rtol, atol, t_max, out, ws):
    """alpha with theta_v,lo + theta_v,td = 0 for one apex state, or NaN.

    The seed is the SLIP estimate theta_v,td ~ xd pi / (2 w0 r0); the bracket grows in steps
    of STEP rad downhill in |asymmetry|, then the Illinois method refines it (XTOL, FTOL).
    """
    w0 = natural_frequency(ctrl[C_KV], phys[P_M])
    a0 = 0.5 * np.pi + apex[1] * np.pi / (2.0 * w0 * phys[P_R0])
    a0 = min(max(a0, ALPHA_MIN), ALPHA_MAX)
    f0 = _asymmetry(a0, apex, ctrl, phys, rtol, atol, t_max, out, ws)
    if np.isnan(f0):  # try a little to either side before giving up
        for da in (STEP, -STEP, 2 * STEP, -2 * STEP):
            f0 = _asymmetry(a0 + da, apex, ctrl, phys, rtol, atol, t_max, out, ws)
            if not np.isnan(f0):
                a0 = a0 + da
                break
        if np.isnan(f0):
            return np.nan
    if f0 == 0.0:
        return a0
    # the asymmetry grows with alpha: step against its sign until it changes
    direction = -1.0 if f0 > 0.0 else 1.0
    a1, f1 = a0, f0
    found = False
    for _ in range(MAX_STEPS):
        a1 = a0 + direction * STEP
        if a1 < ALPHA_MIN or a1 > ALPHA_MAX:
            return np.nan
        f1 = _asymmetry(a1, apex, ctrl, phys, rtol, atol, t_max, out, ws)
        if np.isnan(f1):
            return np.nan
        if (f1 > 0.0) != (f0 > 0.0) or f1 == 0.0:
            found = True
            break
        if abs(f1) > abs(f0):  # wrong way: the asymmetry is not monotone here
            direction = -direction
            a1, f1 = a0, f0
            continue
        a0, f0 = a1, f1
    if not found:
        return np.nan
    lo, hi, flo, fhi = a0, a1, f0, f1
    side = 0
    x = hi
    x_prev = np.inf
    for _ in range(60):
        x = (lo * fhi - hi * flo) / (fhi - flo)
        if abs(x - x_prev) < XTOL:
            break
        x_prev = x
        fx = _asymmetry(x, apex, ctrl, phys, rtol, atol, t_max, out, ws)
        if np.isnan(fx):
            return np.nan
        if abs(fx) < FTOL:
            break
        lo, hi, flo, fhi, side = illinois_update(lo, hi, flo, fhi, x, fx, side)
    return x


@jit
def _neutral_batch(apex, ctrl, phys, rtol, atol, t_max, alpha_n):
    ws = make_workspace()
    out = np.empty(N_FIELDS)
    c = np.empty(ctrl.shape[1])
    for i in range(apex.shape[0]):
        c[:] = ctrl[i]
        alpha_n[i] = neutral_angle(apex[i], c, phys, rtol, atol, t_max, out, ws)


def neutral_angles(apex, controls, phys, tol):
    """Symmetric neutral angles (rad, NaN where none) for arrays of apex states and controls.

    ``controls`` rows as in ``tslip.stride.CONTROLS``; their alpha column is ignored.
    """
    apex = np.ascontiguousarray(np.atleast_2d(apex), dtype=np.float64)
    controls = np.ascontiguousarray(np.atleast_2d(controls), dtype=np.float64)
    alpha_n = np.empty(apex.shape[0])
    _neutral_batch(apex, controls, np.asarray(phys, dtype=np.float64), tol.rtol, tol.atol,
                   tol.t_max, alpha_n)
    return alpha_n
