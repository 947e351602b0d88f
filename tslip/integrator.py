"""A compiled embedded Runge-Kutta pair: Dormand-Prince 8(5,3) with 7th-order dense output.

This is Hairer's DOP853 (the tableau scipy publishes in ``dop853_coefficients``), with scipy's
error norm and step-size control, compiled with numba. The right-hand side is a compiled
function ``rhs(t, y, p, K, row)``, writing dy/dt into ``K[row]``, passed in as an argument.
The pieces are exposed separately (one step, the error norm, the dense output and its
evaluation) so that an event-driven loop, such as the stance in ``tslip.stride``, is built
from them.

Every piece takes the state dimension ``n`` as a compile-time constant (the stance passes 6):
``rk_step`` is compiled once for each n it is called with (``numba.literally``), and the
others inline into their callers, so the loops over the components unroll and vectorize. A
stance step takes about half the time it takes with ``n = y.size``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import literally, njit, types
from numba.extending import intrinsic, overload

from .geometry import FASTMATH, JIT_OPTIONS, inline

jit = njit(**JIT_OPTIONS)


def _scipy_tableau():
    """scipy's module of DOP853 coefficients, loaded from its file on its own: importing it
    the usual way runs ``scipy.integrate``'s ``__init__`` (quadrature, BVP, ODE solvers), about
    0.3 s of every process that loads a kernel."""
    import importlib.util
    from pathlib import Path

    import scipy

    path = Path(scipy.__file__).parent / "integrate" / "_ivp" / "dop853_coefficients.py"
    if not path.is_file():  # an install without the sources: the usual import
        from scipy.integrate._ivp import dop853_coefficients

        return dop853_coefficients
    spec = importlib.util.spec_from_file_location("_tslip_dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_coef = _scipy_tableau()

N_STAGES = 12
ORDER = 8
A = np.ascontiguousarray(_coef.A, dtype=np.float64)  # (16, 16), rows 13-15: dense output
B = np.ascontiguousarray(_coef.B, dtype=np.float64)
C = np.ascontiguousarray(_coef.C, dtype=np.float64)
E3 = np.ascontiguousarray(_coef.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_coef.E5, dtype=np.float64)
D = np.ascontiguousarray(_coef.D, dtype=np.float64)  # (4, 16)
N_STAGES_EXTENDED = A.shape[0]
INTERPOLATOR_POWER = 7

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / ORDER  # scipy: -1 / (error_estimator_order + 1)
assert ERROR_EXPONENT == -1.0 / 8.0  # step_factor takes it as three square roots


@jit
def workspace(n, n_extra=0):
    """Arrays a loop needs: stages K (16, n + n_extra), dense coefficients F (7, n), scratch (n,).

    ``n_extra`` columns of K after the n of dy/dt are for a right-hand side that also reports
    other quantities at a stage (the integrator reads only the first n).
    """
    return np.empty((N_STAGES_EXTENDED, n + n_extra)), np.empty((INTERPOLATOR_POWER, n)), \
        np.empty(n)


# The tableau is fixed, so its sums are compiled with the coefficients as literals and its
# zero entries left out (DOP853 has 136 of them among the 312 used): about a third of the
# multiply-adds of a step. Each sum keeps the order of the full one, starting from 0.0, so the
# results are bit for bit those of the loops over the full arrays.
def _sum(coef, rows, i="i", term=None):
    """Source lines accumulating sum_j coef[j] K[j, i] into ``acc`` (nonzero terms only);
    ``term(j)``, if given, is the source of K[j, i] (``tslip.lanes``)."""
    term = term or (lambda j: f"K[{j}, {i}]")
    return ["acc = 0.0"] + [f"acc += {float(coef[j])!r} * {term(j)}" for j in rows
                            if coef[j] != 0.0]


def _literal(n):
    """The value of a compile-time integer argument as source (``numba.literally``; numba
    types the call once with the plain integer first)."""
    return n.literal_value if isinstance(n, types.IntegerLiteral) else "n"


def _stage_loop(stages):
    """Source of the consecutive ``stages`` as one loop: at stage s, tmp = y + h sum_j A[s, j]
    K[j] (the sum unrolled, in a branch of its own), then K[s] = rhs(t + C[s] h, tmp).

    The right-hand side is called from one place, so numba inlines it into the loop once, not
    once per stage: the first compile of the stance takes a third of the time it took with
    the stages written out (about 55 s against 150 s on a 2-core AMD EPYC), and the strides
    are bit for bit the same and as fast (``experiments/bench_stride.py``).
    """
    lines = [f"for s in range({stages[0]}, {stages[-1] + 1}):"]
    for k, s in enumerate(stages):
        if k == 0:
            lines.append(f"    if s == {s}:")
        elif k < len(stages) - 1:
            lines.append(f"    elif s == {s}:")
        else:
            lines.append(f"    else:  # s == {s}")
        body = ["for i in range(n):"] + ["    " + b for b in _sum(A[s], range(s))]
        body += ["    tmp[i] = y[i] + h * acc", f"c = {float(C[s])!r}"]
        lines += ["        " + b for b in body]
    return lines + ["    fn(t + c * h, tmp, p, K, s)"]


def _compiled(name, args, lines, env):
    """A function of ``args`` with body ``lines``, made from source (the tableau unrolled)."""
    src = f"def {name}({', '.join(args)}):\n" + "".join(f"    {ln}\n" for ln in lines)
    scope = dict(env)
    exec(compile(src, f"<tslip.integrator.{name}>", "exec"), scope)  # noqa: S102
    return scope[name]


def _step_stages(rhs, t, y, f, h, p, K, y_new, tmp, n):
    """K[0] = f, stages 1-11, y_new and K[12] = rhs(t + h, y_new) (compiled inline)."""


@overload(_step_stages, inline="always", fastmath=FASTMATH)
def _step_stages_impl(rhs, t, y, f, h, p, K, y_new, tmp, n):
    # The right-hand side is bound as a constant, so numba inlines it (into the stage loop and
    # the last stage): a call through a function argument costs more than the right-hand side.
    lines = [f"n = {_literal(n)}", "for i in range(n):", "    K[0, i] = f[i]"]
    lines += _stage_loop(range(1, N_STAGES))
    lines += ["for i in range(n):"] + ["    " + b for b in _sum(B, range(N_STAGES))]
    lines += ["    y_new[i] = y[i] + h * acc", f"fn(t + h, y_new, p, K, {N_STAGES})"]
    return _compiled("impl", ("rhs", "t", "y", "f", "h", "p", "K", "y_new", "tmp", "n"), lines,
                     {"fn": rhs.dispatcher})


def _dense_stages(rhs, t, y, h, p, K, tmp, n):
    """The three extra stages of the dense output, K[13..15] (compiled inline)."""


@overload(_dense_stages, inline="always", fastmath=FASTMATH)
def _dense_stages_impl(rhs, t, y, h, p, K, tmp, n):
    lines = [f"n = {_literal(n)}"] + _stage_loop(range(N_STAGES + 1, N_STAGES_EXTENDED))
    return _compiled("impl", ("rhs", "t", "y", "h", "p", "K", "tmp", "n"), lines,
                     {"fn": rhs.dispatcher})


@jit
def rk_step(rhs, t, y, f, h, p, K, y_new, tmp, n):
    """One DOP853 step of size h from (t, y) with f = rhs(t, y) of the n components; fills K
    and y_new. n is a constant: the step is compiled for each value (a separate function, so
    that the callers' compile stays small).

    K[12] holds rhs(t + h, y_new) on return (the next step's f).
    """
    _step_stages(rhs, t, y, f, h, p, K, y_new, tmp, literally(n))


def _error_sums(K, i):
    """(sum_j E5[j] K[j, i], sum_j E3[j] K[j, i]) over the nonzero weights (compiled inline)."""


@overload(_error_sums, inline="always", fastmath=FASTMATH)
def _error_sums_impl(K, i):
    rows = range(N_STAGES + 1)
    lines = _sum(E5, rows) + ["a5 = acc"] + _sum(E3, rows) + ["return a5, acc"]
    return _compiled("impl", ("K", "i"), lines, {})


@intrinsic
def fma(typingctx, a, b, c):
    """a b + c rounded once (LLVM's fma), in scalar and in vectorized code alike."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [f64], ir.FunctionType(f64, [f64] * 3))
        return builder.call(fn, args)

    return sig, codegen


@inline
def error_norm(K, h, y, y_new, rtol, atol, n):
    """scipy's DOP853 error norm of the step just taken (< 1 means accept)."""
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        a5, a3 = _error_sums(K, i)
        e5, e3 = error_terms(e5, e3, a5, a3, y[i], y_new[i], rtol, atol)
    return error_value(e5, e3, h, n)


@inline
def error_terms(e5, e3, a5, a3, y, y_new, rtol, atol):
    """The sums of squares of the 5th- and 3rd-order error estimates with one component's
    (a5, a3) added, each over scipy's scale atol + rtol max(|y|, |y_new|)."""
    scale = atol + rtol * max(abs(y), abs(y_new))
    q5 = a5 / scale
    q3 = a3 / scale
    # an explicit fused multiply-add: the scalar kernel contracts the sum of squares into one,
    # the vectorized lanes of ``tslip.lanes`` did not (their norms were an ulp apart)
    return fma(q5, q5, e5), fma(q3, q3, e3)


@inline
def error_value(e5, e3, h, n):
    """The error norm of a step of size h from the sums of squares of its n components."""
    return 0.0 if e5 == 0.0 and e3 == 0.0 else abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * n)


@inline
def _inverse_eighth_root(err):
    """err ** ERROR_EXPONENT for DOP853's exponent -1/8, as three square roots: about a
    tenth of pow's time (2-3 % of a stride)."""
    return 1.0 / np.sqrt(np.sqrt(np.sqrt(err)))


@jit
def step_factor(err, rejected):
    """Step-size factor after a step with error norm ``err`` (scipy's controller)."""
    if err < 1.0:
        if err == 0.0:
            factor = MAX_FACTOR
        else:
            factor = min(MAX_FACTOR, SAFETY * _inverse_eighth_root(err))
        if rejected:
            factor = min(1.0, factor)
        return factor
    return max(MIN_FACTOR, SAFETY * _inverse_eighth_root(err))


def _dense_sums(K, i):
    """sum_j D[r, j] K[j, i] for the four rows r of D (compiled inline)."""


@overload(_dense_sums, inline="always", fastmath=FASTMATH)
def _dense_sums_impl(K, i):
    lines = []
    for r in range(D.shape[0]):
        lines += _sum(D[r], range(N_STAGES_EXTENDED)) + [f"d{r} = acc"]
    lines += [f"return {', '.join(f'd{r}' for r in range(D.shape[0]))}"]
    return _compiled("impl", ("K", "i"), lines, {})


@inline
def dense_build(rhs, t, y, y_new, h, p, K, F, tmp, n):
    """The 7th-order dense output of the accepted step [t, t + h] into F (3 extra stages)."""
    _dense_stages(rhs, t, y, h, p, K, tmp, n)
    for i in range(n):
        dy = y_new[i] - y[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
        d = _dense_sums(K, i)
        for r in range(4):
            F[3 + r, i] = h * d[r]


@inline
def dense_eval(F, y, s, out, n):
    """Dense output at the fraction s in [0, 1] of the step that starts at y."""
    for i in range(n):
        acc = 0.0
        for k in range(INTERPOLATOR_POWER - 1, -1, -1):
            acc += F[k, i]
            if (INTERPOLATOR_POWER - 1 - k) % 2 == 0:
                acc *= s
            else:
                acc *= 1.0 - s
        out[i] = acc + y[i]


@jit
def _start(rhs, t0, y0, p):
    """Work arrays of a loop and f = rhs(t0, y0)."""
    n = y0.size
    K = np.empty((N_STAGES_EXTENDED, n))
    rhs(t0, y0, p, K, 0)
    return K, y0.copy(), np.empty(n), K[0].copy(), np.empty(n)


def solve(rhs, t0, y0, t_end, p, rtol, atol, h0):
    """Integrate from t0 to t_end with adaptive steps; returns (y(t_end), n_rhs, ok)."""
    return _solve(rhs, t0, y0, t_end, p, rtol, atol, h0, y0.size)


@jit
def _solve(rhs, t0, y0, t_end, p, rtol, atol, h0, n):
    K, y, y_new, f, tmp = _start(rhs, t0, y0, p)
    nfev = 1
    t = t0
    h = min(h0, t_end - t0)
    rejected = False
    for _ in range(1_000_000):
        if t >= t_end:
            return y, nfev, True
        h = min(h, t_end - t)
        rk_step(rhs, t, y, f, h, p, K, y_new, tmp, n)
        nfev += N_STAGES
        err = error_norm(K, h, y, y_new, rtol, atol, n)
        fac = step_factor(err, rejected)
        if err < 1.0:
            t = t_end if h >= t_end - t else t + h
            for i in range(n):
                y[i] = y_new[i]
                f[i] = K[N_STAGES, i]
            rejected = False
        else:
            rejected = True
        h *= fac
        if h < 1e-14 * max(1.0, abs(t)):
            return y, nfev, False
    return y, nfev, False


def fixed_step(rhs, t0, y0, h, n_steps, p):
    """n_steps DOP853 steps of constant size h (for the order-of-convergence test)."""
    return _fixed_step(rhs, t0, y0, h, n_steps, p, y0.size)


@jit
def _fixed_step(rhs, t0, y0, h, n_steps, p, n):
    K, y, y_new, f, tmp = _start(rhs, t0, y0, p)
    t = t0
    for _ in range(n_steps):
        rk_step(rhs, t, y, f, h, p, K, y_new, tmp, n)
        t += h
        for i in range(n):
            y[i] = y_new[i]
            f[i] = K[N_STAGES, i]
    return y


@jit
def illinois_update(a, b, fa, fb, x, fx, side):
    """One bracket update of the Illinois (modified regula falsi) method.

    The bracket [a, b] with values fa, fb of opposite sign takes the new point x with value
    fx; the end that stays twice in a row has its value halved. Returns (a, b, fa, fb, side).
    The next point is (a fb - b fa) / (fb - fa).
    """
    if (fx > 0.0) == (fb > 0.0):
        if side == -1:
            fa *= 0.5
        return a, x, fa, fx, -1
    if side == 1:
        fb *= 0.5
    return x, b, fx, fb, 1
