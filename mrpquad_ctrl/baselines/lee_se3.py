"""Baseline: geometric tracking control on SE(3) (Lee, Leok and McClamroch).

Source: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on
SE(3)", 49th IEEE Conference on Decision and Control (CDC), 2010, pp. 5420-5425
(arXiv:1003.2005). Equation numbers below are those of the CDC paper's Section III
(tracking errors (6)-(7), attitude errors (10)-(11), control inputs (15)-(16), desired
frame (12)-(14)); they were written from the paper's structure and should be checked against
the PDF before being quoted elsewhere.

Frame adaptation. The paper's inertial e3 points *down* and the thrust acts along ``-R e3``;
this project's frame is z-up with thrust ``+T R e3`` and gravity ``-g e3``
(:mod:`mrpquad_ctrl.signals`). With that sign change the inputs (15)-(16) read

    F_d = -k_x e_x - k_v e_v + m g e3 + m p_d''          (the bracket of (15), negated)
    f   = F_d . R e3                                       (15)
    M   = -k_R e_R - k_W e_W + W x J W - J ([W]x R^T R_d W_d - R^T R_d W_d')    (16)

with ``e_x = p - p_d``, ``e_v = v - v_d`` (6)-(7), ``e_R = vee(R_d^T R - R^T R_d) / 2`` (10),
``e_W = W - R^T R_d W_d`` (11). The desired frame (12)-(14): ``b3d = F_d / |F_d|``,
``b1`` from the reference heading ``b1c = R_r e1`` (the reference's ``q_r``),
``b2d = b3d x b1c / |b3d x b1c|``, ``b1d = b2d x b3d``, ``R_d = [b1d b2d b3d]``.

Exact desired rates. ``W_d = vee(R_d^T R_d')`` and ``W_d' = vee(skew(R_d^T R_d''))`` are
analytic (no "W_d = 0" simplification): ``F_d'`` and ``F_d''`` use the reference's jerk and
snap and the closed-loop model with the measured attitude and rate,
``e_v' = (f/m) R e3 - g e3 - p_d''``, ``e_v'' = (f'/m) R e3 + (f/m) R (W x e3) - p_d'''``,
``f' = F_d' . R e3 + F_d . R (W x e3)`` -- the standard the MRP law keeps for
``omega_d, omega_d'`` (:mod:`mrpquad_ctrl.law`); no torque feeds back into ``W_d'``, so the
law is explicit. The unit-vector derivatives follow from ``F = n b``:
``n' = b . F'``, ``b' = (F' - n' b) / n``, ``n'' = b' . F' + b . F''``,
``b'' = (F'' - n'' b - 2 n' b') / n``.

Default gains (:meth:`LeeGains.scaled`). The paper's numerical example (Section V) uses
``m = 4.34 kg``, ``J = diag(0.0820, 0.0845, 0.1377) kg m^2``, ``k_x = 16 m``, ``k_v = 5.6 m``,
``k_R = 8.81``, ``k_W = 2.54``. The translational gains are kept per unit mass
(``k_x / m = 16 s^-2``, ``k_v / m = 5.6 s^-1``: natural frequency 4 rad/s, damping 0.7);
the attitude gains are scaled by ``tr(J) / tr(J_paper)`` (0.0343 for this project's
``J = diag(2.24, 2.90, 5.30) 1e-3``), which keeps ``k_R / J`` and ``k_W / J`` -- the
attitude loop's dynamics -- those of the paper's vehicle: ``k_R = 0.302 N m``,
``k_W = 0.0872 N m s``.

The hybrid memory ``h`` of the kernel's calling convention is ignored (the law is
memoryless; its attitude stability is almost global: the error ``e_R`` vanishes at 180 deg).
The thrust ``f`` is not clipped at zero (the plant model takes any sign).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

import control as ct
import numpy as np
from numba import njit

from ..errors import ParameterError
from ..law import _jmul
from ..params import ControllerParams
from ..rotations import add, cross, dot, qconj, qrot, scale, sub
from .common import N_PARAM, BaselineController, block_slices, kernel_iosys, unit4, vec3

__all__ = ["LEE_BLOCKS", "LEE_SLICE", "N_LEE_OUT", "LeeGains", "LeeSE3Controller",
           "lee_param_vector", "lee_se3_iosys", "lee_se3_kernel"]

#: The paper's example vehicle (Section V): mass (kg), inertia diagonal (kg m^2), gains.
PAPER_VEHICLE = {"m": 4.34, "J": (0.0820, 0.0845, 0.1377),
                 "k_x": 16.0 * 4.34, "k_v": 5.6 * 4.34, "k_R": 8.81, "k_Omega": 2.54}

#: Output layout of :func:`lee_se3_kernel`: ``T`` (N), ``tau`` (N m); ``p_err`` e_x (m),
#: ``v_err`` e_v (m/s); ``att_err`` geodesic angle of R_d^T R (rad); ``e_R`` (10), ``e_W``
#: (11, rad/s); ``F_d`` and its derivatives (N, N/s, N/s^2); the columns ``b1_d, b2_d,
#: b3_d`` of R_d; ``W_d`` (rad/s), ``dW_d`` (rad/s^2) in the desired frame; ``jump_margin``
#: (always -1: no memory).
LEE_BLOCKS: tuple[tuple[str, int], ...] = (
    ("T", 1), ("tau", 3), ("p_err", 3), ("v_err", 3), ("att_err", 1), ("e_R", 3), ("e_W", 3),
    ("F_d", 3), ("dF_d", 3), ("ddF_d", 3), ("b1_d", 3), ("b2_d", 3), ("b3_d", 3),
    ("W_d", 3), ("dW_d", 3), ("jump_margin", 1),
)
LEE_SLICE, N_LEE_OUT = block_slices(LEE_BLOCKS)

_E1 = (1.0, 0.0, 0.0)
_E2 = (0.0, 1.0, 0.0)
_E3 = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class LeeGains:
    """Gains of the geometric controller, eqs (15)-(16).

    Parameters
    ----------
    k_x : float
        Position gain (N/m), > 0.
    k_v : float
        Velocity gain (N s/m), > 0.
    k_R : float
        Attitude gain (N m), > 0.
    k_Omega : float
        Angular-rate gain (N m s/rad), > 0.
    """

    k_x: float
    k_v: float
    k_R: float
    k_Omega: float

    def __post_init__(self) -> None:
        for k, v in zip(("k_x", "k_v", "k_R", "k_Omega"), astuple(self)):
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{k} must be finite and > 0, got {v!r}")

    @classmethod
    def scaled(cls, params: ControllerParams | None = None) -> LeeGains:
        """The paper's gains carried to ``params``' vehicle (see the module docs).

        ``k_x, k_v`` per unit mass; ``k_R, k_Omega`` times ``tr(J) / tr(J_paper)``.

        Parameters
        ----------
        params : ControllerParams, optional
            Model data (the paper's by default).

        Returns
        -------
        LeeGains
        """
        prm = params or ControllerParams()
        s = float(np.trace(prm.J)) / float(sum(PAPER_VEHICLE["J"]))
        per_kg = prm.m / PAPER_VEHICLE["m"]
        return cls(k_x=PAPER_VEHICLE["k_x"] * per_kg, k_v=PAPER_VEHICLE["k_v"] * per_kg,
                   k_R=PAPER_VEHICLE["k_R"] * s, k_Omega=PAPER_VEHICLE["k_Omega"] * s)


def lee_param_vector(params: ControllerParams | None = None,
                     gains: LeeGains | None = None) -> np.ndarray:
    """Parameter vector of :func:`lee_se3_kernel`: ``params.as_array()`` (model data ``m, g,
    J``) then ``k_x, k_v, k_R, k_Omega`` at indices ``N_PARAM .. N_PARAM + 3``.

    Parameters
    ----------
    params : ControllerParams
        Model data.
    gains : LeeGains or None
        Default :meth:`LeeGains.scaled` of ``params``.

    Returns
    -------
    ndarray
        ``params.as_array()`` followed by the gains.
    """
    prm = params or ControllerParams()
    g = gains or LeeGains.scaled(prm)
    return np.concatenate([prm.as_array(), [g.k_x, g.k_v, g.k_R, g.k_Omega]])


@njit(cache=True, error_model="numpy")
def _unit_with_derivs(F, dF, ddF):
    """``b = F / |F|`` and its first two time derivatives from those of ``F``."""
    n = np.sqrt(dot(F, F))
    b = scale(1.0 / n, F)
    dn = dot(b, dF)
    db = scale(1.0 / n, sub(dF, scale(dn, b)))
    ddn = dot(db, dF) + dot(b, ddF)
    ddb = scale(1.0 / n, sub(sub(ddF, scale(ddn, b)), scale(2.0 * dn, db)))
    return b, db, ddb


@njit(cache=True, error_model="numpy")
def _in_frame(b1, b2, b3, c):
    """``R_d c`` for ``R_d = [b1 b2 b3]``."""
    return add(add(scale(c[0], b1), scale(c[1], b2)), scale(c[2], b3))


_KX = N_PARAM


@njit(cache=True, error_model="numpy")
def lee_se3_kernel(x, r, h, P, out):
    """Geometric SE(3) tracking law (15)-(16) with exact ``W_d, W_d'`` (compiled kernel).

    Parameters
    ----------
    x : (13,) float array
        Measured state ``p, v, q, w``.
    r : (25,) float array
        Reference sample ``pd, vd, ad, jd, sd, qr, wr, dwr``.
    h : float
        Hybrid memory; ignored (kept for the common calling convention).
    P : (N_PARAM + 4,) float array
        :func:`lee_param_vector`.
    out : (N_LEE_OUT,) float array
        Written in the layout :data:`LEE_BLOCKS`.
    """
    m, g = P[8], P[9]
    k_x, k_v, k_R, k_W = P[_KX], P[_KX + 1], P[_KX + 2], P[_KX + 3]
    q, w = unit4(x, 6), vec3(x, 10)
    qr, wr, dwr = unit4(r, 15), vec3(r, 19), vec3(r, 22)
    ad, jd, sd = vec3(r, 6), vec3(r, 9), vec3(r, 12)

    # (6)-(7) errors; F_d (bracket of 15, z up) and f (15).
    e_x = sub(vec3(x, 0), vec3(r, 0))
    e_v = sub(vec3(x, 3), vec3(r, 3))
    F = (-k_x * e_x[0] - k_v * e_v[0] + m * ad[0], -k_x * e_x[1] - k_v * e_v[1] + m * ad[1],
         -k_x * e_x[2] - k_v * e_v[2] + m * (g + ad[2]))
    Re3 = qrot(q, _E3)
    dRe3 = qrot(q, cross(w, _E3))
    f = dot(F, Re3)
    # Closed-loop model: e_v' = (f/m) R e3 - g e3 - p_d'', e_v'' with f' and R e3' = R (w x e3).
    a_err = (f / m * Re3[0] - ad[0], f / m * Re3[1] - ad[1], f / m * Re3[2] - g - ad[2])
    dF = (-k_x * e_v[0] - k_v * a_err[0] + m * jd[0], -k_x * e_v[1] - k_v * a_err[1] + m * jd[1],
          -k_x * e_v[2] - k_v * a_err[2] + m * jd[2])
    df = dot(dF, Re3) + dot(F, dRe3)
    j_err = sub(add(scale(df / m, Re3), scale(f / m, dRe3)), jd)
    ddF = (-k_x * a_err[0] - k_v * j_err[0] + m * sd[0],
           -k_x * a_err[1] - k_v * j_err[1] + m * sd[1],
           -k_x * a_err[2] - k_v * j_err[2] + m * sd[2])

    # (12)-(14) desired frame with its derivatives; heading b1c = R_r e1.
    b3, db3, ddb3 = _unit_with_derivs(F, dF, ddF)
    b1c = qrot(qr, _E1)
    db1c = qrot(qr, cross(wr, _E1))
    ddb1c = qrot(qr, add(cross(wr, cross(wr, _E1)), cross(dwr, _E1)))
    C = cross(b3, b1c)
    dC = add(cross(db3, b1c), cross(b3, db1c))
    ddC = add(add(cross(ddb3, b1c), scale(2.0, cross(db3, db1c))), cross(b3, ddb1c))
    b2, db2, ddb2 = _unit_with_derivs(C, dC, ddC)
    b1 = cross(b2, b3)
    db1 = add(cross(db2, b3), cross(b2, db3))
    ddb1 = add(add(cross(ddb2, b3), scale(2.0, cross(db2, db3))), cross(b2, ddb3))
    # W_d = vee(R_d^T R_d'); W_d' = vee of the skew part of R_d^T R_d'' (R_d'^T R_d' is
    # symmetric).
    W_d = (dot(b3, db2), dot(b1, db3), dot(b2, db1))
    dW_d = (0.5 * (dot(b3, ddb2) - dot(b2, ddb3)), 0.5 * (dot(b1, ddb3) - dot(b3, ddb1)),
            0.5 * (dot(b2, ddb1) - dot(b1, ddb2)))

    # (10)-(11) attitude errors; r_i = R e_i, (R_d^T R)_ij = b_i . r_j.
    r1 = qrot(q, _E1)
    r2 = qrot(q, _E2)
    e_R = (0.5 * (dot(b3, r2) - dot(b2, Re3)), 0.5 * (dot(b1, Re3) - dot(b3, r1)),
           0.5 * (dot(b2, r1) - dot(b1, r2)))
    qc = qconj(q)
    Wd_b = qrot(qc, _in_frame(b1, b2, b3, W_d))  # R^T R_d W_d
    dWd_b = qrot(qc, _in_frame(b1, b2, b3, dW_d))  # R^T R_d W_d'
    e_W = sub(w, Wd_b)

    # (16) moment.
    Jw = _jmul(P, w)
    Jff = _jmul(P, sub(cross(w, Wd_b), dWd_b))
    tau = sub(add(add(scale(-k_R, e_R), scale(-k_W, e_W)), cross(w, Jw)), Jff)
    cos_a = 0.5 * (dot(b1, r1) + dot(b2, r2) + dot(b3, Re3) - 1.0)
    att = np.arctan2(np.sqrt(dot(e_R, e_R)), cos_a)

    out[0] = f
    out[1], out[2], out[3] = tau
    out[4], out[5], out[6] = e_x
    out[7], out[8], out[9] = e_v
    out[10] = att
    out[11], out[12], out[13] = e_R
    out[14], out[15], out[16] = e_W
    out[17], out[18], out[19] = F
    out[20], out[21], out[22] = dF
    out[23], out[24], out[25] = ddF
    out[26], out[27], out[28] = b1
    out[29], out[30], out[31] = b2
    out[32], out[33], out[34] = b3
    out[35], out[36], out[37] = W_d
    out[38], out[39], out[40] = dW_d
    out[41] = -1.0


class LeeSE3Controller(BaselineController):
    """Sampled geometric SE(3) controller with the :class:`HybridController` interface.

    No memory: ``mrp_set`` stays +1, ``jumped`` is always False. ``update(t, x, r).law`` is a
    :class:`~mrpquad_ctrl.baselines.common.KernelOutput` in the layout :data:`LEE_BLOCKS`.

    Parameters
    ----------
    params : ControllerParams, optional
        Model data ``m, g, J`` (its MRP gains are not used).
    gains : LeeGains, optional
        Default :meth:`LeeGains.scaled` of ``params``.
    """

    kernel = lee_se3_kernel
    slices = LEE_SLICE

    def __init__(self, params: ControllerParams | None = None,
                 gains: LeeGains | None = None) -> None:
        prm = params or ControllerParams()
        self.gains = gains or LeeGains.scaled(prm)
        super().__init__(prm, lee_param_vector(prm, self.gains), mrp_set=1)


def lee_se3_iosys(params: ControllerParams | None = None, gains: LeeGains | None = None,
                  name: str = "ctrl", diagnostics: tuple[str, ...] = ()
                  ) -> ct.NonlinearIOSystem:
    """:func:`lee_se3_kernel` as a python-control block (inputs ``p, v, q, w`` and the
    reference; outputs ``T``, ``tau[0..2]`` and ``diagnostics`` from :data:`LEE_BLOCKS`).

    Parameters
    ----------
    params : ControllerParams, optional
        Model data.
    gains : LeeGains, optional
        Gains.
    name : str
        System name.
    diagnostics : tuple of str
        Extra outputs (names of :data:`LEE_BLOCKS`).

    Returns
    -------
    control.NonlinearIOSystem
    """
    prm = params or ControllerParams()
    return kernel_iosys(lee_se3_kernel, lee_param_vector(prm, gains), LEE_SLICE, name=name,
                        diagnostics=diagnostics, params=prm)
