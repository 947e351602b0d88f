"""Figures of the gaits: fixed points and stability (3.2-3.7, 6.7, 6.8), control (3.8, 3.9).

Each function writes ``<stem>.png`` and ``<stem>.pdf`` (``figures.save``) and returns both.
Notes on a figure belong in the caption the report prints under it, never on the figure.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .figures import figure, plt, save

LABEL_ZX = "λ_max of the (z, ẋ) block"


def fig3_2(fp: pd.DataFrame, x_star: tuple, stem) -> list:
    """The CPP fixed-point curve at alpha = 109.8 deg with X* marked."""
    curve = fp[np.isclose(fp.alpha_deg, 109.8)].sort_values("z")
    fig, ax = figure(figsize=(5.5, 4))
    ax.plot(curve.xd, curve.z, "o-", ms=3, label="fixed points, α = 109.8°")
    ax.plot(x_star[1], x_star[0], "rx", ms=10, mew=2,
            label=f"thesis X* ({x_star[0]:g}, {x_star[1]:g})")
    ax.set_xlabel("ẋ [m/s]")
    ax.set_ylabel("z [m]")
    ax.set_title("Fig. 3.2: CPP fixed points, θ = θ̇ = 0")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save(fig, stem)


def fig3_3(plane: pd.DataFrame, valley: pd.DataFrame, x_star: tuple, stem) -> list:
    """(a) log10 ||X_k - X_k+1|| over (xdot, theta) at z = 1.2 m with the valley floor (the
    smallest error over xdot at each theta) and its minimum ringed, not covered; (b) the
    error along the valley floor against theta."""
    table = plane.pivot_table(index="theta", columns="xd", values="error")
    fig, (a, b) = figure(1, 2, figsize=(11.5, 4.2))
    mesh = a.pcolormesh(table.columns, np.rad2deg(table.index), np.log10(table.to_numpy()),
                        shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=a, label="log10 ‖X_k − X_k+1‖")
    v = valley.sort_values("theta")
    a.plot(v.xd, np.rad2deg(v.theta), color="w", lw=1, ls="--", label="valley floor")
    best = v.loc[v.error.idxmin()]
    a.plot(best.xd, np.rad2deg(best.theta), "o", ms=14, mfc="none", mec="r", mew=1.5,
           label=f"minimum ({best.xd:.4f} m/s, {np.rad2deg(best.theta):.2f}°)")
    a.axvline(x_star[1], color="r", lw=0.6, ls=":", label=f"thesis ẋ* = {x_star[1]:g}")
    a.set_xlabel("ẋ [m/s]")
    a.set_ylabel("θ [deg]")
    a.set_title("(a) the error on z = 1.2 m, α = 109.8°", fontsize=10)
    a.legend(fontsize=7, loc="lower left", facecolor="0.55", framealpha=0.9)  # white dashes
    b.plot(np.rad2deg(v.theta), v.error, "o-", ms=3)
    b.set_xlabel("θ [deg]")
    b.set_ylabel("min over ẋ of ‖X_k − X_k+1‖")
    b.set_title("(b) along the valley floor", fontsize=10)
    b.grid(alpha=0.3)
    fig.suptitle("Fig. 3.3: one zero at θ = 0; the valley floor rises linearly in |θ|")
    return save(fig, stem)


def fig3_4(steps: pd.DataFrame, stem) -> list:
    """Apex states over a few strides from X* leaning theta = 0, +-5 deg."""
    from matplotlib.ticker import MaxNLocator

    fig, axes = figure(1, 3, figsize=(12, 3.7))
    for theta0, g in steps.groupby("theta0_deg"):
        for ax, col, label in zip(axes, ("z", "xd", "theta"), ("z [m]", "ẋ [m/s]", "θ [deg]")):
            y = np.rad2deg(g[col]) if col == "theta" else g[col]
            ax.plot(g.stride, y, "o-", label=f"θ0 = {theta0:g}°")
            ax.set_xlabel("stride")
            ax.set_ylabel(label)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 3.4: apex states from X*, open loop (d = Kp = Kd = 0)")
    return save(fig, stem)


def scatter(fp: pd.DataFrame, color: str, clabel: str, title: str, stem) -> list:
    """Fixed points in the (xdot, z) plane coloured by ``color``."""
    fig, ax = figure(figsize=(6.2, 4.6))
    sc = ax.scatter(fp.xd, fp.z, c=fp[color], s=8, cmap="viridis")
    ax.set_ylabel("z [m]")
    ax.set_xlabel("ẋ [m/s]")
    ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=ax, label=clabel, shrink=0.9)
    ax.set_title(title, fontsize=10)
    return save(fig, stem)


def _diverging_at_one(values: np.ndarray):
    """A colour norm of log10 |λ| centred on |λ| = 1 (white), blue below, red above."""
    from matplotlib.colors import TwoSlopeNorm

    lv = np.log10(values[np.isfinite(values)])
    lo, hi = min(lv.min(), -1e-3), max(lv.max(), 1e-3)
    return TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)


def fig3_6(fp: pd.DataFrame, lam: np.ndarray, stem) -> list:
    """CPP fixed points coloured by ``lam``, the non-unit eigenvalue of the (z, xdot) block
    (``tslip.return_map.non_unit``), on a diverging map centred on 1; the points below 1 are
    drawn on top, edged in black."""
    fig, ax = figure(figsize=(6.6, 4.8))
    norm = _diverging_at_one(lam)
    below = lam < 1.0
    ax.scatter(fp.xd.to_numpy()[~below], fp.z.to_numpy()[~below], c=np.log10(lam[~below]),
               s=9, cmap="RdBu_r", norm=norm)
    sc = ax.scatter(fp.xd.to_numpy()[below], fp.z.to_numpy()[below], c=np.log10(lam[below]),
                    s=22, cmap="RdBu_r", norm=norm, edgecolors="k", linewidths=0.6,
                    label=f"below 1: {int(below.sum())} of {len(lam)}")
    cb = fig.colorbar(sc, ax=ax, shrink=0.9)
    cb.set_label("non-unit eigenvalue |λ| of the (z, ẋ) block (log scale)")
    ticks = [t for t in (0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100)
             if norm.vmin <= np.log10(t) <= norm.vmax]
    cb.set_ticks(np.log10(ticks), labels=[f"{t:g}" for t in ticks])
    ax.set_xlabel("ẋ [m/s]")
    ax.set_ylabel("z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("Fig. 3.6: open-loop stability of the CPP fixed points", fontsize=10)
    return save(fig, stem)


def fig6_7(fp: pd.DataFrame, kv_thesis: float, stem) -> list:
    """(a) the embedded fixed points at the thesis' k_v in (xdot, theta, z) coloured by alpha;
    (b) every k_v in (xdot, z) coloured by k_v. Pulling-leg points (the template would need
    F_r < 0 at touchdown) are hollow."""
    fig = plt.figure(figsize=(12.5, 5.0))
    a = fig.add_subplot(1, 2, 1, projection="3d")
    b = fig.add_subplot(1, 2, 2)
    at = fp[np.isclose(fp.kv, kv_thesis)]
    pull = at.pull_at_touchdown.to_numpy() > 0.5
    lo, hi = (at.alpha_deg.min(), at.alpha_deg.max()) if len(at) else (0.0, 1.0)
    sc = a.scatter(at.xd[~pull], at.theta_deg[~pull], at.z[~pull], c=at.alpha_deg[~pull], s=8,
                   cmap="viridis", vmin=lo, vmax=hi)
    a.scatter(at.xd[pull], at.theta_deg[pull], at.z[pull], s=10, facecolors="none",
              edgecolors=plt.cm.viridis((at.alpha_deg[pull] - lo) / max(hi - lo, 1e-9)),
              linewidths=0.7)
    a.set_xlabel("ẋ [m/s]")
    a.set_ylabel("θ [deg]")
    a.set_zlabel("z [m]", labelpad=6)
    a.set_box_aspect(None, zoom=0.82)
    a.set_title(f"(a) k_v = {kv_thesis / 1000:g} kN/m: {len(at)} points, "
                f"{int(pull.sum())} pulling (hollow)", fontsize=9)
    fig.colorbar(sc, ax=a, label="α [deg]", shrink=0.6, pad=0.12)
    kvs = fp.kv.to_numpy() / 1000.0
    pull_all = fp.pull_at_touchdown.to_numpy() > 0.5
    sc2 = b.scatter(fp.xd[~pull_all], fp.z[~pull_all], c=kvs[~pull_all], s=8, cmap="plasma",
                    vmin=kvs.min(), vmax=kvs.max(), label="pushing leg")
    cmap = plt.cm.plasma
    span = max(np.ptp(kvs), 1e-9)
    b.scatter(fp.xd[pull_all], fp.z[pull_all], s=10, facecolors="none",
              edgecolors=cmap((kvs[pull_all] - kvs.min()) / span), linewidths=0.7,
              label="pulling leg at touchdown")
    fig.colorbar(sc2, ax=b, label="k_v [kN/m]")
    b.set_xlabel("ẋ [m/s]")
    b.set_ylabel("z [m]")
    b.grid(alpha=0.3)
    b.legend(fontsize=8)
    b.set_title(f"(b) every k_v: {len(fp)} points", fontsize=9)
    fig.suptitle("Fig. 6.7: the embedded fixed-point manifold")
    fig.subplots_adjust(left=0.02, right=0.97, wspace=0.25)
    return save(fig, stem)


def fig6_8(fp: pd.DataFrame, minima: pd.DataFrame, thesis_min: float, stem) -> list:
    """(a) lambda_max of the (z, xdot) block of every embedded fixed point against xdot,
    coloured by k_v, pulling-leg points hollow; (b) the smallest lambda_max per k_v, of the
    (z, xdot) block and of the full Jacobian, for each threshold M (``minima``: kv, M,
    min_zx, min_full)."""
    fig, (a, b) = figure(1, 2, figsize=(12, 4.4))
    kvs = fp.kv.to_numpy() / 1000.0
    pull = fp.pull_at_touchdown.to_numpy() > 0.5
    cmap = plt.cm.plasma
    span = max(np.ptp(kvs), 1e-9) if len(kvs) else 1.0
    sc = a.scatter(fp.xd[~pull], fp.lambda_max_zx[~pull], c=kvs[~pull], s=8, cmap="plasma",
                   vmin=kvs.min() if len(kvs) else 0, vmax=kvs.max() if len(kvs) else 1,
                   label="pushing leg")
    a.scatter(fp.xd[pull], fp.lambda_max_zx[pull], s=10, facecolors="none",
              edgecolors=cmap((kvs[pull] - (kvs.min() if len(kvs) else 0)) / span),
              linewidths=0.7, label="pulling leg at touchdown")
    fig.colorbar(sc, ax=a, label="k_v [kN/m]")
    a.axhline(1.0, color="k", lw=0.8)
    a.axhline(thesis_min, color="k", ls="--", lw=0.8, label=f"thesis min {thesis_min}")
    a.set_yscale("log")
    ticks = [t for t in (1, 1.25, 1.5, 2, 2.5, 3, 4, 5, 7, 10)
             if len(fp) and t <= max(fp.lambda_max_zx.max(), 1.1) * 1.05]
    a.set_yticks(ticks, [f"{t:g}" for t in ticks])
    a.minorticks_off()
    a.set_xlabel("ẋ [m/s]")
    a.set_ylabel(LABEL_ZX)
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    a.set_title("(a) the fixed points within the caption's M", fontsize=10)
    for k, (M, g) in enumerate(minima.groupby("M", sort=False)):
        g = g.sort_values("kv")
        a_ = 1.0 - 0.25 * k
        b.plot(g.kv / 1000.0, g.min_zx, "o-", color="tab:blue", alpha=a_,
               label=f"(z, ẋ) block, M = {M:g}")
        # hollow and larger, so that the block's curve shows where the two coincide
        b.plot(g.kv / 1000.0, g.min_full, "s", ms=8, mfc="none", color="tab:orange",
               alpha=a_, label=f"full Jacobian, M = {M:g}")
    b.axhline(thesis_min, color="k", ls="--", lw=0.8, label=f"thesis {thesis_min}")
    b.axhline(1.0, color="k", lw=0.8)
    b.set_xlabel("k_v [kN/m]")
    b.set_ylabel("smallest λ_max")
    b.legend(fontsize=7)
    b.grid(alpha=0.3)
    b.set_title("(b) the least unstable fixed point per k_v", fontsize=10)
    fig.suptitle("Fig. 6.8: the embedded fixed points are all unstable")
    return save(fig, stem)


def fig3_8(history: pd.DataFrame, x_star, stem) -> list:
    """z, xdot, theta and thetadot against stride (integer ticks), with X* dashed."""
    from matplotlib.ticker import MaxNLocator

    fig, axes = figure(4, 1, figsize=(6.5, 7), sharex=True)
    cols = (("z", "z [m]", 1.0), ("xd", "ẋ [m/s]", 1.0), ("theta", "θ [deg]", 180 / np.pi),
            ("thetadot", "θ̇ [deg/s]", 180 / np.pi))
    for ax, (col, label, scale), ref in zip(axes, cols, x_star):
        ax.plot(history.stride, history[col] * scale, "o-", ms=3)
        ax.axhline(ref * scale, color="red", ls="--")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("stride")
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_title("Fig. 3.8: closed loop under PD + LQR; dashed: X*")
    return save(fig, stem)


def fig3_9(frame: pd.DataFrame, cases: dict, x_star, paths: dict, stem) -> list:
    """Stable initial (xdot, z) shaded, with example apex paths dashed, one panel per case,
    all on the same axes, with a legend."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    names = sorted(cases)
    fig, axes = figure(1, len(names), figsize=(5 * len(names), 4.4), squeeze=False,
                       sharex=True, sharey=True)
    xlim = (frame.xd0.min(), frame.xd0.max())
    ylim = (frame.z0.min(), frame.z0.max())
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
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_xlabel("initial ẋ [m/s]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("initial z [m]")
    handles = [Patch(color="tab:green", alpha=0.5, label="stable after the run"),
               Line2D([], [], color="k", ls="--", marker=".", label="example apex paths"),
               Line2D([], [], color="r", marker="x", ls="none", mew=2, label="X*")]
    axes[0][-1].legend(handles=handles, fontsize=8, loc="upper right")
    fig.suptitle("Fig. 3.9: basins of attraction of the gait controller")
    return save(fig, stem)
