"""Prediction errors and validity of one sweep point (thesis 6.1, NOTES §3).

PE = 100 ||X_num - X_approx||_2 / ||X_num||_2 (eqs. 6.1, 6.3, 6.4) for
p_lo = (x_lo, z_lo), pdot_lo = (xdot_lo, zdot_lo), p_a = (x_a, z_a), z_a,
E_a = m xdot_a^2 / 2 + m g z_a + J thetadot_a^2 / 2, and t_s; x in the world frame with the
starting apex at x = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .settings import check
from .tables import VALIDITY_SETTINGS

#: The quantities of Table 6.2, in its row order.
QUANTITIES = ("p_lo", "pdot_lo", "p_a", "z_a", "E_a", "t_s")
LABELS = {"p_lo": "p_lo", "pdot_lo": "ṗ_lo", "p_a": "p_a", "z_a": "z_a", "E_a": "E_a",
          "t_s": "t_s"}

#: Final status of a sweep point, in the order the rules are applied.
SWEEP_STATUS = (
    "valid",
    "no_neutral_angle",
    "no_touchdown",
    "pull_at_touchdown",     # the template needs a pulling leg at touchdown (physical only)
    "no_liftoff",
    "falls",
    "integration_failed",
    "excluded_zd_lo",        # numerical zdot_lo < 0: the stride never leaves the ground
    "excluded_apex_low",     # numerical next apex z_a < min_apex_z (1 m)
    "excluded_compression",  # max compression > max_compression (25 %)
    "approx_no_liftoff",     # eq. 5.15 has no real solution
)

# the stride's own outcome (numerical STATUS name) -> sweep status, for failures
_OUTCOME_FAILURE = {
    "no_touchdown": "no_touchdown",
    "no_liftoff": "no_liftoff",
    "falls": "falls",
    "integration_failed": "integration_failed",
    "liftoff_downward": "excluded_zd_lo",
}

@dataclass(frozen=True)
class Validity:
    """One reading of the validity rules (``VALIDITY_SETTINGS``)."""

    name: str = "thesis"
    min_apex_z: float = 1.0
    max_compression: float | None = 0.25
    compression: str = "virtual"
    exclude_pull_at_touchdown: bool = False

    @classmethod
    def from_mapping(cls, node) -> Validity:
        return cls(**check(node, VALIDITY_SETTINGS, "validity"))

    def variant(self, name: str, **changes) -> Validity:
        return replace(self, name=name, **changes)


#: The store columns ``sweep_status`` reads.
STATUS_COLUMNS = ("alpha_n", "num_outcome", "num_pull_at_touchdown", "num_apex_z",
                  "num_compression_v", "num_compression", "approx_status")


def pitch_reading(config: dict) -> str:
    """The reading of eq. 5.24's touchdown pitch that a run with resolved ``config`` used
    (``approximation.touchdown_pitch``; a config from before the setting: ``touchdown``)."""
    return (config.get("approximation") or {}).get("touchdown_pitch", "touchdown")


#: Index of each status in ``SWEEP_STATUS`` (``status_codes`` returns these).
CODE = {name: k for k, name in enumerate(SWEEP_STATUS)}


@dataclass(frozen=True)
class Labels:
    """A column of names as integer codes into ``names`` (as a dictionary-encoded column).

    ``eq`` remembers its masks, so rules asked again (one set per validity reading) are
    computed once per column.
    """

    codes: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_masks", {})

    @classmethod
    def of(cls, values) -> Labels:
        if isinstance(values, Labels):
            return values
        import pandas as pd

        codes, names = pd.factorize(np.asarray(values, dtype=object).reshape(-1))
        return cls(codes, tuple(str(n) for n in names))

    def lookup(self, table: dict[str, int], default: int) -> np.ndarray:
        """int8 ``table[name]`` of each row's name (``default`` for a name not in ``table``,
        and for a row without a name, code -1); remembered, as ``eq``'s masks."""
        key = (tuple(sorted(table.items())), default)
        if key not in self._masks:
            lut = np.array([table.get(n, default) for n in self.names] + [default], np.int8)
            self._masks[key] = lut[self.codes]
        return self._masks[key]

    def eq(self, name: str) -> np.ndarray:
        """Mask of the rows whose name is ``name``."""
        masks = self._masks
        if name not in masks:
            masks[name] = (self.codes == self.names.index(name) if name in self.names
                           else np.zeros(len(self.codes), dtype=bool))
        return masks[name]


def status_codes(cols, validity: Validity, approximation: bool = True) -> np.ndarray:
    """The final status of each point under ``validity`` as an index into ``SWEEP_STATUS``
    (int8); the first rule that applies wins, in this order: alpha_n not finite
    (no_neutral_angle); num_outcome no_touchdown; num_pull_at_touchdown, if
    ``exclude_pull_at_touchdown``; num_outcome no_liftoff, falls, integration_failed,
    liftoff_downward (excluded_zd_lo); not num_apex_z >= min_apex_z; not the compression <=
    max_compression, unless None; approx_status no_touchdown; approx_status not ok
    (approx_no_liftoff). A point none applies to is valid.

    ``cols`` maps each of ``STATUS_COLUMNS`` to an array; the two name columns may also be
    ``Labels``. Without ``approximation`` the two rules of the approximate map are left out
    (the numerical rules alone; ``approximation_rules`` adds them). The numerical rules are
    written from the last to the first, each over what the later ones wrote; a name column's
    rules are one lookup of its codes.
    """
    outcome = Labels.of(cols["num_outcome"])
    status = np.zeros(len(outcome.codes), dtype=np.int8)  # "valid"
    with np.errstate(invalid="ignore"):
        if validity.max_compression is not None:
            key = "num_compression_v" if validity.compression == "virtual" else "num_compression"
            _overwrite(status, CODE["excluded_compression"],
                       ~(np.asarray(cols[key], dtype=float) <= validity.max_compression))
        _overwrite(status, CODE["excluded_apex_low"],
                   ~(np.asarray(cols["num_apex_z"], dtype=float) >= validity.min_apex_z))
    failed = outcome.lookup({name: CODE[final] for name, final in _OUTCOME_FAILURE.items()},
                            CODE["valid"])
    _overwrite(status, failed, failed != CODE["valid"])
    if validity.exclude_pull_at_touchdown:
        _overwrite(status, CODE["pull_at_touchdown"],
                   np.asarray(cols["num_pull_at_touchdown"], dtype=bool))
    _overwrite(status, CODE["no_touchdown"], outcome.eq("no_touchdown"))
    _overwrite(status, CODE["no_neutral_angle"],
               ~np.isfinite(np.asarray(cols["alpha_n"], dtype=float)))
    return approximation_rules(status, cols["approx_status"]) if approximation else status


def approximation_rules(status: np.ndarray, approx_status) -> np.ndarray:
    """The approximate map's two rules, after the numerical ones (``status``: their codes,
    ``status_codes(..., approximation=False)``, int8, overwritten): a point they keep is
    no_touchdown where the approximation has no touchdown, approx_no_liftoff where its status
    is anything else but ok."""
    approx = Labels.of(approx_status).lookup(
        {"ok": CODE["valid"], "no_touchdown": CODE["no_touchdown"]}, CODE["approx_no_liftoff"])
    _overwrite(status, approx, status == CODE["valid"])
    return status


def _overwrite(status: np.ndarray, value, where: np.ndarray) -> None:
    """``status[where] = value`` (int8 codes; ``value`` a code or an array of them) as
    arithmetic, status += (value - status) * where: no branch per row, about 30x faster than
    a masked copy on the scattered masks of the rules."""
    status += (np.asarray(value, dtype=np.int8) - status) * where.view(np.int8)


def sweep_status(cols, validity: Validity) -> np.ndarray:
    """The final status name of each point under ``validity`` (``status_codes`` as names)."""
    return np.asarray(SWEEP_STATUS, dtype=object)[status_codes(cols, validity)]


def readings(presets: dict[str, Validity]) -> dict[str, Validity]:
    """The four readings the report compares (NOTES §3), from the ``thesis`` and ``physical``
    presets: those two, ``no_compression`` (the thesis' rules without the compression rule:
    the ceiling of any reading at this mass) and ``physical_leg`` (the thesis' rules with the
    compression of the physical leg, hip to toe against r0, instead of the virtual one)."""
    thesis = presets["thesis"]
    return {"thesis": thesis, "physical": presets["physical"],
            "no_compression": thesis.variant("no_compression", max_compression=None),
            "physical_leg": thesis.variant("physical_leg", compression="physical")}


def presets() -> dict[str, Validity]:
    """The validity presets of ``conf/validity/`` (name -> ``Validity``), read as data."""
    from importlib import resources

    import yaml

    folder = resources.files("tslip.conf").joinpath("validity")
    out = {}
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            out[entry.name[:-5]] = Validity.from_mapping(yaml.safe_load(entry.read_text()))
    return out


def percentage_error(num, approx) -> np.ndarray:
    """Row-wise 100 ||num - approx|| / ||num|| (eq. 6.1): arrays (n,), (n, k), or tuples of k
    component arrays (n,) (no stacked copy; the same sums, in component order)."""
    def parts(v):
        if isinstance(v, tuple):
            return [np.asarray(c, dtype=np.float64) for c in v]
        v = np.asarray(v, dtype=np.float64)
        return [v] if v.ndim == 1 else [v[:, j] for j in range(v.shape[1])]

    num, approx = parts(num), parts(approx)
    if len(num) == 1:
        return 100.0 * np.abs(num[0] - approx[0]) / np.abs(num[0])
    miss = size = 0.0
    for a, b in zip(num, approx):
        d = a - b
        miss = miss + d * d
        size = size + a * a
    return 100.0 * np.sqrt(miss) / np.sqrt(size)


def apex_energy(z, xd, thetadot, m, g, J):
    """E_a = m xdot^2 / 2 + m g z + J thetadot^2 / 2 (section 6.2.1)."""
    return 0.5 * m * xd * xd + m * g * z + 0.5 * J * thetadot * thetadot


def prediction_errors(num: dict, approx: dict, m: float, g: float, J: float) -> dict:
    """PE of each quantity; ``num`` and ``approx`` hold arrays keyed lo_x, lo_z, lo_xd, lo_zd,
    apex_x, apex_z, apex_xd, apex_thetadot and t_stance."""
    def pair(d, a, b):
        return d[a], d[b]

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
