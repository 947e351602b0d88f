"""A write that fails during the work (a full disk) is one line naming the path and the reason,
exit code 1, and leaves no partial file: no temp file remains, and every file left is whole (a
resumable run folder: its manifest reads and lists only verified chunks).

The full disk is a 64 KiB tmpfs, which needs root and a system that allows the mount; the
tests are skipped elsewhere.
"""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from tslip.runs import RunFolder


@pytest.fixture
def full_disk(tmp_path):
    where = tmp_path / "tiny"
    where.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    yield where
    subprocess.run(["umount", str(where)], check=True)


def tslip(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


def _no_temp_files(root):
    return [p for p in root.rglob("*") if p.name.endswith(".tmp")]


def _one_line_exit_1(res, needle):
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 1, res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    assert [line for line in lines if not line.startswith("warning:")] == lines[-1:]
    assert lines[-1].startswith("error: cannot write") and needle in lines[-1], lines[-1]
    assert "No space left" in lines[-1]


def test_a_sweep_into_a_full_disk_exits_1_and_leaves_a_resumable_folder(full_disk):
    out = full_disk / "run"
    res = tslip("sweep", "grid=smoke", "chunk_size=6", f"out={out}", "--no-progress")
    _one_line_exit_1(res, str(out))
    assert not _no_temp_files(full_disk)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] is False
    folder = RunFolder(out, "sweep")
    check = folder.verify(manifest)
    assert not check.damaged and len(check.trusted) < len(manifest["chunks"])


def test_a_points_table_into_a_full_disk_exits_1_and_writes_nothing(full_disk, tmp_path):
    src = tmp_path / "in.csv"
    n = 400
    pd.DataFrame({"model": ["embedded"] * n, "z": [1.2301] * n, "xd": [4.1611] * n,
                  "theta_deg": [0.0] * n, "thetadot_deg": [0.0] * n, "alpha_deg": [113.0] * n,
                  "kv": [None] * n, "damping": [None] * n, "kp": [None] * n,
                  "kd": [None] * n}).to_csv(src, index=False)
    dst = full_disk / "out.csv"
    res = tslip("stride", "--points", str(src), "--out", str(dst))
    _one_line_exit_1(res, str(dst))
    assert list(full_disk.iterdir()) == []
