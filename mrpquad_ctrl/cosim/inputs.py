"""Inputs of a co-simulation run: scenario resolution, step count and the parameter values
set in the controller and plant FMUs.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import CosimInputError
from ..fmi import parameter_values
from ..params import ControllerParams
from ..simulate import check_initial_state
from ..trajectory import Hover, PaperTrajectory, Trajectory
from .names import DEFAULT_SUBSTEPS, MAX_STEPS, REFERENCE_CODES, X0_FMU_NAMES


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
    return parameter_values(params, h0)


def internal_reference(trajectory: Trajectory) -> dict[str, float | int]:
    """Controller-FMU parameters selecting its internal copy of ``trajectory``.

    Only the default :class:`PaperTrajectory` and a :class:`Hover` without climb exist inside
    the FMU (parameter ``reference``); anything else must be fed as external inputs.

    Parameters
    ----------
    trajectory : Trajectory
        The reference of the run.

    Returns
    -------
    dict
        FMU parameter name -> value (``reference`` code, ``hover_x`` ... ``hover_yaw``).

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
    raise CosimInputError(f"the controller FMU has no internal copy of {trajectory!r} (only the "
                     f"paper trajectory and a hover); feed it as external reference inputs")


def resolve_inputs(scenario, trajectory, params, x0, t_final):
    """The co-simulation's inputs: each given value, else the scenario's.

    Parameters
    ----------
    scenario : str or Scenario or None
        A library scenario (name or resolved).
    trajectory : Trajectory or None
        The reference.
    params : ControllerParams or None
        The controller's parameters (default the scenario's, else the paper's).
    x0 : array_like or None
        Initial plant state.
    t_final : float or None
        Horizon (s).

    Returns
    -------
    tuple
        ``(trajectory, params, x0, t_final)``, validated.

    Raises
    ------
    CosimInputError
        A value neither given nor in the scenario.
    """
    from ..scenarios import Scenario, get_scenario

    sc = None
    if scenario is not None:
        sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
        if not isinstance(sc, Scenario):
            raise TypeError(f"scenario must be a name or a Scenario, got {scenario!r}")
    trajectory = trajectory if trajectory is not None else (sc.trajectory if sc else None)
    if trajectory is None:
        raise CosimInputError("give a scenario or a trajectory")
    params = params if params is not None else (sc.params if sc else ControllerParams())
    x0 = x0 if x0 is not None else (sc.x0 if sc else None)
    if x0 is None:
        raise CosimInputError("give a scenario or an initial state x0")
    t_final = t_final if t_final is not None else (sc.t_final if sc else None)
    if t_final is None:
        raise CosimInputError("give a scenario or t_final")
    return trajectory, params, check_initial_state(x0), float(t_final)


def step_count(t_final: float, dt: float) -> int:
    """The number of communication steps ``round(t_final / dt)``, validated.

    Parameters
    ----------
    t_final : float
        Horizon (s).
    dt : float
        Communication step (s).

    Returns
    -------
    int

    Raises
    ------
    CosimInputError
        Non-positive or non-finite values, fewer than one step or more than the limit.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise CosimInputError(f"dt must be a finite number > 0, got {dt!r}")
    if not (math.isfinite(t_final) and t_final > 0):
        raise CosimInputError(f"t_final must be a finite number > 0, got {t_final!r}")
    n = round(t_final / dt)
    if n < 1:
        raise CosimInputError(f"t_final ({t_final:g} s) must be at least one step dt ({dt:g} s)")
    if n > MAX_STEPS:
        raise CosimInputError(f"t_final / dt = {n:.3g} communication steps exceeds {MAX_STEPS:.0e} "
                         f"(the log is preallocated: about 200 bytes per step)")
    return n


def plant_values(plant_vars, x0: np.ndarray, substeps: int | None,
                 plant_params: dict | None) -> dict[str, float | int]:
    """Plant-FMU parameter values: initial state ``p0 .. w0``, ``substeps``, extras.

    ``substeps=None`` sets 10 (the default of
    :func:`~mrpquad_ctrl.simulate.simulate_sampled`) if the plant has a ``substeps``
    parameter and leaves a plant without one alone.

    Parameters
    ----------
    plant_vars : collection of str
        Variable names of the plant FMU.
    x0 : (13,) array_like
        Initial state ``p, v, q, w``.
    substeps : int or None
        RK4 substeps per step of the plant FMU.
    plant_params : dict or None
        Further plant parameters (name -> value), e.g. ``m``.

    Returns
    -------
    dict
        FMU parameter name (1-based structured names) -> value.
    """
    values: dict[str, float | int] = dict(zip(X0_FMU_NAMES, np.asarray(x0, float).tolist()))
    if substeps is not None:
        if int(substeps) != substeps or substeps < 1:
            raise CosimInputError(f"substeps must be an integer >= 1, got {substeps!r}")
        values["substeps"] = int(substeps)
    elif "substeps" in plant_vars:
        values["substeps"] = DEFAULT_SUBSTEPS
    values.update(plant_params or {})
    return values
