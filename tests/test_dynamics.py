"""Stance identities (CPP, radial embedding), a second formulation, and the flight phase."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from tslip import Tolerances, apex_map, controls_for
from tslip import dynamics as dyn
from tslip.geometry import cartesian_to_virtual, hip_height_in_flight, virtual_to_cartesian
from tslip.stride import stance_samples

X_EMB = [1.2301, 4.1611, 0.0, 0.0]
ALPHA_EMB = np.deg2rad(113.0)


def _stance_samples(model, apex, alpha, n=25, **ctrl):
    """States along an integrated stance (touchdown .. liftoff, the compiled DOP853 at rtol
    1e-11 from the map's touchdown state) with their parameters."""
    status, ts, ys, f = stance_samples(model, apex, alpha, n=n, **ctrl)
    assert status == "ok"
    p = dyn.param_vector(model.physical(), controls_for(model, alpha, **ctrl), r0v=f["td_rv"])
    return ts, ys, p, f


def _accel(y, p):
    K = np.empty((1, 6))
    dyn.stance_rhs(0.0, y, p, K, 0)
    return K[0]


@pytest.mark.parametrize("model_name,apex,alpha_deg,ctrl", [
    ("embedded", [1.25, 4.0, 0.08, 0.2], 113.0, {"kp": 300.0, "kd": 30.0}),
    ("embedded", [1.25, 4.0, 0.08, 0.2], 113.0, {"kv": 20000.0, "kv_d": 26000.0}),  # switch
    ("cpp", [1.2, 3.7, 0.05, 0.1], 109.8, {}),
])
def test_stance_samples_agree_with_solve_ivp(embedded, cpp, model_name, apex, alpha_deg, ctrl):
    # the sampled stance (its own steps and dense output, in two legs around the bottom where
    # k_v switches) against scipy's DOP853 at rtol 1e-12 on the same equations and legs
    model = embedded if model_name == "embedded" else cpp
    alpha = np.deg2rad(alpha_deg)
    ts, ys, p, f = _stance_samples(model, apex, alpha, n=120, **ctrl)
    y = np.array([f["td_x"] - f["x_toe"], f["td_z"], f["td_theta"], f["td_xd"], f["td_zd"],
                  f["td_thetadot"]])
    kv_d = ctrl.get("kv_d", p[dyn.P_KV])
    t_b = f["t_bottom"] if kv_d != p[dyn.P_KV] else ts[-1]
    ref = np.empty_like(ys)
    for t0, t1, kv in ((0.0, t_b, p[dyn.P_KV]), (t_b, ts[-1], kv_d)):
        if t1 <= t0:
            continue
        pk = p.copy()
        pk[dyn.P_KV] = kv
        sol = solve_ivp(lambda t, u, pk=pk: _accel(u, pk), (t0, t1), y, method="DOP853",
                        rtol=1e-12, atol=1e-14, dense_output=True)
        at = (ts >= t0) & (ts <= t1)
        ref[at] = sol.sol(ts[at]).T
        y = sol.y[:, -1]
    assert np.abs(ys - ref).max() < 1e-9
    # and it ends at the map's liftoff state
    assert abs(ys[-1, 1] - f["lo_z"]) < 1e-9 and abs(ys[-1, 4] - f["lo_zd"]) < 1e-8


@pytest.mark.parametrize("kp,kd", [(0.0, 0.0), (800.0, 60.0)])
def test_embedded_radial_identity_along_stance(embedded, kp, kd):
    # eq. 4.2 / NOTES §2: rddot_v = (k_v / m)(r0v - r_v), with or without the PD torque
    ts, ys, p, f = _stance_samples(embedded, [1.25, 4.0, 0.08, 0.2], ALPHA_EMB, kp=kp, kd=kd)
    w2 = p[dyn.P_KV] / p[dyn.P_M]
    worst = 0.0
    for y in ys:
        a = _accel(y, p)
        x, z, xd, zd, xdd, zdd = y[0], y[1], y[3], y[4], a[3], a[4]
        rv = np.hypot(x, z)
        rvd = (x * xd + z * zd) / rv
        rvdd = (xd * xd + zd * zd + x * xdd + z * zdd - rvd * rvd) / rv
        worst = max(worst, abs(rvdd - w2 * (p[dyn.P_R0V] - rv)))
    assert worst < 1e-9
    # hence r_v(t) is exactly the sinusoid of eq. 5.3
    rv_td, rvd_td = f["td_rv"], f["td_rvd"]
    w0 = np.sqrt(w2)
    rv_t = np.hypot(ys[:, 0], ys[:, 1])
    np.testing.assert_allclose(rv_t, rv_td + rvd_td / w0 * np.sin(w0 * ts), atol=1e-10)
    assert f["t_bottom"] == pytest.approx(np.pi / (2 * w0), rel=1e-9)  # eq. 5.9, exact here


def test_cpp_identities_along_stance(cpp):
    # Q_theta = 0 (pitch rate conserved) and the GRF points along toe -> COM
    ts, ys, p, _ = _stance_samples(cpp, [1.2, 3.7, 0.05, 0.1], np.deg2rad(109.8))
    for y in ys[1:-1]:  # the GRF vanishes at liftoff: no direction to test there
        fr, qx, qz, qth = dyn.stance_forces(y, p)
        assert abs(qth) < 1e-12 * abs(fr)
        assert abs(qx * y[1] - qz * y[0]) / (np.hypot(qx, qz) * np.hypot(y[0], y[1])) < 1e-14
    np.testing.assert_allclose(ys[:, 5], 0.1, atol=1e-13)


def test_second_formulation_in_virtual_polar_coordinates(embedded):
    # The embedded stance integrated as rddot_v = w0^2 (r0v - r_v),
    # thetaddot_v = (g sin theta_v - 2 rdot_v thetadot_v) / r_v agrees with the cartesian model.
    status, f = apex_map(embedded, [1.3, 3.5, 0.05, 0.0], np.deg2rad(114.0),
                         tol=Tolerances(rtol=1e-12, atol=1e-14))
    assert status == "ok"
    w2, g, r0v = embedded.kv / embedded.m, embedded.g, f["td_rv"]

    def polar(t, u):
        rv, rvd, thv, thvd = u
        return [rvd, w2 * (r0v - rv), thvd, (g * np.sin(thv) - 2 * rvd * thvd) / rv]

    u0 = [f["td_rv"], f["td_rvd"], f["td_thv"], f["td_thvd"]]
    sol = solve_ivp(polar, (0, f["t_stance"]), u0, method="DOP853", rtol=1e-13, atol=1e-15)
    x, z, xd, zd = virtual_to_cartesian(*sol.y[:, -1])
    num = np.array([f["lo_x"] - f["x_toe"], f["lo_z"], f["lo_xd"], f["lo_zd"]])
    assert np.max(np.abs(np.array([x, z, xd, zd]) - num)) < 1e-9


@pytest.mark.parametrize("thetadot", [0.0, 0.26, -1.7, 12.0])
def test_touchdown_time_is_the_root_of_5_26(thetadot):
    z, theta, alpha, g, r0, d = 1.4, 0.1, np.deg2rad(110.0), 9.8, 1.0, 0.1
    t = dyn.touchdown_time(z, 0.0, theta, thetadot, alpha, g, r0, d)
    gap = lambda s: hip_height_in_flight(z, 0.0, theta, thetadot, s, g, d) - r0 * np.sin(alpha)  # noqa: E731
    assert abs(gap(t)) < 1e-12
    grid = np.linspace(0, t, 2000)[:-1]
    assert np.all(gap(grid) > 0)  # it is the first root
    assert t == pytest.approx(brentq(gap, 0, t + 0.01 if gap(t + 0.01) < 0 else t, xtol=1e-15),
                              abs=1e-12)


def test_flight_energy_and_ballistic_closed_form(embedded):
    status, f = apex_map(embedded, [1.5, 3.0, 0.05, 0.1], np.deg2rad(112.0))
    assert status == "ok"
    m, g = embedded.m, embedded.g
    e_apex = m * g * 1.5 + 0.5 * m * 3.0**2
    e_td = m * g * f["td_z"] + 0.5 * m * (f["td_xd"] ** 2 + f["td_zd"] ** 2)
    assert e_td == pytest.approx(e_apex, rel=1e-14)
    t = f["t_descent"]
    assert f["td_z"] == pytest.approx(1.5 - 0.5 * g * t * t, abs=1e-14)
    assert f["td_x"] == pytest.approx(3.0 * t, abs=1e-14)
    assert f["td_theta"] == pytest.approx(0.05 + 0.1 * t, abs=1e-15)
    e_lo = m * g * f["lo_z"] + 0.5 * m * (f["lo_xd"] ** 2 + f["lo_zd"] ** 2)
    e_next = m * g * f["apex_z"] + 0.5 * m * f["apex_xd"] ** 2
    assert e_next == pytest.approx(e_lo, rel=1e-14)
    assert f["t_ascent"] == pytest.approx(f["lo_zd"] / g, rel=1e-15)


def test_virtual_touchdown_state_matches_transform(embedded):
    status, f = apex_map(embedded, X_EMB, ALPHA_EMB)
    rv, rvd, thv, thvd = cartesian_to_virtual(f["td_x"] - f["x_toe"], f["td_z"], f["td_xd"],
                                              f["td_zd"])
    assert (rv, rvd, thv, thvd) == pytest.approx((f["td_rv"], f["td_rvd"], f["td_thv"],
                                                  f["td_thvd"]), abs=1e-15)


@given(theta0=st.floats(-0.3, 0.3), d=st.floats(-0.06, 0.06), code=st.sampled_from([0, 1]))
@settings(max_examples=300, deadline=None, derandomize=True)
def test_step_pitch_series_equals_sin_cos(embedded, cpp, theta0, d, code):
    # In a stance (dyn.PITCH_STEP) the kernels take sin and cos of theta at a step's start
    # theta_0 and rotate them by the series of d = theta - theta_0 (|d| <= SERIES_MAX, beyond:
    # sin and cos), with the PD torque on or off. The accelerations agree with those from
    # sin and cos of theta itself to round-off (a wrong series term shows at ~1e-12).
    model = cpp if code == 0 else embedded
    ctrl = controls_for(model, ALPHA_EMB)
    y = np.array([-0.35, 0.92, theta0 + d, 4.0, -0.6, 0.3])
    free = dyn.param_vector(model.physical(), ctrl, r0v=1.0)
    linear = free.copy()
    linear[dyn.P_PITCH] = dyn.PITCH_STEP
    linear[[dyn.P_SIN_TH, dyn.P_COS_TH, dyn.P_TH0]] = np.sin(theta0), np.cos(theta0), theta0
    a, b = _accel(y, free), _accel(y, linear)
    np.testing.assert_allclose(b, a, rtol=4e-15, atol=4e-15 * np.max(np.abs(a)))
    if abs(y[2] - theta0) > dyn.SERIES_MAX:  # as the kernel compares it
        np.testing.assert_array_equal(b, a)


@given(x=st.floats(-0.6, 0.6), z=st.floats(0.6, 1.1), theta=st.floats(-0.5, 0.5),
       xd=st.floats(-6.0, 6.0), zd=st.floats(-3.0, 3.0), thetadot=st.floats(-3.0, 3.0),
       r0v=st.floats(0.8, 1.2), pd=st.booleans(), code=st.sampled_from([0, 1]))
@settings(max_examples=400, deadline=None, derandomize=True)
def test_generalized_force_is_the_leg_force_and_the_hip_torque(embedded, cpp, x, z, theta, xd,
                                                               zd, thetadot, r0v, pd, code):
    # eq. A.3 written out from the leg geometry of eqs. A.5-A.7 (here, independently of the
    # kernels' scaled terms): Q = F_r D_q r + tau D_q psi with the hip torque
    # tau = c F_r + tau_pd, the CPP gain c = -r_theta / psi_theta (eq. 3.1) and the PD torque of
    # eq. 3.2; for the cpp model also F_r = -k (r - r0) - b rdot (eq. 2.3). The kernels'
    # accelerations M qddot = Q - (0, m g, 0) must agree to round-off.
    model = cpp if code == 0 else embedded
    gains = {"kp": 800.0, "kd": 60.0, "theta_ref": 0.05} if pd else {"kp": 0.0, "kd": 0.0}
    damping = 40.0 if code == 0 else 0.0  # the cpp's leg damping brings rdot into F_r
    p = dyn.param_vector(model.physical(), controls_for(model, ALPHA_EMB, damping=damping,
                                                        **gains), r0v=r0v)
    y = np.array([x, z, theta, xd, zd, thetadot])
    fr, qx, qz, qth = dyn.stance_forces(y, p)
    d = model.d_hip
    xh, zh = x - d * np.sin(theta), z - d * np.cos(theta)
    r = np.hypot(xh, zh)
    r_th = d * (z * np.sin(theta) - x * np.cos(theta)) / r
    psi_x, psi_z = -zh / r**2, xh / r**2
    psi_th = 1.0 + d * (xh * np.sin(theta) + zh * np.cos(theta)) / r**2
    tau = -r_th / psi_th * fr + gains["kp"] * (gains.get("theta_ref", 0.0) - theta) \
        - gains["kd"] * thetadot
    expected = np.array([fr * xh / r + tau * psi_x, fr * zh / r + tau * psi_z,
                         fr * r_th + tau * psi_th])
    got = np.array([qx, qz, qth])
    scale = abs(fr) + abs(tau) + 1.0
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-11 * scale)
    rdot = (xh * (xd - d * np.cos(theta) * thetadot)
            + zh * (zd + d * np.sin(theta) * thetadot)) / r
    if code == 0:
        assert fr == pytest.approx(-model.k * (r - model.r0) - damping * rdot,
                                   rel=1e-12, abs=1e-9)
    # the leg length and rate the events read off the step's last stage
    K = np.empty((13, 6 + dyn.N_AUX))
    dyn.stance_rhs_events(0.0, y, p, K, 12)
    assert K[12, dyn.AUX_R] == pytest.approx(r, rel=1e-14)
    assert K[12, dyn.AUX_RDOT] == pytest.approx(rdot, rel=1e-12, abs=1e-12)


def test_stance_samples_read_kv_d_as_the_map_does(embedded):
    # a non-positive or NaN k_v,d is the single stiffness, in the map and in the samples
    apex, alpha = [1.25, 4.0, 0.08, 0.2], np.deg2rad(113.0)
    _, ys, _, f = _stance_samples(embedded, apex, alpha, n=40, kv=20000.0)
    for kv_d in (0.0, -1.0, float("nan")):
        _, ys_d, _, f_d = _stance_samples(embedded, apex, alpha, n=40, kv=20000.0, kv_d=kv_d)
        assert f_d["lo_z"] == f["lo_z"]
        np.testing.assert_array_equal(ys_d, ys)
        assert abs(ys_d[-1, 1] - f["lo_z"]) < 1e-9


@pytest.mark.parametrize("span", [1e-9, 1e-14, 1e-16])
def test_stance_states_over_a_tiny_span(embedded, span):
    # a leg of a few femtoseconds (a bottom event next to touchdown) still ends where it should
    from tslip.stride import _stance_states

    _, _, p, f = _stance_samples(embedded, [1.25, 4.0, 0.08, 0.2], np.deg2rad(113.0), n=3)
    y = np.array([f["td_x"] - f["x_toe"], f["td_z"], f["td_theta"], f["td_xd"], f["td_zd"],
                  f["td_thetadot"]])
    dyn.start_pitch(p, y[2], y[5])
    out = np.full((2, 6), np.nan)
    assert _stance_states(y, p, 0.0, np.array([0.0, span]), 1e-11, 1e-13, out)
    np.testing.assert_allclose(out[1], y + span * _accel(y, p), rtol=0, atol=1e-12)
