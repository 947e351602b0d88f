"""Benchmark: `tslip report` on a synthetic 5.25-million-row store with the sweep's schema.

    python experiments/bench_report.py [--rows 5250000] [--keep DIR]

The generator takes the exact columns and types of a real sweep chunk (computed on a few
points) and fills 263 chunk files of 20,000 rows with random values: 71 % of the rows valid
(the thesis' share), theta-dot in {0, 15} deg/s, alpha_rel and k_v on the Table 6.1 values,
log-normal PEs. It then times `tslip report run=...` in a fresh process and samples the peak
memory of its process tree. Targets: 60 s or less, below 2 GiB.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from _measure import run_measured


def make_store(path: Path, rows: int, chunk: int = 20_000, seed: int = 0) -> None:
    from tslip import config, store
    from tslip.prediction import SWEEP_STATUS
    from tslip.sweep import compute_chunk, settings_from

    settings = settings_from(config.compose("sweep", ["grid=smoke"]))
    template = compute_chunk(settings.science, 0, 6)
    rng = np.random.default_rng(seed)
    alpha_rel = np.round(np.arange(-0.4, 0.2001, 0.025), 6)
    omega0 = np.sqrt(np.arange(8, 33) * 1000.0 / 80.0)
    others = [s for s in SWEEP_STATUS if s != "valid"]
    (path / "data").mkdir(parents=True)
    for k, start in enumerate(range(0, rows, chunk)):
        n = min(chunk, rows - start)
        cols = {}
        for name, dtype in template.dtypes.items():
            if name == "idx":
                cols[name] = np.arange(start, start + n, dtype=np.int64)
            elif name == "status":
                valid = rng.random(n) < 0.7126
                cols[name] = np.where(valid, "valid", rng.choice(others, n))
            elif not pd.api.types.is_numeric_dtype(dtype):
                cols[name] = np.full(n, "ok")
            elif name.startswith("pe_"):
                cols[name] = rng.lognormal(0.7, 0.8, n)
            elif name == "thetadot_a":
                cols[name] = rng.choice([0.0, np.deg2rad(15.0)], n)
            elif name == "alpha_rel":
                cols[name] = rng.choice(alpha_rel, n)
            elif name == "omega0":
                cols[name] = rng.choice(omega0, n)
            else:
                cols[name] = rng.random(n)
        store.write_table(pd.DataFrame(cols)[list(template.columns)],
                          path / "data" / f"chunk-{k:06d}.parquet")
    store.write_json({"config_hash": "synthetic", "points": rows, "tslip_version": "bench",
                      "git_revision": "bench", "config": settings.resolved},
                     path / "manifest.json")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=5_250_000)
    ap.add_argument("--keep", default=None, help="build the store here and keep it")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(args.keep) if args.keep else Path(tmp) / "synthetic"
        if not (run / "manifest.json").exists():
            make_store(run, args.rows)
        wall, peak = run_measured([sys.executable, "-m", "tslip", "report", f"run={run}"])
    print(f"tslip report on a synthetic {args.rows:,}-row store: {wall:.1f} s wall "
          f"(target <= 60 s), peak memory {peak:.0f} MiB (target < 2048 MiB)")


if __name__ == "__main__":
    main()
