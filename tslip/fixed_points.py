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
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .grid import parse_values
from .model import ConfigError, Interval, Model, Tolerances
from .return_map import line_roots, next_apex, spectral_radius, state_jacobian
from .runs import RunFolder, config_digest
from .stride import PULL_AT_TOUCHDOWN, apex_map_batch, controls_for

KIND = "fixed-points"
#: Search ranges and their constraints (section 3.4.1), declared as data.
RANGE_CONSTRAINTS = {
    "z": Interval(0.0, math.inf, closed_low=False),
    "xd": Interval(0.0, 50.0, closed_low=False),
    "theta": Interval(-89.0, 89.0),
    "alpha": Interval(90.0, 180.0, closed_low=False, closed_high=False),
}


COLUMNS = (["idx", "model", "alpha", "alpha_deg", "z", "xd", "theta", "theta_deg",
            "thetadot", "kv", "residual", "pull_at_touchdown", "lambda_max", "lambda_max_zx",
            "lambda_min_zx"]
           + [f"eig{i}_{p}" for i in range(4) for p in ("re", "im")]
           + [f"eig_zx{i}_{p}" for i in range(2) for p in ("re", "im")]
           + [f"J{i}{j}" for i in range(4) for j in range(4)] + ["lambda_max_closed"])


@dataclass(frozen=True)
class Search:
    """A validated fixed-point search (``conf/fixed_points.yaml``)."""

    model: dict
    integrator: dict
    z: tuple[float, ...]
    xd: tuple[float, ...]
    theta_deg: tuple[float, ...]
    alpha_deg: tuple[float, ...]
    threshold: float
    jacobian: dict
    gait: dict | None = None  # cpp: the PD + LQR controller for closed-loop eigenvalues

    def digest(self) -> str:
        return config_digest(asdict(self))


def search_from(cfg) -> tuple[Search, dict]:
    """Validate a composed ``fixed_points`` config."""
    from omegaconf import OmegaConf

    from .config import model_from, tolerances_from

    model = model_from(cfg)
    tol = tolerances_from(cfg)
    raw = OmegaConf.to_container(cfg, resolve=True)
    s = raw["search"]
    unknown = sorted(set(s) - {"z", "xd", "theta_deg", "alpha_deg"})
    if unknown:
        raise ConfigError(f"unknown search range: {', '.join(unknown)}")
    axes = {key: parse_values(f"search.{key}", s[key], RANGE_CONSTRAINTS[c], unit)
            for key, c, unit in (("z", "z", "m"), ("xd", "xd", "m/s"),
                                 ("theta_deg", "theta", "deg"), ("alpha_deg", "alpha", "deg"))}
    threshold = float(raw["threshold"])
    if not threshold > 0:
        raise ConfigError("threshold (M of eq. 3.8) must be positive")
    jac = raw["jacobian"]
    if set(jac) != {"step", "rtol", "atol"} or not 0 < float(jac["step"]) < 0.1:
        raise ConfigError("jacobian takes step in (0, 0.1), rtol and atol")
    Tolerances(rtol=float(jac["rtol"]), atol=float(jac["atol"]))
    gait = None
    if model.name == "cpp" and "gait" in raw:
        from .control import gait_from

        gait_from(raw["gait"])
        gait = raw["gait"]
    search = Search(model=asdict(model), integrator=asdict(tol), threshold=threshold,
                    jacobian={k: float(v) for k, v in jac.items()}, gait=gait, **axes)
    return search, raw


def _candidates(model, tol, theta, alpha, search) -> list[tuple[float, float]]:
    """(z, xdot) at one (alpha, theta) with z_next = z and ||X - F(X)|| < M (eq. 3.8).

    On the CPP's curves a conserved energy makes xdot_next = xdot follow from z_next = z (to
    round-off). The embedded map conserves it only nearly: along z_next = z the remaining
    xdot_next - xdot touches zero at its symmetric fixed points, so the set S_X* of eq. 3.8
    is a thin band whose width M sets.
    """
    found = []
    for z in search.z:
        for xd in line_roots(model, tol, z, theta, alpha, np.asarray(search.xd)):
            Y, ok = next_apex(model, [[z, xd, theta, 0.0]], tol, alpha)
            if ok[0] and np.linalg.norm(Y[0] - [z, xd, theta, 0.0]) < search.threshold:
                found.append((z, xd))
    return found


def _closed_loop_radius(search: Search, model: Model, X, alpha: float) -> float:
    """lambda_max of the closed-loop map under the PD + LQR controller designed at X (Fig. 3.7);
    NaN without a gait config or where the design fails."""
    if search.gait is None:
        return math.nan
    from dataclasses import replace

    from .control import closed_loop_jacobian, design, gait_from

    g = gait_from(search.gait)
    controlled = replace(model, kp=g.kp, kd=g.kd)
    try:
        gait = design(controlled, X, alpha, model.damping, g.Q, g.R, g.tol, g.steps)
    except ConfigError:
        return math.nan
    return spectral_radius(closed_loop_jacobian(gait, g.tol, g.steps[0]))


def search_alpha(search: Search, alpha_deg: float) -> pd.DataFrame:
    """All fixed points at one touchdown angle, with residuals, Jacobians and eigenvalues."""
    model = Model(**search.model)
    tol = Tolerances(**search.integrator)
    tight = Tolerances(rtol=search.jacobian["rtol"], atol=search.jacobian["atol"],
                       t_max=tol.t_max)
    alpha = math.radians(alpha_deg)
    ctrl = controls_for(model, alpha)
    rows = []
    for theta in np.deg2rad(search.theta_deg):
        for z, xd in _candidates(model, tol, theta, alpha, search):
            X = np.array([z, xd, theta, 0.0])
            Y, ok = next_apex(model, X[None, :], tol, alpha)
            residual = float(np.linalg.norm(Y[0] - X)) if ok[0] else math.inf
            if not residual < search.threshold:
                continue
            pull = apex_map_batch(X[None, :], ctrl[None, :], model.physical(), tol)[1][0] \
                == PULL_AT_TOUCHDOWN
            J = state_jacobian(model, X, alpha, tight, search.jacobian["step"])
            good = bool(np.all(np.isfinite(J)))
            eig = np.linalg.eigvals(J) if good else np.full(4, np.nan)
            eig_zx = np.linalg.eigvals(J[:2, :2]) if good else np.full(2, np.nan)
            row = {"alpha": alpha, "alpha_deg": alpha_deg, "z": z, "xd": xd,
                   "theta": theta, "theta_deg": math.degrees(theta), "thetadot": 0.0,
                   "kv": model.kv, "residual": residual, "pull_at_touchdown": float(pull),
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
    frame.insert(0, "idx", np.arange(len(frame), dtype=np.int64)
                 + int(round(alpha_deg * 1e4)) * 100_000)
    frame.insert(1, "model", pd.array([model.name] * len(frame), dtype="string"))
    return frame


def _run_alpha(search: Search, k: int, alpha_deg: float, out: str, meta: dict) -> int:
    frame = search_alpha(search, alpha_deg)
    store.write_table(frame, RunFolder(out, KIND).chunk(k), meta)
    return len(frame)


def run_search(search: Search, resolved: dict, out, n_jobs: int = 1, progress=None) -> dict:
    """Run (or resume) the search into run folder ``out``, one chunk per alpha."""
    import time

    import joblib

    from .progress import NoProgress

    progress = progress or NoProgress()
    folder = RunFolder(out, KIND)
    meta = {**store.provenance(resolved), "config_hash": search.digest()}
    manifest = folder.open(search.digest(), meta, alphas_deg=list(search.alpha_deg))
    todo = folder.todo(len(search.alpha_deg))
    t0 = time.perf_counter()
    progress.start(len(search.alpha_deg), len(search.alpha_deg) - len(todo))
    try:
        jobs = (joblib.delayed(_run_alpha)(search, k, search.alpha_deg[k], str(out), meta)
                for k in todo)
        for _ in joblib.Parallel(n_jobs=n_jobs, return_as="generator_unordered")(jobs):
            progress.advance(1)
    finally:
        progress.close()
    if Model(**search.model).name == "cpp":
        write_extras(search, Path(out), meta)
    frame = folder.read(["lambda_max_zx", "lambda_max"]) if folder.files() else pd.DataFrame()
    summary = {"fixed_points": len(frame), "wall_time_s": time.perf_counter() - t0,
               "min_lambda_max_zx": float(frame.lambda_max_zx.min()) if len(frame) else None,
               "min_lambda_max": float(frame.lambda_max.min()) if len(frame) else None}
    folder.complete(manifest, summary)
    return summary


PLANE = {"z": 1.2, "alpha_deg": 109.8, "xd": (2.5, 5.0, 61), "theta_deg": (-10.0, 10.0, 41)}
STEPS = {"z": 1.2, "alpha_deg": 109.8, "theta_deg": (0.0, 5.0, -5.0), "strides": 6}


def write_extras(search: Search, out: Path, meta: dict) -> None:
    """The tables of Figs. 3.3 and 3.4 at the thesis' X* (1.2 m, alpha 109.8 deg).

    ``plane``: ||X - F(X)|| over (xdot, theta) at z = 1.2 (Fig. 3.3); ``steps``: the apex
    states of a few open-loop strides from X* leaning theta = 0, +-5 deg (Fig. 3.4).
    """
    from .return_map import fixed_speed, step

    path = out / "extras"
    if (path / "plane.parquet").exists() and (path / "steps.parquet").exists():
        return
    model = Model(**search.model)
    tol = Tolerances(**search.integrator)
    alpha = math.radians(PLANE["alpha_deg"])
    xd, th = np.meshgrid(np.linspace(*PLANE["xd"]), np.deg2rad(np.linspace(*PLANE["theta_deg"])))
    X = np.column_stack([np.full(xd.size, PLANE["z"]), xd.ravel(), th.ravel(), np.zeros(xd.size)])
    Y, ok, _ = step(model, X, np.tile([alpha, model.damping], (len(X), 1)), tol)
    plane = pd.DataFrame({"z": X[:, 0], "xd": X[:, 1], "theta": X[:, 2],
                          "error": np.where(ok, np.linalg.norm(Y - X, axis=1), np.nan)})
    store.write_table(plane, path / "plane.parquet", meta)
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
    store.write_table(pd.DataFrame(rows), path / "steps.parquet", meta)


def load(out) -> pd.DataFrame:
    """All fixed points of a run folder."""
    return RunFolder(out, KIND).read()
