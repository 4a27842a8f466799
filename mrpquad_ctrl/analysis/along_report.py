"""The report of ``mrpquad linearize --along NAME``: build, render and write it.

Files written to ``--out DIR``:

``report.json``
    Strict JSON (NaN / infinity as ``null``): ``reference`` (name, period, samples),
    ``controller`` (gains), ``vehicle``, ``orbit`` (return error, Newton iterations, MRP set,
    largest ``|theta_err|`` and tracking error), ``floquet`` (multipliers as ``[re, im]``,
    their magnitudes and natural logs, which are resolved above round-off, spectral radius,
    ``stable``, per-sample roots), ``margins_along`` (frozen-time margins against time and
    the thinnest point).
``report.md``
    The same in words and tables.
``multipliers.png``, ``margins_along.png``
    :mod:`.along_figures`.
``transitions.npz``
    With ``--save-transitions``: the per-sample matrices (:func:`write_transitions`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import __version__
from .along import AlongLinearization
from .along_margins import MarginsAlong
from .common import INPUT_CHANNELS, jsonable

__all__ = ["ROUNDOFF_DECADES", "build_along_report", "render_along_markdown",
           "resolved_multipliers", "write_along_report", "write_transitions"]

#: Multipliers more than this many decades below the largest are at the round-off level of
#: the monodromy product (double precision) and are reported as unresolved.
ROUNDOFF_DECADES = 12.0


def resolved_multipliers(lin: AlongLinearization) -> np.ndarray:
    """Which multipliers (in :meth:`~.along.AlongLinearization.log_multipliers` order) lie
    within :data:`ROUNDOFF_DECADES` of the largest.

    Parameters
    ----------
    lin : AlongLinearization

    Returns
    -------
    ndarray of bool
    """
    lg = lin.log_multipliers().real
    return lg >= lg.max() - ROUNDOFF_DECADES * math.log(10.0)


def _tracking_error(lin: AlongLinearization) -> float:
    R = lin.reference.sample_many(lin.t)
    return float(np.linalg.norm(lin.x[:-1, 0:3] - R[:, 0:3], axis=1).max())


def build_along_report(lin: AlongLinearization, ma: MarginsAlong | None,
                       gains: str = "") -> dict:
    """The content of ``report.json``.

    Parameters
    ----------
    lin : AlongLinearization
    ma : MarginsAlong or None
    gains : str
        Label of the gain set (``"paper"``, ``"vehicle"``, ``"explicit"``).

    Returns
    -------
    dict
    """
    d = {"mrpquad_version": __version__, "kind": "along",
         "reference": {"name": lin.trajectory, "period_s": lin.period,
                       "samples": int(lin.t.size), "dt": lin.dt, "substeps": lin.substeps,
                       "args": getattr(lin.reference, "_params", None)},
         "controller": {"gains": gains, "params": lin.params.to_dict()},
         "vehicle": lin.vehicle, "states": list(lin.states),
         "orbit": {"periodic": lin.period is not None,
                   "return_error": lin.orbit_residual, "newton_iterations": lin.newton_steps,
                   "mrp_set": lin.mrp_set, "max_theta_err": float(lin.theta_norm.max()),
                   "max_position_error_m": _tracking_error(lin)}}
    if lin.period is not None:
        lg = lin.log_multipliers()
        mu = lin.multipliers()
        res = resolved_multipliers(lin)
        d["floquet"] = {
            "multipliers": [[float(z.real), float(z.imag)] for z in mu],
            "abs": [float(abs(z)) for z in mu],
            "log_abs": [float(v) for v in lg.real],
            "resolved": [bool(r) for r in res],
            "spectral_radius": float(np.exp(min(lg.real.max(), 709.0))),
            "log_spectral_radius": float(lg.real.max()),
            "exponent_per_s": float(lg.real.max() / lin.period),
            "per_sample_roots_abs": [float(abs(z)) for z in lin.per_sample_factors()],
            "stable": bool(lg.real.max() < 0.0),
        }
    else:
        d["floquet"] = None
    d["margins_along"] = None if ma is None else ma.to_dict()
    return jsonable(d)


def _f(x, fmt: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return format(x, fmt)


def render_along_markdown(d: dict, figures: list[str] = ()) -> str:
    """``report.md`` from the JSON report.

    Parameters
    ----------
    d : dict
        :func:`build_along_report`'s result.
    figures : list of str
        Figure files to link.

    Returns
    -------
    str
    """
    ref, orb, fl, ma = d["reference"], d["orbit"], d["floquet"], d["margins_along"]
    lines = [f"# Sampled closed loop along `{ref['name']}`", "",
             (f"mrpquad {d['mrpquad_version']}; controller gains: {d['controller']['gains']}; "
             f"plant: {d['vehicle'] + ' (realistic: rotor lag, mixer)' if d['vehicle'] else 'rigid body (eq 6)'}; "
             f"dt = {ref['dt']:g} s, {ref['substeps']} RK4 substeps."), ""]
    if orb["periodic"]:
        lines += [(f"Period T = {ref['period_s']:g} s = {ref['samples']} samples. Periodic "
                  f"orbit: return error {_f(orb['return_error'], '.2e')} after "
                  f"{orb['newton_iterations']} Newton iteration(s); MRP set "
                  f"{orb['mrp_set']:+d} held, largest |theta_err| "
                  f"{_f(orb['max_theta_err'], '.3g')} (jump set at 1 + delta); largest "
                  f"position error {_f(orb['max_position_error_m'], '.3g')} m."), ""]
    else:
        lines += [(f"Run over {ref['samples']} samples from the tracking state (not periodic: "
                  f"no Floquet multipliers); largest position error "
                  f"{_f(orb['max_position_error_m'], '.3g')} m."), ""]
    lines += [f"Coordinates ({len(d['states'])}): " + ", ".join(d["states"]), ""]
    if fl is not None:
        verdict = "**stable** (all multipliers inside the unit circle)" if fl["stable"] else \
            "**unstable** (a multiplier outside the unit circle)"
        lines += ["## Floquet multipliers", "",
                  (f"The periodic orbit is {verdict}: spectral radius "
                  f"{_f(fl['spectral_radius'], '.4g')} (ln = {fl['log_spectral_radius']:.4g}, "
                  f"{fl['exponent_per_s']:.4g} 1/s)."), "",
                  "| # | mu | abs(mu) | ln abs(mu) | per-sample root abs |",
                  "|---|---|---|---|---|"]
        for i, (z, a, la, r, ok) in enumerate(zip(fl["multipliers"], fl["abs"], fl["log_abs"],
                                                  fl["per_sample_roots_abs"], fl["resolved"])):
            re_, im_ = z
            zs = "n/a (overflow)" if re_ is None else f"{re_:.4g} {im_:+.4g}j"
            note = "" if ok else " (below round-off)"
            lines.append(f"| {i + 1} | {zs}{note} | {_f(a)} | {la:.4g} | {_f(r, '.6g')} |")
        lines.append("")
    if ma is not None:
        th = ma["thinnest"]
        lines += ["## Frozen-time margins along the reference", "",
                  ("Loops broken at the plant input with the sample's Jacobians frozen (a "
                  "guide to where the loop is thinnest; stability of the orbit is decided by "
                  "the multipliers)."), ""]
        if th.get("frozen_unstable"):
            lines.append(f"The frozen loop is unstable from t = {th['t']:.4g} s on (no "
                         f"margins apply there).")
        else:
            lines.append(f"Thinnest: balanced disk gain margin {th['disk_gm_db']:.3f} dB on "
                         f"{th['channel']} at t = {th['t']:.4g} s.")
        lines += ["", ("| loop | min disk GM (dB) | at t (s) | max disk GM (dB) | min disk PM (deg) | "
                      "min delay margin (samples) |"), "|---|---|---|---|---|---|"]
        t = np.asarray(ma["t"], dtype=float)
        for ch in INPUT_CHANNELS:
            gm = np.array([np.nan if v is None else v for v in ma["disk_gm_db"][ch]])
            pm = np.array([np.nan if v is None else v for v in ma["disk_pm_deg"][ch]])
            dm = np.array([np.nan if v is None else v for v in
                           ma["delay_margin_samples"][ch]])
            if np.all(np.isnan(gm)):
                lines.append(f"| {ch} | n/a | | n/a | n/a | n/a |")
                continue
            i = int(np.nanargmin(gm))
            lines.append(f"| {ch} | {gm[i]:.3f} | {t[i]:.4g} | {np.nanmax(gm):.3f} | "
                         f"{np.nanmin(pm):.2f} | "
                         f"{np.nanmin(dm):.2f} |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def write_transitions(lin: AlongLinearization, path: Path) -> None:
    """The per-sample matrices as a compressed ``.npz``: ``t``, ``Phi`` (closed-loop
    transitions), ``A, B, C, K, Kc, Ka, Kb``, the nominal ``x, z, u`` and the coordinate
    names ``states``.

    Parameters
    ----------
    lin : AlongLinearization
    path : Path
        The file to write.
    """
    np.savez_compressed(path, t=lin.t, Phi=lin.Phi, A=lin.A, B=lin.B, C=lin.C, K=lin.K,
                        Kc=lin.Kc, Ka=lin.Ka, Kb=lin.Kb, x=lin.x, z=lin.z, u=lin.u,
                        states=np.array(lin.states))


def write_along_report(lin: AlongLinearization, ma: MarginsAlong | None, out: Path,
                       gains: str = "", figures: bool = True,
                       transitions: bool = False) -> list[str]:
    """Write ``report.json``, ``report.md`` and (``figures``) the figures into ``out``.

    Parameters
    ----------
    lin : AlongLinearization
    ma : MarginsAlong or None
    out : Path
        Existing folder.
    gains : str
        Gain-set label.
    figures : bool
        Also draw ``multipliers.png`` and ``margins_along.png``.
    transitions : bool
        Also write ``transitions.npz`` (:func:`write_transitions`).

    Returns
    -------
    list of str
        Files written.
    """
    out = Path(out)
    d = build_along_report(lin, ma, gains)
    names = []
    if figures:
        from .along_figures import write_along_figures

        res = resolved_multipliers(lin) if lin.period is not None else None
        names = write_along_figures(lin, ma, out, res)
    (out / "report.json").write_text(json.dumps(d, indent=1, allow_nan=False) + "\n",
                                     encoding="utf-8")
    (out / "report.md").write_text(render_along_markdown(d, names), encoding="utf-8")
    if transitions:
        write_transitions(lin, out / "transitions.npz")
        names.append("transitions.npz")
    return ["report.json", "report.md", *names]
