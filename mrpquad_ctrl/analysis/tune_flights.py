"""The flight scenarios ``mrpquad tune`` scores gains on, and their error measure.

Each scenario is flown by :func:`fly` on the vehicle's realistic plant
(:func:`mrpquad_models.realistic_iosys`: first-order rotor lag and limits, mixer, RotorPy's
rotor and parasitic drag, wind as an input) with the sampled controller at ``dt`` (ZOH,
:func:`~mrpquad_ctrl.simulate_sampled`), the same set-up as ``benchmarks/bench_flight.py``
and with the same error measures:

* circles (level, constant yaw) and hover in a constant wind: the mean position error over
  the last :data:`TAIL_S` seconds (the steady tracking error). The 0.35 Hz circle has a
  radius of 0.5 m: at 1 m it asks 4.84 m/s^2, beyond the rule's Assumption-1 bound
  ``g - sqrt(3) (M_p + M_v + M_i)`` = 3.75 m/s^2 (M_i = 1.5), for which
  :func:`~mrpquad_ctrl.closed_loop_iosys` warns (the tuner keeps the circle within it);
* the hover step (start 0.5 m off in x and z): the RMS position error over the first
  :data:`TAIL_S` seconds (its transient; both controllers end on the point).

The same scenario is flown by ``lee_se3`` on the same plant so that every score is a ratio
side by side (:mod:`.tune`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import AssumptionWarning
from ..params import ControllerParams
from ..trajectory import Hover, PaperTrajectory
from ..vehicles import Vehicle

__all__ = ["BIG_START_T_FINAL", "SCENARIOS", "TAIL_S", "T_FINAL", "Flight", "fly",
           "fly_big_start", "scenario"]

#: Seconds over which the error is measured (tail for tracking, head for the step).
TAIL_S = 5.0
#: Length of every scenario flight (s).
T_FINAL = 20.0
#: Length of the large-transient hover (s), judged by its share of clipped rotor commands.
BIG_START_T_FINAL = 3.0
#: Scenario name -> (kind, description). ``kind`` is ``"tail"`` or ``"transient"``.
SCENARIOS: dict[str, tuple[str, str]] = {
    "circle_0.20Hz": ("tail", "circle r = 1 m at 0.2 Hz, z = 1 m, constant yaw"),
    "circle_0.35Hz": ("tail", "circle r = 0.5 m at 0.35 Hz, z = 1 m, constant yaw"),
    "hover_step": ("transient", "hover at (0, 0, 1) m from 0.5 m off in x and z"),
    "wind_3mps": ("tail", "hover at (0, 0, 1) m in a constant 3 m/s wind along x"),
}


def scenario(name: str) -> tuple:
    """The reference, start offset (m) and wind (m/s) of a scenario.

    Parameters
    ----------
    name : str
        A key of :data:`SCENARIOS`.

    Returns
    -------
    tuple
        ``(trajectory, offset (3,), wind (3,))``.

    Raises
    ------
    ValueError
        Unknown scenario (the message lists them).
    """
    zero = np.zeros(3)

    def circle(f, radius=1.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AssumptionWarning)
            return PaperTrajectory(radius=radius, f=f, z0=1.0, z_amp=0.0, f_z=1.0, yaw_rate=0.0)

    if name == "circle_0.20Hz":
        return circle(0.20), zero, zero
    if name == "circle_0.35Hz":
        return circle(0.35, 0.5), zero, zero
    if name == "hover_step":
        return Hover((0.0, 0.0, 1.0)), np.array([0.5, 0.0, -0.5]), zero
    if name == "wind_3mps":
        return Hover((0.0, 0.0, 1.0)), zero, np.array([3.0, 0.0, 0.0])
    raise ValueError(f"unknown scenario {name!r}; scenarios: {', '.join(SCENARIOS)}")


@dataclass(frozen=True)
class Flight:
    """Outcome of one scenario flight.

    Attributes
    ----------
    error_m : float
        The scenario's error measure (m; module docs); inf when the run did not complete.
    max_error_m : float
        Largest position error (m).
    final_error_m : float
        Position error at the end (m).
    completed : bool
        The simulation reached its final time with a finite state.
    saturated_fraction : float
        Share of samples with a rotor thrust command outside ``[f_min, f_max]``.
    """

    error_m: float
    max_error_m: float
    final_error_m: float
    completed: bool
    saturated_fraction: float

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            The fields by name (inf becomes None).
        """
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in self.__dict__.items()}


def fly_big_start(vehicle: Vehicle, params: ControllerParams, *, dt: float = 0.01,
                  t_final: float = BIG_START_T_FINAL) -> Flight:
    """Hover at (0, 0, 1) m from the scenario library's ``hover`` start: at rest at
    (1, -1, 0.5) m, level, yaw 90 deg off (what ``mrpquad simulate --scenario hover`` flies).

    What matters is ``saturated_fraction``: a stiff attitude loop buys margin and asks the
    rotors for torque they cannot give in a large transient (``mrpquad simulate`` calls a
    run with more than half of its samples clipped a failure).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    params : ControllerParams
        The controller's gains and model.
    dt : float
        Sample period (s).
    t_final : float
        Flight length (s).

    Returns
    -------
    Flight
        ``error_m`` is the mean position error over the run.
    """
    return _fly(vehicle, params, Hover((0.0, 0.0, 1.0)), np.array([1.0, -1.0, -0.5]),
                np.zeros(3), "mrp_hybrid", dt, t_final, "mean", yaw=0.5 * math.pi)


def fly(vehicle: Vehicle, params: ControllerParams, name: str, *,
        controller: str = "mrp_hybrid", dt: float = 0.01, t_final: float = T_FINAL) -> Flight:
    """Fly one scenario on the vehicle's realistic plant.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (its rotor model builds the plant).
    params : ControllerParams
        The controller's gains and model; ``lee_se3`` reads only its m and J.
    name : str
        A key of :data:`SCENARIOS`.
    controller : {"mrp_hybrid", "lee_se3"}
        The sampled controller (:func:`mrpquad_ctrl.controllers.make_controller`).
    dt : float
        Sample period (s).
    t_final : float
        Flight length (s), more than :data:`TAIL_S`.

    Returns
    -------
    Flight
        The error measure of the scenario and what else the run showed.
    """
    traj, offset, wind = scenario(name)
    return _fly(vehicle, params, traj, offset, wind, controller, dt, t_final,
                SCENARIOS[name][0])


def _fly(vehicle, params, traj, offset, wind, controller, dt, t_final, kind,
         yaw=0.0) -> Flight:
    from mrpquad_models.realistic import (
        RotorcraftParams,
        realistic_initial_state,
        realistic_iosys,
    )

    from ..controllers import make_controller
    from ..iosys import closed_loop_iosys
    from ..simulate import initial_state, simulate_sampled

    rp = RotorcraftParams.from_vehicle(vehicle)
    r0 = traj.sample(0.0)
    x13 = initial_state(p=tuple(r0[0:3] + offset), v=tuple(r0[3:6]), yaw=yaw)
    cl = closed_loop_iosys(traj, params, plant=realistic_iosys(rp, wind=tuple(wind)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        res = simulate_sampled(cl, realistic_initial_state(x13, rp), t_final, dt=dt,
                               controller=make_controller(controller, params))
    pd = np.array([traj.sample(float(t))[0:3] for t in res.t])
    e = np.linalg.norm(res.x[:, 0:3] - pd, axis=1)
    ok = bool(res.completed and np.all(np.isfinite(e)))
    if not ok:
        return Flight(math.inf, math.inf, math.inf, False, math.nan)
    if kind == "transient":
        err = float(np.sqrt(np.mean(e[res.t <= TAIL_S] ** 2)))
    elif kind == "mean":
        err = float(e.mean())
    else:
        err = float(e[res.t >= t_final - TAIL_S].mean())
    f = res.law[:, :4] @ rp.mixer.T
    tol = 1e-9 * rp.f_max
    sat = float(np.mean(np.any((f < rp.f_min - tol) | (f > rp.f_max + tol), axis=1)))
    return Flight(err, float(e.max()), float(e[-1]), True, sat)
