"""The ``mrpquad`` argument parser: every command and option, in one place.

Options are matched by their exact names only (no prefix abbreviations: ``--over`` is not
``--overwrite``); the global options ``-q/--quiet`` and ``--version`` are accepted before or
after the command; a usage error is one line on stderr (exit 2).

Each command's ``func`` default runs ``run(args)`` of its handler module (:mod:`.simulate`,
:mod:`.linearize`, :mod:`.fmu`, :mod:`.cosim`), which is imported only then; building the
parser imports nothing heavier than the co-simulation constants (:mod:`mrpquad_ctrl.cosim.names`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from importlib import import_module
from pathlib import Path

from .. import __version__
from ..cosim.names import COSIM_ORDERS, DEFAULT_SUBSTEPS
from ..tune_grids import GRIDS, grid_size

__all__ = ["MRPQuadArgumentParser", "build_parser"]

#: ``--scenario`` help of every command: the one library (mrpquad_ctrl/scenario_library.toml,
#: not read here: resolving names pulls in the simulators; an unknown name is answered with
#: the library's names).
_SCENARIO_HELP = "scenario of the library (mrpquad simulate --list or mrpquad compare --list)"
#: ``linearize --controller`` choices (:data:`mrpquad_ctrl.analysis.trim.LINEARIZABLE_CONTROLLERS`,
#: not imported here; a test checks the two agree).
LINEARIZE_CONTROLLERS = ("mrp_hybrid", "lee_se3")
#: Default margin floors of ``linearize`` (:mod:`mrpquad_ctrl.analysis.verdict`; a test checks
#: they agree): balanced disk margin (dB, deg), delay margin (samples).
MARGIN_DEFAULTS = {"min_disk_gm_db": 6.0, "min_disk_pm_deg": 35.0, "min_delay_samples": 2.0}


def _handler(module: str, function: str = "run") -> Callable[[argparse.Namespace], int]:
    """A command's ``func``: imports ``mrpquad_ctrl.cli.<module>`` when called."""

    def run(args: argparse.Namespace) -> int:
        return getattr(import_module(f".{module}", __package__), function)(args)

    return run


class MRPQuadArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` without prefix abbreviations whose usage errors are one line.

    Sub-parsers (``add_subparsers().add_parser``) are of this class too, so every command
    refuses abbreviated options and reports a usage error as
    ``mrpquad COMMAND: error: ... (see mrpquad COMMAND --help)`` with exit status 2.

    Parameters
    ----------
    *args, **kwargs
        As :class:`argparse.ArgumentParser` (``allow_abbrev`` defaults to False).
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        """Print a one-line usage error on stderr and exit with status 2.

        Parameters
        ----------
        message : str
            argparse's description of the error.
        """
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_global_options(p: argparse.ArgumentParser, top: bool = False) -> None:
    """``--version`` and ``-q/--quiet``, on the top-level parser and on every command (the
    command's copy does not reset a ``-q`` given before the command)."""
    p.add_argument("--version", action="version", version=f"mrpquad {__version__}")
    p.add_argument("-q", "--quiet", action="store_true",
                   default=False if top else argparse.SUPPRESS,
                   help="no progress bars or notes on standard error (they are shown "
                        "only on a terminal anyway)")


def out_path(text: str) -> Path:
    """``type=`` of an output path option: a :class:`~pathlib.Path`, never empty.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path
        ``Path(text)``.

    Raises
    ------
    argparse.ArgumentTypeError
        ``text`` is empty (``Path('')`` would be the current folder).
    """
    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"got {text!r}, an empty path (that would write into the current folder); name "
            f"a folder or file")
    return Path(text)


def in_path(text: str) -> Path:
    """``type=`` of an input file option: a :class:`~pathlib.Path`, never empty.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path
        ``Path(text)``.

    Raises
    ------
    argparse.ArgumentTypeError
        ``text`` is empty.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError(f"got {text!r}, an empty path; name a file")
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    """The ``mrpquad`` argument parser (one sub-parser per command).

    Returns
    -------
    argparse.ArgumentParser
        A :class:`MRPQuadArgumentParser`: exact option names only, one-line usage errors.
    """
    parser = MRPQuadArgumentParser(
        prog="mrpquad",
        description="MRP-based hybrid backstepping quadrotor controller (mrpquad).")
    _add_global_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_simulate(sub)
    _add_linearize(sub)
    _add_tune(sub)
    _add_fmu(sub)
    _add_cosim(sub)
    _add_libcosim_run(sub)
    _add_compare(sub)
    _add_sweep(sub)
    _add_identify(sub)
    for cmd in sub.choices.values():
        _add_global_options(cmd)
    return parser


def _add_overwrite(p, what: str = "an existing output folder") -> None:
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace {what} (without it the command refuses and writes nothing)")


def _add_simulate(sub) -> None:
    sim = sub.add_parser(
        "simulate", help="simulate a scenario (continuous hybrid + sampled-data)",
        description="Simulate a scenario with the continuous hybrid simulator and the "
                    "sampled-data one; write fig1-3.png, metrics.json and trajectory.csv.")
    sim.add_argument("--scenario", default="paper",
                     help=f"{_SCENARIO_HELP}; default: paper")
    sim.add_argument("--list", action="store_true",
                     help="list the scenario library (the names compare and sweep take) and "
                          "exit")
    sim.add_argument("--out", type=out_path, metavar="DIR",
                     help="output folder (required; created; written as a whole when the "
                          "run ends)")
    _add_overwrite(sim)
    sim.add_argument("--t-final", type=float, default=None, metavar="S",
                     help="horizon in s (default: the scenario's, 60 s for paper)")
    sim.add_argument("--dt", type=float, default=0.01, metavar="S",
                     help="sample period of the sampled-data run in s (default: 0.01)")
    sim.add_argument("--no-continuous", action="store_true",
                     help="skip the continuous hybrid run (sampled-data only)")
    sim.add_argument("--plant", choices=("ideal", "realistic"), default=None,
                     help="plant: the rigid body of eq (6) with ideal actuators, or "
                          "the realistic plant of the vehicle (rotor lag and limits, mixer, "
                          "drag; sampled-data run only); default: the scenario's (ideal "
                          "unless the library gives a realistic plant)")
    sim.add_argument("--vehicle", default=None, metavar="NAME",
                     help="vehicle preset (paper, ardrone2, crazyflie, hummingbird) or .toml "
                          "file: the controller's m, J and the plant (default: the "
                          "scenario's vehicle for a realistic_<vehicle> scenario, else paper "
                          "with --plant ideal and ardrone2 with --plant realistic)")
    sim.add_argument("--gains", choices=("paper", "vehicle"), default=None,
                     help="controller gains with the vehicle's m, J: the paper's, or the "
                          "vehicle preset's recommended ones (default: vehicle)")
    sim.add_argument("--compare-gains", action="store_true",
                     help="run the paper's and the vehicle's gains side by side (sampled-data "
                          "runs; two metrics columns, overlaid figures)")
    sim.add_argument("--noise", action="store_true",
                     help="seeded sensor noise (position, velocity, attitude, gyro; "
                          "--plant realistic only)")
    sim.add_argument("--seed", type=int, default=None, metavar="K",
                     help="seed of the sensor noise (default: 0; needs --noise)")
    sim.set_defaults(func=_handler("simulate"))


def _add_linearize(sub) -> None:
    p = sub.add_parser(
        "linearize", help="trim at hover, linearize, stability margins report",
        description="Trim the closed loop (controller + plant + hover reference) with "
                    "ct.find_operating_point, linearize it, break every loop at the plant "
                    "input and output, judge every loop and the multi-loop disk margins "
                    "against the margin floors (sampled loop: ZOH, rotor lag with --vehicle, "
                    "optional computation delay) and write report.md, report.json and "
                    "figures. Exit 0 done (a warning line per loop below the floors), 1 a "
                    "closed loop is unstable or, with --require-margins, a margin is below "
                    "its floor, 2 bad input.")
    p.add_argument("--out", type=out_path, default=Path("linearize_out"), metavar="DIR",
                   help="output folder (default: linearize_out)")
    p.add_argument("--position", type=float, nargs=3, default=(0.0, 0.0, 1.0),
                   metavar=("X", "Y", "Z"), help="hover point in m (default: 0 0 1)")
    p.add_argument("--yaw", type=float, default=0.0, metavar="RAD",
                   help="reference yaw in rad (default: 0)")
    p.add_argument("--climb-rate", type=float, default=0.0, metavar="M/S",
                   help="constant vertical reference velocity in m/s (default: 0)")
    p.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="controller sampling period of the sampled-data loop (default: 0.01)")
    p.add_argument("--continuous-only", "--no-sampled", dest="no_sampled",
                   action="store_true", help="skip the sampled-data (ZOH) analysis")
    p.add_argument("--computation-delay", "--compute-delay", dest="computation_delay",
                   action="store_true",
                   help="add a one-sample computation delay (z^-1 at every plant input) to the "
                        "sampled loop")
    p.add_argument("--plant-mass-ratio", type=float, default=1.0, metavar="R",
                   help="plant mass / controller mass (default: 1)")
    p.add_argument("--plant-inertia-ratio", type=float, default=1.0, metavar="R",
                   help="plant inertia / controller inertia, all axes (default: 1)")
    p.add_argument("--sweeps", action="store_true",
                   help="run the sensitivity studies (mass +-30 %%, inertia +-50 %%, k_theta, "
                        "k_omega)")
    p.add_argument("--sweep-points", type=int, default=None, metavar="N",
                   help="points per sweep, spread over each range (default: the built-in "
                        "grids, 10-15 points each)")
    p.add_argument("--no-figures", action="store_true", help="write report.md/json only")
    p.add_argument("--vehicle", default=None, metavar="NAME|FILE.toml",
                   help="actuator-aware analysis: the vehicle's realistic plant (rotor lag, "
                        "mixer) in the loop, the controller with its m and J (a preset name "
                        "or a vehicle TOML file; default: the paper's rigid body)")
    p.add_argument("--gains", choices=("vehicle", "paper"), default=None,
                   help="with --vehicle: the preset's recommended gains (default) or the "
                        "paper's (mrp_hybrid only; refused without --vehicle; lee_se3 "
                        "always uses its default gains "
                        "scaled to the vehicle's m and J)")
    p.add_argument("--controller", choices=LINEARIZE_CONTROLLERS, default="mrp_hybrid",
                   help="controller in the loop: the MRP hybrid law (default) or the "
                        "geometric SE(3) baseline lee_se3, to compare margins on the same "
                        "plant")
    d = MARGIN_DEFAULTS
    p.add_argument("--min-disk-gm-db", type=float, default=d["min_disk_gm_db"], metavar="DB",
                   help="floor of the balanced disk gain margin of every loop and of the "
                        f"multi-loop margins, in dB (default: {d['min_disk_gm_db']:g})")
    p.add_argument("--min-disk-pm-deg", type=float, default=d["min_disk_pm_deg"],
                   metavar="DEG",
                   help="floor of the balanced disk phase margin, in deg (default: "
                        f"{d['min_disk_pm_deg']:g}; 6 dB is the same disk as 36.9 deg)")
    p.add_argument("--min-delay-samples", type=float, default=d["min_delay_samples"],
                   metavar="N",
                   help="floor of every loop's delay margin, in samples of --dt (default: "
                        f"{d['min_delay_samples']:g})")
    p.add_argument("--min-output-disk-gm-db", type=float, default=None, metavar="DB",
                   help="disk gain margin floor at the plant output only (default: "
                        "--min-disk-gm-db)")
    p.add_argument("--min-output-disk-pm-deg", type=float, default=None, metavar="DEG",
                   help="disk phase margin floor at the plant output only (default: "
                        "--min-disk-pm-deg)")
    p.add_argument("--require-margins", action="store_true",
                   help="exit 1 when any margin is below its floor (default: warn only)")
    p.add_argument("--along", default=None, metavar="NAME",
                   help="linearize the sampled loop along a reference instead of at hover: a "
                        "trajectory (paper, figure8, hover) or a scenario of the library; a "
                        "periodic one gives the Floquet multipliers of its orbit "
                        "(multipliers.png), every one the frozen-time margins against time "
                        "(margins_along.png). Exit 1 when the orbit is unstable")
    p.add_argument("--along-arg", action="append", default=None, metavar="NAME=VALUE",
                   help="with --along and a trajectory name: a constructor argument of it "
                        "(repeatable), e.g. a 1 m circle at 0.25 Hz: --along paper "
                        "--along-arg radius=1 --along-arg f=0.25 --along-arg z_amp=0 "
                        "--along-arg yaw_rate=0")
    p.add_argument("--horizon", type=float, default=None, metavar="S",
                   help="with --along: linearize over [0, S] from the tracking state instead "
                        "of over one period of the orbit (needed for a non-periodic "
                        "reference)")
    p.add_argument("--substeps", type=int, default=10, metavar="N",
                   help="with --along: plant RK4 steps per sample (default: 10)")
    p.add_argument("--margin-points", type=int, default=None, metavar="N",
                   help="with --along: samples at which the frozen-time margins are "
                        "evaluated, spread over the run, at most the run's samples "
                        "(default: 50, or every sample of a shorter run)")
    p.add_argument("--save-transitions", action="store_true",
                   help="with --along: also write transitions.npz, the closed-loop "
                        "state-transition matrix of every sample and the plant / controller "
                        "Jacobians")
    p.add_argument("--robust", action="store_true",
                   help="stability and plant-input margins over a grid of plant uncertainty "
                        "(at hover; with --along: the Floquet radius along the reference); "
                        "writes robust.json, robust.md, robust_map.png; exit 1 if the loop is "
                        "unstable anywhere on the grid")
    p.add_argument("--mass-range", type=float, nargs=3, default=None,
                   metavar=("LO", "HI", "N"),
                   help="with --robust: plant / controller mass ratios, N points")
    p.add_argument("--inertia-range", type=float, nargs=3, default=None,
                   metavar=("LO", "HI", "N"),
                   help="with --robust: plant / controller inertia ratios, N points")
    p.add_argument("--tau-m-range", type=float, nargs=3, default=None,
                   metavar=("LO", "HI", "N"),
                   help="with --robust and --vehicle: rotor time constants in s, N points")
    p.add_argument("--delays", type=int, nargs="+", default=None, choices=(0, 1),
                   help="with --robust: computation delays in samples (default: 0)")
    p.add_argument("--robust-spec", type=in_path, default=None, metavar="FILE.toml",
                   help="with --robust: the grid as a TOML file (keys mass_ratio, "
                        "inertia_ratio, tau_m: [lo, hi, n] or a number; delay: a list of 0 "
                        "and/or 1), instead of the range options")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with --robust: processes (default: one per core)")
    _add_overwrite(p)
    p.set_defaults(func=_handler("linearize"))


def _add_tune(sub) -> None:
    p = sub.add_parser(
        "tune", help="margin-constrained gains for a vehicle (Pareto front of error vs margin)",
        description="Start from the tuning rule's gains for the vehicle and evaluate every "
                    "candidate of a grid (multipliers on k_p, k_v, the attitude stiffness k_q "
                    "with k_b, k_omega; k_theta values; the integral share k_i / (k_p (k_p + "
                    "k_v)); the position-loop time scale c_v): sampled multi-loop disk "
                    "margins at the plant input (>= 6 dB, 35 deg required) and output (>= 3.5 dB, 22 deg) of the actuator-aware "
                    "linearization, every single-loop delay margin >= 2 samples, rotor "
                    "commands clipped on <= 10 % of a 3 s large-transient hover, every start "
                    "of a short global campaign recovered (--global-runs), and the "
                    "tracking error relative to lee_se3 on circles at "
                    "0.2 and 0.35 Hz, a hover step and a 3 m/s wind on the vehicle's "
                    "realistic plant. Writes the Pareto front (front.csv, front.json, "
                    "pareto.png), report.md and report.json. Exit 0 if a candidate meets "
                    "every constraint, 1 if none does (the best-effort point is reported).")
    p.add_argument("--vehicle", required=True, metavar="NAME|FILE.toml",
                   help="vehicle preset name or TOML file")
    p.add_argument("--out", required=True, type=out_path, metavar="DIR", help="output folder")
    p.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="controller sample period in s (default: 0.01)")
    p.add_argument("--grid", choices=tuple(GRIDS), default="full",
                   help="search grid (" + ", ".join(
                       f"{g}: {grid_size(g)} candidates" for g in GRIDS)
                   + ", the rule's own gains included; default: full)")
    p.add_argument("--global-runs", type=int, default=200, metavar="N",
                   help="runs of the global campaign (library scenario global_<vehicle>: any "
                        "attitude, |v| <= 5 m/s, |omega| <= 10 rad/s, realistic plant, seed 0) "
                        "each candidate meeting every margin bar must recover 100 %% of; the "
                        "rule's gains and lee_se3 fly the same starts for the report (about "
                        "10 s per 200 runs; default: 200; 0: no global campaign)")
    p.add_argument("--write-vehicle", type=out_path, default=None, metavar="FILE.toml",
                   help="write the vehicle file with the chosen gains as its [controller] "
                        "table and a [tuning] record (this command, the fingerprint of the "
                        "vehicle data); FILE may be the vehicle's own file (every other line "
                        "kept, the old gains as comments); another existing file needs "
                        "--overwrite")
    p.add_argument("--no-figures", action="store_true", help="no pareto.png")
    _add_overwrite(p, "an existing output folder (and an existing --write-vehicle file other "
                      "than the vehicle's own)")
    p.set_defaults(func=_handler("tune"))


def _add_fmu(sub) -> None:
    fmu = sub.add_parser(
        "fmu", help="build the controller FMU (FMI 2.0 co-simulation)",
        description="Build MRPQuadController.fmu (FMI 2.0 Co-Simulation: pythonfmu, or "
                    "native C with --native) and validate it with fmpy.")
    fmu_sub = fmu.add_subparsers(dest="fmu_command", metavar="SUBCOMMAND")
    b = fmu_sub.add_parser("build", help="build MRPQuadController.fmu",
                       description="Build MRPQuadController.fmu and validate it with "
                                   "fmpy.validation.validate_fmu. The FMU runs the law of "
                                   "the installed mrpquad package (the host's Python must "
                                   "import mrpquad_ctrl and numpy).")
    b.add_argument("--out", type=out_path, default=Path("."), metavar="PATH",
                   help="output folder, or a file name ending in .fmu (default: .)")
    b.add_argument("--native", action="store_true",
                   help="build the native C controller FMU (C generated from the law; the "
                        "host needs no Python; needs a C compiler) instead of the pythonfmu "
                        "one")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                   help="FMI version of the native FMU (default: 2; 3 only with --native)")
    b.add_argument("--plant", action="store_true",
                   help="also build the C plant FMU QuadrotorPlant.fmu next to it "
                        "(needs a C compiler)")
    _add_overwrite(b, "an existing FMU file that mrpquad built")
    _add_global_options(b)
    fmu.set_defaults(func=_handler("fmu"))


def _add_cosim(sub) -> None:
    p = sub.add_parser(
        "cosim", help="co-simulate the controller FMU with a plant FMU (fmpy or libcosim)",
        description="Co-simulate MRPQuadController.fmu with a plant FMU at a fixed "
                    "communication step; write trajectory.csv, fig1-3.png, metrics.json "
                    "(the files of 'mrpquad simulate').")
    p.add_argument("--controller", required=True, type=in_path, metavar="C.fmu",
                   help="controller FMU (mrpquad fmu build)")
    p.add_argument("--plant", required=True, type=in_path, metavar="P.fmu",
                   help="plant FMU (variables p, v, q, w, T, tau, p0, v0, q0, w0)")
    p.add_argument("--scenario", default="paper", help=f"{_SCENARIO_HELP}; default: paper")
    p.add_argument("--out", type=out_path, default=Path("cosim_out"), metavar="DIR",
                   help="output folder (default: cosim_out)")
    p.add_argument("--t-final", type=float, default=None, metavar="S",
                   help="horizon in s (default: the scenario's)")
    p.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="communication step in s (default: 0.01)")
    p.add_argument("--substeps", type=int, default=DEFAULT_SUBSTEPS, metavar="N",
                   help=f"plant RK4 substeps per step (default: {DEFAULT_SUBSTEPS}, as "
                        f"'mrpquad simulate')")
    p.add_argument("--reference", choices=("external", "internal"), default=None,
                   help="reference fed by the master (external, default with fmpy) or "
                        "sampled inside the FMU (internal; the only choice with libcosim)")
    p.add_argument("--order", choices=COSIM_ORDERS, default=None,
                   help="exchange order (fmpy default gauss-seidel = sampled-data "
                        "semantics; libcosim is always jacobi)")
    p.add_argument("--host", choices=("fmpy", "libcosim"), default="fmpy",
                   help="FMI host: this package's fmpy master (default) or OSP libcosim "
                        "running the SSP package (in a child process)")
    p.add_argument("--ssp", type=out_path, default=None, metavar="FILE.ssp",
                   help="also write the SSP 1.0 package of the loop here (with --host "
                        "libcosim: the package that is run)")
    _add_overwrite(p, "an existing output folder or SSP file")
    p.set_defaults(func=_handler("cosim"))


def _add_libcosim_run(sub) -> None:
    # Internal (not listed in --help): the child process of libcosim_cosimulate runs an SSP
    # package with OSP libcosim and saves libcosim_run's arrays (mrpquad_ctrl.cosim.libcosim).
    p = sub.add_parser("libcosim-run", description="Run an SSP package with OSP libcosim.")
    p.add_argument("ssp", type=Path)
    p.add_argument("--steps", type=int, required=True)
    p.add_argument("--dt", type=float, default=0.01)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--log-level", default="warning")
    p.set_defaults(func=_handler("cosim", "run_libcosim"))


#: Controllers ``--controllers`` accepts by default (the table is
#: :data:`mrpquad_ctrl.campaigns.batch.CONTROLLERS`; the handler checks the names).
_DEFAULT_CONTROLLERS = "mrp_hybrid,mrp_memoryless,mrp_noswitch"


def _add_campaign_options(p, runs: bool) -> None:
    p.add_argument("--scenario", default=None,
                   help=f"{_SCENARIO_HELP}, or a table of --scenario-file; default: global "
                        f"(with --scenario-file: its only table)")
    p.add_argument("--scenario-file", type=in_path, default=None, metavar="FILE.toml",
                   help="a scenario library of one's own (the library's schema, one or more "
                        "named tables: docs/guide/scenarios.md), read instead of the "
                        "packaged one")
    p.add_argument("--thrust-clamp", choices=("scenario", "on", "off"), default="scenario",
                   help="clamp the rigid body's thrust to [0, T_max] for every controller: "
                        "as the scenario says (default; thrust_max), on (T_max of the "
                        "scenario, else of the AR.Drone 2 rotors, 7.6 N) or off")
    p.add_argument("--controllers", default=_DEFAULT_CONTROLLERS, metavar="A,B,...",
                   help=f"comma-separated controller names (default: {_DEFAULT_CONTROLLERS})")
    p.add_argument("--out", type=out_path, metavar="DIR",
                   help="output folder: runs.csv, runs.parquet, summary.json, figures")
    _add_overwrite(p)
    if runs:
        p.add_argument("--runs", type=int, default=100, metavar="N",
                       help="runs per controller (default: 100)")
    p.add_argument("--seed", type=int, default=0, metavar="K",
                   help="campaign seed: SeedSequence(K).spawn(runs), one child per run "
                        "(default: 0)")
    p.add_argument("--t-final", type=float, default=None, metavar="S",
                   help="horizon in s (default: the scenario's)")
    p.add_argument("--simulator", choices=("sampled", "continuous"), default="sampled",
                   help="sampled: the batch simulator of the 100 Hz sampled loop (every "
                        "controller); continuous: the continuous hybrid closed loop, jumps "
                        "located as events (mrp_hybrid on the rigid-body plant)")
    p.add_argument("--min-success", type=float, default=0.0, metavar="RATE",
                   help="exit 1 if a controller's success rate is below RATE in [0, 1] "
                        "(default 0: never)")


def _add_compare(sub) -> None:
    p = sub.add_parser(
        "compare", help="one run of a library scenario per controller, side by side",
        description="Run a scenario of the library once per controller (run 0 of seed K) "
                    "and write the metrics table, runs.csv/parquet, summary.json and "
                    "figures. --list prints the library.")
    p.add_argument("--list", action="store_true",
                   help="list the scenario library (or --scenario-file's tables) and exit")
    _add_campaign_options(p, runs=False)
    p.set_defaults(func=_handler("compare"))


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep", help="Monte-Carlo campaign of a library scenario (local cores or Dask)",
        description="Run N seeded runs of a library scenario per controller, in parallel on "
                    "all cores or on a Dask cluster (--scheduler), and write runs.csv, "
                    "runs.parquet, summary.json and figures.")
    _add_campaign_options(p, runs=True)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask.distributed scheduler address (e.g. tcp://host:8786); default: "
                        "this machine's cores")
    p.add_argument("--chunk", type=int, default=None, metavar="N",
                   help="runs per task (default 250; continuous: about four tasks per worker, "
                        "at most 25 runs each; results do not depend on it)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of a local --simulator continuous sweep (default: "
                        "one per core; results do not depend on it)")
    p.set_defaults(func=_handler("sweep"))


def _add_identify(sub) -> None:
    p = sub.add_parser(
        "identify", help="identify rotor drag and thrust coefficients from a flight log",
        description="Estimate k_eta, k_d, k_z (and c_D, k_h when the flight excites them) "
                    "from a flight log by least squares (mrpquad_ctrl.identify); write "
                    "vehicle.toml (the base preset with the identified values), report.md, "
                    "report.json and confidence.png.")
    p.add_argument("log", type=in_path, metavar="LOG",
                   help="flight log, .csv or .parquet (columns: docs/guide/identify.md)")
    p.add_argument("--base", required=True, metavar="NAME|FILE.toml",
                   help="base vehicle preset: mass, rotor geometry, tau_m, and every other "
                        "value of the written vehicle file")
    p.add_argument("--out", required=True, type=out_path, metavar="DIR", help="output folder")
    _add_overwrite(p)
    p.add_argument("--window", type=float, default=0.15, metavar="S",
                   help="Savitzky-Golay differentiation window in s (default: 0.15; "
                        "longer for noisy logs)")
    p.add_argument("--hold", default=None, metavar="A,B,...",
                   help="coefficients kept at the base value (k_eta, k_d, k_z, c_Dx, c_Dy, "
                        "c_Dz, k_h; c_D for all three)")
    p.add_argument("--fit", default=None, metavar="A,B,...",
                   help="optional coefficients (c_D..., k_h) fitted even below their "
                        "excitation threshold")
    p.add_argument("--t-start", type=float, default=None, metavar="S",
                   help="use the log from this time on (s; e.g. after take-off)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="use the log up to this time (s; e.g. before landing)")
    p.add_argument("--no-figures", action="store_true", help="skip confidence.png")
    p.set_defaults(func=_handler("identify"))
