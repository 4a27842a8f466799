"""Per-run metrics of a batch (:class:`~mrpquad_ctrl.campaigns.batch.BatchResult`),
vectorised over runs.

Inputs are the logged channels (N runs x K logged samples, NaN after a run stopped) on the
common time grid ``t``. Conventions:

* **RMS** of the position error: trapezoid rule on ``|p~|^2`` over the run's good rows,
  ``sqrt(area / duration)`` (as :func:`mrpquad_ctrl.metrics.rms`).
* **Integrals of held commands** (``int_T2`` = ∫T² dt, ``int_tau2`` = ∫|τ|² dt, the time in
  saturation, the rotation travelled ∫|ω̃| dt): left Riemann sums, each logged value held
  until the next logged row -- exact for the zero-order-held commands when every sample is
  logged (``log_every = 1``).
* **Settling time** (``settle_tol``, default 5 cm): the time after which ``|p~|`` stays below
  the tolerance to the end of the run, by linear interpolation between the last row at or
  above it and the next (as :func:`mrpquad_ctrl.metrics.settle_time`); 0 if always below;
  NaN if the last row is not below or the run did not reach ``t_final``.
* **Attitude error**: the geodesic angle of E = R_d^T R, in degrees.
* **Rotation travelled** ``rotation_travelled`` = ∫|ω̃| dt with ω̃ = ω - E^T ω_d the body
  rate of the attitude error, against ``initial_att_err`` (the initial geodesic angle): a
  run that unwinds travels about ``2 pi - angle`` instead of ``angle``;
  ``excess_rotation`` is their difference (rad).
* **Saturation**: time with ``max_i |sigma_p,i| > 0.9 M_p`` (as ``sat_p_active_until`` of
  :func:`mrpquad_ctrl.metrics.tracking_metrics`).
* **Altitude loss** ``altitude_loss`` (needs the ``z`` channel): the lowest height below the
  start, ``max(0, z(0) - min_t z(t))`` over the run's logged rows (m).
* **Excursion**: ``max_pos_err``, the largest distance from the reference ``max_t |p~|`` (m).
* **Time to upright** ``time_upright``: the first time the attitude error is below
  ``upright_deg`` (30 deg), by linear interpolation between the last row at or above it and
  the first row below; 0 if it starts below; NaN if it never gets there.
* **Shares of the run's duration** (held values, as the integrals above, over the logged
  duration): ``negative_thrust_share`` with the thrust ``T < 0`` (no rotor can make it; with
  the campaign's thrust clamp it is 0 by construction), ``rotor_limit_share`` with the mixer
  saturated (some rotor command clipped at a limit; the ``at_rotor_limit`` channel of the
  realistic plant) -- NaN for the rigid body, which has no rotors.
* **Set switches** ``set_switches``: changes of the applied MRP set ``h`` between consecutive
  logged rows -- the jumps of the hybrid law, and the chattering of the memoryless one
  (whose ``n_jumps`` is 0: it has no memory to jump). A jump at the first sample (a start
  already in the jump set) is counted by ``n_jumps`` only: no logged row precedes it.
* **success** (the campaign's definition): the run reached ``t_final`` (no divergence, no
  jump cap) and at ``t_final`` the position error is below ``success_pos`` (5 cm) and the
  attitude error below ``success_att_deg`` (5 deg).
"""

from __future__ import annotations

import numpy as np

__all__ = ["METRIC_NAMES", "batch_metrics", "run_metrics"]

#: Columns of :func:`run_metrics`, with units.
METRIC_NAMES: dict[str, str] = {
    "rms_pos_err": "m", "max_pos_err": "m", "final_pos_err": "m", "settle_time": "s",
    "max_att_err": "deg", "final_att_err": "deg", "initial_att_err": "rad",
    "rotation_travelled": "rad", "excess_rotation": "rad", "n_jumps": "",
    "int_T2": "N^2 s", "int_tau2": "N^2 m^2 s", "time_saturated": "s", "thrust_min": "N",
    "thrust_max": "N", "altitude_loss": "m", "time_upright": "s",
    "negative_thrust_share": "", "rotor_limit_share": "", "set_switches": "",
    "completed": "", "success": "",
}
#: Attitude error below which a run counts as upright (deg; ``time_upright``).
UPRIGHT_DEG = 30.0


def _last_valid(a: np.ndarray) -> np.ndarray:
    """Index of the last finite entry per row (-1 if none)."""
    ok = np.isfinite(a)
    k = a.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1)
    return np.where(ok.any(axis=1), k, -1)


def _held_integral(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Left Riemann sum of each row of ``f`` on ``t`` (NaN rows contribute nothing)."""
    dt = np.diff(t)
    return np.nansum(f[:, :-1] * dt, axis=1)


def _settle(t: np.ndarray, e: np.ndarray, tol: float) -> np.ndarray:
    N, K = e.shape
    lastv = _last_valid(e)
    rows = np.arange(N)
    not_below = ~(e < tol)
    not_below &= np.isfinite(e)
    cols = np.arange(K)
    k = np.where(not_below, cols, -1).max(axis=1)  # last row at or above tol
    out = np.full(N, np.nan)
    out[k < 0] = 0.0
    mid = (k >= 0) & (k < lastv)
    km = k[mid]
    e0, e1 = e[rows[mid], km], e[rows[mid], km + 1]
    frac = np.where(e0 > e1, (e0 - tol) / np.where(e0 > e1, e0 - e1, 1.0), 0.0)
    out[mid] = t[km] + np.clip(frac, 0.0, 1.0) * (t[km + 1] - t[km])
    out[lastv < 0] = np.nan
    return out


def _first_below(t: np.ndarray, a: np.ndarray, level: float) -> np.ndarray:
    """First time each row of ``a`` is below ``level``, interpolated linearly between the
    row before and the first row below; 0 if the first row is below; NaN if none is."""
    N = a.shape[0]
    below = np.isfinite(a) & (a < level)
    k = np.argmax(below, axis=1)
    out = np.full(N, np.nan)
    hit = below.any(axis=1)
    out[hit & (k == 0)] = 0.0
    mid = hit & (k > 0)
    rows, km = np.flatnonzero(mid), k[mid]
    a0, a1 = a[rows, km - 1], a[rows, km]
    frac = np.where(a0 > a1, (a0 - level) / np.where(a0 > a1, a0 - a1, 1.0), 1.0)
    out[mid] = t[km - 1] + np.clip(frac, 0.0, 1.0) * (t[km] - t[km - 1])
    return out


def _share(t: np.ndarray, valid: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Held share of the logged duration where ``f`` (0/1) holds (NaN rows: no duration)."""
    dur = _held_integral(t, np.where(valid, 1.0, np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(dur > 0, _held_integral(t, np.where(valid, f, np.nan))
                        / np.where(dur > 0, dur, 1.0), np.nan)


def run_metrics(t: np.ndarray, channels: dict[str, np.ndarray], completed: np.ndarray,
                n_jumps: np.ndarray, *, settle_tol: float = 0.05, sat_level: float = 0.9,
                success_pos: float = 0.05, success_att_deg: float = 5.0,
                upright_deg: float = UPRIGHT_DEG) -> dict[str, np.ndarray]:
    """Metrics of N runs from their logged channels.

    Parameters
    ----------
    t : (K,) array
        Logged times (s).
    channels : dict of (N, K) arrays
        At least ``pos_err``, ``att_err`` (rad), ``att_rate``, ``T``, ``tau_sq``, ``sat_p``
        (:data:`~mrpquad_ctrl.campaigns.batch.LOG_CHANNELS`), NaN after a run stopped;
        optional: ``z`` (height, m; without it ``altitude_loss`` is NaN), ``h`` (the MRP set
        applied; without it ``set_switches`` is NaN) and ``at_rotor_limit`` (1 where the
        mixer is saturated; without it -- the rigid body -- ``rotor_limit_share`` is NaN).
    completed : (N,) bool array
        Runs that reached ``t_final``.
    n_jumps : (N,) int array
    settle_tol, sat_level, success_pos, success_att_deg, upright_deg : float
        See the module notes.

    Returns
    -------
    dict of (N,) arrays
        Keys :data:`METRIC_NAMES` (NaN where a metric does not exist).
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(channels["pos_err"], dtype=float)
    N = e.shape[0]
    rows = np.arange(N)
    lastv = _last_valid(e)
    e2 = e * e
    dt = np.diff(t)
    pair = np.isfinite(e2[:, 1:]) & np.isfinite(e2[:, :-1])
    # row-wise sums (not a matrix product, whose rounding depends on the number of rows):
    # a run's metrics must not depend on the runs batched with it
    area = np.sum(np.where(pair, 0.5 * (e2[:, 1:] + e2[:, :-1]), 0.0) * dt, axis=1)
    dur = np.sum(pair * dt, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.where(dur > 0, np.sqrt(area / np.where(dur > 0, dur, 1.0)),
                       e[rows, np.maximum(lastv, 0)])
    att = np.degrees(np.asarray(channels["att_err"], dtype=float))
    safe = np.maximum(lastv, 0)
    has = lastv >= 0
    completed = np.asarray(completed, dtype=bool)

    def final(a):
        return np.where(has, a[rows, safe], np.nan)

    def fmax(a):
        return np.where(has, np.nanmax(np.where(np.isfinite(a), a, -np.inf), axis=1), np.nan)

    def fmin(a):
        return np.where(has, np.nanmin(np.where(np.isfinite(a), a, np.inf), axis=1), np.nan)

    T = np.asarray(channels["T"], dtype=float)
    travelled = _held_integral(t, np.asarray(channels["att_rate"], dtype=float))
    init = np.radians(att[:, 0])
    settle = _settle(t, e, settle_tol)
    settle[~completed] = np.nan
    sat = np.asarray(channels["sat_p"], dtype=float)
    out = {
        "rms_pos_err": rms,
        "max_pos_err": fmax(e),
        "final_pos_err": final(e),
        "settle_time": settle,
        "max_att_err": fmax(att),
        "final_att_err": final(att),
        "initial_att_err": init,
        "rotation_travelled": travelled,
        "excess_rotation": travelled - init,
        "n_jumps": np.asarray(n_jumps, dtype=float),
        "int_T2": _held_integral(t, T * T),
        "int_tau2": _held_integral(t, np.asarray(channels["tau_sq"], dtype=float)),
        "time_saturated": _held_integral(t, np.where(np.isfinite(sat), sat > sat_level,
                                                     np.nan).astype(float)),
        "thrust_min": fmin(T),
        "thrust_max": fmax(T),
        "altitude_loss": _altitude_loss(channels, has),
        "time_upright": _first_below(t, att, upright_deg),
        "negative_thrust_share": _share(t, np.isfinite(T), (T < 0.0).astype(float)),
        "rotor_limit_share": _optional_share(t, channels, "at_rotor_limit", N),
        "set_switches": _set_switches(channels, N),
        "completed": completed.astype(float),
    }
    out["success"] = (completed & (out["final_pos_err"] < success_pos)
                      & (out["final_att_err"] < success_att_deg)).astype(float)
    return out


def _altitude_loss(channels: dict, has: np.ndarray) -> np.ndarray:
    if "z" not in channels:
        return np.full(has.shape, np.nan)
    z = np.asarray(channels["z"], dtype=float)
    low = np.nanmin(np.where(np.isfinite(z), z, np.inf), axis=1)
    return np.where(has & np.isfinite(z[:, 0]), np.maximum(0.0, z[:, 0] - low), np.nan)


def _optional_share(t: np.ndarray, channels: dict, key: str, N: int) -> np.ndarray:
    if key not in channels:
        return np.full(N, np.nan)
    f = np.asarray(channels[key], dtype=float)
    return _share(t, np.isfinite(f), f)


def _set_switches(channels: dict, N: int) -> np.ndarray:
    if "h" not in channels:
        return np.full(N, np.nan)
    h = np.asarray(channels["h"], dtype=float)
    pair = np.isfinite(h[:, 1:]) & np.isfinite(h[:, :-1])
    return np.sum(pair & (h[:, 1:] != h[:, :-1]), axis=1).astype(float)


def batch_metrics(res, **kw) -> dict[str, np.ndarray]:
    """:func:`run_metrics` of a :class:`~mrpquad_ctrl.campaigns.batch.BatchResult`.

    Parameters
    ----------
    res : BatchResult
        The batch.
    **kw
        Passed to :func:`run_metrics`.

    Returns
    -------
    dict of (N,) arrays
        The metrics (:data:`METRIC_NAMES`).
    """
    from .batch import LOG_CHANNELS, STATUS_OK

    ch = {c: res.log[:, :, i] for i, c in enumerate(LOG_CHANNELS)}
    return run_metrics(res.t, ch, res.status == STATUS_OK, res.n_jumps, **kw)
