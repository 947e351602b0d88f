"""Benchmark: `tslip report` on a synthetic store of the full Table 6.1 grid, beside a
baseline version of tslip, in the same run.

    python experiments/bench_report.py [--runs 3] [--baseline main] [--scale 1] [--keep DIR]

The store has the exact columns of a real sweep chunk (computed on a few points), the grid
inputs of `grid=table6_1` in ``idx`` order, 263 chunks of 20,000 rows, the statuses' columns
filled so that every validity reading keeps a realistic share (about 9 % valid under the
thesis' rules, as the real sweep's 8.6 %), no states for failed strides (NaN, not nulls, and
non-nullable fields, as a sweep writes them), log-normal PEs, and
a complete manifest with each chunk's rows and sha256, so every version's reader verifies it
as a real one. ``--store DIR`` benchmarks an existing sweep store instead (e.g.
results/full/sweep).

Each version runs ``python -m tslip report run=<store>`` in a fresh process after one
untimed warm-up (numba's cache, matplotlib's font cache); the medians of ``--runs`` timed runs
of wall time and of the peak resident memory of the whole process tree (parent, figure
processes) are printed. The baseline is ``--baseline`` (a git revision) checked out into a
temporary folder and run from there with its own numba cache; ``--baseline none`` skips it.

``--scale N`` makes the store N times as long (N x 263 chunks: hard links to the same
chunk files, so a 10x store costs no disk; their records have no index ranges, since the
copies repeat idx, so the report reads the key axes from the columns) to show that the
report's peak memory does not grow with the store; only this version runs on it (the
baseline holds every valid row in memory). Targets (issue 12): <= 5 s on the full store,
< 1 GiB at 10x.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from bench_stride import export_tree

from _measure import run_measured

ROOT = Path(__file__).resolve().parents[1]
CHUNK = 20_000


def sweep_like(frame: pd.DataFrame):
    """``frame`` as the pyarrow Table a sweep writes: NaN kept as NaN (``from_pandas`` would
    make them nulls, which a sweep's chunk never holds) and every field non-nullable."""
    import pyarrow as pa

    arrays = [pa.array(frame[c].to_numpy()) for c in frame.columns]
    return pa.Table.from_arrays(arrays, schema=pa.schema(
        [pa.field(c, a.type, nullable=False) for c, a in zip(frame.columns, arrays)]))


def make_store(path: Path, scale: int = 1, seed: int = 0) -> int:
    """A synthetic, verifiable full-grid store at ``path``; returns its row count."""
    from tslip import config, store
    from tslip.grid import Grid
    from tslip.sweep import chunk_table, settings_from

    settings = settings_from(config.compose("sweep", ["grid=table6_1", f"out={path}"]))
    grid = Grid.from_config(settings.resolved["grid"])
    # the columns the store keeps (``compute_chunk`` adds the ones ``load`` derives)
    template = chunk_table(settings_from(config.compose("sweep", ["grid=smoke"])).science,
                           0, 6).to_pandas()
    rng = np.random.default_rng(seed)
    outcomes = np.array(["ok", "falls", "liftoff_downward", "no_touchdown"])
    (path / "data").mkdir(parents=True)
    entries = []
    chunks = grid.chunks(CHUNK)
    for k, (start, stop) in enumerate(chunks):
        n = stop - start
        pts = grid.points(start, stop)
        cols = {}
        for name, dtype in template.dtypes.items():
            if name == "idx":
                cols[name] = pts["idx"]
            elif name in ("z_a", "xd_a", "theta_a", "thetadot_a", "alpha_rel", "kv"):
                cols[name] = pts[{"z_a": "z", "xd_a": "xd", "theta_a": "theta",
                                  "thetadot_a": "thetadot"}.get(name, name)]
            elif name == "omega0":
                cols[name] = np.sqrt(pts["kv"] / 80.0)
            elif name == "num_outcome":
                cols[name] = rng.choice(outcomes, n, p=[0.7, 0.14, 0.15, 0.01])
            elif name in ("status", "num_status"):
                cols[name] = np.full(n, "valid")
            elif name == "approx_status":
                cols[name] = np.where(rng.random(n) < 0.999, "ok", "approx_no_liftoff")
            elif name == "num_pull_at_touchdown":
                cols[name] = rng.random(n) < 0.3
            elif name == "alpha_n":
                cols[name] = np.where(rng.random(n) < 0.93, 1.95 + 0.1 * rng.random(n), np.nan)
            elif name == "num_apex_z":
                cols[name] = 0.8 + 3.0 * rng.random(n)
            elif name.startswith("num_compression"):
                cols[name] = rng.lognormal(-0.85, 0.5, n)
            elif name.startswith("pe_"):
                cols[name] = np.round(rng.lognormal(0.7, 0.8, n), 4)
            elif not pd.api.types.is_numeric_dtype(dtype):
                cols[name] = np.full(n, "ok")
            else:  # states: float32 mantissas, so that they compress about as a real
                cols[name] = rng.random(n).astype(np.float32).astype(np.float64)  # store's
        frame = pd.DataFrame(cols)[list(template.columns)]
        from tslip.prediction import Validity, sweep_status

        # as in a real store, a stride that failed has no states and no PEs
        failed = (frame.num_outcome != "ok") | frame.alpha_n.isna()
        states = [c for c in frame.columns if c.startswith(("num_lo", "num_apex", "num_td",
                                                            "num_t_", "pe_"))]
        frame.loc[failed, states] = np.nan
        frame["status"] = sweep_status(frame, Validity())
        name = f"data/chunk-{k:06d}.parquet"
        entries.append({"file": name, "start": start, "stop": stop,
                        **store.write_table(sweep_like(frame), path / name)})
    for copy in range(1, scale):  # hard links: the same bytes, another chunk of the store
        for k, e in enumerate(entries[:len(chunks)]):
            name = f"data/chunk-{copy * len(chunks) + k:06d}.parquet"
            os.link(path / e["file"], path / name)
            entries.append({**e, "file": name})
    if scale > 1:  # the copies repeat idx: no index ranges (the reader then checks none and
        for e in entries:  # takes the key axes from the columns), and N x the points
            del e["start"], e["stop"]
    store.write_json({"kind": "sweep", "config_hash": "synthetic", "points": grid.size * scale,
                      "tslip_version": "bench", "git_revision": "bench",
                      "config": settings.resolved, "complete": True,
                      "n_chunks": len(entries), "chunks": entries},
                     path / "manifest.json")
    return grid.size * scale


def command(label: str, run: Path) -> list[str]:
    out = Path(tempfile.gettempdir()) / f"tslip-bench-report-{label.replace(' ', '-')}"
    return [sys.executable, "-m", "tslip", "report", f"run={run.resolve()}", f"out={out}"]


def measure(versions: dict[str, dict], run: Path, runs: int) -> dict[str, list]:
    """Wall times and peaks of ``tslip report`` for each version (label -> environment), run
    in turn (A B A B ...) after one untimed warm-up each (numba's cache, the font cache), in a
    folder away from the checkout: ``python -m`` puts the working folder first on the path,
    which would run this checkout's tslip whatever PYTHONPATH says."""
    got = {label: ([], []) for label in versions}
    with tempfile.TemporaryDirectory() as away:
        for rep in range(runs + 1):
            for label, env in versions.items():
                wall, peak = run_measured(command(label, run), env=env, cwd=away)
                if rep:
                    got[label][0].append(wall)
                    got[label][1].append(peak)
    for label, (walls, peaks) in got.items():
        print(f"{label:>22}: median {statistics.median(walls):6.2f} s wall, peak "
              f"{statistics.median(peaks):6.0f} MiB  (runs: "
              + ", ".join(f"{x:.2f}" for x in walls) + ")", flush=True)
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baseline", default="main", help="git revision, or none")
    ap.add_argument("--scale", type=int, default=1, help="also measure a store this many "
                                                          "times as long (ours only)")
    ap.add_argument("--keep", default=None, help="build the stores here and keep them")
    ap.add_argument("--store", default=None, help="an existing sweep store to measure on")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.keep) if args.keep else Path(tmp)
        run = Path(args.store) if args.store else base / "synthetic" / "sweep"
        if not (run / "manifest.json").exists():
            rows = make_store(run)
            print(f"synthetic store: {rows:,} rows in {run}")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
        versions = {"this checkout": env}
        if args.baseline != "none":
            code = export_tree(args.baseline, Path(tmp) / "baseline")
            versions[f"baseline {args.baseline}"] = {
                **os.environ, "PYTHONPATH": str(code),
                "NUMBA_CACHE_DIR": str(Path(tmp) / "baseline-numba")}
        got = measure(versions, run, args.runs)
        if args.baseline != "none":
            ours, old = got["this checkout"], got[f"baseline {args.baseline}"]
            pairs = [o / b for o, b in zip(ours[0], old[0])]
            print(f"ratio (pair by pair, median): {1 / statistics.median(pairs):.2f}x faster, "
                  f"peak memory {statistics.median(ours[1]) / statistics.median(old[1]):.2f}x "
                  "of the baseline's")
        if args.scale > 1:
            big = base / f"synthetic-x{args.scale}" / "sweep"
            if not (big / "manifest.json").exists():
                rows = make_store(big, scale=args.scale)
                print(f"synthetic store x{args.scale}: {rows:,} rows (hard-linked chunks)")
            label = f"this checkout x{args.scale}"
            p = statistics.median(measure({label: env}, big, 1)[label][1])
            print(f"peak memory at {args.scale}x the grid: {p:.0f} MiB (target < 1024 MiB)")
        print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
