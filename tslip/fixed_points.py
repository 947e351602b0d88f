"""Fixed points of the numerical apex map and their stability (thesis 3.2, 3.4.1, 6.2.2).

The apex section is zdot = 0 in flight, X = (z, xdot, theta, thetadot); fixed points have
thetadot = 0. For each touchdown angle alpha, lean theta and height z of the search, the
apex map is scanned over xdot for sign changes of z_next - z, each bracket is refined with
``scipy.optimize.brentq``, and the point is kept when ||X - F(X)|| < M (eq. 3.8). Stability:
the Jacobian of the map by central differences at a tight integrator tolerance, its
eigenvalues, and those of its (z, xdot) block (NOTES §3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import closed_loop_jacobian, design, gait_from
from .model import ConfigError, Model, Tolerances
from .return_map import lines_roots, next_apex, spectral_radius, state_jacobian
from .runs import Backend, Chunk, Digested, RunFolder, check_target, run_chunks
from .settings import check_table
from .stride import PULL_AT_TOUCHDOWN, apex_map_batch, controls_for

KIND = "fixed-points"
COLUMNS = (["idx", "model", "alpha", "alpha_deg", "z", "xd", "theta", "theta_deg",
            "thetadot", "kv", "residual", "pull_at_touchdown", "lambda_max", "lambda_max_zx",
            "lambda_min_zx"]
           + [f"eig{i}_{p}" for i in range(4) for p in ("re", "im")]
           + [f"eig_zx{i}_{p}" for i in range(2) for p in ("re", "im")]
           + [f"J{i}{j}" for i in range(4) for j in range(4)] + ["lambda_max_closed"])


@dataclass(frozen=True)
class Search(Digested):
    """A validated fixed-point search (``conf/fixed_points.yaml``)."""

    model: dict
    integrator: dict
    z: tuple[float, ...]
    xd: tuple[float, ...]
    theta_deg: tuple[float, ...]
    alpha_deg: tuple[float, ...]
    kv: tuple[float, ...]  # kN/m; one model.kv per value (embedded; cpp: unused)
    threshold: float
    jacobian: dict
    gait: dict | None = None  # cpp: the PD + LQR controller for closed-loop eigenvalues

    def chunks(self) -> list[tuple[float, float]]:
        """(k_v in kN/m, alpha in deg) of each chunk, k_v slowest."""
        return [(kv, a) for kv in self.kv for a in self.alpha_deg]


def search_from(cfg) -> tuple[Search, dict, dict]:
    """Validate a composed ``fixed_points`` config: (search, raw config, checked values)."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("fixed_points", raw)
    model = v["model"]
    kv = v["search"]["kv"] if model["name"] == "embedded" else (model["kv"] / 1000.0,)
    search = Search(model=model, integrator=v["integrator"], threshold=v["threshold"],
                    jacobian=v["jacobian"], gait=raw["gait"] if model["name"] == "cpp" else None,
                    z=v["search"]["z"], xd=v["search"]["xd"], theta_deg=v["search"]["theta_deg"],
                    alpha_deg=v["search"]["alpha_deg"], kv=tuple(kv))
    if search.gait is not None:
        gait_from(raw["gait"])
    check_target(RunFolder(v["out"], KIND), search.digest())
    return search, raw, v


def _candidates(model, tol, alpha, search) -> tuple[np.ndarray, np.ndarray]:
    """The apex states X (n, 4) at one alpha with z_next = z and residual ||X - F(X)|| < M
    (eq. 3.8), and their residuals, over every (theta, z) line of the search at once, theta
    slowest.

    On the CPP's curves a conserved energy makes xdot_next = xdot follow from z_next = z (to
    round-off). The embedded map conserves it only nearly: along z_next = z the remaining
    xdot_next - xdot touches zero at its symmetric fixed points, so the set S_X* of eq. 3.8
    is a thin band whose width M sets.
    """
    lines = [(z, theta) for theta in np.deg2rad(search.theta_deg) for z in search.z]
    roots = lines_roots(model, tol, lines, alpha, np.asarray(search.xd))
    X = np.array([(z, xd, theta, 0.0) for (z, theta), xds in zip(lines, roots)
                  for xd in xds]).reshape(-1, 4)
    if not len(X):
        return X, np.empty(0)
    Y, ok = next_apex(model, X, tol, alpha)
    residual = np.where(ok, np.linalg.norm(Y - X, axis=1), math.inf)
    keep = residual < search.threshold
    return X[keep], residual[keep]


def _closed_loop_radius(search: Search, model: Model, X, alpha: float) -> float:
    """lambda_max of the closed-loop map under the PD + LQR controller designed at X (Fig. 3.7);
    NaN without a gait config or where the design fails."""
    if search.gait is None:
        return math.nan
    g = gait_from(search.gait)
    controlled = replace(model, kp=g.kp, kd=g.kd)
    try:
        gait = design(controlled, X, alpha, model.damping, g.Q, g.R, g.tol, g.steps)
    except ConfigError:
        return math.nan
    return spectral_radius(closed_loop_jacobian(gait, g.tol, g.steps[0]))


#: Rows one chunk may hold (its ``idx`` values are key * ROWS_PER_CHUNK + row).
ROWS_PER_CHUNK = 1_000_000


def search_alpha(search: Search, alpha_deg: float, kv_kn: float | None = None,
                 key: int = 0) -> pd.DataFrame:
    """All fixed points at one touchdown angle (and k_v), with residuals, Jacobians and
    eigenvalues; chunk ``key`` numbers its rows."""
    model = Model(**{**search.model, "kv": 1000.0 * (search.kv[0] if kv_kn is None else kv_kn)})
    tol = Tolerances(**search.integrator)
    tight = Tolerances(rtol=search.jacobian["rtol"], atol=search.jacobian["atol"],
                       t_max=tol.t_max)
    alpha = math.radians(alpha_deg)
    ctrl = controls_for(model, alpha)
    rows = []
    X_all, residuals = _candidates(model, tol, alpha, search)
    pulls, jacobians = [], []
    if len(X_all):  # each point's touchdown and Jacobian, all in two batches of strides
        pulls = apex_map_batch(X_all, np.repeat(ctrl[None, :], len(X_all), axis=0),
                               model.physical(), tol)[1] == PULL_AT_TOUCHDOWN
        jacobians = state_jacobian(model, X_all, alpha, tight, search.jacobian["step"])
    for X, residual, pull, J in zip(X_all, residuals, pulls, jacobians):
        z, xd, theta = float(X[0]), float(X[1]), float(X[2])
        good = bool(np.all(np.isfinite(J)))
        eig = np.linalg.eigvals(J) if good else np.full(4, np.nan)
        eig_zx = np.linalg.eigvals(J[:2, :2]) if good else np.full(2, np.nan)
        row = {"alpha": alpha, "alpha_deg": alpha_deg, "z": z, "xd": xd,
               "theta": theta, "theta_deg": math.degrees(theta), "thetadot": 0.0,
               "kv": model.kv, "residual": float(residual), "pull_at_touchdown": float(pull),
               "lambda_max": float(np.max(np.abs(eig))),
               "lambda_max_zx": float(np.max(np.abs(eig_zx))),
               "lambda_min_zx": float(np.min(np.abs(eig_zx)))}
        for i in range(4):
            row[f"eig{i}_re"], row[f"eig{i}_im"] = eig[i].real, eig[i].imag
        for i in range(2):
            row[f"eig_zx{i}_re"], row[f"eig_zx{i}_im"] = eig_zx[i].real, eig_zx[i].imag
        for i in range(4):
            for j in range(4):
                row[f"J{i}{j}"] = J[i, j]
        row["lambda_max_closed"] = _closed_loop_radius(search, model, X, alpha)
        rows.append(row)
    frame = pd.DataFrame(rows, columns=COLUMNS[2:]).astype(
        {c: np.float64 for c in COLUMNS[2:]})
    frame.insert(0, "idx", np.arange(len(frame), dtype=np.int64) + key * ROWS_PER_CHUNK)
    frame.insert(1, "model", pd.array([model.name] * len(frame), dtype="string"))
    return frame


def _work(search: Search, chunk: Chunk) -> pd.DataFrame:
    kv, alpha_deg = search.chunks()[chunk.key]
    return search_alpha(search, alpha_deg, kv, chunk.key)


def summarize(folder: RunFolder) -> dict:
    frame = folder.read(["lambda_max_zx", "lambda_max"], incomplete_ok=True)
    return {"fixed_points": len(frame),
            "min_lambda_max_zx": float(frame.lambda_max_zx.min()) if len(frame) else None,
            "min_lambda_max": float(frame.lambda_max.min()) if len(frame) else None}


def run_search(search: Search, resolved: dict, out, n_jobs: int = 1, progress=None) -> dict:
    """Run (or resume) the search into run folder ``out``, one chunk per (k_v, alpha)."""
    folder = RunFolder(out, KIND)
    meta = {"config_hash": search.digest(), **store.provenance(resolved)}

    def summarize_with_extras(folder):
        extras = write_extras(search, Path(out), meta) if search.model["name"] == "cpp" else {}
        return {**summarize(folder), "extras": extras}

    return run_chunks(folder, search.digest(), meta,
                      [Chunk(k) for k in range(len(search.chunks()))], partial(_work, search),
                      summarize_with_extras, Backend(n_jobs), progress,
                      extra={"alphas_deg": list(search.alpha_deg), "kv_kn": list(search.kv)})


PLANE = {"z": 1.2, "alpha_deg": 109.8, "xd": (2.5, 5.0, 61), "theta_deg": (-10.0, 10.0, 41)}
#: The valley floor of Fig. 3.3: at each theta of a fine scan, the smallest error over xdot
#: inside ``xd``, by a batched scan refined ``rounds`` times around its best point.
VALLEY = {"theta_deg": (-10.0, 10.0, 81), "xd": (2.5, 5.0), "points": 21, "rounds": 10}
STEPS = {"z": 1.2, "alpha_deg": 109.8, "theta_deg": (0.0, 5.0, -5.0), "strides": 6}


def valley_resolution() -> float:
    """The xdot spacing [m/s] of ``VALLEY``'s last round: each round keeps two of its
    ``points - 1`` intervals."""
    k = VALLEY["points"] - 1
    return (VALLEY["xd"][1] - VALLEY["xd"][0]) / k * (2 / k) ** (VALLEY["rounds"] - 1)


def _valley(model: Model, tol: Tolerances, alpha: float) -> pd.DataFrame:
    """min over xdot of ||X - F(X)|| at z = PLANE["z"] for each theta of ``VALLEY``; each
    round evaluates every theta's bracket in one batch and narrows it around its best point
    (to ``valley_resolution()``)."""
    from .return_map import step

    theta = np.deg2rad(np.linspace(*VALLEY["theta_deg"]))
    n, k = len(theta), VALLEY["points"]
    lo, hi = np.full(n, VALLEY["xd"][0]), np.full(n, VALLEY["xd"][1])
    for _ in range(VALLEY["rounds"]):
        xd = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, k)[None, :]
        X = np.column_stack([np.full(n * k, PLANE["z"]), xd.ravel(), np.repeat(theta, k),
                             np.zeros(n * k)])
        Y, ok, _ = step(model, X, [[alpha, model.damping]], tol)
        err = np.where(ok, np.linalg.norm(Y - X, axis=1), np.inf).reshape(n, k)
        best = np.argmin(err, axis=1)
        width = (hi - lo) / (k - 1)
        centre = xd[np.arange(n), best]
        lo, hi = centre - width, centre + width
    return pd.DataFrame({"theta": theta, "xd": centre, "error": err[np.arange(n), best]})


def write_extras(search: Search, out: Path, meta: dict) -> dict:
    """The tables of Figs. 3.3 and 3.4 at the thesis' X* (1.2 m, alpha 109.8 deg).

    ``plane``: ||X - F(X)|| over (xdot, theta) at z = 1.2 (Fig. 3.3a); ``valley``: its floor,
    the smallest error over xdot at each theta of a fine scan (Fig. 3.3b); ``steps``: the apex
    states of a few open-loop strides from X* leaning theta = 0, +-5 deg (Fig. 3.4).
    """
    from .return_map import fixed_speed, step

    path = out / "extras"
    model = Model(**search.model)
    tol = Tolerances(**search.integrator)
    alpha = math.radians(PLANE["alpha_deg"])
    xd, th = np.meshgrid(np.linspace(*PLANE["xd"]), np.deg2rad(np.linspace(*PLANE["theta_deg"])))
    X = np.column_stack([np.full(xd.size, PLANE["z"]), xd.ravel(), th.ravel(), np.zeros(xd.size)])
    Y, ok, _ = step(model, X, np.tile([alpha, model.damping], (len(X), 1)), tol)
    plane = pd.DataFrame({"z": X[:, 0], "xd": X[:, 1], "theta": X[:, 2],
                          "error": np.where(ok, np.linalg.norm(Y - X, axis=1), np.nan)})
    records = {"plane": store.write_table(plane, path / "plane.parquet", meta),
               "valley": store.write_table(_valley(model, tol, alpha), path / "valley.parquet",
                                           meta)}
    xs = fixed_speed(model, STEPS["z"], alpha, tol)
    rows = []
    for theta_deg in STEPS["theta_deg"]:
        X = np.array([[STEPS["z"], xs, math.radians(theta_deg), 0.0]])
        for k in range(STEPS["strides"] + 1):
            rows.append({"theta0_deg": theta_deg, "stride": k, "z": X[0, 0], "xd": X[0, 1],
                         "theta": X[0, 2], "thetadot": X[0, 3]})
            X, ok, _ = step(model, X, [[alpha, model.damping]], tol)
            if not ok[0]:
                break
    records["steps"] = store.write_table(pd.DataFrame(rows), path / "steps.parquet", meta)
    return records


def load(out, partial: bool = False) -> pd.DataFrame:
    """All fixed points of a run folder."""
    return RunFolder(out, KIND).read(partial=partial)


def plan(cfg):
    """`tslip fixed-points` as a task (``tslip.tasks``)."""
    from .plan import Plan
    from .runs import extras_hold, is_complete

    search, raw, v = search_from(cfg)
    out, n_jobs = v["out"], v["n_jobs"]

    def lines(s):
        return [f"fixed points in {out}: {s['fixed_points']:,} found in "
                f"{s['wall_time_s']:.1f} s; min lambda_max of the (z, xdot) block "
                f"{s['min_lambda_max_zx']}, of the full Jacobian {s['min_lambda_max']}"]

    return Plan("fixed-points", out,
                lambda progress=None: run_search(search, raw, out, n_jobs, progress),
                lambda: is_complete(out, KIND, search.digest()) and extras_hold(out), lines,
                meter="alpha",
                resolved=raw)
