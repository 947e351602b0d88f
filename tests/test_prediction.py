"""Prediction errors (eqs. 6.1, 6.3, 6.4) and the sweep's status rules on hand-made cases."""

import numpy as np
import pytest

from tslip.prediction import (
    Validity,
    apex_energy,
    percentage_error,
    prediction_errors,
    sweep_status,
)


def test_percentage_error_is_the_normalized_2_norm():
    num = np.array([[3.0, 4.0], [1.0, 0.0]])
    approx = np.array([[3.0, 4.5], [1.1, 0.0]])
    np.testing.assert_allclose(percentage_error(num, approx), [10.0, 10.0])
    np.testing.assert_allclose(percentage_error(np.array([2.0]), np.array([1.5])), [25.0])


def test_prediction_errors_of_each_quantity():
    num = {"lo_x": np.array([3.0]), "lo_z": np.array([4.0]), "lo_xd": np.array([0.0]),
           "lo_zd": np.array([2.0]), "apex_x": np.array([6.0]), "apex_z": np.array([8.0]),
           "apex_xd": np.array([4.0]), "apex_thetadot": np.array([0.0]),
           "t_stance": np.array([0.2])}
    approx = {**num, "lo_z": np.array([4.5]), "lo_zd": np.array([2.2]),
              "apex_z": np.array([8.8]), "t_stance": np.array([0.21])}
    pe = prediction_errors(num, approx, m=80.0, g=9.8, J=5.0)
    assert pe["p_lo"][0] == pytest.approx(10.0)
    assert pe["pdot_lo"][0] == pytest.approx(10.0)
    assert pe["p_a"][0] == pytest.approx(8.0)
    assert pe["z_a"][0] == pytest.approx(10.0)
    assert pe["t_s"][0] == pytest.approx(5.0)
    e_num = apex_energy(8.0, 4.0, 0.0, 80.0, 9.8, 5.0)
    assert e_num == pytest.approx(0.5 * 80 * 16 + 80 * 9.8 * 8)
    assert pe["E_a"][0] == pytest.approx(100 * 80 * 9.8 * 0.8 / e_num)


def test_status_rules_in_order():
    cols = {
        "alpha_n": np.array([1.9, np.nan, 1.9, 1.9, 1.9, 1.9, 1.9, 1.9, 1.9]),
        "num_outcome": np.array(["ok", "ok", "falls", "liftoff_downward", "ok", "ok", "ok",
                                 "ok", "falls"]),
        "num_pull_at_touchdown": np.array([False] * 7 + [True, True]),
        "num_apex_z": np.array([1.2, 1.2, np.nan, np.nan, 0.9, 1.2, 1.2, 1.2, np.nan]),
        "num_compression_v": np.array([0.1, 0.1, 0.9, 0.1, 0.1, 0.3, 0.1, 0.1, 0.1]),
        "num_compression": np.array([0.05, 0.05, 0.5, 0.05, 0.05, 0.05, 0.05, 0.3, 0.05]),
        "approx_status": np.array(["ok"] * 6 + ["approx_no_liftoff", "ok", "ok"]),
    }
    thesis = Validity()
    assert list(sweep_status(cols, thesis)) == [
        "valid", "no_neutral_angle", "falls", "excluded_zd_lo", "excluded_apex_low",
        "excluded_compression", "approx_no_liftoff", "valid", "falls"]
    physical = thesis.variant("physical", exclude_pull_at_touchdown=True)
    got = sweep_status(cols, physical)
    assert list(got[-2:]) == ["pull_at_touchdown", "pull_at_touchdown"]
    leg = thesis.variant("physical_leg", compression="physical")
    assert list(sweep_status(cols, leg))[5:8] == ["valid", "approx_no_liftoff",
                                                  "excluded_compression"]
    free = thesis.variant("no_compression", max_compression=None)
    assert sweep_status(cols, free)[5] == "valid"
