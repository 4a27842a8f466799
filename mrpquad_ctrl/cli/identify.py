"""``mrpquad identify LOG``: rotor-drag and thrust coefficients from a flight log."""

from __future__ import annotations

import argparse
import math
import shlex
import sys

from ..errors import CLIError
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["run"]


def _names(text: str | None) -> list[str]:
    return [s for s in (text or "").split(",") if s.strip()]


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run (recorded in the outputs)."""
    parts = ["mrpquad", "identify", str(args.log), "--base", str(args.base), "--out",
             str(args.out), "--window", f"{args.window:g}"]
    if args.hold:
        parts += ["--hold", args.hold]
    if args.fit:
        parts += ["--fit", args.fit]
    if args.t_start is not None:
        parts += ["--t-start", f"{args.t_start:g}"]
    if args.t_end is not None:
        parts += ["--t-end", f"{args.t_end:g}"]
    return " ".join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad identify``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``identify`` options.

    Returns
    -------
    int
        0: the coefficients were identified and ``vehicle.toml`` written; 1: a coefficient
        came out negative with its 95 % interval below 0 (the report is written, no vehicle
        file), or the output cannot be written. Bad input (unreadable log, missing column,
        non-finite value, too few samples, a coefficient the flight does not excite, an
        unknown base preset) raises a :class:`~mrpquad_ctrl.errors.MRPQuadError`: exit 2.
    """
    from ..flight_logs import read_log
    from ..identify import identify, write_report
    from ..vehicles import load_vehicle

    window = finite_number("--window", args.window, True, CLIError)
    base = load_vehicle(args.base)
    out = check_destination(args.out, args.overwrite)
    log = read_log(args.log)
    t_range = None
    if args.t_start is not None or args.t_end is not None:
        t0 = -math.inf if args.t_start is None else finite_number("--t-start", args.t_start)
        t1 = math.inf if args.t_end is None else finite_number("--t-end", args.t_end)
        if not t0 < t1:
            raise CLIError(f"--t-start ({t0:g} s) must be before --t-end ({t1:g} s)")
        t_range = (max(t0, float(log.t[0])), min(t1, float(log.t[-1])))
        if not t_range[0] < t_range[1]:
            raise CLIError(f"--t-start/--t-end select no part of the log (it spans "
                           f"[{log.t[0]:g}, {log.t[-1]:g}] s)")
    res = identify(log, base, window=window, hold=_names(args.hold), fit=_names(args.fit),
                   t_range=t_range)
    command = _command(args)
    try:
        with staged_folder(out, "identify") as tmp:
            files = write_report(res, tmp, command=command, figure=not args.no_figures)
    except OSError as exc:
        print(f"mrpquad identify: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    for k in res.fitted:
        lo, hi = res.ci95(k)
        est = res.estimates[k]
        rel = f" = {100 * (hi - est) / abs(est):.2g} %" if est else ""
        print(f"{k:6s} = {est:.6g} +- {hi - est:.2g}{rel} (95 %: [{lo:.6g}, {hi:.6g}]; "
              f"base {res.base_values[k]:.5g})")
    for k, why in res.held.items():
        print(f"{k:6s} = {res.estimates[k]:.5g}  ({why})")
    print("residual RMS (body x, y, z) = "
          + ", ".join(f"{r:.3g}" for r in res.residual_rms) + " N; thrust scale "
          f"{res.thrust_scale:.4f}")
    if res.invalid():
        print(f"mrpquad identify: {', '.join(res.invalid())} identified negative (95 % "
              f"interval below 0): the model does not fit this log; no vehicle.toml",
              file=sys.stderr)
        return 1
    print(f"wrote {', '.join(files)} to {args.out}")
    return 0
