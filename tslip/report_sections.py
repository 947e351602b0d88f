"""The sections of `tslip report`: each a function of the report's ``Context`` returning
blocks (``tslip.render``). Every number is computed here from the stores and the runs'
configs; the thesis' numbers come from ``tslip.thesis``; the figures are drawn by
``tslip.figures`` and ``tslip.figures_gait``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import thesis
from .methods import LABELS as METHOD_LABEL
from .methods import METHODS
from .prediction import LABELS as QUANTITY
from .prediction import QUANTITIES, SWEEP_STATUS
from .render import (
    Figure,
    Skipped,
    Table,
    Text,
    article,
    copy_figure,
    count,
    from_stride,
    num,
    percent,
    signed,
)
from .runs import SIMULATE_RECORD, checked_file, run_problem
from .settings import Interval, axis_values
from .stats import BLOCKS, count_table, z_bands

#: The embedded search's k_v the thesis uses for its fixed points (N/m).
KV_THESIS = thesis.numbers()["embedded_fixed_point"]["kv"]
#: The threshold M the headline embedded numbers use (the fixed-point search's default).
M_HEADLINE = 1e-4


# ---------------------------------------------------------------- shared data of the runs

def _complete(path: Path, kind: str) -> bool:
    from .runs import is_complete

    return is_complete(path, kind)


#: Each sibling run the report reads: its kind (each command's ``KIND``), what the report
#: calls it, and the command that makes it (its out= added), for the settings' checks and
#: every message that names the run.
SIBLINGS = {
    "fixed_points_cpp": ("fixed-points", "fixed-point run", "tslip fixed-points"),
    "fixed_points_embedded": ("fixed-points", "embedded fixed-point run",
                              "tslip fixed-points model=embedded search=embedded"),
    "simulate": ("simulate", "simulate run", "tslip simulate"),
    "basin": ("basin", "basin run", "tslip basin"),
    "mass_sweep": ("mass-sweep", "mass sweep", "tslip mass-sweep"),
    "control": ("control", "control study", "tslip control"),
    "fig6_6_run": ("sweep", "fig6_6 sweep", "tslip sweep grid=fig6_6"),
}


def make_command(name: str, path: Path, extra: str = "") -> str:
    """The command that makes sibling run ``name`` at ``path`` (``extra``: more settings)."""
    return " ".join(w for w in (SIBLINGS[name][2], extra, f"out={path}") if w)


def missing_run(name: str, path: Path, extra: str = "") -> str:
    """Why a section skips sibling run ``name`` at ``path``: there is none, or what is wrong
    with the one there (incomplete, a damaged manifest, another kind of run)."""
    kind, what, _ = SIBLINGS[name]
    problem = run_problem(path, kind)
    if problem in (None, "missing"):
        return f"no {what} at {path}; produce it with `{make_command(name, path, extra)}`"
    return f"the {what} at {path} is {problem}; rerun `{make_command(name, path, extra)}`"


def fixed_points(ctx, name: str) -> pd.DataFrame | None:
    """The fixed points of run ``name`` (None when it is missing or incomplete)."""
    def load():  # ``tslip.fixed_points.load``, without importing the search (scipy.linalg)
        from .runs import RunFolder

        path, kind = ctx.runs[name], SIBLINGS[name][0]
        return RunFolder(path, kind).read() if _complete(path, kind) else None

    return ctx.once(f"fp:{name}", load)


def RunFolder_manifest(path: Path) -> dict:  # noqa: N802 - reads like the class it wraps
    """The manifest of any run folder ({} when there is none)."""
    from .runs import RunFolder

    return RunFolder(path, "run").manifest() or {}


def run_config(ctx, name: str) -> dict:
    return RunFolder_manifest(ctx.runs[name]).get("config") or {}


#: The columns of ``tslip simulate``'s apexes.parquet the report reads (both controllers').
APEX_COLUMNS = ("stride", "z", "xd", "theta", "thetadot", "error")


def sibling_file(ctx, name: str, relative: str, columns=(), text=(), rows: bool = True,
                 check=None):
    """The file ``relative`` of sibling run ``name`` (``ctx.runs[name]``), read and checked by
    ``tslip.runs.checked_file`` (its arguments), whose messages name the command that makes
    the run again; read once per report for each set of arguments (a section and a figure
    may both need it)."""
    folder = ctx.runs[name]
    key = (f"sibling_file:{name}:{relative}:{columns}:{text}:{rows}:"
           f"{getattr(check, '__name__', check)}")
    return ctx.once(key, lambda: checked_file(folder, relative, make_command(name, folder),
                                              columns, text, rows, check))


def _sweep_model(ctx, kv: float):
    from .model import Model, Tolerances

    cfg = ctx.manifest.get("config") or {}
    model = Model(**{**cfg.get("model", {"name": "embedded"}), "kv": kv})
    tol = Tolerances(**{k: float(v) for k, v in (cfg.get("integrator") or {}).items()})
    return model, tol


def stance_at_x_star(ctx) -> dict | None:
    """One integrated stance at the thesis' embedded X* with its symmetric alpha_n, against
    the analytic curves (Fig. 5.1, the alpha_n and Delta r_max claims)."""
    def make():
        from .approximation import virtual_trajectory
        from .neutral import neutral_angles
        from .stride import controls_for, stance_samples

        if not (ctx.manifest.get("config") or {}).get("model"):
            return None  # a store without its model config: nothing to integrate
        x_star = thesis.embedded_x_star()
        model, tol = _sweep_model(ctx, KV_THESIS)
        alpha_n = float(neutral_angles([x_star], controls_for(model, 0.0), model.physical(),
                                       tol)[0])
        if not math.isfinite(alpha_n):
            return None
        status, t, Y, f = stance_samples(model, x_star, alpha_n, n=240, tol=tol)
        curves = virtual_trajectory(x_star, alpha_n, model.kv, model.physical(), t)
        if t is None or curves is None:
            return None
        return {"x_star": x_star, "alpha_n": alpha_n, "t": t, "Y": Y, "f": f,
                "curves": curves, "model": model, "tol": tol, "status": status}

    return ctx.once("stance", make)


# ---------------------------------------------------------------- preamble and headline

def preamble(ctx) -> list:
    m, s = ctx.manifest, ctx.stats
    total = s.rows
    blocks = []
    entries = m.get("chunks", [])
    planned = m.get("points") or sum(e.get("rows") or 0 for e in entries)
    whole = bool(m.get("complete")) and not s.skipped
    # also in summary.json (and table6_2.md), so that no output of a partial report reads as
    # a whole one
    ctx.summary["store"] = {"complete": whole, "chunks": len(entries),
                            "chunks_read": len(entries) - len(s.skipped),
                            "points_read": total, "points": planned,
                            "skipped": [{"file": f, "why": why} for f, why in s.skipped]}
    if not whole:
        names = ", ".join(f"`{f}` ({why})" for f, why in s.skipped[:8])
        more = f" and {len(s.skipped) - 8} more" if len(s.skipped) > 8 else ""
        ctx.summary["store"]["banner"] = (
            f"**PARTIAL REPORT: {ctx.summary['store']['chunks_read']} of {len(entries)} chunks "
            f"verified and read, {total:,} "
            f"of {planned:,} points recorded; every number below covers only those.** "
            + (f"Not read: {names}{more}." if s.skipped else ""))
        blocks.append(Text(ctx.summary["store"]["banner"]))
    t = thesis.numbers()
    valid = s.by_reading[s.main]["valid"]
    made = ctx.summary.get("provenance", {})  # what renders this report
    blocks.append(Text(
        f"Run `{ctx.run}`: {m.get('points', total):,} points, config hash "
        f"`{m.get('config_hash')}`, tslip {m.get('tslip_version')}, git "
        f"`{m.get('git_revision')}`. Valid under the `{s.main}` reading: **{valid:,} of "
        f"{total:,} ({percent(valid, total)})**; the thesis: {t['valid_simulations']:,} of "
        f"{t['total_simulations']:,} ({percent(t['valid_simulations'], t['total_simulations'])})"
        ". Every number in this report is computed from the stores named in it and their "
        "configs; the thesis' numbers are its printed ones (`tslip/data/`). Rendered by tslip "
        f"{made.get('tslip_version')} at git `{made.get('git_revision')}` (its config: "
        "`summary.json` → `provenance`)."))
    ctx.summary.update({"run": str(ctx.run), "config_hash": m.get("config_hash"),
                        "counts": s.counts, "points": total, "table_reading": s.main,
                        "touchdown_pitch": s.touchdown_pitch})
    return blocks


def _cpp_x_star(ctx) -> dict:
    fp = fixed_points(ctx, "fixed_points_cpp")
    z, xd = thesis.cpp_x_star()
    alpha = thesis.numbers()["cpp_fixed_point"]["alpha_deg"]
    if fp is None:
        return {}
    star = fp[np.isclose(fp.alpha_deg, alpha) & np.isclose(fp.z, z)]
    return {"xd": float(star.xd.iloc[0]) if len(star) else math.nan, "thesis_xd": xd,
            "z": z, "alpha_deg": alpha, "points": len(fp),
            "max_closed": float(fp.lambda_max_closed.max())}


def _simulate_config(meta: dict) -> str | None:
    """What is wrong with the parts of simulate.json the headline reads (None: nothing)."""
    cfg = meta.get("config")
    if cfg is not None and not isinstance(cfg, dict):
        return "config is not an object"
    x0 = (cfg or {}).get("x0")
    if x0 is not None and not isinstance(x0, dict):
        return "config.x0 is not an object"
    return None


def _simulate(ctx) -> dict:
    path = ctx.runs["simulate"]
    if not (path / SIMULATE_RECORD).is_file():
        return {}  # no simulate run
    try:  # (missing where simulate.json records it: damage, from sibling_file)
        frame = sibling_file(ctx, "simulate", "apexes.parquet", APEX_COLUMNS)
    except FileNotFoundError:
        return {}
    below = np.flatnonzero(frame.error.to_numpy() < 0.01)
    meta = sibling_file(ctx, "simulate", SIMULATE_RECORD, check=_simulate_config)
    x0 = (meta.get("config") or {}).get("x0") or {}
    return {"first_within_1pct": int(below[0]) if below.size else None,
            "final_error": float(frame.error.iloc[-1]), "strides": len(frame) - 1, "x0": x0}


def _basin(ctx) -> dict:
    from .runs import RunFolder

    path = ctx.runs["basin"]
    if not _complete(path, "basin"):
        return {}
    frame = RunFolder(path, "basin").read(["case", "stable"])
    cfg = run_config(ctx, "basin")
    return {"stable_fraction": {c: float(g.stable.mean()) for c, g in frame.groupby("case")},
            "points": {c: len(g) for c, g in frame.groupby("case")},
            "duration": cfg.get("duration"), "tolerance": cfg.get("tolerance"),
            "cases": cfg.get("cases", {})}


def _run_mass(ctx) -> float:
    """The body mass of the sweep's model config (kg)."""
    from .model import Model

    return float(((ctx.manifest.get("config") or {}).get("model") or {}).get("m", Model.m))


def headline(ctx) -> list:
    s, t = ctx.stats, thesis.numbers()
    main = s.table6_2(s.main)
    pdot = main[(main.block == "thetadot_zero") & (main.quantity == "pdot_lo")]
    tt = thesis.table()
    tpdot = tt[(tt.block == "thetadot_zero") & (tt.quantity == "pdot_lo")].set_index("method")
    cpp, sim, basin = _cpp_x_star(ctx), _simulate(ctx), _basin(ctx)
    stance = stance_at_x_star(ctx)
    emb = embedded_minima(ctx)
    rows = [["valid strides (Table 6.2's reading: " + s.main + ")",
             f"{s.by_reading[s.main]['valid']:,} of {s.rows:,} "
             f"({percent(s.by_reading[s.main]['valid'], s.rows)})",
             f"{t['valid_simulations']:,} of {t['total_simulations']:,} "
             f"({percent(t['valid_simulations'], t['total_simulations'])})",
             f"the run's m = {_run_mass(ctx):g} kg: see the readings, the valid set and the "
             "mass sweep for what it would take"]]
    for _, r in pdot.iterrows():
        tm = tpdot["mean"].get(r.method, math.nan)
        rows.append([f"mean PE of ṗ_lo, θ̇ = 0, {METHOD_LABEL[r.method]}", f"{r['mean']:.2f} %",
                     f"{num(tm)} %", f"difference {signed(r['mean'] - tm)} points"])
    if cpp:
        rows.append([f"CPP X*: ẋ at z = {cpp['z']:g} m, α = {cpp['alpha_deg']:g}°",
                     f"{cpp['xd']:.5f} m/s", f"{cpp['thesis_xd']:g} m/s",
                     f"difference {signed(cpp['xd'] - cpp['thesis_xd'], '.5f')} m/s"])
        rows.append(["closed-loop λ_max under PD + LQR, over the CPP fixed points",
                     f"max {cpp['max_closed']:.4f} ({cpp['points']} points)",
                     thesis.STATEMENTS["closed_loop_lambda"],
                     "stable" if cpp["max_closed"] < 1 else "NOT all stable"])
    if stance:
        fp = t["embedded_fixed_point"]
        rows.append([f"embedded X* = ({fp['z']:g}, {fp['xd']:g}, 0, 0): symmetric α_n",
                     f"{math.degrees(stance['alpha_n']):.4f}°", f"≈ {fp['alpha_n_deg']:g}°",
                     "NOTES §3 reading"])
    if sim:
        x0 = sim["x0"]
        rows.append([f"closed loop from X0 = ({x0.get('z')}, {x0.get('xd')}, "
                     f"{x0.get('theta_deg')}°, {x0.get('thetadot_deg')}°/s)",
                     from_stride(sim["first_within_1pct"], "within 1 % of X*"),
                     thesis.STATEMENTS["convergence"],
                     f"final error {100 * sim['final_error']:.3f} %"])
    if basin:
        fr = ", ".join(f"{c}: {100 * v:.1f} %" for c, v in basin["stable_fraction"].items())
        rows.append(["basins of attraction (Fig. 3.9), stable share of the grid", fr,
                     thesis.STATEMENTS["basins"],
                     f"stable: within {100 * basin['tolerance']:g} % of X* after "
                     f"{basin['duration']:g} s"])
    if emb is not None and len(emb.table):
        h = emb.at(M_HEADLINE, KV_THESIS)
        if h is not None:
            rows.append([f"embedded min λ_max, (z, ẋ) block, k_v = {KV_THESIS / 1000:g} kN/m, "
                         f"M = {M_HEADLINE:g}", f"{h['min_zx']:.4f}",
                         f"≈ {t['embedded_min_lambda_max']}", "see what moves it"])
            rows.append(["embedded min λ_max, full Jacobian, same set", f"{h['min_full']:.4f}",
                         f"≈ {t['embedded_min_lambda_max']}", "adds the free pitch's unit "
                         "eigenvalues"])
        best = emb.best(M_HEADLINE)
        if best is not None:
            rows.append([f"embedded min λ_max, (z, ẋ) block, any k_v, M = {M_HEADLINE:g}",
                         f"{best['min_zx']:.4f} at k_v = {best['kv'] / 1000:g} kN/m",
                         f"≈ {t['embedded_min_lambda_max']}", ""])
    ctx.summary["headline"] = {
        "cpp": cpp, "simulate": sim, "basin": basin,
        "alpha_n_deg": math.degrees(stance["alpha_n"]) if stance else None}
    return [Text("The chapter-3 and chapter-6 headline numbers beside the thesis' printed "
                 "ones; each row's source is named in its section below."),
            Table(["quantity", "this run", "thesis", "note"], rows, "llll")]


# ---------------------------------------------------------------- validity readings

def _rules(v) -> str:
    parts = ["numerical ż_lo ≥ 0", f"next apex z_a ≥ {v.min_apex_z:g} m"]
    if v.max_compression is not None:
        leg = ("virtual leg (r0v − min r_v)/r0v" if v.compression == "virtual"
               else "physical leg (r0 − min r)/r0")
        parts.append(f"{leg} ≤ {100 * v.max_compression:g} %")
    else:
        parts.append("no compression rule")
    if v.exclude_pull_at_touchdown:
        parts.append("no pulling leg at touchdown")
    return "; ".join(parts)


def readings(ctx) -> list:
    s, t = ctx.stats, thesis.numbers()
    rows = [[f"`{name}`", _rules(v), f"{s.by_reading[name]['valid']:,}",
             percent(s.by_reading[name]["valid"], s.rows)]
            for name, v in s.readings.items()]
    rows.append(["thesis, as printed", "the three rules of section 6.1",
                 f"{t['valid_simulations']:,}",
                 percent(t["valid_simulations"], t["total_simulations"])])
    status_rows = [[st] + [count(s.by_reading[r][st]) for r in s.readings]
                   for st in SWEEP_STATUS if any(s.by_reading[r][st] for r in s.readings)]
    own = (ctx.manifest.get("config") or {}).get("validity", {}).get("name")
    agree = own in s.by_reading and all(
        s.by_reading[own].get(k, 0) == v for k, v in s.counts.items())
    ctx.summary["valid_by_reading"] = s.valid_by_reading
    ctx.summary["counts_by_reading"] = s.by_reading
    return [
        Text("Every reading's status is recomputed from the store's status columns "
             "(`num_outcome`, `num_apex_z`, `num_compression_v`, `num_compression`, "
             "`num_pull_at_touchdown`, `alpha_n`, `approx_status`); points with no neutral "
             "angle or no stride keep their own status under every reading. `thesis` is the "
             "three rules of section 6.1 and nothing else (the default of Table 6.2); "
             "`physical` adds what a real spring leg imposes (it cannot pull at touchdown); "
             "`no_compression` drops the compression rule: the ceiling any reading of the "
             f"rules can reach with the run's m = {_run_mass(ctx):g} kg; `physical_leg` "
             "measures the compression of the "
             "physical leg (hip to toe, against r0) instead of the virtual one."),
        Table(["reading", "rules", "valid", "% of the grid"], rows, "llrr"),
        Text(f"The store's own `status` column was written under `{own}`; its counts "
             + ("equal" if agree else "DIFFER from") + " the recomputed ones. Status counts "
             "under each reading (the first rule that excludes a point names it):"),
        Table(["status", *s.readings], status_rows),
    ]


# ---------------------------------------------------------------- where the valid set lies

def _vertical_bound(kv: float, m: float, g: float, r0: float, d_hip: float,
                    rule: float) -> float:
    """The highest apex whose vertical landing keeps the virtual compression within ``rule``:
    the radial speed at touchdown is at most the fall speed sqrt(2 g (z_a - z_td)), and
    compression = |rdot_v,td| / (omega0 r0v) (eq. 5.3), with z_td, r0v <= r0 + d_hip."""
    w0 = math.sqrt(kv / m)  # eq. 4.4, as tslip.geometry.natural_frequency (kernel-free here)
    top = r0 + d_hip
    return top + (rule * w0 * top) ** 2 / (2.0 * g)


def where(ctx) -> list:
    s = ctx.stats
    names = list(s.readings)
    cfg = ctx.manifest.get("config") or {}
    model = cfg.get("model") or {}
    m, g = model.get("m", 80.0), model.get("g", 9.8)
    r0, d_hip = model.get("r0", 1.0), model.get("d_hip", 0.1)
    rule = s.readings[s.main].max_compression or 0.25

    def table(axis, label, fmt, bands=None, extra=None):
        frames = {r: count_table(s, r, axis, bands) for r in names}
        pts = frames[names[0]]["points"]
        rows = []
        for key in pts.index:
            if bands is not None:
                lo, hi = bands[int(key)], bands[int(key) + 1]
                last = int(key) + 2 == len(bands)  # the last band is closed: [lo, hi]
                head = f"[{lo:g}, {round(hi):g}{']' if last else ')'}"
            else:
                head = format(key * fmt[1], fmt[0])
            row = [head, count(pts[key])]
            for r in names:
                v = frames[r]["valid"][key]
                row.append(f"{v:,} ({percent(v, pts[key], '.0f')})")
            if extra:
                row += extra(key)
            rows.append(row)
        return rows

    by_xd = table("xd_a", "ẋ_a", (".0f", 1.0))
    by_z = table("z_a", "z_a", None, bands=z_bands(s.where.key_values("z_a")))
    kvs = sorted(s.passing_apex)
    zs = sorted(set(s.where.key_values("z_a").tolist()))
    kv_counts = count_table(s, s.main, "kv")["points"]
    share_below = 0
    bounds = {}
    for kv in kvs:
        top = s.passing_apex[kv]
        bounds[kv] = _vertical_bound(kv, m, g, r0, d_hip, rule)
        below = [z for z in zs if math.isfinite(top) and z <= top + 1e-9]
        share_below += kv_counts.get(kv, 0) * len(below) / max(len(zs), 1)
    share_below /= max(s.rows, 1)

    def kv_extra(kv):
        top = s.passing_apex.get(kv, math.nan)
        return [num(top, ".1f") + " m", f"{bounds[kv]:.2f} m"]

    by_kv = table("kv", "k_v", (".0f", 1e-3), extra=kv_extra)
    # does the data's highest passing apex follow the vertical-landing bound (within a
    # step of the z grid)?
    dz = float(np.min(np.diff(zs))) if len(zs) > 1 else 0.0
    near = [kv for kv in kvs if math.isfinite(s.passing_apex[kv])
            and abs(s.passing_apex[kv] - bounds[kv]) <= dz + 1e-9]
    excess = {kv: s.passing_apex[kv] - bounds[kv] for kv in kvs
              if math.isfinite(s.passing_apex[kv])}
    above = [kv for kv, e in excess.items() if e > 1e-9]
    worst = max(excess, key=excess.get) if excess else None
    t = thesis.numbers()
    thesis_share = percent(t["valid_simulations"], t["total_simulations"])
    head = [f"{r} valid" for r in names]
    e_lo = 0.5 * kvs[0] * (rule * (r0 + d_hip)) ** 2 if kvs else math.nan
    e_hi = 0.5 * kvs[-1] * (rule * (r0 + d_hip)) ** 2 if kvs else math.nan
    z_med = float(np.median(zs)) if zs else math.nan
    fall = m * g * (z_med - (r0 + d_hip))
    valid = s.by_reading[s.main]["valid"]
    ctx.summary["where"] = {"highest_apex_within_rule": {f"{k:g}": v for k, v in
                                                         s.passing_apex.items()},
                            "vertical_bound": {f"{k:g}": v for k, v in bounds.items()},
                            "share_at_or_below_highest_passing_apex": share_below}
    return [
        Text("Valid counts (and the share of that row's points) under each reading, by apex "
             "speed, apex height and virtual stiffness:"),
        Table(["ẋ_a [m/s]", "points", *head], by_xd),
        Table(["z_a [m]", "points", *head], by_z),
        Table(["k_v [kN/m]", "points", *head, "highest apex within the rule",
               "vertical-landing bound"], by_kv),
        Text(
            f"**Why a {100 * rule:g} % rule with {article(m)} {m:g} kg body cannot keep "
            f"{thesis_share} "
            "of this grid.** Under the "
            "embedding the virtual leg follows eq. 5.3 exactly, so its largest compression is "
            f"Δr_max/r0v = |ṙ_v,td|/(ω0 r0v) with ω0 = √(k_v/m); the {100 * rule:g} % rule is "
            f"½ m ṙ_v,td² ≤ ½ k_v ({rule:g} r0v)²: the radial kinetic energy at touchdown must "
            f"fit in the spring compressed by {100 * rule:g} % of its length. With "
            "r0v ≤ r0 + d_hip = "
            f"{r0 + d_hip:g} m that spring energy is at most {e_lo:,.0f} J at k_v = "
            f"{kvs[0] / 1000:g} kN/m and {e_hi:,.0f} J at {kvs[-1] / 1000:g} kN/m, while "
            f"{article(m)} {m:g} kg body falling from the grid's median apex ({z_med:.2f} m) "
            "to a touchdown "
            f"at most {r0 + d_hip:g} m high brings m g h = {fall:,.0f} J of vertical kinetic "
            "energy, most of it radial. A vertical landing stays within the rule only below "
            "the bound in the last column. The data's highest passing apex lies above that "
            f"bound for {len(above)} of the {len(kvs)} k_v"
            + (f", by up to {excess[worst]:.2f} m (k_v = {worst / 1000:g} kN/m), and within "
               f"one z step ({dz:g} m) of it for {len(near)}" if worst is not None else "")
            + ": a forward speed with the toe behind the COM turns part of the fall into "
            "tangential rather than radial speed, so a passing stride can start higher than "
            "a vertical landing could. Every point above its k_v's highest passing apex is "
            f"excluded, so at most {100 * share_below:.1f} % of the grid can be valid under "
            f"any reading with this rule (this run: {percent(valid, s.rows)}; the thesis: "
            f"{thesis_share}). Both energies scale with the mass (the fall's with m, the "
            "spring's needs k_v/m): the section below sweeps m."),
    ]


# ---------------------------------------------------------------- the mass sweep

def _mass_fractions(ctx) -> pd.DataFrame | None:
    """Valid fraction per (mass, reading) of the mass sweep, from its status columns."""
    def make():
        from .mass_sweep import KIND
        from .prediction import CODE, STATUS_COLUMNS, status_codes
        from .runs import RunFolder
        from .stats import labels, numbers

        path = ctx.runs["mass_sweep"]
        if not _complete(path, KIND):
            return None
        valid: dict = {}
        points: dict = {}
        for table in RunFolder(path, KIND).scan(["mass", *STATUS_COLUMNS]):
            cols = {c: numbers(table, c) for c in STATUS_COLUMNS
                    if c not in ("num_outcome", "approx_status")}
            cols["num_outcome"] = labels(table.column("num_outcome"))
            cols["approx_status"] = labels(table.column("approx_status"))
            mass = numbers(table, "mass")
            for r, v in ctx.stats.readings.items():
                ok = status_codes(cols, v) == CODE["valid"]
                for mv in np.unique(mass):
                    sel = mass == mv
                    valid[(mv, r)] = valid.get((mv, r), 0) + int(np.sum(ok & sel))
            for mv in np.unique(mass):
                points[mv] = points.get(mv, 0) + int(np.sum(mass == mv))
        frame = pd.DataFrame({r: {mv: valid[(mv, r)] / points[mv] for mv in points}
                              for r in ctx.stats.readings})
        frame.index.name = "mass"
        ctx.cache["mass_points"] = points
        return frame.sort_index()

    return ctx.once("mass", make)


def _ratio_check(ctx) -> tuple[int, int, str] | None:
    """Points of two masses whose k_v/m agree: how many have the same status (the embedded
    motion depends on m only through k_v/m)."""
    from .mass_sweep import load

    path = ctx.runs["mass_sweep"]
    frame = load(path, ["mass", "kv", "z_a", "xd_a", "theta_a", "thetadot_a", "alpha_rel",
                        "status"])
    frame["ratio"] = frame.kv / frame.mass
    masses = sorted(frame.mass.unique())
    for a in masses:
        for b in masses:
            if b <= a:
                continue
            fa, fb = frame[frame.mass == a], frame[frame.mass == b]
            keys = ["ratio", "z_a", "xd_a", "theta_a", "thetadot_a", "alpha_rel"]
            both = fa.merge(fb, on=keys, suffixes=("_a", "_b"))
            if len(both):
                agree = int((both.status_a == both.status_b).sum())
                return agree, len(both), f"{a:g} kg and {b:g} kg"
    return None


def mass(ctx) -> list:
    fr = _mass_fractions(ctx)
    if fr is None:
        path = ctx.runs["mass_sweep"]
        return [Skipped("Figure R.1", missing_run("mass_sweep", path))]
    cfg = run_config(ctx, "mass_sweep")
    t = thesis.numbers()
    target = t["valid_simulations"] / t["total_simulations"]
    main = ctx.stats.main
    kv_axis = cfg.get("grid", {}).get("kv", {})
    from .settings import Interval, axis_values

    kvs = axis_values("grid.kv", kv_axis, Interval(0.0, 1e5)) if kv_axis else (8.0, 32.0)
    kv_range = (1000 * min(kvs), 1000 * max(kvs))
    paths = ctx.draw("figures.valid_by_mass", fr, main, target, kv_range, ctx.folder / "figR_1")
    x = np.log(fr.index.to_numpy(dtype=float))
    y = fr[main].to_numpy()
    cross = None
    for i in range(len(y) - 1):
        if (y[i] - target) * (y[i + 1] - target) <= 0 and y[i] != y[i + 1]:
            cross = float(np.exp(x[i] + (target - y[i]) * (x[i + 1] - x[i]) / (y[i + 1] - y[i])))
            break
    m0 = (cfg.get("model") or {}).get("m", 80.0)
    points = ctx.cache.get("mass_points", {})
    rows = [[f"{mv:g}", f"{points.get(mv, 0):,}"] + [f"{100 * fr.loc[mv, r]:.1f} %"
                                                     for r in fr.columns] for mv in fr.index]
    check = _ratio_check(ctx)
    text = (f"The same subgrid (`conf/grid/mass.yaml`, {points.get(fr.index[0], 0):,} points "
            f"per mass, every Table 6.1 range, k_v {min(kvs):g}–{max(kvs):g} kN/m) swept over "
            f"body mass with `tslip mass-sweep` (J scaled with m; model otherwise as the "
            f"sweep's). Under the `{main}` reading the valid share is "
            f"{100 * fr[main].iloc[-1]:.1f} % at {fr.index[-1]:g} kg and "
            f"{100 * fr[main].iloc[0]:.1f} % at {fr.index[0]:g} kg. ")
    if cross is not None:
        text += (f"It reaches the thesis' {100 * target:.1f} % at m ≈ {cross:.1f} kg "
                 f"(log-linear interpolation), i.e. k_v/m ≈ {kv_range[0] / cross:,.0f}–"
                 f"{kv_range[1] / cross:,.0f} N/(m·kg): with m = {m0:g} kg that is k_v ≈ "
                 f"{kv_range[0] * m0 / cross / 1000:,.0f}–{kv_range[1] * m0 / cross / 1000:,.0f}"
                 " kN/m instead of Table 6.1's range. ")
    else:
        text += f"It does not reach the thesis' {100 * target:.1f} % on this range of masses. "
    if check is not None:
        agree, total, which = check
        text += (f"The motion depends on m only through k_v/m: of the {total:,} points of "
                 f"{which} with equal k_v/m and equal apex state and α_rel, {agree:,} have the "
                 "same status.")
    ctx.summary["mass_sweep"] = {"valid_fraction": {r: {f"{mv:g}": float(fr.loc[mv, r])
                                                        for mv in fr.index} for r in fr.columns},
                                 "thesis_fraction_at_mass": cross,
                                 "same_status_at_equal_kv_over_m": check}
    return [Text(text), Table(["m [kg]", "points", *[f"{r} valid" for r in fr.columns]], rows),
            Figure("R.1", "valid fraction against body mass", paths,
                   f"The valid share of the mass-sweep subgrid under each reading against m "
                   f"(log axis); the `{main}` reading is the thick line, the thesis' "
                   f"{100 * target:.1f} % the dashed one; the top axis gives the k_v/m range "
                   "of the grid's k_v at each mass.")]


# ---------------------------------------------------------------- Table 6.2

def compare(ours: pd.DataFrame) -> pd.DataFrame:
    """Ours beside the thesis (a LEFT join: a method or block the thesis lacks keeps its
    rows, with NaN thesis cells), with the difference of each cell."""
    both = ours.merge(thesis.table(), on=["block", "quantity", "method"], how="left",
                      suffixes=("", "_thesis"))
    for stat in ("mean", "std", "max"):
        both[f"{stat}_diff"] = both[stat] - both[f"{stat}_thesis"]
    return both


def _pm(mu, sd) -> str:
    return f"{num(mu)} ± {num(sd)}" if math.isfinite(mu) else "—"


def block_table(both: pd.DataFrame, block: str) -> Table:
    """One block of Table 6.2: ours, the thesis and the signed differences in their own
    columns (Δ = ours − thesis)."""
    part = both[both.block == block]
    first = {}  # (quantity, method) -> its first row, as a dict
    for r in part.to_dict("records"):
        first.setdefault((r["quantity"], r["method"]), r)
    rows = []
    for q in QUANTITIES:
        for m in METHODS:
            r = first.get((q, m))
            if r is None:
                continue
            rows.append([QUANTITY[q], METHOD_LABEL[m], _pm(r["mean"], r["std"]),
                         _pm(r["mean_thesis"], r["std_thesis"]), signed(r["mean_diff"]),
                         signed(r["std_diff"]), num(r["max"]), num(r["max_thesis"]),
                         signed(r["max_diff"])])
    n = int(part["n"].iloc[0]) if len(part) else 0
    return Table(["PE of", "method", "ours μ ± σ", "thesis μ ± σ", "Δμ", "Δσ", "ours max",
                  "thesis max", "Δmax"], rows, "llrrrrrrr",
                 caption=f"{n:,} valid strides; PE in %; σ is the sample standard deviation "
                         "(ddof 1); Δ = ours − thesis, in percentage points; — : the thesis "
                         "prints no value.")


def table6_2(ctx) -> list:
    s = ctx.stats
    blocks = [Text(f"Table 6.2 under the `{s.main}` reading, the approximation's touchdown "
                   f"read as `{s.touchdown_pitch}` "
                   + ("(eq. 5.24: the toe placed with θ_td = θ_a + θ̇_a t_td)"
                      if s.touchdown_pitch == "touchdown" else
                      "(the toe placed with the apex pitch θ_a)") + ".")]
    main = compare(s.table6_2(s.main))
    for block, label in BLOCKS.items():
        blocks += [Text(f"**{label}**, `{s.main}`, touchdown `{s.touchdown_pitch}`:"),
                   block_table(main, block)]
    blocks += _alt_blocks(ctx, s.main)
    for r in s.table_readings:
        if r == s.main:
            continue
        other = compare(s.table6_2(r))
        for block, label in BLOCKS.items():
            blocks += [Text(f"**{label}**, `{r}` reading, touchdown `{s.touchdown_pitch}`:"),
                       block_table(other, block)]
        blocks += _alt_blocks(ctx, r)
    return blocks


def _alt_blocks(ctx, reading: str) -> list:
    """The theta-dot != 0 block of ``reading`` under the other touchdown reading."""
    s = ctx.stats
    blocks = []
    main = compare(s.table6_2(reading))
    if s.alt_pitch and s.alt_table is not None and reading in s.table_readings:
        alt = compare(s.alt_table6_2(reading))
        ours = main[main.block == "thetadot_nonzero"].set_index(["quantity", "method"])
        other = alt.set_index(["quantity", "method"])
        moved = (other["mean"] - ours["mean"]).rename("shift")
        worst = moved.abs().idxmax() if moved.notna().any() else None
        note = (f" The largest change of a mean is {signed(moved[worst])} points "
                f"({QUANTITY[worst[0]]}, {METHOD_LABEL[worst[1]]})." if worst else "")
        blocks += [Text(f"**θ̇ ≠ 0**, `{reading}` reading, **touchdown `{s.alt_pitch}`** "
                        "(the other reading of eq. 5.24: the approximation recomputed from the "
                        "stored inputs and numerical states with "
                        "`tslip.sweep.approximate_columns`; at θ̇ = 0 the two readings "
                        "agree)." + note), block_table(alt, "thetadot_nonzero")]
        ctx.summary.setdefault("table6_2_alt", {})[reading] = {
            "touchdown_pitch": s.alt_pitch, "n": int(alt["n"].iloc[0]) if len(alt) else 0,
            "mean": {f"{r.quantity}/{r.method}": float(r["mean"]) for _, r in alt.iterrows()}}
    return blocks


def table6_2_markdown(ctx) -> str:
    """table6_2.md: the Table 6.2 section on its own."""
    from .render import block_md

    lines = ["# Table 6.2: percentage prediction errors of the valid strides", ""]
    for b in table6_2(ctx):
        lines += [*block_md(b), ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- the text's claims

#: How the claims read "≪ 1": an order of magnitude below 1.
SMALL = 0.1


def claims(ctx) -> list:
    s = ctx.stats
    out = []
    stance = stance_at_x_star(ctx)
    c = {}
    if stance:
        cur = stance["curves"]
        r0v, amp = float(cur["r0v"]), float(cur["amplitude"])
        rv = np.hypot(stance["Y"][:, 0], stance["Y"][:, 1])
        dr = r0v - float(rv.min())
        c["compression_at_x_star"] = {"amplitude_over_r0v": amp / r0v, "numerical": dr / r0v}
        comp = s.compression
        med = comp.quantile("c", 0.5) if comp is not None else math.nan
        p95 = comp.quantile("c", 0.95) if comp is not None else math.nan
        c["compression_valid"] = {"median": med, "p95": p95}
        out.append(f"- *{thesis.CLAIMS['compression']}.* At X* the amplitude of eq. 5.3 is "
                   f"{amp:.4f} m against r0v = {r0v:.4f} m: Δr_max/r0v = {amp / r0v:.3f} "
                   f"(numerical {dr / r0v:.3f}). Over the valid strides of the `{s.main}` "
                   f"reading the compression has median {100 * med:.1f} % and 95th percentile "
                   f"{100 * p95:.1f} % (the rule caps it at "
                   f"{100 * (s.readings[s.main].max_compression or 1.0):g} %). Reading ≪ 1 "
                   f"as below {SMALL:g}: it {'holds' if amp / r0v < SMALL else 'fails'} at X* "
                   f"and {'holds' if p95 < SMALL else 'fails'} at the 95th percentile.")
    main = s.table6_2(s.main)
    corrected = [m for m in METHODS if m != "none"]
    over = main[main.method.isin(corrected) & (main["mean"] >= 4.0)]
    tt = thesis.table()
    t_over = tt[tt.method.isin(corrected) & (tt["mean"] >= 4.0)]
    c["below_4"] = {"over": [f"{r.block}/{r.quantity}/{r.method}: {r['mean']:.2f}"
                             for _, r in over.iterrows()], "thesis_over": len(t_over)}
    if over.empty:
        out.append(f"- *{thesis.CLAIMS['below_4']}.* Holds here: every mean PE with a "
                   "correction is below 4 %.")
    else:
        lst = "; ".join(f"{QUANTITY[r.quantity]} {METHOD_LABEL[r.method]} "
                        f"{BLOCKS[r.block]}: {r['mean']:.2f} %" for _, r in over.iterrows())
        out.append(f"- *{thesis.CLAIMS['below_4']}.* The thesis' own table has "
                   f"{len(t_over)} corrected means at or above 4 %; here "
                   f"{len(over)} of {len(main[main.method.isin(corrected)])} corrected means "
                   f"are at or above 4 %: {lst}.")
    by_w = {q: s.plane.collapse("omega0") for q in ("pdot_lo", "p_a")} if s.plane.rows else {}
    if by_w and "saranli" in METHODS and "arslan" in METHODS:
        g = by_w["pdot_lo"]
        diff = {q: np.abs(g[(f"pe_{q}_saranli", "mean")] - g[(f"pe_{q}_arslan", "mean")])
                for q in ("pdot_lo", "p_a")}
        gap = {q: float(np.nanmax(d)) for q, d in diff.items()}
        typical = {q: float(np.nanmedian(d)) for q, d in diff.items()}
        scale = {q: float(np.nanmean(g[(f"pe_{q}_saranli", "mean")])) for q in ("pdot_lo",
                                                                                  "p_a")}
        c["omega0"] = {"max_gap": gap, "median_gap": typical, "mean_saranli": scale}
        verdict = ("holds" if gap["pdot_lo"] < 0.25 * scale["pdot_lo"]
                   and gap["p_a"] > gap["pdot_lo"] else "does not hold")
        out.append(f"- *{thesis.CLAIMS['omega0']}.* Over ω0 (θ̇ = 0, `{s.main}`) the mean PEs "
                   f"of the two corrections differ by at most {gap['pdot_lo']:.2f} points "
                   f"(median over ω0 {typical['pdot_lo']:.2f}) for ṗ_lo, whose mean over ω0 "
                   f"is {scale['pdot_lo']:.2f} % with Saranlı's, and by at most "
                   f"{gap['p_a']:.2f} (median {typical['p_a']:.2f}) for p_a "
                   f"({scale['p_a']:.2f} %): the claim {verdict} here (Fig. 6.4).")
    ctx.summary["claims"] = c
    return [Text("\n".join(out))] if out else []


# ---------------------------------------------------------------- embedded fixed points

class Minima:
    """The least unstable embedded fixed points per (M, k_v), from one search at the loosest
    M (its residual ||X - F(X)|| is stored, so tighter M are filters)."""

    def __init__(self, fp: pd.DataFrame, thresholds, searched: float,
                 ranges: dict | None = None):
        self.fp = fp
        self.searched = searched
        self.ranges = ranges or {}
        rows = []
        for M in thresholds:
            if M > searched * (1 + 1e-12):
                continue
            sub = fp[fp.residual < M]
            for kv, g in sub.groupby("kv"):
                push = g[g.pull_at_touchdown < 0.5]
                izx, ifull = g.lambda_max_zx.idxmin(), g.lambda_max.idxmin()
                rows.append({
                    "M": M, "kv": kv, "points": len(g), "pulling": int((g.pull_at_touchdown
                                                                        > 0.5).sum()),
                    "min_zx": g.lambda_max_zx.min(), "at_zx": self._where(g.loc[izx]),
                    "edge_zx": self.edges(g.loc[izx]),
                    "min_full": g.lambda_max.min(), "at_full": self._where(g.loc[ifull]),
                    "min_zx_pushing": push.lambda_max_zx.min() if len(push) else math.nan})
        self.table = pd.DataFrame(rows)

    def shown(self) -> tuple[float, pd.DataFrame]:
        """(M, fixed points within it) of Figs. 6.7 and 6.8: the headline M, or the search's
        own when that is tighter."""
        M = min(M_HEADLINE, self.searched)
        return M, self.fp[self.fp.residual < M * (1 + 1e-12)]

    #: The search's axes (``conf/search``) as columns of the fixed-point table.
    AXES = {"z": ("z", "m"), "xd": ("xd", "m/s"), "theta_deg": ("θ", "°"),
            "alpha_deg": ("α", "°")}

    def edges(self, r) -> str:
        """The searched axes on whose first or last value the point ``r`` lies ("" if none):
        a minimum there may continue beyond the search."""
        out = []
        for axis, (label, unit) in self.AXES.items():
            if self.ranges.get(axis) is None:
                continue
            values = axis_values(axis, self.ranges[axis], Interval())
            for end in (min(values), max(values)):
                if abs(float(r[axis]) - end) <= 1e-6 * max(1.0, abs(end)):
                    out.append(f"{label} = {end:g} {unit}".replace(" °", "°"))
        return ", ".join(out)

    @staticmethod
    def _where(r) -> str:
        return (f"z {r.z:.3f}, ẋ {r.xd:.3f}, θ {r.theta_deg:g}°, α {r.alpha_deg:g}°"
                + (", pulling" if r.pull_at_touchdown > 0.5 else ""))

    def at(self, M: float, kv: float):
        if self.table.empty:
            return None
        r = self.table[np.isclose(self.table.M, M) & np.isclose(self.table.kv, kv)]
        return None if r.empty else r.iloc[0]

    def best(self, M: float):
        if self.table.empty:
            return None
        r = self.table[np.isclose(self.table.M, M)]
        return None if r.empty else r.loc[r.min_zx.idxmin()]


def embedded_minima(ctx) -> Minima | None:
    def make():
        fp = fixed_points(ctx, "fixed_points_embedded")
        if fp is None or fp.empty:
            return None
        cfg = run_config(ctx, "fixed_points_embedded")
        return Minima(fp, ctx.settings["thresholds"], float(cfg.get("threshold", 1e-4)),
                      cfg.get("search"))

    return ctx.once("minima", make)


def tolerance_sensitivity(ctx) -> dict | None:
    """The (z, xdot) eigenvalues at the embedded X* with the search's tight Jacobian
    tolerance and with DOP853 at rtol 1e-3 (ode45's default RelTol; atol 1e-6)."""
    def make():
        from .model import Tolerances
        from .return_map import next_apex, state_jacobian

        stance = stance_at_x_star(ctx)
        if stance is None:
            return None
        cfg = run_config(ctx, "fixed_points_embedded")
        jac = cfg.get("jacobian") or {"step": 1e-5, "rtol": 1e-12, "atol": 1e-14}
        model, tol = stance["model"], stance["tol"]
        X = np.asarray(stance["x_star"], dtype=float)
        tight = Tolerances(rtol=jac["rtol"], atol=jac["atol"], t_max=tol.t_max)
        loose = Tolerances(rtol=1e-3, atol=1e-6, t_max=tol.t_max)
        out = {}
        for name, t in (("tight", tight), ("loose", loose)):
            J = state_jacobian(model, X, stance["alpha_n"], t, jac["step"])
            eig = np.sort(np.abs(np.linalg.eigvals(J[:2, :2]))) if np.all(
                np.isfinite(J)) else np.full(2, np.nan)
            Y, ok = next_apex(model, X[None, :], t, stance["alpha_n"])
            out[name] = {"eig_zx": eig.tolist(), "residual": float(np.linalg.norm(Y[0] - X))}
        out["step"] = jac["step"]
        return out

    return ctx.once("tolerance", make)


def embedded(ctx) -> list:
    emb = embedded_minima(ctx)
    path = ctx.runs["fixed_points_embedded"]
    if emb is None:
        return [Skipped("Embedded λ_max", missing_run(
            "fixed_points_embedded", path, "threshold=1e-3"))]
    t = thesis.numbers()["embedded_min_lambda_max"]
    tab = emb.table
    model = run_config(ctx, "fixed_points_embedded").get("model", {})
    rows = [[f"{r.M:g}", f"{r.kv / 1000:g}", count(r.points), count(r.pulling),
             f"{r.min_zx:.4f}", r.at_zx, num(r.min_zx_pushing, ".4f"), f"{r.min_full:.4f}",
             r.at_full] for r in tab.itertuples()]
    skipped = [M for M in ctx.settings["thresholds"] if M > emb.searched * (1 + 1e-12)]
    searched_kv = [float(k) for k in (RunFolder_manifest(path).get("kv_kn") or [])]
    found = {round(k / 1000.0, 9) for k in emb.fp.kv.unique()}
    empty = [k for k in searched_kv if round(k, 9) not in found]
    blocks = [Text(
        f"One search (`{path}`, M = {emb.searched:g}, k_v "
        f"{', '.join(f'{k:g}' for k in searched_kv)} kN/m"
        + (f"; none found at {', '.join(f'{k:g}' for k in empty)} kN/m" if empty else "")
        + ") filtered by "
        "its stored residual ‖X − F(X)‖ for each threshold M of eq. 3.8. λ_max is the largest "
        "|eigenvalue| of the central-difference Jacobian, of its (z, ẋ) block and of the full "
        f"4 × 4 map (which adds the unit eigenvalues of the free pitch, Kp = "
        f"{model.get('kp', math.nan):g}, Kd = {model.get('kd', math.nan):g}); "
        "\"pushing only\" leaves out the fixed points whose template leg pulls at touchdown "
        "(excluded by the `physical` reading)."
        + (f" Not searched: M = {', '.join(f'{M:g}' for M in skipped)} (above the run's M)."
           if skipped else "")),
        Table(["M", "k_v [kN/m]", "fixed points", "pulling", "min λ_max (z, ẋ)", "where",
               "pushing only", "min λ_max full", "where"], rows, "rrrrrlrrl")]
    lines = []
    h = emb.at(M_HEADLINE, KV_THESIS)
    best = emb.best(M_HEADLINE)
    loosest = tab[np.isclose(tab.M, tab.M.max())] if len(tab) else tab
    if h is not None:
        lines.append(f"- the thesis' setting (k_v = {KV_THESIS / 1000:g} kN/m, M = "
                     f"{M_HEADLINE:g}): (z, ẋ) block {h.min_zx:.4f}, full Jacobian "
                     f"{h.min_full:.4f}; pushing legs only {num(h.min_zx_pushing, '.4f')};")
    if best is not None:
        lines.append(f"- any k_v at M = {M_HEADLINE:g}: {best.min_zx:.4f} at k_v = "
                     f"{best.kv / 1000:g} kN/m ({best.at_zx});")
    if len(loosest):
        lb = loosest.loc[loosest.min_zx.idxmin()]
        lines.append(f"- the loosest M = {lb.M:g}: {lb.min_zx:.4f} at k_v = {lb.kv / 1000:g} "
                     f"kN/m ({lb.at_zx});")
    tight = tab[np.isclose(tab.M, tab.M.min())] if len(tab) else tab
    if len(tight):
        tb = tight.loc[tight.min_zx.idxmin()]
        lines.append(f"- the tightest M = {tb.M:g}: {tb.min_zx:.4f} ({int(tight.points.sum())}"
                     f" fixed points over all k_v);")
    if len(tab) and "edge_zx" in tab:
        edge = tab[np.isclose(tab.M, M_HEADLINE) & (tab.edge_zx != "")]
        if len(edge):
            lines.append(f"- on the edge of the search, M = {M_HEADLINE:g}: the block minimum "
                         "lies on a first or last searched value for k_v = "
                         + "; ".join(f"{r.kv / 1000:g} kN/m ({r.edge_zx})"
                                     for _, r in edge.iterrows())
                         + ", so smaller values may lie beyond the searched ranges there;")
    lines.append(f"- the thesis prints ≈ {t}; none of the readings above reaches it, and we did "
                 "not tune any to;" if all(tab.min_zx > t + 1e-3) else
                 f"- the thesis prints ≈ {t}; some reading above reaches it;")
    sens = tolerance_sensitivity(ctx)
    if sens is not None:
        a, b = sens["tight"]["eig_zx"], sens["loose"]["eig_zx"]
        rel = max(abs(y - x) / abs(x) for x, y in zip(a, b))
        rtol = (run_config(ctx, "fixed_points_embedded").get("jacobian") or {}).get("rtol",
                                                                                   1e-12)
        lines.append(
            f"- integrator tolerance: at X* the (z, ẋ) eigenvalues are "
            f"{a[0]:.4f} and {a[1]:.4f} at rtol {rtol:g}"
            f" and {b[0]:.4f} and {b[1]:.4f} with our DOP853 at rtol 1e-3 (ode45's default; "
            f"atol 1e-6, step {sens['step']:g}): {100 * rel:.2f} % at most, so the tolerance "
            f"alone does not explain the gap. X* returns with residual "
            f"{sens['tight']['residual']:.1e}.")
    blocks.append(Text("Which reading gives which minimum:\n\n" + "\n".join(lines)))
    ctx.summary["embedded"] = {
        "searched_threshold": emb.searched,
        "minima": [{k: (float(v) if isinstance(v, (int, float, np.floating, np.integer))
                        else v) for k, v in r.items()} for r in tab.to_dict("records")],
        "tolerance": sens}
    return blocks


# ---------------------------------------------------------------- status counts

def with_store(ctx, frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` (a CSV of the report) with the column ``store``: ``complete``, or what of a
    partial store its numbers cover, so that a CSV read on its own does not pass for a whole
    store's (report.md, table6_2.md and summary.json carry the banner)."""
    st = ctx.summary["store"]
    mark = "complete" if st["complete"] else (
        f"partial: {st['chunks_read']} of {st['chunks']} chunks, {st['points_read']} of "
        f"{st['points']} points")
    return frame.assign(store=mark)


def status_frame(stats) -> pd.DataFrame:
    """status.csv: the store's own status counts, then each reading's."""
    total = stats.rows
    rows = []
    for st in SWEEP_STATUS:
        c = stats.counts.get(st, 0)
        rows.append({"status": st, "count": c, "percent": 100.0 * c / total if total else
                     math.nan, **{f"count_{r}": stats.by_reading[r][st]
                                  for r in stats.readings}})
    return pd.DataFrame(rows)


def statuses(ctx) -> list:
    frame = status_frame(ctx.stats)
    rows = [[r.status, count(r.count), f"{r.percent:.2f}"] for r in frame.itertuples()]
    return [Text("The store's own `status` column (`status.csv` also has each reading's):"),
            Table(["status", "count", "%"], rows), *no_neutral_angle(ctx)]


def no_neutral_angle(ctx) -> list:
    """Where the points without a neutral angle lie (apex speed, k_v), from the statistics."""
    g = ctx.stats.no_neutral
    total = int(g.count.sum()) if g is not None else 0
    ctx.summary["no_neutral_angle"] = {"points": total, "by_xd": {}}
    if not total:
        return []
    z, xd, kv = (g.key_values(k) for k in ("z_a", "xd_a", "kv"))
    n = g.count[g.present]
    parts, by_xd = [], ctx.summary["no_neutral_angle"]["by_xd"]

    def span(v, scale, unit):
        lo, hi = v.min() * scale, v.max() * scale
        return f"{lo:g} {unit}" if lo == hi else f"{lo:g}–{hi:g} {unit}"

    label = np.array([f"{v:g}" for v in xd])  # speeds that print alike count as one
    for key in dict.fromkeys(label[np.argsort(xd, kind="stable")]):
        at = label == key
        by_xd[key] = int(n[at].sum())
        parts.append(f"ẋ_a = {key} m/s: {count(by_xd[key])} (z_a {span(z[at], 1, 'm')}, "
                     f"k_v {span(kv[at], 1e-3, 'kN/m')})")
    return [Text(
        f"`no_neutral_angle`: for {count(total)} points no touchdown angle gives a symmetric "
        f"numerical stance (θ_v,lo = −θ_v,td, the `symmetric` α_n of NOTES §3), so they have "
        f"no α = α_n + α_rel. By apex speed: {'; '.join(parts)} (each range is of that "
        "speed's points). The search of each point scans its strides for a window of α whose "
        "stance is symmetric (README, conventions); a window narrower than the scan's step, "
        "as where such windows close at high speed and low k_v, can escape it.")]


# ---------------------------------------------------------------- the control study (issue 11)

def control(ctx) -> list:
    """The embedded controllers beside the LQR, from the ``tslip control`` run: its table and
    figures (``tslip.control_study.report_section``), the figures copied into the report."""
    run = ctx.runs["control"]
    if not _complete(run, "control"):
        return [Skipped("Model-based control", missing_run("control", run))]
    from .control_study import report_section

    md, figures = report_section(run)
    blocks = [Text("\n".join(line for line in md.splitlines() if not line.startswith("## ")))]
    for k, (png, caption) in enumerate(figures, start=1):
        paths = copy_figure(png, ctx.folder / f"figC_{k}")
        blocks.append(Figure(f"C.{k}", caption, paths, f"{caption}; drawn by `tslip control` "
                             f"from its store in {run}"))
    return blocks
