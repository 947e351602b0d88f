"""The ``tslip`` command line. Thin: it parses, hands a command's overrides to its task
(``tslip.tasks``), and prints what the task returns.

Every bad input is a ``ConfigError``: one line on stderr, exit code 2, before anything is
written. A failure to write during the work (a full disk) is one line naming the path and the
reason, exit code 1. A usage error of the command line itself is one line, exit code 2.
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

from .settings import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,
                  help="Trunk-SLIP running model: strides, sweeps and the thesis' results.")


class ModelName(str, Enum):
    cpp = "cpp"
    embedded = "embedded"


def _fail(message: str, code: int) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=code)


@contextmanager
def _bad_input_exits_2():
    """Bad input (a ``ConfigError``) is one line and exit 2; a failed write is exit 1."""
    try:
        yield
    except ConfigError as exc:
        _fail(str(exc), 2)
    except OSError as exc:
        where = exc.filename or "output"
        _fail(f"cannot write {where}: {exc.strerror or exc}", 1)


def _task(command: str, overrides, no_progress: bool = True) -> None:
    """Plan ``command`` (every setting checked), run it, print its lines."""
    from . import tasks
    from .progress import default_meter

    with _bad_input_exits_2():
        plan = tasks.plan(command, overrides or [])
        result = plan.run(default_meter(not no_progress, plan.meter))
    for line in plan.lines(result):
        typer.echo(line)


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
        from omegaconf import OmegaConf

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


NO_PROGRESS = typer.Option(False, "--no-progress", help="No progress bar.")


@app.command()
def sweep(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. grid=table6_1 n_jobs=2 out=results/table6_1"),
    no_progress: bool = NO_PROGRESS,
) -> None:
    """Sweep a grid: numerical ground truth and the approximations, into Parquet."""
    _task("sweep", overrides, no_progress)


@app.command("fixed-points")
def fixed_points(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. model=embedded search.theta_deg.values=[-5,0,5]"),
    no_progress: bool = NO_PROGRESS,
) -> None:
    """Fixed points of the numerical apex map, their Jacobians and eigenvalues."""
    _task("fixed-points", overrides, no_progress)


@app.command()
def simulate(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. x0.theta_deg=10 strides=40"),
) -> None:
    """A closed-loop run under the gait controller; apexes and Fig. 3.8."""
    _task("simulate", overrides)


@app.command()
def basin(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. n_jobs=2 z.step=0.05"),
    no_progress: bool = NO_PROGRESS,
) -> None:
    """Basins of attraction of the gait controller (Fig. 3.9 a-c)."""
    _task("basin", overrides, no_progress)


@app.command("mass-sweep")
def mass_sweep(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. n_jobs=2 masses.values=[10,80] grid.z.step=0.5"),
    no_progress: bool = NO_PROGRESS,
) -> None:
    """The valid fraction of a Table 6.1 subgrid against the body mass (report section)."""
    _task("mass-sweep", overrides, no_progress)


@app.command()
def report(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. run=results/table6_1"),
    partial: bool = typer.Option(False, "--partial",
                                 help="Report an incomplete store, under a banner."),
) -> None:
    """Table 6.2 and the figures of a sweep's store, beside the thesis."""
    _task("report", [*(overrides or []), *(["partial=true"] if partial else [])])


@app.command()
def reproduce(
    overrides: Optional[list[str]] = typer.Argument(None, help="e.g. preset=ci or preset=full"),
    expect: Optional[Path] = typer.Option(
        None, help="Compare the headline numbers with this expected.json; exit 1 on a move."),
    write_expected: Optional[Path] = typer.Option(
        None, help="Write the headline numbers as a new expected.json (a reviewed change)."),
) -> None:
    """Rebuild the thesis' results: every stage of a preset, then the report."""
    from . import config
    from . import reproduce as rp

    with _bad_input_exits_2():
        expected = rp.check_expected(expect)
        if write_expected is not None:
            from .settings import writable_folder

            writable_folder("--write-expected", str(write_expected.parent))
            old = rp.check_expected(write_expected) if write_expected.is_file() else None
        root, plans = rp.plan_stages(config.compose("reproduce", overrides or []))
        root, numbers, _ = rp.reproduce(root, plans, typer.echo)
        for line in rp.summary_lines(root, numbers):
            typer.echo(line)
        if write_expected is not None:
            from .store import write_json

            write_json(rp.expected_from(numbers, old), write_expected)
            typer.echo(f"wrote {write_expected}")
    if expected is not None:
        moved = rp.compare(numbers, expected)
        if moved:
            typer.echo(f"\nheadline numbers moved against {expect}:", err=True)
            for line in moved:
                typer.echo(f"  {line}", err=True)
            raise typer.Exit(code=1)
        typer.echo(f"headline numbers match {expect}")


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


def run() -> None:
    """The console entry: a usage error of the command line is one line and exit code 2."""
    usage_error = typer.BadParameter.__mro__[1]  # click's UsageError (typer may vendor click)
    try:
        code = app(prog_name="tslip", standalone_mode=False)
    except usage_error as exc:
        if "NoArgsIsHelp" in type(exc).__name__:  # `tslip` alone prints its help
            typer.echo(exc.ctx.get_help() if exc.ctx else "")
            sys.exit(0)
        command = exc.ctx.command_path if exc.ctx else "tslip"
        typer.echo(f"error: {exc.format_message()} (see {command} --help)", err=True)
        sys.exit(2)
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    run()
