"""Keep numba's on-disk cache consistent with the package source.

numba checks only the source file of a cached function, but the kernels inline code from other
modules (geometry, dynamics, integrator), so an edit there could leave stale machine code in
the cache. At import, a hash of the kernel modules' source (``KERNEL_MODULES``) is compared
with the one stamped in the cache directory; when they differ, tslip's cached kernels are
deleted and compile anew. Editing any other module recompiles nothing.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_STAMP = "tslip-source.sha256"


#: The modules whose functions numba compiles (and inlines into each other).
KERNEL_MODULES = ("_cache", "geometry", "dynamics", "integrator", "lanes", "stride",
                  "approximation", "neutral", "lm")


def _source_hash() -> str:
    digest = hashlib.sha256()
    for path in sorted(_HERE / f"{name}.py" for name in KERNEL_MODULES):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cache_dirs() -> list[Path]:
    custom = os.environ.get("NUMBA_CACHE_DIR")
    return [Path(custom)] if custom else [_HERE / "__pycache__"]


def refresh() -> None:
    """Delete tslip's numba cache files when the package source changed since they were made."""
    try:
        current = _source_hash()
        for root in _cache_dirs():
            stamp = root / _STAMP
            if stamp.exists() and stamp.read_text().strip() == current:
                continue
            if root.exists():
                for path in root.rglob("*"):
                    if path.suffix in (".nbi", ".nbc") and ("tslip" in str(path.parent)
                                                            or root == _HERE / "__pycache__"):
                        path.unlink(missing_ok=True)
            root.mkdir(parents=True, exist_ok=True)
            tmp = root / f".{_STAMP}.{os.getpid()}"
            tmp.write_text(current)
            os.replace(tmp, stamp)
    except OSError:  # a read-only install: numba then compiles in memory as needed
        pass
