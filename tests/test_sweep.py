"""`tslip sweep` end to end: store, determinism, resume after kill -9, Dask, bad configs."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from tslip import apex_map
from tslip.sweep import load

BIG = ["grid=ci", "grid.kv.step=2", "chunk_size=210", "--no-progress"]  # 13,650 points, 65 files


def tslip(*args, **kw):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900, **kw)


def test_smoke_sweep_end_to_end(tmp_path, embedded):
    out = tmp_path / "smoke"
    res = tslip("sweep", "grid=smoke", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "48 points" in res.stdout
    frame = pd.read_parquet(out / "data")  # a plain pandas read of the store
    assert len(frame) == 48 and frame["idx"].nunique() == 48
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["points"] == 48
    n_valid = int((frame.status == "valid").sum())
    assert manifest["summary"]["status_counts"]["valid"] == n_valid
    # the summary adds up the chunks' tallies, which are the counts of their own rows
    assert manifest["summary"]["status_counts"] == {
        s: int((frame.status == s).sum()) for s in manifest["summary"]["status_counts"]}
    for e in manifest["chunks"]:
        rows = pq.read_table(out / e["file"], columns=["status"]).column("status").to_pylist()
        assert e["tally"] == {s: rows.count(s) for s in set(rows)}
    first = next((out / "data").glob("chunk-*.parquet"))
    schema = pq.read_schema(first)
    meta = json.loads(schema.metadata[b"tslip"])
    assert meta["config"]["grid"]["kv"] == {"values": [20.0]} and meta["git_revision"]
    # the chunk's types: statuses as text, the pull flag as bool, idx as int64, else float64
    text = {"status", "num_status", "num_outcome", "approx_status"}
    types = {f.name: str(f.type) for f in schema}
    assert {k for k, t in types.items() if t == "large_string"} == text
    assert types["num_pull_at_touchdown"] == "bool" and types["idx"] == "int64"
    assert {t for k, t in types.items() if k not in text | {"num_pull_at_touchdown", "idx"}} \
        == {"double"}
    assert list(frame.columns) == list(types)
    # a row agrees with a direct numerical stride at its alpha
    row = frame.sort_values("idx").iloc[13]
    _, f = apex_map(embedded, [row.z_a, row.xd_a, row.theta_a, row.thetadot_a], row.alpha)
    assert row.num_apex_z == pytest.approx(f["apex_z"], rel=1e-14)
    # the symmetric neutral angle makes the stance symmetric
    sym = frame[(frame.alpha_rel == 0.0) & frame.num_lo_thv.notna()]
    assert np.max(np.abs(sym.num_lo_thv + sym.num_td_thv)) < 1e-9
    # t_s is the same for the three corrections; PEs are finite on valid rows
    valid = frame[frame.status == "valid"]
    assert len(valid) > 10
    assert (valid.pe_t_s_none == valid.pe_t_s_saranli).all()
    assert (valid.pe_t_s_none == valid.pe_t_s_arslan).all()
    assert np.isfinite(valid.filter(like="pe_").to_numpy()).all()


def test_the_store_leaves_out_the_approximate_states_and_load_derives_them(tmp_path,
                                                                          embedded):
    """The store keeps no DERIVED column; ``load`` recomputes them, and they are the states the
    stored PEs were computed from (the PEs again from them and the numerical states are the
    stored ones, bit for bit), each row as the one-point approximation gives it."""
    from tslip.approximation import approximate
    from tslip.prediction import QUANTITIES, prediction_errors
    from tslip.sweep import APPROX_STATES, DERIVED, NUM_STATES

    out = tmp_path / "smoke"
    assert tslip("sweep", "grid=smoke", f"out={out}", "--no-progress").returncode == 0
    stored = set(pq.read_table(out / "data").column_names)
    assert stored.isdisjoint(DERIVED) and "pe_z_a_arslan" in stored
    frame = load(out)
    assert set(frame.columns) == stored | set(DERIVED) and len(frame) == 48
    ran = frame[frame.num_outcome == "ok"]
    assert len(ran) > 20
    num = {k: ran[f"num_{k}"].to_numpy() for k in NUM_STATES}
    for method in ("none", "saranli", "arslan"):
        appd = {k: ran[f"{method}_{k}"].to_numpy() for k in APPROX_STATES}
        appd["t_stance"] = ran["approx_t_stance"].to_numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            pe = prediction_errors(num, appd, embedded.m, embedded.g, embedded.J)
        for q in QUANTITIES:
            np.testing.assert_array_equal(pe[q], ran[f"pe_{q}_{method}"].to_numpy())
        # on the valid rows the approximations predict the apex height within a few per cent
        # (Table 6.2: mean PEs of z_a about 1-2 %, the largest near 10 %)
        valid = (ran.status == "valid").to_numpy()
        assert valid.sum() > 10
        assert np.max(np.abs(appd["apex_z"] / num["apex_z"] - 1.0)[valid]) < 0.1
    for _, row in ran.iloc[::7].iterrows():
        _, one = approximate([row.z_a, row.xd_a, row.theta_a, row.thetadot_a], row.alpha,
                             row.kv, embedded.physical())
        assert row.arslan_lo_thv == one["arslan"]["lo_thv"]
        assert row.none_apex_xd == one["none"]["apex_xd"]
        assert row.approx_t_stance == one["shared"]["t_stance"]
    # some columns only: the inputs they need are read, and only the columns asked are returned
    some = load(out, ["saranli_apex_z", "status"])
    assert list(some.columns) == ["idx", "saranli_apex_z", "status"]
    np.testing.assert_array_equal(some.saranli_apex_z, frame.saranli_apex_z)
    # every column, in order, as compute_chunk gives the same points
    from tslip import config
    from tslip.sweep import compute_chunk, settings_from

    science = settings_from(config.compose("sweep", ["grid=smoke", f"out={tmp_path / 'x'}"])
                            ).science
    pd.testing.assert_frame_equal(frame, compute_chunk(science, 0, 48))


def _rewrite_chunks(run, keys, edit):
    """Chunks ``keys`` of a run rewritten as ``edit(table)`` returns them, their records
    updated (rows, bytes, sha256), so the store verifies."""
    from tslip import store

    manifest = json.loads((run / "manifest.json").read_text())
    for k in keys:
        entry = manifest["chunks"][k]
        path = run / entry["file"]
        meta = json.loads(pq.read_schema(path).metadata[b"tslip"])
        entry.update(store.write_table(edit(pq.read_table(path)), path, meta))
    (run / "manifest.json").write_text(json.dumps(manifest))
    return manifest


def test_load_recomputes_every_chunks_states_and_warns_where_another_build_made_them(
        tmp_path, capsys):
    """A chunk written before the DERIVED columns were left out keeps them stored (a plain
    Parquet read shows them) but load recomputes them, so a store of both layouts reads as
    one; only verified chunks count, so damage of any kind cannot change the columns; a chunk
    computed on another build than this one (its DERIVED_BY metadata), or with no usable
    record of it, makes load warn in one line; a manifest without the model or the
    approximation config cannot derive them."""
    import shutil

    import pyarrow as pa

    from tslip import config
    from tslip.model import ConfigError
    from tslip.sweep import DERIVED, DERIVED_BY, chunk_table, derivation_build, settings_from

    out = tmp_path / "s"
    args = ["sweep", "grid=smoke", "chunk_size=16", f"out={out}", "--no-progress"]
    assert tslip(*args).returncode == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["chunks"]) == 3
    for e in manifest["chunks"]:  # each chunk records the build that computed it
        assert json.loads(pq.read_schema(out / e["file"]).metadata[DERIVED_BY]) == \
            derivation_build()
    fresh = load(out)
    capsys.readouterr()
    science = settings_from(config.compose("sweep", args[1:-1])).science

    def copy(name, keys, edit):
        run = tmp_path / name
        shutil.copytree(out, run)
        _rewrite_chunks(run, keys, edit)
        return run

    def old_layout(table):  # the old chunk: its derived states stored, marked to be seen
        idx = table.column("idx").to_numpy()
        full = chunk_table(science, int(idx.min()), int(idx.max()) + 1, derived=True)
        at = full.schema.get_field_index("arslan_lo_z")
        return full.set_column(at, full.schema.field(at),
                               pa.array(np.full(full.num_rows, 123.0)))

    old = copy("old", [0, 1, 2], old_layout)
    assert (pd.read_parquet(old / "data").arslan_lo_z == 123.0).all()
    pd.testing.assert_frame_equal(load(old), fresh)
    pd.testing.assert_frame_equal(load(old, ["arslan_lo_z"]), fresh[["idx", "arslan_lo_z"]])
    for first in ([0], [1]):  # the first chunk old, or another one
        pd.testing.assert_frame_equal(load(copy(f"mixed{first[0]}", first, old_layout)), fresh)
    assert capsys.readouterr().err == ""
    # the first chunk damaged, its size kept (one byte flipped) or not (its idx column only):
    # a partial read skips it and the others keep every column; a full read names it
    for how in ("flip", "idx"):
        damaged = tmp_path / f"damaged-{how}"
        shutil.copytree(out, damaged)
        path = damaged / manifest["chunks"][0]["file"]
        if how == "flip":
            data = bytearray(path.read_bytes())
            data[len(data) // 2] ^= 0x04
            path.write_bytes(bytes(data))
        else:
            pq.write_table(pq.read_table(path, columns=["idx"]), path)
        part = load(damaged, partial=True)
        assert list(part.columns) == list(fresh.columns)
        assert len(part) == 48 - manifest["chunks"][0]["rows"]
        with pytest.raises(ConfigError, match="chunk-000000.parquet is damaged"):
            load(damaged)
    capsys.readouterr()

    def meta(value):
        def edit(table):
            md = dict(table.schema.metadata)
            md.pop(DERIVED_BY)
            if value is not None:
                md[DERIVED_BY] = value if isinstance(value, bytes) else json.dumps(value).encode()
            return table.replace_schema_metadata(md)
        return edit

    # another build: a warning, one line, and the same numbers (this build computes them)
    other = copy("other", [2], meta({**derivation_build(), "cpu": "another\ncpu" * 1000}))
    pd.testing.assert_frame_equal(load(other, list(DERIVED)), fresh[["idx", *DERIVED]])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1 of 3 chunks" in err and len(err) < 400
    assert list(load(other, ["status"]).columns) == ["idx", "status"]
    assert capsys.readouterr().err == ""  # none derived: no warning
    for k, record in enumerate((None, b"[" * 200_000, b"not json")):  # no usable record
        load(copy(f"unknown{k}", [1], meta(record)), ["none_lo_z"])
        assert "1 of 3 chunks" in capsys.readouterr().err
    for key in ("model", "approximation"):
        bare = json.loads((out / "manifest.json").read_text())
        del bare["config"][key]
        (out / "manifest.json").write_text(json.dumps(bare))
        with pytest.raises(ConfigError, match="no model or approximation"):
            load(out, ["none_lo_z"])
        (out / "manifest.json").write_text(json.dumps(manifest))


def test_results_do_not_depend_on_worker_count(tmp_path):
    args = ["sweep", "grid=ci", "chunk_size=300", "--no-progress"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert tslip(*args, f"out={a}", "n_jobs=1").returncode == 0
    assert tslip(*args, f"out={b}", "n_jobs=2").returncode == 0
    frame = load(a)
    pd.testing.assert_frame_equal(frame, load(b))
    # a point without a neutral angle has no alpha, so no stride: NaN states, not_run
    none = frame[frame.status == "no_neutral_angle"]
    assert len(none) > 100 and none.alpha.isna().all() and none.alpha_n.isna().all()
    assert (none.num_status == "not_run").all() and (none.num_outcome == "not_run").all()
    assert none.filter(like="num_").select_dtypes("number").isna().all().all()
    assert not none.num_pull_at_touchdown.any()
    assert "not_run" not in set(frame[frame.alpha.notna()].num_status)


def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    assert tslip("sweep", *BIG, f"out={ref}").returncode == 0
    proc = subprocess.Popen([sys.executable, "-m", "tslip", "sweep", *BIG, f"out={run}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    def recorded():
        try:
            return sum("sha256" in e for e in json.loads(
                (run / "manifest.json").read_text())["chunks"])
        except (OSError, ValueError, KeyError):
            return 0

    deadline = time.time() + 300
    while time.time() < deadline and recorded() < 4:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    manifest = json.loads((run / "manifest.json").read_text())
    assert not manifest["complete"]
    # a chunk the kill caught after its file but before its record is recomputed
    n_before = sum("sha256" in e for e in manifest["chunks"])
    assert 4 <= n_before < 65, "the kill must land mid-run"
    res = tslip("sweep", *BIG, f"out={run}")
    assert res.returncode == 0, res.stderr
    assert f"{13650 - 210 * n_before:,} computed" in res.stdout
    pd.testing.assert_frame_equal(load(run), load(ref))
    assert not list((run / "data").glob(".*.tmp"))
    # the summary (the kept chunks' tallies and the new ones') is the uninterrupted run's
    summary = {r: json.loads((r / "manifest.json").read_text())["summary"] for r in (run, ref)}
    assert summary[run]["status_counts"] == summary[ref]["status_counts"]
    assert sum(summary[run]["status_counts"].values()) == 13650


def test_a_changed_config_never_mixes_into_an_old_run(tmp_path):
    out = tmp_path / "s"
    assert tslip("sweep", "grid=smoke", f"out={out}", "--no-progress").returncode == 0
    files = sorted(p.name for p in out.iterdir())
    res = tslip("sweep", "grid=smoke", "model.m=70", f"out={out}", "--no-progress")
    assert res.returncode == 2 and "another config" in res.stderr
    assert sorted(p.name for p in out.iterdir()) == files


@pytest.mark.parametrize("override,needle", [
    ("grid.kv.step=0", "step"), ("grid.z.stop=0.5", "inverted"), ("+grid.foo=1", "foo"),
    ("grid.kv.start=-8", "kv"), ("n_jobs=0", "n_jobs"), ("model=cpp", "embedded"),
    ("neutral.definition=mean", "neutral"), ("backend=spark", "backend"),
])
def test_bad_configs_exit_2_before_any_work(tmp_path, override, needle):
    out = tmp_path / "never"
    res = tslip("sweep", "grid=ci", override, f"out={out}")
    assert res.returncode == 2 and needle in res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_dask_local_cluster_gives_the_same_store(tmp_path):
    pytest.importorskip("distributed")
    a, b = tmp_path / "loky", tmp_path / "dask"
    assert tslip("sweep", "grid=smoke", "chunk_size=12", f"out={a}", "--no-progress"
                 ).returncode == 0
    res = tslip("sweep", "grid=smoke", "chunk_size=12", "backend=dask", "scheduler=local",
                "n_jobs=2", f"out={b}", "--no-progress")
    assert res.returncode == 0, res.stderr
    pd.testing.assert_frame_equal(load(a), load(b))


def test_a_dask_scheduler_at_an_address_gives_the_same_store(tmp_path):
    """scheduler=tcp://HOST:PORT: the address is reached before any write (the settings'
    check), then the chunks run on that cluster's workers."""
    distributed = pytest.importorskip("distributed")
    a, b = tmp_path / "loky", tmp_path / "dask"
    assert tslip("sweep", "grid=smoke", "chunk_size=12", f"out={a}", "--no-progress"
                 ).returncode == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster:
        res = tslip("sweep", "grid=smoke", "chunk_size=12", "backend=dask",
                    f"scheduler={cluster.scheduler_address}", f"out={b}", "--no-progress")
    assert res.returncode == 0, res.stderr
    pd.testing.assert_frame_equal(load(a), load(b))


@pytest.mark.parametrize("server", ["silent", "http", "worker"])
def test_a_port_that_is_not_a_dask_scheduler_is_refused_before_any_write(tmp_path, server):
    """A listener that takes TCP connections but is no scheduler (a dashboard, a worker, a
    port that says nothing): one line and exit 2 within the check's timeout, nothing
    written, where a plain TCP connection used to pass and the run failed after writing."""
    import socket
    import threading

    distributed = pytest.importorskip("distributed")
    out = tmp_path / "s"

    def run(address):
        return tslip("sweep", "grid=smoke", "chunk_size=12", "backend=dask",
                     f"scheduler={address}", f"out={out}", "--no-progress")

    if server == "worker":
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                      protocol="tcp", dashboard_address=None) as cluster:
            res = run(next(iter(cluster.workers.values())).address)
    else:
        listener = socket.create_server(("127.0.0.1", 0))

        def serve():
            while True:
                try:
                    conn, _ = listener.accept()
                except OSError:
                    return
                if server == "http":
                    conn.recv(100)
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
                    conn.close()

        threading.Thread(target=serve, daemon=True).start()
        try:
            res = run(f"tcp://127.0.0.1:{listener.getsockname()[1]}")
        finally:
            listener.close()
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert ("no Dask scheduler answered" if server == "silent" else "not as a Dask scheduler") \
        in lines[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_a_chunk_without_a_tally_is_counted_from_the_store(tmp_path):
    from tslip.runs import RunFolder, tally_total
    from tslip.sweep import summarize

    out = tmp_path / "s"
    assert tslip("sweep", "grid=smoke", "chunk_size=12", f"out={out}", "--no-progress"
                 ).returncode == 0
    manifest = json.loads((out / "manifest.json").read_text())
    want = {s: n for s, n in manifest["summary"]["status_counts"].items() if n}
    assert tally_total(manifest) == want and sum(want.values()) == 48
    for bad in (None, {"valid": -1}, {"valid": True}, {"valid": 1.5}, "12"):
        broken = json.loads(json.dumps(manifest))
        if bad is None:
            del broken["chunks"][1]["tally"]
        else:
            broken["chunks"][1]["tally"] = bad
        assert tally_total(broken) is None
        (out / "manifest.json").write_text(json.dumps(broken))
        # the summary then comes from the status column itself: the same counts
        assert summarize(RunFolder(out, "sweep")) == {
            k: manifest["summary"][k] for k in ("points", "valid", "status_counts")}


@pytest.mark.parametrize("tampered", [{"valid": 999}, {"valid": 6, "excluded_compression": 6},
                                      {"valid": 12, "bogus": 5}])
def test_a_tampered_tally_is_not_trusted_on_resume(tmp_path, tampered):
    """The tally a resume keeps is the one inside the chunk's own (hashed) bytes: a manifest
    whose tally was edited, even to one that adds up to the chunk's rows, gives the true
    summary."""
    out = tmp_path / "s"
    args = ["sweep", "grid=smoke", "chunk_size=12", f"out={out}", "--no-progress"]
    assert tslip(*args).returncode == 0
    manifest = json.loads((out / "manifest.json").read_text())
    want, true_tally = manifest["summary"], manifest["chunks"][0]["tally"]
    assert true_tally != tampered
    manifest["chunks"][0]["tally"] = tampered
    manifest["complete"] = False
    (out / "manifest.json").write_text(json.dumps(manifest))
    res = tslip(*args)
    assert res.returncode == 0, res.stderr
    assert "48 points" in res.stdout and f"{want['valid']:,} valid" in res.stdout
    got = json.loads((out / "manifest.json").read_text())
    assert got["chunks"][0]["tally"] == true_tally
    assert got["summary"]["status_counts"] == want["status_counts"]
    assert got["summary"]["computed_chunks"] == 0


def test_a_complete_sweep_needs_no_scheduler(tmp_path):
    """A run with nothing left to compute is not refused for a Dask scheduler that is gone
    (``tslip reproduce`` skips such a stage); one with work left is, before any write."""
    out = tmp_path / "s"
    assert tslip("sweep", "grid=smoke", "chunk_size=12", f"out={out}", "--no-progress"
                 ).returncode == 0
    gone = ("backend=dask", "scheduler=tcp://127.0.0.1:1")
    res = tslip("sweep", "grid=smoke", "chunk_size=12", *gone, f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "0 computed" in res.stdout
    pytest.importorskip("distributed")
    other = tmp_path / "t"
    res = tslip("sweep", "grid=smoke", "chunk_size=12", *gone, f"out={other}", "--no-progress")
    assert res.returncode == 2 and "nothing answers" in res.stderr and not other.exists()
