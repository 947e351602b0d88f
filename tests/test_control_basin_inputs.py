"""`tslip control` and `tslip basin`: inputs refused before any work, and a study whose runs
all fail early.

A refused input exits with code 2 and one line on stderr, without a traceback, and creates no
out= folder. A control study whose every convergence start falls at its first stride (and
whose mismatch and timing runs, drawn from the same ranges, fall too) completes: those runs
are counted as fallen, not converged, and the report section and figures are written.
"""

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from tslip.control_study import headline, metrics
from tslip.plan import check
from tslip.runs import RunFolder
from tslip.settings import check_table
from tslip.tables import MAX_CONTROL_STRIDES, _control_strides

#: Only the LQR, two convergence starts of three strides, a 2 x 2 basin, and small mismatch,
#: timing and approximation runs: a few seconds once the kernels are compiled.
TINY = ["controllers.deadbeat_approx=false", "controllers.deadbeat_approx_open=false",
        "controllers.deadbeat_numerical=false", "controllers.mpc=false",
        "convergence.starts=2", "convergence.strides=3",
        "basin.z.start=1.1", "basin.z.stop=1.3", "basin.z.step=0.2",
        "basin.xd.start=2.0", "basin.xd.stop=4.0", "basin.xd.step=2.0", "basin.strides=3",
        "mismatch.starts=2", "mismatch.strides=3", "timing.starts=1", "timing.strides=2",
        "approximation.z.values=[1.3]", "approximation.xd.values=[4.0]",
        "approximation.alpha_rel.values=[0.0]", "approximation.kv.values=[20000.0]",
        "approximation.kv_d.values=[16000.0,20000.0]"]

#: One panel of 1 s runs (the grid is what the cases below change).
BASIN = ["duration=1", "cases.b=null", "cases.c=null", "examples=0"]

CONF = Path(__file__).resolve().parents[1] / "conf"

HUGE = ["convergence.starts=1000000", "convergence.strides=10000", "mismatch.starts=1000000",
        "mismatch.strides=10000", "basin.z={start:0.01,stop:100,step:0.01}",
        "basin.xd={start:0.01,stop:50,step:0.005}", "basin.strides=10000"]


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=600)


def refused(tmp_path, *args, needle: str):
    out = tmp_path / "out"
    res = tslip(*args, f"out={out}", "--no-progress")
    assert res.returncode == 2, (args, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert needle in lines[0], lines[0]
    assert not out.exists()
    return lines[0]


@pytest.mark.parametrize("grid, needle", [
    (["z.start=1.2", "z.stop=1.2", "z.step=1", "xd.start=3", "xd.stop=3", "xd.step=1"], "z has 1"),
    (["z.start=1.2", "z.stop=1.3", "z.step=0.1", "xd.start=3", "xd.stop=3", "xd.step=1"],
     "xd has 1"),
    (["z.start=1.2", "z.stop=1.2", "z.step=1", "xd.start=3", "xd.stop=4", "xd.step=1"],
     "z has 1"),
], ids=["1x1", "2x1", "1x2"])
def test_basin_needs_two_values_of_z_and_xd(tmp_path, grid, needle):
    line = refused(tmp_path, "basin", *grid, *BASIN, needle=needle)
    assert "Fig. 3.9" in line


def test_basin_refuses_a_height_at_or_below_zero(tmp_path):
    refused(tmp_path, "basin", "z.start=-0.5", "z.stop=1.0", "z.step=0.5", *BASIN,
            needle="z value -0.5")


@pytest.mark.parametrize("override, needle", [
    ("convergence.z=[-5,-5]", "convergence.z[0] = -5"),
    ("convergence.z=[0,1.2]", "convergence.z[0] = 0"),
    ("convergence.z=[1.1,1000]", "convergence.z[1] = 1000"),
    ("convergence.xd=[2,1000]", "convergence.xd[1] = 1000"),
    ("convergence.theta_deg=[-10,10000]", "convergence.theta_deg[1] = 10000"),
    ("convergence.theta_deg=[-90,0]", "convergence.theta_deg[0] = -90"),
    ("convergence.thetadot_deg=[-1e4,0]", "convergence.thetadot_deg[0] = -10000"),
])
def test_control_refuses_non_physical_start_ranges(tmp_path, override, needle):
    refused(tmp_path, "control", *TINY, override, needle=needle)


def test_control_refuses_an_inverted_start_range(tmp_path):
    refused(tmp_path, "control", *TINY, "convergence.z=[1.6,1.1]", needle="low <= high")


def test_control_refuses_a_study_beyond_the_stride_cap(tmp_path):
    line = refused(tmp_path, "control", *HUGE, needle="plant strides")
    assert f"{MAX_CONTROL_STRIDES:,}" in line


def test_control_cap_counts_every_part_and_controller(tmp_path):
    # just above the cap by convergence alone, with one controller: refused
    one = ["controllers.deadbeat_approx=false", "controllers.deadbeat_approx_open=false",
           "controllers.deadbeat_numerical=false", "controllers.mpc=false"]
    refused(tmp_path, "control", *one, "convergence.starts=1000000", "convergence.strides=51",
            needle="plant strides")
    # within the cap for one controller, beyond it for five (each runs every part)
    ok = ["convergence.starts=1000000", "convergence.strides=11"]
    assert _strides([*one, *ok]) < MAX_CONTROL_STRIDES
    refused(tmp_path, "control", *ok, needle="plant strides")


def test_control_refuses_a_huge_approximation_grid(tmp_path):
    values = "[" + ",".join(f"{1000.0 + 100 * i:g}" for i in range(100)) + "]"
    # 2 z x 3 xd x 3 alpha_rel (conf/control.yaml) x 100 kv x 100 kv_d
    refused(tmp_path, "control", f"approximation.kv.values={values}",
            f"approximation.kv_d.values={values}", needle="180,000 points")


def _strides(overrides) -> int:
    cfg = check("control", overrides)
    return _control_strides(check_table("control", OmegaConf.to_container(cfg, resolve=True)))


def test_the_full_study_is_far_below_the_cap():
    # conf/control.yaml: 5 controllers x (1,000 x 20 + 100 x 100 x 30 + 23 + 3 x 100 x 30 +
    # 5 x 20) + 2 x 5 x 20 (the scipy timing runs)
    assert _strides([]) == 1_645_815
    preset = yaml.safe_load((CONF / "preset" / "full.yaml").read_text())
    full = _strides(preset["stages"]["control"]["overrides"])
    assert 20 * full <= MAX_CONTROL_STRIDES
    ci = yaml.safe_load((CONF / "preset" / "ci.yaml").read_text())
    assert _strides(ci["stages"]["control"]["overrides"]) < full


def test_every_convergence_start_fails(tmp_path):
    # xd = -10 m/s: every convergence start (and every mismatch and timing start, drawn from
    # the same ranges) falls at its first stride; the metrics crashed on the last stride's
    # missing column, after the store and figures were written, and again on every rerun
    out = tmp_path / "control"
    args = ["control", *TINY, "convergence.xd=[-10,-10]", f"out={out}", "--no-progress"]
    res = tslip(*args)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert "lqr: converged 0.0 %, never within 1 %" in res.stdout
    frame = RunFolder(out, "control").read(order=None)
    conv = frame[frame.part == "convergence"]
    assert conv.start.nunique() == 2 and not conv.alive.any()
    assert conv[conv.stride > 0].error_full.isna().all()  # fell at the first stride
    m = metrics(frame, 0.01)["lqr"]
    assert m["converged_fraction"] == 0.0 and m["survived_fraction"] == 0.0
    assert math.isnan(m["median_strides_to_tol"]) and math.isnan(m["median_error_last"])
    assert m["mass_x0_9_survived"] == 0.0 and m["mass_x1_1_survived"] == 0.0
    assert m["speed_completed"] and 0.0 <= m["basin_stable_fraction"] <= 1.0
    text = (out / "control.md").read_text()
    assert "| LQR (thesis design) | 0.0 % | 100.0 % | – | – |" in text
    assert all((out / f"{stem}.png").exists() for stem in ("convergence", "basins", "speed"))
    numbers = headline(out)
    assert numbers["control.lqr.converged_fraction"] == 0.0
    again = tslip(*args)  # complete: a rerun resumes nothing and does not crash
    assert again.returncode == 0, again.stderr


def test_no_valid_approximation_point(tmp_path):
    # k_v = 1 kN/m: no point of the approximation grid is valid, and its table is empty; it
    # was written as a file without columns, which read_csv refused (a crash after the runs)
    out = tmp_path / "control"
    given = [a for a in TINY if not a.startswith(("approximation.kv", "approximation.kv_d"))]
    res = tslip("control", *given, "approximation.kv.values=[1000.0]",
                "approximation.kv_d.values=[1000.0]", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "no point of the approximation grid is valid" in (out / "control.md").read_text()
    assert not any(k.startswith("control.switch_pe") for k in headline(out))
