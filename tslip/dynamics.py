"""Stance and flight dynamics of the TSLIP with the CPP + PD hip torque (chapters 2-4).

Stance state y = (x, z, theta, xdot, zdot, thetadot), toe at the origin. The kernels take a
float parameter vector laid out by the ``P_*`` indices below, so one compiled right-hand side
serves both stance models:

* ``cpp``: F_r = -k (r - r0) - d rdot (eq. 2.3), tau = tau_m + tau_pd (eqs. 3.1, 3.2);
* ``embedded``: the same torque, with F_r chosen so that the virtual leg obeys
  rddot_v = (k_v / m) (r0v - r_v) exactly (eqs. 4.2-4.7, NOTES §2): F_embedding = F_r + k (r - r0)
  + d rdot is reported, not needed.

The generalized force is Q = F_r D_q r + tau D_q psi (eq. A.3) and M qddot = Q - (0, m g, 0)
(eq. 2.2).
"""

from __future__ import annotations

import numpy as np

from .geometry import (
    decompression_stiffness,
    hip_height_in_flight,
    hip_position,
    inline,
    jit,
    leg_scaled,
    rotated_sin_cos,
)

#: Columns of a controls row, the inputs of one stride, shared by every kernel and caller.
#: ``kv`` is the template stiffness k_v (eq. 4.4); ``kv_d`` is the stiffness after the bottom
#: event (decompression), NaN or equal to ``kv`` for the thesis' single stiffness.
CONTROLS = ("model", "alpha", "kv", "kv_d", "damping", "kp", "kd", "theta_ref")
C_MODEL, C_ALPHA, C_KV, C_KV_D, C_DAMPING, C_KP, C_KD, C_THETA_REF = range(len(CONTROLS))
N_CONTROLS = len(CONTROLS)
MODEL_CPP = 0
MODEL_EMBEDDED = 1

# Parameter vector layout shared by the compiled kernels: (m, J, g, d_hip, r0, k), then the
# stance controls, then r0v (set at touchdown).
P_M, P_J, P_G, P_D, P_R0, P_K = range(6)
P_DAMP, P_KP, P_KD, P_THREF, P_KV, P_KV_D, P_R0V, P_MODEL = range(6, 14)
#: How the stance's right-hand side (``stance_terms``) takes sin and cos of the pitch, set
#: at touchdown (``start_pitch``): P_PITCH is PITCH_FREE (sin and cos at every stage: a
#: parameter vector outside a stance, ``param_vector``), PITCH_FIXED (no PD torque and
#: thetadot = 0: thetaddot is exactly 0, so every stage's theta is theta_td bit for bit; sin and
#: cos of theta_td) or PITCH_STEP (every other stance: sin and cos at the step's start theta_0,
#: P_TH0, rotated by the stage's theta - theta_0, ``step_pitch``).
P_PITCH, P_SIN_TH, P_COS_TH, P_TH0 = range(14, 18)
N_PARAMS = 18
PITCH_FREE, PITCH_FIXED, PITCH_STEP = 0.0, 1.0, 2.0
#: |theta - theta_0| up to which PITCH_STEP rotates by series (``rotated_sin_cos``, whose
#: truncation is below 1e-18 here; a step moves theta by about h thetadot, 0.01 rad at
#: 15 deg/s); beyond, sin and cos.
SERIES_MAX = 0.02


@inline
def load_params(p, phys, ctrl):
    """Fill the kernels' parameter vector from (m, J, g, d_hip, r0, k) and a controls row."""
    for i in range(6):
        p[i] = phys[i]
    p[P_MODEL] = ctrl[C_MODEL]
    p[P_KV] = ctrl[C_KV]
    kv_d = ctrl[C_KV_D]
    p[P_KV_D] = decompression_stiffness(ctrl[C_KV], kv_d)  # NaN: no stiffness switch
    p[P_DAMP] = ctrl[C_DAMPING]
    p[P_KP] = ctrl[C_KP]
    p[P_KD] = ctrl[C_KD]
    p[P_THREF] = ctrl[C_THETA_REF]
    p[P_R0V] = 0.0
    p[P_PITCH] = PITCH_FREE


@inline
def start_pitch(p, theta, thetadot):
    """P_PITCH of the stance from touchdown pitch ``theta``, ``thetadot``: without the PD
    torque of eq. 3.2 and with thetadot = 0, thetaddot = 0 (eq. 2.2 with Q_theta = tau_pd
    dpsi/dtheta = 0) and the pitch stays theta; otherwise it moves, from step to step.

    Rotating the step's sin and cos by series costs a few multiply-adds where sin and cos at
    every stage cost about a quarter of a stride with the PD torque on
    (``experiments/bench_stride.py``)."""
    p[P_PITCH] = PITCH_FIXED if p[P_KP] == 0.0 and p[P_KD] == 0.0 and thetadot == 0.0 \
        else PITCH_STEP
    _keep_pitch(p, theta)


@inline
def step_pitch(p, theta):
    """PITCH_STEP: the pitch ``theta`` at the start of a step, with its sin and cos."""
    if p[P_PITCH] == PITCH_STEP:
        _keep_pitch(p, theta)


@inline
def _keep_pitch(p, theta):
    p[P_SIN_TH] = np.sin(theta)
    p[P_COS_TH] = np.cos(theta)
    p[P_TH0] = theta


def param_vector(phys, ctrl, r0v=0.0):
    """The kernels' parameter vector from (m, J, g, d_hip, r0, k) and a controls row."""
    p = np.zeros(N_PARAMS)
    load_params(p, np.asarray(phys, dtype=np.float64), np.asarray(ctrl, dtype=np.float64))
    p[P_R0V] = r0v
    return p


@inline
def stance_terms(x, z, th, xd, zd, thd, p):
    """Accelerations of the stance EOM (eq. 2.2) at one state, and the leg terms the events use.

    Returns (xddot, zddot, thetaddot, F_r, r, rdot). ``p`` is the parameter vector (an
    array, or a tuple in the kernels, so that the loop-invariant terms stay in registers).

    The leg geometry of eqs. A.5-A.7 enters scaled by powers of r so that no term divides by r
    or r^2: with the hip (x_h, z_h) = (x - d sin theta, z - d cos theta) (eq. A.6),
    P = r^2 psi_theta, q = r r_theta, and H = r^3 G for G = psi_theta D_(x,z) r - r_theta
    D_(x,z) alpha, psi_theta times the COM force per unit F_r (eq. A.3 with the CPP torque gain
    c = -r_theta / psi_theta of eq. 3.1 / B.6 folded in: the COM force is (F_r / psi_theta) G).
    Each model's accelerations then share one division (besides 1 / m and 1 / J, the same at
    every stage, and rdot's 1 / r, which only the step's last stage keeps), the divider being
    what a stage waits for: about 1.2x faster strides than with r, 1 / r and 1 / r^2 each
    divided out. The formulas hold for r > d_hip (then P > 0); nearer the toe the leg is
    singular for any formulation.
    """
    mode = p[P_PITCH]
    if mode == PITCH_FIXED:  # theta == theta_td
        s, c = p[P_SIN_TH], p[P_COS_TH]
    elif mode == PITCH_STEP and abs(th - p[P_TH0]) <= SERIES_MAX:
        s, c = rotated_sin_cos(p[P_SIN_TH], p[P_COS_TH], th - p[P_TH0])
    else:
        s, c = np.sin(th), np.cos(th)
    return leg_terms(x, z, th, xd, zd, thd, s, c, p[P_MODEL] == MODEL_CPP, p, 0, 1)


@inline
def leg_terms(x, z, th, xd, zd, thd, s, c, cpp, p, at, stride):
    """``stance_terms`` from s = sin(theta) and c = cos(theta), ``cpp`` for the cpp model (else
    embedded), with parameter P_i at ``p[at + P_i * stride]``: no branch but the model's, so
    that the lanes of ``tslip.lanes`` (stride: the lane count) run it side by side in vector
    registers, with ``cpp`` the same for all. Each parameter is read where it is used."""
    d_hip = p[at + P_D * stride]
    xh, zh, rr, q, P = leg_scaled(x, z, s, c, d_hip)  # eqs. A.5-A.7: P = r^2 psi_theta
    Hx = P * xh + q * zh             # r^3 G
    Hz = P * zh - q * xh
    kp, kd, theta_ref = p[at + P_KP * stride], p[at + P_KD * stride], p[at + P_THREF * stride]
    tau_pd = kp * (theta_ref - th) - kd * thd  # eq. 3.2
    r = np.sqrt(rr)
    r_rdot = xh * xd + zh * zd + q * thd  # r (D r . qdot)
    if cpp:
        inv = 1.0 / (P * r * rr)
        rdot = r_rdot * (P * rr) * inv
        k, r0, damping = p[at + P_K * stride], p[at + P_R0 * stride], p[at + P_DAMP * stride]
        fr = -k * (r - r0) - damping * rdot  # eq. 2.3
        # m xddot = (F_r / psi_theta) G_x + tau_pd alpha_x, each over P r r^2
        num_x = fr * Hx * rr - tau_pd * zh * P * r
        num_z = fr * Hz * rr + tau_pd * xh * P * r
        num_th = tau_pd * P * P * r
    else:
        # Radial embedding (NOTES §2): the radial COM force F_v that makes
        # m (rddot_v - r_v thetadot_v^2) = F_v - m g cos(theta_v) with rddot_v = w0^2 (r0v - r_v),
        # from F_v = F_r (G . e_r) / psi_theta + tau_pd (D alpha . e_r); here times r_v^3
        rv2 = x * x + z * z
        rv = np.sqrt(rv2)
        ang = x * zd - z * xd  # r_v^2 thetadot_v
        m, g, kv, r0v = p[at + P_M * stride], p[at + P_G * stride], p[at + P_KV * stride], \
            p[at + P_R0V * stride]
        fv3 = kv * (r0v - rv) * rv * rv2 - m * ang * ang + m * g * z * rv2  # F_v r_v^3
        num_f = fv3 * rr - tau_pd * (xh * z - zh * x) * rv2
        den_f = (Hx * x + Hz * z) * rv2  # F_r / (psi_theta r) = num_f / den_f
        inv = 1.0 / (den_f * rr)
        rdot = r_rdot / r
        fr = num_f * P * r * inv
        num_x = num_f * Hx - tau_pd * zh * den_f
        num_z = num_f * Hz + tau_pd * xh * den_f
        num_th = tau_pd * P * den_f
    # Q = F_r D_q r + tau D_q psi (eq. A.3); M qddot = Q - (0, m g, 0) (eq. 2.2)
    inv_m = 1.0 / p[at + P_M * stride]
    xdd = num_x * inv * inv_m
    zdd = num_z * inv * inv_m - p[at + P_G * stride]
    thdd = num_th * inv / p[at + P_J * stride]
    return xdd, zdd, thdd, fr, r, rdot


@inline
def _store_rhs(y, xdd, zdd, thdd, out, row):
    """dy/dt = (xdot, zdot, thetadot, xddot, zddot, thetaddot) into ``out[row, :6]``."""
    out[row, 0] = y[3]
    out[row, 1] = y[4]
    out[row, 2] = y[5]
    out[row, 3] = xdd
    out[row, 4] = zdd
    out[row, 5] = thdd


@inline
def stance_accelerations(y, p, out, row):
    """qddot of the stance EOM (eq. 2.2) into ``out[row, 3:]``, ydot into ``out[row]``;
    returns the leg force F_r.

    One function for both the integrator and ``stance_forces``, compiled inline into its
    callers (a separate call with array arguments costs more than the arithmetic).
    """
    xdd, zdd, thdd, fr, _, _ = stance_terms(y[0], y[1], y[2], y[3], y[4], y[5], p)
    _store_rhs(y, xdd, zdd, thdd, out, row)
    return fr


@inline
def stance_rhs(t, y, p, out, row):
    """Right-hand side of the stance EOM (eq. 2.2), written into ``out[row]``."""
    stance_accelerations(y, p, out, row)


#: Columns after the six of ydot that ``stance_rhs_events`` writes at the last stage.
AUX_R, AUX_RDOT, AUX_ZHIP = 6, 7, 8
N_AUX = 3


@inline
def stance_rhs_events(t, y, p, out, row):
    """``stance_rhs``; at the step's last stage (row 12, the state y_new of DOP853) also the leg
    length, its rate and the hip height into ``out[row, AUX_*]`` for the stance events, so that
    they cost no second evaluation of the leg geometry. ``out`` needs 6 + N_AUX columns."""
    xdd, zdd, thdd, _, r, rdot = stance_terms(y[0], y[1], y[2], y[3], y[4], y[5], p)
    _store_rhs(y, xdd, zdd, thdd, out, row)
    if row == 12:
        out[row, AUX_R] = r
        out[row, AUX_RDOT] = rdot
        out[row, AUX_ZHIP] = hip_position(y[0], y[1], y[2], p[P_D])[1]


@jit
def stance_forces(y, p):
    """Leg force F_r and generalized force (Q_x, Q_z, Q_theta) in stance.

    (Q_x, Q_z) is also the ground reaction force, since the leg is massless.
    """
    out = np.empty((1, 6))
    fr = stance_accelerations(y, p, out, 0)
    return fr, p[P_M] * out[0, 3], p[P_M] * (out[0, 4] + p[P_G]), p[P_J] * out[0, 5]


@jit
def touchdown_time(z, zd, theta, thetadot, alpha, g, r0, d_hip):
    """First t > 0 with z_hip(t) = r0 sin(alpha) on a ballistic flight (eq. 5.26), or -1.

    z_hip(t) is concave while |thetadot| < sqrt(g / d_hip), so Newton's method started to the
    right of the root converges monotonically to it. Faster spins fall back to a scan.
    """
    target = r0 * np.sin(alpha)
    if hip_height_in_flight(z, zd, theta, thetadot, 0.0, g, d_hip) <= target:
        return -1.0
    disc = zd * zd + 2.0 * g * (z + d_hip - target)
    t = (zd + np.sqrt(disc)) / g  # z_hip(t) <= target here
    if d_hip * thetadot * thetadot >= g:
        # not concave: scan for the first sign change, then bisect
        n = 512
        dt = t / n
        lo = 0.0
        for i in range(1, n + 1):
            if hip_height_in_flight(z, zd, theta, thetadot, i * dt, g, d_hip) <= target:
                t = i * dt
                lo = (i - 1) * dt
                break
        for _ in range(100):
            mid = 0.5 * (lo + t)
            if hip_height_in_flight(z, zd, theta, thetadot, mid, g, d_hip) > target:
                lo = mid
            else:
                t = mid
        return t
    for _ in range(60):
        f = hip_height_in_flight(z, zd, theta, thetadot, t, g, d_hip) - target
        df = zd - g * t + d_hip * thetadot * np.sin(theta + thetadot * t)
        step = f / df
        t -= step
        if abs(step) <= 1e-15 * t:
            break
    return t
