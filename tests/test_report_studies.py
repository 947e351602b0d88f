"""The studies behind the report's reproducibility section: the mass sweep, the valley floor
of Fig. 3.3, and the non-unit eigenvalue of Fig. 3.6."""

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest


def tslip(*args):
    return subprocess.run([sys.executable, "-m", "tslip", *args], capture_output=True,
                          text=True, timeout=900)


def test_mass_sweep_depends_on_the_mass_only_through_kv_over_m(tmp_path):
    """Two masses whose k_v/m agree give the same strides: same status, same next apex."""
    out = tmp_path / "mass"
    res = tslip("mass-sweep", "grid=smoke", "grid.kv.values=[10.0,20.0]",
                "masses.values=[40.0,80.0]", f"out={out}", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "40 kg" in res.stdout and "80 kg" in res.stdout
    from tslip.mass_sweep import load

    frame = load(out)
    assert len(frame) == 2 * 96 and frame.idx.is_unique
    keys = ["z_a", "xd_a", "theta_a", "thetadot_a", "alpha_rel"]
    light = frame[(frame.mass == 40.0) & (frame.kv == 10000.0)].set_index(keys)
    heavy = frame[(frame.mass == 80.0) & (frame.kv == 20000.0)].set_index(keys)
    assert len(light) == len(heavy) == 48
    heavy = heavy.loc[light.index]
    assert (light.status == heavy.status).all()
    np.testing.assert_allclose(light.num_apex_z, heavy.num_apex_z, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(light.alpha_n, heavy.alpha_n, rtol=1e-9)
    # the report reads it: the valid fraction per mass equals a direct count
    from tslip.prediction import Validity, sweep_status

    for _, g in frame.groupby("mass"):
        assert (g.status == sweep_status(g, Validity())).all()
    # a second run of the same config is complete already; another config is refused
    import json

    assert tslip("mass-sweep", "grid=smoke", "grid.kv.values=[10.0,20.0]",
                 "masses.values=[40.0,80.0]", f"out={out}").returncode == 0
    assert json.loads((out / "manifest.json").read_text())["summary"]["computed_chunks"] == 0
    res = tslip("mass-sweep", "grid=smoke", f"out={out}")
    assert res.returncode == 2 and "another config" in res.stderr


@pytest.mark.parametrize("bad", ["masses.values=[0.0]", "masses.values=[nan]",
                                 "masses.values=[1e9]", "n_jobs=abc", "max_points=10",
                                 # each mass valid, but its J (scaled with m) is not: refused
                                 # before the first mass is computed
                                 "masses.values=[80.0,10000.0] model.J=1000",
                                 "masses.values=[0.01] model.J=1e-6"])
def test_mass_sweep_bad_settings_exit_2(tmp_path, bad):
    res = tslip("mass-sweep", "grid=smoke", *bad.split(), f"out={tmp_path / 'm'}")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "m").exists()
    if "model.J" in bad:
        assert "(J scales with m) is outside its allowed range" in res.stderr


def test_valley_floor_of_fig3_3_has_one_zero_and_rises_linearly():
    from tslip.fixed_points import _valley
    from tslip.model import Model, Tolerances

    v = _valley(Model(name="cpp"), Tolerances(), math.radians(109.8)).sort_values("theta")
    zero = v.loc[v.theta.abs().idxmin()]
    assert abs(zero.theta) < 1e-12 and zero.error < 1e-8
    assert zero.xd == pytest.approx(3.70975, abs=1e-4)
    off = v[v.theta.abs() > 1e-12]
    assert off.error.min() > 1e3 * zero.error
    # linear in |theta|: the error per degree is the same at 1 and at 10 degrees within 10 %
    per_deg = off.error / np.rad2deg(off.theta.abs())
    assert per_deg.max() / per_deg.min() < 1.1


def test_non_unit_eigenvalue_is_the_one_away_from_one():
    from tslip.return_map import non_unit

    fp = pd.DataFrame({"eig_zx0_re": [1.0, 3.0, 0.999999], "eig_zx0_im": [0.0, 0.0, 0.0],
                       "eig_zx1_re": [0.5, 1.0000001, 0.02], "eig_zx1_im": [0.0, 0.0, 0.0]})
    np.testing.assert_allclose(non_unit(fp), [0.5, 3.0, 0.02])
