"""Run folders: a manifest, a config hash, chunk files, and resume.

A run folder holds ``manifest.json`` (provenance, config hash, chunk list, and the summary once
complete) and ``data/chunk-NNNNNN.parquet``, each written atomically. A chunk that exists is
complete, so a rerun computes only the missing ones; a folder holding another config's run
is refused.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pandas as pd

from . import store
from .model import ConfigError

MANIFEST = "manifest.json"
DATA = "data"  # chunk files live in <run>/data/, so pandas.read_parquet(<run>/data) reads all


def config_digest(obj) -> str:
    """A short hash of everything that determines a run's numbers."""
    blob = json.dumps(obj, sort_keys=True, default=float)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class RunFolder:
    """One run folder of kind ``kind`` (sweep, fixed-points, basin, ...)."""

    def __init__(self, path: Path, kind: str) -> None:
        self.path = Path(path)
        self.kind = kind

    def chunk(self, k: int) -> Path:
        return self.path / DATA / f"chunk-{k:06d}.parquet"

    def files(self) -> list[Path]:
        return sorted((self.path / DATA).glob("chunk-*.parquet"))

    def manifest(self) -> dict | None:
        path = self.path / MANIFEST
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            raise ConfigError(f"{path} is unreadable; choose another out=") from None

    def open(self, digest: str, meta: dict, **extra) -> dict:
        """Check the folder, clear half-written files, write the manifest; returns it."""
        if self.path.exists() and not (self.path / MANIFEST).exists() \
                and any(self.path.iterdir()):
            raise ConfigError(f"{self.path} exists and is not a tslip run folder")
        old = self.manifest()
        if old is not None and old.get("config_hash") != digest:
            raise ConfigError(
                f"{self.path} holds a {old.get('kind', 'run')} of another config (hash "
                f"{old.get('config_hash')}, this one {digest}); choose another out=")
        (self.path / DATA).mkdir(parents=True, exist_ok=True)
        for stale in (self.path / DATA).glob(".*.tmp"):  # left by an interrupted run
            stale.unlink()
        manifest = {**meta, "kind": self.kind, "config_hash": digest, **extra,
                    "complete": False}
        store.write_json(manifest, self.path / MANIFEST)
        return manifest

    def todo(self, n_chunks: int) -> list[int]:
        """Chunks not yet written."""
        return [k for k in range(n_chunks) if not self.chunk(k).exists()]

    def complete(self, manifest: dict, summary: dict) -> None:
        store.write_json({**manifest, "complete": True, "summary": summary},
                         self.path / MANIFEST)

    def read(self, columns: list[str] | None = None, order: str | None = "idx") -> pd.DataFrame:
        """All chunks (optionally some columns), sorted by ``order``."""
        import pyarrow.dataset as ds

        files = self.files()
        if not files:
            raise ConfigError(f"{self.path} holds no {self.kind} chunks")
        cols = None if columns is None else list(dict.fromkeys(
            ([order] if order else []) + list(columns)))
        frame = ds.dataset(files, format="parquet").to_table(columns=cols).to_pandas()
        if order:
            frame = frame.sort_values(order, kind="stable").reset_index(drop=True)
        return frame


def is_run(path: Path, kind: str | None = None) -> bool:
    """Whether ``path`` holds a complete run (of ``kind``, if given)."""
    try:
        manifest = RunFolder(path, kind or "run").manifest()
    except ConfigError:
        return False
    return bool(manifest and manifest.get("complete")
                and (kind is None or manifest.get("kind", "sweep") == kind))
