"""The compiled DOP853: order of convergence, dense output, agreement with solve_ivp."""

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from tslip import integrator as I


@njit(cache=True)
def oscillator(t, y, p, out, row):
    out[row, 0] = y[1]
    out[row, 1] = -p[0] * y[0]


@njit(cache=True)
def kepler(t, y, p, out, row):
    r3 = (y[0] * y[0] + y[1] * y[1]) ** 1.5
    out[row, 0] = y[2]
    out[row, 1] = y[3]
    out[row, 2] = -y[0] / r3
    out[row, 3] = -y[1] / r3


def test_order_of_convergence_is_eight():
    p = np.array([4.0])
    y0 = np.array([1.0, 0.0])
    errs = []
    for n in (10, 20, 40):
        y = I.fixed_step(oscillator, 0.0, y0, 2.0 / n, n, p)
        errs.append(abs(y[0] - np.cos(4.0)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 7.5) and np.all(orders < 8.6), orders


def test_adaptive_solve_matches_solve_ivp_on_kepler():
    e = 0.6
    y0 = np.array([1 - e, 0.0, 0.0, np.sqrt((1 + e) / (1 - e))])
    y, nfev, ok = I.solve(kepler, 0.0, y0, 6.0, np.zeros(1), 1e-12, 1e-14, 0.01)
    ref = solve_ivp(lambda t, u: [u[2], u[3], -u[0] / np.hypot(u[0], u[1]) ** 3,
                                  -u[1] / np.hypot(u[0], u[1]) ** 3],
                    (0, 6.0), y0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    assert ok
    assert np.max(np.abs(y - ref)) < 1e-9
    # energy is conserved to the tolerance
    energy = lambda u: 0.5 * (u[2] ** 2 + u[3] ** 2) - 1 / np.hypot(u[0], u[1])  # noqa: E731
    assert abs(energy(y) - energy(y0)) < 1e-10


def test_dense_output_is_accurate_inside_a_step():
    p = np.array([1.0])
    y0 = np.array([1.0, 0.0])
    K, F, tmp = I.workspace(2)
    y_new = np.empty(2)
    h = 0.3
    oscillator(0.0, y0, p, K, 0)
    I.rk_step(oscillator, 0.0, y0, K[0].copy(), h, p, K, y_new, tmp, 2)
    I.dense_build(oscillator, 0.0, y0, y_new, h, p, K, F, tmp, 2)
    out = np.empty(2)
    for s in (0.0, 0.25, 0.5, 0.9, 1.0):
        I.dense_eval(F, y0, s, out, 2)
        assert abs(out[0] - np.cos(s * h)) < 1e-10
        assert abs(out[1] + np.sin(s * h)) < 1e-10
