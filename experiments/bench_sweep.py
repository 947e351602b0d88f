"""Benchmark: `tslip sweep` of this checkout against its baseline, and the neutral-angle search.

    python experiments/bench_sweep.py [--repeats 3] [--baseline REV] [--full] [--ref STORE]

1. Neutral angles over the heads of a grid (default the full Table 6.1 grid, in its chunks):
   strides of the seeded search (this checkout and the baseline, CPU medians of
   ``--neutral-rounds`` processes each, alternating) and of each head's own search alone (no
   seeds, the original algorithm's route), and the agreement of the angles.
2. The sweep of a 312,500-point subgrid of Table 6.1 (every 4th z, every 5th theta; all of
   xd, thetadot, alpha_rel and k_v) with n_jobs 1 and 2, for the baseline revision
   (``git archive`` of REV, default the merge base with main) and this checkout, alternately,
   in fresh run folders, as a user would (`tslip sweep ... --no-progress`): medians of
   ``--repeats`` runs, peak memory of the process tree, store bytes per row, and the ratios.
3. ``--full``: `grid=table6_1` with n_jobs 1 and 2 for both (once each): wall times, the
   scaling 1 -> 2 workers, peak memory, store size; with ``--ref`` a store of the baseline
   (e.g. /tmp/ref/full), the numerical states and statuses of ours against it.
4. ``--chunk-size N ...``: `grid=table6_1` n_jobs=2 in chunks of N points (2,000: 2,625
   chunks) for both, alternately, ``--repeats`` times: what the run driver costs per chunk
   (its manifest, the summary) when the chunks are many, as on a large grid or a cluster.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from bench_stride import baseline_rev, export_tree, tree_env

from _measure import run_measured

SUBGRID = ["grid=table6_1", "grid.z.step=0.4", "grid.theta.step=5"]
SUBGRID_POINTS = 10 * 5 * 5 * 2 * 25 * 25
FULL_POINTS = 5_250_000


def run_sweep(args: list[str], env: dict, cwd: str) -> tuple[float, float, dict]:
    """(wall seconds, peak tree RSS in MiB, manifest summary) of one `tslip sweep` run."""
    import os

    old = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    here = os.getcwd()
    os.chdir(cwd)  # away from the checkout: PYTHONPATH (or the install) decides the tslip
    try:
        wall, peak = run_measured([sys.executable, "-m", "tslip", "sweep", *args,
                                   "--no-progress"])
    finally:
        os.chdir(here)
        os.environ.clear()
        os.environ.update(old)
    run = next(a.split("=", 1)[1] for a in args if a.startswith("out="))
    summary = json.loads((Path(run) / "manifest.json").read_text())["summary"]
    return wall, peak, summary


def store_bytes(out: str) -> int:
    return sum(p.stat().st_size for p in Path(out, "data").glob("*.parquet"))


def neutral_heads(grid_name: str, alone: bool) -> dict:
    """The seeded search over the heads of a grid in its chunks (and with ``alone`` each head's
    own search): angles, strides and CPU seconds, for the tslip on the path."""
    import time

    from tslip import Model, Tolerances
    from tslip.config import compose
    from tslip.neutral import neutral_angle, neutral_search
    from tslip.stride import N_FIELDS, control_rows, make_workspace
    from tslip.sweep import settings_from

    settings = settings_from(compose("sweep", [f"grid={grid_name}"]))
    grid, tol, model = settings.grid, Tolerances(), Model()
    phys = model.physical()
    res = {"seeded": [], "alone": [], "n_seeded": 0, "t_seeded": 0.0, "t_alone": 0.0}
    ws, out, count = make_workspace(), np.empty(N_FIELDS), np.zeros(1, dtype=np.int64)
    neutral_search(np.array([[1.5, 4.0, 0.0, 0.0]]), control_rows(model, 1), phys, tol)  # JIT
    for start, stop in grid.chunks(settings.science.chunk_size):
        cols = grid.points(start, stop)
        heads = np.arange(0, stop - start, grid.block)
        apex = np.column_stack([cols[k][heads] for k in ("z", "xd", "theta", "thetadot")])
        ctrl = control_rows(model, len(heads), kv=cols["kv"][heads])
        t0 = time.thread_time()
        a, n = neutral_search(apex, ctrl, phys, tol)
        res["t_seeded"] += time.thread_time() - t0
        res["seeded"].append(a)
        res["n_seeded"] += n
        if alone:
            t0 = time.thread_time()
            for i in range(len(heads)):
                res["alone"].append(neutral_angle(apex[i], ctrl[i].copy(), phys, tol.rtol,
                                                  tol.atol, tol.t_max, out, ws, count)[0])
            res["t_alone"] += time.thread_time() - t0
    res["n_alone"] = int(count[0])
    res["seeded"], res["alone"] = np.concatenate(res["seeded"]), np.array(res["alone"])
    return res


def bench_neutral(grid_name: str, rev: str, rounds: int) -> None:
    """Strides and agreement of the seeded search, of each head's own search alone, and of the
    baseline's seeded search (in its own process, ``rounds`` times, alternating with ours)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = tree_env(export_tree(rev, Path(tmp) / "baseline"))
        cpu = {"baseline": [], "ours": []}
        for _ in range(rounds):
            for who, e in (("baseline", env), ("ours", tree_env(None))):
                f = Path(tmp) / f"{who}.npz"
                subprocess.run([sys.executable, __file__, "--neutral-npz", str(f),
                                "--neutral-grid", grid_name], env=e, check=True)
                cpu[who].append(float(np.load(f)["t_seeded"]))
        base = np.load(Path(tmp) / "baseline.npz")
        base_alpha, n_base = base["seeded"], int(base["n_seeded"])
        t_base, t_ours = cpu["baseline"], cpu["ours"]
    res = neutral_heads(grid_name, alone=True)
    ours, alone = res["seeded"], res["alone"]
    n_ours, n_alone = res["n_seeded"], res["n_alone"]
    both = np.isfinite(ours) & np.isfinite(alone)
    print(f"\nneutral angles over grid={grid_name}: {len(ours):,} heads")
    print(f"  each head alone (no seeds)          : {n_alone:,} strides, {res['t_alone']:.1f} s "
          "CPU")
    print(f"  ours (seeded from the batch)        : {n_ours:,} strides, "
          f"{np.median(t_ours):.1f} s CPU (median of {rounds}; target <= 0.7 M on table6_1)")
    print(f"  baseline {rev[:9]} (seeded)         : {n_base:,} strides, "
          f"{np.median(t_base):.1f} s CPU")
    print(f"  ratio: {n_alone / n_ours:.2f}x fewer strides than alone, "
          f"{res['t_alone'] / res['t_seeded']:.2f}x less CPU; against the baseline "
          f"{n_base / n_ours:.2f}x fewer strides, "
          f"{np.median(np.divide(t_base, t_ours)):.2f}x less CPU (median of pairs)")
    print(f"  max |alpha_n ours - alone| where both have one: "
          f"{np.max(np.abs(ours[both] - alone[both])):.1e} rad (target 1e-9)")
    same = np.isfinite(ours) == np.isfinite(base_alpha)
    kept = np.isfinite(ours) & np.isfinite(base_alpha)
    print(f"  against the baseline: {np.sum(~same)} heads differ on having an angle, max "
          f"|alpha_n ours - baseline| {np.max(np.abs(ours[kept] - base_alpha[kept])):.1e} rad")
    print(f"  no neutral angle: alone {np.isnan(alone).sum():,} heads, ours "
          f"{np.isnan(ours).sum():,}; ours only: {np.sum(np.isnan(ours) & ~np.isnan(alone))}, "
          f"alone only: {np.sum(np.isnan(alone) & ~np.isnan(ours))} (heads whose strides "
          f"with a symmetric stance span less than the scan step, which a seed may still find)")


def read_store(folder: str, cols: list[str]):
    """Columns of every chunk in ``folder/data`` in idx order, read directly with pyarrow: the
    baseline's store predates this checkout's manifest records, so it is not verified here."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((Path(folder) / "data").glob("chunk-*.parquet"))
    table = pa.concat_tables(pq.read_table(f, columns=cols) for f in files)
    return table.sort_by("idx").to_pandas()


def compare_with_reference(out: str, ref: str) -> None:
    """Numerical outcomes and states of the store ``out`` against the store ``ref``. The
    statuses themselves are not compared: the baseline wrote the physical reading, this
    checkout writes the thesis reading by default; ``num_status`` is the stride's own."""
    from tslip.sweep import NUM_STATES

    cols = ["idx", "num_status", "alpha_n", *(f"num_{k}" for k in NUM_STATES)]
    a, b = read_store(out, cols), read_store(ref, cols)
    assert np.array_equal(a["idx"].to_numpy(), b["idx"].to_numpy())
    same = a["num_status"].to_numpy() == b["num_status"].to_numpy()
    both = np.isfinite(a["alpha_n"].to_numpy()) & np.isfinite(b["alpha_n"].to_numpy())
    print(f"\nagainst {ref}: {len(a):,} rows; {np.sum(~both):,} without a neutral angle in "
          f"one or both; of the rest {np.sum(~same & both):,} change the stride's status")
    keep = same & both
    worst = []
    for k in NUM_STATES:
        x, y = a[f"num_{k}"].to_numpy()[keep], b[f"num_{k}"].to_numpy()[keep]
        m = np.isfinite(x) & np.isfinite(y)
        err = np.abs(x[m] - y[m]) / np.maximum(np.abs(y[m]), 1.0)
        worst.append((float(np.max(err)), float(np.quantile(err, 0.999)), k))
    worst.sort(reverse=True)
    print(f"  numerical states, max |ours - ref| / max(|ref|, 1) over {np.sum(keep):,} rows: "
          f"{worst[0][0]:.1e} ({worst[0][2]}; 99.9th percentile {worst[0][1]:.1e})   "
          "(target 1e-9)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default=None, help="git revision (default: merge base "
                    "with main)")
    ap.add_argument("--neutral-grid", default="table6_1", help="grid for the neutral-angle "
                    "count ('' to skip)")
    ap.add_argument("--neutral-rounds", type=int, default=3, help="processes each (ours, "
                    "baseline) timing the seeded neutral search")
    ap.add_argument("--neutral-npz", default=None, help=argparse.SUPPRESS)  # one timing process
    ap.add_argument("--no-subgrid", action="store_true", help="skip the subgrid sweeps")
    ap.add_argument("--full", action="store_true", help="also sweep the full grid")
    ap.add_argument("--ref", default=None, help="a baseline store to compare the full run with")
    ap.add_argument("--compare", default=None, help="only compare this store with --ref")
    ap.add_argument("--chunk-size", type=int, nargs="*", default=[], help="also sweep the "
                    "full grid (n_jobs=2) in chunks of these sizes")
    args = ap.parse_args()
    if not 1 <= args.neutral_rounds <= 50:
        ap.exit(2, f"bench_sweep.py: --neutral-rounds must be 1-50, not {args.neutral_rounds}\n")
    if args.neutral_npz:
        res = neutral_heads(args.neutral_grid, alone=False)
        np.savez(args.neutral_npz, **{k: v for k, v in res.items() if k != "alone"})
        return
    if args.compare:
        compare_with_reference(args.compare, args.ref)
        return

    rev = args.baseline or baseline_rev()
    print(f"baseline: revision {rev[:12]}")
    if args.neutral_grid:
        bench_neutral(args.neutral_grid, rev, args.neutral_rounds)
    with tempfile.TemporaryDirectory() as tmp:
        envs = {"baseline": tree_env(export_tree(rev, Path(tmp) / "baseline")),
                "ours": tree_env(None)}
        for who, env in envs.items():  # warm each numba cache once
            run_sweep(["grid=smoke", f"out={tmp}/warm-{who}"], env, tmp)
        if not args.no_subgrid:
            subgrid(args, envs, tmp)
        if args.full:
            full(args, envs, tmp)
        for size in args.chunk_size:
            chunked(args, envs, tmp, size)


def subgrid(args, envs, tmp) -> None:
    walls = {(who, k): [] for who in envs for k in (1, 2)}
    peaks = {key: 0.0 for key in walls}
    size = {}
    for r in range(args.repeats):
        for n_jobs in (1, 2):
            for who, env in envs.items():
                out = f"{tmp}/run-{who}-{n_jobs}-{r}"
                wall, peak, _ = run_sweep([*SUBGRID, f"n_jobs={n_jobs}", f"out={out}"], env, tmp)
                walls[who, n_jobs].append(wall)
                peaks[who, n_jobs] = max(peaks[who, n_jobs], peak)
                size[who] = store_bytes(out) / SUBGRID_POINTS
                print(f"  {who:8s} n_jobs={n_jobs} run {r + 1}: {wall:6.1f} s, "
                      f"peak {peak:5.0f} MiB")
    med = {k: float(np.median(v)) for k, v in walls.items()}
    print(f"\nsubgrid of {SUBGRID_POINTS:,} points, medians of {args.repeats} runs")
    for k in (1, 2):
        print(f"  n_jobs={k}: baseline {med['baseline', k]:6.1f} s, ours {med['ours', k]:6.1f} s,"
              f" ratio {med['baseline', k] / med['ours', k]:.2f}x; peak memory baseline "
              f"{peaks['baseline', k]:.0f} MiB, ours {peaks['ours', k]:.0f} MiB")
    for who in envs:
        print(f"  {who}: scaling 1 -> 2 workers {med[who, 1] / med[who, 2]:.2f}x; store "
              f"{size[who]:.0f} bytes/row; projected full grid n_jobs=2 "
              f"{med[who, 2] * FULL_POINTS / SUBGRID_POINTS:.0f} s")
    print(f"  store size ratio baseline / ours: {size['baseline'] / size['ours']:.2f}x")


def full(args, envs, tmp) -> None:
    res = {}
    for n_jobs in (1, 2):
        for who, env in envs.items():
            out = f"{tmp}/full-{who}-{n_jobs}"
            wall, peak, summary = run_sweep(["grid=table6_1", f"n_jobs={n_jobs}", f"out={out}"],
                                            env, tmp)
            res[who, n_jobs] = (wall, peak, store_bytes(out))
            print(f"  full grid {who:8s} n_jobs={n_jobs}: {wall:6.1f} s, peak {peak:5.0f} MiB,"
                  f" store {store_bytes(out) / 1e9:.2f} GB "
                  f"({store_bytes(out) / FULL_POINTS:.0f} bytes/row), valid {summary['valid']:,}")
            if who == "ours" and n_jobs == 2 and args.ref:
                compare_with_reference(out, args.ref)
            shutil.rmtree(out, ignore_errors=True)  # 2-2.5 GB each
    print("\nfull grid (target: n_jobs=2 <= 30 s, peak < 1.5 GiB, scaling >= 1.85x, "
          "store <= 1.2 GB)")
    for who in envs:
        print(f"  {who}: n_jobs=2 {res[who, 2][0]:.1f} s, scaling 1 -> 2 workers "
              f"{res[who, 1][0] / res[who, 2][0]:.2f}x, peak {res[who, 2][1]:.0f} MiB, store "
              f"{res[who, 2][2] / 1e9:.2f} GB")
    print(f"  ratio baseline / ours, n_jobs=2: {res['baseline', 2][0] / res['ours', 2][0]:.2f}x")


def chunked(args, envs, tmp, size: int) -> None:
    walls = {who: [] for who in envs}
    for r in range(args.repeats):
        for who, env in envs.items():
            out = f"{tmp}/chunked-{who}"
            wall, _, summary = run_sweep(["grid=table6_1", "n_jobs=2", f"chunk_size={size}",
                                          f"out={out}"], env, tmp)
            walls[who].append(wall)
            print(f"  chunks of {size:,} {who:8s} run {r + 1}: {wall:6.1f} s, valid "
                  f"{summary['valid']:,}")
            shutil.rmtree(out, ignore_errors=True)
    pairs = [b / o for b, o in zip(walls["baseline"], walls["ours"])]
    chunks = -(-FULL_POINTS // size)
    print(f"\nfull grid n_jobs=2 in {chunks:,} chunks of {size:,}: baseline "
          f"{np.median(walls['baseline']):.1f} s, ours {np.median(walls['ours']):.1f} s "
          f"(medians of {args.repeats}); ratio pair by pair {np.median(pairs):.2f}x")


if __name__ == "__main__":
    main()
