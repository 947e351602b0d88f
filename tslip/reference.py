"""The baseline a Python user would reach for: scipy's ``solve_ivp`` on the same equations.

Used to check the compiled ground truth and as the benchmark baseline. Touchdown is found by
``brentq`` on eq. 5.26; the stance runs in two legs, touchdown -> bottom (rdot_v = 0, rising)
and bottom -> liftoff (vertical GRF = 0, falling), each ended by a solve_ivp event.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from . import dynamics as dyn
from .geometry import ascent, hip_height_in_flight, touchdown_com


def apex_map_scipy(apex, ctrl, phys, rtol=1e-11, atol=1e-13, method="DOP853", t_max=5.0):
    """One stride with solve_ivp. Returns a dict with t_stance, lo (6,), apex (5,), or None.

    ``lo`` is (x, z, xd, zd, theta, thetadot) in the world frame; ``apex`` is
    (x, z, xd, theta, thetadot).
    """
    z_a, xd_a, th_a, thd_a = (float(v) for v in apex)
    alpha = float(ctrl[dyn.C_ALPHA])
    m, _, g, d_hip, r0, _ = (float(v) for v in phys)
    target = r0 * np.sin(alpha)

    def gap(t):
        return hip_height_in_flight(z_a, 0.0, th_a, thd_a, t, g, d_hip) - target

    if gap(0.0) <= 0:
        return None
    t_hi = np.sqrt(2.0 * (z_a + d_hip - target) / g) + 1e-9
    t_td = brentq(gap, 0.0, t_hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    th_td = th_a + thd_a * t_td
    x_rel, _ = touchdown_com(alpha, th_td, r0, d_hip)
    x_toe = xd_a * t_td - x_rel
    y0 = np.array([x_rel, z_a - 0.5 * g * t_td**2, th_td, xd_a, -g * t_td, thd_a])
    p = dyn.param_vector(phys, ctrl, r0v=float(np.hypot(y0[0], y0[1])))
    buf = np.empty((1, 6))

    def rhs(t, y):
        dyn.stance_rhs(t, y, p, buf, 0)
        return buf[0].copy()

    def bottom(t, y):
        return (y[0] * y[3] + y[1] * y[4]) / np.hypot(y[0], y[1])

    def liftoff(t, y):
        return dyn.stance_forces(y, p)[2]

    bottom.terminal, bottom.direction = True, 1.0
    liftoff.terminal, liftoff.direction = True, -1.0
    s1 = solve_ivp(rhs, (0.0, t_max), y0, method=method, rtol=rtol, atol=atol, events=bottom)
    if s1.status != 1:
        return None
    t_b, y_b = s1.t_events[0][0], s1.y_events[0][0]
    if p[dyn.P_KV_D] != p[dyn.P_KV]:  # k_v,c -> k_v,d at the bottom event
        p[dyn.P_KV] = p[dyn.P_KV_D]
    s2 = solve_ivp(rhs, (t_b, t_max), y_b, method=method, rtol=rtol, atol=atol, events=liftoff)
    if s2.status != 1:
        return None
    t_lo, y = s2.t_events[0][0], s2.y_events[0][0]
    lo = np.array([y[0] + x_toe, y[1], y[3], y[4], y[2], y[5]])
    apex_next = np.array(ascent(*lo, g)[1:])  # eq. 5.29
    return {"t_stance": t_lo, "t_bottom": t_b, "lo": lo, "apex": apex_next,
            "nfev": s1.nfev + s2.nfev, "x_toe": x_toe}


def random_points(n, model_code, seed=0):
    """Random apex states and controls across the Table 6.1 ranges (NOTES §3).

    alpha is drawn within +-0.4 rad of a typical running angle (113 deg, section 6.2.1);
    k_v in [8, 32] kN/m. The cpp model gets leg damping and PD gains, half of the embedded
    points get PD gains too. Returns (apex (n, 4), controls (n, N_CONTROLS)).
    """
    rng = np.random.default_rng(seed)
    apex = np.column_stack([
        rng.uniform(1.1, 5.0, n),
        rng.uniform(0.0, 8.0, n),
        np.deg2rad(rng.uniform(-10.0, 10.0, n)),
        np.deg2rad(rng.uniform(0.0, 15.0, n)),
    ])
    alpha = np.deg2rad(113.0) + rng.uniform(-0.4, 0.4, n)
    kv = rng.uniform(8e3, 32e3, n)
    pd = rng.uniform(0, 1, n) < (1.0 if model_code == dyn.MODEL_CPP else 0.5)
    damping = rng.uniform(0.0, 300.0, n) if model_code == dyn.MODEL_CPP else np.zeros(n)
    kp = np.where(pd, rng.uniform(0.0, 2000.0, n), 0.0)
    kd = np.where(pd, rng.uniform(0.0, 100.0, n), 0.0)
    controls = np.empty((n, dyn.N_CONTROLS))
    for name, column in (("model", float(model_code)), ("alpha", alpha), ("kv", kv),
                         ("kv_d", kv), ("damping", damping), ("kp", kp), ("kd", kd),
                         ("theta_ref", 0.0)):
        controls[:, dyn.CONTROLS.index(name)] = column
    return apex, controls


def relative_error(a, b):
    """Norm-wise relative error max|a - b| / max|b| of two vectors."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))
