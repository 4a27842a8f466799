"""Command-line interface: ``mrpquad <command> ...`` (also ``python -m mrpquad_ctrl``).

Commands
--------
``simulate``
    Run a named scenario (:mod:`mrpquad_ctrl.scenarios`) with the continuous hybrid simulator
    and the sampled-data one, and write into ``--out``:

    * ``fig1.png``, ``fig2.png``, ``fig3.png`` -- the paper's Figs. 1-3 (:mod:`.plots`);
    * ``metrics.json`` -- ``{"scenario": {...}, "continuous": {...}, "sampled": {...}}``, the
      last two being :func:`~mrpquad_ctrl.metrics.tracking_metrics` dictionaries
      (``"continuous"`` is ``null`` with ``--no-continuous``);
    * ``trajectory.csv`` -- the sampled run, one row per sample, with a header line.

    The metrics table (continuous | sampled) is printed to stdout.

``linearize``
    Trim at hover, linearize and write the gain-analysis report (:mod:`.analysis`).
``fmu build``
    Build ``MRPQuadController.fmu`` (and optionally the C plant FMU) and validate them
    (:mod:`mrpquad_fmu`).
``cosim``
    Co-simulate the controller FMU against a plant FMU through fmpy (:mod:`.cosim`).

Each command module provides ``add_<name>_parser(subparsers)``, which registers its
sub-parser with ``func`` set to its ``run_<name>(args) -> int`` handler.

Exit codes: 0 success; 2 bad command line or input (unknown scenario, a non-positive or
non-finite number, an infeasible trajectory) -- a one-line message on stderr, no traceback;
1 an output file could not be written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from . import __version__
from .iosys import closed_loop_iosys
from .metrics import tracking_metrics
from .plots import fig1_path, fig2_errors, fig3_saturation
from .scenarios import SCENARIOS, get_scenario
from .signals import STATE_SLICE
from .simulate import simulate_hybrid, simulate_sampled

__all__ = ["build_parser", "main"]

#: Units shown next to the metric names in the printed table.
_UNITS = {
    "rms_pos_err": "m", "final_pos_err": "m", "thrust_min": "N", "thrust_max": "N",
    "max_tau": "N m", "sat_p_active_until": "s", "net_yaw_rotation": "rad",
}


class CLIError(ValueError):
    """A user error reported as a one-line message with exit code 2."""


def _positive(name: str, x: float) -> float:
    if not (math.isfinite(x) and x > 0.0):
        raise CLIError(f"{name} must be a finite number > 0, got {x!r}")
    return x


def build_parser() -> argparse.ArgumentParser:
    """The ``mrpquad`` argument parser (one sub-parser per command)."""
    parser = argparse.ArgumentParser(
        prog="mrpquad",
        description="MRP-based hybrid backstepping quadrotor controller (mrpquad).")
    parser.add_argument("--version", action="version", version=f"mrpquad {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    sim = sub.add_parser(
        "simulate", help="simulate a scenario (continuous hybrid + sampled-data)",
        description="Simulate a scenario with the continuous hybrid simulator and the "
                    "sampled-data one; write fig1-3.png, metrics.json and trajectory.csv.")
    sim.add_argument("--scenario", default="paper",
                     help=f"scenario name ({', '.join(SCENARIOS)}; default: paper)")
    sim.add_argument("--out", required=True, type=Path, metavar="DIR",
                     help="output folder (created if needed)")
    sim.add_argument("--t-final", type=float, default=None, metavar="S",
                     help="horizon in s (default: the scenario's, 60 s for paper)")
    sim.add_argument("--dt", type=float, default=0.01, metavar="S",
                     help="sample period of the sampled-data run in s (default: 0.01)")
    sim.add_argument("--no-continuous", action="store_true",
                     help="skip the continuous hybrid run (sampled-data only)")
    sim.set_defaults(func=_cmd_simulate)

    from mrpquad_fmu import add_fmu_parser

    from .analysis import add_linearize_parser
    from .cosim import add_cosim_parser

    add_linearize_parser(sub)
    add_fmu_parser(sub)
    add_cosim_parser(sub)
    return parser


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def format_table(blocks: dict[str, dict | None]) -> str:
    """Plain-text table, one column per block (``None`` blocks show "-")."""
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


def _cmd_simulate(args: argparse.Namespace) -> int:
    sc = get_scenario(args.scenario)
    t_final = _positive("--t-final", args.t_final) if args.t_final is not None else sc.t_final
    dt = _positive("--dt", args.dt)
    if dt > t_final:
        raise CLIError(f"--dt ({dt:g} s) must not exceed the horizon ({t_final:g} s)")
    cl = closed_loop_iosys(sc.trajectory, sc.params)
    res_c = None if args.no_continuous else simulate_hybrid(cl, sc.x0, t_final)
    res_s = simulate_sampled(cl, sc.x0, t_final, dt=dt)
    m_c = None if res_c is None else tracking_metrics(res_c, params=sc.params)
    m_s = tracking_metrics(res_s, params=sc.params)
    x0 = np.asarray(sc.x0, dtype=float)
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
        },
        "continuous": m_c,
        "sampled": m_s,
    }
    out: Path = args.out
    main_res = res_c if res_c is not None else res_s
    try:
        out.mkdir(parents=True, exist_ok=True)
        fig1_path(main_res, out / "fig1.png")
        fig2_errors(main_res, out / "fig2.png", res_sampled=res_s if res_c is not None else None,
                    params=sc.params)
        fig3_saturation(main_res, out / "fig3.png", params=sc.params)
        (out / "metrics.json").write_text(
            json.dumps(report, indent=2, ensure_ascii=False, allow_nan=False) + "\n",
            encoding="utf-8")
        _write_csv(res_s, out / "trajectory.csv")
    except OSError as exc:
        print(f"mrpquad simulate: cannot write to {out}: {exc}", file=sys.stderr)
        return 1
    print(f"scenario {sc.name}: {sc.description}; t_final = {t_final:g} s, dt = {dt:g} s")
    print(format_table({"continuous": m_c, "sampled": m_s}))
    print(f"wrote fig1.png fig2.png fig3.png metrics.json trajectory.csv to {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mrpquad`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, message printed)
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except ValueError as exc:  # CLIError, unknown scenario, MRPQuadError (all ValueError)
        print(f"mrpquad {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
