"""The paper's three figures (Section VI) drawn from simulation results, written as PNG.

* :func:`fig1_path` -- Fig. 1, the 3-D path of the vehicle and the reference.
* :func:`fig2_errors` -- Fig. 2, |p~| and |theta~| with the switching level 1 + delta.
* :func:`fig3_saturation` -- Fig. 3, the saturation terms of u_p: sigma_p(k_p(p~ + v~))
  and sigma_v(k_v v~) with the levels +-M.

``draw_fig1`` ... ``draw_fig3`` return the :class:`~matplotlib.figure.Figure` instead of
writing it. The house style shared with :mod:`.analysis.figures` lives here too:
:data:`DPI` (150), the Okabe-Ito colour-blind safe :data:`PALETTE` cycled together with
:data:`LINESTYLES` (:func:`signal_style`: every signal of a plot differs in colour *and* line
style), :func:`panel_title` (one letter per panel, never repeated), :func:`new_figure` and
:func:`save_figure`. Every text is at least :data:`MIN_FONT_PT` points at the saved size.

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

__all__ = [
    "DPI",
    "PALETTE",
    "draw_fig1",
    "draw_fig2",
    "draw_fig3",
    "draw_rotor_speeds",
    "fig1_path",
    "fig2_errors",
    "fig3_saturation",
    "fig4_rotor_speeds",
    "new_figure",
    "panel_title",
    "save_figure",
    "signal_style",
]

#: Resolution (dots per inch) of every saved figure.
DPI = 150
#: Smallest font size (pt) of any text at the saved size.
MIN_FONT_PT = 9.0
#: Okabe-Ito colour-blind safe palette (black and yellow left out: black is kept for
#: reference lines, yellow is too light on white).
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
#: Line styles cycled together with :data:`PALETTE` (``":"`` is kept for second runs).
LINESTYLES = ("-", "--", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)), (0, (1, 1, 3, 1)))
#: Style of a reference / level line (kept apart from every signal style).
REF_STYLE = {"color": "black", "ls": ":", "lw": 1.0}
_COMP = ("x", "y", "z")


def signal_style(k: int, second: bool = False) -> dict:
    """Colour and line style of the ``k``-th signal of a multi-signal plot.

    Parameters
    ----------
    k : int
        Index of the signal; colour and line style both change with ``k``.
    second : bool
        Style of the signal's second run (e.g. the sampled one next to the continuous one):
        same colour, a dotted style that no first run uses.

    Returns
    -------
    dict
        ``color`` and ``ls`` keywords for :meth:`matplotlib.axes.Axes.plot`.
    """
    color = PALETTE[k % len(PALETTE)]
    if second:
        return {"color": color, "ls": (0, (1, 1.5)), "lw": 1.6}
    return {"color": color, "ls": LINESTYLES[k % len(LINESTYLES)], "lw": 1.6}


def panel_title(ax, k: int, text: str) -> None:
    """Title ``"(a) text"`` with the ``k``-th letter (every panel of a figure its own).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    k : int
        Its index (0 -> a).
    text : str
        The title.
    """
    ax.set_title(f"({chr(ord('a') + k)}) {text}", fontsize=10)


def new_figure(w: float, h: float) -> Figure:
    """A constrained-layout :class:`Figure` at :data:`DPI` with its own Agg canvas.

    Parameters
    ----------
    w, h : float
        Size in inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path) -> Path:
    """Write ``fig`` as PNG at :data:`DPI` (parent folders are created).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path

    Returns
    -------
    Path
        The written file.
    """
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
        ax.axvline(ev.t, color="0.45", lw=0.8, ls=(0, (2, 3)),
                   label="MRP-set jump (time, s)" if k == 0 else None, **kw)


def draw_fig1(res, res_second=None, labels: tuple[str, str] | None = None) -> Figure:
    """Fig. 1 as a :class:`Figure`: 3-D path of the vehicle (solid) and the reference (dashed).

    Start and end markers are drawn on top of the paths (``computed_zorder`` off) and are in
    the legend; at most five ticks per horizontal axis keep the tick labels apart.

    Parameters
    ----------
    res : SimResult
    res_second : SimResult, optional
        A second run of the same reference, overlaid in the second colour and line style.
    labels : (str, str), optional
        Legend names of ``res`` and ``res_second`` (default: the kind of run).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.ticker import MaxNLocator

    fig = new_figure(7.0, 6.2)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    p = res.x[:, 0:3]
    pd = res.ref[:, 0:3]
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=PALETTE[0], ls="-", lw=2.2, zorder=1,
            label=f"vehicle $p$ (m), {labels[0] if labels else _label(res)}")
    if res_second is not None:
        p2 = res_second.x[:, 0:3]
        ax.plot(p2[:, 0], p2[:, 1], p2[:, 2], **signal_style(1), zorder=1,
                label=f"vehicle $p$ (m), {labels[1] if labels else _label(res_second)}")
        p = np.vstack([p, p2])  # the box below holds both paths
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], color="black", ls="--", lw=1.0, zorder=2,
            label="reference $p_d$ (m)")
    mk = {"depthshade": False, "edgecolors": "black", "linewidths": 0.8}
    ax.scatter(*p[0], color=PALETTE[2], s=70, marker="o", zorder=10, **mk,
               label=f"start $p(0)$ = ({p[0, 0]:g}, {p[0, 1]:g}, {p[0, 2]:g}) m")
    p_end = res.x[-1, 0:3]
    ax.scatter(*p_end, color=PALETTE[1], s=70, marker="s", zorder=11, **mk,
               label=f"end $p$ at t = {res.t[-1]:g} s")
    ax.scatter(*pd[0], color="black", s=60, marker="x", zorder=12, depthshade=False,
               linewidths=1.5,
               label=f"reference $p_d(0)$ = ({pd[0, 0]:g}, {pd[0, 1]:g}, {pd[0, 2]:g}) m")
    ax.set_xlabel("x (m)", labelpad=8)
    ax.set_ylabel("y (m)", labelpad=8)
    ax.set_zlabel("z (m)", labelpad=6)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.tick_params(labelsize=9)
    lo = np.minimum(p.min(axis=0), pd.min(axis=0))
    hi = np.maximum(p.max(axis=0), pd.max(axis=0))
    ax.set_box_aspect(np.maximum(hi - lo, 0.2 * np.max(hi - lo)))
    ax.set_title("Fig. 1 — trajectory tracking, 3-D path", fontsize=11)
    ax.legend(loc="upper left", fontsize=9, framealpha=0.9)
    return fig


def fig1_path(res, path, res_second=None, labels: tuple[str, str] | None = None) -> Path:
    """Fig. 1 (:func:`draw_fig1`) written as PNG.

    Parameters
    ----------
    res : SimResult
    path : str or Path
        PNG file to write (parent folders are created).
    res_second, labels
        As :func:`draw_fig1`.

    Returns
    -------
    Path
        The written file.
    """
    return save_figure(draw_fig1(res, res_second, labels), path)


def draw_fig2(res, res_sampled=None, params: ControllerParams | None = None,
              zoom: float | None = 10.0, labels: tuple[str, str] | None = None) -> Figure:
    """Fig. 2 as a :class:`Figure` (see :func:`fig2_errors`).

    Parameters
    ----------
    res, res_sampled, params, zoom, labels
        As :func:`fig2_errors`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    prm = params or ControllerParams()
    names = labels or (_label(res), None if res_sampled is None else _label(res_sampled))
    runs = [(res, signal_style(0), names[0])]
    if res_sampled is not None:
        runs.append((res_sampled, signal_style(1), names[1]))
    t_end = max(r.t[-1] for r, _, _ in runs)
    fig = new_figure(11.0, 7.5)
    axes = fig.subplots(2, 2, squeeze=False)
    level = 1.0 + prm.delta
    for row in range(2):
        a, b = axes[row]
        for r, sty, name in runs:
            ep = np.linalg.norm(r.diag("p_err"), axis=1)
            et = np.linalg.norm(r.diag("theta_err"), axis=1)
            if row == 1:  # keep exact zeros off a log axis
                ep, et = np.maximum(ep, 1e-16), np.maximum(et, 1e-16)
            a.plot(r.t, ep, **sty, label=name)
            b.plot(r.t, et, **sty, label=name)
        b.axhline(level, **REF_STYLE, label=f"switching level 1 + δ = {level:g} (dimensionless)")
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
            panel_title(a, 0, f"position error norm{sfx}")
            panel_title(b, 1, f"MRP attitude error norm{sfx}")
            a.legend(fontsize=9)
            b.legend(fontsize=9, loc="center right")
        else:
            for ax in (a, b):
                ax.set_yscale("log")
                ax.set_xlim(0.0, t_end)
            panel_title(a, 2, "position error norm, whole run (log scale)")
            panel_title(b, 3, "MRP attitude error norm, whole run (log scale)")
    fig.suptitle("Fig. 2 — position and MRP error norms during trajectory tracking",
                 fontsize=11)
    return fig


def fig2_errors(res, path, res_sampled=None, params: ControllerParams | None = None,
                zoom: float | None = 10.0, labels: tuple[str, str] | None = None) -> Path:
    """Fig. 2: position error norm |p~| (m) and MRP error norm |theta~|, written as PNG.

    Top row (a, b): linear axes over the first ``zoom`` seconds (the transient the paper's
    figure shows); bottom row (c, d): log axes over the whole run, where the asymptotic
    convergence and the difference between the continuous and the sampled-data runs are
    visible. The switching level 1 + delta of the jump set (35d) is dotted black; jumps of
    ``res`` are grey dashed verticals.

    Parameters
    ----------
    res : SimResult
        Main run (normally the continuous one).
    path : str or Path
        PNG file to write.
    res_sampled : SimResult, optional
        Second run drawn in the second colour and line style (normally the sampled one).
    params : ControllerParams, optional
        Gives delta for the switching level 1 + delta (paper's 0.06 if omitted).
    zoom : float or None
        Time span (s) of the top row; None for the whole run.
    labels : (str, str), optional
        Legend names of ``res`` and ``res_sampled`` (default: the kind of run).

    Returns
    -------
    Path
    """
    return save_figure(draw_fig2(res, res_sampled, params, zoom, labels), path)


def draw_fig3(res, params: ControllerParams | None = None,
              zoom: float | None = 10.0) -> Figure:
    """Fig. 3 as a :class:`Figure` (see :func:`fig3_saturation`).

    Parameters
    ----------
    res, params, zoom
        As :func:`fig3_saturation`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    prm = params or ControllerParams()
    fig = new_figure(11.0, 7.5 if zoom else 4.2)
    axes = fig.subplots(2 if zoom else 1, 2, squeeze=False)
    panels = (("sat_p", prm.M_p, r"$\sigma_p(k_p(\tilde p+\tilde v))$", "M_p"),
              ("sat_v", prm.M_v, r"$\sigma_v(k_v\tilde v)$", "M_v"))
    # legends where the traces are not: sigma_p starts at -M_p, sigma_v peaks positive
    legend_loc = ("upper right", "lower right")
    for row in range(axes.shape[0]):
        for col, (ax, (name, M, sym, mname)) in enumerate(zip(axes[row], panels)):
            s = res.diag(name)
            for i in range(3):
                ax.plot(res.t, s[:, i], **signal_style(i), label=f"{_COMP[i]} (m/s²)")
            ax.axhline(M, **REF_STYLE, label=f"$\\pm {mname}$ = ±{M:g} m/s²")
            ax.axhline(-M, **REF_STYLE)
            ax.set_ylim(-1.15 * M, 1.15 * M)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"{sym} (m/s²)")
            ax.grid(True, alpha=0.3)
            ax.set_xlim(0.0, min(zoom, res.t[-1]) if row == 1 else res.t[-1])
            sfx = f", first {zoom:g} s" if row == 1 else ", whole run"
            panel_title(ax, 2 * row + col, sym + sfx)
            if row == 0:
                ax.legend(fontsize=9, ncol=2, loc=legend_loc[col])
    fig.suptitle(f"Fig. 3 — saturation terms of $u_p$ during trajectory tracking, "
                 f"{_label(res)} run", fontsize=11)
    return fig


def fig3_saturation(res, path, params: ControllerParams | None = None,
                    zoom: float | None = 10.0) -> Path:
    """Fig. 3: saturation terms of u_p, sigma_p(k_p(p~ + v~)) and sigma_v(k_v v~), as PNG.

    The paper's label of (a) drops k_p; the plotted term is the one in the law (16), whose
    argument is k_p (p~ + v~). Three components each, with the levels +-M_p, +-M_v dotted.
    Top row (a, b): the whole run; bottom row (c, d): the first ``zoom`` seconds.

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
    return save_figure(draw_fig3(res, params, zoom), path)


def draw_rotor_speeds(runs, omega_max: float) -> Figure:
    """Rotor speeds of realistic-plant runs against their limit, one panel per run.

    Parameters
    ----------
    runs : sequence of (str, SimResult)
        Panel name and a run of the realistic plant (rotor speeds ``res.x[:, 13:17]``).
    omega_max : float
        Rotor speed limit (rad/s), drawn as a dotted black line.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(11.0, 3.6 * len(runs))
    axes = fig.subplots(len(runs), 1, squeeze=False)[:, 0]
    for k, (ax, (name, res)) in enumerate(zip(axes, runs)):
        for i in range(4):
            ax.plot(res.t, res.x[:, 13 + i], **signal_style(i), label=f"rotor {i + 1} (rad/s)")
        ax.axhline(omega_max, **REF_STYLE, label=f"limit ω_max = {omega_max:.4g} rad/s")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("rotor speed ω (rad/s)")
        ax.set_xlim(0.0, res.t[-1])
        ax.set_ylim(0.0, 1.1 * omega_max)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=9, ncol=5, loc="lower right")
        panel_title(ax, k, f"rotor speeds, {name}")
    fig.suptitle("Rotor speeds of the realistic plant against their limit", fontsize=11)
    return fig


def fig4_rotor_speeds(runs, path, omega_max: float) -> Path:
    """:func:`draw_rotor_speeds` written as PNG.

    Parameters
    ----------
    runs, omega_max
        As :func:`draw_rotor_speeds`.
    path : str or Path

    Returns
    -------
    Path
    """
    return save_figure(draw_rotor_speeds(runs, omega_max), path)
