"""``mrpquad sweep`` (and the shared part of ``mrpquad compare``): a seeded campaign of a
library scenario, written as runs.csv, runs.parquet, summary.json and figures.

Exit status: 0 done; 1 a controller's success rate is below ``--min-success`` (default 0,
so a sweep reports its success rates without failing); 2 bad input (unknown scenario or
controller, a bad number, an output that exists without ``--overwrite``).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import CLIError
from ..progress import progress_bar, wants_progress
from .checks import finite_number
from .output import check_destination, staged_folder

__all__ = ["controller_names", "run", "run_and_write"]


def controller_names(text: str) -> list[str]:
    """``--controllers A,B`` as a list, checked against the batch controller table."""
    from ..campaigns.batch import CONTROLLERS

    names = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in names if c not in CONTROLLERS]
    if not names or bad:
        raise CLIError(f"--controllers: unknown {', '.join(bad) or '(none given)'}; valid: "
                       f"{', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise CLIError("--controllers: a name is given twice")
    return names


def _table(summary: dict) -> str:
    rows = [("controller", "success", "settle q50 (s)", "excess rot. q50 (rad)",
             "max att q95 (deg)")]
    for c, d in summary["controllers"].items():
        m = d["metrics"]

        def f(v):
            return "-" if v is None else f"{v:.3g}"

        rows.append((c, f"{100 * d['success_rate']:.1f} %", f(m["settle_time"]["q50"]),
                     f(m["excess_rotation"]["q50"]), f(m["max_att_err"]["q95"])))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows)


def run_and_write(args: argparse.Namespace, runs: int, scheduler=None,
                  chunk: int | None = None) -> int:
    """Validate, run the campaign, write the outputs, print the table; the exit status."""
    from ..campaigns.campaign import run_campaign, write_outputs
    from ..campaigns.library import load_scenario

    if args.out is None:
        raise CLIError("--out DIR is required")
    names = controller_names(args.controllers)
    sc = load_scenario(args.scenario)
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    tf = (None if args.t_final is None
          else finite_number("--t-final", args.t_final, positive=True))
    min_success = finite_number("--min-success", args.min_success)
    if not 0.0 <= min_success <= 1.0:
        raise CLIError(f"--min-success must be in [0, 1], got {min_success:g}")
    out = check_destination(args.out, args.overwrite)
    show = wants_progress(args.quiet)
    with progress_bar(runs * len(names), f"{sc.name}: runs", unit="runs", enabled=show) as upd:
        res = run_campaign(sc.name, names, runs, args.seed, t_final=tf,
                           backend="local" if scheduler is None else "dask",
                           scheduler=scheduler, chunk_size=chunk,
                           simulator=args.simulator, progress=upd)
    with staged_folder(out) as tmp:
        summary = write_outputs(res, tmp)
    print(_table(summary))
    low = [c for c, d in summary["controllers"].items() if d["success_rate"] < min_success]
    if low:
        print(f"mrpquad: success rate below {min_success:g} for {', '.join(low)}",
              file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad sweep``."""
    if args.runs < 1:
        raise CLIError(f"--runs must be >= 1, got {args.runs}")
    if args.chunk < 1:
        raise CLIError(f"--chunk must be >= 1, got {args.chunk}")
    return run_and_write(args, args.runs, scheduler=args.scheduler, chunk=args.chunk)
