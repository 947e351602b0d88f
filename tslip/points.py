"""`tslip stride` as a task: one stride, or a table of them (``--points``), in one batch.

The inputs are the point table (``tslip.tables.POINT_SETTINGS``): model, z, xd, theta_deg,
thetadot_deg, alpha_deg, and kv, damping, kp, kd (empty: the model's value). A single stride
is a table of one row. Every cell is checked column-wise (numpy, no loop over rows) against
the table's ranges before any stride runs; the first bad cell, in row order and then column
order, is one line naming its row and column. Then the rules over a row: kv only on the
embedded model, and the apex above the touchdown height. The numerical map and the three
approximations run over all rows at once; a batch goes back out as one CSV or Parquet table
(pyarrow, both ways).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .model import MODEL_CODE, MODELS, ConfigError, Model, Tolerances
from .settings import check_value, writable_file
from .tables import EMBEDDED_ONLY, POINT_SETTINGS

INPUT_COLUMNS = tuple(POINT_SETTINGS)
NUMERIC = INPUT_COLUMNS[1:]
OPTIONAL = tuple(c for c in NUMERIC if POINT_SETTINGS[c].optional)
TABLE_SUFFIXES = (".csv", ".parquet")

_STATE6 = ("x", "z", "xd", "zd", "theta", "thetadot")
#: Nested result layout: group -> (field prefix, state names).
GROUPS = {
    "touchdown": ("td_", _STATE6),
    "bottom": ("b_", _STATE6),
    "liftoff": ("lo_", _STATE6),
    "apex": ("apex_", ("x", "z", "xd", "theta", "thetadot")),
}
SCALARS = ("t_descent", "t_bottom", "t_stance", "t_ascent", "x_toe", "compression_v",
           "compression", "td_rv", "td_thv", "lo_thv")
#: The approximations have no bottom state and no compression.
APPROX_GROUPS = {k: v for k, v in GROUPS.items() if k != "bottom"}
APPROX_SCALARS = ("t_descent", "t_bottom", "t_stance", "x_toe", "td_rv", "td_thv", "lo_thv")

# what is wrong with a cell, by code (0: nothing)
NOT_A_NUMBER, MISSING, NOT_FINITE, OUTSIDE, NOT_A_MODEL = range(1, 6)


# --- reading and checking the inputs ---------------------------------------------------------
def read_points(path: Path):
    """A points table (CSV or Parquet) as a pyarrow Table; any failure is a ``ConfigError``."""
    import pyarrow as pa

    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
        else:
            import pyarrow.csv as pcsv

            table = pcsv.read_csv(path)
    except (OSError, pa.ArrowException, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"cannot read {path}: {reason}") from None
    names = table.column_names
    repeated = sorted({c for c in names if names.count(c) > 1})
    if repeated:
        raise ConfigError(f"{path}: the points table repeats column(s) {', '.join(repeated)}")
    missing = [c for c in INPUT_COLUMNS if c not in names]
    if missing:
        raise ConfigError(f"{path}: the points table lacks column(s) {', '.join(missing)}")
    if table.num_rows == 0:
        raise ConfigError(f"{path}: the points table has no rows")
    return table


def arrow_columns(table) -> dict:
    """The input columns of a points table: model names (object array) and, per numeric
    column, (values as float64 with NaN where not a number, empty mask, not-a-number mask)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc

    def text(name: str) -> np.ndarray:
        try:
            return np.asarray(table.column(name).cast(pa.string()).to_pylist(), dtype=object)
        except pa.ArrowException:
            raise ConfigError(f"column {name} holds {table.column(name).type} values, not "
                              "numbers or text") from None

    cols = {"model": text("model")}
    for name in NUMERIC:
        col = table.column(name)
        if pa.types.is_floating(col.type) or pa.types.is_integer(col.type) \
                or pa.types.is_null(col.type):
            values = pc.fill_null(col.cast(pa.float64()), math.nan).to_numpy()
            empty = col.is_null().to_numpy(zero_copy_only=False) | np.isnan(values)
            cols[name] = (values, empty, np.zeros(len(values), dtype=bool))
            continue
        cells = text(name)
        empty = np.array([t is None or not t.strip() for t in cells], dtype=bool)
        values = np.full(len(cells), math.nan)
        number = np.zeros(len(cells), dtype=bool)
        for i in np.flatnonzero(~empty):
            try:
                values[i], number[i] = float(cells[i]), True
            except ValueError:
                pass
        cols[name] = (values, empty | (number & np.isnan(values)), ~empty & ~number)
        cols[f"{name}:text"] = cells
    return cols


def single_columns(model: str, point: dict) -> dict:
    """The columns of one stride given as options (None: not given)."""
    import numpy as np

    cols = {"model": np.array([model], dtype=object)}
    for name in NUMERIC:
        v = point.get(name)
        cols[name] = (np.array([math.nan if v is None else float(v)]), np.array([v is None]),
                      np.array([False]))
    return cols


def _cell_codes(cols: dict):
    """(n, len(INPUT_COLUMNS)) codes of what is wrong with each cell."""
    import numpy as np

    model = cols["model"]
    n = len(model)
    codes = np.zeros((n, len(INPUT_COLUMNS)), dtype=np.int8)
    for i in np.flatnonzero(~np.isin(model, MODELS)):  # rows with no known model name
        codes[i, 0] = MISSING if model[i] is None or not str(model[i]).strip() else NOT_A_MODEL
    for j, name in enumerate(NUMERIC, start=1):
        values, empty, text = cols[name]
        spec = POINT_SETTINGS[name]
        code = np.where(spec.interval.mask(values), 0, OUTSIDE)
        code = np.where(np.isfinite(values) | empty, code, NOT_FINITE)
        code = np.where(empty, 0 if spec.optional else MISSING, code)
        codes[:, j] = np.where(text, NOT_A_NUMBER, code)
    return codes


def by_row(i: int, column: str) -> str:
    """How a batch names a cell: ``row 3: xd``."""
    return f"row {i + 1}: {column}"


def by_option(i: int, column: str) -> str:
    """How a single stride names an input: ``--alpha-deg``."""
    return "--" + column.replace("_", "-")


def _cell_message(cols: dict, row: int, j: int, code: int, what: str) -> str:
    name = INPUT_COLUMNS[j]
    if code == NOT_A_MODEL:
        return f"{what} must be one of {', '.join(MODELS)}, got {cols['model'][row]!r}"
    if code == MISSING:
        return f"{what} is missing"
    if code == NOT_A_NUMBER:
        return f"{what} is not a number: {cols[f'{name}:text'][row]!r}"
    if code == NOT_FINITE:
        return f"{what} is not finite"
    try:
        check_value(what, float(cols[name][0][row]), POINT_SETTINGS[name])
    except ConfigError as exc:
        return str(exc)
    raise AssertionError((row, name))


def check_cells(cols: dict, name=by_row) -> None:
    """Refuse the first bad cell (in row order, then column order); ``name(row, column)``
    names it in the message (``by_row``, ``by_option``)."""
    import numpy as np

    codes = _cell_codes(cols)
    bad = np.flatnonzero(codes.ravel())
    if bad.size:
        row, j = divmod(int(bad[0]), codes.shape[1])
        raise ConfigError(_cell_message(cols, row, j, int(codes[row, j]),
                                        name(row, INPUT_COLUMNS[j])))


def prepare(cols: dict, models: dict[str, Model], name=by_row):
    """Check the input columns (cells, then the rules over a row); return (apex (n, 4),
    controls (n, N_CONTROLS)), SI units and radians. ``models`` maps each model name of the
    rows to its configured ``Model`` (the defaults of empty cells; the physical parameters
    are those of the first)."""
    import numpy as np

    check_cells(cols, name)
    v = {c: cols[c][0] for c in NUMERIC}
    given = {c: ~cols[c][1] for c in OPTIONAL}
    code = np.zeros(len(cols["model"]), dtype=np.int64)
    for m in MODELS:
        code[cols["model"] == m] = MODEL_CODE[m]
    for c in EMBEDDED_ONLY:
        wrong = np.flatnonzero(given[c] & (code != MODEL_CODE["embedded"]))
        if wrong.size:
            i = int(wrong[0])
            others = ", ".join(name(i, o).split(": ")[-1] for o in OPTIONAL
                               if o not in EMBEDDED_ONLY)
            raise ConfigError(f"{name(i, c)} is the embedded model's; the cpp model takes "
                              f"{others}")
    from .dynamics import C_ALPHA, CONTROLS  # the kernels load once the cells are good
    from .geometry import touchdown_com
    from .stride import controls_for

    base = next(iter(models.values()))
    theta, alpha = np.radians(v["theta_deg"]), np.radians(v["alpha_deg"])
    z_td = touchdown_com(alpha, theta, base.r0, base.d_hip)[1]
    low = np.flatnonzero(v["z"] <= z_td)
    if low.size:
        i = int(low[0])
        raise ConfigError(f"{name(i, 'z')} = {v['z'][i]:g} m is at or below the touchdown "
                          f"height {z_td[i]:.4f} m (r0 sin(alpha) + d_hip cos(theta))")
    apex = np.column_stack([v["z"], v["xd"], theta, np.radians(v["thetadot_deg"])])
    ctrl = np.empty((len(code), len(CONTROLS)))
    for m, model in models.items():
        ctrl[code == MODEL_CODE[m]] = controls_for(model, 0.0)
    ctrl[:, C_ALPHA] = alpha
    for c in OPTIONAL:
        ctrl[given[c], CONTROLS.index(c)] = v[c][given[c]]
    if "kv" in given:  # no stiffness switch: k_v after the bottom is k_v
        ctrl[given["kv"], CONTROLS.index("kv_d")] = v["kv"][given["kv"]]
    return apex, ctrl


def check_apex(model: Model, z, xd, theta, thetadot, alpha, where: str = "") -> list[float]:
    """Reject one apex state (SI units, radians) the stride cannot start from; return it."""
    point = {"z": z, "xd": xd, "theta_deg": math.degrees(theta),
             "thetadot_deg": math.degrees(thetadot), "alpha_deg": math.degrees(alpha)}
    prepare(single_columns(model.name, point), {model.name: model},
            name=lambda i, column: f"{where}{column}")
    return [z, xd, theta, thetadot]


# --- running and laying out the results ------------------------------------------------------
def run(apex, controls, model: Model, tol: Tolerances, threads: int = 1):
    """The numerical map over prepared points; returns (out, status) as ``apex_map_batch``."""
    from .stride import apex_map_batch

    return apex_map_batch(apex, controls, model.physical(), tol, threads)


def approximate_points(apex, controls, model: Model):
    """The three approximations for the embedded rows of prepared points (status -1 for cpp)."""
    import numpy as np

    from .approximation import approximate_batch
    from .dynamics import C_ALPHA, C_KV, C_MODEL

    out, status = approximate_batch(apex, controls[:, C_ALPHA], controls[:, C_KV],
                                    model.physical())
    cpp = controls[:, C_MODEL] != MODEL_CODE["embedded"]
    out[cpp] = np.nan
    status = status.astype(np.int16)
    status[cpp] = -1
    return out, status


def _clean(v: float):
    return None if not math.isfinite(v) else v


def _getter(out, method: str | None):
    """name -> column (2-D ``out``) or value (1-D) of the numerical (method None) or one
    approximate output."""
    if method is None:
        from .stride import FIELD

        return lambda name: out[..., FIELD[name]]
    from .approximation import field_index

    def get(name):
        try:
            return out[..., field_index(name)]
        except ValueError:
            return out[..., field_index(name, method)]
    return get


def _layout(method: str | None):
    return (GROUPS, SCALARS) if method is None else (APPROX_GROUPS, APPROX_SCALARS)


def nested(out_row, status: str, method: str | None = None) -> dict:
    """One stride (numerical, or approximate by ``method``) in the JSON layout of
    ``tslip stride --json``."""
    get = _getter(out_row, method)
    groups, scalars = _layout(method)
    rec: dict = {"status": status}
    for key in scalars:
        rec[key] = _clean(float(get(key)))
    for group, (prefix, names) in groups.items():
        rec[group] = {n: _clean(float(get(prefix + n))) for n in names}
    return rec


def flat(out, status, approx=None) -> dict:
    """Flat columns ``numerical_status``, ``numerical_t_stance``, ``numerical_liftoff_x`` ...

    With ``approx = (out, status)`` of ``approximate_points``, columns ``none_...``,
    ``saranli_...`` and ``arslan_...`` follow (NaN and status "-" for cpp rows).
    """
    import numpy as np

    from .approximation import APPROX_STATUS, METHODS
    from .stride import STATUS

    parts = [("numerical", None, out, np.asarray(STATUS)[status])]
    if approx is not None:
        a_out, a_status = approx
        names = np.asarray(("-", *APPROX_STATUS))[a_status + 1]
        parts += [(method, method, a_out, names) for method in METHODS]
    cols: dict = {}
    for prefix, method, values, names in parts:
        get = _getter(values, method)
        cols[f"{prefix}_status"] = names
        for column, field in _fields(prefix, method):
            cols[column] = get(field)
    return cols


def _fields(prefix: str, method: str | None):
    """(output column, field) pairs of one result in the flat layout."""
    groups, scalars = _layout(method)
    for key in scalars:
        yield f"{prefix}_{key}", key
    for group, (fp, state) in groups.items():
        for name in state:
            yield f"{prefix}_{group}_{name}", fp + name


def result_columns() -> list[str]:
    """The columns a batch appends to its input table (``flat`` with the approximations)."""
    from .methods import METHODS

    parts = [("numerical", None), *((m, m) for m in METHODS)]
    return [c for prefix, method in parts
            for c in (f"{prefix}_status", *(col for col, _ in _fields(prefix, method)))]


def check_output(table, out: Path) -> None:
    """Refuse a points table whose columns the output cannot carry: a name the results
    take, or (into CSV) values CSV has no text for (lists, structs, maps, bytes)."""
    taken = sorted(set(table.column_names) & set(result_columns()))
    if taken:
        raise ConfigError(f"the points table has column(s) {', '.join(taken)}, which the "
                          "results take; rename or drop them")
    if out.suffix == ".csv":
        odd = [f"{f.name} ({f.type})" for f in table.schema
               if not _csv_writable(table.select([f.name]))]
        if odd:
            raise ConfigError(f"column(s) {', '.join(odd)} of the points table cannot be "
                              "written as CSV; write --out as .parquet or drop them")


def _csv_writable(column) -> bool:
    """Whether pyarrow's CSV writer has text for this one-column table: it is tried on the
    first row (lists, structs, maps and bytes have none; the writer's own list of types is the
    rule, not ours)."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    kind = column.schema[0].type
    if any(test(kind) for test in (pa.types.is_binary, pa.types.is_large_binary,
                                   pa.types.is_fixed_size_binary)):
        return False  # written, but as raw bytes that need not be text
    try:
        pcsv.write_csv(column.slice(0, 1), pa.BufferOutputStream(),
                       pcsv.WriteOptions(quoting_style="needed"))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
        return False
    return True


def records(out, status, approx, model_name: str) -> dict:
    """The JSON object of one stride: the numerical result, and the approximations of an
    embedded stride."""
    from .approximation import APPROX_STATUS, METHODS
    from .stride import STATUS

    record = {"model": model_name, "numerical": nested(out[0], STATUS[int(status[0])])}
    if model_name == "embedded":
        for method in METHODS:
            record[method] = nested(approx[0][0], APPROX_STATUS[int(approx[1][0])], method)
    return record


def stride_lines(record: dict) -> list[str]:
    """A stride as the rich table `tslip stride` prints."""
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
    console = Console(width=120)
    with console.capture() as capture:
        console.print(table)
        for key in ("t_descent", "t_stance", "t_ascent", "compression_v", "compression"):
            v = num[key]
            console.print(f"{key:>14}: {'-' if v is None else f'{v:.6f}'}")
    return capture.get().rstrip("\n").splitlines()


# --- the task --------------------------------------------------------------------------------
def plan(cfg, user_overrides=(), point: dict | None = None, points: Path | None = None,
         out: Path | None = None, as_json: bool = False):
    """`tslip stride` as a task (``tslip.tasks``): one stride (``point``: the options z, xd,
    theta_deg, thetadot_deg, alpha_deg, kv, damping, kp, kd; None when not given) or the
    table ``points`` into ``out``. ``cfg`` is the composed stride config; ``user_overrides``
    the Hydra overrides, which also configure the other model of a batch."""
    from .config import model_from, plain, tolerances_from
    from .parallel import capped
    from .plan import Plan, check

    base, tol = model_from(cfg), tolerances_from(cfg)
    resolved = plain(cfg)
    if points is None:
        if out is not None:
            raise ConfigError("--out goes with --points (a table of strides)")
        point = point or {}
        if any(point.get(k) is None for k in ("z", "xd", "alpha_deg")):
            raise ConfigError("a single stride needs --z, --xd and --alpha-deg")
        cols, models = single_columns(base.name, point), {base.name: base}
    else:
        for option, path in (("--points", points), ("--out", out)):
            if path is None or path.suffix not in TABLE_SUFFIXES:
                raise ConfigError(f"{option} must name a .csv or .parquet table, got {path}")
        writable_file("--out", str(out))
        if not points.is_file():
            raise ConfigError(f"--points: no such file: {points}")
        if out.exists() and out.resolve() == points.resolve():
            raise ConfigError(f"--out {out} is the --points table: name another file")
        table = read_points(points)
        check_output(table, out)
        cols = arrow_columns(table)
        check_cells(cols)
        models = {base.name: base}
        for other in sorted(set(cols["model"]) - {base.name}):  # as configured, but for its name
            models[other] = model_from(check("stride", [*user_overrides, f"model={other}"]))
    apex, ctrl = prepare(cols, models, by_option if points is None else by_row)
    # after the checks, so that a refused run prints its one line only (no n_jobs warning)
    threads = capped(int(cfg.n_jobs)) if points is not None else 1

    def go(progress=None) -> dict:
        res, status = run(apex, ctrl, base, tol, threads)
        approx = approximate_points(apex, ctrl, base)
        if points is None:
            return {"record": records(res, status, approx, base.name)}
        import pyarrow as pa

        from .store import provenance, write_table

        result = table
        for name, column in flat(res, status, approx).items():
            result = result.append_column(name, pa.array(column))
        write_table(result, out, provenance(resolved), threads)
        return {"rows": result.num_rows}

    def lines(res: dict) -> list[str]:
        if points is not None:
            return [f"wrote {res['rows']} strides to {out}"]
        return [json.dumps(res["record"])] if as_json else stride_lines(res["record"])

    return Plan("stride", out, go, lambda: False, lines, meter="strides", resolved=resolved)
