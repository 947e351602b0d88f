"""Benchmark: `tslip control` of this checkout against its baseline, and their results.

    python experiments/bench_control.py [--baseline REV] [--runs 3] [--full] [--n-jobs 2]

Runs the control study as a user would (``tslip control ... --no-progress``), into fresh
folders, for the baseline revision (default: the merge base with main) and this checkout in
turn (A B A B ...), after one untimed warm-up each (numba's caches), from a folder away from the
checkout (``python -m`` puts the working folder first on the path). Default size: the CI
preset's control stage; ``--full``: the full study (1,000 starts, 100 x 100 basins).
Prints the median wall times, the ratio pair by pair, and whether every column of the two
versions' result chunks is equal (the decision times, which are measured, apart).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_stride import baseline_rev, export_tree, tree_env

from _measure import run_measured

#: The CI preset's control stage (conf/preset/ci.yaml).
CI = ["convergence.starts=50", "basin.z.step=0.1", "basin.xd.step=0.7", "mismatch.starts=20",
      "timing.starts=2", "timing.strides=10"]
#: Columns that hold measured times, not results.
TIMED = ("decision_us", "time_s", "wall_s")


def results(out: Path) -> dict:
    """Every chunk's columns (name -> array), times apart."""
    import pyarrow.parquet as pq

    got = {}
    for path in sorted(out.rglob("*.parquet")):
        table = pq.read_table(path)
        for name in table.column_names:
            if not any(t in name for t in TIMED):
                got[f"{path.relative_to(out)}:{name}"] = table[name].to_numpy(zero_copy_only=False)
    return got


def compare(a: dict, b: dict) -> tuple[int, list[str]]:
    """(columns compared, names of those that differ: NaN-aware, bit for bit for floats)."""
    differ = [k for k in sorted(set(a) | set(b)) if k not in a or k not in b]
    for k in sorted(set(a) & set(b)):
        x, y = a[k], b[k]
        same = (x.shape == y.shape and (np.array_equal(x, y, equal_nan=True)
                if x.dtype.kind == "f" else np.array_equal(x, y)))
        if not same:
            differ.append(k)
    return len(set(a) & set(b)), differ


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="git revision (default: merge base)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="the full study, not the CI size")
    ap.add_argument("--n-jobs", type=int, default=2)
    args = ap.parse_args()
    rev = args.baseline or baseline_rev()
    size = [] if args.full else CI
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        versions = {f"baseline {rev[:10]}": tree_env(export_tree(rev, tmp / "base"), tmp / "nb"),
                    "this checkout": tree_env(None)}
        versions["this checkout"]["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
        walls = {label: [] for label in versions}
        outs = {}
        for rep in range(args.runs + 1):
            for k, (label, env) in enumerate(versions.items()):
                out = tmp / f"out-{k}-{rep}"
                wall, _ = run_measured([sys.executable, "-m", "tslip", "control", *size,
                                        f"n_jobs={args.n_jobs}", f"out={out}", "--no-progress"],
                                       env=env, cwd=tmp)
                outs[label] = out
                if rep:  # the first round warms the numba caches
                    walls[label].append(wall)
        for label, w in walls.items():
            print(f"{label:>22}: median {statistics.median(w):6.1f} s  (runs: "
                  + ", ".join(f"{x:.1f}" for x in w) + ")")
        base, ours = walls.values()
        pairs = [b / o for b, o in zip(base, ours)]
        print(f"ratio (pair by pair, median): {statistics.median(pairs):.2f}x faster")
        n, differ = compare(*(results(out) for out in outs.values()))
        print(f"results: {n} columns compared, {len(differ)} differ"
              + (": " + ", ".join(differ[:12]) if differ else " (bit for bit)"))


if __name__ == "__main__":
    main()
