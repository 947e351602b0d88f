"""`tslip report`: Table 6.2 arithmetic, the end-to-end report, and bad run folders."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from tslip import store
from tslip.approximation import METHODS
from tslip.prediction import QUANTITIES
from tslip.report import compare, table6_2, thesis_table
from tslip.sweep import load


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


def _hand_made_store(path):
    """Six rows with known PEs: 3 valid with thetadot = 0, 2 valid with thetadot != 0."""
    frame = pd.DataFrame({
        "idx": np.arange(6),
        "status": ["valid", "valid", "valid", "valid", "valid", "falls"],
        "thetadot_a": [0.0, 0.0, 0.0, 0.26, 0.26, 0.0],
        "alpha_rel": [0.0] * 6, "omega0": [15.8] * 6,
    })
    for k, q in enumerate(QUANTITIES):
        for j, m in enumerate(METHODS):
            frame[f"pe_{q}_{m}"] = np.array([1.0, 2.0, 6.0, 3.0, 5.0, 1000.0]) * (1 + k + 10 * j)
    record = store.write_table(frame, path / "data" / "chunk-000000.parquet")
    store.write_json({"kind": "sweep", "config_hash": "x", "points": 6, "config": {},
                      "complete": True,
                      "chunks": [{"file": "data/chunk-000000.parquet", "start": 0, "stop": 6,
                                  **record}]}, path / "manifest.json")
    return frame


def test_table6_2_arithmetic(tmp_path):
    from tslip.report import read_store

    _hand_made_store(tmp_path)
    counts, valid = read_store(tmp_path, ["thetadot_a", *[c for c in
                               pd.read_parquet(tmp_path / "data").columns if c[:3] == "pe_"]])
    assert counts == {"valid": 5, "falls": 1}
    t = table6_2(valid).set_index(["block", "quantity", "method"])
    zero = t.loc[("thetadot_zero", "p_lo", "none")]
    assert (zero["n"], zero["mean"], zero["max"]) == (3, 3.0, 6.0)
    assert zero["std"] == pytest.approx(np.std([1.0, 2.0, 6.0], ddof=1))
    nonzero = t.loc[("thetadot_nonzero", "E_a", "arslan")]
    scale = 1 + 4 + 20
    assert nonzero["mean"] == pytest.approx(4.0 * scale) and nonzero["max"] == 5.0 * scale
    assert nonzero["std"] == pytest.approx(np.std([3.0, 5.0], ddof=1) * scale)
    both = compare(table6_2(valid))
    assert len(both) == len(thesis_table()) == 36
    row = both[(both.block == "thetadot_zero") & (both.quantity == "pdot_lo")
               & (both.method == "saranli")].iloc[0]
    assert row["mean_thesis"] == 3.19 and row["mean_diff"] == pytest.approx(row["mean"] - 3.19)


def test_sweep_then_report_end_to_end(tmp_path):
    run = tmp_path / "smoke"
    assert tslip("sweep", "grid=smoke", f"out={run}", "--no-progress").returncode == 0
    res = tslip("report", f"run={run}")
    assert res.returncode == 0, res.stderr
    rep = run / "report"
    assert "Figure 6.6" in res.stdout and "grid=fig6_6" in res.stdout  # skipped, with the fix
    for name in ("table6_2.md", "table6_2.csv", "report.md", "report.html", "status.csv"):
        assert (rep / name).is_file()
    for fig in ("fig5_1", "fig6_1", "fig6_2", "fig6_3", "fig6_4", "fig6_5"):
        with Image.open(rep / f"{fig}.png") as im:
            im.load()
            assert im.size[0] > 300
        assert (rep / f"{fig}.pdf").read_bytes()[:4] == b"%PDF"
    html = (rep / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 6 and "src='fig" not in html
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
    # with the fig6_6 sweep present, Figure 6.6 is drawn too
    assert tslip("sweep", "grid=fig6_6", f"out={tmp_path / 'fig6_6'}", "--no-progress"
                 ).returncode == 0
    res = tslip("report", f"run={run}")
    assert res.returncode == 0 and (rep / "fig6_6.png").is_file()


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
