"""Rigid-body quadrotor plant of eq (6), with a unit-quaternion attitude state.

Equations (paper eq 6, ``e3 = (0, 0, 1)``, inertial z up)::

    p' = v                                      (6a)
    v' = -g e3 + R e3 T / m                     (6a)
    R' = R [w]x          (w in the body frame)  (6b)
    J w' = (J w) x w + tau                      (6b)

The attitude R (body -> inertial) is carried as a quaternion ``q = (q0, q1, q2, q3)``, scalar
first, Hamilton convention -- the order of ``scipy.spatial.transform.Rotation.as_quat(
scalar_first=True)``. Its kinematics, equivalent to (6b), are::

    q' = 0.5 q (x) (0, w)  -  k_norm (|q|^2 - 1) q

The second term is a norm stabiliser: it vanishes on the unit sphere, is parallel to q (so it
never changes the rotation that q represents, only its length) and makes ``|q|^2`` obey
``d/dt |q|^2 = -2 k_norm |q|^2 (|q|^2 - 1)``, which returns the norm to 1 after numerical drift.
Linearised about a unit quaternion it adds one stable real mode, the norm direction, with
eigenvalue ``-2 k_norm`` (-2 1/s by default); expect it in every linearisation of the plant.
``k_norm = 0`` switches it off (the norm mode is then a zero eigenvalue).

Wherever R is needed, the state quaternion is used normalised: ``R e3`` is evaluated as the third
column of ``R(q / |q|)``. So a slightly non-unit state quaternion still gives a rotation.

Speed: :func:`quadrotor_rhs` and :func:`rk4_step` run numba kernels (``njit(cache=True)``) on
plain floats and length-3/13 arrays (the RK4 is :func:`mrpquad_models.rk4.rk4`, shared with the
realistic plant); ``J^-1`` is precomputed once (in :class:`PlantParams`), never
inside the kernel.

The physical parameters are fixed when a plant is built and baked into the python-control
system's closure; they are deliberately *not* python-control ``params``, because
``control.interconnect`` merges the params of every block into one dict and would make a plant
``m`` and a controller ``m`` one value (see the design notes, section 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np
from numba import njit

from mrpquad_ctrl.signals import INPUT_NAMES, N_STATE, STATE_NAMES

from .rk4 import rk4

__all__ = [
    "DEFAULT_G",
    "DEFAULT_J",
    "DEFAULT_K_NORM",
    "DEFAULT_MASS",
    "PlantParams",
    "get_plant_params",
    "quadrotor_iosys",
    "quadrotor_output",
    "quadrotor_rhs",
    "rk4_step",
]

#: Vehicle mass of the paper's Section VI (kg).
DEFAULT_MASS = 0.46
#: Inertia tensor of the paper's Section VI (kg m^2), body frame.
DEFAULT_J = np.diag([2.24e-3, 2.90e-3, 5.30e-3])
DEFAULT_J.setflags(write=False)
#: Gravitational acceleration (m/s^2).
DEFAULT_G = 9.81
#: Gain of the quaternion norm stabiliser (1/s); adds a stable norm mode at ``-2 k_norm``.
DEFAULT_K_NORM = 1.0


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def _finite_positive(name: str, value: float, allow_zero: bool = False) -> float:
    try:
        val = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(val):
        raise ValueError(f"{name} must be finite, got {val}")
    if allow_zero and val < 0.0:
        raise ValueError(f"{name} must be >= 0, got {val}")
    if not allow_zero and val <= 0.0:
        raise ValueError(f"{name} must be > 0, got {val}")
    return val


def _inertia_matrix(J) -> np.ndarray:
    """Validate ``J`` (3x3 SPD, or a length-3 diagonal) and return a float64 copy."""
    try:
        arr = np.array(J, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"J must be a 3x3 real matrix, got {J!r}") from None
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise ValueError(f"J must be a 3x3 matrix (or its 3 diagonal entries), got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("J must be finite")
    scale = float(np.max(np.abs(arr)))
    if scale == 0.0 or not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
        raise ValueError("J must be symmetric positive definite (it is not symmetric)"
                         if scale else "J must be symmetric positive definite (it is zero)")
    arr = 0.5 * (arr + arr.T)
    if float(np.linalg.eigvalsh(arr)[0]) <= 0.0:
        raise ValueError("J must be symmetric positive definite (it has an eigenvalue <= 0)")
    return arr


def _inverse_inertia(J: np.ndarray) -> np.ndarray:
    """``J^-1``, symmetrised (the one inverse every code path uses)."""
    J_inv = np.linalg.inv(J)
    return 0.5 * (J_inv + J_inv.T)


@dataclass(frozen=True, eq=False)
class PlantParams:
    """Validated physical parameters of the plant of eq (6).

    Parameters
    ----------
    m : float
        Mass (kg), finite and in the vehicle files' plausible range [1e-3, 1e3]
        (:data:`mrpquad_ctrl.vehicles.RANGES`).
    J : array_like, shape (3, 3) or (3,)
        Inertia tensor in the body frame (kg m^2), symmetric positive definite, principal
        moments in [1e-9, 1e3]; a length-3 vector is taken as the diagonal. Default: the
        paper's ``diag(2.24, 2.90, 5.30) 1e-3``.
    g : float
        Gravitational acceleration (m/s^2), finite and > 0.
    k_norm : float
        Quaternion norm-stabiliser gain (1/s), finite and >= 0.

    Attributes
    ----------
    J_inv : ndarray, shape (3, 3)
        ``J^-1``, computed once here so that no kernel inverts J.

    Raises
    ------
    ValueError
        Naming the parameter that is out of range.

    Notes
    -----
    ``J`` and ``J_inv`` are read-only float64 arrays. Equality is identity (``eq=False``),
    because field-wise comparison of arrays is ambiguous.
    """

    m: float = DEFAULT_MASS
    J: np.ndarray = field(default_factory=lambda: DEFAULT_J.copy())
    g: float = DEFAULT_G
    k_norm: float = DEFAULT_K_NORM
    J_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        m = _finite_positive("m", self.m)
        g = _finite_positive("g", self.g)
        k_norm = _finite_positive("k_norm", self.k_norm, allow_zero=True)
        J = _inertia_matrix(self.J)
        J_inv = _inverse_inertia(J)
        # the vehicle files' plausible ranges (one table), as RotorcraftParams checks them
        from mrpquad_ctrl.vehicles import _in_range

        _in_range("PlantParams m", "mass", m, "kg")
        for ev in np.linalg.eigvalsh(J):
            _in_range("PlantParams J (principal moment)", "inertia", float(ev), "kg m^2")
        J.setflags(write=False)
        J_inv.setflags(write=False)
        object.__setattr__(self, "m", m)
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "k_norm", k_norm)
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "J_inv", J_inv)


# --------------------------------------------------------------------------------------------
# Numba kernels (scalar code, fixed order of operations; a C port copies them line by line)
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _rhs_into(x, u, P, J, J_inv, out):  # pragma: no cover - jit
    """Write the right-hand side of eq (6) at state ``x`` into ``out`` (both length 13) for
    the inputs ``u = (T, tau0, tau1, tau2)`` and the parameters ``P = (m, g, k_norm)``
    (tuples of floats or arrays; the form of :func:`mrpquad_models.rk4.rk4`'s ``rhs``)."""
    T = u[0]
    tau0 = u[1]
    tau1 = u[2]
    tau2 = u[3]
    m = P[0]
    g = P[1]
    k_norm = P[2]
    v0 = x[3]
    v1 = x[4]
    v2 = x[5]
    q0 = x[6]
    q1 = x[7]
    q2 = x[8]
    q3 = x[9]
    w0 = x[10]
    w1 = x[11]
    w2 = x[12]

    # (6a) p' = v
    out[0] = v0
    out[1] = v1
    out[2] = v2

    # (6a) v' = -g e3 + R e3 T/m, R = R(q/|q|): R e3 = (third column of R(q)) / |q|^2
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    if n2 > 0.0:
        s = T / (m * n2)
    else:  # zero quaternion (no rotation defined): thrust term taken as zero, stays finite
        s = 0.0
    out[3] = s * (2.0 * (q1 * q3 + q0 * q2))
    out[4] = s * (2.0 * (q2 * q3 - q0 * q1))
    out[5] = s * (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) - g

    # (6b) q' = 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q
    c = k_norm * (n2 - 1.0)
    out[6] = 0.5 * (-q1 * w0 - q2 * w1 - q3 * w2) - c * q0
    out[7] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1) - c * q1
    out[8] = 0.5 * (q0 * w1 + q3 * w0 - q1 * w2) - c * q2
    out[9] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0) - c * q3

    # (6b) w' = J^-1 ((J w) x w + tau)
    h0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
    h1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
    h2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
    b0 = (h1 * w2 - h2 * w1) + tau0
    b1 = (h2 * w0 - h0 * w2) + tau1
    b2 = (h0 * w1 - h1 * w0) + tau2
    out[10] = J_inv[0, 0] * b0 + J_inv[0, 1] * b1 + J_inv[0, 2] * b2
    out[11] = J_inv[1, 0] * b0 + J_inv[1, 1] * b1 + J_inv[1, 2] * b2
    out[12] = J_inv[2, 0] * b0 + J_inv[2, 1] * b1 + J_inv[2, 2] * b2


@njit(cache=True)
def _rhs_kernel(x, T, tau0, tau1, tau2, m, J, J_inv, g, k_norm):  # pragma: no cover - jit
    out = np.empty(13)
    _rhs_into(x, (T, tau0, tau1, tau2), (m, g, k_norm), J, J_inv, out)
    return out


@njit(cache=True)
def _rk4_kernel(x, T, tau0, tau1, tau2, dt, substeps, m, J, J_inv, g,
                k_norm):  # pragma: no cover - jit
    """``substeps`` steps of the one RK4 (:func:`mrpquad_models.rk4.rk4`) of eq (6), inputs
    held, ``h = dt / substeps``."""
    return rk4(_rhs_into, x, 13, (T, tau0, tau1, tau2), (m, g, k_norm), J, J_inv, dt, substeps)


@njit(cache=True)
def _output_kernel(x):  # pragma: no cover - jit
    """Outputs = states, with q normalised (zeros if the state q is exactly zero)."""
    y = x.copy()
    n2 = x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]
    if n2 > 0.0:
        inv = 1.0 / math.sqrt(n2)
        for i in range(6, 10):
            y[i] = x[i] * inv
    return y


# --------------------------------------------------------------------------------------------
# Public numpy wrappers
# --------------------------------------------------------------------------------------------


def _state(x) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.shape != (N_STATE,):
        raise ValueError(f"x must have shape ({N_STATE},) (p, v, q, w), got {arr.shape}")
    return arr


def _torque(tau) -> tuple[float, float, float]:
    arr = np.asarray(tau, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"tau must have shape (3,), got {arr.shape}")
    return float(arr[0]), float(arr[1]), float(arr[2])


def quadrotor_rhs(x, T, tau, m=DEFAULT_MASS, J=None, g=DEFAULT_G, k_norm=DEFAULT_K_NORM, *,
                  J_inv=None) -> np.ndarray:
    """Right-hand side of the quadrotor dynamics, eq (6), on the quaternion state.

    Parameters
    ----------
    x : array_like, shape (13,)
        State ``p[0..2]`` (m), ``v[0..2]`` (m/s), ``q[0..3]`` (quaternion body -> inertial,
        scalar first), ``w[0..2]`` (rad/s, body frame).
    T : float
        Total thrust (N) along the body z axis.
    tau : array_like, shape (3,)
        Body torque (N m).
    m : float
        Mass (kg).
    J : array_like, shape (3, 3), optional
        Inertia tensor (kg m^2); default the paper's ``diag(2.24, 2.90, 5.30) 1e-3``.
    g : float
        Gravitational acceleration (m/s^2).
    k_norm : float
        Norm-stabiliser gain (1/s) of ``q' = 0.5 q (x) (0, w) - k_norm (|q|^2 - 1) q``.
    J_inv : array_like, shape (3, 3), optional
        Precomputed ``J^-1``; computed from J when omitted (pass it, or use
        :class:`PlantParams`, in loops).

    Returns
    -------
    xdot : ndarray, shape (13,)
        ``(p', v', q', w')``.

    Notes
    -----
    Parameters are not range-checked here (this is the hot path); :class:`PlantParams`
    validates them. R is taken as ``R(q / |q|)``; for ``q = 0`` the thrust term is zero.
    """
    xs = _state(x)
    t0, t1, t2 = _torque(tau)
    Jm = DEFAULT_J if J is None else np.ascontiguousarray(J, dtype=np.float64)
    if J_inv is None:
        Ji = _inverse_inertia(Jm)
    else:
        Ji = np.ascontiguousarray(J_inv, dtype=np.float64)
    return _rhs_kernel(xs, float(T), t0, t1, t2, float(m), Jm, Ji, float(g), float(k_norm))


def rk4_step(x, T, tau, dt, substeps, params: PlantParams) -> np.ndarray:
    """Advance eq (6) by ``dt`` with classic fixed-step RK4, inputs held constant.

    Parameters
    ----------
    x : array_like, shape (13,)
        State at the start of the interval (layout as :func:`quadrotor_rhs`).
    T : float
        Thrust (N), held over ``dt``.
    tau : array_like, shape (3,)
        Body torque (N m), held over ``dt``.
    dt : float
        Interval (s), finite and > 0.
    substeps : int
        Number of equal RK4 steps ``h = dt / substeps`` (>= 1).
    params : PlantParams
        Physical parameters.

    Returns
    -------
    x_next : ndarray, shape (13,)
        State after ``dt``. The quaternion is *not* renormalised (the norm term of the
        kinematics keeps it near 1).

    Notes
    -----
    The steps are those of :func:`mrpquad_models.rk4.rk4`, the one RK4 of the plant models
    (its docstring gives the exact order of operations a C port copies), with ``f`` the
    right-hand side of :func:`quadrotor_rhs` (its kernel ``_rhs_into`` lists the
    per-component expressions in order).
    """
    if not isinstance(params, PlantParams):
        raise TypeError("params must be a PlantParams instance")
    dt = _finite_positive("dt", dt)
    if int(substeps) != substeps or int(substeps) < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    xs = _state(x)
    t0, t1, t2 = _torque(tau)
    return _rk4_kernel(xs, float(T), t0, t1, t2, dt, int(substeps), params.m, params.J,
                       params.J_inv, params.g, params.k_norm)


def quadrotor_output(x) -> np.ndarray:
    """Plant outputs: the state, with the quaternion normalised to unit length.

    Parameters
    ----------
    x : array_like, shape (13,)
        Plant state.

    Returns
    -------
    y : ndarray, shape (13,)
        ``p, v, q / |q|, w``. If the state quaternion is exactly zero (python-control evaluates
        outputs of an all-zero placeholder state in some passes) the output q is zeros, not
        NaN; a real trajectory never has a zero quaternion.
    """
    return _output_kernel(_state(x))


# --------------------------------------------------------------------------------------------
# python-control adapter
# --------------------------------------------------------------------------------------------


def quadrotor_iosys(m=DEFAULT_MASS, J=None, g=DEFAULT_G, k_norm=DEFAULT_K_NORM,
                    name="plant") -> ct.NonlinearIOSystem:
    """Quadrotor plant of eq (6) as a python-control ``NonlinearIOSystem``.

    Parameters
    ----------
    m : float
        Mass (kg), > 0. Default 0.46 (paper, Section VI).
    J : array_like, shape (3, 3) or (3,), optional
        Inertia tensor (kg m^2), symmetric positive definite; default
        ``diag(2.24, 2.90, 5.30) 1e-3``.
    g : float
        Gravitational acceleration (m/s^2), > 0.
    k_norm : float
        Quaternion norm-stabiliser gain (1/s), >= 0. Linearisations show its norm mode at
        ``-2 k_norm``.
    name : str
        System name.

    Returns
    -------
    plant : control.NonlinearIOSystem
        Inputs ``T``, ``tau[0..2]``; states ``p[0..2]``, ``v[0..2]``, ``q[0..3]``, ``w[0..2]``;
        outputs with the same names as the states (q normalised, see
        :func:`quadrotor_output`), so ``control.interconnect`` connects a controller's
        ``p, v, q, w`` inputs by name. The validated parameters are available as
        ``plant.plant_params`` (a :class:`PlantParams`) and via :func:`get_plant_params`.

    Raises
    ------
    ValueError
        If a physical parameter is out of range (the message names it).

    Notes
    -----
    The parameters are baked into the system's closures and are not python-control
    ``params``: the update and output functions accept any params dict (for instance the
    controller's ``mrp_set`` pushed by ``interconnect``) and ignore it.
    """
    pp = PlantParams(m=m, J=DEFAULT_J if J is None else J, g=g, k_norm=k_norm)
    pm, pJ, pJi, pg, pk = pp.m, pp.J, pp.J_inv, pp.g, pp.k_norm

    def _updfcn(t, x, u, params=None):
        return _rhs_kernel(np.ascontiguousarray(x, dtype=np.float64), float(u[0]), float(u[1]),
                           float(u[2]), float(u[3]), pm, pJ, pJi, pg, pk)

    def _outfcn(t, x, u, params=None):
        return _output_kernel(np.ascontiguousarray(x, dtype=np.float64))

    plant = ct.nlsys(
        _updfcn, _outfcn, inputs=list(INPUT_NAMES), states=list(STATE_NAMES),
        outputs=list(STATE_NAMES), name=name,
    )
    plant.plant_params = pp
    return plant


def get_plant_params(plant) -> PlantParams:
    """Return the :class:`PlantParams` of a system built by :func:`quadrotor_iosys`.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        A plant built by :func:`quadrotor_iosys`.

    Returns
    -------
    PlantParams
        Its mass, inertia, gravity and norm-stabiliser gain.

    Raises
    ------
    TypeError
        If ``plant`` carries no plant parameters.
    """
    pp = getattr(plant, "plant_params", None)
    if not isinstance(pp, PlantParams):
        raise TypeError(f"{plant!r} was not built by quadrotor_iosys (no plant_params)")
    return pp
