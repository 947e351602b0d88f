"""Model-based gait control of the embedded model from the approximate map (issue 11).

Every controller decides, at each apex X_k = (z, xdot, theta, thetadot), the inputs
u_k = (alpha, kv, kv_d) of the next stride (columns of ``tslip.dynamics.CONTROLS``: the
touchdown angle, k_v,c in compression and k_v,d after the bottom event) so that the next apex
reaches the target (z*, xdot*). The plant is always the compiled numerical map of the embedded
model with the stance PD pitch law (eq. 3.2) holding the pitch; rows are batched.

- ``lqr``: the thesis' design (3.3) transplanted: A_S, B_S of the numerical map linearized at
  the embedded X* = (1.2301, 4.1611, 0, 0) and u*, R = 0, and the least-norm gain
  K = S (B_S S)^+ A_S in scaled inputs (three inputs, two targets); u = u*(t) - K (X - t).
- ``deadbeat_approx``: at each apex solve F^(X_k, u) = t with the analytic map
  (``approx.method``: none, saranli or arslan), bounded, least-norm deviation from u*(t), and a
  bias correction from the errors already seen (``feedback``).
- ``deadbeat_numerical``: the same solve on the compiled numerical map: the reference for
  what a perfect model gives.
- ``mpc``: a horizon of N strides on the approximate map with the target sequence ahead,
  bounded inputs, solved as one least-squares problem; the same bias correction.

Choices (NOTES style; also in the README section "Model-based control"):

- Energy input: the stiffness switch at the bottom event (k_v,c, k_v,d), extended in both maps
  (``tslip.approximation`` module docstring, ``tslip.stride``). With k_v,d > k_v,c the leg
  returns more energy than it stored: around X* one stride moves z by -0.32 m to +0.35 m over
  k_v,d in 8-32 kN/m (k_v,c = 20 kN/m), where alpha and one k_v moved the apex energy by only a
  few per cent.
- Scaled inputs: v = (u - c) / s with s the width of each bound. "Least norm" is ||v||; the
  bounds are alpha in alpha_n(X*) + ``bounds.alpha_rel`` (Table 6.1's alpha_rel range by
  default) and each k_v in ``bounds.kv`` / ``bounds.kv_d`` (Table 6.1's 8-32 kN/m).
- u*(t), the centre of the least-norm deviation, is the controller's own steady input for
  target t: the least-norm solution of F(X_t, u) = t at X_t = (z*, xdot*, 0, 0) from the
  nominal u_n = (alpha_n(X*), kv, kv) of the model, on the numerical map for ``lqr`` and
  ``deadbeat_numerical``, on the approximate map for ``deadbeat_approx`` and ``mpc``. A target
  whose numerical steady solve misses by more than ``reach_tol`` is not reachable with the
  bounded inputs.
- The residual of a decision is r(v) = [(F(X, c + s v)_(z, xdot) + b - t) / ||t||, mu v]
  (``weights.least_norm`` = mu): a ridge whose solution lies within ~mu^2 / sigma^2 (relative)
  of the least-norm solution of F = t (sigma the smallest singular value of the scaled
  Jacobian, ~0.1-1), so about 1e-8 with mu = 1e-4, and which stays well posed where the
  target cannot be met within the bounds (then it is the bounded best effort).
- One solver for every controller and map: a bounded Gauss-Newton with a projected
  backtracking line search and the active bounds held fixed (Bertsekas' projected Newton),
  vectorized over rows, with the Jacobian by finite differences of the batched map in one
  call: central on the approximate map; forward on the numerical map
  (``solver.differences_numerical``, step ``fd_step_numerical`` = 3e-6; in the decisions and
  in the steady inputs u*(t) of ``lqr`` and ``deadbeat_numerical``), which halves its strides
  per Jacobian (3 for 6). On 300 random cold-start decisions both land within 3e-6
  (scaled inputs; central at 1e-5 within 1.1e-6) of a reference solve with central steps of
  1e-3, the flat least-norm direction being the loosest (its curvature is mu^2); forward at
  1e-5 strayed by 1.8e-3 on one row. Over 2,000 starts of the full basin the same rows are
  stable, their final apexes within 3e-10, in 28 % fewer strides
  (``experiments/bench_differences.py``). On the approximate map the
  residual and its differences are one compiled call
  (``tslip.approximation.tracking_residual``) that equals the numpy transcription bit for
  bit. On either map the iterations themselves run compiled, row by row, in one call
  (``tslip.lm``, whose numerical-map residual and differences equal the numpy ones bit for
  bit): the same steps, not the same rounding, since its sums run in loop order where
  numpy's einsums do not; with mu = 1e-4 the normal equations are ill-conditioned enough
  that one iteration's inputs differ by up to ~2e-7, and after max_iter an unconverged MPC
  row's by up to ~1e-2, while the rows converge alike (all but a few per cent near the noise
  floor), to the same inputs within ~1e-7. On the numerical map this removes the numpy
  iterations' fixed cost (interpreter time, whatever the rows, in every iteration that a
  decision's slowest row needs): on the full study's chunks ``deadbeat_numerical`` takes
  1.48x less CPU in the basin and 1.29x less in the convergence runs (a 20-row solve 1.8x,
  a 1,000-row one 1.03x). A residual built by ``deadbeat_residual`` on a ``NumericalMap``
  carries the compiled solve; another callable map runs the numpy iterations.
  ``solver.kind=scipy`` solves the
  same residuals row by row with ``scipy.optimize.least_squares(method="trf", bounds=...)``
  and the same Jacobian; the tests show both give the same inputs. The batched solver exists
  because scipy's per-call overhead (about 0.5 ms per iteration) would make the study's 10^6
  decisions take hours.
- Bias correction (``feedback``): b_(k+1) = b_k + gain (X_(k+1) - (F(X_k, u_k) + b_k)) on
  (z, xdot): the one-stride prediction error, integrated. At a steady state
  F(X*, u) + b = t and X* = F(X*, u), so the plant reaches the target with zero error
  whatever the model's bias. ``feedback=false`` is the open-loop controller.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .approximation import approximate_rollout, tracking_residual
from .lm import INPUTS, numerical_problem, solve_tracking
from .lm import solve as solve_problem
from .model import ConfigError, Model, Tolerances
from .return_map import STATE, step
from .settings import check_table
from .stride import control_rows
from .tables import DIFFERENCES, EMBEDDED

# the columns of U of the embedded controllers' inputs INPUTS = (alpha, kv, kv_d) (tslip.lm)
I_ALPHA, I_KV, I_KV_D = (INPUTS.index(name) for name in INPUTS)
#: The targets: the (z, xdot) components of the apex state.
TARGETS = STATE[:2]
#: ``controller.name``: cpp_lqr is the chapter-3 PD + LQR of the cpp model (``conf/gait``).
#: Labels of the controllers in tables and figures; ``deadbeat_approx_open`` is
#: deadbeat_approx with ``feedback=false``.
LABELS = {"lqr": "LQR (thesis design)", "deadbeat_approx": "deadbeat, approximate map",
          "deadbeat_approx_open": "deadbeat, approximate map, no feedback",
          "deadbeat_numerical": "deadbeat, numerical map", "mpc": "MPC, approximate map"}


# -- the maps -------------------------------------------------------------------------------

Map = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class ApproximateMap:
    """X, U (n, 4), (n, 3) -> the next apex (n, 4) of the approximate map, NaN where it has
    none (no touchdown or no liftoff); its tracking residuals are compiled (``tracking``)."""

    method: str
    touchdown_pitch: str
    phys: np.ndarray

    def __call__(self, X, U):
        return approximate_rollout(X, U, self.method, self.phys, self.touchdown_pitch)[:, 0]

    def tracking(self, X, C, S, T, W, bias, mu, held=None):
        """The residual ``residual(V, idx)`` of problems with rows X (n, 4) and bias (n, 2):
        ``tracking_residual`` of rows idx, with ``residual.jacobian(V, idx, h)`` (R and
        dR/dV in the same compiled call). C (3N,), T (N, 2) and W (N,) are shared by the
        problems, or have rows: (n, 3N), (n, N, 2), (n, N)."""
        C, T, W = (np.asarray(a, dtype=np.float64) for a in (C, T, W))
        own = (C.ndim == 2, T.ndim == 3, W.ndim == 2)

        def jacobian(V, idx, h):
            c, t, w = (a[idx] if rows else a for a, rows in zip((C, T, W), own))
            return tracking_residual(X[idx], c, S, V, t, w, bias[idx], mu, self.method,
                                     self.phys, self.touchdown_pitch, held, h)

        def residual(V, idx):
            return jacobian(V, idx, None)[0]

        def solve(V0, R0, lo, hi, opts):  # solve_rows over every problem, compiled row by row
            return solve_tracking(X, C, S, V0, R0, T, W, bias, mu, self.method, self.phys, lo,
                                  hi, opts, LINE_SEARCH, LAMBDA_MIN, self.touchdown_pitch, held)
        residual.jacobian, residual.solve = jacobian, solve
        return residual


def approximate_map(model: Model, method: str, touchdown_pitch: str = "touchdown") -> Map:
    """The approximate map of ``method`` (``ApproximateMap``)."""
    return ApproximateMap(method, touchdown_pitch, model.physical())


@dataclass(frozen=True, eq=False)
class NumericalMap:
    """X, U (n, 4), (n, 3) -> the next apex (n, 4) of the compiled numerical map (``step``),
    NaN where the stride fails; its deadbeat solves run compiled (``deadbeat_solver``)."""

    model: Model
    tol: Tolerances

    def __call__(self, X, U):
        Y, ok, _ = step(self.model, X, U, self.tol, INPUTS)
        Y[~ok] = np.nan
        return Y

    def deadbeat_solver(self, X, targets, centers, bias, scale, mu, norm):
        """``solve(V0, R0, lo, hi, opts)``: ``solve_rows`` on ``deadbeat_residual`` of this
        map, compiled row by row (``tslip.lm.solve``), with the differences of
        ``opts``."""
        def solve(V0, R0, lo, hi, opts):
            problem = numerical_problem(X, centers, scale, targets, norm, bias, mu,
                                        control_rows(self.model, 1)[0], self.model.physical(),
                                        self.tol, opts.fd_step, opts.differences)
            return solve_problem(problem, V0, R0, lo, hi, opts, LINE_SEARCH, LAMBDA_MIN)
        return solve


def numerical_map(model: Model, tol: Tolerances) -> Map:
    """The compiled numerical map of ``model`` (``NumericalMap``)."""
    return NumericalMap(model, tol)


# -- the solver -----------------------------------------------------------------------------

#: A warm-started decision (deadbeat or MPC) whose cost is above this (relative tracking
#: errors of ~1e-3) is solved again from the centres (``retry_from_centres``).
RETRY_COST = 1e-6
#: Tries of a Levenberg-Marquardt step (lambda x 10 each) before a row counts as converged
#: (no decrease even along the projected gradient: the noise floor), and lambda's floor.
LINE_SEARCH = 10
LAMBDA_MIN = 1e-9


@dataclass(frozen=True)
class SolverOptions:
    kind: str = "batched"
    max_iter: int = 30
    xtol: float = 1e-12
    fd_step: float = 1e-6
    differences: str = "central"   # the Jacobian's (``_residual_and_jacobian``)


def _residual_and_jacobian(residual, V, idx, h, R0=None, differences="central"):
    """r (n, m) and dr/dV (n, m, k) by finite differences of step h, in one batched call
    (the residual's own ``jacobian`` when it has one: the same central differences,
    compiled). ``R0``: r at V, already known (the map is evaluated only at the differences'
    points). ``differences``: ``central`` (2k evaluations a row, error ~h^2) or ``forward``
    (k, error ~h; ``SolverOptions.differences``). The residual's own ``jacobian`` (the
    approximate map's) is always central."""
    if differences not in DIFFERENCES:
        raise ValueError(f"differences must be one of {DIFFERENCES}, not {differences!r}")
    if hasattr(residual, "jacobian"):
        return residual.jacobian(V, idx, h)
    n, k = V.shape
    E = np.eye(k) * h
    steps = (E, -E) if differences == "central" else (E,)
    points = np.vstack([(V[:, None, :] + e).reshape(-1, k) for e in steps])
    rep = np.tile(np.repeat(idx, k), len(steps))
    if R0 is None:
        R = residual(np.vstack([V, points]), np.concatenate([idx, rep]))
    else:  # rows are evaluated one by one, so r at V is the same number either way
        R = np.vstack([R0, residual(points, rep)])
    m = R.shape[1]
    Rp = R[n:n + n * k].reshape(n, k, m)
    if differences == "central":
        D = (Rp - R[n + n * k:].reshape(n, k, m)) / (2.0 * h)
    else:
        D = (Rp - R[:n, None, :]) / h
    J = np.transpose(D, (0, 2, 1))
    return R[:n], np.nan_to_num(J, nan=0.0, posinf=0.0, neginf=0.0)


def _cost(R):
    c = 0.5 * np.sum(R * R, axis=1)
    return np.where(np.isfinite(c), c, np.inf)


def solve_rows(residual, V0, lo, hi, opts: SolverOptions, warm=None):
    """min 0.5 ||residual(v)||^2 over lo <= v <= hi for each row, independently.

    ``residual(V, idx)`` maps rows V (p, k) of the problems ``idx`` (p,) to residuals (p, m);
    lo and hi (k,) are the box, shared by the rows. A row whose start has no finite residual
    restarts at v = 0 (the centre). Returns
    (V (n, k), cost (n,), converged (n,)); a row with no finite residual at all keeps v = 0
    and cost inf. ``warm`` (n,) bool, if given, is set to the rows that started from their
    own V0 (clipped to the box), as ``retry_from_centres`` reads it.

    A residual with a ``solve(V, R, lo, hi, opts)`` attribute (``ApproximateMap.tracking``,
    ``NumericalMap.deadbeat_solver``) runs these iterations compiled (``tslip.lm``) from the
    feasible starts V and their residuals R; ``opts.kind = "scipy"`` runs scipy's instead.
    """
    V, known = feasible_start(residual, np.array(V0, dtype=np.float64), lo, hi, warm=warm)
    n, k = V.shape
    if opts.kind == "scipy":
        return _solve_scipy(residual, V, lo, hi, opts)
    if hasattr(residual, "solve"):  # the same iterations, compiled (tslip.lm)
        return residual.solve(V, known, lo, hi, opts)
    cost = np.full(n, np.inf)
    converged = np.zeros(n, dtype=bool)
    lam = np.full(n, LAMBDA_MIN)
    todo = np.arange(n)
    eps = 1e-12 * (np.asarray(hi) - np.asarray(lo))
    eye = np.eye(k)
    for _ in range(opts.max_iter):
        if not todo.size:
            break
        Vt = V[todo]
        # r at V is known (the start's, or the last accepted step's): only the differences
        R, J = _residual_and_jacobian(residual, Vt, todo, opts.fd_step, known[todo],
                                      opts.differences)
        c0 = _cost(R)
        cost[todo] = c0
        R = np.nan_to_num(R, nan=0.0, posinf=0.0, neginf=0.0)
        g = np.einsum("tmk,tm->tk", J, R)
        # inputs on a bound that the gradient pushes outward are held (projected Newton)
        held = ((Vt <= lo + eps) & (g > 0.0)) | ((Vt >= hi - eps) & (g < 0.0))
        H = np.einsum("tmk,tml->tkl", J, J)
        H[held[:, :, None] | held[:, None, :]] = 0.0
        level = np.einsum("tkk->t", H) / k + 1e-300
        rhs = np.where(held, 0.0, -g)[:, :, None]
        rows = np.where(np.isfinite(c0))[0]
        for _trial in range(LINE_SEARCH):
            if not rows.size:
                break
            # Levenberg-Marquardt: a failed step raises lambda, turning the step toward the
            # projected gradient, along which a small enough step always descends
            damp = (lam[todo[rows]] * level[rows])[:, None, None] * eye
            Hr = H[rows] + damp
            d = np.einsum("tkk->tk", Hr)  # a view: a held input gets a unit pivot
            d[held[rows]] = 1.0
            p = np.linalg.solve(Hr, rhs[rows])[:, :, 0]
            still = np.max(np.abs(p), axis=1) <= opts.xtol
            converged[todo[rows[still]]] = True
            rows, p = rows[~still], p[~still]
            trial = np.clip(Vt[rows] + p, lo, hi)
            R1 = residual(trial, todo[rows])
            c1 = _cost(R1)
            better = c1 <= c0[rows]
            took = todo[rows[better]]
            V[took], cost[took], known[took] = trial[better], c1[better], R1[better]
            lam[took] = np.maximum(lam[took] / 3.0, LAMBDA_MIN)
            moved = np.max(np.abs(trial[better] - Vt[rows[better]]), axis=1)
            converged[took] = moved <= opts.xtol
            lam[todo[rows[~better]]] *= 10.0
            rows = rows[~better]
        converged[todo[rows]] = True  # no decrease even along the gradient: the noise floor
        converged[todo[~np.isfinite(c0)]] = False
        todo = todo[np.isfinite(c0) & ~converged[todo]]
    return V, cost, converged


def retry_from_centres(V, cost, V0, solve_again, warm):
    """Rows whose warm start V0 ended far from their targets (cost above ``RETRY_COST``) may
    sit in a local minimum of the box (a corner the last decision led into): they are solved
    again from the centres (v = 0) by ``solve_again(rows)`` -> (V, cost, converged), and keep
    the better inputs. A row that did not start from its V0 (``warm``, from ``solve_rows``:
    its residual there was not finite, so it started from the centre, or where the centre has
    none from the lattice that the retry would take too) or whose V0 is the centre is not
    solved twice (the same start gives the same answer). Updates V and cost in place."""
    retry = np.where(~(cost <= RETRY_COST) & warm & np.any(V0 != 0.0, axis=1))[0]
    if retry.size:
        V1, cost1, _ = solve_again(retry)
        better = cost1 < cost[retry]
        V[retry[better]], cost[retry[better]] = V1[better], cost1[better]
    return V, cost


def feasible_start(residual, V0, lo, hi, points: int = 5, block: int = 3, warm=None):
    """V0 clipped to the box; a row whose residual is not finite there starts at v = 0, and
    if not there either, at the best point of a lattice of ``points`` per input in the box
    (one lattice of ``block`` inputs, repeated over the strides of a horizon). Returns the
    starts and the residual rows at them; ``warm`` (n,), if given, is set to the rows that
    start from V0."""
    n, k = V0.shape
    lo_b, hi_b = np.broadcast_to(lo, (n, k)), np.broadcast_to(hi, (n, k))
    V = np.clip(V0, lo_b, hi_b)
    R = residual(V, np.arange(n))
    bad = np.where(~np.isfinite(_cost(R)))[0]
    if warm is not None:
        warm[:] = True
        warm[bad] = False
    if bad.size:
        V[bad] = np.clip(0.0, lo_b[bad], hi_b[bad])
        R[bad] = residual(V[bad], bad)
        bad = bad[~np.isfinite(_cost(R[bad]))]
    if bad.size:
        grid = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, points)] * block,
                                    indexing="ij"), axis=-1).reshape(-1, block)
        grid = np.tile(grid, (1, k // block))
        trial = lo_b[bad, None, :] + grid[None] * (hi_b[bad] - lo_b[bad])[:, None, :]
        trial = np.minimum(trial, hi_b[bad, None, :])  # lo + 1 (hi - lo) can round above hi
        Rl = residual(trial.reshape(-1, k), np.repeat(bad, len(grid)))
        c = _cost(Rl).reshape(len(bad), len(grid))
        best = np.argmin(c, axis=1)
        found = np.isfinite(c[np.arange(len(bad)), best])
        V[bad[found]] = trial[np.arange(len(bad)), best][found]
        R[bad[found]] = Rl.reshape(len(bad), len(grid), -1)[np.arange(len(bad)), best][found]
    return V, R


def _solve_scipy(residual, V, lo, hi, opts: SolverOptions):
    """The same problems row by row with ``scipy.optimize.least_squares`` (trf, bounds)."""
    from scipy.optimize import least_squares

    n, k = V.shape
    cost = np.full(n, np.inf)
    converged = np.zeros(n, dtype=bool)
    lo_b = np.broadcast_to(lo, (k,)).astype(float)
    hi_b = np.broadcast_to(hi, (k,)).astype(float)
    for i in range(n):
        idx = np.array([i])
        cache = {}

        def both(v, idx=idx, cache=cache):
            key = v.tobytes()
            if key not in cache:
                cache.clear()
                R, J = _residual_and_jacobian(residual, v[None, :], idx, opts.fd_step,
                                              differences=opts.differences)
                cache[key] = (R[0], J[0])
            return cache[key]

        v0 = V[i]
        if not np.all(np.isfinite(both(v0)[0])):
            continue
        # strictly inside the bounds, as trf needs
        v0 = np.clip(v0, lo_b + 1e-12 * (hi_b - lo_b), hi_b - 1e-12 * (hi_b - lo_b))
        res = least_squares(lambda v: both(v)[0], v0, jac=lambda v: both(v)[1],
                            bounds=(lo_b, hi_b), method="trf", xtol=opts.xtol,
                            ftol=1e-15, gtol=1e-15, max_nfev=opts.max_iter * 10)
        V[i], cost[i], converged[i] = res.x, res.cost, res.status > 0
    return V, cost, converged


# -- bounds, targets and steady inputs ------------------------------------------------------

@dataclass(frozen=True)
class Bounds:
    """The input box (physical units) and the scaling s = hi - lo of the least norm."""

    lo: np.ndarray
    hi: np.ndarray

    @property
    def scale(self) -> np.ndarray:
        return self.hi - self.lo

    def scaled(self, center: np.ndarray):
        """The box in scaled inputs around ``center``: (lo, hi) of v = (u - c) / s."""
        return (self.lo - center) / self.scale, (self.hi - center) / self.scale

    def clip(self, U: np.ndarray) -> np.ndarray:
        return np.clip(U, self.lo, self.hi)

    def describe(self) -> str:
        return (f"alpha in [{math.degrees(self.lo[I_ALPHA]):.1f}, "
                f"{math.degrees(self.hi[I_ALPHA]):.1f}] deg, kv in "
                f"[{self.lo[I_KV] / 1e3:g}, {self.hi[I_KV] / 1e3:g}] kN/m, kv_d in "
                f"[{self.lo[I_KV_D] / 1e3:g}, {self.hi[I_KV_D] / 1e3:g}] kN/m")


def tracking_error(X, targets) -> np.ndarray:
    """||(z, xdot) - t|| / ||t|| row-wise: the ``error`` of every controlled apex."""
    X = np.atleast_2d(X)
    t = np.broadcast_to(np.asarray(targets, dtype=np.float64), (len(X), 2))
    return np.linalg.norm(X[:, :2] - t, axis=1) / np.linalg.norm(t, axis=1)


def target_states(targets) -> np.ndarray:
    """Apex states X_t = (z*, xdot*, 0, 0) of targets (m, 2)."""
    t = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    return np.column_stack([t, np.zeros((len(t), 2))])


def deadbeat_residual(F: Map, X, targets, centers, bias, scale, mu):
    """The residual of a one-stride decision for problems with rows of X, t, c, b (module
    docstring): r(v) = [(F(X, c + s v)_(z, xdot) + b - t) / ||t||, mu v]. On an
    ``ApproximateMap`` it is the compiled ``tracking`` residual (the same numbers)."""
    norm = np.linalg.norm(targets, axis=1)
    if isinstance(F, ApproximateMap):
        return F.tracking(X, centers, scale, targets[:, None], norm[:, None], bias, mu)

    def residual(V, idx):
        Y = F(X[idx], centers[idx] + V * scale)
        miss = (Y[:, :2] + bias[idx] - targets[idx]) / norm[idx, None]
        return np.hstack([miss, mu * V])
    if isinstance(F, NumericalMap):  # the same residual, and its iterations compiled
        residual.solve = F.deadbeat_solver(X, targets, centers, bias, scale, mu, norm)
    return residual


def steady_inputs(F: Map, targets, nominal, bounds: Bounds, mu: float, opts: SolverOptions):
    """The least-norm steady input u*(t) of map F for each target (m, 2), from ``nominal``;
    returns (U (m, 3), relative miss (m,))."""
    t = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    m = len(t)
    centers = np.tile(nominal, (m, 1))
    lo, hi = bounds.scaled(nominal)
    res = deadbeat_residual(F, target_states(t), t, centers, np.zeros((m, 2)), bounds.scale, mu)
    V, _, _ = solve_rows(res, np.zeros((m, 3)), lo, hi, opts)
    U = centers + V * bounds.scale
    miss = tracking_error(F(target_states(t), U), t)
    return U, np.where(np.isfinite(miss), miss, np.inf)


# -- the controllers ------------------------------------------------------------------------

@dataclass
class Design:
    """What every embedded controller shares: its model of the plant, bounds and options."""

    model: Model                 # the controller's model (with the PD gains of the plant)
    tol: Tolerances
    bounds: Bounds
    nominal: np.ndarray          # u_n = (alpha_n(X*), kv, kv)
    x_star: np.ndarray           # (4,) the design fixed point
    mu: float
    opts: SolverOptions            # the solves on the approximate map
    opts_numerical: SolverOptions  # on the numerical map (its own step and differences)
    approx_method: str
    touchdown_pitch: str
    feedback: bool
    gain: float
    horizon: int
    lqr_steps: tuple[float, float]
    reach_tol: float

    def approx(self) -> Map:
        return approximate_map(self.model, self.approx_method, self.touchdown_pitch)

    def numerical(self) -> Map:
        return numerical_map(self.model, self.tol)


class Controller:
    """One controller: ``prepare`` the targets, ``start`` n rows, then per apex ``decide``
    the inputs of the rows still running and ``observe`` the apexes they reached."""

    name = ""
    lookahead = 1

    def __init__(self, design: Design) -> None:
        self.design = design
        self.centers: dict[tuple, np.ndarray] = {}

    # the map the controller believes in, and the options of its solves
    def model_map(self) -> Map:
        return self.design.approx()

    def solver_opts(self) -> SolverOptions:
        return self.design.opts

    def prepare(self, targets) -> np.ndarray:
        """u*(t) of every distinct target (m, 2) under this controller's model; their misses."""
        t = np.unique(np.atleast_2d(np.asarray(targets, dtype=np.float64)), axis=0)
        d = self.design
        U, miss = steady_inputs(self.model_map(), t, d.nominal, d.bounds, d.mu,
                                self.solver_opts())
        for ti, ui in zip(t, U):
            self.centers[tuple(ti)] = ui
        return miss

    def center(self, t) -> np.ndarray:
        return self.centers[tuple(np.asarray(t, dtype=np.float64))]

    def start(self, n: int) -> None:
        self.bias = np.zeros((n, 2))
        self.last_u = np.full((n, 3), np.nan)
        self.predicted = np.full((n, 2), np.nan)

    def decide(self, X, ahead, rows) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def observe(self, X_next, rows) -> None:
        """Integrate the one-stride prediction error into the bias (``feedback``)."""
        d = self.design
        if not d.feedback:
            return
        innovation = X_next[:, :2] - (self.predicted[rows] + self.bias[rows])
        good = np.isfinite(innovation).all(axis=1)
        self.bias[rows[good]] += d.gain * innovation[good]


class Deadbeat(Controller):
    """deadbeat_approx / deadbeat_numerical: F(X_k, u) + b = t_(k+1), least norm, bounded."""

    def __init__(self, design: Design, numerical: bool) -> None:
        super().__init__(design)
        self.numerical = numerical
        self.name = "deadbeat_numerical" if numerical else "deadbeat_approx"
        self.F = design.numerical() if numerical else design.approx()

    def model_map(self) -> Map:
        return self.F

    def solver_opts(self) -> SolverOptions:
        return self.design.opts_numerical if self.numerical else self.design.opts

    def decide(self, X, ahead, rows) -> np.ndarray:
        d = self.design
        n = len(X)
        t = np.tile(ahead[0], (n, 1))
        c = np.tile(self.center(ahead[0]), (n, 1))
        lo, hi = d.bounds.scaled(c[0])
        V0 = (self.last_u[rows] - c) / d.bounds.scale  # warm start from the last decision
        V0[~np.isfinite(V0).all(axis=1)] = 0.0
        bias, opts = self.bias[rows], self.solver_opts()
        res = deadbeat_residual(self.F, X, t, c, bias, d.bounds.scale, d.mu)
        warm = np.empty(n, dtype=bool)
        V, cost, _ = solve_rows(res, V0, lo, hi, opts, warm)
        V, _ = retry_from_centres(V, cost, V0, lambda r: solve_rows(
            deadbeat_residual(self.F, X[r], t[r], c[r], bias[r], d.bounds.scale, d.mu),
            np.zeros((r.size, 3)), lo, hi, opts), warm)
        U = c + V * d.bounds.scale
        self.last_u[rows] = U
        self.predicted[rows] = self.F(X, U)[:, :2]
        return U


class MPC(Controller):
    """mpc: inputs of the next N strides minimizing the tracking errors of the N apexes ahead
    (the target sequence) on the approximate map with the bias, plus mu ||v||; the first is
    applied (receding horizon)."""

    name = "mpc"

    def __init__(self, design: Design) -> None:
        super().__init__(design)
        self.F = design.approx()
        self.lookahead = design.horizon

    def start(self, n: int) -> None:
        super().start(n)
        self.plan = np.full((n, 3 * self.design.horizon), np.nan)

    def decide(self, X, ahead, rows) -> np.ndarray:
        d = self.design
        N, n = d.horizon, len(X)
        ahead = np.asarray(ahead, dtype=np.float64)[:N]
        C = np.concatenate([self.center(t) for t in ahead])          # (3N,)
        S = np.tile(d.bounds.scale, N)
        norm = np.linalg.norm(ahead, axis=1)
        bias = self.bias[rows]
        F = self.F
        held = (d.model.theta_ref, 0.0)  # the stance PD holds the pitch (the thesis' 3.3)
        # the N apexes ahead, each with the bias, and the differences: one compiled call
        residual = F.tracking(X, C, S, ahead, norm, bias, d.mu, held=held)
        lo = np.concatenate([d.bounds.scaled(C[3 * j:3 * j + 3])[0] for j in range(N)])
        hi = np.concatenate([d.bounds.scaled(C[3 * j:3 * j + 3])[1] for j in range(N)])
        # warm start: the last plan shifted by one stride
        U_prev = self.plan[rows].reshape(n, N, 3)
        U_prev = np.concatenate([U_prev[:, 1:], U_prev[:, -1:]], axis=1).reshape(n, 3 * N)
        V0 = (U_prev - C) / S
        V0[~np.isfinite(V0).all(axis=1)] = 0.0
        warm = np.empty(n, dtype=bool)
        V, cost, _ = solve_rows(residual, V0, lo, hi, d.opts, warm)
        # a plan far from its targets may sit in a local minimum of the shifted start
        V, _ = retry_from_centres(V, cost, V0, lambda r: solve_rows(
            F.tracking(X[r], C, S, ahead, norm, bias[r], d.mu, held=held),
            np.zeros((r.size, 3 * N)), lo, hi, d.opts), warm)
        U_all = C + V * S
        self.plan[rows] = U_all
        U = U_all[:, :3]
        self.last_u[rows] = U
        self.predicted[rows] = F(X, U)[:, :2]
        return U


class LQR(Controller):
    """lqr: u = u*(t) - K (X - t)_(z, xdot), clipped to the bounds, with the least-norm
    R = 0 gain of the numerical map linearized at (X*, u*(X*)) (``tslip.control``)."""

    name = "lqr"

    def model_map(self) -> Map:
        return self.design.numerical()

    def solver_opts(self) -> SolverOptions:
        return self.design.opts_numerical

    def prepare(self, targets) -> np.ndarray:
        from .control import linearize, lqr_gain

        d = self.design
        miss = super().prepare(np.vstack([np.atleast_2d(targets), d.x_star[:2]]))
        u_star = self.center(d.x_star[:2])
        s = d.bounds.scale
        A, B = linearize(d.model, d.x_star, u_star, d.tol, (d.lqr_steps[0], *(d.lqr_steps[1] * s)),
                         inputs=INPUTS)
        # least norm in the scaled inputs: K = S (B_S S)^+ A_S
        self.K = s[:, None] * lqr_gain(A[:2, :2], B[:2, :] * s, np.eye(2), 0.0)
        self.A, self.B, self.u_star = A, B, u_star
        return miss[:-1] if len(miss) > 1 else miss

    def decide(self, X, ahead, rows) -> np.ndarray:
        t = np.asarray(ahead[0], dtype=np.float64)
        U = self.design.bounds.clip(self.center(t) - (X[:, :2] - t) @ self.K.T)
        self.last_u[rows] = U
        return U

    def observe(self, X_next, rows) -> None:  # the LQR is the thesis' design: no bias
        return


def make(name: str, design: Design) -> Controller:
    """The controller ``name`` (one of ``EMBEDDED``) on ``design``."""
    if name == "lqr":
        return LQR(design)
    if name == "deadbeat_approx":
        return Deadbeat(design, numerical=False)
    if name == "deadbeat_numerical":
        return Deadbeat(design, numerical=True)
    if name == "mpc":
        return MPC(design)
    raise ConfigError(f"unknown controller {name!r}; one of {', '.join(EMBEDDED)}")


# -- closed loop ----------------------------------------------------------------------------

@dataclass
class Loop:
    """A closed-loop run of n rows over k strides."""

    apexes: np.ndarray       # (n, k + 1, 4), NaN after a failure
    inputs: np.ndarray       # (n, k, 3) the inputs applied at each apex
    targets: np.ndarray      # (k + 1, 2) the target of each apex
    times: np.ndarray        # (n, k + 1) time of each apex
    decision_s: np.ndarray   # (k,) wall time of each decision, per row
    alive: np.ndarray        # (n,)
    controller: Controller = field(repr=False, default=None)

    def errors(self) -> np.ndarray:
        """(n, k + 1) tracking error of every apex (NaN after a failure)."""
        n, k1, _ = self.apexes.shape
        t = np.broadcast_to(self.targets[None], (n, k1, 2))
        return (np.linalg.norm(self.apexes[:, :, :2] - t, axis=2)
                / np.linalg.norm(t, axis=2))


def schedule(targets, strides: int) -> np.ndarray:
    """Targets (strides + 1, 2) of each apex from one target (2,) or a sequence (m, 2); a
    short sequence holds its last target."""
    t = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    if len(t) >= strides + 1:
        return t[:strides + 1]
    return np.vstack([t, np.tile(t[-1], (strides + 1 - len(t), 1))])


def run(controller: Controller, plant: Model, tol: Tolerances, X0, targets,
        pushes: np.ndarray | None = None, duration: float | None = None) -> Loop:
    """Closed loop on the numerical plant from rows X0 (n, 4) toward ``targets`` (k + 1, 2)
    (apex j's target), k strides (or until ``duration`` seconds, at most k strides).

    ``pushes`` (k, n, 4) are added to the apex each stride reaches (random pushes). The
    controller has been prepared for the targets.
    """
    X = np.atleast_2d(np.asarray(X0, dtype=np.float64)).copy()
    targets = np.asarray(targets, dtype=np.float64)
    n, k = len(X), len(targets) - 1
    controller.start(n)
    apexes = np.full((n, k + 1, 4), np.nan)
    inputs = np.full((n, k, 3), np.nan)
    times = np.full((n, k + 1), np.nan)
    decision = np.full(k, np.nan)
    apexes[:, 0], times[:, 0] = X, 0.0
    alive = np.ones(n, dtype=bool)
    t = np.zeros(n)
    look = controller.lookahead
    for j in range(k):
        running = alive & (t < duration if duration is not None else True)
        rows = np.where(running)[0]
        if not rows.size:
            break
        ahead = targets[np.minimum(np.arange(j + 1, j + 1 + look), k)]
        t0 = time.perf_counter()
        U = controller.decide(X[rows], ahead, rows)
        decision[j] = (time.perf_counter() - t0) / len(rows)
        Y, ok, dt = step(plant, X[rows], U, tol, INPUTS)
        if pushes is not None:
            Y = Y + pushes[j, rows]
        ok &= np.isfinite(Y).all(axis=1)
        controller.observe(Y, rows)
        inputs[rows, j] = U
        X[rows[ok]] = Y[ok]
        t[rows[ok]] += dt[ok]
        alive[rows[~ok]] = False
        X[rows[~ok]] = np.nan
        apexes[rows[ok], j + 1] = Y[ok]
        times[rows[ok], j + 1] = t[rows[ok]]
    return Loop(apexes, inputs, targets, times, decision, alive, controller)


# -- configuration --------------------------------------------------------------------------

@dataclass(frozen=True)
class ControllerConfig:
    """The validated ``controller`` settings."""

    name: str | None
    values: dict

    def plant(self, model: Model) -> Model:
        """The plant: ``model`` with the stance PD pitch law on."""
        pd = self.values["pd"]
        return replace(model, kp=pd["kp"], kd=pd["kd"])

    def design(self, model: Model, tol: Tolerances) -> Design:
        """Bounds, nominal input and options for controllers of ``model`` (the controller's
        own model; the PD gains are added)."""
        from .neutral import neutral_angles
        from .stride import control_rows

        v = self.values
        ctrl_model = self.plant(model)
        fp = v["fixed_point"]
        x_star = np.array([fp["z"], fp["xd"], 0.0, 0.0])
        alpha_n = neutral_angles(x_star[None], control_rows(ctrl_model, 1), ctrl_model.physical(),
                                 tol)[0]
        if not np.isfinite(alpha_n):
            raise ConfigError(f"controller.fixed_point: no neutral angle at X* = "
                              f"({fp['z']:g}, {fp['xd']:g}, 0, 0)")
        b = v["bounds"]
        lo = np.array([alpha_n + b["alpha_rel"][0], b["kv"][0], b["kv_d"][0]])
        hi = np.array([alpha_n + b["alpha_rel"][1], b["kv"][1], b["kv_d"][1]])
        if not (lo[I_ALPHA] > 0.0 and hi[I_ALPHA] < math.pi):
            raise ConfigError(f"controller.bounds.alpha_rel puts alpha outside (0, 180) deg "
                              f"(alpha_n = {math.degrees(alpha_n):.3f} deg)")
        nominal = np.array([alpha_n, model.kv, model.kv])
        if not (np.all(nominal >= lo) and np.all(nominal <= hi)):
            raise ConfigError(f"the nominal input (alpha_n, model.kv, model.kv) = "
                              f"({math.degrees(alpha_n):.3f} deg, {model.kv:g}, {model.kv:g}) "
                              "lies outside controller.bounds")
        s = v["solver"]
        opts = SolverOptions(s["kind"], s["max_iter"], s["xtol"], s["fd_step"])
        return Design(model=ctrl_model, tol=tol, bounds=Bounds(lo, hi), nominal=nominal,
                      x_star=x_star, mu=v["weights"]["least_norm"], opts=opts,
                      opts_numerical=replace(opts, fd_step=s["fd_step_numerical"],
                                             differences=s["differences_numerical"]),
                      approx_method=v["approx"]["method"],
                      touchdown_pitch=v["approx"]["touchdown_pitch"], feedback=v["feedback"],
                      gain=v["feedback_gain"], horizon=v["horizon"],
                      lqr_steps=(v["lqr"]["step_x"], v["lqr"]["step_u"]),
                      reach_tol=v["reach_tol"])


def controller_from(raw: dict) -> ControllerConfig:
    """Validate the ``controller`` config node (a plain dict)."""
    v = check_table("controller", raw)
    return ControllerConfig(v["name"], v)


def check_reachable(design: Design, targets, best_effort: bool) -> np.ndarray:
    """Refuse targets (m, 2) that no steady gait within the bounds reaches (the numerical
    steady solve misses by more than ``reach_tol``), unless ``best_effort``. Returns the
    misses of the distinct targets, in their sorted order."""
    t = np.unique(np.atleast_2d(np.asarray(targets, dtype=np.float64)), axis=0)
    U, miss = steady_inputs(design.numerical(), t, design.nominal, design.bounds, design.mu,
                            design.opts_numerical)
    bad = np.where(~(miss <= design.reach_tol))[0]
    if bad.size and not best_effort:
        i = bad[0]
        raise ConfigError(
            f"target (z, xd) = ({t[i, 0]:g} m, {t[i, 1]:g} m/s) is not reachable with the "
            f"bounded inputs ({design.bounds.describe()}): the nearest steady gait misses it "
            f"by {100 * miss[i]:.3g} %; widen controller.bounds or set best_effort=true")
    return miss
