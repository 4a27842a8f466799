"""Co-simulation master: the controller FMU and a plant FMU in a fixed-step loop (fmpy).

:func:`cosimulate` runs ``MRPQuadController.fmu`` (``mrpquad fmu build``) against a plant FMU
whose variables follow the contract's names (outputs ``p[1..3]``, ``v[1..3]``, ``q[1..4]``,
``w[1..3]``; inputs ``T``, ``tau[1..3]``; initial-state parameters ``p0[1..3]``, ``v0[1..3]``,
``q0[1..4]``, ``w0[1..3]``; optionally an Integer parameter ``substeps``), e.g.
``QuadrotorPlant.fmu`` of :func:`mrpquad_models.fmu_build.build_plant_fmu`. Both run as fmpy
``FMU2Slave`` instances; variables are found by name in each model description, so any FMU
pair with these names works. The communication step is ``dt`` (default 0.01 s).

Exchange order (``order="gauss-seidel"``, the default), at every ``t_k = k dt``::

    1. read the plant outputs p, v, q, w          (state at t_k)
    2. set them as controller inputs              (+ the reference r(t_k) if external)
    3. controller doStep(t_k, dt)                 (jump rule, law; outputs for [t_k, t_k+dt))
    4. read the controller outputs T, tau         (+ diagnostics, mrp_set, n_jumps)
    5. set T, tau as plant inputs
    6. plant doStep(t_k, dt)                      (RK4 with T, tau held)

This is the sampled-data loop of :func:`mrpquad_ctrl.simulate.simulate_sampled` (measure, jump
rule, law, ZOH plant step); with the plant's ``substeps`` equal to simulate_sampled's (10, the
default here) the two agree to rounding (``tests/test_cosim.py``). At ``t_N = t_final`` steps
1-4 run once more, so the last row has the state, MRP set and command at ``t_final`` as in
``simulate_sampled``.

``order="jacobi"`` is the order of OSP libcosim's fixed-step algorithm: both FMUs step over
``[t_k, t_k+dt)`` on the inputs of the previous exchange, then the outputs are exchanged. The
plant then holds over ``[t_k, t_k+dt)`` the command computed from the state at ``t_(k-1)``
(one sample of delay; on ``[t_0, t_1)`` the controller's initialization output, computed
from ``x_0``). It exists to compare with libcosim (:mod:`mrpquad_ctrl.ssp`).

The result is a :class:`CosimResult`, a :class:`~mrpquad_ctrl.simulate.SimResult` (so
:mod:`~mrpquad_ctrl.metrics` and :mod:`~mrpquad_ctrl.plots` take it). ``x`` holds the plant
*outputs* (``q`` normalised; ``simulate_sampled`` logs the state, whose ``q`` differs from
unit norm by the integrator's drift, about 1e-12 over 10 s); ``fmu_u`` the commands as the
FMU output them at each row; ``law`` is recomputed in the host from ``x``, the reference and
the FMU's reported MRP set (``law[:, 0:4]`` equals ``fmu_u`` in both orders, see
:attr:`CosimResult.law_mismatch`); jumps are read from the FMU's ``n_jumps``.

The hot loop calls the FMUs' raw ctypes functions on ctypes views of the preallocated log
arrays (about 21 us per step with the Python controller FMU and the C plant FMU here, of
which about 14 us is the controller's doStep); ``wall_time`` times it.

``mrpquad cosim`` (:func:`add_cosim_parser`, :func:`run_cosim`) is the command line.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import math
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .hybrid import check_jump
from .law import N_LAW_OUT, control_law_batch
from .params import JUMP_RULES, YAW_RATE_MODES, ControllerParams
from .signals import N_REF, N_STATE, STATE_SLICE
from .simulate import JumpEvent, SimResult, _check_x0
from .trajectory import Hover, PaperTrajectory, Trajectory

__all__ = [
    "COSIM_ORDERS",
    "DEFAULT_SUBSTEPS",
    "OUTPUT_FILES",
    "CosimError",
    "CosimResult",
    "FMUFileError",
    "add_cosim_parser",
    "check_fmu",
    "controller_parameters",
    "cosimulate",
    "internal_reference",
    "plant_values",
    "run_cosim",
    "write_cosim_outputs",
]

#: Largest number of communication steps of one run (1e7: 100 000 s at 0.01 s, ~2 GB of log).
MAX_STEPS = 10_000_000

#: Exchange orders of :func:`cosimulate`.
COSIM_ORDERS = ("gauss-seidel", "jacobi")

STATE_FMU_NAMES = ([f"p[{i}]" for i in (1, 2, 3)] + [f"v[{i}]" for i in (1, 2, 3)]
                   + [f"q[{i}]" for i in (1, 2, 3, 4)] + [f"w[{i}]" for i in (1, 2, 3)])
X0_FMU_NAMES = ([f"p0[{i}]" for i in (1, 2, 3)] + [f"v0[{i}]" for i in (1, 2, 3)]
                + [f"q0[{i}]" for i in (1, 2, 3, 4)] + [f"w0[{i}]" for i in (1, 2, 3)])
REF_FMU_NAMES = [f"{b}[{i + 1}]" for b, n in (("pd", 3), ("vd", 3), ("ad", 3), ("jd", 3),
                                              ("sd", 3), ("qr", 4), ("wr", 3), ("dwr", 3))
                 for i in range(n)]
U_FMU_NAMES = ["T", "tau[1]", "tau[2]", "tau[3]"]
DIAG_FMU_NAMES = ["p_err_norm", "theta_err_norm", "V2"]
INT_FMU_NAMES = ["mrp_set", "n_jumps"]

#: Plant RK4 substeps :func:`cosimulate` sets by default (simulate_sampled's default).
DEFAULT_SUBSTEPS = 10

#: Codes of the controller FMU's Integer parameter ``reference``.
REFERENCE_CODES = {"external": 1, "paper": 2, "hover": 3}

_FMI_OK, _FMI_WARNING, _FMI_DISCARD, _FMI_ERROR = 0, 1, 2, 3
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class CosimError(RuntimeError):
    """An FMU rejected a call during set-up or initialization (message quotes its log)."""


class FMUFileError(ValueError):
    """A file given as an FMU is not a usable FMI 2.0 Co-Simulation FMU."""


@dataclass
class CosimResult(SimResult):
    """A co-simulated run (a :class:`SimResult` with ``kind="sampled"``) plus FMU data.

    Attributes (beyond :class:`SimResult`)
    --------------------------------------
    fmu_u : (N, 4) array
        ``T, tau`` as output by the controller FMU at each row (for ``gauss-seidel`` the
        command held over ``[t_k, t_k + dt)``).
    fmu_diag : (N, 3) array
        The FMU's ``p_err_norm, theta_err_norm, V2``.
    u_applied : (N, 4) array
        The command the plant held over ``[t_k, t_k + dt)``: ``fmu_u[k]`` for
        ``gauss-seidel``, ``fmu_u[k - 1]`` for ``jacobi`` (row 0: the controller's
        initialization output); the last row is NaN (no step after ``t_final``).
    order, reference_mode : str
    log : list of (instance, status, category, message)
        Messages the FMUs logged.
    wall_time : float
        Seconds spent in the stepping loop (excluding set-up and post-processing).
    """

    fmu_u: np.ndarray | None = None
    fmu_diag: np.ndarray | None = None
    u_applied: np.ndarray | None = None
    order: str = "gauss-seidel"
    reference_mode: str = "external"
    log: list = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def law_mismatch(self) -> float:
        """max |fmu_u - law(x_k, r_k, h_k)[T, tau]| over the rows (the host's recomputation
        of the FMU's command; 0 up to rounding)."""
        return float(np.max(np.abs(self.fmu_u - self.law[:, 0:4]))) if self.t.size else 0.0


# --------------------------------------------------------------------------------------
# FMU handling
# --------------------------------------------------------------------------------------


def check_fmu(path, role: str = "FMU"):
    """Read and check an FMU file's model description before loading it.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    role : str
        Used in messages (``"controller"``, ``"plant"``).

    Returns
    -------
    fmpy.model_description.ModelDescription

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist or is not a file.
    FMUFileError
        ``path`` is not an FMU (not a zip archive, no readable ``modelDescription.xml``), is
        not an FMI 2.0 Co-Simulation FMU, or has no binary for this platform.
    """
    import zipfile

    from fmpy import platform, read_model_description, supported_platforms

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{role} FMU not found: {path}")
    if not zipfile.is_zipfile(path):
        raise FMUFileError(f"{role} FMU {path} is not an FMU (not a zip archive)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception / XML errors
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FMUFileError(f"{role} FMU {path} has no readable modelDescription.xml "
                           f"({msg})") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FMUFileError(f"{role} FMU {path} is not an FMI 2.0 Co-Simulation FMU "
                           f"(fmiVersion {md.fmiVersion})")
    if platform not in supported_platforms(str(path)):
        raise FMUFileError(f"{role} FMU {path} has no binary for platform {platform}")
    return md


class _Slave:
    """One ``FMU2Slave`` instance: name lookup, a log sink, raw ctypes functions, clean-up.

    The FMU is extracted to a temporary folder that :meth:`close` removes.
    """

    def __init__(self, path, instance_name: str, log: list, logging_on: bool = False) -> None:
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.path = Path(path)
        self.md = check_fmu(self.path, instance_name)
        self.name = instance_name
        self.vars = {v.name: v for v in self.md.modelVariables}
        self._log = log
        self._alive = False
        self.dir = extract(str(self.path))

        def _logger(env, inst, status, category, message):
            # ``message`` is the FMU's printf format; both FMUs used here pass the text with
            # no variadic arguments (the C plant escapes '%' as '%%')
            text = message.decode("utf-8", "replace").replace("%%", "%") if message else ""
            self._log.append((inst.decode("utf-8", "replace") if inst else instance_name,
                              _STATUS[status] if 0 <= status < 6 else str(status),
                              category.decode("utf-8", "replace") if category else "", text))

        # No fmpy.logging.addLoggerProxy here: that proxy keeps ONE process-global target, so
        # registering this per-instance closure would redirect every other fmpy FMU's messages
        # here and leave a dangling pointer once this instance is freed (seen: a segfault in a
        # later, unrelated FMU's fmi2SetReal error message).
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb, self._logger_fn = cb, _logger  # keep the callbacks alive
        try:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier,
                                 instanceName=instance_name)
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise CosimError(f"{self.path.name}: cannot instantiate: {exc} -- "
                             f"{self.messages()}") from exc
        self._alive = True
        self.fn = self.fmu._functions  # raw ctypes functions (hot loop; no fmpy wrapper)
        self.c = self.fmu.component

    def vrs(self, names) -> ctypes.Array:
        """ctypes array of the value references of ``names`` (all must exist)."""
        missing = [n for n in names if n not in self.vars]
        if missing:
            raise CosimError(f"{self.path.name} has no variable(s) {missing}")
        return (ctypes.c_uint * len(names))(*[self.vars[n].valueReference for n in names])

    def set_values(self, values: dict) -> None:
        """Set variables by name with the setter of their type."""
        for name, value in values.items():
            var = self.vars.get(name)
            if var is None:
                raise CosimError(f"{self.path.name} has no variable {name!r}")
            vr = [var.valueReference]
            if var.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])

    def messages(self) -> str:
        """This instance's logged messages with a status other than ok, joined."""
        return "; ".join(f"[{s}] {m}" for i, s, c, m in self._log if i == self.name
                         and s != "ok") or "(no log message)"

    def close(self) -> None:
        """Terminate, free the instance and remove the extracted files (idempotent)."""
        if self._alive:
            self._alive = False
            for call in (self.fmu.terminate, self.fmu.freeInstance):
                with contextlib.suppress(Exception):  # best effort: the run is over
                    call()
        res = str(Path(self.dir) / "resources")
        # pythonfmu puts the resources folder on sys.path; do not leave dead entries behind
        for entry in list(sys.path):
            if entry.rstrip("/\\") == res or entry.startswith(res + "/"):
                sys.path.remove(entry)
        shutil.rmtree(self.dir, ignore_errors=True)


def controller_parameters(params: ControllerParams, h0: int = 0) -> dict[str, float | int]:
    """Controller-FMU parameter values (by FMU variable name) for ``params``.

    Parameters
    ----------
    params : ControllerParams
    h0 : {0, +1, -1}
        ``mrp_set_start`` (0: the shortest set at the first step).

    Returns
    -------
    dict
        Gains, model data, the coded ``jump_rule`` / ``yaw_rate`` and ``mrp_set_start``.
    """
    J = params.J
    return {
        "k_p": params.k_p, "k_v": params.k_v, "k_omega": params.k_omega,
        "k_theta": params.k_theta, "k_b": params.k_b, "M_p": params.M_p, "M_v": params.M_v,
        "delta": params.delta, "m": params.m, "g": params.g,
        "Jxx": J[0, 0], "Jyy": J[1, 1], "Jzz": J[2, 2],
        "Jxy": J[0, 1], "Jxz": J[0, 2], "Jyz": J[1, 2],
        "jump_rule": 1 + JUMP_RULES.index(params.jump_rule),
        "yaw_rate": 1 + YAW_RATE_MODES.index(params.yaw_rate),
        "mrp_set_start": int(h0),
    }


def internal_reference(trajectory: Trajectory) -> dict[str, float | int]:
    """Controller-FMU parameters selecting its internal copy of ``trajectory``.

    Only the default :class:`PaperTrajectory` and a :class:`Hover` without climb exist inside
    the FMU (parameter ``reference``); anything else must be fed as external inputs.

    Raises
    ------
    ValueError
        The FMU has no internal copy of ``trajectory``.
    """
    if isinstance(trajectory, PaperTrajectory) and repr(trajectory) == repr(PaperTrajectory()):
        return {"reference": REFERENCE_CODES["paper"]}
    if isinstance(trajectory, Hover) and trajectory.climb_rate == 0.0:
        x, y, z = trajectory.position
        return {"reference": REFERENCE_CODES["hover"], "hover_x": x, "hover_y": y, "hover_z": z,
                "hover_yaw": trajectory.yaw}
    raise ValueError(f"the controller FMU has no internal copy of {trajectory!r} (only the "
                     f"paper trajectory and a hover); feed it as external reference inputs")


def _resolve(scenario, trajectory, params, x0, t_final):
    from .scenarios import Scenario, get_scenario

    sc = None
    if scenario is not None:
        sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
        if not isinstance(sc, Scenario):
            raise TypeError(f"scenario must be a name or a Scenario, got {scenario!r}")
    trajectory = trajectory if trajectory is not None else (sc.trajectory if sc else None)
    if trajectory is None:
        raise ValueError("give a scenario or a trajectory")
    params = params if params is not None else (sc.params if sc else ControllerParams())
    x0 = x0 if x0 is not None else (sc.x0 if sc else None)
    if x0 is None:
        raise ValueError("give a scenario or an initial state x0")
    t_final = t_final if t_final is not None else (sc.t_final if sc else None)
    if t_final is None:
        raise ValueError("give a scenario or t_final")
    return trajectory, params, _check_x0(x0), float(t_final)


def _steps(t_final: float, dt: float) -> int:
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    if not (math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a finite number > 0, got {t_final!r}")
    n = round(t_final / dt)
    if n < 1:
        raise ValueError(f"t_final ({t_final:g} s) must be at least one step dt ({dt:g} s)")
    if n > MAX_STEPS:
        raise ValueError(f"t_final / dt = {n:.3g} communication steps exceeds {MAX_STEPS:.0e} "
                         f"(the log is preallocated: about 200 bytes per step)")
    return n


def plant_values(plant_vars, x0: np.ndarray, substeps: int | None,
                 plant_params: dict | None) -> dict[str, float | int]:
    """Plant-FMU parameter values: initial state ``p0 .. w0``, ``substeps``, extras.

    ``substeps=None`` sets 10 (the default of
    :func:`~mrpquad_ctrl.simulate.simulate_sampled`) if the plant has a ``substeps``
    parameter and leaves a plant without one alone.
    """
    values: dict[str, float | int] = dict(zip(X0_FMU_NAMES, np.asarray(x0, float).tolist()))
    if substeps is not None:
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        values["substeps"] = int(substeps)
    elif "substeps" in plant_vars:
        values["substeps"] = DEFAULT_SUBSTEPS
    values.update(plant_params or {})
    return values


def cosimulate(controller_fmu, plant_fmu, scenario=None, *, trajectory: Trajectory | None = None,
               x0=None, t_final: float | None = None, dt: float = 0.01,
               params: ControllerParams | None = None, plant_params: dict | None = None,
               substeps: int | None = None, reference: str = "external", h0: int = 0,
               order: str = "gauss-seidel", controller_values: dict | None = None,
               logging_on: bool = True) -> CosimResult:
    """Co-simulate the controller FMU and a plant FMU with fmpy (see the module docs).

    Parameters
    ----------
    controller_fmu, plant_fmu : str or Path
        The two ``.fmu`` files.
    scenario : str or Scenario, optional
        Supplies trajectory, params, x0 and t_final (each overridable below).
    trajectory : Trajectory, optional
        Reference (logged, and fed to the FMU when ``reference="external"``).
    x0 : (13,) array_like, optional
        Initial plant state, written to the plant's ``p0, v0, q0, w0`` parameters.
    t_final : float, optional
        Horizon (s), rounded to a whole number of steps.
    dt : float
        Communication step (s); default 0.01 (the paper's sample period).
    params : ControllerParams, optional
        Written to the controller FMU's parameters (default: the scenario's / the paper's).
    plant_params : dict, optional
        Plant FMU parameter values by name (e.g. ``{"m": 0.5}``); default the plant's own.
    substeps : int, optional
        Plant RK4 substeps per step (the plant's ``substeps`` parameter); default 10, as
        :func:`~mrpquad_ctrl.simulate.simulate_sampled` (see :func:`plant_values`).
    reference : {"external", "internal"}
        ``external``: the master samples ``trajectory`` and sets the FMU's reference inputs;
        ``internal``: the FMU samples its own (``paper`` or ``hover``, see
        :func:`internal_reference`).
    h0 : {0, +1, -1}
        The controller's ``mrp_set_start`` (0: the shortest set at the first step, like
        ``simulate_sampled(h0=None)``).
    order : {"gauss-seidel", "jacobi"}
        Exchange order (module docs).
    controller_values : dict, optional
        Extra controller-FMU variable values by name, set after ``params`` (e.g. an invalid
        gain, to see the FMU refuse it).
    logging_on : bool
        ``loggingOn`` of both instances (messages go to :attr:`CosimResult.log` and are
        quoted in errors). Default True: a pythonfmu FMU (0.7.0) forwards no message at all,
        not even its error messages, to a host that instantiated it with loggingOn off;
        measured cost here: none (the FMUs log only at initialization).

    Returns
    -------
    CosimResult
        ``termination`` is ``"t_final"``, or ``"controller discard at t = ...: <message>"``
        / ``"plant error ..."`` when an FMU refused a step (the arc ends at the last complete
        row).

    Raises
    ------
    FileNotFoundError, FMUFileError
        A file is missing or not a Co-Simulation FMU (:func:`check_fmu`).
    CosimError
        An FMU failed during set-up / initialization (the message quotes its log).
    ValueError
        Bad arguments (``dt``, ``t_final``, ``order``, ``reference``, ``h0``, ``x0``).
    """
    if order not in COSIM_ORDERS:
        raise ValueError(f"order must be one of {COSIM_ORDERS}, got {order!r}")
    if reference not in ("external", "internal"):
        raise ValueError(f"reference must be 'external' or 'internal', got {reference!r}")
    if h0 not in (0, 1, -1):
        raise ValueError(f"h0 must be 0, +1 or -1, got {h0!r}")
    traj, prm, x0, t_final = _resolve(scenario, trajectory, params, x0, t_final)
    n = _steps(t_final, dt)
    ts = np.arange(n + 1) * dt
    R = traj.sample_many(ts)
    cvals = controller_parameters(prm, h0)
    if reference == "internal":
        cvals.update(internal_reference(traj))
    cvals.update(controller_values or {})

    log: list = []
    ctrl = plant = None
    try:
        plant = _Slave(plant_fmu, "plant", log, logging_on)
        ctrl = _Slave(controller_fmu, "controller", log, logging_on)
        pvals = plant_values(plant.vars, x0, substeps, plant_params)

        def _stage(sl: _Slave, stage: str, values: dict | None = None) -> None:
            try:
                if stage == "setup":
                    sl.fmu.setupExperiment(startTime=0.0)
                    sl.set_values(values or {})
                    sl.fmu.enterInitializationMode()
                else:
                    sl.fmu.exitInitializationMode()
            except CosimError:
                raise
            except Exception as exc:
                raise CosimError(f"{sl.path.name}: {stage}: {exc} -- {sl.messages()}") from exc

        _stage(plant, "setup", pvals)
        _stage(ctrl, "setup", cvals)
        x_vr = plant.vrs(STATE_FMU_NAMES)
        cx_vr = ctrl.vrs(STATE_FMU_NAMES)
        cr_vr = ctrl.vrs(REF_FMU_NAMES)
        cu_vr = ctrl.vrs(U_FMU_NAMES + DIAG_FMU_NAMES)
        ci_vr = ctrl.vrs(INT_FMU_NAMES)
        pu_vr = plant.vrs(U_FMU_NAMES)
        external = reference == "external"
        X = np.empty((n + 1, N_STATE))
        U = np.empty((n + 1, 7))
        I = np.zeros((n + 1, 2), dtype=np.intc)
        UA = np.full((n + 1, 4), np.nan)
        # one ctypes buffer per row of X / U / I / UA / R: the FMUs read and write the log
        # arrays directly (no per-step copies, no per-step ctypes object creation)
        bx = _row_buffers(X, ctypes.c_double)
        bu = _row_buffers(U, ctypes.c_double)
        bi = _row_buffers(I, ctypes.c_int)
        R_c = np.ascontiguousarray(R, dtype=np.float64)
        br = _row_buffers(R_c, ctypes.c_double)
        ba = _row_buffers(UA, ctypes.c_double)

        # initial exchange (initialization mode): plant outputs -> controller inputs and, for
        # jacobi, the controller's initialization outputs -> plant inputs
        pf, cf, pc, cc = plant.fn, ctrl.fn, plant.c, ctrl.c
        try:
            _ok(pf["fmi2GetReal"](pc, x_vr, N_STATE, bx[0]), plant)
            _ok(cf["fmi2SetReal"](cc, cx_vr, N_STATE, bx[0]), ctrl)
            if external:
                _ok(cf["fmi2SetReal"](cc, cr_vr, N_REF, br[0]), ctrl)
            if order == "jacobi":
                _ok(cf["fmi2GetReal"](cc, cu_vr, 4, ba[0]), ctrl)
                _ok(pf["fmi2SetReal"](pc, pu_vr, 4, ba[0]), plant)
        except _StepFailed as exc:
            raise CosimError(f"{exc.slave.path.name}: initialization exchange failed "
                             f"({_STATUS[exc.status]}) -- {exc.slave.messages()}") from None
        _stage(plant, "exit")
        _stage(ctrl, "exit")

        loop = _loop_gauss_seidel if order == "gauss-seidel" else _loop_jacobi
        w0 = time.perf_counter()
        done, failed = loop(plant, ctrl, n, dt, external,
                            (x_vr, cx_vr, cr_vr, cu_vr, ci_vr, pu_vr), (bx, bu, bi, br, ba))
        wall = time.perf_counter() - w0
        termination = "t_final"
        if failed is not None:
            who = "controller" if failed.slave is ctrl else "plant"
            termination = (f"{who} {_STATUS[failed.status]} at t = {ts[done]:.6g} s: "
                           f"{failed.slave.messages()}")
    finally:
        for sl in (ctrl, plant):
            if sl is not None:
                sl.close()
    m = done
    if order == "jacobi":
        UA[n] = np.nan
    return _result(ts[:m], X[:m], U[:m], I[:m], UA[:m], R[:m], prm, termination, dt, order,
                   reference, log, wall)


def _row_buffers(a: np.ndarray, ctype) -> list:
    """ctypes arrays aliasing the rows of the C-contiguous 2-D array ``a``."""
    assert a.flags.c_contiguous
    row_t = ctype * a.shape[1]
    base, stride = a.ctypes.data, a.strides[0]
    return [row_t.from_address(base + k * stride) for k in range(a.shape[0])]


class _StepFailed(Exception):
    def __init__(self, slave: _Slave, status: int) -> None:
        super().__init__(status)
        self.slave, self.status = slave, status


def _ok(status: int, slave: _Slave) -> None:
    if status > _FMI_WARNING:
        raise _StepFailed(slave, status)


def _raw_calls(plant, ctrl):
    """Components and raw ctypes FMI functions used by the stepping loops (no fmpy wrapper)."""
    pf, cf = plant.fn, ctrl.fn
    return (plant.c, ctrl.c, pf["fmi2GetReal"], pf["fmi2SetReal"], pf["fmi2DoStep"],
            cf["fmi2GetReal"], cf["fmi2GetInteger"], cf["fmi2SetReal"], cf["fmi2DoStep"])


def _loop_gauss_seidel(plant, ctrl, n, dt, external, vrs, bufs):
    """Steps 1-6 of the module docs for k = 0 .. n (the plant is not stepped at k = n).

    Returns (number of complete rows, _StepFailed or None). Raw ctypes calls on buffers that
    alias the log rows; every status is checked.
    """
    x_vr, cx_vr, cr_vr, cu_vr, ci_vr, pu_vr = vrs
    bx, bu, bi, br, ba = bufs
    pc, cc, p_get, p_set, p_step, c_get, c_geti, c_set, c_step = _raw_calls(plant, ctrl)
    nx, nr, nu = N_STATE, N_REF, 7
    W = _FMI_WARNING
    for k in range(n + 1):
        t = k * dt
        xk, uk = bx[k], bu[k]
        if (st := p_get(pc, x_vr, nx, xk)) > W:                    # 1
            return k, _StepFailed(plant, st)
        if (st := c_set(cc, cx_vr, nx, xk)) > W:                   # 2
            return k, _StepFailed(ctrl, st)
        if external and (st := c_set(cc, cr_vr, nr, br[k])) > W:
            return k, _StepFailed(ctrl, st)
        if (st := c_step(cc, t, dt, 1)) > W:                       # 3
            return k, _StepFailed(ctrl, st)
        if (st := c_get(cc, cu_vr, nu, uk)) > W:                   # 4
            return k, _StepFailed(ctrl, st)
        if (st := c_geti(cc, ci_vr, 2, bi[k])) > W:
            return k, _StepFailed(ctrl, st)
        if k == n:
            break
        ba[k][:] = uk[0:4]
        if (st := p_set(pc, pu_vr, 4, uk)) > W:                    # 5
            return k + 1, _StepFailed(plant, st)
        if (st := p_step(pc, t, dt, 1)) > W:                       # 6
            return k + 1, _StepFailed(plant, st)
    return n + 1, None


def _loop_jacobi(plant, ctrl, n, dt, external, vrs, bufs):
    """Jacobi order: at t_k both FMUs step on the inputs of the previous exchange, then the
    outputs are exchanged (module docs). Returns (complete rows, _StepFailed or None)."""
    x_vr, cx_vr, cr_vr, cu_vr, ci_vr, pu_vr = vrs
    bx, bu, bi, br, ba = bufs
    pc, cc, p_get, p_set, p_step, c_get, c_geti, c_set, c_step = _raw_calls(plant, ctrl)
    nx, nr, nu = N_STATE, N_REF, 7
    W = _FMI_WARNING
    # row 0: x_0 and the initial command were exchanged in initialization mode (bx[0], ba[0])
    for k in range(n + 1):
        t = k * dt
        if k > 0:  # the exchange after the step to t_k
            if (st := p_get(pc, x_vr, nx, bx[k])) > W:
                return k, _StepFailed(plant, st)
            if (st := c_set(cc, cx_vr, nx, bx[k])) > W:
                return k, _StepFailed(ctrl, st)
            if external and (st := c_set(cc, cr_vr, nr, br[k])) > W:
                return k, _StepFailed(ctrl, st)
            ba[k][:] = bu[k - 1][0:4]
            if (st := p_set(pc, pu_vr, 4, ba[k])) > W:
                return k, _StepFailed(plant, st)
        if (st := c_step(cc, t, dt, 1)) > W:
            return k, _StepFailed(ctrl, st)
        if k < n and (st := p_step(pc, t, dt, 1)) > W:
            return k, _StepFailed(plant, st)
        if (st := c_get(cc, cu_vr, nu, bu[k])) > W:
            return k, _StepFailed(ctrl, st)
        if (st := c_geti(cc, ci_vr, 2, bi[k])) > W:
            return k, _StepFailed(ctrl, st)
    return n + 1, None


def _result(ts, X, U, I, UA, R, prm, termination, dt, order, reference, log,
            wall) -> CosimResult:
    """Assemble a :class:`CosimResult` (law diagnostics and jump events recomputed here)."""
    H = I[:, 0].astype(float)
    nj = I[:, 1].astype(int)
    if ts.size:
        law = control_law_batch(X, R, H, prm)
    else:
        law = np.empty((0, N_LAW_OUT))
    P = prm.as_array()
    jumps = []
    prev = 0
    for k in range(ts.size):
        if nj[k] > prev:
            hb = -int(H[k])
            chk = check_jump(X[k], R[k], hb, P, prm.delta, prm.jump_rule, located=True)
            jumps.append(JumpEvent(t=float(ts[k]), j=int(nj[k]), h_before=hb, h_after=int(H[k]),
                                   theta_norm=chk.theta_norm, V2_before=chk.V2_before,
                                   V2_after=chk.V2_after, V2_mrp_before=chk.V2_mrp_before,
                                   V2_mrp_after=chk.V2_mrp_after))
        prev = nj[k]
    return CosimResult("sampled", ts, nj, X, H, R, law, jumps, termination, dt,
                       fmu_u=U[:, 0:4].copy(), fmu_diag=U[:, 4:7].copy(), u_applied=UA,
                       order=order, reference_mode=reference, log=log, wall_time=wall)


# --------------------------------------------------------------------------------------
# Outputs and CLI
# --------------------------------------------------------------------------------------

CSV_HEADER = ("t,j,h,p_x,p_y,p_z,pd_x,pd_y,pd_z,theta_err_norm,T,tau_x,tau_y,tau_z,"
              "v_x,v_y,v_z,q_0,q_1,q_2,q_3,w_x,w_y,w_z,p_err_norm,V2")

#: Files :func:`write_cosim_outputs` writes (those of ``mrpquad simulate``).
OUTPUT_FILES = ("trajectory.csv", "fig1.png", "fig2.png", "fig3.png", "metrics.json")


def write_cosim_outputs(res: CosimResult, out, params: ControllerParams | None = None,
                        info: dict | None = None) -> list[Path]:
    """Write ``trajectory.csv``, ``fig1-3.png`` and ``metrics.json`` into folder ``out``.

    Parameters
    ----------
    res : CosimResult
    out : str or Path
        Output folder (created).
    params : ControllerParams, optional
        For the saturation levels in the figures and metrics (default: the paper's).
    info : dict, optional
        Extra entries of the report's ``cosim`` block (FMU paths, scenario, host, ...).

    Returns
    -------
    list of Path
        The files written, in the order of :data:`OUTPUT_FILES`.

    Notes
    -----
    The first 14 CSV columns are those of ``mrpquad simulate``'s ``trajectory.csv`` with
    ``T, tau`` as output by the controller FMU; then the plant outputs ``v, q, w`` and the
    diagnostics ``p_err_norm, V2``. ``metrics.json`` has ``cosim`` (run data: order, step,
    timing, termination, ...) and ``sampled`` (:func:`~mrpquad_ctrl.metrics.tracking_metrics`,
    the block ``mrpquad simulate`` reports for its sampled-data run).
    """
    from . import __version__
    from .metrics import tracking_metrics
    from .plots import fig1_path, fig2_errors, fig3_saturation

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params or ControllerParams()
    S = STATE_SLICE
    cols = np.column_stack([
        res.t, res.j, res.h, res.x[:, S["p"]], res.ref[:, 0:3],
        np.linalg.norm(res.diag("theta_err"), axis=1), res.fmu_u, res.x[:, S["v"]],
        res.x[:, S["q"]], res.x[:, S["w"]], np.linalg.norm(res.diag("p_err"), axis=1),
        res.diag("V2")])
    paths = [out / name for name in OUTPUT_FILES]
    np.savetxt(paths[0], cols, delimiter=",", header=CSV_HEADER, comments="", fmt="%.17g")
    fig1_path(res, paths[1])
    fig2_errors(res, paths[2], params=prm)
    fig3_saturation(res, paths[3], params=prm)
    steps = int(max(res.t.size - 1, 0))
    sim_t = steps * (res.dt or 0.0)
    report = {
        "mrpquad_version": __version__,
        "cosim": {**(info or {}), "order": res.order, "reference": res.reference_mode,
                  "dt": res.dt, "steps": steps, "t_end": float(res.t[-1]) if steps else 0.0,
                  "termination": res.termination, "n_jumps": len(res.jumps),
                  "wall_time_s": res.wall_time,
                  "us_per_step": 1e6 * res.wall_time / steps if steps else None,
                  "real_time_factor": (sim_t / res.wall_time if res.wall_time > 0 else None),
                  "law_mismatch": res.law_mismatch},
        "sampled": tracking_metrics(res, params=prm),
    }
    paths[4].write_text(json.dumps(report, indent=2, ensure_ascii=False, allow_nan=False)
                        + "\n", encoding="utf-8")
    return paths


def add_cosim_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``cosim`` command to an argparse sub-parser set (handler :func:`run_cosim`)."""
    p = subparsers.add_parser(
        "cosim", help="co-simulate the controller FMU with a plant FMU (fmpy or libcosim)",
        description="Co-simulate MRPQuadController.fmu with a plant FMU at a fixed "
                    "communication step; write trajectory.csv, fig1-3.png, metrics.json "
                    "(the files of 'mrpquad simulate').")
    p.add_argument("--controller", required=True, type=Path, metavar="C.fmu",
                   help="controller FMU (mrpquad fmu build)")
    p.add_argument("--plant", required=True, type=Path, metavar="P.fmu",
                   help="plant FMU (variables p, v, q, w, T, tau, p0, v0, q0, w0)")
    p.add_argument("--scenario", default="paper", help="scenario name (default: paper)")
    p.add_argument("--out", type=Path, default=Path("cosim_out"), metavar="DIR",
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
    p.add_argument("--ssp", type=Path, default=None, metavar="FILE.ssp",
                   help="also write the SSP 1.0 package of the loop here (with --host "
                        "libcosim: the package that is run)")
    p.set_defaults(func=run_cosim)
    return p


def run_cosim(args: argparse.Namespace) -> int:
    """Handler of ``mrpquad cosim``.

    Returns
    -------
    int
        0 success; 1 an FMU failed during set-up or refused a step (the outputs of the
        complete part are still written), or an output could not be written.

    Raises
    ------
    ValueError
        Bad input (unknown scenario, missing or non-FMU file, non-positive number, an
        option combination the host cannot run); ``mrpquad`` prints the one-line message
        and exits with 2.
    """
    from .scenarios import get_scenario

    sc = get_scenario(args.scenario)
    for opt in ("t_final", "dt"):
        v = getattr(args, opt)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"--{opt.replace('_', '-')} must be a finite number > 0, got {v!r}")
    t_final = sc.t_final if args.t_final is None else args.t_final
    if args.dt > t_final:
        raise ValueError(f"--dt ({args.dt:g} s) must not exceed the horizon ({t_final:g} s)")
    if args.substeps < 1:
        raise ValueError(f"--substeps must be >= 1, got {args.substeps}")
    for role, path in (("controller", args.controller), ("plant", args.plant)):
        try:
            check_fmu(path, role)
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
    host = args.host
    order = args.order or ("gauss-seidel" if host == "fmpy" else "jacobi")
    reference = args.reference or ("external" if host == "fmpy" else "internal")
    if host == "libcosim" and (order != "jacobi" or reference != "internal"):
        raise ValueError("--host libcosim runs the Jacobi order with the FMU's internal reference "
                   "(use --order jacobi --reference internal, or leave them out)")
    if (host == "libcosim" or args.ssp is not None or reference == "internal"):
        internal_reference(sc.trajectory)  # ValueError if the FMU has no copy of it
    info = {"host": host, "controller": str(args.controller), "plant": str(args.plant),
            "scenario": sc.name, "substeps": args.substeps}
    try:
        if host == "fmpy":
            if args.ssp is not None:
                from .ssp import write_ssp

                write_ssp(args.ssp, args.controller, args.plant, sc, t_final=t_final,
                          dt=args.dt, substeps=args.substeps)
            res = cosimulate(args.controller, args.plant, sc, t_final=t_final, dt=args.dt,
                             substeps=args.substeps, reference=reference, order=order)
        else:
            from .ssp import libcosim_cosimulate

            res = libcosim_cosimulate(args.controller, args.plant, sc, t_final=t_final,
                                      dt=args.dt, substeps=args.substeps, ssp_path=args.ssp)
    except CosimError as exc:
        print(f"mrpquad cosim: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. the SSP file or a temporary folder cannot be written
        print(f"mrpquad cosim: {exc}", file=sys.stderr)
        return 1
    if args.ssp is not None:
        info["ssp"] = str(args.ssp)
    try:
        write_cosim_outputs(res, args.out, sc.params, info)
    except OSError as exc:
        print(f"mrpquad cosim: cannot write to {args.out}: {exc}", file=sys.stderr)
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
