"""`tslip reproduce preset=ci|full`: sweep, fixed points, controlled run, basin, report.

Each stage composes its own command's config with the preset's overrides and runs into
``results/<preset>/<stage>``. A stage whose store is already complete for the same config is
skipped, so re-running resumes. At the end the headline numbers go to ``headline.json`` and,
with an expected file, are compared within its tolerances.
"""

from __future__ import annotations

import json
import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import config, store
from .model import ConfigError
from .runs import RunFolder

STAGES = ("sweep", "fig6_6", "fixed_points_cpp", "fixed_points_embedded", "simulate", "basin")


@dataclass
class StageResult:
    name: str
    seconds: float
    skipped: bool
    peak_mib: float
    detail: str


def _peak_mib() -> float:
    """Peak RSS of this process and of its largest finished child (MiB)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024.0


def _complete(path: Path, digest: str) -> bool:
    manifest = RunFolder(path, "run").manifest()
    return bool(manifest and manifest.get("complete") and manifest.get("config_hash") == digest)


# Each stage composes and validates its config when planned, and returns the run itself, so
# that every stage is checked before any work starts. A run returns (skipped, detail).
Plan = Callable[[], tuple[bool, str]]


def _sweep(overrides, out: Path, n_jobs: int) -> Plan:
    from .sweep import run_sweep, settings_from

    settings = settings_from(config.compose("sweep", [*overrides, f"out={out}",
                                                      f"n_jobs={n_jobs}"]))

    def run():
        if _complete(out, settings.science.digest()):
            return True, "complete"
        s = run_sweep(settings)
        return False, f"{s['points']:,} points, {s['valid']:,} valid"

    return run


def _fixed_points(overrides, out: Path, n_jobs: int) -> Plan:
    from .fixed_points import run_search, search_from

    search, raw = search_from(config.compose("fixed_points", [*overrides, f"out={out}"]))

    def run():
        if _complete(out, search.digest()):
            return True, "complete"
        s = run_search(search, raw, out, n_jobs)
        return False, f"{s['fixed_points']:,} fixed points"

    return run


def _simulate(overrides, out: Path, n_jobs: int) -> Plan:
    from omegaconf import OmegaConf

    from .simulation import run_simulate

    cfg = config.compose("simulate", [*overrides, f"out={out}"])

    def run():
        done = out / "simulate.json"
        if done.exists() and json.loads(done.read_text()).get("config") == \
                OmegaConf.to_container(cfg, resolve=True):
            return True, "complete"
        res = run_simulate(cfg)
        return False, f"within 1 % from stride {res['first_within_1pct']}"

    return run


def _basin(overrides, out: Path, n_jobs: int) -> Plan:
    from .basin import basin_from, draw, run_basin

    basin, gait_cfg, raw = basin_from(config.compose("basin", [*overrides, f"out={out}"]))

    def run():
        if _complete(out, basin.digest()) and (out / "fig3_9.png").exists():
            return True, "complete"
        summary, gait = run_basin(basin, gait_cfg, raw, out, n_jobs)
        draw(basin, gait, out, int(raw["examples"]))
        return False, f"{summary['points']:,} runs"

    return run


PLANNERS: dict[str, Callable[..., Plan]] = {
    "sweep": _sweep, "fig6_6": _sweep, "fixed_points_cpp": _fixed_points,
    "fixed_points_embedded": _fixed_points, "simulate": _simulate, "basin": _basin}


def headline(root: Path) -> dict:
    """The headline numbers of a reproduction, from its stores."""
    import pandas as pd

    from .basin import KIND as BASIN
    from .fixed_points import load as load_fp
    from .report import thesis_numbers
    from .sweep import status_counts

    thesis = thesis_numbers()
    table = pd.read_csv(root / "report" / "table6_2.csv")
    pdot = table[(table.block == "thetadot_zero") & (table.quantity == "pdot_lo")]
    counts = status_counts(root / "sweep")
    cpp = load_fp(root / "fixed_points_cpp")
    star = cpp[np.isclose(cpp.alpha_deg, 109.8) & np.isclose(cpp.z, 1.2)]
    emb = load_fp(root / "fixed_points_embedded")
    sim = pd.read_parquet(root / "simulate" / "apexes.parquet")
    basin = RunFolder(root / "basin", BASIN).read(["case", "stable"])
    return {
        "valid": int(counts.get("valid", 0)), "points": int(sum(counts.values())),
        "thesis_valid": thesis["valid_simulations"], "thesis_points":
            thesis["total_simulations"],
        "mean_pe_pdot_lo": {r.method: float(r["mean"]) for _, r in pdot.iterrows()},
        "thesis_mean_pe_pdot_lo": {r.method: float(r["mean_thesis"])
                                   for _, r in pdot.iterrows()},
        "cpp_x_star": {"z": 1.2, "xd": float(star.xd.iloc[0]) if len(star) else math.nan,
                       "alpha_deg": 109.8, "thesis_xd": thesis["cpp_fixed_point"]["xd"]},
        "cpp_max_closed_loop_lambda": float(cpp.lambda_max_closed.max()),
        "embedded_min_lambda_max_zx": float(emb.lambda_max_zx.min()),
        "thesis_embedded_min_lambda_max": thesis["embedded_min_lambda_max"],
        "embedded_fixed_points": len(emb),
        "simulate_first_stride_within_1pct": int(np.argmax(sim.error.to_numpy() < 0.01)),
        "basin_stable_fraction": {c: float(g.stable.mean()) for c, g in basin.groupby("case")},
    }


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


#: Default tolerances (absolute) of the headline numbers in expected.json.
TOLERANCES = {"valid": 3, "points": 0, "mean_pe_pdot_lo.": 0.01, "cpp_x_star.xd": 1e-6,
              "cpp_max_closed_loop_lambda": 1e-3, "embedded_min_lambda_max_zx": 1e-3,
              "embedded_fixed_points": 2, "simulate_first_stride_within_1pct": 0,
              "basin_stable_fraction.": 0.01}
REGENERATE = ("A reviewed change: run `tslip reproduce preset=ci --write-expected "
              "results/ci/expected.json` on a clean checkout, say in the commit why the numbers "
              "moved, and keep or justify the tolerances.")


def expected_from(numbers: dict, old: dict | None = None) -> dict:
    """An expected.json for ``numbers``, keeping the tolerances of ``old`` where present."""
    kept = {} if old is None else {k: v.get("abs") for k, v in old["numbers"].items()}
    spec = {}
    for key, value in _flatten(numbers).items():
        tol = next((t for prefix, t in TOLERANCES.items()
                    if key == prefix or (prefix.endswith(".") and key.startswith(prefix))),
                   None)
        if tol is not None:
            spec[key] = {"value": value, "abs": kept.get(key, tol)}
    return {"how_to_regenerate": REGENERATE, "numbers": spec}


def compare(numbers: dict, expected: dict) -> list[str]:
    """Lines of a readable diff for every headline number outside its tolerance."""
    got = _flatten(numbers)
    lines = []
    for key, spec in expected["numbers"].items():
        want, tol = spec["value"], spec.get("abs", 0.0)
        have = got.get(key)
        if have is None:
            lines.append(f"{key}: missing (expected {want})")
        elif not abs(have - want) <= tol:
            lines.append(f"{key}: {have!r} but expected {want!r} +- {tol!r} "
                         f"(moved by {have - want:+.6g})")
    return lines


def reproduce(cfg, echo: Callable[[str], None] = print) -> tuple[Path, dict, list]:
    """Run every stage of the preset, then the report; returns (root, headline, stages)."""
    from omegaconf import OmegaConf

    from .report import build

    raw = OmegaConf.to_container(cfg, resolve=True)
    preset = raw["preset"]
    unknown = sorted(set(preset.get("stages", {})) - set(STAGES))
    if unknown:
        raise ConfigError(f"unknown stage(s) in preset: {', '.join(unknown)}")
    root = Path(str(raw["out"] or f"results/{preset['name']}"))
    n_jobs = int(preset["n_jobs"])
    plans = {name: PLANNERS[name](list(preset["stages"].get(name, [])), root / name, n_jobs)
             for name in STAGES}  # every stage's config is valid before any work

    results = []
    for i, name in enumerate(STAGES, start=1):
        echo(f"[{i}/{len(STAGES) + 1}] {name} -> {root / name}")
        t0 = time.perf_counter()
        skipped, detail = plans[name]()
        res = StageResult(name, time.perf_counter() - t0, skipped, _peak_mib(), detail)
        results.append(res)
        echo(f"      {'skipped (already complete)' if skipped else detail} in "
             f"{res.seconds:.1f} s")
    echo(f"[{len(STAGES) + 1}/{len(STAGES) + 1}] report -> {root / 'report'}")
    t0 = time.perf_counter()
    build(root / "sweep", root / "report", root / "fig6_6",
          {k: root / k for k in STAGES if k not in ("sweep", "fig6_6")})
    results.append(StageResult("report", time.perf_counter() - t0, False, _peak_mib(), ""))
    numbers = headline(root)
    store.write_json(numbers, root / "headline.json")
    store.write_json([vars(r) for r in results], root / "stages.json")
    return root, numbers, results


def summary_lines(root: Path, numbers: dict) -> list[str]:
    """The closing lines of `tslip reproduce`."""
    m, t = numbers["mean_pe_pdot_lo"], numbers["thesis_mean_pe_pdot_lo"]
    return [
        f"report: {root / 'report' / 'report.md'} and report.html",
        f"valid strides: {numbers['valid']:,} of {numbers['points']:,} "
        f"(thesis {numbers['thesis_valid']:,} of {numbers['thesis_points']:,})",
        "mean PE of pdot_lo, thetadot = 0: " + ", ".join(
            f"{k} {m[k]:.2f} % (thesis {t[k]:.2f} %)" for k in m),
        f"CPP X* = (1.2, {numbers['cpp_x_star']['xd']:.5f}, 0, 0) at alpha 109.8 deg "
        f"(thesis 3.7096); max closed-loop lambda {numbers['cpp_max_closed_loop_lambda']:.4f}",
        f"embedded min lambda_max of the (z, xdot) block "
        f"{numbers['embedded_min_lambda_max_zx']:.4f} "
        f"(thesis ~{numbers['thesis_embedded_min_lambda_max']})",
    ]
