"""The numerical apex-to-apex return map: the ground truth (thesis 3.2, 5.4, NOTES §3).

From an apex state X = (z, xdot, theta, thetadot) at x = 0 and the stance controls, one stride
is: the exact ballistic descent to touchdown (root of eq. 5.26, pitch rotating at thetadot),
the stance integrated by the compiled DOP853 with located bottom and liftoff events, and the
closed-form ascent to the next apex (eq. 5.29).

Liftoff is the first downward zero crossing of the vertical ground reaction force after the
bottom event (rdot_v >= 0) (NOTES §3). x is in the world frame, with the starting apex at x = 0.

The stances of a batch run four at a time, each step of all four at once in vector registers
(``tslip.lanes``, ``run_rows``); a stride is the same bit for bit in any lane and alone
(``apex_map_point``, whose stance takes the scalar step, ``_stance``). The step of a stance is
cut into ``stance_next`` (its size), the step itself, and ``stance_after`` (acceptance, events,
the next size), with the stance's scalars in a tuple (``STANCE_STATE``).

``apex_map_batch`` is the array API the later stages use; ``apex_map`` wraps one point.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.cpython.unsafe.tuple import tuple_setitem

from . import dynamics as dyn
from . import lanes
from .dynamics import CONTROLS, N_CONTROLS
from .geometry import (
    JIT_OPTIONS,
    ascent,
    cartesian_to_virtual,
    grad_r,
    hip_position,
    inline,
    jit,
    leg_length,
    natural_frequency,
    touchdown_com,
)
from .integrator import (
    INTERPOLATOR_POWER,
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


#: The scalars of a stance in progress, a tuple of floats by these names (``_set`` makes the
#: next one; ``run_rows`` keeps each lane's as a row of an array between steps).
STANCE_STATE = ("t", "h", "steps", "nfev", "rv_min", "r_min", "bottom", "switch", "rejected",
                "status", "x_toe")
(S_T, S_H, S_STEPS, S_NFEV, S_RV_MIN, S_R_MIN, S_BOTTOM, S_SWITCH, S_REJECTED, S_STATUS,
 S_XTOE) = range(len(STANCE_STATE))
N_STANCE_STATE = len(STANCE_STATE)
_set = tuple_setitem  # the state with one entry replaced (a tuple stays in registers)


@inline
def stance_begin(y, p, x_toe, K, f, g_old):
    """The start of a stance from touchdown state y (toe frame): f and the event values, and
    the stance's state (``STANCE_STATE``) with the first step's size."""
    _begin(0.0, y, p, K, f, g_old)
    embedded = p[dyn.P_MODEL] == dyn.MODEL_EMBEDDED
    h = 0.2 / natural_frequency(p[dyn.P_KV] if embedded else p[dyn.P_K], p[dyn.P_M])
    switch = 1.0 if embedded and p[dyn.P_KV_D] != p[dyn.P_KV] else 0.0
    return (0.0, h, 0.0, 1.0, np.sqrt(y[0] * y[0] + y[1] * y[1]), p[dyn.P_R0], 0.0, switch,
            0.0, float(NO_LIFTOFF), x_toe)


@inline
def stance_next(st, t_max):
    """(go, state): whether the stance takes another step (of size state[S_H], cut at t_max);
    if not, it has ended, at t_max (no_liftoff) or after MAX_STEPS steps, accepted or not."""
    if st[S_STEPS] >= MAX_STEPS:
        return False, _set(st, S_STATUS, float(INTEGRATION_FAILED))
    if st[S_T] >= t_max:
        return False, st
    st = _set(st, S_STEPS, st[S_STEPS] + 1.0)
    return True, _set(st, S_H, min(st[S_H], t_max - st[S_T]))


@inline
def stance_after(err, y, y_new, f, p, K, F, tmp, g_old, g_new, st, out):
    """(done, state) after a step of size st[S_H] from (st[S_T], y) with error norm ``err``
    (K and y_new filled, K[12] with the event columns of ``dyn.stance_rhs_events``): the
    step's acceptance, its events (bottom, minimum leg length, liftoff, located on the dense
    output) and the next step's size. done when the stance has ended (its status in
    state[S_STATUS]).
    """
    rhs = dyn.stance_rhs_events
    st = _set(st, S_NFEV, st[S_NFEV] + N_STAGES)
    t, h = st[S_T], st[S_H]
    fac = step_factor(err, st[S_REJECTED] != 0.0)
    if not err < 1.0:  # a NaN error norm is a failed step too
        h *= fac
        st = _set(_set(st, S_REJECTED, 1.0), S_H, h)
        if h < 1e-15:
            return True, _set(st, S_STATUS, float(INTEGRATION_FAILED))
        return False, st
    st = _set(st, S_REJECTED, 0.0)
    x_toe = st[S_XTOE]
    rv_min, r_min = st[S_RV_MIN], st[S_R_MIN]
    rv_new = np.sqrt(y_new[0] * y_new[0] + y_new[1] * y_new[1])
    g_new[0] = (y_new[0] * y_new[3] + y_new[1] * y_new[4]) / rv_new  # rdot_v
    g_new[1] = K[N_STAGES, dyn.AUX_RDOT]
    g_new[2] = _vertical_grf(p, K, N_STAGES)
    hit_b = st[S_BOTTOM] == 0.0 and g_old[0] < 0.0 <= g_new[0]
    hit_r = g_old[1] < 0.0 <= g_new[1]
    hit_lo = g_old[2] > 0.0 >= g_new[2]
    if hit_b or hit_r or hit_lo:
        dense_build(rhs, t, y, y_new, h, p, K, F, tmp, _N)
        st = _set(st, S_NFEV, st[S_NFEV] + 3.0)
        if hit_b:
            s = _locate(_EV_BOTTOM, F, y, p, g_old[0], g_new[0], tmp, K)
            st = _set(st, S_BOTTOM, 1.0)
            out[_F_TB] = t + s * h
            _store_state(out, _B, tmp, x_toe)
            rv_min = min(rv_min, np.sqrt(tmp[0] * tmp[0] + tmp[1] * tmp[1]))
            st = _set(st, S_RV_MIN, rv_min)
            if st[S_SWITCH] != 0.0:
                # k_v,c -> k_v,d at the bottom: the right-hand side jumps, so the step is cut
                # there and the integration restarts from the bottom state.
                y_new[:] = tmp
                r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
                if hit_r and _locate(_EV_LEG, F, y, p, g_old[1], g_new[1], tmp, K) < s:
                    r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
                p[dyn.P_KV] = p[dyn.P_KV_D]
                t = out[_F_TB]
                y[:] = y_new
                dyn.step_pitch(p, y[2])
                _begin(t, y, p, K, f, g_old)
                g_old[_EV_BOTTOM] = 0.0  # at the bottom event itself
                st = _set(_set(_set(st, S_R_MIN, r_min), S_SWITCH, 0.0), S_T, t)
                return False, _set(st, S_NFEV, st[S_NFEV] + 1.0)
        if hit_r:
            _locate(_EV_LEG, F, y, p, g_old[1], g_new[1], tmp, K)
            r_min = min(r_min, leg_length(tmp[0], tmp[1], tmp[2], p[dyn.P_D]))
            st = _set(st, S_R_MIN, r_min)
        if hit_lo:
            s = _locate(_EV_LIFTOFF, F, y, p, g_old[2], g_new[2], tmp, K)
            if _event_value(_EV_BOTTOM, tmp, p, K) >= 0.0:
                out[_F_TS] = t + s * h
                _store_state(out, _LO, tmp, x_toe)
                _store_virtual(out, _LOV, tmp)
                return True, _set(st, S_STATUS, float(OK))
    st = _set(st, S_RV_MIN, min(rv_min, rv_new))
    st = _set(st, S_R_MIN, min(r_min, K[N_STAGES, dyn.AUX_R]))
    if y_new[1] <= 0.0 or K[N_STAGES, dyn.AUX_ZHIP] <= 0.0:
        return True, _set(st, S_STATUS, float(FALLS))
    for i in range(6):
        y[i] = y_new[i]
        f[i] = K[N_STAGES, i]
    dyn.step_pitch(p, y[2])
    g_old[:] = g_new
    return False, _set(_set(st, S_T, t + h), S_H, h * fac)


@inline
def stance_end(out, st, p):
    """The stance's compressions and right-hand-side count into out, then the ascent
    (``stride_finish``); returns the stride's status."""
    r0 = p[dyn.P_R0]
    out[_F_CV] = (out[_TDV] - st[S_RV_MIN]) / out[_TDV]
    out[_F_C] = (r0 - st[S_R_MIN]) / r0
    out[_F_NRHS] = st[S_NFEV]
    return stride_finish(int(st[S_STATUS]), out, p)


@jit
def make_workspace():
    """Scratch arrays of strides, allocated once: those of one stance integrated alone (the
    stages K, dense output, scratch, y_new, f, event values, y, p; ``apex_map_point``, and a
    lane's step taken again the scalar way), then the lanes' (``run_rows``: their buffer
    (``tslip.lanes``), each lane's dense output, scratch, event values and stance state, the row
    in each lane)."""
    K, F, tmp = workspace(_N, dyn.N_AUX)  # K[12] also carries the event columns
    n_lanes = lanes.LANES
    return (K, F, tmp, np.empty(_N), np.empty(_N), np.empty(3), np.empty(3), np.empty(_N),
            np.empty(dyn.N_PARAMS), lanes.buffer(), np.empty((n_lanes, INTERPOLATOR_POWER, _N)),
            np.empty((n_lanes, _N)), np.empty((n_lanes, 3)), np.empty((n_lanes, 3)),
            np.zeros((n_lanes, N_STANCE_STATE)), np.full(n_lanes, -1))


@jit
def fall_side(out, ws):
    """Where the stride that last filled ``out`` with workspace ``ws`` (``apex_map_point``)
    fell: +1 with its COM ahead of the toe (x > 0 at its last accepted stance step: it vaulted
    over the leg, as where alpha is below the strides with a symmetric stance), -1 behind it
    (alpha above), 0 if its stance did not fall."""
    if out[_F_OUTCOME] != FALLS:
        return 0
    return 1 if ws[7][0] > 0.0 else -1


@jit
def stride_touchdown(apex, ctrl, phys, out, y, p, K):
    """A stride's flight to touchdown from apex (z, xdot, theta, thetadot) with controls
    ``ctrl``: out filled with NaN and the touchdown fields, y the touchdown state (toe frame),
    p the stance's parameters. Returns False if the leg never touches down (out's outcome
    no_touchdown)."""
    out[:] = np.nan
    z_a, xd_a, th_a, thd_a = apex[0], apex[1], apex[2], apex[3]
    dyn.load_params(p, phys, ctrl)
    alpha = ctrl[dyn.C_ALPHA]
    g, d_hip, r0 = p[dyn.P_G], p[dyn.P_D], p[dyn.P_R0]

    t_td = dyn.touchdown_time(z_a, 0.0, th_a, thd_a, alpha, g, r0, d_hip)
    if t_td < 0.0:
        out[_F_OUTCOME] = NO_TOUCHDOWN
        return False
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
    out[_F_FRTD] = dyn.stance_accelerations(y, p, K, _SCRATCH)
    return True


@jit
def stride_finish(outcome, out, p):
    """The ascent to the next apex after a stance that ended with ``outcome`` (eq. 5.29);
    returns the stride's status."""
    if outcome == OK:
        zd_lo = out[_LO + 3]
        if zd_lo <= 0.0:
            outcome = LIFTOFF_DOWNWARD
        else:
            t_up, x_a, z_a, xd_a, th_a, thd_a = ascent(out[_LO + 0], out[_LO + 1], out[_LO + 2],
                                                       zd_lo, out[_LO + 4], out[_LO + 5],
                                                       p[dyn.P_G])  # eq. 5.29
            out[_F_TA] = t_up
            out[_APEX + 0] = x_a
            out[_APEX + 1] = z_a
            out[_APEX + 2] = xd_a
            out[_APEX + 3] = th_a
            out[_APEX + 4] = thd_a
    out[_F_OUTCOME] = outcome
    # A pulling leg at touchdown (F_r < 0) is flagged, but the stance is still integrated
    # (the template's motion is defined), so its states stay available, e.g. to alpha_n.
    pulled = out[_F_FRTD] < -PULL_TOLERANCE * p[dyn.P_M] * p[dyn.P_G]  # not round-off of 0
    return PULL_AT_TOUCHDOWN if pulled else outcome


@jit
def _stance(y, p, x_toe, rtol, atol, t_max, out, ws):
    """Integrate one stance alone from touchdown state y (toe frame), then the ascent: the
    scalar step (``rk_step``, ``error_norm``) where ``run_rows`` takes the lanes' (the same
    bits; alone, a stride runs faster so than in one of four lanes). Fills out, returns the
    stride's status."""
    K, F, tmp, y_new, f, g_old, g_new = ws[:7]
    st = stance_begin(y, p, x_toe, K, f, g_old)
    while True:
        go, st = stance_next(st, t_max)
        if not go:
            break
        h = st[S_H]
        rk_step(dyn.stance_rhs_events, st[S_T], y, f, h, p, K, y_new, tmp, _N)
        done, st = stance_after(error_norm(K, h, y, y_new, rtol, atol, _N), y, y_new, f, p,
                                K, F, tmp, g_old, g_new, st, out)
        if done:
            break
    return stance_end(out, st, p)


@jit
def apex_map_point(apex, ctrl, phys, rtol, atol, t_max, out, ws):
    """One stride from apex (z, xdot, theta, thetadot) with controls ``ctrl`` (see CONTROLS).

    ``phys`` is (m, J, g, d_hip, r0, k), ``ws`` from ``make_workspace``. Fills ``out``
    (N_FIELDS, NaN where not reached) and returns the status code: the stride ``run_rows``
    gives in any lane, bit for bit.
    """
    y, p = ws[7], ws[8]
    if not stride_touchdown(apex, ctrl, phys, out, y, p, ws[0]):
        return NO_TOUCHDOWN
    return _stance(y, p, out[_F_XTOE], rtol, atol, t_max, out, ws)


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


_NO_STATE = (0.0,) * N_STANCE_STATE


@inline
def _row_state(S, l):
    """Lane l's stance state from its row of S."""
    st = _NO_STATE
    for k in range(N_STANCE_STATE):
        st = _set(st, k, S[l, k])
    return st


@inline
def _keep_state(S, l, st):
    for k in range(N_STANCE_STATE):
        S[l, k] = st[k]


@njit(**JIT_OPTIONS, nogil=True)  # no GIL: threads run row blocks side by side
def run_rows(apex, ctrl, phys, rtol, atol, t_max, rows, cpp, out, status, ws):
    """The strides of ``rows`` of apex (z, xdot, theta, thetadot) and controls, all of one model
    (``cpp`` or not), into ``out`` and ``status``: the descent to touchdown, the stance and the
    ascent (eq. 5.29). The stances run ``LANES`` at a time (``tslip.lanes``), each step of all
    lanes at once; a lane whose stance ends takes the next row. A stride is the same bit for
    bit in any lane, beside any others.

    The last stage of every step (K[12], the right-hand side at y_new) also carries the leg
    length and its rate (from the lanes' step) and the hip height (set here), so the per-step
    event checks need no further evaluation of the leg geometry.
    """
    K_c, _, _, yn_c, f_c, _, _, y_c, p_c, W, F, TMP, G_OLD, G_NEW, S, row_of = ws
    n_lanes = lanes.LANES
    K, Y, Y_NEW, FY, P, H, ERR, SERIES = lanes.views(W)
    row_of[:] = -1
    taken = 0
    while True:
        # every lane with a stance that takes a step: a stance that has ended is finished
        # and the lane takes the next row that reaches touchdown
        busy = 0
        for l in range(n_lanes):
            k_l, y_l, f_l, p_l = K[:, :, l], Y[:, l], FY[:, l], P[:, l]
            while True:
                i = row_of[l]
                if i >= 0:
                    go, st = stance_next(_row_state(S, l), t_max)
                    _keep_state(S, l, st)
                    if go:
                        break
                    status[i] = stance_end(out[i], st, p_l)
                    row_of[l] = -1
                if taken == rows.size:
                    break
                i = rows[taken]
                taken += 1
                if stride_touchdown(apex[i], ctrl[i], phys, out[i], y_l, p_l, k_l):
                    _keep_state(S, l, stance_begin(y_l, p_l, out[i, _F_XTOE], k_l, f_l, G_OLD[l]))
                    row_of[l] = i
                else:
                    status[i] = NO_TOUCHDOWN
            H[l] = S[l, S_H] if row_of[l] >= 0 else 0.0
            busy += row_of[l] >= 0
        if busy == 0:
            return
        lanes.steps(W, cpp, rtol, atol)
        for l in range(n_lanes):
            i = row_of[l]
            if i < 0:
                continue
            k_l, y_l, yn_l, f_l, p_l = K[:, :, l], Y[:, l], Y_NEW[:, l], FY[:, l], P[:, l]
            st = _row_state(S, l)
            h = st[S_H]
            if SERIES[l] == 1.0:
                err = ERR[l]
                k_l[N_STAGES, dyn.AUX_ZHIP] = hip_position(yn_l[0], yn_l[1], yn_l[2],
                                                           p_l[dyn.P_D])[1]
            else:  # a stage's pitch outside the series: the step as apex_map_point takes it
                # (on contiguous copies: the step compiled for the one-point kernel)
                y_c[:] = y_l
                f_c[:] = f_l
                p_c[:] = p_l
                rk_step(dyn.stance_rhs_events, st[S_T], y_c, f_c, h, p_c, K_c, yn_c, TMP[l], _N)
                k_l[:N_STAGES + 1] = K_c[:N_STAGES + 1]
                yn_l[:] = yn_c
                err = error_norm(K_c, h, y_c, yn_c, rtol, atol, _N)
            done, st = stance_after(err, y_l, yn_l, f_l, p_l, k_l, F[l], TMP[l], G_OLD[l],
                                    G_NEW[l], st, out[i])
            _keep_state(S, l, st)
            if done:
                status[i] = stance_end(out[i], st, p_l)
                row_of[l] = -1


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
    cpp = controls[:, dyn.C_MODEL] == dyn.MODEL_CPP  # the rest runs as embedded (stance_terms)

    def block(b):
        ws = make_workspace()
        for model in (True, False):
            rows = b.start + np.flatnonzero(cpp[b] == model)
            if rows.size:
                run_rows(apex, controls, phys, tol.rtol, tol.atol, tol.t_max, rows, model, out,
                         status, ws)

    in_threads(block, row_blocks(n, threads))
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
    kept by ``dyn.step_pitch`` as ``stance_after`` keeps it) with its 7th-order dense output, from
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
