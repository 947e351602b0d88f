"""The ``tslip`` command line. Thin: it parses, hands a command's overrides to its task
(``tslip.tasks``), and prints what the task returns.

Every bad input is a ``ConfigError``: one line on stderr, exit code 2, before anything is
written. A failure to write during the work (a full disk) is one line naming the path and the
reason, exit code 1. A usage error of the command line itself is one line, exit code 2.
"""

from __future__ import annotations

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


def _task(command: str, overrides, no_progress: bool = True, **options) -> None:
    """Plan ``command`` (every setting checked), run it, print its lines."""
    from . import tasks
    from .progress import default_meter

    with _bad_input_exits_2():
        plan = tasks.plan(command, overrides or [], **options)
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
    point = {"z": z, "xd": xd, "theta_deg": theta_deg, "thetadot_deg": thetadot_deg,
             "alpha_deg": alpha_deg, "kv": kv, "damping": damping, "kp": kp, "kd": kd}
    _task("stride", [f"model={model.value}", *(overrides or [])], user_overrides=overrides or [],
          point=point, points=points, out=out, as_json=as_json)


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
def control(
    overrides: Optional[list[str]] = typer.Argument(
        None, help="Hydra overrides, e.g. n_jobs=2 convergence.starts=100"),
    no_progress: bool = NO_PROGRESS,
) -> None:
    """The embedded model's controllers beside the LQR on the numerical plant (issue 11)."""
    _task("control", overrides, no_progress)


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
            from .settings import writable_file

            writable_file("--write-expected", str(write_expected))
            old = rp.check_expected(write_expected) if write_expected.exists() else None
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
