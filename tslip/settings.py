"""Settings declared as data: one ``Spec`` per setting, one ``check`` for every table.

Every settings object of tslip (model, integrator, grid, a stride's point, sweep, fixed-point
search, gait, basin, simulate, report, reproduce) declares a table ``{key: Spec}``; the
commands' tables live in ``tslip.tables``, which loads no kernel. ``check`` walks a plain
mapping (a composed Hydra config node) against it and returns the converted values, or
raises ``ConfigError`` with a one-line message naming the key: an unknown or missing key, a
wrong type, NaN or infinity, a value outside its interval, an unknown choice, an empty list.
``TABLES`` registers every table so that one common test walks them all
(``tests/test_settings.py``), as scikit-learn's parameter constraints do.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path


class ConfigError(ValueError):
    """A configuration or input value that cannot be used; reported as one line, exit code 2."""


@dataclass(frozen=True)
class Interval:
    """A real interval constraint on one parameter."""

    low: float = -math.inf
    high: float = math.inf
    closed_low: bool = True
    closed_high: bool = True

    def contains(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        lo_ok = v >= self.low if self.closed_low else v > self.low
        hi_ok = v <= self.high if self.closed_high else v < self.high
        return lo_ok and hi_ok

    def mask(self, values):
        """Element-wise ``contains`` of a numpy array (False for NaN and infinities)."""
        import numpy as np

        v = np.asarray(values, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            lo_ok = v >= self.low if self.closed_low else v > self.low
            hi_ok = v <= self.high if self.closed_high else v < self.high
        return np.isfinite(v) & lo_ok & hi_ok

    def describe(self) -> str:
        lo = "[" if self.closed_low else "("
        hi = "]" if self.closed_high and math.isfinite(self.high) else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


POSITIVE = Interval(0.0, math.inf, closed_low=False)
NON_NEGATIVE = Interval(0.0, math.inf)
REAL = Interval(-1e300, 1e300)

KINDS = ("real", "whole", "flag", "choice", "subset", "text", "out", "file", "dir", "vector",
         "axis", "group", "mapping", "overrides")


@dataclass(frozen=True)
class Spec:
    """One setting: its kind, its allowed values, unit and meaning.

    kind: real (a number in ``interval``), whole (an integer in ``interval``), flag (true or
    false), choice (one of ``choices``), subset (a list of distinct ``choices``, possibly
    empty; a number is read as its shortest decimal, so ``[6.3]`` means ``"6.3"``), text (a
    non-empty string), out (a folder that can be written), file / dir (an existing, readable
    file or folder), vector (``length`` numbers in ``interval``), axis (a grid axis:
    start/stop/step or values, at most ``max_count`` of them, in ``interval``), group (a nested
    ``table``), mapping (any names, each value a group of ``table``), overrides (a list of
    Hydra overrides).
    """

    kind: str
    interval: Interval = REAL
    unit: str = ""
    choices: tuple = ()
    optional: bool = False  # None (YAML null) is allowed and kept
    table: Mapping | None = None
    length: int | None = None
    max_count: int = 10_000_000
    help: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown setting kind {self.kind!r}")


def real(low=-1e300, high=1e300, unit="", closed_low=True, closed_high=True, **kw) -> Spec:
    return Spec("real", Interval(low, high, closed_low, closed_high), unit, **kw)


def positive(unit="", high=1e300, **kw) -> Spec:
    return Spec("real", Interval(0.0, high, closed_low=False), unit, **kw)


def whole(low=0, high=2**62, unit="", **kw) -> Spec:
    return Spec("whole", Interval(low, high), unit, **kw)


def flag(**kw) -> Spec:
    return Spec("flag", **kw)


def choice(*choices, **kw) -> Spec:
    return Spec("choice", choices=tuple(choices), **kw)


def subset(*choices, **kw) -> Spec:
    return Spec("subset", choices=tuple(choices), **kw)


def text(**kw) -> Spec:
    return Spec("text", **kw)


def group(table: Mapping, **kw) -> Spec:
    return Spec("group", table=table, **kw)


def mapping(table: Mapping, **kw) -> Spec:
    return Spec("mapping", table=table, **kw)


def vector(length: int, interval: Interval = REAL, unit="", **kw) -> Spec:
    return Spec("vector", interval, unit, length=length, **kw)


def axis(interval: Interval, unit="", max_count=10_000_000, **kw) -> Spec:
    return Spec("axis", interval, unit, max_count=max_count, **kw)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def finite_number(v) -> bool:
    """A number (not a flag) that is a finite float (an integer beyond any float is not)."""
    try:
        return _is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def whole_number(v) -> bool:
    """An int that is not a flag."""
    return isinstance(v, int) and not isinstance(v, bool)


def _number(where: str, v, spec: Spec) -> float:
    if not _is_number(v):
        raise ConfigError(f"{where} must be a number, got {v!r}")
    try:
        v = float(v)
    except OverflowError:  # an integer beyond any float
        raise ConfigError(f"{where} is too large ({len(str(v))} digits)") from None
    if not spec.interval.contains(v):
        unit = f" {spec.unit}" if spec.unit else ""
        raise ConfigError(f"{where} = {v:g}{unit} is outside its allowed range "
                          f"{spec.interval.describe()}")
    return v


def axis_values(where: str, spec, interval: Interval, unit: str = "",
                max_count: int = 10_000_000) -> tuple[float, ...]:
    """Values of a range given as {start, stop, step} or {values: [...]} (or a list).

    The count of a start/stop/step range is computed before any value is made, so a range of
    a billion values is refused, not built.
    """
    if isinstance(spec, Mapping) and set(spec) == {"values"}:
        spec = spec["values"]
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"start", "stop", "step"}
        if unknown or len(spec) != 3:
            raise ConfigError(f"{where} needs start, stop and step, or values "
                              f"(got {', '.join(sorted(map(str, spec)))})")
        start, stop, step = (spec[k] for k in ("start", "stop", "step"))
        if not all(finite_number(v) for v in (start, stop, step)):
            raise ConfigError(f"{where}: start, stop and step must be finite numbers")
        if not step > 0:
            raise ConfigError(f"{where}.step must be positive, got {step:g}")
        if stop < start:
            raise ConfigError(f"{where} is inverted: stop {stop:g} < start {start:g}")
        count = _range_count(start, stop, step)
        if count > max_count:
            raise ConfigError(f"{where} has {count:,} values, more than the {max_count:,} "
                              f"allowed: use a larger step")
        values = [round(start + i * step, 12) for i in range(count)]
    elif isinstance(spec, (list, tuple)):
        if not all(finite_number(v) for v in spec):
            raise ConfigError(f"{where}: values must be finite numbers, got "
                              f"{list(spec)!r:.200}")
        values = [float(v) for v in spec]
        if len(values) > max_count:
            raise ConfigError(f"{where} has {len(values):,} values, more than {max_count:,}")
    else:
        raise ConfigError(f"{where} must be start/stop/step or a list of values")
    if not values:
        raise ConfigError(f"{where} is empty")
    if len(set(values)) != len(values):
        raise ConfigError(f"{where} repeats a value")
    for v in values:
        if not interval.contains(v):
            u = f" {unit}" if unit else ""
            raise ConfigError(f"{where} value {v:g}{u} is outside {interval.describe()}")
    return tuple(values)


def axis_count(spec) -> int:
    """The number of values of an axis spec (already checked), without making them."""
    if isinstance(spec, Mapping) and set(spec) == {"values"}:
        spec = spec["values"]
    if isinstance(spec, Mapping):
        return _range_count(spec["start"], spec["stop"], spec["step"])
    return len(spec)


def _range_count(start: float, stop: float, step: float) -> int:
    """Values of start:step:stop; a stop within round-off of a value counts it (the slack is
    the rounding error of stop - start, in steps)."""
    slack = 1e-9 + 8 * 2.0**-52 * max(abs(start), abs(stop)) / step
    steps = (stop - start) / step + slack
    # a step so small that the count overflows a float has more values than any cap allows
    return math.floor(steps) + 1 if math.isfinite(steps) else sys.maxsize


def speed_sequence(where: str, value) -> tuple[float, ...]:
    """Speeds (m/s) written as "3 4 5 4" or "3,4,5,4": finite, in (0, 50], at most 1000 (the
    one reading of ``xd_sequence``, for its checks, its stride counts and its runs)."""
    import re

    parts = [p for p in re.split(r"[,\s]+", str(value).strip()) if p]
    try:
        speeds = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"{where} must be speeds in m/s like \"3 4 5 4\", got {value!r}") \
            from None
    if not 1 <= len(speeds) <= 1000 or not all(0.0 < v <= 50.0 for v in speeds):
        raise ConfigError(f"{where} must hold 1 to 1000 speeds in (0, 50] m/s, got {value!r}")
    return speeds


def writable_folder(where: str, value) -> Path:
    """An output folder that exists as a folder, or that can be created; checked before work.

    The check makes (and removes at once) a probe folder in the nearest existing ancestor, so
    that what stops a write (permissions, a read-only or special file system, a full inode
    table) is found before any work, whoever runs it (root passes every permission check).
    """
    if not isinstance(value, str) or not value.strip() or value.strip().lower() in ("null",
                                                                                     "none"):
        raise ConfigError(f"{where} must name a folder, got {value!r}")
    path = Path(value)
    if _exists(where, path, "folder") and not path.is_dir():
        raise ConfigError(f"{where}: {path} exists and is not a folder")
    probe, below = path, []
    while not probe.exists():
        if probe.is_symlink():  # a link to nothing: making the folder there would fail
            raise ConfigError(f"{where}: {probe} is a link to {os.readlink(probe)}, which does "
                              "not exist")
        if probe.parent == probe:
            break
        below.append(probe.name)
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ConfigError(f"{where}: {path} cannot be made, {probe} is a file")
    _name_lengths(where, probe, below)
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".tslip-probe-", dir=probe))
    except OSError as exc:
        raise ConfigError(f"{where}: {probe} is not writable ({exc.strerror or exc})") from None
    return path


def _exists(where: str, path: Path, what: str) -> bool:
    """Whether ``path`` exists; a path the file system cannot even look up (a name longer
    than it takes, say) is a ``ConfigError``."""
    try:
        return path.exists()
    except OSError as exc:
        raise ConfigError(f"{where}: {str(path)[:80]} cannot be a {what} "
                          f"({exc.strerror or exc})") from None


def _name_lengths(where: str, existing: Path, names: list[str]) -> None:
    """Refuse folder names below ``existing`` that its file system cannot hold."""
    try:
        name_max = os.pathconf(existing, "PC_NAME_MAX")
        path_max = os.pathconf(existing, "PC_PATH_MAX")
    except (OSError, ValueError):
        return
    for name in names:
        if len(os.fsencode(name)) > name_max:
            raise ConfigError(f"{where}: the name {name[:40]}... is longer than the "
                              f"{name_max} bytes a name may have there")
    full = Path(os.path.abspath(existing), *reversed(names))
    if len(os.fsencode(str(full))) >= path_max:
        raise ConfigError(f"{where}: {str(full)[:60]}... is longer than the {path_max} bytes "
                          "a path may have")


def writable_file(where: str, value) -> Path:
    """An output file: not an existing folder, in a folder that exists or can be made."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{where} must name a file, got {value!r}")
    path = Path(value)
    writable_folder(where, str(path.parent))
    if _exists(where, path, "file") and path.is_dir():
        raise ConfigError(f"{where}: {path} is a folder, not a file")
    return path


def _existing(where: str, value, kind: str) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{where} must name a {kind}, got {value!r}")
    path = Path(value)
    ok = path.is_file() if kind == "file" else path.is_dir()
    if not ok:
        raise ConfigError(f"{where}: no such {kind}: {path}")
    if not os.access(path, os.R_OK | (os.X_OK if kind == "dir" else 0)):
        raise ConfigError(f"{where}: {path} is not readable")
    return path


def check_value(where: str, value, spec: Spec):
    """One value against its spec; returns it converted (floats, ints, tuples, dicts)."""
    if value is None:
        if spec.optional:
            return None
        raise ConfigError(f"{where} must be set (got null)")
    kind = spec.kind
    if kind == "real":
        return _number(where, value, spec)
    if kind == "whole":
        if not _is_number(value) or (isinstance(value, float) and not value.is_integer()):
            raise ConfigError(f"{where} must be a whole number, got {value!r}")
        return int(_number(where, value, spec))
    if kind == "flag":
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if kind == "choice":
        if value not in spec.choices:
            raise ConfigError(f"{where} must be one of {', '.join(map(str, spec.choices))}, "
                              f"got {value!r}")
        return value
    if kind == "subset":
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list of {', '.join(spec.choices)}, "
                              f"got {value!r}")
        names = [repr(float(v)) if _is_number(v) else v for v in value]
        wrong = [v for v, name in zip(value, names) if name not in spec.choices]
        if wrong or len(set(names)) != len(names):
            problem = f"{wrong[0]!r} is none of" if wrong else "repeats one of"
            raise ConfigError(f"{where}: {problem} {', '.join(spec.choices)}")
        return tuple(names)
    if kind == "text":
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{where} must be a non-empty text, got {value!r}")
        return value
    if kind == "out":
        return writable_folder(where, value)
    if kind in ("file", "dir"):
        return _existing(where, value, kind)
    if kind == "vector":
        if not isinstance(value, (list, tuple)) or len(value) != spec.length:
            raise ConfigError(f"{where} must be a list of {spec.length} numbers, got {value!r}")
        return tuple(_number(f"{where}[{i}]", v, spec) for i, v in enumerate(value))
    if kind == "axis":
        return axis_values(where, value, spec.interval, spec.unit, spec.max_count)
    if kind == "group":
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where} must be a group of settings, got {value!r}")
        return check(value, spec.table, where)
    if kind == "mapping":
        if not isinstance(value, Mapping) or not value:
            raise ConfigError(f"{where} must be a non-empty group of named entries")
        return {str(k): check(v, spec.table, f"{where}.{k}") if isinstance(v, Mapping)
                else check_value(f"{where}.{k}", v, Spec("group", table=spec.table))
                for k, v in value.items()}
    if kind == "overrides":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where} must be a list of overrides like key=value")
        return tuple(value)
    raise AssertionError(kind)


def check(node: Mapping, table: Mapping, where: str = "") -> dict:
    """Check a mapping against a table, then the cross rules of a registered table (wherever
    it is nested); returns the converted values in table order."""
    if not isinstance(node, Mapping):
        raise ConfigError(f"{where or 'config'} must be a group of settings")
    prefix = f"{where}." if where else ""
    unknown = sorted(str(k) for k in node if k not in table)
    if unknown:
        raise ConfigError(f"unknown setting(s) {', '.join(prefix + k for k in unknown)} "
                          f"(known: {', '.join(table)})")
    missing = [k for k, spec in table.items() if k not in node and not spec.optional]
    if missing:
        raise ConfigError(f"missing setting(s) {', '.join(prefix + k for k in missing)}")
    values = {k: check_value(prefix + k, node.get(k), spec) for k, spec in table.items()}
    for rule in _CROSS.get(id(table), ()):
        message = rule(values)
        if message:
            raise ConfigError(message)
    return values


@dataclass(frozen=True)
class Table:
    """A registered table: its specs, and the config node that holds its defaults."""

    name: str
    specs: Mapping
    config: str | None = None  # primary config whose node holds a valid example
    node: str = ""             # dotted path of that node inside the composed config
    cross: tuple[Callable[[dict], str | None], ...] = field(default=())
    example: Mapping | None = None  # a valid example, for a table no config holds


#: Every settings table of tslip, for the common test (filled by the modules declaring them).
TABLES: dict[str, Table] = {}
_CROSS: dict[int, tuple] = {}  # id(specs) -> cross rules, so that a nested table keeps them


def register(name: str, specs: Mapping, config: str | None = None, node: str = "",
             cross=(), example: Mapping | None = None) -> Mapping:
    """Register ``specs`` as table ``name``; returns it unchanged.

    ``cross`` holds rules over the checked values, each returning an error message or None
    (or raising ``ConfigError``).
    """
    TABLES[name] = Table(name, specs, config, node, tuple(cross), example)
    _CROSS[id(specs)] = tuple(cross)
    return specs


def check_table(name: str, node: Mapping, where: str | None = None) -> dict:
    """``check`` against registered table ``name`` (and its cross rules)."""
    table = TABLES[name] if name in TABLES else all_tables()[name]
    return check(node, table.specs, name if where is None else where)


#: The modules that declare tables (imported by ``all_tables`` for the common test).
DECLARING = ("tslip.model", "tslip.grid", "tslip.tables", "tslip.reproduce")


def all_tables() -> dict[str, Table]:
    """Every registered table, after importing every module that declares one."""
    import importlib

    for module in DECLARING:
        importlib.import_module(module)
    return dict(TABLES)
