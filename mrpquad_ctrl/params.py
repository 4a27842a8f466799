"""Controller parameters with the paper's defaults (Section VI) and their validation."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .errors import ParameterError
from .tuning_rule import INTEGRAL_BOUND, INTEGRAL_FRACTION, inertia_scale, position_gains
from .vehicles import load_vehicle

#: How the e3 component of the desired body rate omega_d is formed.
#: ``"exact"``: the true angular velocity of R_d = B R_r (docs/theory/departures.md, D5; keeps eq 37 exact).
#: ``"paper"``: e3' omega_d = e3' w_r and e3' omega_d' = e3' w_r' as in Section VI, with the
#: e1, e2 parts of omega_d' from (29) evaluated with that omega_d. Neither is then the exact
#: rate of R_d or its derivative, so the decrease (37) is no longer guaranteed.
YAW_RATE_MODES = ("exact", "paper")
#: Jump rules: ``"paper"`` switches the MRP set whenever |theta_err| >= 1 + delta (eq 35d);
#: ``"v2_decrease"`` also requires the physical V2 to drop at the switch (docs/theory/departures.md, D8).
JUMP_RULES = ("paper", "v2_decrease")


#: Unit and one-line meaning of every scalar field of :class:`ControllerParams` (the FMUs'
#: parameter descriptions are generated from this table).
PARAM_INFO: dict[str, tuple[str, str]] = {
    "k_p": ("1", "position gain of eq (16), > 0 (the paper's p~ + v~ mixes m and m/s)"),
    "k_v": ("1", "velocity gain of eq (16), 0 < c_v k_v < 4"),
    "k_omega": ("N.m.s/rad", "angular-rate error gain of eq (34), > 0"),
    "k_theta": ("1/s", "MRP error gain of the virtual control, eq (32), > 0"),
    "k_b": ("1", "backstepping weight of V1 in V2, eq (36), > 0"),
    "M_p": ("m/s2", "saturation level of sigma_p, eq (16), > 0"),
    "M_v": ("m/s2", "saturation level of sigma_v, eq (16), > 0"),
    "delta": ("1", "hysteresis of the MRP switch, eq (35), > 0"),
    "m": ("kg", "vehicle mass assumed by the controller, > 0"),
    "g": ("m/s2", "gravity, > 0"),
    "k_q": ("N.m", ("attitude weight of V2 (36) and of the MRP torque term of (34), > 0 "
                    "(1 = the paper; scale with J for another vehicle)")),
    "k_i": ("1/s3", ("position integral gain, >= 0 (0 = off, the paper): small-signal "
                     "d_hat ~ k_i * integral of p~ (docs: integral action, D11)")),
    "M_i": ("m/s2", "bound of the force-disturbance estimate d_hat = M_i tanh(xi / M_i), > 0"),
    "k_iw": ("N.m/rad", ("body-torque integral gain, >= 0 (0 = off): tau_hat ~ k_iw * "
                         "integral of w~ (D11)")),
    "M_iw": ("N.m", "bound of the torque-disturbance estimate tau_hat, > 0"),
    "tau_c": ("s", ("rotor-lag compensation: the rotors' first-order time constant assumed, "
                    ">= 0 (0 = off): the law is evaluated at the state and reference "
                    "predicted tau_c ahead (D13)")),
    "c_v": ("s", ("position-loop time scale: weight of v~ in sigma_p's argument "
                  "k_p (p~ + c_v v~), > 0 with c_v k_v < 4 (1 = the paper; D14)")),
    "xy_scale": ("1", ("horizontal saturation scale: sigma_p, sigma_v saturate at xy_scale "
                       "M_p, xy_scale M_v in x and y (M_p, M_v in z), > 0 (1 = the paper; "
                       "Assumption 1 constrains only z, D15)")),
    "z_up_scale": ("1", ("vertical saturation scale on the thrust-raising side: sigma_p, "
                         "sigma_v saturate at z_up_scale M_p, z_up_scale M_v where they raise "
                         "the thrust (M_p, M_v where they lower it), > 0 (1 = the paper; "
                         "D16)")),
}

#: Unit and meaning of the 3-vector fields (body axes x, y, z).
VECTOR_PARAM_INFO: dict[str, tuple[str, str]] = {
    "drag_lin": ("1/s", ("rotor drag feed-forward at hover rotor speed, body axes, >= 0: "
                         "a = -s R_r diag(drag_lin) R_r' v_d, s = sqrt(|a_d + g e3| / g) "
                         "(D12)")),
    "drag_quad": ("1/m", ("parasitic drag feed-forward, body axes, >= 0: "
                          "a = -|v_d| R_r diag(drag_quad) R_r' v_d (D12)")),
}


#: The scalar fields that must be finite and > 0 (checked here and, from this list, by the
#: native FMU's generated interface table).
POSITIVE_FIELDS = ("k_p", "k_v", "k_omega", "k_theta", "k_b", "M_p", "M_v", "delta", "m", "g",
                   "k_q", "M_i", "M_iw", "c_v", "xy_scale", "z_up_scale")
#: The scalar fields that must be finite and >= 0 (0 switches the term off).
NONNEGATIVE_FIELDS = ("k_i", "k_iw", "tau_c")
#: The 3-vector fields (finite, >= 0 in each body axis).
VECTOR_FIELDS = ("drag_lin", "drag_quad")


def _default_inertia() -> np.ndarray:
    return np.diag([2.24e-3, 2.90e-3, 5.30e-3])


@dataclass(frozen=True, eq=False)
class ControllerParams:
    """Gains and model data of the MRP hybrid backstepping law (defaults: Section VI).

    Parameters
    ----------
    k_p, k_v : float
        Position and velocity gains of the saturated law (16); ``k_p > 0``,
        ``0 < c_v k_v < 4`` (the paper's ``0 < k_v < 4`` with ``c_v = 1``).
    k_omega : float
        Angular-rate error gain of the torque law (34), > 0.
    k_theta : float
        MRP error gain of the virtual control (32), > 0.
    k_b : float
        Backstepping weight of V1 in V2 (36), > 0.
    M_p, M_v : float
        Saturation levels of sigma_p and sigma_v, ``sigma(s) = M tanh(s / M)``, > 0.
    delta : float
        Hysteresis of the MRP switch (35b, 35d), > 0.
    m : float
        Vehicle mass assumed by the controller (kg), > 0.
    J : (3, 3) array_like
        Inertia assumed by the controller (kg m^2), symmetric positive definite.
    g : float
        Gravity (m/s^2), > 0.
    yaw_rate : {"exact", "paper"}
        See :data:`YAW_RATE_MODES`.
    jump_rule : {"paper", "v2_decrease"}
        See :data:`JUMP_RULES`.
    k_q : float
        Attitude weight (N m), > 0: ``V2 = k_b V1 + 2 k_q ln(1 + |theta~|^2) + w~' J w~ / 2``,
        ``w* = -k_theta theta~ + E' w_d - (k_b / k_q) varsigma``,
        ``tau = J w*' + w x J w - k_omega w~ - k_q theta~``, so that
        ``V2' <= -k_b W - k_q k_theta |theta~|^2 - k_omega |w~|^2`` (see
        :mod:`mrpquad_ctrl.law`). 1 is the paper's law; the small-angle attitude stiffness per
        unit inertia is ``k_q / (4 J)``, so scale ``k_q`` and ``k_omega`` with J.
    k_i : float
        Position integral gain (1/s^3), >= 0; 0 (default) is the paper's law. The estimate
        of a constant acceleration disturbance is ``d_hat = M_i tanh(xi / M_i)`` with
        ``xi' = (k_i / k_p^2) dV1/dv~ - leak(xi)`` (docs/theory/departures.md, D11).
    M_i : float
        Bound of ``d_hat`` in each axis (m/s^2), > 0: constant disturbances up to
        ``0.96 M_i`` per axis are rejected; the thrust stays below
        ``m (|p_d''| + g + sqrt(3) (M_p + M_v + M_i))``.
    k_iw : float
        Body-torque integral gain (N m / rad), >= 0 (0: off): ``tau_hat = M_iw tanh(zeta /
        M_iw)``, ``zeta' = k_iw w~ - leak(zeta)``, subtracted from (34).
    M_iw : float
        Bound of ``tau_hat`` in each body axis (N m), > 0.
    drag_lin : (3,) array_like
        Rotor-drag feed-forward coefficients at hover rotor speed (1/s), body axes, >= 0
        (0: off). With RotorPy's rotor drag ``H_i = -w_i diag(k_d, k_d, k_z) a_i`` it is
        ``4 w_hover (k_d, k_d, k_z) / m`` (:meth:`mrpquad_ctrl.vehicles.Vehicle.controller_params`).
    drag_quad : (3,) array_like
        Parasitic-drag feed-forward coefficients (1/m), body axes, >= 0 (``c_D / m``).
    tau_c : float
        Rotor-lag compensation (s), >= 0; 0 (default) is off. The law is evaluated at the
        state and reference predicted ``tau_c`` ahead along the controller's model, with
        the actuator's wrench taken from an internal first-order model of the rotors
        (four more controller states, D13): the commands lead the lag by ``tau_c``.
    c_v : float
        Position-loop time scale (s), > 0; 1 (default) is the paper's law. The argument of
        ``sigma_p`` in (16) becomes ``k_p (p~ + c_v v~)``; ``V1`` (20) keeps its form, its
        decrease becomes ``W = k_p (c_v |sigma_p|^2 + c_v sigma_p' sigma_v + |sigma_v|^2 /
        k_v)``, positive definite for ``c_v k_v < 4``, and the small-signal position loop
        is ``s^2 + (c_v k_p + k_v) s + k_p`` per axis (docs/theory/departures.md, D14):
        ``c_v < 1`` lets ``k_p`` grow without over-damping the loop.
    xy_scale : float
        Horizontal saturation scale, > 0; 1 (default) is the paper's law. ``sigma_p`` and
        ``sigma_v`` saturate at ``xy_scale M_p`` and ``xy_scale M_v`` in the inertial x and y
        axes and at ``M_p``, ``M_v`` in z. The thrust stays positive under the same
        Assumption 1 (only the z levels bound ``u_p``'s vertical part from below), so a
        vehicle with thrust to spare can brake and return horizontally faster; the thrust
        bound becomes ``m sqrt(2 (a + xy_scale S + M_i)^2 + (g + a + S + M_i)^2)`` with
        ``S = M_p + M_v``, ``M_i`` the force estimate's bound (0 without integral action) and
        ``a = sup |p_d''|`` (docs/theory/departures.md, D15).
    z_up_scale : float
        Vertical saturation scale on the thrust-raising side, > 0; 1 (default) is the
        paper's law. In z, ``sigma_p`` and ``sigma_v`` saturate at ``z_up_scale M_p`` and
        ``z_up_scale M_v`` where they raise the thrust (below or falling towards the
        reference) and at ``M_p``, ``M_v`` where they lower it, the side Assumption 1 bounds.
        A falling vehicle brakes with up to ``z_up_scale (M_p + M_v)`` (D16).
    """

    k_p: float = 6.0
    k_v: float = 3.0
    k_omega: float = 0.01
    k_theta: float = 100.0
    k_b: float = 0.001
    M_p: float = 1.0
    M_v: float = 1.0
    delta: float = 0.06
    m: float = 0.46
    J: np.ndarray = field(default_factory=_default_inertia)
    g: float = 9.81
    yaw_rate: str = "exact"
    jump_rule: str = "paper"
    k_q: float = 1.0
    k_i: float = 0.0
    M_i: float = 1.0
    k_iw: float = 0.0
    M_iw: float = 1.0
    drag_lin: tuple = (0.0, 0.0, 0.0)
    drag_quad: tuple = (0.0, 0.0, 0.0)
    tau_c: float = 0.0
    c_v: float = 1.0
    xy_scale: float = 1.0
    z_up_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in NONNEGATIVE_FIELDS:
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)):
                raise ParameterError(f"{name} must be a real number, got {val!r}")
            if not math.isfinite(val) or val < 0.0:
                raise ParameterError(f"{name} must be finite and >= 0, got {val!r}")
            object.__setattr__(self, name, float(val))
        for name in VECTOR_FIELDS:
            val = getattr(self, name)
            try:
                arr = np.array(val, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} must be 3 real numbers, got {val!r}") from None
            if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
                raise ParameterError(f"{name} must be 3 finite values >= 0 (body x, y, z), "
                                     f"got {val!r}")
            object.__setattr__(self, name, tuple(float(a) for a in arr))
        for name in POSITIVE_FIELDS:
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)):
                raise ParameterError(f"{name} must be a real number, got {val!r}")
            if not math.isfinite(val) or val <= 0.0:
                raise ParameterError(f"{name} must be finite and > 0, got {val!r}")
            object.__setattr__(self, name, float(val))
        if not self.c_v * self.k_v < 4.0:
            if self.c_v == 1.0:
                raise ParameterError(
                    f"k_v must satisfy 0 < k_v < 4 (W in eq 22 is positive definite only "
                    f"then), got {self.k_v}")
            raise ParameterError(
                f"k_v and c_v must satisfy c_v k_v < 4 (W of D14 is positive definite only "
                f"then), got c_v = {self.c_v}, k_v = {self.k_v}: c_v k_v = "
                f"{self.c_v * self.k_v:.6g}")
        J = np.array(self.J, dtype=float)
        if J.shape == (3,):
            J = np.diag(J)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise ParameterError(f"J must be a finite 3x3 matrix or 3 diagonal entries, got {J}")
        if not np.allclose(J, J.T, rtol=0.0, atol=1e-12 * np.abs(J).max()):
            raise ParameterError(f"J must be symmetric, got {J}")
        if np.linalg.eigvalsh(J).min() <= 0.0:
            raise ParameterError(f"J must be positive definite, eigenvalues {np.linalg.eigvalsh(J)}")
        J.setflags(write=False)
        object.__setattr__(self, "J", J)
        if self.yaw_rate not in YAW_RATE_MODES:
            raise ParameterError(f"yaw_rate must be one of {YAW_RATE_MODES}, got {self.yaw_rate!r}")
        if self.jump_rule not in JUMP_RULES:
            raise ParameterError(f"jump_rule must be one of {JUMP_RULES}, got {self.jump_rule!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ControllerParams):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # mutable-looking array field; compare with ==

    @property
    def accel_bound(self) -> float:
        """Right-hand side of Assumption 1, eq (9): ``g - sqrt(3) (M_p + M_v)`` (m/s^2); with
        integral action (``k_i > 0``) the estimate's bound joins the sum:
        ``g - sqrt(3) (M_p + M_v + M_i)``, so that ``|u_p| > 0`` still holds (D11)."""
        M = self.M_p + self.M_v + (self.M_i if self.k_i > 0.0 else 0.0)
        return self.g - math.sqrt(3.0) * M

    def as_array(self) -> np.ndarray:
        """Flat float vector read by the compiled law (layout: :data:`PARAM_LAYOUT`).

        Computed once per (immutable) parameter object and returned read-only.

        Returns
        -------
        ndarray
            Read-only float vector, SI units.
        """
        cached = self.__dict__.get("_array")
        if cached is not None:
            return cached
        arr = np.array([
            self.k_p, self.k_v, self.k_omega, self.k_theta, self.k_b, self.M_p, self.M_v,
            self.delta, self.m, self.g, *self.J.ravel(),
            1.0 if self.yaw_rate == "paper" else 0.0, self.k_q,
            self.k_i, self.M_i, self.k_iw, self.M_iw, *self.drag_lin, *self.drag_quad,
            self.tau_c, self.c_v, self.xy_scale, self.z_up_scale,
        ])
        arr.setflags(write=False)
        object.__setattr__(self, "_array", arr)
        return arr

    @classmethod
    def recommended(cls, mass: float, inertia, tau_m: float = 0.0, *, g: float = 9.81,
                    **overrides) -> ControllerParams:
        """The project's recommended gains for a vehicle (:mod:`mrpquad_ctrl.tuning_rule`).

        Parameters
        ----------
        mass : float
            Vehicle mass (kg), > 0 (the controller's model mass).
        inertia : (3, 3) or (3,) array_like
            Inertia (kg m^2) or its diagonal.
        tau_m : float
            First-order rotor (motor) time constant (s), >= 0; 0 for ideal actuators.
        g : float
            Gravity (m/s^2).
        **overrides
            Any field, applied last (e.g. ``k_theta=80``).

        Returns
        -------
        ControllerParams
            ``k_q = s``, ``k_omega = 0.01 s``, ``k_b = 0.001 s`` with ``s`` from
            :func:`~mrpquad_ctrl.tuning_rule.inertia_scale`; ``k_p, k_v`` from
            :func:`~mrpquad_ctrl.tuning_rule.position_gains`; ``k_i = k_p (k_p + k_v) / 4``,
            ``M_i = 1.5`` (rule 3, unless ``k_i`` is given); ``tau_c = tau_m`` (rule 4); the
            paper's ``k_theta, M_p, M_v, delta``; the vehicle's ``m``, ``J``.

        Examples
        --------
        >>> p = ControllerParams.recommended(0.03, [1.43e-5, 1.43e-5, 2.89e-5], tau_m=0.072)
        >>> round(p.k_q, 5), round(p.k_omega, 7), p.k_p, p.k_v
        (0.00638, 6.38e-05, 2.0, 1.0)
        """
        s = inertia_scale(inertia)
        k_p, k_v = position_gains(tau_m)
        d = cls()
        fields = {"m": mass, "J": inertia, "g": g, "k_q": d.k_q * s, "k_omega": d.k_omega * s,
                  "k_b": d.k_b * s, "k_p": k_p, "k_v": k_v}
        fields.update(overrides)
        if "k_i" not in overrides:  # rule 3, with the position gains in force
            fields["k_i"] = INTEGRAL_FRACTION * fields["k_p"] * (fields["k_p"] + fields["k_v"])
            fields.setdefault("M_i", INTEGRAL_BOUND)
        fields.setdefault("tau_c", float(tau_m))  # rule 4
        return d.replace(**fields)

    @classmethod
    def for_vehicle(cls, name, **overrides) -> ControllerParams:
        """The recommended gains of a vehicle preset with that vehicle's mass and inertia.

        Parameters
        ----------
        name : str, Path or Vehicle
            A preset of :func:`mrpquad_ctrl.vehicles.list_vehicles` (``"paper"``,
            ``"ardrone2"``, ``"crazyflie"``, ``"hummingbird"``), the path of a ``.toml``
            file of the same layout, or a loaded :class:`~mrpquad_ctrl.vehicles.Vehicle`.
        **overrides
            Fields to change afterwards (validated).

        Raises
        ------
        ParameterError
            Unknown preset (the message lists them) or invalid data.

        Warns
        -----
        StaleGainsWarning
            The file's gains were tuned (``mrpquad tune``) for other physical data than the
            vehicle's (fingerprint mismatch): the rule's gains are used instead
            (:meth:`~mrpquad_ctrl.vehicles.Vehicle.stored_gains`).

        Returns
        -------
        ControllerParams
            Mass (kg), inertia (kg m^2) of the preset and its recommended gains (``k_q``,
            ``k_omega``, ``k_b`` scaled with the inertia, ``k_p``, ``k_v`` from the rotor lag;
            :mod:`mrpquad_ctrl.tuning_rule`).

        Examples
        --------
        >>> p = ControllerParams.for_vehicle("crazyflie")
        >>> p.m, p.k_p, round(p.k_q, 6)
        (0.03, 2.0, 0.006384)
        """
        v = load_vehicle(name)
        return cls.recommended(v.mass, v.inertia, v.tau_m,
                               **{**v.drag_feedforward, **v.stored_gains(), **overrides})

    def replace(self, **changes) -> ControllerParams:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Field name -> new value.

        Returns
        -------
        ControllerParams
            The validated copy.

        Raises
        ------
        ParameterError
            A value out of its bound (the message names the field).
        """
        d = asdict(self)
        d.update(changes)
        return ControllerParams(**d)

    def to_dict(self) -> dict:
        """JSON-friendly dictionary of the parameters.

        Returns
        -------
        dict
            Field name -> value (``J`` as nested lists).
        """
        d = asdict(self)
        d["J"] = self.J.tolist()
        d["drag_lin"] = list(self.drag_lin)
        d["drag_quad"] = list(self.drag_quad)
        return d

    @property
    def has_integral(self) -> bool:
        """Whether the law carries controller states: integral action (``k_i > 0`` or
        ``k_iw > 0``, D11) or the rotor-lag compensation's actuator model (``tau_c > 0``,
        D13)."""
        return self.k_i > 0.0 or self.k_iw > 0.0 or self.tau_c > 0.0


#: Index of each entry in :meth:`ControllerParams.as_array`.
PARAM_LAYOUT: tuple[str, ...] = (
    "k_p", "k_v", "k_omega", "k_theta", "k_b", "M_p", "M_v", "delta", "m", "g",
    "J00", "J01", "J02", "J10", "J11", "J12", "J20", "J21", "J22", "yaw_paper", "k_q",
    "k_i", "M_i", "k_iw", "M_iw", "drag_lin0", "drag_lin1", "drag_lin2",
    "drag_quad0", "drag_quad1", "drag_quad2", "tau_c", "c_v", "xy_scale",
    "z_up_scale",
)
