"""The gait controller of thesis 3.3: a stance PD pitch law and an LQR on the apex map.

The PD law (eq. 3.2) acts in stance only; in flight the body rotates freely. The LQR takes
u = (alpha_td, d) and the (z, xdot) blocks A_S, B_S of the apex map linearized at the fixed
point (X*, u*) by central differences (eq. 3.3), with no input weight in the cost (eq. 3.4).
With R = 0 and an invertible B_S the Riccati equation 3.6 gives P = Q and the optimum is
deadbeat, K = B_S^-1 A_S (NOTES §3); R > 0 uses scipy's ``solve_discrete_are``. At every apex
u_k = u* - K (X_k - X*)_(z, xdot) (eq. 3.7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import solve_discrete_are

from .model import ConfigError, Model, Tolerances
from .return_map import central_jacobian, fixed_speed, step
from .settings import check_table  # the gait table: tslip.tables.GAIT_SETTINGS


@dataclass(frozen=True)
class Gait:
    """A controller designed at one fixed point."""

    model: Model            # carries the PD gains
    x_star: np.ndarray      # (4,) fixed point (z, xdot, theta, thetadot)
    u_star: np.ndarray      # (2,) nominal (alpha, d)
    A: np.ndarray           # (4, 4) dF/dX at (X*, u*)
    B: np.ndarray           # (4, 2) dF/du at (X*, u*)
    K: np.ndarray           # (2, 2) LQR gain on (z, xdot)
    inputs: tuple[str, ...] = ("alpha", "damping")  # the columns of u (tslip.dynamics)

    def control(self, X: np.ndarray) -> np.ndarray:
        """u = u* - K (X - X*)_(z, xdot) for rows X (n, 4) (eq. 3.7)."""
        X = np.atleast_2d(X)
        return self.u_star - (X[:, :2] - self.x_star[:2]) @ self.K.T


def linearize(model: Model, x_star, u_star, tol: Tolerances, steps,
              inputs=("alpha", "damping")) -> tuple:
    """A = dF/dX (4, 4) and B = dF/du (4, len(u)) at (X*, u*) by central differences.

    ``steps`` is (h_x, h_u...): one step for the state, one per input.
    """
    x_star = np.asarray(x_star, dtype=np.float64)
    u_star = np.asarray(u_star, dtype=np.float64)
    hx, hu = steps[0], np.asarray(steps[1:], dtype=np.float64)

    def of_x(X):
        Y, ok, _ = step(model, X, u_star, tol, inputs)
        return Y, ok

    def of_u(U):
        Y, ok, _ = step(model, np.tile(x_star, (len(U), 1)), U, tol, inputs)
        return Y, ok

    A = central_jacobian(of_x, x_star, hx)
    B = central_jacobian(of_u, u_star, hu)
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ConfigError("the linearization strides around X* do not all complete")
    return A, B


def lqr_gain(A_S: np.ndarray, B_S: np.ndarray, Q: np.ndarray, R: float) -> np.ndarray:
    """The LQR gain of eqs. 3.4-3.6 on the (z, xdot) blocks.

    R = 0 is the exact deadbeat A_S - B_S K = 0: K = B_S^-1 A_S for a square B_S, and the
    least-norm K = B_S^+ A_S when there are more inputs than targets.
    """
    m = B_S.shape[1]
    if R == 0.0:
        if np.linalg.cond(B_S) > 1e12:
            raise ConfigError("B_S is singular at this fixed point: no R = 0 LQR; set lqr.R > 0")
        return np.linalg.solve(B_S, A_S) if m == B_S.shape[0] else np.linalg.pinv(B_S) @ A_S
    P = solve_discrete_are(A_S, B_S, Q, R * np.eye(m))
    return np.linalg.solve(B_S.T @ P @ B_S + R * np.eye(m), B_S.T @ P @ A_S)


def design(model: Model, x_star, alpha: float, damping: float, Q, R: float,
           tol: Tolerances, steps) -> Gait:
    """The gait controller at fixed point X* with nominal controls (alpha, damping)."""
    u_star = np.array([alpha, damping])
    A, B = linearize(model, x_star, u_star, tol, steps)
    K = lqr_gain(A[:2, :2], B[:2, :], np.diag(Q), R)
    return Gait(model=model, x_star=np.asarray(x_star, dtype=np.float64), u_star=u_star,
                A=A, B=B, K=K)


def closed_loop_jacobian(gait: Gait, tol: Tolerances, hx: float) -> np.ndarray:
    """d/dX of X -> F(X, u(X)) at X* (4, 4), by central differences."""
    def closed(X):
        Y, ok, _ = step(gait.model, X, gait.control(X), tol, gait.inputs)
        return Y, ok

    return central_jacobian(closed, gait.x_star, hx)


def simulate(gait: Gait, X0, tol: Tolerances, strides: int | None = None,
             duration: float | None = None, max_strides: int = 10_000):
    """Closed-loop runs from rows X0 (n, 4) for ``strides`` strides or ``duration`` seconds.

    Returns (apexes (n, k + 1, 4) with NaN after a failure, times (n, k + 1), alive (n,)),
    where k is the number of strides taken by the longest run.
    """
    X = np.atleast_2d(np.asarray(X0, dtype=np.float64)).copy()
    n = len(X)
    alive = np.ones(n, dtype=bool)
    t = np.zeros(n)
    hist, times = [X.copy()], [t.copy()]
    for k in range(max_strides):
        running = alive & ((t < duration) if duration is not None else (k < strides))
        if not running.any():
            break
        Y, ok, dt = step(gait.model, X[running], gait.control(X[running]), tol,
                         gait.inputs)
        idx = np.where(running)[0]
        X[idx[ok]] = Y[ok]
        t[idx[ok]] += dt[ok]
        alive[idx[~ok]] = False
        X[idx[~ok]] = np.nan
        hist.append(np.where(running[:, None], X, np.nan))
        times.append(np.where(running, t, np.nan))
        if duration is None and k + 1 >= strides:
            break
    return np.stack(hist, axis=1), np.stack(times, axis=1), alive


def relative_error(X, x_star) -> np.ndarray:
    """||X - X*|| / ||X*|| row-wise (the 1 % criterion of section 3.4.2)."""
    return np.linalg.norm(np.atleast_2d(X) - x_star, axis=1) / np.linalg.norm(x_star)


@dataclass(frozen=True)
class GaitConfig:
    """The validated ``conf/gait`` settings."""

    kp: float
    kd: float
    z: float
    alpha_deg: float
    damping: float
    Q: tuple[float, float]
    R: float
    steps: tuple[float, float, float]
    tol: Tolerances

    def design(self, model: Model) -> Gait:
        """The controlled model (PD gains on) and its LQR at the configured fixed point."""
        controlled = replace(model, kp=self.kp, kd=self.kd, damping=self.damping)
        alpha = math.radians(self.alpha_deg)
        xd = fixed_speed(controlled, self.z, alpha, self.tol)
        return design(controlled, [self.z, xd, 0.0, 0.0], alpha, self.damping, self.Q,
                      self.R, self.tol, self.steps)


def gait_from(raw: dict) -> GaitConfig:
    """Validate the ``gait`` config node (a plain dict)."""
    v = check_table("gait", raw)
    pd_, fp, lqr, lin = v["pd"], v["fixed_point"], v["lqr"], v["linearization"]
    return GaitConfig(kp=pd_["kp"], kd=pd_["kd"], z=fp["z"], alpha_deg=fp["alpha_deg"],
                      damping=fp["damping"], Q=lqr["Q"], R=lqr["R"],
                      steps=(lin["step_x"], lin["step_alpha"], lin["step_d"]),
                      tol=Tolerances(rtol=lin["rtol"], atol=lin["atol"]))
