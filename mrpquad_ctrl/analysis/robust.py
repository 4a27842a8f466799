"""Margins and stability of the sampled loop over a grid of plant uncertainty.

Each grid point is a plant whose mass and inertia are the controller's times a ratio (the
controller keeps its own model), with a vehicle also a rotor time constant ``tau_m``, and a
computation delay of 0 or 1 sample. At hover the point is analysed on the sampled map of
:mod:`.along_map`: its fixed point (the equilibrium of the 100 Hz loop, found by Newton's
method from the settled simulation or the tracking state; none exists when a mass error is
beyond what the law without integral action can hold, then the point counts as failed), the
one-sample Jacobians frozen into a discrete :class:`~.loops.LoopModel` (with the delay states
for a delayed point), its closed-loop poles and the plant-input loop margins
(:func:`~.margins.loop_margins`). Along a periodic reference the point is the spectral radius
of the Floquet multipliers (:func:`~.along.linearize_along`; slow: one orbit per point).

Points run in parallel in a process pool (fork where the platform has it, as the campaigns),
one process per core by default.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import MRPQuadError, ParameterError
from ..params import ControllerParams
from .common import INPUT_CHANNELS, jsonable

__all__ = ["ROBUST_PARAMETERS", "RobustGrid", "RobustPoint", "robust_grid"]

#: The uncertain parameters: mass and inertia ratios (plant / controller), rotor time
#: constant (s; vehicles only), computation delay (samples, 0 or 1).
ROBUST_PARAMETERS = ("mass_ratio", "inertia_ratio", "tau_m", "delay")


@dataclass(frozen=True)
class RobustPoint:
    """One grid point.

    Attributes
    ----------
    values : dict
        ``mass_ratio``, ``inertia_ratio``, ``tau_m`` (s or None), ``delay`` (samples).
    stable : bool
        The sampled loop is stable there (all poles, or multipliers, inside the unit circle).
    radius : float
        Spectral radius of the sampled closed loop per sample (hover), or of the monodromy
        (along a reference); NaN when the point has no equilibrium / orbit.
    disk_gm_db : float
        Smallest balanced disk gain margin over the plant-input loops (dB; hover; NaN when
        unstable or not computed).
    delay_margin_samples : float
        Smallest delay margin over the plant-input loops (samples; hover).
    note : str
        Why a point failed ("" otherwise).
    """

    values: dict
    stable: bool
    radius: float
    disk_gm_db: float
    delay_margin_samples: float
    note: str = ""

    def to_dict(self) -> dict:
        """JSON-ready form.

        Returns
        -------
        dict
        """
        return jsonable({**self.values, "stable": self.stable, "radius": self.radius,
                         "disk_gm_db": self.disk_gm_db,
                         "delay_margin_samples": self.delay_margin_samples, "note": self.note})


@dataclass(frozen=True)
class RobustGrid:
    """The grid and its results.

    Attributes
    ----------
    axes : dict
        Parameter name -> the grid values along it (only the parameters that vary have more
        than one).
    points : list of RobustPoint
        In ``itertools.product`` order of :attr:`axes`.
    reference : str
        ``"hover"`` or the reference's name.
    vehicle : str or None
    dt : float
    """

    axes: dict
    points: list
    reference: str
    vehicle: str | None
    dt: float

    def worst(self) -> RobustPoint:
        """The worst point: an unstable one with the largest radius if any, else the smallest
        disk gain margin (hover) or the largest radius (along a reference).

        Returns
        -------
        RobustPoint
        """
        bad = [p for p in self.points if not p.stable]
        if bad:
            return max(bad, key=lambda p: (-math.inf if math.isnan(p.radius) else p.radius))
        if any(math.isfinite(p.disk_gm_db) for p in self.points):
            return min(self.points, key=lambda p: p.disk_gm_db)
        return max(self.points, key=lambda p: p.radius)

    def worst_stable(self) -> RobustPoint | None:
        """The stable point with the smallest disk gain margin (hover) or the largest radius
        (along a reference); None if no point is stable.

        Returns
        -------
        RobustPoint or None
        """
        ok = [p for p in self.points if p.stable]
        if not ok:
            return None
        if any(math.isfinite(p.disk_gm_db) for p in ok):
            return min(ok, key=lambda p: p.disk_gm_db)
        return max(ok, key=lambda p: p.radius)

    def map(self, x: str, y: str, field: str = "disk_gm_db") -> tuple[np.ndarray, ...]:
        """Worst value of ``field`` over the other parameters on the ``x, y`` plane.

        Parameters
        ----------
        x, y : str
            Two varying parameters (:attr:`axes`).
        field : {"disk_gm_db", "radius", "delay_margin_samples"}
            The value mapped (the worst: smallest margin, largest radius; unstable points
            count as a margin of -inf).

        Returns
        -------
        xs, ys : ndarray
            The axes' values.
        Z : (len(ys), len(xs)) ndarray
        """
        xs, ys = np.asarray(self.axes[x], float), np.asarray(self.axes[y], float)
        big = field == "radius"
        Z = np.full((ys.size, xs.size), -np.inf if big else np.inf)
        for p in self.points:
            i = int(np.argmin(np.abs(ys - p.values[y])))
            j = int(np.argmin(np.abs(xs - p.values[x])))
            v = getattr(p, field)
            if field != "radius" and (not p.stable or math.isnan(v)):
                v = -np.inf
            if big and math.isnan(v):
                v = np.inf
            Z[i, j] = max(Z[i, j], v) if big else min(Z[i, j], v)
        return xs, ys, Z

    def to_dict(self) -> dict:
        """JSON-ready form: axes, points, worst point.

        Returns
        -------
        dict
        """
        return jsonable({"reference": self.reference, "vehicle": self.vehicle, "dt": self.dt,
                         "axes": self.axes, "points": [p.to_dict() for p in self.points],
                         "worst": self.worst().to_dict(),
                         "worst_stable": None if self.worst_stable() is None
                         else self.worst_stable().to_dict(),
                         "stable_fraction": sum(p.stable for p in self.points)
                         / len(self.points)})


def _plant(params: ControllerParams, vehicle, mass_ratio, inertia_ratio, tau_m):
    if vehicle is None:
        from mrpquad_models import quadrotor_iosys

        return quadrotor_iosys(m=params.m * mass_ratio, J=params.J * inertia_ratio,
                               g=params.g, name="plant")
    from ..vehicles import load_vehicle
    from .actuator import vehicle_plant

    v = load_vehicle(vehicle)
    over = {"mass": v.mass * mass_ratio, "J": np.asarray(v.inertia_matrix) * inertia_ratio}
    if tau_m is not None:
        over["tau_m"] = tau_m
    return vehicle_plant(v, **over)


def _delayed(model):
    """The frozen discrete loop model with a one-sample delay on every plant input."""
    from dataclasses import replace

    A, B, C = model.A, model.B, model.C
    n, m = A.shape[0], B.shape[1]
    A2 = np.zeros((n + m, n + m))
    A2[:n, :n], A2[:n, n:] = A, B
    B2 = np.zeros((n + m, m))
    B2[n:] = np.eye(m)
    return replace(model, A=A2, B=B2, C=np.hstack([C, np.zeros((C.shape[0], m))]), delay=1)


def _hover_point(params, vehicle, dt, substeps, vals) -> RobustPoint:
    from ..iosys import closed_loop_iosys
    from ..law import active_states
    from ..trajectory import Hover
    from .along_map import SampledMap
    from .along_margins import frozen_model
    from .along_orbit import find_orbit
    from .loops import input_loop
    from .margins import loop_margins
    from .trim import extra_state_names

    plant = _plant(params, vehicle, vals["mass_ratio"], vals["inertia_ratio"], vals["tau_m"])
    ref = Hover(position=(0.0, 0.0, 1.0), M_p=params.M_p, M_v=params.M_v, g=params.g)
    cl = closed_loop_iosys(ref, params, plant=plant)
    smap = SampledMap(cl, dt, substeps, tuple(int(i) for i in active_states(params)))
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, jac, _, _, _ = find_orbit(smap, 1, 5.0, lambda msg: None)
    except MRPQuadError as exc:
        why = str(exc).replace("the periodic orbit was not found", "Newton's method failed")
        return RobustPoint(vals, False, math.nan, math.nan, math.nan,
                           f"no equilibrium of the sampled loop ({why})")
    model = frozen_model(jac, 0, dt, extra_state_names(plant), smap.zi, float(params.tau_c))
    if vals["delay"]:
        model = _delayed(model)
    A_X, B_X, C_u = model.augmented()
    radius = float(np.abs(np.linalg.eigvals(A_X + B_X @ C_u)).max())
    gm, dm = math.inf, math.inf
    if radius < 1.0:
        for ch in INPUT_CHANNELS:
            m = loop_margins(input_loop(model, ch), ch, "input")
            gm = min(gm, m.disk_gm_db)
            dm = min(dm, m.delay_margin_samples)
    else:
        gm = dm = math.nan
    return RobustPoint(vals, radius < 1.0, radius, gm, dm)


def _along_point(trajectory, params, vehicle, dt, substeps, vals) -> RobustPoint:
    import warnings

    from .along import linearize_along

    if vals["delay"]:
        raise ParameterError("a computation delay is analysed at hover only")
    plant = _plant(params, vehicle, vals["mass_ratio"], vals["inertia_ratio"], vals["tau_m"])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lin = linearize_along(trajectory, params, dt, substeps, plant=plant)
    except MRPQuadError as exc:
        return RobustPoint(vals, False, math.nan, math.nan, math.nan, f"no orbit: {exc}")
    lg = float(lin.log_multipliers()[0].real)
    return RobustPoint(vals, lg < 0.0, math.exp(min(lg, 709.0)), math.nan, math.nan)


def _evaluate(job):
    kind, trajectory, params, vehicle, dt, substeps, vals = job
    if kind == "hover":
        return _hover_point(params, vehicle, dt, substeps, vals)
    return _along_point(trajectory, params, vehicle, dt, substeps, vals)


#: Most points of a robust grid (the product over its axes).
MAX_GRID_POINTS = 100_000


def _axis(name: str, spec, allowed: tuple[float, float]) -> list[float]:
    """Grid values of one parameter: a number, or ``(lo, hi, n)``."""
    if spec is None:
        return []
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        vals = [float(spec)]
    else:
        try:
            lo, hi, n = spec
            lo, hi, n = float(lo), float(hi), int(n)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} must be a number or (lo, hi, n), got {spec!r}") \
                from None
        if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
            raise ParameterError(f"{name} = {spec!r}: need finite lo <= hi and n >= 1")
        if n > MAX_GRID_POINTS:
            raise ParameterError(f"{name} = {spec!r}: n = {n} points, more than the grid's "
                                 f"{MAX_GRID_POINTS} in all")
        vals = list(np.linspace(lo, hi, n)) if n > 1 else [lo]
    bad = [v for v in vals if not allowed[0] <= v <= allowed[1]]
    if bad:
        raise ParameterError(f"{name} values must lie in [{allowed[0]:g}, {allowed[1]:g}], "
                             f"got {bad[0]:g}")
    return [float(v) for v in vals]


def robust_grid(params: ControllerParams | None = None, vehicle: str | None = None, *,
                gains: str = "vehicle", mass_ratio=(0.7, 1.3, 5), inertia_ratio=(0.7, 1.3, 5),
                tau_m=None, delay=(0,), trajectory=None, dt: float = 0.01, substeps: int = 10,
                workers: int | None = None, progress=None) -> RobustGrid:
    """Stability and margins of the sampled loop over a grid of plant uncertainty.

    Parameters
    ----------
    params : ControllerParams, optional
        The controller (it keeps its own ``m``, ``J``); default the paper's, with ``vehicle``
        the preset's ``gains``.
    vehicle : str, optional
        A vehicle preset or file: its realistic plant (rotor lag, mixer) is the plant.
    gains : {"vehicle", "paper"}
        With ``vehicle`` and no ``params``.
    mass_ratio, inertia_ratio : float or (lo, hi, n)
        Plant mass and inertia over the controller's (all axes scaled together).
    tau_m : float or (lo, hi, n), optional
        Rotor time constant (s); vehicles only (default: the vehicle's).
    delay : sequence of {0, 1}
        Computation delays (samples) to analyse (hover only).
    trajectory : Trajectory or str, optional
        A periodic reference: the points are the Floquet spectral radius of its orbit
        (:func:`~.along.linearize_along`) instead of the hover loop.
    dt : float
        Sample period (s).
    substeps : int
        Plant RK4 steps per sample.
    workers : int, optional
        Processes (default: one per core; 1 runs in this process).
    progress : callable, optional
        Called with the number of points done.

    Returns
    -------
    RobustGrid

    Raises
    ------
    ParameterError
        A range outside its accepted interval (ratios in [0.1, 10], ``tau_m`` in
        (0, 1] s), ``tau_m`` without a vehicle, a delay other than 0 or 1, a delay along a
        reference, or more than 100 000 points.
    """
    from .actuator import controller_for

    if params is None:
        params = controller_for(vehicle, gains) if vehicle is not None else ControllerParams()
    if tau_m is not None and vehicle is None:
        raise ParameterError("tau_m (the rotor time constant) needs a vehicle: the rigid "
                             "body has no rotors")
    delays = sorted({int(d) for d in delay})
    if not delays or any(d not in (0, 1) for d in delays):
        raise ParameterError(f"delay must be a subset of (0, 1) samples, got {delay!r}")
    if trajectory is not None and delays != [0]:
        raise ParameterError("a computation delay is analysed at hover only; drop delay or "
                             "the trajectory")
    axes = {"mass_ratio": _axis("mass_ratio", mass_ratio, (0.1, 10.0)),
            "inertia_ratio": _axis("inertia_ratio", inertia_ratio, (0.1, 10.0)),
            "tau_m": _axis("tau_m", tau_m, (1e-6, 1.0)) or [None],
            "delay": [float(d) for d in delays]}
    size = math.prod(len(v) for v in axes.values())
    if size > MAX_GRID_POINTS:
        raise ParameterError(f"the grid has {size} points, more than {MAX_GRID_POINTS}: use "
                             f"fewer points per axis")
    combos = list(itertools.product(*axes.values()))
    kind = "hover" if trajectory is None else "along"
    jobs = [(kind, trajectory, params, vehicle, float(dt), int(substeps),
             dict(zip(axes, c))) for c in combos]
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    points = _run_jobs(jobs, max(1, min(workers, len(jobs))), progress)
    ref = "hover" if trajectory is None else getattr(trajectory, "name", str(trajectory))
    return RobustGrid(axes, points, ref, vehicle, float(dt))


def _run_jobs(jobs, workers: int, progress):
    if workers == 1:
        out = []
        for j in jobs:
            out.append(_evaluate(j))
            if progress is not None:
                progress(len(out))
        return out
    from ..campaigns.campaign import _process_pool

    with _process_pool(workers) as pool:
        out = []
        for p in pool.map(_evaluate, jobs, chunksize=max(1, len(jobs) // (4 * workers))):
            out.append(p)
            if progress is not None:
                progress(len(out))
    return out
