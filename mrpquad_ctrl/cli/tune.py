"""``mrpquad tune``: gains for a vehicle from the tuning rule and a bounded grid search."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..analysis.tune import (
    GRIDS,
    MIN_DELAY_SAMPLES,
    MIN_DISK_GM_DB,
    TuneResult,
    grid_size,
    tune_vehicle,
)
from ..errors import LinearizeInputError
from ..progress import compile_note, progress_bar, wants_progress
from ..vehicles import load_vehicle
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["run"]

#: Longest accepted sample period (s).
MAX_DT = 0.1


def _markdown(d: dict, figures: list[str]) -> str:
    v, ch = d["vehicle"], d["chosen"]
    md = [(f"# Gain tuning for {v['name']} ({v['source']}, tau_m = {v['tau_m']:g} s, "
          f"dt = {d['dt']:g} s)"), "",
          "Start: the tuning rule (`ControllerParams.recommended`): "
          + ", ".join(f"{k} = {x:.4g}" for k, x in d["rule_gains"].items()) + ".", "",
          "## Criteria (checked in this order)", ""]
    md += [f"* **{k}**: {t}" for k, t in d["criteria"].items()] + [""]
    if ch is None:
        md += [(f"**No candidate meets every criterion; binding: {d['binding_criterion']}** "
               f"(failures per criterion: {d['failed_counts']})."), ""]
    else:
        vd = ch["verdict"]
        md += [f"**Chosen: {ch['name']}** -- " + ", ".join(
            f"{k} = {x:.4g}" for k, x in ch["gains"].items()) + f". Sampled max|z| = "
            f"{vd['max_abs_z']:.5f}, weakest disk GM {vd['disk_gm_db']:.2f} dB "
            f"({vd['disk_channel']}), delay margin {vd['delay_margin_samples']:.2f} samples "
            f"({vd['delay_channel']}), RMS step error {ch['rms_step_m']:.4f} m.", ""]
    md += ["## Candidates", "",
           ("| candidate | k_p | k_v | k_q | k_omega | k_theta | max abs z | disk GM (dB) | "
           "DM (samples) | RMS step (m) | failed |"), "|" + "---|" * 11]
    for c in d["candidates"]:
        g, vd = c["gains"], c["verdict"] or {}

        def f(x, fmt=".3g"):
            return "—" if x is None else format(x, fmt)
        md.append(f"| {c['name']} | {f(g['k_p'])} | {f(g['k_v'])} | {f(g['k_q'])} | "
                  f"{f(g['k_omega'])} | {f(g['k_theta'])} | {f(vd.get('max_abs_z'), '.4f')} | "
                  f"{f(vd.get('disk_gm_db'))} | {f(vd.get('delay_margin_samples'))} | "
                  f"{f(c['rms_step_m'], '.4f')} | {', '.join(c['failed']) or '—'} |")
    md += [""]
    if figures:
        md += ["## Figures", ""] + [f"![{x}]({x})" for x in figures] + [""]
    return "\n".join(md)


def _figures(res: TuneResult, out: Path) -> list[str]:
    """Pole map (z-plane) of the rule and the chosen gains; margins per candidate."""
    import numpy as np

    from .. import plots

    names = []
    fig = plots.new_figure(6.5, 6.0)
    ax = fig.subplots()
    th = np.linspace(0.0, 2.0 * np.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    shown = [res.candidates[0]] + ([res.best] if res.best is not None
                                   and res.best is not res.candidates[0] else [])
    for c, mk in zip(shown, ("o", "x")):
        z = c.poles_z
        ax.plot(z.real, z.imag, marker=mk, ls="none", ms=7, label=f"{c.name} poles")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_aspect("equal")
    ax.legend(fontsize=9)
    ax.set_title("Sampled closed-loop poles (actuator-aware, ZOH)", fontsize=11)
    fig.savefig(out / "poles.png", dpi=110)
    names.append("poles.png")
    fig = plots.new_figure(9.0, 4.8)
    ax = fig.subplots()
    xs = np.arange(len(res.candidates))
    gm = [c.verdict.disk_gm_db if c.verdict.stable else np.nan for c in res.candidates]
    dm = [c.verdict.delay_margin_samples if c.verdict.stable else np.nan
          for c in res.candidates]
    ax.plot(xs, gm, "o", label="weakest input-loop disk GM (dB)")
    ax.plot(xs, dm, "s", mfc="none", label="weakest input-loop delay margin (samples)")
    ax.axhline(MIN_DISK_GM_DB, ls="--", color="C0", lw=0.8)
    ax.axhline(MIN_DELAY_SAMPLES, ls=":", color="C1", lw=0.8)
    ax.set_xticks(xs, [c.name for c in res.candidates], rotation=90, fontsize=6)
    ax.set_xlabel("candidate (unstable: no marker)")
    ax.legend(fontsize=9)
    ax.set_title("Margins per candidate (dashed: required)", fontsize=11)
    fig.savefig(out / "margins.png", dpi=110)
    names.append("margins.png")
    return names


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad tune``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 a candidate meets every criterion (report.json ``chosen``); 1 none does (the
        report names the binding criterion) or the output cannot be written. A bad vehicle
        (unknown name, unreadable or invalid file, no rotor model) or ``--dt`` raises a
        :class:`~mrpquad_ctrl.errors.MRPQuadError`: exit 2 with a one-line message.
    """
    dt = finite_number("--dt", args.dt, True, LinearizeInputError)
    if dt > MAX_DT:
        raise LinearizeInputError(f"--dt must be at most {MAX_DT:g} s, got {args.dt!r}")
    vehicle = load_vehicle(args.vehicle)
    out = check_destination(args.out, args.overwrite)
    show = wants_progress(args.quiet)
    compile_note(show)
    total = grid_size(args.grid)
    with progress_bar(total, "tune", unit="candidates", enabled=show) as upd:
        res = tune_vehicle(vehicle, dt, args.grid, progress=upd)
    d = res.to_dict()
    d["grid"] = {"name": args.grid, **GRIDS[args.grid]}
    try:
        with staged_folder(out, "tune") as tmp:
            figs = [] if args.no_figures else _figures(res, tmp)
            (tmp / "report.json").write_text(json.dumps(d, indent=1, allow_nan=False) + "\n",
                                             encoding="utf-8")
            (tmp / "report.md").write_text(_markdown(d, figs), encoding="utf-8")
    except OSError as exc:
        print(f"mrpquad tune: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    if res.best is None:
        print(f"mrpquad tune: no candidate of {len(res.candidates)} meets every criterion; "
              f"binding: {res.binding}", file=sys.stderr)
        return 1
    b = res.best
    print(f"{vehicle.name}: chosen {b.name} of {len(res.candidates)}: "
          + ", ".join(f"{k} = {v:.4g}" for k, v in d["chosen"]["gains"].items())
          + f"; disk GM {b.verdict.disk_gm_db:.2f} dB, delay margin "
            f"{b.verdict.delay_margin_samples:.2f} samples, RMS step {b.rms_step_m:.4f} m")
    print(f"wrote report.md, report.json to {args.out}")
    return 0
