"""`tslip control`: the embedded controllers side by side with the LQR, on the numerical plant.

Parts (issue 11 §4), each a set of chunks of one run folder (``tslip.runs.run_chunks``), one
long table with a row per (part, controller, variant, start, stride):

- ``convergence``: random apex states (z, xd, theta, thetadot uniform in the configured
  ranges) run ``strides`` strides toward X*; converged within ``tolerance`` (1 %) of X* in
  the thesis' sense, ||X - X*|| / ||X*|| over the four apex components (3.4.2).
- ``basin``: a (z, xd) grid at theta = thetadot = 0 (Fig. 3.9 a), ``strides`` strides; a
  start is stable when its last apex is within ``tolerance`` of X*.
- ``speed``: xd* steps through ``speed.xd_sequence`` every ``hold`` strides at z*; the MPC
  sees the sequence ahead, the others the next target only.
- ``mismatch``: the plant's mass scaled by each ``mismatch.mass`` factor (the controllers
  keep the nominal model), from the first ``mismatch.starts`` convergence states; and random
  apex pushes (uniform within ``mismatch.push``) each stride from X*.
- ``timing``: single-row runs, one decision at a time, timed per stride (``decision_us``);
  ``deadbeat_approx`` and ``mpc`` also with ``solver.kind=scipy`` (variant ``scipy``).

After the chunks, the extended approximate map (the stiffness switch) is checked against the
numerical map as Table 6.2 does, on a small grid with k_v,d != k_v,c
(``extras/approximation_pe.parquet``). ``report_section(run)`` gives the report's markdown
and figures; ``headline(run)`` the flat headline numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .controllers import (
    INPUTS,
    LABELS,
    ControllerConfig,
    Loop,
    check_reachable,
    controller_from,
    make,
    run,
    schedule,
)
from .methods import METHODS
from .model import ConfigError, Model, Tolerances
from .runs import (
    Backend,
    Chunk,
    Digested,
    RunFolder,
    check_target,
    checked_file,
    run_chunks,
)
from .settings import Interval, axis_values, check_table, speed_sequence
from .tables import SCIPY_TIMED, STUDY_CONTROLLERS

KIND = "control"
PARTS = ("convergence", "basin", "speed", "mismatch", "timing")
#: Starts per chunk of the convergence, basin and mismatch parts.
CHUNK_ROWS = 250


@dataclass(frozen=True)
class Study(Digested):
    """A validated control study: everything that determines its numbers."""

    model: dict
    integrator: dict
    controller: dict
    controllers: tuple[str, ...]
    tolerance: float
    convergence: dict
    basin: dict
    speed: dict
    mismatch: dict
    timing: dict
    approximation: dict

    def chunks(self) -> list[tuple[str, str, str, int, int]]:
        """(part, controller, variant, first start, end start) of every chunk."""
        out = []
        nz = len(self.basin["z"]) * len(self.basin["xd"])
        for name in self.controllers:
            for lo in range(0, self.convergence["starts"], CHUNK_ROWS):
                out.append(("convergence", name, "nominal", lo,
                            min(lo + CHUNK_ROWS, self.convergence["starts"])))
            for lo in range(0, nz, CHUNK_ROWS):
                out.append(("basin", name, "nominal", lo, min(lo + CHUNK_ROWS, nz)))
            out.append(("speed", name, "nominal", 0, 1))
            for factor in self.mismatch["mass"]:
                out.append(("mismatch", name, f"mass x{factor:g}", 0, self.mismatch["starts"]))
            out.append(("mismatch", name, "push", 0, self.mismatch["starts"]))
            variants = ["batched"] + (["scipy"] if name in SCIPY_TIMED else [])
            for variant in variants:
                out.append(("timing", name, variant, 0, self.timing["starts"]))
        return out

    # shared pieces
    def tol(self) -> Tolerances:
        return Tolerances(**self.integrator)

    def model_(self) -> Model:
        return Model(**self.model)

    def config(self) -> ControllerConfig:
        return controller_from(self.controller)

    def x_star(self) -> np.ndarray:
        fp = self.controller["fixed_point"]
        return np.array([fp["z"], fp["xd"], 0.0, 0.0])

    def speed_targets(self) -> np.ndarray:
        seq = np.repeat(speed_sequence("speed.xd_sequence", self.speed["xd_sequence"]),
                        self.speed["hold"])
        return np.column_stack([np.full(len(seq), self.speed["z"]), seq])


def random_starts(spec: dict, n: int) -> np.ndarray:
    """n apex states uniform in the ranges of ``spec`` (z, xd, theta_deg, thetadot_deg)."""
    rng = np.random.default_rng(spec["seed"])
    z, xd, th, thd = (rng.uniform(*spec[k], size=n) for k in ("z", "xd", "theta_deg",
                                                                 "thetadot_deg"))
    return np.column_stack([z, xd, np.radians(th), np.radians(thd)])


def _controller(study: Study, name: str, variant: str, targets):
    """The controller ``name`` (a study name) designed on the nominal model, prepared."""
    cfg = study.config()
    design = cfg.design(study.model_(), study.tol())
    if name == "deadbeat_approx_open":
        design = replace(design, feedback=False)
    if variant == "scipy":
        design = replace(design, opts=replace(design.opts, kind="scipy"))
    controller = make("deadbeat_approx" if name == "deadbeat_approx_open" else name, design)
    controller.prepare(targets)
    return controller, cfg.plant(study.model_())


def _frame(loop: Loop, part, name, variant, first, x_star, last_only=False) -> pd.DataFrame:
    """The long table of a closed loop: one row per start and apex (or its last apex)."""
    n, k1, _ = loop.apexes.shape
    err = loop.errors()
    full = (np.linalg.norm(loop.apexes - x_star, axis=2) / np.linalg.norm(x_star))
    U = np.concatenate([loop.inputs, np.full((n, 1, len(INPUTS)), np.nan)], axis=1)
    dec = np.broadcast_to(np.append(1e6 * loop.decision_s, np.nan), (n, k1))
    strides = np.broadcast_to(np.arange(k1), (n, k1))
    if last_only:
        last = np.array([np.max(np.where(np.isfinite(loop.apexes[i, :, 0]))[0])
                         for i in range(n)])
        pick = (np.arange(n), last)
    else:
        pick = (slice(None), slice(None))

    def col(a):
        return np.asarray(a[pick]).ravel()

    X0 = np.broadcast_to(loop.apexes[:, :1, :], (n, k1, 4))
    starts = np.broadcast_to((first + np.arange(n))[:, None], (n, k1))
    tg = np.broadcast_to(loop.targets[None], (n, k1, 2))
    rows = len(col(strides))
    return pd.DataFrame({
        "part": pd.array([part] * rows, dtype="string"),
        "controller": pd.array([name] * rows, dtype="string"),
        "variant": pd.array([variant] * rows, dtype="string"),
        "start": col(starts).astype(np.int64), "stride": col(strides).astype(np.int64),
        "z0": col(X0[..., 0]), "xd0": col(X0[..., 1]), "theta0": col(X0[..., 2]),
        "thetadot0": col(X0[..., 3]),
        "z": col(loop.apexes[..., 0]), "xd": col(loop.apexes[..., 1]),
        "theta": col(loop.apexes[..., 2]), "thetadot": col(loop.apexes[..., 3]),
        "z_target": col(tg[..., 0]), "xd_target": col(tg[..., 1]),
        **{u: col(U[..., i]) for i, u in enumerate(INPUTS)},
        "error": col(err), "error_full": col(full), "decision_us": col(dec),
        "alive": col(np.broadcast_to(loop.alive[:, None], (n, k1))),
    })


def compute_chunk(study: Study, key: int) -> pd.DataFrame:
    """One chunk of the study (``Study.chunks``)."""
    part, name, variant, lo, hi = study.chunks()[key]
    tol, x_star = study.tol(), study.x_star()
    if part == "speed":
        targets = study.speed_targets()
        strides = len(targets) - 1
        targets = schedule(targets, strides)
        controller, plant = _controller(study, name, variant, targets)
        X0 = [[targets[0, 0], targets[0, 1], 0.0, 0.0]]
        return _frame(run(controller, plant, tol, X0, targets), part, name, variant, lo,
                      target_state(targets[-1]))
    targets = schedule(x_star[:2], {"convergence": study.convergence["strides"],
                                    "basin": study.basin["strides"],
                                    "mismatch": study.mismatch["strides"],
                                    "timing": study.timing["strides"]}[part])
    controller, plant = _controller(study, name, variant, targets)
    pushes = None
    if part == "convergence":
        X0 = random_starts(study.convergence, study.convergence["starts"])[lo:hi]
    elif part == "basin":
        zz, vv = np.meshgrid(study.basin["z"], study.basin["xd"], indexing="ij")
        X0 = np.column_stack([zz.ravel(), vv.ravel(), np.zeros(zz.size),
                              np.zeros(zz.size)])[lo:hi]
    elif part == "mismatch" and variant == "push":
        X0 = np.tile(x_star, (hi - lo, 1))
        pushes = random_pushes(study.mismatch, len(targets) - 1, hi - lo)
    elif part == "mismatch":
        X0 = random_starts({**study.convergence, "seed": study.mismatch["seed"]}, hi - lo)
        plant = replace(plant, m=plant.m * float(variant.split("x")[1]))
    else:  # timing: one row at a time
        X0 = random_starts({**study.convergence, "seed": study.convergence["seed"] + 1},
                           hi - lo)
        frames = [_frame(run(controller, plant, tol, X0[i:i + 1], targets), part, name,
                         variant, lo + i, x_star) for i in range(len(X0))]
        return pd.concat(frames, ignore_index=True)
    loop = run(controller, plant, tol, X0, targets, pushes=pushes)
    return _frame(loop, part, name, variant, lo, x_star, last_only=part == "basin")


def target_state(t) -> np.ndarray:
    return np.array([t[0], t[1], 0.0, 0.0])


def random_pushes(spec: dict, strides: int, n: int) -> np.ndarray:
    """Apex pushes (strides, n, 4), uniform within +-``spec["push"]``."""
    rng = np.random.default_rng(spec["seed"])
    p = spec["push"]
    half = np.array([p["z"], p["xd"], math.radians(p["theta_deg"]),
                     math.radians(p["thetadot_deg"])])
    return rng.uniform(-1.0, 1.0, size=(strides, n, 4)) * half


def _work(study: Study, chunk: Chunk) -> pd.DataFrame:
    return compute_chunk(study, chunk.key)


# -- the extended approximation against the numerical map (Table 6.2 style) ---------------

def approximation_pe(study: Study) -> pd.DataFrame:
    """PE of every method on a grid with the stiffness switch (k_v,d may differ from k_v,c),
    with the thesis' validity rules; the model has no PD (as Table 6.2)."""
    from .approximation import APPROX_STATUS, approximate_batch, field_index
    from .dynamics import C_ALPHA
    from .neutral import neutral_angles
    from .prediction import QUANTITIES, Validity, prediction_errors, sweep_status
    from .stride import FIELD, STATUS, apex_map_batch, control_rows

    a = study.approximation
    model, tol = study.model_(), study.tol()
    grids = np.meshgrid(a["z"], a["xd"], a["kv"], a["kv_d"], a["alpha_rel"], indexing="ij")
    z, xd, kv, kv_d, alpha_rel = (g.ravel() for g in grids)
    n = len(z)
    apex = np.column_stack([z, xd, np.zeros(n), np.zeros(n)])
    ctrl = control_rows(model, n, kv=kv, kv_d=kv_d)
    ctrl0 = control_rows(model, n, kv=kv)
    alpha_n = neutral_angles(apex, ctrl0, model.physical(), tol)  # of the unswitched stride
    alpha = alpha_n + alpha_rel
    ctrl[:, C_ALPHA] = np.where(np.isfinite(alpha), alpha, 0.5 * np.pi)
    num, num_st = apex_map_batch(apex, ctrl, model.physical(), tol)
    app, app_st = approximate_batch(apex, ctrl[:, C_ALPHA], kv, model.physical(), kv_d=kv_d)
    frame = {"z_a": z, "xd_a": xd, "kv": kv, "kv_d": kv_d, "alpha_rel": alpha_rel,
             "alpha_n": alpha_n, "switch": kv_d != kv,
             "num_outcome": np.asarray(STATUS, dtype=object)[num[:, FIELD["outcome"]]
                                                            .astype(np.int64)],
             "num_pull_at_touchdown": num_st == STATUS.index("pull_at_touchdown"),
             "approx_status": np.asarray(APPROX_STATUS, dtype=object)[app_st]}
    for k in ("apex_z", "compression_v", "compression"):
        frame[f"num_{k}"] = num[:, FIELD[k]]
    frame["status"] = sweep_status(frame, Validity())
    keys = ("lo_x", "lo_z", "lo_xd", "lo_zd", "apex_x", "apex_z", "apex_xd", "apex_thetadot")
    numd = {k: num[:, FIELD[k]] for k in (*keys, "t_stance")}
    for method in METHODS:
        appd = {k: app[:, field_index(k, method)] for k in keys}
        appd["t_stance"] = app[:, field_index("t_stance")]
        with np.errstate(invalid="ignore", divide="ignore"):
            pe = prediction_errors(numd, appd, model.m, model.g, model.J)
        for q in QUANTITIES:
            frame[f"pe_{q}_{method}"] = pe[q]
    out = pd.DataFrame(frame)
    for c in ("num_outcome", "approx_status", "status"):
        out[c] = out[c].astype(str)
    return out


#: ``pe_table``'s file in a control run, and its numeric columns (besides ``quantity``).
PE_TABLE = "extras/approximation_pe.csv"
PE_TABLE_NUMBERS = ("switch", "points", *(f"{s}_{m}" for m in METHODS
                                          for s in ("mean", "std", "max")))


def pe_table(pe: pd.DataFrame) -> pd.DataFrame:
    """Mean, std and max PE of each quantity and method over the valid points, with and
    without the switch."""
    from .prediction import QUANTITIES

    valid = pe[pe.status == "valid"]
    columns = ["switch", "quantity", *PE_TABLE_NUMBERS[1:]]
    rows = []
    for switch, g in valid.groupby("switch"):
        for q in QUANTITIES:
            row = {"switch": bool(switch), "quantity": q, "points": len(g)}
            for method in METHODS:
                v = g[f"pe_{q}_{method}"]
                row.update({f"mean_{method}": v.mean(), f"std_{method}": v.std(),
                            f"max_{method}": v.max()})
            rows.append(row)
    # its columns also where no point is valid (an empty table, not a file read_csv refuses)
    return pd.DataFrame(rows, columns=columns)


# -- summary, headline and report --------------------------------------------------------

def _read(run_dir: Path) -> pd.DataFrame:
    return RunFolder(Path(run_dir), KIND).read(order=None)


def metrics(frame: pd.DataFrame, tolerance: float) -> dict:
    """The study's numbers per controller, from its long table."""
    out = {}
    for name, g in frame.groupby("controller"):
        m = {}
        conv = g[g.part == "convergence"]
        if len(conv):
            # every stride's column, also those after which no start was left (a start that
            # fell has NaN errors from its fall on, which pivot_table would drop): a fallen
            # start is a failed run, counted as not converged and not surviving
            last = int(conv.stride.max())
            err = conv.pivot_table(index="start", columns="stride", values="error_full"
                                   ).reindex(columns=range(last + 1))
            within = err < tolerance
            final = err[last]
            m["converged_fraction"] = float((final < tolerance).mean())
            first = within.to_numpy().argmax(axis=1).astype(float)
            first[~within.to_numpy().any(axis=1)] = np.nan
            m["median_strides_to_tol"] = float(np.nanmedian(first)) if np.isfinite(
                first).any() else math.nan
            m["median_error_last"] = float(final.median())
            m["error_last_p90"] = float(final.quantile(0.9))
            m["survived_fraction"] = float(conv.groupby("start").alive.first().mean())
        basin = g[g.part == "basin"]
        if len(basin):
            m["basin_stable_fraction"] = float((basin.alive & (basin.error_full < tolerance))
                                               .mean())
        speed = g[g.part == "speed"]
        if len(speed):
            s = speed.sort_values("stride")
            m["speed_mean_error"] = float(s.error.iloc[1:].mean())
            m["speed_max_error"] = float(s.error.iloc[1:].max())
            m["speed_completed"] = bool(s.alive.iloc[0])
        mis = g[g.part == "mismatch"]
        for variant, v in mis.groupby("variant"):
            last = v[v.stride == v.stride.max()]
            tag = variant.replace(" ", "_").replace(".", "_")
            m[f"{tag}_final_error_median"] = float(last.error.median())
            m[f"{tag}_within_tol"] = float((last.alive & (last.error < tolerance)).mean())
            m[f"{tag}_survived"] = float(v.groupby("start").alive.first().mean())
            if variant == "push":
                e = v.error[v.stride > 0].to_numpy()
                m["push_rms_error"] = (float(np.sqrt(np.nanmean(e ** 2))) if np.isfinite(e).any()
                                       else math.nan)  # NaN where every push run fell at once
        tim = g[g.part == "timing"]
        for variant, v in tim.groupby("variant"):
            d = v.decision_us.dropna()
            m[f"decision_us_median_{variant}"] = float(d.median())
            m[f"decision_us_p99_{variant}"] = float(d.quantile(0.99))
        out[name] = m
    return out


def summarize(folder: RunFolder) -> dict:
    frame = folder.read(order=None, incomplete_ok=True)
    return {"rows": len(frame), "controllers": sorted(frame.controller.unique())}


def headline(run_dir) -> dict:
    """The study's headline numbers as a flat dict ``control.<controller>.<number>``."""
    run_dir = Path(run_dir)
    manifest = RunFolder(run_dir, KIND).require()
    tolerance = manifest["config"]["tolerance"]
    numbers = {}
    for name, m in metrics(_read(run_dir), tolerance).items():
        for k, v in m.items():
            if not k.startswith("decision_us"):  # times are not headline numbers
                numbers[f"control.{name}.{k}"] = v
    t = read_pe_table(run_dir)
    if t is not None:
        for _, r in t[(t.switch) & (t.quantity.isin(["pdot_lo", "p_a"]))].iterrows():
            for method in ("none", "saranli", "arslan"):
                numbers[f"control.switch_pe_{r.quantity}.{method}"] = float(r[f"mean_{method}"])
    return numbers


def read_pe_table(run_dir) -> pd.DataFrame | None:
    """The run's ``PE_TABLE`` (``pe_table``), checked (``tslip.runs.checked_file``: a damaged
    file is a one-line error); None when the run has none."""
    try:
        return checked_file(Path(run_dir), PE_TABLE, f"tslip control out={run_dir}",
                            PE_TABLE_NUMBERS, ["quantity"], rows=False)
    except FileNotFoundError:
        return None


def _absent(v) -> bool:
    return v is None or not math.isfinite(v)


def _share(v) -> str:
    """A fraction of runs, as a percentage with one decimal."""
    return "–" if _absent(v) else f"{100 * v:.1f} %"


def _error(v) -> str:
    """A relative tracking error, as a percentage with two decimals."""
    if _absent(v):
        return "–"
    return "< 0.01 %" if 100 * v < 0.01 else f"{100 * v:.2f} %"


def _us(v) -> str:
    return "–" if _absent(v) else f"{v:,.0f}"


def _range(lo_hi, unit: str) -> str:
    lo, hi = lo_hi
    return f"±{hi:g} {unit}" if lo == -hi else f"{lo:g}–{hi:g} {unit}"


def _setup(cfg: dict) -> str:
    """The study's design in one paragraph, from its config."""
    from .methods import LABELS as METHOD_LABEL

    cv, mm, sp, ctl = cfg["convergence"], cfg["mismatch"], cfg["speed"], cfg["controller"]
    zs, xds = (axis_values(f"basin.{a}", cfg["basin"][a], Interval()) for a in ("z", "xd"))
    push = mm["push"]
    seq = " → ".join(f"{v:g}" for v in speed_sequence("speed.xd_sequence", sp["xd_sequence"]))
    return (
        f"Setup (the study's config): {cv['starts']:,} random starts with z "
        f"{_range(cv['z'], 'm')}, ẋ {_range(cv['xd'], 'm/s')}, θ "
        f"{_range(cv['theta_deg'], '°')}, θ̇ {_range(cv['thetadot_deg'], '°/s')} (seed "
        f"{cv['seed']}), {cv['strides']} strides each; basins on a {len(zs)} × {len(xds)} "
        f"grid of (z, ẋ) with z {min(zs):g}–{max(zs):g} m, ẋ {min(xds):g}–{max(xds):g} m/s, "
        "θ = θ̇ = 0, "
        f"{cfg['basin']['strides']} strides; the speed change ẋ* = {seq} m/s, each held "
        f"{sp['hold']} strides, at z* = {sp['z']:g} m (the MPC sees the sequence "
        f"{ctl['horizon']} strides ahead); mismatch: {mm['starts']} random starts (seed "
        f"{mm['seed']}), {mm['strides']} strides, with the plant's mass "
        + " and ".join(f"×{f:g}" for f in mm["mass"]) + " of the controller's model, and "
        f"from X* apex pushes after every stride, uniform within ±({push['z']:g} m, "
        f"{push['xd']:g} m/s, {push['theta_deg']:g}°, {push['thetadot_deg']:g}°/s). The "
        f"approximate map is {METHOD_LABEL.get(ctl['approx']['method'], ctl['approx']['method'])}"
        f"'s (touchdown pitch: {ctl['approx']['touchdown_pitch']}); the deadbeat feedback "
        f"integrates the one-stride prediction error with gain {ctl['feedback_gain']:g}.")


def _observations(m: dict, frame: pd.DataFrame, names: list, tol: float) -> list[str]:
    """What the table alone does not say, computed from the store."""
    out = []
    fell = [n for n in names if "converged_fraction" in m[n]
            and abs(m[n]["converged_fraction"] - m[n].get("survived_fraction", math.nan))
            < 1e-12]
    if fell:
        who = ("every controller" if len(fell) == len(names)
               else ", ".join(LABELS[n] for n in fell))
        out.append(f"For {who}, every start that did not converge fell (converged + fell = "
                   "100 %): none is left wandering within the bounds.")
    speed = frame[frame.part == "speed"]
    ea = speed[speed.controller == "mpc"].sort_values("stride").error.to_numpy()
    eb = speed[speed.controller == "deadbeat_approx"].sort_values("stride").error.to_numpy()
    exact = m.get("deadbeat_numerical", {}).get("speed_max_error", math.nan)
    both = np.isfinite(ea) & np.isfinite(eb) if len(ea) == len(eb) else np.zeros(0, bool)
    if both.any():  # not where either speed run fell at its first stride
        d = float(np.max(np.abs(ea - eb)[both]))
        line = (f"In the speed change the {LABELS['mpc']} and the {LABELS['deadbeat_approx']} "
                f"track alike (their per-stride errors differ by at most {100 * d:.2g} "
                "percentage points).")
        if exact < 1e-4:
            line += (f" Every step can be met in one stride (the {LABELS['deadbeat_numerical']} "
                     f"meets each within {_error(exact)}), so the MPC's best plan on the "
                     "approximate map also aims to reach each target at once; the errors of "
                     f"both after a step (up to {_error(float(np.max(eb[both])))}) are the "
                     "approximate map's bias at the new target, which the integrated "
                     "feedback removes over the next strides. Seeing the sequence ahead "
                     "would pay only where a step cannot be met in one stride.")
        out.append(line)
    open_ = m.get("deadbeat_approx_open", {})
    if math.isfinite(open_.get("median_error_last", math.nan)):  # not where every start fell
        out.append(
            f"Without feedback the approximate deadbeat settles at a median error of "
            f"{_error(open_['median_error_last'])} (90th percentile "
            f"{_error(open_.get('error_last_p90', math.nan))}), the approximate map's bias, "
            + (f"just inside the {100 * tol:g} % tolerance: its converged share counts "
               "strides that keep that bias" if open_["median_error_last"] < tol else
               f"outside the {100 * tol:g} % tolerance") + ".")
    return out


def report_section(run_dir, frame: pd.DataFrame | None = None
                   ) -> tuple[str, list[tuple[Path, str]]]:
    """The report's section on the control study: (markdown, [(figure file, caption)]).
    ``frame``: the study's long table, when the caller has read it already."""
    from .methods import LABELS as METHOD_LABEL
    from .prediction import LABELS as QUANTITY

    run_dir = Path(run_dir)
    manifest = RunFolder(run_dir, KIND).require()
    cfg = manifest["config"]
    tol = cfg["tolerance"]
    frame = _read(run_dir) if frame is None else frame
    m = metrics(frame, tol)
    names = [n for n in STUDY_CONTROLLERS if n in m]
    mass = cfg["mismatch"]["mass"]
    tags = [f"mass_x{f:g}".replace(".", "_") for f in mass]
    cv = cfg["convergence"]
    lines = [
        "## Model-based gait control on the numerical plant (issue 11)",
        "",
        "Controllers of the embedded model with inputs (α, k_v,c, k_v,d) (the stiffness switch "
        "at the bottom event), bounded, pitch held by the stance PD law; every number is from "
        "the compiled numerical map. Converged / stable: ||X − X*|| / ||X*|| < "
        f"{100 * tol:g} % over the four apex components; X* = "
        f"({cfg['controller']['fixed_point']['z']}, {cfg['controller']['fixed_point']['xd']},"
        " 0, 0).",
        "",
        _setup(cfg),
        "",
        f"| controller | converged ({cv['starts']:,} starts, {cv['strides']} strides) | fell | "
        f"median strides to {100 * tol:g} % | median error after {cv['strides']} strides | "
        "basin stable | speed change: mean / max error | "
        + " | ".join(f"mass ×{f:g}: median final error (survived)" for f in mass)
        + " | pushes: RMS error | decision [µs] median / p99 |",
        "|---|" + "---:|" * (8 + len(mass)),
    ]
    for n in names:
        r = m[n]
        timing = f"{_us(r.get('decision_us_median_batched'))} / " \
                 f"{_us(r.get('decision_us_p99_batched'))}"
        if "decision_us_median_scipy" in r:
            timing += f" (scipy {_us(r['decision_us_median_scipy'])} / " \
                      f"{_us(r['decision_us_p99_scipy'])})"
        mis = [f"{_error(r.get(t + '_final_error_median'))} "
               f"({_share(r.get(t + '_survived', math.nan))})" for t in tags]
        strides = r.get("median_strides_to_tol", math.nan)
        lines.append(
            f"| {LABELS[n]} | {_share(r.get('converged_fraction', math.nan))} | "
            f"{_share(1 - r.get('survived_fraction', math.nan))} | "
            f"{'–' if not math.isfinite(strides) else f'{strides:g}'} | "
            f"{_error(r.get('median_error_last'))} | "
            f"{_share(r.get('basin_stable_fraction', math.nan))} | "
            f"{_error(r.get('speed_mean_error'))} / {_error(r.get('speed_max_error'))} | "
            + " | ".join(mis) + f" | {_error(r.get('push_rms_error'))} | {timing} |")
    lines += ["", "Errors in the speed-change, mismatch and push columns are the relative "
              "(z, ẋ) tracking errors; a mismatch column's median is over the runs that "
              "survived (their share in parentheses). Decision times are wall time per "
              "decision, one row at a time, measured in the same run for every controller "
              "(the LQR is a matrix product; in parentheses the same controller solved by "
              "`scipy.optimize.least_squares`, `controller.solver.kind=scipy`); they depend "
              "on the machine's load.", ""]
    lines += [f"- {line}" for line in _observations(m, frame, names, tol)]
    t = read_pe_table(run_dir)
    if t is not None:
        methods = ("none", "saranli", "arslan")
        if t.empty:
            lines += ["", "The extended approximate map against the numerical map: no point "
                      "of the approximation grid is valid."]
        else:
            lines += ["", "The extended approximate map against the numerical map (Table 6.2 "
                      "style, valid points, mean ± σ (max) of the PE in %):", "",
                      "| k_v,d ≠ k_v,c | quantity | points | "
                      + " | ".join(METHOD_LABEL[k] for k in methods) + " |",
                      "|---|---|---:|" + "---:|" * len(methods)]
        for _, r in t.iterrows():
            cells = [f"{r[f'mean_{k}']:.2f} ± {r[f'std_{k}']:.2f} ({r[f'max_{k}']:.2f})"
                     for k in methods]
            lines.append(f"| {'yes' if r.switch else 'no'} | "
                         f"{QUANTITY.get(r.quantity, r.quantity)} | {r.points} | "
                         + " | ".join(cells) + " |")
    figures = [(run_dir / "convergence.png", "Median error to X* per stride from the random "
                "starts (band: 25-75 %), per controller"),
               (run_dir / "basins.png", "Basins of attraction in (z, ẋ), θ = θ̇ = 0, per "
                "controller"),
               (run_dir / "speed.png", "Speed change: ẋ and the tracking error per stride")]
    return "\n".join(lines) + "\n", [(p, c) for p, c in figures if p.exists()]


# -- the command ---------------------------------------------------------------------------

def study_from(cfg) -> tuple[Study, dict, dict]:
    """Validate a composed ``control`` config: (study, raw config, checked values)."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("control", raw)
    controller_from(raw["controller"])
    speed_sequence("speed.xd_sequence", v["speed"]["xd_sequence"])
    study = Study(model=v["model"], integrator=v["integrator"], controller=raw["controller"],
                  controllers=tuple(n for n, on in v["controllers"].items() if on),
                  tolerance=v["tolerance"], convergence=v["convergence"],
                  basin={**v["basin"], "z": list(v["basin"]["z"]), "xd": list(v["basin"]["xd"])},
                  speed=v["speed"], mismatch=v["mismatch"], timing=v["timing"],
                  approximation={k: list(x) for k, x in v["approximation"].items()})
    if Model(**v["model"]).name != "embedded":
        raise ConfigError("tslip control studies the embedded model: use model=embedded")
    design = study.config().design(study.model_(), study.tol())
    check_reachable(design, np.vstack([study.x_star()[:2], study.speed_targets()]), False)
    check_target(RunFolder(v["out"], KIND), study.digest())
    return study, raw, v


def draw(study: Study, out: Path, frame: pd.DataFrame | None = None) -> list:
    from .figures_control import FALLEN_ERROR, basins_figure, convergence_figure, speed_figure

    frame = _read(out) if frame is None else frame
    figs = []
    conv = frame[frame.part == "convergence"]
    if len(conv):
        # a fallen start stays far from X* (at FALLEN_ERROR) to the last stride, also where
        # every start of a controller fell before it (the figure's table would drop them)
        conv = conv.assign(error_full=conv.error_full.fillna(FALLEN_ERROR))
        figs += convergence_figure(conv, study.tolerance, out / "convergence")
    basin = frame[frame.part == "basin"]
    if len(basin):
        figs += basins_figure(basin, study.tolerance, study.x_star(), out / "basins")
    speed = frame[frame.part == "speed"]
    if len(speed):
        figs += speed_figure(speed, out / "speed")
    return figs


def run_study(study: Study, raw: dict, out: Path, n_jobs: int = 1, progress=None) -> dict:
    meta = {"config_hash": study.digest(), **store.provenance(raw)}
    chunks = study.chunks()

    def summarize_with_extras(folder):
        # the PE table the report reads, recorded (hashed) in the manifest it completes
        pe = approximation_pe(study)
        extras = {"approximation_pe.parquet": store.write_table(
            pe, out / "extras" / "approximation_pe.parquet", meta),
            Path(PE_TABLE).name: store.write_table(pe_table(pe), out / PE_TABLE)}
        return {**summarize(folder), "extras": extras}

    summary = run_chunks(RunFolder(out, KIND), study.digest(), meta,
                         [Chunk(k) for k in range(len(chunks))], partial(_work, study),
                         summarize_with_extras, Backend(n_jobs), progress,
                         extra={"chunk_plan": [list(c) for c in chunks]})
    frame = _read(out)  # the store, read once for the figures, the section and the metrics
    figures = draw(study, out, frame)
    text, _ = report_section(out, frame)
    store.write_text(text, out / "control.md")
    return {**summary, "figures": figures, "metrics": metrics(frame, study.tolerance)}


def plan(cfg):
    """`tslip control` as a task (``tslip.tasks``)."""
    from .plan import Plan
    from .runs import extras_hold, is_complete

    study, raw, v = study_from(cfg)
    out = v["out"]

    def done():  # complete, its section written, and the extras it records intact
        return is_complete(out, KIND, study.digest()) and (out / "control.md").exists() \
            and extras_hold(out)

    def lines(res):
        rows = []
        for name, m in res["metrics"].items():
            strides = m.get("median_strides_to_tol", math.nan)
            rows.append(
                f"{name}: converged {_share(m.get('converged_fraction', math.nan))}, "
                + (f"median {strides:g} strides to 1 %" if math.isfinite(strides)
                   else "never within 1 %") + ", basin "
                f"{_share(m.get('basin_stable_fraction', math.nan))} stable, speed change "
                f"{_error(m.get('speed_mean_error'))} mean error, decision "
                f"{_us(m.get('decision_us_median_batched'))} us median / "
                f"{_us(m.get('decision_us_p99_batched'))} us p99")
        return rows + [f"control study in {out} ({res['wall_time_s']:.1f} s): "
                       f"{out / 'control.md'}"]

    return Plan("control", out, lambda progress=None: run_study(study, raw, out, v["n_jobs"],
                                                                progress),
                done, lines, resolved=raw)
