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

    ``--plant realistic [--vehicle NAME] [--noise [--seed K]]`` flies the scenario on the
    realistic plant of a preset with a rotor model (default ``ardrone2``; rotor lag and
    limits, mixer, drag, seeded sensor noise), sampled-data only (the continuous run is
    skipped and the console and ``metrics.json`` say so); ``--gains {paper,vehicle}`` picks
    the paper's gains or the preset's recommended ones, both with the vehicle's m, J.
    ``metrics.json`` has a ``plant`` block (kind, vehicle, gains, noise, seed, what happened
    to the continuous run) and, on the realistic plant, the rotor usage
    (:func:`~mrpquad_ctrl.metrics.rotor_metrics`); ``fig4_rotors.png`` shows the rotor speeds
    against their limit. ``--compare-gains`` flies both gain sets (sampled-data): two
    metrics columns, ``"sampled"`` (vehicle gains) and ``"sampled_paper_gains"`` in
    ``metrics.json``, overlaid figures, ``trajectory_paper_gains.csv``.

``linearize``
    Trim at hover, linearize and write the gain-analysis report (:mod:`.analysis`).
``fmu build``
    Build ``MRPQuadController.fmu`` (and optionally the C plant FMU) and validate them
    (:mod:`mrpquad_fmu`).
``cosim``
    Co-simulate the controller FMU against a plant FMU through fmpy (:mod:`.cosim`).
``identify``
    Estimate the thrust and rotor-drag coefficients from a flight log and write a vehicle
    file, a report and a confidence figure (:mod:`mrpquad_ctrl.identify`).

The parser is built in :mod:`.parser`; each command has a handler module (:mod:`.simulate`,
:mod:`.linearize`, :mod:`.fmu`, :mod:`.cosim`) with ``run(args) -> int``, imported only when
that command runs, so ``mrpquad --help`` imports neither numba nor python-control, matplotlib
or fmpy.

Outputs are written as a set (:mod:`.output`): a folder holds one complete run or nothing
new; an existing output is replaced only with ``--overwrite``.

Exit statuses
-------------
0
    Done.
1
    Done, but the run or analysis found a failure: a simulation diverged (its files are
    written, with ``termination: "diverged"``, the time and the reason), a linearized loop
    is unstable, a co-simulation step was discarded, a built FMU does not validate, or an
    output could not be written.
2
    Bad input (unknown scenario, a non-positive or non-finite number, an infeasible
    trajectory, an output that exists without ``--overwrite``: a
    :class:`~mrpquad_ctrl.errors.MRPQuadError`) -- a one-line message on stderr, no
    traceback, nothing written.
130
    Interrupted (Ctrl-C): a one-line message, no traceback, no partial output.

Any other exception is a bug and shows its traceback.
"""

from __future__ import annotations

import sys

from ..errors import CLIError, MRPQuadError
from .interrupt import raise_if_interrupted, sigint_guard
from .parser import build_parser

__all__ = ["CLIError", "build_parser", "main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mrpquad`` console script; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (0, 1, 2 or 130; see the module docstring).
    """
    command = "mrpquad"
    with sigint_guard():
        try:
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help/--version (0) or a usage error (2, printed)
                return exc.code if isinstance(exc.code, int) else 2
            if args.command is None:
                parser.print_help(sys.stderr)
                return 2
            command = f"mrpquad {args.command}"
            args.argv = list(sys.argv[1:] if argv is None else argv)  # recorded by `tune`
            try:
                rc = int(args.func(args))
            except MRPQuadError as exc:
                raise_if_interrupted()  # an interrupt some library turned into an error
                print(f"{command}: error: {exc}", file=sys.stderr)
                return 2
            raise_if_interrupted()
            return rc
        except KeyboardInterrupt:
            print(f"{command}: interrupted; no partial output was kept", file=sys.stderr)
            _forget_unhandled_interrupt()
            return 130


def _forget_unhandled_interrupt() -> None:
    """Clear CPython's "unhandled KeyboardInterrupt" flag after the interrupt was handled.

    CPython (3.11) sets that flag when a KeyboardInterrupt leaves code run from a string
    (``exec(source)``, as :mod:`dataclasses` and :mod:`collections` do while a module is
    imported) and, under ``python -m``, kills the process with SIGINT at exit (status -2
    instead of 130) even though the interrupt was caught. The flag is reset when the next
    string of code starts, so running an empty one clears it.
    """
    exec("None")  # noqa: S102 -- a constant, to reset the interpreter's flag
