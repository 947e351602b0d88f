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
    status_codes,
)
from .settings import ConfigError

PE_COLUMNS = [f"pe_{q}_{m}" for q in QUANTITIES for m in METHODS]
#: Table 6.2's blocks: key -> label, and the theta-dot test that selects each.
BLOCKS = {"thetadot_zero": "θ̇ = 0", "thetadot_nonzero": "θ̇ ≠ 0"}
#: What the stats read besides the status columns and the PEs.
INPUTS = ("status", "thetadot_a", "alpha_rel", "omega0", "kv", "z_a", "xd_a")
#: What recomputing the approximation under the other touchdown reading needs.
ALT_INPUTS = ("theta_a", "alpha", "num_lo_x", "num_lo_z", "num_lo_xd", "num_lo_zd",
              "num_apex_x", "num_apex_xd", "num_apex_thetadot", "num_t_stance")
#: z_a bands (m) of the "where the valid set lies" table: [low, high).
Z_BANDS = (1.0, 2.0, 3.0, 4.0, 5.0 + 1e-9)
#: Histogram bins of the PEs (%): 0, then 200 per decade from 1e-6 to 1e4.
PE_EDGES = np.concatenate([[0.0], np.logspace(-6, 4, 2001)])


def _nan_merge(na, ma, m2a, nb, mb, m2b):
    """Chan's pairwise merge of (count, mean, M2); empty sides are ignored."""
    n = na + nb
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = np.where(nb > 0, mb, 0.0) - np.where(na > 0, ma, 0.0)
        mean = np.where(na > 0, ma, 0.0) + delta * np.where(n > 0, nb / n, 0.0)
        m2 = (np.where(na > 0, m2a, 0.0) + np.where(nb > 0, m2b, 0.0)
              + delta * delta * np.where(n > 0, na * nb / n, 0.0))
    return n, np.where(n > 0, mean, np.nan), np.where(n > 0, m2, np.nan)


@dataclass
class Grouped:
    """Count, mean, M2 and max of ``columns`` per group of key values, merged as chunks come.

    ``add(keys, values)`` takes a tuple of key arrays (one per name of ``by``; none for a
    single group) and values (rows, k); NaN values are skipped per column, as pandas does.
    """

    columns: tuple[str, ...]
    by: tuple[str, ...] = ()
    index: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)  # key tuples, in first-seen order

    def __post_init__(self) -> None:
        k = len(self.columns)
        self.n = np.zeros((0, k))
        self.mean = np.zeros((0, k))
        self.m2 = np.zeros((0, k))
        self.max = np.zeros((0, k))
        self.count = np.zeros(0, dtype=np.int64)  # rows per group, NaN or not

    def _slots(self, keys: list[tuple]) -> np.ndarray:
        new = [t for t in keys if t not in self.index]
        if new:
            for t in new:
                self.index[t] = len(self.rows)
                self.rows.append(t)
            k, grow = len(self.columns), len(new)
            self.n = np.vstack([self.n, np.zeros((grow, k))])
            self.mean = np.vstack([self.mean, np.full((grow, k), np.nan)])
            self.m2 = np.vstack([self.m2, np.full((grow, k), np.nan)])
            self.max = np.vstack([self.max, np.full((grow, k), -np.inf)])
            self.count = np.concatenate([self.count, np.zeros(grow, dtype=np.int64)])
        return np.array([self.index[t] for t in keys], dtype=np.int64)

    def add(self, keys: tuple, values: np.ndarray | None = None) -> None:
        """Fold one chunk in.

        ``keys``: one entry per name of ``by``, each an array of key values or an
        ``encode``-d pair (unique values, codes of the rows); ``values``: (k, rows), or None
        for a table of counts only.
        """
        k = len(self.columns)
        keys = tuple(key if isinstance(key, tuple) else encode(key) for key in keys)
        rows = len(keys[0][1]) if keys else values.shape[1]
        if rows == 0:
            return
        if keys:
            sizes = [len(u) for u, _ in keys]
            code = np.zeros(rows, dtype=np.int64)
            for (_u, inv), size in zip(keys, sizes):
                code = code * size + inv
            hits = np.bincount(code, minlength=math.prod(sizes))
            present = np.flatnonzero(hits)
            where = np.empty(len(hits), dtype=np.int64)
            where[present] = np.arange(len(present))
            local = where[code]
            subs = np.unravel_index(present, sizes)
            tuples = list(zip(*[u[s].tolist() for (u, _), s in zip(keys, subs)]))
            count_b = hits[present]
        else:
            local, tuples, count_b = np.zeros(rows, dtype=np.int64), [()], np.array([rows])
        gl = len(tuples)
        slots = self._slots(tuples)
        self.count[slots] += count_b
        if k == 0:
            return
        values = np.asarray(values, dtype=np.float64).reshape(k, rows)
        ok = ~np.isnan(values)
        flat = (np.arange(k)[:, None] * gl + local[None, :]).ravel()
        size = gl * k
        n_b = np.bincount(flat, weights=ok.ravel(), minlength=size).reshape(k, gl)
        x = np.where(ok, values, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_b = np.bincount(flat, weights=x.ravel(), minlength=size).reshape(k, gl) / n_b
            dev = np.where(ok, values - mean_b[:, local], 0.0)
        m2_b = np.bincount(flat, weights=(dev * dev).ravel(), minlength=size).reshape(k, gl)
        max_b = np.full(size, -np.inf)
        good = ok.ravel()
        np.maximum.at(max_b, flat[good], values.ravel()[good])
        n, mean, m2 = _nan_merge(self.n[slots], self.mean[slots], self.m2[slots], n_b.T,
                                 mean_b.T, m2_b.T)
        self.n[slots], self.mean[slots], self.m2[slots] = n, mean, m2
        self.max[slots] = np.maximum(self.max[slots], max_b.reshape(k, gl).T)

    def frame(self) -> pd.DataFrame:
        """One row per group (sorted by key) with n, mean, std (ddof 1), max per column."""
        order = sorted(range(len(self.rows)), key=lambda i: self.rows[i])
        index = (pd.MultiIndex.from_tuples([self.rows[i] for i in order], names=self.by)
                 if len(self.by) > 1 else
                 pd.Index([self.rows[i][0] for i in order], name=self.by[0]) if self.by else
                 pd.RangeIndex(len(order)))
        out = {}
        for j, c in enumerate(self.columns):
            n = self.n[order, j]
            with np.errstate(invalid="ignore", divide="ignore"):
                std = np.where(n > 1, np.sqrt(self.m2[order, j] / (n - 1)), np.nan)
            out[(c, "n")] = n.astype(np.int64)
            out[(c, "mean")] = np.where(n > 0, self.mean[order, j], np.nan)
            out[(c, "std")] = std
            out[(c, "max")] = np.where(n > 0, self.max[order, j], np.nan)
        return pd.DataFrame(out, index=index)

    def collapse(self, keep: str) -> pd.DataFrame:
        """The groups pooled over every key but ``keep``: n, mean, std per column."""
        if not self.rows:
            return pd.DataFrame()
        at = self.by.index(keep)
        values = sorted({t[at] for t in self.rows})
        target = np.array([values.index(t[at]) for t in self.rows])
        out = {}
        for j, c in enumerate(self.columns):
            n, mean, m2 = self.n[:, j], self.mean[:, j], self.m2[:, j]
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
        return pd.DataFrame(out, index=pd.Index(values, name=keep))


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
        b = np.searchsorted(self.edges, values, side="right")
        flat = (np.arange(len(self.columns))[:, None] * nb + b)[ok]
        self.counts += np.bincount(flat, minlength=self.counts.size).reshape(self.counts.shape)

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
        before = cum[b - 1] - c[b]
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
    codes = column.indices.fill_null(-1).to_numpy(zero_copy_only=False).astype(np.int64)
    return Labels(codes, tuple(str(v) for v in column.dictionary.to_pylist()))


def numbers(table, name: str) -> np.ndarray:
    """A numeric (or boolean) Arrow column as a float64 numpy array (nulls as NaN)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    col = table.column(name)
    if not pa.types.is_floating(col.type):
        col = pc.cast(col, pa.float64())
    return np.asarray(col.to_numpy(), dtype=np.float64)  # nulls become NaN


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
    table: dict = field(default_factory=dict)        # reading -> Grouped by block
    alt_table: dict = field(default_factory=dict)    # reading -> Grouped (theta-dot != 0)
    plane: Grouped | None = None                # main reading, theta-dot = 0: (omega0, a_rel)
    hist: Histogram | None = None               # main reading, theta-dot = 0
    compression: Histogram | None = None        # main reading: num_compression_v
    where: dict = field(default_factory=dict)   # reading -> Grouped of counts by (z, xd, kv)
    grid: Grouped | None = None                 # every point, counts by (z, xd, kv)
    passing_apex: dict = field(default_factory=dict)  # kv -> highest z_a within the rule
    rows: int = 0

    @property
    def valid_by_reading(self) -> dict[str, int]:
        return {r: int(c.get("valid", 0)) for r, c in self.by_reading.items()}

    def table6_2(self, reading: str) -> pd.DataFrame:
        return table_frame(self.table[reading], BLOCKS)

    def alt_table6_2(self, reading: str) -> pd.DataFrame:
        return table_frame(self.alt_table[reading], {"thetadot_nonzero": BLOCKS[
            "thetadot_nonzero"]})


def table_frame(grouped: Grouped, blocks: dict) -> pd.DataFrame:
    """Table 6.2's long form (block, quantity, method, n, mean, std, max) from a ``Grouped``
    keyed by block number (0: theta-dot = 0, 1: theta-dot != 0, as ``BLOCKS``)."""
    names = list(BLOCKS)
    frame = grouped.frame() if grouped.rows else pd.DataFrame()
    rows = []
    for block in blocks:
        code = float(names.index(block))
        for q in QUANTITIES:
            for m in METHODS:
                c = f"pe_{q}_{m}"
                have = not frame.empty and code in frame.index
                get = (lambda s, c=c, code=code: frame.loc[code, (c, s)]) if have else \
                    (lambda s: 0 if s == "n" else math.nan)
                rows.append({"block": block, "quantity": q, "method": m, "n": int(get("n")),
                             "mean": get("mean"), "std": get("std"), "max": get("max")})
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


def sweep_stats(run: Path, readings: dict[str, Validity], main: str, model: dict,
                touchdown_pitch: str = "touchdown", alt_pitch: str | None = "apex",
                partial: bool = False, kind: str = "sweep") -> SweepStats:
    """Stream a sweep's store once and return every statistic the report shows.

    ``readings`` are the validity readings whose status counts are computed; Table 6.2 is
    accumulated for ``main`` and every other reading whose name is in ``readings`` and is a
    preset (``thesis``, ``physical``). ``alt_pitch``: recompute the approximation of the
    theta-dot != 0 rows under that touchdown reading (None: skip).
    """
    from .model import Model
    from .runs import RunFolder

    tables_for = [r for r in ("thesis", "physical") if r in readings] or [main]
    if main not in tables_for:
        tables_for.insert(0, main)
    s = SweepStats(readings=readings, main=main, touchdown_pitch=touchdown_pitch,
                   alt_pitch=alt_pitch if alt_pitch != touchdown_pitch else None)
    s.by_reading = {r: np.zeros(len(SWEEP_STATUS), dtype=np.int64) for r in readings}
    s.table = {r: Grouped(tuple(PE_COLUMNS), ("block",)) for r in tables_for}
    s.alt_table = ({r: Grouped(tuple(PE_COLUMNS), ("block",)) for r in tables_for}
                   if s.alt_pitch else {})
    s.plane = Grouped(tuple(PE_COLUMNS), ("omega0", "alpha_rel"))
    s.hist = Histogram(tuple(PE_COLUMNS))
    s.compression = Histogram(("c",), np.linspace(0.0, 1.0, 1001))
    s.where = {r: Grouped((), ("z_a", "xd_a", "kv")) for r in readings}
    s.grid = Grouped((), ("z_a", "xd_a", "kv"))
    passing: dict[float, float] = {}
    own: dict[str, int] = {}
    the_model = Model(**model) if s.alt_pitch else None
    columns = list(dict.fromkeys([*STATUS_COLUMNS, *INPUTS, *PE_COLUMNS,
                                  *(ALT_INPUTS if s.alt_pitch else ())]))
    folder = RunFolder(Path(run), kind)
    seen = False
    for table in ahead(folder.scan(columns, partial=partial)):
        seen = True
        s.rows += table.num_rows
        st_own = labels(table.column("status"))
        for k, name in enumerate(st_own.names):
            own[name] = own.get(name, 0) + int(np.count_nonzero(st_own.codes == k))
        cols = _status_inputs(table)
        thd = numbers(table, "thetadot_a")
        block = (thd != 0.0).astype(np.float64)
        z, kv = numbers(table, "z_a"), numbers(table, "kv")
        axes = (encode(z), encode(numbers(table, "xd_a")), encode(kv))
        s.grid.add(axes)
        codes = {r: status_codes(cols, v) for r, v in readings.items()}
        valid = {r: c == CODE["valid"] for r, c in codes.items()}
        for r in readings:
            s.by_reading[r] += np.bincount(codes[r], minlength=len(SWEEP_STATUS))
            s.where[r].add(tuple(subset(a, valid[r]) for a in axes))
        keep = np.logical_or.reduce([valid[r] for r in tables_for])
        pe = _matrix(table, PE_COLUMNS, keep)
        blk = block[keep]
        for r in tables_for:
            ok = valid[r][keep]
            s.table[r].add((blk[ok],), pe[:, ok])
        ok = (valid[main] & (block == 0.0))[keep]
        s.plane.add((numbers(table, "omega0")[keep][ok], numbers(table, "alpha_rel")[keep][ok]),
                    pe[:, ok])
        s.hist.add(pe[:, ok])
        s.compression.add(cols["num_compression_v"][valid[main]])
        rule = readings[main].max_compression
        with np.errstate(invalid="ignore"):
            inside = cols["num_compression_v"] <= (rule if rule is not None else np.inf)
        u, inv = axes[2]
        top = np.full(len(u), -np.inf)
        np.maximum.at(top, inv[inside], z[inside])
        for value, t in zip(u.tolist(), top.tolist()):
            passing[value] = max(passing.get(value, -np.inf), t)
        if s.alt_pitch:
            _alt_block(s, table, cols, thd, tables_for, the_model)
    if not seen:
        raise ConfigError(f"{run} holds no readable chunks")
    s.counts = own
    s.by_reading = {r: {name: int(c[k]) for k, name in enumerate(SWEEP_STATUS)}
                    for r, c in s.by_reading.items()}
    s.passing_apex = {k: (v if np.isfinite(v) else math.nan) for k, v in sorted(passing.items())}
    return s


def _alt_block(s: SweepStats, table, cols: dict, thd: np.ndarray, tables_for, model) -> None:
    """Table 6.2's theta-dot != 0 block under the other touchdown reading: the approximation
    recomputed (``tslip.sweep.approximate_columns``) for the rows the numerical rules keep."""
    from .sweep import approximate_columns

    numeric = {r: status_codes(cols, s.readings[r], approximation=False) == CODE["valid"]
               for r in tables_for}
    rows = (thd != 0.0) & np.logical_or.reduce(list(numeric.values()))
    if not rows.any():
        return
    inputs = {k: numbers(table, c)[rows] for k, c in (
        ("z_a", "z_a"), ("xd_a", "xd_a"), ("theta_a", "theta_a"), ("thetadot_a", "thetadot_a"),
        ("alpha", "alpha"), ("kv", "kv"))}
    num = {k[4:]: numbers(table, k)[rows] for k in ALT_INPUTS if k.startswith("num_")}
    num["apex_z"] = cols["num_apex_z"][rows]
    alt = approximate_columns(inputs, num, model, s.alt_pitch)
    sub = {c: (v[rows] if isinstance(v, np.ndarray) else Labels(v.codes[rows], v.names))
           for c, v in cols.items()}
    sub["approx_status"] = Labels.of(alt["approx_status"])
    pe = np.vstack([alt[c] for c in PE_COLUMNS])
    for r in tables_for:
        ok = status_codes(sub, s.readings[r]) == CODE["valid"]
        s.alt_table[r].add((np.ones(int(ok.sum())),), pe[:, ok])


def count_table(where: Grouped, grid: Grouped, axis: str, bands=None) -> pd.DataFrame:
    """Valid counts (``where``) beside all points (``grid``) per value of one axis, or per
    band [low, high) of it."""
    def pooled(g: Grouped) -> pd.Series:
        at = g.by.index(axis)
        keys = np.array([t[at] for t in g.rows]) if g.rows else np.zeros(0)
        if bands is not None:
            keys = np.searchsorted(np.asarray(bands), keys, side="right") - 1
        return pd.Series(g.count, index=keys).groupby(level=0).sum()

    total = pooled(grid)
    valid = pooled(where).reindex(total.index, fill_value=0)
    return pd.DataFrame({"points": total, "valid": valid})
