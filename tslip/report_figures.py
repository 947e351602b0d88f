"""The figures of `tslip report`, in the thesis' order: each a function of the report's
``Context`` that prepares a figure's data from the runs, hands the drawing to
``Context.draw`` by name (``"figures.fig6_1"``: a function of ``tslip.figures`` or
``tslip.figures_gait``, which only the figure processes import) and returns the figure block
with the caption the report prints under it, computed from the same data.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from . import thesis
from .methods import LABELS as METHOD_LABEL
from .methods import METHODS
from .render import Figure, Skipped, copy_figure, percent, signed
from .report_sections import (
    APEX_COLUMNS,
    KV_THESIS,
    _basin,
    _complete,
    _cpp_x_star,
    _simulate,
    embedded_minima,
    fixed_points,
    make_command,
    missing_run,
    sibling_file,
    stance_at_x_star,
)
from .runs import SIMULATE_RECORD
from .stats import BINS_PER_DECADE


def _fig(number: str, title: str, paths, caption: str) -> Figure:
    return Figure(number, title, paths, caption, thesis.FIGURES.get(number, ""))


def _stem(ctx, number: str):
    """Where Figure ``number`` goes: ``<folder>/fig<number with _ for .>`` (.png and .pdf)."""
    return ctx.folder / f"fig{number.replace('.', '_')}"


def _figure(ctx, number, draw) -> list:
    asked = ctx.settings.get("figures")
    if asked is not None and number not in asked:
        shown = "[" + ",".join(asked) + "]"
        return [Skipped(f"Figure {number}", f"not drawn: this report was asked for "
                                            f"figures={shown}")]
    try:
        got = draw(ctx)
    except FileNotFoundError as exc:
        got = Skipped(f"Figure {number}", f"its data is missing ({exc.filename})")
    return got if isinstance(got, list) else [got]


def early_figures(ctx) -> None:
    """The figures that do not need the sweep's statistics, prepared (and handed to the
    figure processes) while the store streams."""
    ctx.cache["early"] = {number: _figure(ctx, number, draw)
                          for number, draw, needs_stats in FIGURES if not needs_stats}


def figures(ctx) -> list:
    """Every figure the runs allow, in the thesis' order, each with its caption (a figure
    this report does not draw leaves no file of an earlier report behind: ``publish``)."""
    early = ctx.cache.get("early", {})
    out = []
    for number, draw, _ in FIGURES:
        out.extend(early[number] if number in early else _figure(ctx, number, draw))
    return out


def _missing_cpp(ctx, number):
    path = ctx.runs["fixed_points_cpp"]
    return Skipped(f"Figure {number}", missing_run("fixed_points_cpp", path))


def fig3_2(ctx):
    fp = fixed_points(ctx, "fixed_points_cpp")
    if fp is None:
        return _missing_cpp(ctx, "3.2")
    c = _cpp_x_star(ctx)
    return _fig("3.2", "CPP fixed points at α = 109.8°",
                ctx.draw("figures_gait.fig3_2", fp, thesis.cpp_x_star(), _stem(ctx, "3.2")),
                f"The fixed points of the CPP model at α = {c['alpha_deg']:g}° from "
                f"`{ctx.runs['fixed_points_cpp']}`; at z = {c['z']:g} m ours has ẋ* = "
                f"{c['xd']:.5f} m/s against the thesis' {c['thesis_xd']:g} m/s "
                f"({signed(c['xd'] - c['thesis_xd'], '.5f')} m/s).")


def fig3_3(ctx):
    extras = ctx.runs["fixed_points_cpp"] / "extras"
    if fixed_points(ctx, "fixed_points_cpp") is None:
        return _missing_cpp(ctx, "3.3")
    plane = sibling_file(ctx, "fixed_points_cpp", "extras/plane.parquet",
                         ("z", "xd", "theta", "error"))
    try:  # (missing where the run records it: damage, from sibling_file)
        valley = sibling_file(ctx, "fixed_points_cpp", "extras/valley.parquet",
                              ("theta", "xd", "error")).sort_values("theta")
    except FileNotFoundError:
        return Skipped("Figure 3.3", f"{extras} has no valley.parquet (a fixed-point run "
                       "from before the fine scan): rerun `tslip fixed-points` into a new "
                       "folder")
    best = valley.loc[valley.error.idxmin()]
    off = valley[valley.theta.abs() > 1e-12]
    slope = float(np.polyfit(np.rad2deg(off.theta.abs()), off.error, 1)[0]) if len(off) > 1 \
        else math.nan
    lin = off.error / np.rad2deg(off.theta.abs())
    second = off.error.min() if len(off) else math.nan
    if abs(best.theta) <= 1e-12 and second > 100 * best.error:
        verdict = ("So the README's earlier \"a valley, not a single minimum\" is half right: "
                   "there is a valley of nearly returning leaning states, but it has one zero, "
                   "X* at θ = 0.")
    else:
        verdict = (f"The floor's smallest error lies at θ = {math.degrees(best.theta):.2f}° and "
                   f"the next is within a factor {second / best.error:.0f} of it: this scan "
                   "does not single out one zero.")
    from .fixed_points import valley_resolution  # (the search's module: after the checks)

    ctx.summary["fig3_3"] = {"min_error": float(best.error),
                             "min_theta_deg": math.degrees(best.theta),
                             "min_xd": float(best.xd), "slope_per_deg": slope,
                             "next_smallest": float(second)}
    return _fig("3.3", "the return error on z = 1.2 m",
                ctx.draw("figures_gait.fig3_3", plane, valley, thesis.cpp_x_star(),
                         _stem(ctx, "3.3")),
                f"(a) log10 ‖X_k − X_k+1‖ over (ẋ, θ) at z = 1.2 m, α = 109.8° "
                f"({len(plane):,} strides); the dashed line is the valley floor, the smallest "
                f"error over ẋ at each of {len(valley)} θ values (refined to "
                f"{valley_resolution():.1e} m/s), and "
                f"the ring marks its minimum without covering it: {best.error:.1e} at θ = "
                f"{math.degrees(best.theta):.2f}°, ẋ = {best.xd:.5f} m/s. (b) Along the floor "
                f"the error rises linearly in |θ|, {slope:.2e} per degree (error/|θ| between "
                f"{lin.min():.2e} and {lin.max():.2e}); the next smallest is {second:.1e}. "
                + verdict)


def fig3_4(ctx):
    if fixed_points(ctx, "fixed_points_cpp") is None:
        return _missing_cpp(ctx, "3.4")
    steps = sibling_file(ctx, "fixed_points_cpp", "extras/steps.parquet",
                         ("theta0_deg", "stride", "z", "xd", "theta", "thetadot"))
    leans = ", ".join(f"{v:g}°" for v in sorted(steps.theta0_deg.unique()))
    spin = float(np.degrees(steps.thetadot.abs().max()))
    last = steps[steps.stride == steps.stride.max()].sort_values("theta0_deg")
    return _fig("3.4", "open-loop strides from X*",
                ctx.draw("figures_gait.fig3_4", steps, _stem(ctx, "3.4")),
                f"Apex states of {int(steps.stride.max())} open-loop strides (d = Kp = Kd = 0) "
                f"from X* leaning θ0 = {leans}: the largest apex |θ̇| is {spin:.2g}°/s (the "
                "pitch keeps its lean), and after the last stride (θ, z, ẋ) is "
                + "; ".join(f"({np.degrees(r.theta):.1f}°, {r.z:.3f} m, {r.xd:.3f} m/s)"
                            for r in last.itertuples()) + ".")


def _cpp_scatter(ctx, number: str, title: str, color: str, label: str, caption) -> list:
    """A figure of the CPP fixed points in (xdot, z) coloured by column ``color``;
    ``caption(fp)`` says what it shows."""
    fp = fixed_points(ctx, "fixed_points_cpp")
    if fp is None:
        return _missing_cpp(ctx, number)
    if not fp[color].notna().any():
        return Skipped(f"Figure {number}", f"the fixed-point run has no {color}")
    stem = _stem(ctx, number)
    return _fig(number, title, ctx.draw("figures_gait.scatter", fp, color, label,
                                        f"Fig. {number}: {title}", stem), caption(fp))


def fig3_5(ctx):
    return _cpp_scatter(ctx, "3.5", "CPP fixed points by α", "alpha_deg", "α [deg]",
                        lambda fp: f"{len(fp)} CPP fixed points (θ = θ̇ = 0) over α = "
                                   f"{fp.alpha_deg.min():g}–{fp.alpha_deg.max():g}°, coloured "
                                   "by α.")


def fig3_6(ctx):
    from .return_map import non_unit

    fp = fixed_points(ctx, "fixed_points_cpp")
    if fp is None:
        return _missing_cpp(ctx, "3.6")
    lam = non_unit(fp)
    below = lam < 1.0
    i = int(np.argmin(lam))
    ctx.summary["fig3_6"] = {"below_one": int(below.sum()), "points": len(fp),
                             "min": float(lam[i])}
    return _fig("3.6", "open-loop stability of the CPP fixed points",
                ctx.draw("figures_gait.fig3_6", fp, lam, _stem(ctx, "3.6")),
                "Colour: the non-unit eigenvalue |λ| of the (z, ẋ) block of the open-loop "
                "Jacobian on a diverging map centred on 1 (log scale). The other eigenvalue "
                "is 1 along the conserved energy, so λ_max ≥ 1 everywhere; the full Jacobian "
                f"adds the unit eigenvalues of the free pitch. {int(below.sum())} of "
                f"{len(fp)} points have it below 1 (edged), the thesis' small stable region: "
                f"min {lam[i]:.3f} at z = {fp.z.iloc[i]:.2f} m, ẋ = {fp.xd.iloc[i]:.3f} m/s, "
                f"α = {fp.alpha_deg.iloc[i]:g}°.")


def fig3_7(ctx):
    def caption(fp):
        mx = fp.lambda_max_closed.max()
        return (f"λ_max of the full closed-loop Jacobian under PD + LQR designed at each "
                f"point: max {mx:.4f} over {int(fp.lambda_max_closed.notna().sum())} points"
                + (" (all stable, as in the thesis)." if mx < 1 else "."))

    return _cpp_scatter(ctx, "3.7", "closed-loop stability under PD + LQR",
                        "lambda_max_closed", "closed-loop λ_max", caption)


def _x_star(meta: dict) -> str | None:
    """What is wrong with simulate.json's X* (None: nothing; an embedded controller's run
    has none, and Figure 3.8 skips it)."""
    if "x_star" not in meta:
        return None if isinstance(meta.get("controller"), str) else "no key x_star"
    x = meta["x_star"]
    if not (isinstance(x, list) and len(x) == 4 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in x)):
        return "x_star is not 4 finite numbers"
    return None


def fig3_8(ctx):
    path = ctx.runs["simulate"]
    if not (path / SIMULATE_RECORD).is_file():  # no run (a missing apexes file is damage)
        return Skipped("Figure 3.8", missing_run("simulate", path))
    frame = sibling_file(ctx, "simulate", "apexes.parquet", APEX_COLUMNS)
    meta = sibling_file(ctx, "simulate", SIMULATE_RECORD, check=_x_star)
    if "x_star" not in meta:
        return Skipped("Figure 3.8", f"the simulate run at {path} is of "
                                     f"controller={meta['controller']}, not the CPP gait "
                                     f"under PD + LQR; produce one with "
                                     f"`{make_command('simulate', path)}`")
    x_star = meta["x_star"]
    sim = _simulate(ctx)
    return _fig("3.8", "a closed-loop run",
                ctx.draw("figures_gait.fig3_8", frame, x_star, _stem(ctx, "3.8")),
                f"The run of `{path}` ({sim['strides']} strides) under PD + LQR towards "
                f"X* = ({', '.join(f'{v:.4f}' for v in x_star)}): within 1 % of X* from "
                f"stride {sim['first_within_1pct']}, final error "
                f"{100 * sim['final_error']:.3f} % (thesis: {thesis.STATEMENTS['convergence']}).")


def fig3_9(ctx):
    path = ctx.runs["basin"]
    b = _basin(ctx)
    if not b or not (path / "fig3_9.png").is_file():
        return Skipped("Figure 3.9", missing_run("basin", path))
    paths = copy_figure(path / "fig3_9", _stem(ctx, "3.9"))
    fr = ", ".join(f"({c}) {100 * v:.1f} %" for c, v in b["stable_fraction"].items())
    return _fig("3.9", "basins of attraction", paths,
                f"Drawn by `tslip basin` from its store `{path}`: initial (ẋ, z) from which "
                f"the gait is within {100 * b['tolerance']:g} % of X* after "
                f"{b['duration']:g} s, per case: {fr} of "
                f"{next(iter(b['points'].values())):,} starts each.")


def fig5_1(ctx):
    st = stance_at_x_star(ctx)
    if st is None:
        return Skipped("Figure 5.1", "the run's config has no model, or the stride at X* did "
                                     "not complete")
    t, Y, f, cur, g = st["t"], st["Y"], st["f"], st["curves"], st["model"].g
    ts = float(f["t_stance"])
    before = np.linspace(-0.35 * ts, 0.0, 60)[:-1]
    after = np.linspace(0.0, 0.35 * ts, 60)[1:]

    def ballistic(y, tt):
        return np.hypot(y[0] + y[3] * tt, y[1] + y[4] * tt - 0.5 * g * tt * tt)

    tw = np.concatenate([before, t, ts + after])
    rw = np.concatenate([ballistic(Y[0], before), np.hypot(Y[:, 0], Y[:, 1]),
                         ballistic(Y[-1], after)])
    thv_num = np.arctan2(-Y[:, 0], Y[:, 1])
    r0v, amp = float(cur["r0v"]), float(cur["amplitude"])
    dr = r0v - float(np.hypot(Y[:, 0], Y[:, 1]).min())
    events = {"touchdown": 0.0, "bottom": float(f["t_bottom"]), "liftoff": ts}
    marks = {"r0v": r0v, "amplitude": amp, "dr_max": dr, "t_bottom": float(f["t_bottom"])}
    err = {m: float(np.max(np.abs(np.rad2deg(cur[m] - thv_num)))) for m in METHODS}
    x_star = ", ".join(f"{v:g}" for v in st["x_star"])
    title = (f"Fig. 5.1: one stance at X* = ({x_star}), k_v = {st['model'].kv / 1000:g} kN/m, "
             "α = α_n")
    paths = ctx.draw("figures.fig5_1", tw, rw, {"t": t, "r_v": cur["r_v"]}, thv_num, cur,
                     events, marks, title, _stem(ctx, "5.1"))
    return _fig("5.1", "the virtual leg over one stance", paths,
                f"The stride at X* = ({x_star}) with α_n = {math.degrees(st['alpha_n']):.4f}° "
                f"(symmetric), integrated with the sweep's model and tolerances (not from the "
                f"store). (a) r_v(t) through the flight before touchdown, the stance (shaded) "
                f"and the flight after liftoff, against eq. 5.3 in stance: r0v = {r0v:.4f} m, "
                f"amplitude |ṙ_v,td|/ω0 = {amp:.4f} m, numerical Δr_max = {dr:.4f} m "
                f"({100 * dr / r0v:.1f} % of r0v). (b) θ_v(t) of the three corrections against "
                "the numerical one, and (c) their differences: largest "
                + ", ".join(f"{METHOD_LABEL[m]} {e:.2f}°" for m, e in err.items()) + ".")


def _zero_rows(ctx):
    s = ctx.stats
    if not s.plane.rows:
        return None
    return s


def fig6_1(ctx):

    s = ctx.stats
    if _zero_rows(ctx) is None:
        return Skipped("Figure 6.1", "no valid strides with θ̇ = 0 in this run")
    tab = s.table6_2(s.main)
    tab = tab[tab.block == "thetadot_zero"].copy()
    tab["q05"] = [s.hist.quantile(f"pe_{q}_{m}", 0.05) for q, m in zip(tab.quantity,
                                                                         tab.method)]
    tab["q95"] = [s.hist.quantile(f"pe_{q}_{m}", 0.95) for q, m in zip(tab.quantity,
                                                                         tab.method)]
    tt = thesis.table()
    tt = tt[tt.block == "thetadot_zero"]
    n = int(tab["n"].iloc[0])
    below = {who: int((t["mean"] < t["std"]).sum()) for who, t in (("ours", tab), ("thesis", tt))}
    return _fig("6.1", "prediction errors of the valid strides",
                ctx.draw("figures.fig6_1", tab, tt, _stem(ctx, "6.1")),
                f"The {n:,} valid strides with θ̇ = 0 (`{s.main}` reading): mean (hollow), "
                "max (filled) and the 5–95 % quantile range (bars, from a histogram with "
                f"{BINS_PER_DECADE} bins per decade, so never below 0) of each PE per "
                "correction; the thesis' mean (hollow diamond) and max (grey diamond) "
                f"overlaid. ±σ bars, as the thesis draws them, would reach below 0 in "
                f"{below['ours']} of our {len(tab)} cells and in {below['thesis']} of the "
                f"thesis' {len(tt)} (mean < σ).")


def _bands(ctx, by: str):
    g = ctx.stats.plane.collapse(by)
    qs = dict.fromkeys(c.split("_", 1)[1].rsplit("_", 1)[0] for c in ctx.stats.plane.columns)
    return {q: pd.DataFrame({f"{stat}_{m}": g[(f"pe_{q}_{m}", stat)] for m in METHODS
                             for stat in ("mean", "std")}) for q in qs}


def fig6_2(ctx):

    if _zero_rows(ctx) is None:
        return Skipped("Figures 6.2-6.5", "no valid strides with θ̇ = 0 in this run")
    s = ctx.stats
    return _fig("6.2", "liftoff position and velocity against α_rel",
                ctx.draw("figures.bands", _bands(ctx, "alpha_rel"), ("p_lo", "pdot_lo"),
                         "α_rel [rad]", "Fig. 6.2: liftoff position and velocity, θ̇ = 0",
                         _stem(ctx, "6.2")),
                f"Mean (lines) and ±σ (shaded, clipped at 0) of the PE of p_lo and ṗ_lo per "
                f"α_rel, θ̇ = 0, `{s.main}` reading.")


def fig6_3(ctx):

    if _zero_rows(ctx) is None:
        return []
    return _fig("6.3", "apex position and height against α_rel",
                ctx.draw("figures.bands", _bands(ctx, "alpha_rel"), ("p_a", "z_a"), "α_rel [rad]",
                              "Fig. 6.3: apex position and height, θ̇ = 0", _stem(ctx, "6.3")),
                "Mean (lines) and ±σ (shaded, clipped at 0) of the PE of p_a and z_a per "
                "α_rel, θ̇ = 0.")


def fig6_4(ctx):

    if _zero_rows(ctx) is None:
        return []
    return _fig("6.4", "against the natural frequency",
                ctx.draw("figures.bands", _bands(ctx, "omega0"), ("pdot_lo", "p_a"), "ω0 [rad/s]",
                              "Fig. 6.4: against the natural frequency, θ̇ = 0",
                              _stem(ctx, "6.4")),
                "Mean (lines) and ±σ (shaded, clipped at 0) of the PE of ṗ_lo and p_a per "
                "ω0 = √(k_v/m), θ̇ = 0 (the claims section quotes the gap between the "
                "corrections).")


def fig6_5(ctx):

    if _zero_rows(ctx) is None:
        return []
    frame = ctx.stats.plane.frame()
    best = {}
    for q in ("pdot_lo", "p_a"):
        means = np.column_stack([frame[(f"pe_{q}_{m}", "mean")] for m in METHODS])
        pick = pd.Series(np.argmin(np.where(np.isnan(means), np.inf, means), axis=1),
                         index=frame.index).astype(float)
        best[q] = pick.unstack("alpha_rel")
    return _fig("6.5", "the best correction over (α_rel, ω0)",
                ctx.draw("figures.fig6_5", best, _stem(ctx, "6.5")),
                "The correction with the smallest mean PE of ṗ_lo and p_a in each "
                "(α_rel, ω0) cell, θ̇ = 0 (white: no valid stride).")


def fig6_6(ctx):
    from .runs import RunFolder

    run6 = ctx.fig6_6
    if not _complete(run6, "sweep"):
        return Skipped("Figure 6.6", missing_run("fig6_6_run", run6))
    cols = ["status", "alpha_rel", "theta_a", "num_td_thv",
            *[f"pe_{q}_{m}" for q in ("pdot_lo", "p_a") for m in METHODS]]
    frame = RunFolder(run6, "sweep").read(cols)
    frame = frame[frame.status == "valid"]
    if frame.empty:
        return Skipped("Figure 6.6", f"the fig6_6 sweep at {run6} has no valid strides")
    at_n = frame[(frame.alpha_rel.abs() < 1e-12) & (frame.theta_a.abs() < 1e-12)]
    thv_n = float(at_n.num_td_thv.iloc[0]) if len(at_n) else float(frame.num_td_thv.median())
    return _fig("6.6", "PE against the virtual touchdown angle",
                ctx.draw("figures.fig6_6", frame, thv_n, thesis.embedded_x_star(),
                         _stem(ctx, "6.6")),
                f"PE of ṗ_lo and p_a against θ_v around X* from `{run6}` ({len(frame):,} "
                f"valid strides of its own status column); θ_v,n = {math.degrees(thv_n):.2f}°.")


def fig6_7(ctx):
    emb = embedded_minima(ctx)
    path = ctx.runs["fixed_points_embedded"]
    if emb is None:
        return Skipped("Figures 6.7-6.8", missing_run("fixed_points_embedded", path))
    M, fp = emb.shown()
    at = fp[np.isclose(fp.kv, KV_THESIS)]
    pull = int((at.pull_at_touchdown > 0.5).sum())
    ctx.summary.setdefault("embedded", {})
    return _fig("6.7", "the embedded fixed-point manifold",
                ctx.draw("figures_gait.fig6_7", fp, KV_THESIS, _stem(ctx, "6.7")),
                f"Fixed points with ‖X − F(X)‖ < M = {M:g}. (a) "
                f"k_v = {KV_THESIS / 1000:g} kN/m: {len(at)} points over (ẋ, θ, z) coloured "
                f"by α; {pull} of them ({percent(pull, len(at), '.0f')}) need a pulling "
                f"template leg at touchdown (hollow). (b) All {len(fp)} points over "
                f"{fp.kv.nunique()} k_v in (ẋ, z), coloured by k_v, pulling hollow.")


def fig6_8(ctx):
    emb = embedded_minima(ctx)
    if emb is None:
        return []
    M, fp = emb.shown()
    t = thesis.numbers()["embedded_min_lambda_max"]
    best = emb.best(M)
    return _fig("6.8", "λ_max of the embedded fixed points",
                ctx.draw("figures_gait.fig6_8", fp, emb.table, t, _stem(ctx, "6.8")),
                f"(a) λ_max of the (z, ẋ) block of every fixed point with M = {M:g}, coloured "
                f"by k_v (pulling hollow); all above 1, as in the thesis; the least unstable "
                f"{best.min_zx:.4f} at k_v = {best.kv / 1000:g} kN/m ({best.at_zx}) against "
                f"the thesis' ≈ {t}. (b) The smallest λ_max per k_v, of the block and of the "
                "full Jacobian, for each M (the section on the embedded λ_max tabulates it).")


#: The figures in the thesis' order: (number, drawing function of the context, whether it
#: needs the sweep's statistics).
FIGURES = (("3.2", fig3_2, False), ("3.3", fig3_3, False), ("3.4", fig3_4, False),
           ("3.5", fig3_5, False), ("3.6", fig3_6, False), ("3.7", fig3_7, False),
           ("3.8", fig3_8, False), ("3.9", fig3_9, False), ("5.1", fig5_1, False),
           ("6.1", fig6_1, True), ("6.2", fig6_2, True), ("6.3", fig6_3, True),
           ("6.4", fig6_4, True), ("6.5", fig6_5, True), ("6.6", fig6_6, False),
           ("6.7", fig6_7, False), ("6.8", fig6_8, False))


