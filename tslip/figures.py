"""Figures 5.1 and 6.1-6.6, drawn from prepared statistics (see ``tslip.report``).

Each function takes data and an output stem and writes ``<stem>.png`` and ``<stem>.pdf``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .approximation import METHODS  # noqa: E402
from .prediction import LABELS  # noqa: E402

NAMES = {"none": "No correction", "saranli": "Saranlı", "arslan": "Arslan"}
COLORS = {"none": "tab:red", "saranli": "tab:blue", "arslan": "tab:green"}
PE_LABEL = "PE [%]"


def save(fig, stem: Path) -> list[Path]:
    """Write PNG and vector PDF; returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=130, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    plt.close(fig)
    return paths


def fig6_1(stats: pd.DataFrame, stem: Path) -> list[Path]:
    """Mean (hollow), max (filled) and sigma (bars) per quantity and method (theta-dot = 0)."""
    qs = list(dict.fromkeys(stats["quantity"]))
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for k, method in enumerate(METHODS):
        s = stats[stats.method == method].set_index("quantity").loc[qs]
        x = np.arange(len(qs)) + (k - 1) * 0.22
        ax.errorbar(x, s["mean"], yerr=s["std"], fmt="o", mfc="white", color=COLORS[method],
                    capsize=3, label=f"{NAMES[method]}: mean ± σ")
        ax.plot(x, s["max"], "s", color=COLORS[method], label=f"{NAMES[method]}: max")
    ax.set_xticks(np.arange(len(qs)), [LABELS[q] for q in qs])
    ax.set_ylabel(PE_LABEL)
    ax.set_title("Fig. 6.1: prediction errors of the valid strides, θ̇ = 0")
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    ax.grid(alpha=0.3)
    return save(fig, stem)


def bands(groups: dict[str, pd.DataFrame], quantities: tuple[str, ...], xlabel: str,
          title: str, stem: Path) -> list[Path]:
    """Mean lines with +-sigma bands of PE against one variable, one panel per quantity.

    ``groups[q]`` has index x and columns mean_<method>, std_<method>.
    """
    fig, axes = plt.subplots(1, len(quantities), figsize=(5.2 * len(quantities), 3.8))
    for ax, q, tag in zip(np.atleast_1d(axes), quantities, "abcdef"):
        g = groups[q]
        for method in METHODS:
            m, s = g[f"mean_{method}"], g[f"std_{method}"]
            ax.plot(g.index, m, color=COLORS[method], label=NAMES[method])
            ax.fill_between(g.index, m - s, m + s, color=COLORS[method], alpha=0.18)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"PE of {LABELS[q]} [%]")
        ax.set_title(f"({tag}) {LABELS[q]}")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, stem)


def fig6_5(best: dict[str, pd.DataFrame], stem: Path) -> list[Path]:
    """Which method has the smallest mean PE over the (alpha_rel, omega0) plane."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap([COLORS[m] for m in METHODS])
    fig, axes = plt.subplots(1, len(best), figsize=(5.4 * len(best), 4))
    for ax, (q, table), tag in zip(np.atleast_1d(axes), best.items(), "ab"):
        ax.pcolormesh(table.columns.to_numpy(), table.index.to_numpy(), table.to_numpy(),
                      cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
        ax.set_xlabel("α_rel [rad]")
        ax.set_ylabel("ω0 [rad/s]")
        ax.set_title(f"({tag}) smallest mean PE of {LABELS[q]} (white: no valid stride)")
    handles = [Patch(color=COLORS[m], label=NAMES[m]) for m in METHODS]
    np.atleast_1d(axes)[-1].legend(handles=handles, fontsize=8, loc="upper right")
    fig.suptitle("Fig. 6.5: the best gravity correction, θ̇ = 0")
    return save(fig, stem)


def fig6_6(frame: pd.DataFrame, thv_n: float, stem: Path) -> list[Path]:
    """PE of pdot_lo and p_a against the virtual touchdown angle around X*."""
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.9))
    for ax, q, tag in zip(axes, ("pdot_lo", "p_a"), "ab"):
        for method in METHODS:
            for _, g in frame.groupby("alpha_rel"):
                g = g.sort_values("num_td_thv")
                ax.plot(np.rad2deg(g.num_td_thv), g[f"pe_{q}_{method}"], ".-", ms=2, lw=0.6,
                        color=COLORS[method], alpha=0.7)
            ax.plot([], [], color=COLORS[method], label=NAMES[method])
        ax.axvline(np.rad2deg(thv_n), color="k", ls="--", lw=0.8, label="θ_v,n")
        ax.set_xlabel("virtual touchdown angle θ_v [deg]")
        ax.set_ylabel(f"PE of {LABELS[q]} [%]")
        ax.set_title(f"({tag}) {LABELS[q]}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 6.6: around X* = (1.2301, 4.1611, 0, 0); each curve one α, points θ")
    return save(fig, stem)


def fig5_1(t, rv_num, rv_approx, thv_num, thv_approx: dict, events: dict,
           stem: Path) -> list[Path]:
    """r_v(t) over one stance, numerical against eq. 5.3, and theta_v(t) per method."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 3.9))
    a.plot(t, rv_num, color="tab:blue", ls="--", label="numerical")
    a.plot(t, rv_approx, color="tab:red", ls=":", lw=2, label="analytic, eq. 5.3")
    b.plot(t, np.rad2deg(thv_num), color="k", lw=2.5, alpha=0.4, label="numerical")
    for method in METHODS:
        b.plot(t, np.rad2deg(thv_approx[method]), color=COLORS[method], label=NAMES[method])
    for ax in (a, b):
        for name, te in events.items():
            ax.axvline(te, color="tab:green", lw=0.8)
            ax.text(te, 1.0, name, transform=ax.get_xaxis_transform(), fontsize=7,
                    ha="center", va="bottom")
        ax.axvspan(0, events["liftoff"], color="pink", alpha=0.25)
        ax.set_xlabel("time since touchdown [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    a.set_ylabel("r_v [m]")
    b.set_ylabel("θ_v [deg]")
    fig.suptitle("Fig. 5.1: stance at X* = (1.2301, 4.1611, 0, 0), k_v = 20 kN/m, α = α_n")
    return save(fig, stem)
