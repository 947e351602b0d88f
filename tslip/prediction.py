"""Prediction errors and validity of one sweep point (thesis 6.1, NOTES §3).

PE = 100 ||X_num - X_approx||_2 / ||X_num||_2 (eqs. 6.1, 6.3, 6.4) for
p_lo = (x_lo, z_lo), pdot_lo = (xdot_lo, zdot_lo), p_a = (x_a, z_a), z_a,
E_a = m xdot_a^2 / 2 + m g z_a + J thetadot_a^2 / 2, and t_s; x in the world frame with the
starting apex at x = 0.
"""

from __future__ import annotations

import numpy as np

#: The quantities of Table 6.2, in its row order.
QUANTITIES = ("p_lo", "pdot_lo", "p_a", "z_a", "E_a", "t_s")
LABELS = {"p_lo": "p_lo", "pdot_lo": "ṗ_lo", "p_a": "p_a", "z_a": "z_a", "E_a": "E_a",
          "t_s": "t_s"}

#: Final status of a sweep point, in the order the rules are applied.
SWEEP_STATUS = (
    "valid",
    "no_neutral_angle",
    "no_touchdown",
    "pull_at_touchdown",
    "no_liftoff",
    "falls",
    "integration_failed",
    "excluded_zd_lo",        # numerical zdot_lo < 0: the stride never leaves the ground
    "excluded_apex_low",     # numerical next apex z_a < min_apex_z (1 m)
    "excluded_compression",  # (r0v - min r_v) / r0v > max_compression (25 %)
    "approx_no_liftoff",     # eq. 5.15 has no real solution
)

# numerical STATUS name -> sweep status, for the failures that end a point early
_NUMERICAL_FAILURE = {
    "no_touchdown": "no_touchdown",
    "pull_at_touchdown": "pull_at_touchdown",
    "no_liftoff": "no_liftoff",
    "falls": "falls",
    "integration_failed": "integration_failed",
    "liftoff_downward": "excluded_zd_lo",
}


def percentage_error(num: np.ndarray, approx: np.ndarray) -> np.ndarray:
    """Row-wise 100 ||num - approx|| / ||num|| (eq. 6.1); arrays (n,) or (n, k)."""
    num = np.asarray(num, dtype=np.float64)
    approx = np.asarray(approx, dtype=np.float64)
    if num.ndim == 1:
        return 100.0 * np.abs(num - approx) / np.abs(num)
    return 100.0 * np.linalg.norm(num - approx, axis=1) / np.linalg.norm(num, axis=1)


def apex_energy(z, xd, thetadot, m, g, J):
    """E_a = m xdot^2 / 2 + m g z + J thetadot^2 / 2 (section 6.2.1)."""
    return 0.5 * m * xd * xd + m * g * z + 0.5 * J * thetadot * thetadot


def prediction_errors(num: dict, approx: dict, m: float, g: float, J: float) -> dict:
    """PE of each quantity; ``num`` and ``approx`` hold arrays keyed lo_x, lo_z, lo_xd, lo_zd,
    apex_x, apex_z, apex_xd, apex_thetadot and t_stance."""
    def pair(d, a, b):
        return np.column_stack([d[a], d[b]])

    return {
        "p_lo": percentage_error(pair(num, "lo_x", "lo_z"), pair(approx, "lo_x", "lo_z")),
        "pdot_lo": percentage_error(pair(num, "lo_xd", "lo_zd"), pair(approx, "lo_xd", "lo_zd")),
        "p_a": percentage_error(pair(num, "apex_x", "apex_z"), pair(approx, "apex_x", "apex_z")),
        "z_a": percentage_error(num["apex_z"], approx["apex_z"]),
        "E_a": percentage_error(
            apex_energy(num["apex_z"], num["apex_xd"], num["apex_thetadot"], m, g, J),
            apex_energy(approx["apex_z"], approx["apex_xd"], approx["apex_thetadot"], m, g, J)),
        "t_s": percentage_error(num["t_stance"], approx["t_stance"]),
    }


def sweep_status(alpha_n, num_status, num_apex_z, compression_v, approx_status,
                 min_apex_z=1.0, max_compression=0.25, allow_pull_at_touchdown=False):
    """The final status name of each point; the first rule that applies wins.

    ``allow_pull_at_touchdown`` keeps strides whose template leg pulls at touchdown (their
    stance is still integrated) instead of giving them their own status.
    """
    n = len(num_status)
    status = np.full(n, "valid", dtype=object)
    decided = np.zeros(n, dtype=bool)

    def mark(mask, name):
        nonlocal decided
        mask = mask & ~decided
        status[mask] = name
        decided |= mask

    num_status = np.asarray(num_status, dtype=object)
    mark(~np.isfinite(alpha_n), "no_neutral_angle")
    for name, final in _NUMERICAL_FAILURE.items():
        if name == "pull_at_touchdown" and allow_pull_at_touchdown:
            continue
        mark(num_status == name, final)
    mark(~(num_apex_z >= min_apex_z), "excluded_apex_low")
    mark(~(compression_v <= max_compression), "excluded_compression")
    approx_status = np.asarray(approx_status, dtype=object)
    mark(approx_status == "no_touchdown", "no_touchdown")
    mark(approx_status != "ok", "approx_no_liftoff")
    return status
