"""Global recovery of a gain set: a short seeded campaign of the library's global starts on the
vehicle's realistic plant (``mrpquad tune``'s last constraint).

:func:`global_scenario` resolves the library scenario ``global_<vehicle>`` (uniform attitude on
SO(3), ``|v| <= 5 m/s``, ``|omega| <= 10 rad/s``, hover at (0, 0, 1) m, 20 s) with the candidate's
gains (:func:`~mrpquad_ctrl.scenarios.get_scenario` with ``params``: the same starts for every
gain set of a seed). A vehicle read from a file of its own flies the same distribution on its
own plant (the scenario's plant replaced by ``realistic:<file>``). :func:`fly_global` runs it
(:func:`~mrpquad_ctrl.campaigns.campaign.run_campaign`) and condenses the per-run metrics
(:mod:`~mrpquad_ctrl.campaigns.metrics`: success = reached the end within 5 cm and 5 deg).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import ControllerParams
from ..scenarios import Scenario, get_scenario, scenario_names
from ..vehicles import Vehicle, list_vehicles

__all__ = ["GLOBAL_RUNS", "GLOBAL_SEED", "GlobalRecovery", "fly_global", "global_scenario"]

#: Default runs of the global campaign per candidate (``mrpquad tune --global-runs``).
GLOBAL_RUNS = 200
#: Seed of the campaign (the same starts for every candidate, the rule and lee_se3).
GLOBAL_SEED = 0
#: The distribution flown by a vehicle whose own ``global_<name>`` the library lacks.
FALLBACK = "global_crazyflie"


@dataclass(frozen=True)
class GlobalRecovery:
    """Outcome of a global campaign for one controller and gain set.

    Attributes
    ----------
    scenario : str
        The library scenario flown.
    runs : int
        Runs flown.
    seed : int
        Campaign seed.
    success_rate : float
        Share of successful runs (0..1).
    failures : int
        Runs that did not succeed.
    incomplete : int
        Of those, runs that did not reach the end (diverged or stopped); the others ended
        farther than 5 cm or 5 deg off (too slow).
    settle_median_s : float
        Median settling time (5 cm) over the runs that settled (nan: none did).
    excursion_q99_m : float
        99th percentile over the runs of the largest position error (m; linear interpolation,
        as ``mrpquad sweep``'s summary); a run that did not complete counts as inf (then the
        next order statistic is taken: inf when such a run is in the top 1 %).
    """

    scenario: str
    runs: int
    seed: int
    success_rate: float
    failures: int
    incomplete: int
    settle_median_s: float
    excursion_q99_m: float

    @property
    def recovers(self) -> bool:
        """Every run succeeded."""
        return self.failures == 0

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            The fields by name and ``recovers`` (nan and inf become None).
        """
        d = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in self.__dict__.items()}
        d["recovers"] = self.recovers
        return d


def global_scenario(vehicle: Vehicle, params: ControllerParams) -> Scenario:
    """The global-start scenario of a vehicle, flown with ``params``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (a preset, or a file: then its own plant).
    params : ControllerParams
        The gains to fly.

    Returns
    -------
    Scenario
        ``global_<name>`` of the library (or :data:`FALLBACK`'s distribution on the
        vehicle's own plant).
    """
    name = f"global_{vehicle.name}"
    preset = vehicle.name in list_vehicles() and vehicle.source.startswith("vehicle_data/")
    sc = get_scenario(name if name in scenario_names() else FALLBACK, params)
    if not preset:
        sc = dataclasses.replace(sc, plant=f"realistic:{Path(vehicle.source).resolve()}")
    return sc


def _condense(sc: Scenario, runs: int, seed: int, m: dict) -> GlobalRecovery:
    st = m["settle_time"][np.isfinite(m["settle_time"])]
    done = np.asarray(m["completed"], dtype=float) > 0.5
    exc = np.where(done & np.isfinite(m["max_pos_err"]), m["max_pos_err"], np.inf)
    ok = int(np.count_nonzero(np.asarray(m["success"], dtype=float) > 0.5))
    return GlobalRecovery(sc.name, int(runs), int(seed), ok / runs, int(runs) - ok,
                          int(np.count_nonzero(~done)),
                          float(np.median(st)) if st.size else math.nan,
                          float(np.quantile(exc, 0.99, method="linear" if np.isfinite(exc).all()
                                            else "higher")))


def fly_global(vehicle: Vehicle, params: ControllerParams, runs: int = GLOBAL_RUNS,
               seed: int = GLOBAL_SEED, controllers: tuple[str, ...] = ("mrp_hybrid",),
               dt: float = 0.01) -> dict[str, GlobalRecovery]:
    """Fly the vehicle's global starts with ``params``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    params : ControllerParams
        The gains (``lee_se3`` reads only their m and J).
    runs : int
        Runs (>= 1).
    seed : int
        Campaign seed.
    controllers : tuple of str
        Controllers flown on the same starts.
    dt : float
        Sample period (s).

    Returns
    -------
    dict
        Controller -> :class:`GlobalRecovery`.
    """
    from ..campaigns.campaign import run_campaign

    sc = global_scenario(vehicle, params)
    res = run_campaign(sc, controllers, int(runs), int(seed), dt=dt)
    return {c: _condense(sc, runs, seed, res.metrics[c]) for c in controllers}
