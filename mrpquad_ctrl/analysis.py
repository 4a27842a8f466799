"""Trim, linearization and loop-at-a-time stability margins of the closed loop at hover.

Workflow (every step returns plain numbers in dataclasses; :meth:`HoverAnalysis.to_dict`
gives a JSON-ready dictionary)::

    cl = hover_closed_loop(position, yaw, climb_rate, params, plant)   # plant + ctrl + ref
    trim = trim_hover(cl)                       # ct.find_operating_point, residual < 1e-9
    lin = linearize_closed_loop(cl, trim)       # ct.linearize(copy_names=True), 13 states
    poles = pole_table(lin.A, trim)             # value, damping, w_n, dynamics it belongs to
    model = loop_model(cl, trim)                # plant P (12 minimal states) and gain K
    m = loop_margins(input_loop(model, "T"))    # GM/PM (all crossings), disk, delay, |S|, |T|
    res = analyze_hover(...)                    # all of the above, continuous and 100 Hz

Conventions
-----------
*Operating point.* Hover at ``position`` with reference yaw ``yaw`` and, optionally, a
constant climb rate. With a climb rate the reference moves (p_d = position + c t e3); the
tracking-error dynamics are still time invariant, so the trim is an equilibrium *in error
coordinates*: states with ``x' = (0, 0, c, 0, ...)`` (the position moves with the
reference, everything else is constant), found at t = 0 with the ``derivs`` argument of
``ct.find_operating_point``, and the linearization is taken at t = 0. The law has no
integral action: if the plant's mass differs from the controller's, the trim has a steady
altitude offset ``sigma_p(k_p dz) = g (1 - m_plant / m_ctrl)``, which exists only for
``|m_plant / m_ctrl - 1| < M_p / g`` (about 10 % with the paper's M_p = 1); outside that band
there is no hover equilibrium at all and :func:`trim_hover` raises :class:`TrimError`.

*States.* The plant carries the attitude as a 4-parameter quaternion, so its linearization
has 13 states. The analysis changes coordinates to ``(p, v, theta, w, n)`` with
``q = (1 + n) q0 ⊗ exp(theta / 2)``: ``theta`` is the small body-frame rotation vector and
``n`` the change of the quaternion's norm. ``n`` obeys ``n' = -2 k_norm n`` exactly and feeds
nothing (the plant outputs and the rotation use ``q / |q|``), so one closed-loop pole sits at
``-2 k_norm``: an artifact of the plant's norm stabiliser, unobservable from the rotation and
from every output. The loop models drop it and use the 12 minimal states.

*Loop breaking.* The controller is static: linearized it is a gain ``u = K y`` (4 x 12) from
the minimal measurement ``y = (p, v, theta, w)`` to ``u = (T, tau)``, and the closed loop is
``A_cl = A + B K C`` (positive feedback in these matrices). Breaking channel ``i`` at the plant
input (others closed) gives ``L_i(s) = -K_i C (sI - A - B_{-i} K_{-i} C)^{-1} B_i``; at the
plant output ``L_j(s) = -C_j (sI - A - B K_{:,-j} C_{-j})^{-1} B K_{:,j}``. The minus sign
makes ``L`` the loop transfer function of python-control's *negative*-feedback convention:
the closed loop is ``feedback(L, 1)`` with characteristic equation ``1 + L = 0``, which is the
convention of ``ct.stability_margins`` and ``ct.disk_margins``. Attitude measurements are
broken in ``theta`` (the body-frame rotation vector of the measured attitude: the controller
receives ``q0 ⊗ exp(theta / 2)``), rates in body axes, position and velocity in inertial axes.

*Margins.* Gain margins are reported in dB for every phase crossover (positive: the gain may
grow by that much; negative: it may shrink by that much); ``gm_db`` is the crossing nearest to
0 dB; crossings of open-loop integrators at w -> 0 are dropped. ``pm_deg`` is the phase
margin of smallest magnitude over all gain crossovers (python-control's value, wrapped to
(-180, 180]; a negative value on a stable loop means a phase *lead* destabilises, as on the
velocity and rate loops whose low-frequency crossover has phase +90 deg). The time-delay
margin is ``min_i (PM_i mod 360) / w_i`` over the gain crossovers (radians over rad/s).
Disk margins are the balanced ones (skew 0) of ``ct.disk_margins``; the multi-loop disk
margin perturbs all channels of a break point at once (mu upper bound, needs slycot; the
channels are first split into their coupled groups, see :func:`multiloop_disk_margin`).

*Sampled data.* The controller runs at ``dt`` (default 0.01 s) behind a zero-order hold.
Because it has no states, the sampled loop is the ZOH discretisation of the 12-state plant
closed with the same gain ``K``; an optional one-sample computational delay adds ``z^-1`` on
every plant input. Discrete margins use the same conventions (frequencies in rad/s, delay
margin in s, also given in samples). The discrete delay margin is the phase-based one of
``L(e^{jw dt}) e^{-jw tau}``: exact for whole-sample delays ``z^-k``; an extra *fractional*
continuous delay in the sampled-data loop is not ``e^{-jw tau}`` on the discrete response (the
ZOH output shifts within a sample), so its true margin differs slightly (at hover 0.7 %
larger on tau[0], the reported value being the smaller). The phase crossover at the Nyquist
frequency (``z = -1``, real ``L``) is part of the discrete gain margins.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import control as ct
import numpy as np
from scipy.optimize import minimize_scalar

from .errors import MRPQuadError
from .iosys import DISTURBANCE_NAMES, ClosedLoop, closed_loop_iosys
from .law import control_law_fast
from .params import ControllerParams
from .signals import INPUT_NAMES, N_STATE, STATE_SLICE
from .trajectory import Hover, yaw_quaternion

__all__ = [
    "INPUT_CHANNELS",
    "OUTPUT_CHANNELS",
    "DiskMargin",
    "HoverAnalysis",
    "LoopMargins",
    "LoopModel",
    "Pole",
    "SampledAnalysis",
    "SweepPoint",
    "Trim",
    "TrimError",
    "add_linearize_parser",
    "all_loop_margins",
    "analyze_hover",
    "closed_loop_jacobian",
    "coordinate_map",
    "discretize_loop_model",
    "hover_closed_loop",
    "input_loop",
    "input_loop_mimo",
    "linearize_closed_loop",
    "loop_components",
    "loop_margins",
    "loop_model",
    "multiloop_disk_margin",
    "output_loop",
    "output_loop_mimo",
    "pole_table",
    "run_linearize",
    "sensitivity_sweeps",
    "sweep",
    "trim_hover",
    "unwarp",
    "wplane",
]

#: Break points at the plant input (controller outputs).
INPUT_CHANNELS: tuple[str, ...] = tuple(INPUT_NAMES)
#: Break points at the plant output (minimal measurement coordinates).
OUTPUT_CHANNELS: tuple[str, ...] = tuple(
    f"{b}[{i}]" for b in ("p", "v", "theta", "w") for i in range(3))
#: Minimal state / measurement coordinates, in order.
MINIMAL_STATES: tuple[str, ...] = OUTPUT_CHANNELS
#: Coordinates of the 13-state plant after :func:`coordinate_map`.
STATE_COORDS: tuple[str, ...] = (*MINIMAL_STATES, "n")

#: Pole groups (state coordinates of each), used by :func:`pole_table`.
POLE_GROUPS: dict[str, tuple[int, ...]] = {
    "translation_x": (0, 3), "translation_y": (1, 4), "translation_z": (2, 5),
    "roll_pitch": (6, 7, 9, 10), "yaw": (8, 11), "norm": (12,),
}
_GROUP_LABEL = {
    "translational": "translational saturated PD",
    "roll_pitch": "attitude backstepping, roll/pitch (MRP/rate)",
    "yaw": "attitude backstepping, yaw (MRP/rate)",
    "norm": "quaternion-norm mode (artifact of the 4-parameter attitude state)",
}

#: Default frequency grid of the continuous analysis (rad/s).
DEFAULT_OMEGA = np.logspace(-3, 4, 1401)
#: Trim residual accepted by :func:`trim_hover` (max-norm of the error-coordinate derivative).
TRIM_TOL = 1e-9


class TrimError(MRPQuadError):
    """No hover equilibrium was found (or it does not exist)."""


# ------------------------------------------------------------------------------------------
# Small helpers
# ------------------------------------------------------------------------------------------


def _qleft(a: np.ndarray) -> np.ndarray:
    """Matrix Q(a) with ``a ⊗ b = Q(a) b`` (Hamilton, scalar first)."""
    a0, a1, a2, a3 = a
    return np.array([[a0, -a1, -a2, -a3],
                     [a1, a0, -a3, a2],
                     [a2, a3, a0, -a1],
                     [a3, -a2, a1, a0]])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _qleft(a) @ b


def _qexp_half(theta: np.ndarray) -> np.ndarray:
    """``exp(theta / 2)``: unit quaternion of the rotation vector ``theta``."""
    ang = float(np.linalg.norm(theta))
    if ang < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(0.5 * ang)], math.sin(0.5 * ang) * theta / ang])


def _finite_or_none(x: Any) -> float | None:
    """JSON number: a finite float, or None for inf / NaN / missing."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _jsonable(obj: Any) -> Any:
    """Recursively convert numpy / dataclass values into JSON-valid Python values."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite_or_none(obj)
    if isinstance(obj, complex):
        return [_finite_or_none(obj.real), _finite_or_none(obj.imag)]
    return obj


def _richardson_jacobian(f, x0: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Jacobian of ``f`` at ``x0``: central differences, one Richardson step (error O(h^4))."""
    x0 = np.asarray(x0, dtype=float)
    f0 = np.asarray(f(x0), dtype=float)
    J = np.empty((f0.size, x0.size))
    for k in range(x0.size):
        e = np.zeros_like(x0)
        e[k] = h[k]
        d1 = (f(x0 + e) - f(x0 - e)) / (2.0 * h[k])
        d2 = (f(x0 + 0.5 * e) - f(x0 - 0.5 * e)) / h[k]
        J[:, k] = (4.0 * d2 - d1) / 3.0
    return J


# ------------------------------------------------------------------------------------------
# Closed loop and trim
# ------------------------------------------------------------------------------------------


def hover_closed_loop(position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
                      params: ControllerParams | None = None,
                      plant: ct.NonlinearIOSystem | None = None,
                      mrp_set: int = 1) -> ClosedLoop:
    """The closed loop plant + controller + :class:`~mrpquad_ctrl.trajectory.Hover` reference.

    Parameters
    ----------
    position : sequence of 3 floats
        Hover point at t = 0 (m, inertial, z up).
    yaw : float
        Reference yaw (rad).
    climb_rate : float
        Constant vertical reference velocity (m/s).
    params : ControllerParams, optional
        Controller gains and model (paper defaults).
    plant : control.NonlinearIOSystem, optional
        Plant with inputs ``T, tau[0..2]`` and states/outputs ``p, v, q, w`` (default
        :func:`mrpquad_models.quadrotor_iosys` with the paper's mass and inertia). Its
        parameters are independent of ``params``.
    mrp_set : {+1, -1, 0}
        MRP set of the controller (the trim lies deep inside the flow set; +1 is the set the
        hybrid controller uses there).
    """
    prm = params or ControllerParams()
    traj = Hover(position, yaw, climb_rate, M_p=prm.M_p, M_v=prm.M_v, g=prm.g)
    return closed_loop_iosys(traj, prm, plant=plant, mrp_set=mrp_set)


@dataclass(frozen=True, eq=False)
class Trim:
    """A hover trim of the closed loop (equilibrium of the tracking-error dynamics).

    Attributes
    ----------
    states : ndarray, shape (13,)
        Plant state ``p, v, q, w`` at t = 0.
    controls : ndarray, shape (4,)
        ``T`` (N), ``tau[0..2]`` (N m) commanded at the trim.
    derivs : ndarray, shape (13,)
        ``x'`` the trim must have (zero, or the climb rate in ``p[2]'``).
    residual : float
        ``max |f(0, x, 0) - derivs|`` evaluated on the interconnected system.
    position_offset : ndarray, shape (3,)
        ``p - p_d(0)`` (non-zero with a plant/controller mass mismatch).
    tilt_deg, yaw_deg : float
        Tilt of the body z axis and yaw (deg) of the trim attitude.
    position, yaw, climb_rate : operating point requested.
    nfev : int
        Right-hand-side evaluations of the root finder.
    """

    states: np.ndarray
    controls: np.ndarray
    derivs: np.ndarray
    residual: float
    position_offset: np.ndarray
    tilt_deg: float
    yaw_deg: float
    position: tuple[float, float, float]
    yaw: float
    climb_rate: float
    nfev: int
    message: str

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        x = self.states
        return _jsonable({
            "position": list(self.position), "yaw": self.yaw, "climb_rate": self.climb_rate,
            "t": 0.0,
            "state": {k: x[sl] for k, sl in STATE_SLICE.items()},
            "controls": dict(zip(INPUT_CHANNELS, self.controls)),
            "derivs": self.derivs, "residual": self.residual,
            "position_offset": self.position_offset, "tilt_deg": self.tilt_deg,
            "yaw_deg": self.yaw_deg, "nfev": self.nfev, "message": self.message,
        })


def _plant_mass_ratio(cl: ClosedLoop) -> float | None:
    pp = getattr(cl.plant, "plant_params", None)
    return None if pp is None else pp.m / cl.params.m


def trim_hover(cl: ClosedLoop, x_guess=None, tol: float = TRIM_TOL) -> Trim:
    """Trim the closed loop at its hover reference with ``ct.find_operating_point``.

    Parameters
    ----------
    cl : ClosedLoop
        From :func:`hover_closed_loop` (its trajectory must be a ``Hover``).
    x_guess : array_like, shape (13,), optional
        Initial guess (default: on the reference, level, at rest relative to it).
    tol : float
        Accepted residual (max-norm of ``x' - derivs``).

    Raises
    ------
    TrimError
        If the root finder fails (python-control returns ``None`` states then, without
        raising) or the residual exceeds ``tol``. With a plant whose mass is outside
        ``m_ctrl (1 +- M_p / g)`` no hover equilibrium exists; the message says so.
    """
    traj = cl.trajectory
    if not isinstance(traj, Hover):
        raise TypeError(f"trim_hover needs a Hover reference, got {type(traj).__name__}")
    pd = np.asarray(traj.position, dtype=float)
    c = traj.climb_rate
    if x_guess is None:
        x_guess = np.concatenate([pd, [0.0, 0.0, c], yaw_quaternion(traj.yaw), np.zeros(3)])
    x_guess = np.asarray(x_guess, dtype=float)
    dx0 = np.zeros(N_STATE)
    dx0[2] = c  # the trim moves with the reference (error coordinates are at rest)
    u0 = np.zeros(len(DISTURBANCE_NAMES))
    with warnings.catch_warnings():
        # python-control 0.10.2 counts every output as a constraint in this warning even
        # though no output is constrained (y0 is None): 13 derivatives for 13 states is square.
        warnings.filterwarnings("ignore", message="number of constraints")
        op = ct.find_operating_point(
            cl.sys, x_guess, u0, input_indices=list(range(u0.size)), derivs=dx0,
            return_result=True, root_kwargs={"tol": 1e-14})
    res = op.result

    def _fail(why: str) -> TrimError:
        pos = ", ".join(f"{v:g}" for v in pd)
        msg = f"hover trim failed at position ({pos}), yaw {traj.yaw:g}, climb rate {c:g}: "
        msg += why
        ratio = _plant_mass_ratio(cl)
        prm = cl.params
        bound = prm.M_p / prm.g
        if ratio is not None and abs(ratio - 1.0) >= bound:
            msg += (f"; no hover equilibrium exists: plant/controller mass ratio {ratio:.4g} is "
                    f"outside 1 +- M_p/g = 1 +- {bound:.4g} (the law has no integral action and "
                    f"|sigma_p| < M_p bounds the thrust correction)")
        return TrimError(msg)

    if op.states is None or not res.success:
        raise _fail(f"root finder did not converge ({' '.join(str(res.message).split())})")
    x = np.asarray(op.states, dtype=float).copy()
    if not np.all(np.isfinite(x)):
        raise _fail("non-finite trim state")
    x[6:10] /= np.linalg.norm(x[6:10])
    f = np.asarray(cl.sys.dynamics(0.0, x, u0), dtype=float)
    resid = float(np.max(np.abs(f - dx0)))
    if not resid < tol:
        raise _fail(f"residual {resid:.3g} >= {tol:g}")
    y = np.asarray(cl.sys.output(0.0, x, u0), dtype=float)
    q = x[6:10]
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)))))
    yaw_deg = math.degrees(math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]),
                                      1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2)))
    return Trim(states=x, controls=y[N_STATE:N_STATE + 4], derivs=dx0, residual=resid,
                position_offset=x[0:3] - traj.sample(0.0)[0:3], tilt_deg=tilt,
                yaw_deg=yaw_deg, position=tuple(float(v) for v in pd), yaw=float(traj.yaw),
                climb_rate=float(c), nfev=int(getattr(res, "nfev", -1)),
                message=str(res.message))


# ------------------------------------------------------------------------------------------
# Linearization and the independent Jacobian
# ------------------------------------------------------------------------------------------


def linearize_closed_loop(cl: ClosedLoop, trim: Trim, eps: float = 1e-7) -> ct.StateSpace:
    """``ct.linearize`` of the closed loop at the trim (t = 0, ``copy_names=True``).

    Inputs ``dT, dtau[0..2]``, outputs ``p, v, q, w, T, tau``, 13 plant states. ``eps`` is
    python-control's forward-difference step (1e-7 instead of the default 1e-6 halves the
    truncation error on the poles; round-off is still ~1e-9 relative).
    """
    return ct.linearize(cl.sys, trim.states, np.zeros(len(DISTURBANCE_NAMES)), t=0.0,
                        eps=eps, copy_names=True)


def closed_loop_jacobian(cl: ClosedLoop, trim: Trim, h: float = 1e-3) -> np.ndarray:
    """Independent Jacobian of the closed loop (13 x 13), not through python-control.

    The right-hand side is assembled directly: the plant's own update and output functions
    (``plant.updfcn``, ``plant.outfcn``) and :func:`mrpquad_ctrl.law.control_law_fast` on the
    reference sample at t = 0. Differentiated by central differences with one Richardson
    extrapolation (truncation O(h^4); complex steps are impossible through the numba kernels).
    """
    plant, prm = cl.plant, cl.params
    P = prm.as_array()
    h_set = float(cl.sys.params.get("mrp_set", 1)) if cl.sys.params else 1.0
    r0 = cl.trajectory.sample(0.0)
    pparams = plant.params

    def f(x):
        y = np.asarray(plant.outfcn(0.0, x, np.zeros(4), pparams), dtype=float)
        u = control_law_fast(y, r0, h_set, P).flat[:4]
        return np.asarray(plant.updfcn(0.0, x, u, pparams), dtype=float)

    x0 = trim.states
    return _richardson_jacobian(f, x0, h * np.maximum(1.0, np.abs(x0)))


def coordinate_map(q0) -> np.ndarray:
    """Matrix ``M`` (13 x 13) with ``dx = M dz``, ``z = (p, v, theta, w, n)`` at attitude q0.

    ``q = (1 + n) q0 ⊗ exp(theta / 2)`` gives ``dq = n q0 + 0.5 q0 ⊗ (0, dtheta)``.
    Its inverse is ``M^-1 = M^T`` on the quaternion block up to the 1/2 scaling
    (``Q(q0)`` is orthogonal).
    """
    q0 = np.asarray(q0, dtype=float)
    Q = _qleft(q0 / np.linalg.norm(q0))
    M = np.zeros((13, 13))
    M[0:6, 0:6] = np.eye(6)
    M[6:10, 12] = Q[:, 0]
    M[6:10, 6:9] = 0.5 * Q[:, 1:4]
    M[10:13, 9:12] = np.eye(3)
    return M


def _to_coords(A: np.ndarray, q0) -> tuple[np.ndarray, np.ndarray]:
    M = coordinate_map(q0)
    Minv = np.linalg.inv(M)
    return Minv @ A @ M, Minv


# ------------------------------------------------------------------------------------------
# Poles
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pole:
    """One closed-loop pole (continuous time, or the s-plane equivalent of a z-plane pole).

    ``group`` is one of ``translational``, ``roll_pitch``, ``yaw``, ``norm``; ``axis`` names
    the translation axis for translational poles. ``participation`` gives the share of each
    state group (participation factors, summing to 1; invariant to state scaling).
    """

    re: float
    im: float
    damping: float
    wn: float
    group: str
    label: str
    axis: str | None
    participation: dict
    z: tuple[float, float] | None = None

    @property
    def value(self) -> complex:
        return complex(self.re, self.im)

    def to_dict(self) -> dict:
        return _jsonable(asdict(self))


def _participation(A: np.ndarray):
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)  # rows: left eigenvectors with W V = I
    P = np.abs(V * W.T)  # P[k, i] = |r_ki l_ik|
    P = P / P.sum(axis=0, keepdims=True)
    return lam, P


def _classify(pcol: np.ndarray) -> tuple[str, str | None, dict]:
    share = {g: float(pcol[list(ix)].sum()) for g, ix in POLE_GROUPS.items()}
    trans = share["translation_x"] + share["translation_y"] + share["translation_z"]
    big = {"translational": trans, "roll_pitch": share["roll_pitch"], "yaw": share["yaw"],
           "norm": share["norm"]}
    group = max(big, key=big.get)
    axis = None
    if group == "translational":
        axis = max(("x", "y", "z"), key=lambda a: share[f"translation_{a}"])
    return group, axis, share


def pole_table(A: np.ndarray, q0, dt: float | None = None) -> list[Pole]:
    """Poles of a closed-loop state matrix with damping, natural frequency and dynamics.

    Parameters
    ----------
    A : ndarray, shape (13, 13) or (12, 12)
        State matrix on the plant states ``p, v, q, w`` (13; e.g. ``ct.linearize``'s A) or on
        the minimal coordinates ``p, v, theta, w`` (12). For ``dt`` given, a discrete-time
        matrix (z-plane), reported through ``s = ln(z) / dt``.
    q0 : array_like, shape (4,)
        Trim attitude (for the change to ``theta, n`` coordinates).
    dt : float, optional
        Sampling period of a discrete-time ``A``.

    Returns
    -------
    list of Pole
        Sorted by decreasing real part (dominant first; conjugate pairs adjacent).

    Notes
    -----
    Each eigenvalue is assigned to the state group with the largest total participation
    factor ``|r_k l_k|`` (right times left eigenvector entries): translation x/y/z
    ``(p_i, v_i)``, roll/pitch ``(theta_0, theta_1, w_0, w_1)``, yaw ``(theta_2, w_2)``, norm
    ``n``. Participation factors do not depend on the units of the states.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 13:
        lam, P = _participation(_to_coords(A, q0)[0])
    elif n == 12:
        lam, P = _participation(A)
        P = np.vstack([P, np.zeros((1, P.shape[1]))])
    else:
        raise ValueError(f"A must be 13 x 13 or 12 x 12, got {A.shape}")
    poles = []
    for k in range(lam.size):
        z = None
        lk = complex(lam[k])
        if dt is not None:
            z = (lk.real, lk.imag)
            lk = complex(np.log(lk)) / dt if lk != 0 else complex(-np.inf, 0.0)
        wn = abs(lk)
        damping = -lk.real / wn if 0 < wn < math.inf else 1.0
        group, axis, share = _classify(P[:, k])
        label = _GROUP_LABEL[group] + (f" ({axis})" if axis else "")
        poles.append(Pole(re=lk.real, im=lk.imag, damping=damping, wn=wn, group=group,
                          label=label, axis=axis, participation=share, z=z))
    poles.sort(key=lambda p: (-p.re, -abs(p.im), -p.im))
    return poles


# ------------------------------------------------------------------------------------------
# Loop models
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LoopModel:
    """Linear plant (minimal coordinates) and controller gain at a trim.

    Attributes
    ----------
    A, B, C : ndarray
        Plant: 12 states ``p, v, theta, w``, inputs ``T, tau``, outputs the same 12
        coordinates (``C`` is the identity up to differentiation error).
    K : ndarray, shape (4, 12)
        Controller gain ``du = K dy`` (static; the reference is held at its t = 0 sample).
    dt : float or None
        Sampling period (None: continuous time).
    delay : int
        Computational delay in samples (0 or 1; discrete models only).
    n_delay : int
        Extra delay states appended to the plant (4 * delay).
    norm_pole : float
        The dropped quaternion-norm pole (continuous: ``-2 k_norm``; discrete: its z value).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    dt: float | None = None
    delay: int = 0
    norm_pole: float = float("nan")
    norm_coupling: float = 0.0

    @property
    def n_delay(self) -> int:
        return self.A.shape[0] - 12

    @property
    def A_cl(self) -> np.ndarray:
        """Closed-loop state matrix ``A + B K C``."""
        return self.A + self.B @ self.K @ self.C

    def plant(self) -> ct.StateSpace:
        """The plant as a named ``StateSpace`` (``dt`` 0 or the sampling period)."""
        states = list(MINIMAL_STATES) + [f"u_delay[{i}]" for i in range(self.n_delay)]
        return ct.ss(self.A, self.B, self.C, 0.0, dt=0 if self.dt is None else self.dt,
                     inputs=list(INPUT_CHANNELS), outputs=list(OUTPUT_CHANNELS),
                     states=states, name="plant_lin")

    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of :attr:`A_cl` (z-plane for a discrete model)."""
        return np.linalg.eigvals(self.A_cl)


def loop_model(cl: ClosedLoop, trim: Trim, eps: float = 1e-7, h: float = 1e-4) -> LoopModel:
    """Linear plant (``ct.linearize`` of the plant block) and controller gain at a trim.

    The plant's 13 states are mapped to ``(p, v, theta, w, n)`` (:func:`coordinate_map`) and
    the decoupled norm state ``n`` dropped. ``K`` is the Jacobian of the controller block's
    output with respect to the minimal measurement, the attitude perturbed on the unit sphere
    (``q0 ⊗ exp(theta / 2)``), by central differences with a Richardson step.
    """
    x0 = trim.states
    u0 = trim.controls
    plant, ctrl = cl.plant, cl.ctrl
    P = ct.linearize(plant, x0, u0, t=0.0, eps=eps)
    q0 = x0[6:10]
    M = coordinate_map(q0)
    Minv = np.linalg.inv(M)
    Az = Minv @ P.A @ M
    Bz = Minv @ P.B
    # output map: p, v, theta = 2 vec(q0* ⊗ dq_out), w
    Ny = np.zeros((12, 13))
    Ny[0:6, 0:6] = np.eye(6)
    Ny[6:9, 6:10] = 2.0 * _qleft(q0).T[1:4]
    Ny[9:12, 10:13] = np.eye(3)
    Cz = Ny @ P.C @ M
    coupling = float(max(np.abs(Az[12, :12]).max(), np.abs(Az[:12, 12]).max(),
                         np.abs(Bz[12]).max(), np.abs(Cz[:, 12]).max()))
    r0 = cl.trajectory.sample(0.0)
    h_set = float(cl.sys.params.get("mrp_set", 1)) if cl.sys.params else 1.0
    cparams = {"mrp_set": h_set}
    y0 = np.asarray(plant.outfcn(0.0, x0, u0, plant.params), dtype=float)

    def ctrl_out(z):
        y = y0.copy()
        y[0:6] += z[0:6]
        y[6:10] = _qmul(y0[6:10], _qexp_half(z[6:9]))
        y[10:13] += z[9:12]
        return np.asarray(ctrl.outfcn(0.0, None, np.concatenate([y, r0]), cparams))[:4]

    K = _richardson_jacobian(ctrl_out, np.zeros(12), h * np.maximum(1.0, np.r_[
        np.abs(y0[0:6]), np.ones(3), np.abs(y0[10:13])]))
    return LoopModel(A=Az[:12, :12], B=Bz[:12], C=Cz[:, :12], K=K,
                     norm_pole=float(Az[12, 12]), norm_coupling=coupling)


def discretize_loop_model(model: LoopModel, dt: float = 0.01, delay: int = 0) -> LoopModel:
    """ZOH discretisation of the plant (the static controller is unchanged).

    ``delay = 1`` appends a one-sample computational delay on every plant input
    (``u_plant[k] = u[k - 1]``, 4 extra states).
    """
    if model.dt is not None:
        raise ValueError("model is already discrete")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if delay not in (0, 1):
        raise ValueError(f"delay must be 0 or 1 sample, got {delay!r}")
    sysd = ct.c2d(ct.ss(model.A, model.B, model.C, 0.0), dt, method="zoh")
    Ad, Bd, Cd = np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C)
    if delay:
        n, m = Ad.shape[0], Bd.shape[1]
        A2 = np.zeros((n + m, n + m))
        A2[:n, :n] = Ad
        A2[:n, n:] = Bd
        B2 = np.zeros((n + m, m))
        B2[n:] = np.eye(m)
        C2 = np.hstack([Cd, np.zeros((Cd.shape[0], m))])
        Ad, Bd, Cd = A2, B2, C2
    return LoopModel(A=Ad, B=Bd, C=Cd, K=model.K, dt=float(dt), delay=int(delay),
                     norm_pole=math.exp(model.norm_pole * dt),
                     norm_coupling=model.norm_coupling)


def _ss(model: LoopModel, A, B, C, D, name: str, inputs, outputs) -> ct.StateSpace:
    return ct.ss(A, B, C, D, dt=0 if model.dt is None else model.dt, name=name,
                 inputs=inputs, outputs=outputs)


def input_loop(model: LoopModel, channel: str) -> ct.StateSpace:
    """Loop transfer function broken at plant input ``channel`` (others closed).

    ``L_i = -K_i C (sI - A - B_{-i} K_{-i} C)^{-1} B_i`` (negative-feedback convention:
    ``feedback(L_i, 1)`` is the closed loop). For a discrete model, the break is at the
    controller output (before the computational delay, if any).
    """
    i = INPUT_CHANNELS.index(channel)
    others = [k for k in range(4) if k != i]
    A = model.A + model.B[:, others] @ model.K[others] @ model.C
    return _ss(model, A, model.B[:, [i]], -model.K[[i]] @ model.C, 0.0, f"L_in_{channel}",
               [f"{channel}_in"], [f"{channel}_ctrl"])


def output_loop(model: LoopModel, channel: str) -> ct.StateSpace:
    """Loop transfer function broken at plant output ``channel`` (others closed).

    ``L_j = -C_j (sI - A - B K_{:,-j} C_{-j})^{-1} B K_{:,j}``.
    """
    j = OUTPUT_CHANNELS.index(channel)
    others = [k for k in range(12) if k != j]
    A = model.A + model.B @ model.K[:, others] @ model.C[others]
    return _ss(model, A, model.B @ model.K[:, [j]], -model.C[[j]], 0.0, f"L_out_{channel}",
               [f"{channel}_meas"], [f"{channel}_plant"])


def input_loop_mimo(model: LoopModel) -> ct.StateSpace:
    """All four plant-input loops broken at once: ``L = -K C (sI - A)^{-1} B`` (4 x 4)."""
    return _ss(model, model.A, model.B, -model.K @ model.C, np.zeros((4, 4)), "L_in",
               [f"{c}_in" for c in INPUT_CHANNELS], [f"{c}_ctrl" for c in INPUT_CHANNELS])


def output_loop_mimo(model: LoopModel) -> ct.StateSpace:
    """All twelve plant-output loops broken at once: ``L = -C (sI - A)^{-1} B K`` (12 x 12)."""
    return _ss(model, model.A, model.B @ model.K, -model.C, np.zeros((12, 12)), "L_out",
               [f"{c}_meas" for c in OUTPUT_CHANNELS], [f"{c}_plant" for c in OUTPUT_CHANNELS])


# ------------------------------------------------------------------------------------------
# Margins
# ------------------------------------------------------------------------------------------


def _freqresp_siso(L: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """``L(jw)`` (or ``L(e^{jw dt})``) of a SISO state-space system, directly from A, B, C, D.

    One batched linear solve per frequency: the open loops contain Jordan blocks (double
    integrators of the broken translational loops), so a modal (eigenvector) evaluation is
    ill-conditioned and is not used.
    """
    A, B, C, D = (np.asarray(M, dtype=complex) for M in (L.A, L.B, L.C, L.D))
    omega = np.asarray(omega, dtype=float)
    s = np.exp(1j * omega * L.dt) if L.isdtime(strict=True) else 1j * omega
    n = A.shape[0]
    if n == 0:
        return np.full(s.shape, D[0, 0])
    M = s[:, None, None] * np.eye(n) - A
    X = np.linalg.solve(M, np.broadcast_to(B, (s.size, *B.shape)))
    return (C @ X)[:, 0, 0] + D[0, 0]


def wplane(L: ct.StateSpace) -> ct.StateSpace:
    """Continuous w-plane equivalent of a discrete loop (inverse Tustin map, exact).

    With ``z = (1 + s dt/2) / (1 - s dt/2)`` the unit circle maps onto the imaginary axis and
    ``L_w(j w_w) = L(e^{j w dt})`` exactly, with ``w_w = (2 / dt) tan(w dt / 2)``: gains and
    phases at corresponding frequencies are identical, so crossings (and margins) of the
    discrete loop are those of ``L_w`` with the frequencies mapped back by
    :func:`unwarp`. (python-control 0.10.2's ``stability_margins`` on the discrete 12-state
    loops themselves returns spurious crossings -- the z-domain polynomials with poles
    clustered at z = 1 are ill-conditioned -- while the w-plane system is well conditioned.)
    Requires no pole at ``z = -1``.
    """
    dt = float(L.dt)
    Ad, Bd, Cd, Dd = (np.asarray(M, dtype=float) for M in (L.A, L.B, L.C, L.D))
    n = Ad.shape[0]
    E = np.linalg.inv(np.eye(n) + Ad)
    Ac = (2.0 / dt) * (Ad - np.eye(n)) @ E
    Cc = (4.0 / dt) * Cd @ E @ E
    Dc = Dd - Cd @ E @ Bd
    return ct.ss(Ac, Bd, Cc, Dc, inputs=L.input_labels, outputs=L.output_labels,
                 name=f"{L.name}_w")


def unwarp(omega_w, dt: float):
    """Map w-plane frequencies back to the discrete loop's frequencies (rad/s)."""
    return (2.0 / dt) * np.arctan(np.asarray(omega_w, dtype=float) * dt / 2.0)


def _omega_grid(dt: float | None, omega=None) -> np.ndarray:
    if omega is not None:
        return np.asarray(omega, dtype=float)
    if dt is None:
        return DEFAULT_OMEGA
    # up to and including the Nyquist frequency (z = -1), where L is real
    return np.append(np.logspace(-3, math.log10(0.999 * math.pi / dt), 1201), math.pi / dt)


@dataclass(frozen=True)
class DiskMargin:
    """Balanced (skew 0) disk margin: ``alpha``, gain margin (dB), phase margin (deg), at w."""

    alpha: float
    gm_db: float
    pm_deg: float
    omega: float

    def to_dict(self) -> dict:
        return _jsonable(asdict(self))


def _disk_result(alpha: float, dgm: float, dpm: float, omega: float) -> DiskMargin:
    # alpha >= 2: the disk contains every gain in (0, inf); python-control's formula
    # (1 + alpha/2) / (1 - alpha/2) then returns a huge or negative number instead of inf.
    gm_db = math.inf if alpha >= 2.0 * (1.0 - 1e-9) else float(dgm)
    return DiskMargin(float(alpha), gm_db, float(dpm), float(omega))


def _disk(L: ct.StateSpace, omega: np.ndarray) -> DiskMargin:
    """``ct.disk_margins`` on a grid, refined on a fine local grid around the minimum."""
    DM, DGM, DPM = ct.disk_margins(L, omega, skew=0.0, returnall=True)
    k = int(np.argmin(DM))
    lo = omega[max(k - 1, 0)]
    hi = omega[min(k + 1, omega.size - 1)]
    fine = np.geomspace(lo, hi, 41) if lo > 0 else np.linspace(lo, hi, 41)
    DMf, DGMf, DPMf = ct.disk_margins(L, fine, skew=0.0, returnall=True)
    j = int(np.argmin(DMf))
    if DMf[j] < DM[k]:
        return _disk_result(DMf[j], DGMf[j], DPMf[j], fine[j])
    return _disk_result(DM[k], DGM[k], DPM[k], omega[k])


def _freqresp_mimo(L: ct.StateSpace, omega: np.ndarray) -> np.ndarray:
    """``L(jw)`` (or ``L(e^{jw dt})``), shape (n_omega, p, m), from A, B, C, D."""
    A, B, C, D = (np.asarray(M, dtype=complex) for M in (L.A, L.B, L.C, L.D))
    s = np.exp(1j * omega * L.dt) if L.isdtime(strict=True) else 1j * np.asarray(omega)
    M = s[:, None, None] * np.eye(A.shape[0]) - A
    return C @ np.linalg.solve(M, np.broadcast_to(B, (s.size, *B.shape))) + D


def loop_components(L: ct.StateSpace, omega=None, rtol: float = 1e-9) -> list[list[int]]:
    """Channels of a square MIMO loop grouped into strongly connected (coupled) components.

    Entry ``(i, j)`` couples channel j into channel i when ``|L_ij(jw)|`` exceeds ``rtol``
    times the largest entry at some probe frequency. After permuting the channels by
    component, ``L`` (and ``S = (I + L)^-1``) is block triangular, so the structured singular
    value of ``S - I/2`` over diagonal perturbations is the largest over the diagonal blocks,
    and the multi-loop disk margin is the smallest over the components.
    """
    from scipy.sparse.csgraph import connected_components

    dt = L.dt if L.isdtime(strict=True) else None
    probe = np.asarray(omega, dtype=float) if omega is not None else (
        np.geomspace(1e-2, 0.9 * math.pi / dt, 9) if dt else np.geomspace(1e-2, 1e3, 9))
    G = np.abs(_freqresp_mimo(L, probe))
    pattern = (G > rtol * G.max(axis=(1, 2), keepdims=True)).any(axis=0)
    ncomp, lab = connected_components(pattern, directed=True, connection="strong")
    return [[int(i) for i in np.flatnonzero(lab == c)] for c in range(ncomp)]


def multiloop_disk_margin(L: ct.StateSpace, omega=None) -> DiskMargin:
    """Multi-loop disk margin of a MIMO loop (independent complex perturbation per channel).

    ``ct.disk_margins`` (slycot ``ab13md``, mu upper bound) on each strongly coupled group of
    channels (:func:`loop_components`); the result is the smallest. Splitting is exact (see
    :func:`loop_components`) and necessary: ``ab13md`` does not return on a reducible
    matrix such as ``S - I/2`` of the 12 decoupled-by-axis output loops at hover (its D scaling
    runs off to infinity; observed with slycot 0.6 / python-control 0.10.2).
    """
    om = _omega_grid(L.dt if L.isdtime(strict=True) else None, omega)
    best = None
    for comp in loop_components(L):
        sub = L[comp, comp] if len(comp) < L.ninputs else L
        dm = _disk(sub, om)
        if best is None or dm.alpha < best.alpha:
            best = dm
    return best


def _refine_peak(fun, omega: np.ndarray, vals: np.ndarray) -> tuple[float, float]:
    k = int(np.argmax(vals))
    lo, hi = omega[max(k - 1, 0)], omega[min(k + 1, omega.size - 1)]
    if lo <= 0 or hi <= lo:
        return float(vals[k]), float(omega[k])
    r = minimize_scalar(lambda lw: -fun(math.exp(lw)), bounds=(math.log(lo), math.log(hi)),
                        method="bounded", options={"xatol": 1e-10})
    if -r.fun > vals[k]:
        return float(-r.fun), float(math.exp(r.x))
    return float(vals[k]), float(omega[k])


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one broken loop (see the module notes for conventions).

    Infinite or undefined values are ``inf`` / ``nan`` here and ``null`` in :meth:`to_dict`.

    Attributes
    ----------
    channel, location : str
        Break point (``"T"``, ``"tau[0]"``, ..., ``"theta[1]"``) and ``"input"``/``"output"``.
    dt : float or None
        Sampling period (None: continuous).
    gm_db : float
        Gain margin (dB) of the phase crossover nearest to 0 dB (signed; inf if none).
    gm_up_db, gm_down_db : float
        Smallest upward (> 0 dB) and downward (< 0 dB, reported as a negative number) margins.
    wpc : float
        Phase-crossover frequency of ``gm_db`` (rad/s).
    pm_deg, wgc : float
        Phase margin (deg, wrapped to (-180, 180]) of smallest magnitude over the gain
        crossovers, and its frequency; negative means a phase lead of that size destabilises.
    delay_margin_s, delay_margin_omega : float
        Time-delay margin ``min (PM mod 360) / w_c`` and the crossover that sets it.
    delay_margin_samples : float or None
        Delay margin in samples (discrete loops).
    gain_crossovers : list of dict
        Every gain crossover: ``omega``, ``pm_deg``, ``delay_margin_s``.
    phase_crossovers : list of dict
        Every phase crossover: ``omega``, ``gm_db``.
    stability_margin, wms : float
        ``min |1 + L|`` and its frequency (python-control's "stability margin").
    disk : DiskMargin
        Balanced disk margin (``disk_gm_db``, ``disk_pm_deg`` properties).
    peak_S, peak_S_omega, peak_T, peak_T_omega : float
        ``max |1 / (1 + L)|``, ``max |L / (1 + L)|`` on the frequency grid (refined).
    closed_loop_stable : bool
        Closing the loop with unity negative feedback is stable.
    """

    channel: str
    location: str
    dt: float | None
    gm_db: float
    gm_up_db: float
    gm_down_db: float
    wpc: float
    pm_deg: float
    wgc: float
    delay_margin_s: float
    delay_margin_omega: float
    delay_margin_samples: float | None
    gain_crossovers: list = field(default_factory=list)
    phase_crossovers: list = field(default_factory=list)
    stability_margin: float = float("nan")
    wms: float = float("nan")
    disk: DiskMargin | None = None
    peak_S: float = float("nan")
    peak_S_omega: float = float("nan")
    peak_T: float = float("nan")
    peak_T_omega: float = float("nan")
    closed_loop_stable: bool = True

    @property
    def disk_gm_db(self) -> float:
        return self.disk.gm_db if self.disk else float("nan")

    @property
    def disk_pm_deg(self) -> float:
        return self.disk.pm_deg if self.disk else float("nan")

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("disk")
        d["disk_alpha"] = self.disk.alpha if self.disk else None
        d["disk_gm_db"] = self.disk_gm_db
        d["disk_pm_deg"] = self.disk_pm_deg
        d["disk_omega"] = self.disk.omega if self.disk else None
        return _jsonable(d)


def _is_stable(A: np.ndarray, discrete: bool) -> bool:
    lam = np.linalg.eigvals(A) if A.size else np.zeros(0)
    return bool(np.all(np.abs(lam) < 1.0)) if discrete else bool(np.all(lam.real < 0.0))


#: Phase crossovers below this frequency (rad/s) with |L| above :data:`_INTEGRATOR_GAIN` (or
#: below its inverse) are the w -> 0 limit of open-loop integrators (or of zeros at s = 0 on
#: the velocity/rate loops), where the phase of L(0) is numerically +-180 deg, not margins.
_INTEGRATOR_OMEGA = 1e-6
_INTEGRATOR_GAIN = 1e6


def _nyquist_crossing(L: ct.StateSpace) -> float | None:
    """Gain margin (ratio) of a discrete loop's phase crossover at the Nyquist frequency.

    ``L(-1)`` is real; when it is negative the Nyquist curve ends on the negative real axis
    at ``w = pi / dt`` and a gain of ``1 / |L(-1)|`` puts a closed-loop pole at ``z = -1``.
    That crossing corresponds to ``w_w = inf`` in the w-plane, where ``ct.stability_margins``
    does not look, so it is added here. ``|L(-1)|`` below ``1 / _INTEGRATOR_GAIN`` is a ZOH
    sampling zero at ``z = -1`` (e.g. of a double integrator) up to round-off and is dropped.
    """
    v = complex(_freqresp_siso(L, np.array([math.pi / float(L.dt)]))[0])
    if not (v.real < 0.0 and abs(v.imag) <= 1e-8 * abs(v)):
        return None
    gm = -1.0 / v.real
    return gm if gm < _INTEGRATOR_GAIN else None


def _crossings(L: ct.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          np.ndarray, np.ndarray]:
    """Every crossing of ``ct.stability_margins(returnall=True)``; discrete via :func:`wplane`.

    For a discrete loop the phase crossover at the Nyquist frequency (``z = -1``, the
    w-plane's ``w = inf``) is added (:func:`_nyquist_crossing`).
    """
    discrete = L.isdtime(strict=True)
    Lc = wplane(L) if discrete else L
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        # python-control compares NaN responses of its polynomial roots (harmless here)
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, pm, sm, wpc, wgc, wms = ct.stability_margins(Lc, returnall=True)
    gm, pm, sm, wpc, wgc, wms = (np.atleast_1d(np.asarray(a, dtype=float))
                                 for a in (gm, pm, sm, wpc, wgc, wms))
    if discrete:
        wpc, wgc, wms = (unwarp(w, float(L.dt)) for w in (wpc, wgc, wms))
        w_ny = math.pi / float(L.dt)
        g_ny = _nyquist_crossing(L)
        if g_ny is not None and not np.any(np.abs(wpc - w_ny) <= 1e-9 * w_ny):
            gm, wpc = np.append(gm, g_ny), np.append(wpc, w_ny)
    return gm, pm, sm, wpc, wgc, wms


def loop_margins(L: ct.StateSpace, channel: str = "", location: str = "",
                 omega=None) -> LoopMargins:
    """Gain, phase, disk and time-delay margins and |S|, |T| peaks of a SISO loop.

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer function in the negative-feedback convention (closed loop
        ``feedback(L, 1)``), continuous or discrete.
    channel, location : str
        Labels stored in the result.
    omega : array_like, optional
        Frequency grid (rad/s) for the disk margin and the |S|, |T| peaks.

    Returns
    -------
    LoopMargins

    Notes
    -----
    Crossings come from ``ct.stability_margins(L, returnall=True)``; for a discrete loop from
    the exact w-plane equivalent (:func:`wplane`), frequencies mapped back. Phase margins are
    python-control's, wrapped to (-180, 180]; ``pm_deg`` is the one with the smallest
    magnitude (negative: a phase *lead* of that size destabilises; a pure delay only adds
    lag, so the delay margin uses ``PM mod 360``). Phase crossovers of open-loop integrators
    at w -> 0 are dropped (see :data:`_INTEGRATOR_OMEGA`). The balanced disk margin is
    ``ct.disk_margins(L, omega, skew=0)``, minimised over the grid and refined locally.
    """
    discrete = L.isdtime(strict=True)
    dt = float(L.dt) if discrete else None
    gm, pm, sm, wpc, wgc, wms = _crossings(L)
    keep = ~((wpc < _INTEGRATOR_OMEGA)
             & ((gm < 1.0 / _INTEGRATOR_GAIN) | (gm > _INTEGRATOR_GAIN)))
    gm, wpc = gm[keep], wpc[keep]
    with np.errstate(divide="ignore"):
        gm_db_all = 20.0 * np.log10(gm)
    order = np.argsort(wpc)
    phase_x = [{"omega": float(wpc[k]), "gm_db": float(gm_db_all[k])} for k in order]
    if gm_db_all.size:
        k = int(np.argmin(np.abs(gm_db_all)))
        gm_db, w_pc = float(gm_db_all[k]), float(wpc[k])
    else:
        gm_db, w_pc = math.inf, math.nan
    up = gm_db_all[gm_db_all > 0]
    down = gm_db_all[gm_db_all < 0]
    gm_up = float(up.min()) if up.size else math.inf
    gm_down = float(down.max()) if down.size else -math.inf
    gain_x = []
    for k in np.argsort(wgc):
        w, p = float(wgc[k]), float(pm[k])
        dm = math.radians(p % 360.0) / w if w > 0 else (math.inf if p % 360 else 0.0)
        gain_x.append({"omega": w, "pm_deg": p, "delay_margin_s": float(dm)})
    if gain_x:
        kp = min(range(len(gain_x)), key=lambda i: (abs(gain_x[i]["pm_deg"]),
                                                     -gain_x[i]["pm_deg"]))
        pm_sel, w_gc = gain_x[kp]["pm_deg"], gain_x[kp]["omega"]
        kd = int(np.argmin([g["delay_margin_s"] for g in gain_x]))
        dm, w_dm = gain_x[kd]["delay_margin_s"], gain_x[kd]["omega"]
    else:
        pm_sel, w_gc = math.inf, math.nan
        dm, w_dm = math.inf, math.nan
    om = _omega_grid(dt, omega)
    Ljw = _freqresp_siso(L, om)
    S = np.abs(1.0 / (1.0 + Ljw))
    T = np.abs(Ljw / (1.0 + Ljw))

    def s_at(w):
        v = _freqresp_siso(L, np.array([w]))[0]
        return abs(1.0 / (1.0 + v))

    def t_at(w):
        v = _freqresp_siso(L, np.array([w]))[0]
        return abs(v / (1.0 + v))

    pS, wS = _refine_peak(s_at, om, S)
    pT, wT = _refine_peak(t_at, om, T)
    Acl = np.asarray(L.A) - np.asarray(L.B) @ np.asarray(L.C) / (1.0 + float(L.D[0, 0]))
    ksm = int(np.argmin(sm)) if sm.size else None
    return LoopMargins(
        channel=channel, location=location, dt=dt, gm_db=gm_db, gm_up_db=gm_up,
        gm_down_db=gm_down, wpc=w_pc, pm_deg=float(pm_sel), wgc=float(w_gc),
        delay_margin_s=float(dm), delay_margin_omega=float(w_dm),
        delay_margin_samples=None if dt is None else float(dm) / dt,
        gain_crossovers=gain_x, phase_crossovers=phase_x,
        stability_margin=float(sm[ksm]) if ksm is not None else math.nan,
        wms=float(wms[ksm]) if ksm is not None else math.nan,
        disk=_disk(L, om), peak_S=pS, peak_S_omega=wS, peak_T=pT, peak_T_omega=wT,
        closed_loop_stable=_is_stable(Acl, discrete),
    )


def all_loop_margins(model: LoopModel, omega=None, outputs: bool = True) -> dict:
    """:func:`loop_margins` of every plant-input (and plant-output) channel."""
    out = {}
    for ch in INPUT_CHANNELS:
        out[ch] = loop_margins(input_loop(model, ch), ch, "input", omega)
    if outputs:
        for ch in OUTPUT_CHANNELS:
            out[ch] = loop_margins(output_loop(model, ch), ch, "output", omega)
    return out


# ------------------------------------------------------------------------------------------
# Top level
# ------------------------------------------------------------------------------------------


def _match_rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """Max relative distance between two eigenvalue sets (greedy nearest matching)."""
    a = list(np.asarray(a, complex))
    b = list(np.asarray(b, complex))
    if len(a) != len(b):
        raise ValueError("eigenvalue sets differ in size")
    worst = 0.0
    for x in sorted(a, key=abs, reverse=True):
        d = [abs(x - y) for y in b]
        k = int(np.argmin(d))
        worst = max(worst, d[k] / max(abs(x), 1e-300))
        b.pop(k)
    return worst


@dataclass(frozen=True, eq=False)
class SampledAnalysis:
    """The sampled-data (ZOH) loop: model, poles, margins."""

    dt: float
    delay: int
    model: LoopModel
    poles: list
    margins: dict
    multiloop: dict

    def poles_z(self) -> np.ndarray:
        return np.array([complex(*p.z) for p in self.poles])

    def to_dict(self) -> dict:
        return _jsonable({
            "dt": self.dt, "computation_delay_samples": self.delay,
            "poles_z": [list(p.z) for p in self.poles],
            "poles_s_equivalent": [[p.re, p.im] for p in self.poles],
            "pole_table": [p.to_dict() for p in self.poles],
            "margins": {k: m.to_dict() for k, m in self.margins.items()},
            "multiloop_disk_margins": {k: m.to_dict() for k, m in self.multiloop.items()},
        })


@dataclass(frozen=True, eq=False)
class HoverAnalysis:
    """Everything :func:`analyze_hover` computed (see :meth:`to_dict` for the JSON layout)."""

    cl: ClosedLoop
    trim: Trim
    linsys: ct.StateSpace
    poles: list
    jacobian_check: dict
    model: LoopModel
    margins: dict | None
    multiloop: dict | None
    sampled: SampledAnalysis | None
    loop_check: dict

    def poles_array(self) -> np.ndarray:
        return np.array([p.value for p in self.poles])

    def to_dict(self) -> dict:
        pp = getattr(self.cl.plant, "plant_params", None)
        plant = None if pp is None else {"m": pp.m, "J": pp.J, "g": pp.g,
                                         "k_norm": pp.k_norm}
        d = {
            "operating_point": {"position": list(self.trim.position), "yaw": self.trim.yaw,
                                "climb_rate": self.trim.climb_rate, "t": 0.0},
            "controller_params": self.cl.params.to_dict(),
            "plant_params": plant,
            "trim": self.trim.to_dict(),
            "linearization": {"states": list(self.linsys.state_labels),
                              "inputs": list(self.linsys.input_labels),
                              "outputs": list(self.linsys.output_labels)},
            "poles": [[p.re, p.im] for p in self.poles],
            "pole_table": [p.to_dict() for p in self.poles],
            "jacobian_check": self.jacobian_check,
            "loop_check": self.loop_check,
            "controller_gain": {"inputs": list(OUTPUT_CHANNELS),
                                "outputs": list(INPUT_CHANNELS), "K": self.model.K},
            "norm_mode": {"pole": self.model.norm_pole,
                          "expected": -2.0 * pp.k_norm if pp else None,
                          "coupling": self.model.norm_coupling},
        }
        cont = None if self.margins is None else {k: m.to_dict()
                                                  for k, m in self.margins.items()}
        samp = None if self.sampled is None else self.sampled.to_dict()
        d["margins_continuous"] = cont
        d["margins_sampled"] = None if samp is None else samp["margins"]
        primary = cont if cont is not None else d["margins_sampled"]
        d["margins"] = {k: {**v, "domain": "continuous" if cont is not None else "sampled"}
                        for k, v in primary.items()}
        d["multiloop_disk_margins"] = {
            "continuous": None if self.multiloop is None else {
                k: m.to_dict() for k, m in self.multiloop.items()},
            "sampled": None if samp is None else samp["multiloop_disk_margins"]}
        d["sampled"] = samp
        return _jsonable(d)


def analyze_hover(position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
                  params: ControllerParams | None = None,
                  plant: ct.NonlinearIOSystem | None = None, *, continuous: bool = True,
                  sampled: bool = True, dt: float = 0.01, computation_delay: bool = False,
                  outputs: bool = True, multiloop: bool = True,
                  check_jacobian: bool = True, omega=None) -> HoverAnalysis:
    """Trim, linearize and compute all margins at a hover operating point.

    Parameters
    ----------
    position, yaw, climb_rate, params, plant
        As :func:`hover_closed_loop` (plant and controller parameters are independent).
    continuous, sampled : bool
        Compute the continuous-time and/or the sampled-data (ZOH at ``dt``) margins.
    dt : float
        Controller sampling period (s).
    computation_delay : bool
        Add a one-sample computational delay to the sampled loop.
    outputs : bool
        Also break the 12 plant-output loops (else only the 4 plant-input loops).
    multiloop : bool
        Compute multi-loop disk margins (slycot's mu upper bound).
    check_jacobian : bool
        Compare the ``ct.linearize`` poles with :func:`closed_loop_jacobian`.
    omega : array_like, optional
        Frequency grid for continuous loops (rad/s).

    Returns
    -------
    HoverAnalysis
    """
    if sampled:  # fail before the (slow) trim and continuous analysis, not after them
        if not (isinstance(dt, (int, float, np.integer, np.floating)) and math.isfinite(dt)
                and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        if int(computation_delay) not in (0, 1):
            raise ValueError(f"computation_delay must be 0/1 (bool), got {computation_delay!r}")
    cl = hover_closed_loop(position, yaw, climb_rate, params, plant)
    trim = trim_hover(cl)
    lin = linearize_closed_loop(cl, trim)
    A = np.asarray(lin.A)
    q0 = trim.states[6:10]
    poles = pole_table(A, q0)
    lam = np.linalg.eigvals(A)
    jc: dict[str, Any] = {}
    if check_jacobian:
        Aj = closed_loop_jacobian(cl, trim)
        jc = {"method": "central differences + Richardson on plant.updfcn/outfcn + "
                        "control_law_fast (not through python-control)",
              "max_rel_pole_error": _match_rel_err(lam, np.linalg.eigvals(Aj)),
              "max_abs_A_error": float(np.abs(Aj - A).max())}
    model = loop_model(cl, trim)
    lam_loop = np.concatenate([model.closed_loop_poles(), [model.norm_pole]])
    loop_check = {"max_rel_pole_error_vs_linearize": _match_rel_err(lam, lam_loop),
                  "norm_pole": model.norm_pole, "norm_coupling": model.norm_coupling}
    margins = ml = None
    if continuous:
        margins = all_loop_margins(model, omega, outputs)
        if multiloop:
            ml = {"input": multiloop_disk_margin(input_loop_mimo(model), omega)}
            if outputs:
                ml["output"] = multiloop_disk_margin(output_loop_mimo(model), omega)
    samp = None
    if sampled:
        dmod = discretize_loop_model(model, dt, int(computation_delay))
        dpoles = _discrete_pole_table(dmod)
        dm = all_loop_margins(dmod, None, outputs)
        dml = {}
        if multiloop:
            dml["input"] = multiloop_disk_margin(input_loop_mimo(dmod))
            if outputs:
                dml["output"] = multiloop_disk_margin(output_loop_mimo(dmod))
        samp = SampledAnalysis(dt=float(dt), delay=int(computation_delay), model=dmod,
                               poles=dpoles, margins=dm, multiloop=dml)
    return HoverAnalysis(cl=cl, trim=trim, linsys=lin, poles=poles, jacobian_check=jc,
                         model=model, margins=margins, multiloop=ml, sampled=samp,
                         loop_check=loop_check)


def _discrete_pole_table(dmod: LoopModel) -> list[Pole]:
    """Pole table of a discrete model (s = ln(z) / dt); delay states form their own group."""
    A = dmod.A_cl
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    out = []
    for k in range(lam.size):
        pcol = np.zeros(13)
        pcol[:12] = P[:12, k]
        tot = P[:, k].sum()
        pcol = pcol / tot
        z = complex(lam[k])
        s = complex(np.log(z)) / dmod.dt if z != 0 else complex(-np.inf, 0.0)
        wn = abs(s)
        group, axis, share = _classify(pcol)
        share["delay"] = float(P[12:, k].sum() / tot)
        if share["delay"] > max(v for kk, v in share.items() if kk != "delay"):
            group, axis, label = "delay", None, "computational delay"
        else:
            label = _GROUP_LABEL[group] + (f" ({axis})" if axis else "")
        out.append(Pole(re=s.real, im=s.imag, damping=-s.real / wn if math.isfinite(wn) and
                        wn > 0 else 1.0, wn=wn, group=group, label=label, axis=axis,
                        participation=share, z=(z.real, z.imag)))
    out.sort(key=lambda p: (-p.re, -abs(p.im), -p.im))
    return out


# ------------------------------------------------------------------------------------------
# Sensitivity studies
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sensitivity sweep (``ok`` False: no trim; ``error`` says why)."""

    parameter: str
    value: float
    ok: bool
    error: str | None = None
    dominant_pole: tuple[float, float] | None = None
    least_damped_pole: tuple[float, float] | None = None
    least_damping: float | None = None
    poles: list | None = None
    position_offset_z: float | None = None
    margins: dict | None = None
    margins_sampled: dict | None = None
    multiloop_input: dict | None = None
    multiloop_input_sampled: dict | None = None

    def to_dict(self) -> dict:
        return _jsonable(asdict(self))


_MARGIN_KEYS = ("gm_db", "pm_deg", "disk_gm_db", "disk_pm_deg", "delay_margin_s", "peak_S",
                "peak_T", "closed_loop_stable")


def _summ(m: LoopMargins) -> dict:
    d = m.to_dict()
    return {k: d[k] for k in _MARGIN_KEYS}


def _sweep_point(parameter: str, value: float, params: ControllerParams, plant,
                 position, yaw, climb_rate, dt, sampled: bool) -> SweepPoint:
    try:
        res = analyze_hover(position, yaw, climb_rate, params, plant, continuous=True,
                            sampled=sampled, dt=dt, outputs=False, multiloop=True,
                            check_jacobian=False)
    except TrimError as exc:
        return SweepPoint(parameter, float(value), False, str(exc))
    ps = [p for p in res.poles if p.group != "norm"]
    dom = ps[0]
    ld = min(ps, key=lambda p: p.damping)
    return SweepPoint(
        parameter, float(value), True, None, (dom.re, dom.im), (ld.re, ld.im), ld.damping,
        [[p.re, p.im] for p in res.poles], float(res.trim.position_offset[2]),
        {k: _summ(m) for k, m in res.margins.items()},
        None if res.sampled is None else {k: _summ(m) for k, m in res.sampled.margins.items()},
        res.multiloop["input"].to_dict(),
        None if res.sampled is None else res.sampled.multiloop["input"].to_dict())


#: Default sweep grids (relative factors for mismatches, absolute gains for k_theta, k_omega).
SWEEP_DEFAULTS: dict[str, tuple[float, ...]] = {
    "mass_ratio": (0.7, 0.8, 0.85, 0.9, 0.925, 0.95, 0.975, 1.0, 1.025, 1.05, 1.075, 1.1,
                   1.15, 1.2, 1.3),
    "inertia_ratio": (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5),
    "k_theta": (10.0, 20.0, 35.0, 50.0, 75.0, 100.0, 150.0, 200.0, 300.0, 400.0),
    "k_omega": (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1),
}


def sweep(parameter: str, values=None, params: ControllerParams | None = None,
          position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
          dt: float = 0.01, sampled: bool = True) -> list[SweepPoint]:
    """Margins and dominant poles along one parameter (plant-input loops).

    ``parameter``: ``"mass_ratio"`` (plant mass / controller mass), ``"inertia_ratio"``
    (plant J / controller J, all axes), or a controller gain (``"k_theta"``, ``"k_omega"``,
    any :class:`ControllerParams` field) with the nominal plant. Points without a hover
    equilibrium are returned with ``ok=False`` and the reason.
    """
    from mrpquad_models import quadrotor_iosys

    prm = params or ControllerParams()
    vals = SWEEP_DEFAULTS.get(parameter) if values is None else values
    if vals is None:
        raise ValueError(f"no default grid for {parameter!r}; pass values")
    out = []
    for v in vals:
        v = float(v)
        if parameter == "mass_ratio":
            pl, pr = quadrotor_iosys(m=prm.m * v, J=prm.J, g=prm.g, name="plant"), prm
        elif parameter == "inertia_ratio":
            pl, pr = quadrotor_iosys(m=prm.m, J=prm.J * v, g=prm.g, name="plant"), prm
        else:
            pl = quadrotor_iosys(m=prm.m, J=prm.J, g=prm.g, name="plant")
            pr = prm.replace(**{parameter: v})
        out.append(_sweep_point(parameter, v, pr, pl, position, yaw, climb_rate, dt, sampled))
    return out


def sensitivity_sweeps(params: ControllerParams | None = None, position=(0.0, 0.0, 1.0),
                       yaw: float = 0.0, climb_rate: float = 0.0, dt: float = 0.01,
                       sampled: bool = True, grids: dict | None = None) -> dict:
    """The four studies: mass mismatch +-30 %, inertia mismatch +-50 %, k_theta, k_omega."""
    grids = {**SWEEP_DEFAULTS, **(grids or {})}
    return {name: sweep(name, grids[name], params, position, yaw, climb_rate, dt, sampled)
            for name in ("mass_ratio", "inertia_ratio", "k_theta", "k_omega")}


# ------------------------------------------------------------------------------------------
# CLI hooks (wired by mrpquad_ctrl.cli as ``mrpquad linearize``)
# ------------------------------------------------------------------------------------------


def add_linearize_parser(subparsers):
    """Add the ``linearize`` sub-command to an argparse ``subparsers`` object."""
    from .analysis_report import add_linearize_parser as _add

    return _add(subparsers)


def run_linearize(args) -> int:
    """Handler of ``mrpquad linearize``: analyse, write report.md/json and figures."""
    from .analysis_report import run_linearize as _run

    return _run(args)
