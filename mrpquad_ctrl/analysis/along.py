"""The sampled closed loop linearized along a reference: per-sample state-transition
matrices, the periodic orbit of a periodic reference and its Floquet multipliers.

The map linearized is the one :func:`~mrpquad_ctrl.simulate_sampled` iterates: at sample
``t_k = k dt`` the controller (:func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel`, its
controller states ``z``) computes ``u_k`` and ``dz_k`` from the measurement, the plant is
advanced over ``dt`` by its own stepper (RK4 substeps, ``u_k`` held: zero-order hold), and
``z_{k+1} = z_k + S dz_k`` (:func:`~mrpquad_ctrl.law.z_step`). With the MRP set held fixed
(no jump along the nominal run: checked, see :class:`OrbitError`) that map is smooth, and one
sample is linearized in pieces, each by central differences with one Richardson step
(:func:`~.common.richardson_jacobian`; error O(h^4)):

* the plant step ``dx_{k+1} = A_k dx_k + B_k du_k``;
* the measurement ``dy_k = C_k dx_k``;
* the controller ``du_k = K_k dy_k + Kc_k dz_k`` and ``dz_{k+1} = Ka_k dz_k + Kb_k dy_k``
  (discrete: ``Ka = I + S dDz/dz``, ``Kb = S dDz/dy``), the law evaluated by
  :func:`~mrpquad_ctrl.law.control_law_batch` in the set in force;

and the closed-loop transition over the sample is
``Phi_k = [[A + B K C, B Kc], [Kb C, Ka]]``.

*Coordinates* (the tangent space): ``p, v`` (inertial), ``theta`` the body-frame rotation
vector of the plant's attitude against the nominal one at the same sample
(``q = q*_k ⊗ exp(theta / 2)``), ``w`` (body), then the plant's further states (rotor speeds
with a vehicle), then the controller's active states (:func:`~mrpquad_ctrl.law.active_states`).
The quaternion's norm is not a coordinate: it feeds nothing (outputs and rotations use
``q / |q|``) and decays by the plant's norm stabiliser on its own.

*Periodic references.* With a reference of period ``T = N dt`` the nominal run is the
periodic orbit of the sampled loop: found by simulating (``simulate_sampled``) from the
tracking state for a settling time, then refined by Newton's method on the period map with
the monodromy ``M = Phi_{N-1} ... Phi_0``. The Floquet multipliers are the eigenvalues of
``M``: the orbit is exponentially stable iff all lie inside the unit circle. A period that is
not a whole number of samples is refused (the sampled loop is then not periodic with that
period); the message gives the nearest ``dt`` that divides it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import OrbitError, ParameterError
from ..hybrid import HybridController, memory_array
from ..iosys import ClosedLoop, closed_loop_iosys
from ..law import Z_BLOCKS, active_states
from ..params import ControllerParams
from ..trajectory import TRAJECTORIES, Trajectory, make_trajectory
from .along_map import SampledMap, transitions
from .along_orbit import find_orbit, tracking_state
from .common import MINIMAL_STATES

__all__ = ["PERIOD_TOL", "AlongLinearization", "OrbitError", "build_along_loop",
           "floquet_multipliers", "linearize_along", "periodic_references"]

#: Relative tolerance of "the period is a whole number of samples".
PERIOD_TOL = 1e-9


def periodic_references() -> tuple[str, ...]:
    """Registry names whose default reference is periodic (those ``--along`` accepts for
    Floquet analysis; ``paper`` also needs a period that is a whole number of samples).

    Returns
    -------
    tuple of str
    """
    return tuple(n for n, cls in TRAJECTORIES.items() if cls().period is not None)


def _build_reference(name: str, params: ControllerParams, args: dict | None) -> Trajectory:
    """A registry trajectory with constructor arguments ``args``, refused by name."""
    import inspect

    cls = TRAJECTORIES[name]
    allowed = [p for p in inspect.signature(cls.__init__).parameters
               if p not in ("self", "M_p", "M_v", "g")]
    bad = sorted(set(args or {}) - set(allowed))
    if bad:
        raise ParameterError(f"trajectory {name!r} has no argument(s) {', '.join(bad)}; its "
                             f"arguments are {', '.join(allowed)}")
    return make_trajectory(name, **(args or {}), M_p=params.M_p, M_v=params.M_v, g=params.g)


def _resolve(trajectory, params, vehicle, gains: str, args: dict | None = None):
    """``(trajectory, params, plant, vehicle name or None)``; a name may be a registry
    trajectory or a scenario of the library (its reference, and its gains / vehicle unless
    given)."""
    from ..scenarios import SCENARIOS, get_scenario

    if isinstance(trajectory, str) and trajectory not in TRAJECTORIES:
        if trajectory not in SCENARIOS:
            raise ParameterError(
                f"trajectory {trajectory!r} is neither a reference of the registry "
                f"({', '.join(TRAJECTORIES)}) nor a scenario ({', '.join(SCENARIOS)})")
        sc = get_scenario(trajectory)
        if vehicle is None:
            vehicle = sc.vehicle
        if params is None and vehicle == sc.vehicle:
            params = sc.params
        trajectory = sc.trajectory
    plant = None
    if vehicle is not None:
        from .actuator import controller_for, vehicle_plant

        plant = vehicle_plant(vehicle)
        if params is None:
            params = controller_for(vehicle, gains)
        vehicle = plant.rotorcraft_params.name if hasattr(
            plant.rotorcraft_params, "name") else str(vehicle)
    if params is None:
        params = ControllerParams()
    if not isinstance(params, ControllerParams):
        raise ParameterError(f"params must be a ControllerParams or None, "
                             f"got {type(params).__name__}")
    if isinstance(trajectory, str):
        trajectory = _build_reference(trajectory, params, args)
    elif args:
        raise ParameterError("trajectory arguments apply to a registry trajectory given by "
                             "name, not to a scenario or a Trajectory object")
    if not isinstance(trajectory, Trajectory):
        raise ParameterError(f"trajectory must be a Trajectory or a name, "
                             f"got {type(trajectory).__name__}")
    return trajectory, params, plant, vehicle


def build_along_loop(trajectory, params: ControllerParams | None = None,
                     vehicle: str | None = None, gains: str = "vehicle", plant=None,
                     trajectory_args: dict | None = None) -> tuple[ClosedLoop, str | None]:
    """The closed loop the along-reference analysis linearizes.

    Parameters
    ----------
    trajectory : Trajectory or str
        A reference, a registry name (:data:`~mrpquad_ctrl.trajectory.TRAJECTORIES`) or a
        scenario of the library (its reference, gains and vehicle unless given).
    params : ControllerParams, optional
        Gains and model; default the paper's, or with ``vehicle`` the preset's (``gains``).
    vehicle : str, optional
        A vehicle preset or TOML file: its realistic plant (rotor lag, mixer) in the loop.
    gains : {"vehicle", "paper"}
        With ``vehicle`` and no ``params``: the preset's recommended gains or the paper's.
    plant : control.NonlinearIOSystem, optional
        The plant instead (default: the vehicle's realistic plant, or the rigid body of
        eq (6) with ``params``' mass, inertia and gravity).
    trajectory_args : dict, optional
        Constructor arguments of a registry trajectory given by name (e.g. a circle:
        ``paper`` with ``z_amp = 0, yaw_rate = 0``); unknown names are refused.

    Returns
    -------
    cl : ClosedLoop
    vehicle : str or None
        The vehicle's name.
    """
    traj, prm, vplant, vname = _resolve(trajectory, params, vehicle, gains, trajectory_args)
    if plant is not None and vplant is not None:
        raise ParameterError("give a vehicle or a plant, not both")
    if plant is None:
        plant = vplant
    if plant is None:
        from mrpquad_models import quadrotor_iosys

        plant = quadrotor_iosys(m=prm.m, J=prm.J, g=prm.g, name="plant")
    return closed_loop_iosys(traj, prm, plant=plant), vname


@dataclass(frozen=True, eq=False)
class AlongLinearization:
    """The sampled closed loop linearized along a nominal run, sample by sample.

    Attributes
    ----------
    t : (N,) ndarray
        Sample times of the transitions (s): ``Phi[k]`` maps the deviation at ``t[k]`` to the
        one at ``t[k] + dt``.
    Phi : (N, n, n) ndarray
        Closed-loop state-transition matrices (coordinates :attr:`states`).
    A, B, C : ndarrays, shapes (N, m, m), (N, m, 4), (N, 12, m)
        Plant step, input and measurement Jacobians (``m`` plant coordinates).
    K, Kc, Ka, Kb : ndarrays, shapes (N, 4, 12), (N, 4, nz), (N, nz, nz), (N, nz, 12)
        The controller's (discrete) Jacobians.
    states : tuple of str
        Coordinate names: ``p[0..2], v, theta, w``, the plant's further states, the active
        controller states.
    x : (N + 1, ns) ndarray
        Nominal plant states at ``t[0] .. t[-1] + dt``.
    z : (N + 1, nz) ndarray
        Nominal active controller states (the ``z`` used at each sample).
    u : (N, 4) ndarray
        Nominal commands ``T, tau``.
    theta_norm : (N,) ndarray
        ``|theta_err|`` of the nominal run in the set in force.
    mrp_set : int
        The MRP set held along the run.
    dt : float
    substeps : int
    period : float or None
        The reference's period when the run is its periodic orbit (else None).
    orbit_residual : float
        Norm of the nominal run's return error after one period (tangent coordinates; NaN
        for a non-periodic run).
    newton_steps : int
        Newton iterations used to refine the orbit.
    params : ControllerParams
    vehicle : str or None
    trajectory : str
        The reference's name.
    reference : Trajectory or None
        The reference itself.
    z_index : tuple of int
        Which entries of the law's ``z`` the controller coordinates are.
    """

    t: np.ndarray
    Phi: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    Kc: np.ndarray
    Ka: np.ndarray
    Kb: np.ndarray
    states: tuple[str, ...]
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    theta_norm: np.ndarray
    mrp_set: int
    dt: float
    substeps: int
    params: ControllerParams
    period: float | None = None
    orbit_residual: float = float("nan")
    newton_steps: int = 0
    vehicle: str | None = None
    trajectory: str = ""
    z_index: tuple[int, ...] = field(default=())
    reference: Trajectory | None = None

    @property
    def n_plant(self) -> int:
        """Plant coordinates (12 + the plant's further states)."""
        return self.A.shape[1]

    def monodromy(self) -> tuple[np.ndarray, float]:
        """The product ``Phi[N-1] ... Phi[0]`` as ``(M_scaled, log_scale)``.

        Returns
        -------
        M_scaled : (n, n) ndarray
            The product divided by ``exp(log_scale)`` (renormalised along the way so that a
            long, strongly damped period neither underflows nor loses its dominant part).
        log_scale : float
            Natural log of the scale: the monodromy is ``M_scaled * exp(log_scale)``.
        """
        M = np.eye(self.Phi.shape[1])
        log_scale = 0.0
        for P in self.Phi:
            M = P @ M
            s = float(np.abs(M).max())
            if s > 0.0 and not 1e-50 < s < 1e50:
                M /= s
                log_scale += math.log(s)
        s = float(np.abs(M).max())
        if s > 0.0:
            M /= s
            log_scale += math.log(s)
        return M, log_scale

    def log_multipliers(self) -> np.ndarray:
        """Natural logs of the Floquet multipliers (complex), largest magnitude first: finite
        where the multipliers themselves over- or underflow (a strongly unstable or damped
        period).

        Returns
        -------
        ndarray of complex
        """
        M, ls = self.monodromy()
        ev = np.linalg.eigvals(M)
        with np.errstate(divide="ignore"):
            lg = np.log(ev.astype(complex)) + ls
        return lg[np.argsort(-lg.real, kind="stable")]

    def multipliers(self) -> np.ndarray:
        """Floquet multipliers: eigenvalues of the monodromy, largest magnitude first.

        Returns
        -------
        ndarray of complex
            ``inf`` where a multiplier overflows (see :meth:`log_multipliers`); multipliers far
            below the largest (relative 1e-13 and less) are at the round-off level of the
            product.
        """
        lg = self.log_multipliers()
        with np.errstate(over="ignore", invalid="ignore"):
            mu = np.exp(lg)
        return np.where(lg.real > 709.0, np.inf + 0j, mu)

    def per_sample_factors(self) -> np.ndarray:
        """The multipliers' ``N``-th roots ``mu^(1/N)`` (``N`` samples in the run): the
        z-plane pole a time-invariant sampled loop with the same growth per period would have
        (compare the hover analysis' sampled poles), largest magnitude first.

        Returns
        -------
        ndarray of complex
        """
        return np.exp(self.log_multipliers() / self.t.size)


def _check_period(traj: Trajectory, dt: float) -> tuple[float, int]:
    """``(T, samples per period)``, or OrbitError naming the periodic references / a dt."""
    T = traj.period
    if T is None:
        raise OrbitError(
            f"reference {traj.name!r} is not periodic (with these arguments): Floquet "
            f"analysis needs a periodic reference (periodic by default: "
            f"{', '.join(periodic_references())}; the paper trajectory only with commensurate "
            f"frequencies); to linearize along any reference give a horizon (--horizon S, "
            f"t_final=)")
    n = round(T / dt)
    if n < 1 or abs(n * dt - T) > PERIOD_TOL * T:
        k = max(n, 1)
        raise OrbitError(
            f"the period of {traj.name!r}, {T:.12g} s, is not a whole number of samples of "
            f"dt = {dt:g} s (T / dt = {T / dt:.6g}): the sampled loop is not periodic with "
            f"it; use dt = T / {k} = {T / k:.12g} s or dt = T / {k + 1} = {T / (k + 1):.12g} s")
    return T, n


def _state_names(cl: ClosedLoop, zi) -> tuple[str, ...]:
    from .trim import extra_state_names

    znames = [f"{b}[{i}]" for b, nb in Z_BLOCKS for i in range(nb)]
    return (*MINIMAL_STATES, *extra_state_names(cl.plant), *(znames[i] for i in zi))


def _check_jump_set(run, cl: ClosedLoop, dt: float) -> None:
    delta = float(cl.params.delta)
    bad = np.flatnonzero(run.TH >= 1.0 + delta)
    if bad.size:
        k = int(bad[0])
        raise OrbitError(
            f"the nominal run enters the jump set at t = {(run.k0 + k) * dt:.6g} s "
            f"(|theta_err| = {run.TH[k]:.4g} >= 1 + delta = {1 + delta:g}): the MRP set "
            f"would switch there and the sampled map is not smooth")


def linearize_along(trajectory, params: ControllerParams | None = None, dt: float = 0.01,
                    substeps: int = 10, vehicle: str | None = None, *, gains: str = "vehicle",
                    plant=None, trajectory_args: dict | None = None,
                    t_final: float | None = None, x0=None, settle: float = 30.0,
                    progress=None) -> AlongLinearization:
    """Linearize the sampled closed loop along a reference, sample by sample.

    Without ``t_final`` the reference must be periodic (period ``T``, a whole number of
    samples): the run linearized is the loop's periodic orbit over one period
    (:func:`~.along_orbit.find_orbit`: settled in simulation, refined by Newton's method with
    every sample a shooting node, so unstable orbits are found too). With ``t_final`` any
    reference is linearized over ``[0, t_final]`` along the sampled map's run from ``x0``
    (default the tracking state at t = 0), the controller starting as
    :class:`~mrpquad_ctrl.HybridController` does.

    Parameters
    ----------
    trajectory : Trajectory or str
        The reference, a registry name or a scenario (:func:`build_along_loop`).
    params : ControllerParams, optional
        Gains and model (default: the paper's; with ``vehicle`` the preset's ``gains``).
    dt : float
        Controller sample period (s).
    substeps : int
        RK4 steps of the plant per sample.
    vehicle : str, optional
        Vehicle preset or TOML file: its realistic plant (rotor states) in the loop.
    gains : {"vehicle", "paper"}
        With ``vehicle`` and no ``params``: the preset's gains or the paper's.
    plant : control.NonlinearIOSystem, optional
        Another plant (e.g. a rigid body of another mass); default the rigid body of eq (6)
        with ``params``' mass and inertia, or the vehicle's realistic plant.
    trajectory_args : dict, optional
        Constructor arguments of a registry trajectory given by name.
    t_final : float, optional
        Horizon of a non-periodic linearization (s).
    x0 : array_like, optional
        Start of the run with ``t_final`` (plant state; default the tracking state).
    settle : float
        Simulated time before the orbit is taken (s, rounded up to whole periods, at least
        two).
    progress : callable, optional
        Called with a short message at each stage.

    Returns
    -------
    AlongLinearization

    Raises
    ------
    OrbitError
        Not periodic (without ``t_final``), the period not a whole number of samples, the
        nominal run enters the jump set (the MRP set would switch along it), diverges, or
        the orbit is not found.
    ParameterError
        Bad ``dt``, ``substeps``, ``t_final``, ``settle``, ``x0`` or names.
    """
    from ..simulate import MAX_SUBSTEPS, _check_count, _check_time, check_initial_state

    dt = _check_time("dt", dt)
    substeps = _check_count("substeps", substeps, 1, MAX_SUBSTEPS)
    cl, vname = build_along_loop(trajectory, params, vehicle, gains, plant, trajectory_args)
    zi = tuple(int(i) for i in active_states(cl.params))
    smap = SampledMap(cl, dt, substeps, zi)
    say = progress or (lambda msg: None)
    if t_final is None:
        if x0 is not None:
            raise ParameterError("x0 starts a run over t_final; the periodic orbit is found "
                                 "from the tracking state (give t_final, or drop x0)")
        T, n = _check_period(cl.trajectory, dt)
        if isinstance(settle, bool) or not isinstance(settle, (int, float)) or not (
                math.isfinite(settle) and settle >= 0):
            raise ParameterError(f"settle must be a finite time >= 0 s, got {settle!r}")
        run, jac, Phi, resid, it = find_orbit(smap, n, float(settle), say)
    else:
        t_final = _check_time("t_final", t_final)
        n = round(t_final / dt)
        if n < 1:
            raise ParameterError(f"t_final = {t_final:g} s is shorter than one sample "
                                 f"dt = {dt:g} s")
        start = (tracking_state(cl, 0.0) if x0 is None
                 else check_initial_state(x0, cl.plant.nstates))
        ctrl = HybridController(cl.params)
        say(f"nominal run over {n} samples")
        run = smap.run(start, memory_array(ctrl.memory, ctrl.start_set), 0, n)
        jac = smap.jacobians(run)
        Phi, T, resid, it = transitions(*jac), None, float("nan"), 0
    _check_jump_set(run, cl, dt)
    A, B, C, K, Kc, Ka, Kb = jac
    return AlongLinearization(
        t=(run.k0 + np.arange(n)) * dt - run.k0 * dt, Phi=Phi, A=A, B=B, C=C, K=K, Kc=Kc,
        Ka=Ka, Kb=Kb, states=_state_names(cl, zi), x=run.X, z=run.Z[:, list(zi)], u=run.U,
        theta_norm=run.TH, mrp_set=int(run.h), dt=dt, substeps=substeps, params=cl.params,
        period=T, orbit_residual=resid, newton_steps=it, vehicle=vname,
        trajectory=getattr(cl.trajectory, "name", ""), z_index=zi, reference=cl.trajectory)


def floquet_multipliers(trajectory, params: ControllerParams | None = None,
                        dt: float = 0.01, substeps: int = 10,
                        vehicle: str | None = None) -> np.ndarray:
    """Floquet multipliers of the sampled closed loop along a periodic reference.

    The eigenvalues of the monodromy matrix (one period of the sampled map: ZOH controller
    at ``dt``, plant RK4 substeps, the controller's own states, with ``vehicle`` the rotor
    states) about the loop's periodic orbit, on the tangent space ``p, v, theta, w`` (12 for
    the rigid plant with the paper's controller), plus the plant's further states and the
    active controller states (:func:`linearize_along`).

    Parameters
    ----------
    trajectory : Trajectory or str
        A periodic reference (its period a whole number of ``dt``), a registry name
        (``figure8``, ``paper``) or a scenario with a periodic reference.
    params : ControllerParams, optional
        Gains and model; default the paper's (with ``vehicle``: the preset's recommended).
    dt : float
        Controller sample period (s).
    substeps : int
        RK4 steps of the plant per sample.
    vehicle : str, optional
        Vehicle preset or TOML file (realistic plant: rotor lag, mixer).

    Returns
    -------
    ndarray of complex
        The multipliers, largest magnitude first; the orbit is exponentially stable iff all
        have magnitude < 1.

    Raises
    ------
    OrbitError
        The reference is not periodic (the message names the periodic ones), its period is
        not a whole number of samples (the message gives a ``dt`` that is), or the orbit
        enters the jump set, diverges or cannot be found.

    Examples
    --------
    >>> from mrpquad_ctrl.analysis import floquet_multipliers
    >>> from mrpquad_ctrl.trajectory import PaperTrajectory
    >>> circle = PaperTrajectory(radius=1.0, f=0.25, z_amp=0.0, yaw_rate=0.0)
    >>> mu = floquet_multipliers(circle)
    >>> mu.size, bool(abs(mu[0]) < 1)
    (12, True)
    """
    return linearize_along(trajectory, params, dt, substeps, vehicle).multipliers()
