"""``mrpquad compare``: one run of a library scenario per controller (``--list``: the
library). Outputs and exit statuses as ``mrpquad sweep`` (:mod:`.sweep`) with one run."""

from __future__ import annotations

import argparse

from ..errors import CLIError
from .sweep import run_and_write

__all__ = ["format_library", "run"]


def format_library(library=None) -> str:
    """The scenario library, one ``name  plant  description`` line per scenario.

    Parameters
    ----------
    library : str or Path, optional
        A scenario file of the library's schema (default: the packaged library).

    Returns
    -------
    str
    """
    from ..scenarios import get_scenario, scenario_names

    rows = [(n, get_scenario(n, library=library).plant,
             get_scenario(n, library=library).description) for n in scenario_names(library)]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    return "\n".join(f"{n.ljust(w0)}  {p.ljust(w1)}  {d}" for n, p, d in rows)


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad compare``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status.
    """
    if args.list:
        from .parser import _DEFAULT_CONTROLLERS

        ignored = [opt for opt, v, default in (
            ("--scenario", args.scenario, None), ("--out", args.out, None),
            ("--overwrite", args.overwrite, False), ("--t-final", args.t_final, None),
            ("--thrust-clamp", args.thrust_clamp, "scenario"), ("--seed", args.seed, 0),
            ("--simulator", args.simulator, "sampled"), ("--min-success", args.min_success, 0.0),
            ("--controllers", args.controllers, _DEFAULT_CONTROLLERS)) if v != default]
        if ignored:
            raise CLIError(f"--list prints the library and exits; {', '.join(ignored)} "
                           f"has no effect with it (only --scenario-file does)")
        print(format_library(args.scenario_file))
        return 0
    return run_and_write(args, 1)
