"""``mrpquad linearize``: the gain-analysis report (markdown, JSON, figures) of :mod:`.analysis`.

Files written to ``--out DIR``:

``report.md``
    Trim, pole table, margin tables (continuous and sampled side by side), multi-loop disk
    margins, sweep tables, and notes on conventions.
``report.json``
    :meth:`mrpquad_ctrl.analysis.HoverAnalysis.to_dict` plus ``sweeps``; strict JSON (no NaN
    or infinity: ``null``). Keys used by other tools: ``trim``, ``poles`` (list of
    ``[re, im]``), ``margins`` (per channel: ``gm_db``, ``pm_deg``, ``disk_gm_db``,
    ``disk_pm_deg``, ``delay_margin_s``, ``wgc`` ...).
``bode_<channel>.png``
    Bode plot of every broken loop (continuous and, if computed, sampled).
``nyquist_input.png``, ``nyquist_output.png``
    Nyquist plots of the plant-input and plant-output loops.
``disk_margins.png``
    Balanced disk margin (as a gain margin in dB) against frequency, per channel.
``poles.png``
    Closed-loop pole map by dynamics group (s plane; sampled poles as s = ln(z)/dt).
``sweep_<name>.png``
    Sensitivity studies (with ``--sweeps``).

Figures use matplotlib's Agg backend (``matplotlib.use("Agg")``), set before pyplot is
imported, because python-control's ``bode_plot`` and ``nyquist_plot`` draw with pyplot.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .analysis import (
    INPUT_CHANNELS,
    OUTPUT_CHANNELS,
    SWEEP_DEFAULTS,
    HoverAnalysis,
    analyze_hover,
    input_loop,
    output_loop,
    sensitivity_sweeps,
)
from .errors import MRPQuadError
from .params import ControllerParams

__all__ = [
    "LinearizeInputError",
    "add_linearize_parser",
    "build_report",
    "render_markdown",
    "run_linearize",
    "sweep_grids",
    "write_figures",
    "write_report",
]

#: Sweep grids are spread over these ranges when ``--sweep-points N`` is given.
SWEEP_RANGES: dict[str, tuple[float, float, str]] = {
    "mass_ratio": (0.7, 1.3, "lin"),
    "inertia_ratio": (0.5, 1.5, "lin"),
    "k_theta": (10.0, 400.0, "log"),
    "k_omega": (0.001, 0.1, "log"),
}


class LinearizeInputError(MRPQuadError):
    """A bad command-line value of ``mrpquad linearize`` (exit code 2)."""


# ------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------


def add_linearize_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``linearize`` sub-command (handler :func:`run_linearize`).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``ArgumentParser.add_subparsers``.

    Returns
    -------
    argparse.ArgumentParser
        The new sub-parser.
    """
    p = subparsers.add_parser(
        "linearize", help="trim at hover, linearize, stability margins report",
        description="Trim the closed loop (controller + plant + hover reference) with "
                    "ct.find_operating_point, linearize it, break every loop at the plant "
                    "input and output and write report.md, report.json and figures.")
    p.add_argument("--out", type=Path, default=Path("linearize_out"), metavar="DIR",
                   help="output folder (default: linearize_out)")
    p.add_argument("--position", type=float, nargs=3, default=(0.0, 0.0, 1.0),
                   metavar=("X", "Y", "Z"), help="hover point in m (default: 0 0 1)")
    p.add_argument("--yaw", type=float, default=0.0, metavar="RAD",
                   help="reference yaw in rad (default: 0)")
    p.add_argument("--climb-rate", type=float, default=0.0, metavar="M/S",
                   help="constant vertical reference velocity in m/s (default: 0)")
    p.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="controller sampling period of the sampled-data loop (default: 0.01)")
    p.add_argument("--continuous-only", "--no-sampled", dest="no_sampled",
                   action="store_true", help="skip the sampled-data (ZOH) analysis")
    p.add_argument("--computation-delay", action="store_true",
                   help="add a one-sample computational delay to the sampled loop")
    p.add_argument("--plant-mass-ratio", type=float, default=1.0, metavar="R",
                   help="plant mass / controller mass (default: 1)")
    p.add_argument("--plant-inertia-ratio", type=float, default=1.0, metavar="R",
                   help="plant inertia / controller inertia, all axes (default: 1)")
    p.add_argument("--sweeps", action="store_true",
                   help="run the sensitivity studies (mass +-30 %%, inertia +-50 %%, k_theta, "
                        "k_omega)")
    p.add_argument("--sweep-points", type=int, default=None, metavar="N",
                   help="points per sweep, spread over each range (default: the built-in "
                        "grids, 10-15 points each)")
    p.add_argument("--no-figures", action="store_true", help="write report.md/json only")
    p.set_defaults(func=run_linearize)
    return p


def _finite(name: str, x: float, positive: bool = False) -> float:
    if not math.isfinite(x) or (positive and x <= 0.0):
        what = "a finite number > 0" if positive else "a finite number"
        raise LinearizeInputError(f"{name} must be {what}, got {x!r}")
    return float(x)


def sweep_grids(points: int | None) -> dict[str, tuple[float, ...]]:
    """Sweep grids: the defaults, or ``points`` values spread over :data:`SWEEP_RANGES`."""
    if points is None:
        return dict(SWEEP_DEFAULTS)
    if points < 2:
        raise LinearizeInputError(f"--sweep-points must be >= 2, got {points}")
    out = {}
    for name, (lo, hi, kind) in SWEEP_RANGES.items():
        vals = np.linspace(lo, hi, points) if kind == "lin" else np.geomspace(lo, hi, points)
        out[name] = tuple(float(v) for v in vals)
    return out


def run_linearize(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad linearize``.

    Returns
    -------
    int
        0 on success, 1 if the output cannot be written. Bad input (non-finite numbers, no
        hover trim) raises a :class:`ValueError` subclass, which ``mrpquad_ctrl.cli.main``
        reports as a one-line message with exit code 2.
    """
    from mrpquad_models import quadrotor_iosys

    position = tuple(_finite("--position", float(v)) for v in args.position)
    yaw = _finite("--yaw", args.yaw)
    climb = _finite("--climb-rate", args.climb_rate)
    dt = _finite("--dt", args.dt, positive=True)
    mr = _finite("--plant-mass-ratio", args.plant_mass_ratio, positive=True)
    ir = _finite("--plant-inertia-ratio", args.plant_inertia_ratio, positive=True)
    grids = sweep_grids(args.sweep_points) if args.sweeps else None
    prm = ControllerParams()
    plant = quadrotor_iosys(m=prm.m * mr, J=prm.J * ir, g=prm.g, name="plant")
    res = analyze_hover(position, yaw, climb, prm, plant, sampled=not args.no_sampled, dt=dt,
                        computation_delay=args.computation_delay)
    sweeps = None
    if grids is not None:
        sweeps = sensitivity_sweeps(prm, position, yaw, climb, dt,
                                    sampled=not args.no_sampled, grids=grids)
    out: Path = args.out
    try:
        files = write_report(res, out, sweeps, figures=not args.no_figures)
    except OSError as exc:
        print(f"mrpquad linearize: cannot write to {out}: {exc}", file=__import__("sys").stderr)
        return 1
    tr = res.trim
    print(f"hover trim at {tuple(tr.position)} yaw {tr.yaw:g} rad: residual {tr.residual:.2e}, "
          f"T = {tr.controls[0]:.4f} N")
    worst = min(res.margins.values(), key=lambda m: m.delay_margin_s)
    print(f"{len(res.poles)} closed-loop poles, slowest {res.poles[0].re:.4g} 1/s; smallest "
          f"delay margin {worst.delay_margin_s * 1e3:.1f} ms ({worst.channel})")
    print(f"wrote {', '.join(files)} to {out}")
    return 0


# ------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------


def build_report(res: HoverAnalysis, sweeps: dict | None = None) -> dict:
    """The JSON report: ``res.to_dict()`` plus version and sweeps (strict-JSON values)."""
    d = res.to_dict()
    d = {"mrpquad_version": __version__, **d}
    d["sweeps"] = None if sweeps is None else {
        k: [p.to_dict() for p in pts] for k, pts in sweeps.items()}
    return d


def write_report(res: HoverAnalysis, out: Path, sweeps: dict | None = None,
                 figures: bool = True) -> list[str]:
    """Write ``report.md``, ``report.json`` and (optionally) the figures to ``out``.

    Returns
    -------
    list of str
        Names of the files written.

    Raises
    ------
    OSError
        If the folder or a file cannot be written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = build_report(res, sweeps)
    (out / "report.json").write_text(json.dumps(data, indent=1, allow_nan=False) + "\n",
                                     encoding="utf-8")
    figs = write_figures(res, out, sweeps) if figures else []
    (out / "report.md").write_text(render_markdown(data, figs), encoding="utf-8")
    return ["report.md", "report.json", *figs]


def _f(x: Any, fmt: str = ".4g") -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, (int, float)):
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        return format(x, fmt)
    return str(x)


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def render_markdown(d: dict, figures: list[str] = ()) -> str:
    """Markdown rendering of the JSON report ``d`` (from :func:`build_report`)."""
    op, tr = d["operating_point"], d["trim"]
    md = [f"# Hover gain analysis (mrpquad {d['mrpquad_version']})", ""]
    pp = d.get("plant_params") or {}
    cp = d["controller_params"]
    md += [
        (f"Operating point: position {op['position']} m, yaw {op['yaw']:g} rad, climb rate "
        f"{op['climb_rate']:g} m/s (t = 0). Controller gains k_p = {cp['k_p']:g}, "
        f"k_v = {cp['k_v']:g}, k_theta = {cp['k_theta']:g}, k_omega = {cp['k_omega']:g}, "
        f"M_p = {cp['M_p']:g}, M_v = {cp['M_v']:g}; controller mass {cp['m']:g} kg, plant "
        f"mass {_f(pp.get('m'))} kg."), "",
        "## Trim (`ct.find_operating_point`)", "",
        (f"Residual max|x' - x'_trim| = {_f(tr['residual'], '.2e')}, {tr['nfev']} "
        f"evaluations. Thrust T = {_f(tr['controls']['T'], '.6g')} N, torques "
        f"{[_f(tr['controls'][f'tau[{i}]'], '.3g') for i in range(3)]} N m, position offset "
        f"{[_f(v, '.4g') for v in tr['position_offset']]} m, tilt {_f(tr['tilt_deg'], '.3g')} "
        f"deg."), "",
        "## Closed-loop poles (`ct.linearize`, 13 plant states)", "",
    ]
    rows = []
    for p in d["pole_table"]:
        rows.append([f"{p['re']:.5g} {'+' if p['im'] >= 0 else '−'} {abs(p['im']):.5g}j",
                     _f(p["damping"], ".4f"), _f(p["wn"], ".5g"), p["label"]])
    md += [_table(["pole (1/s)", "damping", "ω_n (rad/s)", "dynamics"], rows), ""]
    jc, lc = d["jacobian_check"], d["loop_check"]
    md += [
        ("Groups come from participation factors in coordinates (p, v, θ, ω, n), θ the body "
        "rotation vector and n the quaternion norm change. The **quaternion-norm mode** at "
        f"{_f(d['norm_mode']['pole'], '.6g')} 1/s (expected −2 k_norm = "
        f"{_f(d['norm_mode']['expected'])}) belongs to the plant's 4-parameter attitude state: "
        "its norm stabiliser q' = … − k_norm(|q|²−1)q makes |q| converge to 1; the direction "
        "is decoupled (coupling "
        f"{_f(d['norm_mode']['coupling'], '.1e')}) and invisible in every output, so the loop "
        "models below use the 12 minimal states."), "",
        (f"Cross-checks: independent Jacobian ({jc.get('method', '—')}) poles within "
        f"{_f(jc.get('max_rel_pole_error'), '.1e')} relative; the loop model (plant "
        f"linearization + controller gain K) reproduces them within "
        f"{_f(lc['max_rel_pole_error_vs_linearize'], '.1e')}."), "",
    ]
    md += ["## Loop-at-a-time margins", "",
           ("Loops broken at the plant input (T, τ) or output (p, v, θ, ω), all others "
           "closed; negative-feedback convention (closed loop = feedback(L, 1)). GM: phase "
           "crossover nearest 0 dB (negative = gain may only shrink by that much); PM: "
           "smallest-magnitude phase margin (negative = a phase lead destabilises); DM: "
           "delay margin min (PM mod 360)/ω_c; disk: balanced disk margin."), ""]
    cont = d.get("margins_continuous")
    samp = d.get("margins_sampled")
    dts = (d.get("sampled") or {}).get("dt")
    for title, m in (("continuous", cont), (f"sampled, ZOH dt = {dts} s", samp)):
        if not m:
            continue
        rows = []
        for ch in (*INPUT_CHANNELS, *OUTPUT_CHANNELS):
            if ch not in m:
                continue
            x = m[ch]
            rows.append([f"{x['location']} {ch}", _f(x["gm_db"], ".3g"), _f(x["pm_deg"], ".3g"),
                         _f(x["wgc"], ".3g"), _f(x["disk_gm_db"], ".3g"),
                         _f(x["disk_pm_deg"], ".3g"),
                         _f(None if x["delay_margin_s"] is None else 1e3 * x["delay_margin_s"],
                            ".3g"),
                         _f(x["peak_S"], ".3g"), _f(x["peak_T"], ".3g"),
                         _f(x["closed_loop_stable"])])
        md += [f"### {title}", "",
               _table(["loop", "GM (dB)", "PM (deg)", "ω_c (rad/s)", "disk GM (dB)",
                       "disk PM (deg)", "DM (ms)", "max|S|", "max|T|", "stable"], rows), ""]
    ml = d.get("multiloop_disk_margins") or {}
    rows = []
    for dom, v in ml.items():
        for where, x in (v or {}).items():
            rows.append([dom, where, _f(x["alpha"], ".4g"), _f(x["gm_db"], ".3g"),
                         _f(x["pm_deg"], ".3g"), _f(x["omega"], ".3g")])
    if rows:
        md += ["### Multi-loop disk margins (all channels of a break point at once)", "",
               _table(["domain", "break point", "α", "GM (dB)", "PM (deg)", "ω (rad/s)"], rows),
               ""]
    sw = d.get("sweeps")
    if sw:
        md += ["## Sensitivity studies (plant-input loops)", ""]
        for name, pts in sw.items():
            rows = []
            for p in pts:
                if not p["ok"]:
                    rows.append([_f(p["value"], ".4g"), "no trim", *["—"] * 6])
                    continue
                m = p["margins"]
                dom = p["dominant_pole"]
                rows.append([_f(p["value"], ".4g"), _f(dom[0], ".4g"),
                             _f(p["least_damping"], ".3f"),
                             _f(p["position_offset_z"], ".3g"),
                             " / ".join(_f(m[c]["disk_gm_db"], ".3g") for c in INPUT_CHANNELS),
                             " / ".join(_f(m[c]["pm_deg"], ".3g") for c in INPUT_CHANNELS),
                             " / ".join(_f(None if m[c]["delay_margin_s"] is None
                                           else 1e3 * m[c]["delay_margin_s"], ".3g")
                                        for c in INPUT_CHANNELS),
                             _f((p.get("multiloop_input") or {}).get("gm_db"), ".3g")])
            md += [f"### {name}", "",
                   _table([name, "dominant pole (1/s)", "min damping", "z offset (m)",
                           "disk GM T/τx/τy/τz (dB)", "PM T/τx/τy/τz (deg)",
                           "DM T/τx/τy/τz (ms)", "multi-loop disk GM (dB)"], rows), ""]
    if figures:
        md += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(md)


# ------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _loops(res: HoverAnalysis) -> list[tuple[str, Any, Any]]:
    out = []
    for ch in (*INPUT_CHANNELS, *OUTPUT_CHANNELS):
        f = input_loop if ch in INPUT_CHANNELS else output_loop
        Lc = f(res.model, ch)
        Ld = None if res.sampled is None else f(res.sampled.model, ch)
        out.append((ch, Lc, Ld))
    return out


def _fname(ch: str) -> str:
    return ch.replace("[", "").replace("]", "")


def write_figures(res: HoverAnalysis, out: Path, sweeps: dict | None = None) -> list[str]:
    """Bode (each loop), Nyquist, disk-margin, pole-map and sweep figures as PNG files."""
    import control as ct

    plt = _pyplot()
    out = Path(out)
    files = []
    loops = _loops(res)
    om = np.logspace(-2, 3, 600)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ch, Lc, Ld in loops:
            fig = plt.figure(figsize=(7, 6))
            labels = ["continuous"] if Ld is None else ["continuous", f"ZOH {Ld.dt:g} s"]
            omd = om if Ld is None else om[om < math.pi / Ld.dt]
            ct.bode_plot(Lc, omega=om, label=labels[0], title=f"loop broken at {ch}")
            if Ld is not None:
                ct.bode_plot(Ld, omega=omd, label=labels[1], title=f"loop broken at {ch}")
            # python-control's title does not survive the second call: set it on the figure
            fig.suptitle(f"Bode of L, loop broken at {ch} (others closed)")
            name = f"bode_{_fname(ch)}.png"
            fig.savefig(out / name, dpi=80)
            plt.close(fig)
            files.append(name)
        for where, chans in (("input", INPUT_CHANNELS), ("output", OUTPUT_CHANNELS)):
            fig = plt.figure(figsize=(7, 6))
            sel = [(ch, Lc) for ch, Lc, _ in loops if ch in chans]
            ct.nyquist_plot([Lc for _, Lc in sel], omega=np.logspace(-2, 3, 800),
                            label=[ch for ch, _ in sel], unit_circle=True,
                            title=f"Nyquist, plant-{where} loops (continuous)")
            ax = fig.axes[0]
            ax.set_xlim(-4, 2)
            ax.set_ylim(-3, 3)
            name = f"nyquist_{where}.png"
            fig.savefig(out / name, dpi=80)
            plt.close(fig)
            files.append(name)
    files.append(_disk_figure(plt, res, loops, out))
    files.append(_pole_figure(plt, res, out))
    if sweeps:
        files += _sweep_figures(plt, sweeps, out)
    return files


def _disk_figure(plt, res: HoverAnalysis, loops, out: Path) -> str:
    import control as ct

    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    om = np.logspace(-2, 3, 400)
    for ax, chans, where in ((axes[0], INPUT_CHANNELS, "plant input"),
                             (axes[1], OUTPUT_CHANNELS, "plant output")):
        for k, (ch, Lc, Ld) in enumerate(x for x in loops if x[0] in chans):
            color = f"C{k % 10}"
            _, dgm, _ = ct.disk_margins(Lc, om, skew=0.0, returnall=True)
            ax.semilogx(om, np.minimum(dgm, 60.0), color=color, label=ch)
            if Ld is not None:
                omd = om[om < 0.999 * math.pi / Ld.dt]
                _, dgmd, _ = ct.disk_margins(Ld, omd, skew=0.0, returnall=True)
                ax.semilogx(omd, np.minimum(dgmd, 60.0), color=color, ls="--")
        ax.set_ylabel("disk gain margin (dB)")
        ax.set_title(f"balanced disk margin vs frequency, {where} (dashed: sampled)")
        ax.set_ylim(0, 40)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    axes[1].set_xlabel("ω (rad/s)")
    fig.tight_layout()
    name = "disk_margins.png"
    fig.savefig(out / name, dpi=80)
    plt.close(fig)
    return name


def _pole_figure(plt, res: HoverAnalysis, out: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 5))
    marks = {"translational": "o", "roll_pitch": "s", "yaw": "^", "norm": "x", "delay": "d"}
    seen = set()
    for p in res.poles:
        lab = p.group if p.group not in seen else None
        seen.add(p.group)
        ax.plot(p.re, p.im, marks.get(p.group, "o"), color="C0", ms=8, label=lab)
    if res.sampled is not None:
        first = True
        for p in res.sampled.poles:
            if math.isfinite(p.re):
                ax.plot(p.re, p.im, "+", color="C3", ms=10,
                        label=f"sampled (ln z)/dt, dt={res.sampled.dt:g}" if first else None)
                first = False
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("Re (1/s)")
    ax.set_ylabel("Im (rad/s)")
    ax.set_title("closed-loop poles at hover")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    name = "poles.png"
    fig.savefig(out / name, dpi=80)
    plt.close(fig)
    return name


def _sweep_figures(plt, sweeps: dict, out: Path) -> list[str]:
    names = []
    for pname, pts in sweeps.items():
        ok = [p for p in pts if p.ok]
        fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
        x = [p.value for p in ok]
        for ch in INPUT_CHANNELS:
            dg = [p.margins[ch]["disk_gm_db"] for p in ok]
            pm = [p.margins[ch]["pm_deg"] for p in ok]
            dm = [p.margins[ch]["delay_margin_s"] for p in ok]
            axes[0, 0].plot(x, [np.nan if v is None else v for v in dg], "o-", label=ch)
            axes[0, 1].plot(x, [np.nan if v is None else v for v in pm], "o-", label=ch)
            axes[1, 0].plot(x, [np.nan if v is None else 1e3 * v for v in dm], "o-", label=ch)
            if ok and ok[0].margins_sampled:
                dms = [p.margins_sampled[ch]["delay_margin_s"] for p in ok]
                axes[1, 0].plot(x, [np.nan if v is None else 1e3 * v for v in dms], "x--",
                                color=axes[1, 0].lines[-1].get_color())
        axes[1, 1].plot(x, [p.dominant_pole[0] for p in ok], "o-", label="dominant Re")
        axes[1, 1].plot(x, [p.least_damped_pole[0] for p in ok], "s-",
                        label="least-damped Re")
        bad = [p.value for p in pts if not p.ok]
        for ax in axes.ravel():
            for b in bad:
                ax.axvline(b, color="r", alpha=0.3)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        if pname in ("k_theta", "k_omega"):
            for ax in axes.ravel():
                ax.set_xscale("log")
        axes[0, 0].set_ylabel("disk GM (dB)")
        axes[0, 1].set_ylabel("PM (deg)")
        axes[1, 0].set_ylabel("delay margin (ms; x: sampled)")
        axes[1, 1].set_ylabel("pole real part (1/s)")
        for ax in axes[1]:
            ax.set_xlabel(pname)
        fig.suptitle(f"sensitivity to {pname} (red: no hover trim)")
        fig.tight_layout()
        name = f"sweep_{pname}.png"
        fig.savefig(out / name, dpi=80)
        plt.close(fig)
        names.append(name)
    return names
