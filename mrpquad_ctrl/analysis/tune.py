"""Gain tuning for a vehicle: the tuning rule refined by a small bounded grid search.

:func:`tune_vehicle` starts from :meth:`ControllerParams.recommended <mrpquad_ctrl.params.ControllerParams.recommended>` (the
documented scaling rule) and scores every candidate of a coarse grid of multipliers on the
rule's ``k_p``, ``k_v``, attitude stiffness (``k_q`` and ``k_b`` together, which keeps
``omega*`` unchanged), ``k_omega`` and on ``k_theta`` against these criteria, in order:

1. ``stable`` -- every pole of the actuator-aware sampled linearization at hover
   (:func:`~.actuator.analyze_vehicle_hover` machinery: realistic plant with rotor lag and
   mixer, ZOH at ``dt``) inside the unit circle;
2. ``disk_gm`` -- smallest balanced disk gain margin over the four plant-input loops
   (broken at the command ``T, tau``) at least :data:`MIN_DISK_GM_DB`;
3. ``delay_margin`` -- smallest delay margin over those loops at least
   :data:`MIN_DELAY_SAMPLES` samples;
4. ``rotor_limits`` -- on the manoeuvre set (:data:`MANOEUVRES`: a 1 m horizontal hover step
   and a 90 deg yaw step, ``simulate_sampled`` on the nonlinear realistic plant) every
   per-rotor thrust command ``mixer @ (T, tau)`` stays inside ``[f_min, f_max]``;
5. ``converged`` -- those runs end (10 s) within 5 cm and 5 deg of the reference.

Among the candidates meeting all four, the one with the smallest RMS position error on the
step wins. Simulations run only for candidates that pass 1-3.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..metrics import heading
from ..params import ControllerParams
from ..simulate import initial_state, simulate_sampled
from ..tune_grids import GRIDS, grid_size
from ..vehicles import Vehicle, load_vehicle
from .actuator import SampledVerdict, vehicle_plant, verdict_of
from .common import INPUT_CHANNELS, jsonable
from .loops import discretize_loop_model, input_loop, loop_model
from .margins import loop_margins
from .trim import hover_closed_loop, trim_hover
from .verdict import DEFAULT_MIN_DELAY_SAMPLES, DEFAULT_MIN_DISK_GM_DB

__all__ = ["CRITERIA", "GRIDS", "MANOEUVRES", "MIN_DELAY_SAMPLES", "MIN_DISK_GM_DB",
           "Candidate", "TuneResult", "grid_size", "tune_vehicle"]

#: Smallest acceptable balanced disk gain margin of a plant-input loop (dB): the default floor
#: of the linearization's margin verdict (:mod:`.verdict`), one source.
MIN_DISK_GM_DB = DEFAULT_MIN_DISK_GM_DB
#: Smallest acceptable delay margin of a plant-input loop (samples of dt), likewise.
MIN_DELAY_SAMPLES = DEFAULT_MIN_DELAY_SAMPLES
#: Criteria in the order they are checked.
CRITERIA = ("stable", "disk_gm", "delay_margin", "rotor_limits", "converged")
#: Manoeuvres: name -> (initial offset from the hover point in m, initial yaw offset in rad,
#: horizon in s).
MANOEUVRES = {"step_1m": ((-1.0, 0.0, 0.0), 0.0, 10.0),
              "yaw_90deg": ((0.0, 0.0, 0.0), -math.pi / 2.0, 10.0)}
_TRACK_TOL_M = 0.05
_YAW_TOL = math.radians(5.0)


@dataclass
class Candidate:
    """One candidate gain set and what it achieved.

    Attributes
    ----------
    name : str
        Label (``"rule"`` for the tuning rule's own gains).
    multipliers : dict
        Gain name -> factor applied to the rule's value.
    params : ControllerParams
        The gains.
    verdict : SampledVerdict or None
        Stability and margins of its sampled loop.
    manoeuvres : dict
        Step manoeuvre results.
    failed : list of str
        The criteria it does not meet (empty: accepted).
    rms_step_m : float
        RMS position error of the step manoeuvres (m).
    poles_z : ndarray or None
        Sampled closed-loop poles.
    margins : dict
        Plant-input loop margins by channel.
    """

    name: str
    multipliers: dict
    params: ControllerParams
    verdict: SampledVerdict | None = None
    manoeuvres: dict = field(default_factory=dict)
    failed: list = field(default_factory=list)
    rms_step_m: float = math.nan
    poles_z: np.ndarray | None = None
    margins: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed

    def to_dict(self) -> dict:
        """The candidate as a JSON-friendly dictionary.

        Returns
        -------
        dict
        """
        p = self.params
        return jsonable({
            "name": self.name, "multipliers": self.multipliers,
            "gains": {k: getattr(p, k) for k in ("k_p", "k_v", "k_q", "k_omega", "k_b",
                                                 "k_theta")},
            "verdict": None if self.verdict is None else self.verdict.to_dict(),
            "input_loops": self.margins, "manoeuvres": self.manoeuvres,
            "failed": self.failed, "meets_all": self.ok, "rms_step_m": self.rms_step_m})


@dataclass
class TuneResult:
    """Outcome of :func:`tune_vehicle`.

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle tuned.
    dt : float
        Sample period (s).
    rule : ControllerParams
        The tuning rule's gains (the search's start).
    candidates : list of Candidate
        Every candidate tried.
    best : Candidate or None
        The best accepted candidate.
    binding : str or None
        The criterion that rejected most candidates when none was accepted.
    """

    vehicle: Vehicle
    dt: float
    rule: ControllerParams
    candidates: list
    best: Candidate | None
    binding: str | None

    def to_dict(self) -> dict:
        """The result as a JSON-friendly dictionary (the report's content).

        Returns
        -------
        dict
        """
        counts = {c: sum(1 for k in self.candidates if c in k.failed) for c in CRITERIA}
        return jsonable({
            "vehicle": {"name": self.vehicle.name, "source": self.vehicle.source,
                        "tau_m": self.vehicle.tau_m},
            "dt": self.dt,
            "criteria": {"stable": "all sampled closed-loop poles |z| < 1 (actuator-aware "
                                   "linearization at hover, ZOH)",
                         "disk_gm": f"min balanced disk GM of the plant-input loops >= "
                                    f"{MIN_DISK_GM_DB:g} dB",
                         "delay_margin": f"min delay margin of the plant-input loops >= "
                                         f"{MIN_DELAY_SAMPLES:g} samples",
                         "rotor_limits": "per-rotor thrust commands inside [f_min, f_max] "
                                         "on " + ", ".join(MANOEUVRES),
                         "converged": f"the manoeuvres end within {_TRACK_TOL_M:g} m and "
                                      f"{math.degrees(_YAW_TOL):g} deg",
                         "ranking": "smallest RMS position error on step_1m"},
            "rule_gains": self.candidates[0].to_dict()["gains"],
            "chosen": None if self.best is None else self.best.to_dict(),
            "meets_all": self.best is not None, "binding_criterion": self.binding,
            "failed_counts": counts,
            "candidates": [c.to_dict() for c in self.candidates]})


def _grid(rule: ControllerParams, grid: str) -> list[tuple[str, dict, ControllerParams]]:
    g = GRIDS[grid]
    out = [("rule", {}, rule)]
    for kp, kv, kq, kw, kth in itertools.product(g["k_p"], g["k_v"], g["k_q"], g["k_omega"],
                                                 g["k_theta"]):
        mult = {"k_p": kp, "k_v": kv, "k_q": kq, "k_omega": kw, "k_theta": kth}
        prm = rule.replace(k_p=rule.k_p * kp, k_v=rule.k_v * kv, k_q=rule.k_q * kq,
                           k_b=rule.k_b * kq, k_omega=rule.k_omega * kw, k_theta=kth)
        out.append((f"c{len(out):02d}", mult, prm))
    return out


def _margins(cand: Candidate, plant, dt: float) -> None:
    """Criteria 1-3 on the candidate's actuator-aware sampled loop model."""
    cl = hover_closed_loop(params=cand.params, plant=plant)
    dmod = discretize_loop_model(loop_model(cl, trim_hover(cl)), dt)
    z = dmod.closed_loop_poles()
    cand.poles_z = z
    ms = {}
    if np.abs(z).max() < 1.0:
        ms = {ch: loop_margins(input_loop(dmod, ch), ch, "input") for ch in INPUT_CHANNELS}
    cand.verdict = verdict_of(z, ms, dt)
    if not cand.verdict.stable:
        cand.failed.append("stable")
        return
    cand.margins = {ch: {"disk_gm_db": m.disk.gm_db, "delay_margin_samples":
                         m.delay_margin_s / dt} for ch, m in ms.items()}
    if not cand.verdict.disk_gm_db >= MIN_DISK_GM_DB:
        cand.failed.append("disk_gm")
    if not cand.verdict.delay_margin_samples >= MIN_DELAY_SAMPLES:
        cand.failed.append("delay_margin")


def _manoeuvres(cand: Candidate, plant, dt: float) -> None:
    """Criteria 4, 5 and the ranking: the manoeuvre set on the nonlinear realistic plant."""
    rp = plant.rotorcraft_params
    inside = conv_all = True
    for name, (dp, dyaw, t_final) in MANOEUVRES.items():
        cl = hover_closed_loop(params=cand.params, plant=plant)
        hover = np.asarray(cl.trajectory.position, dtype=float)
        x13 = initial_state(p=hover + np.asarray(dp), yaw=dyaw)
        x0 = np.concatenate([x13, np.full(4, rp.hover_omega)])
        sim = simulate_sampled(cl, x0, t_final, dt=dt)
        f = sim.law[:, :4] @ rp.mixer.T
        tol = 1e-9 * rp.f_max
        sat = float(np.mean(np.any((f < rp.f_min - tol) | (f > rp.f_max + tol), axis=1)))
        err = np.linalg.norm(sim.x[:, 0:3] - sim.ref[:, 0:3], axis=1)
        yaw_err = abs(math.remainder(float(heading(sim.x[-1:, 6:10])[0]), 2.0 * math.pi))
        conv = bool(sim.completed and err[-1] < _TRACK_TOL_M and yaw_err < _YAW_TOL)
        rms = float(np.sqrt(np.mean(err ** 2))) if sim.completed else math.inf
        cand.manoeuvres[name] = {"saturated_fraction": sat, "f_cmd_min": float(f.min()),
                                 "f_cmd_max": float(f.max()), "converged": conv,
                                 "final_error_m": float(err[-1]), "rms_error_m": rms,
                                 "final_yaw_error_deg": math.degrees(yaw_err)}
        inside = inside and sat == 0.0
        conv_all = conv_all and conv
        if name == "step_1m":
            cand.rms_step_m = rms
    if not inside:
        cand.failed.append("rotor_limits")
    if not conv_all:
        cand.failed.append("converged")


def tune_vehicle(vehicle: str | Vehicle, dt: float = 0.01, grid: str = "full",
                 progress: Callable[[float], None] | None = None) -> TuneResult:
    """Derive gains for a vehicle (module docs: rule, grid, criteria, ranking).

    Parameters
    ----------
    vehicle : str, path or Vehicle
        Preset name or TOML file (:func:`mrpquad_ctrl.vehicles.load_vehicle`).
    dt : float
        Controller sample period (s).
    grid : {"small", "full"}
        Search grid (:data:`GRIDS`; 5 or 73 candidates including the rule's).
    progress : callable, optional
        Called with the number of candidates done.

    Returns
    -------
    TuneResult
        ``best`` the chosen candidate or None; ``binding`` the criterion that the most
        candidates failed (None when one meets all).

    Raises
    ------
    ParameterError
        The vehicle cannot be loaded or has no rotor model.
    """
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {tuple(GRIDS)}, got {grid!r}")
    v = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    plant = vehicle_plant(v)
    rule = ControllerParams.recommended(v.mass, v.inertia, v.tau_m)
    cands = []
    for k, (name, mult, prm) in enumerate(_grid(rule, grid)):
        c = Candidate(name, mult, prm)
        _margins(c, plant, dt)
        if c.ok:
            _manoeuvres(c, plant, dt)
        cands.append(c)
        if progress is not None:
            progress(k + 1)
    good = [c for c in cands if c.ok]
    best = min(good, key=lambda c: c.rms_step_m) if good else None
    binding = None
    if best is None:
        # the first criterion (in check order) failed by the candidates that got furthest
        binding = max(CRITERIA, key=lambda cr: (sum(1 for c in cands if cr in c.failed
                                                     and len(c.failed) == 1),
                                                -CRITERIA.index(cr)))
    return TuneResult(vehicle=v, dt=float(dt), rule=rule, candidates=cands, best=best,
                      binding=binding)
