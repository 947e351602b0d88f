"""`tslip report` and its sibling runs' non-chunk files (the fixed-point extras, simulate's
apexes.parquet and simulate.json, the control study's approximation_pe.csv): a damaged or
edited file is a one-line ``ConfigError`` naming it (exit 2 from the command line), a file
whose hash the run recorded is verified before it is trusted, and a missing sibling is still
a skipped figure or section."""

import json
import random
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from studies import SMALL_CONTROL

from tslip import report, store
from tslip.model import ConfigError
from tslip.render import Figure, Skipped


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


SMALL_FIXED_POINTS = ["search.z.start=1.15", "search.z.stop=1.25",
                      "search.alpha_deg.values=[109.8]"]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A smoke sweep with small real sibling runs next to it (fixed_points_cpp with its
    extras, simulate, control); the other siblings are missing."""
    root = tmp_path_factory.mktemp("sib")
    for args in (["sweep", "grid=smoke", f"out={root / 'sweep'}", "--no-progress"],
                 ["fixed-points", *SMALL_FIXED_POINTS, f"out={root / 'fixed_points_cpp'}",
                  "--no-progress"],
                 ["simulate", "strides=12", f"out={root / 'simulate'}"],
                 ["control", *SMALL_CONTROL, f"out={root / 'control'}", "--no-progress"]):
        res = tslip(*args)
        assert res.returncode == 0, res.stderr
    return root


@pytest.fixture
def sib(pristine, tmp_path):
    """A fresh copy of the sibling runs, to damage."""
    return shutil.copytree(pristine, tmp_path / "sib")


def build(sib, figures):
    return report.build(sib / "sweep", sib.parent / "rep", figures=figures)


def refused(sib, figures, damaged_file) -> str:
    """The report refuses: one line naming ``damaged_file`` and the fix; no report.md."""
    with pytest.raises(ConfigError) as exc:
        build(sib, figures)
    msg = str(exc.value)
    assert "\n" not in msg
    assert f"{damaged_file} is damaged (" in msg
    folder = sib / damaged_file.relative_to(sib).parts[0]  # the sibling run it belongs to
    assert "; rerun `tslip " in msg and msg.endswith(f" out={folder}`")
    assert not (sib.parent / "rep" / "report.md").exists()
    return msg


def blocks(ctx, title_prefix: str):
    return [b for s in ctx.cache["sections"] for b in s.blocks
            if getattr(b, "number", None) == title_prefix
            or getattr(b, "title", "").startswith(title_prefix)]


def drop_extras_records(run):
    """The fixed-point or control run as one that records no hashes of its extras (as
    earlier versions wrote them)."""
    path = run / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["summary"]["extras"]
    path.write_text(json.dumps(manifest))


def drop_simulate_records(sib):
    """The simulate run as one that records no hashes of its apex files."""
    path = sib / "simulate" / "simulate.json"
    meta = json.loads(path.read_text())
    del meta["files"]
    path.write_text(json.dumps(meta))


# ------------------------------------------------------------------------ healthy siblings

def test_healthy_siblings_are_read_and_missing_ones_skipped(sib):
    ctx = build(sib, ["3.3", "3.4", "3.8"])
    shown = {b.number for s in ctx.cache["sections"] for b in s.blocks
             if isinstance(b, Figure)}
    assert {"3.3", "3.4", "3.8"} <= shown
    valley = pd.read_parquet(sib / "fixed_points_cpp" / "extras" / "valley.parquet")
    assert ctx.summary["fig3_3"]["min_error"] == pytest.approx(valley.error.min(), rel=0)
    apexes = pd.read_parquet(sib / "simulate" / "apexes.parquet")
    assert ctx.summary["headline"]["simulate"]["strides"] == len(apexes) - 1
    md = (sib.parent / "rep" / "report.md").read_text()
    assert "The extended approximate map against the numerical map" in md  # the control CSV
    # the missing siblings (embedded fixed points, basin) are skipped, not errors
    skipped = {b.title for s in ctx.cache["sections"] for b in s.blocks
               if isinstance(b, Skipped)}
    assert "Embedded λ_max" in skipped and "Figure 3.9" not in shown


def test_a_missing_simulate_folder_is_still_a_skipped_figure(sib):
    shutil.rmtree(sib / "simulate")
    ctx = build(sib, ["3.8"])
    why = [b.why for b in blocks(ctx, "Figure 3.8") if isinstance(b, Skipped)]
    assert why and "no simulate run at" in why[0]
    assert ctx.summary["headline"]["simulate"] == {}


def test_an_embedded_controllers_simulate_run_skips_figure_3_8(sib):
    """An embedded controller's run has no X*: not damage, Figure 3.8 is skipped."""
    path = sib / "simulate" / "simulate.json"
    meta = json.loads(path.read_text())
    del meta["x_star"]
    meta["controller"] = "mpc"
    path.write_text(json.dumps(meta))
    ctx = build(sib, ["3.8"])
    why = [b.why for b in blocks(ctx, "Figure 3.8") if isinstance(b, Skipped)]
    assert why and "controller=mpc" in why[0]


# ----------------------------------------------------- fixed-point extras (hash recorded)

def test_truncated_plane_is_refused(sib):
    plane = sib / "fixed_points_cpp" / "extras" / "plane.parquet"
    with open(plane, "r+b") as fh:
        fh.truncate(100)
    msg = refused(sib, ["3.3"], plane)
    assert "100 bytes" in msg and "tslip fixed-points out=" in msg


def test_valley_copied_over_steps_is_refused(sib):
    extras = sib / "fixed_points_cpp" / "extras"
    shutil.copyfile(extras / "valley.parquet", extras / "steps.parquet")
    refused(sib, ["3.4"], extras / "steps.parquet")


def test_an_edited_valley_with_a_recorded_hash_is_refused(sib):
    """A rewritten valley.parquet (valid Parquet, same size, other numbers) would change the
    report's numbers: its hash no longer matches the run's record."""
    path = sib / "fixed_points_cpp" / "extras" / "valley.parquet"
    valley = pd.read_parquet(path)
    moved = valley.error[::-1].to_numpy()  # the same values, the minimum elsewhere
    assert not np.array_equal(moved, valley.error.to_numpy(), equal_nan=True)
    valley["error"] = moved
    store.write_table(valley, path)
    msg = refused(sib, ["3.3"], path)
    assert "content hash does not match" in msg or "bytes, its run recorded" in msg


def test_extras_the_run_does_not_record_are_refused(sib):
    fp = sib / "fixed_points_cpp"
    path = fp / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["summary"]["extras"]["valley"]
    path.write_text(json.dumps(manifest))
    msg = refused(sib, ["3.3"], fp / "extras" / "valley.parquet")
    assert "not recorded in" in msg


def test_unrecorded_extras_with_wrong_columns_are_refused(sib):
    """A run that records no hashes: the columns are still checked."""
    fp = sib / "fixed_points_cpp"
    drop_extras_records(fp)
    shutil.copyfile(fp / "extras" / "valley.parquet", fp / "extras" / "steps.parquet")
    msg = refused(sib, ["3.4"], fp / "extras" / "steps.parquet")
    assert "no column theta0_deg" in msg


def test_unrecorded_extras_that_are_not_parquet_are_refused(sib):
    fp = sib / "fixed_points_cpp"
    drop_extras_records(fp)
    plane = fp / "extras" / "plane.parquet"
    with open(plane, "r+b") as fh:
        fh.truncate(100)
    msg = refused(sib, ["3.3"], plane)
    assert "not readable as Parquet" in msg


# ------------------------------------------------------------------------------ simulate

@pytest.mark.parametrize("name", ["apexes.parquet", "apexes.csv"])
def test_simulate_records_the_hash_of_its_apex_files(sib, name):
    path = sib / "simulate" / name
    meta = json.loads((sib / "simulate" / "simulate.json").read_text())
    data = path.read_bytes()
    assert meta["files"][name] == {"rows": len(pd.read_parquet(sib / "simulate" /
                                                               "apexes.parquet")),
                                   "bytes": len(data), "sha256": store.sha256(data)}


def test_edited_apexes_with_a_recorded_hash_are_refused(sib):
    """Valid Parquet with the right columns and one apex moved by 1 cm: only the hash that
    simulate.json records tells it from the run's own."""
    path = sib / "simulate" / "apexes.parquet"
    frame = pd.read_parquet(path)
    frame.loc[3, "z"] += 0.01
    store.write_table(frame, path)
    msg = refused(sib, [], path)
    assert "content hash does not match" in msg or "bytes, its run recorded" in msg
    drop_simulate_records(sib)  # an older run that records no hashes: read as it is
    assert build(sib, [])


@pytest.mark.parametrize("files, reason", [
    ({}, "not recorded in"), ([], "are malformed"), (0, "are malformed"),
    (None, "are malformed")])
def test_simulate_records_that_vouch_for_nothing_are_refused(sib, files, reason):
    path = sib / "simulate" / "simulate.json"
    meta = json.loads(path.read_text())
    meta["files"] = files
    path.write_text(json.dumps(meta))
    assert reason in refused(sib, [], sib / "simulate" / "apexes.parquet")


def test_the_control_study_records_its_extras_by_file_name(sib):
    from tslip.runs import checked_file

    extras = json.loads((sib / "control" / "manifest.json").read_text())["summary"]["extras"]
    assert set(extras) == {"approximation_pe.parquet", "approximation_pe.csv"}
    for name in extras:  # both verify against their own record, despite the shared stem
        checked_file(sib / "control", f"extras/{name}", "tslip control")


def test_truncated_apexes_are_refused_even_without_figures(sib):
    drop_simulate_records(sib)
    apexes = sib / "simulate" / "apexes.parquet"
    with open(apexes, "r+b") as fh:
        fh.truncate(500)
    msg = refused(sib, [], apexes)
    assert "not readable as Parquet" in msg and "tslip simulate out=" in msg


def test_apexes_without_the_error_column_are_refused(sib):
    drop_simulate_records(sib)
    apexes = sib / "simulate" / "apexes.parquet"
    pd.read_parquet(apexes).drop(columns="error").to_parquet(apexes)
    msg = refused(sib, [], apexes)
    assert "no column error" in msg


@pytest.mark.parametrize("content, figures, reason", [
    ('{"x_st', [], "not readable as JSON"),
    ("[1]", [], "holds a JSON list, not an object"),
    ('{"config": 3}', [], "config is not an object"),
    ("x_star deleted", ["3.8"], "no key x_star"),
    ('{"x_star": [1.2, "fast", 0, 0]}', ["3.8"], "x_star is not 4 finite numbers"),
])
def test_damaged_simulate_json_is_refused(sib, content, figures, reason):
    path = sib / "simulate" / "simulate.json"
    if content == "x_star deleted":
        meta = json.loads(path.read_text())
        del meta["x_star"]
        content = json.dumps(meta)
    path.write_text(content)
    msg = refused(sib, figures, path)
    assert f"({reason}" in msg


def test_simulate_json_without_x_star_is_fine_where_x_star_is_not_read(sib):
    path = sib / "simulate" / "simulate.json"
    meta = json.loads(path.read_text())
    del meta["x_star"]
    path.write_text(json.dumps(meta))
    ctx = build(sib, [])
    assert ctx.summary["headline"]["simulate"]["x0"] == meta["config"]["x0"]


# ------------------------------------------------------------------------------- control

def test_an_edited_approximation_pe_with_a_recorded_hash_is_refused(sib):
    """One PE edited in the CSV (still the right columns and numbers): the control run's
    manifest records the table's hash."""
    path = sib / "control" / "extras" / "approximation_pe.csv"
    t = pd.read_csv(path)
    t.loc[0, "mean_none"] = t.mean_none[0] + 1.0
    t.to_csv(path, index=False)
    msg = refused(sib, [], path)
    assert "content hash does not match" in msg or "bytes, its run recorded" in msg
    assert "tslip control out=" in msg


@pytest.mark.parametrize("content, reason", [
    (b"a,b\n1,2\n", "no column switch"),
    (b"\xff" + random.Random(0).randbytes(300), "not readable as CSV"),
    (None, "is not numeric"),
])
def test_damaged_approximation_pe_is_refused(sib, content, reason):
    drop_extras_records(sib / "control")  # an older run: its columns are still checked
    path = sib / "control" / "extras" / "approximation_pe.csv"
    if content is None:  # the right columns, a number edited into text
        t = pd.read_csv(path)
        t["mean_none"] = t.mean_none.astype(object)
        t.loc[0, "mean_none"] = "lots"
        t.to_csv(path, index=False)
    else:
        path.write_bytes(content)
    msg = refused(sib, [], path)
    assert reason in msg and "tslip control out=" in msg


# ------------------------------------------------------------- reproduce's "done" stages

def test_a_stage_whose_recorded_files_are_damaged_is_not_done(sib, tmp_path):
    """``tslip reproduce`` skips a stage whose plan is done: a simulate or control run whose
    recorded files no longer match is run again, and is done afterwards."""
    from tslip.tasks import plan

    sim = plan("simulate", ["strides=3", f"out={tmp_path / 'sim'}"])
    sim.run()
    assert sim.done()
    apexes = tmp_path / "sim" / "apexes.csv"
    apexes.write_text(apexes.read_text().replace("0.", "1.", 1))
    assert not sim.done()
    sim.run()
    assert sim.done()
    control = plan("control", [*SMALL_CONTROL, f"out={sib / 'control'}"])
    assert control.done()  # the study's digest leaves out= out: the copy is the same run
    pe = sib / "control" / "extras" / "approximation_pe.csv"
    pe.write_bytes(pe.read_bytes() + b"\n")
    assert not control.done()
    (sib / "control" / "extras" / "approximation_pe.csv").unlink()
    assert not control.done()
    manifest = json.loads((sib / "control" / "manifest.json").read_text())
    manifest["summary"]["extras"]["a\u0000b.csv"] = {"bytes": 1, "sha256": "x"}
    (sib / "control" / "manifest.json").write_text(json.dumps(manifest))
    assert not control.done()  # a name that is no file name: not done, no traceback
    meta = json.loads((tmp_path / "sim" / "simulate.json").read_text())
    del meta["files"]  # a run of an earlier version, which records no files
    (tmp_path / "sim" / "simulate.json").write_text(json.dumps(meta))
    assert sim.done()
    fp = plan("fixed-points", [*SMALL_FIXED_POINTS, f"out={sib / 'fixed_points_cpp'}"])
    assert fp.done()
    valley = sib / "fixed_points_cpp" / "extras" / "valley.parquet"
    with open(valley, "r+b") as fh:
        fh.truncate(100)
    assert not fp.done()


@pytest.mark.parametrize("relative, figures", [
    ("simulate/apexes.parquet", ["3.8"]), ("simulate/apexes.parquet", []),  # (the headline)
    ("fixed_points_cpp/extras/plane.parquet", ["3.3"]),
    ("fixed_points_cpp/extras/valley.parquet", ["3.3"]),
    ("fixed_points_cpp/extras/steps.parquet", ["3.4"])])
def test_a_missing_file_its_run_records_is_damage(sib, relative, figures):
    # the run vouches for the file: gone, it is refused as damaged (it was a skipped figure,
    # or "no simulate run", for a run named on purpose)
    (sib / relative).unlink()
    msg = refused(sib, figures, sib / relative)
    assert "missing, though its run records it" in msg


@pytest.mark.parametrize("relative, figure", [
    ("simulate/apexes.parquet", "3.8"), ("fixed_points_cpp/extras/plane.parquet", "3.3"),
    ("fixed_points_cpp/extras/valley.parquet", "3.3"),
    ("fixed_points_cpp/extras/steps.parquet", "3.4")])
def test_a_missing_file_of_a_run_without_records_is_a_skipped_figure(sib, relative, figure):
    # runs of earlier versions record no files: a missing one skips its figure, as before
    drop_simulate_records(sib)
    drop_extras_records(sib / "fixed_points_cpp")
    (sib / relative).unlink()
    ctx = build(sib, [figure])
    assert [b for b in blocks(ctx, f"Figure {figure}") if isinstance(b, Skipped)]
    assert (sib.parent / "rep" / "report.md").exists()


# ------------------------------------------------------------------- the command line

@pytest.mark.parametrize("damage, figures", [
    ("plane", "[3.3]"), ("simulate_json", "[]"), ("approximation_pe", "[]")])
def test_the_command_line_exits_2_with_one_line(sib, damage, figures):
    if damage == "plane":
        path = sib / "fixed_points_cpp" / "extras" / "plane.parquet"
        with open(path, "r+b") as fh:
            fh.truncate(100)
    elif damage == "simulate_json":
        path = sib / "simulate" / "simulate.json"
        path.write_text("[1]")
    else:
        path = sib / "control" / "extras" / "approximation_pe.csv"
        path.write_bytes(b"\xff\x00\xfe" * 50)
    res = tslip("report", f"run={sib / 'sweep'}", f"out={sib.parent / 'rep'}",
                f"figures={figures}")
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path} is damaged (" in lines[0]
    assert not (sib.parent / "rep" / "report.md").exists()
