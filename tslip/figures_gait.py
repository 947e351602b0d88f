"""Figures of the gaits: fixed points and stability (3.2-3.7, 6.7, 6.8), control (3.8, 3.9).

Each function writes ``<stem>.png`` and ``<stem>.pdf`` (``figures.save``) and returns both.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .figures import plt, save

LABEL_ZX = "λ_max of the (z, ẋ) block"


def fig3_2(fp: pd.DataFrame, x_star: tuple, stem) -> list:
    """The CPP fixed-point curve at alpha = 109.8 deg with X* marked."""
    curve = fp[np.isclose(fp.alpha_deg, 109.8)].sort_values("z")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(curve.xd, curve.z, "o-", ms=3, label="fixed points, α = 109.8°")
    ax.plot(x_star[1], x_star[0], "rx", ms=10, mew=2, label="thesis X* (1.2, 3.7096)")
    ax.set_xlabel("ẋ [m/s]")
    ax.set_ylabel("z [m]")
    ax.set_title("Fig. 3.2: CPP fixed points, θ = θ̇ = 0")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save(fig, stem)


def fig3_3(plane: pd.DataFrame, x_star: tuple, stem) -> list:
    """||X_k - X_k+1|| over the (xdot, theta) plane at z = 1.2 m."""
    table = plane.pivot_table(index="theta", columns="xd", values="error")
    fig, ax = plt.subplots(figsize=(6, 4))
    mesh = ax.pcolormesh(table.columns, np.rad2deg(table.index), np.log10(table.to_numpy()),
                         shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="log10 ||X_k − X_k+1||")
    ax.plot(x_star[1], 0.0, "rx", ms=10, mew=2)
    ax.set_xlabel("ẋ [m/s]")
    ax.set_ylabel("θ [deg]")
    ax.set_title("Fig. 3.3: the error on the plane z = 1.2 m, α = 109.8°")
    return save(fig, stem)


def fig3_4(steps: pd.DataFrame, stem) -> list:
    """Apex states over a few strides from X* leaning theta = 0, +-5 deg."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    for theta0, g in steps.groupby("theta0_deg"):
        for ax, col, label in zip(axes, ("z", "xd", "theta"), ("z [m]", "ẋ [m/s]", "θ [deg]")):
            y = np.rad2deg(g[col]) if col == "theta" else g[col]
            ax.plot(g.stride, y, "o-", label=f"θ0 = {theta0:g}°")
            ax.set_xlabel("stride")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 3.4: apex states from X*, open loop (d = Kp = Kd = 0)")
    return save(fig, stem)


def scatter(fp: pd.DataFrame, color: str, clabel: str, title: str, stem, three_d=False,
            note: str | None = None) -> list:
    """Fixed points in the (xdot, z) plane (or (xdot, theta, z)) coloured by ``color``."""
    fig = plt.figure(figsize=(6.2, 4.6))
    if three_d:
        ax = fig.add_subplot(projection="3d")
        sc = ax.scatter(fp.xd, fp.theta_deg, fp.z, c=fp[color], s=8, cmap="viridis")
        ax.set_ylabel("θ [deg]")
        ax.set_zlabel("z [m]")
    else:
        ax = fig.add_subplot()
        sc = ax.scatter(fp.xd, fp.z, c=fp[color], s=8, cmap="viridis")
        ax.set_ylabel("z [m]")
        ax.grid(alpha=0.3)
    ax.set_xlabel("ẋ [m/s]")
    fig.colorbar(sc, ax=ax, label=clabel, shrink=0.8)
    ax.set_title(title, fontsize=10)
    if note:
        fig.text(0.01, 0.01, note, fontsize=8)
    return save(fig, stem)


def fig3_8(history: pd.DataFrame, x_star, stem) -> list:
    """z, xdot, theta and thetadot against stride, with X* dashed."""
    fig, axes = plt.subplots(4, 1, figsize=(6.5, 7), sharex=True)
    cols = (("z", "z [m]", 1.0), ("xd", "ẋ [m/s]", 1.0), ("theta", "θ [deg]", 180 / np.pi),
            ("thetadot", "θ̇ [deg/s]", 180 / np.pi))
    for ax, (col, label, scale), ref in zip(axes, cols, x_star):
        ax.plot(history.stride, history[col] * scale, "o-", ms=3)
        ax.axhline(ref * scale, color="red", ls="--")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("stride")
    axes[0].set_title("Fig. 3.8: closed loop under PD + LQR; dashed: X*")
    return save(fig, stem)


def fig3_9(frame: pd.DataFrame, cases: dict, x_star, paths: dict, stem) -> list:
    """Stable initial (xdot, z) shaded, with example apex paths dashed, one panel per case."""
    names = sorted(cases)
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 4.2), squeeze=False)
    for ax, case in zip(axes[0], names):
        g = frame[frame.case == case]
        table = g.pivot_table(index="z0", columns="xd0", values="stable", aggfunc="max")
        ax.contourf(table.columns, table.index, table.to_numpy().astype(float),
                    levels=[0.5, 1.5], colors=["tab:green"], alpha=0.5)
        for path in paths.get(case, []):
            ax.plot(path[:, 1], path[:, 0], "k--", lw=0.8, marker=".", ms=3)
        ax.plot(x_star[1], x_star[0], "rx", ms=10, mew=2)
        theta, thetadot = cases[case]
        ax.set_title(f"({case}) θ = {theta:g}°, θ̇ = {thetadot:g}°/s: "
                     f"{100 * g.stable.mean():.0f} % stable", fontsize=9)
        ax.set_xlabel("initial ẋ [m/s]")
        ax.set_ylabel("initial z [m]")
        ax.grid(alpha=0.3)
    fig.suptitle("Fig. 3.9: basins of attraction of the gait controller (green: stable)")
    return save(fig, stem)
