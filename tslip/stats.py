"""Statistics of a sweep's store, streamed chunk by chunk (the middle part of the report).

The report never holds the store in memory. ``sweep_stats`` reads only the columns it needs,
one verified chunk at a time (``RunFolder.scan``, a reader thread ahead of the arithmetic),
and folds each chunk into accumulators whose size depends on the grid's axes, not on its
rows, so peak memory stays flat as the store grows:

- ``Grouped``: count, mean, sum of squared deviations (merged chunk by chunk with Chan's
  formula, exact to round-off) and max of k columns per group of key values;
- ``Histogram``: counts of k columns in log-spaced bins, for quantiles;
- status counts under each validity reading (``tslip.prediction.readings``), recomputed from
  the store's status columns, so any reading's count comes from the same store.

Everything below is arithmetic on columns; the rendering lives in ``tslip.report``.
"""

from __future__ import annotations

import math
import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .methods import METHODS
from .prediction import (
    CODE,
    QUANTITIES,
    STATUS_COLUMNS,
    SWEEP_STATUS,
    Labels,
    Validity,
    approximation_rules,
    status_codes,
)
from .settings import ConfigError

PE_COLUMNS = [f"pe_{q}_{m}" for q in QUANTITIES for m in METHODS]
#: The PEs drawn against alpha_rel and omega0 (Figs. 6.2-6.5).
PLANE_COLUMNS = [f"pe_{q}_{m}" for q in ("p_lo", "pdot_lo", "p_a", "z_a") for m in METHODS]
#: Table 6.2's blocks: key -> label, and the theta-dot test that selects each.
BLOCKS = {"thetadot_zero": "θ̇ = 0", "thetadot_nonzero": "θ̇ ≠ 0"}
#: What recomputing the approximation under the other touchdown reading needs (besides
#: the key axes).
ALT_INPUTS = ("alpha", "num_lo_x", "num_lo_z", "num_lo_xd", "num_lo_zd",
              "num_apex_x", "num_apex_xd", "num_apex_thetadot", "num_t_stance")


def z_bands(z_values) -> tuple[float, ...]:
    """Edges (m) of the "where the valid set lies" table's apex bands: whole metres from
    below the lowest apex to above the highest, [low, high), the last closed."""
    z = np.asarray(z_values, dtype=np.float64)
    edges = np.arange(math.floor(z.min()), math.ceil(z.max()) + 1.0)
    if len(edges) < 2:
        edges = np.array([edges[0], edges[0] + 1.0])
    edges[-1] += 1e-9
    return tuple(float(e) for e in edges)
#: Rows folded in at once: chunks are read (and verified) one by one, then joined into
#: batches of at least this many rows (two chunks of the full grid), which halves the
#: arithmetic's calls while memory stays bounded by a few batches.
BATCH_ROWS = 32_768
#: Threads folding batches into partial statistics at once.
FOLD_THREADS = 2
#: Histogram bins of the PEs (%): 0, then BINS_PER_DECADE per decade from 1e-6 to 1e4.
BINS_PER_DECADE = 200
PE_EDGES = np.concatenate([[0.0], np.logspace(-6, 4, 10 * BINS_PER_DECADE + 1)])


def _nan_merge(na, ma, m2a, nb, mb, m2b):
    """Chan's pairwise merge of (count, mean, M2); empty sides are ignored."""
    n = na + nb
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = np.where(nb > 0, mb, 0.0) - np.where(na > 0, ma, 0.0)
        mean = np.where(na > 0, ma, 0.0) + delta * np.where(n > 0, nb / n, 0.0)
        m2 = (np.where(na > 0, m2a, 0.0) + np.where(nb > 0, m2b, 0.0)
              + delta * delta * np.where(n > 0, na * nb / n, 0.0))
    return n, np.where(n > 0, mean, np.nan), np.where(n > 0, m2, np.nan)


class Grouped:
    """Count, mean, M2 and max of ``columns`` per group of key values, merged as chunks come.

    Dense: the accumulators are arrays over every combination of the key values seen so far
    (each key axis a sorted array that grows when a new value appears), so folding a batch in
    is a few array operations whatever the number of groups. ``add(keys, values)`` takes one
    key per name of ``by`` (an array of values, or an ``encode``-d pair) and values (k, rows);
    NaN values are skipped per column, as pandas does.
    """

    def __init__(self, columns: tuple[str, ...], by: tuple[str, ...] = ()) -> None:
        self.columns = tuple(columns)
        self.by = tuple(by)
        self.values = [np.zeros(0) for _ in by]  # the key values of each axis, sorted
        self._alloc(self._sizes())

    def _sizes(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)

    def _alloc(self, sizes) -> None:
        g, k = math.prod(sizes), len(self.columns)
        self.n = np.zeros((g, k))
        self.mean = np.full((g, k), np.nan)
        self.m2 = np.full((g, k), np.nan)
        self.max = np.full((g, k), -np.inf)
        self.count = np.zeros(g, dtype=np.int64)

    def _grow(self, new_values: list[np.ndarray]) -> None:
        """Re-lay the accumulators out over larger key axes (new values are rare)."""
        old_sizes, old = self._sizes(), (self.n, self.mean, self.m2, self.max, self.count)
        at = [np.searchsorted(nv, ov) for nv, ov in zip(new_values, self.values)]
        self.values = new_values
        self._alloc(self._sizes())
        if math.prod(old_sizes):
            flat = np.ravel_multi_index(np.ix_(*at), self._sizes()).ravel()
            for new, prev in zip((self.n, self.mean, self.m2, self.max, self.count), old):
                new[flat] = prev

    def add(self, keys: tuple, values: np.ndarray | None = None) -> None:
        """Fold one batch in.

        ``keys``: one entry per name of ``by``, each an array of key values or an
        ``encode``-d pair (values, codes of the rows); ``values``: (k, rows), or None for a
        table of counts only.
        """
        k = len(self.columns)
        keys = tuple(key if isinstance(key, tuple) else encode(key) for key in keys)
        rows = len(keys[0][1]) if keys else values.shape[1]
        if rows == 0:
            return
        if keys:
            if any(not np.isin(u, g).all() for (u, _), g in zip(keys, self.values)):
                self._grow([np.union1d(g, u) for (u, _), g in zip(keys, self.values)])
            sizes = self._sizes()
            codes = [np.searchsorted(g, u)[inv] for (u, inv), g in zip(keys, self.values)]
            flat = np.ravel_multi_index(codes, sizes) if len(codes) > 1 else codes[0]
            hits = np.bincount(flat, minlength=math.prod(sizes))
            present = np.flatnonzero(hits)
        else:
            flat, hits, present = np.zeros(rows, dtype=np.int64), np.array([rows]), np.zeros(
                1, dtype=np.int64)
        count_b = hits[present]
        self.count[present] += count_b
        if k == 0:
            return
        gl = len(present)
        values = np.asarray(values, dtype=np.float64).reshape(k, rows)
        if gl > 1:  # rows grouped together, groups in the order of ``present``
            order = np.argsort(flat, kind="stable")
            values = values[:, order]
            local = np.repeat(np.arange(gl), count_b)
        else:
            local = np.zeros(rows, dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(count_b)[:-1]])
        ok = ~np.isnan(values)
        if ok.all():
            n_b = np.broadcast_to(count_b.astype(np.float64), (k, gl))
            mean_b = np.add.reduceat(values, starts, axis=1) / n_b
            dev = values - mean_b[:, local]
            max_b = np.maximum.reduceat(values, starts, axis=1)
        else:
            n_b = np.add.reduceat(ok, starts, axis=1).astype(np.float64)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean_b = np.add.reduceat(np.where(ok, values, 0.0), starts, axis=1) / n_b
                dev = np.where(ok, values - mean_b[:, local], 0.0)
            max_b = np.maximum.reduceat(np.where(ok, values, -np.inf), starts, axis=1)
        m2_b = np.add.reduceat(dev * dev, starts, axis=1)
        n, mean, m2 = _nan_merge(self.n[present], self.mean[present], self.m2[present],
                                 n_b.T, mean_b.T, m2_b.T)
        self.n[present], self.mean[present], self.m2[present] = n, mean, m2
        self.max[present] = np.maximum(self.max[present], max_b.T)

    def merge(self, other: Grouped) -> None:
        """Fold in another ``Grouped`` of the same columns and keys (Chan's formula)."""
        if not other.count.any():
            return
        if any(not np.isin(o, g).all() for o, g in zip(other.values, self.values)):
            self._grow([np.union1d(g, o) for g, o in zip(self.values, other.values)])
        at = [np.searchsorted(g, o) for g, o in zip(self.values, other.values)]
        flat = (np.ravel_multi_index(np.ix_(*at), self._sizes()).ravel() if self.by
                else np.zeros(1, dtype=np.int64))
        n, mean, m2 = _nan_merge(self.n[flat], self.mean[flat], self.m2[flat], other.n,
                                 other.mean, other.m2)
        self.n[flat], self.mean[flat], self.m2[flat] = n, mean, m2
        self.max[flat] = np.maximum(self.max[flat], other.max)
        self.count[flat] += other.count

    @property
    def present(self) -> np.ndarray:
        """Flat indices of the groups that have rows, in key order."""
        return np.flatnonzero(self.count > 0)

    @property
    def rows(self) -> list[tuple]:
        """The key tuples of the groups that have rows, in key order."""
        if not self.by:
            return [()] if self.count.sum() else []
        subs = np.unravel_index(self.present, self._sizes())
        return list(zip(*[v[s].tolist() for v, s in zip(self.values, subs)]))

    def key_values(self, name: str) -> np.ndarray:
        """The value of key ``name`` of each group that has rows."""
        at = self.by.index(name)
        return self.values[at][np.unravel_index(self.present, self._sizes())[at]]

    def frame(self) -> pd.DataFrame:
        """One row per group with rows (in key order): n, mean, std (ddof 1), max per column."""
        present = self.present if self.by else np.flatnonzero(self.count > 0)
        keys = self.rows
        index = (pd.MultiIndex.from_tuples(keys, names=self.by) if len(self.by) > 1 else
                 pd.Index([t[0] for t in keys], name=self.by[0]) if self.by else
                 pd.RangeIndex(len(keys)))
        out = {}
        for j, c in enumerate(self.columns):
            n = self.n[present, j]
            with np.errstate(invalid="ignore", divide="ignore"):
                std = np.where(n > 1, np.sqrt(self.m2[present, j] / (n - 1)), np.nan)
            out[(c, "n")] = n.astype(np.int64)
            out[(c, "mean")] = np.where(n > 0, self.mean[present, j], np.nan)
            out[(c, "std")] = std
            out[(c, "max")] = np.where(n > 0, self.max[present, j], np.nan)
        return pd.DataFrame(out, index=index)

    def collapse(self, keep: str, where: np.ndarray | None = None) -> pd.DataFrame:
        """The groups pooled over every key but ``keep`` (only the groups of the boolean mask
        ``where`` over ``flat_keys``, if given): n, mean, std, max per column."""
        if not self.count.any():
            return pd.DataFrame()
        at = self.by.index(keep)
        sizes = self._sizes()
        target = np.unravel_index(np.arange(math.prod(sizes)), sizes)[at]
        values = self.values[at]
        use = np.ones(len(target), dtype=bool) if where is None else np.asarray(where, bool)
        out = {}
        for j, c in enumerate(self.columns):
            n = np.where(use, self.n[:, j], 0.0)
            mean, m2 = self.mean[:, j], self.m2[:, j]
            mx = np.full(len(values), -np.inf)
            np.maximum.at(mx, target[use & (n > 0)], self.max[use & (n > 0), j])
            N = np.bincount(target, weights=n, minlength=len(values))
            with np.errstate(invalid="ignore", divide="ignore"):
                S = np.bincount(target, weights=np.where(n > 0, n * mean, 0.0),
                                minlength=len(values))
                M = S / N
                dev = np.where(n > 0, mean - M[target], 0.0)
                M2 = np.bincount(target, weights=np.where(n > 0, m2 + n * dev * dev, 0.0),
                                 minlength=len(values))
                out[(c, "n")] = N.astype(np.int64)
                out[(c, "mean")] = np.where(N > 0, M, np.nan)
                out[(c, "std")] = np.where(N > 1, np.sqrt(M2 / (N - 1)), np.nan)
                out[(c, "max")] = np.where(N > 0, mx, np.nan)
        kept = np.bincount(target, weights=np.where(use, self.count, 0),
                           minlength=len(values)) > 0
        return pd.DataFrame(out, index=pd.Index(values, name=keep))[kept]

    def flat_keys(self, name: str) -> np.ndarray:
        """The value of key ``name`` of every flat group (present or not)."""
        sizes = self._sizes()
        at = self.by.index(name)
        return self.values[at][np.unravel_index(np.arange(math.prod(sizes)), sizes)[at]]


@dataclass
class Histogram:
    """Counts of k columns in the bins ``edges`` (plus under- and overflow), for quantiles."""

    columns: tuple[str, ...]
    edges: np.ndarray = field(default_factory=lambda: PE_EDGES)

    def __post_init__(self) -> None:
        self.counts = np.zeros((len(self.columns), len(self.edges) + 1), dtype=np.int64)

    def add(self, values: np.ndarray) -> None:
        """Fold in values (k, rows)."""
        values = np.asarray(values, dtype=np.float64).reshape(len(self.columns), -1)
        if not values.shape[1]:
            return
        nb = len(self.edges) + 1
        ok = ~np.isnan(values)
        b = self._bins(values)
        flat = (np.arange(len(self.columns))[:, None] * nb + b)[ok]
        self.counts += np.bincount(flat, minlength=self.counts.size).reshape(self.counts.shape)

    def _bins(self, values: np.ndarray) -> np.ndarray:
        """``searchsorted(edges, values, side="right")``; computed directly for the PE bins
        (0, then log-spaced), which is several times faster."""
        e = self.edges
        if len(e) > 2 and e[0] == 0.0 and e[1] > 0 and np.allclose(
                np.diff(np.log10(e[1:])), math.log10(e[2] / e[1])):
            per = 1.0 / math.log10(e[2] / e[1])
            with np.errstate(divide="ignore", invalid="ignore"):
                j = np.floor((np.log10(values) - math.log10(e[1])) * per)
            return (np.clip(np.nan_to_num(j, nan=-1.0, neginf=-1.0), -1, len(e) - 2) + 2
                    ).astype(np.int64)
        return np.searchsorted(e, values, side="right")

    def quantile(self, column: str, q: float) -> float:
        """The q-quantile of ``column``, interpolated linearly inside its bin."""
        c = self.counts[self.columns.index(column)]
        total = c.sum()
        if total == 0:
            return math.nan
        cum = np.cumsum(c)
        b = int(np.searchsorted(cum, q * total, side="left"))
        if b == 0 or b >= len(self.edges):
            return float(self.edges[0] if b == 0 else self.edges[-1])
        lo, hi = self.edges[b - 1], self.edges[b]
        before = cum[b - 1]  # the rows of the bins below bin b
        frac = (q * total - before) / c[b] if c[b] else 0.0
        return float(lo + (hi - lo) * min(max(frac, 0.0), 1.0))


def encode(values) -> tuple[np.ndarray, np.ndarray]:
    """(unique values, code of each row) of a key column."""
    u, inv = np.unique(np.asarray(values, dtype=np.float64), return_inverse=True)
    return u, inv.reshape(-1)


def subset(key: tuple[np.ndarray, np.ndarray], mask: np.ndarray) -> tuple:
    """An ``encode``-d key restricted to the rows of ``mask``."""
    return key[0], key[1][mask]


def labels(column) -> Labels:
    """A (possibly dictionary-encoded) Arrow column of names as ``Labels``."""
    import pyarrow as pa

    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    if not pa.types.is_dictionary(column.type):
        column = column.dictionary_encode()
    indices = column.indices if column.null_count == 0 else column.indices.fill_null(-1)
    return Labels(indices.to_numpy(zero_copy_only=False),
                  tuple(str(v) for v in column.dictionary.to_pylist()))


def numbers(table, name: str) -> np.ndarray:
    """A numeric (or boolean) Arrow column as a float64 numpy array (nulls as NaN)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    col = table.column(name)
    if not pa.types.is_floating(col.type):
        col = pc.cast(col, pa.float64())
    return np.asarray(col.to_numpy(), dtype=np.float64)  # nulls become NaN


def batched(tables: Iterator, rows: int) -> Iterator:
    """Arrow tables joined into tables of at least ``rows`` rows (the last may be smaller)."""
    import pyarrow as pa

    parts, n = [], 0
    for t in tables:
        parts.append(t)
        n += t.num_rows
        if n >= rows:
            yield pa.concat_tables(parts).combine_chunks()
            parts, n = [], 0
    if parts:
        yield pa.concat_tables(parts).combine_chunks()


def ahead(tables: Iterator, depth: int = 2) -> Iterator:
    """Iterate ``tables`` in a reader thread, at most ``depth`` tables ahead (the reading,
    hashing and decoding release the GIL, so they overlap the arithmetic on the last one)."""
    box: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def read():
        try:
            for t in tables:
                if stop.is_set():
                    return
                box.put(t)
            box.put(done)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the consumer
            box.put(exc)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    try:
        while True:
            item = box.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while thread.is_alive():
            try:
                box.get_nowait()
            except queue.Empty:
                thread.join(0.01)


@dataclass
class SweepStats:
    """What the report needs of a sweep, accumulated over its chunks."""

    readings: dict[str, Validity]
    main: str                                   # the reading of Table 6.2's first table
    touchdown_pitch: str                        # the store's reading of eq. 5.24
    alt_pitch: str | None                       # the other reading (theta-dot != 0 only)
    counts: dict = field(default_factory=dict)  # the store's own status column
    by_reading: dict = field(default_factory=dict)   # reading -> status -> count
    table_readings: tuple = ()                  # the readings of the two tables below
    table: Grouped | None = None                # PEs by (block, valid bits of those)
    alt_table: Grouped | None = None            # the same, other touchdown reading
    plane: Grouped | None = None                # main reading, theta-dot = 0: (omega0, a_rel)
    hist: Histogram | None = None               # main reading, theta-dot = 0
    compression: Histogram | None = None        # main reading: num_compression_v
    where: Grouped | None = None                # counts by (z, xd, kv, valid bits)
    no_neutral: Grouped | None = None           # no_neutral_angle: counts by (z, xd, kv)
    passing_apex: dict = field(default_factory=dict)  # kv -> highest z_a within the rule
    rows: int = 0
    skipped: list = field(default_factory=list)  # (chunk file, why) a partial read skipped

    @property
    def valid_by_reading(self) -> dict[str, int]:
        return {r: int(c.get("valid", 0)) for r, c in self.by_reading.items()}

    def tables(self) -> list[str]:
        """The readings Table 6.2 is accumulated for."""
        return list(self.table_readings)

    def table6_2(self, reading: str) -> pd.DataFrame:
        return table_frame(self._pooled(self.table, reading), BLOCKS)

    def alt_table6_2(self, reading: str) -> pd.DataFrame:
        return table_frame(self._pooled(self.alt_table, reading),
                           {"thetadot_nonzero": BLOCKS["thetadot_nonzero"]})

    def _pooled(self, grouped: Grouped, reading: str) -> pd.DataFrame:
        """One reading's part of a table keyed by (block, valid bits), per block."""
        if grouped is None or not grouped.count.any():
            return pd.DataFrame()
        bit = 1 << self.table_readings.index(reading)
        mask = (grouped.flat_keys("valid").astype(np.int64) & bit) != 0
        return grouped.collapse("block", mask)


def table_frame(frame: pd.DataFrame, blocks: dict) -> pd.DataFrame:
    """Table 6.2's long form (block, quantity, method, n, mean, std, max) from per-block
    statistics indexed by block number (0: theta-dot = 0, 1: theta-dot != 0, as
    ``BLOCKS``)."""
    names = list(BLOCKS)
    rows = []
    for block in blocks:
        code = float(names.index(block))
        got = frame.loc[code].to_dict() if not frame.empty and code in frame.index else {}
        for q in QUANTITIES:
            for m in METHODS:
                c = f"pe_{q}_{m}"
                rows.append({"block": block, "quantity": q, "method": m,
                             "n": int(got.get((c, "n"), 0)),
                             **{k: got.get((c, k), math.nan) for k in ("mean", "std", "max")}})
    return pd.DataFrame(rows)


def _matrix(table, columns, mask) -> np.ndarray:
    """Columns (k, rows of ``mask``) of an Arrow table as one float64 array."""
    import pyarrow as pa

    sub = table.select(list(columns)).filter(pa.array(mask))
    out = np.empty((len(columns), sub.num_rows))
    for j, c in enumerate(columns):
        out[j] = numbers(sub, c)
    return out


def _status_inputs(table) -> dict:
    cols = {c: numbers(table, c) for c in STATUS_COLUMNS
            if c not in ("num_outcome", "approx_status")}
    cols["num_outcome"] = labels(table.column("num_outcome"))
    cols["approx_status"] = labels(table.column("approx_status"))
    return cols


#: Key axes of the statistics: store column -> grid axis.
AXES = {"z_a": "z", "xd_a": "xd", "theta_a": "theta", "thetadot_a": "thetadot", "kv": "kv",
        "alpha_rel": "alpha_rel"}


def _grid_of(manifest: dict):
    """The run's ``Grid`` when its rows are the grid's points in ``idx`` (a sweep's store);
    None otherwise (then the axes are read as columns)."""
    from .grid import Grid

    config = manifest.get("config") or {}
    try:
        grid = Grid.from_config(config["grid"])
    except (KeyError, TypeError, ConfigError):
        return None
    return grid if grid.size == manifest.get("points") else None


def _axes(table, grid, m: float | None) -> dict:
    """Every key axis as (values, code of each row): from ``idx`` and the run's grid (no
    float comparisons), or from the columns themselves. ``omega0`` shares the codes of kv."""
    if grid is not None:
        subs = np.unravel_index(np.asarray(table.column("idx").to_numpy(), dtype=np.int64),
                                grid.shape)
        by_name = {a.name: (a.si(), k.astype(np.int64)) for a, k in zip(grid.axes, subs)}
        axes = {col: by_name[name] for col, name in AXES.items()}
        kv_values, kv_codes = axes["kv"]
        # omega0 = sqrt(k_v / m), eq. 4.4 (tslip.geometry.natural_frequency, which would load
        # numba into the report)
        axes["omega0"] = (np.sqrt(kv_values / m), kv_codes)
        return axes
    axes = {col: encode(numbers(table, col)) for col in AXES}
    axes["omega0"] = encode(numbers(table, "omega0"))
    return axes


def column(axes: dict, name: str) -> np.ndarray:
    """The values of key axis ``name`` row by row."""
    values, codes = axes[name]
    return values[codes]


#: The values of a key of valid bits over n readings.
_BITS = {n: np.arange(2 ** n, dtype=np.float64) for n in range(1, 9)}


def _empty(readings, main, touchdown_pitch, alt_pitch, tables_for) -> SweepStats:
    s = SweepStats(readings=readings, main=main, touchdown_pitch=touchdown_pitch,
                   alt_pitch=alt_pitch)
    s.by_reading = {r: np.zeros(len(SWEEP_STATUS), dtype=np.int64) for r in readings}
    s.table_readings = tuple(tables_for)
    s.table = Grouped(tuple(PE_COLUMNS), ("block", "valid"))
    s.alt_table = Grouped(tuple(PE_COLUMNS), ("block", "valid")) if alt_pitch else None
    s.plane = Grouped(tuple(PLANE_COLUMNS), ("omega0", "alpha_rel"))
    s.hist = Histogram(tuple(PE_COLUMNS))
    s.compression = Histogram(("c",), np.linspace(0.0, 1.0, 1001))
    s.where = Grouped((), ("z_a", "xd_a", "kv", "valid"))  # valid: bit k = reading k
    s.no_neutral = Grouped((), ("z_a", "xd_a", "kv"))
    return s


def _fold(s: SweepStats, table, grid, model, tables_for) -> None:
    """Fold one batch of rows into the partial statistics ``s``."""
    readings, main = s.readings, s.main
    s.rows += table.num_rows
    st_own = labels(table.column("status"))
    own = np.bincount(st_own.codes[st_own.codes >= 0], minlength=len(st_own.names))
    for name, n in zip(st_own.names, own.tolist()):
        s.counts[name] = s.counts.get(name, 0) + n
    cols = _status_inputs(table)
    axes = _axes(table, grid, model.m if model is not None else None)
    block = (column(axes, "thetadot_a") != 0.0).astype(np.float64)
    numeric = {r: status_codes(cols, v, approximation=False) for r, v in readings.items()}
    codes = {r: approximation_rules(c.copy(), cols["approx_status"]) for r, c in numeric.items()}
    valid = {r: c == CODE["valid"] for r, c in codes.items()}
    bits = np.zeros(table.num_rows, dtype=np.int64)
    for k, r in enumerate(readings):
        s.by_reading[r] += np.bincount(codes[r], minlength=len(SWEEP_STATUS))
        bits |= valid[r].astype(np.int64) << k
    s.where.add((axes["z_a"], axes["xd_a"], axes["kv"], (_BITS[len(readings)], bits)))
    none = codes[main] == CODE["no_neutral_angle"]  # the same under every reading
    s.no_neutral.add(tuple(subset(axes[k], none) for k in ("z_a", "xd_a", "kv")))
    tbits = np.zeros(table.num_rows, dtype=np.int64)
    for k, r in enumerate(tables_for):
        tbits |= valid[r].astype(np.int64) << k
    keep = tbits != 0
    pe = _matrix(table, PE_COLUMNS, keep)
    s.table.add((block[keep], (_BITS[len(tables_for)], tbits[keep])), pe)
    zero = valid[main] & (block == 0.0)
    ok = zero[keep]
    s.plane.add((subset(axes["omega0"], zero), subset(axes["alpha_rel"], zero)),
                pe[[PE_COLUMNS.index(c) for c in PLANE_COLUMNS]][:, ok])
    s.hist.add(pe[:, ok])
    s.compression.add(cols["num_compression_v"][valid[main]])
    rule = readings[main].max_compression
    with np.errstate(invalid="ignore"):
        inside = cols["num_compression_v"] <= (rule if rule is not None else np.inf)
    u, inv = axes["kv"]
    top = np.full(len(u), -np.inf)
    np.maximum.at(top, inv[inside], column(axes, "z_a")[inside])
    present = np.bincount(inv, minlength=len(u)) > 0
    for value, t in zip(u[present].tolist(), top[present].tolist()):
        s.passing_apex[value] = max(s.passing_apex.get(value, -np.inf), t)
    if s.alt_pitch:
        _alt_block(s, table, cols, axes, block, [numeric[r] for r in tables_for], model)


def _merge(a: SweepStats, b: SweepStats) -> SweepStats:
    """The statistics of two disjoint parts of a store, as if folded in one pass."""
    a.rows += b.rows
    for k, v in b.counts.items():
        a.counts[k] = a.counts.get(k, 0) + v
    for r in a.by_reading:
        a.by_reading[r] += b.by_reading[r]
    a.table.merge(b.table)
    if a.alt_table is not None:
        a.alt_table.merge(b.alt_table)
    a.plane.merge(b.plane)
    a.where.merge(b.where)
    a.no_neutral.merge(b.no_neutral)
    a.hist.counts += b.hist.counts
    a.compression.counts += b.compression.counts
    for k, v in b.passing_apex.items():
        a.passing_apex[k] = max(a.passing_apex.get(k, -np.inf), v)
    return a


def sweep_stats(run: Path, readings: dict[str, Validity], main: str, model: dict | None,
                touchdown_pitch: str = "touchdown", alt_pitch: str | None = "apex",
                partial: bool = False, kind: str = "sweep",
                workers: int = FOLD_THREADS) -> SweepStats:
    """Stream a sweep's store once and return every statistic the report shows.

    ``readings`` are the validity readings whose status counts are computed; Table 6.2 is
    accumulated for ``main`` and for the presets ``thesis`` and ``physical`` among them.
    ``alt_pitch``: recompute the approximation of the theta-dot != 0 rows under that
    touchdown reading (None, or no ``model``: skip). ``workers`` threads fold batches into
    partial statistics at once (numpy releases the GIL), batch j into part j % workers, merged
    at the end in a fixed order: the result is the same on every run (and does not depend on
    ``workers`` beyond round-off).
    """
    from .model import Model
    from .runs import RunFolder

    tables_for = [r for r in ("thesis", "physical") if r in readings] or [main]
    if main not in tables_for:
        tables_for.insert(0, main)
    alt = alt_pitch if alt_pitch != touchdown_pitch and model else None
    the_model = Model(**model) if model else None
    folder = RunFolder(Path(run), kind)
    grid = _grid_of(folder.require()) if model else None
    keys = ["idx"] if grid is not None else [*AXES, "omega0"]
    columns = list(dict.fromkeys([*STATUS_COLUMNS, "status", *keys, *PE_COLUMNS,
                                  *(ALT_INPUTS if alt else ())]))
    skipped: list = []
    scan = folder.scan(columns, partial=partial,
                       dictionary=["status", "num_outcome", "approx_status"], skipped=skipped)
    batches = batched(scan, BATCH_ROWS)
    parts = [_empty(readings, main, touchdown_pitch, alt, tables_for)
             for _ in range(max(workers, 1))]
    if len(parts) == 1:
        for table in ahead(batches, depth=1):
            _fold(parts[0], table, grid, the_model, tables_for)
    else:
        import queue
        from concurrent.futures import ThreadPoolExecutor

        # batch j goes to part j % workers, each part folds its batches in order and the parts
        # merge in a fixed order: the sums' round-off does not depend on thread timing
        queues = [queue.Queue(maxsize=2) for _ in parts]

        def work(part, q):
            while (table := q.get()) is not None:
                _fold(part, table, grid, the_model, tables_for)

        with ThreadPoolExecutor(len(parts)) as pool:
            jobs = [pool.submit(work, p, q) for p, q in zip(parts, queues)]
            try:
                for j, table in enumerate(batches):
                    while True:  # a failed worker must not leave this loop waiting
                        try:
                            queues[j % len(parts)].put(table, timeout=0.5)
                            break
                        except queue.Full:
                            if any(job.done() for job in jobs):
                                break
                    if any(job.done() for job in jobs):
                        break
            finally:
                for q in queues:
                    while True:
                        try:
                            q.put(None, timeout=0.5)
                            break
                        except queue.Full:
                            if all(job.done() for job in jobs):
                                break
            for job in jobs:
                job.result()
    s = parts[0]
    for other in parts[1:]:
        _merge(s, other)
    s.skipped = sorted(skipped)
    if not s.rows:
        raise ConfigError(f"{run} holds no readable chunks")
    s.by_reading = {r: {name: int(c[k]) for k, name in enumerate(SWEEP_STATUS)}
                    for r, c in s.by_reading.items()}
    s.passing_apex = {k: (v if np.isfinite(v) else math.nan)
                      for k, v in sorted(s.passing_apex.items())}
    return s


def _alt_block(s: SweepStats, table, cols: dict, axes: dict, block: np.ndarray, numeric,
               model) -> None:
    """Table 6.2's theta-dot != 0 block under the other touchdown reading: the approximation
    recomputed (``tslip.sweep.approximate_columns``) for the rows the numerical rules keep
    (``numeric``: their codes under each of the tables' readings)."""
    from .sweep import approximate_columns

    rows = (block != 0.0) & np.logical_or.reduce([c == CODE["valid"] for c in numeric])
    if not rows.any():
        return
    inputs = {k: column(axes, k)[rows] for k in ("z_a", "xd_a", "theta_a", "thetadot_a", "kv")}
    inputs["alpha"] = numbers(table, "alpha")[rows]
    num = {k[4:]: numbers(table, k)[rows] for k in ALT_INPUTS if k.startswith("num_")}
    num["apex_z"] = cols["num_apex_z"][rows]
    alt = approximate_columns(inputs, num, model, s.alt_pitch)
    approx = Labels.of(alt["approx_status"])
    tbits = np.zeros(int(rows.sum()), dtype=np.int64)
    for k, c in enumerate(numeric):
        valid = approximation_rules(c[rows], approx) == CODE["valid"]
        tbits |= valid.astype(np.int64) << k
    keep = tbits != 0
    pe = np.vstack([alt[c] for c in PE_COLUMNS])[:, keep]
    s.alt_table.add((np.ones(int(keep.sum())), (_BITS[len(numeric)], tbits[keep])), pe)


def count_table(stats: SweepStats, reading: str, axis: str, bands=None) -> pd.DataFrame:
    """Points and valid points under ``reading`` per value of one axis (z_a, xd_a or kv), or
    per band [low, high) of it."""
    g = stats.where
    if not g.count.any():
        return pd.DataFrame({"points": [], "valid": []})
    bit = 1 << list(stats.readings).index(reading)
    keys = g.key_values(axis)
    if bands is not None:
        keys = np.searchsorted(np.asarray(bands), keys, side="right") - 1
    counts = g.count[g.present]
    valid = (g.key_values("valid").astype(np.int64) & bit) != 0
    frame = pd.DataFrame({"key": keys, "points": counts, "valid": np.where(valid, counts, 0)})
    return frame.groupby("key")[["points", "valid"]].sum().rename_axis(None)
