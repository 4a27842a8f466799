"""``mrpquad linearize --along NAME``: the sampled loop linearized along a reference
(Floquet multipliers of a periodic orbit, frozen-time margins against time)."""

from __future__ import annotations

import argparse
import math
import sys

from ..errors import LinearizeInputError
from ..progress import compile_note, wants_progress
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["run_along"]

#: Options of the hover analysis that have no meaning along a reference, with their
#: defaults (a value other than the default is refused).
_HOVER_ONLY = {"position": (0.0, 0.0, 1.0), "yaw": 0.0, "climb_rate": 0.0,
               "plant_mass_ratio": 1.0, "plant_inertia_ratio": 1.0, "sweeps": False,
               "sweep_points": None, "computation_delay": False, "no_sampled": False,
               "controller": "mrp_hybrid", "require_margins": False}


def _refuse_hover_options(args: argparse.Namespace) -> None:
    for name, default in _HOVER_ONLY.items():
        v = getattr(args, name, default)
        if (tuple(v) if isinstance(v, list) else v) != default:
            opt = "--" + name.replace("_", "-")
            if name == "no_sampled":
                opt = "--continuous-only"
            raise LinearizeInputError(f"{opt} belongs to the hover analysis; it cannot be "
                                      f"combined with --along (the sampled loop along the "
                                      f"reference is analysed)")


#: Samples of the frozen-time margins without ``--margin-points`` (every sample of a shorter
#: run).
DEFAULT_MARGIN_POINTS = 50


def _check_margin_points(points: int, samples: int, run: str, dt: float) -> None:
    """``--margin-points`` may not exceed the samples of the run it is spread over."""
    if points > samples:
        raise LinearizeInputError(f"--margin-points {points} is more than the {samples} "
                                  f"samples of the run ({run} at --dt {dt:g} s); allowed: 1 .. "
                                  f"{samples}")


def _trajectory_args(items: list[str] | None) -> dict:
    """``--along-arg NAME=VALUE`` values as a dict of finite numbers."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise LinearizeInputError(f"--along-arg must be NAME=VALUE, got {item!r}")
        try:
            v = float(value)
        except ValueError:
            raise LinearizeInputError(f"--along-arg {name.strip()} must be a number, got "
                                      f"{value!r}") from None
        out[name.strip()] = finite_number(f"--along-arg {name.strip()}", v, False,
                                          LinearizeInputError)
    return out


def run_along(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad linearize --along NAME``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 the orbit is stable (every Floquet multiplier inside the unit circle; a
        non-periodic run: written); 1 the orbit is unstable, or the output cannot be
        written. Bad input (an unknown name, a non-periodic reference without
        ``--horizon``, a period that is not a whole number of samples, hover-only options)
        raises a :class:`~mrpquad_ctrl.errors.MRPQuadError` (exit code 2).
    """
    from ..analysis.along import linearize_along
    from ..analysis.along_margins import margins_along
    from ..analysis.along_report import write_along_report

    _refuse_hover_options(args)
    dt = finite_number("--dt", args.dt, True, LinearizeInputError)
    if dt > 1.0:
        raise LinearizeInputError(f"--dt must be at most 1 s, got {args.dt!r}")
    horizon = None
    if args.horizon is not None:
        horizon = finite_number("--horizon", args.horizon, True, LinearizeInputError)
        if horizon / dt > 1e6:
            raise LinearizeInputError(f"--horizon {args.horizon:g} s is more than 1e6 "
                                      f"samples of --dt {dt:g} s")
    if not 1 <= args.substeps <= 10_000:
        raise LinearizeInputError(f"--substeps must be in 1 .. 10000, got {args.substeps}")
    points = args.margin_points
    if points is not None:
        if points < 1:
            raise LinearizeInputError(f"--margin-points must be >= 1, got {points}")
        if horizon is not None:  # the run's samples are known before it is computed
            _check_margin_points(points, round(horizon / dt), f"--horizon {horizon:g} s", dt)
    vehicle = getattr(args, "vehicle", None)
    if args.gains is not None and vehicle is None:
        raise LinearizeInputError(f"--gains {args.gains} picks a vehicle preset's gains; it "
                                  f"has no effect without --vehicle")
    targs = _trajectory_args(args.along_arg)
    out = check_destination(args.out, args.overwrite)
    show = wants_progress(args.quiet)
    compile_note(show)

    def say(msg: str) -> None:
        if show:
            print(f"mrpquad linearize --along: {msg}", file=sys.stderr, flush=True)

    gains = args.gains or ("vehicle" if vehicle is not None else "paper")
    lin = linearize_along(args.along, None, dt, args.substeps, vehicle, gains=gains,
                          trajectory_args=targs, t_final=horizon, progress=say)
    if points is not None and horizon is None:
        _check_margin_points(points, lin.t.size, f"one period, {lin.period:g} s", dt)
    say("frozen-time margins")
    ma = margins_along(lin, DEFAULT_MARGIN_POINTS if points is None else points)
    try:
        with staged_folder(out, "linearize") as tmp:
            files = write_along_report(lin, ma, tmp, gains, figures=not args.no_figures,
                                       transitions=args.save_transitions)
    except OSError as exc:
        print(f"mrpquad linearize: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    plant = f"vehicle {lin.vehicle} (realistic plant)" if lin.vehicle else "rigid body"
    print(f"along {lin.trajectory}: {plant}, {gains} gains, dt = {lin.dt:g} s, "
          f"{len(lin.states)} coordinates")
    th = ma.thinnest
    if th.get("channel") is not None:
        print(f"frozen-time margins: thinnest balanced disk gain margin "
              f"{th['disk_gm_db']:.2f} dB ({th['channel']}) at t = {th['t']:.4g} s")
    else:
        print(f"frozen-time margins: the frozen loop is unstable at t = {th['t']:.4g} s")
    code = 0
    if lin.period is not None:
        lg = lin.log_multipliers()
        rad = lg.real.max()
        shown = ", ".join(f"{math.exp(v):.4g}" if v < 709 else f"e^{v:.0f}"
                          for v in lg.real[:4])
        print(f"period {lin.period:g} s ({lin.t.size} samples), orbit return error "
              f"{lin.orbit_residual:.2e}: largest |Floquet multipliers| {shown}")
        if rad < 0.0:
            print(f"the periodic orbit is stable (spectral radius {math.exp(rad):.4g} < 1)")
        else:
            shown = f"e^{rad:.0f}" if rad >= 709 else f"{math.exp(rad):.4g}"
            print(f"mrpquad linearize: warning: the periodic orbit is unstable (spectral "
                  f"radius {shown} >= 1)", file=sys.stderr)
            code = 1
    print(f"wrote {', '.join(files)} to {args.out}")
    return code

