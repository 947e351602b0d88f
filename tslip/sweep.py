"""`tslip sweep`: the numerical ground truth and three approximations over a grid (chapter 6).

Top-down: settings (from the composed config) -> grid chunks -> ``compute_chunk`` in a joblib
pool (loky here, or a Dask cluster) -> one Parquet file per chunk -> manifest. A chunk is a
pure function of the config and its index range, so results do not depend on the worker
count, and a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .approximation import APPROX_STATUS, METHODS, approximate_batch, field_index
from .dynamics import C_ALPHA
from .geometry import natural_frequency
from .grid import Grid
from .model import ConfigError, Interval, Model, Tolerances
from .neutral import neutral_angles
from .prediction import QUANTITIES, SWEEP_STATUS, prediction_errors, sweep_status
from .progress import NoProgress, ProgressMeter
from .runs import DATA, RunFolder, config_digest
from .stride import FIELD, STATUS, apex_map_batch, control_rows

BACKENDS = ("loky", "dask")
NEUTRAL = ("symmetric", "fixed")
#: Run settings and their constraints, declared as data.
SETTING_CONSTRAINTS = {
    "n_jobs": Interval(1, 512),
    "chunk_size": Interval(1, 10_000_000),
    "min_apex_z": Interval(0.0, math.inf),
    "max_compression": Interval(0.0, 1.0, closed_low=False),
    "fixed_deg": Interval(0.0, 180.0, closed_low=False, closed_high=False),
}
NUM_STATES = ("lo_x", "lo_z", "lo_xd", "lo_zd", "lo_theta", "lo_thetadot", "apex_x", "apex_z",
              "apex_xd", "apex_theta", "apex_thetadot", "td_x", "td_z", "td_xd", "td_zd",
              "td_theta", "td_thetadot", "td_thv", "lo_thv", "t_stance", "t_descent",
              "compression_v", "compression")
APPROX_STATES = ("lo_x", "lo_z", "lo_xd", "lo_zd", "lo_thv", "apex_x", "apex_z", "apex_xd",
                 "apex_thetadot")
KIND = "sweep"


@dataclass(frozen=True)
class Science:
    """Everything that determines the numbers of a sweep (its hash keys the run folder)."""

    model: dict
    integrator: dict
    grid: dict
    neutral: dict
    validity: dict
    chunk_size: int

    def digest(self) -> str:
        return config_digest(asdict(self))


@dataclass(frozen=True)
class Settings:
    """A validated sweep configuration."""

    science: Science
    n_jobs: int
    out: Path
    backend: str
    scheduler: str
    resolved: dict

    @property
    def grid(self) -> Grid:
        return Grid.from_config(self.science.grid)


def _number(name, value, integer=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}") from None
    key = name.split(".")[-1]
    if key in SETTING_CONSTRAINTS and not SETTING_CONSTRAINTS[key].contains(v):
        raise ConfigError(f"{name} = {v:g} is outside {SETTING_CONSTRAINTS[key].describe()}")
    if integer:
        if v != int(v):
            raise ConfigError(f"{name} must be a whole number, got {value!r}")
        return int(v)
    return v


def settings_from(cfg) -> Settings:
    """Validate a composed ``sweep`` config; every problem is a one-line ``ConfigError``."""
    from omegaconf import OmegaConf

    from .config import model_from, tolerances_from

    model = model_from(cfg)
    if model.name != "embedded":
        raise ConfigError("the sweep compares the approximations of the embedded model: "
                          "use model=embedded")
    tol = tolerances_from(cfg)
    raw = OmegaConf.to_container(cfg, resolve=True)
    Grid.from_config(raw["grid"])  # rejects a bad grid before any work
    neutral = raw["neutral"]
    if set(neutral) != {"definition", "fixed_deg"}:
        raise ConfigError("neutral takes definition and fixed_deg")
    if neutral["definition"] not in NEUTRAL:
        raise ConfigError(f"neutral.definition must be one of {', '.join(NEUTRAL)}, "
                          f"got {neutral['definition']!r}")
    neutral = {"definition": neutral["definition"],
               "fixed_deg": _number("neutral.fixed_deg", neutral["fixed_deg"])}
    validity = raw["validity"]
    if set(validity) != {"min_apex_z", "max_compression", "allow_pull_at_touchdown"}:
        raise ConfigError("validity takes min_apex_z, max_compression and "
                          "allow_pull_at_touchdown")
    if not isinstance(validity["allow_pull_at_touchdown"], bool):
        raise ConfigError("validity.allow_pull_at_touchdown must be true or false")
    validity = {k: (v if isinstance(v, bool) else _number(f"validity.{k}", v))
                for k, v in validity.items()}
    backend = str(raw["backend"])
    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    scheduler = str(raw["scheduler"])
    if backend == "dask" and scheduler != "local" and not scheduler.startswith("tcp://"):
        raise ConfigError(f"scheduler must be local or tcp://HOST:PORT, got {scheduler!r}")
    science = Science(model=asdict(model), integrator=asdict(tol), grid=raw["grid"],
                      neutral=neutral, validity=validity,
                      chunk_size=_number("chunk_size", raw["chunk_size"], integer=True))
    return Settings(science=science, n_jobs=_number("n_jobs", raw["n_jobs"], integer=True),
                    out=Path(str(raw["out"])), backend=backend, scheduler=scheduler,
                    resolved=raw)


def compute_chunk(science: Science, start: int, stop: int) -> pd.DataFrame:
    """All columns of the grid points [start, stop): inputs, alpha_n, status, states, PEs."""
    grid = Grid.from_config(science.grid)
    model = Model(**science.model)
    tol = Tolerances(**science.integrator)
    phys = model.physical()
    cols = grid.points(start, stop)
    n = stop - start
    apex = np.column_stack([cols["z"], cols["xd"], cols["theta"], cols["thetadot"]])
    ctrl = control_rows(model, n, kv=cols["kv"])

    # alpha_n once per alpha_rel block (its points share z, xd, theta, thetadot, kv)
    if science.neutral["definition"] == "symmetric":
        heads = np.arange(0, n, grid.block)
        alpha_n = np.repeat(neutral_angles(apex[heads], ctrl[heads], phys, tol), grid.block)
    else:
        alpha_n = np.full(n, math.radians(science.neutral["fixed_deg"]))
    alpha = alpha_n + cols["alpha_rel"]
    ctrl[:, C_ALPHA] = np.where(np.isfinite(alpha), alpha, 0.5 * np.pi)

    num, num_st = apex_map_batch(apex, ctrl, phys, tol)
    app, app_st = approximate_batch(apex, ctrl[:, C_ALPHA], cols["kv"], phys)
    num_status = np.asarray(STATUS, dtype=object)[num_st]
    app_status = np.asarray(APPROX_STATUS, dtype=object)[app_st]

    frame = {
        "idx": cols["idx"], "z_a": cols["z"], "xd_a": cols["xd"], "theta_a": cols["theta"],
        "thetadot_a": cols["thetadot"], "theta_a_deg": np.rad2deg(cols["theta"]),
        "thetadot_a_deg": np.rad2deg(cols["thetadot"]), "alpha_rel": cols["alpha_rel"],
        "kv": cols["kv"], "omega0": natural_frequency(cols["kv"], model.m), "alpha_n": alpha_n,
        "alpha": alpha,
    }
    frame["status"] = sweep_status(alpha_n, num_status, num[:, FIELD["apex_z"]],
                                   num[:, FIELD["compression_v"]], app_status,
                                   **science.validity)
    frame["num_status"] = num_status
    frame["approx_status"] = app_status
    numd = {k: num[:, FIELD[k]] for k in NUM_STATES}
    for k, v in numd.items():
        frame[f"num_{k}"] = v
    t_s = app[:, field_index("t_stance")]
    frame["approx_t_stance"] = t_s
    for method in METHODS:
        appd = {k: app[:, field_index(k, method)] for k in APPROX_STATES}
        appd["t_stance"] = t_s
        for k in APPROX_STATES:
            frame[f"{method}_{k}"] = appd[k]
        with np.errstate(invalid="ignore", divide="ignore"):
            pe = prediction_errors(numd, appd, model.m, model.g, model.J)
        for q in QUANTITIES:
            frame[f"pe_{q}_{method}"] = pe[q]
    out = pd.DataFrame(frame)
    for col in ("status", "num_status", "approx_status"):
        out[col] = out[col].astype(str)
    return out


def run_chunk(science: Science, k: int, start: int, stop: int, out: str, meta: dict) -> int:
    """Compute chunk k and write it atomically; returns its number of rows."""
    frame = compute_chunk(science, start, stop)
    store.write_table(frame, RunFolder(Path(out), KIND).chunk(k), meta)
    return len(frame)


def _executor(settings: Settings):
    """A context manager yielding (joblib.Parallel kwargs) for the chosen backend."""
    import contextlib

    import joblib

    if settings.backend == "loky":
        return contextlib.nullcontext({"n_jobs": settings.n_jobs, "backend": "loky"})

    @contextlib.contextmanager
    def dask():
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError("backend=dask needs the dask extra: pip install 'tslip[dask]'") \
                from None
        if settings.scheduler == "local":
            cluster = LocalCluster(n_workers=settings.n_jobs, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            cluster, client = None, Client(settings.scheduler)
        try:
            with joblib.parallel_config(backend="dask"):
                yield {"n_jobs": -1}
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    return dask()


def run_sweep(settings: Settings, progress: ProgressMeter | None = None) -> dict:
    """Run (or resume) a sweep into ``settings.out``; returns the summary."""
    import joblib

    progress = progress or NoProgress()
    science = settings.science
    grid = settings.grid
    chunks = grid.chunks(science.chunk_size)
    folder = RunFolder(settings.out, KIND)
    meta = {**store.provenance(settings.resolved), "config_hash": science.digest()}
    manifest = folder.open(science.digest(), meta, points=grid.size,
                           shape=dict(zip([a.name for a in grid.axes], grid.shape)),
                           chunks=[{"file": f"{DATA}/{folder.chunk(k).name}", "start": s,
                                    "stop": e} for k, (s, e) in enumerate(chunks)])
    out = settings.out

    todo = [(k, *chunks[k]) for k in folder.todo(len(chunks))]
    done_points = grid.size - sum(e - s for _, s, e in todo)
    t0 = time.perf_counter()
    progress.start(grid.size, done_points)
    try:
        with _executor(settings) as kwargs:
            parallel = joblib.Parallel(return_as="generator_unordered", **kwargs)
            jobs = (joblib.delayed(run_chunk)(science, k, s, e, str(out), meta)
                    for k, s, e in todo)
            for rows in parallel(jobs):
                progress.advance(rows)
    finally:
        progress.close()
    wall = time.perf_counter() - t0
    counts = status_counts(out)
    summary = {"points": grid.size, "valid": counts.get("valid", 0),
               "status_counts": {s: counts.get(s, 0) for s in SWEEP_STATUS},
               "wall_time_s": wall, "computed_points": grid.size - done_points}
    folder.complete(manifest, summary)
    return summary


def status_counts(out: Path) -> dict:
    """Status counts over all chunk files of a run folder (reads one column)."""
    import pyarrow.compute as pc
    import pyarrow.dataset as ds

    table = ds.dataset(chunk_files(out), format="parquet").to_table(columns=["status"])
    counts = pc.value_counts(table.column("status")).to_pylist()
    return {c["values"]: c["counts"] for c in counts}


def chunk_files(out: Path) -> list[Path]:
    return RunFolder(out, KIND).files()


def load(out: Path, columns: list[str] | None = None) -> pd.DataFrame:
    """A sweep's rows in grid order (optionally only some columns)."""
    return RunFolder(out, KIND).read(columns)
