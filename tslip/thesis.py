"""What the thesis prints, as data: Table 6.2, its headline numbers, its figures' captions and
the claims its text makes (the first part of the report; no arithmetic on any store here).

The numbers live in package data files (``tslip/data/thesis_table6_2.csv``,
``tslip/data/thesis.json``); the captions below are the thesis' own, shortened.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

import pandas as pd


@cache
def _table() -> pd.DataFrame:
    with resources.files("tslip").joinpath("data/thesis_table6_2.csv").open() as fh:
        return pd.read_csv(fh, comment="#")


def table() -> pd.DataFrame:
    """Table 6.2 as the thesis prints it: block, quantity, method, mean, std, max."""
    return _table().copy()


@cache
def numbers() -> dict:
    """The thesis' headline numbers (NOTES §4)."""
    return json.loads(resources.files("tslip").joinpath("data/thesis.json").read_text())


def embedded_x_star() -> tuple[float, float, float, float]:
    """The embedded model's fixed point X* of Fig. 6.6 (z, xdot, theta, thetadot)."""
    fp = numbers()["embedded_fixed_point"]
    return (fp["z"], fp["xd"], 0.0, 0.0)


def cpp_x_star() -> tuple[float, float]:
    """The CPP fixed point of Fig. 3.2: (z, xdot)."""
    fp = numbers()["cpp_fixed_point"]
    return (fp["z"], fp["xd"])


#: The thesis' figures in its order: number -> its caption, shortened.
FIGURES = {
    "3.2": "The fixed point distribution of the CPP model when α_td = 109.8°; the red × is "
           "X* = [1.2, 3.7096, 0, 0].",
    "3.3": "Evaluation of ‖X_k − X_k+1‖ on z = 1.2 m.",
    "3.4": "Change of apex state in one step for θ = 0°, 5° and −5°.",
    "3.5": "Variation of the fixed point subspace by the leg angle at touchdown, α_td.",
    "3.6": "Maximum eigenvalues λ_max of the Jacobi matrix at the fixed points of Fig. 3.5.",
    "3.7": "Maximum eigenvalues λ_max of the Jacobi matrix at the fixed points under the "
           "controller.",
    "3.8": "z, ẋ, θ and θ̇ of a run from z = 1.2 m … X0 = (1.4 m, 2.91 m/s, 20°, 100°/s) "
           "towards X*; dashed red: the nominal values.",
    "3.9": "The stable domain of attraction under the gait-level LQR controller (green), "
           "with example apex paths dashed: a) θ = 0, θ̇ = 0; b) θ = 20°; c) θ̇ = 100°/s.",
    "5.1": "Embedding performance on the virtual leg length r_v(t) during stance: "
           "experimental (blue dashed) against the analytic solution (red dashed); the "
           "sinusoid has amplitude ṙ_v,td/ω0, frequency ω0 and offset r0v; Δr_max is the "
           "maximum compression.",
    "6.1": "Mean (hollow), maximum (filled) and standard deviation (bars) of the PEs of p_lo, "
           "ṗ_lo, p_a and z_a, θ̇ = 0, without and with the two gravity corrections.",
    "6.2": "PE of (a) p_lo and (b) ṗ_lo against α_td,rel: mean lines, σ shaded.",
    "6.3": "PE of (a) p_a and (b) z_a against α_td,rel: mean lines, σ shaded.",
    "6.4": "PE of (a) ṗ_lo and (b) p_a against the natural frequency ω0: mean lines, σ shaded.",
    "6.5": "The correction with the smallest mean PE of (a) ṗ_lo and (b) p_a over "
           "(ω0, α_td,rel).",
    "6.6": "PE of (a) the liftoff velocity and (b) the apex position against θ_v around "
           "X* = [1.2301, 4.1611, 0, 0], α_td,n ≈ 113°.",
    "6.7": "The fixed point subspace variation by the touchdown leg angle α.",
    "6.8": "Maximum eigenvalues λ_max of the Jacobi matrix at the fixed points of Fig. 6.7; "
           "all unstable, min |λ_max| ≈ 1.0553.",
}

#: What the thesis states, in words, where the report's headline table puts a number beside
#: it (chapter 3, section 6.2.2).
STATEMENTS = {
    "closed_loop_lambda": "all < 1",
    "convergence": "< 10 steps, < 1 % error",
    "basins": "shown as areas, no number printed",
}

#: Claims of the text that the report checks against the run (section 5.1, 6.2.1).
CLAIMS = {
    "compression": "Δr_max/r0v = 1 − ṙ_v,td/(r0v ω0) ≪ 1 (after eq. 5.4, as printed; NOTES §3 "
                   "reads Δr_max as the amplitude |ṙ_v,td|/ω0, so the ratio is "
                   "|ṙ_v,td|/(r0v ω0))",
    "below_4": "with gravity correction, the average predictive errors remain below 4 % "
               "(6.2.1, Table 6.2)",
    "omega0": "Saranlı's and Arslan's methods perform almost identically for velocity "
              "components with the varying natural frequency, but become distinct for "
              "position components (Fig. 6.4)",
}
