"""The analytic approximate apex return map F = F_a o T_v->c o F_s o T_c->v o F_d (chapter 5).

Batched over arrays of points and compiled, with the gravity corrections of the virtual
angular momentum declared in ``tslip.methods``: ``none``, ``saranli`` (eqs. 5.17-5.19) and
``arslan`` (eqs. 5.20-5.22). Repairs from NOTES §2: 5.15 reads
t_lo = (pi + arcsin(rddot_lo / (w0 rdot_v,td))) / w0, 5.19 uses the virtual angular rate,
5.28's third row has w-hat, and 5.29 has t_a+1 - t_lo = zdot_lo / g. The corrections use the
uncorrected first-pass liftoff estimate and t_lo is not iterated again (NOTES §3), so t_s is
the same for every method.

Descent (NOTES §3): t_td from the quasi-analytic 5.27, which ignores the pitch rate in that
equation only (the thesis' choice). The touchdown state is then 5.24 itself, with
theta_td = theta_a + thetadot_a t_td, and T_c->v builds the virtual leg from it: the toe is on
the ground at x_toe = x_td - d_hip sin(theta_td) - r0 cos(alpha), and the virtual leg runs
from (x_toe, 0) to the COM (x_td, z_td). ``touchdown_pitch="apex"`` keeps the earlier reading,
which places the toe with the apex pitch theta_a; the two agree when thetadot_a = 0.

Stiffness switch (an energy input beyond the thesis, ``kv_d``): the template has k_v,c in
compression and k_v,d after the bottom event, both with the rest length r0v = r_v,td. Both
halves stay closed form: compression r_v = r0v - A sin(w_c t) with A = |rdot_v,td| / w_c and
the bottom at t_b = pi / (2 w_c) (eqs. 5.3, 5.9); decompression r_v = r0v - A cos(w_d tau),
tau = t - t_b. The angle terms of 5.7-5.8 follow piecewise from the same 1/r^2 expansion
(eq. 5.6), and so do the first-pass liftoff (5.13-5.15) and the corrections' r_v terms. With
k_v,d = k_v,c every formula is the thesis' own.
"""

from __future__ import annotations

import math

import numpy as np

from .dynamics import P_D, P_G, P_M, P_R0
from .geometry import (
    ascent,
    cartesian_to_virtual,
    decompression_stiffness,
    exact_jit,
    jit,
    natural_frequency,
    virtual_to_cartesian,
)
from .methods import METHODS, SPECS, TOUCHDOWN_PITCH

N_METHODS = len(METHODS)
#: Approximation statuses (t_lo is shared by the methods, so one status per point).
APPROX_STATUS = ("ok", "no_touchdown", "approx_no_liftoff")
APPROX_OK, APPROX_NO_TOUCHDOWN, APPROX_NO_LIFTOFF = range(3)

#: Shared columns of the output, then one block of ``METHOD_FIELDS`` per method.
SHARED_FIELDS = ("t_descent", "x_toe", "td_x", "td_z", "td_xd", "td_zd", "td_theta",
                 "td_thetadot", "td_rv", "td_rvd", "td_thv", "td_thvd", "t_bottom", "t_stance")
METHOD_FIELDS = ("lo_x", "lo_z", "lo_xd", "lo_zd", "lo_theta", "lo_thetadot", "lo_rv", "lo_rvd",
                 "lo_thv", "lo_thvd", "apex_x", "apex_z", "apex_xd", "apex_theta",
                 "apex_thetadot")
N_SHARED = len(SHARED_FIELDS)
N_METHOD = len(METHOD_FIELDS)
N_FIELDS = N_SHARED + N_METHODS * N_METHOD
_T_STANCE = SHARED_FIELDS.index("t_stance")


def field_index(name: str, method: str | None = None) -> int:
    """Column of ``name`` (shared, or of ``method``) in the output of ``approximate_batch``."""
    if method is None:
        return SHARED_FIELDS.index(name)
    return N_SHARED + METHODS.index(method) * N_METHOD + METHOD_FIELDS.index(name)


@jit
def _radial(t, r0v, amp, w_c, w_d):
    """r_v(t) and rdot_v(t) of the template from touchdown: compression with w_c until the
    bottom t_b = pi / (2 w_c) (eqs. 5.3, 5.4, 5.9), decompression with w_d after it."""
    t_b = 0.5 * np.pi / w_c
    if t <= t_b:
        return r0v - amp * np.sin(w_c * t), -amp * w_c * np.cos(w_c * t)
    tau = t - t_b
    return r0v - amp * np.cos(w_d * tau), amp * w_d * np.sin(w_d * tau)


@jit
def _angle(thv_td, w_hat, t, r0v, amp, w_c, w_d):
    """theta_v(t) and thetadot_v(t) with constant angular rate w_hat (eqs. 5.7-5.8).

    thetadot_v = w_hat (1 - 2 (r_v - r0v) / r0v) from the 1/r^2 expansion (eq. 5.6), with
    r_v of ``_radial``; integrated piecewise over compression and decompression.
    """
    k = 2.0 * w_hat * amp / r0v
    t_b = 0.5 * np.pi / w_c
    if t <= t_b:
        # eq. 5.8 with rdot_v,td = -amp w_c
        return (thv_td + w_hat * t - k / w_c * (np.cos(w_c * t) - 1.0),
                w_hat + k * np.sin(w_c * t))  # eq. 5.7
    tau = t - t_b
    return (thv_td + w_hat * t + k / w_c + k / w_d * np.sin(w_d * tau),
            w_hat + k * np.cos(w_d * tau))


@jit
def _mean_radius(t, r0v, amp, w_c, w_d):
    """r_av over (0, t) of the template (eq. 5.21), piecewise like ``_radial``."""
    t_b = 0.5 * np.pi / w_c
    if t <= t_b:
        return r0v - amp / (w_c * t) * (1.0 - np.cos(w_c * t))
    return r0v - amp * (1.0 / w_c + np.sin(w_d * (t - t_b)) / w_d) / t


@jit
def corrected_rate(method, r0v, amp, thv_td, thvd_td, w_c, w_d, t_lo, m, g):
    """The constant virtual angular rate w-hat of a gravity correction (eqs. 5.17-5.23).

    The corrections use the liftoff estimate of the uncorrected first pass (NOTES §3).
    ``method`` is a ``tslip.methods`` code.
    """
    p_td = m * r0v * r0v * thvd_td  # p_theta_v at touchdown, eq. 5.19 (NOTES §2)
    if method == 0:
        p_hat = p_td
    else:
        thv_first = _angle(thv_td, thvd_td, t_lo, r0v, amp, w_c, w_d)[0]
        if method == 1:  # Saranli, eq. 5.19
            rv_lo = _radial(t_lo, r0v, amp, w_c, w_d)[0]
            p_hat = p_td + m * g * t_lo / 4.0 * (rv_lo * np.sin(thv_first)
                                                 + r0v * np.sin(thv_td))
        else:  # Arslan, eqs. 5.21-5.22 with r_av over (0, t_lo)
            r_av = _mean_radius(t_lo, r0v, amp, w_c, w_d)
            p_hat = p_td + m * g * t_lo / 2.0 * r_av * (np.sin(thv_first) + np.sin(thv_td))
    return p_hat / (m * r0v * r0v)  # eq. 5.23


@jit
def approximate_point(z_a, xd_a, th_a, thd_a, alpha, kv, kv_d, apex_pitch, phys, out,
                      only=-1):
    """The approximate map of one point for every method; fills ``out``, returns the status.

    ``apex_pitch``: place the toe with theta_a instead of theta_td (the earlier reading).
    ``only``: the index of the one method to compute (the others' fields stay NaN); -1: all.
    """
    m, g, d_hip, r0 = phys[P_M], phys[P_G], phys[P_D], phys[P_R0]
    out[:] = np.nan
    # Descent: t_td from eq. 5.27 (apex zdot = 0, pitch rate ignored there)
    z_hip_td = r0 * np.sin(alpha)
    drop = z_a - d_hip * np.cos(th_a) - z_hip_td
    if drop <= 0.0:
        return APPROX_NO_TOUCHDOWN
    t_td = np.sqrt(2.0 * drop / g)
    # the touchdown state of eq. 5.24
    x_td = xd_a * t_td
    z_td = z_a - 0.5 * g * t_td * t_td
    zd_td = -g * t_td
    th_td = th_a + thd_a * t_td
    th_toe = th_a if apex_pitch else th_td
    x_rel = d_hip * np.sin(th_toe) + r0 * np.cos(alpha)  # COM - toe (NOTES §3)
    x_toe = x_td - x_rel
    # T_c->v (B.11); r0v := r_v,td, w0 = sqrt(kv / m) (eq. 4.4)
    r0v, rvd_td, thv_td, thvd_td = cartesian_to_virtual(x_rel, z_td, xd_a, zd_td)
    w_c = natural_frequency(kv, m)
    w_d = natural_frequency(decompression_stiffness(kv, kv_d), m)
    amp = -rvd_td / w_c  # Delta r_max = |rdot_v,td| / w_c (NOTES §2)
    t_b = 0.5 * np.pi / w_c  # eq. 5.9
    shared = (t_td, x_toe, x_td, z_td, xd_a, zd_td, th_td, thd_a, r0v, rvd_td, thv_td,
              thvd_td, t_b)
    for i in range(len(shared)):
        out[i] = shared[i]
    # Liftoff time, eqs. 5.13-5.15: first pass at the symmetric return to r0v
    t_first = t_b + 0.5 * np.pi / w_d
    rdd_lo = -g * np.cos(_angle(thv_td, thvd_td, t_first, r0v, amp, w_c, w_d)[0]) \
        + r0v * thvd_td * thvd_td  # eq. 5.14
    # eq. 5.15: rddot_v(t) = amp w_d^2 cos(w_d (t - t_b)) equals rddot_lo after the bottom
    arg = -rdd_lo / (amp * w_d * w_d)
    if not abs(arg) <= 1.0:
        return APPROX_NO_LIFTOFF
    t_lo = t_b + (0.5 * np.pi + np.arcsin(arg)) / w_d
    out[_T_STANCE] = t_lo
    # Stance map, eq. 5.28; the radial part from eqs. 5.3-5.4
    rv_lo, rvd_lo = _radial(t_lo, r0v, amp, w_c, w_d)
    th_lo = th_td + thd_a * t_lo
    for k in range(N_METHODS):
        if only >= 0 and k != only:
            continue
        w_hat = corrected_rate(k, r0v, amp, thv_td, thvd_td, w_c, w_d, t_lo, m, g)
        thv_lo, thvd_lo = _angle(thv_td, w_hat, t_lo, r0v, amp, w_c, w_d)
        x_lo, z_lo, xd_lo, zd_lo = virtual_to_cartesian(rv_lo, rvd_lo, thv_lo, thvd_lo)
        x_lo += x_toe
        _, x_n, z_n, xd_n, th_n, thd_n = ascent(x_lo, z_lo, xd_lo, zd_lo, th_lo, thd_a, g)
        vals = (x_lo, z_lo, xd_lo, zd_lo, th_lo, thd_a, rv_lo, rvd_lo, thv_lo, thvd_lo,
                x_n, z_n, xd_n, th_n, thd_n)  # the next apex, eq. 5.29
        at = N_SHARED + k * N_METHOD
        for i in range(N_METHOD):
            out[at + i] = vals[i]
    return APPROX_OK


@jit
def _batch(apex, alpha, kv, kv_d, apex_pitch, phys, out, status):
    for i in range(apex.shape[0]):
        status[i] = approximate_point(apex[i, 0], apex[i, 1], apex[i, 2], apex[i, 3], alpha[i],
                                      kv[i], kv_d[i], apex_pitch, phys, out[i])


#: Offsets of the next apex (z, xdot, theta, thetadot) in a method's block of fields.
_APEX = tuple(METHOD_FIELDS.index(f"apex_{q}") for q in ("z", "xd", "theta", "thetadot"))


@exact_jit
def _row(a, i):
    """Row i of an array with a row per point, or its one shared row."""
    return i if a.shape[0] > 1 else 0


@exact_jit
def _next_apex(x0, x1, x2, x3, u, j, method, apex_pitch, phys, bias, add_bias, held, hold,
               out):
    """The apex after stride j (inputs u[3j:3j+3]) of one method's map from (x0..x3); NaN
    without touchdown or liftoff; ``add_bias``: plus bias on (z, xdot); ``hold``: the pitch
    state ``held``."""
    st = approximate_point(x0, x1, x2, x3, u[3 * j], u[3 * j + 1], u[3 * j + 2], apex_pitch,
                           phys, out, method)
    at = N_SHARED + method * N_METHOD
    if st == APPROX_OK:
        x0, x1, x2, x3 = (out[at + _APEX[0]], out[at + _APEX[1]], out[at + _APEX[2]],
                          out[at + _APEX[3]])
    else:
        x0 = x1 = x2 = x3 = np.nan
    if add_bias:
        x0 += bias[0]
        x1 += bias[1]
    if hold:
        x2, x3 = held[0], held[1]
    return x0, x1, x2, x3


@exact_jit
def _rollout(X, U, method, apex_pitch, phys, bias, add_bias, held, hold, Y):
    """Y[i, j] = the apex after stride j from X[i] with the inputs U[i] (``_next_apex``);
    U and bias have a row per point or one shared row."""
    out = np.empty(N_FIELDS)
    for i in range(X.shape[0]):
        iu, ib = _row(U, i), _row(bias, i)
        x0, x1, x2, x3 = X[i, 0], X[i, 1], X[i, 2], X[i, 3]
        for j in range(Y.shape[1]):
            x0, x1, x2, x3 = _next_apex(x0, x1, x2, x3, U[iu], j, method, apex_pitch, phys,
                                        bias[ib], add_bias, held, hold, out)
            Y[i, j, 0], Y[i, j, 1], Y[i, j, 2], Y[i, j, 3] = x0, x1, x2, x3


@exact_jit
def _misses(x, j0, u, T, W, method, apex_pitch, phys, bias, held, hold, out, r, xs):
    """r[2j:2j+2] = (apex j + bias - T[j]) / W[j] for the strides j >= j0 of inputs u, from
    the state x before stride j0; xs[j] gets the state before each stride j."""
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    for j in range(j0, T.shape[0]):
        xs[j, 0], xs[j, 1], xs[j, 2], xs[j, 3] = x0, x1, x2, x3
        x0, x1, x2, x3 = _next_apex(x0, x1, x2, x3, u, j, method, apex_pitch, phys, bias,
                                    True, held, hold, out)
        r[2 * j] = (x0 - T[j, 0]) / W[j]
        r[2 * j + 1] = (x1 - T[j, 1]) / W[j]


@exact_jit
def _tracking(X, C, S, V, T, W, bias, held, hold, mu, h, method, apex_pitch, phys, R, J):
    """R[i] = [misses of inputs C[i] + V[i] S, mu V[i]]; with ``J`` of rows, its central
    differences J[i, j] = dR[i]/dV[i, j] (steps h, non-finite -> 0). C, T, W and bias have
    a row per point or one shared row. A step in an input of stride s leaves the strides before s
    as they were: those misses are the unperturbed ones, not computed again."""
    n, k = V.shape
    N = T.shape[1]
    N2 = 2 * N
    out = np.empty(N_FIELDS)
    u = np.empty(k)
    rp = np.empty(N2 + k)
    rm = np.empty(N2 + k)
    xs = np.empty((N, 4))  # the unperturbed state before each stride
    scratch = np.empty((N, 4))
    for i in range(n):
        ic, it, iw, ib = _row(C, i), _row(T, i), _row(W, i), _row(bias, i)
        for q in range(k):
            u[q] = C[ic, q] + V[i, q] * S[q]
            R[i, N2 + q] = mu * V[i, q]
        _misses(X[i], 0, u, T[it], W[iw], method, apex_pitch, phys, bias[ib], held, hold,
                out, R[i], xs)
        if J.shape[0] == 0:
            continue
        for j in range(k):
            s0 = j // 3  # the stride whose input j is
            base = u[j]
            for sign in (1.0, -1.0):
                r = rp if sign > 0.0 else rm
                r[:] = R[i]  # the other inputs, and the misses before stride s0, as they were
                vj = V[i, j] + h if sign > 0.0 else V[i, j] - h
                u[j] = C[ic, j] + vj * S[j]
                r[N2 + j] = mu * vj
                _misses(xs[s0], s0, u, T[it], W[iw], method, apex_pitch, phys, bias[ib],
                        held, hold, out, r, scratch)
            u[j] = base
            for q in range(N2 + k):
                d = (rp[q] - rm[q]) / (2.0 * h)
                J[i, j, q] = d if np.isfinite(d) else 0.0


def _apex_pitch(touchdown_pitch: str) -> bool:
    """The kernels' flag for ``touchdown_pitch`` (module docstring), checked."""
    if touchdown_pitch not in TOUCHDOWN_PITCH:
        raise ValueError(f"touchdown_pitch must be one of {TOUCHDOWN_PITCH}")
    return touchdown_pitch == "apex"


def _rows(a, *shape, n=None, name="array"):
    """``a`` as a C-contiguous float array (rows, *shape): its own rows, or one shared row.
    With ``n``, own rows must number n (the kernels index them without a check)."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape == shape:
        a = a[None]
    elif n is not None and a.shape != (n, *shape):
        raise ValueError(f"{name} must have shape {shape} or {(n, *shape)}, not {a.shape}")
    return np.ascontiguousarray(a)


def _held(held):
    return np.asarray((0.0, 0.0) if held is None else held, dtype=np.float64)


def approximate_rollout(X, U, method: str, phys, touchdown_pitch: str = "touchdown",
                        bias=None, held=None):
    """The apexes of N strides of one method's approximate map, compiled in one call.

    X (n, 4) apex states; U (n, 3 N) the inputs (alpha, kv, kv_d) of strides 1..N. Returns
    Y (n, N, 4), NaN where a stride has no touchdown or no liftoff (and after it). U may be
    one shared row (3 N,). ``bias`` (n, 2) or (2,): added to each predicted (z, xdot);
    ``held`` (theta, thetadot): the pitch state each prediction carries to the next stride
    (the stance PD's; None: the map's own).
    """
    apex_pitch = _apex_pitch(touchdown_pitch)
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    U = np.atleast_2d(U)
    n, N = X.shape[0], U.shape[1] // 3
    Y = np.empty((n, N, 4))
    _rollout(X, _rows(U, 3 * N, n=n, name="U"), METHODS.index(method), apex_pitch,
             np.asarray(phys, dtype=np.float64),
             _rows((0.0, 0.0) if bias is None else bias, 2, n=n, name="bias"),
             bias is not None, _held(held), held is not None, Y)
    return Y


def tracking_residual(X, C, S, V, T, W, bias, mu: float, method: str, phys,
                      touchdown_pitch: str = "touchdown", held=None, h: float | None = None):
    """The controllers' residual of tracking N targets on one method's map, compiled.

    Rows i: r_i = [(apex_j(X_i, C_i + V_i S) + b_i - T_ij) / W_ij for j = 1..N, mu V_i], with
    the apexes of ``approximate_rollout`` (the bias added to each, ``held`` the pitch between
    strides). X (n, 4), V (n, 3N), S (3N,); C (n, 3N) or (3N,), T (n, N, 2) or (N, 2),
    W (n, N) or (N,), bias (n, 2) or (2,) (per row, or shared). Returns R (n, 2N + 3N) and,
    with a step ``h``, the central differences dR/dV (n, 2N + 3N, 3N) (non-finite entries
    0), else None.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    n, k = V.shape
    args = _tracking_args(X, C, S, n, k, T, W, bias, mu, method, phys, touchdown_pitch, held,
                          1.0 if h is None else h)
    R = np.empty((n, 2 * (k // 3) + k))
    J = np.empty((n if h is not None else 0, k, R.shape[1]))
    _tracking(*args[:3], V, *args[3:], R, J)
    # dR/dV as the (n, m, k) view of (n, k, m) memory: the layout numpy's differences have,
    # so that the solver's einsums sum in the same order
    return R, (J.transpose(0, 2, 1) if h is not None else None)


def _tracking_args(X, C, S, n, k, T, W, bias, mu, method, phys, touchdown_pitch, held, h):
    """The arguments of ``_tracking`` but V (and its outputs), checked against n rows of k
    inputs: (X, C, S, T, W, bias, held, hold, mu, h, method, apex_pitch, phys)."""
    apex_pitch = _apex_pitch(touchdown_pitch)
    N = k // 3
    X = np.ascontiguousarray(X, dtype=np.float64)
    S = np.asarray(S, dtype=np.float64)
    if X.shape != (n, 4) or S.shape != (k,) or k != 3 * N:
        raise ValueError(f"X {X.shape}, S {S.shape} do not fit V {(n, k)}")
    return (X, _rows(C, k, n=n, name="C"), S, _rows(T, N, 2, n=n, name="T"),
            _rows(W, N, n=n, name="W"), _rows(bias, 2, n=n, name="bias"), _held(held),
            held is not None, float(mu), float(h), METHODS.index(method), apex_pitch,
            np.asarray(phys, dtype=np.float64))


def _column(v, n):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)))


def approximate_batch(apex, alpha, kv, phys, kv_d=None, touchdown_pitch: str = "touchdown"):
    """Predict one stride of the embedded model for arrays of points.

    Parameters
    ----------
    apex : array (n, 4)
        (z, xdot, theta, thetadot) at the apex, x = 0.
    alpha, kv : arrays (n,) or scalars
        Touchdown leg angle [rad] and virtual stiffness [N/m] (k_v,c with a switch).
    phys : array (6,)
        (m, J, g, d_hip, r0, k).
    kv_d : arrays (n,) or scalar, optional
        Stiffness after the bottom event; None or NaN: kv (the thesis' template).
    touchdown_pitch : {"touchdown", "apex"}
        The pitch that places the toe (module docstring); "touchdown" is eq. 5.24.

    Returns
    -------
    out : array (n, N_FIELDS)
        ``SHARED_FIELDS`` then ``METHOD_FIELDS`` for each of ``METHODS``; see ``field_index``.
    status : array (n,) of int8
        Index into ``APPROX_STATUS``.
    """
    apex_pitch = _apex_pitch(touchdown_pitch)
    apex = np.ascontiguousarray(np.atleast_2d(apex), dtype=np.float64)
    n = apex.shape[0]
    alpha, kv = _column(alpha, n), _column(kv, n)
    kv_d = kv if kv_d is None else _column(kv_d, n)
    out = np.empty((n, N_FIELDS))
    status = np.empty(n, dtype=np.int8)
    _batch(apex, alpha, kv, kv_d, apex_pitch, np.asarray(phys, dtype=np.float64),
           out, status)
    return out, status


def approximate(apex, alpha, kv, phys, kv_d=None, touchdown_pitch="touchdown"):
    """One point: ``(status, {method: {field: value}, "shared": {field: value}})``."""
    out, status = approximate_batch(np.asarray(apex, dtype=float)[None, :], alpha, kv, phys,
                                    kv_d, touchdown_pitch)
    row = out[0].tolist()
    res = {"shared": dict(zip(SHARED_FIELDS, row[:N_SHARED]))}
    for k, method in enumerate(METHODS):
        at = N_SHARED + k * N_METHOD
        res[method] = dict(zip(METHOD_FIELDS, row[at:at + N_METHOD]))
    return APPROX_STATUS[int(status[0])], res


def virtual_trajectory(apex, alpha, kv, phys, t, kv_d=None, touchdown_pitch="touchdown"):
    """Approximate stance curves at times t (from touchdown): r_v(t) (eq. 5.3) and, per method,
    theta_v(t) (eq. 5.8 with w-hat). Returns ``{"r_v": ..., "none": ..., ...}`` or None."""
    status, res = approximate(apex, alpha, kv, phys, kv_d, touchdown_pitch)
    if status != "ok":
        return None
    sh = res["shared"]
    r0v, rvd, thv, thvd = sh["td_rv"], sh["td_rvd"], sh["td_thv"], sh["td_thvd"]
    m, g = float(phys[P_M]), float(phys[P_G])
    w_c = float(natural_frequency(kv, m))
    w_d = float(natural_frequency(decompression_stiffness(kv, math.nan if kv_d is None else kv_d),
                                  m))
    amp = -rvd / w_c
    t = np.asarray(t, dtype=np.float64)
    curves = {"r_v": np.array([_radial(ti, r0v, amp, w_c, w_d)[0] for ti in t]),
              "t_stance": sh["t_stance"], "amplitude": amp, "r0v": r0v}
    for spec in SPECS:
        w_hat = corrected_rate(spec.code, r0v, amp, thv, thvd, w_c, w_d, sh["t_stance"], m, g)
        curves[spec.name] = np.array([_angle(thv, w_hat, ti, r0v, amp, w_c, w_d)[0]
                                      for ti in t])
    return curves
