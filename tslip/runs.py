"""Run folders and the one run driver every study uses: plan, lock, verify, compute, record.

A run folder holds ``manifest.json`` (provenance, config hash, the chunk plan, a record of
each written chunk, and the summary once complete) and ``data/chunk-NNNNNN.parquet``. The
driver, ``run_chunks``:

1. takes the folder's lock (a second writer on the same folder is refused, exit 2);
2. refuses a folder holding another config's run, and removes temp files of dead writers;
3. trusts a recorded chunk only if its bytes hash to the recorded sha256, its Parquet footer
   reads and its rows match the record (and the chunk's index range); any other chunk is
   recomputed, so a resumed run equals an uninterrupted one;
4. computes the rest in a joblib pool (loky here, or Dask), each worker writing its chunk
   atomically and returning its record, which the parent adds to the manifest (rewritten
   as records come in, at most 1 / ``RECORD_SHARE`` of the time);
5. marks the run complete with the study's summary.

Files in ``data/`` that the plan does not name (a copied chunk, notes) are never read; they
are named in a warning. Readers (``RunFolder.read``, ``RunFolder.scan``, ``tslip report``) read
only recorded, verified chunks, and refuse an incomplete run unless asked for what exists.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from . import store
from .parallel import capped
from .settings import ConfigError, whole_number

MANIFEST = "manifest.json"
DATA = "data"  # chunk files live in <run>/data/, so pandas.read_parquet(<run>/data) reads all
LOCK = ".tslip.lock"
#: What a chunk's record holds: its content, and the code that wrote it.
REVISION = ("tslip_version", "git_revision")
RECORD = ("rows", "bytes", "sha256", *REVISION)
#: What a chunk's record may also hold: the study's ``tally`` of the chunk (counts its worker
#: took from the rows it wrote, e.g. the sweep's statuses), trusted with the chunk's hash.
TALLY = "tally"
#: Chunks with fewer rows are decoded on the reading thread alone (``RunFolder.scan``).
SMALL_CHUNK_ROWS = 10_000
#: Chunks read, hashed and decoded at once when a store is scanned (``RunFolder.scan``):
#: hashing and decoding release the GIL, so the two cores share the work.
SCAN_THREADS = 2
#: A run rewrites its manifest with the records of the chunks it finished, but spends at most
#: 1 / RECORD_SHARE of its time on it (a rewrite waits RECORD_SHARE times as long as the last
#: one took): the manifest grows with the chunks, so a rewrite after every chunk would cost
#: time quadratic in their number on a large grid, with small chunks or on a fast cluster. A
#: kill then loses the records of at most that much finished work: those chunks' files exist
#: without a record, and a resume recomputes them.
RECORD_SHARE = 20


def config_digest(obj) -> str:
    """A short hash of everything that determines a run's numbers."""
    blob = json.dumps(obj, sort_keys=True, default=float)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class Digested:
    """A study's validated settings (a dataclass) whose fields are everything that determines
    its numbers: ``digest`` hashes them (``config_digest``), and the hash keys its run folder."""

    def digest(self) -> str:
        from dataclasses import asdict

        return config_digest(asdict(self))


def warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


@dataclass(frozen=True)
class Chunk:
    """One planned chunk: its number and, for fixed-size chunks, its index range."""

    key: int
    start: int | None = None
    stop: int | None = None

    @property
    def rows(self) -> int | None:
        return None if self.start is None else self.stop - self.start


@dataclass
class Check:
    """What verifying a run folder found."""

    trusted: dict[int, dict] = field(default_factory=dict)   # key -> chunk record
    damaged: list[tuple[str, str]] = field(default_factory=list)  # (file, why)
    missing: list[str] = field(default_factory=list)
    foreign: list[str] = field(default_factory=list)

    def problems(self) -> str:
        parts = [f"{f} ({why})" for f, why in self.damaged] + [f"{f} (missing)"
                                                               for f in self.missing]
        return ", ".join(parts[:5]) + (f" and {len(parts) - 5} more" if len(parts) > 5 else "")


def record_mismatch(pf, entry: dict, planned_rows: int | None = None,
                    table=None, config_hash: str | None = None) -> str | None:
    """Why a chunk whose bytes match its hash still does not match its record: its footer's
    row count against the record's (and the plan's), the config hash its footer records
    against the run's ``config_hash`` (a chunk of another run, its record forged), its ``idx``
    column (if it has one) against the recorded range [start, stop). None when it matches.
    ``table``: the chunk's columns already read, whose ``idx`` is used instead of reading it
    again."""
    import numpy as np

    rows = pf.metadata.num_rows
    if rows != entry.get("rows") or (planned_rows is not None and rows != planned_rows):
        return f"{rows} rows, recorded {entry.get('rows')}"
    made = footer_meta(pf).get("config_hash")
    if config_hash is not None and made is not None and made != config_hash:
        return f"it was made by a run of config {made}, not this run's {config_hash}"
    if "start" not in entry or "idx" not in pf.schema_arrow.names:
        return None
    source = table if table is not None and "idx" in table.column_names \
        else pf.read(columns=["idx"])
    if not np.array_equal(source.column("idx").to_numpy(),
                          np.arange(entry["start"], entry["stop"])):
        return f"its idx column is not its recorded range [{entry['start']}, {entry['stop']})"
    return None


def _lock_if_supported(fd: int) -> None:
    """flock(fd) exclusively, at once: ``BlockingIOError`` if another process holds it; a
    file system that does not lock folders is let be."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise
    except OSError:
        pass


class RunFolder:
    """One run folder of kind ``kind`` (sweep, fixed-points, basin, ...)."""

    def __init__(self, path: Path, kind: str) -> None:
        self.path = Path(path)
        self.kind = kind

    def chunk(self, k: int) -> Path:
        return self.path / DATA / f"chunk-{k:06d}.parquet"

    def manifest(self) -> dict | None:
        """The manifest, None when there is none; unreadable or malformed: ``ConfigError``."""
        path = self.path / MANIFEST
        if not path.exists():
            return None
        # no chunk can be trusted without its record: the run is made again, elsewhere
        again = "; move the folder away and run its command again"
        try:
            manifest = json.loads(path.read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            raise ConfigError(f"{path} is unreadable or not JSON{again}") from None
        chunks = manifest.get("chunks", []) if isinstance(manifest, dict) else None
        if not isinstance(chunks, list) or not all(
                isinstance(e, dict) and isinstance(e.get("file"), str) for e in chunks):
            raise ConfigError(f"{path} is not a tslip manifest (needs a list of chunk "
                              f"records){again}")
        why = self.malformed(manifest)
        if why:
            raise ConfigError(f"{path} is malformed: {why}{again}")
        if manifest.get("complete") and "n_chunks" not in manifest and "points" not in manifest:
            # nothing to count its records against (older runs, or records dropped from the
            # end with their counts): read as incomplete, which a rerun checks and finishes
            manifest.update(complete=False, unplanned=True)
        return manifest

    @staticmethod
    def malformed(manifest: dict) -> str | None:
        """What is wrong with the chunk list as a whole (None: nothing). Record k names
        ``data/chunk-k``, so no chunk is listed twice or outside ``data/``; the records are as
        many as the run planned (``n_chunks``, and the ``chunk_plan`` a study may record);
        index ranges, where recorded, tile [0, points) in order, each with as many rows as
        its range."""
        entries = manifest.get("chunks", [])
        for k, e in enumerate(entries):
            want = f"{DATA}/chunk-{k:06d}.parquet"
            if e["file"] != want:
                return f"chunk record {k} names {e['file']!r}, not {want}"
            rows = e.get("rows")
            if rows is not None and not (whole_number(rows) and rows >= 0):
                return f"chunk record {k} has rows = {rows!r}"
            size = e.get("bytes")
            if size is not None and not (whole_number(size) and size >= 0):
                return f"chunk record {k} has bytes = {size!r}"
            if "sha256" in e and not isinstance(e["sha256"], str):
                return f"chunk record {k} has sha256 = {e['sha256']!r:.40}"
        complete = manifest.get("complete")
        if complete is not None and not isinstance(complete, bool):
            return f"complete = {complete!r:.40} is not true or false"
        n = manifest.get("n_chunks")
        if n is not None and not whole_number(n):
            return f"n_chunks = {n!r} is not a whole number"
        if n is not None and n != len(entries):
            return f"it lists {len(entries)} chunks of the {n} the run planned"
        plan = manifest.get("chunk_plan")
        if plan is not None and not (isinstance(plan, list) and len(plan) == len(entries)):
            return f"its chunk plan does not list the {len(entries)} chunks it records"
        points = manifest.get("points")
        if points is not None and not (whole_number(points) and points >= 0):
            return f"points = {points!r} is not a whole number"
        ranged = ["start" in e and "stop" in e for e in entries]
        if any("start" in e or "stop" in e for e in entries) and not all(ranged):
            return "some chunk records have an index range and some do not"
        written = sum(e.get("rows") or 0 for e in entries)
        if points is not None and manifest.get("complete") and written != points:
            return f"its chunks record {written:,} rows of the run's {points:,} points"
        if entries and all(ranged):
            if not all(whole_number(e["start"]) and whole_number(e["stop"]) for e in entries):
                return "a chunk record's range is not whole numbers"
            edge = 0
            for k, e in enumerate(entries):
                if e["start"] != edge or e["stop"] < e["start"]:
                    return f"chunk record {k} covers [{e['start']}, {e['stop']}), expected " \
                           f"to start at {edge}"
                if e.get("rows") is not None and e["rows"] != e["stop"] - e["start"]:
                    return f"chunk record {k} has {e['rows']} rows for a range of " \
                           f"{e['stop'] - e['start']}"
                edge = e["stop"]
            if points is not None and edge != points:
                return f"its chunks cover {edge:,} of the run's {points:,} points"
        return None

    def foreign(self, manifest: dict) -> list[str]:
        """Files in ``data/`` that the manifest does not list (temp files aside)."""
        names = {Path(e["file"]).name for e in manifest.get("chunks", [])}
        data_dir = self.path / DATA
        if not data_dir.is_dir():
            return []
        return [f"{DATA}/{p.name}" for p in sorted(data_dir.iterdir())
                if p.name not in names and not store.is_temp(p)]

    def require(self, kind: str | None = None) -> dict:
        """The manifest of an existing run (of ``kind``); anything else is a ``ConfigError``."""
        if not self.path.is_dir():
            raise ConfigError(f"no such run folder: {self.path}")
        manifest = self.manifest()
        if manifest is None or "chunks" not in manifest or "config_hash" not in manifest:
            raise ConfigError(f"{self.path} is not a tslip run folder (needs a {MANIFEST} "
                              "with a chunk list)")
        kind = kind or self.kind
        if manifest.get("kind", "sweep") != kind:
            raise ConfigError(f"{self.path} holds a {manifest.get('kind')} run, not a {kind} run")
        return manifest

    @contextlib.contextmanager
    def lock(self):
        """Hold the folder's writer lock; a second writer is refused.

        The lock is taken on its lock file (the one earlier versions take) and on the run's
        ``data/`` folder, so that deleting the lock file while a run holds it does not let a
        second writer in (``data/``, not the run folder: ``flock RUN tslip ... out=RUN`` must
        not refuse itself). Where ``data/`` cannot be locked (not a folder yet: the run refuses
        it next; a file system without locks on folders), the lock file alone holds.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        data = self.path / DATA
        with contextlib.suppress(FileExistsError):
            data.mkdir()
        try:
            folder = os.open(data, os.O_RDONLY | os.O_DIRECTORY)
        except OSError:
            folder = None
        try:
            with open(self.path / LOCK, "a+") as fh:
                try:
                    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    if folder is not None:
                        _lock_if_supported(folder)
                except BlockingIOError:
                    raise ConfigError(f"{self.path} is being written by another tslip "
                                      "process; wait for it to finish or choose another "
                                      "out=") from None
                yield
        finally:
            if folder is not None:
                os.close(folder)

    def verify(self, manifest: dict, planned: list[Chunk] | None = None) -> Check:
        """Check every recorded chunk against its record (hash, footer, rows)."""
        import pyarrow.parquet as pq

        check = Check()
        entries = manifest.get("chunks", [])
        for k, entry in enumerate(entries):
            if not isinstance(entry, dict) or "file" not in entry:
                raise ConfigError(f"{self.path / MANIFEST} has a malformed chunk entry")
            name = entry["file"]
            if "sha256" not in entry:
                check.missing.append(name)
                continue
            path = self.path / name
            why = None
            try:
                data = path.read_bytes()
            except OSError as exc:
                why = "missing" if not path.exists() else f"unreadable: {exc.strerror}"
                data = b""
            if why is None and len(data) != entry.get("bytes"):
                why = f"{len(data)} bytes, recorded {entry.get('bytes')}"
            if why is None and store.sha256(data) != entry["sha256"]:
                why = "content hash does not match"
            if why is None:
                try:
                    import pyarrow as pa

                    pf = pq.ParquetFile(pa.BufferReader(data))
                except Exception:  # noqa: BLE001 - any unreadable footer
                    pf, why = None, "Parquet footer does not read"
                if pf is not None:
                    why = record_mismatch(pf, entry, None if planned is None or k >= len(planned)
                                          else planned[k].rows,
                                          config_hash=manifest.get("config_hash"))
            if why is None:
                # the tally the chunk's own (hashed) metadata holds, not the manifest's copy
                check.trusted[k] = {**{key: v for key, v in entry.items() if key != TALLY},
                                    **footer_tally(pf)}
            else:
                check.damaged.append((name, why))
        check.foreign = self.foreign(manifest)
        return check

    def scan(self, columns: list[str] | None = None, partial: bool = False,
             filter=None, threads: int = SCAN_THREADS, dictionary: list[str] | None = None,
             incomplete_ok: bool = False, skipped: list | None = None) -> Iterator:
        """Yield one pyarrow Table per trusted chunk, verifying each chunk's bytes as read.

        An incomplete run is refused unless ``partial`` or ``incomplete_ok`` (a study's own
        summary, made before its run is marked complete). A damaged or missing chunk raises
        ``ConfigError`` naming it, unless ``partial`` (what a report of what exists wants):
        then it is skipped, and named with the reason in ``skipped`` (a list) if given.
        ``threads`` > 1 (the default ``SCAN_THREADS``) reads, hashes and decodes that many
        chunks at once (hashing and decoding release the GIL), still yielding them in order,
        at most ``2 * threads`` ahead of the consumer. ``dictionary`` names (string) columns to
        decode as dictionary arrays, which skips building their strings.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        manifest = self.require()
        if not manifest.get("complete") and not (partial or incomplete_ok):
            raise ConfigError(self.incomplete_message(manifest))
        if not incomplete_ok:  # (a study's own summary: its run has warned already)
            for name in self.foreign(manifest):
                warn(f"ignoring {self.path / name}: not a chunk of this run")

        def skip(entry, why):
            if skipped is not None:
                skipped.append((entry["file"], why))

        def load(entry):
            """The chunk's table, or None for a chunk ``partial`` skips."""
            if "sha256" not in entry:
                if partial:
                    return skip(entry, "not recorded")  # a kill may leave its file unrecorded
                raise ConfigError(self.incomplete_message(manifest))
            path = self.path / entry["file"]
            try:
                data, why = path.read_bytes(), None
            except OSError as exc:
                data = None
                why = "missing" if not path.exists() else f"unreadable: {exc.strerror or exc}"
            if data is not None and store.sha256(data) != entry["sha256"]:
                why = "damaged"
            if why is not None:
                if partial:
                    return skip(entry, why)
                state = {"missing": "missing", "damaged": "damaged (its content does not "
                         "match the manifest's hash)"}.get(why, f"damaged ({why})")
                raise ConfigError(f"{path} is {state}; rerun the command that made it to "
                                  "recompute it")
            try:
                pf = pq.ParquetFile(pa.BufferReader(data), read_dictionary=dictionary)
                if filter is None and (columns is None
                                       or set(columns) <= set(pf.schema_arrow.names)):
                    # the file's own reader: pq.read_table builds a dataset per file, about
                    # 8 ms even for the small chunks of a fixed-point or control run;
                    # pyarrow's threads pay off only on a large chunk
                    table = pf.read(columns=columns,
                                    use_threads=pf.metadata.num_rows >= SMALL_CHUNK_ROWS)
                else:
                    table = pq.read_table(pa.BufferReader(data), columns=columns,
                                          filters=filter)
            except (pa.ArrowInvalid, KeyError, OSError) as exc:
                # bytes that match their hash but do not decode, or lack a column read here
                why = (f"it lacks the column {exc.args[0]!r}" if isinstance(exc, KeyError)
                       else f"it does not decode: {str(exc).splitlines()[0]}")
                if partial:
                    return skip(entry, why)
                raise ConfigError(f"{path} is damaged ({why}); rerun the command that made "
                                  "it to recompute it") from None
            # a filtered table has fewer rows than its range: read idx from the file then
            why = record_mismatch(pf, entry, table=table if filter is None else None,
                                  config_hash=manifest.get("config_hash"))
            if why is not None:
                if partial:
                    return skip(entry, why)
                raise ConfigError(f"{path} does not match its record ({why}); rerun the "
                                  "command that made it to recompute it")
            return table

        entries = manifest["chunks"]
        if threads <= 1:
            for entry in entries:
                table = load(entry)
                if table is not None:
                    yield table
            return
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as pool:
            pending = deque()
            todo = iter(entries)
            try:
                for entry in todo:
                    pending.append(pool.submit(load, entry))
                    if len(pending) >= 2 * threads:
                        break
                while pending:
                    table = pending.popleft().result()
                    nxt = next(todo, None)
                    if nxt is not None:
                        pending.append(pool.submit(load, nxt))
                    if table is not None:
                        yield table
            finally:
                for f in pending:
                    f.cancel()

    def incomplete_message(self, manifest: dict) -> str:
        entries = manifest.get("chunks", [])
        done = sum("sha256" in e for e in entries)
        what = (f"{done} chunks recorded, but not how many its run planned (n_chunks)"
                if manifest.get("unplanned") else f"{done} of {len(entries)} chunks written")
        return (f"{self.path} is incomplete: {what}; rerun the command that made it to finish "
                f"it (or pass --partial to report what exists)")

    def read(self, columns: list[str] | None = None, order: str | None = "idx",
             partial: bool = False, incomplete_ok: bool = False, each=None):
        """All trusted chunks (optionally some columns) as one DataFrame, sorted by ``order``
        (``partial``, ``incomplete_ok``: as ``scan``); ``each(table)``, if given, is applied
        to every verified chunk's table before they are joined."""
        import pyarrow as pa

        cols = None if columns is None else list(dict.fromkeys(
            ([order] if order else []) + list(columns)))
        tables = list(self.scan(cols, partial=partial, incomplete_ok=incomplete_ok))
        if each is not None:
            tables = [each(t) for t in tables]
        if not tables:
            raise ConfigError(f"{self.path} holds no {self.kind} chunks")
        frame = pa.concat_tables(tables).to_pandas()
        if order:
            frame = frame.sort_values(order, kind="stable").reset_index(drop=True)
        return frame


def is_complete(path: Path, kind: str | None = None, digest: str | None = None) -> bool:
    """Whether ``path`` holds a complete run (of ``kind``, with config hash ``digest``)."""
    if run_problem(path, kind) is not None:
        return False
    return digest is None or RunFolder(path, kind or "run").manifest().get("config_hash") \
        == digest


def _recorded_extra(folder: Path, relative: str, damaged, remake: str) -> dict | None:
    """The record (bytes, sha256) the run keeps of its file ``relative``: in its manifest's
    ``summary.extras`` by file name (``_by_file_name``; ``tslip fixed-points``, ``tslip
    control``), or in a simulation's ``SIMULATE_RECORD`` under ``files.<relative>``; None when
    the run records no files (older runs). A run that records its files but not this one, or
    records it malformed, does not vouch for the file: ``damaged(why)``; a damaged record is
    refused as itself (``checked_file``, ``remake``)."""
    rel = Path(relative)
    if (folder / SIMULATE_RECORD).is_file() and relative != SIMULATE_RECORD:
        where = folder / SIMULATE_RECORD
        holder, key = checked_file(folder, SIMULATE_RECORD, remake), "files"
    elif len(rel.parts) == 2 and rel.parts[0] == "extras":
        where = folder / MANIFEST
        holder, key = (RunFolder(folder, "run").manifest() or {}).get("summary"), "extras"
    else:
        return None
    if not isinstance(holder, dict) or key not in holder:
        return None  # a run that records no files
    extras = holder[key]
    if not isinstance(extras, dict):
        raise damaged(f"its run's records in {where} are malformed")
    record = _by_file_name(extras).get(rel.name)
    if record is None:
        raise damaged(f"not recorded in {where}")
    if not isinstance(record, dict) or not isinstance(record.get("sha256"), str):
        raise damaged(f"its record in {where} is malformed")
    return record


def records_hold(folder: Path, records) -> bool:
    """Whether every file that ``records`` (file name -> {bytes, sha256}, as
    ``store.write_table`` returns them) names in ``folder`` is there with those bytes: a run
    whose recorded files are damaged or gone is not done (``tslip reproduce`` runs its stage
    again). None: the run records no files (an earlier version's), which holds, as
    ``checked_file`` reads such files on their columns."""
    if records is None:
        return True
    if not isinstance(records, dict) or not records:
        return False
    for name, record in records.items():
        if not (isinstance(name, str) and name and "\0" not in name
                and Path(name).name == name and isinstance(record, dict)):
            return False
        try:
            data = (Path(folder) / name).read_bytes()
        except (OSError, ValueError):
            return False
        if _differs(data, record) is not None:
            return False
    return True


def extras_hold(folder: Path) -> bool:
    """Whether the files in ``extras/`` that a run's manifest records (``summary.extras``: by
    file name, or by stem for the fixed-point tables, all Parquet) are intact; a run that
    records none holds."""
    summary = (RunFolder(folder, "run").manifest() or {}).get("summary")
    if summary is None:
        return True
    if not isinstance(summary, dict):
        return False
    extras = summary.get("extras")
    if extras is None or extras == {}:
        return True
    if not isinstance(extras, dict):
        return False
    return records_hold(Path(folder) / "extras", _by_file_name(extras))


def _by_file_name(records: dict) -> dict:
    """A run's file records keyed by file name: the fixed-point tables of earlier versions
    are keyed by stem (all Parquet)."""
    return {(k if Path(k).suffix else f"{k}.parquet"): r for k, r in records.items()}


def _differs(data: bytes, record: dict) -> str | None:
    """Why ``data`` are not the bytes of the file that ``record`` (bytes, sha256) describes;
    None when they are."""
    if "bytes" in record and len(data) != record["bytes"]:
        return f"{len(data)} bytes, its run recorded {record['bytes']}"
    if store.sha256(data) != record.get("sha256"):
        return "content hash does not match its run's record"
    return None


def checked_file(folder: Path, relative: str, remake: str, columns=(), text=(),
                 rows: bool = True, check=None):
    """The file ``relative`` of the run at ``folder`` that is not one of its chunks, read and
    checked: a table (.parquet, .csv: a pandas DataFrame) or a JSON object (a dict).

    Where the run's manifest records the file's hash, the bytes must match it before they
    are read. ``columns`` (numeric) and ``text`` (any dtype) must be there, with at least one
    row unless ``rows`` is false; a JSON file must hold an object; ``check(obj)`` returns what
    else is wrong (None: nothing). Anything wrong is a one-line ``ConfigError`` naming the
    file and ``remake``, the command that writes it again. A missing file that the run
    records is damage too; one it does not record (a run of an earlier version) stays a
    ``FileNotFoundError`` (the caller's: a figure whose data is missing is skipped).
    """
    import io

    import pandas as pd

    path = Path(folder) / relative

    def damaged(why: str) -> ConfigError:
        why = " ".join(str(why).split())
        why = why if len(why) <= 160 else why[:157] + "..."
        return ConfigError(f"{path} is damaged ({why}); rerun `{remake}`")

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        if _recorded_extra(Path(folder), relative, damaged, remake) is not None:
            raise damaged("missing, though its run records it") from None
        raise
    except OSError as exc:
        raise damaged(f"unreadable: {exc.strerror or exc}") from None
    record = _recorded_extra(Path(folder), relative, damaged, remake)
    why = _differs(data, record) if record is not None else None
    if why is not None:
        raise damaged(why)
    kind = {".parquet": "Parquet", ".csv": "CSV", ".json": "JSON"}[path.suffix]
    try:
        if kind == "Parquet":
            got = pd.read_parquet(io.BytesIO(data))
        elif kind == "CSV":
            got = pd.read_csv(io.BytesIO(data))
        else:
            got = json.loads(data)
    except Exception as exc:  # noqa: BLE001 - whatever the parser makes of damaged bytes
        first = (str(exc).strip().splitlines() or [""])[0]
        raise damaged(f"not readable as {kind}: {type(exc).__name__}"
                      + (f": {first}" if first else "")) from None
    if kind == "JSON":
        if not isinstance(got, dict):
            raise damaged(f"holds a JSON {type(got).__name__}, not an object")
    else:
        missing = [c for c in (*columns, *text) if c not in got.columns]
        if missing:
            raise damaged("no column " + ", ".join(missing))
        if rows and got.empty:
            raise damaged("no rows")
        wrong = [c for c in columns if len(got) and not pd.api.types.is_numeric_dtype(got[c])]
        if wrong:
            raise damaged("column " + ", ".join(wrong) + " is not numeric")
    why = check(got) if check is not None else None
    if why:
        raise damaged(why)
    return got


def run_problem(path: Path, kind: str | None = None) -> str | None:
    """Why ``path`` is not a complete run (of ``kind``): None when it is one, ``"missing"``
    when it holds no run at all, else what is wrong ("incomplete", a damaged manifest, a run
    of another kind), in words that follow "the run at <path> is"."""
    path = Path(path)
    if kind == "simulate":  # a simulation keeps a record, not a manifest
        return None if (path / SIMULATE_RECORD).is_file() else "missing"
    try:
        manifest = RunFolder(path, kind or "run").manifest()
    except ConfigError as exc:
        return f"damaged ({exc})"
    if manifest is None:
        return "missing"
    if kind is not None and manifest.get("kind", "sweep") != kind:
        return f"a {manifest.get('kind', 'sweep')} run, not a {kind} run"
    if not manifest.get("complete"):
        return "incomplete"
    return None


DASK_EXTRA = "backend=dask needs the dask extra: pip install 'tslip[dask]'"


#: What ``_identity`` returns when no answer came in time.
NO_ANSWER = "no answer"


def _identity(address: str, timeout: float) -> str:
    """The ``type`` a Dask server at ``address`` gives for itself (``Scheduler``, ``Worker``),
    ``NO_ANSWER`` after ``timeout`` seconds, or why it gives none: distributed's ``identity``
    call, in a daemon thread of its own (so that a caller inside an event loop can make it too,
    and a name lookup that hangs does not hold the caller past ``timeout``)."""
    import asyncio
    import threading

    async def ask():
        from distributed.core import rpc

        server = rpc(address, timeout=timeout)
        try:
            return await asyncio.wait_for(server.identity(), timeout)
        finally:
            await server.close_rpc()

    answer = [NO_ANSWER]

    def run() -> None:
        try:
            info = asyncio.run(ask())
        except (TimeoutError, asyncio.TimeoutError):
            return
        except Exception as exc:  # noqa: BLE001 - whatever a non-Dask server's bytes give
            answer[0] = f"{type(exc).__name__}: {str(exc)[:80]}".rstrip(": ")
            return
        kind = info.get("type") if isinstance(info, dict) else None
        answer[0] = kind if isinstance(kind, str) else f"identity {str(info)[:80]}"

    thread = threading.Thread(target=run, name="tslip-dask-identity", daemon=True)
    thread.start()
    thread.join(timeout)
    return answer[0]


@dataclass(frozen=True)
class Backend:
    """Where chunks run: ``loky`` processes here, or a Dask cluster (``scheduler`` local or
    tcp://HOST:PORT)."""

    n_jobs: int = 1
    kind: str = "loky"
    scheduler: str = "local"

    def check(self, timeout: float = 5.0) -> None:
        """Refuse, before any work or write, a Dask backend that cannot run: the extra not
        installed, or a scheduler address that distributed does not read as tcp://HOST:PORT
        or at which no Dask scheduler answers within ``timeout`` seconds (distributed's own
        ``identity`` call: a port that takes TCP connections, a dashboard's or a worker's, is
        not a scheduler)."""
        if self.kind != "dask":
            return
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise ConfigError(DASK_EXTRA)
        if self.scheduler == "local":
            return
        import socket

        from distributed.comm.addressing import parse_address, parse_host_port

        try:
            protocol, location = parse_address(self.scheduler, strict=True)
            host, port = parse_host_port(location)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"scheduler must be tcp://HOST:PORT, got {self.scheduler!r} "
                              f"({exc})") from None
        if protocol != "tcp" or not host or not 0 < port < 65536:
            raise ConfigError(f"scheduler must be tcp://HOST:PORT, got {self.scheduler!r}")
        deadline = time.monotonic() + timeout  # one deadline for both checks
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise ConfigError(f"scheduler: nothing answers at {self.scheduler} "
                              f"({exc.strerror or exc})") from None
        answer = _identity(self.scheduler, max(deadline - time.monotonic(), 0.1))
        if answer == NO_ANSWER:
            raise ConfigError(f"scheduler: no Dask scheduler answered at {self.scheduler} "
                              f"within {timeout:g} s")
        if answer != "Scheduler":
            raise ConfigError(f"scheduler: {self.scheduler} answers, but not as a Dask "
                              f"scheduler ({answer})")

    @contextlib.contextmanager
    def parallel(self, n_chunks: int):
        """A ``joblib.Parallel`` for ``n_chunks`` chunks: never more workers than chunks, and
        on this machine never more than its CPUs (with a warning)."""
        import joblib

        if self.kind == "loky":
            yield joblib.Parallel(n_jobs=max(1, min(capped(self.n_jobs), n_chunks)),
                                  backend="loky",
                                  return_as="generator_unordered")
            return
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError(DASK_EXTRA) from None
        cluster = None
        if self.scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, min(self.n_jobs, n_chunks)),
                                   threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(self.scheduler)
        try:
            with joblib.parallel_config(backend="dask"):
                yield joblib.Parallel(n_jobs=-1, return_as="generator_unordered")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


#: The record ``tslip simulate`` writes in its out folder (``tslip.simulation``): a folder
#: holding it is a simulation's.
SIMULATE_RECORD = "simulate.json"


def foreign_contents(path: Path, own: str | None = None) -> str | None:
    """What folder ``path`` holds that belongs to a run, so that another command must not
    write into it (a report's figures would replace, or remove, the run's own): a run's
    manifest, a simulation's record (unless ``own`` names it, the command's own), or a run's
    chunk folder; None if nothing."""
    if (path / MANIFEST).is_file():
        try:
            kind = (RunFolder(path, "run").manifest() or {}).get("kind", "sweep")
        except ConfigError:  # a damaged manifest still says a run is there
            kind = None
        return f"a {kind} run" if isinstance(kind, str) else "a run's manifest"
    if own != SIMULATE_RECORD and (path / SIMULATE_RECORD).is_file():
        return "a simulate run"
    if (path.parent / MANIFEST).is_file() and path.name == DATA:
        return "a run's chunks"
    return None


def _holds_run(folder: Path) -> bool:
    """Whether ``folder`` is a tslip run's: its manifest.json or simulate.json is a JSON
    object that a run writes (a config hash, or a simulation's config), not just any file of
    that name."""
    for name, key in ((MANIFEST, "config_hash"), (SIMULATE_RECORD, "config")):
        try:
            record = json.loads((folder / name).read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            continue
        if isinstance(record, dict) and key in record:
            return True
    return False


def _inside_run(path: Path, names=None) -> Path | None:
    """The first of ``path`` and the folders above it (symbolic links followed) that is a
    folder in a run's folder (``_holds_run`` of its parent), among ``names`` if given (a
    run's ``data/``, ``extras/``); None."""
    here = Path(os.path.realpath(path))
    for above in (here, *here.parents):
        parent = above.parent
        if (names is None or above.name in names) and above != parent and _holds_run(parent):
            return above
    return None


def refuse_foreign(where: str, path: Path, own: str | None = None, run: bool = True) -> None:
    """``ConfigError`` if ``path`` holds another command's run (``foreign_contents``), or
    lies in another run's folder: anywhere in it for a ``run`` (or a folder of runs), in its
    ``data/`` or ``extras/`` for a report (whose default is ``<run>/report``)."""
    what = foreign_contents(Path(path), own)
    if what is not None:
        raise ConfigError(f"{where}: {path} holds {what}; choose another folder")
    inside = _inside_run(path, None if run else (DATA, "extras"))
    if inside is not None:
        where_in = f"the {inside.name}/ folder of " if not run else ""
        raise ConfigError(f"{where}: {path} is inside {where_in}the run at {inside.parent}; "
                          "choose another folder")


def check_target(folder: RunFolder, digest: str) -> dict | None:
    """Refuse an out= folder that holds something else; returns its manifest (None if new).

    Called when a run is planned, before any work, and again under the lock.
    """
    if folder.path.exists() and not folder.path.is_dir():
        raise ConfigError(f"{folder.path} exists and is not a folder")
    inside = _inside_run(folder.path)  # a run within another run's folder
    if inside is not None:
        raise ConfigError(f"{folder.path} is inside the run at {inside.parent}; choose a "
                          "folder outside it")
    old = folder.manifest()
    if old is None:
        def ours(p):  # the lock, a killed writer's temp files, the empty data/ a lock makes
            return p.name == LOCK or store.is_temp(p) or (
                p.name == DATA and p.is_dir() and not any(p.iterdir()))

        if folder.path.is_dir() and not all(ours(p) for p in folder.path.iterdir()):
            raise ConfigError(f"{folder.path} exists and is not a tslip run folder")
        return None
    if old.get("kind", "sweep") != folder.kind:
        raise ConfigError(f"{folder.path} holds a {old.get('kind', 'sweep')} run, not a "
                          f"{folder.kind} run; choose another out=")
    if old.get("config_hash") != digest:
        raise ConfigError(
            f"{folder.path} holds a {folder.kind} of another config (hash "
            f"{old.get('config_hash')}, this one {digest}); choose another out=")
    return old


def _compute(work: Callable, chunk: Chunk, path: str, meta: dict,
             tally: Callable | None = None) -> tuple[int, dict]:
    """Worker side: compute one chunk and write it atomically; returns its record. With
    ``tally``, ``tally(frame)`` goes into the record and into the file's own metadata, where
    the hash covers it (a resume takes it from there, ``footer_tally``)."""
    frame = work(chunk)
    if chunk.rows is not None and len(frame) != chunk.rows:
        raise RuntimeError(f"chunk {chunk.key} has {len(frame)} rows, planned {chunk.rows}")
    if tally is None:
        return chunk.key, store.write_table(frame, Path(path), meta)
    counts = tally(frame)
    return chunk.key, {**store.write_table(frame, Path(path), {**meta, TALLY: counts}),
                       TALLY: counts}


def footer_meta(pf) -> dict:
    """The ``meta`` a chunk's Parquet metadata holds (``store.arrow_parquet_bytes``), or {}."""
    try:
        meta = json.loads((pf.schema_arrow.metadata or {})[b"tslip"])
    except (KeyError, ValueError, TypeError):
        return {}
    return meta if isinstance(meta, dict) else {}


def footer_tally(pf) -> dict:
    """{TALLY: counts} from a chunk's Parquet metadata (``_compute``), or {} if it has none."""
    meta = footer_meta(pf)
    return {TALLY: meta[TALLY]} if TALLY in meta else {}


def tally_total(manifest: dict) -> dict[str, int] | None:
    """The sum of the chunks' tallies (name -> count), or None if a written chunk has none,
    or one that does not add up to its rows: then the caller counts from the store itself."""
    def counts(tally) -> bool:
        return isinstance(tally, dict) and all(
            isinstance(k, str) and type(v) is int and v >= 0 for k, v in tally.items())

    total: dict[str, int] = {}
    for entry in manifest.get("chunks", []):
        if "sha256" not in entry:
            continue
        tally = entry.get(TALLY)
        if not counts(tally) or sum(tally.values()) != entry.get("rows"):
            return None
        for k, v in tally.items():
            total[k] = total.get(k, 0) + v
    return total


class _Records:
    """The manifest of a running study, rewritten as its chunks' records come in: at once if
    the last rewrite is ``RECORD_SHARE`` times its own duration ago, otherwise by a timer
    when that time comes (a record never waits for the next chunk). ``close`` writes what is
    left; a failed timed write is raised there, or at the next record."""

    def __init__(self, path: Path, manifest: dict) -> None:
        self.path, self.manifest = path, manifest
        self.lock = threading.Lock()
        self.pending = 0
        self.due = time.perf_counter()
        self.timer = None
        self.failed: BaseException | None = None
        self.closed = False

    def add(self, entry: dict, record: dict) -> None:
        """``entry.update(record)``, and the manifest rewritten when due."""
        with self.lock:
            self._raise()
            entry.update(record)
            self.pending += 1
            wait = self.due - time.perf_counter()
            if wait <= 0.0:
                self._write()
            elif self.timer is None:
                self.timer = threading.Timer(wait, self._timed)
                self.timer.daemon = True
                self.timer.start()

    def close(self, quiet: bool = False) -> None:
        """Write what is left and stop the timer; then raise a failed timed write, unless
        ``quiet`` (another error is on its way out: it must not be hidden)."""
        with self.lock:
            self.closed = True
            if self.timer is not None:
                self.timer.cancel()
                self.timer = None
            try:
                self._write()
            except BaseException:
                if not quiet:
                    raise
            if not quiet:
                self._raise()

    def _timed(self) -> None:
        with self.lock:
            self.timer = None
            if self.closed:  # close has run (or was interrupted): the folder may be another's
                return
            try:
                self._write()
            except BaseException as exc:  # noqa: BLE001 - raised in the run's own thread
                self.failed = exc

    def _raise(self) -> None:
        if self.failed is not None:
            failed, self.failed = self.failed, None
            raise failed

    def _write(self) -> None:
        if not self.pending:
            return
        start = time.perf_counter()
        store.write_json(self.manifest, self.path)
        self.pending = 0
        end = time.perf_counter()
        self.due = end + RECORD_SHARE * (end - start)


def run_chunks(folder: RunFolder, digest: str, meta: dict, chunks: list[Chunk],
               work: Callable, summarize: Callable[[RunFolder], dict],
               backend: Backend = Backend(), progress=None,
               weight: Callable[[Chunk], int] | None = None, extra: dict | None = None,
               tally: Callable | None = None) -> dict:
    """Run (or resume) a chunked study into ``folder``; returns its summary.

    ``work(chunk)`` returns the chunk's DataFrame (a picklable callable, it runs in a worker);
    ``summarize(folder)`` makes the summary from the finished store; ``weight(chunk)`` is what
    the progress meter counts (default: 1 per chunk); ``extra`` goes into the manifest.
    ``tally(frame)`` (picklable; it runs in the worker on the chunk it wrote) returns counts
    (name -> int) kept in the chunk's record, so that ``summarize`` may add them up
    (``tally_total``) instead of reading the store again.
    """
    from .progress import NoProgress

    progress = progress or NoProgress()
    weight = weight or (lambda c: 1)
    check_target(folder, digest)
    with folder.lock():
        old = check_target(folder, digest)
        data = folder.path / DATA
        if data.exists() and not data.is_dir():
            raise ConfigError(f"{data} is not a folder; move it away (it is where the "
                              "chunks go)")
        for c in chunks:
            path = folder.chunk(c.key)
            if path.exists() and not path.is_file():
                raise ConfigError(f"{path} is not a file; move it away (a chunk goes there)")
        data.mkdir(parents=True, exist_ok=True)
        for stale in [*folder.path.glob(".*.tmp"), *(folder.path / DATA).glob(".*.tmp")]:
            stale.unlink()  # left by a killed writer (we hold the lock: none is live)
        entries = [{"file": f"{DATA}/{folder.chunk(c.key).name}",
                    **({} if c.start is None else {"start": c.start, "stop": c.stop})}
                   for c in chunks]
        manifest = {**meta, "kind": folder.kind, "config_hash": digest, **(extra or {}),
                    "n_chunks": len(chunks), "chunks": entries, "complete": False}
        if old is not None:
            check = folder.verify({**old, "chunks": old.get("chunks", [])[:len(chunks)]},
                                  chunks)
            for name, why in check.damaged:
                warn(f"recomputing {name}: {why}")
            for name in check.foreign:
                warn(f"ignoring {name}: not a chunk of this run")
            made_by = {key: meta.get(key) for key in REVISION}
            for k, record in check.trusted.items():
                other = {key: record.get(key) for key in REVISION}
                if other != made_by:  # a resume never mixes two versions of the code
                    warn(f"recomputing {record['file']}: written by tslip "
                         f"{other['tslip_version']} at git {other['git_revision']}, this is "
                         f"{made_by['tslip_version']} at git {made_by['git_revision']}")
                    continue
                entries[k].update({key: record[key] for key in (*RECORD, TALLY)
                                   if key in record})
        store.write_json(manifest, folder.path / MANIFEST)

        todo = [c for c in chunks if "sha256" not in entries[c.key]]
        t0 = time.perf_counter()
        progress.start(sum(weight(c) for c in chunks), sum(weight(c) for c in chunks
                                                             if c not in todo))
        try:
            if todo:
                with backend.parallel(len(todo)) as parallel:
                    import joblib

                    jobs = (joblib.delayed(_compute)(work, c, str(folder.chunk(c.key)), meta,
                                                     tally)
                            for c in todo)
                    by_key = {c.key: c for c in todo}
                    book = _Records(folder.path / MANIFEST, manifest)
                    try:
                        for key, record in parallel(jobs):
                            book.add(entries[key],
                                     {**record, **{k: meta.get(k) for k in REVISION}})
                            progress.advance(weight(by_key[key]))
                    except BaseException:
                        book.close(quiet=True)  # what is finished stays recorded
                        raise
                    book.close()
        finally:
            progress.close()
        summary = {**summarize(folder), "wall_time_s": time.perf_counter() - t0,
                   "computed_chunks": len(todo), "computed": sum(weight(c) for c in todo)}
        manifest.update(complete=True, summary=summary)
        store.write_json(manifest, folder.path / MANIFEST)
    return summary
