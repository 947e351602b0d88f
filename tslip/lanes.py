"""Several stances side by side: one DOP853 step of the stance for ``LANES`` points at once,
each lane with its own state, parameters and step size, the stages' arithmetic in vector
registers (AVX2 holds four doubles).

The step (``steps``) is the stance kernel's step bit for bit: the tableau sums of
``tslip.integrator`` in the same order, the right-hand side of ``tslip.dynamics.leg_terms``
with the pitch's sin and cos rotated by series from the step's start
(``dynamics.rotated_sin_cos``), the event columns of ``stance_rhs_events`` at the last stage
but the hip height, and the error norm of ``integrator.error_norm``. Everything else of a
stance (acceptance, events, dense output) stays scalar, lane by lane
(``tslip.stride.stance_after``), on views of the same buffer. A lane whose stage pitch leaves
the series' range (``SERIES`` is then 0) takes its step again the scalar way.

Everything the step reads or writes lives in one flat buffer (``buffer``), each quantity at
a fixed offset, lanes innermost: the compiler can then tell that the lanes are contiguous and
that no write overlaps a read, and vectorizes the loop over lanes (with arrays of their own it
would not). ``views`` gives the same memory as arrays: K (16, 9, LANES), y, y_new, f
(6, LANES), p (N_PARAMS, LANES) and h, err, series (LANES).
"""

from __future__ import annotations

import numpy as np
from numba.extending import overload

from . import dynamics as dyn
from .geometry import FASTMATH, JIT_OPTIONS, jit
from .integrator import E3, E5, N_STAGES, N_STAGES_EXTENDED, A, B, _compiled, _sum

#: Points integrated side by side.
LANES = 4
_N = 6
_COLS = _N + dyn.N_AUX  # K's columns: dy/dt, then the event columns at the last stage
#: The buffer's quantities, each a block of ``LANES`` values per row, in this order.
REGIONS = (("K", N_STAGES_EXTENDED * _COLS), ("y", _N), ("y_new", _N), ("f", _N),
           ("p", dyn.N_PARAMS), ("h", 1), ("err", 1), ("series", 1), ("tmp", _N))
OFFSET = {}
_at = 0
for _name, _rows in REGIONS:
    OFFSET[_name] = _at
    _at += _rows * LANES
SIZE = _at
# the offsets as integers, for the compiled ``views``
_K, _Y, _Y_NEW, _F, _P, _H, _ERR, _SERIES, _TMP = (OFFSET[name] for name, _ in REGIONS)


def _ref(region, row=0):
    """Source of lane l's entry of ``row`` of a region of the buffer W."""
    return f"W[{OFFSET[region] + row * LANES} + l]"


def _k(j, i):
    return _ref("K", j * _COLS + i)


def _stage_sums(s):
    """Source of the state of stage s of every lane, tmp = y + h sum_j A[s, j] K[j] (at the
    last stage, weights B, also y_new)."""
    coef = B if s == N_STAGES else A[s]
    lines = ["for l in range(nl):", f"    h = {_ref('h')}"]
    for i in range(_N):
        lines += ["    " + ln for ln in _sum(coef, range(s), term=lambda j, i=i: _k(j, i))]
        lines.append(f"    {_ref('tmp', i)} = {_ref('y', i)} + h * acc")
        if s == N_STAGES:
            lines.append(f"    {_ref('y_new', i)} = {_ref('tmp', i)}")
    return lines


def _stage_rhs():
    """Source of the right-hand side of every lane at its stage state into K[s] (row offset
    ``ks``), with r and rdot in the event columns (read at the last stage only)."""
    p = lambda i: _ref("p", i)  # noqa: E731
    lines = ["for l in range(nl):"]
    lines += [f"    t{i} = {_ref('tmp', i)}" for i in range(_N)]
    lines += [
        f"    d = t2 - {p(dyn.P_TH0)}",
        f"    {_ref('series')} = min({_ref('series')}, 1.0 if abs(d) <= SERIES_MAX else 0.0)",
        f"    sn, cs = rotated_sin_cos({p(dyn.P_SIN_TH)}, {p(dyn.P_COS_TH)}, d)",
        f"    xdd, zdd, thdd, _, r, rdot = leg_terms(t0, t1, t2, t3, t4, t5, sn, cs, cpp, W, "
        f"{OFFSET['p']} + l, {LANES})",
    ]
    columns = ("t3", "t4", "t5", "xdd", "zdd", "thdd")
    lines += [f"    W[ks + {i * LANES} + l] = {v}" for i, v in enumerate(columns)]
    lines += [f"    W[ks + {dyn.AUX_R * LANES} + l] = r",
              f"    W[ks + {dyn.AUX_RDOT * LANES} + l] = rdot"]
    return lines


def _error_source():
    """Source of every lane's error norm (``integrator.error_norm``)."""
    lines = ["for l in range(nl):", "    e5 = 0.0", "    e3 = 0.0"]
    for i in range(_N):
        for name, coef in (("a5", E5), ("a3", E3)):
            lines += ["    " + ln for ln in _sum(coef, range(N_STAGES + 1),
                                                 term=lambda j, i=i: _k(j, i))]
            lines.append(f"    {name} = acc")
        lines.append(f"    e5, e3 = error_terms(e5, e3, a5, a3, {_ref('y', i)}, "
                     f"{_ref('y_new', i)}, rtol, atol)")
    return lines + [f"    {_ref('err')} = error_value(e5, e3, {_ref('h')}, {_N})"]


def _steps_source():
    # The stages as one loop over s, each stage's sums in a branch of their own and the
    # right-hand side written once (as ``integrator._stage_loop`` does): a twelfth of the code
    # to compile, at the same speed.
    lines = [f"nl = {LANES}", "for l in range(nl):", f"    {_ref('series')} = 1.0"]
    lines += [f"    {_k(0, i)} = {_ref('f', i)}" for i in range(_N)]
    lines.append(f"for s in range(1, {N_STAGES + 1}):")
    for s in range(1, N_STAGES + 1):
        head = f"if s == {s}:" if s == 1 else f"elif s == {s}:" if s < N_STAGES else "else:"
        lines.append("    " + head)
        lines += ["        " + ln for ln in _stage_sums(s)]
    lines.append(f"    ks = {OFFSET['K']} + s * {_COLS * LANES}")
    lines += ["    " + ln for ln in _stage_rhs()]
    return lines + _error_source()


def _steps(W, cpp, rtol, atol):
    """The lanes' step (compiled inline, from source: the tableau and the lanes unrolled)."""


@overload(_steps, inline="always", fastmath=FASTMATH)
def _steps_impl(W, cpp, rtol, atol):
    from .geometry import rotated_sin_cos
    from .integrator import error_terms, error_value

    return _compiled("impl", ("W", "cpp", "rtol", "atol"), _steps_source(),
                     {"SERIES_MAX": dyn.SERIES_MAX, "leg_terms": dyn.leg_terms,
                      "rotated_sin_cos": rotated_sin_cos, "error_terms": error_terms,
                      "error_value": error_value})


@jit
def steps(W, cpp, rtol, atol):
    """One step of every lane (W the buffer, ``cpp`` the model of all lanes): K[0..12] (K[0] =
    f), y_new, and err and series of each lane, from y, f (dy/dt at y), p and h (tmp is
    scratch). A lane with h = 0 (idle) takes a step of no length, at no harm."""
    _steps(W, cpp, rtol, atol)


@jit
def buffer():
    """A lanes' buffer (``SIZE`` doubles); ``views`` names its parts."""
    return np.zeros(SIZE)


@jit
def views(W):
    """The buffer's parts as arrays (the same memory): K, y, y_new, f, p, h, err, series."""
    return (W[_K:_Y].reshape((N_STAGES_EXTENDED, _COLS, LANES)), W[_Y:_Y_NEW].reshape((_N, LANES)),
            W[_Y_NEW:_F].reshape((_N, LANES)), W[_F:_P].reshape((_N, LANES)),
            W[_P:_H].reshape((dyn.N_PARAMS, LANES)), W[_H:_ERR], W[_ERR:_SERIES], W[_SERIES:_TMP])


assert JIT_OPTIONS["error_model"] == "numpy"  # a division check per lane would not vectorize
