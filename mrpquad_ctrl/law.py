"""The MRP hybrid backstepping control law, eqs (12)-(34), as pure functions.

This module is the single source of the control law's math. Everything else (python-control
systems, simulators, FMU, CLI) adapts signals around :func:`control_law` /
:func:`control_law_batch`, which call one compiled kernel, :func:`law_kernel`.

Notation (paper -> code): p~ = ``p_err``, v~ = ``v_err`` (12); u_p = ``u_p`` (16) and its
exact time derivatives ``du_p``, ``ddu_p``; alpha (24); R_d = B R_r (25)-(26) held as the
quaternion ``q_d``; omega_d and omega_d' (27)-(30) ``w_d``, ``dw_d``; theta~ (MRP attitude
error) ``theta_err``; omega* (32) ``w_star`` with its exact derivative ``dw_star``;
omega~ = omega - omega* ``w_err``; varsigma (33) ``varsigma``; V1 (20), W (22), V2 (36);
k_q the attitude weight (below).

Consistent frames (docs/theory/departures.md): the attitude error is the body-frame
E = R_d^T R (D2), whose MRP is ``theta_err`` with R(theta_err) = E (D1); (33) is taken as
``varsigma = M(theta, |u_p| e3)^T R_d^T dV1/dv~`` with
``M(theta, u) = (-8 [theta]x [u]x - 4 (1 - |theta|^2) [u]x) / (1 + |theta|^2)^2`` (fact 3);
the upper limit of the integral in (20) is ``k_p (p~ + v~)`` (fact 4), ``k_p (p~ + c_v v~)``
with the position-loop time scale ``c_v`` (D14; ``c_v = 1`` is the paper); omega_d is the exact
angular velocity of R_d including its e3 part (fact 5; the paper's choice is an option); the
last term of (30) is ``3 u_p (u_p' du_p)^2 / |u_p|^5`` (fact 6).

Derivatives are analytic: the closed-loop acceleration needed by du_p uses the controller's
own model (6a) with the measured attitude, ``v~' = |u_p| R e3 - g e3 - p_d''``, and ddu_p
uses the measured body rate through ``d(R e3)/dt = R (w x e3)``; omega* depends on state
and reference only, so tau is explicit (no algebraic loop).

Attitude weight ``k_q`` (default 1, the paper). With the MRP kinematics (31),
``theta' = G(theta) w_e``, ``G = ((1 - |theta|^2) I + 2 [theta]x + 2 theta theta^T) / 4``, and
``w_e = w - E^T w_d`` the body rate of E, one has ``theta^T G(theta) = (1 + |theta|^2) theta^T / 4``,
hence ``d/dt 2 ln(1 + |theta|^2) = theta^T w_e``. Weighting that term of (36),

    V2 = k_b V1 + 2 k_q ln(1 + |theta~|^2) + 1/2 w~^T J w~,

and using ``V1' = V1'_(21) + theta~^T varsigma`` (the coupling through the thrust direction
error, cancelled by varsigma), ``w_e = w~ + w* - E^T w_d``, ``J w~' = -w x J w + tau - J w*'``:

    V2' = k_b V1'_(21) + k_b theta~^T varsigma + k_q theta~^T (w~ + w* - E^T w_d)
          + w~^T (tau - w x J w - J w*').

The choices ``w* = -k_theta theta~ + E^T w_d - (k_b / k_q) varsigma`` (32) and
``tau = J w*' + w x J w - k_omega w~ - k_q theta~`` (34) cancel the cross terms
``k_b theta~^T varsigma`` and ``k_q theta~^T w~`` and leave

    V2' = k_b V1'_(21) - k_q k_theta |theta~|^2 - k_omega |w~|^2
        <= -k_b W - k_q k_theta |theta~|^2 - k_omega |w~|^2          (37 with k_q).

``k_q`` scales the attitude stiffness: for small errors ``tau ~ -k_q theta~`` and
``theta~ ~ angle / 4``, so the attitude loop's stiffness per unit inertia is ``k_q / (4 J)``;
``k_q`` (and ``k_omega``) proportional to J carries the paper's attitude dynamics to another
vehicle. With ``k_q = 1`` every operation reduces exactly to the paper's law (bit for bit).

Hybrid memory: ``h`` in {+1, -1} selects the original or shadow MRP set of the error
quaternion ``q_err = q_d* ⊗ q`` (``theta_err = h q_err,v / (1 + h q_err,0)``); ``h = 0`` picks
the set with |theta_err| <= 1 memorylessly. The kernel normalises ``q`` and ``q_r``; the
public wrappers reject quaternions that are not unit to within :data:`QUAT_TOL`.
"""

from __future__ import annotations

import os
import threading
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .errors import ParameterError, StateError
from .params import PARAM_LAYOUT, ControllerParams
from .rotations import add, axpy, cross, dot, mrp_of_quat, mrp_rate, qconj, qmul, qrot, scale, sub
from .signals import N_REF, N_STATE, REF_SLICE, STATE_SLICE

#: Accepted deviation of | |q| - 1 | for measured and reference quaternions.
QUAT_TOL = 1e-6
#: Length of the parameter vector the kernel reads (:meth:`ControllerParams.as_array`).
N_PARAM = len(PARAM_LAYOUT)
#: Controller states of the law (integral action, D11): ``xi[0..2]`` (force estimator, m/s^2)
#: and ``zeta[0..2]`` (torque estimator, N m). All zero and constant when ``k_i = k_iw = 0``.
#: Then the rotor-lag compensation's model of the wrench the rotors deliver, ``u_act`` =
#: (T, tau) (N, N m; D13), all zero and constant when ``tau_c = 0``.
Z_BLOCKS: tuple[tuple[str, int], ...] = (("xi", 3), ("zeta", 3), ("u_act", 4))
N_Z = 10
@njit(cache=True, error_model="numpy")
def z_step(dt, tau_c, i):
    """Step that advances controller state ``i`` over a sample interval ``dt`` in the sampled
    controller: ``z_i += z_step * dz_i``. ``dt`` (forward Euler) for the estimators (D11);
    for the actuator model ``u_act`` (D13) its exact zero-order-hold step,
    ``tau_c (1 - exp(-dt / tau_c))`` (``dz = (u - u_act) / tau_c``), which stays stable for
    any ``dt / tau_c`` (forward Euler would not beyond 2).

    Parameters
    ----------
    dt : float
        Sample interval (s).
    tau_c : float
        The law's rotor-lag compensation time constant (s; 0 = off).
    i : int
        Index into ``z`` (:data:`Z_BLOCKS`).

    Returns
    -------
    float
        The step (s).
    """
    if i >= 6 and tau_c > 0.0:
        return tau_c * -np.expm1(-dt / tau_c)
    return dt


def active_states(params: ControllerParams) -> np.ndarray:
    """Indices into ``z`` (:data:`Z_BLOCKS`) of the controller states that are on.

    Parameters
    ----------
    params : ControllerParams
        ``xi`` with ``k_i > 0``, ``zeta`` with ``k_iw > 0``, ``u_act`` with ``tau_c > 0``.

    Returns
    -------
    ndarray of int
        The indices (empty for the paper's static law). A state that is off is a constant
        (its rate is zero), not a state: python-control blocks and linearizations leave it
        out.
    """
    on = ([params.k_i > 0.0] * 3 + [params.k_iw > 0.0] * 3 + [params.tau_c > 0.0] * 4)
    return np.flatnonzero(on)


#: Smoothing speed of |v_d| in the parasitic-drag feed-forward (m/s): |v| -> sqrt(|v|^2 + eps^2)
#: keeps its second derivative bounded at v_d = 0 (D12).
DRAG_V_EPS = 0.1

# Parallel batches (prange) run on numba's "workqueue" threading layer unless the user chose
# one (NUMBA_THREADING_LAYER): the default pick here, GNU OpenMP, aborts every child that a
# process forks after one parallel call ("fork() called from a process already using GNU
# OpenMP"), which hangs multiprocessing.Pool on Linux. workqueue is fork-safe; it is not
# safe for parallel kernels launched concurrently from several threads, so
# control_law_batch serialises its launches with a lock (the batch itself is parallel).
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
_BATCH_LOCK = threading.Lock()

#: Output layout of the kernel: name -> size. ``LAW_SLICE[name]`` indexes the flat output.
LAW_BLOCKS: tuple[tuple[str, int], ...] = (
    ("T", 1), ("tau", 3),
    ("p_err", 3), ("v_err", 3), ("a_err", 3),
    ("sat_p", 3), ("sat_v", 3),
    ("u_p", 3), ("du_p", 3), ("ddu_p", 3),
    ("alpha", 3), ("dalpha", 3), ("ddalpha", 3),
    ("q_d", 4), ("w_d", 3), ("dw_d", 3),
    ("q_err", 4), ("h", 1), ("theta_err", 3), ("dtheta_err", 3),
    ("w_star", 3), ("w_err", 3), ("dw_star", 3), ("varsigma", 3),
    ("V1", 1), ("W", 1), ("V2", 1), ("V2dot_bound", 1),
    ("d_hat", 3), ("tau_hat", 3), ("dz", N_Z), ("f_drag", 3),
)
LAW_SLICE: dict[str, slice] = {}
_k = 0
for _name, _n in LAW_BLOCKS:
    LAW_SLICE[_name] = slice(_k, _k + _n)
    _k += _n
#: Length of the kernel's flat output vector.
N_LAW_OUT = _k
del _k, _name, _n

_E3 = (0.0, 0.0, 1.0)


@njit(cache=True, error_model="numpy")
def _sat(s, M):
    """sigma(s) = M tanh(s/M) (Section VI) with its first and second derivatives."""
    t = np.tanh(s / M)
    d1 = 1.0 - t * t
    return M * t, d1, -2.0 * t * d1 / M


@njit(cache=True, error_model="numpy")
def _raise_level(s, M, up):
    """Level of a vertical saturation (D16): ``up M`` where ``s < 0`` (the side where sigma
    raises the thrust), ``M`` where ``s >= 0`` (the side Assumption 1 bounds). Exactly ``M``
    when ``up = 1``."""
    return M + (up - 1.0) * M * (0.5 - 0.5 * np.copysign(1.0, s))


@njit(cache=True, error_model="numpy")
def _logcosh(x):
    """log(cosh(x)) without overflow (for the integral of sigma in V1, eq 20)."""
    a = np.abs(x)
    return a + np.log1p(np.exp(-2.0 * a)) - np.log(2.0)


@njit(cache=True, error_model="numpy")
def _leak(s, M):
    """Anti-windup leak of an estimator state (D11) with its derivative:
    ``sign(s) max(0, |s| - 2 M)^2 / M`` (per second), zero inside ``|s| <= 2 M``, C1."""
    e = np.maximum(np.abs(s) - 2.0 * M, 0.0)
    return np.copysign(1.0, s) * e * e / M, 2.0 * e / M


@njit(cache=True, error_model="numpy")
def _estimate(s, M, gain, g_s, dg_s):
    """Time derivatives of a bounded estimate ``M tanh(s / M)`` (D11) whose state obeys
    ``s' = gain g_s - leak(s)``, with ``g_s'`` = ``dg_s``: returns the estimate's first and
    second derivatives and ``s'``."""
    _, d1, d2 = _sat(s, M)
    lk, dlk = _leak(s, M)
    sd = gain * g_s - lk
    sdd = gain * dg_s - dlk * sd
    return d1 * sd, d2 * sd * sd + d1 * sdd, sd


@njit(cache=True, error_model="numpy")
def _predicted(x, r, z, P, tc):
    """The measured state and the reference sample predicted ``tc`` ahead (D13).

    State: one Euler step of the controller's model (6) with the wrench the rotors deliver
    now, ``u_act = z[6:10]`` (the actuator model's states): ``p + tc v``,
    ``v + tc (T_act/m R e3 - g e3 - f + d_hat)`` with the drag feed-forward ``f`` and the
    force estimate, ``q + (tc / 2) q (0, w)`` (normalised by the kernel),
    ``w + tc J^-1 (tau_act - w x J w)``. Reference: its Taylor series from the sample's own
    derivatives (``p_d`` to snap, ``q_r`` by its rate, ``w_r`` by ``w_r'``). With ``tc = 0``
    both are ``x``, ``r`` exactly. Returns two tuples (13, 25).
    """
    m, g, M_i = P[8], P[9], P[22]
    q = (x[6], x[7], x[8], x[9])
    nq = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    qn = (q[0] / nq, q[1] / nq, q[2] / nq, q[3] / nq)
    w = (x[10], x[11], x[12])
    Re3 = qrot(qn, _E3)
    f, _, _ = drag_feedforward(r, P)
    Ta = z[6] / m
    acc = (Ta * Re3[0] - f[0] + M_i * np.tanh(z[0] / M_i),
           Ta * Re3[1] - f[1] + M_i * np.tanh(z[1] / M_i),
           Ta * Re3[2] - g - f[2] + M_i * np.tanh(z[2] / M_i))
    dq = qmul(q, (0.0, w[0], w[1], w[2]))
    Jw = _jmul(P, w)
    rhs = sub((z[7], z[8], z[9]), cross(w, Jw))
    # J^-1 rhs by the adjugate (J symmetric positive definite, validated)
    a, b, c = P[10], P[11], P[12]
    d, e, f2 = P[14], P[15], P[18]
    det = a * (d * f2 - e * e) - b * (b * f2 - e * c) + c * (b * e - d * c)
    dw = ((d * f2 - e * e) * rhs[0] + (c * e - b * f2) * rhs[1] + (b * e - c * d) * rhs[2],
          (c * e - b * f2) * rhs[0] + (a * f2 - c * c) * rhs[1] + (b * c - a * e) * rhs[2],
          (b * e - c * d) * rhs[0] + (b * c - a * e) * rhs[1] + (a * d - b * b) * rhs[2])
    h2 = 0.5 * tc
    xp = (x[0] + tc * x[3], x[1] + tc * x[4], x[2] + tc * x[5],
          x[3] + tc * acc[0], x[4] + tc * acc[1], x[5] + tc * acc[2],
          q[0] + h2 * dq[0], q[1] + h2 * dq[1], q[2] + h2 * dq[2], q[3] + h2 * dq[3],
          w[0] + tc * dw[0] / det, w[1] + tc * dw[1] / det, w[2] + tc * dw[2] / det)
    t2, t3, t4 = tc * tc / 2.0, tc * tc * tc / 6.0, tc * tc * tc * tc / 24.0
    qr = (r[15], r[16], r[17], r[18])
    dqr = qmul(qr, (0.0, r[19], r[20], r[21]))
    rp = (r[0] + tc * r[3] + t2 * r[6] + t3 * r[9] + t4 * r[12],
          r[1] + tc * r[4] + t2 * r[7] + t3 * r[10] + t4 * r[13],
          r[2] + tc * r[5] + t2 * r[8] + t3 * r[11] + t4 * r[14],
          r[3] + tc * r[6] + t2 * r[9] + t3 * r[12],
          r[4] + tc * r[7] + t2 * r[10] + t3 * r[13],
          r[5] + tc * r[8] + t2 * r[11] + t3 * r[14],
          r[6] + tc * r[9] + t2 * r[12], r[7] + tc * r[10] + t2 * r[13],
          r[8] + tc * r[11] + t2 * r[14],
          r[9] + tc * r[12], r[10] + tc * r[13], r[11] + tc * r[14],
          r[12], r[13], r[14],
          qr[0] + h2 * dqr[0], qr[1] + h2 * dqr[1], qr[2] + h2 * dqr[2], qr[3] + h2 * dqr[3],
          r[19] + tc * r[22], r[20] + tc * r[23], r[21] + tc * r[24],
          r[22], r[23], r[24])
    return xp, rp


@njit(cache=True, error_model="numpy")
def drag_feedforward(r, P):
    """Rotor and parasitic drag feed-forward f(t) (m/s^2, inertial) and its exact first two
    time derivatives, from the reference sample alone (D12).

    ``f = R_r (s D_l + n D_q) R_r' v_d``: ``D_l = diag(drag_lin)``, ``D_q = diag(drag_quad)``,
    ``s = sqrt(|a_d + g e3| / g)`` (rotor speed relative to hover: RotorPy's H-force is
    proportional to rotor speed), ``n = sqrt(|v_d|^2 + DRAG_V_EPS^2)``. It enters the law as
    an added reference acceleration (the drag the thrust must overcome); its derivatives use
    ``j_d``, ``s_d``, ``w_r``, ``w_r'`` of the sample.

    Parameters
    ----------
    r : (25,) array or tuple
        Reference sample.
    P : (N_PARAM,) array
        :meth:`ControllerParams.as_array` (``drag_lin``, ``drag_quad``, ``g``).

    Returns
    -------
    f, df, ddf : tuples of 3 floats
        The feed-forward (m/s^2, inertial) and its first and second time derivatives.
    """
    g = P[9]
    dl = (P[25], P[26], P[27])
    dq = (P[28], P[29], P[30])
    vd = (r[3], r[4], r[5])
    ad = (r[6], r[7], r[8])
    jd = (r[9], r[10], r[11])
    sd = (r[12], r[13], r[14])
    nqr = np.sqrt(r[15] * r[15] + r[16] * r[16] + r[17] * r[17] + r[18] * r[18])
    qr = (r[15] / nqr, r[16] / nqr, r[17] / nqr, r[18] / nqr)
    wr = (r[19], r[20], r[21])
    dwr = (r[22], r[23], r[24])
    qrc = qconj(qr)
    # body-frame reference velocity and its derivatives: (R_r' a)' = R_r' a' - w_r x R_r' a
    vb = qrot(qrc, vd)
    ab = qrot(qrc, ad)
    jb = qrot(qrc, jd)
    dvb = sub(ab, cross(wr, vb))
    ddvb = sub(sub(sub(jb, cross(wr, ab)), cross(dwr, vb)), cross(wr, dvb))
    # rotor-speed ratio s = sqrt(|u| / g), u = a_d + g e3 (regularised at |u| -> 0)
    u = (ad[0], ad[1], ad[2] + g)
    nu = np.sqrt(dot(u, u) + (1e-3 * g) ** 2)
    dnu = dot(u, jd) / nu
    ddnu = (dot(jd, jd) + dot(u, sd)) / nu - dnu * dnu / nu
    s = np.sqrt(nu / g)
    ds = 0.5 * s * dnu / nu
    dds = 0.5 * (ds * dnu + s * ddnu - s * dnu * dnu / nu) / nu
    # smoothed speed n = sqrt(|v_d|^2 + eps^2)
    n = np.sqrt(dot(vd, vd) + DRAG_V_EPS * DRAG_V_EPS)
    dn = dot(vd, ad) / n
    ddn = (dot(ad, ad) + dot(vd, jd)) / n - dn * dn / n
    D = (s * dl[0] + n * dq[0], s * dl[1] + n * dq[1], s * dl[2] + n * dq[2])
    dD = (ds * dl[0] + dn * dq[0], ds * dl[1] + dn * dq[1], ds * dl[2] + dn * dq[2])
    ddD = (dds * dl[0] + ddn * dq[0], dds * dl[1] + ddn * dq[1], dds * dl[2] + ddn * dq[2])
    gb = (D[0] * vb[0], D[1] * vb[1], D[2] * vb[2])
    dgb = (dD[0] * vb[0] + D[0] * dvb[0], dD[1] * vb[1] + D[1] * dvb[1],
           dD[2] * vb[2] + D[2] * dvb[2])
    ddgb = (ddD[0] * vb[0] + 2.0 * dD[0] * dvb[0] + D[0] * ddvb[0],
            ddD[1] * vb[1] + 2.0 * dD[1] * dvb[1] + D[1] * ddvb[1],
            ddD[2] * vb[2] + 2.0 * dD[2] * dvb[2] + D[2] * ddvb[2])
    # back to the inertial frame: (R_r b)' = R_r (b' + w_r x b)
    f = qrot(qr, gb)
    wg = cross(wr, gb)
    df = qrot(qr, add(dgb, wg))
    ddf = qrot(qr, add(add(ddgb, scale(2.0, cross(wr, dgb))),
                       add(cross(dwr, gb), cross(wr, wg))))
    return f, df, ddf


@njit(cache=True, error_model="numpy")
def _put3(out, k, a):
    out[k] = a[0]
    out[k + 1] = a[1]
    out[k + 2] = a[2]


@njit(cache=True, error_model="numpy")
def _put4(out, k, a):
    out[k] = a[0]
    out[k + 1] = a[1]
    out[k + 2] = a[2]
    out[k + 3] = a[3]


@njit(cache=True, error_model="numpy")
def _jmul(P, w):
    """J w with the inertia stored row-major at P[10:19]."""
    return (P[10] * w[0] + P[11] * w[1] + P[12] * w[2],
            P[13] * w[0] + P[14] * w[1] + P[15] * w[2],
            P[16] * w[0] + P[17] * w[1] + P[18] * w[2])


@njit(cache=True, error_model="numpy")
def law_kernel(x, r, z, h, P, out):
    """Evaluate the control law and its diagnostics at one state (compiled kernel).

    Parameters
    ----------
    x : (13,) float array
        Measured state ``p, v, q, w`` (:mod:`mrpquad_ctrl.signals`).
    r : (25,) float array
        Reference sample ``pd, vd, ad, jd, sd, qr, wr, dwr``.
    z : (N_Z,) float array
        Controller states ``xi, zeta`` of the integral action (:data:`Z_BLOCKS`); their
        time derivative is the output block ``dz``. Zeros when ``k_i = k_iw = 0``.
    h : float
        MRP set: +1 original, -1 shadow, 0 shortest (memoryless).
    P : (N_PARAM,) float array
        :meth:`ControllerParams.as_array` (layout :data:`~mrpquad_ctrl.params.PARAM_LAYOUT`).
    out : (N_LAW_OUT,) float array
        Written in the layout :data:`LAW_BLOCKS`.

    Notes
    -----
    Written on scalars and tuples only so that the compiled code allocates nothing; with
    ``NUMBA_DISABLE_JIT=1`` the same source broadcasts when ``x``, ``r``, ``out`` are
    ``(n, batch)`` arrays (the plain-numpy baseline of the benchmarks).
    """
    k_p, k_v, k_w, k_th, k_b = P[0], P[1], P[2], P[3], P[4]
    M_p, M_v, m, g = P[5], P[6], P[8], P[9]
    yaw_paper, k_q = P[19], P[20]
    k_i, M_i, k_iw, M_iw = P[21], P[22], P[23], P[24]
    tc, c_v, xys, zup = P[31], P[32], P[33], P[34]
    k_bq = k_b / k_q  # weight of varsigma in (32) with the attitude weight k_q

    # D13: with tau_c > 0 the state and the reference are predicted tau_c ahead (with
    # tau_c = 0 every prediction below is the measured value itself, exactly).
    xp, rp = _predicted(x, r, z, P, tc)
    p = (xp[0], xp[1], xp[2])
    v = (xp[3], xp[4], xp[5])
    nq = np.sqrt(xp[6] * xp[6] + xp[7] * xp[7] + xp[8] * xp[8] + xp[9] * xp[9])
    q = (xp[6] / nq, xp[7] / nq, xp[8] / nq, xp[9] / nq)
    w = (xp[10], xp[11], xp[12])
    pd = (rp[0], rp[1], rp[2])
    vd = (rp[3], rp[4], rp[5])
    ad_r = (rp[6], rp[7], rp[8])
    jd_r = (rp[9], rp[10], rp[11])
    sd_r = (rp[12], rp[13], rp[14])
    nqr = np.sqrt(rp[15] * rp[15] + rp[16] * rp[16] + rp[17] * rp[17] + rp[18] * rp[18])
    qr = (rp[15] / nqr, rp[16] / nqr, rp[17] / nqr, rp[18] / nqr)
    wr = (rp[19], rp[20], rp[21])
    dwr = (rp[22], rp[23], rp[24])
    f_dr, df_dr, ddf_dr = drag_feedforward(rp, P)

    # (12) position and velocity errors; their closed-loop derivatives from (6a)/(13).
    p_err = sub(p, pd)
    v_err = sub(v, vd)
    # argument of sigma_p in (16), with the position-loop time scale c_v (D14; 1 = the paper)
    s_p = scale(k_p, add(p_err, scale(c_v, v_err)))
    s_v = scale(k_v, v_err)  # argument of sigma_v in (16)
    # saturation levels: xy_scale M_p, xy_scale M_v horizontally (D15); M_p, M_v vertically
    # where sigma lowers the thrust (Assumption 1), z_up_scale times them where it raises it
    # (s < 0, D16)
    M_ph, M_vh = xys * M_p, xys * M_v
    M_pz, M_vz = _raise_level(s_p[2], M_p, zup), _raise_level(s_v[2], M_v, zup)
    sp0, dsp0, ddsp0 = _sat(s_p[0], M_ph)
    sp1, dsp1, ddsp1 = _sat(s_p[1], M_ph)
    sp2, dsp2, ddsp2 = _sat(s_p[2], M_pz)
    sv0, dsv0, ddsv0 = _sat(s_v[0], M_vh)
    sv1, dsv1, ddsv1 = _sat(s_v[1], M_vh)
    sv2, dsv2, ddsv2 = _sat(s_v[2], M_vz)
    sat_p = (sp0, sp1, sp2)
    sat_v = (sv0, sv1, sv2)
    # dV1/dv~ = k_p (v~ + c_v sigma_p) (fact 4, D14): the force estimator's input (D11).
    gv = scale(k_p, add(v_err, scale(c_v, sat_p)))

    # D11/D12: the drag feed-forward and the bounded disturbance estimate enter as an added
    # reference acceleration ad = p_d'' + f - d_hat (and jd, sd its exact derivatives below);
    # with both off, ad is p_d'' exactly.
    d_hat = (M_i * np.tanh(z[0] / M_i), M_i * np.tanh(z[1] / M_i), M_i * np.tanh(z[2] / M_i))
    ad = (ad_r[0] + f_dr[0] - d_hat[0], ad_r[1] + f_dr[1] - d_hat[1],
          ad_r[2] + f_dr[2] - d_hat[2])

    # (16) saturated position law and (15) thrust.
    u_p = (-sp0 - sv0 + ad[0], -sp1 - sv1 + ad[1], -sp2 - sv2 + g + ad[2])
    nu = np.sqrt(dot(u_p, u_p))

    # u_p' : v~' = |u_p| R e3 - g e3 - ad (6a with T = m |u_p|, the drag f and the estimated
    # disturbance d_hat in the controller's model).
    Re3 = qrot(q, _E3)
    a_err = (nu * Re3[0] - ad[0], nu * Re3[1] - ad[1], nu * Re3[2] - g - ad[2])
    ds_p = scale(k_p, add(v_err, scale(c_v, a_err)))
    ds_v = scale(k_v, a_err)
    # d/dt dV1/dv~ along the model, and the estimator's xi', d_hat', d_hat'' (exact).
    dgv = (k_p * (a_err[0] + c_v * (dsp0 * ds_p[0])), k_p * (a_err[1] + c_v * (dsp1 * ds_p[1])),
           k_p * (a_err[2] + c_v * (dsp2 * ds_p[2])))
    gam = k_i / (k_p * k_p)
    ddh0, dddh0, dxi0 = _estimate(z[0], M_i, gam, gv[0], dgv[0])
    ddh1, dddh1, dxi1 = _estimate(z[1], M_i, gam, gv[1], dgv[1])
    ddh2, dddh2, dxi2 = _estimate(z[2], M_i, gam, gv[2], dgv[2])
    jd = (jd_r[0] + df_dr[0] - ddh0, jd_r[1] + df_dr[1] - ddh1, jd_r[2] + df_dr[2] - ddh2)
    sd = (sd_r[0] + ddf_dr[0] - dddh0, sd_r[1] + ddf_dr[1] - dddh1,
          sd_r[2] + ddf_dr[2] - dddh2)
    du_p = (-dsp0 * ds_p[0] - dsv0 * ds_v[0] + jd[0],
            -dsp1 * ds_p[1] - dsv1 * ds_v[1] + jd[1],
            -dsp2 * ds_p[2] - dsv2 * ds_v[2] + jd[2])
    dnu = dot(u_p, du_p) / nu

    # u_p'' : v~'' = |u_p|' R e3 + |u_p| R (w x e3) - p_d'''.
    dRe3 = qrot(q, cross(w, _E3))
    j_err = (dnu * Re3[0] + nu * dRe3[0] - jd[0],
             dnu * Re3[1] + nu * dRe3[1] - jd[1],
             dnu * Re3[2] + nu * dRe3[2] - jd[2])
    dds_p = scale(k_p, add(a_err, scale(c_v, j_err)))
    dds_v = scale(k_v, j_err)
    ddu_p = (-ddsp0 * ds_p[0] ** 2 - dsp0 * dds_p[0] - ddsv0 * ds_v[0] ** 2 - dsv0 * dds_v[0]
             + sd[0],
             -ddsp1 * ds_p[1] ** 2 - dsp1 * dds_p[1] - ddsv1 * ds_v[1] ** 2 - dsv1 * dds_v[1]
             + sd[1],
             -ddsp2 * ds_p[2] ** 2 - dsp2 * dds_p[2] - ddsv2 * ds_v[2] ** 2 - dsv2 * dds_v[2]
             + sd[2])

    # (24) thrust direction, (27) its derivative, (30) its second derivative (fact 6).
    inv = 1.0 / nu
    alpha = scale(inv, u_p)
    ud = dot(u_p, du_p)
    udd = dot(u_p, ddu_p)
    dd = dot(du_p, du_p)
    dalpha = axpy(inv, du_p, scale(-ud * inv ** 3, u_p))
    c1 = (-dd - udd) * inv ** 3 + 3.0 * ud * ud * inv ** 5
    ddalpha = add(axpy(inv, ddu_p, scale(-2.0 * ud * inv ** 3, du_p)), scale(c1, u_p))

    # (25)-(26) R_d = B R_r, B the minimal rotation taking c = R_r e3 to alpha. As a
    # quaternion q_B = n / |n| with n = (1 + c.alpha, c x alpha) (zeta = c x alpha in 26);
    # |n|^2 = 2 (1 + c.alpha) > 0 under Assumption 1 and (9).
    c = qrot(qr, _E3)
    dc = qrot(qr, cross(wr, _E3))
    ddc = qrot(qr, add(cross(wr, cross(wr, _E3)), cross(dwr, _E3)))
    n0 = 1.0 + dot(c, alpha)
    nv = cross(c, alpha)
    dn0 = dot(dc, alpha) + dot(c, dalpha)
    dnv = add(cross(dc, alpha), cross(c, dalpha))
    ddn0 = dot(ddc, alpha) + 2.0 * dot(dc, dalpha) + dot(c, ddalpha)
    ddnv = add(add(cross(ddc, alpha), scale(2.0, cross(dc, dalpha))), cross(c, ddalpha))
    nn = n0 * n0 + dot(nv, nv)
    rn = np.sqrt(nn)
    q_B = (n0 / rn, nv[0] / rn, nv[1] / rn, nv[2] / rn)
    q_d = qmul(q_B, qr)
    # Spatial angular velocity of B: beta = 2 vec(n' ⊗ n*) / |n|^2 (scale-free), and its
    # derivative 2 vec(n'' ⊗ n*) / |n|^2 - beta 2 (n . n') / |n|^2 (vec(n' ⊗ n'*) = 0).
    n = (n0, nv[0], nv[1], nv[2])
    dn = (dn0, dnv[0], dnv[1], dnv[2])
    ddn = (ddn0, ddnv[0], ddnv[1], ddnv[2])
    a1 = qmul(dn, qconj(n))
    a2 = qmul(ddn, qconj(n))
    beta = (2.0 * a1[1] / nn, 2.0 * a1[2] / nn, 2.0 * a1[3] / nn)
    ndn = 2.0 * (n0 * dn0 + dot(nv, dnv)) / nn
    dbeta = (2.0 * a2[1] / nn - ndn * beta[0], 2.0 * a2[2] / nn - ndn * beta[1],
             2.0 * a2[3] / nn - ndn * beta[2])
    # Body rate of R_d (fact 5): R_d' = R_d [w_d]x with w_d = R_d^T beta + w_r, and
    # w_d' = -w_d x (R_d^T beta) + R_d^T beta' + w_r'.
    qd_c = qconj(q_d)
    bb = qrot(qd_c, beta)
    w_ex = add(bb, wr)
    dw_ex = add(sub(qrot(qd_c, dbeta), cross(w_ex, bb)), dwr)
    # Paper's option (Section VI): e1, e2 parts from (28)-(29), e3 part from the reference.
    # Not exact: (29) is applied with this w_d, whose e3 part is not R_d's true rate, so the
    # e1, e2 parts of dw_pp differ from the derivative of w_pp by a few percent in transients.
    a28 = qrot(qd_c, dalpha)  # (28): w_d x e3 = R_d^T alpha'
    w_pp = (-a28[1], a28[0], wr[2])
    b29 = sub(qrot(qd_c, ddalpha), cross(w_pp, a28))  # (29)
    dw_pp = (-b29[1], b29[0], dwr[2])
    # Branch-free selection (yaw_paper is exactly 0 or 1, so each result is one of the two).
    w_d = add(scale(yaw_paper, w_pp), scale(1.0 - yaw_paper, w_ex))
    dw_d = add(scale(yaw_paper, dw_pp), scale(1.0 - yaw_paper, dw_ex))

    # Attitude error E = R_d^T R (fact 2) as q_err, its MRP in set h (1a/1b), (31).
    q_err = qmul(qd_c, q)
    hh = h + (1.0 - np.abs(h)) * np.copysign(1.0, q_err[0])
    th = mrp_of_quat(q_err, hh)
    Et_wd = qrot(qconj(q_err), w_d)  # E^T w_d = R(theta)^T w_d
    w_e = sub(w, Et_wd)  # body rate of E
    dth = mrp_rate(th, w_e)  # (31)

    # (33) varsigma = M(theta, u)^T R_d^T dV1/dv~, u = |u_p| e3, dV1/dv~ = k_p (v~ + c_v sigma_p):
    # M^T y = (-8 u x (theta x y) + 4 (1 - |theta|^2) u x y) / (1 + |theta|^2)^2.
    y = qrot(qd_c, gv)
    u = (0.0, 0.0, nu)
    t2 = dot(th, th)
    den = (1.0 + t2) ** 2
    txy = cross(th, y)
    uxy = cross(u, y)
    vs_num = axpy(-8.0, cross(u, txy), scale(4.0 * (1.0 - t2), uxy))
    varsigma = scale(1.0 / den, vs_num)

    # (32) virtual control with the attitude weight: -k_th theta + E^T w_d - (k_b/k_q) varsigma.
    w_star = sub(add(scale(-k_th, th), Et_wd), scale(k_bq, varsigma))
    w_err = sub(w, w_star)

    # omega*' (exact): -k_th theta' + d(E^T w_d)/dt - (k_b/k_q) varsigma'.
    d_Et_wd = sub(qrot(qconj(q_err), dw_d), cross(w_e, Et_wd))
    dy = sub(qrot(qd_c, dgv), cross(w_d, y))  # (R_d^T)' = -[w_d]x R_d^T
    du = (0.0, 0.0, dnu)
    tdt = dot(th, dth)
    dvs_num = add(
        scale(-8.0, add(add(cross(du, txy), cross(u, cross(dth, y))), cross(u, cross(th, dy)))),
        add(scale(4.0 * (1.0 - t2), add(cross(du, y), cross(u, dy))), scale(-8.0 * tdt, uxy)),
    )
    dvarsigma = sub(scale(1.0 / den, dvs_num), scale(4.0 * tdt / (1.0 + t2), varsigma))
    dw_star = sub(add(scale(-k_th, dth), d_Et_wd), scale(k_bq, dvarsigma))

    # (34) torque with the attitude weight (J w*' + w x J w - k_w w~ - k_q theta) and (15) thrust.

    Jw = _jmul(P, w)
    Jdws = _jmul(P, dw_star)
    tau0 = add(sub(sub(scale(-k_w, w_err), scale(k_q, th)), cross(Jw, w)), Jdws)
    # D11: the bounded torque-disturbance estimate, zeta' = k_iw w~ - leak(zeta).
    tau_hat = (M_iw * np.tanh(z[3] / M_iw), M_iw * np.tanh(z[4] / M_iw),
               M_iw * np.tanh(z[5] / M_iw))
    tau = sub(tau0, tau_hat)
    lk3 = _leak(z[3], M_iw)[0]
    lk4 = _leak(z[4], M_iw)[0]
    lk5 = _leak(z[5], M_iw)[0]
    T = m * nu

    # (20) V1 with upper limit k_p (p~ + c_v v~) (fact 4, D14); (22) W (D14: c_v weighs its
    # sigma_p terms); (36) V2 and the bound of (37), both with the attitude weight k_q.
    # (M_ph / M_p)^2 and (M_pz / M_p)^2: 1 exactly with xy_scale = z_up_scale = 1, so that the
    # expression is then the paper's bit for bit
    x2 = xys * xys
    z2 = (M_pz / M_p) * (M_pz / M_p)
    V1 = 0.5 * k_p * dot(v_err, v_err) + M_p * M_p * (
        x2 * _logcosh(s_p[0] / M_ph) + x2 * _logcosh(s_p[1] / M_ph)
        + z2 * _logcosh(s_p[2] / M_pz))
    W = k_p * (c_v * (dot(sat_p, sat_p) + dot(sat_p, sat_v)) + dot(sat_v, sat_v) / k_v)
    Jwe = _jmul(P, w_err)
    V2 = k_b * V1 + 2.0 * k_q * np.log(1.0 + t2) + 0.5 * dot(w_err, Jwe)
    V2dot_bound = -k_b * W - k_q * k_th * t2 - k_w * dot(w_err, w_err)

    out[0] = T
    _put3(out, 1, tau)
    _put3(out, 4, p_err)
    _put3(out, 7, v_err)
    _put3(out, 10, a_err)
    _put3(out, 13, sat_p)
    _put3(out, 16, sat_v)
    _put3(out, 19, u_p)
    _put3(out, 22, du_p)
    _put3(out, 25, ddu_p)
    _put3(out, 28, alpha)
    _put3(out, 31, dalpha)
    _put3(out, 34, ddalpha)
    _put4(out, 37, q_d)
    _put3(out, 41, w_d)
    _put3(out, 44, dw_d)
    _put4(out, 47, q_err)
    out[51] = hh
    _put3(out, 52, th)
    _put3(out, 55, dth)
    _put3(out, 58, w_star)
    _put3(out, 61, w_err)
    _put3(out, 64, dw_star)
    _put3(out, 67, varsigma)
    out[70] = V1
    out[71] = W
    out[72] = V2
    out[73] = V2dot_bound
    _put3(out, 74, d_hat)
    _put3(out, 77, tau_hat)
    out[80] = dxi0
    out[81] = dxi1
    out[82] = dxi2
    out[83] = k_iw * w_err[0] - lk3
    out[84] = k_iw * w_err[1] - lk4
    out[85] = k_iw * w_err[2] - lk5
    # D13: the actuator model u_act' = (u - u_act) / tau_c (zero rate when tau_c = 0)
    inv_tc = tc / (tc * tc + 1e-300)
    out[86] = (T - z[6]) * inv_tc
    out[87] = (tau[0] - z[7]) * inv_tc
    out[88] = (tau[1] - z[8]) * inv_tc
    out[89] = (tau[2] - z[9]) * inv_tc
    _put3(out, 90, f_dr)


@njit(cache=True, parallel=True, error_model="numpy")
def law_kernel_batch(X, R, Z, H, P, OUT):
    """:func:`law_kernel` over a leading batch axis, in parallel (``prange``)."""
    for i in prange(X.shape[0]):
        law_kernel(X[i], R[i], Z[i], H[i], P, OUT[i])


# --------------------------------------------------------------------------------------
# Public API: validated wrappers around the kernel.
# --------------------------------------------------------------------------------------


class LawOutput(NamedTuple):
    """Thrust, torque and diagnostics of one law evaluation (fields: :data:`LAW_BLOCKS`).

    Every field is a float or a 1-D array view into :attr:`flat`.

    Parameters
    ----------
    flat : (N_LAW_OUT,) ndarray
        One row of the law's output (layout :data:`LAW_BLOCKS`).
    """

    flat: np.ndarray

    def __getattr__(self, name: str):
        try:
            sl = LAW_SLICE[name]
        except KeyError:
            raise AttributeError(name) from None
        v = self.flat[sl]
        return float(v[0]) if sl.stop - sl.start == 1 else v

    def as_dict(self) -> dict:
        """All diagnostics as a name -> float / array dictionary.

        Returns
        -------
        dict
            Field name (:data:`LAW_BLOCKS`) -> float or array.
        """
        return {k: getattr(self, k) for k in LAW_SLICE}


def _check_h(h) -> float:
    if h not in (1, -1, 0):
        raise StateError(f"MRP set must be +1 (original), -1 (shadow) or 0 (shortest), got {h!r}")
    return float(h)


@njit(cache=True, error_model="numpy")
def _input_status(X, R, tol):
    """First bad row of a (N, 13) state / (N, 25) reference batch: (code, row) with code 0 ok,
    1 non-finite state, 2 non-finite reference, 3 |q| != 1, 4 |qr| != 1 (compiled: the
    validation costs less than the law)."""
    for i in range(X.shape[0]):
        for k in range(X.shape[1]):
            if not np.isfinite(X[i, k]):
                return 1, i
        for k in range(R.shape[1]):
            if not np.isfinite(R[i, k]):
                return 2, i
        nq = np.sqrt(X[i, 6] ** 2 + X[i, 7] ** 2 + X[i, 8] ** 2 + X[i, 9] ** 2)
        if np.abs(nq - 1.0) > tol:
            return 3, i
        nr = np.sqrt(R[i, 15] ** 2 + R[i, 16] ** 2 + R[i, 17] ** 2 + R[i, 18] ** 2)
        if np.abs(nr - 1.0) > tol:
            return 4, i
    return 0, 0


@njit(cache=True)
def _all_finite(a):
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


def _check_inputs(X: np.ndarray, R: np.ndarray) -> None:
    """Raise StateError for non-finite values or non-unit quaternions in 2-D batches."""
    code, i = _input_status(X, R, QUAT_TOL)
    if code == 0:
        return
    where = f" (row {i})" if X.shape[0] > 1 else ""
    if code == 1:
        raise StateError(f"measured state contains NaN or inf{where}: {X[i]}")
    if code == 2:
        raise StateError(f"reference sample contains NaN or inf{where}: {R[i]}")
    if code == 3:
        nq = float(np.sqrt(np.sum(X[i, STATE_SLICE["q"]] ** 2)))
        raise StateError(
            f"attitude quaternion q must be unit norm to within {QUAT_TOL:g}, got |q| = "
            f"{nq:.12g} (| |q| - 1 | = {abs(nq - 1.0):.3g}){where}; a plant whose state "
            f"quaternion drifts should output q / |q| (mrpquad_models' plants do), or "
            f"normalise before calling the controller")
    nr = float(np.sqrt(np.sum(R[i, REF_SLICE["qr"]] ** 2)))
    raise StateError(
        f"reference quaternion qr must be unit norm to within {QUAT_TOL:g}, got |qr| = "
        f"{nr:.12g} (| |qr| - 1 | = {abs(nr - 1.0):.3g}){where}; normalise the reference "
        f"attitude")


#: Inputs larger than this (in any entry) are reported as an overflow when the law's output
#: is not finite, rather than as a singularity.
_HUGE = 1e100


def _check_outputs(out: np.ndarray, X: np.ndarray | None = None,
                   R: np.ndarray | None = None, P: np.ndarray | None = None) -> None:
    if _all_finite(out):
        return
    if P is not None and not np.all(np.isfinite(P)):  # a raw vector: nothing checked it
        bad = [f"{PARAM_LAYOUT[i]} = {float(P[i])!r}" for i in np.flatnonzero(~np.isfinite(P))]
        raise ParameterError(f"control law output is not finite because the parameter "
                             f"vector is not: {', '.join(bad)}")
    big = max(float(np.abs(X).max()) if X is not None else 0.0,
              float(np.abs(R).max()) if R is not None else 0.0)
    if big > _HUGE:
        raise StateError(
            f"control law output is not finite: an input of magnitude {big:.3g} overflows "
            f"double precision in the law's products (state or reference far outside any "
            f"flight envelope)")
    raise StateError(
        "control law output is not finite: the state is at the singularity of the chosen "
        "MRP set (error rotation of 360 deg in that set) or |u_p| = 0 (reference violates "
        "Assumption 1); use mrp_set=0 or the other set")


def _real_array(a, what: str) -> np.ndarray:
    """``a`` as a float array; complex input is refused (its imaginary part would be lost)."""
    if type(a) is np.ndarray and a.dtype == np.float64:  # the hot path: nothing to convert
        return a
    arr = np.asarray(a)
    if arr.dtype.kind == "c":
        raise StateError(f"{what} must be real, got complex values")
    if arr.dtype.kind not in "biuf":
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError):
            raise StateError(f"{what} must be an array of real numbers, "
                             f"got dtype {arr.dtype}") from None
    return arr.astype(float, copy=False)


def _check_param_vector(P) -> np.ndarray:
    Pa = P if type(P) is np.ndarray else np.asarray(P)
    if Pa.shape != (N_PARAM,) or Pa.dtype != np.float64:
        raise ParameterError(
            f"the parameter vector must be ControllerParams.as_array(): {N_PARAM} float64 "
            f"entries in the layout PARAM_LAYOUT, got shape {Pa.shape} and dtype {Pa.dtype}")
    return Pa


def checked_sample(x, r, *, copy: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A measured state and a reference sample as validated float arrays.

    The one check every entry point of a controller sample runs (the law, the hybrid
    controller, the jump margin, the baselines).

    Parameters
    ----------
    x : (13,) array_like
        Measured state ``p, v, q, w``.
    r : (25,) array_like
        Reference sample.
    copy : bool
        Return copies (callers that lift the quaternions in place).

    Returns
    -------
    xa, ra : ndarray
        float64 arrays of shapes (13,) and (25,).

    Raises
    ------
    StateError
        Wrong shapes, complex or non-numeric values, NaN/inf, a zero or non-unit quaternion.
    """
    xa = _real_array(x, "x")
    ra = _real_array(r, "r")
    if xa.shape != (N_STATE,) or ra.shape != (N_REF,):
        raise StateError(f"x must have shape ({N_STATE},) and r ({N_REF},), "
                         f"got {xa.shape} and {ra.shape}")
    _check_inputs(xa.reshape(1, N_STATE), ra.reshape(1, N_REF))
    if copy:
        return xa.copy(), ra.copy()
    return xa, ra


def control_law(x, r, h: int = 0, params: ControllerParams | None = None,
                z=None) -> LawOutput:
    """Evaluate thrust T (15), torque tau (34) and all diagnostics at one state.

    Parameters
    ----------
    x : (13,) array_like
        Measured state ``p, v, q, w`` (see :mod:`mrpquad_ctrl.signals`).
    r : (25,) array_like
        Reference sample ``pd, vd, ad, jd, sd, qr, wr, dwr``.
    h : {+1, -1, 0}
        Hybrid memory: MRP set of the attitude error (0: the shortest set, memoryless).
    params : ControllerParams, optional
        Gains and model; the paper's defaults when omitted.
    z : (6,) array_like, optional
        Integral-action states ``xi, zeta`` (:data:`Z_BLOCKS`, D11); zeros when omitted.
        Their derivative is ``out.dz``.

    Returns
    -------
    LawOutput
        ``out.T``, ``out.tau``, ``out.theta_err``, ``out.V2`` ... (:data:`LAW_BLOCKS`).

    Raises
    ------
    StateError
        NaN/inf input, a zero or non-unit quaternion, a bad ``h``, or a singular evaluation.

    Examples
    --------
    Level, 10 cm below a hover reference at (0, 0, 1) m:

    >>> import numpy as np
    >>> from mrpquad_ctrl.trajectory import Hover
    >>> x = np.array([0, 0, 0.9, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0])   # p, v, q, w
    >>> out = control_law(x, Hover((0, 0, 1)).sample(0.0))
    >>> round(out.T, 4), np.round(out.tau, 6).tolist(), round(out.V2, 6)
    (4.7596, [0.0, 0.0, 0.0], 0.00017)
    """
    return control_law_fast(x, r, h, (params or _DEFAULT).as_array(), z)


def checked_z(z) -> np.ndarray:
    """The integral-action states as a validated (6,) float array (zeros for None).

    Parameters
    ----------
    z : (6,) array_like or None
        ``xi[0..2]`` (m/s^2) and ``zeta[0..2]`` (N m), :data:`Z_BLOCKS`.

    Returns
    -------
    ndarray
        float64 array of shape (6,).

    Raises
    ------
    StateError
        Wrong shape, complex or non-finite values.
    """
    if z is None:
        return np.zeros(N_Z)
    za = _real_array(z, "z")
    if za.shape != (N_Z,):
        raise StateError(f"z (integral states xi, zeta) must have shape ({N_Z},), "
                         f"got {za.shape}")
    if not _all_finite(za):
        raise StateError(f"integral states z contain NaN or inf: {za}")
    return za


def control_law_fast(x, r, h, P: np.ndarray, z=None) -> LawOutput:
    """:func:`control_law` with the parameter vector precomputed (``params.as_array()``).

    Parameters
    ----------
    x : (13,) array_like
        Measured state ``p, v, q, w``.
    r : (25,) array_like
        Reference sample.
    h : {+1, -1, 0}
        MRP set.
    P : (N_PARAM,) ndarray
        :meth:`ControllerParams.as_array` (checked for length and dtype: the compiled
        kernel would otherwise read past a short vector).
    z : (6,) array_like, optional
        Integral-action states (zeros when omitted).

    Returns
    -------
    LawOutput

    Raises
    ------
    StateError
        As :func:`control_law`; also complex input.
    ParameterError
        ``P`` of the wrong length or dtype.
    """
    xa, ra = checked_sample(x, r)
    P = _check_param_vector(P)
    out = np.empty(N_LAW_OUT)
    law_kernel(xa, ra, checked_z(z), _check_h(h), P, out)
    _check_outputs(out, xa, ra, P)
    return LawOutput(out)


def control_law_batch(X, R, H, params: ControllerParams | None = None,
                      Z=None) -> np.ndarray:
    """Evaluate the law at a batch of states in parallel.

    Parameters
    ----------
    X : (N, 13) array_like
    R : (N, 25) array_like
    H : (N,) array_like of {+1, -1, 0} or a scalar
    params : ControllerParams, optional
    Z : (N, 6) array_like, optional
        Integral-action states per row (zeros when omitted).

    Returns
    -------
    (N, N_LAW_OUT) ndarray
        Rows in the layout :data:`LAW_SLICE` (e.g. ``out[:, LAW_SLICE["tau"]]``).
    """
    Xa = np.ascontiguousarray(_real_array(X, "X"))
    Ra = np.ascontiguousarray(_real_array(R, "R"))
    if Xa.ndim != 2 or Xa.shape[1] != N_STATE or Ra.shape != (Xa.shape[0], N_REF):
        raise StateError(f"X must be (N, {N_STATE}) and R (N, {N_REF}), "
                         f"got {Xa.shape} and {Ra.shape}")
    Ha = np.ascontiguousarray(np.broadcast_to(np.asarray(H, dtype=float), (Xa.shape[0],)))
    if not np.all(np.isin(Ha, (-1.0, 0.0, 1.0))):
        raise StateError("MRP sets must be +1, -1 or 0")
    _check_inputs(Xa, Ra)
    if Z is None:
        Za = np.zeros((Xa.shape[0], N_Z))
    else:
        Za = np.ascontiguousarray(_real_array(Z, "Z"))
        if Za.shape != (Xa.shape[0], N_Z) or not _all_finite(Za):
            raise StateError(f"Z must be a finite (N, {N_Z}) array, got shape {Za.shape}")
    out = np.empty((Xa.shape[0], N_LAW_OUT))
    with _BATCH_LOCK:  # the workqueue layer must not run two parallel launches at once
        law_kernel_batch(Xa, Ra, Za, Ha, (params or _DEFAULT).as_array(), out)
    _check_outputs(out, Xa, Ra)
    return out


_DEFAULT = ControllerParams()
