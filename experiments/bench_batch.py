"""Benchmark: the marginal cost per row of `tslip stride --points`, beside solve_ivp per stride.

    python experiments/bench_batch.py [--rows 2000 50000] [--repeats 5]

Two random point tables (both models, apex states across the Table 6.1 ranges, alpha within
+-0.3 rad of 113 deg) are written as CSV. `tslip stride --points IN --out OUT n_jobs=J` runs
on each, into CSV and into Parquet, on one thread and on two, interleaved, ``repeats`` times
in fresh processes. The marginal cost per row is the difference of the medians over the
difference of the row counts, so the start-up and the kernels' cache load cancel and what is
left is reading, checking, integrating, the three approximations and writing, per row. It is
given in CPU time (user + sys of the process) and in wall time (what the user waits; with two
threads the CPU time stays while the wall time halves). In the same run: the compiled kernels
alone per row (in process), and scipy's solve_ivp per stride
(``tslip.reference.apex_map_scipy`` at the same tolerances as the compiled integrator), with
the ratios. It also checks that one and two threads write the same bytes.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd


def table(n: int, seed: int = 7) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    model = np.where(rng.random(n) < 0.8, "embedded", "cpp")
    return pd.DataFrame({
        "model": model,
        "z": rng.uniform(1.1, 2.0, n), "xd": rng.uniform(0.0, 8.0, n),
        "theta_deg": rng.uniform(-10, 10, n), "thetadot_deg": rng.choice([0.0, 15.0], n),
        "alpha_deg": np.degrees(np.deg2rad(113.0) + rng.uniform(-0.3, 0.3, n)),
        "kv": np.where(model == "embedded", rng.uniform(8e3, 32e3, n), np.nan),
        "damping": np.nan, "kp": np.nan, "kd": np.nan,
    })


def timed(cmd: list[str]) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one run of ``cmd``."""
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {res.stderr}")
    return r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime, wall


def kernels_per_row(frame: pd.DataFrame, repeats: int) -> float:
    """Seconds per row of the numerical map and the approximations alone (in process)."""
    import pyarrow as pa

    from tslip import Model
    from tslip.model import Tolerances
    from tslip.points import approximate_points, arrow_columns, prepare, run

    base = Model()
    apex, ctrl = prepare(arrow_columns(pa.Table.from_pandas(frame)),
                         {"embedded": base, "cpp": Model(name="cpp")})
    run(apex[:10], ctrl[:10], base, Tolerances())  # load the kernels
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(apex, ctrl, base, Tolerances())
        approximate_points(apex, ctrl, base)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) / len(frame)


def solve_ivp_per_stride(frame: pd.DataFrame, n: int) -> float:
    from tslip import Model
    from tslip.model import Tolerances
    from tslip.reference import apex_map_scipy
    from tslip.stride import controls_for

    tol = Tolerances()
    ts = []
    for rec in frame.head(n).itertuples():
        model = Model(name=rec.model, **({"kv": rec.kv} if rec.model == "embedded" else {}))
        apex = [rec.z, rec.xd, np.radians(rec.theta_deg), np.radians(rec.thetadot_deg)]
        ctrl = controls_for(model, np.radians(rec.alpha_deg))
        t0 = time.perf_counter()
        apex_map_scipy(apex, ctrl, model.physical(), rtol=tol.rtol, atol=tol.atol)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, nargs=2, default=(2000, 50000))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scipy-strides", type=int, default=40)
    args = ap.parse_args()
    small, large = args.rows
    sizes, kinds, jobs = (small, large), ("csv", "parquet"), (1, 2)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cmds = {}
        for n in sizes:
            table(n).to_csv(tmp / f"in{n}.csv", index=False)
            for kind in kinds:
                for j in jobs:
                    cmds[n, kind, j] = [sys.executable, "-m", "tslip", "stride", "--points",
                                        str(tmp / f"in{n}.csv"), "--out",
                                        str(tmp / f"out{n}-{j}.{kind}"), f"n_jobs={j}"]
        timed(cmds[small, "csv", 1])  # warm-up: the kernels' cache
        runs: dict = {key: [] for key in cmds}
        for _ in range(args.repeats):  # interleaved, so that a drift of the machine cancels
            for key in cmds:
                runs[key].append(timed(cmds[key]))
        out = pd.read_csv(tmp / f"out{large}-1.csv")
        assert len(out) == large and (out.numerical_status == "ok").mean() > 0.5
        import pyarrow.parquet as pq

        # the same result on any thread count: the CSV bytes, the Parquet table (its metadata
        # holds the resolved config, n_jobs included)
        same = {"csv": (tmp / f"out{large}-1.csv").read_bytes()
                == (tmp / f"out{large}-2.csv").read_bytes(),
                "parquet": pq.read_table(tmp / f"out{large}-1.parquet").equals(
                    pq.read_table(tmp / f"out{large}-2.parquet"))}
        for kind in kinds:
            verdict = "the same" if same[kind] else "A DIFFERENT"
            print(f"{kind}: n_jobs=1 and n_jobs=2 write {verdict} "
                  f"{'file' if kind == 'csv' else 'table'}")
    med = {(*key, clock): statistics.median(r[i] for r in rs)
           for key, rs in runs.items() for i, clock in enumerate(("cpu", "wall"))}
    marginal = {(kind, j, clock): (med[large, kind, j, clock] - med[small, kind, j, clock])
                / (large - small) for kind in kinds for j in jobs for clock in ("cpu", "wall")}
    frame = table(large)
    kernel = kernels_per_row(frame, args.repeats)
    scipy_stride = solve_ivp_per_stride(frame, args.scipy_strides)
    print(f"tslip stride --points IN.csv --out OUT n_jobs=J, median of {args.repeats} runs each:")
    for key, rs in runs.items():
        print(f"  {key[0]:>7,} rows -> .{key[1]:<8} J={key[2]} cpu {med[(*key, 'cpu')]:6.2f} s, "
              f"wall {med[(*key, 'wall')]:6.2f} s "
              f"(wall runs: {', '.join(f'{r[1]:.2f}' for r in rs)})")
    for kind in kinds:
        for j in jobs:
            print(f"marginal cost per row, CSV in -> {kind:<7} out, n_jobs={j}: "
                  f"cpu {marginal[kind, j, 'cpu'] * 1e6:6.2f} us, "
                  f"wall {marginal[kind, j, 'wall'] * 1e6:6.2f} us   (target <= 20 us)")
    print(f"kernels alone per row (numerical map + 3 approximations, in process, wall): "
          f"{kernel * 1e6:6.2f} us")
    print(f"solve_ivp per stride (DOP853, same rtol/atol, {args.scipy_strides} strides, wall): "
          f"{scipy_stride * 1e6:8.1f} us")
    for kind in kinds:
        for j in jobs:
            print(f"ratio solve_ivp / batch marginal ({kind}, n_jobs={j}, wall): "
                  f"{scipy_stride / marginal[kind, j, 'wall']:6.1f}x; batch marginal (cpu) / "
                  f"kernels alone: {marginal[kind, j, 'cpu'] / kernel:5.2f}x")


if __name__ == "__main__":
    main()
