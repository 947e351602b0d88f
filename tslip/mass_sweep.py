"""`tslip mass-sweep`: the valid fraction of a subgrid of Table 6.1 against the body mass.

The thesis counts 3,741,315 valid strides of 5,250,000 (71 %) with an 80 kg body; with the
three rules of section 6.1 we count far fewer. Under the radial embedding the stance obeys
r_v'' = (k_v/m)(r0v - r_v) and the flight is ballistic, so the motion depends on the mass only
through omega0^2 = k_v/m: sweeping m over a subgrid shows which k_v/m the thesis' count would
need. Every mass runs the sweep's own ``compute_chunk`` on the same subgrid
(``conf/grid/mass.yaml``), with J scaled with m (the body keeps its shape; with the CPP torque
the pitch motion does not depend on J, so only E_a notices); the store keeps the grid inputs,
the mass and the status columns, so that the report computes the status under any validity
reading (``tslip.prediction.readings``).

Top-down: settings (``conf/mass_sweep.yaml``, checked against ``MASS_SWEEP_SETTINGS``) ->
chunks of (mass, grid range) -> ``tslip.runs.run_chunks`` -> one verified Parquet file per
chunk -> manifest.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

from .grid import Grid, grid_size
from .model import at_mass
from .prediction import STATUS_COLUMNS, SWEEP_STATUS
from .runs import Backend, Chunk, RunFolder, check_target, config_digest, run_chunks
from .science import Science, sweep_model
from .settings import (
    ConfigError,
    check_table,
)
from .sweep import compute_chunk

KIND = "mass-sweep"
#: The columns each row keeps: the grid inputs, the mass, and what the status rules read.
KEEP = ("idx", "z_a", "xd_a", "theta_a", "thetadot_a", "alpha_rel", "kv", "omega0",
        *STATUS_COLUMNS, "status")




@dataclass(frozen=True)
class MassSweep:
    """A validated mass sweep: the sweep's science at the model's own mass, and the masses."""

    base: Science
    masses: tuple[float, ...]

    def digest(self) -> str:
        return config_digest({"base": asdict(self.base), "masses": list(self.masses)})

    @property
    def grid_(self) -> Grid:
        return self.base.grid_

    def science(self, mass: float) -> Science:
        """The sweep science of one mass (J scaled with m)."""
        return replace(self.base, model=at_mass(self.base.model, mass))

    def chunks(self) -> list[tuple[int, int, int]]:
        """(mass index, first grid index, end grid index) of every chunk."""
        ranges = self.grid_.chunks(self.base.chunk_size)
        return [(k, s, e) for k in range(len(self.masses)) for s, e in ranges]


def mass_sweep_from(cfg) -> tuple[MassSweep, dict, dict]:
    """Validate a composed ``mass_sweep`` config: (study, raw config, checked values)."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("mass_sweep", raw)
    points = grid_size(raw["grid"]) * len(v["masses"])
    if points > v["max_points"]:
        raise ConfigError(f"the mass sweep has {points:,} points, more than max_points = "
                          f"{v['max_points']:,}; coarsen the grid or raise max_points")
    base = Science(model=sweep_model(v["model"]),
                   grid=raw["grid"], **{k: v[k] for k in ("integrator", "neutral", "validity",
                                                          "approximation", "chunk_size")})
    study = MassSweep(base=base, masses=v["masses"])
    check_target(RunFolder(v["out"], KIND), study.digest())
    return study, raw, v


def _work(study: MassSweep, chunk: Chunk):
    k, start, stop = study.chunks()[chunk.key]
    frame = compute_chunk(study.science(study.masses[k]), start, stop)[list(KEEP)]
    frame.insert(1, "mass", np.full(len(frame), study.masses[k]))
    frame["idx"] = frame["idx"].to_numpy() + k * study.grid_.size
    return frame


def summarize(folder: RunFolder) -> dict:
    import pyarrow.compute as pc

    valid: dict[float, int] = {}
    points: dict[float, int] = {}
    for table in folder.scan(["mass", "status"], incomplete_ok=True):
        mass = table.column("mass").to_numpy()
        ok = pc.equal(table.column("status"), "valid").to_numpy(zero_copy_only=False)
        for m in np.unique(mass):
            points[float(m)] = points.get(float(m), 0) + int(np.sum(mass == m))
            valid[float(m)] = valid.get(float(m), 0) + int(np.sum(ok & (mass == m)))
    return {"points": sum(points.values()),
            "valid_fraction": {f"{m:g}": valid[m] / points[m] for m in sorted(points)},
            "statuses": list(SWEEP_STATUS)}


def run_mass_sweep(study: MassSweep, resolved: dict, out: Path, n_jobs: int = 1,
                   progress=None) -> dict:
    """Run (or resume) the mass sweep into ``out``."""
    from .store import provenance

    size = study.grid_.size
    chunks = [Chunk(key, k * size + s, k * size + e)
              for key, (k, s, e) in enumerate(study.chunks())]
    meta = {"config_hash": study.digest(), **provenance(resolved)}
    return run_chunks(RunFolder(out, KIND), study.digest(), meta, chunks,
                      partial(_work, study), summarize, Backend(n_jobs), progress,
                      weight=lambda c: c.rows,
                      extra={"points": size * len(study.masses), "grid_points": size,
                             "masses": list(study.masses)})


def load(out: Path, columns: list[str] | None = None, partial: bool = False):
    """A mass sweep's rows (optionally some columns), in (mass, grid) order."""
    return RunFolder(out, KIND).read(columns, partial=partial)


def plan(cfg):
    """`tslip mass-sweep` as a task (``tslip.tasks``)."""
    from .plan import Plan
    from .runs import is_complete

    study, raw, v = mass_sweep_from(cfg)
    out = v["out"]

    def lines(s):
        fr = ", ".join(f"{m} kg {100 * f:.1f} %" for m, f in s["valid_fraction"].items())
        return [f"mass sweep in {out}: {s['points']:,} points in {s['wall_time_s']:.1f} s; "
                f"valid under {study.base.validity['name']}: {fr}"]

    return Plan("mass-sweep", out,
                lambda progress=None: run_mass_sweep(study, raw, out, v["n_jobs"], progress),
                lambda: is_complete(out, KIND, study.digest()), lines, meter="points",
                resolved=raw)

