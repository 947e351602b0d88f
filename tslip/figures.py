"""Figures 5.1 and 6.1-6.6 and the reproducibility figures, drawn from prepared statistics.

Each function takes data and an output stem and writes ``<stem>.png`` and ``<stem>.pdf``.
Methods, their labels and colours come from ``tslip.methods``; titles sit above the panels
without touching them (constrained layout), and the caption under each figure in the report
says what the figure shows.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .methods import COLOURS, LABELS, METHODS  # noqa: E402
from .prediction import LABELS as QUANTITY  # noqa: E402

PE_LABEL = "PE [%]"
#: A line style and marker per method, so the curves stay apart in grey print too.
STYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v")


def style(method: str) -> dict:
    k = METHODS.index(method)
    return {"color": COLOURS[method], "ls": STYLES[k % len(STYLES)],
            "marker": MARKERS[k % len(MARKERS)], "label": LABELS[method]}


def figure(*args, **kwargs):
    """``plt.subplots`` with constrained layout (suptitles never overprint panel titles)."""
    return plt.subplots(*args, layout="constrained", **kwargs)


def warm() -> None:
    """Nothing: a figure process runs it once, so that it has imported matplotlib before its
    first figure arrives."""


def save(fig, stem: Path) -> list[Path]:
    """Write PNG and vector PDF; returns both paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=110)
    # the PNG's draw has placed everything (constrained layout measures every text over and
    # over, the larger part of a figure's cost): the PDF keeps those positions
    fig.set_layout_engine("none")
    fig.savefig(paths[1])
    plt.close(fig)
    return paths


def fig6_1(stats: pd.DataFrame, thesis: pd.DataFrame, stem: Path) -> list[Path]:
    """Mean (hollow), max (filled) and the 5-95 % quantile range (bars) of each PE per
    method, with the thesis' mean and max overlaid; ``stats`` has quantity, method, mean, max,
    q05, q95; ``thesis`` quantity, method, mean, max (may lack methods)."""
    qs = list(dict.fromkeys(stats["quantity"]))
    fig, ax = figure(figsize=(9, 4.6))
    width = 0.8 / max(len(METHODS), 1)
    for k, method in enumerate(METHODS):
        s = stats[stats.method == method].set_index("quantity").reindex(qs)
        x = np.arange(len(qs)) + (k - (len(METHODS) - 1) / 2) * width
        lo = (s["mean"] - s["q05"]).clip(lower=0.0)
        hi = (s["q95"] - s["mean"]).clip(lower=0.0)
        ax.errorbar(x, s["mean"], yerr=[lo, hi], fmt="o", mfc="white", color=COLOURS[method],
                    capsize=3, label=f"{LABELS[method]}: mean, 5–95 % range")
        ax.plot(x, s["max"], "s", color=COLOURS[method], label=f"{LABELS[method]}: max")
        t = thesis[thesis.method == method].set_index("quantity").reindex(qs)
        ax.plot(x + width * 0.3, t["mean"], "D", mfc="white", mec="k", ms=5, mew=0.8,
                label="thesis: mean" if k == 0 else None)
        ax.plot(x + width * 0.3, t["max"], "D", color="0.35", ms=5,
                label="thesis: max" if k == 0 else None)
    ax.set_xticks(np.arange(len(qs)), [QUANTITY[q] for q in qs])
    ax.set_ylabel(PE_LABEL)
    ax.set_ylim(bottom=0.0)
    ax.set_title("Fig. 6.1: prediction errors of the valid strides, θ̇ = 0")
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    ax.grid(alpha=0.3)
    return save(fig, stem)


def bands(groups: dict[str, pd.DataFrame], quantities: tuple[str, ...], xlabel: str,
          title: str, stem: Path) -> list[Path]:
    """Mean lines with sigma bands (clipped at 0) of PE against one variable, one panel per
    quantity. ``groups[q]`` has index x and columns mean_<method>, std_<method>."""
    fig, axes = figure(1, len(quantities), figsize=(5.2 * len(quantities), 4.0), squeeze=False)
    for ax, q, tag in zip(axes[0], quantities, "abcdef"):
        g = groups[q]
        for method in METHODS:
            m, s = g[f"mean_{method}"], g[f"std_{method}"]
            st = style(method)
            ax.plot(g.index, m, color=st["color"], ls=st["ls"], label=st["label"])
            ax.fill_between(g.index, np.maximum(m - s, 0.0), m + s, color=st["color"],
                            alpha=0.15)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"PE of {QUANTITY[q]} [%]")
        ax.set_ylim(bottom=0.0)
        ax.set_title(f"({tag}) {QUANTITY[q]}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, stem)


def fig6_5(best: dict[str, pd.DataFrame], stem: Path) -> list[Path]:
    """Which method has the smallest mean PE over the (alpha_rel, omega0) plane."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap([COLOURS[m] for m in METHODS])
    fig, axes = figure(1, len(best), figsize=(5.4 * len(best), 4.2), squeeze=False)
    for ax, (q, table), tag in zip(axes[0], best.items(), "ab"):
        ax.pcolormesh(table.columns.to_numpy(), table.index.to_numpy(), table.to_numpy(),
                      cmap=cmap, vmin=-0.5, vmax=len(METHODS) - 0.5, shading="nearest")
        ax.set_xlabel("α_rel [rad]")
        ax.set_ylabel("ω0 [rad/s]")
        ax.set_title(f"({tag}) smallest mean PE of {QUANTITY[q]}", fontsize=10)
    handles = [Patch(color=COLOURS[m], label=LABELS[m]) for m in METHODS]
    handles.append(Patch(facecolor="white", edgecolor="0.5", label="no valid stride"))
    axes[0][-1].legend(handles=handles, fontsize=8, loc="upper right")
    fig.suptitle("Fig. 6.5: the best gravity correction, θ̇ = 0")
    return save(fig, stem)


def fig6_6(frame: pd.DataFrame, thv_n: float, x_star, stem: Path) -> list[Path]:
    """PE of pdot_lo and p_a against the virtual touchdown angle around X*."""
    fig, axes = figure(1, 2, figsize=(10.5, 4.1))
    for ax, q, tag in zip(axes, ("pdot_lo", "p_a"), "ab"):
        for method in METHODS:
            for _, g in frame.groupby("alpha_rel"):
                g = g.sort_values("num_td_thv")
                ax.plot(np.rad2deg(g.num_td_thv), g[f"pe_{q}_{method}"], ".-", ms=2, lw=0.6,
                        color=COLOURS[method], alpha=0.7)
            ax.plot([], [], color=COLOURS[method], label=LABELS[method])
        ax.axvline(np.rad2deg(thv_n), color="k", ls="--", lw=0.8, label="θ_v,n")
        ax.set_xlabel("virtual touchdown angle θ_v [deg]")
        ax.set_ylabel(f"PE of {QUANTITY[q]} [%]")
        ax.set_title(f"({tag}) {QUANTITY[q]}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    xs = ", ".join(f"{v:g}" for v in x_star)
    fig.suptitle(f"Fig. 6.6: around X* = ({xs}); each curve one α, its points θ")
    return save(fig, stem)


def fig5_1(t, rv_num, stance: dict, thv_num, thv_approx: dict, events: dict, marks: dict,
           title: str, stem: Path) -> list[Path]:
    """r_v(t) through flight, stance and flight (numerical, and eq. 5.3 in stance), annotated
    with r0v, the amplitude and Delta r_max; theta_v(t) per method and its error.

    ``t``, ``rv_num``: the whole window (flight before touchdown at t < 0, stance, flight
    after liftoff); ``stance``: {"t", "r_v"} of eq. 5.3; ``thv_num``/``thv_approx``: over
    ``stance["t"]``; ``marks``: r0v, amplitude, dr_max, t_bottom.
    """
    ts = stance["t"]
    fig, (a, b, c) = figure(1, 3, figsize=(14, 4.2))
    a.plot(t, rv_num, color="tab:blue", ls="--", label="numerical (experimental)")
    a.plot(ts, stance["r_v"], color="tab:red", ls=":", lw=2, label="analytic, eq. 5.3")
    r0v, amp, drmax, tb = marks["r0v"], marks["amplitude"], marks["dr_max"], marks["t_bottom"]
    a.axhline(r0v, color="0.4", lw=0.8, ls="-.")
    a.annotate(f"r0v = {r0v:.4f} m", (t[0], r0v), xytext=(2, 3), textcoords="offset points",
               fontsize=8)
    a.annotate("", xy=(tb, r0v - amp), xytext=(tb, r0v),
               arrowprops={"arrowstyle": "<->", "color": "tab:red"})
    a.annotate(f"amplitude |ṙ_v,td|/ω0 = {amp:.4f} m\nΔr_max = {drmax:.4f} m "
               f"({100 * drmax / r0v:.1f} % of r0v)", (tb, r0v - amp / 2), xytext=(8, 0),
               textcoords="offset points", fontsize=8, va="center")
    b.plot(ts, np.rad2deg(thv_num), color="k", lw=3, alpha=0.3, label="numerical")
    for method in METHODS:
        st = style(method)
        every = max(len(ts) // 12, 1)
        b.plot(ts, np.rad2deg(thv_approx[method]), color=st["color"], ls=st["ls"],
               marker=st["marker"], markevery=every, ms=4, label=st["label"])
        c.plot(ts, np.rad2deg(thv_approx[method] - thv_num), color=st["color"], ls=st["ls"],
               marker=st["marker"], markevery=every, ms=4, label=st["label"])
    c.axhline(0.0, color="k", lw=0.6)
    for ax in (a, b, c):
        for name, te in events.items():
            ax.axvline(te, color="tab:green", lw=0.8)
            ax.text(te, 1.0, name, transform=ax.get_xaxis_transform(), fontsize=7,
                    ha="center", va="bottom")
        ax.axvspan(events["touchdown"], events["liftoff"], color="pink", alpha=0.25)
        ax.set_xlabel("time since touchdown [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right" if ax is a else "best")
    a.set_ylabel("r_v [m]")
    b.set_ylabel("θ_v [deg]")
    c.set_ylabel("θ_v, approximation − numerical [deg]")
    fig.suptitle(title)
    return save(fig, stem)


def valid_by_mass(frame: pd.DataFrame, main: str, thesis_fraction: float, kv_range,
                  stem: Path) -> list[Path]:
    """The valid fraction against body mass under each reading (``frame``: index mass, one
    column per reading, fractions), the thesis' fraction as a line; the top axis shows the
    k_v/m range the grid's k_v span at that mass."""
    fig, ax = figure(figsize=(7.2, 4.4))
    for k, reading in enumerate(frame.columns):
        ax.plot(frame.index, 100 * frame[reading], marker=MARKERS[k % len(MARKERS)],
                ls=STYLES[k % len(STYLES)], lw=2.2 if reading == main else 1.2,
                label=reading + (" (Table 6.2)" if reading == main else ""))
    ax.axhline(100 * thesis_fraction, color="k", ls="--", lw=0.9,
               label=f"thesis: {100 * thesis_fraction:.1f} %")
    ax.set_xscale("log")
    ax.set_xticks(frame.index, [f"{m:g}" for m in frame.index])
    ax.minorticks_off()
    ax.set_xlabel("body mass m [kg] (J scaled with m)")
    ax.set_ylabel("valid strides [% of the subgrid]")
    ax.set_ylim(0, 100)
    lo, hi = kv_range
    top = ax.secondary_xaxis("top")
    top.set_xticks(frame.index, [f"{lo / m:.0f}–{hi / m:.0f}" for m in frame.index],
                   fontsize=7)
    top.set_xlabel("k_v / m over the grid's k_v [N/(m kg)]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return save(fig, stem)
