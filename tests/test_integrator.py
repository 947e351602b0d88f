"""The compiled DOP853: order of convergence, dense output, agreement with solve_ivp."""

import numpy as np
import pytest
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


@njit(cache=True)
def forced(t, y, p, out, row):
    """A forced oscillator: non-autonomous, so that every stage's time node C[s] counts."""
    out[row, 0] = y[1]
    out[row, 1] = -p[0] * y[0] + np.cos(3.0 * t)


def _tableau_step(rhs, t, y, h, p, nodes=I.C):
    """K (16 stages) and y_new of one DOP853 step from scipy's full tableau, stage by stage in
    numpy: stages 1-11 and 13-15 at y + h A[s, :s] K[:s] and time t + nodes[s] h, stage 12 at
    y_new = y + h B K[:12] and t + h."""
    K = np.zeros((I.N_STAGES_EXTENDED, y.size))
    rhs(t, y, p, K, 0)
    for s in range(1, I.N_STAGES_EXTENDED):
        if s == I.N_STAGES:
            y_new = y + h * (I.B @ K[:I.N_STAGES])
            rhs(t + h, y_new, p, K, s)
        else:
            rhs(t + nodes[s] * h, y + h * (I.A[s, :s] @ K[:s]), p, K, s)
    return K, y_new


def test_the_compiled_stages_are_the_tableau_s():
    """rk_step and dense_build (the stages as one loop, the sums unrolled without the zero
    coefficients) give the stages and the step of the tableau written out in numpy, to
    round-off (FMA contraction and summation order aside)."""
    p = np.array([2.5])
    y0 = np.array([0.7, -0.3])
    t, h = 0.4, 0.23
    K_ref, y_ref = _tableau_step(forced, t, y0, h, p)
    K, F, tmp = I.workspace(2)
    y_new = np.empty(2)
    forced(t, y0, p, K, 0)
    I.rk_step(forced, t, y0, K[0].copy(), h, p, K, y_new, tmp, 2)
    I.dense_build(forced, t, y0, y_new, h, p, K, F, tmp, 2)
    np.testing.assert_allclose(y_new, y_ref, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(K, K_ref, rtol=1e-13, atol=1e-14)
    # the forcing makes every node count: the tableau with any one stage moved to another
    # stage's node misses the compiled stages by far more than the tolerance above
    stages = [s for s in range(1, I.N_STAGES_EXTENDED) if s != I.N_STAGES]
    for s in stages:
        for j in stages:
            if I.C[j] != I.C[s]:
                moved = I.C.copy()
                moved[s] = I.C[j]
                assert np.max(np.abs(K - _tableau_step(forced, t, y0, h, p, moved)[0])) > 1e-6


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


def test_step_factor_is_scipys_controller():
    # scipy's DOP853 step-size factor 0.9 err^(-1/8), clipped to [0.2, 10] (and to 1 after a
    # rejection): step_factor takes the power as three square roots
    from tslip.integrator import step_factor

    for err in np.logspace(-300, 300, 2001):
        want = 0.9 * err ** (-1.0 / 8.0)
        got = step_factor(err, False)
        assert got == pytest.approx(min(10.0, want) if err < 1.0 else max(0.2, want), rel=1e-15)
        if err < 1.0:
            assert step_factor(err, True) == pytest.approx(min(1.0, want), rel=1e-15)
    assert step_factor(0.0, False) == 10.0


def test_a_nan_error_norm_fails_the_stride_quickly(cpp):
    # a right-hand side that turns NaN (here a NaN leg damping) gives a NaN error norm: a
    # failed step, so the step shrinks until the stance fails, instead of accepting NaN states
    # for MAX_STEPS steps
    from tslip import apex_map_batch, controls_for
    from tslip.stride import FIELD, STATUS

    ctrl = controls_for(cpp, np.deg2rad(109.8), damping=np.nan)
    out, status = apex_map_batch([[1.2, 3.7, 0.0, 0.0]], ctrl, cpp.physical())
    assert STATUS[status[0]] == "integration_failed"
    assert out[0, FIELD["n_rhs"]] < 1000
