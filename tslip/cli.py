"""The ``tslip`` command line. Thin: it parses, composes configs and hands over.

Every bad input is a ``ConfigError``, printed as one line with exit code 2 before any work.
"""

from __future__ import annotations

import json
import math
import sys
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Optional

import typer
from omegaconf import OmegaConf

from .model import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Trunk-SLIP running model: strides, sweeps and the thesis' results.")


class ModelName(str, Enum):
    cpp = "cpp"
    embedded = "embedded"


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(code=2)


@contextmanager
def _bad_input_exits_2():
    """Bad input (a ``ConfigError``) becomes one line on stderr and exit code 2."""
    try:
        yield
    except ConfigError as exc:
        _fail(exc)


@app.callback()
def main() -> None:
    """Trunk-SLIP running model: strides, sweeps and the thesis' results."""


@app.command()
def stride(
    overrides: Optional[list[str]] = typer.Argument(None, help="Hydra overrides, e.g. model.m=70"),
    model: ModelName = typer.Option(ModelName.embedded, help="Stance model."),
    z: Optional[float] = typer.Option(None, help="Apex height z [m]."),
    xd: Optional[float] = typer.Option(None, help="Apex forward speed [m/s]."),
    theta_deg: float = typer.Option(0.0, help="Apex pitch [deg]."),
    thetadot_deg: float = typer.Option(0.0, help="Apex pitch rate [deg/s]."),
    alpha_deg: Optional[float] = typer.Option(None, help="Touchdown leg angle [deg]."),
    kv: Optional[float] = typer.Option(None, help="Virtual stiffness k_v [N/m] (embedded)."),
    damping: Optional[float] = typer.Option(None, help="Leg damping d [N s/m] (cpp)."),
    kp: Optional[float] = typer.Option(None, help="PD pitch gain Kp [N m/rad]."),
    kd: Optional[float] = typer.Option(None, help="PD pitch gain Kd [N m s/rad]."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    points: Optional[Path] = typer.Option(None, help="Batch input table (.csv or .parquet)."),
    out: Optional[Path] = typer.Option(None, help="Batch output table (.csv or .parquet)."),
) -> None:
    """One stride of the numerical apex-to-apex map, or a table of them (--points/--out)."""
    from . import config
    from . import points as pts
    from .store import provenance, read_table, write_table

    with _bad_input_exits_2():
        cfg = config.compose("stride", [f"model={model.value}", *(overrides or [])])
        base = config.model_from(cfg)
        tol = config.tolerances_from(cfg)
        if points is not None:
            if out is None or out.suffix not in (".csv", ".parquet"):
                raise ConfigError("--points needs --out ending in .csv or .parquet")
            if not points.is_file():
                raise ConfigError(f"no such points file: {points}")
            try:
                frame = read_table(points)
            except Exception as exc:
                raise ConfigError(f"cannot read {points}: {exc}") from None
            models = {base.name: base}
            other = "cpp" if base.name == "embedded" else "embedded"
            models[other] = config.model_from(
                config.compose("stride", [f"model={other}", *(overrides or [])]))
            apex, ctrl = pts.prepare(frame, models)
        else:
            if z is None or xd is None or alpha_deg is None:
                raise ConfigError("a single stride needs --z, --xd and --alpha-deg")
            from dataclasses import replace

            if kv is not None and base.name == "cpp":
                raise ConfigError("--kv is the embedded model's virtual stiffness; the cpp "
                                  "model takes --damping, --kp and --kd")
            given = {"kv": kv, "damping": damping, "kp": kp, "kd": kd}
            base = replace(base, **{k: v for k, v in given.items() if v is not None})
            alpha = math.radians(alpha_deg)
            apex = [pts.check_apex(base, z, xd, math.radians(theta_deg),
                                   math.radians(thetadot_deg), alpha)]
            from .stride import controls_for

            ctrl = controls_for(base, alpha)[None, :]

    import numpy as np

    apex = np.asarray(apex, dtype=float)
    res, status = pts.run(apex, ctrl, base, tol)
    approx = pts.approximate_points(apex, ctrl, base)
    if points is not None:
        table = frame.reset_index(drop=True).join(pts.flat(res, status, approx))
        meta = provenance(OmegaConf.to_container(cfg, resolve=True))
        write_table(table, out, meta)
        typer.echo(f"wrote {len(table)} strides to {out}")
        return
    record = {"model": base.name, "numerical": pts.nested(res[0], status[0])}
    if base.name == "embedded":
        for method in pts.METHODS:
            record[method] = pts.nested_approx(approx[0][0], approx[1][0], method)
    if as_json:
        typer.echo(json.dumps(record))
        return
    _print_stride(record)


@app.command()
def sweep(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. grid=table6_1 n_jobs=2 out=results/table6_1"),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
) -> None:
    """Sweep a grid: numerical ground truth and the three approximations, into Parquet."""
    from . import config
    from .progress import default_meter
    from .sweep import run_sweep, settings_from

    with _bad_input_exits_2():
        settings = settings_from(config.compose("sweep", overrides or []))
        summary = run_sweep(settings, default_meter(not no_progress, "sweep"))
    _print_summary(settings.out, summary)


@app.command("fixed-points")
def fixed_points(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. model=embedded search.theta_deg.values=[-5,0,5]"),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
) -> None:
    """Fixed points of the numerical apex map, their Jacobians and eigenvalues."""
    from . import config
    from .fixed_points import run_search, search_from
    from .progress import default_meter

    with _bad_input_exits_2():
        cfg = config.compose("fixed_points", overrides or [])
        search, raw = search_from(cfg)
        n_jobs, out = config.jobs_and_out(raw)
        summary = run_search(search, raw, out, n_jobs, default_meter(not no_progress, "alpha"))
    typer.echo(f"fixed points in {out}: {summary['fixed_points']:,} found in "
               f"{summary['wall_time_s']:.1f} s; min lambda_max of the (z, xdot) block "
               f"{summary['min_lambda_max_zx']}, of the full Jacobian {summary['min_lambda_max']}")


@app.command()
def simulate(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. x0.theta_deg=10 strides=40"),
) -> None:
    """A closed-loop run under the PD + LQR gait controller; apexes and Fig. 3.8."""
    from . import config
    from .simulation import run_simulate

    with _bad_input_exits_2():
        res = run_simulate(config.compose("simulate", overrides or []))
    xs = ", ".join(f"{v:.4f}" for v in res["x_star"])
    typer.echo(f"{res['strides']} strides ({'completed' if res['completed'] else 'FAILED'}) "
               f"to X* = ({xs}); within 1 % from stride {res['first_within_1pct']}, final "
               f"error {100 * res['final_error']:.3f} %; wrote {res['out']}")


@app.command()
def basin(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. n_jobs=2 z.step=0.05"),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
) -> None:
    """Basins of attraction of the gait controller (Fig. 3.9 a-c)."""
    from . import config
    from .basin import basin_from, draw, run_basin
    from .progress import default_meter

    with _bad_input_exits_2():
        cfg = config.compose("basin", overrides or [])
        study, gait_cfg, raw = basin_from(cfg)
        n_jobs, out = config.jobs_and_out(raw)
        summary, gait = run_basin(study, gait_cfg, raw, out, n_jobs,
                                  default_meter(not no_progress, "chunks"))
        paths = draw(study, gait, out, int(raw["examples"]))
    for case, n in summary["stable"].items():
        typer.echo(f"case {case}: {n:,} of {summary['points'] // len(summary['stable']):,} "
                   f"initial states stable")
    typer.echo(f"basin in {out} ({summary['wall_time_s']:.1f} s): {', '.join(map(str, paths))}")


@app.command()
def report(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. run=results/table6_1"),
) -> None:
    """Table 6.2 and Figures 5.1, 6.1-6.6 of a sweep's store, beside the thesis."""
    from . import config
    from .report import build

    with _bad_input_exits_2():
        cfg = config.compose("report", overrides or [])
        run_dir = Path(str(cfg.run))
        rep = build(run_dir, None if cfg.out is None else Path(str(cfg.out)),
                    None if cfg.fig6_6_run is None else Path(str(cfg.fig6_6_run)),
                    {k: cfg.runs[k] for k in cfg.runs})
    for title, _, paths in rep.items:
        typer.echo(f"{title:<11} {', '.join(p.name for p in paths)}")
    for title, why in rep.skipped:
        typer.echo(f"{title:<11} skipped: {why}")
    typer.echo(f"report: {rep.out / 'report.md'} and {rep.out / 'report.html'}")


@app.command()
def reproduce(
    overrides: Optional[list[str]] = typer.Argument(None, help="e.g. preset=ci or preset=full"),
    expect: Optional[Path] = typer.Option(
        None, help="Compare the headline numbers with this expected.json; exit 1 on a move."),
    write_expected: Optional[Path] = typer.Option(
        None, help="Write the headline numbers as a new expected.json (a reviewed change)."),
) -> None:
    """Rebuild the thesis' results: sweep, fixed points, control, basin, then the report."""
    import json

    from . import config
    from .reproduce import compare, summary_lines
    from .reproduce import reproduce as run

    with _bad_input_exits_2():
        if expect is not None and not expect.is_file():
            raise ConfigError(f"no such expected file: {expect}")
        root, numbers, _ = run(config.compose("reproduce", overrides or []), typer.echo)
    for line in summary_lines(root, numbers):
        typer.echo(line)
    if write_expected is not None:
        from .reproduce import expected_from
        from .store import write_json

        old = json.loads(write_expected.read_text()) if write_expected.is_file() else None
        write_json(expected_from(numbers, old), write_expected)
        typer.echo(f"wrote {write_expected}")
    if expect is not None:
        moved = compare(numbers, json.loads(expect.read_text()))
        if moved:
            typer.echo(f"\nheadline numbers moved against {expect}:", err=True)
            for line in moved:
                typer.echo(f"  {line}", err=True)
            raise typer.Exit(code=1)
        typer.echo(f"headline numbers match {expect}")


def _print_summary(out: Path, summary: dict) -> None:
    typer.echo(f"sweep in {out}: {summary['points']:,} points, {summary['valid']:,} valid, "
               f"{summary['computed_points']:,} computed in {summary['wall_time_s']:.1f} s")
    for name, count in summary["status_counts"].items():
        if count:
            typer.echo(f"  {name:<22} {count:>10,}")


def _print_stride(record: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    num = record["numerical"]
    table = Table(title=f"{record['model']} stride: {num['status']}")
    table.add_column("event")
    names = ("x", "z", "xd", "zd", "theta", "thetadot")
    for n in names:
        table.add_column(n, justify="right")
    rows = [(g, num[g]) for g in ("touchdown", "bottom", "liftoff", "apex")]
    for method in ("none", "saranli", "arslan"):
        if method in record:
            rows += [(f"{g} ({method})", record[method][g]) for g in ("liftoff", "apex")]
    for label, vals in rows:
        table.add_row(label, *("" if vals.get(n) is None else f"{vals[n]:.6f}" for n in names))
    console = Console()
    console.print(table)
    for key in ("t_descent", "t_stance", "t_ascent", "compression_v", "compression"):
        v = num[key]
        console.print(f"{key:>14}: {'-' if v is None else f'{v:.6f}'}")


def run() -> None:  # pragma: no cover - console entry
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
