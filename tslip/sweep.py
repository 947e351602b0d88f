"""`tslip sweep`: the numerical ground truth and the approximations over a grid (chapter 6).

Top-down: settings (the composed config, checked against ``tables.SWEEP_SETTINGS``) -> grid chunks
-> ``compute_chunk`` in a joblib pool (loky here, or a Dask cluster) via the one run driver
(``tslip.runs.run_chunks``) -> one verified Parquet file per chunk -> manifest. A chunk is a
pure function of the config and its index range, so results do not depend on the worker
count, and a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache, partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .approximation import APPROX_STATUS, approximate_batch, field_index
from .dynamics import C_ALPHA
from .geometry import natural_frequency
from .grid import Grid
from .methods import METHODS
from .model import Model, Tolerances
from .neutral import neutral_angles
from .prediction import (
    QUANTITIES,
    SWEEP_STATUS,
    Labels,
    Validity,
    pitch_reading,
    prediction_errors,
    status_codes,
)
from .runs import (
    Backend,
    Chunk,
    RunFolder,
    check_target,
    run_chunks,
    tally_total,
)
from .science import Science, sweep_model
from .settings import ConfigError, check_table
from .store import provenance
from .stride import FIELD, N_FIELDS, STATUS, apex_map_batch, control_rows

if TYPE_CHECKING:  # (pandas costs a sweep's parent process 0.3 s, and it needs none)
    import pandas as pd

KIND = "sweep"
NUM_STATES = ("lo_x", "lo_z", "lo_xd", "lo_zd", "lo_theta", "lo_thetadot", "apex_x", "apex_z",
              "apex_xd", "apex_theta", "apex_thetadot", "td_x", "td_z", "td_xd", "td_zd",
              "td_theta", "td_thetadot", "td_thv", "lo_thv", "t_stance", "t_descent",
              "compression_v", "compression")
APPROX_STATES = ("lo_x", "lo_z", "lo_xd", "lo_zd", "lo_thv", "apex_x", "apex_z", "apex_xd",
                 "apex_thetadot")
#: The columns a store does not keep: each method's approximate states and the approximate
#: stance time, which ``approximate_states`` recomputes bit for bit from a row's inputs
#: (``DERIVED_INPUTS``) in about 20 ms a chunk, while they took 44 % of a full store's bytes.
#: ``load`` returns them like the stored columns; the PEs, which the report reads, are stored.
DERIVED = (*(f"{m}_{k}" for m in METHODS for k in APPROX_STATES), "approx_t_stance")
DERIVED_INPUTS = ("z_a", "xd_a", "theta_a", "thetadot_a", "alpha", "kv")
#: Rows ``load`` derives at once.
DERIVE_ROWS = 65_536


@dataclass(frozen=True)
class Settings:
    """A validated sweep configuration."""

    science: Science
    out: Path
    backend: Backend
    resolved: dict

    @property
    def grid(self) -> Grid:
        return self.science.grid_


def settings_from(cfg) -> Settings:
    """Validate a composed ``sweep`` config; every problem is a one-line ``ConfigError``."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("sweep", raw)
    science = Science(model=sweep_model(v["model"]), integrator=v["integrator"], grid=raw["grid"],
                      neutral=v["neutral"], validity=v["validity"],
                      approximation=v["approximation"], chunk_size=v["chunk_size"])
    settings = Settings(science=science, out=v["out"], resolved=raw,
                        backend=Backend(v["n_jobs"], v["backend"], v["scheduler"]))
    old = check_target(RunFolder(settings.out, KIND), science.digest())  # same config, kind
    if not (old or {}).get("complete"):  # a complete run needs no workers
        settings.backend.check()
    return settings


def approximate_states(inputs: dict, model: Model, touchdown_pitch: str = "touchdown") -> dict:
    """{"approx_status" (``Labels``), "approx_t_stance", "<method>_<state>"} of the points
    ``inputs`` (``approximate_columns``); a row without alpha is approximated at 90 deg (its
    states are never read: it has no stride). Each row's numbers depend on that row alone."""
    apex = np.column_stack([inputs["z_a"], inputs["xd_a"], inputs["theta_a"],
                            inputs["thetadot_a"]])
    alpha = np.where(np.isfinite(inputs["alpha"]), inputs["alpha"], 0.5 * np.pi)
    app, app_st = approximate_batch(apex, alpha, inputs["kv"], model.physical(),
                                    kv_d=inputs.get("kv_d"), touchdown_pitch=touchdown_pitch)
    cols = {"approx_status": Labels(app_st, APPROX_STATUS),
            "approx_t_stance": app[:, field_index("t_stance")]}
    for method in METHODS:
        for k in APPROX_STATES:
            cols[f"{method}_{k}"] = app[:, field_index(k, method)]
    return cols


def approximate_columns(inputs: dict, num: dict, model: Model,
                        touchdown_pitch: str = "touchdown") -> dict:
    """The approximate states and PEs of each method for points with numerical states.

    ``inputs`` holds z_a, xd_a, theta_a, thetadot_a, alpha, kv and optionally kv_d (arrays,
    SI; no kv_d: the thesis' single stiffness); ``num`` the numerical states of
    ``NUM_STATES``. Returns {"approx_status" (``Labels``), "approx_t_stance",
    "<method>_<state>", "pe_<q>_<method>"}. The sweep and the report (for the other
    touchdown reading) share it.
    """
    cols = approximate_states(inputs, model, touchdown_pitch)
    for method in METHODS:
        appd = {k: cols[f"{method}_{k}"] for k in APPROX_STATES}
        appd["t_stance"] = cols["approx_t_stance"]
        with np.errstate(invalid="ignore", divide="ignore"):
            pe = prediction_errors(num, appd, model.m, model.g, model.J)
        for q in QUANTITIES:
            cols[f"pe_{q}_{method}"] = pe[q]
    return cols


#: The names of ``num_status`` / ``num_outcome``: the stride's ``STATUS``, then ``not_run`` for
#: a point that has no stride (no alpha_n, so no alpha).
NUM_STATUS = (*STATUS, "not_run")
NOT_RUN = NUM_STATUS.index("not_run")


def chunk_table(science: Science, start: int, stop: int, derived: bool = False):
    """All columns of the grid points [start, stop) (inputs, alpha_n, status, states, PEs) as
    the pyarrow Table the store writes: built from the arrays directly, without a pandas
    frame in between (which would copy every float column into one block first).
    ``derived``: with the ``DERIVED`` columns too, which the store leaves out."""
    import pyarrow as pa

    grid = science.grid_
    model = Model(**science.model)  # its kv is unused: k_v is the grid axis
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
    ctrl[:, C_ALPHA] = alpha

    # a point without alpha_n has no stride: NaN states, outcome NOT_RUN
    run = np.isfinite(alpha)
    if run.all():  # most chunks: no copies in and out of the kernel's arrays
        num, num_st = apex_map_batch(apex, ctrl, phys, tol)
    else:
        num = np.full((n, N_FIELDS), np.nan)
        num[:, FIELD["outcome"]] = NOT_RUN
        num_st = np.full(n, NOT_RUN)
        num[run], num_st[run] = apex_map_batch(apex[run], ctrl[run], phys, tol)
    frame = {
        "idx": cols["idx"], "z_a": cols["z"], "xd_a": cols["xd"], "theta_a": cols["theta"],
        "thetadot_a": cols["thetadot"], "theta_a_deg": np.rad2deg(cols["theta"]),
        "thetadot_a_deg": np.rad2deg(cols["thetadot"]), "alpha_rel": cols["alpha_rel"],
        "kv": cols["kv"], "omega0": natural_frequency(cols["kv"], model.m), "alpha_n": alpha_n,
        "alpha": alpha,
    }
    numd = {k: num[:, FIELD[k]] for k in NUM_STATES}
    approx = approximate_columns(frame, numd, model, science.approximation["touchdown_pitch"])
    frame["num_status"] = Labels(num_st, NUM_STATUS)
    frame["num_outcome"] = Labels(num[:, FIELD["outcome"]].astype(np.int64), NUM_STATUS)
    frame["num_pull_at_touchdown"] = num_st == STATUS.index("pull_at_touchdown")
    for k, v in numd.items():
        frame[f"num_{k}"] = v
    frame.update((k, v) for k, v in approx.items() if k not in DERIVED)
    frame["status"] = Labels(status_codes(frame, Validity(**science.validity)), SWEEP_STATUS)
    if derived:  # last, where ``load`` puts them
        frame.update((k, approx[k]) for k in DERIVED)
    text = pa.large_string()  # the status columns: their names, taken by code
    arrays = [pa.array(v.names, type=text).take(v.codes) if isinstance(v, Labels)
              else pa.array(v) for v in frame.values()]
    # no column holds nulls (a failed stride's states are NaN): the fields say so, which
    # spares the Parquet writer and every reader the definition levels (~9 % of a write)
    schema = pa.schema([pa.field(k, a.type, nullable=False) for k, a in zip(frame, arrays)],
                       metadata={DERIVED_BY: json.dumps(derivation_build()).encode()})
    return pa.Table.from_arrays(arrays, schema=schema)


def compute_chunk(science: Science, start: int, stop: int) -> pd.DataFrame:
    """The rows of grid points [start, stop) as ``load`` returns them from a store: the
    stored columns (``chunk_table``) and the ``DERIVED`` ones, as a pandas DataFrame."""
    return chunk_table(science, start, stop, derived=True).to_pandas()


def _work(science: Science, chunk: Chunk):
    return chunk_table(science, chunk.start, chunk.stop)


def tally(table) -> dict[str, int]:
    """A chunk's status counts (its record's tally, ``tslip.runs.run_chunks``); ``table`` is
    the pyarrow Table ``chunk_table`` returns."""
    import pyarrow.compute as pc

    return {c["values"]: int(c["counts"])
            for c in pc.value_counts(table.column("status")).to_pylist()}


def summarize(folder: RunFolder) -> dict:
    # the chunks' tallies, taken by the workers from the rows they wrote (a resumed chunk's
    # was verified with its hash); the store's status column only when a chunk has none
    counts = tally_total(folder.require())
    if counts is None:
        counts = status_counts(folder.path, incomplete_ok=True)
    return {"points": sum(counts.values()), "valid": counts.get("valid", 0),
            "status_counts": {s: counts.get(s, 0) for s in SWEEP_STATUS}}


def run_sweep(settings: Settings, progress=None) -> dict:
    """Run (or resume) a sweep into ``settings.out``; returns the summary."""
    science = settings.science
    grid = settings.grid
    chunks = [Chunk(k, s, e) for k, (s, e) in enumerate(grid.chunks(science.chunk_size))]
    meta = {"config_hash": science.digest(), **provenance(settings.resolved)}
    summary = run_chunks(
        RunFolder(settings.out, KIND), science.digest(), meta, chunks,
        partial(_work, science), summarize, settings.backend, progress,
        weight=lambda c: c.rows, tally=tally,
        extra={"points": grid.size, "shape": dict(zip([a.name for a in grid.axes],
                                                      grid.shape))})
    summary["computed_points"] = summary.pop("computed")
    return summary


def status_counts(out: Path, partial: bool = False, incomplete_ok: bool = False) -> dict:
    """Status counts over the verified chunks of a run folder (reads one column)."""
    counts: dict = {}
    for table in RunFolder(out, KIND).scan(["status"], partial=partial,
                                           incomplete_ok=incomplete_ok):
        for name, n in tally(table).items():
            counts[name] = counts.get(name, 0) + n
    return counts


#: The modules whose code computes the ``DERIVED`` columns (``derivation_build``), besides
#: ``approximate_states`` itself.
DERIVATION_MODULES = ("approximation", "geometry", "dynamics", "methods", "model")
#: The key of a chunk's Parquet metadata that records ``derivation_build`` (``chunk_table``).
DERIVED_BY = b"tslip_derived_by"


@cache
def derivation_build() -> dict:
    """What the ``DERIVED`` numbers depend on besides a row's inputs: the approximation's
    source, numba's version and the CPU it compiles for (fused multiply-adds move the last
    digits between CPUs). Every chunk records the build of the worker that computed it (its
    Parquet metadata, ``DERIVED_BY``), for ``load``."""
    import hashlib
    import inspect

    import numba
    from numba.core import config as numba_config

    digest = hashlib.sha256(inspect.getsource(approximate_states).encode())
    for name in DERIVATION_MODULES:
        digest.update((Path(__file__).parent / f"{name}.py").read_bytes())
    if numba_config.CPU_NAME:
        cpu = numba_config.CPU_NAME
    else:
        import llvmlite.binding as llvm

        cpu = llvm.get_host_cpu_name()
    return {"code": digest.hexdigest()[:16], "numba": numba.__version__, "cpu": cpu}


def _build_of(metadata) -> dict | None:
    """The ``DERIVED_BY`` record of a chunk's schema metadata; None if it has no usable one."""
    try:
        made = json.loads((metadata or {})[DERIVED_BY])
    except Exception:  # noqa: BLE001 - missing, not JSON, nested too deep: no record
        return None
    return made if isinstance(made, dict) else None


def load(out: Path, columns: list[str] | None = None, partial: bool = False) -> pd.DataFrame:
    """A sweep's rows in grid order (optionally only some columns): the stored columns, then
    the ``DERIVED`` ones, recomputed from each row's inputs with the run's model and touchdown
    reading, as ``compute_chunk`` returns them. They are the numbers the sweep computed, bit
    for bit, with the same approximation code, numba and CPU as the worker that computed each
    chunk (``derivation_build``, in the chunk's metadata, read from the verified chunk);
    otherwise a warning says so. A chunk written before they were left out has them stored,
    as a plain Parquet read shows; ``load`` recomputes them there too (and warns: such a chunk
    has no record of its build), so every chunk of a store reads alike."""
    from .runs import warn

    folder = RunFolder(out, KIND)
    asked = list(dict.fromkeys(columns)) if columns is not None else None
    derive = list(DERIVED) if asked is None else [c for c in asked if c in DERIVED]
    if not derive:
        return folder.read(asked, partial=partial)
    config = folder.require().get("config") or {}
    if not config.get("model") or not config.get("approximation"):
        raise ConfigError(f"{folder.path}: its manifest has no model or approximation "
                          "config, so the approximate states cannot be recomputed")
    builds = []

    def stored_only(table):  # a verified chunk: its build, and the columns a store keeps
        builds.append(_build_of(table.schema.metadata))
        table = table.drop_columns([c for c in DERIVED if c in table.column_names])
        return table.replace_schema_metadata(None)

    read = None if asked is None else list(dict.fromkeys(
        [*(c for c in asked if c not in DERIVED), *DERIVED_INPUTS]))
    frame = folder.read(read, partial=partial, each=stored_only)
    build = derivation_build()
    other = sum(b != build for b in builds)
    if other:
        warn(f"{folder.path}: the approximate states are recomputed here (numba "
             f"{build['numba']} on {build['cpu']}, code {build['code']}), but {other} of "
             f"{len(builds)} chunks were computed by another build or keep no record of it: "
             "they may differ in the last digits from the states its PEs were computed from")
    model = Model(**sweep_model(config["model"]))
    pitch = pitch_reading(config)
    inputs = {k: frame[k].to_numpy() for k in DERIVED_INPUTS}
    got = {c: np.empty(len(frame)) for c in derive}
    for lo in range(0, len(frame), DERIVE_ROWS):  # in blocks: the kernel's whole output is
        block = {k: v[lo:lo + DERIVE_ROWS] for k, v in inputs.items()}  # 80 columns
        states = approximate_states(block, model, pitch)
        for c in derive:
            got[c][lo:lo + DERIVE_ROWS] = states[c]
    frame = frame.assign(**got)
    if asked is None:
        return frame
    return frame[list(dict.fromkeys(["idx", *asked]))]


def summary_lines(out: Path, summary: dict) -> list[str]:
    lines = [f"sweep in {out}: {summary['points']:,} points, {summary['valid']:,} valid, "
             f"{summary['computed_points']:,} computed in {summary['wall_time_s']:.1f} s"]
    lines += [f"  {name:<22} {count:>10,}" for name, count in summary["status_counts"].items()
              if count]
    return lines


def plan(cfg):
    """`tslip sweep` as a task (``tslip.tasks``)."""
    from .plan import Plan
    from .runs import is_complete

    settings = settings_from(cfg)
    return Plan("sweep", settings.out, lambda progress=None: run_sweep(settings, progress),
                lambda: is_complete(settings.out, KIND, settings.science.digest()),
                partial(summary_lines, settings.out), meter="sweep", resolved=settings.resolved)
