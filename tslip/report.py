"""`tslip report`: Table 6.2 and Figures 5.1, 6.1-6.6 from a sweep's store, beside the thesis.

Top-down: open the run (manifest + Parquet chunks) -> read only the columns needed, valid rows
only -> statistics -> tables and figures -> report.md and a self-contained report.html.
Every number comes from the store, except Fig. 5.1, which integrates one stance at X* with the
run's own model config. A figure whose data is missing is skipped with a message naming the
sweep that would produce it.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures
from .approximation import METHODS
from .model import ConfigError, Model, Tolerances
from .prediction import LABELS, QUANTITIES, SWEEP_STATUS
from .runs import MANIFEST, RunFolder
from .settings import check_table
from .store import write_json, write_table, write_text
from .sweep import KIND

PE_COLUMNS = [f"pe_{q}_{m}" for q in QUANTITIES for m in METHODS]
X_STAR = (1.2301, 4.1611, 0.0, 0.0)
BLOCKS = {"thetadot_zero": "θ̇ = 0", "thetadot_nonzero": "θ̇ ≠ 0"}


def thesis_table() -> pd.DataFrame:
    """Table 6.2 as the thesis prints it (package data file)."""
    with resources.files("tslip").joinpath("data/thesis_table6_2.csv").open() as fh:
        return pd.read_csv(fh, comment="#")


def thesis_numbers() -> dict:
    """The thesis' headline numbers (NOTES §4)."""
    return json.loads(resources.files("tslip").joinpath("data/thesis.json").read_text())


def open_run(path: Path, partial: bool = False) -> dict:
    """The manifest of a sweep run folder; anything else is a one-line ``ConfigError``.

    An incomplete run is refused unless ``partial``.
    """
    folder = RunFolder(Path(path), KIND)
    manifest = folder.require()
    if not manifest.get("complete") and not partial:
        raise ConfigError(folder.incomplete_message(manifest))
    return manifest


def read_store(path: Path, columns: list[str], partial: bool = False) -> tuple[dict, pd.DataFrame]:
    """(status counts over all rows, the valid rows with ``columns``), reading only those,
    chunk by chunk, each chunk verified against the manifest as it is read."""
    import pyarrow as pa
    import pyarrow.compute as pc

    counts: dict = {}
    valid = []
    for table in RunFolder(Path(path), KIND).scan(["status", *columns], partial=partial):
        for c in pc.value_counts(table.column("status")).to_pylist():
            counts[c["values"]] = counts.get(c["values"], 0) + c["counts"]
        valid.append(table.filter(pc.equal(table.column("status"), "valid")).select(columns))
    if not valid:
        raise ConfigError(f"{path} holds no readable chunks")
    table = pa.concat_tables(valid)
    return counts, table.to_pandas(self_destruct=True, split_blocks=True)


def table6_2(valid: pd.DataFrame) -> pd.DataFrame:
    """mean, std (ddof 1), max and n of every PE column, split by theta-dot = 0 / != 0."""
    rows = []
    zero = valid["thetadot_a"].to_numpy() == 0.0
    for block, mask in (("thetadot_zero", zero), ("thetadot_nonzero", ~zero)):
        for q in QUANTITIES:
            for m in METHODS:
                x = valid[f"pe_{q}_{m}"].to_numpy(dtype=np.float64)[mask]
                rows.append({"block": block, "quantity": q, "method": m, "n": x.size,
                             "mean": x.mean() if x.size else math.nan,
                             "std": x.std(ddof=1) if x.size > 1 else math.nan,
                             "max": x.max() if x.size else math.nan})
    return pd.DataFrame(rows)


def compare(ours: pd.DataFrame) -> pd.DataFrame:
    """Ours beside the thesis, with the difference of each cell."""
    both = ours.merge(thesis_table(), on=["block", "quantity", "method"],
                      suffixes=("", "_thesis"))
    for s in ("mean", "std", "max"):
        both[f"{s}_diff"] = both[s] - both[f"{s}_thesis"]
    return both


def _md_block(both: pd.DataFrame, block: str, kind: str) -> list[str]:
    head = "| | " + " | ".join(f"{figures.NAMES[m]} μ ± σ | max" for m in METHODS) + " |"
    lines = [head, "|---" * (1 + 2 * len(METHODS)) + "|"]
    part = both[both.block == block]
    for q in QUANTITIES:
        cells = []
        for m in METHODS:
            r = part[(part.quantity == q) & (part.method == m)].iloc[0]
            if kind == "ours":
                mu, sd, mx = r["mean"], r["std"], r["max"]
            elif kind == "thesis":
                mu, sd, mx = r["mean_thesis"], r["std_thesis"], r["max_thesis"]
            else:
                mu, sd, mx = r["mean_diff"], r["std_diff"], r["max_diff"]
            sign = "+" if kind == "diff" else ""
            cells += [f"{mu:{sign}.2f} ± {sd:{sign}.2f}", f"{mx:{sign}.2f}"]
        lines.append(f"| {LABELS[q]} | " + " | ".join(cells) + " |")
    return lines


def table6_2_markdown(both: pd.DataFrame, counts: dict) -> str:
    thesis = thesis_numbers()
    total = sum(counts.values())
    lines = ["# Table 6.2: percentage prediction errors of the valid strides", "",
             f"Valid strides: **{counts.get('valid', 0):,} of {total:,}** "
             f"(thesis: {thesis['valid_simulations']:,} of {thesis['total_simulations']:,}).",
             "σ is the sample standard deviation (ddof 1).", ""]
    for block, title in BLOCKS.items():
        n = int(both[both.block == block]["n"].iloc[0])
        for kind, what in (("ours", f"this run, {n:,} valid strides"),
                           ("thesis", "thesis, as printed"), ("diff", "this run − thesis")):
            lines += [f"### {title}: {what}", "", *_md_block(both, block, kind), ""]
    return "\n".join(lines)


def status_table(counts: dict) -> pd.DataFrame:
    total = sum(counts.values())
    rows = [{"status": s, "count": counts.get(s, 0),
             "percent": 100.0 * counts.get(s, 0) / total if total else math.nan}
            for s in SWEEP_STATUS]
    return pd.DataFrame(rows)


def _no_pitch_rate(valid: pd.DataFrame) -> pd.Series:
    return (valid["thetadot_a"] == 0.0).rename("no_pitch_rate")


def _grouped(valid: pd.DataFrame, by: str, quantities) -> dict[str, pd.DataFrame]:
    """Mean and std of the PEs per value of ``by``, theta-dot = 0 rows only (no row copies)."""
    out = {}
    for q in quantities:
        cols = [f"pe_{q}_{m}" for m in METHODS]
        g = valid.groupby([_no_pitch_rate(valid), by])[cols].agg(["mean", "std"]).xs(True)
        out[q] = pd.DataFrame({f"{stat}_{m}": g[(f"pe_{q}_{m}", stat)]
                               for m in METHODS for stat in ("mean", "std")})
    return out


def _best_method(valid: pd.DataFrame, q: str) -> pd.DataFrame:
    cols = [f"pe_{q}_{m}" for m in METHODS]
    means = valid.groupby([_no_pitch_rate(valid), "omega0", "alpha_rel"])[cols].mean().xs(True)
    best = pd.Series(np.argmin(means.to_numpy(), axis=1), index=means.index)
    return best.unstack("alpha_rel")


@dataclass
class Report:
    """What a report wrote, and what it skipped and why."""

    out: Path
    items: list[tuple[str, str, list[Path]]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)

    def add(self, title: str, what: str, paths: list[Path]) -> None:
        self.items.append((title, what, paths))


def _fig5_1(manifest: dict, rep: Report) -> None:
    from .approximation import virtual_trajectory
    from .neutral import neutral_angles
    from .stride import controls_for, stance_samples

    model = Model(**{**manifest["config"]["model"], "kv": 20000.0})
    tol = Tolerances(**{k: float(v) for k, v in manifest["config"]["integrator"].items()})
    alpha_n = float(neutral_angles([X_STAR], controls_for(model, 0.0), model.physical(),
                                   tol)[0])
    status, t, Y, f = stance_samples(model, X_STAR, alpha_n, n=240, tol=tol)
    curves = virtual_trajectory(X_STAR, alpha_n, model.kv, model.physical(), t)
    if t is None or curves is None:
        rep.skipped.append(("Figure 5.1", f"the stride at X* did not complete ({status})"))
        return
    thv_num = np.arctan2(-Y[:, 0], Y[:, 1])
    events = {"touchdown": 0.0, "bottom": f["t_bottom"], "liftoff": f["t_stance"]}
    paths = figures.fig5_1(t, np.hypot(Y[:, 0], Y[:, 1]), curves["r_v"], thv_num, curves,
                           events, rep.out / "fig5_1")
    rep.add("Figure 5.1", f"r_v(t) over one stance at X* (α_n = {math.degrees(alpha_n):.4f}°), "
            "numerical against eq. 5.3, and θ_v(t) of the three corrections; computed from "
            "the run's model config, not from the store", paths)


def _fig6_6(run6: Path | None, rep: Report) -> None:
    produce = f"tslip sweep grid=fig6_6 out={run6}"
    if run6 is None or not (Path(run6) / MANIFEST).is_file():
        rep.skipped.append(("Figure 6.6", f"no fig6_6 sweep at {run6}; produce it with "
                                          f"`{produce}`"))
        return
    cols = ["alpha_rel", "theta_a", "num_td_thv",
            *[f"pe_{q}_{m}" for q in ("pdot_lo", "p_a") for m in METHODS]]
    _, frame = read_store(Path(run6), cols)
    if frame.empty:
        rep.skipped.append(("Figure 6.6", f"the fig6_6 sweep at {run6} has no valid strides"))
        return
    at_n = frame[(frame.alpha_rel.abs() < 1e-12) & (frame.theta_a.abs() < 1e-12)]
    thv_n = float(at_n.num_td_thv.iloc[0]) if len(at_n) else float(frame.num_td_thv.median())
    rep.add("Figure 6.6", f"PE of ṗ_lo and p_a against θ_v around X*, from {run6} "
            f"({len(frame):,} valid strides); θ_v,n = {math.degrees(thv_n):.2f}°",
            figures.fig6_6(frame, thv_n, rep.out / "fig6_6"))


def _gait_figures(rep: Report, runs: dict) -> None:
    """Figures 3.2-3.9, 6.7 and 6.8 from the fixed-point, simulate and basin runs present."""
    import shutil

    from . import figures_gait as fg
    from .fixed_points import load as load_fixed_points
    from .runs import is_complete as is_run

    thesis = thesis_numbers()
    x_star = (thesis["cpp_fixed_point"]["z"], thesis["cpp_fixed_point"]["xd"])
    cpp, emb = runs["fixed_points_cpp"], runs["fixed_points_embedded"]
    if is_run(cpp, "fixed-points"):
        fp = load_fixed_points(cpp)
        rep.add("Figure 3.2", f"CPP fixed points at α = 109.8° from {cpp}, thesis X* marked",
                fg.fig3_2(fp, x_star, rep.out / "fig3_2"))
        extras = Path(cpp) / "extras"
        if (extras / "plane.parquet").exists():
            rep.add("Figure 3.3", "||X_k − X_k+1|| over (ẋ, θ) at z = 1.2 m, α = 109.8°",
                    fg.fig3_3(pd.read_parquet(extras / "plane.parquet"), x_star,
                              rep.out / "fig3_3"))
            rep.add("Figure 3.4", "apex states of open-loop strides from X*, θ = 0, ±5°",
                    fg.fig3_4(pd.read_parquet(extras / "steps.parquet"), rep.out / "fig3_4"))
        rep.add("Figure 3.5", "CPP fixed points coloured by α",
                fg.scatter(fp, "alpha_deg", "α [deg]", "Fig. 3.5: CPP fixed points by α",
                           rep.out / "fig3_5"))
        rep.add("Figure 3.6", f"{fg.LABEL_ZX} of the CPP fixed points (the full Jacobian adds "
                "the unit eigenvalues of the conserved pitch)",
                fg.scatter(fp, "lambda_max_zx", fg.LABEL_ZX, "Fig. 3.6: open-loop stability",
                           rep.out / "fig3_6",
                           note=f"min {fp.lambda_max_zx.min():.4f}: one eigenvalue is 1 along "
                                "the curve; the other is min "
                                f"{fp.lambda_min_zx.min():.4f}"))
        if fp.lambda_max_closed.notna().any():
            rep.add("Figure 3.7", "λ_max of the full closed-loop Jacobian under PD + LQR",
                    fg.scatter(fp, "lambda_max_closed", "closed-loop λ_max",
                               "Fig. 3.7: closed-loop stability", rep.out / "fig3_7",
                               note=f"max {fp.lambda_max_closed.max():.4f} < 1"))
    else:
        rep.skipped.append(("Figures 3.2-3.7", f"no fixed-point run at {cpp}; produce it with "
                                               f"`tslip fixed-points out={cpp}`"))
    if is_run(emb, "fixed-points"):
        fp = load_fixed_points(emb)
        low = thesis["embedded_min_lambda_max"]
        rep.add("Figure 6.7", f"the embedded fixed-point manifold from {emb}, coloured by α",
                fg.scatter(fp, "alpha_deg", "α [deg]", "Fig. 6.7: embedded fixed points",
                           rep.out / "fig6_7", three_d=True))
        rep.add("Figure 6.8", f"{fg.LABEL_ZX} of the embedded fixed points: min "
                f"{fp.lambda_max_zx.min():.4f} (thesis ≈ {low})",
                fg.scatter(fp, "lambda_max_zx", fg.LABEL_ZX, "Fig. 6.8: all unstable",
                           rep.out / "fig6_8",
                           note=f"min λ_max {fp.lambda_max_zx.min():.4f}, thesis ≈ {low}"))
    else:
        rep.skipped.append(("Figures 6.7-6.8", f"no fixed-point run at {emb}; produce it with "
                                               f"`tslip fixed-points model=embedded "
                                               f"search=embedded out={emb}`"))
    for key, name, fig, how in (("simulate", "Figure 3.8", "fig3_8", "tslip simulate"),
                                ("basin", "Figure 3.9", "fig3_9", "tslip basin")):
        src = Path(runs[key])
        if (src / f"{fig}.png").exists():
            copies = []
            for suffix in (".png", ".pdf"):
                shutil.copyfile(src / f"{fig}{suffix}", rep.out / f"{fig}{suffix}")
                copies.append(rep.out / f"{fig}{suffix}")
            rep.add(name, f"drawn by `{how}` from its store in {src}", copies)
        else:
            rep.skipped.append((name, f"no {key} run at {src}; produce it with "
                                      f"`{how} out={src}`"))


def build(run: Path, out: Path | None = None, fig6_6_run: Path | None = None,
          runs: dict | None = None, partial: bool = False) -> Report:
    """Write the whole report of sweep ``run`` into ``out`` (default ``<run>/report``).

    ``runs`` names the other run folders (fixed_points_cpp, fixed_points_embedded, simulate,
    basin); a missing entry means the sibling folder of that name.
    """
    manifest = open_run(run, partial)
    counts, valid = read_store(Path(run), ["thetadot_a", "alpha_rel", "omega0", *PE_COLUMNS],
                               partial)
    rep = Report(out=Path(out) if out is not None else Path(run) / "report")
    rep.out.mkdir(parents=True, exist_ok=True)

    ours = table6_2(valid)
    both = compare(ours)
    write_table(both, rep.out / "table6_2.csv")
    md = table6_2_markdown(both, counts)
    write_text(md + "\n", rep.out / "table6_2.md")
    write_table(status_table(counts), rep.out / "status.csv")
    write_json({"run": str(run), "counts": counts, "config_hash": manifest.get("config_hash")},
               rep.out / "summary.json")
    rep.add("Table 6.2", "μ ± σ and max of the PEs beside the thesis' printed values, with "
            "their differences", [rep.out / "table6_2.md", rep.out / "table6_2.csv"])

    zero = valid  # the figures group the theta-dot = 0 rows themselves
    if not (valid["thetadot_a"] == 0.0).any():
        rep.skipped.append(("Figures 6.1-6.5", "no valid strides with θ̇ = 0 in this run"))
    else:
        rep.add("Figure 6.1", "mean (hollow), max (filled) and σ (bars) of each PE, θ̇ = 0",
                figures.fig6_1(ours[ours.block == "thetadot_zero"], rep.out / "fig6_1"))
        by_alpha = _grouped(zero, "alpha_rel", QUANTITIES)
        rep.add("Figure 6.2", "PE of p_lo and ṗ_lo against α_rel: mean and ±σ per method",
                figures.bands(by_alpha, ("p_lo", "pdot_lo"), "α_rel [rad]",
                              "Fig. 6.2: liftoff position and velocity, θ̇ = 0",
                              rep.out / "fig6_2"))
        rep.add("Figure 6.3", "PE of p_a and z_a against α_rel: mean and ±σ per method",
                figures.bands(by_alpha, ("p_a", "z_a"), "α_rel [rad]",
                              "Fig. 6.3: apex position and height, θ̇ = 0", rep.out / "fig6_3"))
        by_w0 = _grouped(zero, "omega0", ("pdot_lo", "p_a"))
        rep.add("Figure 6.4", "PE of ṗ_lo and p_a against ω0 = sqrt(k_v/m): mean and ±σ",
                figures.bands(by_w0, ("pdot_lo", "p_a"), "ω0 [rad/s]",
                              "Fig. 6.4: against the natural frequency, θ̇ = 0",
                              rep.out / "fig6_4"))
        rep.add("Figure 6.5", "the correction with the smallest mean PE of ṗ_lo and p_a over "
                "(α_rel, ω0)", figures.fig6_5({q: _best_method(zero, q) for q in
                                               ("pdot_lo", "p_a")}, rep.out / "fig6_5"))
    run6 = fig6_6_run if fig6_6_run is not None else Path(run).parent / "fig6_6"
    _fig6_6(Path(run6), rep)
    _fig5_1(manifest, rep)
    siblings = {k: Path(run).parent / k for k in
                ("fixed_points_cpp", "fixed_points_embedded", "simulate", "basin")}
    _gait_figures(rep, {**siblings, **{k: Path(v) for k, v in (runs or {}).items()
                                       if v is not None}})
    _write_markdown(rep, manifest, md, counts)
    _write_html(rep, manifest, md, counts)
    return rep


def _header(manifest: dict, counts: dict) -> list[str]:
    thesis = thesis_numbers()
    total = sum(counts.values())
    banner = []
    if not manifest.get("complete"):
        entries = manifest.get("chunks", [])
        banner = [f"PARTIAL REPORT: the store is incomplete ({sum('sha256' in e for e in entries)}"
                  f" of {len(entries)} chunks, {total:,} of {manifest.get('points', 0):,} "
                  "points); every number below covers only the chunks that exist."]
    return banner + [f"Run: {manifest.get('points', total):,} points, config hash "
            f"{manifest.get('config_hash')}, tslip {manifest.get('tslip_version')}, git "
            f"{manifest.get('git_revision')}.",
            f"Valid: {counts.get('valid', 0):,} of {total:,} "
            f"({100 * counts.get('valid', 0) / max(total, 1):.1f} %); thesis "
            f"{thesis['valid_simulations']:,} of {thesis['total_simulations']:,} "
            f"({100 * thesis['valid_simulations'] / thesis['total_simulations']:.1f} %)."]


def _write_markdown(rep: Report, manifest: dict, md: str, counts: dict) -> None:
    lines = ["# tslip report", "", *_header(manifest, counts), "", "## Status breakdown", "",
             "| status | count | % |", "|---|---:|---:|"]
    for _, r in status_table(counts).iterrows():
        lines.append(f"| {r['status']} | {r['count']:,} | {r['percent']:.2f} |")
    lines += ["", "## Contents", ""]
    for title, what, paths in rep.items:
        links = ", ".join(f"[{p.name}]({p.name})" for p in paths)
        lines.append(f"- **{title}**: {what} ({links})")
    for title, why in rep.skipped:
        lines.append(f"- **{title}**: skipped: {why}")
    lines += ["", md.replace("# Table 6.2", "## Table 6.2", 1)]
    for title, _, paths in rep.items:
        png = [p for p in paths if p.suffix == ".png"]
        if png:
            lines += ["", f"![{title}]({png[0].name})"]
    write_text("\n".join(lines) + "\n", rep.out / "report.md")


def _write_html(rep: Report, manifest: dict, md: str, counts: dict) -> None:
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>tslip report</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
             "padding:2px 8px;text-align:right}img{max-width:100%}</style></head><body>",
             "<h1>tslip report</h1>"]
    parts += [f"<p>{html.escape(line)}</p>" for line in _header(manifest, counts)]
    parts += ["<h2>Status breakdown</h2>",
              status_table(counts).to_html(index=False, float_format="%.2f")]
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            if set(line) <= set("|-: "):
                continue
            if not in_table:
                parts.append("<table>")
                in_table = True
            parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            parts.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = min(line.count("#", 0, line.index(" ")) + 1, 4)
            parts.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
        elif line.strip():
            parts.append(f"<p>{html.escape(line.replace('**', ''))}</p>")
    if in_table:
        parts.append("</table>")
    for title, what, paths in rep.items:
        for p in paths:
            if p.suffix == ".png":
                data = base64.b64encode(p.read_bytes()).decode()
                parts += [f"<h2>{html.escape(title)}</h2><p>{html.escape(what)}</p>",
                          f"<img alt='{html.escape(title)}' src='data:image/png;base64,{data}'>"]
    for title, why in rep.skipped:
        parts.append(f"<h2>{html.escape(title)}</h2><p>Skipped: {html.escape(why)}</p>")
    parts.append("</body></html>")
    write_text("\n".join(parts), rep.out / "report.html")


def plan(cfg):
    """`tslip report` as a task (``tslip.tasks``): everything is checked before writing."""
    from omegaconf import OmegaConf

    from .plan import Plan

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("report", raw)
    run = v["run"]
    open_run(run, v["partial"])
    out = v["out"] if v["out"] is not None else run / "report"
    from .settings import writable_folder

    writable_folder("out", str(out))

    def go(progress=None):
        rep = build(run, out, None if v["fig6_6_run"] is None else Path(v["fig6_6_run"]),
                    v["runs"], v["partial"])
        return {"report": rep}

    def lines(res):
        rep = res["report"]
        return ([f"{title:<11} {', '.join(p.name for p in paths)}"
                 for title, _, paths in rep.items]
                + [f"{title:<11} skipped: {why}" for title, why in rep.skipped]
                + [f"report: {rep.out / 'report.md'} and {rep.out / 'report.html'}"])

    return Plan("report", out, go, lambda: False, lines, resolved=raw)
