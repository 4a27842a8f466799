"""Actuator-aware hover analysis: the realistic plant of a vehicle in the loop.

:func:`analyze_vehicle_hover` trims and linearizes the closed loop at hover with
:func:`mrpquad_models.realistic_iosys` of a vehicle preset (or TOML file) as the plant: the
first-order rotor lag and the mixer enter the linearization (about hover, unsaturated; the
rotor speeds trim at the hover speed and are four more minimal coordinates), and the sampled
loop is their ZOH discretisation at ``dt`` -- exactly what :func:`~mrpquad_ctrl.simulate_sampled`
integrates, since the held command goes into the mixer. The loops are still broken at the
controller's command ``T, tau`` (before the mixer and the rotor lag).

:func:`hover_recovery` is the simulation side of the same question (a small offset at hover,
``simulate_sampled`` on the nonlinear realistic plant), and :func:`tau_m_sweep` moves the
rotor time constant to find where the linearization predicts the sampled loop goes unstable.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from ..params import ControllerParams
from ..simulate import initial_state, simulate_sampled
from ..vehicles import Vehicle, load_vehicle
from .common import INPUT_CHANNELS, jsonable, qmul
from .hover import HoverAnalysis, analyze_hover

__all__ = ["GAIN_SETS", "SampledVerdict", "analyze_vehicle_hover", "controller_for",
           "hover_recovery", "sampled_verdict", "stability_boundary", "tau_m_sweep",
           "vehicle_plant", "verdict_of"]

#: ``--gains`` choices: the paper's Section VI gains (with the vehicle's m and J) or the
#: vehicle preset's recommended ones (``[controller]`` table, :mod:`mrpquad_ctrl.tuning_rule`).
GAIN_SETS = ("vehicle", "paper")


def _vehicle(vehicle: str | Vehicle) -> Vehicle:
    return vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)


def controller_for(vehicle: str | Vehicle, gains: str = "vehicle") -> ControllerParams:
    """Controller parameters for a vehicle: its mass and inertia, gains per ``gains``.

    Parameters
    ----------
    vehicle : str, path or Vehicle
        Preset name or TOML file (:func:`mrpquad_ctrl.vehicles.load_vehicle`).
    gains : {"vehicle", "paper"}
        ``"vehicle"``: the preset's recommended gains; ``"paper"``: the paper's Section VI
        gains (k_p = 6, k_v = 3, k_q = 1, k_omega = 0.01, ...) with the vehicle's m and J.

    Returns
    -------
    ControllerParams
    """
    v = _vehicle(vehicle)
    if gains == "vehicle":
        return ControllerParams.for_vehicle(v)
    if gains == "paper":
        return ControllerParams().replace(m=v.mass, J=v.inertia_matrix)
    raise ParameterError(f"gains must be one of {GAIN_SETS}, got {gains!r}")


def vehicle_plant(vehicle: str | Vehicle, **overrides):
    """The realistic plant (:func:`mrpquad_models.realistic_iosys`) of a vehicle.

    Parameters
    ----------
    vehicle : str, path or Vehicle
    **overrides
        :class:`mrpquad_models.RotorcraftParams` fields to change (e.g. ``tau_m=0.05``, s).

    Returns
    -------
    RealisticPlant
        The plant block, named ``"plant"``.

    Raises
    ------
    ParameterError
        The vehicle has no rotor model (``tau_m = 0`` or unbounded rotor speeds, as the
        ``paper`` preset) or its rotor data are rejected by the plant.
    """
    from mrpquad_models import RotorcraftParams, realistic_iosys

    v = _vehicle(vehicle)
    tau = overrides.get("tau_m", v.tau_m)
    if not (tau > 0.0 and math.isfinite(v.speed_max)):
        raise ParameterError(
            f"vehicle {v.name!r} has no rotor model (tau_m = {tau:g} s, rotor speed limit "
            f"{v.speed_max:g} rad/s): the actuator-aware analysis needs a first-order rotor "
            f"lag and finite speed limits; analyse it without --vehicle (ideal actuators) or "
            f"pick a vehicle with rotors (e.g. ardrone2, the paper's mass and inertia)")
    try:
        return realistic_iosys(RotorcraftParams.from_vehicle(v, **overrides), name="plant")
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"vehicle {v.name!r}: {exc}") from None


def analyze_vehicle_hover(vehicle: str | Vehicle, gains: str = "vehicle",
                          params: ControllerParams | None = None, *,
                          position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
                          dt: float = 0.01, tau_m: float | None = None,
                          **kwargs) -> HoverAnalysis:
    """:func:`~mrpquad_ctrl.analysis.analyze_hover` with the vehicle's realistic plant.

    Parameters
    ----------
    vehicle : str, path or Vehicle
    gains : {"vehicle", "paper"}
        Gain set (:func:`controller_for`); ignored when ``params`` is given.
    params : ControllerParams, optional
        Explicit controller parameters (e.g. a tuning candidate).
    position, yaw, climb_rate, dt
        As :func:`~mrpquad_ctrl.analysis.analyze_hover` (m, rad, m/s, s).
    tau_m : float, optional
        Override of the rotor time constant (s).
    **kwargs
        Passed to :func:`~mrpquad_ctrl.analysis.analyze_hover` (``continuous``,
        ``sampled``, ``outputs``, ``multiloop``, ``check_jacobian``, ``computation_delay``,
        ``controller``, ``thresholds``).

    Returns
    -------
    HoverAnalysis
        With ``vehicle`` set: name, source, gain set (for a baseline ``controller``, its own
        default gains scaled to the vehicle's m and J), rotor time constant (s), hover rotor
        speed (rad/s), per-rotor thrust limits (N).
    """
    v = _vehicle(vehicle)
    plant = vehicle_plant(v, **({} if tau_m is None else {"tau_m": tau_m}))
    prm = params if params is not None else controller_for(v, gains)
    res = analyze_hover(position, yaw, climb_rate, prm, plant, dt=dt, **kwargs)
    rp = plant.rotorcraft_params
    ctl = kwargs.get("controller", "mrp_hybrid")
    label = "explicit" if params is not None else gains
    if ctl != "mrp_hybrid":  # a baseline reads only m and J: its own gains, scaled
        label = f"{ctl} default (scaled to m, J)"
    info = {"name": v.name, "source": v.source, "gains": label,
            "tau_m": rp.tau_m, "hover_omega": rp.hover_omega,
            "omega_min": rp.omega_min, "omega_max": rp.omega_max,
            "f_min": rp.f_min, "f_max": rp.f_max}
    return replace(res, vehicle=jsonable(info))


@dataclass(frozen=True)
class SampledVerdict:
    """Sampled-loop stability and the weakest plant-input loop.

    Attributes
    ----------
    stable : bool
        All sampled closed-loop poles inside the unit circle.
    max_abs_z : float
        Largest pole magnitude.
    disk_gm_db : float
        Smallest balanced disk gain margin over the plant-input loops (dB; nan if unstable).
    disk_channel : str
    delay_margin_samples : float
        Smallest delay margin over the plant-input loops (samples; nan if unstable).
    delay_channel : str
    """

    stable: bool
    max_abs_z: float
    disk_gm_db: float
    disk_channel: str
    delay_margin_samples: float
    delay_channel: str

    def to_dict(self) -> dict:
        """The fields as a JSON-friendly dictionary.

        Returns
        -------
        dict
        """
        return jsonable(self.__dict__)


def verdict_of(poles_z, margins: dict, dt: float) -> SampledVerdict:
    """:class:`SampledVerdict` from sampled poles and the plant-input :class:`LoopMargins`
    (``margins`` keyed by channel; ignored when a pole is on or outside the unit circle).

    Parameters
    ----------
    poles_z : array_like
        Sampled closed-loop poles.
    margins : dict
        Channel -> :class:`LoopMargins` of the plant-input loops.
    dt : float
        Sample period (s).

    Returns
    -------
    SampledVerdict
    """
    zmax = float(np.abs(poles_z).max())
    if zmax >= 1.0:
        return SampledVerdict(False, zmax, math.nan, "", math.nan, "")
    m = {ch: margins[ch] for ch in INPUT_CHANNELS}
    dch = min(m, key=lambda c: m[c].disk.gm_db)
    lch = min(m, key=lambda c: m[c].delay_margin_s)
    return SampledVerdict(True, zmax, float(m[dch].disk.gm_db), dch,
                          float(m[lch].delay_margin_s / dt), lch)


def sampled_verdict(res: HoverAnalysis) -> SampledVerdict:
    """:class:`SampledVerdict` of an analysis with a sampled part (plant-input loops).

    Parameters
    ----------
    res : HoverAnalysis
        An analysis with a sampled part.

    Returns
    -------
    SampledVerdict
    """
    if res.sampled is None:
        raise ValueError("the analysis has no sampled-data part")
    return verdict_of(res.sampled.model.closed_loop_poles(), res.sampled.margins,
                      res.sampled.dt)


def hover_recovery(res: HoverAnalysis, offset: float = 0.05, tilt_deg: float = 5.0,
                   t_final: float = 10.0, tol: float = 0.01, bound: float = 1.0) -> dict:
    """Simulate the analysed loop from a small offset at hover (nonlinear, sampled).

    ``simulate_sampled`` on ``res.cl`` (the same plant and controller) at the analysis's
    ``dt``, from the trim displaced by ``offset`` (m, along x) and rolled by ``tilt_deg``,
    rotor speeds at the trim.

    Parameters
    ----------
    res : HoverAnalysis
        The analysis (its closed loop, trim and sample period).
    offset : float
        Initial position offset along x (m).
    tilt_deg : float
        Initial roll about x (deg).
    t_final : float
        Horizon (s).
    tol : float
        Final position error (m) below which the run counts as converged.
    bound : float
        Position error (m) the run may never exceed to count as converged.

    Returns
    -------
    dict
        ``converged`` (run completed, final position error < ``tol`` m and the error never
        above ``bound`` m), ``final_error_m``, ``max_error_m``, ``termination``.
    """
    tr = res.trim
    dt = res.sampled.dt if res.sampled is not None else 0.01
    a = math.radians(tilt_deg) / 2.0
    q = np.array([math.cos(a), math.sin(a), 0.0, 0.0])
    q0 = tr.states[6:10]
    x13 = initial_state(p=tr.states[0:3] + np.array([offset, 0.0, 0.0]), q=qmul(q0, q))
    # plant states only (the controller's own states, if any, start afresh in the sampled
    # controller: HybridController's actuator model at hover thrust, the estimates at zero)
    x0 = np.concatenate([x13, tr.states[13:res.cl.plant.nstates]])
    sim = simulate_sampled(res.cl, x0, t_final, dt=dt)
    err = np.linalg.norm(sim.x[:, 0:3] - sim.ref[:, 0:3], axis=1)
    finite = err[np.isfinite(err)]
    final = float(err[-1]) if sim.completed else math.inf
    peak = float(finite.max()) if finite.size else math.inf
    return {"converged": bool(sim.completed and final < tol and peak <= bound),
            "final_error_m": final, "max_error_m": peak, "termination": sim.termination,
            "offset_m": offset, "tilt_deg": tilt_deg, "t_final": t_final}


def tau_m_sweep(vehicle: str | Vehicle, taus: Sequence[float], gains: str = "paper",
                dt: float = 0.01,
                progress: Callable[[float], None] | None = None) -> list[dict]:
    """Sampled-loop stability of the vehicle's hover against the rotor time constant.

    Parameters
    ----------
    vehicle : str or Vehicle
        A preset name, a TOML file or a loaded vehicle.
    taus : sequence of float
        Rotor time constants to try (s), increasing for :func:`stability_boundary`.
    gains : {"paper", "vehicle"}
        The gain set.
    dt : float
        Sample period (s).
    progress : callable, optional
        Called with the number of time constants done.

    Returns
    -------
    list of dict
        Per ``tau_m`` (s): ``stable``, ``max_abs_z`` and the :class:`SampledVerdict` fields.
    """
    out = []
    for k, tau in enumerate(taus):
        res = analyze_vehicle_hover(vehicle, gains, dt=dt, tau_m=float(tau), continuous=False,
                                    outputs=False, multiloop=False, check_jacobian=False)
        out.append({"tau_m": float(tau), **sampled_verdict(res).to_dict()})
        if progress is not None:
            progress(k + 1)
    return out


def stability_boundary(sweep: list[dict]) -> tuple[float | None, float | None]:
    """``(last stable tau_m, first unstable tau_m)`` of an increasing :func:`tau_m_sweep`.

    Parameters
    ----------
    sweep : list of dict
        A :func:`tau_m_sweep` over increasing time constants.

    Returns
    -------
    (float or None, float or None)
        The two time constants (s); None where the sweep has none.
    """
    last = first = None
    for pt in sweep:
        if pt["stable"]:
            last = pt["tau_m"]
        else:
            first = pt["tau_m"]
            break
    return last, first
