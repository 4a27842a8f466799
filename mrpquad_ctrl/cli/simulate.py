"""``mrpquad simulate``: run a scenario, write figures, metrics.json and trajectory.csv."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import CLIError
from ..iosys import closed_loop_iosys
from ..metrics import rotor_metrics, tracking_metrics
from ..plots import fig1_path, fig2_errors, fig3_saturation, fig4_rotor_speeds
from ..progress import compile_note, progress_bar, wants_progress
from ..scenarios import PlantChoice, Scenario, get_scenario
from ..signals import STATE_SLICE
from ..simulate import simulate_hybrid, simulate_sampled
from .checks import check_step, finite_number
from .output import check_destination, staged_folder

__all__ = ["MAX_SATURATION_SHARE", "format_table", "rotor_failure", "run"]


#: Units shown next to the metric names in the printed table.
_UNITS = {
    "rms_pos_err": "m", "final_pos_err": "m", "thrust_min": "N", "thrust_max": "N",
    "max_tau": "N m", "sat_p_active_until": "s", "net_yaw_rotation": "rad",
    "max_rotor_speed": "rad/s", "rotor_speed_max": "rad/s",
}


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def format_table(blocks: dict[str, dict | None]) -> str:
    """Plain-text table, one column per block (``None`` blocks show "-").

    Parameters
    ----------
    blocks : dict
        Column name -> metrics dictionary (or None).

    Returns
    -------
    str
    """
    names = list(blocks)
    keys: list[str] = []
    for b in blocks.values():
        for k in b or {}:
            if k not in keys:
                keys.append(k)

    def label(k):
        u = _UNITS.get(k)
        if u is None and k.startswith("rms_pos_err"):
            u = "m"
        if u is None and k.startswith("settle_time"):
            u = "s"
        return f"{k} ({u})" if u else k

    rows = [[label(k)] + [_fmt((blocks[n] or {}).get(k)) for n in names] for k in keys]
    head = ["metric"] + names
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    line = "  ".join(h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in
                     enumerate(zip(head, widths)))
    out = [line, "-" * len(line)]
    for r in rows:
        out.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                             enumerate(zip(r, widths))))
    return "\n".join(out)


def _write_csv(res, path: Path) -> None:
    e_th = np.linalg.norm(res.diag("theta_err"), axis=1)
    cols = np.column_stack([res.t, res.j, res.h, res.x[:, STATE_SLICE["p"]], res.ref[:, 0:3],
                            e_th, res.diag("T"), res.diag("tau")])
    header = ("t,j,h,p_x,p_y,p_z,pd_x,pd_y,pd_z,theta_err_norm,T,tau_x,tau_y,tau_z")
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.10g")


#: Why ``--plant realistic`` has no continuous run.
CONTINUOUS_SKIPPED = ("skipped: the continuous hybrid simulator integrates the 13-state rigid "
                      "body of eq (6); the realistic plant (rotor states, commands held "
                      "through the mixer, sampled sensor noise) runs sampled-data only")


#: Why gains with controller states have no continuous run.
INTEGRAL_SKIPPED = ("skipped: the gains have controller states (integral action k_i > 0 or "
                    "rotor-lag compensation tau_c > 0), which the sampled-data run carries; "
                    "the continuous hybrid simulator integrates the plant's states only")


def _plant_choice(args: argparse.Namespace, sc: Scenario
                  ) -> tuple[PlantChoice, tuple[str, ...]]:
    """The plant of ``--plant/--vehicle/--noise/--seed`` (defaults: the scenario's plant) and
    the gain sets to fly."""
    if args.seed is not None and not args.noise:
        raise CLIError("--seed needs --noise (the seed is the sensor noise's)")
    if args.compare_gains and args.gains is not None:
        raise CLIError("--compare-gains runs both gain sets; drop --gains")
    kind = args.plant or ("realistic" if sc.vehicle is not None else "ideal")
    if (args.vehicle is None and sc.vehicle is None and kind == "ideal"
            and (args.gains or args.compare_gains)):
        flag = "--compare-gains" if args.compare_gains else f"--gains {args.gains}"
        raise CLIError(f"{flag} picks a vehicle preset's gains; it has no effect on the "
                       f"ideal plant without --vehicle (the paper vehicle flies the paper's "
                       f"gains)")
    if args.no_continuous and (kind == "realistic" or args.compare_gains):
        why = ("--plant realistic" if kind == "realistic" else "--compare-gains")
        raise CLIError(f"--no-continuous has no effect with {why}: it runs sampled-data only")
    vehicle = args.vehicle or sc.vehicle or ("ardrone2" if kind == "realistic" else "paper")
    seed = (0 if args.seed is None else args.seed) if args.noise else None
    if seed is not None and seed < 0:
        raise CLIError(f"--seed must be an integer >= 0, got {seed}")
    prio = sc.mixer_priority if kind == "realistic" else None
    choice = PlantChoice(kind, vehicle, noise=args.noise, seed=seed, mixer_priority=prio)
    gains = ("vehicle", "paper") if args.compare_gains else (args.gains or "vehicle",)
    return choice, gains


def _runs(name: str, choice: PlantChoice, gains: str, t_final: float, dt: float,
          continuous: bool, show: bool):
    """The scenario flown with one gain set: its Scenario and the continuous (optional) and
    sampled runs, each with a progress bar on a terminal."""
    sc = get_scenario(name, choice.controller_params(gains))
    cl = closed_loop_iosys(sc.trajectory, sc.params, plant=choice.plant())
    x0 = choice.initial_state(sc.x0)
    compile_note(show)
    res_c = None
    what = f" ({gains} gains)"
    if continuous:
        with progress_bar(t_final, f"continuous hybrid run{what}", enabled=show) as upd:
            res_c = simulate_hybrid(cl, x0, t_final, progress=upd)
    noise = {} if sc.noise_std is None or choice.kind != "ideal" else {
        "noise_std": sc.noise_std, "noise_key": sc.noise_key}  # the library's sensor noise
    with progress_bar(t_final, f"sampled-data run{what}", enabled=show) as upd:
        res_s = simulate_sampled(cl, x0, t_final, dt=dt, progress=upd, **noise)
    return sc, res_c, res_s


def _metrics(res, sc, rotor_params) -> dict | None:
    """Tracking metrics of a run, with the rotor usage on the realistic plant."""
    if res is None:
        return None
    m = tracking_metrics(res, params=sc.params)
    if rotor_params is not None:
        m.update(rotor_metrics(res, rotor_params))
    return m


def _termination(res) -> dict | None:
    return None if res is None else {"termination": res.termination, "message": res.message,
                                     "t_end": float(res.t[-1])}


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad simulate`` (see :mod:`mrpquad_ctrl.cli`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 every run reached ``t_final``; 1 a run diverged or hit the jump cap (its files are
        written, the console says when and why) or the output could not be written.
    """
    if args.list:
        from .compare import format_library

        print(format_library())
        return 0
    sc0 = get_scenario(args.scenario)  # an unknown name is reported before anything else
    if args.out is None:
        raise CLIError("--out DIR is required (or --list to list the scenarios)")
    choice, gain_sets = _plant_choice(args, sc0)
    t_final = (sc0.t_final if args.t_final is None
               else finite_number("--t-final", args.t_final, positive=True))
    dt = finite_number("--dt", args.dt, positive=True)
    check_step(dt, t_final)
    out = check_destination(args.out, args.overwrite)
    compare = len(gain_sets) > 1
    if choice.kind == "realistic":
        continuous_note = CONTINUOUS_SKIPPED
    elif compare:
        continuous_note = "skipped: --compare-gains compares sampled-data runs"
    elif args.no_continuous:
        continuous_note = "skipped: --no-continuous"
    elif sc0.noise_std is not None:
        continuous_note = ("skipped: the scenario's measurement noise is sampled (the "
                           "continuous hybrid simulator measures exactly)")
    elif any(choice.controller_params(g).has_integral for g in gain_sets):
        continuous_note = INTEGRAL_SKIPPED
    else:
        continuous_note = "run"
    show = wants_progress(args.quiet)
    rotor_params = choice.rotorcraft_params
    flown = {g: _runs(args.scenario, choice, g, t_final, dt, continuous_note == "run", show)
             for g in gain_sets}
    sc, res_c, res_s = flown[gain_sets[0]]
    m_c = _metrics(res_c, sc, rotor_params)
    m_s = _metrics(res_s, sc, rotor_params)
    x0 = np.asarray(sc.x0, dtype=float)
    runs = {"continuous": res_c, "sampled": res_s}
    columns = {"continuous": m_c, "sampled": m_s}
    if compare:
        sc_p, _, res_p = flown["paper"]
        runs = {"sampled": res_s, "sampled_paper_gains": res_p}
        columns = {"sampled (vehicle gains)": m_s,
                   "sampled (paper gains)": _metrics(res_p, sc_p, rotor_params)}
    report = {
        "mrpquad_version": __version__,
        "scenario": {
            "name": sc.name,
            "description": sc.description,
            "trajectory": repr(sc.trajectory),
            "params": sc.params.to_dict(),
            "initial_state": {
                "description": sc.initial_state_description,
                **{k: x0[sl].tolist() for k, sl in STATE_SLICE.items()},
            },
            "t_final": float(t_final),
            "dt": float(dt),
            "measurement_noise_std": (None if sc.noise_std is None or choice.kind != "ideal"
                                      else sc.noise_std.tolist()),
        },
        "plant": {**choice.to_dict(), "gains": "compare" if compare else gain_sets[0],
                  "continuous_run": continuous_note},
        "termination": {k: _termination(r) for k, r in runs.items()},
        "continuous": m_c,
        "sampled": m_s,
    }
    if compare:
        report["scenario"]["params_paper_gains"] = sc_p.params.to_dict()
        report["sampled_paper_gains"] = columns["sampled (paper gains)"]
    main_res = res_c if res_c is not None else res_s
    files = ["fig1.png", "fig2.png", "fig3.png", "metrics.json", "trajectory.csv"]
    try:
        with staged_folder(out, "simulate") as tmp:
            if compare:
                labels = ("sampled, vehicle gains", "sampled, paper gains")
                fig1_path(res_s, tmp / "fig1.png", res_second=res_p, labels=labels)
                fig2_errors(res_s, tmp / "fig2.png", res_sampled=res_p, params=sc.params,
                            labels=labels)
            else:
                fig1_path(main_res, tmp / "fig1.png")
                fig2_errors(main_res, tmp / "fig2.png",
                            res_sampled=res_s if res_c is not None else None, params=sc.params)
            fig3_saturation(main_res, tmp / "fig3.png", params=sc.params)
            if rotor_params is not None:
                named = [(f"{name} run ({choice.vehicle})", r)
                         for name, r in zip(columns, runs.values()) if r is not None]
                fig4_rotor_speeds(named, tmp / "fig4_rotors.png", rotor_params.omega_max)
                files.insert(3, "fig4_rotors.png")
            (tmp / "metrics.json").write_text(
                json.dumps(report, indent=2, ensure_ascii=False, allow_nan=False) + "\n",
                encoding="utf-8")
            _write_csv(res_s, tmp / "trajectory.csv")
            if compare:
                _write_csv(res_p, tmp / "trajectory_paper_gains.csv")
                files.append("trajectory_paper_gains.csv")
    except OSError as exc:
        print(f"mrpquad simulate: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    print(f"scenario {sc.name}: {sc.description}; t_final = {t_final:g} s, dt = {dt:g} s")
    noise = f", sensor noise seed {choice.seed}" if choice.noise else ""
    print(f"plant {choice.kind} ({choice.vehicle}{noise}); gains "
          f"{' vs '.join(gain_sets)}; continuous hybrid run: {continuous_note}")
    print(format_table(columns))
    print(f"wrote {' '.join(files)} to {args.out}")
    failed = [(k, r) for k, r in runs.items() if r is not None and not r.completed]
    for k, r in failed:
        print(f"mrpquad simulate: the {k.replace('_', ' ')} run ended early "
              f"({r.termination}): {r.message}", file=sys.stderr)
    rotor_failures = [] if rotor_params is None else [
        (name, why) for name, m in columns.items() if m is not None
        for why in [rotor_failure(m)] if why is not None]
    for name, why in rotor_failures:
        print(f"mrpquad simulate: the {name} run failed: {why}", file=sys.stderr)
    return 1 if failed or rotor_failures else 0


#: A realistic run whose rotor commands are clipped in more than this share of the samples
#: is a failure (the controller is not in control of the vehicle).
MAX_SATURATION_SHARE = 0.5


def rotor_failure(metrics: dict) -> str | None:
    """Why a realistic run's rotor usage makes it a failure, or ``None``.

    Parameters
    ----------
    metrics : dict
        A run's metrics with :func:`~mrpquad_ctrl.metrics.rotor_metrics`' keys.

    Returns
    -------
    str or None
        The reason: the rotors saturated in more than :data:`MAX_SATURATION_SHARE` of the
        samples, or the largest rotor speed exceeds the limit.
    """
    share = metrics.get("rotor_saturation_share")
    top, limit = metrics.get("max_rotor_speed"), metrics.get("rotor_speed_max")
    if share is not None and share > MAX_SATURATION_SHARE:
        return (f"the rotors were saturated in {100 * share:.1f} % of the samples (more than "
                f"{100 * MAX_SATURATION_SHARE:g} %): the vehicle cannot follow this reference")
    if top is not None and limit is not None and top > limit * (1.0 + 1e-9):
        return (f"the largest rotor speed {top:.6g} rad/s exceeds the limit {limit:.6g} rad/s")
    return None
