"""The analytic approximate apex return map F = F_a o T_v->c o F_s o T_c->v o F_d (chapter 5).

Batched over arrays of points and compiled, with three gravity corrections of the virtual
angular momentum: ``none``, ``saranli`` (eqs. 5.17-5.19) and ``arslan`` (eqs. 5.20-5.22).
Repairs from NOTES §2: 5.15 reads t_lo = (pi + arcsin(rddot_lo / (w0 rdot_v,td))) / w0, 5.19
uses the virtual angular rate, 5.28's third row has w-hat, and 5.29 has
t_a+1 - t_lo = zdot_lo / g. The corrections use the uncorrected first-pass liftoff estimate and
t_lo is not iterated again (NOTES §3), so t_s is the same for all three methods.

Descent uses the quasi-analytic touchdown time 5.27, which ignores the pitch rate (the thesis'
choice); the toe is placed from the leg geometry at the pitch theta_a that 5.27 assumes.
"""

from __future__ import annotations

import numpy as np

from .geometry import cartesian_to_virtual, jit, touchdown_com, virtual_to_cartesian

METHODS = ("none", "saranli", "arslan")
NONE, SARANLI, ARSLAN = range(3)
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
N_FIELDS = N_SHARED + len(METHODS) * N_METHOD


def field_index(name: str, method: str | None = None) -> int:
    """Column of ``name`` (shared, or of ``method``) in the output of ``approximate_batch``."""
    if method is None:
        return SHARED_FIELDS.index(name)
    return N_SHARED + METHODS.index(method) * N_METHOD + METHOD_FIELDS.index(name)


@jit
def _angle(thv_td, w_hat, t, rvd_td, w0, r0v):
    """theta_v(t) and thetadot_v(t) of eqs. 5.7-5.8 with constant angular rate w_hat."""
    c = np.cos(w0 * t)
    s = np.sin(w0 * t)
    thv = thv_td + w_hat * t + 2.0 * w_hat / (w0 * w0 * r0v) * rvd_td * (c - 1.0)  # eq. 5.8
    thvd = w_hat - 2.0 * w_hat / (w0 * r0v) * rvd_td * s  # eq. 5.7
    return thv, thvd


@jit
def _radial(t, r0v, rvd_td, w0):
    """r_v(t) and rdot_v(t) of the embedded template from touchdown (eqs. 5.3, 5.4)."""
    return r0v + rvd_td / w0 * np.sin(w0 * t), rvd_td * np.cos(w0 * t)


@jit
def corrected_rate(method, r0v, rvd_td, thv_td, thvd_td, w0, t_lo, m, g):
    """The constant virtual angular rate w-hat of a gravity correction (eqs. 5.17-5.23).

    The corrections use the liftoff estimate of the uncorrected first pass (NOTES §3).
    """
    p_td = m * r0v * r0v * thvd_td  # p_theta_v at touchdown, eq. 5.19 (NOTES §2)
    if method == NONE:
        p_hat = p_td
    else:
        thv_first, _ = _angle(thv_td, thvd_td, t_lo, rvd_td, w0, r0v)
        if method == SARANLI:  # eq. 5.19
            rv_lo = _radial(t_lo, r0v, rvd_td, w0)[0]
            p_hat = p_td + m * g * t_lo / 4.0 * (rv_lo * np.sin(thv_first)
                                                 + r0v * np.sin(thv_td))
        else:  # ARSLAN, eqs. 5.21-5.22 with r_av over (0, t_lo)
            r_av = r0v + rvd_td / (w0 * w0 * t_lo) * (1.0 - np.cos(w0 * t_lo))
            p_hat = p_td + m * g * t_lo / 2.0 * r_av * (np.sin(thv_first) + np.sin(thv_td))
    return p_hat / (m * r0v * r0v)  # eq. 5.23


@jit
def approximate_point(z_a, xd_a, th_a, thd_a, alpha, kv, phys, out):
    """The approximate map of one point for all three corrections; fills ``out``, returns status."""
    m, g, d_hip, r0 = phys[0], phys[2], phys[3], phys[4]
    out[:] = np.nan
    # Descent, eqs. 5.24 and 5.27 (apex: zdot = 0)
    x_rel, z_td0 = touchdown_com(alpha, th_a, r0, d_hip)
    drop = z_a - z_td0
    if drop <= 0.0:
        return APPROX_NO_TOUCHDOWN
    t_td = np.sqrt(2.0 * drop / g)
    z_td = z_a - 0.5 * g * t_td * t_td
    zd_td = -g * t_td
    th_td = th_a + thd_a * t_td
    x_toe = xd_a * t_td - x_rel
    # T_c->v (B.11); r0v := r_v,td and w0 = sqrt(kv / m) (eq. 4.4)
    r0v, rvd_td, thv_td, thvd_td = cartesian_to_virtual(x_rel, z_td, xd_a, zd_td)
    w0 = np.sqrt(kv / m)
    shared = (t_td, x_toe, xd_a * t_td, z_td, xd_a, zd_td, th_td, thd_a, r0v, rvd_td, thv_td,
              thvd_td, 0.5 * np.pi / w0)  # t_bottom, eq. 5.9
    for i in range(len(shared)):
        out[i] = shared[i]
    # Liftoff time, eqs. 5.13-5.15
    rdd_lo = -g * np.cos(thv_td + thvd_td / w0 * (np.pi - 4.0 * rvd_td / (r0v * w0))) \
        + r0v * thvd_td * thvd_td
    arg = rdd_lo / (w0 * rvd_td)
    if not abs(arg) <= 1.0:
        return APPROX_NO_LIFTOFF
    t_lo = (np.pi + np.arcsin(arg)) / w0
    out[N_SHARED - 1] = t_lo
    # Stance map, eq. 5.28; the radial part from eqs. 5.3-5.4
    rv_lo, rvd_lo = _radial(t_lo, r0v, rvd_td, w0)
    th_lo = th_td + thd_a * t_lo
    for method in range(3):
        w_hat = corrected_rate(method, r0v, rvd_td, thv_td, thvd_td, w0, t_lo, m, g)
        thv_lo, thvd_lo = _angle(thv_td, w_hat, t_lo, rvd_td, w0, r0v)
        x_lo, z_lo, xd_lo, zd_lo = virtual_to_cartesian(rv_lo, rvd_lo, thv_lo, thvd_lo)
        x_lo += x_toe
        t_up = zd_lo / g  # ascent, eq. 5.29
        vals = (x_lo, z_lo, xd_lo, zd_lo, th_lo, thd_a, rv_lo, rvd_lo, thv_lo, thvd_lo,
                x_lo + xd_lo * t_up, z_lo + 0.5 * zd_lo * zd_lo / g, xd_lo, th_lo + thd_a * t_up,
                thd_a)
        at = N_SHARED + method * N_METHOD
        for i in range(N_METHOD):
            out[at + i] = vals[i]
    return APPROX_OK


@jit
def _batch(apex, alpha, kv, phys, out, status):
    for i in range(apex.shape[0]):
        status[i] = approximate_point(apex[i, 0], apex[i, 1], apex[i, 2], apex[i, 3], alpha[i],
                                      kv[i], phys, out[i])


def approximate_batch(apex, alpha, kv, phys):
    """Predict one stride of the embedded model for arrays of points.

    Parameters
    ----------
    apex : array (n, 4)
        (z, xdot, theta, thetadot) at the apex, x = 0.
    alpha, kv : arrays (n,) or scalars
        Touchdown leg angle [rad] and virtual stiffness [N/m].
    phys : array (6,)
        (m, J, g, d_hip, r0, k).

    Returns
    -------
    out : array (n, N_FIELDS)
        ``SHARED_FIELDS`` then ``METHOD_FIELDS`` for each of ``METHODS``; see ``field_index``.
    status : array (n,) of int8
        Index into ``APPROX_STATUS``.
    """
    apex = np.ascontiguousarray(np.atleast_2d(apex), dtype=np.float64)
    n = apex.shape[0]
    alpha = np.ascontiguousarray(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n,)))
    kv = np.ascontiguousarray(np.broadcast_to(np.asarray(kv, dtype=np.float64), (n,)))
    out = np.empty((n, N_FIELDS))
    status = np.empty(n, dtype=np.int8)
    _batch(apex, alpha, kv, np.asarray(phys, dtype=np.float64), out, status)
    return out, status


def approximate(apex, alpha, kv, phys) -> tuple[str, dict]:
    """One point: ``(status, {method: {field: value}, "shared": {field: value}})``."""
    out, status = approximate_batch(np.asarray(apex, dtype=float)[None, :], alpha, kv, phys)
    row = out[0].tolist()
    res = {"shared": dict(zip(SHARED_FIELDS, row[:N_SHARED]))}
    for k, method in enumerate(METHODS):
        at = N_SHARED + k * N_METHOD
        res[method] = dict(zip(METHOD_FIELDS, row[at:at + N_METHOD]))
    return APPROX_STATUS[int(status[0])], res


def virtual_trajectory(apex, alpha, kv, phys, t):
    """Approximate stance curves at times t (from touchdown): r_v(t) (eq. 5.3) and, per method,
    theta_v(t) (eq. 5.8 with w-hat). Returns ``{"r_v": ..., "none": ..., ...}`` or None."""
    status, res = approximate(apex, alpha, kv, phys)
    if status != "ok":
        return None
    sh = res["shared"]
    r0v, rvd, thv, thvd = sh["td_rv"], sh["td_rvd"], sh["td_thv"], sh["td_thvd"]
    m, g = float(phys[0]), float(phys[2])
    w0 = np.sqrt(kv / m)
    t = np.asarray(t, dtype=np.float64)
    curves = {"r_v": _radial(t, r0v, rvd, w0)[0], "t_stance": sh["t_stance"]}
    for k, method in enumerate(METHODS):
        w_hat = corrected_rate(k, r0v, rvd, thv, thvd, w0, sh["t_stance"], m, g)
        curves[method] = _angle(thv, w_hat, t, rvd, w0, r0v)[0]
    return curves
