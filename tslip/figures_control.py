"""Figures of the embedded model's controllers (issue 11): one run, convergence curves,
basins per controller, speed tracking. Each writes ``<stem>.png`` and ``.pdf`` and returns both.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .figures import plt, save

#: One colour per controller, the same in every figure.
COLOURS = {"lqr": "tab:gray", "deadbeat_approx": "tab:blue",
           "deadbeat_numerical": "tab:green", "deadbeat_approx_open": "tab:cyan",
           "mpc": "tab:red"}


def run_figure(frame: pd.DataFrame, name: str, stem) -> list:
    """One controlled run: z, xdot, pitch and the inputs against stride, targets dashed."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    panels = ((axes[0, 0], "z", "z [m]", 1.0, "z_target"),
              (axes[1, 0], "xd", "ẋ [m/s]", 1.0, "xd_target"),
              (axes[2, 0], "theta", "θ [deg], θ̇ [deg/s] / 10", 180 / np.pi, None))
    for ax, col, label, scale, ref in panels:
        ax.plot(frame.stride, frame[col] * scale, "o-", ms=3)
        if ref is not None:
            ax.step(frame.stride, frame[ref], "r--", where="mid", lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[2, 0].plot(frame.stride, np.rad2deg(frame.thetadot) / 10, "s-", ms=2)
    axes[0, 1].plot(frame.stride, np.rad2deg(frame.alpha), "o-", ms=3)
    axes[0, 1].set_ylabel("α [deg]")
    axes[1, 1].plot(frame.stride, frame.kv / 1e3, "o-", ms=3, label="k_v,c")
    axes[1, 1].plot(frame.stride, frame.kv_d / 1e3, "s-", ms=3, label="k_v,d")
    axes[1, 1].set_ylabel("k_v [kN/m]")
    axes[1, 1].legend(fontsize=8)
    axes[2, 1].semilogy(frame.stride, np.maximum(frame.error, 1e-16), "o-", ms=3)
    axes[2, 1].axhline(0.01, color="k", ls=":", lw=0.8)
    axes[2, 1].set_ylabel("relative (z, ẋ) error")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("stride")
    fig.suptitle(f"{name} on the numerical plant; dashed: target")
    return save(fig, stem)


def _label(name: str) -> str:
    from .controllers import LABELS

    return LABELS.get(name, name)


#: The error a fallen start is drawn at in the convergence figure (its error is NaN from its
#: fall on): far from X*, inside the axis, on the dotted line labelled "fallen".
FALLEN_ERROR = 10.0


def convergence_figure(conv: pd.DataFrame, tolerance: float, stem) -> list:
    """Median (and 25-75 %) error to X* against stride from the random starts; a fallen
    start counts as ``FALLEN_ERROR`` from its fall on."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, g in conv.groupby("controller"):
        err = g.pivot_table(index="start", columns="stride", values="error_full")
        err = err.fillna(FALLEN_ERROR)
        q = err.quantile([0.25, 0.5, 0.75]).to_numpy()
        strides = err.columns.to_numpy()
        colour = COLOURS.get(name)
        ax.semilogy(strides, np.maximum(q[1], 1e-16), "o-", ms=3, color=colour,
                    label=_label(name))
        ax.fill_between(strides, np.maximum(q[0], 1e-16), np.minimum(q[2], FALLEN_ERROR),
                        color=colour, alpha=0.15)
    ax.axhline(tolerance, color="k", ls=":", lw=0.8)
    ax.axhline(FALLEN_ERROR, color="tab:red", ls=":", lw=0.8)
    ax.annotate("fallen", (0.01, FALLEN_ERROR), xycoords=("axes fraction", "data"),
                xytext=(0, 2), textcoords="offset points", fontsize=7, color="tab:red")
    ax.set_xlabel("stride")
    ax.set_ylabel("||X − X*|| / ||X*||")
    ax.set_ylim(1e-12, 3 * FALLEN_ERROR)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"Convergence from {conv.start.nunique()} random apex states (numerical plant)")
    return save(fig, stem)


def basins_figure(basin: pd.DataFrame, tolerance: float, x_star, stem) -> list:
    """Stable initial (xdot, z) per controller (Fig. 3.9 a style)."""
    from .tables import STUDY_CONTROLLERS  # the report table's order

    names = [n for n in STUDY_CONTROLLERS if n in set(basin.controller)]
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.9), squeeze=False,
                             layout="constrained")
    for ax, name in zip(axes[0], names):
        g = basin[basin.controller == name].assign(
            stable=lambda d: (d.alive & (d.error_full < tolerance)).astype(float))
        table = g.pivot_table(index="z0", columns="xd0", values="stable", aggfunc="max")
        ax.pcolormesh(table.columns, table.index, table.to_numpy(), cmap="Greens", vmin=0,
                      vmax=1.5, shading="nearest", rasterized=True)
        ax.plot(x_star[1], x_star[0], "rx", ms=8, mew=2)
        ax.set_title(f"{_label(name)}\n{100 * g.stable.mean():.0f} % stable", fontsize=8)
        ax.set_xlabel("initial ẋ [m/s]")
    axes[0, 0].set_ylabel("initial z [m]")
    fig.suptitle("Basins of attraction, θ = θ̇ = 0 (green: stable)")
    return save(fig, stem)


def speed_figure(speed: pd.DataFrame, stem) -> list:
    """xdot against stride under the speed steps, and the tracking error."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    first = speed[speed.controller == speed.controller.iloc[0]].sort_values("stride")
    a.step(first.stride, first.xd_target, "k--", where="mid", lw=1, label="target")
    for name, g in speed.groupby("controller"):
        g = g.sort_values("stride")
        a.plot(g.stride, g.xd, "o-", ms=3, color=COLOURS.get(name), label=_label(name))
        b.semilogy(g.stride, np.maximum(g.error, 1e-16), "o-", ms=3, color=COLOURS.get(name))
    a.set_ylabel("ẋ [m/s]")
    b.set_ylabel("relative (z, ẋ) error")
    b.set_xlabel("stride")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    a.legend(fontsize=7)
    a.set_title("Speed change at z* (the MPC sees the sequence ahead)")
    return save(fig, stem)
