"""``mrpquad cosim``: co-simulate the controller FMU with a plant FMU (fmpy or libcosim).

Also the handler of the internal ``mrpquad libcosim-run`` (the child process of
:func:`mrpquad_ctrl.cosim.libcosim_cosimulate`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys

import numpy as np

from ..cosim.fmu import check_fmu
from ..cosim.inputs import internal_reference
from ..cosim.libcosim import libcosim_cosimulate, libcosim_run
from ..cosim.master import cosimulate
from ..cosim.result import OUTPUT_FILES, write_cosim_outputs
from ..cosim.ssp import write_ssp
from ..errors import CLIError, CosimError, FMUFileError
from ..scenarios import get_scenario
from .checks import check_step, finite_number
from .interrupt import raise_if_interrupted
from .output import check_destination, distinct_paths, staged_file, staged_folder

#: Largest --substeps (the plant FMU's Integer parameter; each doStep runs that many RK4
#: steps in one uninterruptible call).
MAX_SUBSTEPS = 100_000

__all__ = ["run", "run_libcosim"]


def run(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad cosim``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        0 success; 1 an FMU failed during set-up or refused a step (the outputs of the
        complete part are still written), or an output could not be written. Warnings the
        FMUs logged (e.g. a law that differs from the one the FMU was built with) are
        printed on stderr.

    Raises
    ------
    mrpquad_ctrl.errors.MRPQuadError
        Bad input (unknown scenario, missing or non-FMU file, non-positive number, an
        option combination the host cannot run); ``mrpquad`` prints the one-line message
        and exits with 2.
    """
    sc = get_scenario(args.scenario)
    if args.t_final is not None:
        finite_number("--t-final", args.t_final, positive=True)
    finite_number("--dt", args.dt, positive=True)
    t_final = sc.t_final if args.t_final is None else args.t_final
    check_step(args.dt, t_final)
    if not 1 <= args.substeps <= MAX_SUBSTEPS:
        raise CLIError(f"--substeps must be in 1 .. {MAX_SUBSTEPS}, got {args.substeps}")
    distinct_paths(**{"--controller": args.controller, "--plant": args.plant,
                      "--ssp": args.ssp, "--out": args.out})
    for role, path in (("controller", args.controller), ("plant", args.plant)):
        try:
            check_fmu(path, role)
        except FileNotFoundError as exc:
            raise FMUFileError(str(exc)) from None
    out = check_destination(args.out, args.overwrite)
    ssp = None if args.ssp is None else check_destination(args.ssp, args.overwrite, "--ssp")
    host = args.host
    order = args.order or ("gauss-seidel" if host == "fmpy" else "jacobi")
    reference = args.reference or ("external" if host == "fmpy" else "internal")
    if host == "libcosim" and (order != "jacobi" or reference != "internal"):
        raise CLIError("--host libcosim runs the Jacobi order with the FMU's internal reference "
                       "(use --order jacobi --reference internal, or leave them out)")
    if (host == "libcosim" or args.ssp is not None or reference == "internal"):
        internal_reference(sc.trajectory)  # CosimInputError if the FMU has no copy
    info = {"host": host, "controller": str(args.controller), "plant": str(args.plant),
            "scenario": sc.name, "substeps": args.substeps}
    try:
        with contextlib.ExitStack() as stack:
            tmp_out = stack.enter_context(staged_folder(out, "cosim"))
            ssp_tmp = None
            if ssp is not None:  # inside --out: written with the set; elsewhere: on its own
                ssp_tmp = (tmp_out / ssp.relative_to(out) if ssp.is_relative_to(out)
                           else stack.enter_context(staged_file(ssp)) / ssp.name)
                ssp_tmp.parent.mkdir(parents=True, exist_ok=True)
            if host == "fmpy":
                if ssp_tmp is not None:
                    write_ssp(ssp_tmp, args.controller, args.plant, sc, t_final=t_final,
                              dt=args.dt, substeps=args.substeps)
                res = cosimulate(args.controller, args.plant, sc, t_final=t_final,
                                 dt=args.dt, substeps=args.substeps, reference=reference,
                                 order=order)
            else:
                res = libcosim_cosimulate(args.controller, args.plant, sc, t_final=t_final,
                                          dt=args.dt, substeps=args.substeps,
                                          ssp_path=ssp_tmp)
            raise_if_interrupted()  # a step refused because Ctrl-C hit the FMU's Python
            if args.ssp is not None:
                info["ssp"] = str(args.ssp)
            for inst, status, category, msg in res.log:
                if status == "warning":  # e.g. the FMU's law differs from the installed one
                    print(f"mrpquad cosim: {inst} warning [{category}]: {msg}",
                          file=sys.stderr)
            write_cosim_outputs(res, tmp_out, sc.params, info)
    except CosimError as exc:
        raise_if_interrupted()  # a Ctrl-C inside a Python FMU becomes an FMU error
        print(f"mrpquad cosim: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # the outputs, the SSP file or a temporary folder
        print(f"mrpquad cosim: cannot write the outputs: {exc}", file=sys.stderr)
        return 1
    steps = max(res.t.size - 1, 0)
    sim_t = steps * res.dt
    rtf = sim_t / res.wall_time if res.wall_time > 0 else float("inf")
    print(f"co-simulated {sc.name} with {host} for {sim_t:g} s in {steps} steps ({res.order}, "
          f"reference {res.reference_mode}): {1e6 * res.wall_time / max(steps, 1):.1f} "
          f"us/step, {rtf:.0f}x real time; {len(res.jumps)} jumps; termination "
          f"{res.termination}")
    print(f"wrote {' '.join(OUTPUT_FILES)} to {args.out}"
          + (f"; SSP package {args.ssp}" if args.ssp is not None else ""))
    return 0 if res.termination == "t_final" else 1


def run_libcosim(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad libcosim-run SSP --steps N --dt S --out FILE.npz``: run an SSP with
    libcosim in this process and save :func:`~mrpquad_ctrl.cosim.libcosim_run`'s arrays.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status.
    """
    res = libcosim_run(args.ssp, args.steps, args.dt, args.log_level)
    np.savez(args.out, **res)
    return 0
