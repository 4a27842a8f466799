"""``mrpquad sweep`` (and the shared part of ``mrpquad compare``): a seeded campaign of a
library scenario, written as runs.csv, runs.parquet, summary.json and figures.

Exit status: 0 done; 1 a controller's success rate is below ``--min-success`` (default 0,
so a sweep reports its success rates without failing); 2 bad input (unknown scenario or
controller, a bad number, an output that exists without ``--overwrite``).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys

from ..errors import CLIError
from ..progress import progress_bar, wants_progress
from .checks import check_step, finite_number
from .output import check_destination, staged_folder

__all__ = ["MAX_HOURS", "MEMORY_SHARE", "campaign_estimate", "connect_scheduler",
           "controller_names", "resolve_scenario", "run", "run_and_write"]

#: Longest campaign accepted, by the up-front estimate (hours of wall time).
MAX_HOURS = 24.0
#: Largest share of the currently available memory a campaign may need, by the estimate.
MEMORY_SHARE = 0.5
#: Seconds to wait for a ``--scheduler`` to answer before refusing it.
SCHEDULER_TIMEOUT_S = 10.0

#: Measured cost of one run for one 10 ms step (seconds on one core, bytes logged), by
#: simulation path: the batch simulator of the rigid-body plant, the same batch with a
#: realistic plant (2.3-2.7x the rigid batch, ``benchmarks/bench_campaign.py``), the
#: continuous hybrid simulator (:mod:`mrpquad_ctrl.campaigns`).
_STEP_COST = {"batch": (6.5e-5, 130.0), "realistic": (1.8e-4, 140.0),
              "continuous": (1.8e-4, 2100.0)}
#: Time (s) and memory (bytes) per run outside the simulation: its seed, initial state and
#: metrics (drawing 1e5 initial states takes about 18 s).
_RUN_COST = (2.0e-4, 1500.0)
_SAMPLE_DT = 0.01


def controller_names(text: str) -> list[str]:
    """``--controllers A,B`` as a list, checked against the batch controller table.

    Parameters
    ----------
    text : str
        The option's value, comma-separated.

    Returns
    -------
    list of str
    """
    from ..campaigns.batch import CONTROLLERS

    names = [c.strip() for c in text.split(",")]
    if "" in names and any(names):
        raise CLIError(f"--controllers: an empty name in {text!r} (a stray comma?); valid: "
                       f"{', '.join(CONTROLLERS)}")
    names = [c for c in names if c]
    bad = [c for c in names if c not in CONTROLLERS]
    if not names or bad:
        raise CLIError(f"--controllers: unknown {', '.join(bad) or '(none given)'}; valid: "
                       f"{', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise CLIError("--controllers: a name is given twice")
    return names


#: Columns of the CLI table: header, metric, summary statistic (q50 median, q95, q99, max
#: the worst run). Excursion is ``max_pos_err``, the largest distance from the reference.
TABLE_COLUMNS = (
    ("settle q50/q95 (s)", "settle_time", ("q50", "q95")),
    ("excursion q50/q99/max (m)", "max_pos_err", ("q50", "q99", "max")),
    ("alt. loss q99 (m)", "altitude_loss", ("q99",)),
    ("upright q50/q95 (s)", "time_upright", ("q50", "q95")),
    ("excess rot. q50 (rad)", "excess_rotation", ("q50",)),
    ("jumps/switches q50", None, ()),
    ("T<0 share q99", "negative_thrust_share", ("q99",)),
    ("rotor-limit share q99", "rotor_limit_share", ("q99",)),
)


def _table(summary: dict) -> str:
    def f(v):
        return "-" if v is None else f"{v:.3g}"

    rows = [("controller", "success", *(h for h, _, _ in TABLE_COLUMNS))]
    for c, d in summary["controllers"].items():
        m = d["metrics"]
        cells = []
        for _, key, stats in TABLE_COLUMNS:
            if key is None:
                cells.append(f"{f(m['n_jumps']['q50'])}/{f(m['set_switches']['q50'])}")
            else:
                cells.append("/".join(f(m[key][s]) for s in stats))
        rows.append((c, f"{100 * d['success_rate']:.1f} %", *cells))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    lim, plant = summary.get("thrust_limits"), summary.get("plant", "rigid")
    if plant != "rigid":
        how = f"limited by the rotors of the {plant} plant (mixer)"
    elif lim is None:
        how = "applied as commanded (no clamp)"
    else:
        how = f"clamped to [{lim[0]:g}, {lim[1]:.3g}] N for every controller"
    lines.append(f"thrust {how}; '-': no run has a value (rotor limits: realistic plant "
                 f"only)")
    return "\n".join(lines)


def _available_memory() -> float:
    """Bytes of memory available now (``inf`` if unknown)."""
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except ImportError:  # pragma: no cover - psutil comes with dask
        try:
            return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            return math.inf


def _human_bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if b < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} PiB"  # pragma: no cover


def _human_time(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 86400 * 3:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


def campaign_estimate(path: str, runs: int, controllers: int, t_final: float,
                      chunk: int, workers: int) -> tuple[float, float]:
    """Up-front estimate of a campaign's wall time and peak memory.

    Parameters
    ----------
    path : {"batch", "realistic", "continuous"}
        The simulation path (rigid-body batch, realistic-plant batch, continuous hybrid).
    runs, controllers : int
        Runs per controller and the number of controllers.
    t_final : float
        Horizon (s), logged every 10 ms.
    chunk : int
        Runs per task.
    workers : int
        Cores (or Dask worker threads) that run tasks at the same time.

    Returns
    -------
    seconds, bytes : float
        The estimated wall time and peak memory of this process (measured costs per run
        and step; right within a factor of about 2-3 on a loaded machine).
    """
    step_s, step_b = _STEP_COST[path]
    steps = math.ceil(t_final / _SAMPLE_DT) + 1
    in_flight = min(chunk, runs) * (workers if path == "continuous" else 1)
    seconds = (runs * controllers * steps * step_s) / max(workers, 1) + runs * _RUN_COST[0]
    memory = in_flight * steps * step_b + runs * (_RUN_COST[1] + controllers * 200.0)
    return seconds, memory


_SCHEME = re.compile(r"^(?:(tcp|tls|inproc|ucx|ws|wss)://)?(\[[^\]]+\]|[^:/\s]+):(\d+)/?$")


def connect_scheduler(address: str):
    """A ``dask.distributed.Client`` of ``--scheduler ADDRESS``, checked before any run.

    Parameters
    ----------
    address : str
        ``[tcp://]host:port``.

    Returns
    -------
    dask.distributed.Client
        A connected client (the caller closes it).

    Raises
    ------
    CLIError
        The address is malformed, or no scheduler answers there within
        :data:`SCHEDULER_TIMEOUT_S`.
    """
    m = _SCHEME.match(address.strip())
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise CLIError(f"--scheduler {address!r} is not a scheduler address; expected "
                       f"[tcp://]HOST:PORT, e.g. tcp://127.0.0.1:8786")
    from ..errors import require_optional

    require_optional("distributed", "campaigns", "--scheduler")
    from dask.distributed import Client

    try:
        return Client(address.strip(), timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CLIError(f"--scheduler {address}: no Dask scheduler answered within "
                       f"{SCHEDULER_TIMEOUT_S:g} s ({reason[:160]})") from None


def _check_limits(sc, simulator: str, runs: int, controllers: int, t_final: float,
                  chunk: int | None, workers: int) -> None:
    from ..campaigns.campaign import DEFAULT_CHUNK, DEFAULT_CHUNK_CONTINUOUS

    path = ("continuous" if simulator == "continuous"
            else "realistic" if sc.vehicle is not None else "batch")
    chunk = chunk or (DEFAULT_CHUNK_CONTINUOUS if path == "continuous" else DEFAULT_CHUNK)
    seconds, memory = campaign_estimate(path, runs, controllers, t_final, chunk, workers)
    available = _available_memory()
    what = (f"{runs} run(s) x {controllers} controller(s) x {t_final:g} s on {workers} "
            f"core(s)")
    if memory > MEMORY_SHARE * available:
        raise CLIError(f"{what} needs about {_human_bytes(memory)} of memory, more than "
                       f"{MEMORY_SHARE:.0%} of the {_human_bytes(available)} available; "
                       f"use fewer --runs, a smaller --chunk or a shorter --t-final")
    if seconds > MAX_HOURS * 3600:
        raise CLIError(f"{what} would take about {_human_time(seconds)}, more than the "
                       f"{MAX_HOURS:g} h limit; use fewer --runs, a shorter --t-final or a "
                       f"larger --scheduler cluster")


#: T_max of ``--thrust-clamp on`` for a rigid scenario without ``thrust_max``: the rotors of
#: the AR.Drone 2 preset, whose mass (0.46 kg) the paper's vehicle has.
DEFAULT_CLAMP_VEHICLE = "ardrone2"


def resolve_scenario(args: argparse.Namespace):
    """The scenario of ``--scenario`` / ``--scenario-file`` with ``--thrust-clamp`` applied.

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario`` (None: ``global``, or the file's only table), ``scenario_file`` (None:
        the packaged library) and ``thrust_clamp`` (``scenario``, ``on`` or ``off``).

    Returns
    -------
    mrpquad_ctrl.scenarios.Scenario

    Raises
    ------
    CLIError
        A file of several tables without ``--scenario``, or a clamp asked of a realistic
        plant; a :class:`~mrpquad_ctrl.errors.ScenarioError` names the field of a bad file.
    """
    import dataclasses

    from ..scenarios import get_scenario, scenario_names, thrust_limits

    lib, name = args.scenario_file, args.scenario
    if name is None and lib is None:
        name = "global"
    elif name is None:
        names = scenario_names(lib)
        if len(names) != 1:
            raise CLIError(f"--scenario-file {lib} holds {len(names)} scenarios "
                           f"({', '.join(names)}): pick one with --scenario NAME")
        name = names[0]
    sc = get_scenario(name, library=lib)
    clamp = getattr(args, "thrust_clamp", "scenario")
    if clamp == "scenario":
        return sc
    if sc.vehicle is not None:
        raise CLIError(f"--thrust-clamp {clamp}: scenario {sc.name!r} flies the realistic "
                       f"plant {sc.plant}, whose rotors limit the thrust themselves; "
                       f"use --thrust-clamp scenario")
    limits = None if clamp == "off" else (sc.thrust_limits
                                          or thrust_limits(DEFAULT_CLAMP_VEHICLE))
    return dataclasses.replace(sc, thrust_limits=limits)


def run_and_write(args: argparse.Namespace, runs: int, scheduler: str | None = None,
                  chunk: int | None = None, workers: int | None = None) -> int:
    """Validate, run the campaign, write the outputs, print the table; the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``sweep`` or ``compare``.
    runs : int
        Runs per controller.
    scheduler : str, optional
        ``--scheduler``: connected (and refused if unreachable) before any run.
    chunk : int, optional
        ``--chunk``.
    workers : int, optional
        Worker processes of a local continuous campaign.

    Returns
    -------
    int
        0 done; 1 a success rate below ``--min-success``.
    """
    from ..campaigns.campaign import run_campaign, write_outputs

    if args.out is None:
        raise CLIError("--out DIR is required")
    names = controller_names(args.controllers)
    sc = resolve_scenario(args)
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    tf = (None if args.t_final is None
          else finite_number("--t-final", args.t_final, positive=True))
    min_success = finite_number("--min-success", args.min_success)
    if not 0.0 <= min_success <= 1.0:
        raise CLIError(f"--min-success must be in [0, 1], got {min_success:g}")
    out = check_destination(args.out, args.overwrite)
    horizon = sc.t_final if tf is None else tf
    check_step(_SAMPLE_DT, horizon, "the sample period")
    if scheduler is None:
        _check_limits(sc, args.simulator, runs, len(names), horizon, chunk,
                      workers or os.cpu_count() or 1)
        client = None
    else:
        _check_limits(sc, args.simulator, runs, len(names), horizon, chunk, 1 << 20)
        client = connect_scheduler(scheduler)  # memory first: it does not need the cluster
    try:
        if client is not None:
            threads = sum(w.get("nthreads", 1) for w in
                          client.scheduler_info().get("workers", {}).values())
            _check_limits(sc, args.simulator, runs, len(names), horizon, chunk,
                          max(threads, 1))
        show = wants_progress(args.quiet)
        with progress_bar(runs * len(names), f"{sc.name}: runs", unit="runs",
                          enabled=show) as upd:
            res = run_campaign(sc, names, runs, args.seed, t_final=tf,
                               backend="local" if client is None else "dask",
                               scheduler=client, chunk_size=chunk,
                               simulator=args.simulator, progress=upd, workers=workers)
    finally:
        if client is not None:
            client.close()
    with staged_folder(out, args.command) as tmp:
        summary = write_outputs(res, tmp)
    for note in summary.get("notes", ()):
        print(f"mrpquad: note: {note}", file=sys.stderr)
    print(_table(summary))
    low = [c for c, d in summary["controllers"].items() if d["success_rate"] < min_success]
    if low:
        print(f"mrpquad: success rate below {min_success:g} for {', '.join(low)}",
              file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad sweep``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status.
    """
    if args.runs < 1:
        raise CLIError(f"--runs must be >= 1, got {args.runs}")
    if args.chunk is not None and args.chunk < 1:
        raise CLIError(f"--chunk must be >= 1, got {args.chunk}")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and (args.simulator != "continuous" or args.scheduler):
        raise CLIError("--workers sets the processes of a local --simulator continuous sweep; "
                       "it has no effect with " + ("--scheduler" if args.scheduler else
                                                   f"--simulator {args.simulator}"))
    return run_and_write(args, args.runs, scheduler=args.scheduler, chunk=args.chunk,
                         workers=args.workers)
