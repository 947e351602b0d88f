"""Geometry of the Trunk-SLIP: hip, leg, virtual leg, Jacobians and coordinate maps.

This is the one place for these formulas; the numerical ground truth and the analytic
approximation both import them. Every function is compiled with numba and accepts scalars or
numpy arrays alike, so the same source serves the compiled integrator and vectorized code.

Conventions (NOTES §1): x forward, z up, the toe at the origin during stance; body pitch
theta > 0 leans forward; the leg angle alpha is the angle of toe -> hip from +x,
counter-clockwise; the virtual leg runs toe -> COM with theta_v = atan2(-x, z).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import _cache

_cache.refresh()  # before any tslip kernel is loaded from numba's cache

#: Floating-point relaxations for the compiled kernels: FMA contraction and reciprocals only,
#: so NaN and infinity keep their IEEE meaning (the kernels use NaN for "not reached").
FASTMATH = {"contract", "arcp"}
#: Division by zero gives inf or NaN as in numpy, never a ZeroDivisionError inside a kernel:
#: a point that fails numerically ends with a status, and no division is checked at run time.
JIT_OPTIONS = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}

jit = njit(**JIT_OPTIONS)
#: Kernels whose own arithmetic must equal numpy's bit for bit (the controllers' residuals,
#: which replace numpy code): no FMA contraction and no reciprocals. The kernels they call
#: keep their own flags.
exact_jit = njit(**{**JIT_OPTIONS, "fastmath": False})
#: Small formulas called from the compiled kernels are inlined into them (numba IR inlining):
#: the stance right-hand side runs ~2.5x faster than with separate calls.
inline = njit(**JIT_OPTIONS, inline="always")


@jit
def hip_position(x, z, theta, d_hip):
    """Hip position from the COM position and pitch (eq. A.6)."""
    return x - d_hip * np.sin(theta), z - d_hip * np.cos(theta)


@jit
def leg_length(x, z, theta, d_hip):
    """Physical leg length r = |hip - toe| (eq. A.5)."""
    return leg_jacobians(x, z, theta, d_hip)[0]


@jit
def leg_angle(x, z, theta, d_hip):
    """Leg angle alpha = atan2(z_hip, x_hip) (eq. A.6)."""
    xh = x - d_hip * np.sin(theta)
    zh = z - d_hip * np.cos(theta)
    return np.arctan2(zh, xh)


@jit
def leg_body_angle(x, z, theta, d_hip):
    """Leg-body angle psi = alpha + theta + pi/2 (eq. A.5)."""
    xh = x - d_hip * np.sin(theta)
    zh = z - d_hip * np.cos(theta)
    return np.arctan2(zh, xh) + theta + 0.5 * np.pi


@inline
def leg_jacobians(x, z, theta, d_hip):
    """r, D_q r and D_q psi together, sharing one sin/cos (eqs. A.5-A.7).

    Returns (r, r_x, r_z, r_theta, psi_x, psi_z, psi_theta); (psi_x, psi_z) = D_(x,z) alpha.
    """
    return leg_jacobians_sc(x, z, np.sin(theta), np.cos(theta), d_hip)


@inline
def leg_jacobians_sc(x, z, s, c, d_hip):
    """``leg_jacobians`` from s = sin(theta) and c = cos(theta)."""
    xh, zh, rr, q, P = leg_scaled(x, z, s, c, d_hip)
    ir2 = 1.0 / rr
    ir = np.sqrt(ir2)
    return np.sqrt(rr), xh * ir, zh * ir, q * ir, -zh * ir2, xh * ir2, P * ir2


@inline
def leg_scaled(x, z, s, c, d_hip):
    """The leg terms of eqs. A.5-A.7 scaled by powers of r so that none divides, from
    s = sin(theta) and c = cos(theta): (x_h, z_h, r^2, r r_theta, r^2 psi_theta), the hip
    (x_h, z_h) relative to the toe (eq. A.6). With them D_(x,z) r = (x_h, z_h) / r and
    r^2 D_(x,z) alpha = (-z_h, x_h)."""
    xh = x - d_hip * s
    zh = z - d_hip * c
    rr = xh * xh + zh * zh
    return xh, zh, rr, d_hip * (z * s - x * c), rr + d_hip * (xh * s + zh * c)


@inline
def rotated_sin_cos(s0, c0, d):
    """sin and cos of theta_0 + d from s0 = sin(theta_0), c0 = cos(theta_0), by the Taylor
    series of d to d^7 (sin) and d^6 (cos): truncation below 1e-18 for |d| <= 0.02."""
    d2 = d * d
    sd = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0))))
    cd = 1.0 - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@jit
def grad_r(x, z, theta, d_hip):
    """Jacobian D_q r over q = (x, z, theta) (eq. A.7)."""
    _, rx, rz, rth, _, _, _ = leg_jacobians(x, z, theta, d_hip)
    return rx, rz, rth


@jit
def grad_psi(x, z, theta, d_hip):
    """Jacobian D_q psi over q = (x, z, theta) (eq. A.7).

    The first two entries are also D_(x,z) alpha, since psi - alpha depends on theta only.
    """
    _, _, _, _, px, pz, pth = leg_jacobians(x, z, theta, d_hip)
    return px, pz, pth


@jit
def cpp_torque_gain(x, z, theta, d_hip):
    """Gain c of the CPP hip torque tau_m = c F_r (eq. 3.1, NOTES §2).

    c = -(dr/dtheta) / (dpsi/dtheta), the torque that makes Q_theta vanish, so that the
    ground reaction force passes through the COM.
    """
    _, _, _, rth, _, _, pth = leg_jacobians(x, z, theta, d_hip)
    return -rth / pth


@jit
def cpp_torque_gain_gamma(r, psi, d_hip):
    """The same gain written as r tan(gamma) with gamma from eq. B.6 (eq. B.7)."""
    return r * d_hip * np.sin(psi) / (r - d_hip * np.cos(psi))


@jit
def cartesian_to_virtual(x, z, xd, zd):
    """T_c->v: COM state relative to the toe -> (r_v, rdot_v, theta_v, thetadot_v) (B.9-B.11)."""
    r2 = x * x + z * z
    rv = np.sqrt(r2)
    return rv, (x * xd + z * zd) / rv, np.arctan2(-x, z), (x * zd - z * xd) / r2


@jit
def virtual_to_cartesian(rv, rvd, thv, thvd):
    """T_v->c: (r_v, rdot_v, theta_v, thetadot_v) -> (x, z, xdot, zdot) from the toe (B.12)."""
    s = np.sin(thv)
    c = np.cos(thv)
    return -rv * s, rv * c, -rvd * s - rv * thvd * c, rvd * c - rv * thvd * s


@jit
def touchdown_com(alpha, theta, r0, d_hip):
    """COM position relative to the toe when the leg of length r0 touches down at alpha."""
    return r0 * np.cos(alpha) + d_hip * np.sin(theta), r0 * np.sin(alpha) + d_hip * np.cos(theta)


@jit
def virtual_touchdown_angle(alpha, theta, r0, d_hip):
    """Virtual leg angle theta_v at touchdown as a function of alpha and theta (B.3, B.9)."""
    x = r0 * np.cos(alpha) + d_hip * np.sin(theta)
    z = r0 * np.sin(alpha) + d_hip * np.cos(theta)
    return np.arctan2(-x, z)


@inline
def natural_frequency(kv, m):
    """omega_0 = sqrt(k_v / m) of the embedded spring-mass template (eq. 4.4)."""
    return np.sqrt(kv / m)


@inline
def decompression_stiffness(kv, kv_d):
    """k_v,d of a stride: the stiffness after the bottom event, where NaN (or a non-positive
    value) means the thesis' single stiffness k_v."""
    return kv_d if kv_d > 0.0 else kv


@inline
def ascent(x, z, xd, zd, theta, thetadot, g):
    """Ballistic ascent from liftoff to the next apex (eq. 5.29, t_a+1 - t_lo = zdot_lo / g).

    Returns (t_up, x_a, z_a, xdot_a, theta_a, thetadot_a).
    """
    t_up = zd / g
    return t_up, x + xd * t_up, z + 0.5 * zd * zd / g, xd, theta + thetadot * t_up, thetadot


@jit
def hip_height_in_flight(z, zd, theta, thetadot, t, g, d_hip):
    """z_hip(t) on a ballistic flight from (z, zdot, theta, thetadot) (eqs. 5.24, 5.26)."""
    return z + zd * t - 0.5 * g * t * t - d_hip * np.cos(theta + thetadot * t)
