"""Margin verdict of a hover analysis: every loop and the multi-loop disk margins against
thresholds.

A linearization that reports margins without judging them leaves the reading to the user;
:func:`margin_verdict` judges them against :class:`MarginThresholds` (defaults: balanced
disk margin at least 6 dB and 35 deg, delay margin at least 2 samples -- a common floor of
flight-control reviews) and says which loops are below and by how much.

What is judged
--------------
* Every loop broken at one plant input (``T``, ``tau[0..2]``) or one plant output (``p``,
  ``v``, ``theta``, ``w`` of each axis), all others closed: its balanced disk gain and phase
  margins and its delay margin in samples of ``dt``.
* The multi-loop disk margins (all channels of a break point perturbed at once) at the plant
  input and at the plant output: disk gain and phase margins.

The verdict is taken on the sampled-data loop when the analysis has one (ZOH at ``dt``, the
vehicle's rotor lag when its realistic plant is in the loop, and the optional one-sample
computational delay), else on the continuous loop (delay margins then in samples of
``dt``). A loop whose closed loop is unstable has no margins: it fails, and so does the
verdict. Output loops can have their own disk-margin thresholds
(``min_output_disk_gm_db``, ``min_output_disk_pm_deg``; by default the input ones).

For the balanced disk (skew 0) the gain and phase margins are two views of one disk size
``alpha``: ``GM = 20 log10((1 + alpha/2)/(1 - alpha/2))`` and ``PM = 2 atan(alpha/2)``, so
6 dB is the same disk as 36.9 deg and the default 35 deg only binds if the gain threshold is
lowered.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import ParameterError
from .common import INPUT_CHANNELS, OUTPUT_CHANNELS, jsonable

__all__ = ["DEFAULT_MIN_DELAY_SAMPLES", "DEFAULT_MIN_DISK_GM_DB", "DEFAULT_MIN_DISK_PM_DEG",
           "THRESHOLD_LIMITS", "LoopVerdict", "MarginThresholds", "MarginVerdict",
           "margin_verdict"]

#: Default smallest balanced disk gain margin (dB).
DEFAULT_MIN_DISK_GM_DB = 6.0
#: Default smallest balanced disk phase margin (deg).
DEFAULT_MIN_DISK_PM_DEG = 35.0
#: Default smallest delay margin (samples of ``dt``).
DEFAULT_MIN_DELAY_SAMPLES = 2.0
#: Accepted range of each threshold, ``[low, high]`` (a disk phase margin is below 180 deg;
#: beyond 60 dB or 1000 samples a threshold no longer describes a margin).
THRESHOLD_LIMITS: dict[str, tuple[float, float]] = {
    "min_disk_gm_db": (0.0, 60.0), "min_disk_pm_deg": (0.0, 179.0),
    "min_delay_samples": (0.0, 1000.0), "min_output_disk_gm_db": (0.0, 60.0),
    "min_output_disk_pm_deg": (0.0, 179.0)}


@dataclass(frozen=True)
class MarginThresholds:
    """The floors a margin verdict checks against.

    Parameters
    ----------
    min_disk_gm_db : float
        Smallest balanced disk gain margin (dB) of every loop and of the multi-loop margins.
    min_disk_pm_deg : float
        Smallest balanced disk phase margin (deg), same scope.
    min_delay_samples : float
        Smallest delay margin of every single loop (samples of ``dt``).
    min_output_disk_gm_db, min_output_disk_pm_deg : float, optional
        Disk-margin floors for the plant-output loops and the output multi-loop margin;
        None (default) uses ``min_disk_gm_db`` / ``min_disk_pm_deg``.

    Raises
    ------
    ParameterError
        If a value is not a finite number inside :data:`THRESHOLD_LIMITS`.
    """

    min_disk_gm_db: float = DEFAULT_MIN_DISK_GM_DB
    min_disk_pm_deg: float = DEFAULT_MIN_DISK_PM_DEG
    min_delay_samples: float = DEFAULT_MIN_DELAY_SAMPLES
    min_output_disk_gm_db: float | None = None
    min_output_disk_pm_deg: float | None = None

    def __post_init__(self) -> None:
        for name, (lo, hi) in THRESHOLD_LIMITS.items():
            v = getattr(self, name)
            if v is None and name.startswith("min_output"):
                continue
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
                v, bool) and math.isfinite(v) and lo <= v <= hi
            if not ok:
                raise ParameterError(f"{name} must be a finite number in [{lo:g}, {hi:g}], "
                                     f"got {v!r}")

    def disk_floor(self, location: str) -> tuple[float, float]:
        """``(gm_db, pm_deg)`` floors of a break point.

        Parameters
        ----------
        location : {"input", "output"}
            The break point.

        Returns
        -------
        tuple of float
            The disk gain (dB) and phase (deg) floors that apply there.
        """
        if location == "output":
            gm = self.min_output_disk_gm_db
            pm = self.min_output_disk_pm_deg
            return (self.min_disk_gm_db if gm is None else float(gm),
                    self.min_disk_pm_deg if pm is None else float(pm))
        return float(self.min_disk_gm_db), float(self.min_disk_pm_deg)

    def describe(self) -> str:
        """One-line statement of the thresholds, e.g. ``disk >= 6 dB / 35 deg, delay >= 2
        samples``.

        Returns
        -------
        str
            The floors in words (the output floors named when they differ).
        """
        gi, pi = self.disk_floor("input")
        go, po = self.disk_floor("output")
        s = f"disk margin >= {gi:g} dB / {pi:g} deg"
        if (go, po) != (gi, pi):
            s += f" (plant output: >= {go:g} dB / {po:g} deg)"
        return s + f", delay margin >= {self.min_delay_samples:g} samples"

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            The fields by name, the output floors resolved (never None).
        """
        d = asdict(self)
        d["min_output_disk_gm_db"], d["min_output_disk_pm_deg"] = self.disk_floor("output")
        return jsonable(d)


@dataclass(frozen=True)
class LoopVerdict:
    """Pass/fail of one loop (or one multi-loop margin) against the thresholds.

    Attributes
    ----------
    loop : str
        Channel (``"T"``, ``"tau[0]"``, ..., ``"w[2]"``) or ``"multi-loop"``.
    location : str
        ``"input"`` or ``"output"`` (plant input or output break point).
    passed : bool
        Every check met.
    stable : bool
        The closed loop is stable (margins applicable).
    disk_gm_db, disk_pm_deg : float
        The balanced disk margin (dB, deg); nan when not applicable.
    delay_margin_samples : float or None
        The delay margin (samples; None for a multi-loop margin, which has none).
    failures : tuple of str
        One phrase per unmet check, e.g. ``"disk margin 0.44 dB / 2.9 deg < 6 dB / 35 deg"``.
    """

    loop: str
    location: str
    passed: bool
    stable: bool
    disk_gm_db: float
    disk_pm_deg: float
    delay_margin_samples: float | None
    failures: tuple[str, ...] = ()

    @property
    def is_multiloop(self) -> bool:
        """True for a multi-loop (all channels at once) disk margin."""
        return self.loop == "multi-loop"

    def name(self) -> str:
        """Readable name, e.g. ``"loop tau[0] (plant input)"``.

        Returns
        -------
        str
            The loop and its break point in words.
        """
        if self.is_multiloop:
            return f"multi-loop disk margin at the plant {self.location}"
        return f"loop {self.loop} (plant {self.location})"

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            The fields by name (strict-JSON values; ``failures`` a list).
        """
        d = asdict(self)
        d["failures"] = list(self.failures)
        return jsonable(d)


def _fmt(x: float, nd: int) -> str:
    if x is None or not math.isfinite(x):
        return "inf" if x is not None and x > 0 else "n/a"
    return f"{x:.{nd}f}"


def _judge(loop: str, location: str, stable: bool, gm: float, pm: float,
           delay: float | None, th: MarginThresholds) -> LoopVerdict:
    if not stable:
        return LoopVerdict(loop, location, False, False, math.nan, math.nan, None,
                           ("closed loop unstable: margins not applicable",))
    fails = []
    gmin, pmin = th.disk_floor(location)
    gm_ok = not math.isnan(gm) and gm >= gmin
    pm_ok = not math.isnan(pm) and pm >= pmin
    if not (gm_ok and pm_ok):
        fails.append(f"disk margin {_fmt(gm, 2)} dB / {_fmt(pm, 1)} deg < {gmin:g} dB / "
                     f"{pmin:g} deg")
    if delay is not None and not (not math.isnan(delay) and delay >= th.min_delay_samples):
        fails.append(f"delay margin {_fmt(delay, 2)} samples < {th.min_delay_samples:g}")
    return LoopVerdict(loop, location, not fails, True, float(gm), float(pm),
                       None if delay is None else float(delay), tuple(fails))


@dataclass(frozen=True)
class MarginVerdict:
    """The margin verdict of one analysis (see the module notes).

    Attributes
    ----------
    thresholds : MarginThresholds
        The floors used.
    domain : str
        ``"sampled"`` or ``"continuous"``: which loop was judged.
    dt : float
        Sampling period (s) the delay margins are counted in.
    computation_delay : int
        Samples of computational delay in the judged loop (0 or 1; 0 when continuous).
    covers : tuple of str
        What the judged loop contains (``"ZOH at 0.01 s"``, ``"rotor lag tau_m = 0.072 s"``,
        ``"one-sample computation delay"``).
    stable : bool
        Every closed-loop pole of the judged loop is stable.
    loops : tuple of LoopVerdict
        Per single loop, plant inputs first.
    multiloop : tuple of LoopVerdict
        Multi-loop disk margins (input, then output); empty when not computed.
    """

    thresholds: MarginThresholds
    domain: str
    dt: float
    computation_delay: int
    covers: tuple[str, ...]
    stable: bool
    loops: tuple[LoopVerdict, ...]
    multiloop: tuple[LoopVerdict, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """The closed loop is stable and every loop and multi-loop margin meets the floors."""
        return self.stable and all(v.passed for v in (*self.loops, *self.multiloop))

    def failed(self) -> list[LoopVerdict]:
        """The loops and multi-loop margins below the floors.

        Returns
        -------
        list of LoopVerdict
            In report order (single loops, then multi-loop margins).
        """
        return [v for v in (*self.loops, *self.multiloop) if not v.passed]

    def _label(self) -> str:
        return (f"sampled (dt = {self.dt:g} s)" if self.domain == "sampled"
                else "continuous")

    def warnings(self) -> list[str]:
        """One line per loop or multi-loop margin below the floors.

        Returns
        -------
        list of str
            For an unstable closed loop a single line (every margin is then not
            applicable); else one line per failed :class:`LoopVerdict`, e.g. ``"sampled
            (dt = 0.01 s) loop tau[0] (plant input): disk margin 0.44 dB / 2.9 deg < 6 dB /
            35 deg; delay margin 0.25 samples < 2"``.
        """
        if not self.stable:
            return [(f"{self._label()} margin check: every loop fails, the closed loop being "
                     f"unstable (no margins apply)")]
        return [f"{self._label()} {v.name()}: {'; '.join(v.failures)}" for v in self.failed()]

    def summary(self) -> str:
        """One-line verdict, e.g. ``"margin verdict (sampled loop: ZOH at 0.01 s, ...): FAIL, 10
        of 18 below ..."``.

        Returns
        -------
        str
            PASS or FAIL, what the judged loop covers, how many loops failed and the floors.
        """
        n = len(self.loops) + len(self.multiloop)
        head = f"margin verdict ({self.domain} loop: {', '.join(self.covers)}): "
        if not self.stable:
            return head + f"FAIL, closed loop unstable ({self.thresholds.describe()})"
        bad = len(self.failed())
        if not bad:
            return head + f"PASS, all {n} margins meet {self.thresholds.describe()}"
        return head + f"FAIL, {bad} of {n} below {self.thresholds.describe()}"

    def to_dict(self) -> dict:
        """JSON form (the ``verdict`` section of ``report.json``).

        Returns
        -------
        dict
            ``passed``, ``domain``, ``dt``, ``computation_delay_samples``, ``covers``,
            ``stable``, ``thresholds``, ``loops`` and ``multiloop`` (lists of
            :meth:`LoopVerdict.to_dict`), ``failed`` (names of the failed entries) and
            ``warnings`` (:meth:`warnings`).
        """
        return jsonable({
            "passed": self.passed, "domain": self.domain, "dt": self.dt,
            "computation_delay_samples": self.computation_delay, "covers": list(self.covers),
            "stable": self.stable, "thresholds": self.thresholds.to_dict(),
            "loops": [v.to_dict() for v in self.loops],
            "multiloop": [v.to_dict() for v in self.multiloop],
            "failed": [v.name() for v in self.failed()], "warnings": self.warnings(),
            "summary": self.summary()})


def _stable(poles: np.ndarray, discrete: bool) -> bool:
    poles = np.asarray(poles, dtype=complex)
    return bool(np.all(np.abs(poles) < 1.0)) if discrete else bool(np.all(poles.real < 0.0))


def margin_verdict(margins: dict, multiloop: dict | None, poles, *, dt: float,
                   discrete: bool, computation_delay: int = 0, actuator: str | None = None,
                   thresholds: MarginThresholds | None = None) -> MarginVerdict:
    """Judge the margins of one loop (continuous or sampled) against the thresholds.

    Parameters
    ----------
    margins : dict
        Channel -> :class:`~.margins.LoopMargins` (the plant inputs, and the outputs if
        computed).
    multiloop : dict or None
        ``"input"`` / ``"output"`` -> multi-loop :class:`~.margins.DiskMargin`; None or
        empty when not computed.
    poles : array_like of complex
        Closed-loop poles of the judged loop (1/s, or z values when ``discrete``).
    dt : float
        Sampling period (s): the unit of the delay margins.
    discrete : bool
        The margins are those of the sampled-data loop.
    computation_delay : int
        Samples of computational delay in the sampled loop.
    actuator : str, optional
        Description of the actuator model in the loop (e.g. ``"rotor lag tau_m = 0.072 s"``).
    thresholds : MarginThresholds, optional
        Default :class:`MarginThresholds` ().

    Returns
    -------
    MarginVerdict
    """
    th = thresholds or MarginThresholds()
    stable = _stable(poles, discrete)
    loops = []
    for ch in (*INPUT_CHANNELS, *OUTPUT_CHANNELS):
        m = margins.get(ch)
        if m is None:
            continue
        delay = (m.delay_margin_samples if m.delay_margin_samples is not None
                 else m.delay_margin_s / dt)
        loops.append(_judge(ch, m.location, stable and m.closed_loop_stable, m.disk_gm_db,
                            m.disk_pm_deg, delay, th))
    ml = [_judge("multi-loop", where, stable, d.gm_db, d.pm_deg, None, th)
          for where, d in (multiloop or {}).items()]
    covers = [f"ZOH at {dt:g} s" if discrete else "no sampling"]
    if actuator:
        covers.append(actuator)
    else:
        covers.append("ideal actuators")
    if discrete and computation_delay:
        covers.append(f"{computation_delay}-sample computation delay")
    return MarginVerdict(thresholds=th, domain="sampled" if discrete else "continuous",
                         dt=float(dt), computation_delay=int(computation_delay) if discrete
                         else 0, covers=tuple(covers), stable=stable, loops=tuple(loops),
                         multiloop=tuple(ml))
