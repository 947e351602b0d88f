"""A damaged store is never trusted: tampered chunks are recomputed on resume and refused by
`report`; foreign files are never counted; an incomplete store is refused unless --partial;
a second writer is refused; files get the umask's permissions (issue 10, section 1).

The reports here draw no figures (``figures=[]``): what is under test is reading the store.
"""

import fcntl
import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from tslip.runs import RunFolder
from tslip.sweep import load

ARGS = ["sweep", "grid=smoke", "chunk_size=12", "--no-progress"]  # 48 points, 4 chunks


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    assert tslip(*ARGS, f"out={out}").returncode == 0
    return out


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def _damage(path, how):
    data = bytearray(path.read_bytes())
    if how == "truncated":
        data = data[:-5]
    elif how == "zeroed":
        data = bytearray(len(data))
    elif how == "bit_flipped":
        data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))


def _resume_recomputes(run, reference, why: str) -> None:
    """A resume of ``run`` recomputes one chunk, saying ``why``, and ends equal to
    ``reference``."""
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 0, res.stderr
    assert why in res.stderr
    assert "12 computed" in res.stdout
    pd.testing.assert_frame_equal(load(run), load(reference))


@pytest.mark.parametrize("how", ["truncated", "zeroed", "bit_flipped", "deleted"])
def test_a_damaged_chunk_is_refused_by_report_and_recomputed_on_resume(reference, tmp_path,
                                                                       how):
    run = _copy(reference, tmp_path / "run")
    chunk = run / "data" / "chunk-000002.parquet"
    if how == "deleted":
        chunk.unlink()
    else:
        _damage(chunk, how)
    res = tslip("report", f"run={run}", "figures=[]")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "chunk-000002" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (run / "report").exists()
    _resume_recomputes(run, reference, "recomputing data/chunk-000002.parquet")


def test_foreign_and_duplicated_files_are_never_counted(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    (run / "data" / "chunk-000099.parquet").write_bytes(
        (run / "data" / "chunk-000001.parquet").read_bytes())
    (run / "data" / "notes.txt").write_text("mine")
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 0 and "0 computed" in res.stdout
    assert "ignoring data/chunk-000099.parquet" in res.stderr and "notes.txt" in res.stderr
    assert len(load(run)) == 48
    res = tslip("report", f"run={run}", "figures=[]")
    assert res.returncode == 0, res.stderr
    summary = json.loads((run / "report" / "summary.json").read_text())
    assert sum(summary["counts"].values()) == 48


def test_an_incomplete_store_is_refused_unless_partial(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    manifest = json.loads((run / "manifest.json").read_text())
    for key in ("rows", "bytes", "sha256"):
        manifest["chunks"][3].pop(key)
    manifest["complete"] = False
    (run / "manifest.json").write_text(json.dumps(manifest))
    res = tslip("report", f"run={run}", "figures=[]")
    assert res.returncode == 2 and "incomplete: 3 of 4 chunks" in res.stderr
    assert not (run / "report").exists()
    res = tslip("report", f"run={run}", "figures=[]", "--partial")
    assert res.returncode == 0, res.stderr
    md = (run / "report" / "report.md").read_text()
    assert "PARTIAL REPORT" in md and "36 of 48 points" in md
    summary = json.loads((run / "report" / "summary.json").read_text())
    assert sum(summary["counts"].values()) == 36


def test_a_malformed_manifest_writes_nothing(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    (run / "manifest.json").write_text("{not json")
    before = sorted(p.name for p in run.rglob("*"))
    for args in (("report", f"run={run}"), (*ARGS, f"out={run}")):
        res = tslip(*args)
        assert res.returncode == 2 and "manifest.json" in res.stderr
        assert "Traceback" not in res.stderr
        # and what to do: a run cannot be resumed without its records
        assert "move the folder away and run its command again" in res.stderr
    assert sorted(p.name for p in run.rglob("*")) == before


def test_a_run_of_another_kind_is_named_as_such(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["kind"] = "basin"
    (run / "manifest.json").write_text(json.dumps(manifest))
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 2 and "holds a basin run, not a sweep run" in res.stderr


def test_a_second_writer_is_refused_and_keeps_the_first_ones_temp_files(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    temp = run / "data" / ".chunk-000000.parquet.abc.tmp"
    temp.write_bytes(b"half a chunk")
    with open(run / ".tslip.lock", "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # another writer holds the folder
        res = tslip(*ARGS, f"out={run}")
        assert res.returncode == 2 and "another tslip process" in res.stderr
        assert temp.exists()
    res = tslip(*ARGS, f"out={run}")  # the lock is free again: stale temp files go
    assert res.returncode == 0 and not temp.exists()


def test_a_second_writer_is_refused_when_the_lock_file_was_deleted(reference, tmp_path):
    from tslip.runs import RunFolder

    run = _copy(reference, tmp_path / "run")
    with RunFolder(run, "sweep").lock():  # a run in progress ...
        (run / ".tslip.lock").unlink()    # ... whose lock file someone deletes
        res = tslip(*ARGS, f"out={run}")
        assert res.returncode == 2 and "another tslip process" in res.stderr
    assert tslip(*ARGS, f"out={run}").returncode == 0


def test_a_lock_on_the_run_folder_itself_is_not_a_second_writer(tmp_path):
    # `flock RUN tslip ... out=RUN`, a common way to serialise jobs
    run = tmp_path / "run"
    run.mkdir()
    fd = os.open(run, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        res = tslip(*ARGS, f"out={run}")
    finally:
        os.close(fd)
    assert res.returncode == 0, res.stderr


def test_files_follow_the_umask(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ}
    res = subprocess.run(["bash", "-c", f"umask 022 && {sys.executable} -m tslip "
                          + " ".join(ARGS) + f" out={out}"], capture_output=True, text=True,
                         env=env, timeout=900)
    assert res.returncode == 0, res.stderr
    for path in [out / "manifest.json", *sorted((out / "data").iterdir())]:
        assert path.stat().st_mode & 0o777 == 0o644, path


def test_partial_report_of_a_complete_store_with_a_damaged_chunk_says_so(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    _damage(run / "data" / "chunk-000001.parquet", "bit_flipped")
    res = tslip("report", f"run={run}", "figures=[]", "--partial")
    assert res.returncode == 0, res.stderr
    md = (run / "report" / "report.md").read_text()
    assert "PARTIAL REPORT: 3 of 4 chunks verified and read, 36 of 48 points" in md
    assert "data/chunk-000001.parquet` (damaged)" in md
    summary = json.loads((run / "report" / "summary.json").read_text())
    assert sum(summary["counts"].values()) == 36
    # the machine-readable outputs say so too
    assert summary["store"]["complete"] is False
    assert (summary["store"]["chunks_read"], summary["store"]["chunks"]) == (3, 4)
    assert (summary["store"]["points_read"], summary["store"]["points"]) == (36, 48)
    assert summary["store"]["skipped"] == [{"file": "data/chunk-000001.parquet",
                                            "why": "damaged"}]
    assert (run / "report" / "table6_2.md").read_text().startswith("**PARTIAL REPORT: 3 of 4")
    for name in ("table6_2.csv", "status.csv"):  # each CSV, read on its own
        assert set(pd.read_csv(run / "report" / name)["store"]) == {
            "partial: 3 of 4 chunks, 36 of 48 points"}


def test_a_whole_store_reports_itself_whole_in_summary_json(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    assert tslip("report", f"run={run}", "figures=[]", "n_jobs=0").returncode == 0
    store = json.loads((run / "report" / "summary.json").read_text())["store"]
    assert store == {"complete": True, "chunks": 4, "chunks_read": 4, "points_read": 48,
                     "points": 48, "skipped": []}
    assert "PARTIAL" not in (run / "report" / "table6_2.md").read_text()
    for name in ("table6_2.csv", "status.csv"):
        assert set(pd.read_csv(run / "report" / name)["store"]) == {"complete"}


def test_an_unreadable_chunk_is_named_unreadable_not_missing(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    (run / "data" / "chunk-000002.parquet").unlink()
    (run / "data" / "chunk-000002.parquet").mkdir()  # exists, and reading it fails
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", "--partial")
    assert res.returncode == 0, res.stderr
    assert "data/chunk-000002.parquet` (unreadable: " in (run / "report" / "report.md").read_text()
    full = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", f"out={tmp_path / 'r2'}")
    assert full.returncode == 2 and "chunk-000002.parquet is damaged (unreadable" in full.stderr


def test_a_resume_never_mixes_two_versions_of_the_code(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    # as if written by another revision
    _edit_manifest(run, lambda m: m["chunks"][0].update(git_revision="0" * 40))
    _resume_recomputes(run, reference, "recomputing data/chunk-000000.parquet: written by tslip")


def _edit_manifest(run, change):
    path = run / "manifest.json"
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


@pytest.mark.parametrize("name,change,needle", [
    ("listed twice", lambda m: m["chunks"].append(dict(m["chunks"][1])), "chunk record 4"),
    ("rows overstated", lambda m: m["chunks"][2].update(rows=999), "rows"),
    ("a record dropped", lambda m: m["chunks"].pop(), "planned"),
    ("a record dropped, no plan count", lambda m: (m["chunks"].pop(), m.pop("n_chunks")),
     "of the run's 48 points"),
    # nothing left to count the records against: read as incomplete
    ("a record dropped, no plan count, no point count",
     lambda m: (m["chunks"].pop(), m.pop("n_chunks"), m.pop("points")),
     "not how many its run planned (n_chunks)"),
    ("a record taken out of the middle", lambda m: m["chunks"].pop(1), "chunk record 1"),
    ("outside data/", lambda m: m["chunks"][2].update(file="../other/chunk-000002.parquet"),
     "chunk record 2"),
    ("points as text", lambda m: m.update(points="48"), "points"),
    ("points as a flag", lambda m: m.update(points=True), "points"),
    ("a range removed from one record", lambda m: (m["chunks"][1].pop("start"),
                                                   m["chunks"][1].pop("stop")), "index range"),
    ("no ranges and a record dropped", lambda m: (
        [(e.pop("start"), e.pop("stop")) for e in m["chunks"]], m["chunks"].pop()),
     "planned"),
    ("no ranges, no point count and a record dropped", lambda m: (
        [(e.pop("start"), e.pop("stop")) for e in m["chunks"]], m["chunks"].pop(),
        m.pop("points")), "planned"),
])
def test_a_manifest_that_lies_about_its_chunks_is_refused(reference, tmp_path, name, change,
                                                          needle):
    # the manifest's chunk list as a whole is checked, so no chunk counts twice, none is
    # silently left out, and none is read from outside the run's data/ folder
    run = _copy(reference, tmp_path / "run")
    _edit_manifest(run, change)
    before = sorted(p.name for p in run.rglob("*"))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert sorted(p.name for p in run.rglob("*")) == before


def test_a_complete_store_of_an_earlier_version_without_a_chunk_count_is_read(reference,
                                                                              tmp_path):
    # runs made before n_chunks was recorded: a sweep's point count and ranges vouch for it
    run = _copy(reference, tmp_path / "run")
    _edit_manifest(run, lambda m: m.pop("n_chunks"))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", f"out={tmp_path / 'rep'}")
    assert res.returncode == 0, res.stderr
    assert tslip(*ARGS, f"out={run}").returncode == 0  # and resumed as complete
    assert load(run).equals(load(reference))


def test_a_store_with_nothing_to_count_its_records_against_is_finished_by_a_rerun(reference,
                                                                                 tmp_path):
    # the last record dropped with n_chunks and points: incomplete, and a rerun computes the
    # missing chunk again, equal to the uninterrupted run
    run = _copy(reference, tmp_path / "run")
    _edit_manifest(run, lambda m: (m["chunks"].pop(), m.pop("n_chunks"), m.pop("points")))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", f"out={tmp_path / 'rep'}")
    assert res.returncode == 2 and "is incomplete: 3 chunks recorded" in res.stderr
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 0, res.stderr
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["complete"] and manifest["n_chunks"] == 4 and "unplanned" not in manifest
    assert load(run).equals(load(reference))


def test_a_chunk_whose_rows_do_not_match_its_record_is_skipped_under_partial(reference,
                                                                            tmp_path):
    # a record can match the file's hash yet claim other rows: a run driven by an older
    # manifest format has no range to check, so the row count is read from the footer
    run = _copy(reference, tmp_path / "run")

    def lie(m):  # a record of a study without ranges or a point count (as fixed-points')
        for e in m["chunks"]:
            e.pop("start"), e.pop("stop")
        m.pop("points")
        m["chunks"][2]["rows"] = 11

    _edit_manifest(run, lie)
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and "12 rows, recorded 11" in res.stderr
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", "--partial",
                f"out={tmp_path / 'rep'}")
    assert res.returncode == 0, res.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "chunk-000002.parquet" in md and "12 rows, recorded 11" in md
    assert "36 of 47 points recorded" in md  # the records' rows, as there is no point count
    # and its CSVs, read on their own, say what they cover
    for name in ("table6_2.csv", "status.csv"):
        marks = set(pd.read_csv(tmp_path / "rep" / name)["store"])
        assert marks == {"partial: 3 of 4 chunks, 36 of 47 points"}, (name, marks)


def test_report_warns_about_foreign_files(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    (run / "data" / "chunk-000099.parquet").write_bytes((run / "data" /
                                                        "chunk-000001.parquet").read_bytes())
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", f"out={tmp_path / 'rep'}")
    assert res.returncode == 0, res.stderr
    assert "ignoring" in res.stderr and "chunk-000099.parquet" in res.stderr
    counts = pd.read_csv(tmp_path / "rep" / "status.csv")
    assert counts.iloc[:, 1].sum() == 48


def test_a_resume_refuses_a_folder_where_a_chunk_or_data_goes(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    chunk = run / "data" / "chunk-000002.parquet"
    chunk.unlink()
    chunk.mkdir()
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 2 and "is not a file" in res.stderr and chunk.is_dir()
    other = _copy(reference, tmp_path / "other")
    import shutil

    shutil.rmtree(other / "data")
    (other / "data").write_text("not a folder")
    res = tslip(*ARGS, f"out={other}")
    assert res.returncode == 2 and "is not a folder" in res.stderr


def test_a_chunk_copied_over_another_with_a_forged_record_is_caught(reference, tmp_path):
    # the hash can be forged along with the bytes; a chunk still has to hold the rows of its
    # own index range, so report refuses it and a resume recomputes it
    run = _copy(reference, tmp_path / "run")
    src, dst = run / "data" / "chunk-000002.parquet", run / "data" / "chunk-000003.parquet"
    dst.write_bytes(src.read_bytes())
    from tslip.store import sha256

    _edit_manifest(run, lambda m: m["chunks"][3].update(sha256=sha256(dst.read_bytes()),
                                                        bytes=dst.stat().st_size))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and "idx column" in res.stderr, res.stderr
    _resume_recomputes(run, reference, "recomputing data/chunk-000003.parquet")


def test_the_manifest_is_rewritten_at_most_a_twentieth_of_the_time(tmp_path, monkeypatch):
    """runs._Records: with a rewrite that takes 5 ms and a record every 1 ms, the manifest is
    rewritten about once per RECORD_SHARE x 5 ms, not once per record; a record that comes
    while a rewrite is not due is written by the timer when it is, without waiting for the
    next record; close leaves every record on disk; a failed timed write is raised."""
    import time

    import pytest

    from tslip import runs, store

    writes = []
    real = store.write_json

    def slow(obj, path):
        time.sleep(0.005)
        writes.append(sum("sha256" in e for e in obj["chunks"]))
        real(obj, path)

    def on_disk():
        return sum("sha256" in e for e in json.loads(
            (tmp_path / "manifest.json").read_text())["chunks"])

    monkeypatch.setattr(store, "write_json", slow)
    manifest = {"chunks": [{"file": f"c{k}"} for k in range(301)]}
    book = runs._Records(tmp_path / "manifest.json", manifest)
    start = time.perf_counter()
    for k in range(300):
        book.add(manifest["chunks"][k], {"sha256": "x"})
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    assert writes[0] == 1  # the first record at once
    # each rewrite waits 20 x its own time: the rewrites take at most ~1/21 of the time,
    # however long the loop took on a loaded machine (one rewrite per record would be 300
    # rewrites of 5 ms against a bound of about 20)
    assert 2 <= len(writes) <= elapsed / (runs.RECORD_SHARE * 0.005) + 2
    time.sleep(2 * runs.RECORD_SHARE * 0.005 + 0.05)  # no further record: the timer writes
    assert on_disk() == 300 and writes[-1] == 300
    book.add(manifest["chunks"][300], {"sha256": "x"})
    book.close()
    assert json.loads((tmp_path / "manifest.json").read_text()) == manifest
    n = len(writes)
    book.close()  # nothing pending: no rewrite
    assert len(writes) == n

    def full(obj, path):
        raise OSError(28, "No space left on device", str(path))

    book = runs._Records(tmp_path / "manifest.json", manifest)
    monkeypatch.setattr(store, "write_json", full)
    with pytest.raises(OSError):  # a write that is due fails at once
        book.add({}, {})
    monkeypatch.setattr(store, "write_json", slow)
    book = runs._Records(tmp_path / "manifest.json", manifest)
    book.add({}, {})
    monkeypatch.setattr(store, "write_json", full)
    book.add({}, {})  # not due: the timer's write fails in its thread
    time.sleep(2 * runs.RECORD_SHARE * 0.005 + 0.05)
    with pytest.raises(OSError, match="No space"):
        book.close()
    # another error on its way out (quiet): the records are written and the failure is not
    # raised over it; a timer that fires after close writes nothing
    book = runs._Records(tmp_path / "manifest.json", manifest)
    monkeypatch.setattr(store, "write_json", slow)
    book.add({}, {})
    monkeypatch.setattr(store, "write_json", full)
    book.add({}, {})
    time.sleep(2 * runs.RECORD_SHARE * 0.005 + 0.05)
    monkeypatch.setattr(store, "write_json", slow)
    n = len(writes)
    book.close(quiet=True)
    assert len(writes) == n + 1
    book.pending = 1
    book._timed()
    assert len(writes) == n + 1


def test_a_chunk_of_another_run_with_a_forged_record_is_caught(reference, tmp_path):
    # the same grid under another validity reading: the chunk holds the right index range,
    # so only the config hash its own footer records tells it apart
    other = tmp_path / "other"
    assert tslip(*ARGS, "validity=physical", f"out={other}").returncode == 0
    run = _copy(reference, tmp_path / "run")
    src, dst = other / "data" / "chunk-000002.parquet", run / "data" / "chunk-000002.parquet"
    assert src.read_bytes() != dst.read_bytes()
    dst.write_bytes(src.read_bytes())
    from tslip.store import sha256

    _edit_manifest(run, lambda m: m["chunks"][2].update(sha256=sha256(dst.read_bytes()),
                                                        bytes=dst.stat().st_size))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and "made by a run of config" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    _resume_recomputes(run, reference, "recomputing data/chunk-000002.parquet")


def test_a_chunk_that_matches_its_hash_but_does_not_decode_is_damaged(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    chunk = run / "data" / "chunk-000001.parquet"
    data = bytearray(chunk.read_bytes())
    for i in range(200, len(data) - 3000):  # the column pages, not the footer
        data[i] ^= 0x5A
    chunk.write_bytes(bytes(data))
    from tslip.store import sha256

    _edit_manifest(run, lambda m: m["chunks"][1].update(sha256=sha256(bytes(data)),
                                                        bytes=len(data)))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert "chunk-000001.parquet is damaged" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (run / "report").exists()
    part = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", "partial=true",
                 f"out={tmp_path / 'rep'}")
    assert part.returncode == 0, part.stderr
    assert "chunk-000001" in (tmp_path / "rep" / "report.md").read_text()


@pytest.mark.parametrize("change,needle", [
    (lambda m: m.update(complete="no"), "complete"),
    (lambda m: m["chunks"][0].update(bytes=str(m["chunks"][0]["bytes"])), "bytes"),
    (lambda m: m["chunks"][0].update(sha256=123), "sha256"),
])
def test_manifest_fields_of_the_wrong_type_are_refused(reference, tmp_path, change, needle):
    run = _copy(reference, tmp_path / "run")
    _edit_manifest(run, change)
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (run / "report").exists()


def test_a_damaged_sibling_run_is_named_as_damaged_not_missing(reference, tmp_path):
    # a sibling run whose manifest does not read is not "no basin run: produce it with ...",
    # and a folder the user names explicitly must be that kind of run
    root = tmp_path / "root"
    run = _copy(reference, root / "sweep")
    (root / "basin").mkdir()
    (root / "basin" / "manifest.json").write_text("{")
    res = tslip("report", f"run={run}", "figures=[3.9]", "n_jobs=0")
    assert res.returncode == 0, res.stderr
    text = (run / "report" / "report.md").read_text()
    assert f"the basin run at {root / 'basin'} is damaged" in text
    wrong = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", f"runs.basin={run}",
                  f"out={tmp_path / 'rep'}")
    assert wrong.returncode == 2 and "is a sweep run, not a basin run" in wrong.stderr
    assert not (tmp_path / "rep").exists()


def test_an_out_that_is_a_link_to_nothing_is_refused(tmp_path):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    res = tslip(*ARGS, f"out={link}")
    assert res.returncode == 2 and "link to" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("plan,refused", [(3, False), (2, True), (4, True), ("x", True)])
def test_a_chunk_plan_must_list_every_recorded_chunk(plan, refused):
    # the control study records its plan (part, controller, ...) chunk by chunk
    entries = [{"file": f"data/chunk-{k:06d}.parquet"} for k in range(3)]
    manifest = {"chunks": entries, "n_chunks": 3, "complete": True,
                "chunk_plan": [["basin", "lqr", "nominal", k, k + 1] for k in range(plan)]
                if isinstance(plan, int) else plan}
    why = RunFolder.malformed(manifest)
    assert (why is not None and "chunk plan" in why) if refused else why is None


@pytest.mark.parametrize("inside", ["data/rep", "data/a/b", "extras", "extras/rep"])
def test_a_report_is_not_written_into_a_runs_chunks_or_extras(reference, tmp_path, inside):
    # there it would be taken for the run's own files (every later read warned of a foreign
    # file, or a report sat among a study's extras); <run>/report stays the default
    run = _copy(reference, tmp_path / "run")
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    res = tslip("report", f"run={run}", f"out={run / inside}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert f"folder of the run at {run}" in res.stderr and "Traceback" not in res.stderr
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before


def test_a_run_is_not_made_inside_another_run(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    assert tslip("report", f"run={run}", "figures=[]", "n_jobs=0").returncode == 0
    for inner in (run / "report" / "s", run / "s"):
        res = tslip(*ARGS, f"out={inner}")
        assert res.returncode == 2 and f"is inside the run at {run}" in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and not inner.exists()
    # and the run itself still resumes (its own folder is not "inside" it)
    res = tslip(*ARGS, f"out={run}")
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("edit, part", [
    (lambda c: c["grid"]["z"].update(values=[1.0, 2.0]), "grid"),
    (lambda c: c["model"].update(m=40.0), "model"),
    (lambda c: c["validity"].update(max_compression=0.5), "validity"),
    (lambda c: c["integrator"].update(rtol=1e-6), "integrator")])
def test_a_manifest_whose_config_was_edited_is_refused(reference, tmp_path, edit, part):
    # the report reads the grid and the model from the manifest: an edited one (its chunks,
    # their hashes and its config_hash untouched) gave wrong bins without a word
    run = _copy(reference, tmp_path / "run")
    path = run / "manifest.json"
    manifest = json.loads(path.read_text())
    edit(manifest["config"])
    path.write_text(json.dumps(manifest))
    for extra in ([], ["--partial"]):
        res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", *extra)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert f"its config ({part}) is not the one its chunks were made with" in res.stderr
        assert not (run / "report").exists()


def test_a_manifest_edited_where_no_number_depends_on_it_is_read(reference, tmp_path):
    # what a resume may change (n_jobs, out, model.kv: k_v is the grid's axis) is not science
    run = _copy(reference, tmp_path / "run")
    path = run / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["config"].update(n_jobs=7, out="/elsewhere")
    manifest["config"]["model"]["kv"] = 12345.0
    path.write_text(json.dumps(manifest))
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 0, res.stderr


def test_only_a_tslip_run_makes_a_folder_a_run(reference, tmp_path):
    # a manifest.json of some other tool above out= is not a run: nothing is refused
    (tmp_path / "manifest.json").write_text('{"name": "my web app"}')
    res = tslip(*ARGS, f"out={tmp_path / 'results' / 'sweep'}")
    assert res.returncode == 0, res.stderr


def test_a_simulation_or_a_link_does_not_get_into_a_run(reference, tmp_path):
    run = _copy(reference, tmp_path / "run")
    res = tslip("simulate", "strides=2", f"out={run / 'report'}")
    assert res.returncode == 2 and f"is inside the run at {run}" in res.stderr, res.stderr
    assert not (run / "report").exists()
    link = tmp_path / "link"
    link.symlink_to(run / "data")  # the run's chunks under another name
    res = tslip("report", f"run={run}", f"out={link / 'rep'}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and "inside the data/ folder of the run" in res.stderr
    res = tslip(*ARGS, f"out={link / 'sw'}")
    assert res.returncode == 2 and f"is inside the run at {run}" in res.stderr
    assert sorted(p.name for p in (run / "data").iterdir()) == [
        f"chunk-{k:06d}.parquet" for k in range(4)]


def test_a_chunk_of_another_run_is_damage_not_an_edited_manifest(reference, tmp_path):
    # its footer's config is another run's: the chunk fails its hash first, and is named
    run = _copy(reference, tmp_path / "run")
    other = tmp_path / "other"
    assert tslip(*ARGS, "grid.z.values=[1.3,2.0]", f"out={other}").returncode == 0
    chunk = run / "data" / "chunk-000000.parquet"
    chunk.write_bytes((other / "data" / "chunk-000000.parquet").read_bytes())
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 2 and f"{chunk} is damaged" in res.stderr, res.stderr
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0", "--partial")
    assert res.returncode == 0, res.stderr
    assert "PARTIAL REPORT: 3 of 4 chunks" in (run / "report" / "report.md").read_text()


def test_an_unset_setting_and_a_null_one_are_the_same_config(tmp_path):
    # the resume accepts it (the hashes agree), and so does the report
    run = tmp_path / "run"
    assert tslip(*ARGS, "validity.max_compression=null", f"out={run}").returncode == 0
    assert tslip(*ARGS, "~validity.max_compression", f"out={run}").returncode == 0
    res = tslip("report", f"run={run}", "figures=[]", "n_jobs=0")
    assert res.returncode == 0, res.stderr
