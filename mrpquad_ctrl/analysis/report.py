"""The gain-analysis report of ``mrpquad linearize``: build, render and write it.

Files written to ``--out DIR``:

``report.md``
    Trim, pole table, margin tables (continuous and sampled side by side), multi-loop disk
    margins, sweep tables, and notes on conventions.
``report.json``
    :meth:`mrpquad_ctrl.analysis.HoverAnalysis.to_dict` plus ``sweeps``; strict JSON (no NaN
    or infinity: ``null``). Keys used by other tools: ``trim``, ``poles`` (list of
    ``[re, im]``), ``margins`` (per channel: ``gm_db``, ``pm_deg``, ``disk_gm_db``,
    ``disk_pm_deg``, ``delay_margin_s``, ``wgc`` ...), ``controller`` (name and gains) and
    ``verdict`` (:meth:`~mrpquad_ctrl.analysis.verdict.MarginVerdict.to_dict`: pass/fail per
    loop and overall, the thresholds, one warning per loop below them).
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

The figures are drawn by :mod:`.figures`.

"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .. import __version__
from .common import INPUT_CHANNELS, OUTPUT_CHANNELS
from .figures import write_figures
from .hover import HoverAnalysis


def build_report(res: HoverAnalysis, sweeps: dict | None = None) -> dict:
    """The JSON report: ``res.to_dict()`` plus version and sweeps (strict-JSON values).

    Parameters
    ----------
    res : HoverAnalysis
        Result of :func:`analyze_hover`.
    sweeps : dict, optional
        Result of :func:`sensitivity_sweeps` (study -> list of :class:`SweepPoint`).

    Returns
    -------
    dict
        The content of ``report.json``.
    """
    d = res.to_dict()
    d = {"mrpquad_version": __version__, **d}
    d["sweeps"] = None if sweeps is None else {
        k: [p.to_dict() for p in pts] for k, pts in sweeps.items()}
    return d


def write_report(res: HoverAnalysis, out: Path, sweeps: dict | None = None,
                 figures: bool = True) -> list[str]:
    """Write ``report.md``, ``report.json`` and (optionally) the figures to ``out``.

    Parameters
    ----------
    res : HoverAnalysis
        Result of :func:`analyze_hover`.
    out : pathlib.Path
        Destination folder (created if missing).
    sweeps : dict, optional
        Result of :func:`sensitivity_sweeps`, reported and plotted when given.
    figures : bool
        Also write the Bode, Nyquist, disk-margin, pole and sweep figures.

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


def _vehicle_lines(d: dict) -> list[str]:
    """The actuator-aware analysis' vehicle paragraph (none for the rigid-body plant)."""
    v = d.get("vehicle")
    if not v:
        return []
    n_act = sum(1 for p in d["pole_table"] if p["group"] == "actuator")
    return [(f"**Vehicle {v['name']}** ({v['source']}), **{v['gains']} gains**, realistic "
             f"plant in the loop: first-order rotor lag **tau_m = {_f(v['tau_m'])} s** and the "
             f"mixer, linearized about hover (rotor speed {_f(v['hover_omega'], '.5g')} rad/s, "
             f"per-rotor thrust {_f(v['f_min'], '.3g')} .. {_f(v['f_max'], '.3g')} N, "
             "unsaturated); the four rotor speeds are four extra plant states and add four "
             f"closed-loop poles ({n_act} classified as actuator modes below, the others mix "
             "with the attitude modes). Loops are broken at the controller's command T, τ, "
             "before the mixer and the rotor lag; the sampled loop is the ZOH discretisation "
             "of this plant."), ""]


def _verdict_lines(v: dict | None) -> list[str]:
    """The margin verdict section of report.md: PASS/FAIL, the floors, a warning per loop."""
    if not v:
        return []
    th = v["thresholds"]
    md = ["## Margin verdict", "",
          f"**{v['summary']}**.", "",
          (f"Judged on the {v['domain']} loop ({', '.join(v['covers'])}). Floors: balanced "
           f"disk margin >= {th['min_disk_gm_db']:g} dB and >= {th['min_disk_pm_deg']:g} deg "
           f"at the plant input, >= {th['min_output_disk_gm_db']:g} dB and >= "
           f"{th['min_output_disk_pm_deg']:g} deg at the plant output (every single loop and "
           f"the multi-loop margin), delay margin >= {th['min_delay_samples']:g} samples of "
           f"dt = {v['dt']:g} s (every single loop)."), ""]
    if v["warnings"]:
        md += [f"* **warning:** {w}" for w in v["warnings"]] + [""]
    rows = []
    for x in (*v["loops"], *v["multiloop"]):
        name = (f"{x['location']} {x['loop']}" if x["loop"] != "multi-loop"
                else f"{x['location']}, all channels at once")
        rows.append([name, _f(x["disk_gm_db"], ".3g"), _f(x["disk_pm_deg"], ".3g"),
                     _f(x["delay_margin_samples"], ".3g"), "pass" if x["passed"] else "**FAIL**",
                     "; ".join(x["failures"]) or "—"])
    md += [_table(["loop", "disk GM (dB)", "disk PM (deg)", "delay margin (samples)",
                   "verdict", "why"], rows), ""]
    return md


def render_markdown(d: dict, figures: list[str] = ()) -> str:
    """Markdown rendering of the JSON report ``d`` (from :func:`build_report`).

    Parameters
    ----------
    d : dict
        The JSON report.
    figures : list of str
        File names of figures to link from the page.

    Returns
    -------
    str
        The content of ``report.md``.
    """
    op, tr = d["operating_point"], d["trim"]
    md = [f"# Hover gain analysis (mrpquad {d['mrpquad_version']})", ""]
    pp = d.get("plant_params") or {}
    cp = d["controller_params"]
    ctl = d.get("controller") or {"name": "mrp_hybrid", "gains": {
        k: cp[k] for k in ("k_p", "k_v", "k_theta", "k_omega", "M_p", "M_v")}}
    gains = ", ".join(f"{k} = {_f(v, '.4g')}" for k, v in ctl["gains"].items())
    md += [
        (f"Operating point: position {op['position']} m, yaw {op['yaw']:g} rad, climb rate "
        f"{op['climb_rate']:g} m/s (t = 0). Controller **{ctl['name']}**, gains {gains}; "
        f"controller mass {cp['m']:g} kg, plant mass {_f(pp.get('m'))} kg."), "",
        *_vehicle_lines(d),
        *_verdict_lines(d.get("verdict")),
        "## Trim (`ct.find_operating_point`)", "",
        (f"Residual max|x' - x'_trim| = {_f(tr['residual'], '.2e')}, {tr['nfev']} "
        f"evaluations. Thrust T = {_f(tr['controls']['T'], '.6g')} N, torques "
        f"{[_f(tr['controls'][f'tau[{i}]'], '.3g') for i in range(3)]} N m, position offset "
        f"{[_f(v, '.4g') for v in tr['position_offset']]} m, tilt {_f(tr['tilt_deg'], '.3g')} "
        f"deg."), "",
        (f"## Closed-loop poles (`ct.linearize`, {len(d['linearization']['states'])} plant "
        "states)"), "",
    ]
    rows = []
    for p in d["pole_table"]:
        rows.append([f"{p['re']:.5g} {'+' if p['im'] >= 0 else '−'} {abs(p['im']):.5g}j",
                     _f(p["damping"], ".4f"), _f(p["wn"], ".5g"), p["label"]])
    md += [_table(["pole (1/s)", "damping", "ω_n (rad/s)", "dynamics"], rows), ""]
    if d.get("pole_summary"):
        md += [f"In words: {d['pole_summary']}.", ""]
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
    sp = d.get("sampled")
    if sp:
        rows = []
        for p in sp["pole_table"]:
            z = complex(*p["z"])
            rows.append([f"{z.real:.5g} {'+' if z.imag >= 0 else '−'} {abs(z.imag):.5g}j",
                         _f(abs(z), ".5g"), "yes" if abs(z) > 1.0 else "", p["label"]])
        n_out = sum(1 for r in rows if r[2])
        md += [f"## Sampled-data closed-loop poles (ZOH, dt = {_f(sp['dt'])} s)", "",
               (f"**{n_out} of {len(rows)} poles lie outside the unit circle: the sampled "
                "loop is unstable and its margins below are not applicable.**" if n_out
                else "All poles lie inside the unit circle."), "",
               _table(["pole z", "|z|", "outside", "dynamics"], rows), ""]
        if sp.get("pole_summary"):
            md += [f"In words: {sp['pole_summary']}.", ""]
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
            if x.get("margins_applicable") is False:
                rows.append([dom, where, "not applicable: closed loop unstable", "—", "—",
                             "—"])
                continue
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
