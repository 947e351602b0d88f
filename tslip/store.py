"""Writing results safely: atomic files (temp name, then rename) and provenance."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ._version import __version__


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
    return {"config": resolved_config, "tslip_version": __version__, "git_revision": git_revision()}


def _atomic(path: Path, write) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: Parquet writer settings. zstd; string columns (the statuses) dictionary-encoded; floating
#: columns byte-stream-split, so that zstd sees their sign/exponent bytes apart from the
#: mantissas (about 35 % smaller than snappy with dictionaries, and faster to write). The two
#: encodings name Arrow type families, resolved per table by ``parquet_options``.
PARQUET_OPTIONS = {"compression": "zstd", "compression_level": 3, "use_dictionary": "string",
                   "use_byte_stream_split": "floating"}
_TYPE_FAMILIES = {"string": lambda t: pa.types.is_string(t) or pa.types.is_large_string(t),
                  "floating": pa.types.is_floating}


def parquet_options(schema: pa.Schema) -> dict:
    """``PARQUET_OPTIONS`` as ``pyarrow.parquet.write_table`` keywords for this schema."""
    options = dict(PARQUET_OPTIONS)
    for key in ("use_dictionary", "use_byte_stream_split"):
        family = _TYPE_FAMILIES[options[key]]
        options[key] = [f.name for f in schema if family(f.type)] or False
    return options


def write_table(frame: pd.DataFrame, path: Path, meta: dict | None = None) -> None:
    """Write ``frame`` atomically as CSV or Parquet (by suffix); Parquet keeps ``meta``."""
    path = Path(path)
    if path.suffix == ".parquet":
        table = pa.Table.from_pandas(frame, preserve_index=False)
        if meta is not None:
            md = dict(table.schema.metadata or {})
            md[b"tslip"] = json.dumps(meta).encode()
            table = table.replace_schema_metadata(md)
        options = parquet_options(table.schema)
        _atomic(path, lambda tmp: pq.write_table(table, tmp, **options))
    elif path.suffix == ".csv":
        _atomic(path, lambda tmp: frame.to_csv(tmp, index=False))
    else:
        raise ValueError(f"output must end in .csv or .parquet: {path}")


def write_json(obj, path: Path) -> None:
    """Write JSON atomically."""
    _atomic(Path(path), lambda tmp: Path(tmp).write_text(json.dumps(obj, indent=2) + "\n"))


def read_table(path: Path) -> pd.DataFrame:
    """Read a CSV or Parquet table."""
    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".csv":
        return pd.read_csv(path, keep_default_na=True)
    raise ValueError(f"input must end in .csv or .parquet: {path}")


def write_text(text: str, path: Path) -> None:
    """Write text atomically."""
    _atomic(Path(path), lambda tmp: Path(tmp).write_text(text))
