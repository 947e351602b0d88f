"""How many workers, and row blocks on threads for work that releases the GIL (compiled
``nogil`` kernels, pyarrow's writers).

Each row is independent, so a result is the same for any thread count: the blocks are
contiguous and joined in order.
"""

from __future__ import annotations

import os
import sys


def cpu_count() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def capped(n_jobs: int) -> int:
    """``n_jobs``, but never more than the CPUs here (with a warning on stderr)."""
    cpus = cpu_count()
    if n_jobs > cpus:
        print(f"warning: n_jobs={n_jobs} is more than the {cpus} CPUs here; using {cpus}",
              file=sys.stderr)
        return cpus
    return n_jobs


#: Rows per thread below which work stays on one thread (a thread costs tens of microseconds).
MIN_ROWS_PER_THREAD = 256


def row_blocks(n: int, threads: int) -> list[slice]:
    """Contiguous row blocks of ``range(n)`` for ``threads`` threads, in order (one block
    when ``n`` is small)."""
    k = max(1, min(threads, n // MIN_ROWS_PER_THREAD))
    edges = [round(i * n / k) for i in range(k + 1)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]


def in_threads(fn, blocks: list) -> list:
    """``[fn(b) for b in blocks]``, one thread per block when there are several."""
    if len(blocks) == 1:
        return [fn(blocks[0])]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(blocks)) as pool:
        return list(pool.map(fn, blocks))
