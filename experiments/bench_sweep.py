"""Benchmark: points/s of `tslip sweep` with n_jobs 1 and 2, and peak memory of the process tree.

    python experiments/bench_sweep.py [--repeats 3] [--full]

It sweeps a 312,500-point subgrid of Table 6.1 (every 4th z, every 5th theta; all of
xd, thetadot, alpha_rel and k_v) with each worker count, in fresh run folders, as a user
would (`tslip sweep ... --no-progress`), and projects the full 5.25-million-point grid.
``--full`` then runs `grid=table6_1 n_jobs=2` once and reports its wall time and peak memory.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from _measure import run_measured

SUBGRID = ["grid=table6_1", "grid.z.step=0.4", "grid.theta.step=5"]
SUBGRID_POINTS = 10 * 5 * 5 * 2 * 25 * 25
FULL_POINTS = 5_250_000


def run_sweep(args: list[str]) -> tuple[float, float, dict]:
    """(wall seconds, peak tree RSS in MiB, manifest summary) of one `tslip sweep` run."""
    wall, peak = run_measured([sys.executable, "-m", "tslip", "sweep", *args, "--no-progress"])
    run = next(a.split("=", 1)[1] for a in args if a.startswith("out="))
    summary = json.loads((Path(run) / "manifest.json").read_text())["summary"]
    return wall, peak, summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="also run the full grid once")
    ap.add_argument("--full-out", default="results/table6_1")
    args = ap.parse_args()

    rates: dict[int, list[float]] = {1: [], 2: []}
    steady: dict[int, list[float]] = {1: [], 2: []}
    start: dict[int, list[float]] = {1: [], 2: []}
    peaks: dict[int, float] = {1: 0.0, 2: 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for n_jobs in (1, 2):
                # fixed cost: process start, imports, worker start-up, JIT cache load
                t_fixed, _, _ = run_sweep(["grid=smoke", "chunk_size=24", f"n_jobs={n_jobs}",
                                           f"out={tmp}/smoke-{n_jobs}-{r}"])
                out = f"{tmp}/run-{n_jobs}-{r}"
                wall, peak, _ = run_sweep([*SUBGRID, f"n_jobs={n_jobs}", f"out={out}"])
                rates[n_jobs].append(SUBGRID_POINTS / wall)
                steady[n_jobs].append(SUBGRID_POINTS / (wall - t_fixed))
                start[n_jobs].append(t_fixed)
                peaks[n_jobs] = max(peaks[n_jobs], peak)
                print(f"  n_jobs={n_jobs} run {r + 1}: {wall:6.1f} s ({t_fixed:.1f} s fixed), "
                      f"{SUBGRID_POINTS / wall:9,.0f} points/s, peak {peak:6.0f} MiB")

    def med(d):
        return {k: sorted(v)[len(v) // 2] for k, v in d.items()}

    m_rate, m_steady, m_start = med(rates), med(steady), med(start)
    print(f"\nsubgrid of {SUBGRID_POINTS:,} points, medians of {args.repeats}")
    for k in (1, 2):
        print(f"  n_jobs={k}: {m_rate[k]:9,.0f} points/s whole command, "
              f"{m_steady[k]:9,.0f} points/s after the {m_start[k]:.1f} s fixed cost, "
              f"peak memory {peaks[k]:6.0f} MiB")
    print(f"  parallel efficiency 1 -> 2 workers: {m_rate[2] / m_rate[1]:.2f}x whole command, "
          f"{m_steady[2] / m_steady[1]:.2f}x after the fixed cost (target >= 1.8x)")
    projected = m_start[2] + FULL_POINTS / m_steady[2]
    print(f"  projected full grid (5.25 M points) with n_jobs=2: {projected / 60:.1f} min "
          f"(target <= 10 min)")
    if args.full:
        wall, peak, summary = run_sweep(["grid=table6_1", "n_jobs=2", f"out={args.full_out}"])
        print(f"\nfull grid, n_jobs=2: {wall / 60:.1f} min wall, peak memory {peak:.0f} MiB")
        print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
