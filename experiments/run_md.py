"""Write results/<preset>/RUN.md from a finished `tslip reproduce` run.

    python experiments/run_md.py results/full --wall 85.1 --peak 1360 [--note "..."]

``--wall`` and ``--peak`` are the whole command's wall time and the peak memory of its process
tree, as measured from outside (for example with ``experiments/_measure.py``); each ``--note``
is one more line under "Machine" (where the run was made, a same-day baseline).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--wall", type=float, required=True)
    ap.add_argument("--peak", type=float, required=True)
    ap.add_argument("--note", action="append", default=[])
    args = ap.parse_args()
    import numba
    import numpy
    import scipy

    root = args.root
    stages = json.loads((root / "stages.json").read_text())
    head = json.loads((root / "headline.json").read_text())
    status = list(csv.DictReader((root / "report" / "status.csv").open()))
    cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
               if line.startswith("model name"))
    mem = next(int(line.split()[1]) for line in open("/proc/meminfo")
               if line.startswith("MemTotal"))
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    lines = [
        f"# The {root.name} reproduction (`tslip reproduce preset={root.name}`)", "",
        "Run once on the project's CI-class machine. The Parquet stores are not committed;",
        f"`{root}/report/` is. Rebuild everything with `tslip reproduce preset={root.name}`.",
        "", "## Machine", "",
        f"- {os.cpu_count()} cores ({cpu}), {mem / 1024 / 1024:.0f} GiB memory, no GPU",
        f"- Python {platform.python_version()}, numpy {numpy.__version__}, scipy "
        f"{scipy.__version__}, numba {numba.__version__}",
        f"- tslip at git {rev}; numba kernels already cached (a first compile adds about two "
        "minutes)", *[f"- {note}" for note in args.note],
        "", "## Wall time per stage (n_jobs = 2)", "", "| stage | wall time [s] | result |",
        "|---|---:|---|"]
    lines += [f"| {s['name']} | {s['seconds']:.1f} | {s['detail']} |" for s in stages]
    lines += [f"| **whole command** | **{args.wall:.1f}** | |", "",
              f"Peak memory: {args.peak:,.0f} MiB for the whole process tree (parent and loky "
              "workers, sampled every 0.1 s from /proc); the largest single process "
              f"{max(s['peak_mib'] for s in stages):.0f} MiB (ru_maxrss).", "",
              "## Status counts of the grid points", "", "| status | count | % |",
              "|---|---:|---:|"]
    lines += [f"| {r['status']} | {int(r['count']):,} | {float(r['percent']):.2f} |"
              for r in status]
    readings = head.get("valid_by_reading", {})
    lines += ["", f"Valid: {head['valid']:,} (thesis: {head['thesis_valid']:,}); by reading: "
              + ", ".join(f"{k} {v:,}" for k, v in readings.items())
              + f". The report ({root}/report/report.md) explains each.", "",
              "## Headline numbers", "", "```json", json.dumps(head, indent=2), "```", ""]
    (root / "RUN.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
