"""Basins of attraction of the PD + LQR gait controller (thesis 3.4.2, Fig. 3.9).

A grid of initial apex (z, xdot) for each case (theta, thetadot) runs closed-loop for a set
time, all points of a chunk batched stride by stride. A point is stable when its last apex is
within ``tolerance`` (1 %) of X*. One chunk is a block of z rows of one case; the run folder
resumes like a sweep's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import Gait, GaitConfig, gait_from, relative_error, simulate
from .model import Model, Tolerances
from .runs import Backend, Chunk, Digested, RunFolder, check_target, run_chunks
from .settings import check_table

KIND = "basin"
ROWS_PER_CHUNK = 10


@dataclass(frozen=True)
class Basin(Digested):
    """A validated basin study."""

    model: dict
    integrator: dict
    gait: dict
    z: tuple[float, ...]
    xd: tuple[float, ...]
    cases: dict
    duration: float
    tolerance: float

    def chunks(self) -> list[tuple[str, int, int]]:
        """(case, first z row, end z row) of every chunk."""
        return [(case, r, min(r + ROWS_PER_CHUNK, len(self.z))) for case in sorted(self.cases)
                for r in range(0, len(self.z), ROWS_PER_CHUNK)]


def basin_from(cfg) -> tuple[Basin, GaitConfig, dict, dict]:
    """Validate a composed ``basin`` config: (basin, gait, raw config, checked values)."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("basin", raw)
    gait = gait_from(raw["gait"])
    cases = {name: list(pair) for name, pair in v["cases"].items() if pair is not None}
    basin = Basin(model=v["model"], integrator=v["integrator"], gait=raw["gait"], z=v["z"],
                  xd=v["xd"], cases=cases, duration=v["duration"], tolerance=v["tolerance"])
    check_target(RunFolder(v["out"], KIND), basin.digest())
    return basin, gait, raw, v


def compute_chunk(basin: Basin, gait: Gait, k: int) -> pd.DataFrame:
    """Closed-loop runs of one chunk."""
    case, r0, r1 = basin.chunks()[k]
    theta, thetadot = (math.radians(v) for v in basin.cases[case])
    zz, vv = np.meshgrid(np.asarray(basin.z[r0:r1]), np.asarray(basin.xd), indexing="ij")
    X0 = np.column_stack([zz.ravel(), vv.ravel(), np.full(zz.size, theta),
                          np.full(zz.size, thetadot)])
    hist, times, alive = simulate(gait, X0, Tolerances(**basin.integrator),
                                  duration=basin.duration)
    last = np.array([h[np.isfinite(h[:, 0])][-1] for h in hist])
    err = np.where(alive, relative_error(last, gait.x_star), np.inf)
    strides = np.isfinite(times).sum(axis=1) - 1
    return pd.DataFrame({
        "idx": k * 1_000_000 + np.arange(len(X0), dtype=np.int64),
        "case": pd.array([case] * len(X0), dtype="string"),
        "z0": X0[:, 0], "xd0": X0[:, 1], "theta0": X0[:, 2], "thetadot0": X0[:, 3],
        "stable": alive & (err < basin.tolerance), "failed": ~alive,
        "error": err, "strides": strides.astype(np.int64),
        "z_last": last[:, 0], "xd_last": last[:, 1], "theta_last": last[:, 2],
        "thetadot_last": last[:, 3],
    })


def _work(basin: Basin, gait: Gait, chunk: Chunk) -> pd.DataFrame:
    return compute_chunk(basin, gait, chunk.key)


def summarize(folder: RunFolder) -> dict:
    frame = folder.read(["case", "stable", "failed"], incomplete_ok=True)
    return {"points": len(frame),
            "stable": {c: int(g.stable.sum()) for c, g in frame.groupby("case")},
            "failed": {c: int(g.failed.sum()) for c, g in frame.groupby("case")}}


def run_basin(basin: Basin, gait_cfg: GaitConfig, resolved: dict, out, n_jobs: int = 1,
              progress=None) -> tuple[dict, Gait]:
    """Run (or resume) the basin study into run folder ``out``."""
    gait = gait_cfg.design(Model(**basin.model))
    meta = {"config_hash": basin.digest(), **store.provenance(resolved)}
    summary = run_chunks(
        RunFolder(out, KIND), basin.digest(), meta,
        [Chunk(k) for k in range(len(basin.chunks()))], partial(_work, basin, gait),
        summarize, Backend(n_jobs), progress,
        extra={"x_star": gait.x_star.tolist(), "u_star": gait.u_star.tolist(),
               "K": gait.K.tolist(), "points": len(basin.z) * len(basin.xd) * len(basin.cases)})
    return summary, gait


def draw(basin: Basin, gait: Gait, out, n_examples: int) -> list:
    """Fig. 3.9 from a basin run folder, with a few example apex paths per panel."""
    from .figures_gait import fig3_9

    frame = RunFolder(out, KIND).read()
    paths = examples(frame, gait, basin, n_examples)
    return fig3_9(frame, basin.cases, gait.x_star, paths, Path(out) / "fig3_9")


def examples(frame: pd.DataFrame, gait: Gait, basin: Basin, n: int) -> dict:
    """A few stable initial states per case, spread over the basin, and their apex paths."""
    paths = {}
    tol = Tolerances(**basin.integrator)
    for case, g in frame.groupby("case"):
        stable = g[g.stable]
        if stable.empty or n <= 0:
            paths[case] = []
            continue
        picks = stable.iloc[np.linspace(0, len(stable) - 1, n).astype(int)]
        X0 = picks[["z0", "xd0", "theta0", "thetadot0"]].to_numpy()
        hist, _, _ = simulate(gait, X0, tol, duration=basin.duration)
        paths[case] = [h[np.isfinite(h[:, 0])] for h in hist]
    return paths


def plan(cfg):
    """`tslip basin` as a task (``tslip.tasks``): the runs, then Fig. 3.9."""
    from .plan import Plan
    from .runs import is_complete

    basin, gait_cfg, raw, v = basin_from(cfg)
    out = v["out"]

    def run(progress=None):
        summary, gait = run_basin(basin, gait_cfg, raw, out, v["n_jobs"], progress)
        return {**summary, "figures": draw(basin, gait, out, v["examples"])}

    def lines(s):
        per_case = s["points"] // max(len(s["stable"]), 1)
        return [f"case {case}: {n:,} of {per_case:,} initial states stable"
                for case, n in s["stable"].items()] + [
            f"basin in {out} ({s['wall_time_s']:.1f} s): {', '.join(map(str, s['figures']))}"]

    return Plan("basin", out, run,
                lambda: is_complete(out, KIND, basin.digest()) and (out / "fig3_9.png").exists(),
                lines, resolved=raw)
