"""The lanes (``tslip.lanes``): stances side by side in vector registers. A lane's step is the
scalar DOP853 step (``integrator.rk_step`` and ``error_norm``) bit for bit, and a stride is the
same in any lane, beside any others, as alone with the scalar step (``apex_map_point``).
Agreement with solve_ivp is in test_stride.py."""

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from tslip import STATUS, apex_map_batch, lanes
from tslip import dynamics as dyn
from tslip.geometry import JIT_OPTIONS
from tslip.integrator import error_norm, rk_step, workspace
from tslip.model import Tolerances
from tslip.reference import random_points
from tslip.stride import (
    N_FIELDS,
    apex_map_point,
    make_workspace,
    stride_touchdown,
)


def one_point_kernel(apex, ctrl, phys, tol=Tolerances()):
    """Each row alone, by ``apex_map_point`` (the scalar step, no lanes)."""
    out = np.empty((len(apex), N_FIELDS))
    status = np.empty(len(apex), dtype=np.int8)
    ws = make_workspace()
    for i in range(len(apex)):
        status[i] = apex_map_point(apex[i], ctrl[i], phys, tol.rtol, tol.atol, tol.t_max,
                                   out[i], ws)
    return out, status


def mixed_points(n, seed):
    """Both models in one batch, PD torque or not, spins to 5 rad/s (the pitch series and,
    beyond SERIES_MAX within a step, sin and cos), stiffness switches, heights below
    touchdown and speeds that need a pulling leg."""
    rng = np.random.default_rng(seed)
    a0, c0 = random_points(n, 0, seed=seed)
    a1, c1 = random_points(n, 1, seed=seed + 1)
    apex, ctrl = np.vstack([a0, a1]), np.vstack([c0, c1])
    k = len(apex)
    spin = rng.random(k) < 0.25
    apex[spin, 3] = rng.uniform(-5.0, 5.0, spin.sum())
    still = rng.random(k) < 0.3
    apex[still, 3] = 0.0
    ctrl[still, dyn.C_KP] = 0.0
    ctrl[still, dyn.C_KD] = 0.0
    switch = rng.random(k) < 0.3
    ctrl[switch, dyn.C_KV_D] = ctrl[switch, dyn.C_KV] * rng.uniform(0.6, 1.5, switch.sum())
    low = rng.random(k) < 0.05
    apex[low, 0] = 0.9
    order = rng.permutation(k)
    return apex[order], ctrl[order]


def test_a_stride_is_the_same_in_any_lane(embedded):
    apex, ctrl = mixed_points(400, seed=21)
    phys = embedded.physical()
    out, status = apex_map_batch(apex, ctrl, phys)
    ref_out, ref_status = one_point_kernel(apex, ctrl, phys)
    np.testing.assert_array_equal(status, ref_status)
    np.testing.assert_array_equal(out, ref_out)
    seen = {STATUS[s] for s in status}
    assert {"ok", "no_touchdown", "pull_at_touchdown"} <= seen
    # a stride does not depend on its lane or its neighbours: reversed, and in a batch of one
    back, back_status = apex_map_batch(apex[::-1], ctrl[::-1], phys)
    np.testing.assert_array_equal(back[::-1], out)
    np.testing.assert_array_equal(back_status[::-1], status)
    for i in (0, 5, 17):
        one, _ = apex_map_batch(apex[i:i + 1], ctrl[i:i + 1], phys)
        np.testing.assert_array_equal(one[0], out[i])


def test_lanes_statuses_of_a_stance_that_ends_early(cpp):
    # falls (a soft leg) and no_liftoff (t_max cut short) end a lane's stance mid-batch, and
    # the lane's next stride is the one it would be alone
    from tslip.stride import controls_for

    soft = replace(cpp, k=2000.0)
    apex = np.array([[3.0, 0.5, 0.0, 0.0], [1.2, 3.0, 0.0, 0.0], [1.25, 4.0, 0.05, 0.1]] * 3)
    ctrl = np.tile(controls_for(soft, np.deg2rad(95.0)), (len(apex), 1))
    seen = set()
    for tol in (Tolerances(), Tolerances(t_max=0.02)):
        out, status = apex_map_batch(apex, ctrl, soft.physical(), tol)
        ref_out, ref_status = one_point_kernel(apex, ctrl, soft.physical(), tol)
        np.testing.assert_array_equal(status, ref_status)
        np.testing.assert_array_equal(out, ref_out)
        seen |= {STATUS[s] for s in status}
    assert {"falls", "no_liftoff"} <= seen


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 3 * lanes.LANES + 1))
def test_any_batch_gives_each_stride_as_alone(embedded, seed, n):
    apex, ctrl = mixed_points(n, seed)
    phys = embedded.physical()
    out, status = apex_map_batch(apex, ctrl, phys)
    ref_out, ref_status = one_point_kernel(apex, ctrl, phys)
    np.testing.assert_array_equal(status, ref_status)
    np.testing.assert_array_equal(out, ref_out)


@njit(**JIT_OPTIONS)
def _one_step_both_ways(apex, ctrl, phys, h, rtol, atol):
    """One stance step from touchdown of every lane (the same point in each, h differing by
    lane) by ``lanes.steps`` and by ``rk_step`` + ``error_norm``: (K, y_new, err) of each."""
    out = np.empty(N_FIELDS)
    y = np.empty(6)
    p = np.empty(dyn.N_PARAMS)
    K, F, tmp = workspace(6, dyn.N_AUX)
    stride_touchdown(apex, ctrl, phys, out, y, p, K)
    dyn.stance_rhs(0.0, y, p, K, 0)
    f = K[0, :6].copy()
    W = lanes.buffer()
    KL, Y, YN, FY, P, H, ERR, SERIES = lanes.views(W)
    ref_K = np.empty((lanes.LANES, 13, 8))
    ref_yn = np.empty((lanes.LANES, 6))
    ref_err = np.empty(lanes.LANES)
    y_new = np.empty(6)
    for lane in range(lanes.LANES):
        hl = h * (lane + 1)
        Y[:, lane] = y
        FY[:, lane] = f
        P[:, lane] = p
        H[lane] = hl
        rk_step(dyn.stance_rhs_events, 0.0, y, f, hl, p, K, y_new, tmp, 6)
        ref_K[lane] = K[:13, :8]
        ref_yn[lane] = y_new
        ref_err[lane] = error_norm(K, hl, y, y_new, rtol, atol, 6)
    lanes.steps(W, p[dyn.P_MODEL] == dyn.MODEL_CPP, rtol, atol)
    got_K = np.empty((lanes.LANES, 13, 8))
    for lane in range(lanes.LANES):
        got_K[lane] = KL[:13, :8, lane]
    return got_K, ref_K, YN.T.copy(), ref_yn, ERR.copy(), ref_err, SERIES.copy()


def test_one_lane_step_is_the_kernels_step(embedded):
    # every stage, the next state and the error norm, bit for bit (K's event columns r and
    # rdot at the last stage; the stages before carry none)
    apex, ctrl = mixed_points(40, seed=4)
    phys = embedded.physical()
    checked = 0
    for a, c in zip(apex, ctrl):
        if dyn.touchdown_time(a[0], 0.0, a[2], a[3], c[dyn.C_ALPHA], phys[2], phys[4],
                              phys[3]) < 0.0:
            continue
        got_K, ref_K, got_yn, ref_yn, got_err, ref_err, series = _one_step_both_ways(
            a, c, phys, 2e-3, 3e-10, 1e-12)
        if not np.all(series == 1.0):  # beyond the series: the driver takes the step again
            continue
        np.testing.assert_array_equal(got_K[:, 1:, :6], ref_K[:, 1:, :6])
        np.testing.assert_array_equal(got_K[:, 12, 6:8], ref_K[:, 12, 6:8])
        np.testing.assert_array_equal(got_yn, ref_yn)
        np.testing.assert_array_equal(got_err, ref_err)
        assert np.all(ref_err > 0.0) and np.all(np.isfinite(ref_err))
        checked += 1
    assert checked >= 20
