"""`tslip report`: streamed statistics against direct computations on stores of known
content, the readings, Table 6.2's left join, the rendering, and bad run folders."""

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from tslip import store
from tslip.methods import METHODS
from tslip.prediction import QUANTITIES, Validity, presets, readings, sweep_status
from tslip.sweep import load


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


def write_store(path, frame: pd.DataFrame, chunk: int, config: dict | None = None):
    """``frame`` as a complete sweep run folder of chunks of ``chunk`` rows."""
    entries = []
    for k, start in enumerate(range(0, len(frame), chunk)):
        part = frame.iloc[start:start + chunk].reset_index(drop=True)
        name = f"data/chunk-{k:06d}.parquet"
        record = store.write_table(part, path / name)
        entries.append({"file": name, "start": start, "stop": start + len(part), **record})
    store.write_json({"kind": "sweep", "config_hash": "x", "points": len(frame),
                      "config": config or {}, "complete": True, "n_chunks": len(entries),
                      "chunks": entries},
                     path / "manifest.json")


def hand_made(methods=METHODS) -> pd.DataFrame:
    """Twelve points whose status under each reading is known (the comment of each row), with
    PEs k * (1 + q + 10 m) for row value k."""
    # row: outcome, alpha_n, apex_z, compression_v, compression, pull, thetadot
    spec = [
        ("ok", 1.9, 1.2, 0.10, 0.05, False, 0.0),     # valid everywhere
        ("ok", 1.9, 1.3, 0.20, 0.05, False, 0.0),     # valid everywhere
        ("ok", 1.9, 1.4, 0.24, 0.05, True, 0.0),      # valid but physical (pulling leg)
        ("ok", 1.9, 1.2, 0.10, 0.30, False, 0.0),     # valid but physical_leg
        ("ok", 1.9, 1.2, 0.30, 0.05, False, 0.0),     # compression; no_compression, leg: valid
        ("ok", 1.9, 0.9, 0.10, 0.05, False, 0.0),     # apex low everywhere
        ("falls", 1.9, np.nan, np.nan, np.nan, False, 0.0),  # falls everywhere
        ("ok", np.nan, 1.2, 0.10, 0.05, False, 0.0),  # no neutral angle everywhere
        ("ok", 1.9, 1.2, 0.10, 0.05, False, 0.26),    # valid everywhere, thetadot != 0
        ("ok", 1.9, 1.5, 0.15, 0.05, True, 0.26),     # valid but physical, thetadot != 0
        ("liftoff_downward", 1.9, np.nan, np.nan, np.nan, False, 0.26),  # zd_lo
        ("ok", 1.9, 1.2, 0.40, 0.05, False, 0.26),    # compression
    ]
    n = len(spec)
    frame = pd.DataFrame({
        "idx": np.arange(n),
        "z_a": [1.1, 1.1, 2.1, 2.1, 3.1, 3.1, 4.1, 4.1, 1.1, 2.1, 3.1, 4.1],
        "xd_a": [0.0, 2.0] * 6, "theta_a": np.zeros(n),
        "thetadot_a": [r[6] for r in spec], "alpha_rel": [0.0, 0.1, 0.2] * 4,
        "kv": [8000.0, 20000.0] * 6, "alpha": np.full(n, 1.9),
        "alpha_n": [r[1] for r in spec], "num_outcome": [r[0] for r in spec],
        "num_pull_at_touchdown": [r[5] for r in spec], "num_apex_z": [r[2] for r in spec],
        "num_compression_v": [r[3] for r in spec], "num_compression": [r[4] for r in spec],
        "approx_status": ["ok"] * n,
    })
    frame["omega0"] = np.sqrt(frame.kv / 80.0)
    value = np.array([1.0, 2.0, 6.0, 3.0, 5.0, 7.0, 8.0, 9.0, 3.0, 5.0, 4.0, 2.0])
    for k, q in enumerate(QUANTITIES):
        for j, m in enumerate(methods):
            frame[f"pe_{q}_{m}"] = value * (1 + k + 10 * j)
    frame["status"] = sweep_status(frame, Validity())
    return frame


VALID = {"thesis": [0, 1, 2, 3, 8, 9], "physical": [0, 1, 3, 8],
         "no_compression": [0, 1, 2, 3, 4, 8, 9, 11], "physical_leg": [0, 1, 2, 4, 8, 9, 11]}


def test_presets_are_the_readings_of_notes():
    p = presets()
    assert p["thesis"] == Validity()
    assert p["physical"] == Validity(name="physical", exclude_pull_at_touchdown=True)
    r = readings(p)
    assert list(r) == ["thesis", "physical", "no_compression", "physical_leg"]
    assert r["no_compression"].max_compression is None
    assert r["physical_leg"].compression == "physical"


@pytest.mark.parametrize("chunk", [12, 5, 1])
def test_streamed_statistics_equal_direct_ones(tmp_path, chunk):
    from tslip.stats import sweep_stats

    frame = hand_made()
    write_store(tmp_path, frame, chunk)
    s = sweep_stats(tmp_path, readings(presets()), "thesis", None, alt_pitch=None)
    assert s.rows == 12
    assert s.counts == frame.status.value_counts().to_dict()
    for name, rows in VALID.items():
        assert s.by_reading[name]["valid"] == len(rows), name
    assert s.by_reading["thesis"]["excluded_compression"] == 2
    assert s.by_reading["physical"]["pull_at_touchdown"] == 2
    assert s.by_reading["no_compression"]["excluded_apex_low"] == 1
    for reading in ("thesis", "physical"):
        table = s.table6_2(reading).set_index(["block", "quantity", "method"])
        valid = frame.loc[VALID[reading]]
        for block, part in (("thetadot_zero", valid[valid.thetadot_a == 0]),
                            ("thetadot_nonzero", valid[valid.thetadot_a != 0])):
            for q in QUANTITIES:
                for m in METHODS:
                    x = part[f"pe_{q}_{m}"].to_numpy()
                    r = table.loc[(block, q, m)]
                    assert r["n"] == len(x)
                    assert r["mean"] == pytest.approx(x.mean(), rel=1e-12)
                    std = x.std(ddof=1) if len(x) > 1 else math.nan
                    assert r["std"] == pytest.approx(std, rel=1e-12, nan_ok=True)
                    assert r["max"] == x.max()
    # the one point without a neutral angle, by (z_a, xd_a, kv), whatever the chunks
    g = s.no_neutral
    assert g.rows == [(4.1, 2.0, 20000.0)] and g.count[g.present].tolist() == [1]
    # the by-(omega0, alpha_rel) plane pooled over omega0 equals a pandas group-by
    valid0 = frame.loc[VALID["thesis"]].query("thetadot_a == 0")
    pooled = s.plane.collapse("alpha_rel")
    direct = valid0.groupby("alpha_rel")["pe_pdot_lo_saranli"].agg(["mean", "std", "count"])
    np.testing.assert_allclose(pooled[("pe_pdot_lo_saranli", "mean")], direct["mean"],
                               rtol=1e-12)
    np.testing.assert_allclose(pooled[("pe_pdot_lo_saranli", "std")].fillna(-1),
                               direct["std"].fillna(-1), rtol=1e-12)
    # where the valid set lies: counts by k_v, and the highest apex within the 25 % rule
    from tslip.stats import count_table

    by_kv = count_table(s, "thesis", "kv")
    assert by_kv.loc[8000.0, "points"] == 6 and by_kv.loc[8000.0, "valid"] == \
        sum(frame.kv[i] == 8000.0 for i in VALID["thesis"])
    assert s.passing_apex == {8000.0: 2.1, 20000.0: 4.1}


def test_grouped_and_histogram_against_numpy():
    from tslip.stats import Grouped, Histogram

    rng = np.random.default_rng(1)
    keys = rng.integers(0, 4, 5000).astype(float)
    values = rng.lognormal(0.5, 1.0, (2, 5000))
    values[0, ::7] = np.nan
    g = Grouped(("a", "b"), ("k",))
    for part in np.array_split(np.arange(5000), 9):
        g.add((keys[part],), values[:, part])
    f = g.frame()
    for k in range(4):
        sel = keys == k
        for j, c in enumerate(("a", "b")):
            x = values[j, sel]
            x = x[~np.isnan(x)]
            assert f.loc[float(k), (c, "mean")] == pytest.approx(x.mean(), rel=1e-12)
            assert f.loc[float(k), (c, "std")] == pytest.approx(x.std(ddof=1), rel=1e-12)
            assert f.loc[float(k), (c, "max")] == x.max()
    h = Histogram(("a",))
    h.add(values[:1])
    x = values[0][~np.isnan(values[0])]
    for q in (0.05, 0.5, 0.95):
        # 200 bins per decade: within one bin's relative width (1.16 %)
        assert h.quantile("a", q) == pytest.approx(np.quantile(x, q), rel=0.012)


def test_a_fourth_method_keeps_its_rows_with_no_thesis_values(tmp_path):
    """Table 6.2 is a LEFT join with the thesis' table: a method the thesis lacks keeps its
    rows (thesis cells empty) and the report is written."""
    frame = hand_made((*METHODS, "fourth"))
    write_store(tmp_path / "run", frame, 6)
    script = textwrap.dedent(f"""
        import tslip.methods as M
        M.SPECS = M.SPECS + (M.Method("fourth", "Fourth", "tab:purple", "none", 9),)
        M.METHODS = tuple(m.name for m in M.SPECS)
        M.LABELS = {{m.name: m.label for m in M.SPECS}}
        M.COLOURS = {{m.name: m.colour for m in M.SPECS}}
        from tslip import report
        report.build({str(tmp_path / 'run')!r})
    """)
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "run" / "report" / "table6_2.csv")
    fourth = table[table.method == "fourth"]
    assert len(table) == 48 and len(fourth) == 12
    assert fourth.mean_thesis.isna().all() and fourth["mean"].notna().all()
    md = (tmp_path / "run" / "report" / "report.md").read_text()
    assert "| ṗ_lo | Fourth |" in md and "| — |" in md


def test_sweep_then_report_end_to_end(tmp_path):
    run = tmp_path / "smoke"
    assert tslip("sweep", "grid=smoke", f"out={run}", "--no-progress").returncode == 0
    res = tslip("report", f"run={run}")
    assert res.returncode == 0, res.stderr
    rep = run / "report"
    assert "Figure 6.6" in res.stdout and "grid=fig6_6" in res.stdout  # skipped, with the fix
    assert "mass-sweep" in res.stdout
    for name in ("table6_2.md", "table6_2.csv", "report.md", "report.html", "status.csv"):
        assert (rep / name).is_file()
    figs = ("fig5_1", "fig6_1", "fig6_2", "fig6_3", "fig6_4", "fig6_5")
    for fig in figs:
        with Image.open(rep / f"{fig}.png") as im:
            im.load()
            assert im.size[0] > 300
        assert (rep / f"{fig}.pdf").read_bytes()[:4] == b"%PDF"
    html = (rep / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(figs) and "src=\"fig" not in html
    assert "<table>" in html and "|---" not in html and "<th" in html
    md = (rep / "report.md").read_text()
    # figures in the thesis' order, each caption right under its image
    at = [md.index(f"![Figure {n}]") for n in ("5.1", "6.1", "6.2", "6.3", "6.4", "6.5")]
    assert at == sorted(at)
    for n in ("5.1", "6.1"):
        after = md[md.index(f"![Figure {n}]"):].splitlines()
        assert after[2].startswith(f"*Figure {n}.*")
    # the table's values equal a direct pandas computation on the same store
    frame = load(run)
    valid = frame[frame.status == "valid"]
    table = pd.read_csv(rep / "table6_2.csv").set_index(["block", "quantity", "method"])
    for block, part in (("thetadot_zero", valid[valid.thetadot_a == 0]),
                        ("thetadot_nonzero", valid[valid.thetadot_a != 0])):
        for q in QUANTITIES:
            for m in METHODS:
                col = part[f"pe_{q}_{m}"]
                r = table.loc[(block, q, m)]
                assert r["mean"] == pytest.approx(col.mean(), rel=1e-12)
                assert r["std"] == pytest.approx(col.std(), rel=1e-12)
                assert r["max"] == pytest.approx(col.max(), rel=1e-12)
    summary = json.loads((rep / "summary.json").read_text())
    assert summary["counts"]["valid"] == len(valid)
    none = frame[frame.status == "no_neutral_angle"]
    assert summary["no_neutral_angle"] == {
        "points": len(none), "by_xd": {f"{v:g}": int(c) for v, c in
                                       none.xd_a.value_counts().sort_index().items()}}
    from tslip.store import git_revision

    prov = summary["provenance"]  # the report records what rendered it
    assert prov["git_revision"] == git_revision() and prov["config"]["reading"] == "thesis"
    vbr = summary["valid_by_reading"]
    assert set(vbr) == {"thesis", "physical", "no_compression", "physical_leg"}
    assert vbr["thesis"] == len(valid)
    for name, v in readings(presets()).items():
        assert vbr[name] == int((sweep_status(frame, v) == "valid").sum())
    # the theta-dot != 0 block under the apex reading, recomputed directly
    from tslip.model import Model
    from tslip.sweep import NUM_STATES, approximate_columns

    nz = frame[(frame.status == "valid") & (frame.thetadot_a != 0)]
    num = {k: nz[f"num_{k}"].to_numpy() for k in NUM_STATES}
    alt = approximate_columns({k: nz[k].to_numpy() for k in
                               ("z_a", "xd_a", "theta_a", "thetadot_a", "alpha", "kv")},
                              num, Model(name="embedded"), "apex")
    got = summary["table6_2_alt"]["thesis"]
    assert got["touchdown_pitch"] == "apex" and got["n"] == len(nz)
    assert got["mean"]["pdot_lo/arslan"] == pytest.approx(np.mean(alt["pe_pdot_lo_arslan"]),
                                                          rel=1e-12)
    assert got["mean"]["pdot_lo/arslan"] != pytest.approx(
        table.loc[("thetadot_nonzero", "pdot_lo", "arslan"), "mean"], rel=1e-6)
    # with the fig6_6 sweep present, Figure 6.6 is drawn too; figures= draws only those asked
    assert tslip("sweep", "grid=fig6_6", f"out={tmp_path / 'fig6_6'}", "--no-progress"
                 ).returncode == 0
    table = (rep / "table6_2.csv").read_bytes()
    # drawn again into the same folder: the figures not asked for leave no file behind
    res = tslip("report", f"run={run}", "figures=[6.6]")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in rep.glob("fig*")) == ["fig6_6.pdf", "fig6_6.png"]
    md = (rep / "report.md").read_text()
    assert "![Figure 6.6]" in md and "![Figure 6.1]" not in md
    assert md.count("not drawn: this report was asked for figures=[6.6]") == 16
    # the tables do not depend on which figures were drawn
    assert (rep / "table6_2.csv").read_bytes() == table


def test_difference_cells_are_signed_once():
    from tslip.render import signed
    from tslip.report_sections import block_table, compare
    rows = [{"block": "thetadot_zero", "quantity": q, "method": m, "n": 3, "mean": 1.0,
             "std": 0.5, "max": 2.0} for q in QUANTITIES for m in METHODS]
    t = block_table(compare(pd.DataFrame(rows)), "thetadot_zero")
    r = next(r for r in t.rows if r[0] == "p_lo" and r[1] == "Saranlı")
    # ours 1.00 ± 0.50 vs thesis 1.71 ± 1.82: the differences sit in their own columns
    assert r[2:7] == ["1.00 ± 0.50", "1.71 ± 1.82", "−0.71", "−1.32", "2.00"]
    assert signed(0.0) == "+0.00" and signed(math.nan) == "—"


def test_html_is_rendered_from_the_markdown(tmp_path):
    from tslip import render
    from tslip.figures import plt, save

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    paths = save(fig, tmp_path / "figX")
    md = render.markdown("T", [render.Text("intro")], [render.Section("S", [
        render.Table(["a", "b"], [["1", "x|y"]]),
        render.Figure("9.9", "a line", paths, "a caption")])])
    html = render.html(md, tmp_path)
    assert "x|y</td>" in html and 'id="s"' in html
    assert html.count("data:image/png;base64,") == 1
    assert html.index("data:image/png") < html.index("a caption")


@pytest.mark.parametrize("make", ["missing", "empty", "not_a_store"])
def test_bad_run_folders_exit_2(tmp_path, make):
    run = tmp_path / "run"
    if make != "missing":
        run.mkdir()
    if make == "not_a_store":
        (run / "manifest.json").write_text("{}")
        (run / "data").mkdir()
        pd.DataFrame({"a": [1]}).to_parquet(run / "data" / "chunk-000000.parquet")
    res = tslip("report", f"run={run}")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (run / "report").exists()


def test_stats_do_not_depend_on_threads_batches_or_key_source(tmp_path):
    """The grid path (keys from idx and the run's grid) and the column path, one or two
    folding threads, one or two reading threads, batch sizes: the same statistics."""
    import shutil

    from tslip import stats
    from tslip.runs import RunFolder

    run = tmp_path / "smoke"
    assert tslip("sweep", "grid=smoke", "chunk_size=6", f"out={run}",
                 "--no-progress").returncode == 0
    manifest = json.loads((run / "manifest.json").read_text())
    model = manifest["config"]["model"]
    rd = readings(presets())
    ref = stats.sweep_stats(run, rd, "thesis", model, workers=1)
    assert stats._grid_of(manifest) is not None
    # the column path: the same store without its grid config
    bare = tmp_path / "bare"
    shutil.copytree(run, bare)
    m = json.loads((bare / "manifest.json").read_text())
    m["config"].pop("grid")
    (bare / "manifest.json").write_text(json.dumps(m))
    old = stats.BATCH_ROWS
    try:
        stats.BATCH_ROWS = 7
        variants = [stats.sweep_stats(run, rd, "thesis", model, workers=2),
                    stats.sweep_stats(bare, rd, "thesis", model, workers=2)]
    finally:
        stats.BATCH_ROWS = old
    for s in variants:
        assert s.by_reading == ref.by_reading and s.counts == ref.counts
        for r in ("thesis", "physical"):
            a, b = ref.table6_2(r), s.table6_2(r)
            assert (a["n"] == b["n"]).all()
            np.testing.assert_allclose(b["mean"], a["mean"], rtol=1e-12)
            np.testing.assert_allclose(b["std"].fillna(-1), a["std"].fillna(-1), rtol=1e-10)
            np.testing.assert_array_equal(b["max"], a["max"])
            np.testing.assert_allclose(s.alt_table6_2(r)["mean"], ref.alt_table6_2(r)["mean"],
                                       rtol=1e-12)
        np.testing.assert_allclose(s.plane.collapse("omega0")[("pe_p_a_arslan", "mean")],
                                   ref.plane.collapse("omega0")[("pe_p_a_arslan", "mean")],
                                   rtol=1e-12)
        assert s.passing_apex == ref.passing_apex
        assert (s.hist.counts == ref.hist.counts).all()
    # the reader: two threads and dictionary-decoded strings give the same tables, in order
    folder = RunFolder(run, "sweep")
    one = [t.to_pandas() for t in folder.scan(["idx", "status", "pe_t_s_none"], threads=1)]
    two = [t.to_pandas() for t in folder.scan(["idx", "status", "pe_t_s_none"], threads=2,
                                              dictionary=["status"])]
    assert len(one) == len(two) == 8
    for a, b in zip(one, two):
        b["status"] = b["status"].astype(str)
        pd.testing.assert_frame_equal(a, b)


def test_the_report_settings_name_every_run_a_section_reads():
    from tslip import report, tables

    assert set(report.RUNS) == set(tables.REPORT_RUNS)


def test_the_figures_setting_names_every_figure_the_report_draws_in_order():
    from tslip import report_figures, tables

    assert tuple(n for n, _, _ in report_figures.FIGURES) == tables.REPORT_FIGURES


def test_build_reads_figures_as_the_setting_does(tmp_path):
    from tslip import report
    from tslip.settings import ConfigError

    write_store(tmp_path / "run", hand_made(), 6)
    for bad in (["9.9"], "6.3", [6.3, "6.3"]):
        with pytest.raises(ConfigError, match="figures"):
            report.build(tmp_path / "run", tmp_path / "rep", figures=bad)
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("reading", ["thesis", "physical"])
def test_the_reading_setting_puts_table_6_2_under_that_reading(tmp_path, reading):
    """`tslip report reading=physical` (the command line, as the README writes it): the first
    table's counts are the points valid under that reading, per theta-dot block."""
    write_store(tmp_path / "run", hand_made(), 6)
    res = tslip("report", f"run={tmp_path / 'run'}", f"reading={reading}", "figures=[]")
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "run" / "report" / "table6_2.csv")
    frame = hand_made().loc[VALID[reading]]
    for block, rows in (("thetadot_zero", frame[frame.thetadot_a == 0]),
                        ("thetadot_nonzero", frame[frame.thetadot_a != 0])):
        assert (table[table.block == block].n == len(rows)).all()


def test_a_report_that_fails_leaves_out_as_it_was_and_one_that_succeeds_only_its_files(
        tmp_path):
    """The report is made in a staging folder and published at the end: a section that
    fails after the figures were drawn changes nothing in ``out``; a report that succeeds
    removes the figure files of an earlier report that it does not draw (here Figure R.1,
    which needs a mass sweep, and a stray fig9_9), and nothing else."""
    from dataclasses import replace

    from tslip import report
    from tslip.settings import ConfigError

    run, out = tmp_path / "smoke", tmp_path / "rep"
    assert tslip("sweep", "grid=smoke", f"out={run}", "--no-progress").returncode == 0
    out.mkdir()
    earlier = {"fig6_1.png": b"old", "figR_1.png": b"old", "figR_1.pdf": b"old",
               "fig9_9.pdf": b"old", "report.md": b"old", "notes.txt": b"mine"}
    for name, data in earlier.items():
        (out / name).write_bytes(data)

    def boom(ctx):
        raise ConfigError("a later section fails")

    figures_first = [s for s in report.SECTIONS if s.first]
    assert figures_first  # the figures' section is built first, so it has drawn already
    with pytest.raises(ConfigError, match="a later section fails"):
        report.build(run, out, n_jobs=2, sections=(*report.SECTIONS,
                                                   replace(report.SECTIONS[0], build=boom)))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == earlier

    report.build(run, out, n_jobs=2)
    names = {p.name for p in out.iterdir()}
    assert not {"figR_1.png", "figR_1.pdf", "fig9_9.pdf"} & names
    assert (out / "notes.txt").read_bytes() == b"mine"
    assert {"fig6_1.png", "fig6_5.pdf", "report.md", "summary.json"} <= names
    assert (out / "fig6_1.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "report.md").read_text()
    assert all(f"({p.name})" in md for p in out.glob("fig*.png"))


def test_the_report_hands_its_drawing_to_the_figure_processes_by_name(tmp_path):
    """With figure processes, the report's own process never imports matplotlib (about 0.4 s
    of CPU beside the streaming store): it names each drawing function (``render.Drawing``)
    and the figure processes import it. Every figure is still drawn, as PNG and PDF."""
    run, out = tmp_path / "smoke", tmp_path / "rep"
    assert tslip("sweep", "grid=smoke", f"out={run}", "--no-progress").returncode == 0
    code = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from tslip import report
        if __name__ == "__main__":
            ctx = report.build(Path({str(run)!r}), Path({str(out)!r}), n_jobs=2)
            print(sorted(sys.modules).count("matplotlib"))
    """)
    script = tmp_path / "build.py"
    script.write_text(code)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-1] == "0"
    for n in ("5_1", "6_1", "6_2", "6_3", "6_4", "6_5"):
        assert (out / f"fig{n}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / f"fig{n}.pdf").read_bytes()[:4] == b"%PDF"


def test_copy_figure_copies_the_files_that_exist(tmp_path):
    # another command's figure into the report (Fig. 3.9, the control study's): PNG and
    # PDF byte for byte, and only those that exist
    from tslip.render import copy_figure

    (tmp_path / "a.png").write_bytes(b"\x89PNG one")
    (tmp_path / "a.pdf").write_bytes(b"%PDF two")
    (tmp_path / "b.png").write_bytes(b"\x89PNG three")
    (tmp_path / "out").mkdir()
    got = copy_figure(tmp_path / "a", tmp_path / "out" / "figC_1")
    assert [p.name for p in got] == ["figC_1.png", "figC_1.pdf"]
    assert [p.read_bytes() for p in got] == [b"\x89PNG one", b"%PDF two"]
    got = copy_figure(tmp_path / "b", tmp_path / "out" / "figC_2")
    assert [p.name for p in got] == ["figC_2.png"] and got[0].read_bytes() == b"\x89PNG three"
    assert not (tmp_path / "out" / "figC_2.pdf").exists()
