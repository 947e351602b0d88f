"""Benchmark: the compiled ground truth against scipy's solve_ivp, side by side in one run.

    python experiments/bench_stride.py [--points 500] [--repeats 7]

For each model it draws random points across the Table 6.1 ranges (alpha within +-0.4 rad of
113 deg), checks every point that both reach liftoff on against solve_ivp (DOP853, rtol 1e-11,
atol 1e-13), and prints the median microseconds per stride of each and their ratio. Two
baselines: solve_ivp with the right-hand side as plain Python (what a Python user writes;
numba disabled in a subprocess) and solve_ivp calling our compiled right-hand side (stricter). The
compile time and the cache-load time are measured in two fresh processes sharing a new numba
cache directory.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

FIRST_CALL = """
import time, numpy as np
t0 = time.perf_counter()
from tslip import Model, apex_map_batch, controls_for
m = Model()
apex_map_batch([[1.2301, 4.1611, 0, 0]], controls_for(m, np.deg2rad(113.0)), m.physical())
print(time.perf_counter() - t0)
"""


def first_call_times() -> tuple[float, float]:
    """(compile, cache-load) seconds of import + first stride, in fresh processes."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        run = [sys.executable, "-c", FIRST_CALL]
        t_compile = float(subprocess.run(run, env=env, capture_output=True, text=True,
                                         check=True).stdout)
        t_load = float(subprocess.run(run, env=env, capture_output=True, text=True,
                                      check=True).stdout)
    return t_compile, t_load


PURE_PYTHON = """
import sys, time, numpy as np
from tslip import Model
from tslip.reference import apex_map_scipy
apex, ctrl = np.load(sys.argv[1]), np.load(sys.argv[2])
phys = Model().physical()
ts = []
for a, c in zip(apex, ctrl):
    t0 = time.perf_counter()
    apex_map_scipy(a, c, phys)
    ts.append(time.perf_counter() - t0)
print(np.median(ts))
"""


def pure_python_baseline(apex, ctrl) -> float:
    """Median seconds per stride of solve_ivp with the RHS as plain Python (numba disabled)."""
    with tempfile.TemporaryDirectory() as d:
        fa, fc = os.path.join(d, "a.npy"), os.path.join(d, "c.npy")
        np.save(fa, apex)
        np.save(fc, ctrl)
        env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
        res = subprocess.run([sys.executable, "-c", PURE_PYTHON, fa, fc], env=env,
                             capture_output=True, text=True, check=True)
    return float(res.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scipy-points", type=int, default=0,
                    help="time solve_ivp on this many points only (0: all valid points)")
    ap.add_argument("--python-points", type=int, default=100,
                    help="points for the plain-Python-RHS solve_ivp baseline")
    args = ap.parse_args()

    from tslip import Model, apex_map_batch
    from tslip.reference import apex_map_scipy, random_points, relative_error
    from tslip.stride import FIELD

    t_compile, t_load = first_call_times()
    print(f"first call in a fresh process: compile {t_compile:.2f} s, "
          f"cache load {t_load:.2f} s (import included)")
    lo = [FIELD[f"lo_{s}"] for s in ("x", "z", "xd", "zd", "theta", "thetadot")]
    apx = [FIELD[f"apex_{s}"] for s in ("x", "z", "xd", "theta", "thetadot")]
    phys = Model().physical()
    for code, name in ((0, "cpp"), (1, "embedded")):
        apex, ctrl = random_points(args.points, code, seed=2026 + code)
        out, status = apex_map_batch(apex, ctrl, phys)
        ok = status == 0
        apex, ctrl = apex[ok], ctrl[ok]
        ours = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            out, status = apex_map_batch(apex, ctrl, phys)
            ours.append((time.perf_counter() - t0) / len(apex))
        n_ref = len(apex) if args.scipy_points == 0 else min(args.scipy_points, len(apex))
        ref_t, errs, missing = [], [], 0
        for i in range(n_ref):
            t0 = time.perf_counter()
            ref = apex_map_scipy(apex[i], ctrl[i], phys)
            ref_t.append(time.perf_counter() - t0)
            if ref is None:
                missing += 1
                continue
            errs.append((relative_error(out[i, lo], ref["lo"]),
                         relative_error(out[i, apx], ref["apex"]),
                         relative_error(out[i, FIELD["t_stance"]], ref["t_stance"])))
        errs = np.array(errs)
        us_ours = 1e6 * float(np.median(ours))
        us_ref = 1e6 * float(np.median(ref_t))
        print(f"\n[{name}] {args.points} random points, {ok.sum()} reach the next apex, "
              f"{len(errs)} compared with solve_ivp ({missing} not reached by solve_ivp)")
        print(f"  max relative error  liftoff {errs[:, 0].max():.2e}  apex {errs[:, 1].max():.2e}"
              f"  t_stance {errs[:, 2].max():.2e}   (target 1e-8)")
        print(f"  median RHS evaluations per stride: {np.median(out[:, FIELD['n_rhs']]):.0f}")
        n_py = min(args.python_points, len(apex))
        us_py = 1e6 * pure_python_baseline(apex[:n_py], ctrl[:n_py])
        print(f"  solve_ivp, Python RHS      : {us_py:9.1f} us/stride (median of {n_py})")
        print(f"  solve_ivp, compiled RHS    : {us_ref:9.1f} us/stride (median of {n_ref})")
        print(f"  tslip compiled DOP853      : {us_ours:9.2f} us/stride (median of "
              f"{args.repeats} batch runs)")
        print(f"  ratio vs Python-RHS solve_ivp  : {us_py / us_ours:7.0f}x")
        print(f"  ratio vs compiled-RHS solve_ivp: {us_ref / us_ours:7.0f}x")
        us_last = us_ours
    bench_approximation(us_last)


def bench_approximation(us_numerical: float, n: int = 1_000_000, repeats: int = 5) -> None:
    """Throughput of the batched approximate map (all three corrections) on one core."""
    from tslip import Model
    from tslip.approximation import approximate_batch
    from tslip.dynamics import C_ALPHA, C_KV
    from tslip.reference import random_points

    apex, ctrl = random_points(n, 1, seed=99)
    phys = Model().physical()
    approximate_batch(apex[:10], ctrl[:10, C_ALPHA], ctrl[:10, C_KV], phys)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        approximate_batch(apex, ctrl[:, C_ALPHA], ctrl[:, C_KV], phys)
        times.append(time.perf_counter() - t0)
    rate = n / float(np.median(times))
    print(f"\n[approximation] {n:,} points, the three corrections per point")
    print(f"  {rate / 1e6:.2f} million strides/s (target >= 2), "
          f"{1e6 / rate:.3f} us/stride: {us_numerical * rate / 1e6:.0f}x faster than the "
          f"compiled numerical map")


if __name__ == "__main__":
    main()
