"""Basins of attraction of the PD + LQR gait controller (thesis 3.4.2, Fig. 3.9).

A grid of initial apex (z, xdot) for each case (theta, thetadot) runs closed-loop for a set
time, all points of a chunk batched stride by stride. A point is stable when its last apex is
within ``tolerance`` (1 %) of X*. One chunk is a block of z rows of one case; the run folder
resumes like a sweep's.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import Gait, GaitConfig, gait_from, relative_error, simulate
from .grid import parse_values
from .model import ConfigError, Interval, Model, Tolerances
from .runs import RunFolder, config_digest

KIND = "basin"
ROWS_PER_CHUNK = 10


@dataclass(frozen=True)
class Basin:
    """A validated basin study."""

    model: dict
    integrator: dict
    gait: dict
    z: tuple[float, ...]
    xd: tuple[float, ...]
    cases: dict
    duration: float
    tolerance: float

    def digest(self) -> str:
        return config_digest(asdict(self))

    def chunks(self) -> list[tuple[str, int, int]]:
        """(case, first z row, end z row) of every chunk."""
        return [(case, r, min(r + ROWS_PER_CHUNK, len(self.z))) for case in sorted(self.cases)
                for r in range(0, len(self.z), ROWS_PER_CHUNK)]


def basin_from(cfg) -> tuple[Basin, GaitConfig, dict]:
    """Validate a composed ``basin`` config."""
    from omegaconf import OmegaConf

    from .config import model_from, tolerances_from

    model = model_from(cfg)
    tol = tolerances_from(cfg)
    raw = OmegaConf.to_container(cfg, resolve=True)
    gait = gait_from(raw["gait"])
    z = parse_values("z", raw["z"], Interval(0.0, math.inf, closed_low=False), "m")
    xd = parse_values("xd", raw["xd"], Interval(-20.0, 20.0), "m/s")
    cases = {}
    for name, pair in raw["cases"].items():
        if pair is None:  # cases.b=null drops a panel
            continue
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(f"cases.{name} must be [theta_deg, thetadot_deg]")
        cases[str(name)] = [float(pair[0]), float(pair[1])]
    if not cases:
        raise ConfigError("cases is empty")
    duration, tolerance = float(raw["duration"]), float(raw["tolerance"])
    if not duration > 0 or not 0 < tolerance < 1:
        raise ConfigError("duration must be positive and tolerance in (0, 1)")
    basin = Basin(model=asdict(model), integrator=asdict(tol), gait=raw["gait"], z=z, xd=xd,
                  cases=cases, duration=duration, tolerance=tolerance)
    return basin, gait, raw


def run_chunk(basin: Basin, gait: Gait, k: int, out: str, meta: dict) -> int:
    """Closed-loop runs of one chunk; writes its rows."""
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
    frame = pd.DataFrame({
        "idx": k * 1_000_000 + np.arange(len(X0), dtype=np.int64),
        "case": pd.array([case] * len(X0), dtype="string"),
        "z0": X0[:, 0], "xd0": X0[:, 1], "theta0": X0[:, 2], "thetadot0": X0[:, 3],
        "stable": alive & (err < basin.tolerance), "failed": ~alive,
        "error": err, "strides": strides.astype(np.int64),
        "z_last": last[:, 0], "xd_last": last[:, 1], "theta_last": last[:, 2],
        "thetadot_last": last[:, 3],
    })
    store.write_table(frame, RunFolder(out, KIND).chunk(k), meta)
    return len(frame)


def run_basin(basin: Basin, gait_cfg: GaitConfig, resolved: dict, out, n_jobs: int = 1,
              progress=None) -> dict:
    """Run (or resume) the basin study into run folder ``out``."""
    import joblib

    from .progress import NoProgress

    progress = progress or NoProgress()
    gait = gait_cfg.design(Model(**basin.model))
    folder = RunFolder(out, KIND)
    meta = {**store.provenance(resolved), "config_hash": basin.digest()}
    manifest = folder.open(basin.digest(), meta, x_star=gait.x_star.tolist(),
                           u_star=gait.u_star.tolist(), K=gait.K.tolist(),
                           points=len(basin.z) * len(basin.xd) * len(basin.cases))
    chunks = basin.chunks()
    todo = folder.todo(len(chunks))
    t0 = time.perf_counter()
    progress.start(len(chunks), len(chunks) - len(todo))
    try:
        jobs = (joblib.delayed(run_chunk)(basin, gait, k, str(out), meta) for k in todo)
        for _ in joblib.Parallel(n_jobs=n_jobs, return_as="generator_unordered")(jobs):
            progress.advance(1)
    finally:
        progress.close()
    frame = folder.read(["case", "stable", "failed"])
    summary = {"points": len(frame), "wall_time_s": time.perf_counter() - t0,
               "stable": {c: int(g.stable.sum()) for c, g in frame.groupby("case")},
               "failed": {c: int(g.failed.sum()) for c, g in frame.groupby("case")}}
    folder.complete(manifest, summary)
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
