"""Identify rotor-drag and thrust coefficients from a flight log by linear least squares.

Model (RotorPy's multirotor, also :mod:`mrpquad_models.realistic`; body frame B, ``R`` body
-> inertial, z up)::

    m (v' + g e3) = R F_B,
    F_B = sum_i [ k_eta w_i^2 e3 + k_h |a_i,xy|^2 e3 - w_i diag(k_d, k_d, k_z) a_i ]
          - |v_B| diag(c_Dx, c_Dy, c_Dz) v_B

with ``v_B = R^T (v - wind)`` the body airspeed, ``a_i = v_B + w x r_i`` the airspeed of
rotor hub ``i`` (``r_i`` from the base preset) and ``w_i`` its speed. ``F_B`` is linear in
``theta = (k_eta, k_d, k_z, c_Dx, c_Dy, c_Dz, k_h)``: ``F_B = Phi(t) theta`` with regressor
columns built from the log alone. The mass ``m`` is the base preset's, so every estimate is
relative to it: a log of a heavier vehicle gives a proportionally larger ``k_eta`` (the
thrust/mass scale, reported as ``thrust_scale = k_eta / k_eta_base``).

Estimation (offline; this is not the control path):

1. Rotor speeds: the measured ones, else the commanded speeds through the preset's
   first-order lag ``tau_m`` (exact for commands held over each step), else the commanded
   thrust split equally (``w = sqrt(T / (4 k_eta_base))``) through the same lag.
2. Acceleration ``v'`` by a Savitzky-Golay differentiator (``scipy.signal.savgol_filter``,
   window ``window`` s, cubic); every regressor column, rotated to the inertial frame, is
   smoothed by the *same* filter (derivative order 0), so filter and rotation commute with
   the model. Half a window is dropped at each end.
3. Ordinary least squares on the three inertial axes of every sample (columns scaled to unit
   norm); standard errors from a Newey-West (Bartlett) covariance with a lag of one window,
   because the smoothing correlates neighbouring residuals; 95 % intervals are +-1.96 s.e.

Excitation: ``k_d`` needs in-plane airspeed, ``k_z`` vertical airspeed, ``c_D`` per axis a
varying speed along that axis, ``k_h`` in-plane airspeed; hover excites none of them. A
required coefficient (``k_eta, k_d, k_z``) whose excitation is below :data:`MIN_EXCITATION`,
or whose column is (nearly) a combination of the others (variance inflation above
:data:`MAX_VIF`), raises :class:`IdentificationError` naming it; an optional one (``c_D``,
``k_h``) is held at the base preset's value and the result says so. Any coefficient can be
held on purpose (``hold``).
"""

from __future__ import annotations

import datetime
import json
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import MRPQuadError
from .flight_logs import FlightLog
from .vehicles import Vehicle, load_vehicle

__all__ = [
    "COEFFICIENTS",
    "MAX_VIF",
    "MIN_EXCITATION",
    "IdentificationError",
    "IdentifyResult",
    "confidence_figure",
    "identify",
    "rotor_speeds",
    "vehicle_toml",
    "write_report",
]

G = 9.81
#: Every coefficient the model has, in the order of ``theta``.
COEFFICIENTS = ("k_eta", "k_d", "k_z", "c_Dx", "c_Dy", "c_Dz", "k_h")
#: Coefficients that must be identified unless held.
REQUIRED = ("k_eta", "k_d", "k_z")
#: Units of each coefficient.
UNITS = {"k_eta": "N/(rad/s)^2", "k_d": "kg/rad", "k_z": "kg/rad", "c_Dx": "kg/m",
         "c_Dy": "kg/m", "c_Dz": "kg/m", "k_h": "kg/m"}
#: Minimum excitation per coefficient: (what is measured, unit, threshold, advice).
MIN_EXCITATION: dict[str, tuple[str, str, float, str]] = {
    "k_eta": ("RMS of sum w_i^2", "(rad/s)^2", 1.0, "the rotors must spin"),
    "k_d": ("RMS in-plane body airspeed", "m/s", 0.3,
            "hover does not excite rotor drag: fly a circle or figure-eight at 1-3 m/s"),
    "k_z": ("RMS vertical body airspeed", "m/s", 0.1,
            "climb and descend during the flight (e.g. +-0.3 m at 0.3 Hz)"),
    "c_Dx": ("RMS of ‖v_B‖ v_Bx", "(m/s)^2", 0.5, "fly faster along body x"),
    "c_Dy": ("RMS of ‖v_B‖ v_By", "(m/s)^2", 0.5, "fly faster along body y"),
    "c_Dz": ("RMS of ‖v_B‖ v_Bz", "(m/s)^2", 0.5, "climb and descend faster"),
    "k_h": ("RMS of in-plane hub airspeed^2", "(m/s)^2", 0.5, "fly faster"),
}
#: Largest variance inflation factor (unit-norm columns) of an identified coefficient.
MAX_VIF = 1.0e4
#: z value of the 95 % confidence intervals.
Z95 = 1.959963984540054


class IdentificationError(MRPQuadError):
    """A log that cannot identify the coefficients: too few samples, or a coefficient that
    the flight does not excite or that cannot be told apart from another (named)."""


def _rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) body -> inertial rotations of unit quaternions (N, 4), scalar first."""
    w, x, y, z = q.T
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _lagged(cmd: np.ndarray, dt: float, tau: float, lo: float, hi: float) -> np.ndarray:
    """First-order lag of commands held over each step: ``w_{k+1} = c_k + (w_k - c_k) e``."""
    c = np.clip(cmd, lo, hi)
    if tau <= 0.0:
        return c
    e = math.exp(-dt / tau)
    out = np.empty_like(c)
    out[0] = c[0]
    for k in range(c.shape[0] - 1):
        out[k + 1] = c[k] + (out[k] - c[k]) * e
    return out


def rotor_speeds(log: FlightLog, vehicle: Vehicle) -> tuple[np.ndarray, str]:
    """The rotor speeds the fit uses, and where they come from.

    Parameters
    ----------
    log : FlightLog
        The log.
    vehicle : Vehicle
        Base preset (its ``tau_m``, speed limits and ``k_eta`` for commanded data).

    Returns
    -------
    omega : ndarray, shape (N, 4)
        Rotor speeds (rad/s).
    source : str
        ``"measured"``, ``"commanded speeds through tau_m = ... s"`` or ``"commanded
        thrust ..."``.
    """
    dt = float(np.median(np.diff(log.t)))
    lo, hi = vehicle.speed_min, vehicle.speed_max
    if log.omega is not None:
        return np.asarray(log.omega), "measured rotor speeds"
    if log.omega_cmd is not None:
        return (_lagged(log.omega_cmd, dt, vehicle.tau_m, lo, hi),
                (f"commanded rotor speeds through the base preset's lag tau_m = "
                f"{vehicle.tau_m:g} s"))
    w = np.sqrt(np.maximum(log.thrust_cmd, 0.0) / (4.0 * vehicle.k_eta))
    return (_lagged(np.repeat(w[:, None], 4, axis=1), dt, vehicle.tau_m, lo, hi),
            (f"commanded thrust split equally (w = sqrt(T / (4 k_eta_base))) through "
            f"tau_m = {vehicle.tau_m:g} s: k_eta is the thrust scale of the command"))


def _regressors(log: FlightLog, omega: np.ndarray, rpos: np.ndarray
                ) -> tuple[np.ndarray, dict[str, float]]:
    """Body-frame regressors Phi (N, 3, 7) and the excitation measures per coefficient."""
    R = _rotation_matrices(log.q)
    air = log.v - (log.wind if log.wind is not None else 0.0)
    vB = np.einsum("nji,nj->ni", R, air)
    # hub airspeeds a_i = v_B + w x r_i: (N, 4, 3)
    a = vB[:, None, :] + np.cross(log.w[:, None, :], rpos[None, :, :])
    n = log.n
    Phi = np.zeros((n, 3, len(COEFFICIENTS)))
    Phi[:, 2, 0] = np.sum(omega ** 2, axis=1)
    Phi[:, 0, 1] = -np.sum(omega * a[:, :, 0], axis=1)
    Phi[:, 1, 1] = -np.sum(omega * a[:, :, 1], axis=1)
    Phi[:, 2, 2] = -np.sum(omega * a[:, :, 2], axis=1)
    speed = np.linalg.norm(vB, axis=1)
    for ax in range(3):
        Phi[:, ax, 3 + ax] = -speed * vB[:, ax]
    Phi[:, 2, 6] = np.sum(a[:, :, 0] ** 2 + a[:, :, 1] ** 2, axis=1)

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x))))

    exc = {"k_eta": rms(Phi[:, 2, 0]), "k_d": rms(np.linalg.norm(vB[:, :2], axis=1)),
           "k_z": rms(vB[:, 2]), "c_Dx": rms(Phi[:, 0, 3]), "c_Dy": rms(Phi[:, 1, 4]),
           "c_Dz": rms(Phi[:, 2, 5]), "k_h": rms(Phi[:, 2, 6]) / 4.0}
    return Phi, exc


def _base_values(v: Vehicle) -> dict[str, float]:
    return {"k_eta": v.k_eta, "k_d": v.k_d, "k_z": v.k_z, "c_Dx": v.drag[0],
            "c_Dy": v.drag[1], "c_Dz": v.drag[2], "k_h": v.k_h}


def _expand_hold(hold: Iterable[str], verb: str = "hold") -> set[str]:
    out: set[str] = set()
    for h in hold:
        h = h.strip()
        if not h:
            continue
        if h == "c_D":
            out.update(("c_Dx", "c_Dy", "c_Dz"))
        elif h in COEFFICIENTS:
            out.add(h)
        else:
            raise IdentificationError(f"cannot {verb} {h!r}: coefficients are "
                                      f"{', '.join(COEFFICIENTS)} (or c_D for all three)")
    return out


def _cut(log: FlightLog, t_range: tuple[float, float]) -> FlightLog:
    """The rows of ``log`` inside ``[t_start, t_end]``."""
    t0, t1 = (float(x) for x in t_range)
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise IdentificationError(f"the time range must be two finite times t_start < t_end, "
                                  f"got {t_range!r}")
    keep = (log.t >= t0) & (log.t <= t1)
    if keep.sum() < 2:
        raise IdentificationError(f"the time range [{t0:g}, {t1:g}] s holds {int(keep.sum())} "
                                  f"row(s) of the log (it spans [{log.t[0]:g}, {log.t[-1]:g}] s)")
    kw = {name: (None if getattr(log, name) is None else np.asarray(getattr(log, name))[keep])
          for name in ("t", "p", "v", "q", "w", "omega", "omega_cmd", "thrust_cmd", "wind")}
    return FlightLog(**kw, meta=dict(log.meta))


@dataclass(frozen=True)
class IdentifyResult:
    """The outcome of :func:`identify`.

    Attributes
    ----------
    vehicle : Vehicle
        The base preset.
    estimates : dict of str to float
        Every coefficient of :data:`COEFFICIENTS`: the estimate, or the base value where held.
    std_errors : dict of str to float
        Standard error of each fitted coefficient (Newey-West); 0 where held.
    fitted : tuple of str
        The coefficients estimated from the log.
    held : dict of str to str
        Held coefficient -> why (asked for, or not excited: the measure and the threshold).
    excitation : dict of str to float
        Excitation measure of each coefficient (:data:`MIN_EXCITATION`).
    vif : dict of str to float
        Variance inflation factor of each fitted coefficient.
    t : ndarray, shape (M,)
        Times of the samples used (s).
    force_measured, force_fitted : ndarray, shape (M, 3)
        ``m R^T (v' + g e3)`` and the model's force with the estimates, body frame (N).
    residual_rms : ndarray, shape (3,)
        RMS of the body-frame residual per axis (N).
    rotor_source : str
        Where the rotor speeds came from (:func:`rotor_speeds`).
    window : float
        Savitzky-Golay window (s).
    dt : float
        Sample period of the log (s).
    log_source : str
        The log's ``meta["source"]``.
    notes : list of str
        Remarks for the report.
    """

    vehicle: Vehicle
    estimates: dict
    std_errors: dict
    fitted: tuple
    held: dict
    excitation: dict
    vif: dict
    t: np.ndarray
    force_measured: np.ndarray
    force_fitted: np.ndarray
    residual_rms: np.ndarray
    rotor_source: str
    window: float
    dt: float
    log_source: str = ""
    notes: list = field(default_factory=list)

    def ci95(self, name: str) -> tuple[float, float]:
        """95 % confidence interval of a coefficient (the base value twice if held).

        Parameters
        ----------
        name : str
            A coefficient of :data:`COEFFICIENTS`.

        Returns
        -------
        (float, float)
            Lower and upper bound.
        """
        e, s = self.estimates[name], self.std_errors[name]
        return e - Z95 * s, e + Z95 * s

    @property
    def base_values(self) -> dict[str, float]:
        """The base preset's value of each coefficient."""
        return _base_values(self.vehicle)

    @property
    def thrust_scale(self) -> float:
        """``k_eta / k_eta_base`` (equivalently base mass / true mass if k_eta is known)."""
        return self.estimates["k_eta"] / self.vehicle.k_eta

    @property
    def residual_rms_total(self) -> float:
        """RMS of the residual force norm (N)."""
        return float(np.sqrt(np.sum(self.residual_rms ** 2)))

    def invalid(self) -> list[str]:
        """Fitted coefficients that are negative with a 95 % interval excluding 0.

        Returns
        -------
        list of str
            Their names (a vehicle file cannot hold them).
        """
        return [k for k in self.fitted if self.ci95(k)[1] < 0.0]

    def toml_values(self) -> dict[str, float]:
        """The values a vehicle file gets: the estimates, a negative estimate whose interval
        contains 0 set to 0.

        Returns
        -------
        dict of str to float
        """
        return {k: max(v, 0.0) if k in self.fitted else v for k, v in self.estimates.items()}

    def to_dict(self) -> dict:
        """JSON-friendly summary (no arrays but the residual RMS).

        Returns
        -------
        dict
        """
        co = {}
        for k in COEFFICIENTS:
            lo, hi = self.ci95(k)
            base = self.base_values[k]
            co[k] = {"estimate": self.estimates[k], "std_error": self.std_errors[k],
                     "ci95": [lo, hi], "unit": UNITS[k], "base": base,
                     "fitted": k in self.fitted, "held": self.held.get(k),
                     "excitation": self.excitation[k],
                     "vif": self.vif.get(k)}
        fz = max(float(np.abs(self.force_measured[:, 2]).mean()), 1e-300)
        return {"base_vehicle": self.vehicle.name, "base_source": self.vehicle.source,
                "mass_kg": self.vehicle.mass, "log": self.log_source,
                "samples": int(self.t.size), "dt_s": self.dt, "window_s": self.window,
                "rotor_speeds": self.rotor_source, "coefficients": co,
                "thrust_scale": self.thrust_scale,
                "residual_rms_N": self.residual_rms.tolist(),
                "residual_rms_total_N": self.residual_rms_total,
                "residual_rms_over_mean_thrust": self.residual_rms_total / fz,
                "invalid": self.invalid(), "notes": list(self.notes)}


def identify(log: FlightLog, base: str | Path | Vehicle = "crazyflie", *,
             window: float = 0.15, hold: Iterable[str] = (), fit: Iterable[str] = (),
             polyorder: int = 3, t_range: tuple[float, float] | None = None
             ) -> IdentifyResult:
    """Estimate ``k_eta, k_d, k_z`` (and ``c_D``, ``k_h`` when excited) from a flight log.

    Parameters
    ----------
    log : FlightLog
        Uniformly sampled log (:mod:`mrpquad_ctrl.flight_logs`).
    base : str, Path or Vehicle
        Base preset: mass, rotor positions, ``tau_m``, limits, and the values of held
        coefficients.
    window : float
        Savitzky-Golay window (s); at least ``polyorder + 2`` samples.
    hold : iterable of str
        Coefficients to keep at the base value (``"c_D"`` holds all three).
    fit : iterable of str
        Optional coefficients (``c_Dx``, ``c_Dy``, ``c_Dz``, ``k_h`` or ``c_D``) to fit even if
        below their excitation threshold (still refused when collinear).
    polyorder : int
        Savitzky-Golay polynomial order.
    t_range : (float, float), optional
        Use only the rows with ``t_start <= t <= t_end`` (s), e.g. to leave out take-off,
        ground contact and landing, whose contact forces the model does not have.

    Returns
    -------
    IdentifyResult
        Estimates, standard errors, the forces and residuals.

    Raises
    ------
    IdentificationError
        Non-uniform sampling, too few samples, a required coefficient not excited or not
        separable (the message names it and says what flight would excite it).

    Notes
    -----
    The method is in the module docstring.
    """
    from scipy.signal import savgol_filter

    v = base if isinstance(base, Vehicle) else load_vehicle(base)
    if t_range is not None:
        log = _cut(log, t_range)
    held_req = _expand_hold(hold)
    forced = _expand_hold(fit, "fit")
    if forced & set(REQUIRED):
        raise IdentificationError(f"fit: {', '.join(sorted(forced & set(REQUIRED)))} is always "
                                  f"fitted; fit= (--fit) takes the optional coefficients "
                                  f"{', '.join(c for c in COEFFICIENTS if c not in REQUIRED)}")
    if forced & held_req:
        raise IdentificationError(f"{', '.join(sorted(forced & held_req))} is both held "
                                  f"(--hold) and fitted (--fit); give it to one of them")
    dts = np.diff(log.t)
    dt = float(np.median(dts))
    if np.max(np.abs(dts - dt)) > 0.01 * dt:
        k = int(np.argmax(np.abs(dts - dt)))
        raise IdentificationError(f"the log must be uniformly sampled: step {dts[k]:.6g} s at "
                                  f"row {k + 1} against the median {dt:.6g} s (resample it)")
    if not (isinstance(window, (int, float)) and math.isfinite(window) and window > 0.0):
        raise IdentificationError(f"window must be a finite number of seconds > 0, got "
                                  f"{window!r}")
    W = round(window / dt) | 1
    if W < polyorder + 2:
        raise IdentificationError(f"window = {window!r} s is {W} sample(s) at dt = {dt:g} s; "
                                  f"it needs at least {polyorder + 2}")
    n_min = max(3 * W, 20 * len(COEFFICIENTS))
    if log.n < n_min:
        raise IdentificationError(f"too few samples: the log has {log.n} rows, identification "
                                  f"needs at least {n_min} (3 windows of {W} samples and 20 "
                                  f"per coefficient)")
    omega, source = rotor_speeds(log, v)
    rpos = np.array(v.rotor_positions, dtype=float)
    Phi_B, exc = _regressors(log, omega, rpos)
    base_vals = _base_values(v)

    held: dict[str, str] = {k: "held at the base value on request" for k in held_req}
    for k in COEFFICIENTS:
        if k in held:
            continue
        what, unit, thr, advice = MIN_EXCITATION[k]
        if exc[k] < thr and k not in forced:
            msg = (f"{k} is not identifiable from this log: {what} = {exc[k]:.3g} {unit} "
                   f"< {thr:g} {unit} ({advice})")
            if k in REQUIRED:
                raise IdentificationError(msg + f"; or hold it at the base value "
                                                f"(--hold {k})")
            held[k] = f"not excited: {what} = {exc[k]:.3g} {unit} < {thr:g} {unit}"

    R = _rotation_matrices(log.q)
    sl = slice(W // 2, log.n - W // 2)
    acc = savgol_filter(log.v, W, polyorder, deriv=1, delta=dt, axis=0)
    y = v.mass * (acc + np.array([0.0, 0.0, G]))  # (N, 3) inertial
    Phi_I = np.einsum("nij,njk->nik", R, Phi_B)  # (N, 3, P) inertial
    Phi_S = savgol_filter(Phi_I, W, polyorder, deriv=0, axis=0)
    for k in held:
        y = y - Phi_S[:, :, COEFFICIENTS.index(k)] * base_vals[k]
    fitted = [k for k in COEFFICIENTS if k not in held]
    idx = [COEFFICIENTS.index(k) for k in fitted]
    Xs = Phi_S[sl][:, :, idx]  # (M, 3, p)
    ys = y[sl]
    M, p = Xs.shape[0], len(idx)
    X = Xs.reshape(3 * M, p)
    Y = ys.reshape(3 * M)
    scale = np.linalg.norm(X, axis=0)
    zero = [fitted[j] for j in range(p) if scale[j] == 0.0]
    if zero:
        raise IdentificationError(f"{zero[0]} is not identifiable from this log: its "
                                  f"regressor is zero")
    Z = X / scale
    ZtZ = Z.T @ Z
    try:
        ZtZ_inv = np.linalg.inv(ZtZ)
    except np.linalg.LinAlgError:
        ZtZ_inv = np.full((p, p), np.inf)
    vif = {fitted[j]: float(ZtZ_inv[j, j]) for j in range(p)}
    bad = [k for k in fitted if not vif[k] < MAX_VIF]
    if bad:
        k = max(bad, key=lambda name: vif[name])
        j = fitted.index(k)
        corr = np.abs(ZtZ[j])
        corr[j] = -1.0
        other = fitted[int(np.argmax(corr))]
        what = "required" if k in REQUIRED else "optional"
        raise IdentificationError(
            f"{k} is not identifiable from this log: its regressor is nearly a combination of "
            f"the others (variance inflation {vif[k]:.3g} > {MAX_VIF:g}; closest: {other}); "
            f"vary the flight more, or hold it (--hold {k}; {what} coefficient)")
    beta, *_ = np.linalg.lstsq(Z, Y, rcond=None)
    theta = beta / scale
    E = Y - Z @ beta
    # Newey-West covariance with Bartlett weights over one window (per-sample scores)
    g = (Z * E[:, None]).reshape(M, 3, p).sum(axis=1)
    S = g.T @ g
    for lag in range(1, W + 1):
        w_l = 1.0 - lag / (W + 1.0)
        Gl = g[lag:].T @ g[:-lag]
        S += w_l * (Gl + Gl.T)
    cov_b = ZtZ_inv @ S @ ZtZ_inv * (3 * M / max(3 * M - p, 1))
    se = np.sqrt(np.maximum(np.diag(cov_b), 0.0)) / scale

    estimates = dict(base_vals)
    std_errors = {k: 0.0 for k in COEFFICIENTS}
    for j, k in enumerate(fitted):
        estimates[k] = float(theta[j])
        std_errors[k] = float(se[j])
    # body-frame forces for the report and figure (the fit used the inertial frame)
    y_all = v.mass * (acc + np.array([0.0, 0.0, G]))
    th_all = np.array([estimates[k] for k in COEFFICIENTS])
    F_fit_I = Phi_S @ th_all
    Rt = np.transpose(R, (0, 2, 1))
    F_meas = np.einsum("nij,nj->ni", Rt, y_all)[sl]
    F_fit = np.einsum("nij,nj->ni", Rt, F_fit_I)[sl]
    res_rms = np.sqrt(np.mean((F_meas - F_fit) ** 2, axis=0))
    notes = []
    if log.omega is None and log.omega_cmd is None:
        notes.append("rotor speeds inferred from the commanded thrust with the base k_eta: "
                     "k_eta is the delivered/commanded thrust scale times k_eta_base, and "
                     "k_d, k_z carry the error of the inferred speeds")
    if log.omega is None:
        notes.append(f"rotor lag: the base preset's tau_m = {v.tau_m:g} s was assumed")
    return IdentifyResult(vehicle=v, estimates=estimates, std_errors=std_errors,
                          fitted=tuple(fitted), held=held, excitation=exc, vif=vif,
                          t=log.t[sl].copy(), force_measured=F_meas, force_fitted=F_fit,
                          residual_rms=res_rms, rotor_source=source, window=W * dt, dt=dt,
                          log_source=str(log.meta.get("source", "")), notes=notes)


# ---------------------------------------------------------------------------- the figure


def confidence_figure(result: IdentifyResult):
    """Measured against fitted body-frame force per axis, and the residual histogram.

    Parameters
    ----------
    result : IdentifyResult
        From :func:`identify`.

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: body x, y, z force (measured, fitted) against time; histogram of the
        residuals per axis. The title lists the fitted coefficients with 95 % intervals.
    """
    from . import plots

    fig = plots.new_figure(10.0, 7.5)
    axs = fig.subplots(2, 2)
    for ax_i, ax in enumerate(axs.flat[:3]):
        ax.plot(result.t, result.force_measured[:, ax_i], lw=0.8, label="measured")
        ax.plot(result.t, result.force_fitted[:, ax_i], lw=0.8, ls="--", label="fitted")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"body {'xyz'[ax_i]} force (N)")
        ax.set_title(f"body {'xyz'[ax_i]}: residual RMS {result.residual_rms[ax_i]:.3g} N",
                     fontsize=9)
        ax.legend(fontsize=8)
    ax = axs.flat[3]
    res = result.force_measured - result.force_fitted
    for ax_i in range(3):
        ax.hist(res[:, ax_i], bins=60, histtype="step", label=f"body {'xyz'[ax_i]}")
    ax.set_xlabel("residual force (N)")
    ax.set_ylabel("samples")
    ax.legend(fontsize=8)
    ax.set_title("residuals", fontsize=9)
    parts = []
    for k in result.fitted:
        lo, hi = result.ci95(k)
        parts.append(f"{k} = {result.estimates[k]:.4g} [{lo:.4g}, {hi:.4g}]")
    title = "95 % intervals: " + "; ".join(parts)
    fig.suptitle("\n".join(_wrap(title, 110)), fontsize=9)
    return fig


def _wrap(text: str, width: int) -> list[str]:
    lines, cur = [], ""
    for part in text.split("; "):
        if cur and len(cur) + len(part) + 2 > width:
            lines.append(cur + ";")
            cur = part
        else:
            cur = f"{cur}; {part}" if cur else part
    return lines + [cur]


# ------------------------------------------------------------------------- vehicle file


def _base_text(v: Vehicle) -> str:
    src = v.source
    if src.startswith("vehicle_data/"):
        return resources.files("mrpquad_ctrl").joinpath(src).read_text(encoding="utf-8")
    return Path(src).read_text(encoding="utf-8")


def _fmt(x: float) -> str:
    return repr(float(f"{x:.6g}"))


def _replace_key(text: str, table: str, key: str, value: str, comment: str) -> str:
    """Replace ``key = ...`` (value possibly a one-line array) inside ``[table]``."""
    lines = text.split("\n")
    cur = None
    for i, line in enumerate(lines):
        s = line.strip()
        m = re.match(r"^\[\s*([A-Za-z0-9_.-]+)\s*\]\s*(#.*)?$", s)
        if m:
            cur = m.group(1).strip()
            continue
        if cur == table and re.match(rf"^{re.escape(key)}\s*=", s):
            rhs = s.split("=", 1)[1].strip()
            if rhs.startswith("[") and "]" not in rhs:
                raise IdentificationError(f"{key} in [{table}] spans several lines in the "
                                          f"base file; cannot rewrite it")
            new = f"{key} = {value}"
            lines[i] = f"{new:<32} # {comment}"
            return "\n".join(lines)
    raise IdentificationError(f"the base vehicle file has no {key} in [{table}]")


def vehicle_toml(result: IdentifyResult, *, name: str | None = None,
                 command: str | None = None) -> str:
    """The base preset's vehicle file with the identified coefficients in place.

    Every other line (body, geometry, limits, ``[controller]``) is kept as in the base file.
    A header comment records the command, the log and the fit statistics; each replaced
    line carries its estimate and 95 % interval.

    Parameters
    ----------
    result : IdentifyResult
        From :func:`identify`.
    name : str, optional
        The new vehicle's ``name`` (default ``<base>_identified``).
    command : str, optional
        The command line to record.

    Returns
    -------
    str
        TOML text that :func:`mrpquad_ctrl.vehicles.load_vehicle` reads.

    Raises
    ------
    IdentificationError
        A fitted coefficient is negative with its interval excluding 0 (:meth:`invalid`).
    """
    bad = result.invalid()
    if bad:
        raise IdentificationError(f"{', '.join(bad)} identified negative (95 % interval below "
                                  f"0): the model does not fit this log; no vehicle file")
    v = result.vehicle
    vals = result.toml_values()
    text = _base_text(v)
    new_name = name or f"{v.name}_identified"

    def note(k: str) -> str:
        if k in result.fitted:
            lo, hi = result.ci95(k)
            return (f"identified: {result.estimates[k]:.4g} +- "
                    f"{Z95 * result.std_errors[k]:.2g} (95 %: [{lo:.4g}, {hi:.4g}]); "
                    f"base {result.base_values[k]:.4g}")
        return f"base value ({result.held[k]})"

    for k in ("k_eta", "k_d", "k_z", "k_h"):
        text = _replace_key(text, "rotors", k, _fmt(vals[k]), note(k))
    drag = f"[{', '.join(_fmt(vals[k]) for k in ('c_Dx', 'c_Dy', 'c_Dz'))}]"
    text = _replace_key(text, "body", "drag", drag,
                        "c_Dx, c_Dy, c_Dz: " + "; ".join(
                            f"{k} {note(k)}" for k in ("c_Dx", "c_Dy", "c_Dz")))
    text = re.sub(r'^name\s*=.*$', lambda _: f"name = {json.dumps(new_name)}", text, count=1,
                  flags=re.MULTILINE)
    text = re.sub(r'^description\s*=.*$',
                  f'description = "{v.name} with coefficients identified by mrpquad '
                  f'identify"', text, count=1, flags=re.MULTILINE)
    d = result.to_dict()
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    head = [f"# Identified by mrpquad identify ({stamp}) from {result.log_source or 'a log'};",
            f"# command: {command}" if command else "# command: (Python API)",
            f"# base: {v.source} (mass {v.mass:g} kg kept: every estimate is relative to it)",
            (f"# fit: {d['samples']} samples, dt {result.dt:g} s, Savitzky-Golay window "
            f"{result.window:g} s, rotor speeds: {result.rotor_source}"),
            (f"# residual RMS (body x, y, z) = "
            f"{', '.join(f'{r:.3g}' for r in result.residual_rms)} N "
            f"({100 * d['residual_rms_over_mean_thrust']:.2g} % of the mean thrust); "
            f"thrust scale k_eta / k_eta_base = {result.thrust_scale:.4f}"),
            ("# The [controller] gains are the base preset's (not re-tuned for the new "
            "coefficients)."), ""]
    out = "\n".join(head) + text
    try:
        data = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - a bug of the rewrite
        raise IdentificationError(f"the rewritten vehicle file is not valid TOML: {exc}") from None
    if data.get("name") != new_name:  # pragma: no cover
        raise IdentificationError("the base vehicle file has no top-level name = ... line")
    return out


def write_report(result: IdentifyResult, folder: Path, *, command: str | None = None,
                 figure: bool = True) -> list[str]:
    """Write ``report.json``, ``report.md``, ``confidence.png`` and ``vehicle.toml``.

    Parameters
    ----------
    result : IdentifyResult
        From :func:`identify`.
    folder : Path
        An existing folder.
    command : str, optional
        Recorded in the vehicle file and the report.
    figure : bool
        Write ``confidence.png``.

    Returns
    -------
    list of str
        The file names written (``vehicle.toml`` absent when :meth:`IdentifyResult.invalid`
        is not empty).
    """
    d = result.to_dict()
    d["command"] = command
    files = []
    if not result.invalid():
        (folder / "vehicle.toml").write_text(vehicle_toml(result, command=command),
                                             encoding="utf-8")
        files.append("vehicle.toml")
    (folder / "report.json").write_text(json.dumps(d, indent=1, allow_nan=False) + "\n",
                                        encoding="utf-8")
    files.append("report.json")
    if figure:
        confidence_figure(result).savefig(folder / "confidence.png", dpi=110)
        files.append("confidence.png")
    md = [f"# Identification of {result.vehicle.name} coefficients", "",
          (f"Log: `{result.log_source}`; {d['samples']} samples at dt = {result.dt:g} s; "
          f"Savitzky-Golay window {result.window:g} s; rotor speeds: {result.rotor_source}; "
          f"mass {result.vehicle.mass:g} kg (base preset)."), "",
          ("| coefficient | estimate | std. error | 95 % interval | base | excitation | "
          "status |"), "|---|---|---|---|---|---|---|"]
    for k in COEFFICIENTS:
        c = d["coefficients"][k]
        status = "fitted" if c["fitted"] else c["held"]
        what, unit, thr, _ = MIN_EXCITATION[k]
        md.append(f"| {k} ({UNITS[k]}) | {c['estimate']:.6g} | {c['std_error']:.3g} | "
                  f"[{c['ci95'][0]:.6g}, {c['ci95'][1]:.6g}] | {c['base']:.5g} | "
                  f"{what} {c['excitation']:.3g} {unit} (min {thr:g}) | {status} |")
    md += ["", (f"Residual RMS (body x, y, z): "
           f"{', '.join(f'{r:.4g}' for r in result.residual_rms)} N "
           f"({100 * d['residual_rms_over_mean_thrust']:.3g} % of the mean thrust). "
           f"Thrust scale k_eta / k_eta_base = {result.thrust_scale:.4f}."), "",
           ("The intervals (Newey-West standard errors, +-1.96 s.e.) account for measurement "
            "noise, not for a model that does not fit the vehicle or for the bias of the "
            "differentiator (about 0.2 % on k_z on a noise-free simulated log)."), ""]
    if result.invalid():
        md += [(f"**No vehicle file**: {', '.join(result.invalid())} identified negative "
               f"(interval below 0)."), ""]
    md += [f"Note: {n}." for n in result.notes] + ([""] if result.notes else [])
    if figure:
        md += ["![confidence](confidence.png)", ""]
    (folder / "report.md").write_text("\n".join(md), encoding="utf-8")
    files.append("report.md")
    return files
