"""`tslip simulate`: one closed-loop run under the PD + LQR controller (thesis 3.4.2, Fig. 3.8)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import GaitConfig, gait_from, relative_error, simulate
from .model import Model, Tolerances
from .points import check_apex
from .settings import check_table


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


def simulation_from(cfg) -> Simulation:
    """Validate a composed ``simulate`` config; every problem is a ``ConfigError``."""
    from omegaconf import OmegaConf

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("simulate", raw)
    model = Model(**v["model"])
    gait_cfg = gait_from(raw["gait"])
    x0 = v["x0"]
    X0 = [x0["z"], x0["xd"], math.radians(x0["theta_deg"]), math.radians(x0["thetadot_deg"])]
    check_apex(model, *X0, math.radians(gait_cfg.alpha_deg), where="x0: ")
    return Simulation(model, Tolerances(**v["integrator"]), gait_cfg, X0, v["strides"],
                      v["duration"], Path(v["out"]), raw)


def run_simulate(sim: Simulation) -> dict:
    """Design the controller, run, and write apexes (Parquet and CSV) and Fig. 3.8."""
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
    store.write_table(frame, out / "apexes.parquet", meta)
    store.write_table(frame, out / "apexes.csv")
    store.write_json(meta, out / "simulate.json")
    fig3_8(frame, gait.x_star, out / "fig3_8")
    below = np.where(frame.error < 0.01)[0]
    return {"out": out, "strides": len(frame) - 1, "completed": bool(alive[0]),
            "x_star": gait.x_star, "final_error": float(frame.error.iloc[-1]),
            "first_within_1pct": int(below[0]) if below.size else None}


def plan(cfg):
    """`tslip simulate` as a task (``tslip.tasks``)."""
    import json

    from .tasks import Plan

    sim = simulation_from(cfg)
    out, raw = sim.out, sim.resolved

    def done():
        path = out / "simulate.json"
        try:
            return json.loads(path.read_text()).get("config") == raw
        except (OSError, ValueError):
            return False

    def lines(res):
        xs = ", ".join(f"{x:.4f}" for x in res["x_star"])
        return [f"{res['strides']} strides ({'completed' if res['completed'] else 'FAILED'}) "
                f"to X* = ({xs}); within 1 % from stride {res['first_within_1pct']}, final "
                f"error {100 * res['final_error']:.3f} %; wrote {res['out']}"]

    return Plan("simulate", out, lambda progress=None: run_simulate(sim), done, lines,
                resolved=raw)
