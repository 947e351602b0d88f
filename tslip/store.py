"""Writing results safely: atomic files (temp name, then rename), content hashes, provenance.

Every file tslip writes goes through ``write_bytes``: the bytes land in a temp file beside the
target, then replace it in one rename, so a reader never sees half a file and a killed run
leaves only temp files (``.<name>.<random>.tmp``), which the next run of the same folder
removes while it holds the folder's lock. Files get the process umask's permissions (not
mkstemp's 0600), so that Dask workers on a shared file system can read them.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pandas loads with the first table, not with the store
    import pandas as pd


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


def git_revision() -> str:
    """The git revision of the tslip source tree, or "unknown" outside a checkout."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=5).stdout
        return rev + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(resolved_config: dict) -> dict:
    """What every result records: the resolved config, the package version, the git revision."""
    from ._version import __version__

    return {"config": resolved_config, "tslip_version": __version__, "git_revision": git_revision()}


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def is_temp(path: Path) -> bool:
    """A temp file left by ``write_bytes`` (an interrupted write)."""
    return path.name.startswith(".") and path.name.endswith(".tmp")


def write_bytes(data: bytes, path: Path) -> None:
    """Write ``data`` to ``path`` atomically, with the umask's permissions."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # no fsync: the rename is atomic against a killed process (the page cache keeps the
        # bytes); only a power cut could lose a just-written chunk, which the hash then catches
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename in (None, tmp):  # name the target
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


#: Parquet writer settings. zstd; string columns (the statuses) dictionary-encoded; floating
#: columns byte-stream-split, so that zstd sees their sign/exponent bytes apart from the
#: mantissas (about 35 % smaller than snappy with dictionaries, and faster to write). zstd
#: level -1 (its fast mode) and min/max statistics only for the columns that are not floating
#: (idx, statuses, flags; float states of a 20,000-row chunk's one row group hardly narrow a
#: filter): a full-sweep chunk written in 28.0 / 28.6 against 35.0 / 35.8 ms with level 1
#: and every column's statistics (medians of 24 chunks, two runs), 0.2 % larger. Level 1 was
#: 0.6 % larger than level 3 and a third cheaper to write. The encodings name Arrow type
#: families, resolved per table by ``parquet_options``.
PARQUET_OPTIONS = {"compression": "zstd", "compression_level": -1, "use_dictionary": "string",
                   "use_byte_stream_split": "floating", "write_statistics": "not floating"}


def parquet_options(schema) -> dict:
    """``PARQUET_OPTIONS`` as ``pyarrow.parquet.write_table`` keywords for this schema."""
    import pyarrow as pa

    families = {"string": lambda t: pa.types.is_string(t) or pa.types.is_large_string(t),
                "floating": pa.types.is_floating,
                "not floating": lambda t: not pa.types.is_floating(t)}
    options = dict(PARQUET_OPTIONS)
    for key in ("use_dictionary", "use_byte_stream_split", "write_statistics"):
        family = families[options[key]]
        options[key] = [f.name for f in schema if family(f.type)] or False
    return options


def parquet_bytes(frame: pd.DataFrame, meta: dict | None = None) -> bytes:
    """``frame`` as Parquet bytes; ``meta`` is kept in the schema metadata under "tslip"."""
    import pyarrow as pa

    return arrow_parquet_bytes(pa.Table.from_pandas(frame, preserve_index=False), meta)


def arrow_parquet_bytes(table, meta: dict | None = None) -> bytes:
    """A pyarrow Table as Parquet bytes; ``meta`` goes into the schema metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if meta is not None:
        md = dict(table.schema.metadata or {})
        md[b"tslip"] = json.dumps(meta).encode()
        table = table.replace_schema_metadata(md)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **parquet_options(table.schema))
    return sink.getvalue().to_pybytes()


def write_table(frame, path: Path, meta: dict | None = None, threads: int = 1) -> dict:
    """Write ``frame`` (a pandas DataFrame or a pyarrow Table) atomically as CSV or Parquet (by
    suffix); Parquet keeps ``meta``. A pyarrow Table is written by pyarrow's own writers (its
    CSV on ``threads`` threads), a DataFrame's CSV by pandas.

    Returns the record of what was written: rows, bytes and sha256 of the file.
    """
    path = Path(path)
    arrow = not hasattr(frame, "to_csv")
    if path.suffix == ".parquet":
        data = arrow_parquet_bytes(frame, meta) if arrow else parquet_bytes(frame, meta)
    elif path.suffix == ".csv":
        if arrow:
            data = arrow_csv_bytes(frame, threads)
        else:
            buf = io.StringIO()
            frame.to_csv(buf, index=False)
            data = buf.getvalue().encode()
    else:
        raise ValueError(f"output must end in .csv or .parquet: {path}")
    write_bytes(data, path)
    return {"rows": len(frame), "bytes": len(data), "sha256": sha256(data)}


def arrow_csv_bytes(table, threads: int = 1) -> bytes:
    """A pyarrow Table as CSV bytes (pyarrow's writer: shortest round-trip floats).

    Unquoted first (about twice as fast: no scan of every cell for a comma or a quote); a
    table with a text cell that needs quotes is written again with quotes where needed.
    With ``threads`` > 1, contiguous row blocks are formatted side by side (pyarrow releases
    the GIL) and joined in order: the same bytes as one thread.
    """
    import pyarrow as pa
    import pyarrow.csv as pcsv

    from .parallel import in_threads, row_blocks

    blocks = row_blocks(table.num_rows, threads)

    def block_csv(quoting: str, b: slice) -> bytes:
        sink = pa.BufferOutputStream()
        pcsv.write_csv(table.slice(b.start, b.stop - b.start), sink, pcsv.WriteOptions(
            quoting_style=quoting, batch_size=8192, include_header=b.start == 0))
        return sink.getvalue().to_pybytes()

    for quoting in ("none", "needed"):
        try:
            return b"".join(in_threads(lambda b, q=quoting: block_csv(q, b), blocks))
        except pa.ArrowInvalid:
            continue
    raise AssertionError("unreachable: quoting 'needed' writes any table")


def json_text(obj) -> str:
    """``obj`` as indented JSON, except that a list of objects (a manifest's chunk records)
    has one compact line per object: as readable, and the C encoder writes those lines
    (``indent`` takes Python's, about 2.5x slower on a run's manifest, which the run driver
    rewrites as its chunks finish)."""
    if not isinstance(obj, dict):
        return json.dumps(obj, indent=2)
    items = []
    for key, value in obj.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            text = "[\n    " + ",\n    ".join(json.dumps(v) for v in value) + "\n  ]"
        else:
            text = json.dumps(value, indent=2).replace("\n", "\n  ")
        items.append(f"  {json.dumps(key)}: {text}")
    return "{\n" + ",\n".join(items) + "\n}" if items else "{}"


def write_json(obj, path: Path) -> None:
    """Write JSON atomically (``json_text``)."""
    write_bytes((json_text(obj) + "\n").encode(), Path(path))


def read_table(path: Path) -> pd.DataFrame:
    """Read a CSV or Parquet table."""
    import pandas as pd

    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".csv":
        return pd.read_csv(path, keep_default_na=True)
    raise ValueError(f"input must end in .csv or .parquet: {path}")


def write_text(text: str, path: Path) -> None:
    """Write text atomically."""
    write_bytes(text.encode(), Path(path))
