"""The apex return map as a function of state and inputs: strides, Jacobians, fixed speeds.

One place for what the fixed-point search, the gait controllers and their studies do with the
numerical map: ``step`` runs strides for rows of apex states X = (z, xdot, theta, thetadot)
and inputs u (any columns of ``tslip.dynamics.CONTROLS``, e.g. (alpha, damping) for the
chapter-3 LQR or (alpha, kv, kv_d) for the embedded controllers); ``central_jacobian``
differentiates any batched map by central differences; ``lines_roots``, ``line_roots`` and
``fixed_speed`` find fixed points along lines of speeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .dynamics import CONTROLS
from .model import ConfigError, Model, Tolerances
from .stride import FIELD, OK, allowed_rows, apex_map_batch, control_rows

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
    allowed = np.empty(len(X), dtype=np.bool_)
    allowed_rows(ctrl, allowed)
    bad = ~allowed
    if bad.any():  # their strides run with the model's own controls, and count as failed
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
    return central_jacobians(fn, np.asarray(x, dtype=np.float64)[None, :], h)[0]


def central_jacobians(fn: Callable, X, h) -> np.ndarray:
    """``central_jacobian`` at every row of X (r, k), all 2kr evaluations in one batch:
    (r, m, k), NaN for a row where one of its strides fails."""
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    r, k = X.shape
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (k,))
    E = np.diag(h)
    Y, ok = fn(np.vstack([(X[:, None, :] + E).reshape(r * k, k),
                          (X[:, None, :] - E).reshape(r * k, k)]))
    m = Y.shape[1]
    J = (Y[:r * k].reshape(r, k, m) - Y[r * k:].reshape(r, k, m)).transpose(0, 2, 1) / (2.0 * h)
    J[~ok.reshape(2, r, k).all(axis=(0, 2))] = np.nan
    return J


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
    """dF/dX (4, 4) of the open-loop map at X; at rows X (r, 4): (r, 4, 4)."""
    X = np.asarray(X, dtype=np.float64)
    J = central_jacobians(lambda Xs: next_apex(model, Xs, tol, alpha), np.atleast_2d(X), h)
    return J[0] if X.ndim == 1 else J


def line_roots(model: Model, tol: Tolerances, z: float, theta: float, alpha: float,
               xd_grid) -> list[float]:
    """Roots of z_next(xdot) - z along a line of speeds at (z, theta, thetadot = 0)
    (``lines_roots`` for one line)."""
    return lines_roots(model, tol, [[z, theta]], alpha, xd_grid)[0]


#: Where a root along a line of speeds is refined to: the final bracket is at most
#: ``xatol + xrtol |xdot|`` wide (the tolerances of ``scipy.optimize.brentq`` it replaces).
ROOT_TOLERANCES = {"xatol": 1e-13, "xrtol": 1e-14, "fatol": 0.0, "frtol": 0.0}


def lines_roots(model: Model, tol: Tolerances, lines, alpha: float, xd_grid) -> list[list[float]]:
    """Roots of z_next(xdot) - z along lines of speeds, one line per row (z, theta) of
    ``lines`` (thetadot = 0): a list of roots per line, in increasing xdot.

    One batch of strides scans every line over ``xd_grid`` and brackets the sign changes
    where both ends succeed. Every bracket is then refined at once with Chandrupatla's method
    (``scipy.optimize.elementwise.find_root``, to ``ROOT_TOLERANCES``), each iteration one
    batch of strides over the brackets still open. A bracket in which a stride fails gives
    no root.
    """
    from scipy.optimize.elementwise import find_root

    lines = np.asarray(lines, dtype=np.float64).reshape(-1, 2)
    xd_grid = np.asarray(xd_grid, dtype=np.float64)
    n_lines, n = len(lines), len(xd_grid)
    z = np.repeat(lines[:, 0], n)
    X = np.column_stack([z, np.tile(xd_grid, n_lines), np.repeat(lines[:, 1], n),
                         np.zeros(n_lines * n)])
    Y, ok = next_apex(model, X, tol, alpha)
    gap = np.where(ok, Y[:, 0] - z, np.nan).reshape(n_lines, n)
    left, right = gap[:, :-1], gap[:, 1:]
    line, i = np.nonzero(np.isfinite(left) & np.isfinite(right) & (left * right < 0))
    roots: list[list[float]] = [[] for _ in range(n_lines)]
    if not len(line):
        return roots

    def gap_at(xd, z, theta):
        Y, ok = next_apex(model, np.column_stack([z, xd, theta, np.zeros_like(xd)]), tol,
                          alpha)
        return np.where(ok, Y[:, 0] - z, np.nan)

    res = find_root(gap_at, (xd_grid[i], xd_grid[i + 1]), args=(lines[line, 0], lines[line, 1]),
                    tolerances=ROOT_TOLERANCES)
    for k in np.flatnonzero(res.success):
        roots[line[k]].append(float(res.x[k]))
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


def non_unit(fp) -> np.ndarray:
    """|λ| of the (z, ẋ) eigenvalue farther from 1 (the other is the unit eigenvalue along
    the conserved energy of the open-loop CPP map)."""
    m = np.column_stack([np.hypot(fp[f"eig_zx{i}_re"], fp[f"eig_zx{i}_im"]) for i in (0, 1)])
    far = np.argmax(np.abs(np.log(m)), axis=1)
    return m[np.arange(len(m)), far]
