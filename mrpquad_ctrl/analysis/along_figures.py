"""Figures of the along-reference analysis: the Floquet multipliers against the unit circle
and the frozen-time margins against time (through :mod:`mrpquad_ctrl.plots`, whose figures
carry their own Agg canvas; matplotlib itself is not imported here).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .along import AlongLinearization
from .along_margins import MarginsAlong
from .common import INPUT_CHANNELS

__all__ = ["margins_along_figure", "multiplier_figure", "write_along_figures"]


def _circle(ax) -> None:
    from .. import plots

    th = np.linspace(0.0, 2.0 * math.pi, 361)
    ax.plot(np.cos(th), np.sin(th), label="unit circle", **plots.REF_STYLE)
    ax.axhline(0.0, color="0.8", lw=0.6)
    ax.axvline(0.0, color="0.8", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("Re (dimensionless)")
    ax.set_ylabel("Im (dimensionless)")


def multiplier_figure(lin: AlongLinearization, resolved: np.ndarray | None = None):
    """(a) the Floquet multipliers, (b) their per-sample roots ``mu^(1/N)``, each against the
    unit circle (a multiplier outside it: the orbit is unstable).

    Parameters
    ----------
    lin : AlongLinearization
        A periodic linearization.
    resolved : (n,) bool ndarray, optional
        Which multipliers are above the product's round-off level (others drawn hollow).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import plots

    lg = lin.log_multipliers()
    if resolved is None:
        resolved = np.ones(lg.size, dtype=bool)
    fig = plots.new_figure(9.0, 4.4)
    axes = fig.subplots(1, 2)
    mu = lin.multipliers()
    fin = np.isfinite(mu)
    rad = float(np.exp(lg.real.max())) if lg.real.max() < 709 else math.inf
    title_a = (f"multipliers over T = {lin.period:g} s (max |mu| = {rad:.3g})"
               if math.isfinite(rad) else
               f"multipliers over T = {lin.period:g} s (max |mu| = e^{lg.real.max():.0f})")
    for k, (ax, vals, title) in enumerate((
            (axes[0], mu, title_a),
            (axes[1], lin.per_sample_factors(),
             f"per-sample roots mu^(1/N), N = {lin.t.size}"))):
        _circle(ax)
        st = plots.signal_style(k)
        ok = np.isfinite(vals)
        ax.plot(vals.real[ok & resolved], vals.imag[ok & resolved], "o", color=st["color"],
                ms=6, label="multipliers" if k == 0 else "roots")
        if np.any(ok & ~resolved):
            ax.plot(vals.real[ok & ~resolved], vals.imag[ok & ~resolved], "o",
                    mfc="none", color=st["color"], ms=6, label="below round-off")
        if k == 0 and not np.all(fin):
            ax.text(0.02, 0.02, f"{int((~fin).sum())} multiplier(s) overflow (|mu| > 1e308)",
                    transform=ax.transAxes, fontsize=9)
        plots.panel_title(ax, k, title)
        ax.legend(fontsize=9, loc="upper right")
    return fig


def margins_along_figure(lin: AlongLinearization, ma: MarginsAlong):
    """(a) frozen-time balanced disk gain margin per plant-input loop, (b) delay margin in
    samples, (c) spectral radius of the frozen transition, against time; the thinnest point
    marked.

    Parameters
    ----------
    lin : AlongLinearization
    ma : MarginsAlong

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import plots

    fig = plots.new_figure(8.0, 8.0)
    axes = fig.subplots(3, 1, sharex=True)
    for k, ch in enumerate(INPUT_CHANNELS):
        st = plots.signal_style(k)
        axes[0].plot(ma.t, ma.disk_gm_db[ch], label=ch, **st)
        axes[1].plot(ma.t, ma.delay_margin_samples[ch], label=ch, **st)
    axes[2].plot(ma.t, ma.frozen_radius, label="spectral radius of the frozen Phi_k",
                 **plots.signal_style(0))
    axes[2].axhline(1.0, label="1 (frozen loop unstable above)", **plots.REF_STYLE)
    th = ma.thinnest
    if th.get("channel") is not None:
        axes[0].plot([th["t"]], [th["disk_gm_db"]], "kv", ms=9,
                     label=f"thinnest: {th['disk_gm_db']:.2f} dB ({th['channel']}) "
                           f"at t = {th['t']:.3g} s")
    else:
        for ax in axes:
            ax.axvline(th["t"], color="k", lw=1.0,
                       label=f"first frozen-unstable sample, t = {th['t']:.3g} s")
    plots.panel_title(axes[0], 0, "balanced disk gain margin (dB), loops broken at the "
                                  "plant input")
    plots.panel_title(axes[1], 1, f"delay margin (samples of dt = {lin.dt:g} s)")
    plots.panel_title(axes[2], 2, "stability of the frozen sampled loop")
    axes[0].set_ylabel("disk gain margin (dB)")
    axes[1].set_ylabel("delay margin (samples)")
    axes[2].set_ylabel("spectral radius (dimensionless)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=9, loc="best")
    return fig


def write_along_figures(lin: AlongLinearization, ma: MarginsAlong | None, out: Path,
                        resolved: np.ndarray | None = None) -> list[str]:
    """``multipliers.png`` (periodic runs) and ``margins_along.png`` into ``out``.

    Parameters
    ----------
    lin : AlongLinearization
    ma : MarginsAlong or None
        Frozen-time margins (no margin figure when None).
    out : Path
        Existing folder.
    resolved : ndarray of bool, optional
        As :func:`multiplier_figure`.

    Returns
    -------
    list of str
        File names written.
    """
    from .. import plots

    names = []
    if lin.period is not None:
        plots.save_figure(multiplier_figure(lin, resolved), Path(out) / "multipliers.png")
        names.append("multipliers.png")
    if ma is not None:
        plots.save_figure(margins_along_figure(lin, ma), Path(out) / "margins_along.png")
        names.append("margins_along.png")
    return names


def _axis_label(name: str) -> str:
    return {"mass_ratio": "mass ratio (plant / controller)",
            "inertia_ratio": "inertia ratio (plant / controller)",
            "tau_m": "rotor time constant (s)",
            "delay": "computation delay (samples)"}.get(name, name)


def robust_map_figure(grid, x: str, y: str):
    """The robust-stability map: the worst balanced disk gain margin (hover; the largest
    Floquet radius along a reference) over the other uncertain parameters, on the ``x, y``
    plane; points without a stable loop marked with a cross, the worst point with a star.

    Parameters
    ----------
    grid : RobustGrid
        :func:`~.robust.robust_grid`'s result.
    x, y : str
        Two of its varying parameters.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .. import plots

    field = "radius" if grid.reference != "hover" else "disk_gm_db"
    xs, ys, Z = grid.map(x, y, field)
    fig = plots.new_figure(6.5, 5.0)
    ax = fig.subplots()
    bad = ~np.isfinite(Z) | ((Z >= 1.0) if field == "radius" else np.zeros_like(Z, bool))
    shown = np.where(bad, np.nan, Z)
    mesh = ax.pcolormesh(xs, ys, shown, shading="nearest", cmap="viridis")
    cb = fig.colorbar(mesh, ax=ax)
    cb.set_label("worst disk gain margin (dB)" if field == "disk_gm_db"
                 else "largest |Floquet multiplier| (dimensionless)")
    yy, xx = np.nonzero(bad)
    if yy.size:
        ax.plot(xs[xx], ys[yy], "x", color="#D55E00", ms=8, mew=2,
                label="unstable or no equilibrium")
    w = grid.worst()
    ax.plot([w.values[x]], [w.values[y]], "*", color="black", ms=14,
            label=f"worst point: {_axis_label(x)} = {w.values[x]:.3g}, "
                  f"{_axis_label(y)} = {w.values[y]:.3g}")
    ax.set_xlabel(_axis_label(x))
    ax.set_ylabel(_axis_label(y))
    plots.panel_title(ax, 0, f"robust stability map ({grid.reference}, dt = {grid.dt:g} s)")
    ax.legend(fontsize=9, loc="upper right")
    return fig
