"""Prediction errors (eqs. 6.1, 6.3, 6.4) and the sweep's status rules on hand-made cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


def _status_of_row(row: dict, v: Validity, approximation: bool = True) -> str:
    """The rules read one point at a time, in their order (the first that applies wins)."""
    failure = {"no_liftoff": "no_liftoff", "falls": "falls",
               "integration_failed": "integration_failed", "liftoff_downward": "excluded_zd_lo"}
    comp = row["num_compression_v" if v.compression == "virtual" else "num_compression"]
    if not np.isfinite(row["alpha_n"]):
        return "no_neutral_angle"
    if row["num_outcome"] == "no_touchdown":
        return "no_touchdown"
    if v.exclude_pull_at_touchdown and row["num_pull_at_touchdown"]:
        return "pull_at_touchdown"
    if row["num_outcome"] in failure:
        return failure[row["num_outcome"]]
    if not row["num_apex_z"] >= v.min_apex_z:
        return "excluded_apex_low"
    if v.max_compression is not None and not comp <= v.max_compression:
        return "excluded_compression"
    if approximation and row["approx_status"] == "no_touchdown":
        return "no_touchdown"
    if approximation and row["approx_status"] != "ok":
        return "approx_no_liftoff"
    return "valid"


_OUTCOMES = ["ok", "no_touchdown", "pull_at_touchdown", "no_liftoff", "falls",
             "liftoff_downward", "integration_failed", "not_run"]
_APPROX = ["ok", "no_touchdown", "approx_no_liftoff", "something_new"]


def _real(low, high, at=()):
    """Mostly finite values around the rules' thresholds, sometimes NaN, +-inf or a threshold
    ``at`` itself."""
    special = (np.nan, np.inf, -np.inf, *at)
    return st.builds(lambda k, x: special[k] if k < len(special) else x,
                     st.integers(0, 20), st.floats(low, high))



@settings(max_examples=200, deadline=None)
@given(rows=st.lists(st.fixed_dictionaries({
    "alpha_n": _real(1.0, 2.5), "num_outcome": st.sampled_from(_OUTCOMES),
    "num_pull_at_touchdown": st.booleans(), "num_apex_z": _real(0.5, 1.5, (1.0,)),
    "num_compression_v": _real(0.0, 0.6, (0.25, 0.5)),
    "num_compression": _real(0.0, 0.6, (0.25, 0.5)),
    "approx_status": st.sampled_from(_APPROX)}), min_size=1, max_size=40),
    pull=st.booleans(), max_compression=st.sampled_from([None, 0.25, 0.5]),
    compression=st.sampled_from(["virtual", "physical"]), approximation=st.booleans(),
    as_labels=st.booleans())
def test_status_codes_agree_with_the_rules_read_point_by_point(rows, pull, max_compression,
                                                                compression, approximation,
                                                                as_labels):
    """Any mix of outcomes, NaN and inf, every reading's switches, names as arrays or as
    ``Labels`` (with a row that has no name, code -1), with and without the approximation."""
    from tslip.prediction import SWEEP_STATUS, Labels, status_codes

    v = Validity(min_apex_z=1.0, max_compression=max_compression, compression=compression,
                 exclude_pull_at_touchdown=pull)
    cols = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    if as_labels:  # the last row's outcome and approximation have no name (a null)
        for k in ("num_outcome", "approx_status"):
            lab = Labels.of(cols[k])
            codes = lab.codes.copy()
            codes[-1] = -1
            cols[k] = Labels(codes, lab.names)
            rows[-1] = {**rows[-1], k: None}
    got = [SWEEP_STATUS[c] for c in status_codes(cols, v, approximation=approximation)]
    assert got == [_status_of_row(r, v, approximation) for r in rows]
