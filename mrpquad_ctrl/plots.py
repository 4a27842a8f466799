"""The paper's three figures (Section VI) drawn from simulation results, written as PNG.

* :func:`fig1_path` -- Fig. 1, the 3-D path of the vehicle and the reference.
* :func:`fig2_errors` -- Fig. 2, (a) |p~| and (b) |theta~| with the switching level 1 + delta.
* :func:`fig3_saturation` -- Fig. 3, the saturation terms of u_p: (a) sigma_p(k_p(p~ + v~))
  and (b) sigma_v(k_v v~) with the levels +-M.

The figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas attached
explicitly, so no pyplot global state (current figure, backend switching, open-figure
registry) is touched; the functions are safe in scripts, tests and threads.

Layout choice: the paper's panels sit left to right over the whole run, but everything of
interest happens in the first seconds (the attitude error converges in about 1 s, the
saturations are left after about 3 s). So Fig. 2 shows the first ``zoom`` seconds (default
10 s) on linear axes on top and the whole run on log axes below (where the asymptotic
convergence and the continuous / sampled-data difference are visible); Fig. 3 shows the whole
run on top and the first ``zoom`` seconds below (``zoom=None`` omits that row). Units:
sigma_p and sigma_v are accelerations (m/s^2) since they enter u_p (eq 16) next to g e3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .params import ControllerParams

__all__ = ["fig1_path", "fig2_errors", "fig3_saturation"]

DPI = 120
_COMP = ("x", "y", "z")
_COLORS = ("tab:red", "tab:green", "tab:blue")


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _label(res) -> str:
    if res.kind == "sampled" and res.dt:
        return f"sampled ({1.0 / res.dt:g} Hz ZOH)"
    return "continuous (hybrid)"


def _jump_lines(ax, res, **kw) -> None:
    for k, ev in enumerate(res.jumps):
        ax.axvline(ev.t, color="0.4", lw=0.8, ls=":", label="MRP-set jump" if k == 0 else None,
                   **kw)


def fig1_path(res, path) -> Path:
    """Fig. 1: 3-D path of the vehicle (solid) and the reference p_d (dashed).

    Parameters
    ----------
    res : SimResult
    path : str or Path
        PNG file to write (parent folders are created).

    Returns
    -------
    Path
        The written file.
    """
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot(projection="3d")
    p = res.x[:, 0:3]
    pd = res.ref[:, 0:3]
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=2.2, alpha=0.8,
            label=f"vehicle $p$, {_label(res)}")
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], "k--", lw=1.0, label="reference $p_d$")
    ax.scatter(*p[0], color="tab:green", s=40, marker="o", depthshade=False,
               label=f"start ({p[0, 0]:g}, {p[0, 1]:g}, {p[0, 2]:g}) m")
    ax.scatter(*p[-1], color="tab:red", s=30, marker="s", depthshade=False,
               label=f"end (t = {res.t[-1]:g} s)")
    ax.scatter(*pd[0], color="k", s=50, marker="x", depthshade=False,
               label=f"reference at t = 0 ({pd[0, 0]:g}, {pd[0, 1]:g}, {pd[0, 2]:g}) m")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    lo = np.minimum(p.min(axis=0), pd.min(axis=0))
    hi = np.maximum(p.max(axis=0), pd.max(axis=0))
    ax.set_box_aspect(np.maximum(hi - lo, 0.2 * np.max(hi - lo)))
    ax.set_title("Fig. 1 — trajectory tracking, 3-D path")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def fig2_errors(res, path, res_sampled=None, params: ControllerParams | None = None,
                zoom: float | None = 10.0) -> Path:
    """Fig. 2: (a) position error norm |p~| (m), (b) MRP error norm |theta~|.

    Top row: linear axes over the first ``zoom`` seconds (the transient the paper's figure
    shows); bottom row: log axes over the whole run, where the asymptotic convergence and the
    difference between the continuous and the sampled-data runs are visible. The switching
    level 1 + delta of the jump set (35d) is dashed; jumps of ``res`` are dotted verticals.

    Parameters
    ----------
    res : SimResult
        Main run (normally the continuous one).
    path : str or Path
        PNG file to write.
    res_sampled : SimResult, optional
        Second run drawn dashed on the same axes (normally the sampled one).
    params : ControllerParams, optional
        Gives delta for the switching level 1 + delta (paper's 0.06 if omitted).
    zoom : float or None
        Time span (s) of the top row; None for the whole run.

    Returns
    -------
    Path
    """
    prm = params or ControllerParams()
    runs = [(res, "-", 1.8)] + ([(res_sampled, "--", 1.2)] if res_sampled is not None else [])
    t_end = max(r.t[-1] for r, _, _ in runs)
    fig = _figure(11.0, 7.0)
    axes = fig.subplots(2, 2, squeeze=False)
    level = 1.0 + prm.delta
    for row in range(2):
        a, b = axes[row]
        for r, ls, lw in runs:
            ep = np.linalg.norm(r.diag("p_err"), axis=1)
            et = np.linalg.norm(r.diag("theta_err"), axis=1)
            if row == 1:  # keep exact zeros off a log axis
                ep, et = np.maximum(ep, 1e-16), np.maximum(et, 1e-16)
            a.plot(r.t, ep, ls=ls, lw=lw, label=_label(r))
            b.plot(r.t, et, ls=ls, lw=lw, label=_label(r))
        b.axhline(level, color="tab:red", ls="--", lw=1.0,
                  label=f"switching level 1 + δ = {level:g}")
        _jump_lines(a, res)
        _jump_lines(b, res)
        a.set_ylabel(r"$\|\tilde p\|$ (m)")
        b.set_ylabel(r"$\|\tilde\vartheta\|$ (dimensionless)")
        for ax in (a, b):
            ax.set_xlabel("t (s)")
            ax.grid(True, which="major", alpha=0.3)
        if row == 0:
            span = min(zoom, t_end) if zoom else t_end
            for ax in (a, b):
                ax.set_xlim(0.0, span)
                ax.set_ylim(bottom=0.0)
            b.set_ylim(0.0, 1.15 * level)
            sfx = f", first {span:g} s" if span < t_end else ""
            a.set_title(f"(a) position error norm{sfx}")
            b.set_title(f"(b) MRP attitude error norm{sfx}")
            a.legend(fontsize=8)
            b.legend(fontsize=8, loc="center right")
        else:
            for ax in (a, b):
                ax.set_yscale("log")
                ax.set_xlim(0.0, t_end)
            a.set_title("(a) position error norm, whole run (log scale)")
            b.set_title("(b) MRP attitude error norm, whole run (log scale)")
    fig.suptitle("Fig. 2 — position and MRP error norms during trajectory tracking")
    return _save(fig, path)


def fig3_saturation(res, path, params: ControllerParams | None = None,
                    zoom: float | None = 10.0) -> Path:
    """Fig. 3: saturation terms of u_p, (a) sigma_p(k_p(p~ + v~)), (b) sigma_v(k_v v~).

    The paper's label of (a) drops k_p; the plotted term is the one in the law (16), whose
    argument is k_p (p~ + v~). Three components each, with the levels +-M_p, +-M_v dashed.

    Parameters
    ----------
    res : SimResult
    path : str or Path
    params : ControllerParams, optional
        Gives M_p, M_v (paper's 1, 1 if omitted).
    zoom : float or None
        Length (s) of the zoom row; None for no zoom row.

    Returns
    -------
    Path
    """
    prm = params or ControllerParams()
    fig = _figure(11.0, 7.0 if zoom else 4.0)
    axes = fig.subplots(2 if zoom else 1, 2, squeeze=False)
    panels = (("sat_p", prm.M_p, r"$\sigma_p(k_p(\tilde p+\tilde v))$",
               "(a) $\\sigma_p(k_p(\\tilde p+\\tilde v))$", "M_p"),
              ("sat_v", prm.M_v, r"$\sigma_v(k_v\tilde v)$",
               "(b) $\\sigma_v(k_v\\tilde v)$", "M_v"))
    for row in range(axes.shape[0]):
        for ax, (name, M, ylab, title, mname) in zip(axes[row], panels):
            s = res.diag(name)
            for i in range(3):
                ax.plot(res.t, s[:, i], color=_COLORS[i], lw=1.4, label=_COMP[i])
            ax.axhline(M, color="k", ls="--", lw=0.9, label=f"±{mname} = ±{M:g}")
            ax.axhline(-M, color="k", ls="--", lw=0.9)
            ax.set_ylim(-1.15 * M, 1.15 * M)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"{ylab} (m/s²)")
            ax.grid(True, alpha=0.3)
            ax.set_xlim(0.0, min(zoom, res.t[-1]) if row == 1 else res.t[-1])
            sfx = f" — first {zoom:g} s" if row == 1 else ""
            ax.set_title(title + sfx)
            if row == 0:
                ax.legend(fontsize=8, ncol=4, loc="lower right")
    fig.suptitle(f"Fig. 3 — saturation terms of $u_p$ during trajectory tracking, "
                 f"{_label(res)} run")
    return _save(fig, path)
