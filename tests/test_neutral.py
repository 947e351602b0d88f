"""The neutral angle: a root wherever the point has one, whatever the batch around it; the
seeded search finds the bracketed search's roots, in fewer strides."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tslip import Tolerances, apex_map
from tslip.dynamics import C_ALPHA
from tslip.geometry import natural_frequency
from tslip.neutral import (
    ALPHA_MAX,
    ALPHA_MIN,
    _asymmetry,
    _scan_nodes,
    neutral_angle,
    neutral_search,
)
from tslip.reference import apex_map_scipy
from tslip.stride import N_FIELDS, control_rows, fall_side, make_workspace


@pytest.fixture(scope="module")
def heads(embedded):
    """A block of Table 6.1 heads in grid order (theta, then k_v, fastest)."""
    z, xd, theta, thetadot, kv = np.meshgrid([1.5, 4.5], [2.0, 4.0, 8.0], np.deg2rad([-4, 0, 4, 8]),
                                             np.deg2rad([0.0, 15.0]), [8e3, 9e3, 16e3, 24e3],
                                             indexing="ij")
    apex = np.column_stack([z.ravel(), xd.ravel(), theta.ravel(), thetadot.ravel()])
    return apex, control_rows(embedded, len(apex), kv=kv.ravel())


def search_alone(apex, ctrl, phys, tol):
    """The search of each point alone (no seeds), and its strides."""
    ws, out, count = make_workspace(), np.empty(N_FIELDS), np.zeros(1, dtype=np.int64)
    alpha = [neutral_angle(a, c.copy(), phys, tol.rtol, tol.atol, tol.t_max, out, ws, count)[0]
             for a, c in zip(apex, ctrl)]
    return np.array(alpha), int(count[0])


def asymmetry(model, apex, alpha, kv):
    _, f = apex_map(model, apex, alpha, kv=kv)
    return f["lo_thv"] + f["td_thv"]


def agree(alpha, ref):
    """The same points have a neutral angle, and the angles agree to 1e-9 rad."""
    np.testing.assert_array_equal(np.isfinite(alpha), np.isfinite(ref))
    np.testing.assert_allclose(alpha, ref, rtol=0, atol=1e-9)  # NaN where both are NaN


def test_seeded_search_finds_the_bracketed_roots_in_fewer_strides(embedded, heads):
    apex, ctrl = heads
    tol = Tolerances()
    alpha, strides = neutral_search(apex, ctrl, embedded.physical(), tol)
    ref, ref_strides = search_alone(apex, ctrl, embedded.physical(), tol)
    assert np.isnan(ref).sum() > 5 and np.isfinite(ref).sum() > 100  # both kinds of points
    agree(alpha, ref)
    assert strides < 0.8 * ref_strides


#: Table 6.1 heads (z, xd, theta, thetadot, kv) whose symmetric strides lie in a narrow window
#: that the steps from the SLIP seed used to miss: the window 0.21 rad below the seed
#: (the scan finds it), a step that lands past the root on a stride that falls (halved), and
#: one that lands past it on a stride whose asymmetry grows again (halved). Their roots, from a
#: 2.5 mrad scan: 2.205, 2.616 and 2.603 rad.
NARROW = [(4.2, 6.0, 3.0, 0.0, 10e3, 2.205), (1.5, 8.0, 0.0, 15.0, 9e3, 2.616),
          (1.5, 8.0, 9.0, 15.0, 10e3, 2.603)]


@pytest.mark.parametrize("z, xd, theta_deg, thetadot_deg, kv, near", NARROW)
def test_a_narrow_window_of_symmetric_strides_has_its_neutral_angle(embedded, z, xd, theta_deg,
                                                                    thetadot_deg, kv, near):
    apex = np.array([z, xd, np.deg2rad(theta_deg), np.deg2rad(thetadot_deg)])
    ctrl = control_rows(embedded, 1, kv=np.array([kv]))
    phys, tol = embedded.physical(), Tolerances()
    alpha, _ = search_alone(apex[None], ctrl, phys, tol)
    assert abs(alpha[0] - near) < 3e-3
    # symmetric by solve_ivp too: its theta_v at liftoff, from the toe, is -theta_v at
    # touchdown (the flight's closed form, the compiled map's)
    c = ctrl[0].copy()
    c[C_ALPHA] = alpha[0]
    ref = apex_map_scipy(apex, c, phys)
    _, f = apex_map(embedded, apex, alpha[0], kv=kv)
    thv_lo = np.arctan2(-(ref["lo"][0] - ref["x_toe"]), ref["lo"][1])
    assert abs(thv_lo + f["td_thv"]) < 1e-8
    # and the batch, in either order, finds the same angle
    block = np.repeat(apex[None], 3, axis=0)
    kvs = kv + np.array([-1e3, 0.0, 1e3])
    rows = control_rows(embedded, 3, kv=kvs)
    for order in (slice(None), slice(None, None, -1)):
        batch, _ = neutral_search(block[order], rows[order], phys, tol)
        assert abs(batch[order][1] - alpha[0]) < 1e-9


#: Table 6.1 heads (z, xd, theta, thetadot, kv) without a neutral angle: every stride of the
#: scan falls, ahead of the toe below some alpha and behind it above (the last head: behind
#: it at every node, so the bisection cannot tell, and every node is taken).
NO_WINDOW = [(4.9, 6.0, -2.0, 0.0, 9e3, 12), (3.9, 6.0, 1.0, 15.0, 8e3, 12),
             (4.4, 8.0, -8.0, 15.0, 10e3, 12), (3.5, 8.0, 1.0, 0.0, 8e3, 64)]


@pytest.mark.parametrize("z, xd, theta_deg, thetadot_deg, kv, most", NO_WINDOW)
def test_the_scan_bisects_on_the_side_of_the_fall(embedded, z, xd, theta_deg, thetadot_deg, kv,
                                                  most):
    """Where no stride of the scan has a symmetric stance, the point's search says so in a few
    strides (bisecting the 57 nodes on the side of the fall, not taking each) once it meets
    both sides, and its premise holds: the side changes once along the nodes, from ahead of
    the toe to behind it."""
    apex = np.array([z, xd, np.deg2rad(theta_deg), np.deg2rad(thetadot_deg)])
    ctrl = control_rows(embedded, 1, kv=np.array([kv]))
    phys, tol = embedded.physical(), Tolerances()
    alpha, strides = search_alone(apex[None], ctrl, phys, tol)
    assert np.isnan(alpha[0])
    # 12: the seeds' bracket, then ceil(log2(58)) = 6 nodes; 64: the seeds', 5 nodes of the
    # bisection (every one behind the toe), then the 52 others, each once
    assert most - 8 < strides <= most
    a_slip = 0.5 * np.pi + xd * np.pi / (2 * natural_frequency(kv, phys[0]) * phys[4])
    nodes, _ = _scan_nodes(a_slip)
    assert len(nodes) == 57 and np.all(np.diff(nodes) > 0)
    ws, out, count = make_workspace(), np.empty(N_FIELDS), np.zeros(1, dtype=np.int64)
    ahead = []
    for a in nodes:
        assert np.isnan(_asymmetry(a, apex, ctrl[0].copy(), phys, tol.rtol, tol.atol, tol.t_max,
                                   out, ws, count))
        ahead.append(fall_side(out, ws) > 0)
    k = int(np.sum(ahead))
    assert np.all(ahead[:k]) and not np.any(ahead[k:])  # ahead of the toe below node k only


#: Heads below z = r0 + d_hip (the repository's grids start at 1.1 m) whose strides at the
#: scan's lower nodes have no touchdown (the toe starts in the ground): (model, z, xd, theta,
#: thetadot in degrees, kv, the angle a scan of every node finds).
NO_TOUCHDOWN_BELOW = [("cpp", 1.03, 6.0, 0.0, 15.0, 24e3, 1.96006),
                      ("embedded", 0.9802, 7.8297, -7.408, 0.378, 36.05e3, 2.07872)]


@pytest.mark.parametrize("name, z, xd, theta_deg, thetadot_deg, kv, near", NO_TOUCHDOWN_BELOW)
def test_a_stride_that_does_not_fall_leaves_the_side_unknown(request, name, z, xd, theta_deg,
                                                              thetadot_deg, kv, near):
    """The bisection reads only falls: a node without touchdown says nothing about where the
    window is, so the scan takes every node (here the window is above 39 or more such
    nodes), and the angle is a root of the asymmetry."""
    model = request.getfixturevalue(name)
    apex = np.array([z, xd, np.deg2rad(theta_deg), np.deg2rad(thetadot_deg)])
    ctrl = control_rows(model, 1, kv=np.array([kv]))
    phys, tol = model.physical(), Tolerances()
    alpha, _ = search_alone(apex[None], ctrl, phys, tol)
    assert abs(alpha[0] - near) < 1e-4
    assert abs(asymmetry(model, apex, alpha[0], kv)) < 1e-8
    # the premise: the bisection's first node (the middle one) has no touchdown
    a_slip = 0.5 * np.pi + xd * np.pi / (2 * natural_frequency(kv, phys[0]) * phys[4])
    status, _ = apex_map(model, apex, _scan_nodes(a_slip)[0][28], kv=kv)
    assert status == "no_touchdown"


def test_the_stance_is_symmetric_at_the_neutral_angle(embedded, heads):
    apex, ctrl = heads
    alpha, _ = neutral_search(apex, ctrl, embedded.physical(), Tolerances())
    for i in np.flatnonzero(np.isfinite(alpha))[::7]:
        assert abs(asymmetry(embedded, apex[i], alpha[i], ctrl[i, 2])) < 1e-9


def test_order_of_the_batch_changes_only_the_last_digits(embedded, heads):
    apex, ctrl = heads
    alpha, _ = neutral_search(apex, ctrl, embedded.physical(), Tolerances())
    rev, _ = neutral_search(apex[::-1], ctrl[::-1], embedded.physical(), Tolerances())
    assert np.isfinite(alpha).sum() > 100
    agree(rev[::-1], alpha)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(z=st.floats(1.1, 5.0), xd=st.floats(4.0, 8.0), theta=st.floats(-0.17, 0.17),
       thetadot=st.floats(0.0, 0.26), kv=st.floats(8e3, 16e3), dkv=st.floats(250.0, 2e3))
def test_a_line_of_heads_has_the_same_neutral_angles_in_any_batch(embedded, z, xd, theta,
                                                                  thetadot, kv, dkv):
    """At high speed and low k_v, where the symmetric strides span a narrow window of alpha:
    the line in order and the line reversed (each point seeded by its neighbour) find every
    angle that each point alone finds, the same to 1e-9 rad. Only in a window narrower than
    the scan's 5 mrad may a seeded point find one more, and it is a root too."""
    kvs = kv + dkv * np.arange(6)
    apex = np.tile([z, xd, theta, thetadot], (6, 1))
    ctrl = control_rows(embedded, 6, kv=kvs)
    phys, tol = embedded.physical(), Tolerances()
    alone, _ = search_alone(apex, ctrl, phys, tol)
    for batch in (neutral_search(apex, ctrl, phys, tol)[0],
                  neutral_search(apex[::-1], ctrl[::-1], phys, tol)[0][::-1]):
        found = np.isfinite(alone)
        np.testing.assert_allclose(batch[found], alone[found], rtol=0, atol=1e-9)
        for i in np.flatnonzero(np.isfinite(batch) & ~found):
            # 2e-9: in a window this narrow the slope reaches 1e2 per rad, and the secant stops
            # on its error estimate in alpha (XTOL), not on |asymmetry|
            assert abs(asymmetry(embedded, apex[i], batch[i], kvs[i])) < 2e-9


def _table_heads(model, xd, z_max):
    """Heads of Table 6.1 (one per alpha_rel block) at one speed and z <= z_max, in grid order,
    with their flat head index: one grid range per z, the (theta, thetadot, kv, alpha_rel)
    plane at that speed."""
    from tslip import config as C
    from tslip.sweep import settings_from

    grid = settings_from(C.compose("sweep", ["grid=table6_1"])).grid
    z_axis, xd_axis = grid.axes[0].si(), grid.axes[1].si()
    plane = grid.size // (len(z_axis) * len(xd_axis))
    j = int(np.flatnonzero(xd_axis == xd)[0])
    cols = [grid.points(start, start + plane)
            for start in ((i * len(xd_axis) + j) * plane
                          for i in np.flatnonzero(z_axis <= z_max + 1e-9))]
    cols = {k: np.concatenate([c[k] for c in cols])[::grid.block] for k in cols[0]}
    apex = np.column_stack([cols[k] for k in ("z", "xd", "theta", "thetadot")])
    return apex, control_rows(model, len(apex), kv=cols["kv"]), cols["idx"] // grid.block


def test_the_chunking_of_the_sweep_does_not_change_which_points_have_a_neutral_angle(embedded):
    """The xd_a = 8 m/s plane of Table 6.1 below z = 2 m (10,500 heads), where the symmetric
    strides span 1-170 mrad of alpha: batches of 800 and 80 heads (chunk_size 20,000 and 2,000)
    and every head alone find the same neutral angles, but at a head or two whose window is
    narrower than the scan's 5 mrad (measured: 1 head; before the scan, 114 and 13 heads, and
    842 heads alone had no angle). A head without one has no root in [ALPHA_MIN, ALPHA_MAX]
    by a scan every 2.5 mrad, but in a window of at most two of its nodes (< 7.5 mrad)."""
    apex, ctrl, head = _table_heads(embedded, 8.0, 2.0)
    phys, tol = embedded.physical(), Tolerances()
    alone, _ = search_alone(apex, ctrl, phys, tol)
    for per in (800, 80):
        alpha = np.empty(len(head))
        for c in np.unique(head // per):
            rows = head // per == c
            alpha[rows] = neutral_search(apex[rows], ctrl[rows], phys, tol)[0]
        assert np.sum(np.isfinite(alpha) != np.isfinite(alone)) <= 3
        both = np.isfinite(alpha) & np.isfinite(alone)
        np.testing.assert_allclose(alpha[both], alone[both], rtol=0, atol=1e-9)
    none = np.flatnonzero(np.isnan(alone))
    assert 0 < len(none) < 100
    ws, out, count = make_workspace(), np.empty(N_FIELDS), np.zeros(1, dtype=np.int64)
    for i in none:
        f = np.array([np.nan] + [_asymmetry(a, apex[i], ctrl[i].copy(), phys, tol.rtol,
                                             tol.atol, tol.t_max, out, ws, count)
                                 for a in np.arange(ALPHA_MIN, ALPHA_MAX, 2.5e-3)] + [np.nan])
        for j in np.flatnonzero(np.sign(f[1:]) * np.sign(f[:-1]) < 0):  # not where one is NaN
            assert np.isnan(f[j - 1]) and np.isnan(f[j + 2])  # a window of two scan nodes
