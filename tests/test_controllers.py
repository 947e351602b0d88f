"""The embedded model's controllers (issue 11), judged on the numerical plant."""

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tslip import Model, Tolerances
from tslip import config as C
from tslip.controllers import (
    INPUTS,
    SolverOptions,
    _residual_and_jacobian,
    approximate_map,
    controller_from,
    deadbeat_residual,
    make,
    retry_from_centres,
    run,
    schedule,
    solve_rows,
    tracking_error,
)

TOL = Tolerances()
X_STAR = np.array([1.2301, 4.1611, 0.0, 0.0])


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def setup():
    from omegaconf import OmegaConf

    cfg = C.compose("simulate", ["model=embedded", "controller=deadbeat_approx"])
    cc = controller_from(OmegaConf.to_container(cfg.controller, resolve=True))
    model = Model(name="embedded")
    return cc.design(model, TOL), cc.plant(model)


def closed_loop(setup, name, X0, targets, strides, **changes):
    design, plant = setup
    controller = make(name, replace(design, **changes))
    t = schedule(targets, strides)
    controller.prepare(t)
    return run(controller, plant, TOL, np.atleast_2d(X0), t)


def test_deadbeat_numerical_lands_on_a_reachable_target_in_one_stride(setup):
    X0 = [[1.30, 3.80, math.radians(4.0), math.radians(-20.0)], [1.18, 4.40, 0.0, 0.0]]
    for target in ([1.2301, 4.1611], [1.25, 4.5]):
        loop = closed_loop(setup, "deadbeat_numerical", X0, target, 1)
        assert loop.alive.all()
        miss = np.abs(loop.apexes[:, 1, :2] - np.asarray(target))
        assert miss.max() < 1e-6, miss
        assert np.all(loop.errors()[:, 0] > 0.02)  # it started well away


def test_forward_differences_on_the_numerical_map_give_the_central_decisions(setup):
    # solver.differences_numerical: forward takes k strides a Jacobian where central takes 2k;
    # the map's noise (~1e-10 at h = 1e-5) limits both to ~1e-5 relative, and the solves land
    # on the same inputs and the same next apex
    design, _ = setup
    F = design.numerical()
    counted = []

    def counting(X, U):
        counted.append(len(X))
        return F(X, U)

    X = np.array([[1.30, 3.80, math.radians(4.0), math.radians(-20.0)],
                  [1.18, 4.40, 0.0, 0.0], [1.45, 3.2, math.radians(-3.0), 0.3]])
    t = np.tile(X_STAR[:2], (3, 1))
    c = np.tile(design.nominal, (3, 1))
    lo, hi = design.bounds.scaled(design.nominal)
    res = deadbeat_residual(counting, X, t, c, np.zeros((3, 2)), design.bounds.scale, design.mu)
    V = np.array([[0.05, -0.1, 0.2], [0.0, 0.0, 0.0], [-0.1, 0.1, 0.05]])
    R0 = res(V, np.arange(3))
    Js, h = {}, design.opts_numerical.fd_step
    for scheme in ("central", "forward"):
        counted.clear()
        R, Js[scheme] = _residual_and_jacobian(res, V, np.arange(3), h, R0, scheme)
        np.testing.assert_array_equal(R, R0)
        assert sum(counted) == 3 * 3 * (2 if scheme == "central" else 1)
    scale = np.abs(Js["central"]).max(axis=(1, 2))[:, None, None]
    assert np.abs(Js["forward"] - Js["central"]).max(axis=(1, 2)).max() / scale.min() < 1e-3
    assert not np.array_equal(Js["forward"], Js["central"])
    # the solves: against a reference with a wide central step (truncation ~1e-6 h^2, noise
    # ~1e-10 / 1e-3), forward at the configured step lands as close as central at 1e-5 does
    out = {}
    for scheme, step in (("reference", 1e-3), ("central", 1e-5), ("forward", h)):
        opts = replace(design.opts_numerical, differences=scheme.replace("reference",
                                                                           "central"),
                       fd_step=step)
        Vs, cost, _ = solve_rows(res, np.zeros((3, 3)), lo, hi, opts)
        assert cost.max() < 1e-8, (scheme, cost)  # the ridge's floor, 0.5 mu^2 ||v||^2
        out[scheme] = Vs, F(X, c + Vs * design.bounds.scale)
    V_ref, Y_ref = out["reference"]
    for scheme in ("central", "forward"):
        V, Y = out[scheme]
        np.testing.assert_allclose(V, V_ref, atol=1e-5, err_msg=scheme)
        np.testing.assert_allclose(Y[:, :2], Y_ref[:, :2], atol=1e-8, err_msg=scheme)
    assert tracking_error(out["forward"][1], X_STAR[:2]).max() < 1e-6


def test_deadbeat_approx_with_feedback_reaches_zero_steady_error(setup):
    X0 = [[1.35, 3.5, math.radians(5.0), math.radians(20.0)],
          [1.2, 4.8, math.radians(-8.0), math.radians(-40.0)]]
    loop = closed_loop(setup, "deadbeat_approx", X0, X_STAR[:2], 20)
    err = loop.errors()
    assert loop.alive.all()
    assert np.all(np.argmax(err < 0.01, axis=1) <= 4)   # within 1 % in a few strides
    assert np.all(err[:, 20] < 1e-3)                    # and below 0.1 % by stride 20
    # without the bias correction the approximation's error stays in the gait
    open_loop = closed_loop(setup, "deadbeat_approx", X0, X_STAR[:2], 20, feedback=False)
    assert np.all(open_loop.errors()[:, 20] > 1e-3)


def test_deadbeat_from_the_thesis_example_start_leaves_the_corner_it_is_led_into(setup):
    # from (1.4 m, 2.91 m/s, 20 deg, 100 deg/s) the second decision, warm-started from the
    # first, ends in a local minimum with every input on its lower bound (a relative miss of
    # ~8 %, and the plant falls a stride later); solved again from the centre it meets the
    # target (``retry_from_centres``)
    X0 = [[1.4, 2.91, math.radians(20.0), math.radians(100.0)],
          [1.4, 2.91, 0.0, 0.0]]
    loop = closed_loop(setup, "deadbeat_approx", X0, X_STAR[:2], 20)
    err = loop.errors()
    assert loop.alive.all()
    assert np.all(err[:, 20] < 1e-6) and np.all(np.argmax(err < 0.01, axis=1) <= 6)


def test_a_row_that_did_not_start_from_its_warm_start_is_not_solved_again():
    """``solve_rows`` marks the rows that started from their own V0; ``retry_from_centres``
    solves again only those (the others started from the centre, as the retry would, and
    end where it would end)."""
    def residual(V, idx):  # minimum at v_0 = 3, outside the box; no value where v_0 > 0.9
        R = np.column_stack([V[:, 0] - 3.0, V[:, 1], V[:, 2]])
        R[V[:, 0] > 0.9] = np.nan
        return R

    lo, hi = -np.ones(3), np.ones(3)
    V0 = np.array([[1.0, 0.2, 0.0], [-0.5, 0.2, 0.0], [0.0, 0.0, 0.0]])
    warm = np.empty(3, dtype=bool)
    V, cost, _ = solve_rows(residual, V0, lo, hi, SolverOptions(), warm)
    np.testing.assert_array_equal(warm, [False, True, True])
    assert np.all(cost > 1.0)  # all far from the target: each would be retried before
    from_centre = solve_rows(residual, np.zeros((3, 3)), lo, hi, SolverOptions())
    np.testing.assert_array_equal(V[0], from_centre[0][0])  # row 0 began at the centre
    np.testing.assert_array_equal(cost[0], from_centre[1][0])
    asked = []

    def again(rows):
        asked.append(rows.tolist())
        return solve_rows(residual, np.zeros((rows.size, 3)), lo, hi, SolverOptions())

    retry_from_centres(V, cost, V0, again, warm)
    assert asked == [[1]]  # not row 0 (not warm), nor row 2 (its V0 is the centre)


def test_the_lattice_start_stays_in_the_box():
    # a row with no finite residual at its V0 nor at the centre starts at the best point of
    # a lattice over the box; lo + 1 (hi - lo) rounds above hi for lo = -1/3, hi = 2/3, and
    # the start must still be inside (the solver's bounds are exact)
    from tslip.controllers import feasible_start

    lo, hi = np.full(3, -1.0 / 3.0), np.full(3, 2.0 / 3.0)
    assert lo[0] + 1.0 * (hi[0] - lo[0]) > hi[0]

    def residual(V, idx):  # finite only on the upper face of the first input
        R = V - 0.5
        R[V[:, 0] < hi[0] - 1e-9] = np.nan
        return R

    V, R = feasible_start(residual, np.zeros((2, 3)), lo, hi)
    assert np.all((V >= lo) & (V <= hi)) and np.all(V[:, 0] == hi[0])
    np.testing.assert_array_equal(R, residual(V, np.arange(2)))


def test_lqr_and_mpc_converge_and_respect_the_bounds(setup):
    design, _ = setup
    X0 = [[1.3, 3.9, math.radians(3.0), 0.0]]
    for name in ("lqr", "mpc"):
        loop = closed_loop(setup, name, X0, X_STAR[:2], 12)
        assert loop.alive.all() and loop.errors()[0, 12] < 1e-4, name
        U = loop.inputs[0]
        assert np.all(U >= design.bounds.lo - 1e-12) and np.all(U <= design.bounds.hi + 1e-12)


def test_mpc_tracks_a_speed_change(setup):
    seq = np.repeat([3.0, 4.0, 5.0, 4.0], 6)
    targets = np.column_stack([np.full(len(seq), 1.2301), seq])
    loop = closed_loop(setup, "mpc", [[1.2301, 3.0, 0.0, 0.0]], targets, len(seq) - 1)
    err = loop.errors()[0]
    assert loop.alive.all()
    for step in (6, 12, 18):  # within 1 % two strides after each step
        assert err[step + 2] < 0.01, (step, err[step:step + 3])


def test_batched_solver_agrees_with_scipy_least_squares(setup):
    design, _ = setup
    F = approximate_map(design.model, "arslan")
    X = np.array([[1.35, 3.6, 0.05, 0.2], [1.2, 4.3, 0.0, 0.0], [1.6, 2.2, 0.0, 0.0]])
    t = np.tile(X_STAR[:2], (3, 1))
    c = np.tile(design.nominal, (3, 1))
    lo, hi = design.bounds.scaled(design.nominal)
    res = deadbeat_residual(F, X, t, c, np.zeros((3, 2)), design.bounds.scale, 1e-3)
    V_b, cost_b, _ = solve_rows(res, np.zeros((3, 3)), lo, hi, SolverOptions())
    V_s, cost_s, _ = solve_rows(res, np.zeros((3, 3)), lo, hi, SolverOptions(kind="scipy"))
    np.testing.assert_allclose(V_b, V_s, atol=1e-6)
    np.testing.assert_allclose(cost_b, cost_s, rtol=1e-4, atol=1e-14)
    # the last start is too slow for one stride: a bound is active and the target missed
    assert np.any(np.isclose(V_b[2], lo) | np.isclose(V_b[2], hi)) and cost_b[2] > 1e-4
    assert cost_b[:2].max() < 1e-6


@pytest.mark.parametrize("horizon", [1, 3])
def test_compiled_residual_and_jacobian_equal_numpy(setup, horizon):
    # the controllers' compiled tracking residual (deadbeat: 1 stride, targets per row; MPC:
    # a horizon with the bias and the held pitch) equals the numpy transcription of it, and
    # its Jacobian equals numpy's central differences of that transcription, bit for bit
    design, _ = setup
    rng = np.random.default_rng(7)
    n, N, mu = 200, horizon, 1e-4
    F = approximate_map(design.model, "saranli")
    X = np.column_stack([rng.uniform(1.1, 1.6, n), rng.uniform(2, 6, n),
                         rng.uniform(-0.1, 0.1, n), rng.uniform(-0.5, 0.5, n)])
    X[::10, 0] = 0.95  # below the touchdown height: NaN rows
    C = np.tile(design.nominal, N)
    S = np.tile(design.bounds.scale, N)
    T = np.column_stack([np.full(N, 1.2301), np.linspace(4.0, 4.8, N)])
    W = np.linalg.norm(T, axis=1)
    bias = rng.normal(0.0, 0.02, (n, 2))
    held = (design.model.theta_ref, 0.0) if N > 1 else None

    def transcription(V, idx):
        Xj, parts = X[idx], []
        for j in range(N):
            Y = F(Xj, C[3 * j:3 * j + 3] + V[:, 3 * j:3 * j + 3] * S[3 * j:3 * j + 3])
            Y[:, :2] += bias[idx]
            if held is not None:
                Y[:, 2:] = held
            parts.append((Y[:, :2] - T[j]) / W[j])
            Xj = Y
        return np.hstack([*parts, mu * V])

    if N == 1:  # the deadbeat form: per-row targets and centres
        residual = deadbeat_residual(F, X, np.tile(T[0], (n, 1)), np.tile(C, (n, 1)), bias, S,
                                     mu)
    else:
        residual = F.tracking(X, C, S, T, W, bias, mu, held=held)
    idx = rng.permutation(n)[:150]
    V = rng.uniform(-0.4, 0.4, (150, 3 * N))
    np.testing.assert_array_equal(residual(V, idx), transcription(V, idx))
    R1, J1 = _residual_and_jacobian(residual, V, idx, 1e-6)
    R0, J0 = _residual_and_jacobian(transcription, V, idx, 1e-6)
    np.testing.assert_array_equal(R1, R0)
    np.testing.assert_array_equal(J1, J0)
    assert J1.strides == J0.strides  # the same layout: the solver's sums run in one order
    assert np.isnan(R0).any(axis=1).sum() > 0 and np.isfinite(R0).all(axis=1).sum() > 50
    # a shared bias is every row's bias; rows that do not fit are refused, not read past
    from tslip.approximation import tracking_residual

    args = (C, S, V[:3], T, W)
    one = tracking_residual(X[:3], *args, bias[0], mu, "saranli", design.model.physical(),
                            held=held)[0]
    rows = tracking_residual(X[:3], *args, np.tile(bias[0], (3, 1)), mu, "saranli",
                             design.model.physical(), held=held)[0]
    np.testing.assert_array_equal(one, rows)
    with pytest.raises(ValueError):
        tracking_residual(X[:2], *args, bias[:3], mu, "saranli", design.model.physical())
    with pytest.raises(ValueError):
        tracking_residual(X[:3], *args, bias[:2], mu, "saranli", design.model.physical())


def _without_compiled_solve(residual):
    """The same tracking residual and Jacobian without its compiled ``solve``: solve_rows
    then runs its numpy iterations."""
    def numpy_only(V, idx):
        return residual(V, idx)
    numpy_only.jacobian = residual.jacobian
    return numpy_only


@pytest.mark.parametrize("horizon", [1, 3])
def test_compiled_solver_takes_the_batched_solvers_steps(setup, horizon):
    # solve_rows on the approximate map runs compiled row by row (ApproximateMap.tracking's
    # ``solve``); without it the same residual goes through the numpy iterations. Both reach
    # the same least-norm inputs: the sums round differently, nothing else may differ
    design, _ = setup
    rng = np.random.default_rng(11)
    n, N = 300, horizon
    F = approximate_map(design.model, "arslan")
    X = np.column_stack([rng.uniform(1.1, 1.4, n), rng.uniform(3.4, 4.9, n),
                         rng.uniform(-0.05, 0.05, n), rng.uniform(-0.3, 0.3, n)])
    C = np.tile(design.nominal, N)
    S = np.tile(design.bounds.scale, N)
    T = np.column_stack([np.full(N, 1.2301), np.linspace(4.1611, 4.4, N)])
    bias = rng.normal(0.0, 0.01, (n, 2))
    held = (design.model.theta_ref, 0.0) if N > 1 else None
    compiled = F.tracking(X, C, S, T, np.linalg.norm(T, axis=1), bias, 1e-4, held=held)
    numpy_only = _without_compiled_solve(compiled)
    lo, hi = (np.tile(b, N) for b in design.bounds.scaled(design.nominal))
    opts = SolverOptions(xtol=1e-10)
    Va, ca, ka = solve_rows(numpy_only, np.zeros((n, 3 * N)), lo, hi, opts)
    Vb, cb, kb = solve_rows(compiled, np.zeros((n, 3 * N)), lo, hi, opts)
    finite = np.isfinite(ca)
    assert np.array_equal(finite, np.isfinite(cb))
    assert np.all((Vb >= lo) & (Vb <= hi))
    # the same rows converge (xtol 1e-10; the others stop after max_iter, a few 1e-4 apart)
    assert np.mean(ka == kb) >= 0.98 and ka.sum() >= n // 2
    both = finite & ka & kb
    np.testing.assert_allclose(Vb[both], Va[both], rtol=0, atol=1e-6)
    np.testing.assert_allclose(cb[both], ca[both], rtol=1e-5, atol=1e-16)
    np.testing.assert_allclose(cb[finite], ca[finite], rtol=1e-3, atol=1e-16)
    # most starts meet the targets (the ridge's cost only), so the comparison is not vacuous
    assert np.mean(ca[finite] < 1e-6) > 0.5


def _numerical_rows(design, n, seed):
    """Rows of deadbeat problems on the numerical map, some of whose strides fail: starts
    below the touchdown height, inputs outside the box, leg angles outside (0, pi), NaN."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(1.05, 1.6, n), rng.uniform(1.5, 6.0, n),
                         rng.uniform(-0.1, 0.1, n), rng.uniform(-0.6, 0.6, n)])
    X[::17, 0] = 0.9
    t = np.column_stack([rng.uniform(1.15, 1.35, n), rng.uniform(3.5, 4.8, n)])
    c = design.nominal + rng.normal(0.0, 0.02, (n, 3)) * design.bounds.scale
    bias = rng.normal(0.0, 0.01, (n, 2))
    lo, hi = design.bounds.scaled(design.nominal)
    V = rng.uniform(lo - 0.2, hi + 0.2, (n, 3))
    V[::23, 0] = -8.0  # alpha below 0
    V[::29, 0] = 12.0  # alpha above pi
    V[::31, 1] = np.nan
    return X, t, c, bias, V


@pytest.mark.parametrize("differences, h", [("forward", 3e-6), ("central", 1e-5)])
def test_compiled_numerical_residual_and_jacobian_equal_numpy(setup, differences, h):
    # deadbeat_numerical's compiled residual (tslip.lm) runs the stride kernel as
    # tslip.return_map.step does: it equals the numpy residual of deadbeat_residual bit for
    # bit, failed strides included, and its differences equal _residual_and_jacobian's
    from tslip.lm import numerical_problem, numerical_residual
    from tslip.stride import control_rows

    design, _ = setup
    n, mu = 400, 1e-4
    X, t, c, bias, V = _numerical_rows(design, n, 5)
    F = design.numerical()
    residual = deadbeat_residual(F, X, t, c, bias, design.bounds.scale, mu)
    problem = numerical_problem(X, c, design.bounds.scale, t, np.linalg.norm(t, axis=1), bias,
                                mu, control_rows(design.model, 1)[0], design.model.physical(),
                                design.tol, h, differences)
    R, J = numerical_residual(problem, V, jacobian=True)
    idx = np.arange(n)
    R0 = residual(V, idx)
    np.testing.assert_array_equal(R, R0)
    _, J0 = _residual_and_jacobian(residual, V, idx, h, R0, differences)
    np.testing.assert_array_equal(J, J0)
    failed = ~np.isfinite(R0).all(axis=1)
    assert 30 < failed.sum() < n // 2  # failed strides of each kind, and enough that run
    assert np.abs(J[~failed]).max() > 0.1
    # the kernels index without bounds checks: what does not fit is refused before them
    args = (X, c, design.bounds.scale, t, np.linalg.norm(t, axis=1), bias, mu,
            control_rows(design.model, 1)[0], design.model.physical(), design.tol)
    for bad in ({3: np.ones(3)}, {7: np.ones(5)}, {8: np.ones(5)}, {1: c[:2]}):
        with pytest.raises(ValueError):
            numerical_problem(*(bad.get(j, a) for j, a in enumerate(args)))
    for step, scheme in ((h, "centre"), (0.0, differences), (math.nan, differences)):
        with pytest.raises(ValueError):
            numerical_problem(*args, step, scheme)
    from tslip.controllers import LAMBDA_MIN, LINE_SEARCH
    from tslip.lm import solve

    lo, hi = design.bounds.scaled(design.nominal)
    with pytest.raises(ValueError):
        numerical_residual(problem, V[:-1])
    for V0, R0 in ((V[:-1], R[:-1]), (V, R[:, :4]), (V[:, :2], R)):
        with pytest.raises(ValueError):
            solve(problem, V0, R0, lo, hi, design.opts_numerical, LINE_SEARCH,
                            LAMBDA_MIN)


_WIDE = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(x=st.tuples(st.floats(0.5, 3.0), st.floats(-4.0, 10.0), st.floats(-1.0, 1.0),
                   st.floats(-5.0, 5.0)),
       v=st.tuples(st.floats(-30.0, 30.0), st.floats(-3.0, 3.0), _WIDE | st.floats(-3, 3)),
       target=st.tuples(st.floats(-1.0, 3.0), st.floats(-2.0, 8.0)),
       bias=st.tuples(st.floats(-0.5, 0.5), _WIDE | st.floats(-0.5, 0.5)),
       central=st.booleans())
@settings(max_examples=150, deadline=None, derandomize=True)
def test_compiled_numerical_residual_equals_numpy_anywhere(setup, x, v, target, bias, central):
    # the compiled one-stride residual and its differences against the numpy ones over
    # states, inputs, targets and biases far outside the study's (leg angles outside (0, pi),
    # backward speeds, NaN and infinite inputs and biases, a zero target): bit for bit
    from tslip.lm import numerical_problem, numerical_residual
    from tslip.stride import control_rows

    design, _ = setup
    X, V = np.array([x]), np.array([v])
    t, b = np.array([target]), np.array([bias])
    c = design.nominal[None]
    mu, h = 1e-4, 1e-5
    scheme = "central" if central else "forward"
    residual = deadbeat_residual(design.numerical(), X, t, c, b, design.bounds.scale, mu)
    problem = numerical_problem(X, c, design.bounds.scale, t, np.linalg.norm(t, axis=1), b,
                                mu, control_rows(design.model, 1)[0], design.model.physical(),
                                design.tol, h, scheme)
    with np.errstate(all="ignore"):
        R0 = residual(V, np.arange(1))
        _, J0 = _residual_and_jacobian(residual, V, np.arange(1), h, R0, scheme)
        R, J = numerical_residual(problem, V, jacobian=True)
    np.testing.assert_array_equal(R, R0)
    np.testing.assert_array_equal(J, J0)


def test_compiled_numerical_solver_takes_the_batched_solvers_steps(setup, monkeypatch):
    # solve_rows on the numerical map runs its iterations compiled (tslip.lm.solve),
    # calling the map from Python only for the feasible start; without it the same residual
    # goes through the numpy iterations. The same rows converge, to the same inputs (the
    # sums round differently, nothing else may differ)
    from tslip.controllers import NumericalMap

    design, _ = setup
    n, mu = 300, 1e-4
    X, t, c, bias, _ = _numerical_rows(design, n, 9)
    residual = deadbeat_residual(design.numerical(), X, t, c, bias, design.bounds.scale, mu)

    def numpy_only(V, idx):
        return residual(V, idx)

    lo, hi = design.bounds.scaled(design.nominal)
    opts = design.opts_numerical
    calls = []
    called = NumericalMap.__call__
    monkeypatch.setattr(NumericalMap, "__call__",
                        lambda self, X, U: calls.append(len(X)) or called(self, X, U))
    Va, ca, ka = solve_rows(numpy_only, np.zeros((n, 3)), lo, hi, opts)
    numpy_calls, calls[:] = len(calls), []
    Vb, cb, kb = solve_rows(residual, np.zeros((n, 3)), lo, hi, opts)
    assert len(calls) <= 3 < numpy_calls  # V0, the centre and the lattice, then compiled
    finite = np.isfinite(ca)
    assert np.array_equal(finite, np.isfinite(cb)) and finite.sum() > n // 2
    assert np.all((Vb >= lo) & (Vb <= hi))
    assert np.mean(ka == kb) >= 0.98 and ka.sum() >= n // 2
    both = finite & ka & kb
    np.testing.assert_allclose(Vb[both], Va[both], rtol=0, atol=1e-6)
    np.testing.assert_allclose(cb[both], ca[both], rtol=1e-5, atol=1e-16)
    assert np.mean(ca[finite] < 1e-6) > 0.5  # most meet their targets: not vacuous


def test_compiled_solver_takes_an_overflowing_step_as_a_failed_try(setup):
    # targets weighted by 1/W with W = 1e-155: the cost is finite (~1e304) but J^T J is not;
    # numpy's solve then gives a NaN step that no try accepts (the noise floor), and the
    # compiled solver must do the same instead of raising
    design, _ = setup
    F = approximate_map(design.model, "arslan")
    X = np.tile([1.25, 4.0, 0.0, 0.0], (2, 1))
    C, S = design.nominal, design.bounds.scale
    Y = F(X[:1], C[None])[0]
    T = np.array([[Y[0] + 1e-3, Y[1] + 1e-3]])
    compiled = F.tracking(X, C, S, T, np.array([1e-155]), np.zeros((2, 2)), 1e-4)
    numpy_only = _without_compiled_solve(compiled)
    lo, hi = design.bounds.scaled(design.nominal)
    with np.errstate(invalid="ignore", over="ignore"):
        a = solve_rows(numpy_only, np.zeros((2, 3)), lo, hi, SolverOptions())
        b = solve_rows(compiled, np.zeros((2, 3)), lo, hi, SolverOptions())
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert np.isfinite(b[1]).all() and b[1].min() > 1e300 and b[2].all()


def test_extended_approximate_map_is_the_thesis_map_without_a_switch(setup):
    from tslip.approximation import approximate_batch, field_index

    design, _ = setup
    X = np.array([[1.2301, 4.1611, 0.0, 0.0], [1.4, 3.0, 0.1, 0.3]])
    U = np.array([[math.radians(113.0), 20000.0, 20000.0], [math.radians(117.0), 15000.0,
                                                              15000.0]])
    Y = approximate_map(design.model, "saranli")(X, U)
    out, _ = approximate_batch(X, U[:, 0], U[:, 1], design.model.physical())
    cols = [field_index(f"apex_{q}", "saranli") for q in ("z", "xd", "theta", "thetadot")]
    np.testing.assert_array_equal(Y, out[:, cols])
    Y_switch = approximate_map(design.model, "saranli")(X, U * [1.0, 1.0, 1.2])
    assert np.all(Y_switch[:, 0] > Y[:, 0])  # a stiffer decompression returns energy


def test_tracking_error_is_relative_in_z_and_xd():
    X = np.array([[1.2301 * 1.01, 4.1611, 0.3, 2.0]])
    assert tracking_error(X, X_STAR[:2])[0] == pytest.approx(
        0.01 * 1.2301 / math.hypot(1.2301, 4.1611))


def test_simulate_an_embedded_controller_writes_apexes(tmp_path):
    import json

    import pyarrow.parquet as pq

    out = tmp_path / "sim"
    res = tslip("simulate", "model=embedded", "controller=deadbeat_numerical", "target.z=1.25",
                "target.xd=4.3", "x0.z=1.3", "x0.xd=4.0", "x0.theta_deg=5",
                "x0.thetadot_deg=0", "strides=4", f"out={out}")
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "apexes.csv")
    assert list(frame.columns[:6]) == ["stride", "t", "z", "xd", "theta", "thetadot"]
    assert {*INPUTS, "error", "decision_us", "z_target", "xd_target"} <= set(frame.columns)
    assert len(frame) == 5 and frame.error.iloc[1:].max() < 1e-6
    assert frame.decision_us.iloc[:-1].gt(0).all() and np.isnan(frame.decision_us.iloc[-1])
    meta = json.loads(pq.read_schema(out / "apexes.parquet").metadata[b"tslip"])
    assert meta["config"]["controller"]["name"] == "deadbeat_numerical"
    assert {"git_revision", "tslip_version"} <= set(meta) and meta["completed"]
    pd.testing.assert_frame_equal(frame, pd.read_parquet(out / "apexes.parquet"),
                                  check_dtype=False)


def test_a_start_that_falls_is_a_failed_run_not_a_crash(tmp_path):
    # from 0.3 m/s at 1.0 m the body is thrown back (a backward apex) and then no input of
    # the box carries it to a next apex: the run fails early, is written, and says it never
    # came within 1 %
    import json

    out = tmp_path / "sim"
    res = tslip("simulate", "model=embedded", "controller=deadbeat_numerical", "x0.z=1.0",
                "x0.xd=0.3", "x0.theta_deg=0", "x0.thetadot_deg=0", "strides=4", f"out={out}")
    assert res.returncode == 0, res.stderr
    assert "(FAILED)" in res.stdout and "never within 1 %" in res.stdout
    frame = pd.read_csv(out / "apexes.csv")
    assert 1 <= len(frame) < 5 and frame.error.min() > 0.5
    assert not json.loads((out / "simulate.json").read_text())["completed"]


@pytest.mark.parametrize("args,needle", [
    (["controller=mpc", "target.xd=12"], "not reachable"),
    (["controller=mpc", "target.z=nan"], "target.z"),
    (["controller=mpc", "target.xd=-1"], "target.xd"),
    (["controller=lqr", "controller.bounds.kv=[32000,8000]"], "low < high"),
    (["controller=lqr", "controller.bounds.alpha_rel=[0.1,0.3]"], "nominal input"),
    (["controller=lqr", "controller.bounds.kv_d=[0,inf]"], "kv_d"),
    (["controller=mpc", "controller.horizon=1e9"], "horizon"),
    (["controller=mpc", "+controller.no_such=1"], "unknown setting"),
    (["controller=mpc", "target.xd_sequence=3 x 5"], "xd_sequence"),
    (["controller=mpc", "target.xd=4", "target.xd_sequence=3 4"], "not both"),
])
def test_bad_embedded_input_exit_2(tmp_path, args, needle):
    res = tslip("simulate", "model=embedded", *args, f"out={tmp_path / 'x'}")
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_controller_and_model_must_match(tmp_path):
    for args in (["model=cpp", "controller=mpc"], ["model=embedded"],
                 ["target.xd=4.0"]):
        res = tslip("simulate", *args, f"out={tmp_path / 'x'}")
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, args
    assert not (tmp_path / "x").exists()


def test_best_effort_runs_toward_an_unreachable_target(tmp_path):
    out = tmp_path / "far"
    res = tslip("simulate", "model=embedded", "controller=deadbeat_approx", "target.xd=6.5",
                "x0.z=1.3", "x0.xd=4.5", "x0.theta_deg=0", "x0.thetadot_deg=0", "strides=3",
                "best_effort=true", f"out={out}")
    assert res.returncode == 0, res.stderr
    frame = pd.read_csv(out / "apexes.csv")
    assert (frame.xd_target == 6.5).all() and frame.error.min() > 0.01
