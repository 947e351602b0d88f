"""Benchmark: the compiled ground truth against its baseline and scipy's solve_ivp, in one run.

    python experiments/bench_stride.py [--points 500] [--repeats 7] [--baseline REV]

For each model it draws random points across the Table 6.1 ranges (alpha within +-0.4 rad of
113 deg) and keeps those that reach the next apex; the embedded points once more with the
sweep's pitch (no PD torque, thetadot_a = 0 or 15 deg/s, ``CASES``). It times
``apex_map_batch`` on them for this checkout and for the baseline revision (``git archive``
of REV, default the merge base with main), alternately in fresh processes (A B A B ...),
each the median of ``--repeats`` batch runs in CPU time (so that other load on a shared
machine counts less). Both are checked against solve_ivp (DOP853, rtol 1e-12, atol 1e-14),
and solve_ivp is timed with the right-hand side as plain Python (what a Python user writes;
numba disabled in a subprocess) and with our compiled right-hand side. The compile time and
the cache-load time of each tree are measured in two fresh processes sharing a new numba cache
directory, and their ratio printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REF_RTOL, REF_ATOL = 1e-12, 1e-14

FIRST_CALL = """
import time, numpy as np
t0 = time.perf_counter()
from tslip import Model, apex_map_batch, controls_for
m = Model()
apex_map_batch([[1.2301, 4.1611, 0, 0]], controls_for(m, np.deg2rad(113.0)), m.physical())
print(time.perf_counter() - t0)
"""

#: Run in a subprocess on a source tree: median CPU seconds per stride of apex_map_batch.
TIMED_BATCH = """
import json, sys, time, numpy as np
from tslip import Model, apex_map_batch
from tslip.stride import FIELD
try:
    from tslip.dynamics import CONTROLS
except ImportError:                      # older trees kept the controls names in stride.py
    from tslip.stride import CONTROLS
apex, ctrl = np.load(sys.argv[1]), np.load(sys.argv[2])
# the controls row by name: this tree's columns, taken from the checkout's (argv[5])
names = json.loads(sys.argv[5])
ctrl = np.ascontiguousarray(ctrl[:, [names.index(c) for c in CONTROLS]])
phys = Model().physical()
out, status = apex_map_batch(apex, ctrl, phys)
ts = []
for _ in range(int(sys.argv[4])):
    t0 = time.thread_time()
    apex_map_batch(apex, ctrl, phys)
    ts.append(time.thread_time() - t0)
np.save(sys.argv[3], out)
print(json.dumps({"s_per_stride": float(np.median(ts)) / len(apex), "fields": FIELD}))
"""

PURE_PYTHON = """
import sys, time, numpy as np
from tslip import Model
from tslip.reference import apex_map_scipy
apex, ctrl = np.load(sys.argv[1]), np.load(sys.argv[2])
phys = Model().physical()
ts = []
for a, c in zip(apex, ctrl):
    t0 = time.thread_time()
    apex_map_scipy(a, c, phys, rtol=float(sys.argv[3]), atol=float(sys.argv[4]))
    ts.append(time.thread_time() - t0)
print(np.median(ts))
"""


#: (model code, name, with the pitch of the Table 6.1 sweep): the random points of
#: ``tslip.reference.random_points``, and the embedded ones as the sweep runs them.
CASES = ((0, "cpp", False), (1, "embedded", False),
         (1, "embedded, sweep pitch: kp = kd = 0, half at thetadot_a = 0", True))


def table6_1_pitch(apex, ctrl):
    """The points with the pitch of the Table 6.1 sweep: no PD torque, and thetadot_a on its
    axis {0, 15} deg/s, half each (without PD torque the kernel takes sin and cos of the pitch
    once per stance at thetadot = 0 and once per step otherwise: dynamics.start_pitch)."""
    from tslip.dynamics import C_KD, C_KP

    apex, ctrl = apex.copy(), ctrl.copy()
    ctrl[:, [C_KP, C_KD]] = 0.0
    apex[:, 3] = np.where(np.arange(len(apex)) % 2 == 0, 0.0, np.deg2rad(15.0))
    return apex, ctrl


def baseline_rev() -> str:
    """The merge base of this branch with main (the code before this branch's changes)."""
    return subprocess.run(["git", "merge-base", "HEAD", "main"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()


def export_tree(rev: str, into: Path) -> Path:
    """``tslip/`` of revision ``rev`` into ``into`` (for PYTHONPATH), with its ``conf/`` as
    ``tslip/conf`` (the package layout of an installed tslip)."""
    for folder, dest in (("tslip", into), ("conf", into / "tslip")):
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "archive", rev, folder], cwd=ROOT, capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return into


def tree_env(tree: Path | None, cache: Path | None = None) -> dict:
    """Environment running ``tree``'s tslip (None: this checkout), with its own numba cache."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
        env["NUMBA_CACHE_DIR"] = str(cache or tree / ".numba-cache")
    return env


def first_call_times(env: dict | None = None,
                     cache: Path | None = None) -> tuple[float, float]:
    """(compile, cache-load) seconds of import + first stride, in two fresh processes of
    ``env``'s tree (None: this checkout) sharing the empty numba cache ``cache`` (None: a
    temp folder)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**(env or os.environ), "NUMBA_CACHE_DIR": str(cache or tmp)}
        run = [sys.executable, "-c", FIRST_CALL]
        times = [float(subprocess.run(run, env=env, capture_output=True, text=True, check=True,
                                      cwd=tmp).stdout) for _ in range(2)]
    return times[0], times[1]


def timed_batch(env, fa, fc, fo, repeats) -> tuple[float, dict]:
    """(median CPU seconds per stride, that tree's output field -> column)."""
    # cwd away from the checkout, so that only PYTHONPATH (or the install) decides the tslip
    from tslip.dynamics import CONTROLS
    res = subprocess.run([sys.executable, "-c", TIMED_BATCH, fa, fc, fo, str(repeats),
                          json.dumps(CONTROLS)], env=env,
                         capture_output=True, text=True, check=True, cwd=Path(fa).parent)
    got = json.loads(res.stdout.strip().splitlines()[-1])
    return got["s_per_stride"], got["fields"]


def python_rhs_baseline(fa, fc, rtol, atol) -> float:
    """Median seconds per stride of solve_ivp with the RHS as plain Python (numba disabled)."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    res = subprocess.run([sys.executable, "-c", PURE_PYTHON, fa, fc, str(rtol), str(atol)],
                         env=env, capture_output=True, text=True, check=True,
                         cwd=Path(fa).parent)
    return float(res.stdout)


def med(v) -> float:
    return float(np.median(v))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=7, help="batch runs per process")
    ap.add_argument("--rounds", type=int, default=3, help="A B process pairs per model")
    ap.add_argument("--baseline", default=None, help="git revision (default: merge base "
                    "with main)")
    ap.add_argument("--scipy-points", type=int, default=60,
                    help="points checked against (and timed with) solve_ivp, compiled RHS")
    ap.add_argument("--python-points", type=int, default=40,
                    help="points for the plain-Python-RHS solve_ivp baseline")
    args = ap.parse_args()

    from tslip import Model, apex_map_batch
    from tslip.reference import apex_map_scipy, random_points, relative_error
    from tslip.stride import FIELD

    rev = args.baseline or baseline_rev()
    print(f"baseline: revision {rev[:12]}; times are CPU time per stride, medians")
    lo = [f"lo_{s}" for s in ("x", "z", "xd", "zd", "theta", "thetadot")]
    apx = [f"apex_{s}" for s in ("x", "z", "xd", "theta", "thetadot")]
    phys = Model().physical()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base_env = tree_env(export_tree(rev, tmp / "baseline"))
        ours_env = tree_env(None)
        # the first call compiles each tree's kernels into an empty cache (the baseline's own,
        # which its timed processes then load), then a second process loads them
        first = {"ours": first_call_times(), "baseline": first_call_times(
            base_env, Path(base_env["NUMBA_CACHE_DIR"]))}
        for name, (t_compile, t_load) in first.items():
            print(f"first call in a fresh process, {name:8s}: compile {t_compile:6.1f} s, "
                  f"cache load {t_load:.2f} s (import included)")
        print(f"  first compile, baseline / ours: "
              f"{first['baseline'][0] / first['ours'][0]:.2f}x")
        for code, name, sweep_pitch in CASES:
            apex, ctrl = random_points(args.points, code, seed=2026 + code)
            if sweep_pitch:
                apex, ctrl = table6_1_pitch(apex, ctrl)
            out, status = apex_map_batch(apex, ctrl, phys)
            keep = status == 0
            apex, ctrl = apex[keep], ctrl[keep]
            fa, fc = str(tmp / "a.npy"), str(tmp / "c.npy")
            np.save(fa, apex)
            np.save(fc, ctrl)
            fo_b, fo_o = str(tmp / "ob.npy"), str(tmp / "oo.npy")
            t_base, t_ours = [], []
            for _ in range(args.rounds):
                t, f_base = timed_batch(base_env, fa, fc, fo_b, args.repeats)
                t_base.append(t)
                t_ours.append(timed_batch(ours_env, fa, fc, fo_o, args.repeats)[0])
            out_b, out_o = np.load(fo_b), np.load(fo_o)
            n_ref = min(args.scipy_points, len(apex))
            ref_t, err_o, err_b = [], [], []
            for i in range(n_ref):
                t0 = time.thread_time()
                ref = apex_map_scipy(apex[i], ctrl[i], phys, rtol=REF_RTOL, atol=REF_ATOL)
                ref_t.append(time.thread_time() - t0)
                if ref is None:
                    continue
                for o, f, errs in ((out_o, FIELD, err_o), (out_b, f_base, err_b)):
                    errs.append(max(relative_error(o[i, [f[k] for k in lo]], ref["lo"]),
                                    relative_error(o[i, [f[k] for k in apx]], ref["apex"]),
                                    relative_error(o[i, f["t_stance"]], ref["t_stance"])))
            np.save(fa, apex[:args.python_points])
            np.save(fc, ctrl[:args.python_points])
            us_py = 1e6 * python_rhs_baseline(fa, fc, REF_RTOL, REF_ATOL)
            us_ref, us_b, us_o = 1e6 * med(ref_t), 1e6 * med(t_base), 1e6 * med(t_ours)
            # every field both trees write, by name (n_rhs aside: it counts work, not a state)
            common = [k for k in f_base if k in FIELD and k != "n_rhs"]
            o_c = out_o[:, [FIELD[k] for k in common]]
            b_c = out_b[:, [f_base[k] for k in common]]
            same = np.nanmax(np.abs(o_c - b_c) / np.maximum(np.abs(b_c), 1.0))
            print(f"\n[{name}] {args.points} random points, {len(apex)} reach the next apex; "
                  f"{len(err_o)} checked against solve_ivp rtol {REF_RTOL:g}")
            print(f"  max relative error vs solve_ivp (liftoff, apex, t_stance): ours "
                  f"{max(err_o):.2e}, baseline {max(err_b):.2e}   (target <= 1e-8)")
            print(f"  ours vs baseline, the {len(common)} shared fields: "
                  f"max |diff| / max(|baseline|, 1) = {same:.1e}")
            print(f"  median RHS evaluations per stride: ours "
                  f"{np.median(out_o[:, FIELD['n_rhs']]):.0f}, baseline "
                  f"{np.median(out_b[:, f_base['n_rhs']]):.0f}")
            print(f"  solve_ivp, Python RHS      : {us_py:9.1f} us/stride (median of "
                  f"{min(args.python_points, len(apex))})")
            print(f"  solve_ivp, compiled RHS    : {us_ref:9.1f} us/stride (median of {n_ref})")
            print(f"  baseline compiled DOP853   : {us_b:9.2f} us/stride (median of "
                  f"{args.rounds} processes x {args.repeats} batch runs: "
                  f"{', '.join(f'{1e6 * t:.2f}' for t in t_base)})")
            print(f"  tslip compiled DOP853      : {us_o:9.2f} us/stride (median of "
                  f"{args.rounds} processes x {args.repeats} batch runs: "
                  f"{', '.join(f'{1e6 * t:.2f}' for t in t_ours)})   (target <= 5)")
            print(f"  ratio vs Python-RHS solve_ivp  : ours {us_py / us_o:6.0f}x, baseline "
                  f"{us_py / us_b:6.0f}x   (target >= 550x)")
            print(f"  ratio vs compiled-RHS solve_ivp: ours {us_ref / us_o:6.0f}x, baseline "
                  f"{us_ref / us_b:6.0f}x")
            print(f"  speed-up over the baseline     : {us_b / us_o:6.2f}x (pairwise median "
                  f"{med(np.array(t_base) / np.array(t_ours)):.2f}x)")
            us_last = us_o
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
        t0 = time.thread_time()
        approximate_batch(apex, ctrl[:, C_ALPHA], ctrl[:, C_KV], phys)
        times.append(time.thread_time() - t0)
    rate = n / float(np.median(times))
    print(f"\n[approximation] {n:,} points, the three corrections per point")
    print(f"  {rate / 1e6:.2f} million strides/s (target >= 2), "
          f"{1e6 / rate:.3f} us/stride: {us_numerical * rate / 1e6:.0f}x faster than the "
          f"compiled numerical map")


if __name__ == "__main__":
    main()
