"""`tslip simulate`: one closed-loop run under the PD + LQR controller (thesis 3.4.2, Fig. 3.8)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import store
from .control import gait_from, relative_error, simulate
from .model import ConfigError
from .points import check_apex


def run_simulate(cfg) -> dict:
    """Validate, design the controller, run, and write apexes (Parquet and CSV) and Fig. 3.8."""
    from omegaconf import OmegaConf

    from .config import model_from, tolerances_from
    from .figures_gait import fig3_8

    model = model_from(cfg)
    tol = tolerances_from(cfg)
    raw = OmegaConf.to_container(cfg, resolve=True)
    gait_cfg = gait_from(raw["gait"])
    x0 = raw["x0"]
    try:
        X0 = [float(x0["z"]), float(x0["xd"]), math.radians(float(x0["theta_deg"])),
              math.radians(float(x0["thetadot_deg"]))]
    except (KeyError, TypeError, ValueError):
        raise ConfigError("x0 needs numbers z, xd, theta_deg, thetadot_deg") from None
    strides, duration = raw["strides"], raw["duration"]
    if (strides is None) == (duration is None):
        raise ConfigError("give exactly one of strides and duration (set the other to null)")
    if strides is not None and not (isinstance(strides, int) and 0 < strides <= 10_000):
        raise ConfigError(f"strides must be a whole number in [1, 10000], got {strides!r}")
    if duration is not None and not 0 < float(duration) <= 3600:
        raise ConfigError(f"duration must be in (0, 3600] s, got {duration!r}")
    check_apex(model, *X0, math.radians(gait_cfg.alpha_deg), where="x0: ")

    gait = gait_cfg.design(model)
    hist, times, alive = simulate(gait, [X0], tol, strides=strides,
                                  duration=None if duration is None else float(duration))
    h, t = hist[0], times[0]
    keep = np.isfinite(h[:, 0])
    h, t = h[keep], t[keep]
    u = gait.control(h)
    frame = pd.DataFrame({"stride": np.arange(len(h)), "t": t, "z": h[:, 0], "xd": h[:, 1],
                          "theta": h[:, 2], "thetadot": h[:, 3],
                          **{name: u[:, i] for i, name in enumerate(gait.inputs)},
                          "error": relative_error(h, gait.x_star)})
    out = Path(str(raw["out"]))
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
