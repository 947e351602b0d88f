"""The controllers' bounded least squares, compiled: one projected Levenberg-Marquardt for
every map, row by row in one call.

``tslip.controllers.solve_rows`` states the method in numpy, over all rows at once. Its
numpy iterations cost a fixed ~0.5 ms of interpreter time each, whatever the rows, and a
decision's slowest rows run up to ``max_iter`` of them; here the same iterations run row by
row in compiled code, so a decision costs its map's evaluations and little else. Each map is
a *problem* (a named tuple built by its Python wrapper) with two compiled functions chosen by
the problem's type:

- ``_residual(problem, i, v, r)``: the residual r of row i at scaled inputs v;
- ``_jacobian(problem, i, v, r, J)``: J[a, q] = dr_q / dv_a by finite differences (non-finite
  entries 0), r being the residual at v, already known (the approximate map's evaluates it
  again in the same call, to the same bits).

Two problems exist, each a named tuple type: ``TrackingProblem`` (the approximate map's
N-stride tracking residual, ``tslip.approximation._tracking``: deadbeat_approx and mpc) and
``NumericalProblem`` (the one-stride deadbeat residual on the compiled numerical map,
``tslip.stride.apex_map_point``: deadbeat_numerical, and the steady inputs of lqr and
deadbeat_numerical). The sums run in loop order where numpy's einsums do not, so the
iterations are numpy's steps but not its rounding (``tslip.controllers`` module docstring).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import types
from numba.extending import overload

from .approximation import _row, _rows, _tracking, _tracking_args
from .dynamics import CONTROLS, N_CONTROLS
from .geometry import exact_jit
from .return_map import APEX4
from .stride import FIELD, N_FIELDS, OK, apex_map_point, make_workspace, stride_allowed
from .tables import DIFFERENCES

#: The inputs u of the controllers' maps, columns of ``tslip.dynamics.CONTROLS``: the
#: touchdown angle, k_v,c in compression and k_v,d after the bottom event.
INPUTS = ("alpha", "kv", "kv_d")
_INPUT_COLUMNS = tuple(CONTROLS.index(name) for name in INPUTS)
_OUTCOME = FIELD["outcome"]
_TARGETED = tuple(APEX4[:2])  # the next apex's (z, xdot) in a stride's fields

#: The approximate map's N-stride tracking problem: ``tslip.approximation._tracking``'s
#: arguments but V and its outputs (``tslip.approximation._tracking_args``).
TrackingProblem = namedtuple("TrackingProblem", "X C S T W bias held hold mu h method "
                                                "apex_pitch phys")
#: The numerical map's one-stride deadbeat problem (``numerical_problem``); ``out``, ``ws``,
#: ``row``, ``u``, ``rp`` and ``rm`` are scratch, so a problem serves one solve at a time.
NumericalProblem = namedtuple("NumericalProblem", "X C S T W bias mu h central ctrl phys rtol "
                                                  "atol t_max out ws row u rp rm")


@exact_jit
def _half_square(r):
    """0.5 ||r||^2, inf where it is not finite (``tslip.controllers._cost``)."""
    c = 0.0
    for q in range(r.shape[0]):
        c += r[q] * r[q]
    c *= 0.5
    return c if np.isfinite(c) else np.inf


# -- the problems ---------------------------------------------------------------------------

def _residual(problem, i, v, r):
    """r: the residual of row i at scaled inputs v."""


def _jacobian(problem, i, v, r, J):
    """J (k, m): dr/dv of row i at v by finite differences, r the residual at v."""


def _is(problem, kind) -> bool:
    return isinstance(problem, types.BaseNamedTuple) and problem.instance_class is kind


@exact_jit
def _tracking_row(p, i, v, r, J):
    ic, it, iw, ib = _row(p.C, i), _row(p.T, i), _row(p.W, i), _row(p.bias, i)
    _tracking(p.X[i:i + 1], p.C[ic:ic + 1], p.S, v.reshape(1, v.shape[0]), p.T[it:it + 1],
              p.W[iw:iw + 1], p.bias[ib:ib + 1], p.held, p.hold, p.mu, p.h, p.method,
              p.apex_pitch, p.phys, r.reshape(1, r.shape[0]), J)


@exact_jit
def _numerical_row(p, i, v, r):
    """r = [(F(X_i, c_i + s v)_(z, xdot) + b_i - t_i) / w_i, mu v] on the numerical map
    (``tslip.controllers.deadbeat_residual``), F's stride as ``tslip.return_map.step`` takes
    it: controls a stride may not run with (``tslip.stride.stride_allowed``) fail, as does
    any outcome but a reached apex (a pull at touchdown is reached); a failed stride's misses
    are NaN."""
    ic, it, iw, ib = _row(p.C, i), _row(p.T, i), _row(p.W, i), _row(p.bias, i)
    row = p.row
    row[:] = p.ctrl
    for a in range(3):
        row[_INPUT_COLUMNS[a]] = p.C[ic, a] + v[a] * p.S[a]
    reached = stride_allowed(row)
    if reached:
        apex_map_point(p.X[i], row, p.phys, p.rtol, p.atol, p.t_max, p.out, p.ws)
        reached = p.out[_OUTCOME] == OK
    for q in range(2):
        y = p.out[_TARGETED[q]] if reached else np.nan
        r[q] = (y + p.bias[ib, q] - p.T[it, q]) / p.W[iw]
    for a in range(3):
        r[2 + a] = p.mu * v[a]


@exact_jit
def _numerical_jacobian(p, i, v, r, J):
    """Forward differences of step h of ``_numerical_row`` at v (k strides; with ``central``
    central ones, 2k), as ``tslip.controllers._residual_and_jacobian`` takes them."""
    h, u, rp, rm = p.h, p.u, p.rp, p.rm
    k, m = J.shape
    u[:] = v
    for a in range(k):
        u[a] = v[a] + h
        _numerical_row(p, i, u, rp)
        if p.central:
            u[a] = v[a] - h
            _numerical_row(p, i, u, rm)
        u[a] = v[a]
        for q in range(m):
            d = (rp[q] - rm[q]) / (2.0 * h) if p.central else (rp[q] - r[q]) / h
            J[a, q] = d if np.isfinite(d) else 0.0


@overload(_residual, jit_options={"fastmath": False})
def _residual_impl(problem, i, v, r):
    if _is(problem, TrackingProblem):
        def tracking(problem, i, v, r):
            _tracking_row(problem, i, v, r, np.empty((0, v.shape[0], r.shape[0])))
        return tracking
    if _is(problem, NumericalProblem):
        return lambda problem, i, v, r: _numerical_row(problem, i, v, r)
    return None


@overload(_jacobian, jit_options={"fastmath": False})
def _jacobian_impl(problem, i, v, r, J):
    if _is(problem, TrackingProblem):
        def tracking(problem, i, v, r, J):
            _tracking_row(problem, i, v, r, J.reshape(1, J.shape[0], J.shape[1]))
        return tracking
    if _is(problem, NumericalProblem):
        return lambda problem, i, v, r, J: _numerical_jacobian(problem, i, v, r, J)
    return None


# -- the solver -----------------------------------------------------------------------------

@exact_jit
def _solve_rows(problem, V, R, lo, hi, max_iter, xtol, line_search, lam_min, cost, converged):
    """``tslip.controllers.solve_rows`` on ``problem``, row by row: the same projected
    Levenberg-Marquardt (held bounds, lambda /3 on a decrease, x10 on a failure,
    ``line_search`` tries, then the noise floor). V (n, k) is updated in place from its
    feasible start, R (n, m) holds the residuals there (and is updated with V); lo and hi
    (k,) are the box of every row; cost (n,) and converged (n,) are written."""
    n, k = V.shape
    m = R.shape[1]
    J = np.empty((k, m))
    Rt = np.empty(m)
    trial = np.empty(k)
    H = np.empty((k, k))
    Hr = np.empty((k, k))
    rhs = np.empty(k)
    hold_q = np.zeros(k, dtype=np.bool_)
    for i in range(n):
        v, r = V[i], R[i]
        lam = lam_min
        cost[i] = np.inf
        converged[i] = False
        for _ in range(max_iter):
            c0 = _half_square(r)
            cost[i] = c0
            if not np.isfinite(c0):  # no finite residual: the row stops unconverged
                break
            _jacobian(problem, i, v, r, J)
            level = 0.0
            for a in range(k):
                s = 0.0
                for q in range(m):
                    s += J[a, q] * r[q]
                eps = 1e-12 * (hi[a] - lo[a])
                # an input on a bound that the gradient pushes outward is held
                hold_q[a] = ((v[a] <= lo[a] + eps and s > 0.0)
                             or (v[a] >= hi[a] - eps and s < 0.0))
                rhs[a] = 0.0 if hold_q[a] else -s
            for a in range(k):
                for e in range(k):
                    s = 0.0
                    if not (hold_q[a] or hold_q[e]):
                        for q in range(m):
                            s += J[a, q] * J[e, q]
                    H[a, e] = s
                level += H[a, a]
            level = level / k + 1e-300
            left = True  # no decrease in any try: the noise floor
            for _try in range(line_search):
                for a in range(k):
                    for e in range(k):
                        Hr[a, e] = H[a, e]
                    Hr[a, a] = 1.0 if hold_q[a] else H[a, a] + lam * level
                if not (np.all(np.isfinite(Hr)) and np.all(np.isfinite(rhs))):
                    lam *= 10.0  # numpy's solve gives a NaN step here, which no try accepts
                    continue
                p = np.linalg.solve(Hr, rhs)
                if np.max(np.abs(p)) <= xtol:
                    converged[i] = True
                    left = False
                    break
                for a in range(k):
                    trial[a] = min(max(v[a] + p[a], lo[a]), hi[a])
                _residual(problem, i, trial, Rt)
                c1 = _half_square(Rt)
                if c1 <= c0:
                    moved = 0.0
                    for a in range(k):
                        moved = max(moved, abs(trial[a] - v[a]))
                        v[a] = trial[a]
                    r[:] = Rt
                    cost[i] = c1
                    lam = max(lam / 3.0, lam_min)
                    converged[i] = moved <= xtol
                    left = False
                    break
                lam *= 10.0
            if left:
                converged[i] = True
            if converged[i]:
                break


# -- the Python side ------------------------------------------------------------------------

def solve(problem, V0, R0, lo, hi, opts, line_search: int, lam_min: float):
    """``tslip.controllers.solve_rows`` on ``problem`` (a ``TrackingProblem`` or a
    ``NumericalProblem``), compiled row by row, from the feasible starts V0 (n, k) and their
    residuals R0 (n, m), lo and hi (k,) the scaled box shared by the rows; ``opts`` a
    ``SolverOptions`` (max_iter, xtol). Returns (V, cost, converged). The shapes are checked
    here: the kernels index without bounds checks."""
    V = np.array(V0, dtype=np.float64, order="C")
    R = np.array(R0, dtype=np.float64, order="C")
    n, k, m = _shape(problem)
    if V.shape != (n, k) or R.shape != (n, m) or np.shape(lo) != (k,) or np.shape(hi) != (k,):
        raise ValueError(f"V0 {V.shape}, R0 {R.shape}, lo {np.shape(lo)} and hi "
                         f"{np.shape(hi)} do not fit a problem of {n} rows, {k} inputs and "
                         f"{m} residuals")
    cost = np.empty(n)
    converged = np.empty(n, dtype=np.bool_)
    _solve_rows(problem, V, R, np.asarray(lo, dtype=np.float64),
                np.asarray(hi, dtype=np.float64), int(opts.max_iter), float(opts.xtol),
                int(line_search), float(lam_min), cost, converged)
    return V, cost, converged


def _shape(problem) -> tuple[int, int, int]:
    """(rows, inputs, residuals) of a problem."""
    n = problem.X.shape[0]
    if isinstance(problem, TrackingProblem):
        k = problem.C.shape[1]
        return n, k, 2 * (k // 3) + k
    return n, 3, 5


def solve_tracking(X, C, S, V0, R0, T, W, bias, mu: float, method: str, phys, lo, hi, opts,
                   line_search: int, lam_min: float, touchdown_pitch: str = "touchdown",
                   held=None):
    """``tslip.controllers.solve_rows`` on ``tslip.approximation.tracking_residual`` (its
    arguments) from the feasible starts V0 (n, 3N) and their residuals R0, compiled row by
    row; ``opts.fd_step`` is the central differences' step."""
    n, k = np.shape(V0)
    problem = TrackingProblem(*_tracking_args(X, C, S, n, k, T, W, bias, mu, method, phys,
                                              touchdown_pitch, held, opts.fd_step))
    return solve(problem, V0, R0, lo, hi, opts, line_search, lam_min)


def numerical_problem(X, C, S, T, W, bias, mu: float, ctrl, phys, tol, h: float = 1e-6,
                      differences: str = "forward") -> NumericalProblem:
    """The one-stride deadbeat problem of rows X (n, 4) on the numerical map: inputs
    C (n, 3) or (3,) + V S (``INPUTS``), targets T (n, 2) or (2,) over the weights W (n,) or
    (1,), bias (n, 2) or (2,); ``ctrl`` the model's controls row (the other columns of every
    stride), ``phys`` its (m, J, g, d_hip, r0, k), ``tol`` a ``Tolerances``; differences
    (``forward`` or ``central``) of step ``h``."""
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    n = X.shape[0]
    S, ctrl, phys = (np.ascontiguousarray(a, dtype=np.float64) for a in (S, ctrl, phys))
    W = np.ascontiguousarray(np.atleast_1d(np.asarray(W, dtype=np.float64)))
    if X.shape[1] != 4 or S.shape != (3,) or ctrl.shape != (N_CONTROLS,) or phys.shape != (6,):
        raise ValueError(f"X {X.shape}, S {S.shape}, ctrl {ctrl.shape} and phys {phys.shape} "
                         f"must have shapes (n, 4), (3,), ({N_CONTROLS},) and (6,)")
    if W.shape not in ((1,), (n,)):
        raise ValueError(f"W must have shape (1,) or {(n,)}, not {W.shape}")
    if differences not in DIFFERENCES:
        raise ValueError(f"differences must be one of {DIFFERENCES}, not {differences!r}")
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"the differences' step must be positive and finite, not {h!r}")
    return NumericalProblem(
        X, _rows(C, 3, n=n, name="C"), S, _rows(T, 2, n=n, name="T"), W,
        _rows(bias, 2, n=n, name="bias"), float(mu), float(h), differences == "central", ctrl,
        phys, float(tol.rtol), float(tol.atol), float(tol.t_max), np.empty(N_FIELDS),
        make_workspace(), np.empty(N_CONTROLS), np.empty(3), np.empty(5), np.empty(5))


def numerical_residual(problem: NumericalProblem, V, jacobian: bool = False):
    """R (n, 5) of ``numerical_problem`` at V (n, 3), and with ``jacobian`` its differences
    dR/dV (n, 5, 3) (non-finite entries 0), compiled (the tests compare it with numpy)."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    if V.shape != (problem.X.shape[0], 3):
        raise ValueError(f"V {V.shape} does not fit a problem of {problem.X.shape[0]} rows")
    R = np.empty((len(V), 5))
    J = np.empty((len(V), 3, 5))
    _numerical_rows(problem, V, R, J, jacobian)
    return R, (J.transpose(0, 2, 1) if jacobian else None)


@exact_jit
def _numerical_rows(problem, V, R, J, jacobian):
    for i in range(V.shape[0]):
        _residual(problem, i, V[i], R[i])
        if jacobian:
            _jacobian(problem, i, V[i], R[i], J[i])
