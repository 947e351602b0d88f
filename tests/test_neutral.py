"""The neutral angle: the seeded search finds the bracketed search's roots, in fewer strides."""

import numpy as np
import pytest

from tslip import Tolerances, apex_map
from tslip.neutral import neutral_angle, neutral_search
from tslip.stride import N_FIELDS, control_rows, make_workspace


@pytest.fixture(scope="module")
def heads(embedded):
    """A block of Table 6.1 heads in grid order (theta, then k_v, fastest)."""
    z, xd, theta, thetadot, kv = np.meshgrid([1.5, 4.5], [2.0, 4.0, 8.0], np.deg2rad([-4, 0, 4, 8]),
                                             np.deg2rad([0.0, 15.0]), [8e3, 9e3, 16e3, 24e3],
                                             indexing="ij")
    apex = np.column_stack([z.ravel(), xd.ravel(), theta.ravel(), thetadot.ravel()])
    return apex, control_rows(embedded, len(apex), kv=kv.ravel())


def bracketed(apex, ctrl, phys, tol):
    """The bracketed search on each point alone, and its strides."""
    ws, out, count = make_workspace(), np.empty(N_FIELDS), np.zeros(1, dtype=np.int64)
    alpha = [neutral_angle(a, c.copy(), phys, tol.rtol, tol.atol, tol.t_max, out, ws, count)[0]
             for a, c in zip(apex, ctrl)]
    return np.array(alpha), int(count[0])


def asymmetry(model, apex, alpha, kv):
    _, f = apex_map(model, apex, alpha, kv=kv)
    return f["lo_thv"] + f["td_thv"]


def agree(model, apex, ctrl, alpha, ref):
    """Roots found by both agree to 1e-9 rad; one found only by ``alpha`` is a root too (the
    bracketed search gives up when a stride on its path has no symmetric stance)."""
    both = np.isfinite(alpha) & np.isfinite(ref)
    np.testing.assert_allclose(alpha[both], ref[both], rtol=0, atol=1e-9)
    assert not np.any(np.isnan(alpha) & np.isfinite(ref))
    for i in np.flatnonzero(np.isfinite(alpha) & np.isnan(ref)):
        assert abs(asymmetry(model, apex[i], alpha[i], ctrl[i, 2])) < 1e-9


def test_seeded_search_finds_the_bracketed_roots_in_fewer_strides(embedded, heads):
    apex, ctrl = heads
    tol = Tolerances()
    alpha, strides = neutral_search(apex, ctrl, embedded.physical(), tol)
    ref, ref_strides = bracketed(apex, ctrl, embedded.physical(), tol)
    assert np.isnan(ref).sum() > 5 and np.isfinite(ref).sum() > 100  # both kinds of points
    agree(embedded, apex, ctrl, alpha, ref)
    assert np.sum(np.isfinite(alpha) & np.isnan(ref)) < 0.05 * len(ref)
    assert strides < 0.8 * ref_strides


def test_the_stance_is_symmetric_at_the_neutral_angle(embedded, heads):
    apex, ctrl = heads
    alpha, _ = neutral_search(apex, ctrl, embedded.physical(), Tolerances())
    for i in np.flatnonzero(np.isfinite(alpha))[::7]:
        assert abs(asymmetry(embedded, apex[i], alpha[i], ctrl[i, 2])) < 1e-9


def test_order_of_the_batch_changes_only_the_last_digits(embedded, heads):
    apex, ctrl = heads
    alpha, _ = neutral_search(apex, ctrl, embedded.physical(), Tolerances())
    rev, _ = neutral_search(apex[::-1], ctrl[::-1], embedded.physical(), Tolerances())
    both = np.isfinite(alpha) & np.isfinite(rev[::-1])
    assert both.sum() > 100
    np.testing.assert_allclose(rev[::-1][both], alpha[both], rtol=0, atol=1e-9)
