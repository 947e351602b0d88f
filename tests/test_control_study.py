"""`tslip control`: the study's store, report section and headline numbers (issue 11 §4)."""

import subprocess
import sys

import pandas as pd
from studies import SMALL_CONTROL as SMALL

from tslip.control_study import headline, report_section
from tslip.runs import RunFolder


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=600)


def test_small_control_study(tmp_path):
    out = tmp_path / "control"
    res = tslip("control", *SMALL, f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    frame = RunFolder(out, "control").read(order=None)
    assert set(frame.controller) == {"lqr", "deadbeat_approx"}
    assert set(frame.part) == {"convergence", "basin", "speed", "mismatch", "timing"}
    conv = frame[frame.part == "convergence"]
    assert conv.start.nunique() == 6 and conv.stride.max() == 8
    basin = frame[frame.part == "basin"]
    assert len(basin) == 2 * 3 * 3  # one row (the last apex) per start and controller
    # X* = (1.2301, 4.1611) sits near the (1.3, 4.0) start: both controllers catch it
    near = basin[(basin.z0.round(3) == 1.3) & (basin.xd0.round(3) == 4.0)]
    assert (near.error_full < 0.01).all() and near.alive.all()
    assert frame[frame.part == "timing"].decision_us.dropna().gt(0).all()
    text, figures = report_section(out)
    assert "| LQR (thesis design) |" in text and "| deadbeat, approximate map |" in text
    assert "k_v,d ≠ k_v,c" in text
    assert {p.name for p, _ in figures} == {"convergence.png", "basins.png", "speed.png"}
    numbers = headline(out)
    assert 0.0 <= numbers["control.lqr.basin_stable_fraction"] <= 1.0
    assert numbers["control.deadbeat_approx.converged_fraction"] > 0.5
    assert all(isinstance(v, (int, float, bool)) for v in numbers.values())
    assert not any("decision_us" in k for k in numbers)
    pe = pd.read_csv(out / "extras" / "approximation_pe.csv")
    assert set(pe.switch) == {True, False}
    # the same command again finds the study complete and resumes nothing
    again = tslip("control", *SMALL, f"out={out}", "--no-progress")
    assert again.returncode == 0, again.stderr


def test_control_bad_input_exit_2(tmp_path):
    for args in (["convergence.z=[1.6,1.1]"], ["speed.xd_sequence=3 12"],
                 ["controllers.lqr=false", "controllers.deadbeat_approx=false",
                  "controllers.deadbeat_approx_open=false",
                  "controllers.deadbeat_numerical=false", "controllers.mpc=false"],
                 ["controller=mpc"], ["tolerance=inf"]):
        res = tslip("control", *args, f"out={tmp_path / 'x'}")
        assert res.returncode == 2, (args, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not (tmp_path / "x").exists()


def test_basin_axes_given_as_values(tmp_path):
    # the study's setup paragraph reads the basin grid however its axes were given (a list
    # of values crashed it, after the work, with a KeyError)
    out = tmp_path / "control"
    given = [a for a in SMALL if not a.startswith(("basin.z.", "basin.xd."))]
    res = tslip("control", *given, "~basin.z", "+basin.z.values=[1.5,1.1,1.3]", "~basin.xd",
                "+basin.xd.values=[2.0,6.0]", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    basin = RunFolder(out, "control").read(order=None).query("part == 'basin'")
    assert len(basin) == 2 * 3 * 2
    assert "basins on a 3 × 2 grid of (z, ẋ) with z 1.1–1.5 m, ẋ 2–6 m/s" in \
        (out / "control.md").read_text()


def test_speeds_written_with_commas_are_the_same_speeds(tmp_path):
    # "3,4,5,4" is read as "3 4 5 4" everywhere: the check, the stride cap and the report's
    # setup paragraph (with commas, the cap counted one speed, and the study's end crashed)
    from omegaconf import OmegaConf

    from tslip.config import compose
    from tslip.control_study import _setup
    from tslip.settings import check_table
    from tslip.tables import _control_strides

    def checked(seq):
        cfg = OmegaConf.to_container(compose("control", [f"speed.xd_sequence='{seq}'"]),
                                     resolve=True)
        return cfg, check_table("control", cfg)

    (cfg_c, v_c), (cfg_s, v_s) = checked("3,4,5,4"), checked("3 4 5 4")
    assert _control_strides(v_c) == _control_strides(v_s)
    assert "3 → 4 → 5 → 4" in _setup(cfg_c) and _setup(cfg_c) == _setup(cfg_s)
    many = ",".join(["3"] * 1000)
    res = tslip("control", f"speed.xd_sequence='{many}'", "speed.hold=10000",
                f"out={tmp_path / 'x'}")
    assert res.returncode == 2 and "more than the 50,000,000 allowed" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "x").exists()
