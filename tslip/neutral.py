"""The neutral touchdown angle alpha_n (eq. 6.2, NOTES §3).

``symmetric``: the alpha that makes the numerically integrated stance symmetric,
theta_v,lo = -theta_v,td, for a given apex state and k_v, by root finding on the compiled
apex map. Strides whose template leg pulls at touchdown count here: their stance is
well defined, and at the thesis' fixed point the symmetric stride sits on that boundary.
``fixed``: one angle for every point. A point with no neutral angle gets NaN (and its own
status in the sweep).

Each evaluation of the asymmetry is one stride, so the search is the cost. A point whose
neighbours in the batch (the same inputs but for theta or k_v, solved earlier) have a neutral
angle starts from their extrapolated root and slope and takes two or three secant steps
(``_seeded``); one without such neighbours, or whose seeded search leaves the neighbourhood
of the seed or meets a stride without a symmetric stance, takes the search of the point alone
(``neutral_angle``: a bracket from the SLIP estimate, else a scan of its strides, bisected on
the side of the toe where they fall, or taken node by node where that side is unknown), which
also decides that a point has no neutral angle.
Both stop at the same tolerances, so the angle does not depend on the route beyond them.
Which points have one can depend on the route (the chunking, the order of the batch) where a
seed reaches a root that the point's own search does not: measured over the 210,000 heads of
Table 6.1, 9 heads, each with its strides with a symmetric stance spanning less than the
scan's SCAN_STEP of alpha.
"""

from __future__ import annotations

import numpy as np

from .dynamics import C_ALPHA, C_KV, C_KV_D, P_M, P_R0
from .geometry import jit, natural_frequency
from .integrator import illinois_update
from .stride import (
    FIELD,
    LIFTOFF_DOWNWARD,
    N_FIELDS,
    OK,
    PULL_AT_TOUCHDOWN,
    apex_map_point,
    fall_side,
    make_workspace,
)

_TD_THV = FIELD["td_thv"]
_LO_THV = FIELD["lo_thv"]
STEP = 0.04  # rad, bracket search step
MAX_STEPS = 20
#: Where a step lands on a stride without a symmetric stance, or where |asymmetry| grows, the
#: bracket search halves it, up to this many times (to STEP / 2**5 = 1.25 mrad), before it
#: gives up. At xd_a = 8 m/s the strides with a symmetric stance may span only a few mrad of
#: alpha, with the root near the lower end: a full step past the root lands outside.
MAX_HALVINGS = 5
#: The seed, then (where its stride has no symmetric stance) the strides this many STEPs away.
SEED_OFFSETS = np.array([0.0, 1.0, -1.0, 2.0, -2.0])
#: The fallback scan (``_scan``, ``_scan_nodes``): nodes SCAN_STEP apart, SCAN_NODES either side of
#: a_slip + SCAN_CENTRE (rad), and at most SCAN_TRIES bracketed searches from them.
SCAN_STEP = 0.005
SCAN_CENTRE = -0.22
SCAN_NODES = 28
SCAN_TRIES = 3
# Stop when alpha moves less than XTOL or |asymmetry| < FTOL (rad): both sit just above the
# noise of the integrated asymmetry at the default tolerances.
XTOL = 1e-11
FTOL = 1e-11
ALPHA_MIN = np.deg2rad(60.0)
ALPHA_MAX = np.deg2rad(170.0)
#: The seeded secant gives up (and the point's own search takes over) when it moves further than
#: this from its seed (rad), or after SEEDED_ITERATIONS strides.
SEEDED_RADIUS = 0.02
SEEDED_ITERATIONS = 6
#: Bound on |f'' / (2 f')| of the asymmetry near its root (measured: below 2.4 over the Table 6.1
#: grid), for the secant's error estimate e_(k+1) ~ C e_k e_(k-1).
CURVATURE = 5.0
#: Columns of the predictor arrays: up to three earlier points and their extrapolation weights.
N_NODES = 3


@jit
def _asymmetry(alpha, apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    ctrl[C_ALPHA] = alpha
    count[0] += 1
    status = apex_map_point(apex, ctrl, phys, rtol, atol, t_max, out, ws)
    if status != OK and status != LIFTOFF_DOWNWARD and status != PULL_AT_TOUCHDOWN:
        return np.nan
    return out[_LO_THV] + out[_TD_THV]


@jit
def _bracket(a0, f0, apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    """The root reached from a stride with a symmetric stance at ``a0`` (asymmetry ``f0``), and
    the slope there (from the last two strides); NaN if none.

    The bracket grows in steps of STEP rad downhill in |asymmetry| (the other way if the first
    step goes uphill), halving a step that lands on a stride without a symmetric stance or,
    after that, uphill (MAX_HALVINGS; the step does not grow again); then the Illinois method
    refines it (XTOL, FTOL). Where the old bracketed search found a root, this takes the same
    strides (the halvings and turns it adds are all where that one gave up).
    """
    if f0 == 0.0:
        return a0, np.nan
    # the asymmetry grows with alpha: step against its sign until it changes
    direction = -1.0 if f0 > 0.0 else 1.0
    a1, f1 = a0, f0
    step = STEP
    halvings = 0
    may_turn = True  # until the first move or turn
    found = False
    for _ in range(MAX_STEPS + MAX_HALVINGS + 1):  # moves, halvings and the one turn
        a1 = a0 + direction * step
        if a1 < ALPHA_MIN or a1 > ALPHA_MAX:
            return np.nan, np.nan
        f1 = _asymmetry(a1, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        symmetric = not np.isnan(f1)
        if symmetric and ((f1 > 0.0) != (f0 > 0.0) or f1 == 0.0):
            found = True
            break
        if not symmetric or abs(f1) > abs(f0):
            if symmetric and may_turn:  # uphill from the start: the other way, once
                direction = -direction
                may_turn = False
                continue
            # past the strides with a symmetric stance, or where the asymmetry turns: a shorter
            # step (until MAX_HALVINGS)
            if halvings == MAX_HALVINGS:
                return np.nan, np.nan
            halvings += 1
            step *= 0.5
            continue
        a0, f0 = a1, f1
        may_turn = False
    if not found:
        return np.nan, np.nan
    lo, hi, flo, fhi = a0, a1, f0, f1
    xa, fa, xb, fb = a0, f0, a1, f1  # the last two strides, for the slope
    side = 0
    x = hi
    x_prev = np.inf
    for _ in range(60):
        x = (lo * fhi - hi * flo) / (fhi - flo)
        if abs(x - x_prev) < XTOL:
            break
        x_prev = x
        fx = _asymmetry(x, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        if np.isnan(fx):
            return np.nan, np.nan
        xa, fa, xb, fb = xb, fb, x, fx
        if abs(fx) < FTOL:
            break
        lo, hi, flo, fhi, side = illinois_update(lo, hi, flo, fhi, x, fx, side)
    return x, (fb - fa) / (xb - xa)


@jit
def neutral_angle(apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    """alpha with theta_v,lo + theta_v,td = 0 for one apex state, or NaN; and the slope of the
    asymmetry there. ``count[0]`` counts the strides. It depends on this point alone.

    The seed is the SLIP estimate theta_v,td ~ xd pi / (2 w0 r0). From it (or, if its stride
    has no symmetric stance, from the first of SEED_OFFSETS that has one) ``_bracket`` looks
    for the root. If that fails, the point's strides are scanned (``_scan``).
    """
    w0 = natural_frequency(ctrl[C_KV], phys[P_M])
    a_slip = 0.5 * np.pi + apex[1] * np.pi / (2.0 * w0 * phys[P_R0])
    a_slip = min(max(a_slip, ALPHA_MIN), ALPHA_MAX)
    a, s = _bracket_first(a_slip + SEED_OFFSETS * STEP, 1, apex, ctrl, phys, rtol, atol, t_max,
                          out, ws, count)
    if np.isfinite(a):
        return a, s
    return _scan(a_slip, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)


@jit
def _bracket_first(starts, tries, apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    """``_bracket`` from each alpha of ``starts`` in turn whose stride has a symmetric stance,
    until one finds a root, (alpha, slope), or ``tries`` of them have failed, NaN."""
    for a0 in starts:
        if tries <= 0:
            break
        f0 = _asymmetry(a0, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        if np.isnan(f0):
            continue
        a, s = _bracket(a0, f0, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        if np.isfinite(a):
            return a, s
        tries -= 1
    return np.nan, np.nan


@jit
def _scan_nodes(a_slip):
    """The fallback's nodes, ascending: SCAN_STEP rad apart, SCAN_NODES either side of
    a_slip + SCAN_CENTRE, within [ALPHA_MIN, ALPHA_MAX]; (nodes, their steps from the centre).

    At high speed and low k_v the strides with a symmetric stance form a window only 1-170 mrad
    wide, with its root 0.13-0.30 rad below the SLIP estimate (Table 6.1, xd_a >= 4 m/s), which
    the steps from the seed miss. A window narrower than SCAN_STEP may escape the scan.
    """
    steps = np.arange(-SCAN_NODES, SCAN_NODES + 1.0)
    nodes = a_slip + SCAN_CENTRE + SCAN_STEP * steps
    keep = (nodes >= ALPHA_MIN) & (nodes <= ALPHA_MAX)
    return nodes[keep], steps[keep]


@jit
def _scan(a_slip, apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    """The root from the scan's nodes (``_scan_nodes``), (alpha, slope), or NaN.

    Where the strides around the window of symmetric stances fall, below it the body vaults
    over the leg and falls ahead of the toe, above it it falls behind. So the scan bisects the
    nodes on that side, from the middle, while its strides fall. Two neighbouring nodes, the
    lower falling ahead and the upper behind, leave no node in a window: NaN. A node with a
    symmetric stance starts ``_bracket``, then the nodes around it do (``_nearest_first``,
    SCAN_TRIES in all). A stride that fails otherwise (no touchdown, no liftoff), or a
    bisection that ends at an end of the nodes (every stride it took fell on one side), leaves
    the side unknown: then every node is taken in turn, outward from a_slip + SCAN_CENTRE
    (above before below), as the scan did before it bisected. Over the heads of Table 6.1
    that reach the scan, the two give the same decisions (measured: none differs, for either
    model); where windows and falls interleave, one the bisection passes over can escape it.
    """
    nodes, steps = _scan_nodes(a_slip)
    taken = np.zeros(nodes.size, dtype=np.bool_)  # nodes whose stride the bisection took
    lo, hi = -1, nodes.size  # the nodes at or below lo fall ahead of the toe, from hi behind
    while hi - lo > 1:
        mid = (lo + hi) // 2
        taken[mid] = True
        f0 = _asymmetry(nodes[mid], apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        if not np.isnan(f0):
            a, s = _bracket(nodes[mid], f0, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
            if np.isfinite(a):
                return a, s
            around = _nearest_first(np.arange(nodes.size) - float(mid))[1:]  # but mid
            return _bracket_first(nodes[around], SCAN_TRIES - 1, apex, ctrl, phys, rtol, atol,
                                  t_max, out, ws, count)
        side = fall_side(out, ws)
        if side == 0:  # not a fall
            break
        if side > 0:
            lo = mid
        else:
            hi = mid
    if lo >= 0 and hi < nodes.size and hi - lo == 1:
        return np.nan, np.nan
    order = _nearest_first(steps)
    # the nodes taken had no symmetric stance, so taking them again would change nothing
    return _bracket_first(nodes[order[~taken[order]]], SCAN_TRIES, apex, ctrl, phys, rtol, atol,
                          t_max, out, ws, count)


@jit
def _nearest_first(steps):
    """The order of nodes ``steps`` (float) SCAN_STEPs from a point: 0, +1, -1, +2, -2, ...
    (nearest first, the one above before the one below)."""
    return np.argsort(2.0 * np.abs(steps) - (steps > 0.0))


@jit
def _seeded(a0, slope, apex, ctrl, phys, rtol, atol, t_max, out, ws, count):
    """Secant iteration from a predicted root ``a0`` and slope; (alpha, slope) or NaN.

    The first step is a Newton step with the predicted slope. A secant iterate
    a_(k+1) is returned once its estimated error C |a_(k+1) - a_k| |a_(k+1) - a_(k-1)| is
    below XTOL, or, as in ``_bracket``, once |asymmetry| < FTOL or alpha moves less than
    XTOL. NaN (give up) when a stride has no symmetric stance, the iterate leaves
    SEEDED_RADIUS around the seed, or SEEDED_ITERATIONS strides do not converge.
    """
    xa = a0
    fa = _asymmetry(xa, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
    if np.isnan(fa):
        return np.nan, np.nan
    if abs(fa) < FTOL:
        return xa, slope
    xb = xa - fa / slope
    for _ in range(SEEDED_ITERATIONS - 1):
        if not abs(xb - a0) <= SEEDED_RADIUS:
            return np.nan, np.nan
        fb = _asymmetry(xb, apex, ctrl, phys, rtol, atol, t_max, out, ws, count)
        if np.isnan(fb):
            return np.nan, np.nan
        if abs(fb) < FTOL:
            return xb, slope
        slope = (fb - fa) / (xb - xa)
        if not slope > 0.0:  # the asymmetry grows with alpha near a neutral angle
            return np.nan, np.nan
        x = xb - fb / slope
        if abs(x - xb) < XTOL or CURVATURE * abs(x - xb) * abs(x - xa) < XTOL:
            return x, slope
        xa, fa, xb = xb, fb, x
    return np.nan, np.nan


@jit
def _predict(nodes, weights, alpha_n, slope):
    """Extrapolated root and slope from earlier points (index -1: no node); NaN if none."""
    a = 0.0
    s = 0.0
    used = 0
    for k in range(nodes.size):
        j = nodes[k]
        if j < 0:
            continue
        a += weights[k] * alpha_n[j]
        s += weights[k] * slope[j]
        used += 1
    if used == 0:
        return np.nan, np.nan
    return a, s


@jit
def _neutral_batch(apex, ctrl, phys, rtol, atol, t_max, nodes, weights, alpha_n, slope, count):
    ws = make_workspace()
    out = np.empty(N_FIELDS)
    c = np.empty(ctrl.shape[1])
    for i in range(apex.shape[0]):
        a = np.nan
        for k in range(nodes.shape[1]):  # the predictors, best first
            seed, s = _predict(nodes[i, k], weights[i, k], alpha_n, slope)
            if np.isfinite(seed) and s > 0.0:
                c[:] = ctrl[i]
                a, s = _seeded(seed, s, apex[i], c, phys, rtol, atol, t_max, out, ws, count)
                break
        if not np.isfinite(a):
            c[:] = ctrl[i]
            a, s = neutral_angle(apex[i], c, phys, rtol, atol, t_max, out, ws, count)
        alpha_n[i] = a
        slope[i] = s


def _lagrange(v, nodes):
    """Weights of the polynomial through ``nodes`` (n, m) evaluated at v (n,); NaN where two
    nodes coincide."""
    n, m = nodes.shape
    w = np.ones((n, m))
    for k in range(m):
        for j in range(m):
            if j != k:
                with np.errstate(divide="ignore", invalid="ignore"):
                    w[:, k] *= (v - nodes[:, j]) / (nodes[:, k] - nodes[:, j])
    return w


def _predecessors(keys, v, order):
    """For each row, the last ``order`` earlier rows with the same ``keys`` (-1 where fewer)."""
    n = len(v)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    by_group = np.lexsort((np.arange(n), group))  # rows of each group in their batch order
    prev = np.full((n, order), -1, dtype=np.int64)
    for k in range(1, order + 1):
        same = np.zeros(n, dtype=bool)
        same[k:] = group[by_group[k:]] == group[by_group[:-k]]
        prev[by_group[same], k - 1] = by_group[:-k][same[k:]]
    return prev


def _predictors(apex, controls):
    """Up to two predictors of each point's root from earlier points of the batch, best first.

    Over Table 6.1, alpha_n is nearly linear in theta (second differences ~1e-5 rad) and
    smooth in k_v: the predictors are, in this order, a line through the two previous points
    that differ only in theta, a parabola (else a line) through the previous ones that differ
    only in k_v, and the nearest such point. Returns nodes (n, 2, N_NODES), -1 for none, and
    their weights.
    """
    n = len(apex)
    others = np.delete(controls, [C_ALPHA, C_KV, C_KV_D], axis=1)
    theta, kv = apex[:, 2], controls[:, C_KV]
    along_theta = _predecessors(np.column_stack([np.delete(apex, 2, axis=1), others,
                                                 controls[:, [C_KV, C_KV_D]]]), theta, 2)
    along_kv = _predecessors(np.column_stack([apex, others]), kv, N_NODES)
    candidates = []  # (nodes, weights, usable), best first
    for prev, v, order in ((along_theta, theta, 2), (along_kv, kv, 3), (along_kv, kv, 2),
                           (along_theta, theta, 1), (along_kv, kv, 1)):
        nodes = np.full((n, N_NODES), -1, dtype=np.int64)
        nodes[:, :order] = prev[:, :order]
        x = np.where(nodes[:, :order] >= 0, v[np.maximum(nodes[:, :order], 0)], np.nan)
        w = np.zeros((n, N_NODES))
        w[:, :order] = _lagrange(v, x) if order > 1 else 1.0
        usable = np.all(nodes[:, :order] >= 0, axis=1) & np.all(np.isfinite(w), axis=1)
        candidates.append((nodes, w, usable))
    nodes = np.full((n, 2, N_NODES), -1, dtype=np.int64)
    weights = np.zeros((n, 2, N_NODES))
    filled = np.zeros(n, dtype=np.int64)
    for cand_nodes, cand_w, usable in candidates:
        for slot in (0, 1):
            take = usable & (filled == slot)
            nodes[take, slot] = cand_nodes[take]
            weights[take, slot] = cand_w[take]
            filled[take] += 1
            usable = usable & ~take
    return nodes, weights


def neutral_search(apex, controls, phys, tol):
    """``neutral_angles`` and the number of strides the search took."""
    apex = np.ascontiguousarray(np.atleast_2d(apex), dtype=np.float64)
    controls = np.ascontiguousarray(np.atleast_2d(controls), dtype=np.float64)
    if controls.shape[0] != apex.shape[0]:
        controls = np.ascontiguousarray(np.broadcast_to(controls, (len(apex),
                                                                   controls.shape[1])))
    nodes, weights = _predictors(apex, controls)
    alpha_n = np.empty(apex.shape[0])
    slope = np.empty(apex.shape[0])
    count = np.zeros(1, dtype=np.int64)
    _neutral_batch(apex, controls, np.asarray(phys, dtype=np.float64), tol.rtol, tol.atol,
                   tol.t_max, nodes, weights, alpha_n, slope, count)
    return alpha_n, int(count[0])


def neutral_angles(apex, controls, phys, tol):
    """Symmetric neutral angles (rad, NaN where none) for arrays of apex states and controls.

    ``controls`` rows as in ``tslip.stride.CONTROLS``; their alpha column is ignored. Points
    that differ only in theta or k_v seed each other's search (module docstring), so a batch in
    grid order is much cheaper than the same points one by one.
    """
    return neutral_search(apex, controls, phys, tol)[0]
