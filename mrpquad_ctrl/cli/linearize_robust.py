"""``mrpquad linearize --robust``: stability and margins over a grid of plant uncertainty
(:func:`mrpquad_ctrl.analysis.robust.robust_grid`)."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..errors import LinearizeInputError
from ..progress import compile_note, progress_bar, wants_progress
from .output import check_destination, staged_folder

__all__ = ["robust_estimate", "run_robust"]


def _range(opt: str, v):
    if v is None:
        return None
    lo, hi, n = v
    if n != int(n) or int(n) < 1:
        raise LinearizeInputError(f"{opt} needs LO HI N with N a whole number >= 1, got {v}")
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
        raise LinearizeInputError(f"{opt} needs finite LO <= HI, got {v}")
    return (lo, hi, int(n))


#: Keys of a ``--robust-spec`` TOML file: ``[lo, hi, n]`` ranges (or one number), and the
#: delays as a list of samples.
SPEC_KEYS = ("mass_ratio", "inertia_ratio", "tau_m", "delay")


def _spec(path) -> dict:
    """The grid of a ``--robust-spec`` file, each key checked (unknown keys refused)."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            spec = tomllib.load(fh)
    except OSError as exc:
        raise LinearizeInputError(f"--robust-spec: cannot read {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise LinearizeInputError(f"--robust-spec {path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise LinearizeInputError(f"--robust-spec {path}: not UTF-8 text (byte "
                                  f"{exc.object[exc.start]:#04x} at offset {exc.start})") from None
    if not spec:
        raise LinearizeInputError(f"--robust-spec {path} holds no grid: give at least one of "
                                  f"the keys {', '.join(SPEC_KEYS)}")
    bad = sorted(set(spec) - set(SPEC_KEYS))
    if bad:
        raise LinearizeInputError(f"--robust-spec {path}: unknown key(s) {', '.join(bad)}; "
                                  f"the keys are {', '.join(SPEC_KEYS)}")
    out = {}
    for k in ("mass_ratio", "inertia_ratio", "tau_m"):
        v = spec.get(k)
        if v is None:
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = float(v)
        elif isinstance(v, list) and len(v) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            out[k] = _range(f"--robust-spec {k}", tuple(float(x) for x in v))
        else:
            raise LinearizeInputError(f"--robust-spec {path}: {k} must be a number or "
                                      f"[lo, hi, n], got {v!r}")
    if "delay" in spec:
        d = spec["delay"]
        if not (isinstance(d, list) and d and all(x in (0, 1) and not isinstance(x, bool)
                                                  for x in d)):
            raise LinearizeInputError(f"--robust-spec {path}: delay must be a list of 0 "
                                      f"and/or 1 (samples), got {d!r}")
        out["delay"] = tuple(int(x) for x in d)
    return out


#: Measured wall time of one grid point on one core (s; ``benchmarks``-style timing of
#: ``robust_grid(..., workers=1)``, right within a factor of about 2-3 on a loaded machine):
#: at hover, per rigid-body / realistic-plant point; along a periodic reference, per sample
#: of the run a point simulates (the settling time, 30 s, and one period, at ``--dt``).
_HOVER_POINT_S = {"rigid": 0.21, "realistic": 1.05}
_ALONG_SAMPLE_S = {"rigid": 1.3e-3, "realistic": 2.6e-3}
_ALONG_SETTLE_S = 30.0


def robust_estimate(points: int, realistic: bool, workers: int, dt: float,
                    period: float | None = None) -> float:
    """Up-front estimate of the wall time of a robust grid (s).

    Parameters
    ----------
    points : int
        Grid points.
    realistic : bool
        Whether the plant is a vehicle's realistic plant (rotor lag, mixer).
    workers : int
        Processes running points at the same time.
    dt : float
        Sample period (s).
    period : float, optional
        The reference's period (s) with ``--along``; None at hover.

    Returns
    -------
    float
        Seconds (measured costs per point; right within a factor of about 2-3).
    """
    kind = "realistic" if realistic else "rigid"
    if period is None:
        per_point = _HOVER_POINT_S[kind]
    else:
        per_point = _ALONG_SAMPLE_S[kind] * (_ALONG_SETTLE_S + period) / dt
    return points * per_point / max(1, min(workers, points))


def _check_time(points: int, realistic: bool, workers: int, dt: float,
                period: float | None) -> None:
    from .sweep import MAX_HOURS, _human_time

    seconds = robust_estimate(points, realistic, workers, dt, period)
    if seconds > MAX_HOURS * 3600:
        where = "at hover" if period is None else f"along a {period:g} s period"
        raise LinearizeInputError(
            f"the robust grid of {points} points {where} on {workers} core(s) would take "
            f"about {_human_time(seconds)}, more than the {MAX_HOURS:g} h limit; use fewer "
            f"points per axis (or more --workers)")


def _markdown(d: dict, figure: str | None) -> str:
    w = d["worst"]
    lines = [f"# Robust stability of the sampled loop ({d['reference']})", "",
             (f"Vehicle: {d['vehicle'] or 'rigid body (eq 6)'}; dt = {d['dt']:g} s; "
             f"{len(d['points'])} grid points; stable at "
             f"{100 * d['stable_fraction']:.0f} % of them."), "",
             "Grid: " + "; ".join(f"{k} = {', '.join(f'{x:.4g}' for x in v)}"
                                  for k, v in d["axes"].items() if v and v[0] is not None),
             "", "## Worst case", ""]
    def f(x) -> str:
        return "n/a" if x is None else f"{x:.4g}"

    vals = ", ".join(f"{k} = {f(w[k])}" for k in ("mass_ratio", "inertia_ratio", "tau_m",
                                                  "delay"))
    lines.append(f"{vals}: stable = {w['stable']}, spectral radius = {f(w['radius'])}, worst "
                 f"disk gain margin = {f(w['disk_gm_db'])} dB, delay margin = "
                 f"{f(w['delay_margin_samples'])} samples. {w['note']}")
    ws = d.get("worst_stable")
    if ws is not None and not w["stable"]:
        lines += ["", (f"Worst stable point: mass_ratio = {f(ws['mass_ratio'])}, inertia_ratio = "
                      f"{f(ws['inertia_ratio'])}, tau_m = {f(ws['tau_m'])}, delay = "
                      f"{f(ws['delay'])}: disk gain margin {f(ws['disk_gm_db'])} dB, delay "
                      f"margin {f(ws['delay_margin_samples'])} samples.")]
    lines.append("")
    if figure:
        lines += [f"![{figure}]({figure})", ""]
    return "\n".join(lines)


def run_robust(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad linearize --robust``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 the loop is stable at every grid point; 1 at some point it is not (or has no
        equilibrium), or the output cannot be written. Bad input raises a
        :class:`~mrpquad_ctrl.errors.MRPQuadError` (exit code 2).
    """
    from ..analysis.robust import MAX_GRID_POINTS, robust_grid

    kw = {"mass_ratio": _range("--mass-range", args.mass_range) or 1.0,
          "inertia_ratio": _range("--inertia-range", args.inertia_range) or 1.0,
          "tau_m": _range("--tau-m-range", args.tau_m_range),
          "delay": tuple(args.delays) if args.delays else (0,)}
    if args.robust_spec is not None:
        if any(v is not None for v in (args.mass_range, args.inertia_range, args.tau_m_range,
                                       args.delays)):
            raise LinearizeInputError("--robust-spec gives the grid; it cannot be combined "
                                      "with --mass-range, --inertia-range, --tau-m-range or "
                                      "--delays")
        kw.update(_spec(args.robust_spec))
    if args.workers is not None and args.workers < 1:
        raise LinearizeInputError(f"--workers must be >= 1, got {args.workers}")
    vehicle = getattr(args, "vehicle", None)
    out = check_destination(args.out, args.overwrite)
    show = wants_progress(args.quiet)
    compile_note(show)
    traj = None
    if args.along is not None:
        from ..analysis.along import build_along_loop

        traj = build_along_loop(args.along, None, vehicle, args.gains or "vehicle")[0] \
            .trajectory
    n = 1
    for k in ("mass_ratio", "inertia_ratio", "tau_m"):
        v = kw[k]
        n *= v[2] if isinstance(v, tuple) else 1
    n *= len(set(kw["delay"]))
    if n <= MAX_GRID_POINTS:  # a larger grid: refused by robust_grid, naming its size
        import os

        from .checks import finite_number

        dt = finite_number("--dt", args.dt, True, LinearizeInputError)
        workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
        _check_time(n, vehicle is not None, workers, dt, None if traj is None else traj.period)
    with progress_bar(n, "robust grid", unit="points", enabled=show) as upd:
        grid = robust_grid(None, vehicle, gains=args.gains or "vehicle", trajectory=traj,
                           dt=args.dt, workers=args.workers, progress=upd, **kw)
    d = grid.to_dict()
    varying = [k for k, v in grid.axes.items() if len(v) > 1]
    try:
        with staged_folder(out, "linearize") as tmp:
            fig = None
            if len(varying) >= 2 and not args.no_figures:
                from .. import plots
                from ..analysis.along_figures import robust_map_figure

                fig = "robust_map.png"
                plots.save_figure(robust_map_figure(grid, varying[0], varying[1]), tmp / fig)
            (tmp / "robust.json").write_text(json.dumps(d, indent=1, allow_nan=False) + "\n",
                                             encoding="utf-8")
            (tmp / "robust.md").write_text(_markdown(d, fig), encoding="utf-8")
    except OSError as exc:
        print(f"mrpquad linearize: cannot write to {args.out}: {exc}", file=sys.stderr)
        return 1
    w = grid.worst()
    vals = ", ".join(f"{k} = {v:.4g}" for k, v in w.values.items() if v is not None)
    print(f"robust grid ({grid.reference}): {len(grid.points)} points, stable at "
          f"{100 * d['stable_fraction']:.0f} %; worst at {vals}: "
          + (f"disk gain margin {w.disk_gm_db:.2f} dB" if w.stable else
             f"unstable ({w.note or f'spectral radius {w.radius:.4g}'})"))
    ws = grid.worst_stable()
    if ws is not None and not w.stable:
        vs = ", ".join(f"{k} = {v:.4g}" for k, v in ws.values.items() if v is not None)
        print(f"worst stable point: {vs}: disk gain margin {ws.disk_gm_db:.2f} dB")
    print(f"wrote robust.json, robust.md{', robust_map.png' if fig else ''} to {args.out}")
    return 0 if all(p.stable for p in grid.points) else 1
