"""Margin-constrained gain tuning: tracking error against robustness, a Pareto front.

:func:`tune_vehicle` starts from the tuning rule (:meth:`ControllerParams.recommended
<mrpquad_ctrl.params.ControllerParams.recommended>` with the vehicle's drag feed-forward:
what :meth:`~mrpquad_ctrl.params.ControllerParams.for_vehicle` gives without stored gains)
and evaluates every candidate of a grid (:mod:`mrpquad_ctrl.tune_grids`) in this order:

1. **Margins** -- the actuator-aware sampled linearization at hover (realistic plant with
   rotor lag and mixer, ZOH at ``dt``; the loop ``mrpquad linearize --vehicle`` analyses):
   every pole inside the unit circle, then the multi-loop disk margin at the plant input
   (all four commands ``T, tau`` perturbed at once) at least :data:`INPUT_BAR`, the smallest
   delay margin of the sixteen single loops (plant inputs and outputs) at least
   :data:`MIN_DELAY_SAMPLES` (the linearization verdict's floor: a faster attitude loop buys
   output margin with delay margin, and this keeps the trade honest), and the multi-loop
   disk margin at the plant output (all twelve measured states at once). The search
   computes these on a frequency grid of ``omega_points`` points (the chosen point is
   re-checked on the linearization's own grid, below).
2. **Flights** -- candidates that meet the input bar and the delay floor fly the scenario set
   (:data:`~.tune_flights.SCENARIOS`: circles at 0.2 and 0.35 Hz, a hover step, a 3 m/s
   wind) on the realistic plant; ``lee_se3`` flies the same cases on the same plant once.
   A candidate *flies* when every run completes, the step ends within 5 cm, and from the
   scenario library's hover start (1.6 m and 90 deg of yaw off,
   :func:`~.tune_flights.fly_big_start`) the rotor commands clip on at most
   :data:`MAX_BIG_START_SATURATION` of the first 3 s (a stiff attitude loop buys margin and
   asks for torque the rotors cannot give in a large transient).
3. **Score** -- the mean over the scenarios of the error ratio mrpquad / lee_se3 (< 1: better
   than the baseline on average; each scenario weighs the same whatever its size in metres).
4. **Global recovery** -- candidates that meet every margin bar (output bar included) and fly
   are flown on ``global_runs`` seeded starts of the library's ``global_<vehicle>``
   (:mod:`.tune_global`: any attitude, ``|v| <= 5 m/s``, ``|omega| <= 10 rad/s``, 20 s on
   the realistic plant) and must recover every one (the campaign's success: within 5 cm and
   5 deg at the end); the median settling time and the 99th percentile of the excursion are
   reported beside the score. The rule's gains and ``lee_se3`` fly the same starts once, for
   the report. ``global_runs = 0`` skips this step.

Among the candidates that meet the input bar and the delay floor, fly and (where flown)
recover globally, the **Pareto front** is the set not dominated in (score, output disk gain
margin) (:func:`~.pareto.pareto_front`). The **chosen
point** is the lowest score among those that also meet :data:`OUTPUT_BAR` (what the paper's
gains give on the paper's body with ideal actuators); it is then re-checked by
:func:`~.actuator.analyze_vehicle_hover` (``mrpquad linearize --vehicle``'s analysis, its own
frequency grid), and the next best is taken if the re-check disagrees. When no candidate meets
the output bar, the front shows how close the grid gets, and the chosen point is the one with
the largest output margin (``meets_constraints`` False).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import MRPQuadError
from ..params import ControllerParams
from ..tune_grids import AXES, GRIDS, grid_size
from ..vehicles import Vehicle, load_vehicle
from .actuator import analyze_vehicle_hover, vehicle_plant
from .common import jsonable
from .loops import discretize_loop_model, input_loop_mimo, loop_model, output_loop_mimo
from .margins import all_loop_margins, multiloop_disk_margin
from .pareto import pareto_front
from .trim import hover_closed_loop, trim_hover
from .tune_flights import SCENARIOS, fly, fly_big_start
from .tune_global import GLOBAL_RUNS, GLOBAL_SEED, GlobalRecovery, fly_global
from .verdict import (
    DEFAULT_MIN_DELAY_SAMPLES,
    DEFAULT_MIN_DISK_GM_DB,
    DEFAULT_MIN_DISK_PM_DEG,
    MarginThresholds,
)

__all__ = ["AXES", "GRIDS", "INPUT_BAR", "MIN_DELAY_SAMPLES", "OUTPUT_BAR", "Candidate", "TuneResult", "grid_size",
           "rule_params", "tune_vehicle"]

#: Multi-loop disk margin floor at the plant input, (dB, deg): the linearization verdict's
#: defaults (:mod:`.verdict`), one source.
INPUT_BAR = (DEFAULT_MIN_DISK_GM_DB, DEFAULT_MIN_DISK_PM_DEG)
#: Multi-loop disk margin floor at the plant output, (dB, deg): the paper's gains on the
#: paper's body with ideal actuators, sampled at 100 Hz (3.5 dB / 22 deg).
OUTPUT_BAR = (3.5, 22.0)
#: Smallest single-loop delay margin (samples of dt): the linearization verdict's default.
MIN_DELAY_SAMPLES = DEFAULT_MIN_DELAY_SAMPLES
#: A candidate flies when the hover step ends within this distance (m).
STEP_TOL_M = 0.05
#: ... and when its rotor commands clip on at most this share of the big start's samples.
MAX_BIG_START_SATURATION = 0.1
#: Points of the search's frequency grid (log-spaced to the Nyquist frequency).
OMEGA_POINTS = 241


def rule_params(vehicle: Vehicle) -> ControllerParams:
    """The tuning rule's gains for a vehicle, stored gains ignored (the search's start).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.

    Returns
    -------
    ControllerParams
        :meth:`ControllerParams.recommended` with the vehicle's mass, inertia, rotor lag and
        drag feed-forward.
    """
    return ControllerParams.recommended(vehicle.mass, vehicle.inertia, vehicle.tau_m,
                                        **vehicle.drag_feedforward)


def _meets(gm: float, pm: float, bar: tuple[float, float]) -> bool:
    return bool(math.isfinite(pm) and gm >= bar[0] and pm >= bar[1])


@dataclass
class Candidate:
    """One candidate gain set and what it achieved.

    Attributes
    ----------
    name : str
        ``"rule"`` for the tuning rule's own gains, else ``"c001"``, ...
    multipliers : dict
        Axis -> value (:data:`~mrpquad_ctrl.tune_grids.AXES`); empty for the rule.
    params : ControllerParams or None
        The gains (None when the grid point is not a valid parameter set).
    input_disk : tuple
        Multi-loop disk margin at the plant input, ``(gm_db, pm_deg)`` (nan: not computed).
    output_disk : tuple
        Same at the plant output.
    max_abs_z : float
        Largest sampled closed-loop pole magnitude.
    delay_margin : tuple
        Smallest single-loop delay margin ``(samples, channel)`` (nan: not computed).
    flights : dict
        Scenario -> :class:`~.tune_flights.Flight`.
    ratios : dict
        Scenario -> error ratio to lee_se3.
    score : float
        Mean of ``ratios`` (inf when not flown or failed).
    failed : list of str
        Failed checks: ``invalid``, ``trim``, ``unstable``, ``input_margin``,
        ``delay_margin``, ``flight``, ``rotor_limits``, ``output_margin``, ``global``
        (a global start not recovered), ``recheck``.
    note : str
        Why it is invalid or could not be trimmed.
    on_front : bool
        On the Pareto front.
    global_recovery : GlobalRecovery or None
        The global campaign of step 4 (None: not flown).
    """

    name: str
    multipliers: dict
    params: ControllerParams | None
    input_disk: tuple = (math.nan, math.nan)
    output_disk: tuple = (math.nan, math.nan)
    max_abs_z: float = math.nan
    delay_margin: tuple = (math.nan, "")
    flights: dict = field(default_factory=dict)
    ratios: dict = field(default_factory=dict)
    score: float = math.inf
    failed: list = field(default_factory=list)
    note: str = ""
    on_front: bool = False
    global_recovery: GlobalRecovery | None = None

    @property
    def eligible(self) -> bool:
        """Meets the input bar and the delay floor, flies and (where flown) recovers
        globally (may be on the front)."""
        return not (set(self.failed) - {"output_margin", "recheck"})

    @property
    def feasible(self) -> bool:
        """Meets every constraint (input and output bars, delay floor, flies, global
        recovery, re-check)."""
        return not self.failed

    def gains(self) -> dict:
        """The searched gains.

        Returns
        -------
        dict
            ``k_p, k_v, c_v, k_q, k_b, k_omega, k_theta, k_i`` (empty when invalid).
        """
        if self.params is None:
            return {}
        return {k: getattr(self.params, k) for k in ("k_p", "k_v", "c_v", "k_q", "k_b",
                                                     "k_omega", "k_theta", "k_i")}

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            Name, multipliers, gains, margins, flights, ratios, score, global recovery,
            failed, front flag.
        """
        return jsonable({
            "name": self.name, "multipliers": self.multipliers, "gains": self.gains(),
            "input_disk_gm_db": self.input_disk[0], "input_disk_pm_deg": self.input_disk[1],
            "output_disk_gm_db": self.output_disk[0],
            "output_disk_pm_deg": self.output_disk[1], "max_abs_z": self.max_abs_z,
            "delay_margin_samples": self.delay_margin[0],
            "delay_margin_channel": self.delay_margin[1],
            "flights": {k: f.to_dict() for k, f in self.flights.items()},
            "ratios": self.ratios, "score": self.score,
            "global_recovery": (None if self.global_recovery is None
                                else self.global_recovery.to_dict()),
            "failed": self.failed,
            "note": self.note, "on_front": self.on_front, "feasible": self.feasible})


@dataclass
class TuneResult:
    """Outcome of :func:`tune_vehicle`.

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle tuned.
    dt : float
        Sample period (s).
    grid : str
        The grid's name.
    candidates : list of Candidate
        Every candidate, the rule's first.
    front : list of int
        Indices (into ``candidates``) of the Pareto front, by increasing score.
    chosen : Candidate or None
        The chosen point (None when no candidate is eligible).
    meets_constraints : bool
        The chosen point meets every constraint.
    baseline : dict
        Scenario -> lee_se3's :class:`~.tune_flights.Flight`.
    recheck : dict
        Margins of the chosen point from the linearization (``mrpquad linearize``'s
        analysis) and its margin verdict, and lee_se3's on the same plant.
    global_runs : int
        Runs of the global campaign (0: not flown).
    global_baseline : dict
        ``"rule"`` and ``"lee_se3"`` -> :class:`~.tune_global.GlobalRecovery` on the same
        starts (empty when ``global_runs`` is 0).
    """

    vehicle: Vehicle
    dt: float
    grid: str
    candidates: list
    front: list
    chosen: Candidate | None
    meets_constraints: bool
    baseline: dict
    recheck: dict = field(default_factory=dict)
    global_runs: int = 0
    global_baseline: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The result as a JSON-friendly dictionary (the report's content).

        Returns
        -------
        dict
            Vehicle, constraints, baseline, chosen point, front and every candidate.
        """
        counts = {}
        for c in self.candidates:
            for f in c.failed:
                counts[f] = counts.get(f, 0) + 1
        return jsonable({
            "vehicle": {"name": self.vehicle.name, "source": self.vehicle.source,
                        "tau_m": self.vehicle.tau_m},
            "dt": self.dt, "grid": {"name": self.grid, **GRIDS[self.grid]},
            "n_candidates": len(self.candidates),
            "constraints": {"input_multiloop_disk": {"gm_db": INPUT_BAR[0],
                                                     "pm_deg": INPUT_BAR[1]},
                            "output_multiloop_disk": {"gm_db": OUTPUT_BAR[0],
                                                      "pm_deg": OUTPUT_BAR[1]},
                            "single_loop_delay_margin_samples": MIN_DELAY_SAMPLES,
                            "flies": f"every scenario completes, the hover step ends within "
                                     f"{STEP_TOL_M:g} m, and from 1.6 m and 90 deg of yaw "
                                     f"off the rotors clip on at most "
                                     f"{100 * MAX_BIG_START_SATURATION:g} % of 3 s",
                            "global_recovery": (
                                f"every one of {self.global_runs} global starts (seed "
                                f"{GLOBAL_SEED}) recovered" if self.global_runs else
                                "not checked (global_runs = 0)")},
            "global_runs": self.global_runs,
            "global_baseline": {k: g.to_dict() for k, g in self.global_baseline.items()},
            "scenarios": {k: d for k, (_, d) in SCENARIOS.items()},
            "score": "mean over the scenarios of the error ratio mrpquad / lee_se3",
            "baseline_lee_se3": {k: f.to_dict() for k, f in self.baseline.items()},
            "chosen": None if self.chosen is None else self.chosen.to_dict(),
            "meets_constraints": self.meets_constraints,
            "front": [self.candidates[i].name for i in self.front],
            "failed_counts": counts, "recheck": self.recheck,
            "candidates": [c.to_dict() for c in self.candidates]})


def _candidates(rule: ControllerParams, grid: str) -> list[Candidate]:
    """The rule, then every grid point (invalid parameter sets kept, marked)."""
    g = GRIDS[grid]
    out = [Candidate("rule", {}, rule)]
    for vals in itertools.product(*(g[a] for a in AXES)):
        mult = dict(zip(AXES, vals))
        k_p, k_v = rule.k_p * mult["k_p"], rule.k_v * mult["k_v"]
        name = f"c{len(out):03d}"
        try:
            prm = rule.replace(k_p=k_p, k_v=k_v, c_v=mult["c_v"], k_q=rule.k_q * mult["k_q"],
                               k_b=rule.k_b * mult["k_q"],
                               k_omega=rule.k_omega * mult["k_omega"],
                               k_theta=mult["k_theta"], k_i=mult["share"] * k_p * (k_p + k_v))
        except MRPQuadError as exc:
            c = Candidate(name, mult, None, failed=["invalid"], note=str(exc))
        else:
            c = Candidate(name, mult, prm)
        out.append(c)
    return out


def _omega(dt: float, n: int) -> np.ndarray:
    return np.append(np.logspace(-3, math.log10(0.999 * math.pi / dt), n), math.pi / dt)


def _min_delay(margins: dict, dt: float) -> tuple[float, str]:
    """Smallest single-loop delay margin (samples) and its channel, as the verdict counts it
    (:func:`~.verdict.margin_verdict`); a loop without one (nan) counts as 0."""
    def samples(m) -> float:
        d = m.delay_margin_samples if m.delay_margin_samples is not None else \
            m.delay_margin_s / dt
        return 0.0 if math.isnan(d) or not m.closed_loop_stable else float(d)
    return min((samples(m), ch) for ch, m in margins.items())


def _margins(c: Candidate, plant, dt: float, omega: np.ndarray) -> None:
    """Step 1 of the module docs on the candidate's sampled loop."""
    try:
        cl = hover_closed_loop(params=c.params, plant=plant)
        dmod = discretize_loop_model(loop_model(cl, trim_hover(cl)), dt)
    except MRPQuadError as exc:
        c.failed.append("trim")
        c.note = str(exc)
        return
    c.max_abs_z = float(np.abs(dmod.closed_loop_poles()).max())
    if not c.max_abs_z < 1.0:
        c.failed.append("unstable")
        return
    dm = multiloop_disk_margin(input_loop_mimo(dmod), omega)
    c.input_disk = (dm.gm_db, dm.pm_deg)
    if not _meets(dm.gm_db, dm.pm_deg, INPUT_BAR):
        c.failed.append("input_margin")
        return
    loops = all_loop_margins(dmod, omega, outputs=True)
    c.delay_margin = _min_delay(loops, dt)
    if not c.delay_margin[0] >= MIN_DELAY_SAMPLES:
        c.failed.append("delay_margin")
        return
    dm = multiloop_disk_margin(output_loop_mimo(dmod), omega)
    c.output_disk = (dm.gm_db, dm.pm_deg)


def _flights(c: Candidate, v: Vehicle, dt: float, baseline: dict) -> None:
    """Steps 2 and 3 of the module docs."""
    for name in SCENARIOS:
        c.flights[name] = fly(v, c.params, name, dt=dt)
    ok = all(f.completed for f in c.flights.values()) and \
        c.flights["hover_step"].final_error_m < STEP_TOL_M
    if not ok:
        c.failed.append("flight")
        return
    c.ratios = {k: f.error_m / baseline[k].error_m for k, f in c.flights.items()}
    c.flights["big_start"] = bs = fly_big_start(v, c.params, dt=dt)
    if not (bs.completed and bs.saturated_fraction <= MAX_BIG_START_SATURATION):
        c.failed.append("rotor_limits")
        c.ratios = {}
        return
    c.score = float(np.mean(list(c.ratios.values())))


def _global(c: Candidate, v: Vehicle, dt: float, runs: int) -> None:
    """Step 4 of the module docs."""
    try:
        c.global_recovery = fly_global(v, c.params, runs, dt=dt)["mrp_hybrid"]
    except MRPQuadError as exc:  # e.g. the scenario refuses the gains (Assumption 1)
        c.failed.append("global")
        c.note = f"global campaign: {exc}"
        return
    if not c.global_recovery.recovers:
        c.failed.append("global")


def _recheck(v: Vehicle, prm: ControllerParams | None, dt: float,
             controller: str = "mrp_hybrid") -> dict:
    """Multi-loop margins and verdict from the linearization (its own frequency grid)."""
    res = analyze_vehicle_hover(v, params=prm, dt=dt, continuous=False, outputs=True,
                                multiloop=True, check_jacobian=False, controller=controller,
                                thresholds=MarginThresholds(min_output_disk_gm_db=OUTPUT_BAR[0],
                                                            min_output_disk_pm_deg=OUTPUT_BAR[1]))
    ml = res.sampled.multiloop
    dm = _min_delay(res.sampled.margins, dt)
    return {"input_disk_gm_db": ml["input"].gm_db, "input_disk_pm_deg": ml["input"].pm_deg,
            "delay_margin_samples": dm[0], "delay_margin_channel": dm[1],
            "output_disk_gm_db": ml["output"].gm_db, "output_disk_pm_deg": ml["output"].pm_deg,
            "verdict": res.verdict.summary(), "verdict_warnings": res.verdict.warnings()}


def tune_vehicle(vehicle: str | Vehicle, dt: float = 0.01, grid: str = "full",
                 progress: Callable[[float], None] | None = None,
                 omega_points: int = OMEGA_POINTS, recheck_baseline: bool = True,
                 global_runs: int = GLOBAL_RUNS) -> TuneResult:
    """Search a grid for gains that track best under the margin constraints (module docs).

    Parameters
    ----------
    vehicle : str, path or Vehicle
        Preset name or TOML file (:func:`mrpquad_ctrl.vehicles.load_vehicle`).
    dt : float
        Controller sample period (s).
    grid : {"tiny", "coarse", "full"}
        Search grid (:data:`~mrpquad_ctrl.tune_grids.GRIDS`; :func:`grid_size` candidates).
    progress : callable, optional
        Called with the number of candidates done.
    omega_points : int
        Points of the search's frequency grid for the multi-loop disk margins.
    recheck_baseline : bool
        Also linearize lee_se3 on the same plant for the report's side-by-side margins.
    global_runs : int
        Runs of the global campaign of step 4 (0: skipped).

    Returns
    -------
    TuneResult
        Every candidate, the front, the chosen point and its re-check.

    Raises
    ------
    ValueError
        Unknown grid, or ``global_runs`` not an integer >= 0.
    ParameterError
        The vehicle cannot be loaded or has no rotor model.
    """
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {tuple(GRIDS)}, got {grid!r}")
    if isinstance(global_runs, bool) or not isinstance(global_runs, (int, np.integer)) or \
            global_runs < 0:
        raise ValueError(f"global_runs must be an integer >= 0, got {global_runs!r}")
    v = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    plant = vehicle_plant(v)
    rule = rule_params(v)
    baseline = {k: fly(v, rule, k, controller="lee_se3", dt=dt) for k in SCENARIOS}
    om = _omega(dt, omega_points)
    cands = _candidates(rule, grid)
    for k, c in enumerate(cands):
        if c.params is not None:
            _margins(c, plant, dt, om)
            if not c.failed:
                _flights(c, v, dt, baseline)
            if not c.failed and not _meets(*c.output_disk, OUTPUT_BAR):
                c.failed.append("output_margin")
            if not c.failed and global_runs:
                _global(c, v, dt, int(global_runs))
        if progress is not None:
            progress(k + 1)
    elig = [i for i, c in enumerate(cands) if c.eligible]
    front = [elig[j] for j in pareto_front([cands[i].score for i in elig],
                                           [cands[i].output_disk[0] for i in elig])]
    for i in front:
        cands[i].on_front = True
    chosen, recheck = None, {}
    for c in sorted((cands[i] for i in elig if cands[i].feasible), key=lambda c: c.score):
        recheck = _recheck(v, c.params, dt)
        if _meets(recheck["input_disk_gm_db"], recheck["input_disk_pm_deg"], INPUT_BAR) and \
                _meets(recheck["output_disk_gm_db"], recheck["output_disk_pm_deg"],
                       OUTPUT_BAR) and recheck["delay_margin_samples"] >= MIN_DELAY_SAMPLES:
            chosen = c
            break
        c.failed.append("recheck")
    meets = chosen is not None
    if chosen is None and elig:
        chosen = max((cands[i] for i in elig), key=lambda c: c.output_disk[0])
        recheck = _recheck(v, chosen.params, dt)
    if recheck_baseline:
        recheck = {"mrp_hybrid": recheck,
                   "lee_se3": _recheck(v, rule, dt, controller="lee_se3")}
    else:
        recheck = {"mrp_hybrid": recheck}
    gbase = {}
    if global_runs:
        own = cands[0].global_recovery  # the rule flown in step 4 already: the same starts
        gr = fly_global(v, rule, int(global_runs), dt=dt,
                        controllers=("lee_se3",) if own else ("mrp_hybrid", "lee_se3"))
        gbase = {"rule": own or gr["mrp_hybrid"], "lee_se3": gr["lee_se3"]}
    return TuneResult(vehicle=v, dt=float(dt), grid=grid, candidates=cands, front=front,
                      chosen=chosen, meets_constraints=meets, baseline=baseline,
                      recheck=jsonable(recheck), global_runs=int(global_runs),
                      global_baseline=gbase)
