"""The geometry module: round trips, Jacobians against finite differences, CPP identities."""

import numpy as np
import pytest

from tslip import geometry as G

D = 0.1


def _random_states(rng, n=200):
    x = rng.uniform(-0.6, 0.6, n)
    z = rng.uniform(0.7, 1.3, n)
    th = rng.uniform(-0.4, 0.4, n)
    xd = rng.uniform(-1, 8, n)
    zd = rng.uniform(-3, 3, n)
    return x, z, th, xd, zd


def test_virtual_round_trip(rng):
    x, z, _, xd, zd = _random_states(rng)
    back = G.virtual_to_cartesian(*G.cartesian_to_virtual(x, z, xd, zd))
    for a, b in zip(back, (x, z, xd, zd)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


def test_virtual_rates_are_time_derivatives(rng):
    # B.10: rdot_v and thetadot_v are the derivatives of B.9 along the motion
    x, z, _, xd, zd = _random_states(rng)
    h = 1e-6
    rv1, _, thv1, _ = G.cartesian_to_virtual(x + h * xd, z + h * zd, xd, zd)
    rv0, _, thv0, _ = G.cartesian_to_virtual(x - h * xd, z - h * zd, xd, zd)
    _, rvd, _, thvd = G.cartesian_to_virtual(x, z, xd, zd)
    np.testing.assert_allclose((rv1 - rv0) / (2 * h), rvd, atol=1e-8)
    np.testing.assert_allclose((thv1 - thv0) / (2 * h), thvd, atol=1e-8)


@pytest.mark.parametrize("fn,grad", [(G.leg_length, G.grad_r), (G.leg_body_angle, G.grad_psi)])
def test_jacobians_against_finite_differences(rng, fn, grad):
    x, z, th, _, _ = _random_states(rng)
    h = 1e-6
    fd = [
        (fn(x + h, z, th, D) - fn(x - h, z, th, D)) / (2 * h),
        (fn(x, z + h, th, D) - fn(x, z - h, th, D)) / (2 * h),
        (fn(x, z, th + h, D) - fn(x, z, th - h, D)) / (2 * h),
    ]
    for a, b in zip(grad(x, z, th, D), fd):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8)


def test_cpp_gain_equals_r_tan_gamma(rng):
    # eq. 3.1 (tau_m = F_r r tan gamma, B.6-B.7) is the torque that zeroes Q_theta (NOTES §2)
    x, z, th, _, _ = _random_states(rng)
    r = G.leg_length(x, z, th, D)
    psi = G.leg_body_angle(x, z, th, D)
    np.testing.assert_allclose(G.cpp_torque_gain(x, z, th, D),
                               G.cpp_torque_gain_gamma(r, psi, D), rtol=1e-12, atol=1e-15)


def test_cpp_torque_zeroes_pitch_moment_and_aims_grf_at_com(rng):
    x, z, th, _, _ = _random_states(rng)
    fr = rng.uniform(100, 3000, x.size)
    rx, rz, rth = G.grad_r(x, z, th, D)
    ax, az, pth = G.grad_psi(x, z, th, D)
    tau = G.cpp_torque_gain(x, z, th, D) * fr
    q_theta = fr * rth + tau * pth  # eq. A.3, theta row
    assert np.max(np.abs(q_theta)) < 1e-12 * np.max(fr)
    qx, qz = fr * rx + tau * ax, fr * rz + tau * az
    cross = (qx * z - qz * x) / (np.hypot(qx, qz) * np.hypot(x, z))  # sin of GRF-to-leg angle
    assert np.max(np.abs(cross)) < 1e-14


def test_hip_and_touchdown_geometry():
    alpha, th, r0 = np.deg2rad(110.0), 0.07, 1.0
    x, z = G.touchdown_com(alpha, th, r0, D)
    assert G.leg_length(x, z, th, D) == pytest.approx(r0, abs=1e-15)
    assert G.leg_angle(x, z, th, D) == pytest.approx(alpha, abs=1e-15)
    xh, zh = G.hip_position(x, z, th, D)
    assert zh == pytest.approx(r0 * np.sin(alpha), abs=1e-15)
    assert G.leg_body_angle(x, z, th, D) == pytest.approx(alpha + th + np.pi / 2, abs=1e-15)


def test_virtual_touchdown_angle_b8():
    # B.8 with our sign of gamma (NOTES §1 conventions): theta_v = alpha + gamma - pi/2
    for alpha in np.deg2rad([100.0, 110.0, 113.0, 125.0]):
        for th in (-0.15, 0.0, 0.1):
            x, z = G.touchdown_com(alpha, th, 1.0, D)
            psi = G.leg_body_angle(x, z, th, D)
            gamma = np.arctan(D * np.sin(psi) / (1.0 - D * np.cos(psi)))
            assert G.virtual_touchdown_angle(alpha, th, 1.0, D) == pytest.approx(
                alpha + gamma - np.pi / 2, abs=1e-13)
