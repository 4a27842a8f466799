"""The hover closed loop, its trim (:func:`trim_hover`), its linearization and the
independent Jacobian, and the map to error coordinates (:func:`coordinate_map`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from ..controllers import make_controller_iosys
from ..errors import ParameterError, TrimError
from ..iosys import ClosedLoop, closed_loop_iosys
from ..law import LAW_SLICE, N_Z, active_states, control_law_fast
from ..params import ControllerParams
from ..signals import N_STATE, STATE_SLICE
from ..trajectory import Hover, yaw_quaternion
from .common import INPUT_CHANNELS, jsonable, qleft, richardson_jacobian

_DZ = LAW_SLICE["dz"]
#: Controllers :func:`hover_closed_loop` (and ``mrpquad linearize --controller``) can analyse:
#: laws with the contract's signals; linearized, each is a gain ``u = K y`` (with the MRP
#: law's integral action, D11, a dynamic controller with its own states).
LINEARIZABLE_CONTROLLERS: tuple[str, ...] = ("mrp_hybrid", "lee_se3")

#: Trim residual accepted by :func:`trim_hover` (max-norm of the error-coordinate derivative).
TRIM_TOL = 1e-9


def hover_closed_loop(position=(0.0, 0.0, 1.0), yaw: float = 0.0, climb_rate: float = 0.0,
                      params: ControllerParams | None = None,
                      plant: ct.NonlinearIOSystem | None = None,
                      mrp_set: int = 1, controller: str = "mrp_hybrid") -> ClosedLoop:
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
    controller : {"mrp_hybrid", "lee_se3"}
        The controller block: the MRP law (default) or the geometric SE(3) baseline
        (:mod:`mrpquad_ctrl.baselines.lee_se3`, its default gains
        :meth:`~mrpquad_ctrl.baselines.lee_se3.LeeGains.scaled` to ``params``' m and J; it
        reads only the model data of ``params``). :data:`LINEARIZABLE_CONTROLLERS`.

    Returns
    -------
    ClosedLoop
        The interconnection of :func:`~mrpquad_ctrl.iosys.closed_loop_iosys`: the plant,
        the controller block (eqs (15), (16), (32)-(34), or the baseline's law) and the hover
        reference (eq (7) with constant position, yaw and climb rate).

    Raises
    ------
    ParameterError
        If ``controller`` is not one of :data:`LINEARIZABLE_CONTROLLERS`.
    """
    prm = params or ControllerParams()
    if controller not in LINEARIZABLE_CONTROLLERS:
        raise ParameterError(f"controller must be one of {LINEARIZABLE_CONTROLLERS}, got "
                             f"{controller!r}")
    traj = Hover(position, yaw, climb_rate, M_p=prm.M_p, M_v=prm.M_v, g=prm.g)
    ctrl = None if controller == "mrp_hybrid" else make_controller_iosys(
        controller, prm, name="ctrl")
    cl = closed_loop_iosys(traj, prm, plant=plant, mrp_set=mrp_set, ctrl=ctrl)
    cl.ctrl.controller_name = controller
    return cl


def controller_name(cl: ClosedLoop) -> str:
    """Name of the controller of a closed loop (:data:`LINEARIZABLE_CONTROLLERS`).

    Parameters
    ----------
    cl : ClosedLoop
        A closed loop; one not built by :func:`hover_closed_loop` counts as ``mrp_hybrid``
        unless its controller block says otherwise.

    Returns
    -------
    str
        ``"mrp_hybrid"`` or a baseline's name.
    """
    return str(getattr(cl.ctrl, "controller_name", "mrp_hybrid"))


@dataclass(frozen=True, eq=False)
class Trim:
    """A hover trim of the closed loop (equilibrium of the tracking-error dynamics).

    Attributes
    ----------
    states : ndarray, shape (n,)
        Plant state ``p, v, q, w`` at t = 0, then any further plant states (e.g. the four
        rotor speeds of :func:`mrpquad_models.realistic_iosys`, rad/s): ``n >= 13``.
    controls : ndarray, shape (4,)
        ``T`` (N), ``tau[0..2]`` (N m) commanded at the trim.
    derivs : ndarray, shape (n,)
        ``x'`` the trim must have (zero, or the climb rate in ``p[2]'``).
    residual : float
        ``max |f(0, x, 0) - derivs|`` evaluated on the interconnected system.
    position_offset : ndarray, shape (3,)
        ``p - p_d(0)`` (non-zero with a plant/controller mass mismatch).
    tilt_deg, yaw_deg : float
        Tilt of the body z axis and yaw (deg) of the trim attitude.
    position : tuple of 3 floats
        Requested hover point (m, inertial, z up).
    yaw : float
        Requested yaw (rad).
    climb_rate : float
        Requested vertical reference velocity (m/s).
    nfev : int
        Right-hand-side evaluations of the root finder (-1 when it does not report them).
    message : str
        The root finder's termination message.
    extra_states : tuple of str
        Names of the plant states after ``p, v, q, w`` (e.g. rotor speeds); empty for the
        rigid-body plant of eq (6).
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
    extra_states: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready dictionary.

        Returns
        -------
        dict
            Strict-JSON values: ``position``, ``yaw``, ``climb_rate``, ``t`` (0), ``state``
            (``p, v, q, w`` and any further states by name), ``controls`` (``T``,
            ``tau[0..2]``), ``derivs``, ``residual``, ``position_offset``, ``tilt_deg``,
            ``yaw_deg``, ``nfev`` and ``message``.
        """
        x = self.states
        return jsonable({
            "position": list(self.position), "yaw": self.yaw, "climb_rate": self.climb_rate,
            "t": 0.0,
            "state": {**{k: x[sl] for k, sl in STATE_SLICE.items()},
                      **dict(zip(self.extra_states, x[N_STATE:]))},
            "controls": dict(zip(INPUT_CHANNELS, self.controls)),
            "derivs": self.derivs, "residual": self.residual,
            "position_offset": self.position_offset, "tilt_deg": self.tilt_deg,
            "yaw_deg": self.yaw_deg, "nfev": self.nfev, "message": self.message,
        })


def _plant_mass_ratio(cl: ClosedLoop) -> float | None:
    pp = getattr(cl.plant, "plant_params", None)
    return None if pp is None else pp.m / cl.params.m


def _extra_state_guess(plant: ct.NonlinearIOSystem) -> np.ndarray:
    """Initial guess of the plant states after ``p, v, q, w`` (rotor speeds: hover speed)."""
    n = plant.nstates - N_STATE
    rp = getattr(plant, "rotorcraft_params", None)
    return np.full(n, float(getattr(rp, "hover_omega", 0.0)))


def extra_state_names(plant: ct.NonlinearIOSystem) -> tuple[str, ...]:
    """Names of the plant states after the 13 of ``p, v, q, w`` (none for eq (6)).

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        The plant block.

    Returns
    -------
    tuple of str
    """
    return tuple(plant.state_labels[N_STATE:])


def trim_hover(cl: ClosedLoop, x_guess=None, tol: float = TRIM_TOL) -> Trim:
    """Trim the closed loop at its hover reference with ``ct.find_operating_point``.

    Parameters
    ----------
    cl : ClosedLoop
        From :func:`hover_closed_loop` (its trajectory must be a ``Hover``).
    x_guess : array_like, shape (n,), optional
        Initial guess (default: on the reference, level, at rest relative to it; further
        plant states at the hover rotor speed for a plant with ``rotorcraft_params``, else
        zero).
    tol : float
        Accepted residual (max-norm of ``x' - derivs``).

    Returns
    -------
    Trim
        The trim, quaternion renormalized, with its residual, trim controls (the
        controller's ``T`` in N, ``tau`` in N m), tilt and yaw.

    Raises
    ------
    TypeError
        If the reference of ``cl`` is not a ``Hover``.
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
        x_guess = np.concatenate([pd, [0.0, 0.0, c], yaw_quaternion(traj.yaw), np.zeros(3),
                                  _extra_state_guess(cl.plant),
                                  np.zeros(cl.sys.nstates - cl.plant.nstates)])
    x_guess = np.asarray(x_guess, dtype=float)
    # the controller's integral states (D11), if any, follow the plant's; at the trim they
    # are at rest too (zero rate)
    dx0 = np.zeros(cl.sys.nstates)
    dx0[2] = c  # the trim moves with the reference (error coordinates are at rest)
    u0 = np.zeros(cl.sys.ninputs)  # disturbances and any further plant inputs (wind)
    with warnings.catch_warnings():
        # python-control 0.10.2 counts every output as a constraint in this warning even
        # though no output is constrained (y0 is None): n derivatives for n states is square.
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

    why = " ".join(str(res.message).split())
    if op.states is None:
        raise _fail(f"root finder did not converge ({why})")
    # res.success is not the test: started on an exact equilibrium (the default guess is
    # one, to round-off, for a mass-matched hover) MINPACK's hybrd may report "xtol too
    # small, no further improvement" without moving; the residual below decides.
    x = np.asarray(op.states, dtype=float).copy()
    if not np.all(np.isfinite(x)):
        raise _fail("non-finite trim state")
    x[6:10] /= np.linalg.norm(x[6:10])
    f = np.asarray(cl.sys.dynamics(0.0, x, u0), dtype=float)
    resid = float(np.max(np.abs(f - dx0)))
    if not resid < tol:
        raise _fail(f"residual {resid:.3g} >= {tol:g}" + ("" if res.success else
                                                            f"; root finder: {why}"))
    y = np.asarray(cl.sys.output(0.0, x, u0), dtype=float)
    q = x[6:10]
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)))))
    yaw_deg = math.degrees(math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]),
                                      1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2)))
    return Trim(states=x, controls=y[N_STATE:N_STATE + 4], derivs=dx0, residual=resid,
                position_offset=x[0:3] - traj.sample(0.0)[0:3], tilt_deg=tilt,
                yaw_deg=yaw_deg, position=tuple(float(v) for v in pd), yaw=float(traj.yaw),
                climb_rate=float(c), nfev=int(getattr(res, "nfev", -1)),
                message=str(res.message), extra_states=extra_state_names(cl.plant))


# ------------------------------------------------------------------------------------------
# Linearization and the independent Jacobian
# ------------------------------------------------------------------------------------------


def linearize_closed_loop(cl: ClosedLoop, trim: Trim, eps: float = 1e-7) -> ct.StateSpace:
    """``ct.linearize`` of the closed loop at the trim (t = 0, ``copy_names=True``).

    Inputs ``dT, dtau[0..2]`` (and any further plant inputs), outputs ``p, v, q, w, T, tau``,
    the plant's states (13, or more for a plant with actuator states). ``eps`` is
    python-control's forward-difference step (1e-7 instead of the default 1e-6 halves the
    truncation error on the poles; round-off is still ~1e-9 relative).

    Parameters
    ----------
    cl : ClosedLoop
        The closed loop (:func:`hover_closed_loop`).
    trim : Trim
        Operating point (:func:`trim_hover`); all external inputs at zero.
    eps : float
        Forward-difference step of ``ct.linearize``.

    Returns
    -------
    control.StateSpace
        Continuous-time linearization with named states, inputs and outputs; ``A`` is n x n
        (n = ``trim.states.size``).
    """
    return ct.linearize(cl.sys, trim.states, np.zeros(cl.sys.ninputs), t=0.0,
                        eps=eps, copy_names=True)


def closed_loop_jacobian(cl: ClosedLoop, trim: Trim, h: float = 1e-3) -> np.ndarray:
    """Independent Jacobian of the closed loop (n x n), not through python-control.

    The right-hand side is assembled directly: the plant's own update and output functions
    (``plant.updfcn``, ``plant.outfcn``) and :func:`mrpquad_ctrl.law.control_law_fast` (or a
    baseline's compiled kernel, the block's ``kernel`` attribute) on the reference sample at
    t = 0. Differentiated by central differences with one Richardson
    extrapolation (truncation O(h^4); complex steps are impossible through the numba kernels).

    Parameters
    ----------
    cl : ClosedLoop
        The closed loop (:func:`hover_closed_loop`).
    trim : Trim
        Operating point (:func:`trim_hover`).
    h : float
        Relative step: state ``k`` is perturbed by ``h max(1, |x_k|)``.

    Returns
    -------
    ndarray, shape (n, n)
        ``d x' / d x`` of the closed loop at ``trim.states`` (n = ``trim.states.size``;
        13 for the rigid-body plant of eq (6), plus the controller's 6 integral states
        with integral action), comparable with the ``A`` of
        :func:`linearize_closed_loop`.
    """
    plant, prm = cl.plant, cl.params
    P = prm.as_array()
    h_set = float(cl.sys.params.get("mrp_set", 1)) if cl.sys.params else 1.0
    r0 = cl.trajectory.sample(0.0)
    pparams = plant.params

    kernel = getattr(cl.ctrl, "kernel", None)  # a baseline's compiled law
    out = None if kernel is None else np.empty(cl.ctrl.kernel_n_out)
    n_p = plant.nstates
    # the law's integral states (D11) that are on follow the plant's, with the law's rate
    active = [] if kernel is not None else list(active_states(prm))
    dz = np.arange(_DZ.start, _DZ.stop)[active]

    def law(y, zc):
        if kernel is None:
            z = np.zeros(N_Z)
            z[active] = zc
            flat = control_law_fast(y, r0, h_set, P, z).flat
            return flat[:4], flat[dz]
        kernel(np.array(y[:N_STATE]), np.array(r0), h_set, cl.ctrl.kernel_params, out)
        return out[:4].copy(), np.zeros(0)

    def f(x):
        xp = x[:n_p]
        y = np.asarray(plant.outfcn(0.0, xp, np.zeros(4), pparams), dtype=float)
        u, dzc = law(y, x[n_p:])
        dx = np.asarray(plant.updfcn(0.0, xp, u, pparams), dtype=float)
        return np.concatenate([dx, dzc])

    x0 = trim.states
    return richardson_jacobian(f, x0, h * np.maximum(1.0, np.abs(x0)))


def coordinate_map(q0, n_extra: int = 0) -> np.ndarray:
    """Matrix ``M`` with ``dx = M dz``, ``z = (p, v, theta, w, e, n)`` at attitude q0.

    ``q = (1 + n) q0 ⊗ exp(theta / 2)`` gives ``dq = n q0 + 0.5 q0 ⊗ (0, dtheta)``.
    Its inverse is ``M^-1 = M^T`` on the quaternion block up to the 1/2 scaling
    (``Q(q0)`` is orthogonal).

    Parameters
    ----------
    q0 : array_like, shape (4,)
        Trim attitude.
    n_extra : int
        Plant states after ``p, v, q, w`` (e.g. 4 rotor speeds); they are minimal coordinates
        ``e`` as they are, placed before ``n`` so that ``n`` is always the last coordinate
        (``M`` is ``(13 + n_extra)`` square; ``n_extra = 0`` is the rigid-body plant).

    Returns
    -------
    ndarray, shape (13 + n_extra, 13 + n_extra)
        ``M``: rows the plant states ``p, v, q, w, e``, columns ``p, v, theta, w, e, n``.
    """
    q0 = np.asarray(q0, dtype=float)
    Q = qleft(q0 / np.linalg.norm(q0))
    ne = int(n_extra)
    M = np.zeros((13 + ne, 13 + ne))
    M[0:6, 0:6] = np.eye(6)
    M[6:10, 12 + ne] = Q[:, 0]
    M[6:10, 6:9] = 0.5 * Q[:, 1:4]
    M[10:13, 9:12] = np.eye(3)
    M[13:, 12:12 + ne] = np.eye(ne)
    return M


def to_coords(A: np.ndarray, q0) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (plant states, ``13 + n_extra`` square) in the coordinates of
    :func:`coordinate_map`, and ``M^-1``.

    Parameters
    ----------
    A : ndarray
        Square matrix on the plant states.
    q0 : (4,) array_like
        The trim attitude.

    Returns
    -------
    (ndarray, ndarray)
        ``M^-1 A M`` and ``M^-1``.
    """
    M = coordinate_map(q0, A.shape[0] - 13)
    Minv = np.linalg.inv(M)
    return Minv @ A @ M, Minv
