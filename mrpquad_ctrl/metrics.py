"""Tracking metrics of a simulated hybrid arc (:class:`~mrpquad_ctrl.simulate.SimResult`).

Every metric is computed from the logged rows of the result (the ``log_dt`` grid plus the
jump rows of :func:`~mrpquad_ctrl.simulate.simulate_hybrid`, or the samples of
:func:`~mrpquad_ctrl.simulate.simulate_sampled`); nothing is re-simulated. The position error
is the law's diagnostic ``p_err`` (p~ = p - p_d, eq 12) and the attitude error its
``theta_err`` (the MRP error in the set in force at that row).

Conventions
-----------
* **Time averages** use the trapezoid rule on the result's own time grid: for a signal e(t),
  ``rms = sqrt( int e^2 dt / (t_end - t_start) )`` with ``int`` the trapezoid sum of ``e^2``
  over the rows. The two rows of a jump share their time, so they add no area. The RMS after
  a time ``a`` integrates over ``[a, t_end]``, with ``e^2`` interpolated linearly at ``a``.
* **Settling time** (tolerance ``tol``): the time after which ``|p~|`` stays below ``tol``
  for the rest of the run. It is located by linear interpolation between the last row with
  ``|p~| >= tol`` and the next row; 0.0 if ``|p~| < tol`` on every row; ``None`` if the last
  row is not below ``tol`` (the run never settles within its horizon).
* A metric that does not exist for the run (RMS after 10 s of a 3 s run, a saturation that
  never becomes active, no flow interval) is ``None`` -- JSON ``null`` -- never NaN, so that
  ``json.dumps(..., allow_nan=False)`` of the dictionary always succeeds.
* Thrust and torque extremes are taken over the logged rows (for the continuous run, on the
  ``log_dt`` grid, so a peak between rows is not seen; for the sampled run the rows are
  exactly the held commands).
* **Yaw** is the heading of the body x axis projected on the horizontal plane,
  ``psi = atan2(e2' R e1, e1' R e1)``, unwrapped along the rows with :func:`numpy.unwrap`
  (rows must be closer than half a turn of yaw apart -- true for a 0.01 s grid). It is
  undefined when the body x axis is vertical; a run passing through that attitude can give
  a meaningless ``net_yaw_rotation``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .params import ControllerParams
from .signals import REF_SLICE, STATE_SLICE

__all__ = ["METRIC_KEYS", "heading", "rms", "rotor_metrics", "settle_time",
           "tracking_metrics"]

#: Keys of :func:`tracking_metrics` with the default ``settle_tol`` and ``after``, in order.
METRIC_KEYS: tuple[str, ...] = (
    "rms_pos_err", "rms_pos_err_after_10s", "settle_time_5cm", "final_pos_err",
    "max_theta_err", "final_theta_err", "n_jumps", "thrust_min", "thrust_max", "max_tau",
    "sat_p_active_until", "net_yaw_rotation", "max_V2_increase_along_flows", "termination",
)


def _opt(x) -> float | None:
    """Plain float, or None for a missing / non-finite value."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def rms(t: np.ndarray, e: np.ndarray, after: float | None = None) -> float | None:
    """Time-weighted RMS of ``e`` on the grid ``t`` (trapezoid rule on ``e**2``).

    Parameters
    ----------
    t : (N,) array
        Non-decreasing times (repeated times, as at jumps, contribute no area).
    e : (N,) array
        Signal samples.
    after : float, optional
        Only integrate over ``[after, t[-1]]`` (``e**2`` interpolated linearly at ``after``).

    Returns
    -------
    float or None
        ``sqrt(trapz(e**2, t) / duration)``; ``None`` if the interval has zero length. For a
        single-row interval (``t[0] == t[-1]``) the value of that row.
    """
    t = np.asarray(t, dtype=float)
    e2 = np.asarray(e, dtype=float) ** 2
    if after is not None:
        if not t[-1] > after:
            return None
        if after > t[0]:
            keep = t > after
            e2a = np.interp(after, t, e2)
            t = np.concatenate([[after], t[keep]])
            e2 = np.concatenate([[e2a], e2[keep]])
    dur = t[-1] - t[0]
    if dur <= 0.0:
        return float(np.sqrt(e2[-1]))
    area = float(np.sum(0.5 * (e2[1:] + e2[:-1]) * np.diff(t)))
    return math.sqrt(max(area, 0.0) / dur)


def settle_time(t: np.ndarray, e: np.ndarray, tol: float) -> float | None:
    """Time after which ``e`` stays below ``tol`` (see the module notes).

    Returns 0.0 if every row is below ``tol``, ``None`` if the last row is not.

    Parameters
    ----------
    t : (N,) ndarray
        Times (s).
    e : (N,) ndarray
        Error samples.
    tol : float
        Tolerance.

    Returns
    -------
    float or None
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    above = np.flatnonzero(~(e < tol))  # NaN counts as "not below"
    if above.size == 0:
        return 0.0
    k = int(above[-1])
    if k == e.size - 1:
        return None
    e0, e1 = e[k], e[k + 1]
    t0, t1 = t[k], t[k + 1]
    frac = (e0 - tol) / (e0 - e1) if e0 > e1 else 0.0
    return float(t0 + min(max(frac, 0.0), 1.0) * (t1 - t0))


def heading(q: np.ndarray) -> np.ndarray:
    """Yaw of the body x axis projected on the horizontal plane, in (-pi, pi].

    ``q`` (N, 4): unit quaternions, scalar first, body -> inertial. Returns
    ``atan2(R[1, 0], R[0, 0])`` with ``R`` the rotation matrix of each ``q``.

    Parameters
    ----------
    q : (N, 4) ndarray
        Attitude quaternions.

    Returns
    -------
    (N,) ndarray
        Headings (rad).
    """
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r00 = q0**2 + q1**2 - q2**2 - q3**2
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    return np.arctan2(r10, r00)


def _net_yaw(q: np.ndarray) -> float:
    psi = np.unwrap(heading(q))
    return float(psi[-1] - psi[0])


def tracking_metrics(res, settle_tol: float = 0.05, after: float = 10.0,
                     params: ControllerParams | None = None) -> dict[str, Any]:
    """Summary numbers of one simulated run.

    Parameters
    ----------
    res : SimResult
        A continuous (hybrid) or sampled result.
    settle_tol : float
        Position-error tolerance (m) of the settling time; the key is
        ``f"settle_time_{100 * settle_tol:g}cm"`` (``"settle_time_5cm"`` by default).
    after : float
        Start (s) of the late-time RMS window; the key is ``f"rms_pos_err_after_{after:g}s"``
        (``"rms_pos_err_after_10s"`` by default).
    params : ControllerParams, optional
        Gives ``M_p`` for ``sat_p_active_until``; the paper's (M_p = 1) when omitted.

    Returns
    -------
    dict
        Plain Python floats / ints / str / None (JSON-serialisable with ``allow_nan=False``):

        ``rms_pos_err`` (m)
            RMS of |p~| over the run (trapezoid, see module notes).
        ``rms_pos_err_after_10s`` (m)
            Same over ``[after, t_end]``; None if the run ends before ``after``.
        ``settle_time_5cm`` (s)
            Time after which |p~| stays below ``settle_tol``; None if it never does.
        ``final_pos_err`` (m), ``final_theta_err``
            |p~| and |theta~| on the last row.
        ``max_theta_err``
            max |theta~| over the rows (at most 1 + delta under the paper's rule).
        ``n_jumps``
            Jumps of the arc: ``j[-1] - j[0]``.
        ``thrust_min``, ``thrust_max`` (N), ``max_tau`` (N m)
            Extremes of the commanded T and |tau| over the rows.
        ``sat_p_active_until`` (s)
            Last row time with some ``|sigma_p component| > 0.9 M_p``; None if never.
        ``net_yaw_rotation`` (rad)
            Unwrapped yaw change of the vehicle minus that of the reference R_r over the run:
            about +pi/2 when the vehicle turns the short way from yaw 3 pi/2 to a reference
            yaw 0, about -3 pi/2 for the long way.
        ``max_V2_increase_along_flows``
            max of ``V2[k+1] - V2[k]`` over consecutive rows with equal ``j`` (a positive
            value is an increase of V2 during a flow, e.g. from sampling or round-off);
            None if there is no such pair.
        ``termination``
            ``res.termination``.
    """
    prm = params or ControllerParams()
    t = np.asarray(res.t, dtype=float)
    j = np.asarray(res.j)
    e_p = np.linalg.norm(res.diag("p_err"), axis=1)
    e_th = np.linalg.norm(res.diag("theta_err"), axis=1)
    T = np.asarray(res.diag("T"), dtype=float)
    tau = np.linalg.norm(res.diag("tau"), axis=1)
    sat_p = np.abs(res.diag("sat_p"))
    V2 = np.asarray(res.diag("V2"), dtype=float)

    active = np.flatnonzero(np.any(sat_p > 0.9 * prm.M_p, axis=1))
    same = j[1:] == j[:-1]
    dV2 = np.diff(V2)[same]
    net_yaw = (_net_yaw(res.x[:, STATE_SLICE["q"]])
               - _net_yaw(res.ref[:, REF_SLICE["qr"]]))

    return {
        "rms_pos_err": _opt(rms(t, e_p)),
        f"rms_pos_err_after_{after:g}s": _opt(rms(t, e_p, after=after)),
        f"settle_time_{100.0 * settle_tol:g}cm": _opt(settle_time(t, e_p, settle_tol)),
        "final_pos_err": _opt(e_p[-1]),
        "max_theta_err": _opt(np.max(e_th)),
        "final_theta_err": _opt(e_th[-1]),
        "n_jumps": int(j[-1] - j[0]),
        "thrust_min": _opt(np.min(T)),
        "thrust_max": _opt(np.max(T)),
        "max_tau": _opt(np.max(tau)),
        "sat_p_active_until": _opt(t[active[-1]]) if active.size else None,
        "net_yaw_rotation": _opt(net_yaw),
        "max_V2_increase_along_flows": _opt(np.max(dV2)) if dV2.size else None,
        "termination": str(res.termination),
    }


def rotor_metrics(res, rotorcraft_params, after: float = 2.0) -> dict[str, Any]:
    """Rotor usage of a sampled run on the realistic plant (:mod:`mrpquad_models.realistic`).

    The plant's own mixer (:func:`mrpquad_models.realistic.mixer_saturated`) is run again on
    the logged commands ``T, tau`` (the held commands of each sample); the rotor speeds are
    the plant states ``omega[0..3]`` (``res.x[:, 13:17]``).

    Parameters
    ----------
    res : SimResult
        A run of :func:`~mrpquad_ctrl.simulate.simulate_sampled` on a realistic plant.
    rotorcraft_params : mrpquad_models.realistic.RotorcraftParams
        The plant's parameters (mixer, rotor limits).
    after : float
        Start (s) of the late window of ``rotor_saturation_share_after_<after>s``.

    Returns
    -------
    dict
        ``rotor_saturation_share``
            Fraction of the samples whose command the mixer cannot deliver (some rotor
            command clipped at ``omega_min`` or ``omega_max``), dimensionless in [0, 1].
        ``rotor_saturation_share_after_<after>s``
            The same over the samples at ``t >= after``; None if there are none.
        ``max_rotor_speed`` (rad/s)
            Largest rotor speed reached (plant state).
        ``rotor_speed_max`` (rad/s)
            The rotors' speed limit ``omega_max``.
    """
    from mrpquad_models.realistic import N_REALISTIC_STATE, mixer_saturated

    x = np.asarray(res.x, dtype=float)
    if x.ndim != 2 or x.shape[1] != N_REALISTIC_STATE:
        raise ValueError(f"rotor_metrics needs a run of the realistic plant "
                         f"({N_REALISTIC_STATE} states), got states of shape {x.shape}")
    sat = mixer_saturated(rotorcraft_params, np.column_stack([res.diag("T"), res.diag("tau")]))
    late = np.asarray(res.t) >= after
    return {
        "rotor_saturation_share": float(np.mean(sat)),
        f"rotor_saturation_share_after_{after:g}s": (float(np.mean(sat[late])) if late.any()
                                                     else None),
        "max_rotor_speed": _opt(np.max(x[:, 13:17])),
        "rotor_speed_max": float(rotorcraft_params.omega_max),
    }
