"""Fixed points, stability, the PD + LQR gait controller and basins (thesis 3.3-3.4, 6.2.2)."""

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from tslip import Model, Tolerances
from tslip import config as C
from tslip.control import closed_loop_jacobian, gait_from, lqr_gain, relative_error, simulate
from tslip.fixed_points import load, search_from
from tslip.return_map import spectral_radius

TOL = Tolerances()


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


@pytest.fixture(scope="module")
def gait():
    from omegaconf import OmegaConf

    cfg = C.compose("simulate")
    return gait_from(OmegaConf.to_container(cfg.gait, resolve=True)).design(Model(name="cpp"))


def test_cpp_fixed_point_from_the_search(tmp_path):
    out = tmp_path / "fp"
    res = tslip("fixed-points", "search.z.start=1.15", "search.z.stop=1.25",
                "search.alpha_deg.values=[109.8]", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    fp = load(out)
    star = fp[np.isclose(fp.z, 1.2)]
    assert len(star) == 1
    assert abs(star.xd.iloc[0] - 3.7096) < 2e-4  # Fig. 3.2
    assert star.residual.iloc[0] < 1e-8
    # stability: the (z, xdot) block has the unit eigenvalue of the conserved energy, the
    # full Jacobian also the two of the conserved pitch (Kp = Kd = 0)
    assert abs(star.lambda_min_zx.iloc[0] - 1.0) < 1e-5 or abs(star.lambda_max_zx.iloc[0] - 1) \
        < 1e-5
    assert star.lambda_max.iloc[0] >= star.lambda_max_zx.iloc[0] - 1e-9
    assert (fp.lambda_max_closed < 1).all()  # Fig. 3.7 at these fixed points
    assert (out / "extras" / "plane.parquet").exists()


def test_embedded_fixed_points_are_all_unstable(tmp_path):
    out = tmp_path / "fp"
    res = tslip("fixed-points", "model=embedded", "search=embedded",
                "search.z.start=1.2", "search.z.stop=1.3", "search.theta_deg.start=-5",
                "search.theta_deg.stop=5", "search.alpha_deg.start=112",
                "search.alpha_deg.stop=114", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    fp = load(out)
    assert len(fp) >= 5
    assert (fp.lambda_max_zx > 1.0).all() and (fp.residual < 1e-4).all()
    assert set(np.round(fp.theta_deg)) > {0.0}  # leaning fixed points exist (6.2.2)


def test_embedded_thesis_fixed_point_is_a_fixed_point(embedded):
    # X* = (1.2301, 4.1611, 0, 0) at alpha ~ 113 deg, k_v = 20 kN/m (Fig. 6.6)
    from tslip.return_map import next_apex

    X = np.array([[1.2301, 4.1611, 0.0, 0.0]])
    Y, ok = next_apex(embedded, X, TOL, math.radians(113.0))
    assert ok[0] and np.max(np.abs(Y - X)) < 1e-3


def test_deadbeat_lqr_is_the_r_zero_limit():
    A = np.array([[1.2, 0.3], [-0.4, 1.1]])
    B = np.array([[2.0, -0.01], [-5.0, -0.02]])
    K0 = lqr_gain(A, B, np.eye(2), 0.0)
    np.testing.assert_allclose(K0, np.linalg.solve(B, A))
    np.testing.assert_allclose(A - B @ K0, 0.0, atol=1e-12)  # deadbeat
    Ks = lqr_gain(A, B, np.eye(2), 1e-10)
    np.testing.assert_allclose(Ks, K0, rtol=1e-4)


def test_closed_loop_converges_from_the_thesis_start(gait):
    # 3.4.2: X0 = (1.4, 2.91, 20 deg, 100 deg/s) reaches X* in < 10 steps within 1 %
    X0 = [1.4, 2.91, math.radians(20.0), math.radians(100.0)]
    hist, _, alive = simulate(gait, [X0], TOL, strides=12)
    err = relative_error(hist[0], gait.x_star)
    assert alive[0]
    assert np.argmax(err < 0.01) < 10 and err[-1] < 1e-3
    assert abs(gait.x_star[1] - 3.7096) < 2e-4


def test_closed_loop_eigenvalues_below_one(gait):
    from tslip.control import design

    rho = spectral_radius(closed_loop_jacobian(gait, Tolerances(1e-12, 1e-14), 1e-5))
    assert rho < 1.0
    # open loop the same fixed point is unstable
    assert spectral_radius(gait.A[:2, :2]) > 1.0
    # another fixed point of the CPP curves, its own LQR
    other = design(gait.model, [1.5, 3.7828, 0.0, 0.0], math.radians(110.0), 0.0, (1, 1), 0.0,
                   Tolerances(1e-12, 1e-14), (1e-5, 1e-5, 1e-3))
    assert spectral_radius(closed_loop_jacobian(other, Tolerances(1e-12, 1e-14), 1e-5)) < 1.0


def test_basin_on_a_small_grid(tmp_path):
    out = tmp_path / "basin"
    res = tslip("basin", "z.start=0.9", "z.stop=1.5", "z.step=0.3", "xd.start=0.2",
                "xd.stop=7.0", "xd.step=3.4", "cases.b=null", "cases.c=null", "duration=10",
                f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    frame = pd.read_parquet(out / "data")
    assert len(frame) == 9 and (out / "fig3_9.png").exists()
    # far outside: too slow to be caught. (0.9 m, 7 m/s) is caught here: the LQR flattens the
    # leg (alpha grows) so that it still reaches the ground.
    far = frame[np.isclose(frame.z0, 1.2) & np.isclose(frame.xd0, 0.2)]
    assert not far.stable.iloc[0] and far.error.iloc[0] > 0.01
    near = frame[np.isclose(frame.z0, 1.2) & np.isclose(frame.xd0, 3.6)]
    assert near.stable.iloc[0] and near.error.iloc[0] < 0.01


def test_x_star_itself_is_stable(gait):
    hist, _, alive = simulate(gait, [gait.x_star], TOL, duration=30.0)
    last = hist[0][np.isfinite(hist[0][:, 0])][-1]
    assert alive[0] and relative_error(last, gait.x_star)[0] < 1e-6


@pytest.mark.parametrize("command,args,needle", [
    ("fixed-points", ["search.z.start=2.0", "search.z.stop=1.0"], "inverted"),
    ("fixed-points", ["search.alpha_deg.values=[85.0]"], "alpha_deg"),
    ("fixed-points", ["search.alpha_deg.values=[185.0]"], "alpha_deg"),
    ("simulate", ["gait.fixed_point.alpha_deg=200"], "alpha_deg"),
    ("basin", ["xd.start=5", "xd.stop=1"], "inverted"),
    ("simulate", ["x0.z=0.5"], "touchdown height"),
    ("basin", ["n_jobs=abc"], "n_jobs"),
    ("fixed-points", ["n_jobs=0"], "n_jobs"),
])
def test_bad_input_exit_2(tmp_path, command, args, needle):
    res = tslip(command, *args, f"out={tmp_path / 'x'}")
    assert res.returncode == 2 and needle in res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_simulate_writes_apexes_and_figure(tmp_path):
    out = tmp_path / "sim"
    res = tslip("simulate", "strides=12", f"out={out}")
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "apexes.csv")
    assert len(frame) == 13 and frame.error.iloc[-1] < 1e-3
    pd.testing.assert_frame_equal(frame, pd.read_parquet(out / "apexes.parquet"),
                                  check_dtype=False)
    assert (out / "fig3_8.png").exists() and (out / "fig3_8.pdf").exists()


def test_search_config_validation():
    search, _, _ = search_from(C.compose("fixed_points"))
    assert 109.8 in search.alpha_deg and search.theta_deg == (0.0,)
    assert replace(search, threshold=1.0).digest() != search.digest()


def test_lines_roots_are_brentq_roots_of_each_line(embedded):
    """The batched root search (every line's brackets refined at once) finds the roots of
    z_next(xdot) = z that brentq finds on each bracket alone, to its tolerance."""
    from scipy.optimize import brentq

    from tslip.return_map import lines_roots, next_apex

    tol, alpha = Tolerances(), math.radians(112.0)
    grid = np.arange(0.1, 7.5, 0.1)
    lines = [(z, th) for th in np.deg2rad([-5.0, 0.0, 7.5]) for z in (0.9, 1.2, 1.25, 1.6)]
    roots = lines_roots(embedded, tol, lines, alpha, grid)
    assert sum(map(len, roots)) >= 8
    for (z, th), found in zip(lines, roots):
        def gap(xd, z=z, th=th):
            Y, ok = next_apex(embedded, [[z, xd, th, 0.0]], tol, alpha)
            return Y[0, 0] - z if ok[0] else math.nan

        g = np.array([gap(xd) for xd in grid])
        brackets = [i for i in range(len(grid) - 1) if g[i] * g[i + 1] < 0]
        assert len(found) == len(brackets)
        for xd, i in zip(found, brackets):
            ref = brentq(gap, grid[i], grid[i + 1], xtol=1e-13, rtol=1e-14)
            assert abs(xd - ref) < 4e-13 + 2e-14 * ref  # both to 1e-13 + 1e-14 |xd|
            assert grid[i] <= xd <= grid[i + 1] and abs(gap(xd)) < 1e-11


def test_batched_jacobians_equal_one_at_a_time(embedded):
    from tslip.return_map import central_jacobian, next_apex, state_jacobian

    tol, alpha = Tolerances(rtol=1e-12, atol=1e-14), math.radians(113.0)
    X = np.array([[1.2301, 4.1611, 0.0, 0.0], [1.3, 3.5, 0.05, 0.1], [1.1, 5.0, -0.1, 0.0],
                  [0.2, 9.0, 0.0, 0.0]])  # the last one falls: a row of NaN
    J = state_jacobian(embedded, X, alpha, tol, 1e-5)
    assert J.shape == (4, 4, 4) and np.isnan(J[3]).all() and np.isfinite(J[:3]).all()
    for x, j in zip(X, J):
        one = central_jacobian(lambda Xs: next_apex(embedded, Xs, tol, alpha), x, 1e-5)
        np.testing.assert_array_equal(j, one)
    # and the columns are the map's derivatives: against a one-sided difference
    Y0, _ = next_apex(embedded, X[:1], tol, alpha)
    Y1, _ = next_apex(embedded, X[:1] + [0.0, 1e-6, 0.0, 0.0], tol, alpha)
    np.testing.assert_allclose(J[0][:, 1], (Y1[0] - Y0[0]) / 1e-6, rtol=1e-3, atol=1e-5)
