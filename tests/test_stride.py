"""The numerical apex map: the thesis' fixed points, agreement with solve_ivp, statuses."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from tslip import FIELDS, STATUS, apex_map, apex_map_batch, controls_for
from tslip.reference import apex_map_scipy, random_points, relative_error
from tslip.stride import FIELD

LO = [FIELD[f"lo_{s}"] for s in ("x", "z", "xd", "zd", "theta", "thetadot")]
APEX = [FIELD[f"apex_{s}"] for s in ("x", "z", "xd", "theta", "thetadot")]


def test_cpp_fixed_point_speed_at_z_1_2(cpp):
    # Fig. 3.2 / NOTES §4: X* = (1.2, 3.7096, 0, 0) at alpha = 109.8 deg, d = Kp = Kd = 0
    alpha = np.deg2rad(109.8)

    def dz(xd):
        return apex_map(cpp, [1.2, xd, 0.0, 0.0], alpha)[1]["apex_z"] - 1.2

    xd_star = brentq(dz, 3.5, 3.9, xtol=1e-12)
    assert abs(xd_star - 3.7096) < 2e-4
    f = apex_map(cpp, [1.2, xd_star, 0.0, 0.0], alpha)[1]
    assert abs(f["apex_xd"] - xd_star) < 1e-8  # the whole state returns
    assert f["apex_theta"] == 0.0 and f["apex_thetadot"] == 0.0


def test_embedded_fixed_point(embedded):
    # Fig. 6.6 / NOTES §4: X* = (1.2301, 4.1611, 0, 0), alpha_n ~ 113 deg, k_v = 20 kN/m
    x = np.array([1.2301, 4.1611, 0.0, 0.0])
    status, f = apex_map(embedded, x, np.deg2rad(113.0), kv=20000.0)
    assert status == "ok"
    nxt = np.array([f["apex_z"], f["apex_xd"], f["apex_theta"], f["apex_thetadot"]])
    assert np.max(np.abs(nxt - x)) < 1e-3
    # the stride is nearly symmetric there: theta_v at liftoff mirrors touchdown
    assert abs(f["lo_thv"] + f["td_thv"]) < 1e-3


def worst_against_solve_ivp(apex, ctrl, out, rows, model) -> float:
    """Largest relative error of liftoff, next apex and stance time against solve_ivp."""
    worst = 0.0
    for i in rows:
        ref = apex_map_scipy(apex[i], ctrl[i], model.physical())
        worst = max(worst, relative_error(out[i, LO], ref["lo"]),
                    relative_error(out[i, APEX], ref["apex"]),
                    relative_error(out[i, FIELD["t_stance"]], ref["t_stance"]))
    return worst


@pytest.mark.parametrize("code", [0, 1])
def test_agrees_with_solve_ivp_on_random_points(embedded, code):
    apex, ctrl = random_points(120, code, seed=7)
    out, status = apex_map_batch(apex, ctrl, embedded.physical())
    ok = np.where(status == 0)[0][:25]
    assert ok.size >= 20
    assert worst_against_solve_ivp(apex, ctrl, out, ok, embedded) < 1e-8


def test_statuses(embedded, cpp):
    phys = embedded.physical()
    apex = np.array([
        [0.9, 3.0, 0.0, 0.0],     # below the touchdown height
        [1.2301, 4.1611, 0.0, 0.0],
        [1.2, 8.0, 0.0, 0.0],     # the template needs a pulling leg at touchdown
    ])
    alpha = np.deg2rad([113.0, 113.0, 113.0])
    ctrl = np.array([controls_for(embedded, a) for a in alpha])
    out, status = apex_map_batch(apex, ctrl, phys)
    names = [STATUS[s] for s in status]
    assert names[0] == "no_touchdown" and np.isnan(out[0, FIELD["t_stance"]])
    assert names[1] == "ok"
    assert names[2] == "pull_at_touchdown" and out[2, FIELD["fr_td"]] < 0
    assert len(FIELDS) == out.shape[1]
    # a soft leg (k = 2 kN/m) dropped from 3 m collapses: the hip reaches the ground
    soft = replace(cpp, k=2000.0)
    out, status = apex_map_batch([[3.0, 0.5, 0.0, 0.0]], controls_for(soft, np.deg2rad(95.0)),
                                 soft.physical())
    assert STATUS[status[0]] == "falls"
    assert out[0, FIELD["compression"]] > 0.85


def test_batch_equals_single_points(embedded):
    apex, ctrl = random_points(30, 1, seed=3)
    out, status = apex_map_batch(apex, ctrl, embedded.physical())
    for i in (0, 7, 19):
        o1, s1 = apex_map_batch(apex[i:i + 1], ctrl[i:i + 1], embedded.physical())
        assert s1[0] == status[i]
        np.testing.assert_array_equal(o1[0], out[i])


def test_stiffness_switch_at_the_bottom_agrees_with_solve_ivp(embedded):
    # k_v,c in compression, k_v,d after the bottom event (issue 11's energy input): the compiled
    # map restarts at the located bottom; solve_ivp integrates the two legs separately.
    from tslip.dynamics import C_KV, C_KV_D

    apex, ctrl = random_points(80, 1, seed=11)
    rng = np.random.default_rng(3)
    ctrl[:, C_KV_D] = ctrl[:, C_KV] * rng.uniform(0.7, 1.4, len(ctrl))
    out, status = apex_map_batch(apex, ctrl, embedded.physical())
    ok = np.where(status == 0)[0][:20]
    assert ok.size >= 15
    assert worst_against_solve_ivp(apex, ctrl, out, ok, embedded) < 1e-8
    # the radial template: r_v(t) = r0v - A cos(w_d (t - t_b)) after the bottom, so the
    # liftoff length and speed follow from the compression amplitude A = |rdot_td| / w_c
    same = apex_map_batch(apex[ok], np.where(np.arange(ctrl.shape[1]) == C_KV_D,
                                             ctrl[ok][:, [C_KV]], ctrl[ok]),
                          embedded.physical())[0]
    assert np.all(same[:, FIELD["t_bottom"]] == out[ok, FIELD["t_bottom"]])  # compression alike
    assert np.any(np.abs(same[:, FIELD["lo_xd"]] - out[ok, FIELD["lo_xd"]]) > 1e-3)


def test_threads_give_the_same_bits(embedded):
    # rows split over threads (the kernel releases the GIL) land in the same places, bit for
    # bit, whatever the count, including blocks of unequal size
    from tslip.parallel import MIN_ROWS_PER_THREAD, row_blocks

    n = 3 * MIN_ROWS_PER_THREAD + 17
    apex, ctrl = random_points(n, 1, seed=11)
    one = apex_map_batch(apex, ctrl, embedded.physical())
    assert len(row_blocks(n, 3)) == 3
    for threads in (2, 3, 64):
        out, status = apex_map_batch(apex, ctrl, embedded.physical(), threads=threads)
        np.testing.assert_array_equal(status, one[1])
        np.testing.assert_array_equal(out, one[0])


@pytest.mark.parametrize("code", [0, 1])
def test_stance_without_pd_torque(embedded, cpp, code):
    # Without PD torque thetaddot = 0 exactly (dynamics.start_pitch): with thetadot = 0 the
    # pitch cannot move and the kernel takes sin and cos of theta_td once; with a spin, once
    # per step, rotated by a series within the step (beyond SERIES_MAX: sin and cos). In a
    # batch that mixes such rows (slow and fast spins) with ones whose PD torque moves the
    # pitch from thetadot = 0, each kind agrees with solve_ivp (a stale sin / cos, or one kept
    # for a pitch that moves, puts the hip in the wrong place), and a fixed-pitch row equals
    # the same row with a spin too small to move theta.
    from tslip.dynamics import C_KD, C_KP, C_KV, C_KV_D

    model = cpp if code == 0 else embedded
    apex, ctrl = random_points(160, code, seed=5)
    # 0: fixed pitch, 1: spinning (up to 15 deg/s), 2: PD from thetadot = 0, 3: 3-5 rad/s
    kind = np.arange(len(apex)) % 4
    free = kind != 2
    ctrl[free, C_KP] = 0.0
    ctrl[free, C_KD] = 0.0
    ctrl[kind == 2, C_KP] = np.maximum(ctrl[kind == 2, C_KP], 500.0)
    apex[(kind == 0) | (kind == 2), 3] = 0.0
    apex[kind == 3, 3] = np.linspace(-5.0, 5.0, np.sum(kind == 3))
    apex[kind == 3, 3] += np.sign(apex[kind == 3, 3]) * 3.0 - apex[kind == 3, 3] * 0.6
    apex[kind == 2, 2] = np.where(apex[kind == 2, 2] == 0.0, 0.1, apex[kind == 2, 2])
    if code == 1:  # every other spinning row switches stiffness at the bottom (a restart)
        switch = (kind == 1) & (np.arange(len(apex)) % 8 == 1)
        ctrl[switch, C_KV_D] = 1.3 * ctrl[switch, C_KV]
    out, status = apex_map_batch(apex, ctrl, model.physical())
    ok = np.where(status == 0)[0]
    for k in range(4):
        rows = ok[kind[ok] == k][:10]
        assert rows.size >= 8
        assert worst_against_solve_ivp(apex, ctrl, out, rows, model) < 1e-8
    fixed = kind == 0
    tiny = apex[fixed].copy()
    tiny[:, 3] = 1e-200
    spun, spun_status = apex_map_batch(tiny, ctrl[fixed], model.physical())
    np.testing.assert_array_equal(spun_status, status[fixed])
    np.testing.assert_allclose(spun, out[fixed], rtol=1e-15, atol=1e-150, equal_nan=True)
