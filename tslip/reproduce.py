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
from contextlib import contextmanager
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path

from . import store, tasks
from .runs import refuse_foreign
from .settings import (
    ConfigError,
    Spec,
    check_table,
    choice,
    finite_number,
    group,
    mapping,
    register,
    text,
    whole,
)

STAGE_SETTINGS = {"command": choice(*tasks.STAGES),
                  "overrides": Spec("overrides", help="Hydra overrides of that command")}
PRESET_SETTINGS = {"name": text(help="results/<name>/ by default"),
                   "n_jobs": whole(1, 512, help="workers of every stage that has n_jobs"),
                   "stages": mapping(STAGE_SETTINGS, help="stage name -> command, overrides")}
#: Stages the report reads by name (the sweep and its Fig. 6.6 sweep are required).
REQUIRED_STAGES = ("sweep", "fig6_6", "fixed_points_cpp", "fixed_points_embedded", "simulate",
                   "basin")
REPRODUCE_SETTINGS = register("reproduce", {
    "preset": group(PRESET_SETTINGS),
    "out": Spec("out", optional=True, help="default: results/<preset name>"),
}, config="reproduce", cross=(
    lambda v: None if all(s in v["preset"]["stages"] for s in REQUIRED_STAGES) else
    "preset.stages lacks " + ", ".join(s for s in REQUIRED_STAGES
                                       if s not in v["preset"]["stages"])
    + " (the report needs them)",))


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


def plan_stages(cfg) -> tuple[Path, dict[str, tasks.Plan]]:
    """Validate the preset and plan every stage (nothing is written): (root, plans)."""
    from .config import plain

    v = check_table("reproduce", plain(cfg), where="")
    preset = v["preset"]
    root = v["out"] if v["out"] is not None else Path("results") / preset["name"]
    refuse_foreign("out", root)  # the stages' folders would nest inside another run
    checked = {}  # every stage's settings first, before any stage's module loads
    for name, stage in preset["stages"].items():
        command = stage["command"]
        if any(o.lstrip("+~").startswith("out=") for o in stage["overrides"]):
            raise ConfigError(f"stage {name}: out= is reproduce's (each stage writes "
                              f"<out>/{name}); remove it from the stage's overrides")
        extra = [f"out={root / name}"]
        if "n_jobs" in tasks.settings_of(command) and not any(
                o.startswith("n_jobs=") for o in stage["overrides"]):
            extra.append(f"n_jobs={preset['n_jobs']}")
        with _stage(name):
            checked[name] = (command, tasks.check(command, [*stage["overrides"], *extra]))
    plans = {}
    for name, (command, cfg) in checked.items():
        with _stage(name):
            plans[name] = tasks.plan(command, cfg=cfg)
    return root, plans


@contextmanager
def _stage(name: str):
    """A bad setting of a stage names the stage."""
    try:
        yield
    except ConfigError as exc:
        raise ConfigError(f"stage {name}: {exc}") from None


def check_expected(path: Path | None) -> dict | None:
    """An expected-numbers file, read and checked before any stage runs: every entry is a
    headline number this command writes (a key of ``TOLERANCES``' patterns) with a finite
    ``value`` and a finite ``abs`` >= 0, and nothing else."""
    if path is None:
        return None
    try:
        expected = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"no such expected file: {path}") from None
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"{path} is not a readable JSON file: {reason}") from None
    numbers = expected.get("numbers") if isinstance(expected, dict) else None
    if not isinstance(numbers, dict) or not numbers:
        raise ConfigError(f"{path} is not an expected-numbers file (needs numbers: "
                          "{name: {value, abs}})")

    for key, spec in numbers.items():
        if tolerance_of(key) is None:
            raise ConfigError(f"{path}: {key!r} is not a headline number of tslip reproduce")
        if not isinstance(spec, dict) or set(spec) != {"value", "abs"}:
            raise ConfigError(f"{path}: {key} must be {{value, abs}}, got "
                              f"{sorted(spec) if isinstance(spec, dict) else spec!r}")
        if not (finite_number(spec["value"]) and finite_number(spec["abs"])
                and spec["abs"] >= 0):
            raise ConfigError(f"{path}: {key} needs a finite value and a finite abs >= 0")
    return expected


def headline(root: Path) -> dict:
    """The headline numbers of a reproduction, from its report's ``summary.json`` (every
    number there is computed from the stores) and the stores themselves."""
    import pandas as pd

    from . import thesis
    from .report_sections import KV_THESIS, M_HEADLINE

    t = thesis.numbers()
    summary = json.loads((root / "report" / "summary.json").read_text())
    table = pd.read_csv(root / "report" / "table6_2.csv")
    pdot = table[(table.block == "thetadot_zero") & (table.quantity == "pdot_lo")]
    head = summary.get("headline", {})
    cpp, sim, basin = head.get("cpp", {}), head.get("simulate", {}), head.get("basin", {})
    minima = (summary.get("embedded") or {}).get("minima", [])

    def minimum(key, kv=None):
        got = [m[key] for m in minima if math.isclose(m["M"], M_HEADLINE)
               and (kv is None or math.isclose(m["kv"], kv))]
        return float(min(got)) if got else math.nan

    at_kv = [m for m in minima if math.isclose(m["M"], M_HEADLINE)
             and math.isclose(m["kv"], KV_THESIS)]
    mass = (summary.get("mass_sweep") or {}).get("valid_fraction", {}).get(
        summary.get("table_reading", "thesis"), {})
    return {
        "valid": int(summary["valid_by_reading"][summary.get("table_reading", "thesis")]),
        "points": int(summary["points"]),
        "valid_by_reading": summary["valid_by_reading"],
        "thesis_valid": t["valid_simulations"], "thesis_points": t["total_simulations"],
        "mean_pe_pdot_lo": {r.method: float(r["mean"]) for _, r in pdot.iterrows()},
        "thesis_mean_pe_pdot_lo": {r.method: float(r["mean_thesis"])
                                   for _, r in pdot.iterrows()},
        "cpp_x_star": {"z": cpp.get("z", t["cpp_fixed_point"]["z"]),
                       "xd": cpp.get("xd", math.nan),
                       "alpha_deg": cpp.get("alpha_deg", t["cpp_fixed_point"]["alpha_deg"]),
                       "thesis_xd": t["cpp_fixed_point"]["xd"]},
        "cpp_max_closed_loop_lambda": cpp.get("max_closed", math.nan),
        "embedded_alpha_n_deg": head.get("alpha_n_deg"),
        "embedded_min_lambda_max_zx": minimum("min_zx", KV_THESIS),
        "embedded_min_lambda_max_full": minimum("min_full", KV_THESIS),
        "embedded_min_lambda_max_zx_any_kv": minimum("min_zx"),
        "thesis_embedded_min_lambda_max": t["embedded_min_lambda_max"],
        "embedded_fixed_points": int(at_kv[0]["points"]) if at_kv else 0,
        "simulate_first_stride_within_1pct": sim.get("first_within_1pct"),
        "basin_stable_fraction": basin.get("stable_fraction", {}),
        "mass_valid_fraction": mass,
        **control_headline(root / "control"),
    }


def control_headline(run: Path) -> dict:
    """The control study's headline numbers (``tslip.control_study.headline``), nested by
    controller; none without that stage."""
    from .runs import is_complete

    if not is_complete(run, "control"):
        return {}
    from .control_study import headline as numbers

    nested: dict = {}
    for key, value in numbers(run).items():
        *path, leaf = key.split(".")
        node = nested
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = value
    return nested


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


#: Default tolerances (absolute) of the headline numbers in expected.json, by key pattern
#: (``fnmatch``; the first pattern that matches a flattened key decides).
TOLERANCES = {"valid": 3, "points": 0, "valid_by_reading.*": 3, "mean_pe_pdot_lo.*": 0.01,
              "cpp_x_star.xd": 1e-6, "cpp_max_closed_loop_lambda": 1e-3,
              "embedded_alpha_n_deg": 1e-4, "embedded_min_lambda_max_zx": 1e-3,
              "embedded_min_lambda_max_full": 1e-3, "embedded_min_lambda_max_zx_any_kv": 1e-3,
              "embedded_fixed_points": 2, "simulate_first_stride_within_1pct": 0,
              "basin_stable_fraction.*": 0.01, "mass_valid_fraction.*": 0.01,
              # the control study: a median stride count is a whole number and must not
              # move; relative errors (fractions) to 0.1 percentage point; the switch PEs (in
              # %) as Table 6.2's; the fractions of starts to 2 points
              "control.*.median_strides_to_tol": 0, "control.*.speed_completed": 0,
              "control.*error*": 1e-3, "control.switch_pe_*": 0.01, "control.*": 0.02}


def tolerance_of(key: str) -> float | None:
    """The default tolerance of a flattened headline key (None: not a headline number)."""
    return next((t for pattern, t in TOLERANCES.items() if fnmatchcase(key, pattern)), None)


REGENERATE = ("A reviewed change: run `tslip reproduce preset=ci --write-expected "
              "results/ci/expected.json` on a clean checkout, say in the commit why the numbers "
              "moved, and keep or justify the tolerances.")


def expected_from(numbers: dict, old: dict | None = None) -> dict:
    """An expected.json for ``numbers``, keeping the tolerances of ``old`` where present."""
    kept = {} if old is None else {k: v.get("abs") for k, v in old["numbers"].items()}
    spec = {}
    for key, value in _flatten(numbers).items():
        tol = tolerance_of(key)
        if tol is not None:  # a flag is kept as 0 or 1
            spec[key] = {"value": int(value) if isinstance(value, bool) else value,
                         "abs": kept.get(key, tol)}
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


def reproduce(root: Path, plans: dict[str, tasks.Plan],
              echo: Callable[[str], None] = print) -> tuple[Path, dict, list]:
    """Run every planned stage (skipping complete ones), then the report; returns
    (root, headline, stages)."""
    results = []
    total = len(plans) + 1
    for i, (name, plan) in enumerate(plans.items(), start=1):
        echo(f"[{i}/{total}] {name} -> {plan.out}")
        t0 = time.perf_counter()
        skipped = plan.done()
        detail = "skipped (already complete)" if skipped else "; ".join(plan.lines(plan.run()))
        res = StageResult(name, time.perf_counter() - t0, skipped, _peak_mib(), detail)
        results.append(res)
        echo(f"      {detail.splitlines()[0][:160] if detail else ''} ({res.seconds:.1f} s)")
    echo(f"[{total}/{total}] report -> {root / 'report'}")
    t0 = time.perf_counter()
    report = tasks.plan("report", [f"run={root / 'sweep'}", f"out={root / 'report'}",
                                   f"fig6_6_run={root / 'fig6_6'}",
                                   *(f"runs.{k}={root / k}" for k in REQUIRED_STAGES[2:])])
    report.run()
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
