"""Benchmark: `tslip basin` at full size (3 panels x 100 x 100 initial states, 30 s each).

    python experiments/bench_basin.py [--repeats 3] [--n-jobs 2]

Each repeat runs the command as a user would, into a fresh folder, and samples the peak memory
of its process tree. It runs the tslip that is installed (or on PYTHONPATH), from a folder
away from any checkout. Target: 3 minutes or less on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile

from _measure import run_measured


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n-jobs", type=int, default=2)
    args = ap.parse_args()
    walls, peaks = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            # run in tmp: `python -m` puts the working folder first on the path
            wall, peak = run_measured([sys.executable, "-m", "tslip", "basin",
                                       f"n_jobs={args.n_jobs}", f"out={tmp}/basin-{r}",
                                       "--no-progress"], cwd=tmp)
            walls.append(wall)
            peaks.append(peak)
            print(f"  run {r + 1}: {wall:.1f} s, peak {peak:.0f} MiB")
    print(f"tslip basin, 30,000 closed-loop runs of 30 s, n_jobs={args.n_jobs}: median "
          f"{statistics.median(walls):.1f} s (target <= 180 s), peak {max(peaks):.0f} MiB")


if __name__ == "__main__":
    main()
