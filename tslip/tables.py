"""Every command's settings table, declared as data, in a module that loads no kernel.

``tslip.tasks`` checks a command's composed config against its table here before it imports
the command's module, so a bad input is refused in the time the command line takes to start
(no numpy, pandas, scipy or numba is loaded): one line on stderr, exit code 2, nothing
written. The model, integrator and grid tables live beside their classes (``tslip.model``,
``tslip.grid``), which are light too. Cross rules (checks over several settings) sit with
their table, so each rule is in one place.
"""

from __future__ import annotations

import math

from .grid import AXES, GRID_SETTINGS
from .methods import METHODS, TOUCHDOWN_PITCH
from .model import MODEL_SETTINGS, MODELS, TOLERANCE_SETTINGS, at_mass
from .settings import (
    POSITIVE,
    Interval,
    Spec,
    axis,
    choice,
    flag,
    group,
    positive,
    real,
    register,
    speed_sequence,
    subset,
    text,
    vector,
    whole,
)

N_JOBS = whole(1, 512, help="worker processes (capped at the CPUs and the chunks)")
OUT = Spec("out", help="the output folder")

# --- tslip stride ----------------------------------------------------------------------------
#: One stride's apex state and touchdown angle (the single form's options and the columns of
#: a --points table), with the ranges the stride can be integrated in. kv, damping, kp and kd
#: are the model's (empty: its default).
POINT_SETTINGS = register("point", {
    "model": choice(*MODELS),
    "z": positive("m", high=100.0, help="apex height"),
    "xd": real(-50.0, 50.0, "m/s", help="apex forward speed"),
    "theta_deg": real(-89.0, 89.0, "deg", help="apex pitch"),
    "thetadot_deg": real(-3600.0, 3600.0, "deg/s", help="apex pitch rate"),
    "alpha_deg": real(0.0, 180.0, "deg", closed_low=False, closed_high=False,
                      help="touchdown leg angle"),
    **{k: Spec("real", MODEL_SETTINGS[k].interval, MODEL_SETTINGS[k].unit, optional=True,
               help=f"model.{k}; empty: the model's")
       for k in ("kv", "damping", "kp", "kd")},
}, config="stride", example={"model": "embedded", "z": 1.2301, "xd": 4.1611, "theta_deg": 0.0,
                             "thetadot_deg": 0.0, "alpha_deg": 113.0})
#: The settings a point may give only to the embedded model.
EMBEDDED_ONLY = ("kv",)
STRIDE_SETTINGS = register("stride", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "n_jobs": whole(1, 512, help="threads over the rows of a --points table (capped at the "
                                 "CPUs); the result is the same for any count"),
}, config="stride")

# --- tslip sweep -----------------------------------------------------------------------------
#: The validity rules of a reading (section 6.1, NOTES §3); ``conf/validity/`` holds the
#: presets ``thesis`` (the three rules of 6.1 only) and ``physical`` (also the pulling leg).
VALIDITY_SETTINGS = register("validity", {
    "name": text(help="the reading's name, shown in the report"),
    "min_apex_z": real(0.0, 100.0, "m", help="exclude a next apex below this height"),
    "max_compression": real(0.0, 1.0, closed_low=False, optional=True,
                            help="exclude a larger maximum compression; null: no such rule"),
    "compression": choice("virtual", "physical",
                          help="virtual: (r0v - min r_v) / r0v; physical: (r0 - min r) / r0"),
    "exclude_pull_at_touchdown": flag(help="exclude strides whose template leg pulls at "
                                           "touchdown (F_r < 0), which no real leg can do"),
}, config="sweep", node="validity")
NEUTRAL_SETTINGS = register("neutral", {
    "definition": choice("symmetric", "fixed", help="symmetric: theta_v,lo = -theta_v,td "
                                                    "(NOTES §3); fixed: fixed_deg"),
    "fixed_deg": real(0.0, 180.0, "deg", closed_low=False, closed_high=False),
}, config="sweep", node="neutral")
APPROXIMATION_SETTINGS = register("approximation", {
    "touchdown_pitch": choice(*TOUCHDOWN_PITCH, help="the pitch that places the toe"),
}, config="sweep", node="approximation")


def _grid_points(v: dict) -> str | None:
    points = math.prod(len(v["grid"][a]) for a in AXES)
    if points > v["max_points"]:
        return (f"the grid has {points:,} points, more than max_points = "
                f"{v['max_points']:,}; coarsen it or raise max_points")
    return None


#: Every setting of `tslip sweep`.
SWEEP_SETTINGS = register("sweep", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "grid": group(GRID_SETTINGS),
    "validity": group(VALIDITY_SETTINGS),
    "approximation": group(APPROXIMATION_SETTINGS),
    "neutral": group(NEUTRAL_SETTINGS),
    "n_jobs": N_JOBS,
    "chunk_size": whole(1, 10_000_000, help="points per Parquet file"),
    "max_points": whole(1, 10**10, help="refuse a larger grid"),
    "out": Spec("out", help="the run folder"),
    "backend": choice("loky", "dask"),
    "scheduler": text(help="with backend=dask: local or tcp://HOST:PORT"),
}, config="sweep", cross=(
    lambda v: None if v["model"]["name"] == "embedded" else
    "the sweep compares the approximations of the embedded model: use model=embedded",
    lambda v: None if v["backend"] != "dask" or v["scheduler"] == "local"
    or v["scheduler"].startswith("tcp://") else
    f"scheduler must be local or tcp://HOST:PORT, got {v['scheduler']!r}",
    _grid_points,
))

# --- the gait controller (fixed-points, simulate, basin) --------------------------------------
#: The PD + LQR gait controller's settings (``conf/gait``).
GAIT_SETTINGS = register("gait", {
    "pd": group({"kp": real(0.0, 1e7, "N m/rad"), "kd": real(0.0, 1e6, "N m s/rad")}),
    "fixed_point": group({
        "z": positive("m", high=100.0, help="X* = (z, xd*, 0, 0)"),
        "alpha_deg": real(90.0, 180.0, "deg", closed_low=False, closed_high=False),
        "damping": real(-1e5, 1e5, "N s/m")}),
    "lqr": group({"Q": vector(2, POSITIVE, help="state weights on (z, xd)"),
                  "R": real(0.0, 1e6, help="input weight; 0 is the exact deadbeat")}),
    "linearization": group({
        "step_x": real(0.0, 0.1, closed_low=False), "step_alpha": real(0.0, 0.1, closed_low=False),
        "step_d": real(0.0, 100.0, closed_low=False), "rtol": real(1e-14, 1e-3),
        "atol": real(0.0, 1e-3, closed_low=False)}),
}, config="simulate", node="gait")

# --- tslip fixed-points ----------------------------------------------------------------------
#: Most strides a fixed-point scan may take (z x xd x theta x alpha x k_v): about 10 min on
#: one core. The thesis' searches take 0.06 M (cpp) and 0.5 M (embedded).
MAX_SEARCH_STRIDES = 50_000_000


def _at_most(what: str, count: int, cap: int, unit: str, fix: str) -> str | None:
    return None if count <= cap else (f"{what} {count:,} {unit}, more than the {cap:,} "
                                       f"allowed: {fix}")


#: The search ranges (section 3.4.1).
SEARCH_SETTINGS = register("search", {
    "z": axis(Interval(0.0, 100.0, closed_low=False), "m", max_count=10_000),
    "xd": axis(Interval(0.0, 50.0, closed_low=False), "m/s", max_count=10_000),
    "theta_deg": axis(Interval(-89.0, 89.0), "deg", max_count=10_000),
    "alpha_deg": axis(Interval(90.0, 180.0, closed_low=False, closed_high=False), "deg",
                      max_count=10_000),
    "kv": axis(Interval(0.0, 1e5, closed_low=False), "kN/m", max_count=1_000),
}, config="fixed_points", node="search")
JACOBIAN_SETTINGS = register("jacobian", {
    "step": real(0.0, 0.1, closed_low=False, closed_high=False, help="central-difference step"),
    "rtol": real(1e-14, 1e-3),
    "atol": real(0.0, 1e-3, closed_low=False),
}, config="fixed_points", node="jacobian")
FIXED_POINTS_SETTINGS = register("fixed_points", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "search": group(SEARCH_SETTINGS),
    "gait": group(GAIT_SETTINGS),
    "threshold": positive(high=1.0, help="M of eq. 3.8: keep X when ||X - F(X)|| < M"),
    "jacobian": group(JACOBIAN_SETTINGS),
    "n_jobs": N_JOBS,
    "out": OUT,
}, config="fixed_points", cross=(
    lambda v: _at_most("the search scans", math.prod(len(a) for a in v["search"].values()),
                       MAX_SEARCH_STRIDES, "strides", "coarsen search"),))

# --- tslip basin -----------------------------------------------------------------------------
#: Most running time of a basin study, summed over its initial states (about 3e8 strides,
#: an hour on one core; Fig. 3.9's study is 0.9 M point-seconds).
MAX_BASIN_SECONDS = 100_000_000
#: Most xd values: a chunk of 10 z rows keeps every apex of its runs (up to 10,000 strides
#: each), 3.2 MB per xd value.
MAX_BASIN_SPEEDS = 500
CASE = vector(2, Interval(-3600.0, 3600.0), "deg, deg/s", optional=True,
              help="(theta_deg, thetadot_deg) of one panel; null drops it")
BASIN_SETTINGS = register("basin", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "gait": group(GAIT_SETTINGS),
    "z": axis(Interval(0.0, 100.0, closed_low=False), "m", max_count=10_000),
    "xd": axis(Interval(-20.0, 20.0), "m/s", max_count=MAX_BASIN_SPEEDS),
    "cases": group({"a": CASE, "b": CASE, "c": CASE}),
    "duration": real(0.0, 3600.0, "s", closed_low=False, help="running time per start"),
    "tolerance": real(0.0, 1.0, closed_low=False, closed_high=False),
    "examples": whole(0, 100, help="example apex paths per panel"),
    "n_jobs": N_JOBS,
    "out": OUT,
}, config="basin", cross=(
    lambda v: None if any(c is not None for c in v["cases"].values()) else "cases is empty",
    lambda v: None if all(abs(c[0]) < 89.0 for c in v["cases"].values() if c is not None)
    else "cases: theta_deg must lie in (-89, 89)",
    # Fig. 3.9 draws each panel as contours over the (xd, z) grid, which needs two values
    # of each (a single row or column crashed contourf after the runs were written)
    lambda v: next((f"{k} has {len(v[k])} value, and Fig. 3.9 needs at least 2 of each of "
                    "z and xd" for k in ("z", "xd") if len(v[k]) < 2), None),
    lambda v: _at_most("the basin runs", round(len(v["z"]) * len(v["xd"]) * v["duration"] * sum(
        c is not None for c in v["cases"].values())), MAX_BASIN_SECONDS,
        "point-seconds (points x duration)", "coarsen z or xd, or shorten duration"),
))

# --- the embedded model's controllers (simulate, control) ------------------------------------
EMBEDDED = ("lqr", "deadbeat_approx", "deadbeat_numerical", "mpc")
NAMES = ("cpp_lqr", *EMBEDDED)
SOLVERS = ("batched", "scipy")
#: Finite differences of the numerical map's Jacobian (``tslip.controllers.SolverOptions``).
DIFFERENCES = ("forward", "central")
def _ordered_pair(where: str):
    def rule(v: dict) -> str | None:
        lo, hi = v["bounds"][where]
        return None if lo < hi else f"controller.bounds.{where} must be [low, high] with " \
                                    f"low < high, got [{lo:g}, {hi:g}]"
    return rule


#: Settings of the embedded controllers (``conf/controller``), declared as data.
CONTROLLER_SETTINGS = register("controller", {
    "name": choice(*NAMES, optional=True,
                   help="cpp_lqr (chapter 3, model=cpp) or an embedded controller"),
    "pd": group({"kp": real(0.0, 1e7, "N m/rad"), "kd": real(0.0, 1e6, "N m s/rad")},
                help="the plant's stance PD pitch law (eq. 3.2)"),
    "fixed_point": group({"z": positive("m", high=100.0), "xd": real(0.0, 50.0, "m/s",
                                                                    closed_low=False)},
                         help="X* = (z, xd, 0, 0): LQR design point, alpha_n, default target"),
    "bounds": group({
        "alpha_rel": vector(2, Interval(-1.5, 1.5), "rad", help="alpha - alpha_n(X*)"),
        "kv": vector(2, Interval(1.0, 1e7), "N/m", help="k_v,c"),
        "kv_d": vector(2, Interval(1.0, 1e7), "N/m", help="k_v,d"),
    }),
    "approx": group({"method": choice(*METHODS, help="the gravity correction"),
                     "touchdown_pitch": choice(*TOUCHDOWN_PITCH)}),
    "feedback": flag(help="bias correction from the one-stride prediction errors"),
    "feedback_gain": real(0.0, 1.0, closed_low=False, help="gain of the integrated bias"),
    "horizon": whole(1, 30, help="mpc: strides ahead"),
    "weights": group({"least_norm": real(0.0, 1.0, closed_low=False,
                                         help="mu of the ridge on the scaled inputs")}),
    "solver": group({
        "kind": choice(*SOLVERS),
        "max_iter": whole(1, 1000),
        "xtol": real(1e-16, 1e-2, help="stop when no scaled input moves more"),
        "fd_step": real(1e-10, 1e-2, help="central-difference step, scaled inputs, approx map"),
        "fd_step_numerical": real(1e-10, 1e-2, help="the difference step on the numerical map"),
        "differences_numerical": choice(*DIFFERENCES,
                                        help="the numerical map's Jacobian differences"),
    }),
    "lqr": group({"step_x": real(0.0, 0.1, closed_low=False),
                  "step_u": real(0.0, 0.1, closed_low=False, help="scaled inputs")}),
    "reach_tol": real(1e-14, 1.0, help="largest relative steady miss of a reachable target"),
}, config="simulate", node="controller", cross=(
    _ordered_pair("alpha_rel"), _ordered_pair("kv"), _ordered_pair("kv_d")))


# --- tslip simulate --------------------------------------------------------------------------
#: The most strides a duration= run of an embedded controller takes.
MAX_STRIDES = 10_000

SIMULATE_SETTINGS = register("simulate", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "gait": group(GAIT_SETTINGS),
    "controller": group(CONTROLLER_SETTINGS),
    "x0": group({"z": POINT_SETTINGS["z"], "xd": POINT_SETTINGS["xd"],
                 "theta_deg": POINT_SETTINGS["theta_deg"],
                 "thetadot_deg": POINT_SETTINGS["thetadot_deg"]}),
    "target": group({
        "z": positive("m", high=100.0, optional=True, help="null: controller.fixed_point.z"),
        "xd": real(0.0, 50.0, "m/s", closed_low=False, optional=True,
                   help="null: controller.fixed_point.xd"),
        "xd_sequence": text(optional=True, help='speeds "3 4 5 4" (m/s): xd* steps '
                                                'through them, hold strides each'),
        "hold": whole(1, 10_000, help="strides per entry of xd_sequence"),
    }),
    "best_effort": flag(help="run toward a target no steady gait within the bounds reaches"),
    "strides": whole(1, MAX_STRIDES, optional=True, help="run this many strides, or"),
    "duration": real(0.0, 3600.0, "s", closed_low=False, optional=True,
                     help="this many seconds"),
    "out": OUT,
}, config="simulate", cross=(
    lambda v: None if (v["strides"] is None) != (v["duration"] is None) else
    "give exactly one of strides and duration (set the other to null)",
    lambda v: None if v["target"]["xd_sequence"] is None or v["target"]["xd"] is None else
    "give target.xd or target.xd_sequence, not both",
))

# --- tslip control ---------------------------------------------------------------------------
#: The controllers the study can compare; ``deadbeat_approx_open`` is deadbeat_approx with
#: ``feedback=false``.
STUDY_CONTROLLERS = ("lqr", "deadbeat_approx", "deadbeat_approx_open", "deadbeat_numerical",
                     "mpc")
#: The controllers whose timing part also runs with scipy's solver (``solver.kind=scipy``).
SCIPY_TIMED = ("deadbeat_approx", "mpc")

#: The ranges of the random apex starts (convergence; the mismatch and timing runs draw
#: theirs from the same ranges), each [low, high] within the interval of the apex state
#: tslip simulate starts from (x0): z > 0, |xd| <= 50 m/s, |theta| <= 89 deg, |thetadot| <=
#: 3600 deg/s. A start below the touchdown height (that needs the controller's design) is
#: a run that fails at its first stride, counted as fallen.
START_RANGES = {k: vector(2, POINT_SETTINGS[k].interval, POINT_SETTINGS[k].unit,
                          help="[low, high]")
                for k in ("z", "xd", "theta_deg", "thetadot_deg")}
#: Most plant strides of a control study, over its enabled controllers: about 40 min on one
#: core at the full study's ~50 us a stride (a plant stride and its share of a decision).
#: The full study (conf/control.yaml, which conf/preset/full.yaml's control stage keeps) is
#: 1,645,815 strides (5 controllers x (20,000 convergence + 300,000 basin + 23 speed +
#: 9,000 mismatch + 100 timing) + 200 timing with scipy), 30x below the cap.
MAX_CONTROL_STRIDES = 50_000_000
#: Most points of the study's approximation grid (z x xd x alpha_rel x kv x kv_d), which is
#: computed in one batch (a neutral-angle search and a stride per point, a few hundred bytes
#: of table each); the study's is 162.
MAX_APPROXIMATION_POINTS = 100_000


def _control_strides(v: dict) -> int:
    """The plant strides of a control study (``tslip.control_study.Study.chunks``)."""
    cv, mm, tm = v["convergence"], v["mismatch"], v["timing"]
    speed = len(speed_sequence("speed.xd_sequence", v["speed"]["xd_sequence"])) \
        * v["speed"]["hold"] - 1
    each = (cv["starts"] * cv["strides"]
            + len(v["basin"]["z"]) * len(v["basin"]["xd"]) * v["basin"]["strides"]
            + speed + (len(mm["mass"]) + 1) * mm["starts"] * mm["strides"])
    return sum(each + tm["starts"] * tm["strides"] * (2 if name in SCIPY_TIMED
                                                     else 1)
               for name, on in v["controllers"].items() if on)


CONTROL_SETTINGS = register("control", {
    "model": group(MODEL_SETTINGS),
    "integrator": group(TOLERANCE_SETTINGS),
    "controller": group(CONTROLLER_SETTINGS),
    "controllers": group({name: flag() for name in STUDY_CONTROLLERS},
                         help="which controllers to compare"),
    "tolerance": real(0.0, 1.0, closed_low=False, closed_high=False,
                      help="converged / stable: ||X - X*|| / ||X*|| below this"),
    "convergence": group({"starts": whole(1, 1_000_000), "strides": whole(1, 10_000),
                          "seed": whole(0, 2**32 - 1), **START_RANGES}),
    "basin": group({"z": axis(Interval(0.0, 100.0, closed_low=False), "m", max_count=10_000),
                    "xd": axis(Interval(0.0, 50.0, closed_low=False), "m/s",
                               max_count=10_000),
                    "strides": whole(1, 10_000)}),
    "speed": group({"z": positive("m", high=100.0), "xd_sequence": text(help='"3 4 5 4"'),
                    "hold": whole(1, 10_000)}),
    "mismatch": group({"mass": vector(2, Interval(0.1, 10.0), help="plant mass factors"),
                       "starts": whole(1, 1_000_000), "strides": whole(1, 10_000),
                       "seed": whole(0, 2**32 - 1),
                       "push": group({"z": real(0.0, 1.0, "m"), "xd": real(0.0, 10.0, "m/s"),
                                      "theta_deg": real(0.0, 45.0, "deg"),
                                      "thetadot_deg": real(0.0, 1000.0, "deg/s")})}),
    "timing": group({"starts": whole(1, 10_000), "strides": whole(1, 10_000)}),
    "approximation": group({
        "z": axis(Interval(0.0, 100.0, closed_low=False), "m", max_count=1000),
        "xd": axis(Interval(0.0, 50.0, closed_low=False), "m/s", max_count=1000),
        "alpha_rel": axis(Interval(-1.5, 1.5), "rad", max_count=1000),
        "kv": axis(Interval(1.0, 1e7), "N/m", max_count=1000),
        "kv_d": axis(Interval(1.0, 1e7), "N/m", max_count=1000)}),
    "n_jobs": whole(1, 512),
    "out": Spec("out"),
}, config="control", cross=(
    lambda v: None if any(v["controllers"].values()) else "controllers: choose at least one",
    lambda v: None if v["controller"]["name"] is None else
    "tslip control compares the `controllers` flags; controller.name is for tslip simulate",
    *(lambda v, k=k: None if v["convergence"][k][0] <= v["convergence"][k][1] else
      f"convergence.{k} must be [low, high] with low <= high"
      for k in ("z", "xd", "theta_deg", "thetadot_deg")),
    lambda v: _at_most("the study runs", _control_strides(v), MAX_CONTROL_STRIDES,
                       "plant strides (over the enabled controllers)",
                       "fewer starts, strides or basin points, or fewer controllers"),
    lambda v: _at_most("the approximation grid has", math.prod(map(len, v["approximation"]
                                                                   .values())),
                       MAX_APPROXIMATION_POINTS, "points", "coarsen approximation"),
))

# --- tslip report ----------------------------------------------------------------------------
_RUN = Spec("text", optional=True, help="a run folder; null: the sibling folder of that name")


def _sweep_run(v: dict) -> str | None:
    """The run folder holds a sweep's manifest, complete unless ``partial``."""
    from .runs import RunFolder

    folder = RunFolder(v["run"], "sweep")
    manifest = folder.require()
    if not manifest.get("complete") and not v["partial"]:
        return folder.incomplete_message(manifest)
    return None


#: The studies the report reads beside the sweep (``runs.<name>``); ``tslip.report.SECTIONS``
#: names which section reads which (a test checks the two agree).
REPORT_RUNS = ("fixed_points_cpp", "fixed_points_embedded", "simulate", "basin", "mass_sweep",
               "control")
#: The report's figures, in the thesis' order (``tslip.report_figures.FIGURES`` draws them; a
#: test checks the two agree).
REPORT_FIGURES = ("3.2", "3.3", "3.4", "3.5", "3.6", "3.7", "3.8", "3.9", "5.1", "6.1", "6.2",
                  "6.3", "6.4", "6.5", "6.6", "6.7", "6.8")
REPORT_SETTINGS = register("report", {
    "run": Spec("dir", help="the sweep's out="),
    "out": Spec("out", optional=True, help="default: <run>/report"),
    "fig6_6_run": _RUN,
    "runs": group({k: _RUN for k in REPORT_RUNS}),
    # not "validity": that name is the sweep's config group, which Hydra would look up
    "reading": choice("thesis", "physical", help="the validity reading of Table 6.2's first "
                      "table"),
    "thresholds": axis(Interval(0.0, 1.0, closed_low=False), max_count=10,
                       help="thresholds M of eq. 3.8 to filter the embedded fixed points by"),
    "partial": flag(help="report what an incomplete store holds, with a banner"),
    "figures": subset(*REPORT_FIGURES, optional=True,
                      help="the figures to draw, by number, e.g. [6.3,6.4] (null: every one; "
                           "[]: none, the tables and text only)"),
    "n_jobs": whole(0, 64, help="processes drawing the figures while the sections are "
                                "computed (0: this process draws them)"),
}, config="report", cross=(_sweep_run,))

# --- tslip mass-sweep ------------------------------------------------------------------------
def _masses_physical(v: dict) -> str | None:
    """Every mass's model (``model.at_mass``: J scaled with m) within the model's ranges, so
    that no mass fails once the others are computed."""
    for mass in v["masses"]:
        model = at_mass(v["model"], mass)
        for key in ("m", "J"):
            allowed = MODEL_SETTINGS[key].interval
            if not allowed.contains(model[key]):
                return (f"masses: at {mass:g} kg, model.{key} = {model[key]:g} (J scales with "
                        f"m) is outside its allowed range {allowed.describe()}")
    return None


#: The sweep's own settings but its backend, and the masses (``tslip.mass_sweep``).
MASS_SWEEP_SETTINGS = register("mass_sweep", {
    **{k: SWEEP_SETTINGS[k] for k in ("model", "integrator", "grid", "validity",
                                      "approximation", "neutral", "n_jobs", "chunk_size",
                                      "max_points", "out")},
    "masses": axis(MODEL_SETTINGS["m"].interval, "kg", max_count=100,
                   help="body masses; J scales with m"),
}, config="mass_sweep", cross=(
    lambda v: None if v["model"]["name"] == "embedded" else
    "the mass sweep runs the embedded model: use model=embedded",
    _masses_physical,
))
