"""`tslip reproduce`: the expected-file comparison and bad presets."""

import json
import subprocess
import sys
from pathlib import Path

from tslip.reproduce import compare, expected_from

NUMBERS = {"valid": 164, "points": 3150, "mean_pe_pdot_lo": {"none": 12.44, "saranli": 5.23},
           "cpp_x_star": {"z": 1.2, "xd": 3.709746}, "unwatched": 7.0}


def test_expected_round_trip_and_readable_diff():
    expected = expected_from(NUMBERS)
    assert "unwatched" not in expected["numbers"]
    assert "--write-expected" in expected["how_to_regenerate"]
    assert compare(NUMBERS, expected) == []
    moved = {**NUMBERS, "valid": 150, "mean_pe_pdot_lo": {"none": 12.46, "saranli": 5.23}}
    lines = compare(moved, expected)
    assert len(lines) == 2
    assert lines[0].startswith("valid: 150 but expected 164 +- 3")
    assert "mean_pe_pdot_lo.none" in lines[1]
    kept = expected_from(NUMBERS, {"numbers": {"valid": {"value": 1, "abs": 9}}})
    assert kept["numbers"]["valid"] == {"value": 164, "abs": 9}


def test_control_tolerances_by_pattern():
    numbers = {"control": {"mpc": {"converged_fraction": 0.88, "median_strides_to_tol": 3.0,
                                   "speed_mean_error": 0.0025, "speed_completed": True},
                           "switch_pe_pdot_lo": {"arslan": 2.36}}}
    spec = expected_from(numbers)["numbers"]
    assert spec["control.mpc.converged_fraction"]["abs"] == 0.02
    assert spec["control.mpc.median_strides_to_tol"]["abs"] == 0
    assert spec["control.mpc.speed_mean_error"]["abs"] == 1e-3
    assert spec["control.switch_pe_pdot_lo.arslan"]["abs"] == 0.01
    assert spec["control.mpc.speed_completed"] == {"value": 1, "abs": 0}
    moved = {"control": {**numbers["control"], "mpc": {**numbers["control"]["mpc"],
                                                        "median_strides_to_tol": 4.0,
                                                        "speed_mean_error": 0.004}}}
    assert [line.split(":")[0] for line in compare(moved, expected_from(numbers))] == [
        "control.mpc.median_strides_to_tol", "control.mpc.speed_mean_error"]


def test_committed_expected_file_is_complete():
    path = Path(__file__).parents[1] / "results" / "ci" / "expected.json"
    expected = json.loads(path.read_text())
    keys = set(expected["numbers"])
    assert {"valid", "points", "mean_pe_pdot_lo.none", "mean_pe_pdot_lo.saranli",
            "mean_pe_pdot_lo.arslan", "cpp_x_star.xd", "embedded_min_lambda_max_zx"} <= keys
    assert abs(expected["numbers"]["cpp_x_star.xd"]["value"] - 3.7096) < 2e-4
    # issue 11: the CI-sized control study's headline numbers, for every controller
    for c in ("lqr", "deadbeat_approx", "deadbeat_numerical", "mpc"):
        assert {f"control.{c}.converged_fraction", f"control.{c}.basin_stable_fraction",
                f"control.{c}.speed_mean_error"} <= keys


def test_bad_preset_exit_2(tmp_path):
    res = subprocess.run([sys.executable, "-m", "tslip", "reproduce", "preset=nope",
                          f"out={tmp_path / 'r'}"], capture_output=True, text=True)
    assert res.returncode == 2 and "preset" in res.stderr and not (tmp_path / "r").exists()
    res = subprocess.run([sys.executable, "-m", "tslip", "reproduce",
                          "preset.stages.sweep=['grid=ci','grid.kv.step=0']",
                          f"out={tmp_path / 'r'}"], capture_output=True, text=True)
    assert res.returncode == 2 and "step" in res.stderr and not (tmp_path / "r").exists()
