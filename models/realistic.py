"""A realistic quadrotor plant: rotors with lag and limits, a mixer, drag, wind, sensor noise.

Same signal contract as the rigid-body plant of eq (6) (:mod:`.quadrotor`): inputs ``T,
tau[0..2]`` (the controller's command), outputs ``p, v, q, w``; so it swaps in by name in
``closed_loop_iosys(..., plant=realistic_iosys(...))``.

Model (body frame B, inertial frame I with z up, ``R = R(q/|q|)`` body -> inertial)::

    mixer      (T, tau) -> per-rotor thrusts f_cmd (allocation inverse + saturation priority)
    rotors     w_cmd,i = sqrt(f_cmd,i / k_eta);   w_i' = (w_cmd,i - w_i) / tau_m
    thrust     f_i = k_eta w_i^2 along +z_B at the hub r_i
    yaw        tau_z += d_i k_m w_i^2          (d_i = +-1: sign of the rotor's reaction moment)
    airspeed   v_B = R^T (v - wind);   hub airspeed a_i = v_B + w x r_i
    rotor drag H_i = -w_i diag(k_d, k_d, k_z) a_i  at r_i   (RotorPy's "H force" model)
    body drag  D = -|v_B| diag(c_Dx, c_Dy, c_Dz) v_B at the centre of mass (quadratic)
    rigid body eq (6) of the paper with the body force F_B = sum_i (f_i e3 + H_i) + D and the
               body torque sum_i r_i x (f_i e3 + H_i) + (0, 0, sum_i d_i k_m w_i^2)

The z component of ``F_B`` and the torque go through the kernel of eq (6) unchanged
(:func:`mrpquad_models.quadrotor._rhs_into` is called); the in-plane body force adds
``R (F_Bx, F_By, 0) / m`` to ``v'``. With no drag and ``w_i = w_cmd,i`` the right-hand side is
the ideal plant's for the (saturated) command.

Mixer saturation priority (per-rotor limits ``f_min = k_eta w_min^2``, ``f_max = k_eta
w_max^2``), chosen by ``RotorcraftParams.mixer_priority``. ``"thrust"`` (the default):

1. collective thrust ``T`` is clipped to the range the rotors can give at zero torque and is
   then always delivered exactly;
2. roll/pitch torque ``(tau_x, tau_y)`` is scaled by the largest ``beta in [0, 1]`` that keeps
   every rotor within its limits (its direction is kept);
3. yaw torque ``tau_z`` gets what margin is left: scaled by the largest ``alpha in [0, 1]``.

``"attitude"``, the order of PX4's multirotor mixer with air mode off:

1. roll/pitch torque first: scaled by the largest ``beta in [0, 1]`` for which *some*
   collective thrust keeps every rotor within its limits (``beta < 1`` only when the demanded
   rotor spread exceeds ``f_max - f_min``);
2. collective thrust next: lowered to the largest value that delivers that roll/pitch torque,
   never raised (near idle the thrust is kept and roll/pitch scaled to what fits);
3. yaw torque gets what margin is left (``alpha``).

Either way yaw is shed first, and a command inside the limits passes unchanged (``beta =
alpha = 1``, ``T`` exact). Which one a vehicle has is its firmware's choice; the law's own
thrust stays below the rotors' total (docs: theory, saturation), so ``"thrust"`` never cuts it.

Sensors: outputs are ``p + n_p``, ``v + n_v``, ``q_hat (x) (1, n_att / 2)`` normalised (``q_hat =
q/|q|``; the state quaternion is continuous, so the output is sign-continuous), and the gyro
``w + n_w``, where ``n_w`` = white noise + gyro bias (a random walk generated with the noise,
:func:`sensor_noise`). Noise is never drawn inside an output function (python-control reports
an algebraic loop for that, upstream #461): it arrives as the input signals ``n_p, n_v, n_att,
n_w``, and/or from a seeded :class:`NoiseSchedule` looked up by time (for loops such as
:func:`mrpquad_ctrl.simulate_sampled` that drive only ``T, tau``).

Speed: numba kernels (``njit(cache=True)``); :meth:`RealisticPlant.sampled_stepper` returns a
compiled RK4 stepper (the mixer is evaluated once per held command, then the one RK4 of the
plant models, :func:`mrpquad_models.rk4.rk4`, the rigid body's too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import control as ct
import numpy as np
from numba import njit

from mrpquad_ctrl.signals import INPUT_NAMES, STATE_NAMES, vector_names
from mrpquad_ctrl.vehicles import MIXER_PRIORITIES as _VEHICLE_MIXER_PRIORITIES

from .quadrotor import (
    DEFAULT_G,
    DEFAULT_J,
    DEFAULT_K_NORM,
    _finite_positive,
    _inertia_matrix,
    _inverse_inertia,
    _output_kernel,
    _rhs_into,
)
from .rk4 import rk4

__all__ = [
    "MIXER_PRIORITIES",
    "NOISE_NAMES",
    "N_REALISTIC_STATE",
    "NoiseParams",
    "NoiseSchedule",
    "RealisticPlant",
    "RotorcraftParams",
    "allocation_matrix",
    "mix",
    "mix_many",
    "mixer_saturated",
    "realistic_initial_state",
    "realistic_iosys",
    "realistic_rk4",
    "sensor_noise",
]

#: Rigid-body states (eq 6) + 4 rotor speeds.
N_REALISTIC_STATE = 17
#: Rotor speed state names (rad/s).
ROTOR_NAMES = vector_names("omega", 4)
#: Wind input names (m/s, inertial frame).
WIND_NAMES = vector_names("wind", 3)
#: Noise input names (added to the outputs p, v, the attitude (small rotation, rad, body axes)
#: and the gyro w).
NOISE_NAMES = [*vector_names("n_p", 3), *vector_names("n_v", 3), *vector_names("n_att", 3),
               *vector_names("n_w", 3)]

# Layout of the flat parameter vector of the kernels (mirrored by the C model).
_M, _G, _KNORM, _KETA, _KM, _TAUM, _KD, _KZ, _CDX, _CDY, _CDZ, _FMIN, _FMAX = range(13)
_RPOS = 13  # 13..24: rotor hub positions r_i (m, body), row-major 4 x 3
_DIR = 25   # 25..28: yaw reaction signs d_i
_MIX = 29   # 29..44: mixer matrix A^-1, row-major 4 x 4: f = A^-1 (T, tau_x, tau_y, tau_z)
_PRIO = 45  # saturation priority: 0 thrust first, 1 attitude (roll/pitch) first
N_PVEC = 46
#: Saturation priorities of the mixer (``RotorcraftParams.mixer_priority``): the vehicle
#: files' (:data:`mrpquad_ctrl.vehicles.MIXER_PRIORITIES`).
MIXER_PRIORITIES = _VEHICLE_MIXER_PRIORITIES


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def _rotor_positions(layout: str, arm: float) -> np.ndarray:
    """Hub positions for the ``"x"`` and ``"+"`` layouts (RotorPy's numbering).

    Rotor 1 front-left (x), or front (+), then clockwise seen from above: body x forward, y left.
    """
    if layout == "x":
        s = arm / math.sqrt(2.0)
        return np.array([[s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0]])
    if layout == "+":
        return np.array([[arm, 0.0, 0.0], [0.0, -arm, 0.0], [-arm, 0.0, 0.0], [0.0, arm, 0.0]])
    raise ValueError(f"layout must be 'x' or '+', got {layout!r}")


def allocation_matrix(rotor_pos, rotor_dirs, k_m_over_k_eta: float) -> np.ndarray:
    """Allocation matrix ``A``: ``(T, tau_x, tau_y, tau_z) = A f`` for rotor thrusts ``f``.

    Parameters
    ----------
    rotor_pos : array_like, shape (4, 3)
        Hub positions (m, body frame); thrust acts along +z_B.
    rotor_dirs : array_like, shape (4,)
        Sign of each rotor's reaction yaw moment (+1: the rotor spins clockwise seen from above).
    k_m_over_k_eta : float
        Yaw-moment-to-thrust ratio (m).

    Returns
    -------
    A : ndarray, shape (4, 4)
        Rows: ``1``; ``r_y``; ``-r_x``; ``d k_m / k_eta`` (``r x f e3 = (r_y f, -r_x f, 0)``).
    """
    r = np.asarray(rotor_pos, dtype=float)
    d = np.asarray(rotor_dirs, dtype=float)
    return np.vstack([np.ones(4), r[:, 1], -r[:, 0], d * k_m_over_k_eta])


@dataclass(frozen=True, eq=False)
class RotorcraftParams:
    """Physical parameters of the realistic plant (SI units, body frame x forward, z up).

    Parameters
    ----------
    mass : float
        Mass (kg), > 0.
    J : array_like, shape (3, 3) or (3,)
        Inertia (kg m^2), symmetric positive definite.
    arm : float
        Hub distance from the centre of mass (m), > 0.
    layout : {"x", "+"}
        Rotor layout (see :func:`_rotor_positions`); ignored if ``rotor_pos`` is given.
    rotor_dirs : array_like, shape (4,)
        Reaction yaw-moment sign of each rotor, +1 or -1, summing to 0 (RotorPy's
        ``rotor_directions``).
    k_eta : float
        Thrust coefficient (N/(rad/s)^2), > 0: ``f = k_eta w^2``.
    k_m : float
        Yaw moment coefficient (N m/(rad/s)^2), > 0: ``|tau_z,i| = k_m w^2``.
    omega_min, omega_max : float
        Rotor speed limits (rad/s), ``0 <= omega_min < omega_max``.
    tau_m : float
        Rotor (motor + ESC) first-order time constant (s), > 0.
    k_d, k_z : float
        Rotor drag coefficients, in-plane and axial (N/(rad/s)/(m/s) = kg/rad), >= 0.
    c_D : array_like, shape (3,)
        Quadratic body drag coefficients along body x, y, z (N/(m/s)^2 = kg/m), >= 0.
    g : float
        Gravity (m/s^2), > 0.
    k_norm : float
        Quaternion norm-stabiliser gain of eq (6)'s kernel (1/s), >= 0.
    rotor_pos : array_like, shape (4, 3), optional
        Explicit hub positions (m); default from ``layout`` and ``arm``.
    mixer_priority : {"thrust", "attitude"}
        What the mixer keeps when the rotors cannot deliver the command (module docstring):
        ``"thrust"`` (default) the collective thrust, then roll/pitch, then yaw;
        ``"attitude"`` roll/pitch, then thrust (lowered, never raised), then yaw -- PX4's
        order with air mode off. The C FMU of this plant implements ``"thrust"``.

    Attributes
    ----------
    J_inv, rotor_positions, allocation, mixer, f_min, f_max
        Derived once: ``J^-1``, hub positions (4, 3), ``A`` of :func:`allocation_matrix`, its
        inverse, and the per-rotor thrust limits ``k_eta omega_{min,max}^2`` (N).

    Raises
    ------
    ValueError
        Naming the parameter out of range, or if the allocation matrix is singular. A value
        outside the plausible range of the vehicle files (:data:`mrpquad_ctrl.vehicles.RANGES`:
        mass, principal moments of J, arm, k_eta, k_m, tau_m, k_d, k_z, c_D, omega_max) is a
        :class:`~mrpquad_ctrl.errors.ParameterError` (a ValueError) naming the field, the value
        and the range.
    """

    #: Fields checked against :data:`mrpquad_ctrl.vehicles.RANGES`: field, key there, unit.
    _PLAUSIBLE = (("mass", "mass", "kg"), ("arm", "arm_length", "m"),
                  ("k_eta", "k_eta", "N/(rad/s)^2"), ("k_m", "k_m", "N m/(rad/s)^2"),
                  ("tau_m", "tau_m", "s"), ("k_d", "k_d", "kg/rad"), ("k_z", "k_z", "kg/rad"),
                  ("omega_max", "speed_max", "rad/s"))

    mass: float = 0.46
    J: np.ndarray = field(default_factory=lambda: DEFAULT_J.copy())
    arm: float = 0.1785
    layout: str = "x"
    rotor_dirs: tuple = (1.0, -1.0, 1.0, -1.0)
    k_eta: float = 8.048e-6
    k_m: float = 0.030 * 8.048e-6
    omega_min: float = 0.0
    omega_max: float = math.sqrt(1.9 / 8.048e-6)
    tau_m: float = 0.03
    k_d: float = 0.0
    k_z: float = 0.0
    c_D: tuple = (0.0, 0.0, 0.0)
    g: float = DEFAULT_G
    k_norm: float = DEFAULT_K_NORM
    rotor_pos: np.ndarray | None = None
    mixer_priority: str = "thrust"
    J_inv: np.ndarray = field(init=False, repr=False)
    rotor_positions: np.ndarray = field(init=False, repr=False)
    allocation: np.ndarray = field(init=False, repr=False)
    mixer: np.ndarray = field(init=False, repr=False)
    f_min: float = field(init=False)
    f_max: float = field(init=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in ("mass", "arm", "k_eta", "k_m", "tau_m", "g"):
            put(self, name, _finite_positive(name, getattr(self, name)))
        for name in ("omega_min", "k_d", "k_z", "k_norm"):
            put(self, name, _finite_positive(name, getattr(self, name), allow_zero=True))
        if self.mixer_priority not in MIXER_PRIORITIES:
            raise ValueError(f"mixer_priority must be one of {MIXER_PRIORITIES}, got "
                             f"{self.mixer_priority!r}")
        wmax = _finite_positive("omega_max", self.omega_max)
        if wmax <= self.omega_min:
            raise ValueError(f"omega_max must be > omega_min, got {wmax} <= {self.omega_min}")
        put(self, "omega_max", wmax)
        c_D = np.array(self.c_D, dtype=float)
        if c_D.shape != (3,) or not np.all(np.isfinite(c_D)) or np.any(c_D < 0):
            raise ValueError(f"c_D must be 3 finite values >= 0, got {self.c_D!r}")
        dirs = np.array(self.rotor_dirs, dtype=float)
        if dirs.shape != (4,) or not np.all(np.abs(dirs) == 1.0) or dirs.sum() != 0.0:
            raise ValueError(f"rotor_dirs must be 4 values +-1 summing to 0, got "
                             f"{self.rotor_dirs!r}")
        if self.rotor_pos is None:
            pos = _rotor_positions(self.layout, self.arm)
        else:
            pos = np.array(self.rotor_pos, dtype=float)
            if pos.shape != (4, 3) or not np.all(np.isfinite(pos)):
                raise ValueError(f"rotor_pos must be a finite (4, 3) array, got {pos.shape}")
        J = _inertia_matrix(self.J)
        self._check_plausible(J, c_D)
        A = allocation_matrix(pos, dirs, self.k_m / self.k_eta)
        if np.linalg.cond(A) > 1e8:
            raise ValueError("the rotor geometry gives a singular allocation matrix")
        if np.any(np.linalg.inv(A)[:, 0] <= 0.0):
            raise ValueError("the rotor geometry gives a rotor a non-positive share of the "
                             "collective thrust (every rotor must push: check rotor_pos)")
        arrays = {"J": J, "J_inv": _inverse_inertia(J), "rotor_positions": pos,
                  "allocation": A, "mixer": np.linalg.inv(A), "c_D": c_D}
        for name, arr in arrays.items():
            arr.setflags(write=False)
            put(self, name, arr)
        put(self, "rotor_dirs", tuple(float(d) for d in dirs))
        put(self, "f_min", self.k_eta * self.omega_min ** 2)
        put(self, "f_max", self.k_eta * self.omega_max ** 2)

    def _check_plausible(self, J: np.ndarray, c_D: np.ndarray) -> None:
        """The vehicle files' plausible ranges (one table: :data:`mrpquad_ctrl.vehicles.
        RANGES`), so ``mass=1e300`` is refused here as in a vehicle file."""
        from mrpquad_ctrl.vehicles import _in_range

        for name, key, unit in self._PLAUSIBLE:
            _in_range(f"RotorcraftParams {name}", key, getattr(self, name), unit)
        for ev in np.linalg.eigvalsh(J):
            _in_range("RotorcraftParams J (principal moment)", "inertia", float(ev), "kg m^2")
        for c in c_D:
            _in_range("RotorcraftParams c_D", "drag", float(c), "N/(m/s)^2")

    @classmethod
    def from_vehicle(cls, vehicle, **overrides) -> RotorcraftParams:
        """The plant parameters of a vehicle preset or file (:mod:`mrpquad_ctrl.vehicles`).

        Parameters
        ----------
        vehicle : str, path or mrpquad_ctrl.vehicles.Vehicle
            A preset name (``"ardrone2"``, ``"crazyflie"``, ``"hummingbird"``), a TOML file of
            the same layout, or a loaded :class:`~mrpquad_ctrl.vehicles.Vehicle`.
        **overrides
            Fields to change (e.g. ``tau_m=0.05``).

        Notes
        -----
        Mapping: ``mass``, ``inertia`` -> ``J``, ``arm_length`` -> ``arm``, ``mixer`` ->
        ``layout``, ``rotor_positions`` -> ``rotor_pos`` (only where they differ from the
        layout's by more than 1e-6 m), ``rotor_directions`` ->
        ``rotor_dirs``, ``k_eta``, ``k_m``, ``k_d``, ``k_z``, ``tau_m``, ``speed_min/max`` ->
        ``omega_min/max``, ``drag`` -> ``c_D``, ``mixer_priority``. The preset's translational-lift and flapping
        coefficients (``k_h``, ``k_flap``) are not modelled by this plant.

        Returns
        -------
        RotorcraftParams
            The plant parameters (validated).
        """
        from mrpquad_ctrl.vehicles import Vehicle, load_vehicle

        v = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
        base = {"mass": v.mass, "J": np.array(v.inertia, dtype=float), "arm": v.arm_length,
                "layout": v.mixer, "rotor_dirs": tuple(float(d) for d in v.rotor_directions),
                "k_eta": v.k_eta, "k_m": v.k_m, "omega_min": v.speed_min,
                "omega_max": v.speed_max, "tau_m": v.tau_m, "k_d": v.k_d, "k_z": v.k_z,
                "c_D": tuple(float(c) for c in v.drag), "mixer_priority": v.mixer_priority}
        # hub positions: the layout's (exact) where the file lists them (to its printed
        # digits), otherwise the file's own geometry
        pos = np.array(v.rotor_positions, dtype=float)
        if not np.allclose(pos, cls(**{**base, "rotor_pos": None}).rotor_positions, rtol=0.0,
                           atol=1e-6):
            base["rotor_pos"] = pos
        base.update(overrides)
        return cls(**base)

    @classmethod
    def ardrone2(cls, **overrides) -> RotorcraftParams:
        """The AR.Drone 2.0-class preset (``mrpquad_ctrl/vehicle_data/ardrone2.toml``, where
        every value has its source or is marked as an assumption); keyword arguments
        override fields.

        Parameters
        ----------
        **overrides
            Fields to change.

        Returns
        -------
        RotorcraftParams
            The preset's plant parameters.
        """
        return cls.from_vehicle("ardrone2", **overrides)

    def replace(self, **changes) -> RotorcraftParams:
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Field name -> new value.

        Returns
        -------
        RotorcraftParams
            The validated copy.
        """
        kw = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        kw.update(changes)
        return type(self)(**kw)

    @property
    def hover_omega(self) -> float:
        """Rotor speed at which the four rotors carry the weight (rad/s)."""
        return math.sqrt(self.mass * self.g / (4.0 * self.k_eta))

    def as_vector(self) -> np.ndarray:
        """The flat parameter vector of the kernels (layout ``_M`` .. ``_MIX``).

        Returns
        -------
        (N_PVEC,) ndarray
            SI units.
        """
        P = np.empty(N_PVEC)
        P[:_RPOS] = (self.mass, self.g, self.k_norm, self.k_eta, self.k_m, self.tau_m, self.k_d,
                     self.k_z, *self.c_D, self.f_min, self.f_max)
        P[_RPOS:_DIR] = self.rotor_positions.ravel()
        P[_DIR:_MIX] = self.rotor_dirs
        P[_MIX:_PRIO] = self.mixer.ravel()
        P[_PRIO] = float(self.mixer_priority == "attitude")
        return P


# --------------------------------------------------------------------------------------------
# Numba kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _scale_into_limits(f, d, fmin, fmax):  # pragma: no cover - jit
    """Largest ``s in [0, 1]`` with ``fmin <= f_i + s d_i <= fmax`` for all i (f in limits)."""
    s = 1.0
    for i in range(4):
        if d[i] > 0.0:
            si = (fmax - f[i]) / d[i]
        elif d[i] < 0.0:
            si = (fmin - f[i]) / d[i]
        else:
            continue
        s = min(s, si)
    s = max(s, 0.0)
    return s


@njit(cache=True)
def _mix_thrust_first(T, tx, ty, tz, P, f):  # pragma: no cover - jit
    """Per-rotor thrusts ``f`` (N), ``mixer_priority="thrust"`` (module docstring): thrust
    clipped, then roll/pitch scaled by beta, then yaw by alpha."""
    fmin = P[_FMIN]
    fmax = P[_FMAX]
    tlo = -np.inf
    thi = np.inf
    for i in range(4):
        c = P[_MIX + 4 * i]
        if c > 0.0:
            tlo = max(tlo, fmin / c)
            thi = min(thi, fmax / c)
        elif c < 0.0:
            tlo = max(tlo, fmax / c)
            thi = min(thi, fmin / c)
    Tc = min(max(T, tlo), thi)
    d = np.empty(4)
    for i in range(4):
        f[i] = P[_MIX + 4 * i] * Tc
        d[i] = P[_MIX + 4 * i + 1] * tx + P[_MIX + 4 * i + 2] * ty
    beta = _scale_into_limits(f, d, fmin, fmax)
    for i in range(4):
        f[i] = f[i] + beta * d[i]
        d[i] = P[_MIX + 4 * i + 3] * tz
    alpha = _scale_into_limits(f, d, fmin, fmax)
    for i in range(4):
        f[i] = min(max(f[i] + alpha * d[i], fmin), fmax)  # clip: rounding only
    return beta, alpha


@njit(cache=True)
def _mix_attitude_first(T, tx, ty, tz, P, f):  # pragma: no cover - jit
    """Per-rotor thrusts ``f`` (N), ``mixer_priority="attitude"`` (module docstring):
    roll/pitch scaled by beta, then the thrust lowered into the range that leaves it
    deliverable, then yaw scaled by alpha. Needs ``c_i = P[_MIX + 4 i] > 0`` (checked by
    :class:`RotorcraftParams`)."""
    fmin = P[_FMIN]
    fmax = P[_FMAX]
    c = np.empty(4)
    d = np.empty(4)
    for i in range(4):
        c[i] = P[_MIX + 4 * i]
        d[i] = P[_MIX + 4 * i + 1] * tx + P[_MIX + 4 * i + 2] * ty
    # 1. the largest beta in [0, 1] for which some thrust T' keeps every rotor in its limits:
    #    (fmin - beta d_i) / c_i <= (fmax - beta d_j) / c_j for every pair (i, j)
    beta = 1.0
    for i in range(4):
        for j in range(4):
            k = d[j] / c[j] - d[i] / c[i]
            if k > 0.0:
                beta = min(beta, (fmax / c[j] - fmin / c[i]) / k)
    beta = max(beta, 0.0)
    # 2. the commanded thrust, lowered into the range that delivers beta (tau_x, tau_y);
    #    it is never raised: below that range (near idle) roll/pitch gives way instead
    tlo = -np.inf
    thi = np.inf
    tfloor = -np.inf
    for i in range(4):
        tlo = max(tlo, (fmin - beta * d[i]) / c[i])
        thi = min(thi, (fmax - beta * d[i]) / c[i])
        tfloor = max(tfloor, fmin / c[i])
    Tc = min(T, thi)
    if Tc < tlo:
        Tc = max(Tc, tfloor)
        for i in range(4):
            f[i] = c[i] * Tc
        beta = min(beta, _scale_into_limits(f, d, fmin, fmax))
    for i in range(4):
        f[i] = c[i] * Tc + beta * d[i]
        d[i] = P[_MIX + 4 * i + 3] * tz
    # 3. yaw gets the margin left
    alpha = _scale_into_limits(f, d, fmin, fmax)
    for i in range(4):
        f[i] = min(max(f[i] + alpha * d[i], fmin), fmax)  # clip: rounding only
    return beta, alpha


@njit(cache=True)
def _mix_into(T, tx, ty, tz, P, f):  # pragma: no cover - jit
    """Per-rotor thrusts ``f`` (N) for the command with the plant's saturation priority
    (``P[_PRIO]``: 0 thrust first, 1 attitude first); returns ``(beta, alpha)``."""
    if P[_PRIO] > 0.5:
        return _mix_attitude_first(T, tx, ty, tz, P, f)
    return _mix_thrust_first(T, tx, ty, tz, P, f)


@njit(cache=True)
def _omega_cmd_into(T, tx, ty, tz, P, wcmd):  # pragma: no cover - jit
    _mix_into(T, tx, ty, tz, P, wcmd)
    for i in range(4):
        wcmd[i] = math.sqrt(wcmd[i] / P[_KETA])


@njit(cache=True)
def _rl_rhs_into(x, u, P, J, J_inv, out):  # pragma: no cover - jit
    """Right-hand side of the realistic plant at state ``x`` (17) for ``u = (wcmd[0..3],
    wind[0..2])``, rotor commands (rad/s) and wind (m/s, inertial); writes ``out`` (17). The
    form of :func:`mrpquad_models.rk4.rk4`'s ``rhs``."""
    wx = u[4]
    wy = u[5]
    wz = u[6]
    q0 = x[6]
    q1 = x[7]
    q2 = x[8]
    q3 = x[9]
    w0 = x[10]
    w1 = x[11]
    w2 = x[12]
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    inv = 1.0 / n2 if n2 > 0.0 else 0.0
    # R(q/|q|) = (rotation matrix of the unnormalised q) / |q|^2
    r00 = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * inv
    r01 = 2.0 * (q1 * q2 - q0 * q3) * inv
    r02 = 2.0 * (q1 * q3 + q0 * q2) * inv
    r10 = 2.0 * (q1 * q2 + q0 * q3) * inv
    r11 = (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * inv
    r12 = 2.0 * (q2 * q3 - q0 * q1) * inv
    r20 = 2.0 * (q1 * q3 - q0 * q2) * inv
    r21 = 2.0 * (q2 * q3 + q0 * q1) * inv
    r22 = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * inv
    # body-frame airspeed v_B = R^T (v - wind)
    ax = x[3] - wx
    ay = x[4] - wy
    az = x[5] - wz
    vb0 = r00 * ax + r10 * ay + r20 * az
    vb1 = r01 * ax + r11 * ay + r21 * az
    vb2 = r02 * ax + r12 * ay + r22 * az
    # quadratic body drag at the centre of mass
    speed = math.sqrt(vb0 * vb0 + vb1 * vb1 + vb2 * vb2)
    F0 = -speed * P[_CDX] * vb0
    F1 = -speed * P[_CDY] * vb1
    F2 = -speed * P[_CDZ] * vb2
    M0 = 0.0
    M1 = 0.0
    M2 = 0.0
    for i in range(4):
        om = x[13 + i]
        rx = P[_RPOS + 3 * i]
        ry = P[_RPOS + 3 * i + 1]
        rz = P[_RPOS + 3 * i + 2]
        # hub airspeed a_i = v_B + w x r_i; rotor force f_i e3 + H_i
        a0 = vb0 + (w1 * rz - w2 * ry)
        a1 = vb1 + (w2 * rx - w0 * rz)
        a2 = vb2 + (w0 * ry - w1 * rx)
        f0 = -om * P[_KD] * a0
        f1 = -om * P[_KD] * a1
        f2 = P[_KETA] * om * om - om * P[_KZ] * a2
        F0 += f0
        F1 += f1
        F2 += f2
        M0 += ry * f2 - rz * f1
        M1 += rz * f0 - rx * f2
        M2 += rx * f1 - ry * f0 + P[_DIR + i] * P[_KM] * om * om
        out[13 + i] = (u[i] - om) / P[_TAUM]
    # eq (6) with thrust F2 along z_B and torque M; then the in-plane body force R (F0, F1, 0)
    _rhs_into(x, (F2, M0, M1, M2), (P[_M], P[_G], P[_KNORM]), J, J_inv, out)
    s = 1.0 / P[_M]
    out[3] += s * (r00 * F0 + r01 * F1)
    out[4] += s * (r10 * F0 + r11 * F1)
    out[5] += s * (r20 * F0 + r21 * F1)


@njit(cache=True)
def _rl_held(u, P):  # pragma: no cover - jit
    """``(wcmd[0..3], wind[0..2])`` of :func:`_rl_rhs_into` for the input ``u = (T, tau[0..2],
    wind[0..2])``: the mixer's rotor commands (rad/s) and the wind."""
    held = np.empty(7)
    _omega_cmd_into(u[0], u[1], u[2], u[3], P, held)
    held[4:7] = u[4:7]
    return held


@njit(cache=True)
def _rl_rhs_kernel(x, u, P, J, J_inv):  # pragma: no cover - jit
    """RHS for the input vector ``u = (T, tau[0..2], wind[0..2])``."""
    out = np.empty(17)
    _rl_rhs_into(x, _rl_held(u, P), P, J, J_inv, out)
    return out


@njit(cache=True)
def _rl_rk4_kernel(x, u, dt, substeps, P, J, J_inv):  # pragma: no cover - jit
    """``substeps`` steps of the one RK4 (:func:`mrpquad_models.rk4.rk4`) of the realistic
    plant with ``u = (T, tau[0..2], wind[0..2])`` held: the mixer runs once per call."""
    return rk4(_rl_rhs_into, x, 17, _rl_held(u, P), P, J, J_inv, dt, substeps)


@njit(cache=True)
def _rl_output_kernel(x, n):  # pragma: no cover - jit
    """Outputs (13) for state ``x`` and sensor noise ``n`` (12: n_p, n_v, n_att, n_w)."""
    y = _output_kernel(x[:13])
    for i in range(6):
        y[i] += n[i]
    # q_meas = q_hat (x) dq, dq = (1, n_att / 2) / |.|
    d1 = 0.5 * n[6]
    d2 = 0.5 * n[7]
    d3 = 0.5 * n[8]
    s = 1.0 / math.sqrt(1.0 + d1 * d1 + d2 * d2 + d3 * d3)
    d0 = s
    d1 *= s
    d2 *= s
    d3 *= s
    a0 = y[6]
    a1 = y[7]
    a2 = y[8]
    a3 = y[9]
    y[6] = a0 * d0 - a1 * d1 - a2 * d2 - a3 * d3
    y[7] = a0 * d1 + a1 * d0 + a2 * d3 - a3 * d2
    y[8] = a0 * d2 - a1 * d3 + a2 * d0 + a3 * d1
    y[9] = a0 * d3 + a1 * d2 - a2 * d1 + a3 * d0
    for i in range(3):
        y[10 + i] += n[9 + i]
    return y


# --------------------------------------------------------------------------------------------
# Public numpy wrappers
# --------------------------------------------------------------------------------------------


def mix(params: RotorcraftParams, T: float, tau) -> tuple[np.ndarray, float, float]:
    """The plant's mixer: per-rotor thrusts for a command, with the saturation priority.

    Parameters
    ----------
    params : RotorcraftParams
    T : float
        Commanded collective thrust (N).
    tau : array_like, shape (3,)
        Commanded body torque (N m).

    Returns
    -------
    f : ndarray, shape (4,)
        Rotor thrusts (N), each in ``[f_min, f_max]``.
    beta, alpha : float
        Scale factors applied to the roll/pitch and to the yaw torque (1 = unsaturated).
    """
    tau = np.asarray(tau, dtype=float).reshape(3)
    f, beta, alpha = mix_many(params, [[T, tau[0], tau[1], tau[2]]])
    return f[0], float(beta[0]), float(alpha[0])


def mix_many(params: RotorcraftParams, commands) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`mix` on many commands at once (e.g. the logged commands of a run).

    Parameters
    ----------
    params : RotorcraftParams
    commands : array_like, shape (N, 4)
        Rows ``T`` (N), ``tau[0..2]`` (N m).

    Returns
    -------
    f : ndarray, shape (N, 4)
        Rotor thrusts (N), each in ``[f_min, f_max]``.
    beta, alpha : ndarray, shape (N,)
        Roll/pitch and yaw torque scale factors (1 = unsaturated).
    """
    u = np.asarray(commands, dtype=float).reshape(-1, 4)
    P = params.as_vector()
    f = np.empty((u.shape[0], 4))
    beta = np.empty(u.shape[0])
    alpha = np.empty(u.shape[0])
    for k in range(u.shape[0]):
        beta[k], alpha[k] = _mix_into(u[k, 0], u[k, 1], u[k, 2], u[k, 3], P, f[k])
    return f, beta, alpha


def mixer_saturated(params: RotorcraftParams, commands, rtol: float = 1e-9) -> np.ndarray:
    """Which commands the mixer cannot deliver: some rotor command is clipped at a limit.

    A command is saturated when the delivered ``A f`` (:func:`mix_many`) differs from it:
    the collective thrust was clipped, or the roll/pitch (``beta < 1``) or yaw
    (``alpha < 1``) torque was scaled down to keep every rotor within ``[f_min, f_max]``.

    Parameters
    ----------
    params : RotorcraftParams
    commands : array_like, shape (N, 4)
        Rows ``T`` (N), ``tau[0..2]`` (N m).
    rtol : float
        Relative tolerance on ``|A f - u| <= rtol (1 + |u|)`` (round-off of the mixer).

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    u = np.asarray(commands, dtype=float).reshape(-1, 4)
    f, _, _ = mix_many(params, u)
    err = np.linalg.norm(f @ params.allocation.T - u, axis=1)
    return err > rtol * (1.0 + np.linalg.norm(u, axis=1))


def _input_vector(u, wind0: np.ndarray) -> np.ndarray:
    """``(T, tau[0..2], wind[0..2])`` from an input vector of 4 (wind zero) or more entries;
    ``wind0`` (the plant's steady wind) is added."""
    u = np.asarray(u, dtype=np.float64).reshape(-1)
    out = np.zeros(7)
    k = min(u.size, 7)
    out[:k] = u[:k]
    out[4:7] += wind0
    return out


def realistic_rk4(x, u, dt: float, substeps: int, params: RotorcraftParams) -> np.ndarray:
    """Advance the realistic plant by ``dt`` with ``substeps`` RK4 steps, inputs held.

    Parameters
    ----------
    x : array_like, shape (17,)
        State ``p, v, q, w`` (eq 6 layout) and rotor speeds ``omega[0..3]`` (rad/s).
    u : array_like, shape (4,) or (7,)
        ``T`` (N), ``tau[0..2]`` (N m) and optionally ``wind[0..2]`` (m/s, inertial).
    dt : float
        Interval (s), > 0.
    substeps : int
        RK4 steps of ``dt / substeps``.
    params : RotorcraftParams

    Returns
    -------
    x_next : ndarray, shape (17,)
    """
    dt = _finite_positive("dt", dt)
    if int(substeps) != substeps or int(substeps) < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    xs = np.ascontiguousarray(x, dtype=np.float64)
    if xs.shape != (N_REALISTIC_STATE,):
        raise ValueError(f"x must have shape ({N_REALISTIC_STATE},), got {xs.shape}")
    return _rl_rk4_kernel(xs, _input_vector(u, np.zeros(3)), dt, int(substeps),
                          params.as_vector(), params.J, params.J_inv)


def realistic_initial_state(x13, params: RotorcraftParams, omega=None) -> np.ndarray:
    """A realistic-plant state from a rigid-body state (13) and rotor speeds.

    ``omega`` defaults to the hover speed of every rotor (:attr:`RotorcraftParams.hover_omega`).

    Parameters
    ----------
    x13 : (13,) array_like
        ``p`` (m), ``v`` (m/s), ``q`` (unit quaternion), ``w`` (rad/s).
    params : RotorcraftParams
        The plant.
    omega : (4,) array_like, optional
        Rotor speeds (rad/s).

    Returns
    -------
    (17,) ndarray
        ``p, v, q, w`` and the four rotor speeds.
    """
    x13 = np.asarray(x13, dtype=float)
    if x13.shape != (13,):
        raise ValueError(f"x13 must have 13 entries (p, v, q, w), got {x13.shape}")
    om = np.full(4, params.hover_omega) if omega is None else np.asarray(omega, float)
    return np.concatenate([x13, np.broadcast_to(om, (4,))])


# --------------------------------------------------------------------------------------------
# Sensor noise
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseParams:
    """Sensor noise levels (assumptions: no public source; typical figures).

    Parameters
    ----------
    sigma_p : float
        Position noise std (m); default 2 mm (motion-capture class).
    sigma_v : float
        Velocity noise std (m/s); default 0.02.
    sigma_att : float
        Attitude noise std per body axis (rad); default 0.4 deg.
    sigma_gyro : float
        Gyro white noise std per sample (rad/s); default 0.75 deg/s.
    sigma_bias0 : float
        Std of the initial gyro bias (rad/s); default 0.5 deg/s.
    sigma_bias_walk : float
        Gyro bias random walk (rad/s/sqrt(s)); default 1e-3.
    """

    sigma_p: float = 2e-3
    sigma_v: float = 0.02
    sigma_att: float = math.radians(0.4)
    sigma_gyro: float = math.radians(0.75)
    sigma_bias0: float = math.radians(0.5)
    sigma_bias_walk: float = 1e-3


@dataclass(frozen=True)
class SensorNoise:
    """Noise samples on a time grid (see :func:`sensor_noise`).

    Attributes
    ----------
    t : (N,) array
        Time grid (s).
    n_p, n_v, n_att, gyro_white, gyro_bias : (N, 3) arrays
        Position (m), velocity (m/s), attitude (rad), gyro white noise and gyro bias (rad/s).
    """

    t: np.ndarray
    n_p: np.ndarray
    n_v: np.ndarray
    n_att: np.ndarray
    gyro_white: np.ndarray
    gyro_bias: np.ndarray

    @property
    def rows(self) -> np.ndarray:
        """(N, 12) noise inputs ``n_p, n_v, n_att, n_w`` with ``n_w = white + bias``."""
        return np.hstack([self.n_p, self.n_v, self.n_att, self.gyro_white + self.gyro_bias])

    @property
    def inputs(self) -> np.ndarray:
        """(12, N): the ``U`` rows of the noise inputs for ``control.input_output_response``."""
        return self.rows.T


def sensor_noise(t_grid, seed: int, params: NoiseParams | None = None) -> SensorNoise:
    """Seeded sensor noise on a time grid, as the plant's noise input arrays.

    Parameters
    ----------
    t_grid : array_like, shape (N,)
        Increasing sample times (s).
    seed : int
        Seed of ``numpy.random.default_rng``; same seed and grid -> identical arrays.
    params : NoiseParams, optional

    Returns
    -------
    SensorNoise
        White Gaussian ``n_p, n_v, n_att, gyro_white``; ``gyro_bias`` a random walk
        ``b_0 ~ N(0, sigma_bias0^2)``, ``b_k = b_{k-1} + sigma_bias_walk sqrt(t_k - t_{k-1})
        xi_k``.

    Notes
    -----
    Row k depends only on the seed and on ``t_0 .. t_k``: the noise on a longer grid extends
    the noise on a shorter one (:class:`NoiseSchedule` relies on this).
    """
    t = np.asarray(t_grid, dtype=float).reshape(-1)
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise ValueError("t_grid must be finite and strictly increasing")
    prm = params or NoiseParams()
    xi = np.random.default_rng(seed).standard_normal((t.size, 15))
    dt = np.diff(t, prepend=t[0] if t.size else 0.0)
    steps = prm.sigma_bias_walk * np.sqrt(dt)[:, None] * xi[:, 12:15]
    if t.size:
        steps[0] = prm.sigma_bias0 * xi[0, 12:15]
    return SensorNoise(t=t, n_p=prm.sigma_p * xi[:, 0:3], n_v=prm.sigma_v * xi[:, 3:6],
                       n_att=prm.sigma_att * xi[:, 6:9], gyro_white=prm.sigma_gyro * xi[:, 9:12],
                       gyro_bias=np.cumsum(steps, axis=0))


class NoiseSchedule:
    """Seeded sensor noise held over a uniform grid ``k dt`` (zero-order hold), by time.

    ``at(t)`` returns the 12 noise inputs of row ``floor(t / dt)`` of
    ``sensor_noise(k dt, seed, params)``; the grid is extended on demand (same values, see
    :func:`sensor_noise`). With ``dt`` equal to the controller's sample period, the sample at
    ``t_k = k dt`` sees row k.

    Parameters
    ----------
    seed : int
        The noise's seed.
    dt : float
        Grid spacing (s).
    params : NoiseParams, optional
        Noise levels.
    horizon : float
        Initial length of the grid (s); extended on demand.
    """

    def __init__(self, seed: int, dt: float = 0.01, params: NoiseParams | None = None,
                 horizon: float = 10.0) -> None:
        self.seed = seed
        self.dt = _finite_positive("dt", dt)
        self.params = params or NoiseParams()
        self._rows = np.zeros((0, 12))
        self._extend(math.ceil(horizon / self.dt) + 1)

    def _extend(self, n: int) -> None:
        grid = np.arange(n) * self.dt
        self._rows = sensor_noise(grid, self.seed, self.params).rows

    def at(self, t: float) -> np.ndarray:
        """Noise inputs (12) in force at time ``t`` (s); zeros for ``t < 0``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        (12,) ndarray
        """
        k = math.floor(t / self.dt + 1e-9)
        if k < 0:
            return np.zeros(12)
        if k >= self._rows.shape[0]:
            self._extend(max(2 * self._rows.shape[0], k + 1))
        return self._rows[k]


# --------------------------------------------------------------------------------------------
# python-control adapter
# --------------------------------------------------------------------------------------------


class RealisticPlant(ct.NonlinearIOSystem):
    """python-control system of the realistic plant (built by :func:`realistic_iosys`).

    Parameters
    ----------
    updfcn, outfcn : callable
        Update and output functions, as for ``control.NonlinearIOSystem``.
    params : dict, optional
        python-control parameters.
    **kwargs
        Passed to ``control.NonlinearIOSystem`` (signal names, system name).

    Attributes
    ----------
    rotorcraft_params : RotorcraftParams
    noise_schedule : NoiseSchedule or None
        Seeded noise added to the noise inputs (present when built with ``noise=True`` and a
        seed).
    wind : ndarray, shape (3,)
        Steady wind (m/s, inertial) added to the ``wind`` inputs.
    """

    rotorcraft_params: RotorcraftParams
    noise_schedule: NoiseSchedule | None
    wind: np.ndarray

    def sampled_stepper(self, substeps: int):
        """Compiled stepper for sampled-data loops.

        Parameters
        ----------
        substeps : int
            RK4 steps per call.

        Returns
        -------
        step : callable
            ``step(t, x, u, dt) -> x_next``: ``substeps`` classic RK4 steps of ``dt /
            substeps`` with ``u`` held (``u``: ``T, tau[0..2]`` and optionally ``wind``; the
            plant's steady wind is added). Equal to a generic RK4 on :meth:`dynamics` (the
            dynamics do not depend on time or noise), about two orders of magnitude faster.
        """
        if int(substeps) != substeps or int(substeps) < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        n = int(substeps)
        P = self.rotorcraft_params.as_vector()
        J, J_inv = self.rotorcraft_params.J, self.rotorcraft_params.J_inv
        wind = self.wind

        def step(t, x, u, dt):
            return _rl_rk4_kernel(np.ascontiguousarray(x, dtype=np.float64),
                                  _input_vector(u, wind), float(dt), n, P, J, J_inv)
        return step


def realistic_iosys(params: RotorcraftParams | None = None, name: str = "plant",
                    noise: bool = False, seed: int | None = None, *,
                    noise_params: NoiseParams | None = None, noise_dt: float = 0.01,
                    wind=(0.0, 0.0, 0.0)) -> RealisticPlant:
    """The realistic plant as a python-control ``NonlinearIOSystem``.

    Parameters
    ----------
    params : RotorcraftParams, optional
        Default :meth:`RotorcraftParams.ardrone2`.
    name : str
        System name.
    noise : bool
        Add the noise inputs ``n_p, n_v, n_att, n_w`` (each ``[0..2]``) and sensor noise.
    seed : int, optional
        With ``noise=True``: also add a seeded :class:`NoiseSchedule` (``noise_dt``,
        ``noise_params``) looked up by time, so loops that leave the noise inputs at zero
        (``simulate_sampled``, ``closed_loop_iosys``) see reproducible noise.
    noise_params : NoiseParams, optional
    noise_dt : float
        Hold period of the seeded schedule (s); default 0.01, the paper's sample period.
    wind : array_like, shape (3,)
        Steady wind (m/s, inertial) added to the ``wind`` inputs.

    Returns
    -------
    plant : RealisticPlant
        Inputs ``T, tau[0..2], wind[0..2]`` (+ noise inputs); states ``p, v, q, w,
        omega[0..3]``; outputs ``p, v, q, w`` (contract names; q unit, sign-continuous; w the
        gyro). An input vector with only ``T, tau`` (4 entries) is accepted: wind and noise
        inputs are then zero. Start from :func:`realistic_initial_state`.
    """
    prm = params if params is not None else RotorcraftParams.ardrone2()
    if not isinstance(prm, RotorcraftParams):
        raise TypeError("params must be a RotorcraftParams")
    if seed is not None and not noise:
        raise ValueError("seed is only meaningful with noise=True")
    P, J, J_inv = prm.as_vector(), prm.J, prm.J_inv
    wind0 = np.array(wind, dtype=float)
    if wind0.shape != (3,) or not np.all(np.isfinite(wind0)):
        raise ValueError(f"wind must be 3 finite values, got {wind!r}")
    schedule = NoiseSchedule(seed, noise_dt, noise_params) if seed is not None else None
    no_noise = np.zeros(12)

    def _updfcn(t, x, u, params=None):
        return _rl_rhs_kernel(np.ascontiguousarray(x, dtype=np.float64),
                              _input_vector(u, wind0), P, J, J_inv)

    def _outfcn(t, x, u, params=None):
        n = no_noise
        if noise:
            u = np.asarray(u, dtype=np.float64).reshape(-1)
            n = np.zeros(12)
            k = min(max(u.size - 7, 0), 12)
            n[:k] = u[7:7 + k]
            if schedule is not None:
                n = n + schedule.at(float(t))
        return _rl_output_kernel(np.ascontiguousarray(x, dtype=np.float64), n)

    inputs = [*INPUT_NAMES, *WIND_NAMES, *(NOISE_NAMES if noise else [])]
    plant = RealisticPlant(_updfcn, _outfcn, inputs=inputs,
                           states=[*STATE_NAMES, *ROTOR_NAMES], outputs=list(STATE_NAMES),
                           name=name)
    plant.rotorcraft_params = prm
    plant.noise_schedule = schedule
    plant.wind = wind0
    return plant
