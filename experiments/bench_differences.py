"""Benchmark: forward against central differences for the numerical map's Jacobian in the
deadbeat controller (``controller.solver.differences_numerical``), in one run.

    python experiments/bench_differences.py [--decisions 300] [--chunks 8]

1. ``--decisions`` cold-start decisions from random apex states toward X* (``solve_rows`` from
   v = 0), with each scheme and step, against a reference solve by central differences at a
   step of 1e-3 (truncation ~1e-6 h^2, noise ~1e-10 / 1e-3): strides a decision, the largest
   distance of the inputs (scaled) and of the next apex (z, xdot) from the reference's, over the
   decisions whose targets are reachable (cost < 1e-6).
2. ``--chunks`` chunks (250 starts each, spread over the grid) of the full control study's
   deadbeat_numerical basin with central at 1e-5 and forward at the configured step: strides
   (counted on the numpy iterations, which take the compiled ones' steps), CPU time (the
   compiled iterations, as the study runs), stable rows (final error < 1 %) and the largest
   difference of the final apexes on the rows stable in both.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

#: (scheme, step) of each solve: the reference first, then central as before, forward.
SCHEMES = (("central", 1e-3), ("central", 1e-5), ("forward", 1e-5), ("forward", 3e-6),
           ("forward", 1e-6))


def counting(F):
    calls = [0]

    def G(X, U):
        calls[0] += len(X)
        return F(X, U)
    return G, calls


def decisions(n: int) -> None:
    from omegaconf import OmegaConf

    from tslip import Model, Tolerances
    from tslip import config as C
    from tslip.controllers import controller_from, deadbeat_residual, solve_rows

    cfg = C.compose("simulate", ["model=embedded", "controller=deadbeat_numerical"])
    cc = controller_from(OmegaConf.to_container(cfg.controller, resolve=True))
    design = cc.design(Model(name="embedded"), Tolerances())
    F, calls = counting(design.numerical())  # a wrapped map: the numpy iterations, counted
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(1.1, 1.6, n), rng.uniform(2, 6, n),
                         np.radians(rng.uniform(-10, 10, n)), np.radians(rng.uniform(-50, 50, n))])
    t = np.tile(design.x_star[:2], (n, 1))
    c = np.tile(design.nominal, (n, 1))
    lo, hi = design.bounds.scaled(design.nominal)
    res = deadbeat_residual(F, X, t, c, np.zeros((n, 2)), design.bounds.scale, design.mu)
    got = {}
    for scheme, h in SCHEMES:
        calls[0] = 0
        opts = replace(design.opts_numerical, differences=scheme, fd_step=h)
        V, cost, _ = solve_rows(res, np.zeros((n, 3)), lo, hi, opts)
        got[(scheme, h)] = V, F(X, c + V * design.bounds.scale)[:, :2], cost, calls[0] / n
    V_ref, Y_ref, cost_ref, _ = got[SCHEMES[0]]
    ok = np.isfinite(cost_ref) & (cost_ref < 1e-6)
    print(f"{n} cold-start decisions toward X*, {ok.sum()} with a reachable target; against "
          f"central differences at 1e-3:")
    for (scheme, h), (V, Y, _, strides) in got.items():
        dV = np.abs(V - V_ref)[ok].max()
        dY = np.abs(Y - Y_ref)[ok].max()
        print(f"  {scheme:8s} step {h:.0e}: {strides:6.1f} strides a decision, inputs within "
              f"{dV:.1e} (scaled), next apex (z, xdot) within {dY:.1e}")


def basin(n_chunks: int) -> None:
    import tempfile

    import tslip.controllers as C
    from tslip import control_study as cs
    from tslip.config import compose

    strides = [0]
    step, residual = C.step, C.deadbeat_residual

    def counted(model, X, U, tol, inputs):
        strides[0] += len(X)
        return step(model, X, U, tol, inputs)

    def numpy_only(F, *args):  # the numpy iterations: every stride passes through C.step
        r = residual(F, *args)
        if isinstance(F, C.NumericalMap):
            del r.solve
        return r

    frames = {}
    try:
        for scheme, h in (("central", 1e-5), ("forward", None)):
            over = [f"controller.solver.differences_numerical={scheme}",
                    "controllers.lqr=false", "controllers.deadbeat_approx=false",
                    "controllers.deadbeat_approx_open=false", "controllers.mpc=false"]
            if h is not None:
                over.append(f"controller.solver.fd_step_numerical={h}")
            with tempfile.TemporaryDirectory() as tmp:  # nothing is written there
                study, _, _ = cs.study_from(compose("control", over + [f"out={tmp}/control"]))
            keys = [k for k, ch in enumerate(study.chunks()) if ch[0] == "basin"]
            keys = keys[::max(1, len(keys) // n_chunks)][:n_chunks]
            # the strides, counted on the numpy iterations (the compiled ones of tslip.lm,
            # which the study runs, take the same steps but call the stride kernel directly)
            C.step, C.deadbeat_residual = counted, numpy_only
            strides[0] = 0
            for k in keys:
                cs.compute_chunk(study, k)
            C.step, C.deadbeat_residual = step, residual
            t0 = time.process_time()  # the CPU time, as the study runs
            frame = np.concatenate([cs.compute_chunk(study, k)[["z", "xd", "alive", "error_full"]]
                                    .to_numpy(dtype=np.float64) for k in keys])
            frames[scheme] = frame, strides[0], time.process_time() - t0
    finally:
        C.step, C.deadbeat_residual = step, residual
    (a, sa, ta), (b, sb, tb) = frames["central"], frames["forward"]
    stable_a = (a[:, 2] > 0) & (a[:, 3] < 0.01)
    stable_b = (b[:, 2] > 0) & (b[:, 3] < 0.01)
    both = stable_a & stable_b
    print(f"\n{len(a):,} starts of the full basin ({n_chunks} chunks), deadbeat_numerical:")
    print(f"  central 1e-5: {sa:,} strides, {ta:.2f} s CPU; forward: {sb:,} strides, {tb:.2f} s "
          f"CPU ({sa / sb:.2f}x fewer strides, {ta / tb:.2f}x less CPU)")
    print(f"  stable rows: {stable_a.sum():,} and {stable_b.sum():,}, "
          f"{np.sum(stable_a != stable_b)} differ; final apexes of the rows stable in both within "
          f"{np.abs(a[both, :2] - b[both, :2]).max():.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=300)
    ap.add_argument("--chunks", type=int, default=8)
    args = ap.parse_args()
    if not (1 <= args.decisions <= 100_000 and 0 <= args.chunks <= 40):
        ap.exit(2, "bench_differences.py: --decisions must be 1-100000, --chunks 0-40\n")
    decisions(args.decisions)
    if args.chunks:
        basin(args.chunks)


if __name__ == "__main__":
    main()
