"""The apex return map as a function of state and inputs: strides, Jacobians, fixed speeds.

One place for what the fixed-point search, the gait controllers and their studies do with the
numerical map: ``step`` runs strides for rows of apex states X = (z, xdot, theta, thetadot)
and inputs u (any columns of ``tslip.dynamics.CONTROLS``, e.g. (alpha, damping) for the
chapter-3 LQR or (alpha, kv, kv_d) for the embedded controllers); ``central_jacobian``
differentiates any batched map by central differences; ``line_roots`` and ``fixed_speed``
find fixed points along a line of speeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from .dynamics import C_ALPHA, CONTROLS
from .model import ConfigError, Model, Tolerances
from .stride import FIELD, OK, apex_map_batch, control_rows

#: Columns of the next apex state in the output of ``apex_map_batch``.
APEX4 = [FIELD["apex_z"], FIELD["apex_xd"], FIELD["apex_theta"], FIELD["apex_thetadot"]]
#: The apex state's components, in the order of every X row.
STATE = ("z", "xd", "theta", "thetadot")


def step(model: Model, X, U, tol: Tolerances, inputs: Sequence[str] = ("alpha", "damping")):
    """One stride for rows X (n, 4) under inputs U (n, len(inputs)), columns named ``inputs``.

    Returns (next apex (n, 4), reached (n,), stride time (n,)). A stride whose leg pulls at
    touchdown still counts: its motion is defined and integrated (the embedded fixed points
    lie on that boundary, the thesis' X* among them). A leg angle outside (0, pi) fails.
    """
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    U = np.atleast_2d(np.asarray(U, dtype=np.float64))
    if U.shape[0] != X.shape[0]:
        U = np.broadcast_to(U, (X.shape[0], U.shape[1]))
    ctrl = control_rows(model, len(X), **{name: U[:, i] for i, name in enumerate(inputs)})
    alpha = ctrl[:, C_ALPHA]
    bad = ~((alpha > 0.0) & (alpha < math.pi)) | ~np.isfinite(ctrl).all(axis=1)
    ctrl[bad] = control_rows(model, 1)[0]
    out, _ = apex_map_batch(X, ctrl, model.physical(), tol)
    reached = (out[:, FIELD["outcome"]] == OK) & ~bad  # the stride's own outcome
    duration = out[:, FIELD["t_descent"]] + out[:, FIELD["t_stance"]] + out[:, FIELD["t_ascent"]]
    return out[:, APEX4], reached, duration


def central_jacobian(fn: Callable, x, h) -> np.ndarray:
    """dfn/dx at x by central differences, all 2k evaluations in one batch.

    ``fn`` maps rows (n, k) to (rows (n, m), reached (n,)); ``h`` is one step or one per
    component. NaN where a stride fails.
    """
    x = np.asarray(x, dtype=np.float64)
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), x.shape)
    E = np.diag(h)
    Y, ok = fn(np.vstack([x + E, x - E]))
    k = x.size
    if not np.all(ok):
        return np.full((Y.shape[1], k), np.nan)
    return (Y[:k] - Y[k:]).T / (2.0 * h)


def spectral_radius(J: np.ndarray) -> float:
    """max |eigenvalue|, NaN for a matrix with NaN."""
    if not np.all(np.isfinite(J)):
        return math.nan
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def next_apex(model: Model, X, tol: Tolerances, alpha: float):
    """F(X) at the model's own controls and leg angle alpha: (next apex (n, 4), reached)."""
    Y, ok, _ = step(model, X, [[alpha]], tol, inputs=("alpha",))
    return Y, ok


def state_jacobian(model: Model, X, alpha: float, tol: Tolerances, h: float) -> np.ndarray:
    """dF/dX (4, 4) of the open-loop map at X."""
    return central_jacobian(lambda Xs: next_apex(model, Xs, tol, alpha), X, h)


def line_roots(model: Model, tol: Tolerances, z: float, theta: float, alpha: float,
               xd_grid) -> list[float]:
    """Roots of z_next(xdot) - z along a line of speeds at (z, theta, thetadot = 0).

    A coarse scan over ``xd_grid`` brackets the sign changes where both ends succeed; each is
    refined with ``scipy.optimize.brentq``.
    """
    xd_grid = np.asarray(xd_grid, dtype=np.float64)
    n = len(xd_grid)
    X = np.column_stack([np.full(n, z), xd_grid, np.full(n, theta), np.zeros(n)])
    Y, ok = next_apex(model, X, tol, alpha)
    gap = np.where(ok, Y[:, 0] - z, np.nan)

    def g(xd):
        y, good = next_apex(model, [[z, xd, theta, 0.0]], tol, alpha)
        return y[0, 0] - z if good[0] else math.nan

    roots = []
    for i in range(n - 1):
        a, b = gap[i], gap[i + 1]
        if np.isfinite(a) and np.isfinite(b) and a * b < 0:
            try:
                roots.append(brentq(g, xd_grid[i], xd_grid[i + 1], xtol=1e-13, rtol=1e-14))
            except ValueError:  # a failed stride inside the bracket
                continue
    return roots


def fixed_speed(model: Model, z: float, alpha: float, tol: Tolerances,
                bracket=(0.5, 7.5), points: int = 60, theta: float = 0.0,
                speed_tol: float = 1e-4) -> float:
    """The speed of the fixed point at height z, lean theta and angle alpha: the fastest root
    of z_next = z whose speed also returns (within ``speed_tol``)."""
    found = []
    for xd in line_roots(model, tol, z, theta, alpha, np.linspace(*bracket, points)):
        Y, ok = next_apex(model, [[z, xd, theta, 0.0]], tol, alpha)
        if ok[0] and abs(Y[0, 1] - xd) < speed_tol:
            found.append(xd)
    if not found:
        raise ConfigError(f"no fixed point at z = {z:g} m, alpha = {math.degrees(alpha):g} deg")
    return max(found)


def input_names(inputs: Sequence[str]) -> tuple[str, ...]:
    """Validated input names (columns of ``CONTROLS`` other than the model code)."""
    bad = [n for n in inputs if n not in CONTROLS[1:]]
    if bad:
        raise ConfigError(f"unknown input(s) {', '.join(bad)}; inputs are columns of "
                          f"{', '.join(CONTROLS[1:])}")
    return tuple(inputs)
