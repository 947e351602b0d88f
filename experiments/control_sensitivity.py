"""Experiment: how much a controller's outcome moves when its random starts move by round-off.

    python experiments/control_sensitivity.py [--starts 1000] [--eps 1e-12] [--controllers ...]

The control study's convergence runs (``conf/control.yaml``: its starts, strides, tolerance)
for each controller, once from the starts and once from the starts scaled by (1 + eps) with
a random sign per component. A run converges when it is alive and within the tolerance of X*
after the last stride. Prints, per controller, how many of the starts change their outcome
and the largest change of the final error among those that keep it. A controller whose
decision is a continuous function of the state changes no outcome at eps = 1e-12.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from tslip import control_study as cs
    from tslip.config import compose
    from tslip.controllers import run, schedule

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=1000)
    ap.add_argument("--eps", type=float, default=1e-12)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--controllers", nargs="*", default=None)
    args = ap.parse_args()
    study, _, _ = cs.study_from(compose("control", ["out=/tmp/control_sensitivity"]))
    names = args.controllers or list(study.controllers)
    x_star = study.x_star()
    targets = schedule(x_star[:2], study.convergence["strides"])
    X0 = cs.random_starts(study.convergence, args.starts)
    sign = np.random.default_rng(args.seed).choice([-1.0, 1.0], size=X0.shape)
    X1 = X0 * (1.0 + args.eps * sign)
    print(f"{args.starts} starts of the control study, {study.convergence['strides']} strides, "
          f"moved by a relative {args.eps:g}; tolerance {study.tolerance:g}")
    for name in names:
        finals = []
        for X in (X0, X1):
            controller, plant = cs._controller(study, name, "nominal", targets)
            loop = run(controller, plant, study.tol(), X, targets)
            finals.append(loop.errors()[:, -1])
        ok = [np.isfinite(f) & (f < study.tolerance) for f in finals]
        flips = int(np.sum(ok[0] != ok[1]))
        same = ok[0] == ok[1]
        both = same & np.isfinite(finals[0]) & np.isfinite(finals[1])
        moved = float(np.max(np.abs(finals[0][both] - finals[1][both]), initial=0.0))
        print(f"  {name:22s} converged {ok[0].mean():6.1%} -> {ok[1].mean():6.1%}; "
              f"outcome changed at {flips} starts; final error moved by up to {moved:.1e} "
              f"where it did not")


if __name__ == "__main__":
    main()
