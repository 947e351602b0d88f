"""`tslip report`: the thesis' tables and figures from a sweep's store and its sibling runs,
beside the thesis, with a reproducibility section that explains every difference.

Top-down: settings (``REPORT_SETTINGS``) -> the sweep streamed once (``tslip.stats``) ->
``SECTIONS``, each a function of the ``Context`` returning blocks (``tslip.render``) ->
report.md, and report.html rendered from it; table6_2.csv/.md, status.csv and summary.json
beside them. The thesis' own numbers come from ``tslip.thesis``. Adding a section (a new
study's, say) is one entry in ``SECTIONS``: its title, its builder and the run folders it
reads; the folders become settings ``runs.<name>`` (default: the sweep's sibling folder of
that name).
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import render
from . import report_figures as rf
from . import report_sections as rs
from .model import ConfigError
from .runs import RunFolder, refuse_foreign, run_problem
from .settings import check_table

KIND = "sweep"  # the run kind the report reads (``tslip.sweep.KIND``; not imported: it loads
#                the kernels, which only Fig. 5.1 and the other touchdown reading need)

TITLE = "tslip report"


@dataclass(frozen=True)
class SectionSpec:
    """One section of the report: ``build(ctx)`` returns its blocks; ``runs`` names the
    sibling run folders it reads. ``first``: built before the others (the figures, so that
    the figure processes draw while the rest is built); the report keeps the order of
    ``SECTIONS``."""

    title: str
    build: Callable
    runs: tuple[str, ...] = ()
    first: bool = False


#: The report, section by section (adding a study's section is one entry here).
SECTIONS: tuple[SectionSpec, ...] = (
    SectionSpec("Run and headline comparisons", rs.headline,
                ("fixed_points_cpp", "fixed_points_embedded", "simulate", "basin")),
    SectionSpec("Reproducibility: the validity readings", rs.readings),
    SectionSpec("Reproducibility: where the valid set lies", rs.where),
    SectionSpec("Reproducibility: the valid fraction against body mass", rs.mass,
                ("mass_sweep",)),
    SectionSpec("Table 6.2", rs.table6_2),
    SectionSpec("Reproducibility: the text's claims, checked", rs.claims),
    SectionSpec("Reproducibility: what moves the embedded λ_max", rs.embedded,
                ("fixed_points_embedded",)),
    SectionSpec("Figures, in the thesis' order", rf.figures,
                ("fixed_points_cpp", "fixed_points_embedded", "simulate", "basin"), first=True),
    SectionSpec("Model-based gait control beyond the thesis", rs.control, ("control",)),
    SectionSpec("Status counts", rs.statuses),
)
#: The run folders the sections read (the settings ``runs.<name>``, ``tables.REPORT_RUNS``).
RUNS = tuple(dict.fromkeys(r for spec in SECTIONS for r in spec.runs))



#: The report's figure files (``fig3_2.png``, ``figR_1.pdf``, ``figC_1.png``, ...): those of an
#: earlier report in ``out`` that this one does not draw are removed when it is published.
FIGURE_FILE = re.compile(r"fig[0-9A-Z]+_[0-9]+\.(png|pdf)")


@dataclass
class Context:
    """What every section may read: the run, its stats, the sibling runs, the settings.

    The sections write the report's files into ``folder``: the staging folder while the report
    is built, so that ``out`` changes only when the whole report has been made (``publish``).
    """

    run: Path
    out: Path
    manifest: dict
    stats: object                       # tslip.stats.SweepStats
    runs: dict[str, Path]               # name -> folder (may not exist)
    fig6_6: Path
    settings: dict
    summary: dict = field(default_factory=dict)   # what goes to summary.json
    cache: dict = field(default_factory=dict)     # data shared between sections
    pool: object | None = None                    # processes drawing the figures
    drawing: list = field(default_factory=list)   # their pending figures
    staging: Path | None = None                   # where the report is made

    @property
    def folder(self) -> Path:
        """Where the report's files go now: the staging folder, or ``out`` without one."""
        return self.staging if self.staging is not None else self.out

    def draw(self, fn: Callable | str, *args) -> list[Path]:
        """``fn(*args)`` draws a figure whose stem (in ``folder``) is its last argument; in
        the figure processes when there are any (the files exist once ``finish`` returns).
        ``fn`` is a callable or the name ``"<module>.<function>"`` of a drawing function of
        tslip (``render.Drawing``: this process need not import it, nor matplotlib)."""
        if isinstance(fn, str):
            fn = render.Drawing(*fn.split("."))
        stem = Path(args[-1])
        if self.pool is not None:
            self.drawing.append(self.pool.submit(fn, *args))
        else:
            fn(*args)
        return [stem.with_suffix(".png"), stem.with_suffix(".pdf")]

    def finish(self, cancel: bool = False) -> None:
        """Wait for every figure (re-raising a failed one; ``cancel``: drop them) and stop
        the figure processes."""
        try:
            if not cancel:
                for job in self.drawing:
                    job.result()
        finally:
            if self.pool is not None:
                self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool, self.drawing = None, []

    def publish(self) -> None:
        """The finished report from the staging folder into ``out``, each file written
        atomically; the figure files of an earlier report there that this one does not have
        are removed (the folder holds what its report.md shows)."""
        from .store import write_bytes

        made = {p.name: p for p in sorted(self.staging.iterdir()) if p.is_file()}
        self.out.mkdir(parents=True, exist_ok=True)
        for old in self.out.iterdir():
            if FIGURE_FILE.fullmatch(old.name) and old.name not in made and old.is_file():
                old.unlink()
        for name, path in made.items():
            write_bytes(path.read_bytes(), self.out / name)
        self.staging = None

    def once(self, key: str, make: Callable):
        """``make()`` computed once per report and shared between sections."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]


def open_run(path: Path, partial: bool = False) -> dict:
    """The manifest of a sweep run folder; anything else is a one-line ``ConfigError``.

    An incomplete run is refused unless ``partial``, and one whose manifest config is not
    its chunks' (``science.edited_config``) always.
    """
    from .science import edited_config

    folder = RunFolder(Path(path), KIND)
    manifest = folder.require()
    if not manifest.get("complete") and not partial:
        raise ConfigError(folder.incomplete_message(manifest))
    edited = edited_config(path, manifest)
    if edited is not None:
        raise ConfigError(f"{folder.path / 'manifest.json'}: its config ({edited}) is not the "
                          "one its chunks were made with (an edited manifest); rerun the sweep "
                          "into a new folder")
    return manifest


def sweep_statistics(run: Path, manifest: dict, validity: str, partial: bool = False):
    """The streamed statistics of the sweep at ``run`` under every reading."""
    from .prediction import pitch_reading, presets, readings
    from .stats import sweep_stats

    config = manifest.get("config") or {}
    model = {k: v for k, v in (config.get("model") or {}).items()}
    pitch = pitch_reading(config)
    other = "apex" if pitch == "touchdown" else "touchdown"
    return sweep_stats(Path(run), readings(presets()), validity, model or None,
                       touchdown_pitch=pitch, alt_pitch=other if model else None,
                       partial=partial)


def figure_pool(n: int):
    """``n`` processes that draw figures, started now by a thread of their own (so that they
    import matplotlib while the store streams and this thread prepares the first figures);
    None for n = 0."""
    if n <= 0:
        return None
    import multiprocessing
    import threading
    from concurrent.futures import ProcessPoolExecutor

    # a fork server that has imported matplotlib once forks the figure processes (no thread
    # of this process is copied, and no process imports matplotlib again)
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["tslip.figures", "tslip.figures_gait"])
    pool = ProcessPoolExecutor(max_workers=n, mp_context=context)

    def start():  # a submit waits for the fork server; a later one waits for this one
        try:
            for _ in range(n):
                pool.submit(render.Drawing("figures", "warm"))
        except RuntimeError:  # the report stopped (the pool shut down) meanwhile
            pass

    threading.Thread(target=start, daemon=True, name="tslip-figure-pool").start()
    return pool


def build(run: Path, out: Path | None = None, fig6_6_run: Path | None = None,
          runs: dict | None = None, partial: bool = False, validity: str = "thesis",
          thresholds=(1e-3, 1e-4, 1e-5), sections=None, n_jobs: int = 0,
          resolved: dict | None = None, figures=None) -> Context:
    """Write the whole report of sweep ``run`` into ``out`` (default ``<run>/report``).

    The sweep's store streams (and is verified) in a thread while the figures that do not
    need it are prepared and drawn. The whole report is made in a staging folder and
    published into ``out`` at the end (``Context.publish``): a report that fails on the way
    leaves ``out`` as it was. ``runs`` names the other run folders; a missing entry means
    the sibling folder of that name. ``n_jobs`` processes draw the figures (0: this process);
    ``figures`` names the figures to draw (None: every one; the others are listed as not drawn).
    ``resolved`` (the report's own config) goes into ``summary.json`` with the version and git
    revision that rendered the report.
    """
    import json
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    from .store import provenance, write_json, write_table, write_text

    manifest = open_run(run, partial)
    if figures is not None:  # as the setting reads it: numbers or names, each known, once
        from .settings import check_value
        from .tables import REPORT_SETTINGS

        figures = check_value("figures", list(figures), REPORT_SETTINGS["figures"])
    out = Path(out) if out is not None else Path(run) / "report"
    siblings = {k: Path(run).parent / k for k in RUNS}
    siblings.update({k: Path(v) for k, v in (runs or {}).items() if v is not None})
    ctx = Context(run=Path(run), out=out, manifest=manifest, stats=None, runs=siblings,
                  fig6_6=Path(fig6_6_run) if fig6_6_run is not None
                  else Path(run).parent / "fig6_6",
                  settings={"validity": validity, "thresholds": tuple(thresholds),
                            "partial": partial, "figures": figures})
    ctx.summary["provenance"] = provenance(resolved or {})
    staging = ctx.staging = Path(tempfile.mkdtemp(prefix="tslip-report-"))
    try:
        with ThreadPoolExecutor(1) as reader:
            # the store streams from the start; the figure processes start beside it (their
            # fork server imports matplotlib first, about a second)
            job = reader.submit(sweep_statistics, run, manifest, validity, partial)
            try:
                ctx.pool = figure_pool(n_jobs if figures is None or figures else 0)
                rf.early_figures(ctx)
            finally:
                ctx.stats = job.result()
        specs = sections or SECTIONS
        built = {k: specs[k].build(ctx)
                 for k in sorted(range(len(specs)), key=lambda k: not specs[k].first)}
        done = [render.Section(spec.title, built[k]) for k, spec in enumerate(specs)]
        # the texts and tables are made while the last figures draw; written once they are
        md = render.markdown(TITLE, rs.preamble(ctx), done)
        both = rs.with_store(ctx, rs.compare(ctx.stats.table6_2(validity)))
        banner = ctx.summary.get("store", {}).get("banner")  # a partial store's, as report.md's
        table_md = (f"{banner}\n\n" if banner else "") + rs.table6_2_markdown(ctx) + "\n"
        statuses = rs.with_store(ctx, rs.status_frame(ctx.stats))
        ctx.finish()
        write_text(md, staging / "report.md")
        write_text(render.html(md, staging, TITLE), staging / "report.html")  # embeds PNGs
        write_table(both, staging / "table6_2.csv")
        write_text(table_md, staging / "table6_2.md")
        write_table(statuses, staging / "status.csv")
        write_json(json.loads(json.dumps(ctx.summary, default=float)), staging / "summary.json")
        ctx.publish()
    finally:
        ctx.finish(cancel=True)
        shutil.rmtree(staging, ignore_errors=True)
    ctx.cache["sections"] = done
    return ctx


def _cpus() -> int:
    from .parallel import cpu_count

    return cpu_count()


def plan(cfg):
    """`tslip report` as a task (``tslip.tasks``): everything is checked before writing."""
    from omegaconf import OmegaConf

    from .plan import Plan
    from .settings import writable_folder

    raw = OmegaConf.to_container(cfg, resolve=True)
    v = check_table("report", raw)
    run = v["run"]
    open_run(run, v["partial"])
    out = v["out"] if v["out"] is not None else run / "report"
    writable_folder("out", str(out))
    # a report there would replace, or remove, the run's figures (or sit among its chunks)
    refuse_foreign("out", out, run=False)
    named = {f"runs.{k}": (k, p) for k, p in (v["runs"] or {}).items() if p is not None}
    if v["fig6_6_run"] is not None:
        named["fig6_6_run"] = ("fig6_6_run", v["fig6_6_run"])
    for where, (name, path) in named.items():  # a folder the user names must be that run
        kind = rs.SIBLINGS[name][0]
        problem = run_problem(Path(path), kind)
        if problem is not None:
            what = f"holds no {kind} run" if problem == "missing" else f"is {problem}"
            raise ConfigError(f"{where}: {path} {what}")

    def go(progress=None):
        ctx = build(run, out, None if v["fig6_6_run"] is None else Path(v["fig6_6_run"]),
                    v["runs"], v["partial"], v["reading"], v["thresholds"],
                    n_jobs=min(v["n_jobs"], _cpus()), resolved=raw, figures=v["figures"])
        return {"report": ctx}

    def lines(res):
        ctx = res["report"]
        shown, skipped = [], []
        for section in ctx.cache["sections"]:
            for b in section.blocks:
                if isinstance(b, render.Figure):
                    shown.append(f"Figure {b.number:<5} {', '.join(p.name for p in b.paths)}")
                elif isinstance(b, render.Skipped):
                    skipped.append(f"{b.title:<12} skipped: {b.why}")
        return shown + skipped + [f"report: {ctx.out / 'report.md'} and "
                                  f"{ctx.out / 'report.html'}"]

    return Plan("report", out, go, lambda: False, lines, resolved=raw)
