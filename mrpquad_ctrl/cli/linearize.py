"""``mrpquad linearize``: trim at hover, linearize, write the gain-analysis report (with
``--along NAME``: the sampled loop along a reference, :mod:`.linearize_along`)."""

from __future__ import annotations

import argparse
import sys

from mrpquad_models import quadrotor_iosys

from ..analysis import analyze_hover, sensitivity_sweeps, sweep_grids, write_report
from ..analysis.actuator import analyze_vehicle_hover
from ..analysis.poles import pole_summary
from ..analysis.verdict import THRESHOLD_LIMITS, MarginThresholds
from ..errors import LinearizeInputError
from ..params import ControllerParams
from ..progress import compile_note, progress_bar, wants_progress
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["run"]


#: Accepted command-line ranges: beyond them the trim and the margins lose their meaning
#: (finite differences at 1e300 m, a "sampled" loop at one sample per hour).
MAX_POSITION_M = 1e4
MAX_CLIMB_RATE = 50.0
MAX_DT = 1.0
MAX_RATIO = 10.0


def _unstable_loops(res) -> list[str]:
    """One line per loop whose closed loop is unstable (continuous and sampled)."""
    lines = []
    for label, margins in (("continuous", res.margins),
                           (f"sampled {res.sampled.dt:g} s" if res.sampled else "", None
                            if res.sampled is None else res.sampled.margins)):
        for m in (margins or {}).values():
            if not m.closed_loop_stable:
                lines.append(f"{label} loop {m.channel} (plant {m.location}) is unstable: "
                             f"its margins are not applicable")
    return lines


def _thresholds(args: argparse.Namespace) -> MarginThresholds:
    """The margin floors of the command line, each checked against its accepted range."""
    vals = {}
    for name, (lo, hi) in THRESHOLD_LIMITS.items():
        x = getattr(args, name)
        opt = "--" + name.replace("_", "-")
        if x is None:
            vals[name] = None
            continue
        v = finite_number(opt, x, False, LinearizeInputError)
        if not lo <= v <= hi:
            raise LinearizeInputError(f"{opt} must be in [{lo:g}, {hi:g}], got {x!r}")
        vals[name] = v
    return MarginThresholds(**vals)


def _multiloop_line(res) -> str | None:
    """The judged loop's multi-loop disk margins in one line (None when not computed)."""
    v = res.verdict
    if v is None or not v.multiloop:
        return None
    ml = res.sampled.multiloop if v.domain == "sampled" else res.multiloop
    label = f"sampled (dt = {v.dt:g} s)" if v.domain == "sampled" else "continuous"
    if not v.stable:
        return f"{label} multi-loop disk margins: not applicable (closed loop unstable)"
    parts = [f"{where} {d.gm_db:.2f} dB / {d.pm_deg:.1f} deg at {d.omega:.3g} rad/s"
             for where, d in ml.items()]
    return f"{label} multi-loop disk margins: " + ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad linearize``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 every analysed loop is stable (a warning line on stderr for every loop or
        multi-loop margin below the floors of ``--min-disk-gm-db``, ``--min-disk-pm-deg``,
        ``--min-delay-samples``); 1 a loop is unstable (a warning line per loop; the
        report marks its margins as not applicable and lists the sampled poles), or with
        ``--require-margins`` the margin verdict fails, or the output cannot be written.
        Bad input (non-finite or out-of-range numbers, no hover trim) raises a
        :class:`~mrpquad_ctrl.errors.MRPQuadError`, which ``mrpquad_ctrl.cli.main`` reports
        as a one-line message with exit code 2.
    """

    robust_opts = (("mass_range", None), ("inertia_range", None), ("tau_m_range", None),
                   ("delays", None), ("workers", None), ("robust_spec", None))
    if getattr(args, "robust", False):
        from .linearize_robust import run_robust

        return run_robust(args)
    for name, default in robust_opts:
        if getattr(args, name, default) != default:
            raise LinearizeInputError(f"--{name.replace('_', '-')} belongs to the uncertainty "
                                      f"grid; it has no effect without --robust")
    if getattr(args, "along", None) is not None:
        from .linearize_along import run_along

        return run_along(args)
    for name, default in (("horizon", None), ("substeps", 10), ("margin_points", None),
                          ("along_arg", None), ("save_transitions", False)):
        if getattr(args, name, default) != default:
            raise LinearizeInputError(f"--{name.replace('_', '-')} belongs to the analysis "
                                      f"along a reference; it has no effect without --along")

    def num(name: str, x: float, positive: bool = False, limit: float | None = None) -> float:
        v = finite_number(name, x, positive, LinearizeInputError)
        if limit is not None and abs(v) > limit:
            raise LinearizeInputError(f"{name} must be at most {limit:g} in magnitude, "
                                      f"got {x!r}")
        return v

    position = tuple(num("--position", float(v), limit=MAX_POSITION_M) for v in args.position)
    yaw = num("--yaw", args.yaw, limit=1e3)
    climb = num("--climb-rate", args.climb_rate, limit=MAX_CLIMB_RATE)
    dt = num("--dt", args.dt, positive=True, limit=MAX_DT)
    mr = num("--plant-mass-ratio", args.plant_mass_ratio, positive=True, limit=MAX_RATIO)
    ir = num("--plant-inertia-ratio", args.plant_inertia_ratio, positive=True,
             limit=MAX_RATIO)
    thresholds = _thresholds(args)
    controller = getattr(args, "controller", "mrp_hybrid")
    if controller != "mrp_hybrid" and args.sweeps:
        raise LinearizeInputError(f"--sweeps studies the MRP law's gains: it cannot be "
                                  f"combined with --controller {controller}")
    vehicle = getattr(args, "vehicle", None)
    if args.sweep_points is not None and not args.sweeps:
        raise LinearizeInputError("--sweep-points sets the points of the --sweeps studies; it "
                                  "has no effect without --sweeps")
    if args.gains is not None and vehicle is None:
        raise LinearizeInputError(f"--gains {args.gains} picks a vehicle preset's gains; it "
                                  f"has no effect without --vehicle")
    if args.computation_delay and args.no_sampled:
        raise LinearizeInputError("--computation-delay delays the sampled loop; it has no "
                                  "effect with --continuous-only")
    grids = sweep_grids(args.sweep_points) if args.sweeps else None
    out = check_destination(args.out, args.overwrite)
    show = wants_progress(args.quiet)
    compile_note(show)
    if vehicle is not None and (grids is not None or mr != 1.0 or ir != 1.0):
        raise LinearizeInputError("--vehicle uses the vehicle's own plant: it cannot be "
                                  "combined with --sweeps, --plant-mass-ratio or "
                                  "--plant-inertia-ratio")
    if show:
        print("mrpquad linearize: trim, linearization and margins...", file=sys.stderr,
              flush=True)
    kw = {"sampled": not args.no_sampled, "dt": dt,
          "computation_delay": args.computation_delay, "controller": controller,
          "thresholds": thresholds}
    if vehicle is not None:
        prm = None
        res = analyze_vehicle_hover(vehicle, args.gains or "vehicle", position=position,
                                    yaw=yaw, climb_rate=climb, **kw)
    else:
        prm = ControllerParams()
        plant = quadrotor_iosys(m=prm.m * mr, J=prm.J * ir, g=prm.g, name="plant")
        res = analyze_hover(position, yaw, climb, prm, plant, **kw)
    sweeps = None
    if grids is not None:
        total = sum(len(v) for v in grids.values())
        with progress_bar(total, "sweeps", unit="points", enabled=show) as upd:
            sweeps = sensitivity_sweeps(prm, position, yaw, climb, dt,
                                        sampled=not args.no_sampled, grids=grids,
                                        progress=upd)
    try:
        with staged_folder(out, "linearize") as tmp:
            files = write_report(res, tmp, sweeps, figures=not args.no_figures)
    except OSError as exc:
        print(f"mrpquad linearize: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    tr = res.trim
    if controller != "mrp_hybrid":
        from ..analysis.hover import controller_summary

        g = controller_summary(res.cl)["gains"]
        print(f"controller {controller}: " + ", ".join(f"{k} = {x:.4g}" for k, x in g.items()))
    if res.vehicle is not None:
        v = res.vehicle
        gains = f"{v['gains']} gains" if controller == "mrp_hybrid" else "its default gains"
        print(f"vehicle {v['name']}, {gains}, rotor lag tau_m = {v['tau_m']:g} s "
              f"({tr.states.size} plant states)")
    print(f"hover trim at {tuple(tr.position)} yaw {tr.yaw:g} rad: residual {tr.residual:.2e}, "
          f"T = {tr.controls[0]:.4f} N")
    print(f"continuous: {pole_summary(res.poles)}")
    if res.sampled is not None:
        delay = ", 1-sample computation delay" if res.sampled.delay else ""
        print(f"sampled (ZOH dt = {res.sampled.dt:g} s{delay}): "
              f"{pole_summary(res.sampled.poles, res.sampled.dt)}")
    for label, margins in (("continuous", res.margins),
                           ("sampled", None if res.sampled is None else res.sampled.margins)):
        stable = [m for m in (margins or {}).values() if m.closed_loop_stable]
        if stable:
            worst = min(stable, key=lambda m: m.delay_margin_s)
            print(f"{label}: smallest delay margin {worst.delay_margin_s * 1e3:.1f} ms "
                  f"({worst.channel}, plant {worst.location})")
    ml = _multiloop_line(res)
    if ml:
        print(ml)
    if res.verdict is not None:
        print(res.verdict.summary())
    print(f"wrote {', '.join(files)} to {args.out}")
    unstable = _unstable_loops(res)
    for line in unstable:
        print(f"mrpquad linearize: warning: {line}", file=sys.stderr)
    thin = [] if res.verdict is None else res.verdict.warnings()
    for line in thin:
        print(f"mrpquad linearize: warning: {line}", file=sys.stderr)
    if unstable:
        return 1
    if args.require_margins and res.verdict is not None and not res.verdict.passed:
        print("mrpquad linearize: margins below their floors (--require-margins): exit 1",
              file=sys.stderr)
        return 1
    return 0
