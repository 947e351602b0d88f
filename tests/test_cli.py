"""`tslip stride` as a user runs it: JSON, batch tables, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from tslip import apex_map

EXAMPLE = ["stride", "--model", "embedded", "--z", "1.2301", "--xd", "4.1611", "--theta-deg",
           "0", "--thetadot-deg", "0", "--alpha-deg", "113", "--kv", "20000", "--json"]


def tslip(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_stride_json_matches_the_api(embedded):
    res = tslip(*EXAMPLE)
    assert res.returncode == 0, res.stderr
    num = json.loads(res.stdout)["numerical"]
    _, f = apex_map(embedded, [1.2301, 4.1611, 0.0, 0.0], np.deg2rad(113.0))
    assert num["status"] == "ok"
    assert num["t_stance"] == pytest.approx(f["t_stance"], rel=1e-15)
    assert set(num["liftoff"]) == {"x", "z", "xd", "zd", "theta", "thetadot"}
    assert set(num["apex"]) == {"x", "z", "xd", "theta", "thetadot"}
    assert num["apex"]["z"] == pytest.approx(1.2301, abs=1e-3)
    assert num["touchdown"]["x"] > 0 and num["apex"]["x"] > num["liftoff"]["x"]
    out = json.loads(res.stdout)
    for method in ("none", "saranli", "arslan"):
        approx = out[method]
        assert approx["status"] == "ok"
        assert set(approx["liftoff"]) == set(num["liftoff"])
        assert approx["apex"]["z"] == pytest.approx(num["apex"]["z"], rel=0.03)
        assert approx["t_stance"] == out["none"]["t_stance"]  # shared liftoff time
    cpp = json.loads(tslip("stride", "--model", "cpp", "--z", "1.2", "--xd", "3.7",
                           "--alpha-deg", "109.8", "--json").stdout)
    assert set(cpp) == {"model", "numerical"}


def test_stride_batch_csv(tmp_path, embedded, cpp):
    pts = pd.DataFrame({
        "model": ["embedded", "cpp", "embedded"],
        "z": [1.2301, 1.2, 1.3], "xd": [4.1611, 3.7097, 3.0],
        "theta_deg": [0, 0, 2], "thetadot_deg": [0, 0, 5], "alpha_deg": [113, 109.8, 112],
        "kv": [20000, None, None], "damping": [None, 0, None], "kp": [None] * 3,
        "kd": [None] * 3,
    })
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    pts.to_csv(src, index=False)
    res = tslip("stride", "--points", str(src), "--out", str(dst))
    assert res.returncode == 0, res.stderr
    out = pd.read_csv(dst)
    assert len(out) == 3 and list(out["numerical_status"]) == ["ok"] * 3
    assert list(out["saranli_status"]) == ["ok", "-", "ok"]
    assert np.isnan(out.loc[1, "arslan_apex_z"])
    assert out.loc[0, "none_apex_z"] == pytest.approx(out.loc[0, "numerical_apex_z"], rel=0.03)
    _, f = apex_map(cpp, [1.2, 3.7097, 0, 0], np.deg2rad(109.8))
    assert out.loc[1, "numerical_apex_xd"] == pytest.approx(f["apex_xd"], rel=1e-12)
    _, f = apex_map(embedded, [1.3, 3.0, np.deg2rad(2), np.deg2rad(5)], np.deg2rad(112))
    assert out.loc[2, "numerical_liftoff_zd"] == pytest.approx(f["lo_zd"], rel=1e-12)
    pq = tmp_path / "out.parquet"
    assert tslip("stride", "--points", str(src), "--out", str(pq)).returncode == 0
    import pyarrow.parquet as papq

    meta = json.loads(papq.read_schema(pq).metadata[b"tslip"])
    assert meta["config"]["model"]["name"] == "embedded" and "git_revision" in meta


@pytest.mark.parametrize("args,needle", [
    (["--z", "0.5", "--xd", "3", "--alpha-deg", "110"], "touchdown height"),
    (["--z", "1.2", "--xd", "3", "--alpha-deg", "110", "--kv", "-1"], "kv"),
    (["--z", "1.2", "--xd", "3", "--alpha-deg", "110", "model.nope=1"], "nope"),
    (["--z", "1.2", "--xd", "3", "--alpha-deg", "200"], "alpha"),
    (["--z", "1.2", "--xd", "3"], "alpha-deg"),
    (["--model", "cpp", "--z", "1.2", "--xd", "3", "--alpha-deg", "110", "--kv", "9000"],
     "--kv"),
])
def test_bad_single_input_is_one_line_exit_2(args, needle):
    res = tslip("stride", *args)
    assert res.returncode == 2
    assert needle in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_bad_batch_input_writes_nothing(tmp_path):
    src, dst = tmp_path / "in.csv", tmp_path / "out.csv"
    pd.DataFrame({"model": ["embedded"], "z": ["high"], "xd": [3], "theta_deg": [0],
                  "thetadot_deg": [0], "alpha_deg": [110], "kv": [None], "damping": [None],
                  "kp": [None], "kd": [None]}).to_csv(src, index=False)
    res = tslip("stride", "--points", str(src), "--out", str(dst))
    assert res.returncode == 2 and "not a number" in res.stderr and not dst.exists()
    pd.DataFrame({"model": ["embedded"], "z": [1.2]}).to_csv(src, index=False)
    res = tslip("stride", "--points", str(src), "--out", str(dst))
    assert res.returncode == 2 and "lacks column" in res.stderr and not dst.exists()
    assert list(tmp_path.iterdir()) == [src]


def test_stride_batch_threads_write_the_same_file(tmp_path):
    # n_jobs threads over the rows: the same CSV bytes as one thread, quotes included (a text
    # cell with a comma, only in the last block, makes every block quote as needed)
    from tslip.parallel import MIN_ROWS_PER_THREAD
    from tslip.reference import random_points
    from tslip.store import arrow_csv_bytes

    n = 2 * MIN_ROWS_PER_THREAD + 5
    apex, ctrl = random_points(n, 1, seed=5)
    pts = pd.DataFrame({"model": "embedded", "z": apex[:, 0], "xd": apex[:, 1],
                        "theta_deg": np.degrees(apex[:, 2]), "thetadot_deg": 0.0,
                        "alpha_deg": np.degrees(ctrl[:, 1]), "kv": None, "damping": None,
                        "kp": None, "kd": None, "note": ["plain"] * (n - 1) + ["a, b"]})
    src = tmp_path / "in.csv"
    pts.to_csv(src, index=False)
    for j in (1, 2):
        res = tslip("stride", "--points", str(src), "--out", str(tmp_path / f"o{j}.csv"),
                    f"n_jobs={j}")
        assert res.returncode == 0, res.stderr
    one, two = (tmp_path / "o1.csv").read_bytes(), (tmp_path / "o2.csv").read_bytes()
    assert one == two and b'"a, b"' in one
    back = pd.read_csv(tmp_path / "o2.csv")
    assert len(back) == n and back["note"].iloc[-1] == "a, b"
    import pyarrow as pa

    table = pa.Table.from_pandas(pts.drop(columns="note"), preserve_index=False)
    assert arrow_csv_bytes(table, threads=3) == arrow_csv_bytes(table)
