"""Reference trajectories r(t) with exact analytic derivatives (eqs 7-9, 45-46).

A reference sample is the flat 25-vector of :data:`mrpquad_ctrl.signals.REF_BLOCKS`::

    pd(3) vd(3) ad(3) jd(3) sd(3) qr(4) wr(3) dwr(3)

i.e. the desired position p_d and its first four time derivatives (velocity, acceleration, jerk,
snap), the reference attitude R_r as a unit quaternion (Hamilton, scalar first, body -> inertial,
the order of ``scipy.spatial.transform.Rotation.as_quat(scalar_first=True)``), its body angular
velocity ``wr`` (defined by dR_r/dt = R_r [wr]x, eq 8) and ``dwr = d wr / dt``. Eq (7) of the paper
stops at the jerk; the snap and ``dwr`` are the bounded derivatives of eq (8) that the exact
feed-forward (eqs 27-30) needs. Every derivative is written in closed form, never by finite
differences.

Each concrete trajectory checks Assumption 1 of the paper when it is built:

* eq (9): sup_t ||p_d''(t)|| < g - sqrt(3) (M_p + M_v);
* e3' R_r(t) e3 >= 0 for all t (evaluated from ``qr`` on a dense time grid,
  e3' R e3 = 1 - 2 (q1^2 + q2^2)).

Building an infeasible trajectory raises :class:`~mrpquad_ctrl.errors.AssumptionViolation`; a
non-finite or nonsensical constructor argument raises
:class:`~mrpquad_ctrl.errors.ParameterError` (both are ``ValueError``).

Writing a new trajectory: subclass :class:`Trajectory`, set ``name``, implement
:meth:`Trajectory._fill` (one formula used by both :meth:`~Trajectory.sample` and
:meth:`~Trajectory.sample_many`), optionally override :attr:`~Trajectory.period` and
:meth:`~Trajectory.max_accel`, and call ``super().__init__(M_p=..., M_v=..., g=...)`` at the end of
the constructor, once the parameters are stored.
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np

from mrpquad_ctrl.errors import (
    AssumptionViolation,
    AssumptionWarning,
    ParameterError,
    StateError,
)
from mrpquad_ctrl.signals import N_REF, REF_SLICE

__all__ = [
    "TRAJECTORIES",
    "FigureEight",
    "Hover",
    "PaperTrajectory",
    "Trajectory",
    "make_trajectory",
    "yaw_quaternion",
]

_Fn = Callable[[Any], Any]

#: Column indices of the blocks inside a sample (see ``signals.REF_SLICE``).
_PD, _VD, _AD, _JD, _SD = (REF_SLICE[k].start for k in ("pd", "vd", "ad", "jd", "sd"))
_QR, _WR, _DWR = (REF_SLICE[k].start for k in ("qr", "wr", "dwr"))

#: Tolerance on e3' R_r e3 >= 0 (round-off of an exactly horizontal attitude).
_TILT_TOL = 1e-12


# --------------------------------------------------------------------------- helpers
def yaw_quaternion(psi: float | np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation by ``psi`` about the inertial z axis (eq 46).

    Parameters
    ----------
    psi : float or ndarray, shape (N,)
        Yaw angle(s) in rad.

    Returns
    -------
    ndarray, shape (4,) or (N, 4)
        ``(cos(psi/2), 0, 0, sin(psi/2))``, Hamilton, scalar first.
    """
    psi = np.asarray(psi, dtype=float)
    q = np.zeros(psi.shape + (4,))
    q[..., 0] = np.cos(0.5 * psi)
    q[..., 3] = np.sin(0.5 * psi)
    return q


def _real(name: str, value: Any, *, lower: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as a finite float, optionally ``>= lower`` (``> lower`` if strict)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {x!r}")
    if lower is not None and (x <= lower if strict else x < lower):
        rel = ">" if strict else ">="
        raise ParameterError(f"{name} must be {rel} {lower:g}, got {x:g}")
    return x


def _common_period(periods: list[float], max_den: int = 1000) -> float | None:
    """Least common multiple of positive periods, or None if incommensurate or empty.

    Two periods are treated as commensurate when their ratio equals a fraction with denominator
    at most ``max_den`` to 1e-9 relative accuracy.
    """
    if not periods:
        return None
    T = periods[0]
    for p in periods[1:]:
        ratio = p / T
        frac = Fraction(ratio).limit_denominator(max_den)
        if abs(float(frac) - ratio) > 1e-9 * ratio:
            return None
        T *= frac.numerator  # p / T = n / d (reduced)  =>  lcm(T, p) = n T = d p
    return T


def _fill_yaw(out: np.ndarray, psi: Any, dpsi: Any, ddpsi: Any, cos: _Fn, sin: _Fn) -> None:
    """Write a yaw-only attitude ``R_r = Rz(psi)`` (eq 46) into a zeroed sample block.

    For a rotation about the fixed axis e3 the body and inertial angular velocities coincide:
    ``wr = psi' e3`` and ``dwr = psi'' e3``.
    """
    out[..., _QR] = cos(0.5 * psi)
    out[..., _QR + 3] = sin(0.5 * psi)
    out[..., _WR + 2] = dpsi
    out[..., _DWR + 2] = ddpsi


# --------------------------------------------------------------------------- base class
def _bound_terms(params) -> tuple[str, str]:
    """The sum in ``g - sqrt(3)(...)`` of :attr:`ControllerParams.accel_bound` and its values."""
    integral = params.k_i > 0.0
    terms = "M_p + M_v + M_i" if integral else "M_p + M_v"
    vals = (f"M_p = {params.M_p:g}, M_v = {params.M_v:g}"
            + (f", M_i = {params.M_i:g}" if integral else "") + f", g = {params.g:g}")
    return terms, vals


def check_accel_bound(params, source: str = "") -> float:
    """The controller's Assumption-1 bound, refused when no reference can satisfy eq (9).

    Parameters
    ----------
    params : ControllerParams
        The controller's parameters.
    source : str
        Where they came from, put in front of the message; empty: nothing.

    Returns
    -------
    float
        :attr:`ControllerParams.accel_bound <mrpquad_ctrl.params.ControllerParams.accel_bound>`
        (m/s^2), > 0.

    Raises
    ------
    AssumptionViolation
        The bound is <= 0 (not even hover satisfies eq 9): the message names the source, the
        saturation levels and the largest sum allowed.
    """
    bound = float(params.accel_bound)
    if not bound > 0.0:
        terms, vals = _bound_terms(params)
        pre = f"{source}: " if source else ""
        raise AssumptionViolation(
            f"{pre}Assumption 1, eq (9) holds for no reference, not even hover: g - sqrt(3)"
            f"({terms}) = {bound:.4g} m/s^2 <= 0 ({vals}); allowed: {terms} < g / sqrt(3) = "
            f"{params.g / math.sqrt(3.0):.4g} m/s^2")
    return bound


class Trajectory(ABC):
    """Reference trajectory r(t) of eq (7), extended to snap and ``dwr`` (eq 8).

    Subclasses implement :meth:`_fill`. The constructor of every concrete subclass takes the
    keyword arguments ``M_p``, ``M_v`` (position / velocity saturation levels of eq 16) and ``g``
    and calls :meth:`check_assumption1` with them, so an infeasible trajectory cannot be built.

    Parameters
    ----------
    M_p, M_v : float
        Saturation levels (m/s^2) the trajectory is checked against (Assumption 1, eq 9).
    g : float
        Gravity (m/s^2).

    Attributes
    ----------
    name : str
        Registry name (see :data:`TRAJECTORIES`).
    check_horizon : float
        Time span (s) of the dense grid used by the grid-based checks when the trajectory is not
        periodic (:attr:`period` is None).
    grid_points : int
        Number of grid points of those checks.
    """

    name: str = "trajectory"
    check_horizon: float = 120.0
    grid_points: int = 20001

    def __init__(self, *, M_p: float = 1.0, M_v: float = 1.0, g: float = 9.81) -> None:
        self.check_assumption1(M_p, M_v, g)

    # ---- to implement ------------------------------------------------------------------
    @abstractmethod
    def _fill(self, t: Any, out: np.ndarray, cos: _Fn, sin: _Fn) -> None:
        """Write r(t) into the zero-initialised ``out``.

        Called with either a float ``t``, ``out`` of shape (25,) and ``math.cos``/``math.sin``
        (fast scalar path), or ``t`` of shape (N,), ``out`` of shape (N, 25) and
        ``np.cos``/``np.sin`` (vectorised path). Write each column as ``out[..., k] = expr``
        with ``expr`` built only from ``t``, ``cos``, ``sin`` and arithmetic, so both paths give
        the same numbers.
        """

    # ---- public API ----------------------------------------------------------------------
    @property
    def period(self) -> float | None:
        """Smallest T > 0 with ``sample(t + T) == sample(t)`` for all t, in s.

        ``None`` when the reference is not periodic (constant, drifting, or incommensurate
        frequencies). The sign of ``qr`` counts: a yaw rate w gives a quaternion period of
        4 pi / |w| (twice that of R_r).
        """
        return None

    def sample(self, t: float) -> np.ndarray:
        """Evaluate the reference at time ``t``.

        Parameters
        ----------
        t : float
            Time in s (finite; negative times are evaluated by the same formula).

        Returns
        -------
        ndarray, shape (25,)
            ``pd vd ad jd sd qr wr dwr`` (``signals.REF_BLOCKS`` order).

        Raises
        ------
        StateError
            If ``t`` is not a finite real number.
        """
        try:
            tf = float(t)
        except (TypeError, ValueError):
            raise StateError(f"t must be a real number, got {t!r}") from None
        if not math.isfinite(tf):
            raise StateError(f"t must be finite, got {tf!r}")
        out = np.zeros(N_REF)
        self._fill(tf, out, math.cos, math.sin)
        return out

    def sample_many(self, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`sample` (same formula, same numbers).

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s (a scalar is treated as N = 1).

        Returns
        -------
        ndarray, shape (N, 25)
            Row k is ``sample(t[k])``.

        Raises
        ------
        StateError
            If ``t`` is not 1-D or holds a non-finite value.
        """
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        if ta.ndim != 1:
            raise StateError(f"t must be 1-D, got shape {ta.shape}")
        if not np.all(np.isfinite(ta)):
            raise StateError("t must be finite")
        out = np.zeros((ta.size, N_REF))
        self._fill(ta, out, np.cos, np.sin)
        return out

    def check_grid(self) -> np.ndarray:
        """Dense time grid of the grid-based checks.

        ``grid_points`` points over one :attr:`period` ``[0, period]``, or over
        ``[0, check_horizon]`` when the trajectory is not periodic.

        Returns
        -------
        (grid_points,) ndarray
            Times (s).
        """
        T = self.period
        return np.linspace(0.0, self.check_horizon if T is None else T, self.grid_points)

    def max_accel(self) -> float:
        """sup_t ||p_d''(t)|| in m/s^2 (left side of eq 9).

        The base implementation takes the maximum over :meth:`check_grid` (one period, or
        ``check_horizon`` if not periodic, so a lower estimate of the supremum). Subclasses with
        a closed form override it; see each subclass for which one it uses.

        Returns
        -------
        float
            The supremum (m/s^2).
        """
        ad = self.sample_many(self.check_grid())[:, REF_SLICE["ad"]]
        return float(np.max(np.linalg.norm(ad, axis=1)))

    def min_tilt_cosine(self) -> tuple[float, float]:
        """Minimum of e3' R_r(t) e3 over :meth:`check_grid` and the time where it occurs.

        Evaluated from ``qr = (q0, q1, q2, q3)`` as e3' R_r e3 = 1 - 2 (q1^2 + q2^2).

        Returns
        -------
        (float, float)
            ``(min value, t at the minimum)``.
        """
        t = self.check_grid()
        q = self.sample_many(t)[:, REF_SLICE["qr"]]
        c = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2) / np.sum(q**2, axis=1)
        k = int(np.argmin(c))
        return float(c[k]), float(t[k])

    def check_assumption1(self, M_p: float, M_v: float, g: float) -> None:
        """Check Assumption 1 of the paper (eqs 8-9) for saturation levels M_p, M_v.

        Checks sup ||p_d''|| < g - sqrt(3) (M_p + M_v) (eq 9, with :meth:`max_accel`) and
        e3' R_r(t) e3 >= 0 (with :meth:`min_tilt_cosine`, tolerance 1e-12). Boundedness of
        the higher derivatives (eq 8) holds by construction for the trajectories of this module.

        Parameters
        ----------
        M_p, M_v : float
            Saturation levels of sigma_p and sigma_v (eq 16), >= 0.
        g : float
            Gravity acceleration in m/s^2, > 0.

        Raises
        ------
        AssumptionViolation
            Naming the violated bound with its numbers.
        ParameterError
            If ``M_p``, ``M_v`` or ``g`` is not finite or out of range.
        """
        M_p = _real("M_p", M_p, lower=0.0)
        M_v = _real("M_v", M_v, lower=0.0)
        g = _real("g", g, lower=0.0, strict=True)
        bound = g - math.sqrt(3.0) * (M_p + M_v)
        amax = self.max_accel()
        if not amax < bound:
            raise AssumptionViolation(
                f"Assumption 1, eq (9): sup||p_d''|| = {amax:.4g} m/s^2 >= "
                f"g - sqrt(3)(M_p + M_v) = {bound:.4g} m/s^2 "
                f"(trajectory {self.name!r}, M_p = {M_p:g}, M_v = {M_v:g}, g = {g:g})"
            )
        c, tc = self.min_tilt_cosine()
        if c < -_TILT_TOL:
            raise AssumptionViolation(
                f"Assumption 1: e3' R_r(t) e3 = {c:.4g} < 0 at t = {tc:.4g} s "
                f"(trajectory {self.name!r})"
            )

    def check_controller(self, params, source: str = "", *, strict: bool = False) -> None:
        """Check Assumption 1 against a controller's whole bound (:attr:`ControllerParams.
        accel_bound <mrpquad_ctrl.params.ControllerParams.accel_bound>`).

        As :meth:`check_assumption1`, with the bound the running controller uses:
        ``g - sqrt(3) (M_p + M_v)``, and ``+ M_i`` in the sum with integral action
        (``k_i > 0``, D11). A bound <= 0 is refused first: no reference, not even hover,
        satisfies eq (9) then. A reference within the paper's bound ``g - sqrt(3) (M_p +
        M_v)`` but beyond the one with ``M_i`` gets an
        :class:`~mrpquad_ctrl.errors.AssumptionWarning`, as :class:`~mrpquad_ctrl.hybrid.
        HybridController` gives it, not a refusal, provided the vertical part of ``u_p``
        stays positive, ``sup |p_d,z''| < g - (M_p + M_v + M_i)`` (the argument of D15,
        which the extended sqrt(3) bound over-approximates: a level 1 m circle at 0.35 Hz
        asks 4.84 m/s^2 horizontally, beyond 3.75 m/s^2 with ``M_i = 1.5``, and 0
        vertically); a reference beyond that too is refused.

        Parameters
        ----------
        params : ControllerParams
            The controller's parameters.
        source : str
            Where the parameters came from, put in front of the message (e.g.
            ``"scenario file my.toml: [s.controller]"``); empty: nothing.
        strict : bool
            Refuse, not warn, a reference beyond the bound with ``M_i`` (the controller FMUs,
            whose native build refuses it too).

        Raises
        ------
        AssumptionViolation
            Naming the source, the violated bound and its numbers.

        Warns
        -----
        AssumptionWarning
            The reference is beyond the bound with ``M_i`` only (see above).
        """
        pre = f"{source}: " if source else ""
        bound = check_accel_bound(params, source)
        terms, vals = _bound_terms(params)
        amax = self.max_accel()
        paper = params.g - math.sqrt(3.0) * (params.M_p + params.M_v)
        if not amax < paper:
            raise AssumptionViolation(
                f"{pre}Assumption 1, eq (9): sup||p_d''|| = {amax:.4g} m/s^2 >= "
                f"g - sqrt(3)(M_p + M_v) = {paper:.4g} m/s^2 (trajectory {self.name!r}, "
                f"{vals})")
        if not amax < bound:
            az = float(np.max(np.abs(self.sample_many(self.check_grid())[:, 8])))
            zb = params.g - (params.M_p + params.M_v + params.M_i)
            if strict or not az < zb:
                raise AssumptionViolation(
                    f"{pre}Assumption 1, eq (9): sup||p_d''|| = {amax:.4g} m/s^2 >= "
                    f"g - sqrt(3)({terms}) = {bound:.4g} m/s^2 (trajectory {self.name!r}, "
                    f"{vals})" + ("" if strict else
                                  f", and sup|p_d,z''| = {az:.4g} m/s^2 >= g - ({terms}) = "
                                  f"{zb:.4g} m/s^2: the thrust's vertical part can vanish"))
            warnings.warn(
                f"{pre}Assumption 1 with the integral bound: sup||p_d''|| = {amax:.4g} m/s^2 "
                f">= g - sqrt(3)({terms}) = {bound:.4g} m/s^2 (trajectory {self.name!r}, "
                f"{vals}); the law is defined while g - |p_d,z''| > {terms} (D15)",
                AssumptionWarning, stacklevel=3)
        c, tc = self.min_tilt_cosine()
        if c < -_TILT_TOL:
            raise AssumptionViolation(f"{pre}Assumption 1: e3' R_r(t) e3 = {c:.4g} < 0 at "
                                      f"t = {tc:.4g} s (trajectory {self.name!r})")

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in getattr(self, "_params", {}).items())
        return f"{type(self).__name__}({args})"


# --------------------------------------------------------------------------- concrete
class PaperTrajectory(Trajectory):
    """The simulation trajectory of Section VI, eqs (45)-(46).

    p_d(t) = (r cos(W t), r sin(W t), z0 - A cos(W_z t)), W = 2 pi f, W_z = 2 pi f_z  (45)

    R_r(t) = Rz(psi_d(t)), psi_d(t) = yaw_rate t, so wr = (0, 0, yaw_rate), dwr = 0  (46)

    :meth:`max_accel` is analytic: ||p_d''||^2 = r^2 W^4 + A^2 W_z^4 cos^2(W_z t), so
    sup ||p_d''|| = sqrt(r^2 W^4 + A^2 W_z^4) (0.814 m/s^2 with the paper's values, against
    g - 2 sqrt(3) = 6.346 m/s^2 for M_p = M_v = 1).

    Parameters
    ----------
    radius : float
        Circle radius r in m, >= 0.
    f : float
        Circle frequency in Hz, > 0.
    z0 : float
        Mean altitude in m.
    z_amp : float
        Altitude amplitude A in m, >= 0.
    f_z : float
        Altitude frequency in Hz, > 0.
    yaw_rate : float
        Reference yaw rate in rad/s (any sign).
    M_p, M_v, g : float
        Used to check Assumption 1 at construction.
    """

    name = "paper"

    def __init__(
        self,
        radius: float = 2.0,
        f: float = 1 / 20,
        z0: float = 2.5,
        z_amp: float = 2.0,
        f_z: float = 1 / 10,
        yaw_rate: float = 2 * math.pi / 90,
        *,
        M_p: float = 1.0,
        M_v: float = 1.0,
        g: float = 9.81,
    ) -> None:
        self.radius = _real("radius", radius, lower=0.0)
        self.f = _real("f", f, lower=0.0, strict=True)
        self.z0 = _real("z0", z0)
        self.z_amp = _real("z_amp", z_amp, lower=0.0)
        self.f_z = _real("f_z", f_z, lower=0.0, strict=True)
        self.yaw_rate = _real("yaw_rate", yaw_rate)
        self._params = {"radius": self.radius, "f": self.f, "z0": self.z0, "z_amp": self.z_amp,
                        "f_z": self.f_z, "yaw_rate": self.yaw_rate}
        self._w = 2.0 * math.pi * self.f
        self._wz = 2.0 * math.pi * self.f_z
        super().__init__(M_p=M_p, M_v=M_v, g=g)

    @property
    def period(self) -> float | None:
        """Common period of the circle, the altitude wave and the yaw quaternion (s).

        180 s with the paper's values (lcm of 20 s, 10 s and 4 pi / yaw_rate = 180 s).
        """
        parts = []
        if self.radius > 0:
            parts.append(1.0 / self.f)
        if self.z_amp > 0:
            parts.append(1.0 / self.f_z)
        if self.yaw_rate != 0:
            parts.append(4.0 * math.pi / abs(self.yaw_rate))
        return _common_period(parts)

    def max_accel(self) -> float:
        """Analytic sup ||p_d''|| = sqrt(r^2 W^4 + A^2 W_z^4) (from eq 45).

        Returns
        -------
        float
            The supremum (m/s^2).
        """
        return math.hypot(self.radius * self._w**2, self.z_amp * self._wz**2)

    def _fill(self, t: Any, out: np.ndarray, cos: _Fn, sin: _Fn) -> None:
        r, w, A, wz = self.radius, self._w, self.z_amp, self._wz
        c, s = cos(w * t), sin(w * t)
        cz, sz = cos(wz * t), sin(wz * t)
        rw, rw2, rw3, rw4 = r * w, r * w**2, r * w**3, r * w**4
        Aw, Aw2, Aw3, Aw4 = A * wz, A * wz**2, A * wz**3, A * wz**4
        # eq (45) and its derivatives up to snap
        out[..., _PD] = r * c
        out[..., _PD + 1] = r * s
        out[..., _PD + 2] = self.z0 - A * cz
        out[..., _VD] = -rw * s
        out[..., _VD + 1] = rw * c
        out[..., _VD + 2] = Aw * sz
        out[..., _AD] = -rw2 * c
        out[..., _AD + 1] = -rw2 * s
        out[..., _AD + 2] = Aw2 * cz
        out[..., _JD] = rw3 * s
        out[..., _JD + 1] = -rw3 * c
        out[..., _JD + 2] = -Aw3 * sz
        out[..., _SD] = rw4 * c
        out[..., _SD + 1] = rw4 * s
        out[..., _SD + 2] = -Aw4 * cz
        # eq (46): psi_d = yaw_rate t
        _fill_yaw(out, self.yaw_rate * t, self.yaw_rate, 0.0, cos, sin)


class Hover(Trajectory):
    """Hover at a point (optionally climbing at a constant rate) with a constant yaw.

    p_d(t) = position + climb_rate t e3, R_r = Rz(yaw), wr = dwr = 0.

    :meth:`max_accel` is analytic (0). With ``climb_rate != 0`` p_d is unbounded, so the
    compactness of Omega in Assumption 1 holds only on finite horizons (the tracking-error
    dynamics do not depend on p_d itself, only on its derivatives).

    Parameters
    ----------
    position : sequence of 3 floats
        Hover point in m (inertial, z up) at t = 0.
    yaw : float
        Constant reference yaw in rad.
    climb_rate : float
        Constant vertical velocity in m/s (any sign).
    M_p, M_v, g : float
        Used to check Assumption 1 at construction.
    """

    name = "hover"

    def __init__(
        self,
        position: Any = (0.0, 0.0, 1.0),
        yaw: float = 0.0,
        climb_rate: float = 0.0,
        *,
        M_p: float = 1.0,
        M_v: float = 1.0,
        g: float = 9.81,
    ) -> None:
        try:
            pos = np.asarray(position, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"position must be 3 real numbers, got {position!r}") from None
        if pos.shape != (3,):
            raise ParameterError(f"position must have shape (3,), got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ParameterError(f"position must be finite, got {pos.tolist()}")
        if np.any(np.abs(pos) > 1e6):
            raise ParameterError(f"position must be within +-1e6 m per axis (float64 resolves "
                                 f"no motion far beyond), got {pos.tolist()}")
        self.position = tuple(float(x) for x in pos)
        self.yaw = _real("yaw", yaw)
        self.climb_rate = _real("climb_rate", climb_rate)
        self._params = {"position": self.position, "yaw": self.yaw,
                        "climb_rate": self.climb_rate}
        super().__init__(M_p=M_p, M_v=M_v, g=g)

    def max_accel(self) -> float:
        """Analytic sup ||p_d''|| = 0.

        Returns
        -------
        float
            The supremum (m/s^2).
        """
        return 0.0

    def _fill(self, t: Any, out: np.ndarray, cos: _Fn, sin: _Fn) -> None:
        x, y, z = self.position
        out[..., _PD] = x
        out[..., _PD + 1] = y
        out[..., _PD + 2] = z + self.climb_rate * t
        out[..., _VD + 2] = self.climb_rate
        _fill_yaw(out, self.yaw, 0.0, 0.0, cos, sin)


class FigureEight(Trajectory):
    """Horizontal Lissajous figure-eight (1:2) at constant altitude with an oscillating yaw.

    With w = 2 pi / period::

        p_d(t) = (a sin(w t), (b / 2) sin(2 w t), z)
        psi(t) = yaw_amp sin(w t),  R_r = Rz(psi),  wr = (0, 0, psi'),  dwr = (0, 0, psi'')

    The curve crosses itself at the origin, spans [-a, a] in x and [-b/2, b/2] in y, and is
    smooth (all derivatives exist). :meth:`max_accel` is analytic: with u = sin^2(w t),
    ||p_d''||^2 = w^4 (a^2 u + 16 b^2 u (1 - u)), maximised at u* = (a^2 + 16 b^2) / (32 b^2)
    if u* <= 1 (value w^2 (a^2 + 16 b^2) / (8 b)), else at u = 1 (value a w^2).
    Defaults: 0.625 m/s^2 (u* = 0.570).

    Parameters
    ----------
    a : float
        x amplitude in m, >= 0.
    b : float
        y extent in m (y amplitude b/2), >= 0.
    period : float
        Period of the figure in s, > 0.
    z : float
        Altitude in m.
    yaw_amp : float
        Yaw amplitude in rad, >= 0.
    M_p, M_v, g : float
        Used to check Assumption 1 at construction.
    """

    name = "figure8"

    def __init__(
        self,
        a: float = 1.5,
        b: float = 1.0,
        period: float = 12.0,
        z: float = 1.5,
        yaw_amp: float = 0.5,
        *,
        M_p: float = 1.0,
        M_v: float = 1.0,
        g: float = 9.81,
    ) -> None:
        self.a = _real("a", a, lower=0.0)
        self.b = _real("b", b, lower=0.0)
        self._period = _real("period", period, lower=0.0, strict=True)
        self.z = _real("z", z)
        self.yaw_amp = _real("yaw_amp", yaw_amp, lower=0.0)
        self._params = {"a": self.a, "b": self.b, "period": self._period, "z": self.z,
                        "yaw_amp": self.yaw_amp}
        self._w = 2.0 * math.pi / self._period
        super().__init__(M_p=M_p, M_v=M_v, g=g)

    @property
    def period(self) -> float | None:
        """The ``period`` argument (s); position and yaw share it."""
        return self._period

    def max_accel(self) -> float:
        """Analytic sup ||p_d''|| (see the class docstring).

        Returns
        -------
        float
            The supremum (m/s^2).
        """
        a, b, w2 = self.a, self.b, self._w**2
        if b > 0 and a * a + 16 * b * b <= 32 * b * b:
            return w2 * (a * a + 16 * b * b) / (8 * b)
        return a * w2

    def _fill(self, t: Any, out: np.ndarray, cos: _Fn, sin: _Fn) -> None:
        w = self._w
        k = 2.0 * w
        B = 0.5 * self.b
        s, c = sin(w * t), cos(w * t)
        s2, c2 = sin(k * t), cos(k * t)
        a = self.a
        out[..., _PD] = a * s
        out[..., _PD + 1] = B * s2
        out[..., _PD + 2] = self.z
        out[..., _VD] = a * w * c
        out[..., _VD + 1] = B * k * c2
        out[..., _AD] = -a * w**2 * s
        out[..., _AD + 1] = -B * k**2 * s2
        out[..., _JD] = -a * w**3 * c
        out[..., _JD + 1] = -B * k**3 * c2
        out[..., _SD] = a * w**4 * s
        out[..., _SD + 1] = B * k**4 * s2
        Y = self.yaw_amp
        _fill_yaw(out, Y * s, Y * w * c, -Y * w**2 * s, cos, sin)


# --------------------------------------------------------------------------- registry
#: Registry name -> trajectory class.
TRAJECTORIES: dict[str, type[Trajectory]] = {
    cls.name: cls for cls in (PaperTrajectory, Hover, FigureEight)
}


def make_trajectory(name: str, **kwargs: Any) -> Trajectory:
    """Build a registered trajectory by name.

    Parameters
    ----------
    name : str
        A key of :data:`TRAJECTORIES` (``"paper"``, ``"hover"``, ``"figure8"``).
    **kwargs
        Constructor arguments of that class (including ``M_p``, ``M_v``, ``g``).

    Returns
    -------
    Trajectory
        The trajectory, checked against Assumption 1.

    Raises
    ------
    ValueError
        If ``name`` is unknown (the message lists the valid names).
    """
    try:
        cls = TRAJECTORIES[name]
    except (KeyError, TypeError):
        valid = ", ".join(sorted(TRAJECTORIES))
        raise ValueError(f"unknown trajectory {name!r}; valid names: {valid}") from None
    return cls(**kwargs)
