"""The analytic approximate apex map (chapter 5)."""

import math

import numpy as np
import pytest

from tslip import apex_map
from tslip.approximation import (
    APPROX_STATUS,
    METHODS,
    approximate,
    approximate_batch,
    approximate_rollout,
    field_index,
)

X_STAR = [1.2301, 4.1611, 0.0, 0.0]


def scalar_map(z, xd, th, thd, alpha, kv, m=80.0, g=9.8, d=0.1, r0=1.0, method="none",
               pitch="touchdown"):
    """A straightforward transcription of eqs. 5.24-5.29 (with NOTES §2-3), in math."""
    t_td = math.sqrt(2 * (z - d * math.cos(th) - r0 * math.sin(alpha)) / g)  # 5.27
    th_td = th + thd * t_td  # 5.24
    x_rel = r0 * math.cos(alpha) + d * math.sin(th_td if pitch == "touchdown" else th)
    z_td, zd_td = z - g * t_td**2 / 2, -g * t_td  # 5.24
    x_toe = xd * t_td - x_rel
    rv = math.hypot(x_rel, z_td)  # B.11
    rvd = (x_rel * xd + z_td * zd_td) / rv
    thv = math.atan2(-x_rel, z_td)
    thvd = (x_rel * zd_td - z_td * xd) / rv**2
    w0 = math.sqrt(kv / m)  # 4.4
    rdd = -g * math.cos(thv + thvd / w0 * (math.pi - 4 * rvd / (rv * w0))) + rv * thvd**2  # 5.14
    t_lo = (math.pi + math.asin(rdd / (w0 * rvd))) / w0  # 5.15
    r_lo = rv + rvd / w0 * math.sin(w0 * t_lo)  # 5.3
    rd_lo = rvd * math.cos(w0 * t_lo)  # 5.4

    def ang(w):  # 5.7, 5.8
        return (thv + w * t_lo + 2 * w / (w0**2 * rv) * rvd * (math.cos(w0 * t_lo) - 1),
                w - 2 * w / (w0 * rv) * rvd * math.sin(w0 * t_lo))

    p_td = m * rv**2 * thvd
    th1, _ = ang(thvd)
    if method == "saranli":  # 5.19
        p = p_td + m * g * t_lo / 4 * (r_lo * math.sin(th1) + rv * math.sin(thv))
    elif method == "arslan":  # 5.21, 5.22
        r_av = rv + rvd / (w0**2 * t_lo) * (1 - math.cos(w0 * t_lo))
        p = p_td + m * g * t_lo / 2 * r_av * (math.sin(th1) + math.sin(thv))
    else:
        p = p_td
    th_lo, thd_lo = ang(p / (m * rv**2))  # 5.23
    x_lo = -r_lo * math.sin(th_lo) + x_toe  # B.12
    z_lo = r_lo * math.cos(th_lo)
    xd_lo = -rd_lo * math.sin(th_lo) - r_lo * thd_lo * math.cos(th_lo)
    zd_lo = rd_lo * math.cos(th_lo) - r_lo * thd_lo * math.sin(th_lo)
    t_up = zd_lo / g  # 5.29
    return t_lo, (x_lo, z_lo, xd_lo, zd_lo), (x_lo + xd_lo * t_up, z_lo + zd_lo**2 / (2 * g))


@pytest.mark.parametrize("method", METHODS)
def test_symmetric_fixed_point_is_predicted_within_a_few_percent(embedded, method):
    alpha = np.deg2rad(113.0)
    _, num = apex_map(embedded, X_STAR, alpha)
    status, res = approximate(X_STAR, alpha, 20000.0, embedded.physical())
    assert status == "ok"
    r = res[method]
    assert abs(r["apex_z"] - num["apex_z"]) / num["apex_z"] < 0.03
    assert abs(r["apex_xd"] - num["apex_xd"]) / num["apex_xd"] < 0.03
    assert abs(res["shared"]["t_stance"] - num["t_stance"]) / num["t_stance"] < 0.01


@pytest.mark.parametrize("pitch", ["touchdown", "apex"])
def test_vectorized_equals_scalar_transcription(embedded, rng, pitch):
    # also the closed form of the stiffness-switch extension at k_v,d = k_v,c (kv_d given)
    n = 300
    apex = np.column_stack([rng.uniform(1.15, 3, n), rng.uniform(0, 8, n),
                            np.deg2rad(rng.uniform(-10, 10, n)), np.deg2rad(rng.uniform(0, 15, n))])
    alpha = np.deg2rad(rng.uniform(95, 125, n))
    kv = rng.uniform(8e3, 32e3, n)
    out, status = approximate_batch(apex, alpha, kv, embedded.physical(), kv_d=kv.copy(),
                                    touchdown_pitch=pitch)
    checked = 0
    for i in range(n):
        if APPROX_STATUS[status[i]] != "ok":
            continue
        for method in METHODS:
            t_lo, lo, ap = scalar_map(*apex[i], alpha[i], kv[i], method=method, pitch=pitch)
            assert out[i, field_index("t_stance")] == pytest.approx(t_lo, rel=1e-12)
            got_lo = [out[i, field_index(k, method)] for k in ("lo_x", "lo_z", "lo_xd", "lo_zd")]
            np.testing.assert_allclose(got_lo, lo, rtol=1e-11, atol=1e-12)
            got_ap = [out[i, field_index(k, method)] for k in ("apex_x", "apex_z")]
            np.testing.assert_allclose(got_ap, ap, rtol=1e-11, atol=1e-12)
        checked += 1
    assert checked > 200


@pytest.mark.parametrize("method", METHODS)
def test_rollout_is_the_chained_batch_map(embedded, rng, method):
    # N strides in one compiled call equal N calls of the batch map, bit for bit: the next
    # apex of the method, NaN after a failed stride, the bias on (z, xdot), the held pitch
    n, N = 400, 3
    phys = embedded.physical()
    X = np.column_stack([rng.uniform(1.1, 2.0, n), rng.uniform(1, 7, n),
                         np.deg2rad(rng.uniform(-5, 5, n)), np.deg2rad(rng.uniform(-20, 20, n))])
    U = np.empty((n, 3 * N))  # (alpha, kv, kv_d) of each stride
    U[:, 0::3] = np.deg2rad(rng.uniform(105, 120, (n, N)))
    U[:, 1::3], U[:, 2::3] = rng.uniform(12e3, 28e3, (2, n, N))
    bias = rng.normal(0.0, 0.05, (n, 2))
    held = (0.01, 0.0)
    cols = [field_index(f"apex_{q}", method) for q in ("z", "xd", "theta", "thetadot")]
    for b, h in ((None, None), (bias, held)):
        Y = approximate_rollout(X, U, method, phys, bias=b, held=h)
        x = X.copy()
        for j in range(N):
            out, status = approximate_batch(x, U[:, 3 * j], U[:, 3 * j + 1], phys,
                                            kv_d=U[:, 3 * j + 2])
            want = out[:, cols]
            want[APPROX_STATUS.index("ok") != status] = np.nan
            if b is not None:
                want[:, :2] += b
                want[:, 2:] = h
            np.testing.assert_array_equal(Y[:, j], want)
            x = want
        failed = np.isnan(Y[:, :, 0]).any(axis=1)
        assert n // 20 < failed.sum() < n - n // 20  # rollouts that fail and that do not


def test_corrections_change_only_the_angular_motion(embedded):
    alpha = np.deg2rad(118.0)  # an asymmetric stride
    _, res = approximate([1.5, 3.0, 0.0, 0.0], alpha, 15000.0, embedded.physical())
    lo_rv = {m: res[m]["lo_rv"] for m in METHODS}
    assert lo_rv["none"] == lo_rv["saranli"] == lo_rv["arslan"]  # eq. 5.3, shared t_lo
    assert res["none"]["lo_thv"] != res["saranli"]["lo_thv"] != res["arslan"]["lo_thv"]


def test_no_liftoff_and_no_touchdown_statuses(embedded):
    phys = embedded.physical()
    # a soft template, fast, on a steep leg: |rddot_lo / (w0 rdot_td)| > 1 in eq. 5.15
    status, _ = approximate([1.23217978, 5.01279334, 0.0, 0.0], np.deg2rad(99.49173333), 2937.6,
                            phys)
    assert status == "approx_no_liftoff"
    status, _ = approximate([1.0, 3.0, 0.0, 0.0], np.deg2rad(113.0), 20000.0, phys)
    assert status == "no_touchdown"


def test_touchdown_state_is_eq_5_24(embedded, rng):
    # theta_td = theta_a + thetadot_a t_td with t_td from 5.27; the toe on the ground at
    # x_toe = x_td - d_hip sin(theta_td) - r0 cos(alpha); the virtual leg from toe to COM
    n = 200
    apex = np.column_stack([rng.uniform(1.2, 4, n), rng.uniform(0, 8, n),
                            np.deg2rad(rng.uniform(-10, 10, n)), np.deg2rad(rng.uniform(5, 15, n))])
    alpha = np.deg2rad(rng.uniform(100, 125, n))
    out, status = approximate_batch(apex, alpha, 20000.0, embedded.physical())
    ok = status == 0
    z, xd, th, thd = apex[ok].T
    a = alpha[ok]
    col = {k: out[ok, field_index(k)] for k in ("t_descent", "td_theta", "td_x", "td_z",
                                                 "x_toe", "td_rv", "td_thv")}
    t_td = np.sqrt(2 * (z - 0.1 * np.cos(th) - np.sin(a)) / 9.8)
    np.testing.assert_allclose(col["t_descent"], t_td, rtol=1e-14)
    np.testing.assert_allclose(col["td_theta"], th + thd * t_td, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(col["td_x"], xd * t_td, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(col["td_z"], z - 4.9 * t_td**2, rtol=1e-14)
    x_toe = xd * t_td - 0.1 * np.sin(th + thd * t_td) - np.cos(a)
    np.testing.assert_allclose(col["x_toe"], x_toe, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(col["td_rv"], np.hypot(col["td_x"] - x_toe, col["td_z"]),
                               rtol=1e-14)
    np.testing.assert_allclose(col["td_thv"], np.arctan2(-(col["td_x"] - x_toe), col["td_z"]),
                               rtol=1e-13, atol=1e-15)
    # the earlier reading differs only through the pitch that places the toe
    old, _ = approximate_batch(apex[ok], a, 20000.0, embedded.physical(), touchdown_pitch="apex")
    np.testing.assert_allclose(old[:, field_index("x_toe")],
                               xd * t_td - 0.1 * np.sin(th) - np.cos(a), rtol=1e-13, atol=1e-14)


def test_the_two_touchdown_readings_agree_without_pitch_rate(embedded, rng):
    n = 300
    apex = np.column_stack([rng.uniform(1.2, 4, n), rng.uniform(0, 8, n),
                            np.deg2rad(rng.uniform(-10, 10, n)), np.zeros(n)])
    alpha = np.deg2rad(rng.uniform(100, 125, n))
    kv = rng.uniform(8e3, 32e3, n)
    a, sa = approximate_batch(apex, alpha, kv, embedded.physical(), touchdown_pitch="touchdown")
    b, sb = approximate_batch(apex, alpha, kv, embedded.physical(), touchdown_pitch="apex")
    assert (sa == sb).all() and (sa == 0).sum() > 200
    np.testing.assert_array_equal(a, b)


def test_switched_template_matches_the_numerical_radial_motion(embedded):
    # with k_v,c != k_v,d the embedded stance follows the piecewise sinusoid exactly, so the
    # closed-form r_v(t) of the extension equals the integrated one along the whole stance
    from tslip.approximation import virtual_trajectory
    from tslip.stride import stance_samples

    apex, alpha = [1.2301, 4.1611, 0.0, 0.0], np.deg2rad(114.0)
    for kv_c, kv_d in ((20000.0, 26000.0), (24000.0, 15000.0)):
        status, t, Y, f = stance_samples(embedded, apex, alpha, n=60, kv=kv_c, kv_d=kv_d)
        assert status in ("ok", "pull_at_touchdown")
        curves = virtual_trajectory(apex, alpha, kv_c, embedded.physical(), t, kv_d=kv_d)
        np.testing.assert_allclose(np.hypot(Y[:, 0], Y[:, 1]), curves["r_v"], atol=2e-9)
        w_c = np.sqrt(kv_c / 80.0)
        assert f["t_bottom"] == pytest.approx(np.pi / (2 * w_c), rel=1e-9)
        # the liftoff speed scales with w_d / w_c (the energy input)
        _, res = approximate(apex, alpha, kv_c, embedded.physical(), kv_d=kv_d)
        ratio = res["none"]["lo_rvd"] / -res["shared"]["td_rvd"]
        t_lo = res["shared"]["t_stance"]
        w_d = np.sqrt(kv_d / 80.0)
        assert ratio == pytest.approx(w_d / w_c * np.sin(w_d * (t_lo - np.pi / (2 * w_c))),
                                      rel=1e-12)
