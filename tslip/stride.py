"""The numerical apex-to-apex return map: the ground truth (thesis 3.2, 5.4, NOTES §3).

From an apex state X = (z, xdot, theta, thetadot) at x = 0 and the stance controls, one stride
is: the exact ballistic descent to touchdown (root of eq. 5.26, pitch rotating at thetadot),
the stance integrated by the compiled DOP853 with located bottom and liftoff events, and the
closed-form ascent to the next apex (eq. 5.29).

Liftoff is the first downward zero crossing of the vertical ground reaction force after the
bottom event (rdot_v >= 0) (NOTES §3). x is in the world frame, with the starting apex at x = 0.

``apex_map_batch`` is the array API the later stages use; ``apex_map`` wraps one point.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import dynamics as dyn
from .dynamics import CONTROLS, N_CONTROLS
from .geometry import (
    JIT_OPTIONS,
    ascent,
    cartesian_to_virtual,
    grad_r,
    inline,
    jit,
    leg_length,
    natural_frequency,
    touchdown_com,
)
from .integrator import (
    N_STAGES,
    dense_build,
    dense_eval,
    error_norm,
    illinois_update,
    rk_step,
    step_factor,
    workspace,
)
from .model import Tolerances
from .parallel import in_threads, row_blocks

#: Point statuses of the numerical map.
STATUS = (
    "ok",
    "no_touchdown",
    "pull_at_touchdown",
    "no_liftoff",
    "falls",
    "liftoff_downward",
    "integration_failed",
)
OK, NO_TOUCHDOWN, PULL_AT_TOUCHDOWN, NO_LIFTOFF, FALLS, LIFTOFF_DOWNWARD, INTEGRATION_FAILED = (
    range(len(STATUS))
)

_STATE6 = ("x", "z", "xd", "zd", "theta", "thetadot")
_VIRTUAL = ("rv", "rvd", "thv", "thvd")
#: Columns of the output array of ``apex_map_batch``.
FIELDS = (
    ("t_descent", *(f"td_{s}" for s in _STATE6), "x_toe")
    + (*(f"td_{s}" for s in _VIRTUAL), "fr_td")
    + ("t_bottom", *(f"b_{s}" for s in _STATE6))
    + ("t_stance", *(f"lo_{s}" for s in _STATE6), *(f"lo_{s}" for s in _VIRTUAL))
    + ("t_ascent", "apex_x", "apex_z", "apex_xd", "apex_theta", "apex_thetadot")
    + ("compression_v", "compression", "n_rhs", "outcome")
)
FIELD = {name: i for i, name in enumerate(FIELDS)}
N_FIELDS = len(FIELDS)

# Field offsets, as compile-time constants for the kernel.
_TD = FIELD["td_x"]
_TDV = FIELD["td_rv"]
_B = FIELD["b_x"]
_LO = FIELD["lo_x"]
_LOV = FIELD["lo_rv"]
_APEX = FIELD["apex_x"]
_F_TDESC, _F_XTOE, _F_FRTD = FIELD["t_descent"], FIELD["x_toe"], FIELD["fr_td"]
_F_TB, _F_TS, _F_TA = FIELD["t_bottom"], FIELD["t_stance"], FIELD["t_ascent"]
_F_CV, _F_C, _F_NRHS = FIELD["compression_v"], FIELD["compression"], FIELD["n_rhs"]
_F_OUTCOME = FIELD["outcome"]  # the stride's own status code, before the pull flag

_EV_BOTTOM, _EV_LEG, _EV_LIFTOFF = 0, 1, 2
#: The stance state's dimension, a constant for the integrator's loops (they unroll).
_N = 6
_SCRATCH = N_STAGES + 1
#: A leg force at touchdown below -PULL_TOLERANCE m g is a pulling leg; above, round-off
#: (with d = 0 the cpp leg starts at F_r = -k (r - r0) = 0 up to rounding).
PULL_TOLERANCE = 1e-9
#: Steps (accepted or not) after which a stance counts as an integration failure.
MAX_STEPS = 20_000


@inline
def _event_value(kind, y, p, K):
    """Bottom: rdot_v (rising). Leg: rdot (rising, for min r). Liftoff: vertical GRF (falling).

    K[13] is scratch (the dense-output stages are used up once F is built).
    """
    if kind == _EV_BOTTOM:
        return (y[0] * y[3] + y[1] * y[4]) / np.sqrt(y[0] * y[0] + y[1] * y[1])
    if kind == _EV_LEG:
        rx, rz, rth = grad_r(y[0], y[1], y[2], p[dyn.P_D])
        return rx * y[3] + rz * y[4] + rth * y[5]
    dyn.stance_accelerations(y, p, K, _SCRATCH)
    return _vertical_grf(p, K, _SCRATCH)


@inline
def _vertical_grf(p, K, row):
    """The vertical ground reaction force m (zddot + g) from the zddot in ``K[row, 4]``."""
    return p[dyn.P_M] * (K[row, 4] + p[dyn.P_G])


@inline
def _begin(t, y, p, K, f, g):
    """The start of an integration from (t, y): f = K[0] = rhs(t, y) and the three event
    values g; the liftoff event's GRF is read off K[0] (no second right-hand side)."""
    dyn.stance_rhs(t, y, p, K, 0)
    f[:] = K[0, :6]
    g[_EV_BOTTOM] = _event_value(_EV_BOTTOM, y, p, K)
    g[_EV_LEG] = _event_value(_EV_LEG, y, p, K)
    g[_EV_LIFTOFF] = _vertical_grf(p, K, 0)


@jit
def _locate(kind, F, y_old, p, g0, g1, ytmp, K):
    """Fraction s of the step where the event crosses zero (Illinois on the dense output)."""
    a, b, fa, fb = 0.0, 1.0, g0, g1
    side = 0
    s_prev = -1.0
    s = 1.0
    for _ in range(200):
        s = (a * fb - b * fa) / (fb - fa)
        if abs(s - s_prev) <= 1e-15:
            break
        s_prev = s
        dense_eval(F, y_old, s, ytmp, _N)
        fs = _event_value(kind, ytmp, p, K)
        if fs == 0.0:
            break
        a, b, fa, fb, side = illinois_update(a, b, fa, fb, s, fs, side)
    dense_eval(F, y_old, s, ytmp, _N)
    return s


@jit
def _store_state(out, at, y, x_shift):
    out[at + 0] = y[0] + x_shift
    out[at + 1] = y[1]
    out[at + 2] = y[3]
    out[at + 3] = y[4]
    out[at + 4] = y[2]
    out[at + 5] = y[5]


@jit
def _store_virtual(out, at, y):
    rv, rvd, thv, thvd = cartesian_to_virtual(y[0], y[1], y[3], y[4])
    out[at + 0] = rv
    out[at + 1] = rvd
    out[at + 2] = thv
    out[at + 3] = thvd


@jit
def _stance(y, p, x_toe, rtol, atol, t_max, out, ws):
    """Integrate one stance from touchdown state y (toe frame); fills out, returns status.

    The last stage of every step (K[12], the right-hand side at y_new) also carries the leg
    length, its rate and the hip height (``dyn.stance_rhs_events``), so the per-step event
    checks need no further evaluation of the leg geometry.
    """
    K, F, tmp, y_new, f, g_old, g_new = ws
    rhs = dyn.stance_rhs_events
    _begin(0.0, y, p, K, f, g_old)
    nfev = 1
    rv_min = np.sqrt(y[0] * y[0] + y[1] * y[1])
    r0 = p[dyn.P_R0]
    r_min = r0
    bottom = False
    t = 0.0
    embedded = p[dyn.P_MODEL] == dyn.MODEL_EMBEDDED
    h = 0.2 / natural_frequency(p[dyn.P_KV] if embedded else p[dyn.P_K], p[dyn.P_M])
    switch = embedded and p[dyn.P_KV_D] != p[dyn.P_KV]
    rejected = False
    status = NO_LIFTOFF
    for _ in range(MAX_STEPS):
        if t >= t_max:
            break
        h = min(h, t_max - t)
        rk_step(rhs, t, y, f, h, p, K, y_new, tmp, _N)
        nfev += N_STAGES
        err = error_norm(K, h, y, y_new, rtol, atol, _N)
        fac = step_factor(err, rejected)
        if not err < 1.0:  # a NaN error norm is a failed step too
            rejected = True
            h *= fac
            if h < 1e-15:
                status = INTEGRATION_FAILED
                break
            continue
        rejected = False
        rv_new = np.sqrt(y_new[0] * y_new[0] + y_new[1] * y_new[1])
        g_new[0] = (y_new[0] * y_new[3] + y_new[1] * y_new[4]) / rv_new  # rdot_v
        g_new[1] = K[N_STAGES, dyn.AUX_RDOT]
        g_new[2] = _vertical_grf(p, K, N_STAGES)
        hit_b = (not bottom) and g_old[0] < 0.0 <= g_new[0]
        hit_r = g_old[1] < 0.0 <= g_new[1]
        hit_lo = g_old[2] > 0.0 >= g_new[2]
        if hit_b or hit_r or hit_lo:
            dense_build(rhs, t, y, y_new, h, p, K, F, tmp, _N)
            nfev += 3
            if hit_b:
                s = _locate(_EV_BOTTOM, F, y, p, g_old[0], g_new[0], tmp, K)
                bottom = True
                out[_F_TB] = t + s * h
                _store_state(out, _B, tmp, x_toe)
                rv_min = min(rv_min, np.sqrt(tmp[0] * tmp[0] + tmp[1] * tmp[1]))
                if switch:
                    # k_v,c -> k_v,d at the bottom: the right-hand side jumps, so the step is
                    # cut there and the integration restarts from the bottom state.
                    y_new[:] = tmp
                    r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
                    if hit_r and _locate(_EV_LEG, F, y, p, g_old[1], g_new[1], tmp, K) < s:
                        r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
                    p[dyn.P_KV] = p[dyn.P_KV_D]
                    switch = False
                    t = out[_F_TB]
                    y[:] = y_new
                    dyn.step_pitch(p, y[2])
                    _begin(t, y, p, K, f, g_old)
                    nfev += 1
                    g_old[_EV_BOTTOM] = 0.0  # at the bottom event itself
                    continue
            if hit_r:
                _locate(_EV_LEG, F, y, p, g_old[1], g_new[1], tmp, K)
                r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
            if hit_lo:
                s = _locate(_EV_LIFTOFF, F, y, p, g_old[2], g_new[2], tmp, K)
                if _event_value(_EV_BOTTOM, tmp, p, K) >= 0.0:
                    out[_F_TS] = t + s * h
                    _store_state(out, _LO, tmp, x_toe)
                    _store_virtual(out, _LOV, tmp)
                    status = OK
                    break
        rv_min = min(rv_min, rv_new)
        r_min = min(r_min, K[N_STAGES, dyn.AUX_R])
        if y_new[1] <= 0.0 or K[N_STAGES, dyn.AUX_ZHIP] <= 0.0:
            status = FALLS
            break
        t += h
        for i in range(6):
            y[i] = y_new[i]
            f[i] = K[N_STAGES, i]
        dyn.step_pitch(p, y[2])
        g_old[:] = g_new
        h *= fac
    else:
        status = INTEGRATION_FAILED
    out[_F_CV] = (out[_TDV] - rv_min) / out[_TDV]
    out[_F_C] = (r0 - r_min) / r0
    out[_F_NRHS] = nfev
    return status


@jit
def make_workspace():
    """Scratch arrays of one stride, allocated once per batch."""
    K, F, tmp = workspace(6, dyn.N_AUX)  # K[12] also carries the event columns
    return K, F, tmp, np.empty(6), np.empty(6), np.empty(3), np.empty(3), np.empty(6), np.empty(
        dyn.N_PARAMS
    )


@jit
def fall_side(out, ws):
    """Where the stride that last filled ``out`` with workspace ``ws`` fell: +1 with its COM
    ahead of the toe (x > 0 at its last accepted stance step: it vaulted over the leg, as where
    alpha is below the strides with a symmetric stance), -1 behind it (alpha above), 0 if its
    stance did not fall."""
    if out[_F_OUTCOME] != FALLS:
        return 0
    return 1 if ws[7][0] > 0.0 else -1


@jit
def apex_map_point(apex, ctrl, phys, rtol, atol, t_max, out, ws):
    """One stride from apex (z, xdot, theta, thetadot) with controls ``ctrl`` (see CONTROLS).

    ``phys`` is (m, J, g, d_hip, r0, k). Fills ``out`` (N_FIELDS, NaN where not reached) and
    returns the status code.
    """
    out[:] = np.nan
    z_a, xd_a, th_a, thd_a = apex[0], apex[1], apex[2], apex[3]
    y, p = ws[7], ws[8]
    dyn.load_params(p, phys, ctrl)
    alpha = ctrl[dyn.C_ALPHA]
    g, d_hip, r0 = p[dyn.P_G], p[dyn.P_D], p[dyn.P_R0]

    t_td = dyn.touchdown_time(z_a, 0.0, th_a, thd_a, alpha, g, r0, d_hip)
    if t_td < 0.0:
        out[_F_OUTCOME] = NO_TOUCHDOWN
        return NO_TOUCHDOWN
    th_td = th_a + thd_a * t_td
    x_rel, z_rel = touchdown_com(alpha, th_td, r0, d_hip)
    x_toe = xd_a * t_td - x_rel
    y[0] = x_rel
    y[1] = z_a - 0.5 * g * t_td * t_td
    y[2] = th_td
    y[3] = xd_a
    y[4] = -g * t_td
    y[5] = thd_a
    out[_F_TDESC] = t_td
    out[_F_XTOE] = x_toe
    _store_state(out, _TD, y, x_toe)
    _store_virtual(out, _TDV, y)
    p[dyn.P_R0V] = out[_TDV]  # r0v := r_v at touchdown (NOTES §3)
    dyn.start_pitch(p, th_td, thd_a)
    fr_td = dyn.stance_accelerations(y, p, ws[0], _SCRATCH)
    out[_F_FRTD] = fr_td
    pulled = fr_td < -PULL_TOLERANCE * p[dyn.P_M] * g  # not round-off of F_r(td) = 0
    # A pulling leg at touchdown (F_r < 0) is flagged, but the stance is still integrated
    # (the template's motion is defined), so its states stay available, e.g. to alpha_n.
    outcome = _stance(y, p, x_toe, rtol, atol, t_max, out, ws[:7])
    if outcome == OK:
        zd_lo = out[_LO + 3]
        if zd_lo <= 0.0:
            outcome = LIFTOFF_DOWNWARD
        else:
            t_up, x_a, z_a, xd_a, th_a, thd_a = ascent(out[_LO + 0], out[_LO + 1], out[_LO + 2],
                                                       zd_lo, out[_LO + 4], out[_LO + 5],
                                                       g)  # eq. 5.29
            out[_F_TA] = t_up
            out[_APEX + 0] = x_a
            out[_APEX + 1] = z_a
            out[_APEX + 2] = xd_a
            out[_APEX + 3] = th_a
            out[_APEX + 4] = thd_a
    out[_F_OUTCOME] = outcome
    return PULL_AT_TOUCHDOWN if pulled else outcome


@jit
def stride_allowed(ctrl):
    """Whether a stride may run with the controls row ``ctrl``: a leg angle in (0, pi) and
    every control finite (``tslip.return_map.step``; ``tslip.lm``'s numerical residual)."""
    alpha = ctrl[dyn.C_ALPHA]
    return alpha > 0.0 and alpha < np.pi and np.all(np.isfinite(ctrl))


@jit
def allowed_rows(ctrl, ok):
    """ok[i] = ``stride_allowed(ctrl[i])``."""
    for i in range(ctrl.shape[0]):
        ok[i] = stride_allowed(ctrl[i])


@njit(**JIT_OPTIONS, nogil=True)  # no GIL: threads run row blocks side by side
def _batch(apex, ctrl, phys, rtol, atol, t_max, out, status):
    ws = make_workspace()
    for i in range(apex.shape[0]):
        status[i] = apex_map_point(apex[i], ctrl[i], phys, rtol, atol, t_max, out[i], ws)


def apex_map_batch(apex, controls, phys, tol: Tolerances = Tolerances(), threads: int = 1):
    """The numerical apex map over arrays of points.

    Parameters
    ----------
    apex : array (n, 4)
        Apex states (z, xdot, theta, thetadot), SI units and radians, x = 0.
    controls : array (n, N_CONTROLS)
        Columns ``CONTROLS``: model code (0 cpp, 1 embedded), alpha, kv, kv_d, damping, kp,
        kd, theta_ref.
    phys : array (6,)
        (m, J, g, d_hip, r0, k), e.g. ``Model.physical()``.
    tol : Tolerances
    threads : int
        Threads over contiguous row blocks (each row is independent, so the result is the
        same for any count).

    Returns
    -------
    out : array (n, N_FIELDS)
        Columns ``FIELDS``; NaN where a stage was not reached.
    status : array (n,) of int8
        Index into ``STATUS``.
    """
    apex = np.ascontiguousarray(np.atleast_2d(apex), dtype=np.float64)
    controls = np.ascontiguousarray(np.atleast_2d(controls), dtype=np.float64)
    n = apex.shape[0]
    if controls.shape[0] != n:
        controls = np.broadcast_to(controls, (n, controls.shape[1])).copy()
    out = np.empty((n, N_FIELDS))
    status = np.empty(n, dtype=np.int8)
    phys = np.asarray(phys, dtype=np.float64)
    in_threads(lambda b: _batch(apex[b], controls[b], phys, tol.rtol, tol.atol, tol.t_max,
                                out[b], status[b]), row_blocks(n, threads))
    return out, status


def controls_for(model, alpha, **given) -> np.ndarray:
    """A controls row (``CONTROLS``) for ``model`` (a ``tslip.Model``) at leg angle ``alpha``.

    Keyword arguments set other columns (kv, kv_d, damping, kp, kd, theta_ref); a missing or
    None one takes the model's value, and kv_d defaults to kv (no stiffness switch).
    """
    unknown = sorted(set(given) - set(CONTROLS[2:]))
    if unknown:
        raise TypeError(f"unknown control(s): {', '.join(unknown)}")
    row = np.empty(N_CONTROLS)
    row[dyn.C_MODEL] = model.code
    row[dyn.C_ALPHA] = alpha
    for name in CONTROLS[2:]:
        value = given.get(name)
        if value is None:
            value = given.get("kv") if name == "kv_d" else None
        if value is None:
            value = getattr(model, "kv" if name == "kv_d" else name)
        row[CONTROLS.index(name)] = value
    return row


def control_rows(model, n: int, **columns) -> np.ndarray:
    """n controls rows for ``model``; each keyword is a column of ``CONTROLS`` set to an array
    (or a scalar), the rest take the model's values (kv_d follows kv unless given)."""
    rows = np.tile(controls_for(model, 0.5 * np.pi), (n, 1))
    for name, value in columns.items():
        rows[:, CONTROLS.index(name)] = value
    if "kv" in columns and "kv_d" not in columns:
        rows[:, dyn.C_KV_D] = rows[:, dyn.C_KV]
    return rows


def apex_map(model, apex, alpha, tol: Tolerances = Tolerances(), **controls):
    """One stride of ``model`` from ``apex`` = (z, xdot, theta, thetadot).

    Returns ``(status_name, fields)`` with ``fields`` a dict keyed by ``FIELDS``.
    """
    out, status = apex_map_batch(
        np.asarray(apex, dtype=np.float64)[None, :],
        controls_for(model, alpha, **controls)[None, :],
        model.physical(),
        tol,
    )
    return STATUS[int(status[0])], dict(zip(FIELDS, out[0].tolist()))


@jit
def _stance_states(y, p, t0, times, rtol, atol, Y):
    """The stance from state ``y`` (toe frame) at ``t0``, at ``times`` (sorted, from t0) into
    the rows of ``Y``: the stance kernel's method (``rk_step``, its step control, the pitch
    kept by ``dyn.step_pitch`` as ``_stance`` keeps it) with its 7th-order dense output, from
    its own first step. Returns False when a step fails or the steps run out (the rows not
    reached are left as they were)."""
    K, F, tmp = workspace(_N, dyn.N_AUX)
    rhs = dyn.stance_rhs_events
    y = y.copy()
    y_new = np.empty(_N)
    f = np.empty(_N)
    rhs(t0, y, p, K, 0)
    f[:] = K[0, :_N]
    t, t_end, k = t0, times[-1], 0
    h = (t_end - t0) / 20.0
    rejected = False
    for _ in range(MAX_STEPS):
        while k < times.size and times[k] <= t:
            Y[k] = y
            k += 1
        if k == times.size:
            return True
        h = min(h, t_end - t)
        rk_step(rhs, t, y, f, h, p, K, y_new, tmp, _N)
        err = error_norm(K, h, y, y_new, rtol, atol, _N)
        fac = step_factor(err, rejected)
        rejected = not err < 1.0
        if rejected:  # a NaN error norm is a failed step too
            h *= fac
            if h < 1e-15:
                return False
            continue
        dense_build(rhs, t, y, y_new, h, p, K, F, tmp, _N)
        last = h >= t_end - t
        while k < times.size and (last or times[k] < t + h):
            dense_eval(F, y, min((times[k] - t) / h, 1.0), tmp, _N)
            Y[k] = tmp
            k += 1
        t = t_end if last else t + h
        y[:] = y_new
        f[:] = K[N_STAGES, :_N]
        dyn.step_pitch(p, y[2])
        h *= fac
    return False


def stance_samples(model, apex, alpha, n=200, tol: Tolerances = Tolerances(), **controls):
    """States along the integrated stance of one stride, touchdown to liftoff.

    Returns ``(status, t, Y, fields)``: n times from touchdown, the stance states Y (n, 6) in the
    toe frame (x, z, theta, xdot, zdot, thetadot), and the stride's ``apex_map`` fields.

    The stride's events come from the compiled map (``apex_map``, with ``tol``); the states in
    between are integrated again from its touchdown state by the stance kernel's method and
    dense output (``_stance_states``, rtol 1e-11, atol 1e-13; its own first step), in two legs
    around the bottom event, where a stiffness switch (kv_d != kv) acts. (Compiled, and not
    scipy's ``solve_ivp`` on the compiled equations: importing ``scipy.integrate`` alone costs
    a report about 0.5 s.)
    """
    from .dynamics import P_KV, P_KV_D, param_vector

    status, f = apex_map(model, apex, alpha, tol, **controls)
    if not np.isfinite(f["t_stance"]):
        return status, None, None, f
    ctrl = controls_for(model, alpha, **controls)
    y = np.array([f["td_x"] - f["x_toe"], f["td_z"], f["td_theta"], f["td_xd"], f["td_zd"],
                  f["td_thetadot"]])
    p = param_vector(model.physical(), ctrl, r0v=f["td_rv"])
    t = np.linspace(0.0, f["t_stance"], n)
    Y = np.full((n, 6), np.nan)
    if n == 0:
        return status, t, Y, f
    # k_v,c -> k_v,d at the bottom, as the map reads kv_d (``load_params``: a non-positive or
    # NaN kv_d is no switch)
    switched = model.name == "embedded" and p[P_KV_D] != p[P_KV]
    t_b = f["t_bottom"] if switched else t[-1]
    legs = [(0.0, t_b, p)]
    if t_b < t[-1]:
        p_d = p.copy()
        p_d[P_KV] = p[P_KV_D]
        legs.append((t_b, t[-1], p_d))
    for t0, t1, pk in legs:
        at = np.flatnonzero((t >= t0) & (t <= t1))
        times = np.concatenate([t[at], [t1]]) if len(at) == 0 or t[at[-1]] < t1 else t[at]
        out = np.full((len(times), 6), np.nan)  # NaN where a step failed
        dyn.start_pitch(pk, y[2], y[5])
        _stance_states(y, pk, t0, times, 1e-11, 1e-13, out)
        Y[at] = out[:len(at)]
        y = out[-1]
    return status, t, Y, f
