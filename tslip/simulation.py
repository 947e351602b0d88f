"""`tslip simulate`: one closed-loop run.

``controller=cpp_lqr`` (the default, model=cpp): the PD + LQR controller of thesis 3.4.2
(Fig. 3.8). ``model=embedded controller=lqr|deadbeat_approx|deadbeat_numerical|mpc``: one of
the embedded model's controllers (``tslip.controllers``) on the numerical plant, toward
``target`` (a constant (z, xd) or a speed sequence), writing the apexes, the inputs applied,
the tracking error and the decision time of every stride.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import GaitConfig, gait_from, relative_error, simulate
from .controllers import (
    EMBEDDED,
    INPUTS,
    ControllerConfig,
    check_reachable,
    controller_from,
    make,
    run,
    schedule,
    tracking_error,
)
from .model import ConfigError, Model, Tolerances
from .points import check_apex
from .render import from_stride
from .runs import SIMULATE_RECORD, records_hold, refuse_foreign
from .settings import check_table, speed_sequence
from .tables import MAX_STRIDES


@dataclass(frozen=True)
class Simulation:
    """A validated `tslip simulate` run."""

    model: Model
    tol: Tolerances
    gait: GaitConfig
    x0: list
    strides: int | None
    duration: float | None
    out: Path
    resolved: dict
    controller: ControllerConfig | None = None
    targets: np.ndarray | None = None   # (k + 1, 2) embedded: the target of each apex
    design: object = None               # embedded: the controllers.Design


def _targets(v: dict, cc: ControllerConfig, strides: int) -> np.ndarray:
    """The target of each apex (strides + 1, 2) from the ``target`` settings."""
    tgt, fp = v["target"], cc.values["fixed_point"]
    z = fp["z"] if tgt["z"] is None else tgt["z"]
    if tgt["xd_sequence"] is not None:
        seq = np.repeat(speed_sequence("target.xd_sequence", tgt["xd_sequence"]), tgt["hold"])
        return schedule(np.column_stack([np.full(len(seq), z), seq]), strides)
    return schedule([z, fp["xd"] if tgt["xd"] is None else tgt["xd"]], strides)


def simulation_from(cfg) -> Simulation:
    """Validate a composed ``simulate`` config; every problem is a ``ConfigError``."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("simulate", raw)
    model = Model(**v["model"])
    cc = controller_from(raw["controller"])
    x0 = v["x0"]
    X0 = [x0["z"], x0["xd"], math.radians(x0["theta_deg"]), math.radians(x0["thetadot_deg"])]
    tol = Tolerances(**v["integrator"])
    gait_cfg = gait_from(raw["gait"])
    if cc.name is None:
        raise ConfigError(f"choose a controller: controller=cpp_lqr (model=cpp) or "
                          f"controller={'|'.join(EMBEDDED)} (model=embedded)")
    if cc.name == "cpp_lqr":
        if model.name != "cpp":
            raise ConfigError(f"controller=cpp_lqr is the chapter-3 PD + LQR of the cpp "
                              f"model; model=embedded takes controller={'|'.join(EMBEDDED)}")
        if any(v["target"][k] is not None for k in ("z", "xd", "xd_sequence")):
            raise ConfigError("target is for the embedded controllers; the cpp gait's X* is "
                              "set by gait.fixed_point")
        check_apex(model, *X0, math.radians(gait_cfg.alpha_deg), where="x0: ")
        return Simulation(model, tol, gait_cfg, X0, v["strides"], v["duration"],
                          Path(v["out"]), raw)
    if model.name != "embedded":
        raise ConfigError(f"controller={cc.name} controls the embedded model: add "
                          "model=embedded")
    design = cc.design(model, tol)
    check_apex(model, *X0, float(design.bounds.hi[0]), where="x0: ")
    strides = v["strides"] if v["strides"] is not None else MAX_STRIDES
    targets = _targets(v, cc, strides)
    check_reachable(design, targets, v["best_effort"])
    return Simulation(model, tol, gait_cfg, X0, v["strides"], v["duration"], Path(v["out"]),
                      raw, cc, targets, design)


def write_apexes(frame: pd.DataFrame, meta: dict, out: Path) -> None:
    """The apexes (Parquet, with ``meta``, and CSV), then ``SIMULATE_RECORD``: ``meta`` and
    the record (rows, bytes, sha256) of each apex file, which the report checks before it
    trusts the file (``tslip.runs.checked_file``)."""
    files = {name: store.write_table(frame, out / name, meta if name.endswith(".parquet")
                                     else None)
             for name in ("apexes.parquet", "apexes.csv")}
    store.write_json({**meta, "files": files}, out / SIMULATE_RECORD)


def run_simulate(sim: Simulation) -> dict:
    """Run the controller and write apexes (Parquet and CSV) and its figure."""
    if sim.controller is not None and sim.controller.name != "cpp_lqr":
        return run_embedded(sim)
    from .figures_gait import fig3_8

    model, tol, gait_cfg, X0 = sim.model, sim.tol, sim.gait, sim.x0
    strides, duration, out, raw = sim.strides, sim.duration, sim.out, sim.resolved
    gait = gait_cfg.design(model)
    hist, times, alive = simulate(gait, [X0], tol, strides=strides, duration=duration)
    h, t = hist[0], times[0]
    keep = np.isfinite(h[:, 0])
    h, t = h[keep], t[keep]
    u = gait.control(h)
    frame = pd.DataFrame({"stride": np.arange(len(h)), "t": t, "z": h[:, 0], "xd": h[:, 1],
                          "theta": h[:, 2], "thetadot": h[:, 3],
                          **{name: u[:, i] for i, name in enumerate(gait.inputs)},
                          "error": relative_error(h, gait.x_star)})
    meta = {**store.provenance(raw), "x_star": gait.x_star.tolist(), "K": gait.K.tolist(),
            "u_star": gait.u_star.tolist(), "completed": bool(alive[0])}
    write_apexes(frame, meta, out)
    fig3_8(frame, gait.x_star, out / "fig3_8")
    below = np.where(frame.error < 0.01)[0]
    return {"out": out, "strides": len(frame) - 1, "completed": bool(alive[0]),
            "x_star": gait.x_star, "final_error": float(frame.error.iloc[-1]),
            "first_within_1pct": int(below[0]) if below.size else None}


def apex_frame(loop, row: int = 0) -> pd.DataFrame:
    """One run of a closed loop as the apexes table: stride, t, state, target, the inputs
    applied at that apex (NaN at the last), error and decision_us."""
    h, t = loop.apexes[row], loop.times[row]
    keep = np.isfinite(h[:, 0])
    h, t, tg = h[keep], t[keep], loop.targets[keep]
    k = len(h)
    u = np.full((k, len(INPUTS)), np.nan)
    u[:k - 1] = loop.inputs[row, :k - 1]
    decision = np.full(k, np.nan)
    decision[:k - 1] = 1e6 * loop.decision_s[:k - 1]
    return pd.DataFrame({"stride": np.arange(k), "t": t, "z": h[:, 0], "xd": h[:, 1],
                         "theta": h[:, 2], "thetadot": h[:, 3], "z_target": tg[:, 0],
                         "xd_target": tg[:, 1],
                         **{name: u[:, i] for i, name in enumerate(INPUTS)},
                         "error": tracking_error(h, tg), "decision_us": decision})


def run_embedded(sim: Simulation) -> dict:
    """An embedded controller on the numerical plant: apexes.parquet/.csv, simulate.json and
    a figure of the run."""
    from .figures_control import run_figure

    cc, design, out = sim.controller, sim.design, sim.out
    controller = make(cc.name, design)
    controller.prepare(sim.targets)
    loop = run(controller, cc.plant(sim.model), sim.tol, [sim.x0], sim.targets,
               duration=sim.duration)
    frame = apex_frame(loop)
    completed = bool(loop.alive[0])
    meta = {**store.provenance(sim.resolved), "controller": cc.name,
            "inputs": list(INPUTS), "bounds_low": design.bounds.lo.tolist(),
            "bounds_high": design.bounds.hi.tolist(), "nominal": design.nominal.tolist(),
            "u_star": {f"{z:g},{xd:g}": u.tolist()
                       for (z, xd), u in controller.centers.items()},
            "completed": completed}
    write_apexes(frame, meta, out)
    figure = run_figure(frame, cc.name, out / "control_run")
    below = np.where(frame.error < 0.01)[0]
    timed = 1e6 * loop.decision_s[np.isfinite(loop.decision_s)]  # a failed stride's too
    return {"out": out, "strides": len(frame) - 1, "completed": completed,
            "controller": cc.name, "x_star": frame[["z_target", "xd_target"]].iloc[-1].to_numpy(),
            "final_error": float(frame.error.iloc[-1]),
            "first_within_1pct": int(below[0]) if below.size else None,
            "decision_us": float(np.median(timed)) if timed.size else None, "figure": figure}


def plan(cfg):
    """`tslip simulate` as a task (``tslip.tasks``)."""
    import json

    from .plan import Plan

    sim = simulation_from(cfg)
    out, raw = sim.out, sim.resolved
    refuse_foreign("out", out, own=SIMULATE_RECORD)

    def done():  # the same config, and the apex files it records intact
        path = out / SIMULATE_RECORD
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            return False
        return isinstance(meta, dict) and meta.get("config") == raw \
            and records_hold(out, meta.get("files"))

    def lines(res):
        xs = ", ".join(f"{x:.4f}" for x in res["x_star"])
        status = "completed" if res["completed"] else "FAILED"
        within = from_stride(res["first_within_1pct"], "within 1 %")
        if "controller" in res:
            return [f"{res['controller']}: {res['strides']} strides ({status}) toward (z, xd) "
                    f"= ({xs}); {within}, final error "
                    f"{100 * res['final_error']:.4f} %, median decision "
                    + (f"{res['decision_us']:.0f} us" if res["decision_us"] is not None
                       else "not timed") + f"; wrote {res['out']}"]
        return [f"{res['strides']} strides ({status}) to X* = ({xs}); {within}, final error "
                f"{100 * res['final_error']:.3f} %; wrote {res['out']}"]

    return Plan("simulate", out, lambda progress=None: run_simulate(sim), done, lines,
                resolved=raw)
