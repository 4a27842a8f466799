"""``mrpquad tune``: margin-constrained gains for a vehicle, the Pareto front, the vehicle file."""

from __future__ import annotations

import argparse
import csv
import datetime
import io
import json
import shlex
import sys
from pathlib import Path

from .._version import __version__
from ..analysis.tune import (
    INPUT_BAR,
    MIN_DELAY_SAMPLES,
    OUTPUT_BAR,
    TuneResult,
    grid_size,
    tune_vehicle,
)
from ..errors import LinearizeInputError, OutputError
from ..progress import compile_note, progress_bar, wants_progress
from ..vehicles import CONTROLLER_KEYS, Vehicle, load_vehicle
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["run"]

#: Longest accepted sample period (s).
MAX_DT = 0.1
#: Columns of front.csv (one row per candidate).
CSV_COLUMNS = ("name", "on_front", "feasible", "score", "output_disk_gm_db",
               "output_disk_pm_deg", "input_disk_gm_db", "input_disk_pm_deg",
               "delay_margin_samples", "global_success_rate", "global_settle_median_s",
               "global_excursion_q99_m", "k_p", "k_v", "c_v",
               "k_q", "k_b", "k_omega", "k_theta", "k_i", "share", "circle_0.20Hz",
               "circle_0.35Hz", "hover_step", "wind_3mps", "failed")


def _fmt(x, spec=".3g") -> str:
    return "—" if x is None else format(x, spec)


def _csv(d: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for c in d["candidates"]:
        g, fl, gl = c["gains"], c["flights"], c["global_recovery"] or {}
        row = [c["name"], int(c["on_front"]), int(c["feasible"]), c["score"],
               c["output_disk_gm_db"], c["output_disk_pm_deg"], c["input_disk_gm_db"],
               c["input_disk_pm_deg"], c["delay_margin_samples"],
               *(gl.get(k) for k in ("success_rate", "settle_median_s", "excursion_q99_m")),
               *(g.get(k) for k in ("k_p", "k_v", "c_v", "k_q", "k_b", "k_omega", "k_theta",
                                    "k_i")),
               c["multipliers"].get("share"),
               *((fl.get(s) or {}).get("error_m") for s in ("circle_0.20Hz", "circle_0.35Hz",
                                                            "hover_step", "wind_3mps")),
               " ".join(c["failed"])]
        w.writerow(["" if x is None else x for x in row])
    return buf.getvalue()


def _markdown(d: dict, command: str, figures: list[str]) -> str:
    v, ch = d["vehicle"], d["chosen"]
    base = d["baseline_lee_se3"]
    md = [(f"# Margin-constrained tuning for {v['name']} ({v['source']}, tau_m = "
           f"{v['tau_m']:g} s, dt = {d['dt']:g} s)"), "", f"Command: `{command}`", "",
          f"Grid `{d['grid']['name']}`: {d['n_candidates']} candidates (the rule's gains "
          "included); " + "; ".join(f"{k}: {', '.join(f'{x:g}' for x in vals)}"
                                    for k, vals in d["grid"].items() if k != "name") + ".", "",
          "## Constraints and objective", "",
          (f"* multi-loop disk margin at the plant input >= {INPUT_BAR[0]:g} dB and "
          f">= {INPUT_BAR[1]:g} deg (sampled, actuator-aware linearization at hover);"),
          (f"* multi-loop disk margin at the plant output >= {OUTPUT_BAR[0]:g} dB and "
          f">= {OUTPUT_BAR[1]:g} deg;"),
          (f"* delay margin of every single loop (plant inputs and outputs) >= "
           f"{MIN_DELAY_SAMPLES:g} samples;"), f"* flies: {d['constraints']['flies']};",
          (f"* global recovery: {d['constraints']['global_recovery']} (library scenario "
           "global_<vehicle> on the realistic plant; median settling time and 99th "
           "percentile of the excursion reported);"),
          f"* objective (minimised): {d['score']} on: "
          + "; ".join(f"{k} ({t})" for k, t in d["scenarios"].items()) + ".", "",
          f"Failed checks (candidates per check): {d['failed_counts'] or 'none'}.", ""]
    if ch is None:
        md += ["**No candidate meets the input bar and flies: nothing chosen.**", ""]
    else:
        rc = d["recheck"].get("mrp_hybrid", {})
        head = ("**Chosen" if d["meets_constraints"] else
                "**No candidate meets the output bar. Best effort (largest output margin)")
        md += [f"{head}: {ch['name']}** -- " + ", ".join(
            f"{k} = {x:.4g}" for k, x in ch["gains"].items()) + f"; score {ch['score']:.3f}.",
            "", "| scenario | mrpquad (m) | lee_se3 (m) | ratio |", "|---|---|---|---|"]
        for s in base:
            f = ch["flights"].get(s) or {}
            md.append(f"| {s} | {_fmt(f.get('error_m'), '.4f')} | "
                      f"{_fmt(base[s]['error_m'], '.4f')} | {_fmt(ch['ratios'].get(s), '.3f')} |")
        gb, gl = d["global_baseline"], ch.get("global_recovery")
        if gb:
            md += ["", (f"Global starts ({d['global_runs']} runs of "
                        f"{gb['lee_se3']['scenario']}, seed {gb['lee_se3']['seed']}, the same "
                        "starts for each):"), "",
                   ("| gains | success | failures (of which not completed) | median settle (s) "
                    "| excursion q99 (m) |"), "|---|---|---|---|---|"]
            for name, r in ((f"chosen {ch['name']}", gl), ("rule", gb["rule"]),
                            ("lee_se3", gb["lee_se3"])):
                if r:
                    md.append(f"| {name} | {r['success_rate']:.1%} | {r['failures']} "
                              f"({r['incomplete']}) | "
                              f"{_fmt(r['settle_median_s'], '.2f')} | "
                              f"{_fmt(r['excursion_q99_m'], '.3g')} |")
        bs = ch["flights"].get("big_start")
        if bs:
            md += ["", (f"Rotor commands clipped on {_fmt(bs['saturated_fraction'], '.1%')} of "
                       "the first 3 s from the library's hover start (1.6 m and 90 deg off).")]
        md += ["", ("Margins from the linearization (`mrpquad linearize --vehicle`'s "
                    "analysis, its own frequency grid):"), "",
               ("| controller | input multi-loop (dB / deg) | output multi-loop (dB / deg) | "
                "smallest delay margin (samples) |"), "|---|---|---|---|"]
        for name, r in d["recheck"].items():
            if r:
                md.append(f"| {name} | {_fmt(r['input_disk_gm_db'], '.2f')} / "
                          f"{_fmt(r['input_disk_pm_deg'], '.1f')} | "
                          f"{_fmt(r['output_disk_gm_db'], '.2f')} / "
                          f"{_fmt(r['output_disk_pm_deg'], '.1f')} | "
                          f"{_fmt(r['delay_margin_samples'], '.2f')} "
                          f"({r['delay_margin_channel']}) |")
        md += ["", f"Verdict of the chosen gains: {rc.get('verdict', '—')}", ""]
        md += [f"* {w}" for w in rc.get("verdict_warnings", [])] + [""]
    md += ["## Pareto front (score vs output disk gain margin)", "",
           ("| candidate | score | output GM (dB) | output PM (deg) | input GM (dB) | global "
            "success | settle median (s) | excursion q99 (m) | k_p | k_v | c_v | k_q | k_omega "
            "| k_theta | k_i | meets every constraint |"), "|" + "---|" * 16]
    by_name = {c["name"]: c for c in d["candidates"]}
    for n in d["front"]:
        c, g = by_name[n], by_name[n]["gains"]
        gl = c["global_recovery"] or {}
        md.append(f"| {n} | {c['score']:.3f} | {_fmt(c['output_disk_gm_db'], '.2f')} | "
                  f"{_fmt(c['output_disk_pm_deg'], '.1f')} | "
                  f"{_fmt(c['input_disk_gm_db'], '.2f')} | "
                  f"{_fmt(gl.get('success_rate'), '.1%')} | "
                  f"{_fmt(gl.get('settle_median_s'), '.2f')} | "
                  f"{_fmt(gl.get('excursion_q99_m'), '.3g')} | {g['k_p']:.3g} | {g['k_v']:.3g} | "
                  f"{g['c_v']:.3g} | "
                  f"{g['k_q']:.3g} | {g['k_omega']:.3g} | {g['k_theta']:.3g} | "
                  f"{g['k_i']:.3g} | {'yes' if c['feasible'] else 'no'} |")
    md += ["", "Every candidate: `front.csv` (and `report.json`).", ""]
    if figures:
        md += ["## Figures", ""] + [f"![{x}]({x})" for x in figures] + [""]
    return "\n".join(md)


def pareto_figure(res: TuneResult, path: Path) -> None:
    """Score against output disk margin: every eligible candidate, the front, the chosen point
    and the constraint line.

    Parameters
    ----------
    res : TuneResult
        The tuning result.
    path : Path
        The PNG to write.
    """
    from .. import plots

    fig = plots.new_figure(6.4, 4.4)
    ax = fig.subplots()
    el = [c for c in res.candidates if c.eligible]
    ax.plot([c.output_disk[0] for c in el], [c.score for c in el], "o", color="0.7", ms=4,
            label="input bar and delay floor met, flies")
    fr = [res.candidates[i] for i in res.front]
    ax.plot([c.output_disk[0] for c in fr], [c.score for c in fr], "o-", color="C0", ms=5,
            label="Pareto front")
    rule = res.candidates[0]
    if rule.eligible:
        ax.plot(rule.output_disk[0], rule.score, "s", mfc="none", color="C2", ms=9,
                label="tuning rule")
    if res.chosen is not None:
        ax.plot(res.chosen.output_disk[0], res.chosen.score, "*", color="C3", ms=14,
                label="chosen" if res.meets_constraints else "best effort (bar not met)")
    ax.axvline(OUTPUT_BAR[0], ls="--", color="C3", lw=1.0,
               label=f"output bar {OUTPUT_BAR[0]:g} dB / {OUTPUT_BAR[1]:g} deg")
    ax.axhline(1.0, ls=":", color="0.4", lw=1.0, label="lee_se3 (ratio 1)")
    ax.set_xlabel("multi-loop disk gain margin at the plant output (dB)")
    ax.set_ylabel("mean error ratio mrpquad / lee_se3")
    ax.set_title(f"{res.vehicle.name}: {len(res.candidates)} candidates, input bar "
                 f"{INPUT_BAR[0]:g} dB / {INPUT_BAR[1]:g} deg", fontsize=10)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)


def _vehicle_target(args, vehicle: Vehicle) -> tuple[Path | None, str | None]:
    """The --write-vehicle file and the text it starts from, checked before the search."""
    if args.write_vehicle is None:
        return None, None
    dest = Path(args.write_vehicle)
    if dest.suffix != ".toml":
        raise OutputError(f"--write-vehicle must name a .toml file, got {str(dest)!r}")
    src = Path(vehicle.source)
    if not src.is_absolute() and vehicle.source.startswith("vehicle_data/"):
        from importlib import resources

        src = Path(str(resources.files("mrpquad_ctrl").joinpath(vehicle.source)))
    text = src.read_text(encoding="utf-8")
    own = dest.exists() and src.exists() and dest.resolve() == src.resolve()
    if dest.exists() and not own and not args.overwrite:
        raise OutputError(f"--write-vehicle {dest} exists and is not the vehicle's own file "
                          f"({vehicle.source}); add --overwrite to replace it")
    if dest.is_dir():
        raise OutputError(f"--write-vehicle {dest} is a folder")
    if not dest.parent.is_dir():
        raise OutputError(f"--write-vehicle: folder {dest.parent} does not exist")
    return dest, text


def _write_vehicle(dest: Path, text: str, res: TuneResult, command: str, grid: str) -> None:
    from ..vehicle_file import tuning_record, with_tuned_gains

    c = res.chosen
    rc = res.recheck.get("mrp_hybrid", {})
    record = tuning_record(
        res.vehicle, command, tool_version=__version__,
        date=datetime.date.today().isoformat(), grid=grid,
        meets_constraints=res.meets_constraints, score=c.score,
        input_disk_gm_db=rc["input_disk_gm_db"], input_disk_pm_deg=rc["input_disk_pm_deg"],
        output_disk_gm_db=rc["output_disk_gm_db"],
        output_disk_pm_deg=rc["output_disk_pm_deg"])
    gains = {k: getattr(c.params, k) for k in CONTROLLER_KEYS}
    new = with_tuned_gains(text, gains, record, str(dest))
    tmp = dest.with_name(dest.name + ".mrpquad-tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(dest)


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad tune``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 a candidate meets every constraint; 1 none does (the best-effort point is reported
        and, with ``--write-vehicle``, written with ``meets_constraints = false``) or the
        output cannot be written. A bad vehicle (unknown name, unreadable or invalid file,
        no rotor model), ``--dt`` or ``--write-vehicle`` raises a
        :class:`~mrpquad_ctrl.errors.MRPQuadError`: exit 2 with a one-line message.
    """
    dt = finite_number("--dt", args.dt, True, LinearizeInputError)
    if args.global_runs < 0:
        raise LinearizeInputError(f"--global-runs must be an integer >= 0 (0: no global "
                                  f"campaign), got {args.global_runs!r}")
    if dt > MAX_DT:
        raise LinearizeInputError(f"--dt must be at most {MAX_DT:g} s, got {args.dt!r}")
    vehicle = load_vehicle(args.vehicle)
    from ..analysis.actuator import vehicle_plant

    vehicle_plant(vehicle)  # no rotor model: refuse now, not after the baseline flights
    dest, text = _vehicle_target(args, vehicle)
    out = check_destination(args.out, args.overwrite)
    command = "mrpquad " + shlex.join(getattr(args, "argv", None) or sys.argv[1:])
    show = wants_progress(args.quiet)
    compile_note(show)
    with progress_bar(grid_size(args.grid), "tune", unit="candidates", enabled=show) as upd:
        res = tune_vehicle(vehicle, dt, args.grid, progress=upd, global_runs=args.global_runs)
    d = res.to_dict()
    d["command"] = command
    front = [c for c in d["candidates"] if c["on_front"]]
    try:
        with staged_folder(out, "tune") as tmp:
            figs = []
            if not args.no_figures:
                pareto_figure(res, tmp / "pareto.png")
                figs.append("pareto.png")
            (tmp / "report.json").write_text(json.dumps(d, indent=1, allow_nan=False) + "\n",
                                             encoding="utf-8")
            (tmp / "front.json").write_text(json.dumps(
                {"vehicle": d["vehicle"], "command": command, "constraints": d["constraints"],
                 "chosen": None if res.chosen is None else res.chosen.name,
                 "meets_constraints": res.meets_constraints, "front": front},
                indent=1, allow_nan=False) + "\n", encoding="utf-8")
            (tmp / "front.csv").write_text(_csv(d), encoding="utf-8")
            (tmp / "report.md").write_text(_markdown(d, command, figs), encoding="utf-8")
    except OSError as exc:
        print(f"mrpquad tune: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    if res.chosen is None:
        print(f"mrpquad tune: no candidate of {len(res.candidates)} meets the input bar and "
              f"flies; nothing chosen (see {args.out}/report.md)", file=sys.stderr)
        return 1
    c = res.chosen
    rc = res.recheck["mrp_hybrid"]
    print(f"{vehicle.name}: {'chosen' if res.meets_constraints else 'best effort'} {c.name} "
          f"of {len(res.candidates)}: " + ", ".join(f"{k} = {x:.4g}" for k, x in
                                                    c.gains().items())
          + f"; score {c.score:.3f} (mean error ratio to lee_se3); multi-loop disk margins "
            f"input {rc['input_disk_gm_db']:.2f} dB / {rc['input_disk_pm_deg']:.1f} deg, "
            f"output {rc['output_disk_gm_db']:.2f} dB / {rc['output_disk_pm_deg']:.1f} deg")
    if res.global_runs and c.global_recovery is not None:
        g, r = c.global_recovery, res.global_baseline["rule"]
        print(f"global starts ({res.global_runs} runs): chosen {g.success_rate:.1%} recovered, "
              f"median settle {_fmt(g.settle_median_s, '.2f')} s, excursion q99 "
              f"{_fmt(g.excursion_q99_m, '.3g')} m; rule {r.success_rate:.1%}, "
              f"{_fmt(r.settle_median_s, '.2f')} s, {_fmt(r.excursion_q99_m, '.3g')} m")
    print(f"wrote report.md, report.json, front.csv, front.json{', pareto.png' * bool(figs)} "
          f"to {args.out}")
    if dest is not None:
        try:
            _write_vehicle(dest, text, res, command, args.grid)
        except OSError as exc:
            print(f"mrpquad tune: cannot write {dest}: {exc}", file=sys.stderr)
            return 1
        print(f"wrote the chosen gains and the [tuning] record to {dest}")
    if not res.meets_constraints:
        print(f"mrpquad tune: no candidate meets the output bar {OUTPUT_BAR[0]:g} dB / "
              f"{OUTPUT_BAR[1]:g} deg; best effort {c.name} (output "
              f"{rc['output_disk_gm_db']:.2f} dB)", file=sys.stderr)
        return 1
    return 0
