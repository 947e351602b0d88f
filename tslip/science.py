"""What determines a sweep's numbers (``Science``): its hash keys the run folder, and a
sweep's store is read by it. No kernels are loaded here, so the report can check a store's
config (``Science.of``) before it reads the store."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

from .grid import Grid
from .runs import Digested


def sweep_model(model: dict) -> dict:
    """A sweep's model settings without kv: in a sweep k_v is the grid axis ``grid.kv``, so
    model.kv changes no number (``Science.model``; ``load`` rebuilds the model from it)."""
    return {k: v for k, v in model.items() if k != "kv"}


@dataclass(frozen=True)
class Science(Digested):
    """Everything that determines the numbers of a sweep (its hash keys the run folder).

    ``model`` leaves out kv: in a sweep k_v is the grid axis ``grid.kv``, so model.kv changes
    no number and must not change the hash.
    """

    model: dict
    integrator: dict
    grid: dict
    neutral: dict
    validity: dict
    approximation: dict
    chunk_size: int

    @property
    def grid_(self) -> Grid:
        return Grid.from_config(self.grid)

    @classmethod
    def of(cls, config: Mapping) -> Science | None:
        """The science of a sweep's resolved config (a manifest's or a chunk's ``config``),
        as checked settings make it; None where the config lacks a part."""
        try:
            parts = {f.name: config[f.name] for f in fields(cls)}
            parts["model"] = sweep_model(dict(parts["model"]))
        except (KeyError, TypeError, ValueError):
            return None
        return cls(**parts)


def _set(value):
    """A config's values with its unset (None) entries left out: a missing optional key and
    an explicit null are one setting (as checked settings read them, and as they hash)."""
    if isinstance(value, Mapping):
        return {k: _set(v) for k, v in value.items() if v is not None}
    return value


def edited_config(run, manifest: Mapping) -> str | None:
    """The parts of ``Science`` in which a sweep's manifest config differs from the config its
    chunks were made with (the footer of its first recorded chunk whose bytes match their
    record): an edited manifest, whose grid or model would be read in place of the run's.
    None where they agree, or where no chunk tells (a chunk that does not match its record is
    the scan's to name)."""
    from pathlib import Path

    import pyarrow as pa
    import pyarrow.parquet as pq

    from .runs import footer_meta
    from .store import sha256

    ours = Science.of(manifest.get("config") or {})
    for entry in manifest.get("chunks") or []:
        if not isinstance(entry, Mapping) or "sha256" not in entry:
            continue
        try:
            data = (Path(run) / entry["file"]).read_bytes()
            if sha256(data) != entry["sha256"]:
                continue
            made = footer_meta(pq.ParquetFile(pa.BufferReader(data))).get("config")
        except Exception:  # noqa: BLE001 - missing or damaged: the scan names it
            continue
        theirs = Science.of(made) if isinstance(made, Mapping) else None
        if ours is None or theirs is None:
            return None
        return ", ".join(f.name for f in fields(Science)
                         if _set(getattr(ours, f.name)) != _set(getattr(theirs, f.name))) \
            or None
    return None
