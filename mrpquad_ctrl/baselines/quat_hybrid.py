"""Baseline: quaternion-based hysteretic hybrid attitude tracking on the MRP position loop.

Source: C. G. Mayhew, R. G. Sanfelice, A. R. Teel, "Quaternion-based hybrid control for
robust global attitude tracking", IEEE Transactions on Automatic Control 56(11), 2011,
pp. 2555-2566: the hysteretic hybrid feedback of Section IV (memory ``h`` in {-1, +1}, flow
set ``h q~0 >= -delta``, jump set ``h q~0 <= -delta``, jump map ``h -> -h``) with the
tracking feed-forward of their rigid-body tracking controller. Equation numbers of that
paper are not quoted here (not checked against the PDF); the law below is written out in
full and its Lyapunov decrease is derived in these notes.

Attitude law. With the body-frame error ``q~ = q_d* ⊗ q`` (``E = R_d^T R``, as in
:mod:`mrpquad_ctrl.law`), its rate ``w~ = w - E^T w_d`` (``E' = E [w~]x``), and the plant
``J w' = -w x J w + tau``:

    tau = -c h q~_v - K_w w~ + w x J w + J (E^T w_d' - w~ x E^T w_d)

gives ``J w~' = -c h q~_v - K_w w~``; with ``V = 2 c (1 - h q~0) + w~^T J w~ / 2`` and
``q~0' = -q~_v^T w~ / 2``, ``V' = -K_w |w~|^2`` along flows, and a jump (``h q~0 <= -delta``)
lowers ``V`` by ``4 c |q~0| >= 4 c delta``. The sample rule here jumps when
``h q~0 < -delta`` (strictly), at most once per sample.

Position loop and desired attitude: the MRP law's, unchanged. The kernel calls
:func:`~mrpquad_ctrl.law.law_kernel` (with ``h = 0``: the parts used do not depend on the MRP
set) into the tail of its own output vector and reads ``T = m |u_p|`` (15)-(16) and
``q_d, w_d, w_d'`` ((24)-(30) of the MRP paper, exact) from it at the offsets of
:data:`~mrpquad_ctrl.law.LAW_SLICE`. The comparison therefore isolates the attitude loop.

Default gains (:meth:`QuatGains.scaled`): the small-angle linearisation of the MRP law's
attitude loop, so that against ``mrp_hybrid`` (same position loop) only the large-angle
geometry and the switching differ. Near the desired attitude, with ``theta~ ~ angle / 4``
and ``theta~' ~ w~ / 4``, (32) and (34) give ``tau ~ -(k_omega k_theta + k_q) angle / 4 -
(k_omega + k_theta J / 4) w~``; with ``q~_v ~ angle / 2`` this law gives ``tau ~ -c angle / 2
- K_w w~``. Hence ``c = (k_omega k_theta + k_q) / 2`` (1.0 N m with Section VI's gains) and
``K_w = k_omega + k_theta tr(J) / 12`` (0.097 N m s, the axis-mean of ``k_theta J / 4``).
:meth:`QuatGains.from_lee` gives instead the linearisation of the Lee baseline
(``c = 2 k_R``, ``K_w = k_Omega``). Hysteresis ``delta``: the MRP law's switching angle;
``|theta| = 1 + delta_mrp`` is the rotation ``4 atan(1 + delta_mrp)``, i.e.
``h q~0 = cos(2 atan(1 + delta_mrp))``, so
``delta = ((1 + delta_mrp)^2 - 1) / ((1 + delta_mrp)^2 + 1)`` (0.0582 for 0.06).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import control as ct
import numpy as np
from numba import njit

from ..errors import ParameterError
from ..law import LAW_SLICE, N_LAW_OUT, N_Z, _jmul, law_kernel
from ..params import ControllerParams
from ..rotations import add, cross, qconj, qmul, qrot, scale, sub
from .common import (
    N_PARAM,
    BaselineController,
    block_slices,
    geodesic_angle,
    kernel_iosys,
    unit4,
    vec3,
)
from .lee_se3 import LeeGains

__all__ = ["N_QH_OUT", "QH_BLOCKS", "QH_SLICE", "QuatGains", "QuatHybridController",
           "quat_hybrid_iosys", "quat_hybrid_kernel", "quat_param_vector"]

#: Output layout of :func:`quat_hybrid_kernel`: ``T`` (N), ``tau`` (N m), ``p_err`` (m),
#: ``att_err`` geodesic angle of R_d^T R (rad), ``q_err`` (q~), ``h`` the memory used,
#: ``w_err`` (w~, rad/s), ``jump_margin`` ``-delta - h q~0`` (the rule jumps where > 0), then
#: ``law``: the MRP law's whole output (:data:`~mrpquad_ctrl.law.LAW_SLICE` offsets within).
QH_BLOCKS: tuple[tuple[str, int], ...] = (
    ("T", 1), ("tau", 3), ("p_err", 3), ("att_err", 1), ("q_err", 4), ("h", 1), ("w_err", 3),
    ("jump_margin", 1), ("law", N_LAW_OUT),
)
QH_SLICE, N_QH_OUT = block_slices(QH_BLOCKS)

_L0 = QH_SLICE["law"].start
_QD = _L0 + LAW_SLICE["q_d"].start
_WD = _L0 + LAW_SLICE["w_d"].start
_DWD = _L0 + LAW_SLICE["dw_d"].start
_PE = _L0 + LAW_SLICE["p_err"].start
_C = N_PARAM
_Z0 = np.zeros(N_Z)  # the MRP law's integral states: not used by this baseline
_JM = QH_SLICE["jump_margin"].start


def mrp_to_quat_hysteresis(delta_mrp: float) -> float:
    """Quaternion hysteresis with the MRP law's switching angle (see the module docs)."""
    s = (1.0 + delta_mrp) ** 2
    return (s - 1.0) / (s + 1.0)


@dataclass(frozen=True)
class QuatGains:
    """Gains of the hybrid quaternion attitude law.

    Parameters
    ----------
    c : float
        Quaternion error gain (N m), > 0.
    k_omega : float
        Rate error gain K_w (N m s/rad), > 0.
    delta : float
        Hysteresis, 0 < delta < 1.
    """

    c: float
    k_omega: float
    delta: float

    def __post_init__(self) -> None:
        for k, v in zip(("c", "k_omega", "delta"), astuple(self)):
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{k} must be finite and > 0, got {v!r}")
        if not self.delta < 1.0:
            raise ParameterError(f"delta must be < 1 (|q~0| <= 1), got {self.delta}")

    @classmethod
    def scaled(cls, params: ControllerParams | None = None) -> QuatGains:
        """The MRP law's small-angle attitude loop (module docs), delta from ``params.delta``.

        Parameters
        ----------
        params : ControllerParams, optional
            Model data and position-loop gains.

        Returns
        -------
        QuatGains
        """
        prm = params or ControllerParams()
        return cls(c=0.5 * (prm.k_omega * prm.k_theta + prm.k_q),
                   k_omega=prm.k_omega + prm.k_theta * float(np.trace(prm.J)) / 12.0,
                   delta=mrp_to_quat_hysteresis(prm.delta))

    @classmethod
    def from_lee(cls, params: ControllerParams | None = None) -> QuatGains:
        """``c = 2 k_R``, ``K_w = k_Omega`` of :meth:`LeeGains.scaled` (the Lee baseline's
        small-angle attitude loop), delta from ``params.delta``.

        Parameters
        ----------
        params : ControllerParams, optional
            Model data and position-loop gains.

        Returns
        -------
        QuatGains
        """
        prm = params or ControllerParams()
        lee = LeeGains.scaled(prm)
        return cls(c=2.0 * lee.k_R, k_omega=lee.k_Omega, delta=mrp_to_quat_hysteresis(prm.delta))


def quat_param_vector(params: ControllerParams | None = None,
                      gains: QuatGains | None = None) -> np.ndarray:
    """Parameter vector of :func:`quat_hybrid_kernel`: ``params.as_array()`` (the MRP law's,
    read by :func:`law_kernel`) then ``c, K_w, delta`` at ``N_PARAM .. N_PARAM + 2``.

    Parameters
    ----------
    params : ControllerParams
        Gains and model.
    gains : QuatGains or None
        Default :meth:`QuatGains.scaled` of ``params``.

    Returns
    -------
    ndarray
        ``params.as_array()`` followed by the gains.
    """
    prm = params or ControllerParams()
    g = gains or QuatGains.scaled(prm)
    return np.concatenate([prm.as_array(), [g.c, g.k_omega, g.delta]])


@njit(cache=True, error_model="numpy")
def quat_hybrid_kernel(x, r, h, P, out):
    """Hybrid quaternion attitude law on the MRP position loop (compiled kernel).

    Parameters
    ----------
    x : (13,) float array
        Measured state ``p, v, q, w``.
    r : (25,) float array
        Reference sample.
    h : float
        Memory: +1 or -1; 0 picks ``sign(q~0)`` (memoryless).
    P : (N_PARAM + 3,) float array
        :func:`quat_param_vector`.
    out : (N_QH_OUT,) float array
        Written in the layout :data:`QH_BLOCKS` (the MRP law's output in ``out["law"]``).
    """
    c, k_w, delta = P[_C], P[_C + 1], P[_C + 2]
    law_kernel(x, r, _Z0, 0.0, P, out[_L0:])
    q_d = unit4(out, _QD)  # unit already; normalising costs nothing of note
    w_d, dw_d = vec3(out, _WD), vec3(out, _DWD)
    q, w = unit4(x, 6), vec3(x, 10)

    q_err = qmul(qconj(q_d), q)
    hh = h + (1.0 - np.abs(h)) * np.copysign(1.0, q_err[0])
    qe_c = qconj(q_err)
    Et_wd = qrot(qe_c, w_d)  # E^T w_d
    w_err = sub(w, Et_wd)
    ff = sub(qrot(qe_c, dw_d), cross(w_err, Et_wd))  # d/dt (E^T w_d)
    Jw = _jmul(P, w)
    tau = add(add(scale(-c * hh, (q_err[1], q_err[2], q_err[3])), scale(-k_w, w_err)),
              add(cross(w, Jw), _jmul(P, ff)))

    out[0] = out[_L0]  # T = m |u_p| (15)
    out[1], out[2], out[3] = tau
    out[4], out[5], out[6] = vec3(out, _PE)
    out[7] = geodesic_angle(q_err)
    out[8], out[9], out[10], out[11] = q_err
    out[12] = hh
    out[13], out[14], out[15] = w_err
    out[16] = -delta - hh * q_err[0]


class QuatHybridController(BaselineController):
    """Sampled hybrid quaternion controller with the :class:`HybridController` interface.

    Memory ``h`` (reported as ``mrp_set``): the one given, else ``sign(q~0)`` at the first
    sample; jump ``h -> -h`` when ``h q~0 < -delta`` (``jump_margin > 0``). ``q`` and
    ``q_r`` are sign-lifted between samples (the memory is meaningful only for a continuous
    error quaternion). ``update(...).law`` is a
    :class:`~mrpquad_ctrl.baselines.common.KernelOutput` in the layout :data:`QH_BLOCKS`.

    Parameters
    ----------
    params : ControllerParams, optional
        The MRP law's position loop gains and model (Section VI defaults).
    gains : QuatGains, optional
        Default :meth:`QuatGains.scaled`.
    mrp_set : {None, +1, -1}
        Initial memory.
    max_jumps : int, optional
        Zeno guard.
    """

    kernel = quat_hybrid_kernel
    slices = QH_SLICE
    h_index = QH_SLICE["h"].start
    margin_index = QH_SLICE["jump_margin"].start
    checks_assumption1 = True

    def __init__(self, params: ControllerParams | None = None, gains: QuatGains | None = None,
                 *, mrp_set: int | None = None, max_jumps: int | None = None) -> None:
        prm = params or ControllerParams()
        self.gains = gains or QuatGains.scaled(prm)
        super().__init__(prm, quat_param_vector(prm, self.gains), mrp_set=mrp_set,
                         max_jumps=max_jumps)



def quat_hybrid_iosys(params: ControllerParams | None = None, gains: QuatGains | None = None,
                      mrp_set: int = 1, name: str = "ctrl",
                      diagnostics: tuple[str, ...] = ()) -> ct.NonlinearIOSystem:
    """:func:`quat_hybrid_kernel` as a python-control block; the memory ``h`` is the
    python-control parameter ``mrp_set`` (owned by the caller, as for
    :func:`~mrpquad_ctrl.iosys.controller_iosys`).

    Parameters
    ----------
    params : ControllerParams, optional
        Gains and model.
    gains : QuatGains, optional
        Attitude gains.
    mrp_set : {+1, -1}
        Default of the memory parameter ``mrp_set``.
    name : str
        System name.
    diagnostics : tuple of str
        Extra outputs (names of :data:`QH_BLOCKS`).

    Returns
    -------
    control.NonlinearIOSystem
    """
    prm = params or ControllerParams()
    return kernel_iosys(quat_hybrid_kernel, quat_param_vector(prm, gains), QH_SLICE,
                        name=name, mrp_set=mrp_set, diagnostics=diagnostics, params=prm)
