"""Hybrid logic of the closed loop, eq (35): flow set, jump set, jump map and jump rules.

The hybrid memory is the MRP set ``h`` in {+1, -1} of the attitude error (see
:mod:`mrpquad_ctrl.law`). The jump map (35c) ``theta_err -> Upsilon(theta_err)`` is the
flip ``h -> -h``: the shadow MRP of ``q_err`` in one set is its MRP in the other.

Two jump rules:

``"paper"``
    Flow while ``|theta_err| <= 1 + delta`` (35b); jump when ``|theta_err| >= 1 + delta``
    (35d).
``"v2_decrease"``
    Jump only where ``|theta_err| >= 1 + delta`` *and* the physical V2 (36) drops at the
    switch. The vehicle's rate cannot jump, so the real ``w_err = w - w_star`` jumps by
    ``w_star(theta) - w_star(Upsilon(theta))`` and V2 can rise although its MRP part always
    drops by at least 4 ln(1 + delta) (docs/theory/departures.md, D8). Under this rule the flow set is
    extended by the states where a switch would raise V2; V2 still decreases along flows.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cache
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit

from .errors import AssumptionWarning, ParameterError, ParameterTypeError, StateError
from .flat import assumption1_message, assumption1_terms
from .law import (
    LAW_SLICE,
    N_LAW_OUT,
    N_Z,
    LawOutput,
    _check_outputs,
    checked_sample,
    checked_z,
    control_law_fast,
    law_kernel,
    z_step,
)
from .params import JUMP_RULES, PARAM_LAYOUT, ControllerParams
from .signals import REF_SLICE, STATE_SLICE
from .trajectory import check_accel_bound

_TH = LAW_SLICE["theta_err"]
_V2 = LAW_SLICE["V2"].start


class JumpCheck(NamedTuple):
    """Evaluation of the jump rule at one state.

    Attributes
    ----------
    jump : bool
        Whether the rule switches the MRP set here.
    theta_norm : float
        ``|theta_err|`` in the current set.
    V2_before, V2_after : float
        Physical V2 (36) in the current set and after the switch (same w).
    V2_mrp_before, V2_mrp_after : float
        The MRP part ``2 ln(1 + |theta_err|^2)`` before and after (eq 38 predicts a drop of
        ``2 ln(|theta_err|^2)``).
    """

    jump: bool
    theta_norm: float
    V2_before: float
    V2_after: float
    V2_mrp_before: float
    V2_mrp_after: float


def in_flow_set(theta_err, delta: float) -> bool:
    """Flow set (35b) of the paper's rule: ``|theta_err| <= 1 + delta``.

    Parameters
    ----------
    theta_err : (3,) array_like
        MRP attitude error in the set in force.
    delta : float
        Hysteresis of the jump set (35b, 35d).

    Returns
    -------
    bool
    """
    return float(np.linalg.norm(theta_err)) <= 1.0 + delta


def in_jump_set(theta_err, delta: float) -> bool:
    """Jump set (35d) of the paper's rule: ``|theta_err| >= 1 + delta``.

    Parameters
    ----------
    theta_err : (3,) array_like
        MRP attitude error in the set in force.
    delta : float
        Hysteresis of the jump set (35b, 35d).

    Returns
    -------
    bool
    """
    return float(np.linalg.norm(theta_err)) >= 1.0 + delta


def jump_map(h: int) -> int:
    """Jump map (35c) on the memory: the other MRP set (``theta -> Upsilon(theta)``).

    Parameters
    ----------
    h : {+1, -1}
        The MRP set before the jump.

    Returns
    -------
    int
        The other set.
    """
    if h not in (1, -1):
        raise ValueError(f"the MRP set must be +1 or -1 to jump, got {h!r}")
    return -h


def _check_rule(rule: str) -> None:
    if rule not in JUMP_RULES:
        raise ParameterError(f"jump rule must be one of {JUMP_RULES}, got {rule!r}")


def jump_due(theta_norm, V2_here, V2_other, delta, rule):
    """The jump condition of ``rule`` (the one place it is written).

    Written with arithmetic on 0/1 conditions, so the same source evaluates on floats (the
    :class:`HybridController`) and on CasADi ``SX`` expressions (the native FMU's C code is
    generated from this function, see :mod:`mrpquad_fmu.native.generate`).

    Parameters
    ----------
    theta_norm : float or SX
        ``|theta_err|`` in the MRP set in force.
    V2_here, V2_other : float or SX
        Physical V2 (36) in the set in force and in the other set (same rate ``w``). Only
        read by ``"v2_decrease"``; pass NaN when ``theta_norm < 1 + delta`` (a NaN compares
        false, so it never decides).
    delta : float or SX
        Hysteresis (35b, 35d).
    rule : {"paper", "v2_decrease"} or 0/1 number or SX
        The jump rule; a number or expression is the indicator "rule is paper".

    Returns
    -------
    bool or SX
        ``|theta_err| >= 1 + delta`` (35d), and for ``"v2_decrease"`` also
        ``V2_other < V2_here``; an SX 0/1 expression when an argument is symbolic.
    """
    paper = (rule == "paper") if isinstance(rule, str) else rule
    due = _due(theta_norm, V2_here, V2_other, delta, paper)
    return bool(due) if isinstance(due, (bool, int, float, np.number, np.bool_)) else due


def _due(theta_norm, V2_here, V2_other, delta, paper):
    """The formula of :func:`jump_due` with the rule as its 0/1 indicator ``paper``: plain
    arithmetic, so the same source runs on floats, on CasADi ``SX`` and compiled
    (:data:`_due_compiled`, called by :func:`hybrid_step_kernel`)."""
    return (theta_norm >= 1.0 + delta) * (paper + (1 - paper) * (V2_other < V2_here))


#: :func:`_due` compiled by numba (the same source, not a second formula).
_due_compiled = njit(cache=True, error_model="numpy")(_due)


def jump_margin(y, r, h: int, P: np.ndarray, delta: float, rule: str, z=None) -> float:
    """Signed distance to the jump set of ``rule``: >= 0 exactly where the rule jumps.

    ``"paper"``: ``|theta_err| - (1 + delta)``. ``"v2_decrease"``:
    ``min(|theta_err| - (1 + delta), V2(h) - V2(-h))``, the second term evaluated only in the
    jump set (the other set is singular where the error vanishes). Used as the event function
    of the hybrid simulator; its sign is that of the rule's jump condition. The validated
    wrapper of :func:`jump_margin_kernel`.

    Parameters
    ----------
    y : (13,) ndarray
        Measured state ``p, v, q, w`` (the plant's outputs).
    r : (25,) ndarray
        Reference sample.
    h : {+1, -1}
        The MRP set in force.
    P : (N_PARAM,) ndarray
        Law parameters, :meth:`ControllerParams.as_array`.
    delta : float
        Hysteresis of the jump set (35b, 35d).
    rule : {"paper", "v2_decrease"}
        The jump rule.
    z : (N_Z,) array_like, optional
        The law's controller states (:data:`~mrpquad_ctrl.law.Z_BLOCKS`); zeros if None.

    Returns
    -------
    float
        The margin; NaN is never returned (a law output that is not finite raises).
    """
    _check_rule(rule)
    ya, ra = checked_sample(y, r, copy=True)
    za = checked_z(z)
    a = np.empty(N_LAW_OUT)
    g = jump_margin_kernel(ya, ra, za, float(h), P, delta, float(rule == "paper"), a,
                           np.empty(N_LAW_OUT))
    if math.isnan(g):  # a law output is not finite: raise the law's StateError
        control_law_fast(ya, ra, h, P, za)
        control_law_fast(ya, ra, -h, P, za)
    return g


@njit(cache=True, error_model="numpy")
def jump_margin_kernel(y, r, z, h, P, delta, paper, a, b):
    """Compiled :func:`jump_margin` (``paper``: 1.0 for the paper rule, 0.0 for
    ``"v2_decrease"``; ``a``, ``b``: scratch law outputs). NaN where a law output is not
    finite.

    Parameters
    ----------
    y : (13,) ndarray
        Measured state ``p, v, q, w`` (the plant's outputs).
    r : (25,) ndarray
        Reference sample.
    z : (N_Z,) ndarray
        The law's controller states.
    h : float
        The MRP set in force (+1.0 / -1.0).
    P : (N_PARAM,) ndarray
        Law parameters, :meth:`ControllerParams.as_array`.
    delta : float
        Hysteresis of the jump set (35b, 35d).
    paper : float
        1.0 for the paper rule, 0.0 for ``"v2_decrease"``.
    a, b : (N_LAW_OUT,) ndarray
        Scratch law outputs.

    Returns
    -------
    float
        The margin, NaN where a law output is not finite.
    """
    law_kernel(y, r, z, h, P, a)
    return jump_margin_of_law(a, y, r, z, h, P, delta, paper, b)


@njit(cache=True, error_model="numpy")
def jump_margin_of_law(a, y, r, z, h, P, delta, paper, b):
    """:func:`jump_margin_kernel` when ``a = law_kernel(y, r, z, h, P)`` is already evaluated
    (the law in the other set, into ``b``, only for ``"v2_decrease"`` inside the jump set).

    Parameters
    ----------
    a : (N_LAW_OUT,) ndarray
        ``law_kernel(y, r, z, h, P)``, already evaluated.
    y : (13,) ndarray
        Measured state ``p, v, q, w`` (the plant's outputs).
    r : (25,) ndarray
        Reference sample.
    z : (N_Z,) ndarray
        The law's controller states.
    h : float
        The MRP set in force.
    P : (N_PARAM,) ndarray
        Law parameters, :meth:`ControllerParams.as_array`.
    delta : float
        Hysteresis of the jump set (35b, 35d).
    paper : float
        1.0 for the paper rule, 0.0 for ``"v2_decrease"``.
    b : (N_LAW_OUT,) ndarray
        Scratch: receives the law in the other set.

    Returns
    -------
    float
        The margin, NaN where a law output is not finite.
    """
    if not _finite(a):
        return np.nan
    t0, t1, t2 = a[_THI], a[_THI + 1], a[_THI + 2]
    g = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) - (1.0 + delta)
    if paper != 0.0 or g < 0.0:
        return g
    law_kernel(y, r, z, -h, P, b)
    if not _finite(b):
        return np.nan
    return min(g, a[_V2] - b[_V2])


def check_jump(y, r, h: int, P: np.ndarray, delta: float, rule: str,
               located: bool = False, z=None) -> JumpCheck:
    """Evaluate the jump rule at one measured state ``y`` and reference sample ``r``.

    ``located=True`` (a root of :func:`jump_margin` found by an event locator) evaluates the
    values after the switch even if rounding left ``|theta_err|`` a hair below ``1 + delta``.

    Parameters
    ----------
    y : (13,) ndarray
        Measured state ``p, v, q, w`` (the plant's outputs).
    r : (25,) ndarray
        Reference sample.
    h : {+1, -1}
        The MRP set in force.
    P : (N_PARAM,) ndarray
        Law parameters, :meth:`ControllerParams.as_array`.
    delta : float
        Hysteresis of the jump set (35b, 35d).
    rule : {"paper", "v2_decrease"}
        The jump rule.
    located : bool
        The state is an event root of :func:`jump_margin`.
    z : (N_Z,) array_like, optional
        The law's controller states (zeros if None).

    Returns
    -------
    JumpCheck
    """
    _check_rule(rule)
    a = control_law_fast(y, r, h, P, z).flat
    n = float(np.sqrt(a[_TH] @ a[_TH]))
    if n < 1.0 + delta and not located:
        # In the flow set: the other set is not evaluated (singular where the error vanishes).
        return JumpCheck(False, n, float(a[_V2]), float("nan"),
                         float(2.0 * np.log1p(n * n)), float("nan"))
    b = control_law_fast(y, r, -h, P, z).flat
    return JumpCheck(
        jump=jump_due(n, a[_V2], b[_V2], delta, rule), theta_norm=n, V2_before=float(a[_V2]), V2_after=float(b[_V2]),
        V2_mrp_before=float(2.0 * np.log1p(a[_TH] @ a[_TH])),
        V2_mrp_after=float(2.0 * np.log1p(b[_TH] @ b[_TH])),
    )


def shortest_set(y, r, P: np.ndarray, z=None) -> int:
    """The MRP set with ``|theta_err| <= 1`` at this state (initial memory; no jump).

    Parameters
    ----------
    y : (13,) ndarray
        Measured state ``p, v, q, w`` (the plant's outputs).
    r : (25,) ndarray
        Reference sample.
    P : (N_PARAM,) ndarray
        Law parameters, :meth:`ControllerParams.as_array`.
    z : (N_Z,) array_like, optional
        The law's controller states (zeros if None).

    Returns
    -------
    int
        +1 or -1.
    """
    return int(control_law_fast(y, r, 0, P, z).h)


# --------------------------------------------------------------------------------------
# The sampled hybrid controller: the one implementation of a controller sample.
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HybridMemory:
    """Everything a :class:`HybridController` remembers between samples.

    Attributes
    ----------
    mrp_set : int
        MRP set in force: +1 original, -1 shadow, 0 not chosen yet (the next update takes
        the controller's initial set, or the shortest set if it has none).
    n_jumps : int
        Switches of the MRP set so far.
    q_prev, qr_prev : tuple of 4 floats or None
        Measured and reference quaternions of the last update after the sign lift (None
        before the first update). The MRP set only means something for a continuous error
        quaternion, so each new sample is lifted to the sign nearer the previous one.
    z : tuple of 6 floats or None
        Integral-action states ``xi, zeta`` used at the last update (D11); before the first
        update, the initial states (None: zeros).
    dz : tuple of 6 floats or None
        Their rate at the last update; the next update integrates
        ``z + dz (t - t_prev)`` (forward Euler over the sample interval).
    t_prev : float or None
        Time of the last update (s).
    """

    mrp_set: int = 0
    n_jumps: int = 0
    q_prev: tuple[float, float, float, float] | None = None
    qr_prev: tuple[float, float, float, float] | None = None
    z: tuple | None = None
    dz: tuple | None = None
    t_prev: float | None = None

    def to_dict(self) -> dict:
        """JSON-friendly form (FMU state serialisation).

        Returns
        -------
        dict
            ``mrp_set``, ``n_jumps``, ``q_prev``, ``qr_prev`` (lists or None).
        """
        return {"mrp_set": self.mrp_set, "n_jumps": self.n_jumps,
                "q_prev": None if self.q_prev is None else list(self.q_prev),
                "qr_prev": None if self.qr_prev is None else list(self.qr_prev),
                "z": None if self.z is None else list(self.z),
                "dz": None if self.dz is None else list(self.dz),
                "t_prev": self.t_prev}

    @classmethod
    def from_dict(cls, d: dict) -> HybridMemory:
        """Inverse of :meth:`to_dict`, validated.

        Parameters
        ----------
        d : dict
            As written by :meth:`to_dict`.

        Returns
        -------
        HybridMemory

        Raises
        ------
        StateError
            Missing keys or values out of their ranges.
        """
        try:
            h, nj = d["mrp_set"], d["n_jumps"]
            qp, qrp = d["q_prev"], d["qr_prev"]
        except (KeyError, TypeError) as exc:
            raise StateError(f"not a HybridMemory dictionary: {d!r}") from exc
        return cls(mrp_set=h, n_jumps=nj, q_prev=qp, qr_prev=qrp, z=d.get("z"),
                   dz=d.get("dz"), t_prev=d.get("t_prev"))

    @classmethod
    def _trusted(cls, mrp_set: int, n_jumps: int, q_prev: tuple, qr_prev: tuple,
                 z: tuple | None = None, dz: tuple | None = None,
                 t_prev: float | None = None) -> HybridMemory:
        """Construct without validation (the controller's hot path, values it computed)."""
        m = object.__new__(cls)
        for k, v in (("mrp_set", mrp_set), ("n_jumps", n_jumps), ("q_prev", q_prev),
                     ("qr_prev", qr_prev), ("z", z), ("dz", dz), ("t_prev", t_prev)):
            object.__setattr__(m, k, v)
        return m

    def __post_init__(self) -> None:
        if isinstance(self.mrp_set, bool) or self.mrp_set not in (-1, 0, 1):
            raise StateError(f"mrp_set must be +1, -1 or 0 (not chosen yet), "
                             f"got {self.mrp_set!r}")
        if (isinstance(self.n_jumps, bool) or not isinstance(self.n_jumps, (int, np.integer))
                or self.n_jumps < 0):
            raise StateError(f"n_jumps must be an integer >= 0, got {self.n_jumps!r}")
        object.__setattr__(self, "mrp_set", int(self.mrp_set))
        object.__setattr__(self, "n_jumps", int(self.n_jumps))
        for name in ("q_prev", "qr_prev"):
            q = getattr(self, name)
            if q is None:
                continue
            qa = np.asarray(q, dtype=float)
            if qa.shape != (4,) or not np.all(np.isfinite(qa)):
                raise StateError(f"{name} must be None or 4 finite numbers, got {q!r}")
            object.__setattr__(self, name, tuple(float(c) for c in qa))
        for name in ("z", "dz"):
            v = getattr(self, name)
            if v is None:
                continue
            try:
                va = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                va = np.full(1, np.nan)
            if va.shape != (N_Z,) or not np.all(np.isfinite(va)):
                raise StateError(f"{name} must be None or {N_Z} finite numbers, got {v!r}")
            object.__setattr__(self, name, tuple(float(c) for c in va))
        if self.t_prev is not None:
            if (isinstance(self.t_prev, bool) or not isinstance(self.t_prev, (int, float))
                    or not math.isfinite(self.t_prev)):
                raise StateError(f"t_prev must be None or a finite time, got {self.t_prev!r}")
            object.__setattr__(self, "t_prev", float(self.t_prev))


class HybridUpdate(NamedTuple):
    """Result of one :meth:`HybridController.update`.

    Attributes
    ----------
    t : float
        Sample time (s).
    T : float
        Thrust command (N), eq (15), to hold until the next sample.
    tau : (3,) ndarray
        Body torque command (N m), eq (34).
    mrp_set : int
        MRP set in force after this sample's jump decision (+1 / -1).
    jumped : bool
        Whether the MRP set switched at this sample.
    law : LawOutput
        All diagnostics of the evaluation whose ``T``, ``tau`` are returned.
    jump : JumpCheck or None
        The jump rule's evaluation when the state was in the jump set (35d), else None.
    capped : bool
        A jump was due but refused because ``max_jumps`` switches already happened (the
        Zeno guard); the commands are those of the set in force.
    """

    t: float
    T: float
    tau: np.ndarray
    mrp_set: int
    jumped: bool
    law: LawOutput
    jump: JumpCheck | None
    capped: bool


# --------------------------------------------------------------------------------------
# The compiled hybrid step: one controller sample, called by HybridController.update and by
# every compiled loop (the batch simulator of mrpquad_ctrl.campaigns).
# --------------------------------------------------------------------------------------

#: Flat float64 layout of the hybrid memory read and written by :func:`hybrid_step_kernel`:
#: ``h`` (MRP set: +1, -1, or 0 = not chosen yet), ``n_jumps``, ``q_prev[0..3]``,
#: ``qr_prev[0..3]`` (lifted quaternions of the last sample), ``has_q_prev``,
#: ``has_qr_prev`` (1.0 once the corresponding previous quaternion exists).
#: Then the integral-action states ``z`` (D11) used at the last sample, their rate ``dz``
#: there, and the time of that sample ``t_prev`` with its flag ``has_t_prev``.
MEM_LAYOUT: tuple[tuple[str, int], ...] = (
    ("h", 1), ("n_jumps", 1), ("q_prev", 4), ("qr_prev", 4), ("has_q_prev", 1),
    ("has_qr_prev", 1), ("z", N_Z), ("dz", N_Z), ("t_prev", 1), ("has_t_prev", 1))
N_MEM = sum(n for _, n in MEM_LAYOUT)
_M_H, _M_NJ, _M_Q, _M_QR, _M_HASQ, _M_HASQR = 0, 1, 2, 6, 10, 11
_M_Z, _M_DZ, _M_T, _M_HAST = 12, 12 + N_Z, 12 + 2 * N_Z, 13 + 2 * N_Z
_DZ = LAW_SLICE["dz"].start
_P_TC, _P_M, _P_G = PARAM_LAYOUT.index("tau_c"), PARAM_LAYOUT.index("m"), PARAM_LAYOUT.index("g")
_Z_UACT = 6  # first entry of u_act in z (law.Z_BLOCKS)

#: Jump-rule codes of :func:`hybrid_step_kernel`. ``"paper"`` and ``"v2_decrease"`` are the
#: rules of :data:`~mrpquad_ctrl.params.JUMP_RULES`; ``"never"`` keeps the initial set for
#: ever (no switching, the "no hysteresis memory" ablation) and ``"memoryless"`` takes the
#: shortest set at every sample (``h = 0``, the memoryless MRP law). The last two are
#: internal to the kernel (campaign variants), not values of ``ControllerParams.jump_rule``.
RULE_CODES: dict[str, int] = {"paper": 0, "v2_decrease": 1, "never": 2, "memoryless": 3}

#: Status bits returned by :func:`hybrid_step_kernel` (a negative status is an error).
STEP_IN_JUMP_SET = 1
STEP_JUMPED = 2
STEP_CAPPED = 4
#: Error statuses: the law in the set in force / in the other set is not finite.
STEP_BAD_LAW = -1
STEP_BAD_OTHER = -2

_THI = LAW_SLICE["theta_err"].start
_Q0 = STATE_SLICE["q"].start
_QR0 = REF_SLICE["qr"].start
_HI = LAW_SLICE["h"].start


@njit(cache=True, error_model="numpy")
def _lift_into(a, k, mem, km, mem_out):
    """Flip the quaternion ``a[k:k+4]`` in place to the sign continuous with the one at
    ``mem[km:km+4]`` (if ``mem[km + ...]`` exists: flag at ``_M_HASQ`` / ``_M_HASQR``) and
    store the lifted quaternion in ``mem_out[km:km+4]``."""
    has = mem[_M_HASQ] if km == _M_Q else mem[_M_HASQR]
    if has != 0.0 and (a[k] * mem[km] + a[k + 1] * mem[km + 1] + a[k + 2] * mem[km + 2]
                       + a[k + 3] * mem[km + 3]) < 0.0:
        for i in range(4):
            a[k + i] = -a[k + i]
    for i in range(4):
        mem_out[km + i] = a[k + i]


@njit(cache=True, error_model="numpy")
def _finite(a):
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def hybrid_step_kernel(x, r, t, mem, P, delta, rule_code, max_jumps, out, other, mem_out):
    """One sample of the hybrid controller, compiled (the one implementation of a sample).

    Controller states: ``z = z_prev + dz_prev (t - t_prev)`` (forward Euler over the
    interval since the last sample for the estimators of D11, the exact zero-order-hold step
    for the actuator model of D13, :func:`~mrpquad_ctrl.law.z_step`; the initial ``mem`` z
    at the first sample, the actuator model at hover thrust); the law
    is evaluated with that ``z`` and its ``dz`` (in the set applied) is remembered.
    Sign lift of ``q`` and ``q_r`` against the previous sample; initial set (``mem`` h = 0:
    the shortest set, :func:`law_kernel` with h = 0 picks it); the law in the set in force;
    if ``|theta_err| >= 1 + delta`` the law in the other set and the jump decision by
    :func:`jump_due`'s formula; at most one switch; the ``max_jumps`` cap.

    Parameters
    ----------
    x : (13,) float64 array
        Measured state; its quaternion is lifted **in place**.
    r : (25,) float64 array
        Reference sample; its quaternion is lifted **in place** (pass a copy of a shared row).
    t : float
        Sample time (s); integrates the integral-action states from the previous sample.
    mem : (N_MEM,) float64 array
        Memory before the sample (:data:`MEM_LAYOUT`). Read only.
    P : (N_PARAM,) float64 array
        :meth:`ControllerParams.as_array`.
    delta : float
        Hysteresis (35b, 35d).
    rule_code : int
        :data:`RULE_CODES`.
    max_jumps : int
        Jump cap; negative: no cap.
    out : (N_LAW_OUT,) float64 array
        Receives the law in the set in force *before* the decision.
    other : (N_LAW_OUT,) float64 array
        Receives the law in the other set, when ``status & STEP_IN_JUMP_SET``.
    mem_out : (N_MEM,) float64 array
        Receives the memory after the sample (may not alias ``mem``).

    Returns
    -------
    status : int
        Bits :data:`STEP_IN_JUMP_SET`, :data:`STEP_JUMPED`, :data:`STEP_CAPPED`; or
        :data:`STEP_BAD_LAW` / :data:`STEP_BAD_OTHER` (a law output not finite; ``mem_out``
        is then meaningless). The commands applied are ``other[0:4]`` if ``STEP_JUMPED``,
        else ``out[0:4]``; the set applied is element ``LAW_SLICE["h"]`` of that output.
    theta_norm : float
        ``|theta_err|`` in the set in force before the decision.
    """
    for i in range(mem.shape[0]):
        mem_out[i] = mem[i]
    _lift_into(x, _Q0, mem, _M_Q, mem_out)
    _lift_into(r, _QR0, mem, _M_QR, mem_out)
    mem_out[_M_HASQ] = 1.0
    mem_out[_M_HASQR] = 1.0
    z = mem_out[_M_Z:_M_Z + N_Z]
    if mem[_M_HAST] != 0.0:
        dt = t - mem[_M_T]
        for i in range(N_Z):
            z[i] = mem[_M_Z + i] + mem[_M_DZ + i] * z_step(dt, P[_P_TC], i)
    elif P[_P_TC] > 0.0 and z[_Z_UACT] == 0.0:
        z[_Z_UACT] = P[_P_M] * P[_P_G]  # D13: the actuator model starts at hover thrust
    mem_out[_M_T] = t
    mem_out[_M_HAST] = 1.0
    h = 0.0 if rule_code == 3 else mem[_M_H]
    if h == 0.0:  # the shortest set (memoryless) or the initial choice
        law_kernel(x, r, z, 0.0, P, out)
        if not _finite(out):
            return STEP_BAD_LAW, np.nan
        if rule_code == 3:
            for i in range(N_Z):
                mem_out[_M_DZ + i] = out[_DZ + i]
            t0, t1, t2 = out[_THI], out[_THI + 1], out[_THI + 2]
            return 0, math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        h = out[_HI]
    law_kernel(x, r, z, h, P, out)
    if not _finite(out):
        return STEP_BAD_LAW, np.nan
    t0, t1, t2 = out[_THI], out[_THI + 1], out[_THI + 2]
    n = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    nj = mem[_M_NJ]
    status = 0
    if rule_code <= 1 and n >= 1.0 + delta:
        status |= STEP_IN_JUMP_SET
        law_kernel(x, r, z, -h, P, other)
        if not _finite(other):
            return STEP_BAD_OTHER, n
        paper = 1.0 if rule_code == 0 else 0.0
        if _due_compiled(n, out[_V2], other[_V2], delta, paper):
            if 0 <= max_jumps <= nj:
                status |= STEP_CAPPED
            else:
                h = -h
                nj += 1.0
                status |= STEP_JUMPED
    mem_out[_M_H] = h
    mem_out[_M_NJ] = nj
    applied = other if status & STEP_JUMPED else out
    for i in range(N_Z):
        mem_out[_M_DZ + i] = applied[_DZ + i]
    return status, n


@cache
def kernel_step(kernel, h_index: int, margin_index: int):
    """A step kernel (the signature of :func:`hybrid_step_kernel`) from a controller written
    as a kernel ``kernel(x, r, h, P, out)`` -- the baselines of :mod:`mrpquad_ctrl.baselines`.

    The sample: the sign lift of ``q`` and ``q_r`` (as :func:`hybrid_step_kernel`); the
    memory ``h`` is the memory's, or at the first sample (``h = 0``) the kernel's own choice:
    ``out[h_index]`` of the output at ``h = 0`` if ``h_index >= 0``, else +1. The kernel is
    evaluated in ``h``; if ``margin_index >= 0`` and ``out[margin_index] > 0`` a jump is due:
    with ``max_jumps >= 0`` jumps made already the step reports ``STEP_CAPPED`` and keeps
    ``h``, otherwise it evaluates the kernel in ``-h`` into ``other``, flips ``h`` and counts
    the jump (``STEP_JUMPED``). ``rule_code`` and ``delta`` are not read (the kernel's
    parameter vector holds its own rule data). Compiled once per process and argument triple.

    Parameters
    ----------
    kernel : numba dispatcher
        ``kernel(x, r, h, P, out)``, ``out[0:4] = T, tau``.
    h_index : int
        Index of the memory the kernel chooses at ``h = 0``, or -1 (start in +1).
    margin_index : int
        Index of the jump margin in ``out`` (a jump is due where it is > 0), or -1 (never).

    Returns
    -------
    numba dispatcher
        The step kernel; used by :class:`HybridController` subclasses and the batch loop of
        :mod:`mrpquad_ctrl.campaigns.batch` alike.
    """

    @njit(error_model="numpy")
    def step(x, r, t, mem, P, delta, rule_code, max_jumps, out, other, mem_out):
        for i in range(mem.shape[0]):
            mem_out[i] = mem[i]
        _lift_into(x, _Q0, mem, _M_Q, mem_out)
        _lift_into(r, _QR0, mem, _M_QR, mem_out)
        mem_out[_M_HASQ] = 1.0
        mem_out[_M_HASQR] = 1.0
        h = mem[_M_H]
        if h == 0.0:
            if h_index >= 0:
                kernel(x, r, 0.0, P, out)
                if not _finite(out):
                    return STEP_BAD_LAW, np.nan
                h = out[h_index]
            else:
                h = 1.0
        kernel(x, r, h, P, out)
        if not _finite(out):
            return STEP_BAD_LAW, np.nan
        mem_out[_M_H] = h
        if margin_index < 0 or not out[margin_index] > 0.0:
            return 0, 0.0
        if 0 <= max_jumps <= mem[_M_NJ]:
            return STEP_IN_JUMP_SET | STEP_CAPPED, 0.0
        kernel(x, r, -h, P, other)
        if not _finite(other):
            return STEP_BAD_OTHER, np.nan
        mem_out[_M_H] = -h
        mem_out[_M_NJ] = mem[_M_NJ] + 1.0
        return STEP_IN_JUMP_SET | STEP_JUMPED, 0.0

    return step


def memory_array(mem: HybridMemory, start: int = 0) -> np.ndarray:
    """:class:`HybridMemory` as the flat :data:`MEM_LAYOUT` vector (``start``: the set to use
    when ``mem.mrp_set`` is 0).

    Parameters
    ----------
    mem : HybridMemory
        The memory.
    start : int
        The set to use when ``mem.mrp_set`` is 0.

    Returns
    -------
    (N_MEM,) ndarray
    """
    a = np.zeros(N_MEM)
    a[_M_H] = mem.mrp_set or start
    a[_M_NJ] = mem.n_jumps
    if mem.q_prev is not None:
        a[_M_Q:_M_Q + 4] = mem.q_prev
        a[_M_HASQ] = 1.0
    if mem.qr_prev is not None:
        a[_M_QR:_M_QR + 4] = mem.qr_prev
        a[_M_HASQR] = 1.0
    if mem.z is not None:
        a[_M_Z:_M_Z + N_Z] = mem.z
    if mem.dz is not None:
        a[_M_DZ:_M_DZ + N_Z] = mem.dz
    if mem.t_prev is not None:
        a[_M_T] = mem.t_prev
        a[_M_HAST] = 1.0
    return a


def memory_from_array(a: np.ndarray) -> HybridMemory:
    """Inverse of :func:`memory_array`: the :class:`HybridMemory` of a flat
    :data:`MEM_LAYOUT` vector (e.g. the memory a compiled loop carried).

    Parameters
    ----------
    a : (N_MEM,) ndarray
        The flat memory.

    Returns
    -------
    HybridMemory
    """
    q = tuple(a[_M_Q:_M_Q + 4].tolist()) if a[_M_HASQ] else None
    qr = tuple(a[_M_QR:_M_QR + 4].tolist()) if a[_M_HASQR] else None
    has_t = bool(a[_M_HAST])
    return HybridMemory(mrp_set=int(a[_M_H]), n_jumps=int(a[_M_NJ]), q_prev=q, qr_prev=qr,
                        z=tuple(a[_M_Z:_M_Z + N_Z].tolist()) if has_t else None,
                        dz=tuple(a[_M_DZ:_M_DZ + N_Z].tolist()) if has_t else None,
                        t_prev=float(a[_M_T]) if has_t else None)


def lift_quaternions(x: np.ndarray, r: np.ndarray, mem: HybridMemory) -> tuple[tuple, tuple]:
    """The sign lift of :func:`hybrid_step_kernel`, for controllers written around it.

    Parameters
    ----------
    x : (13,) float64 ndarray
        Measured state; its quaternion is flipped in place to the sign continuous with
        ``mem.q_prev``.
    r : (25,) float64 ndarray
        Reference sample; its quaternion likewise against ``mem.qr_prev``.
    mem : HybridMemory
        The memory before the sample.

    Returns
    -------
    q, qr : tuple of 4 floats
        The lifted quaternions (the next memory's ``q_prev``, ``qr_prev``).
    """
    m = memory_array(mem)
    lifted = np.empty(N_MEM)
    _lift_into(x, _Q0, m, _M_Q, lifted)
    _lift_into(r, _QR0, m, _M_QR, lifted)
    return (tuple(lifted[_M_Q:_M_Q + 4].tolist()), tuple(lifted[_M_QR:_M_QR + 4].tolist()))


class HybridController:
    """The sampled hybrid controller: MRP-set memory, jump rule (35) and the law (12)-(34).

    Every loop that samples the controller -- :func:`mrpquad_ctrl.simulate_sampled`, the
    controller FMU, a hand-written loop around an outside simulator -- calls :meth:`update`
    once per sample; there is no other implementation of a sample.

    One sample at time ``t``: lift the measured and reference quaternions to the sign
    continuous with the previous sample; if no MRP set is chosen yet, take the one given at
    construction or the shortest set (``|theta_err| <= 1``); evaluate the law in the set in
    force; if ``|theta_err| >= 1 + delta`` (jump set, 35d) evaluate the other set and apply
    the jump rule (:func:`jump_due`); at most one switch per sample; return the commands of
    the set in force after the decision.

    Every reference sample is checked against Assumption 1 (``|p_d''| < g - sqrt(3)(M_p +
    M_v)``, eq 9, and ``e3' R_r e3 >= 0``); the first violation raises an
    :class:`~mrpquad_ctrl.errors.AssumptionWarning` (``warnings.warn``, once per controller,
    see :attr:`assumption_warned`); the law is still evaluated. To check a whole reference
    beforehand use :func:`mrpquad_ctrl.flat.check_reference`. Parameters for which no
    reference at all satisfies eq (9) (``accel_bound <= 0``, e.g. ``M_p = M_v = 100``) are
    refused at construction with an :class:`~mrpquad_ctrl.errors.AssumptionViolation`.

    Parameters
    ----------
    params : ControllerParams, optional
        Gains and model; the paper's (Section VI) when omitted.
    mrp_set : {None, +1, -1}
        Initial MRP set; None picks the shortest set at the first update.
    jump_rule : {"paper", "v2_decrease"}, optional
        Jump rule (see the module docs); default ``params.jump_rule`` (``"paper"``).
    max_jumps : int, optional
        Zeno guard: once this many switches happened, a further due jump is refused and
        reported as ``capped``. None: no cap.

    Examples
    --------
    >>> import mrpquad_ctrl as mq
    >>> from mrpquad_ctrl.trajectory import Hover
    >>> ctrl = mq.HybridController()
    >>> x = mq.initial_state(p=(0.0, 0.0, 0.9))
    >>> u = ctrl.update(0.0, x, Hover(position=(0.0, 0.0, 1.0)).sample(0.0))
    >>> u.mrp_set, u.jumped, round(u.T, 3)
    (1, False, 4.76)
    """

    def __init__(self, params: ControllerParams | None = None, *, mrp_set: int | None = None,
                 jump_rule: str | None = None, max_jumps: int | None = None) -> None:
        if params is None:
            params = ControllerParams()
        if not isinstance(params, ControllerParams):
            raise ParameterTypeError(f"params must be a ControllerParams, "
                                     f"got {type(params).__name__}")
        rule = params.jump_rule if jump_rule is None else jump_rule
        _check_rule(rule)
        if self.checks_assumption1:  # no reference can satisfy eq (9): refuse now, not per sample
            check_accel_bound(params, "HybridController params")
        if mrp_set is not None and (isinstance(mrp_set, bool) or mrp_set not in (1, -1)):
            raise ParameterError(f"mrp_set must be None (shortest set), +1 or -1, "
                                 f"got {mrp_set!r}")
        if max_jumps is not None and (isinstance(max_jumps, bool)
                                      or not isinstance(max_jumps, (int, np.integer))
                                      or max_jumps < 0):
            raise ParameterError(f"max_jumps must be None or an integer >= 0, "
                                 f"got {max_jumps!r}")
        self._params = params
        self._P = params.as_array()
        self._step = hybrid_step_kernel
        self._n_out = N_LAW_OUT
        self._delta = params.delta
        self._rule = rule
        self._start = 0 if mrp_set is None else int(mrp_set)
        self._max_jumps = max_jumps
        self._memory = HybridMemory(mrp_set=self._start)
        self._assumption_warned = False
        self._t_last: float | None = None

    #: Whether :meth:`update` warns about Assumption 1 (a baseline without the MRP position
    #: loop sets False).
    checks_assumption1: ClassVar[bool] = True

    def _use_kernel(self, step, P: np.ndarray, n_out: int) -> None:
        """Run another controller's compiled sample: ``step`` (the signature of
        :func:`hybrid_step_kernel`, e.g. :func:`kernel_step` of a baseline kernel) with its
        parameter vector ``P`` and output size ``n_out``. For subclasses' constructors."""
        P = np.array(P, dtype=float)
        P.setflags(write=False)
        self._step, self._P, self._n_out = step, P, int(n_out)

    def _output(self, flat: np.ndarray):
        """The named view of one flat output (:class:`~mrpquad_ctrl.law.LawOutput`)."""
        return LawOutput(flat)

    def _refuse(self, flat: np.ndarray, x: np.ndarray, r: np.ndarray) -> None:
        """Raise the StateError of a non-finite output ``flat`` at ``(x, r)``."""
        _check_outputs(flat, x, r)
        raise StateError("control law output is not finite")

    def _jump_check(self, status: int, n: float, a: np.ndarray, b: np.ndarray
                    ) -> JumpCheck | None:
        """The :class:`JumpCheck` of a sample in the jump set (MRP law: V2 in both sets)."""
        if not status & STEP_IN_JUMP_SET:
            return None
        return JumpCheck(
            jump=bool(status & (STEP_JUMPED | STEP_CAPPED)), theta_norm=n,
            V2_before=float(a[_V2]), V2_after=float(b[_V2]),
            V2_mrp_before=float(2.0 * np.log1p(a[_TH] @ a[_TH])),
            V2_mrp_after=float(2.0 * np.log1p(b[_TH] @ b[_TH])))

    @property
    def params(self) -> ControllerParams:
        """The controller's parameters."""
        return self._params

    @property
    def step_kernel(self):
        """The compiled sample (:func:`hybrid_step_kernel` for the MRP law) that
        :meth:`update` and the compiled loop of :func:`~mrpquad_ctrl.simulate_sampled` call."""
        return self._step

    @property
    def param_vector(self) -> np.ndarray:
        """The step kernel's parameter vector ``P`` (read-only)."""
        return self._P

    @property
    def n_out(self) -> int:
        """Length of the step kernel's flat output."""
        return self._n_out

    @property
    def rule_code(self) -> int:
        """The jump rule as a :data:`RULE_CODES` value."""
        return RULE_CODES[self._rule]

    @property
    def max_jumps(self) -> int | None:
        """The Zeno cap (None: no cap)."""
        return self._max_jumps

    @property
    def start_set(self) -> int:
        """The initial MRP set given at construction (0: the shortest set)."""
        return self._start

    @property
    def jump_rule(self) -> str:
        """The jump rule in force."""
        return self._rule

    @property
    def memory(self) -> HybridMemory:
        """The hybrid memory (inspect it, or assign a :class:`HybridMemory` to restore it)."""
        return self._memory

    @memory.setter
    def memory(self, value: HybridMemory) -> None:
        if not isinstance(value, HybridMemory):
            raise StateError(f"memory must be a HybridMemory, got {type(value).__name__}")
        self._memory = value
        self._t_last = None  # a restored memory may be an earlier one (FMU state rollback)

    @property
    def mrp_set(self) -> int:
        """MRP set in force (0 before the first update when none was given)."""
        return self._memory.mrp_set

    @property
    def n_jumps(self) -> int:
        """Switches of the MRP set since construction or :meth:`reset`."""
        return self._memory.n_jumps

    def reset(self) -> None:
        """Forget everything: back to the state right after construction."""
        self._memory = HybridMemory(mrp_set=self._start)
        self._t_last = None

    @property
    def assumption_warned(self) -> bool:
        """Whether this controller has warned that a reference sample violates Assumption 1."""
        return self._assumption_warned

    def _check_assumption1(self, t: float, ra: np.ndarray, stacklevel: int = 3) -> None:
        """Warn (once per controller) if the sample ``ra`` violates Assumption 1."""
        accel, tilt = assumption1_terms(ra)
        msg = assumption1_message(float(accel), float(tilt), self._params.accel_bound)
        if msg is not None and math.isfinite(accel) and math.isfinite(tilt):  # NaN: StateError
            self._assumption_warned = True
            warnings.warn(
                f"reference sample at t = {float(t):.6g} s violates Assumption 1 of the paper: "
                f"{msg}. The thrust direction can vanish and convergence is not guaranteed "
                f"(reported once per controller)", AssumptionWarning, stacklevel=stacklevel)

    def _warn_first_violation(self, ts: np.ndarray, R: np.ndarray) -> None:
        """:meth:`_check_assumption1` over the reference rows ``R`` at times ``ts`` (the
        samples a compiled loop ran): warns once, at the first violating row, as the
        per-sample check of :meth:`update` would have."""
        accel, tilt = assumption1_terms(R)
        bad = ~((accel < self._params.accel_bound) & (tilt >= 0.0))
        bad &= np.isfinite(accel) & np.isfinite(tilt)
        for i in np.flatnonzero(bad):  # a screen; assumption1_message decides
            self._check_assumption1(float(ts[i]), R[i], stacklevel=5)
            if self._assumption_warned:
                break

    def update(self, t: float, x, r) -> HybridUpdate:
        """One controller sample: jump decision and commands to hold until the next one.

        Parameters
        ----------
        t : float
            Sample time (s); recorded in the result, not used by the law.
        x : (13,) array_like
            Measured state ``p, v, q, w`` (:mod:`mrpquad_ctrl.signals`).
        r : (25,) array_like
            Reference sample ``pd, vd, ad, jd, sd, qr, wr, dwr``.

        Returns
        -------
        HybridUpdate

        Raises
        ------
        StateError
            Bad input (shape, NaN/inf, a non-unit quaternion), a time ``t`` that is not
            finite or earlier than the previous sample's (time must not go backwards; a
            retry at the same ``t`` is allowed, and assigning :attr:`memory` or
            :meth:`reset` forgets the previous time), or a singular evaluation. The memory
            is left unchanged, so the caller may retry with good input.
        """
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise StateError(f"t must be a real number of seconds, got {t!r}")
        if not math.isfinite(t):
            raise StateError(f"t must be finite, got {t!r}")
        if self._t_last is not None and t < self._t_last:
            raise StateError(f"t = {float(t):.9g} s is earlier than the previous sample's "
                             f"t = {self._t_last:.9g} s: time must not go backwards (call "
                             f"reset() to start again)")
        xa, ra = checked_sample(x, r, copy=True)
        self._t_last = float(t)
        if self.checks_assumption1 and not self._assumption_warned:
            self._check_assumption1(t, ra)
        mem_out = np.empty(N_MEM)
        a = np.empty(self._n_out)
        b = np.empty(self._n_out)
        status, n = self._step(
            xa, ra, float(t), memory_array(self._memory, self._start), self._P, self._delta,
            RULE_CODES[self._rule], -1 if self._max_jumps is None else self._max_jumps,
            a, b, mem_out)
        if status < 0:  # raises the StateError; the memory is left unchanged
            self._refuse(a if status == STEP_BAD_LAW else b, xa, ra)
        chk = self._jump_check(status, n, a, b)
        jumped = bool(status & STEP_JUMPED)
        h = int(mem_out[_M_H])
        self._memory = HybridMemory._trusted(h, int(mem_out[_M_NJ]),
                                             tuple(mem_out[_M_Q:_M_Q + 4].tolist()),
                                             tuple(mem_out[_M_QR:_M_QR + 4].tolist()),
                                             tuple(mem_out[_M_Z:_M_Z + N_Z].tolist()),
                                             tuple(mem_out[_M_DZ:_M_DZ + N_Z].tolist()),
                                             float(mem_out[_M_T]))
        flat = b if jumped else a
        return HybridUpdate(float(t), float(flat[0]), flat[1:4], h, jumped, self._output(flat),
                            chk, bool(status & STEP_CAPPED))
