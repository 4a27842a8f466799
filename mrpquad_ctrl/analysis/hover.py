"""The top-level hover analysis :func:`analyze_hover` and its result classes."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ..iosys import ClosedLoop
from ..params import ControllerParams
from .common import INPUT_CHANNELS, OUTPUT_CHANNELS, jsonable
from .loops import LoopModel, discretize_loop_model, input_loop_mimo, loop_model, output_loop_mimo
from .margins import all_loop_margins, multiloop_disk_margin
from .poles import discrete_pole_table, pole_summary, pole_table
from .trim import (
    Trim,
    closed_loop_jacobian,
    controller_name,
    hover_closed_loop,
    linearize_closed_loop,
    trim_hover,
)
from .verdict import MarginThresholds, MarginVerdict, margin_verdict


def _match_rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """Max relative distance between two eigenvalue sets (greedy nearest matching)."""
    a = list(np.asarray(a, complex))
    b = list(np.asarray(b, complex))
    if len(a) != len(b):
        raise ValueError("eigenvalue sets differ in size")
    worst = 0.0
    for x in sorted(a, key=abs, reverse=True):
        d = [abs(x - y) for y in b]
        k = int(np.argmin(d))
        worst = max(worst, d[k] / max(abs(x), 1e-300))
        b.pop(k)
    return worst


@dataclass(frozen=True, eq=False)
class SampledAnalysis:
    """The sampled-data (ZOH) loop: model, poles, margins.

    Attributes
    ----------
    dt : float
        Controller sampling period (s).
    delay : int
        Computational delay in samples (0 or 1).
    model : LoopModel
        The ZOH-discretized loop model (:func:`~.loops.discretize_loop_model`; ``dt`` set,
        four delay states appended when ``delay`` is 1).
    poles : list of Pole
        Closed-loop poles of ``model`` (:func:`~.poles.discrete_pole_table`): each with its
        z-plane value ``z`` and the s-plane equivalent ``s = ln(z) / dt`` (1/s), dominant
        first.
    margins : dict
        Channel name (``"T"``, ``"tau[0..2]"``, and, with ``outputs``, ``"p[0]"`` ...
        ``"w[2]"``) -> :class:`~.margins.LoopMargins` of the discrete loop broken there.
    multiloop : dict
        ``"input"`` (and, with ``outputs``, ``"output"``) -> multi-loop
        :class:`~.margins.DiskMargin`; empty when multi-loop margins were not requested.
    """

    dt: float
    delay: int
    model: LoopModel
    poles: list
    margins: dict
    multiloop: dict

    def poles_z(self) -> np.ndarray:
        """The closed-loop poles in the z-plane.

        Returns
        -------
        ndarray of complex, shape (n,)
            ``z`` of each entry of :attr:`poles`, in the same order (n = 12 + plant states
            after ``p, v, q, w`` + 4 delay states with ``delay``).
        """
        return np.array([complex(*p.z) for p in self.poles])

    def to_dict(self) -> dict:
        """JSON form of the sampled analysis.

        Returns
        -------
        dict
            Strict-JSON values (non-finite numbers as None): ``dt`` (s),
            ``computation_delay_samples``, ``poles_z`` and ``poles_s_equivalent`` (``[re,
            im]`` pairs; the latter in 1/s), ``pole_table``, ``pole_summary``
            (:func:`~.poles.pole_summary`), ``margins`` (channel -> margins)
            and ``multiloop_disk_margins`` (with ``margins_applicable``; numbers null when
            the sampled closed loop is unstable).
        """
        return jsonable({
            "dt": self.dt, "computation_delay_samples": self.delay,
            "poles_z": [list(p.z) for p in self.poles],
            "poles_s_equivalent": [[p.re, p.im] for p in self.poles],
            "pole_table": [p.to_dict() for p in self.poles],
            "pole_summary": pole_summary(self.poles, self.dt),
            "margins": {k: m.to_dict() for k, m in self.margins.items()},
            "multiloop_disk_margins": {
                k: _applicable(m.to_dict(), bool(np.all(np.abs(self.poles_z()) < 1.0)))
                for k, m in self.multiloop.items()},
        })


@dataclass(frozen=True, eq=False)
class HoverAnalysis:
    """Everything :func:`analyze_hover` computed (see :meth:`to_dict` for the JSON layout).

    Attributes
    ----------
    cl : ClosedLoop
        The closed loop plant + controller (eqs (15), (16), (32)-(34)) + hover reference
        (:func:`~.trim.hover_closed_loop`).
    trim : Trim
        Its hover trim (:func:`~.trim.trim_hover`).
    linsys : control.StateSpace
        ``ct.linearize`` of the closed loop at the trim (:func:`~.trim.linearize_closed_loop`):
        states the plant's (13 ``p, v, q, w`` of eq (6), or more with actuator states).
    poles : list of Pole
        Closed-loop poles of ``linsys.A`` (1/s) with damping, natural frequency and dynamics
        group (:func:`~.poles.pole_table`), dominant first; one per plant state, including
        the quaternion-norm pole ``-2 k_norm``.
    jacobian_check : dict
        With ``check_jacobian``: ``method``, ``max_rel_pole_error`` (poles of ``linsys``
        against those of :func:`~.trim.closed_loop_jacobian`) and ``max_abs_A_error``; else
        empty.
    model : LoopModel
        Continuous-time loop model in minimal coordinates (:func:`~.loops.loop_model`).
    margins : dict or None
        Channel name -> :class:`~.margins.LoopMargins` of the continuous loop broken there
        (plant inputs ``T, tau[0..2]``, and with ``outputs`` the 12 plant outputs); None
        without ``continuous``.
    multiloop : dict or None
        ``"input"`` (and with ``outputs`` ``"output"``) -> continuous multi-loop
        :class:`~.margins.DiskMargin`; None without ``continuous`` or ``multiloop``.
    sampled : SampledAnalysis or None
        The sampled-data analysis; None without ``sampled``.
    loop_check : dict
        ``max_rel_pole_error_vs_linearize`` (eigenvalues of ``model.A_cl`` plus the norm
        pole against those of ``linsys.A``), ``norm_pole`` (1/s) and ``norm_coupling``.
    vehicle : dict or None
        Vehicle description set by :func:`~.actuator.analyze_vehicle_hover` (name, source, gain
        set, rotor data); None for :func:`analyze_hover` itself.
    verdict : MarginVerdict or None
        The margins against the thresholds (:func:`~.verdict.margin_verdict`), on the
        sampled loop when computed, else on the continuous one; None when neither was.
    """

    cl: ClosedLoop
    trim: Trim
    linsys: ct.StateSpace
    poles: list
    jacobian_check: dict
    model: LoopModel
    margins: dict | None
    multiloop: dict | None
    sampled: SampledAnalysis | None
    loop_check: dict
    vehicle: dict | None = None
    verdict: MarginVerdict | None = None

    def poles_array(self) -> np.ndarray:
        """The closed-loop poles as an array.

        Returns
        -------
        ndarray of complex, shape (n,)
            ``re + 1j im`` (1/s) of each entry of :attr:`poles`, in the same order (n = the
            number of plant states, 13 for the rigid-body plant).
        """
        return np.array([p.value for p in self.poles])

    def to_dict(self) -> dict:
        """JSON form of the whole analysis (the layout of the hover report).

        Returns
        -------
        dict
            Strict-JSON values (non-finite numbers as None): ``vehicle``, ``controller``
            (:func:`controller_summary`), ``operating_point``, ``controller_params``
            (the :class:`ControllerParams` the block was built from), ``plant_params``
            (:func:`plant_summary`), ``trim``, ``linearization`` (state, input and output
            labels), ``poles`` (``[re, im]``, 1/s), ``pole_table``, ``pole_summary``
            (:func:`~.poles.pole_summary`: unstable poles and the slowest stable mode in
            words), ``jacobian_check``,
            ``loop_check``, ``controller_gain`` (``K``, 4 x 12), ``norm_mode``,
            ``margins_continuous``, ``margins_sampled``, ``margins`` (the continuous ones
            when computed, else the sampled ones, each tagged with its ``domain``),
            ``multiloop_disk_margins`` (``continuous`` / ``sampled``; each margin with
            ``margins_applicable``, its numbers null when that closed loop is unstable),
            ``sampled`` and ``verdict`` (:meth:`MarginVerdict.to_dict`).
        """
        plant = plant_summary(self.cl.plant)
        k_norm = None if plant is None else plant["k_norm"]
        d = {
            "vehicle": self.vehicle,
            "controller": controller_summary(self.cl),
            "operating_point": {"position": list(self.trim.position), "yaw": self.trim.yaw,
                                "climb_rate": self.trim.climb_rate, "t": 0.0},
            "controller_params": self.cl.params.to_dict(),
            "plant_params": plant,
            "trim": self.trim.to_dict(),
            "linearization": {"states": list(self.linsys.state_labels),
                              "inputs": list(self.linsys.input_labels),
                              "outputs": list(self.linsys.output_labels)},
            "poles": [[p.re, p.im] for p in self.poles],
            "pole_table": [p.to_dict() for p in self.poles],
            "pole_summary": pole_summary(self.poles),
            "jacobian_check": self.jacobian_check,
            "loop_check": self.loop_check,
            "controller_gain": {"inputs": list(OUTPUT_CHANNELS),
                                "outputs": list(INPUT_CHANNELS), "K": self.model.K},
            "norm_mode": {"pole": self.model.norm_pole,
                          "expected": None if k_norm is None else -2.0 * k_norm,
                          "coupling": self.model.norm_coupling},
        }
        cont = None if self.margins is None else {k: m.to_dict()
                                                  for k, m in self.margins.items()}
        samp = None if self.sampled is None else self.sampled.to_dict()
        d["margins_continuous"] = cont
        d["margins_sampled"] = None if samp is None else samp["margins"]
        primary = cont if cont is not None else d["margins_sampled"]
        d["margins"] = {k: {**v, "domain": "continuous" if cont is not None else "sampled"}
                        for k, v in primary.items()}
        cont_ok = bool(np.all(self.model.closed_loop_poles().real < 0.0))
        d["multiloop_disk_margins"] = {
            "continuous": None if self.multiloop is None else {
                k: _applicable(m.to_dict(), cont_ok) for k, m in self.multiloop.items()},
            "sampled": None if samp is None else samp["multiloop_disk_margins"]}
        d["sampled"] = samp
        d["verdict"] = None if self.verdict is None else self.verdict.to_dict()
        return jsonable(d)


def _applicable(dm: dict, stable: bool) -> dict:
    """A multi-loop disk margin's JSON, its numbers null when the closed loop is unstable
    (a disk margin measures the distance to instability of a stable loop)."""
    if stable:
        return {**dm, "margins_applicable": True}
    return {**{k: None for k in dm}, "margins_applicable": False}


def controller_summary(cl: ClosedLoop) -> dict:
    """The controller of a closed loop for the report: name and the gains it uses.

    Parameters
    ----------
    cl : ClosedLoop
        The analysed closed loop.

    Returns
    -------
    dict
        ``name`` (``"mrp_hybrid"`` or a baseline), ``gains`` (name -> value: the MRP law's
        ``k_p, k_v, k_theta, k_omega, k_q, k_b, M_p, M_v``; ``lee_se3``'s ``k_x, k_v, k_R,
        k_Omega`` read from its block), ``m`` (kg) and ``J`` (kg m^2) of its model.
    """
    prm = cl.params
    name = controller_name(cl)
    if name == "lee_se3":
        from ..baselines.common import N_PARAM

        P = cl.ctrl.kernel_params
        gains = dict(zip(("k_x", "k_v", "k_R", "k_Omega"),
                         (float(v) for v in P[N_PARAM:N_PARAM + 4])))
    else:
        gains = {k: float(getattr(prm, k)) for k in
                 ("k_p", "k_v", "k_theta", "k_omega", "k_q", "k_b", "M_p", "M_v")}
    return jsonable({"name": name, "gains": gains, "m": prm.m, "J": prm.J})


def plant_summary(plant: ct.NonlinearIOSystem) -> dict | None:
    """Physical data of a plant for the report: ``m`` (kg), ``J`` (kg m^2), ``g``, ``k_norm``
    and, for the realistic plant, its actuator (``tau_m`` s, hover rotor speed rad/s, per-rotor
    thrust limits N); None for a plant that carries neither parameter set.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        The plant block.

    Returns
    -------
    dict or None
    """
    pp = getattr(plant, "plant_params", None)
    if pp is not None:
        return {"m": pp.m, "J": pp.J, "g": pp.g, "k_norm": pp.k_norm, "actuator": None}
    rp = getattr(plant, "rotorcraft_params", None)
    if rp is None:
        return None
    return {"m": rp.mass, "J": rp.J, "g": rp.g, "k_norm": rp.k_norm,
            "actuator": {"tau_m": rp.tau_m, "hover_omega": rp.hover_omega,
                         "f_min": rp.f_min, "f_max": rp.f_max,
                         "model": "first-order rotor lag + mixer, linearized about hover "
                                  "(unsaturated)"}}


def analyze_hover(position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
                  params: ControllerParams | None = None,
                  plant: ct.NonlinearIOSystem | None = None, *, continuous: bool = True,
                  sampled: bool = True, dt: float = 0.01, computation_delay: bool = False,
                  outputs: bool = True, multiloop: bool = True,
                  check_jacobian: bool = True, omega=None, controller: str = "mrp_hybrid",
                  thresholds: MarginThresholds | None = None) -> HoverAnalysis:
    """Trim, linearize and compute all margins at a hover operating point.

    Parameters
    ----------
    position, yaw, climb_rate, params, plant
        As :func:`hover_closed_loop`: hover point (m), yaw (rad), climb rate (m/s),
        controller parameters and plant (plant and controller parameters are independent).
    continuous, sampled : bool
        Compute the continuous-time and/or the sampled-data (ZOH at ``dt``) margins.
    dt : float
        Controller sampling period (s).
    computation_delay : bool
        Add a one-sample computational delay to the sampled loop.
    outputs : bool
        Also break the 12 plant-output loops (else only the 4 plant-input loops).
    multiloop : bool
        Compute multi-loop disk margins (slycot's mu upper bound).
    check_jacobian : bool
        Compare the ``ct.linearize`` poles with :func:`closed_loop_jacobian`.
    omega : array_like, optional
        Frequency grid for continuous loops (rad/s); :data:`~.margins.DEFAULT_OMEGA`
        (1e-3 to 1e4 rad/s) when omitted. The sampled loops always use their own grid up to
        the Nyquist frequency ``pi / dt``.
    controller : {"mrp_hybrid", "lee_se3"}
        The controller in the loop (:func:`~.trim.hover_closed_loop`): the MRP law or the
        geometric SE(3) baseline with its default gains scaled to ``params``' m and J.
    thresholds : MarginThresholds, optional
        Floors of the margin verdict (default :class:`~.verdict.MarginThresholds` ()).

    Returns
    -------
    HoverAnalysis
        Trim, linearization, poles, loop model, margins, checks and the margin verdict
        (``margins`` and ``multiloop`` None without ``continuous``, ``sampled`` None
        without ``sampled``).

    Raises
    ------
    ValueError
        With ``sampled``, if ``dt`` is not a finite number > 0 or ``computation_delay`` is
        not 0/1 (checked before the trim).
    TrimError
        If no hover trim is found (:func:`trim_hover`).

    Examples
    --------
    Continuous-time analysis only (no sampled loop, no output or multi-loop margins):

    >>> res = analyze_hover(sampled=False, outputs=False, multiloop=False,
    ...                     check_jacobian=False)
    >>> round(float(res.trim.controls[0]), 3)  # trim thrust m g (N)
    4.513
    >>> len(res.poles), all(p.re < 0 for p in res.poles)
    (13, True)
    >>> sorted(res.margins), res.sampled is None
    (['T', 'tau[0]', 'tau[1]', 'tau[2]'], True)
    """
    if sampled:  # fail before the (slow) trim and continuous analysis, not after them
        if not (isinstance(dt, (int, float, np.integer, np.floating)) and math.isfinite(dt)
                and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        if int(computation_delay) not in (0, 1):
            raise ValueError(f"computation_delay must be 0/1 (bool), got {computation_delay!r}")
    th = thresholds or MarginThresholds()
    cl = hover_closed_loop(position, yaw, climb_rate, params, plant, controller=controller)
    trim = trim_hover(cl)
    lin = linearize_closed_loop(cl, trim)
    A = np.asarray(lin.A)
    q0 = trim.states[6:10]
    poles = pole_table(A, q0, n_extra=trim.states.size - 13, controller=controller)
    lam = np.linalg.eigvals(A)
    jc: dict[str, Any] = {}
    if check_jacobian:
        Aj = closed_loop_jacobian(cl, trim)
        jc = {"method": "central differences + Richardson on plant.updfcn/outfcn + "
                        "control_law_fast (not through python-control)",
              "max_rel_pole_error": _match_rel_err(lam, np.linalg.eigvals(Aj)),
              "max_abs_A_error": float(np.abs(Aj - A).max())}
    model = loop_model(cl, trim)
    lam_loop = np.concatenate([model.closed_loop_poles(), [model.norm_pole]])
    loop_check = {"max_rel_pole_error_vs_linearize": _match_rel_err(lam, lam_loop),
                  "norm_pole": model.norm_pole, "norm_coupling": model.norm_coupling}
    margins = ml = None
    if continuous:
        margins = all_loop_margins(model, omega, outputs)
        if multiloop:
            ml = {"input": multiloop_disk_margin(input_loop_mimo(model), omega)}
            if outputs:
                ml["output"] = multiloop_disk_margin(output_loop_mimo(model), omega)
    samp = None
    if sampled:
        dmod = discretize_loop_model(model, dt, int(computation_delay))
        dpoles = discrete_pole_table(dmod, controller)
        dm = all_loop_margins(dmod, None, outputs)
        dml = {}
        if multiloop:
            dml["input"] = multiloop_disk_margin(input_loop_mimo(dmod))
            if outputs:
                dml["output"] = multiloop_disk_margin(output_loop_mimo(dmod))
        samp = SampledAnalysis(dt=float(dt), delay=int(computation_delay), model=dmod,
                               poles=dpoles, margins=dm, multiloop=dml)
    rp = getattr(cl.plant, "rotorcraft_params", None)
    act = None if rp is None else f"rotor lag tau_m = {rp.tau_m:g} s"
    if samp is not None:
        verdict = margin_verdict(samp.margins, samp.multiloop, dmod.closed_loop_poles(),
                                 dt=dt, discrete=True, computation_delay=samp.delay,
                                 actuator=act, thresholds=th)
    elif margins is not None:
        verdict = margin_verdict(margins, ml, model.closed_loop_poles(), dt=dt,
                                 discrete=False, actuator=act, thresholds=th)
    else:
        verdict = None
    return HoverAnalysis(cl=cl, trim=trim, linsys=lin, poles=poles, jacobian_check=jc,
                         model=model, margins=margins, multiloop=ml, sampled=samp,
                         loop_check=loop_check, verdict=verdict)
