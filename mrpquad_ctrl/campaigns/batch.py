"""Batch sampled-data simulator: N runs advanced together by one compiled ``prange`` loop.

Each run is exactly the loop of :func:`mrpquad_ctrl.simulate_sampled`: at each sample
``t_k = k dt`` measure the plant output (``q`` normalised), optionally add seeded measurement
noise, call the controller's compiled *step kernel* (for the MRP variants
:func:`mrpquad_ctrl.hybrid.hybrid_step_kernel`, the one implementation of a hybrid sample),
hold its ``T, tau`` and advance the plant by ``substeps`` RK4 steps of the plant's own kernel,
imported, not copied: the rigid body's (:func:`mrpquad_models.quadrotor._rk4_kernel`) or the
realistic plant's (rotor lag and limits, the mixer, drag, steady wind;
``mrpquad_models.realistic._rl_rk4_kernel``), chosen by ``plant``; both are the one RK4 of
:func:`mrpquad_models.rk4.rk4` on that plant's right-hand side. A run whose
state stops being finite, or whose law output is not finite, stops and is flagged
(``STATUS_DIVERGED``); the Zeno cap stops it with ``STATUS_JUMP_CAP``.

Controllers
-----------
:data:`CONTROLLERS` is the one table ``name -> BatchController(step, rule, description,
n_out, log_row, param_vector)``. A step kernel has the signature of
:func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel`; a controller written as a kernel
``kernel(x, r, h, P, out)`` (the baselines ``lee_se3`` and ``quat_hybrid``) joins the table
through :func:`~mrpquad_ctrl.hybrid.kernel_step`, the same compiled sample its one-run
controller (:class:`~mrpquad_ctrl.baselines.common.BaselineController`) runs.
Each row also names its output size, its compiled log-row function (the
:data:`LOG_CHANNELS` read from its own output layout) and how a run's parameter vector is
built from :class:`ControllerParams`. The compiled loop is built per (step, log row) by
:func:`batch_kernel` (once per process, cached in memory).

Threads
-------
All cores by default (numba's thread count, ``numba.set_num_threads``). Launches are
serialised by the law's batch lock, since the fork-safe ``workqueue`` threading layer
(selected in :mod:`mrpquad_ctrl.law`) must not run two parallel launches at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from mrpquad_models.quadrotor import PlantParams, _rk4_kernel
from mrpquad_models.realistic import (
    N_PVEC,
    N_REALISTIC_STATE,
    RotorcraftParams,
    _mix_into,
    _rl_rk4_kernel,
)

from ..baselines.lee_se3 import LEE_SLICE, N_LEE_OUT, lee_param_vector, lee_se3_kernel
from ..baselines.quat_hybrid import N_QH_OUT, QH_SLICE, quat_hybrid_kernel, quat_param_vector
from ..errors import ParameterError, StateError
from ..hybrid import (
    N_MEM,
    RULE_CODES,
    STEP_CAPPED,
    STEP_JUMPED,
    hybrid_step_kernel,
    kernel_step,
)
from ..law import _BATCH_LOCK, LAW_SLICE, N_LAW_OUT, N_PARAM, _input_status
from ..params import ControllerParams
from ..rotations import qconj, qrot
from ..signals import N_REF, N_STATE
from ..simulate import MAX_SUBSTEPS, _check_count, _check_time
from ..simulate import _measure_noisy as _measure
from ..trajectory import Trajectory

__all__ = ["CONTROLLERS", "LOG_CHANNELS", "STATUS_NAMES", "BatchController", "BatchResult",
           "batch_kernel", "simulate_batch"]

#: Channels of :attr:`BatchResult.log` (one value per logged sample and run):
#: ``pos_err`` |p~| (m); ``att_err`` geodesic angle of the attitude error E = R_d^T R,
#: ``2 acos |q_err,0|`` (rad, in [0, pi]); ``att_rate`` |w_e|, the body rate of E
#: (``w - E^T w_d``, rad/s); ``T`` thrust command (N); ``tau_sq`` |tau|^2 (N^2 m^2);
#: ``sat_p`` max_i |sigma_p,i| / M_p (saturation level of the position loop); ``h`` the MRP
#: set applied; ``n_jumps`` switches so far; ``z`` the measured height (m). Commands are
#: those held over the next interval (with a thrust clamp, the clamped thrust applied).
#: ``at_rotor_limit`` 1 when the realistic plant's mixer cannot deliver the held command (a rotor
#: at a limit), 0 when it can, NaN on the rigid body (no rotors).
LOG_CHANNELS: tuple[str, ...] = ("pos_err", "att_err", "att_rate", "T", "tau_sq", "sat_p",
                                 "h", "n_jumps", "z", "at_rotor_limit")
N_LOG = len(LOG_CHANNELS)
_ROTOR_LIMIT = LOG_CHANNELS.index("at_rotor_limit")

#: Per-run termination codes of :attr:`BatchResult.status`.
STATUS_NAMES: tuple[str, ...] = ("t_final", "diverged", "jump_cap", "bad_start")
STATUS_OK, STATUS_DIVERGED, STATUS_JUMP_CAP, STATUS_BAD_START = 0, 1, 2, 3

_PE = LAW_SLICE["p_err"].start
_QE = LAW_SLICE["q_err"].start
_WD = LAW_SLICE["w_d"].start
_SP = LAW_SLICE["sat_p"].start
_H = LAW_SLICE["h"].start
_I_MP = 5  # PARAM_LAYOUT index of M_p
_I_DELTA = 7  # PARAM_LAYOUT index of delta


@njit(cache=True, error_model="numpy")
def _log_row(y, app, M_p, n_jumps, row):
    """The :data:`LOG_CHANNELS` of one sample (``app``: the law output applied)."""
    p0, p1, p2 = app[_PE], app[_PE + 1], app[_PE + 2]
    row[0] = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    qe = (app[_QE], app[_QE + 1], app[_QE + 2], app[_QE + 3])
    row[1] = 2.0 * math.acos(min(1.0, abs(qe[0])))
    et_wd = qrot(qconj(qe), (app[_WD], app[_WD + 1], app[_WD + 2]))
    e0, e1, e2 = y[10] - et_wd[0], y[11] - et_wd[1], y[12] - et_wd[2]
    row[2] = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    row[3] = app[0]
    row[4] = app[1] * app[1] + app[2] * app[2] + app[3] * app[3]
    row[5] = max(abs(app[_SP]), abs(app[_SP + 1]), abs(app[_SP + 2])) / M_p
    row[6] = app[_H]
    row[7] = n_jumps
    row[8] = y[2]


@njit(cache=True, error_model="numpy", nogil=True)
def log_rows(X, L, M_p, J, out):  # pragma: no cover - jit
    """:data:`LOG_CHANNELS` of each row of a one-run log: state ``X`` (N, 13), law output
    ``L`` (N, N_LAW_OUT), jump count ``J`` (N,), into ``out`` (N, len(LOG_CHANNELS))."""
    for k in range(X.shape[0]):
        _log_row(X[k], L[k], M_p, J[k], out[k])
        out[k, _ROTOR_LIMIT] = np.nan


@njit(cache=True, error_model="numpy")
def _rotor_limit(app, PP, f):  # pragma: no cover - jit
    """1.0 when the realistic plant's mixer does not deliver the command ``app[0:4]`` (a rotor
    at a limit: roll/pitch or yaw scaled, or the thrust moved), else 0.0; ``f`` scratch (4)."""
    beta, alpha = _mix_into(app[0], app[1], app[2], app[3], PP, f)
    delivered = f[0] + f[1] + f[2] + f[3]  # the allocation's thrust row is (1, 1, 1, 1)
    moved = abs(delivered - app[0]) > 1e-9 * (1.0 + abs(app[0]))
    return 1.0 if (beta < 1.0 or alpha < 1.0 or moved) else 0.0


def _batch_loop(step, log_row, realistic=False):
    """Source of the compiled batch loop around the step kernel ``step`` and the log-row
    function ``log_row`` (see :func:`batch_kernel`); ``realistic``: the plant is
    :mod:`mrpquad_models.realistic` (17 states, its RK4 kernel, mixer and steady wind; the
    measurement is the rigid body's 13 outputs, as that plant's noise-free output), else the
    rigid body of eq (6)."""

    def loop(X0, R, ref_of, P, par_of, rule_code, H0, max_jumps, n, dt, substeps, m, J, J_inv,
             g, k_norm, PP, wind, noise_std, keys, every, n_out, LOG, LX, LU, status, last,
             njumps, T_lo, T_hi):
        full = LX.shape[1] > 0
        nx = X0.shape[1]
        for i in prange(X0.shape[0]):
            x = X0[i].copy()
            u7 = np.empty(7)
            fr = np.empty(4)
            Pi = P[par_of[i]]
            delta = Pi[_I_DELTA]
            mem = np.zeros(N_MEM)
            mem[0] = H0[i]
            mem_out = np.empty(N_MEM)
            y = np.empty(N_STATE)
            r = np.empty(N_REF)
            out = np.empty(n_out)
            other = np.empty(n_out)
            row = np.empty(N_LOG)
            st, lst = STATUS_OK, n
            for k in range(n + 1):
                _measure(x[:N_STATE], k, noise_std, keys[i], y)
                r[:] = R[ref_of[i], k]
                s, _ = step(y, r, k * dt, mem, Pi, delta, rule_code, max_jumps, out, other,
                            mem_out)
                if s < 0:
                    st, lst = (STATUS_BAD_START, -1) if k == 0 else (STATUS_DIVERGED, k - 1)
                    break
                app = other if s & STEP_JUMPED else out
                app[0] = min(max(app[0], T_lo), T_hi)  # the thrust clamp (+-inf: none)
                mem[:] = mem_out
                if full or k % every == 0:
                    log_row(y, app, Pi[_I_MP], mem[1], row)
                    row[_ROTOR_LIMIT] = _rotor_limit(app, PP, fr) if realistic else np.nan
                if full:
                    LX[i, k] = x
                    LU[i, k, 0:4] = app[0:4]
                    LU[i, k, 4] = row[6]
                if k % every == 0:
                    LOG[i, k // every] = row
                if s & STEP_CAPPED:
                    st, lst = STATUS_JUMP_CAP, k
                    break
                if k == n:
                    break
                if realistic:
                    for c in range(4):
                        u7[c] = app[c]
                    for c in range(3):
                        u7[4 + c] = wind[c]
                    x = _rl_rk4_kernel(x, u7, dt, substeps, PP, J, J_inv)
                else:
                    x = _rk4_kernel(x, app[0], app[1], app[2], app[3], dt, substeps, m, J,
                                    J_inv, g, k_norm)
                finite = True
                for c in range(nx):
                    finite = finite and np.isfinite(x[c])
                if not finite:
                    st, lst = STATUS_DIVERGED, k
                    break
            status[i] = st
            last[i] = lst
            njumps[i] = mem[1]

    return loop


@cache
def batch_kernel(step, log_row=_log_row, realistic: bool = False):
    """The compiled ``prange`` batch loop around the step kernel ``step`` and the log-row
    function ``log_row`` (compiled once per process and triple; the loop's source is
    :func:`_batch_loop`; ``out``/``other`` are sized by the loop's ``n_out`` argument).

    Parameters
    ----------
    step : numba dispatcher
        Step kernel (signature of :func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel`).
    log_row : numba dispatcher
        Log-row function of the controller.
    realistic : bool
        The realistic plant (:mod:`mrpquad_models.realistic`) instead of the rigid body.

    Returns
    -------
    numba dispatcher
        The compiled loop.
    """
    return njit(parallel=True, error_model="numpy")(_batch_loop(step, log_row, realistic))


class BatchController(NamedTuple):
    """A row of :data:`CONTROLLERS`.

    Attributes
    ----------
    step : numba dispatcher
        Step kernel with the signature of :func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel`.
    rule : str or None
        Rule code name (:data:`~mrpquad_ctrl.hybrid.RULE_CODES`) passed to the step; None:
        each run's ``params.jump_rule``.
    description : str
    n_out : int
        Size of the step's output vectors ``out`` and ``other``.
    log_row : numba dispatcher
        ``log_row(y, app, M_p, n_jumps, row)``: the :data:`LOG_CHANNELS` of one sample from
        the measured state ``y`` and the applied output ``app`` (in the step's layout).
    param_vector : callable
        ``ControllerParams -> (n_param,)`` parameter vector of the step's kernel (starting with
        :meth:`ControllerParams.as_array`, so ``M_p`` and ``delta`` sit at the law's indices).
    """

    step: object
    rule: str | None
    description: str
    n_out: int = N_LAW_OUT
    log_row: object = _log_row
    param_vector: object = ControllerParams.as_array


_LEE_PE = LEE_SLICE["p_err"].start
_LEE_ATT = LEE_SLICE["att_err"].start
_LEE_EW = LEE_SLICE["e_W"].start
_QH_PE = QH_SLICE["p_err"].start
_QH_ATT = QH_SLICE["att_err"].start
_QH_WE = QH_SLICE["w_err"].start
_QH_H = QH_SLICE["h"].start
_QH_SP = QH_SLICE["law"].start + _SP


@njit(cache=True, error_model="numpy")
def _norm3(a, k):
    return math.sqrt(a[k] * a[k] + a[k + 1] * a[k + 1] + a[k + 2] * a[k + 2])


@njit(cache=True, error_model="numpy")
def _kernel_row(app, pe, att, rate, sat, h, n_jumps, row):
    """The :data:`LOG_CHANNELS` of a baseline's output ``app`` (field offsets given)."""
    row[0] = _norm3(app, pe)
    row[1] = app[att]
    row[2] = _norm3(app, rate)
    row[3] = app[0]
    row[4] = app[1] * app[1] + app[2] * app[2] + app[3] * app[3]
    row[5] = sat
    row[6] = h
    row[7] = n_jumps


@njit(cache=True, error_model="numpy")
def _lee_log_row(y, app, M_p, n_jumps, row):
    """:data:`LOG_CHANNELS` of a :func:`lee_se3_kernel` output (no saturation, ``h = 1``)."""
    _kernel_row(app, _LEE_PE, _LEE_ATT, _LEE_EW, 0.0, 1.0, n_jumps, row)
    row[8] = y[2]


@njit(cache=True, error_model="numpy")
def _quat_log_row(y, app, M_p, n_jumps, row):
    """:data:`LOG_CHANNELS` of a :func:`quat_hybrid_kernel` output (``sat_p`` of the MRP law's
    output it embeds)."""
    sat = max(abs(app[_QH_SP]), abs(app[_QH_SP + 1]), abs(app[_QH_SP + 2])) / M_p
    _kernel_row(app, _QH_PE, _QH_ATT, _QH_WE, sat, app[_QH_H], n_jumps, row)
    row[8] = y[2]


def _lee_params(params: ControllerParams) -> np.ndarray:
    return lee_param_vector(params, None)


def _quat_params(params: ControllerParams) -> np.ndarray:
    return quat_param_vector(params, None)


#: The one table controller name -> batch step kernel (every name of
#: ``mrpquad_ctrl.controllers.CONTROLLER_NAMES``; the baselines through
#: :func:`~mrpquad_ctrl.hybrid.kernel_step`).
CONTROLLERS: dict[str, BatchController] = {
    "mrp_hybrid": BatchController(hybrid_step_kernel, None,
                                  "MRP hybrid backstepping, jump rule of the parameters (35)"),
    "mrp_memoryless": BatchController(hybrid_step_kernel, "memoryless",
                                      "MRP law in the shortest set at every sample (h = 0)"),
    "mrp_noswitch": BatchController(hybrid_step_kernel, "never",
                                    "MRP law in the initial set, never switching"),
    "lee_se3": BatchController(kernel_step(lee_se3_kernel, -1, -1), "never",
                               "Lee-Leok-McClamroch geometric SE(3) tracking (no memory)",
                               N_LEE_OUT, _lee_log_row, _lee_params),
    "quat_hybrid": BatchController(
        kernel_step(quat_hybrid_kernel, _QH_H, QH_SLICE["jump_margin"].start), "never",
        "hybrid quaternion attitude law on the MRP position loop", N_QH_OUT, _quat_log_row,
        _quat_params),
}


def get_controller(name: str) -> BatchController:
    """The :data:`CONTROLLERS` entry ``name`` (ParameterError listing the names if unknown)."""
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown controller {name!r}; valid names: "
                             f"{', '.join(CONTROLLERS)}") from None


@dataclass
class BatchResult:
    """Logs of a batch of sampled-data runs.

    Attributes
    ----------
    t : (K,) array
        Logged sample times (every ``log_every``-th sample, the last one included).
    log : (N, K, N_LOG) array
        :data:`LOG_CHANNELS` per run and logged sample; NaN after a run stopped.
    status : (N,) int array
        :data:`STATUS_NAMES` index per run.
    last : (N,) int array
        Index of the last good sample of each run (-1: the first sample failed).
    n_jumps : (N,) int array
        MRP-set switches of each run.
    dt : float
        Sample period (s).
    log_every : int
    controller : str
    x, u : arrays or None
        With ``full_log``: plant state (N, n+1, 13 or 17) and applied ``T, tau, h`` (N, n+1, 5) at
        every sample (NaN after the stop).
    extra : dict
        Free-form additions of a caller (empty by default).
    """

    t: np.ndarray
    log: np.ndarray
    status: np.ndarray
    last: np.ndarray
    n_jumps: np.ndarray
    dt: float
    log_every: int
    controller: str
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def channel(self, name: str) -> np.ndarray:
        """(N, K) log of the channel ``name``.

        Parameters
        ----------
        name : str
            A :data:`LOG_CHANNELS` name.

        Returns
        -------
        (N, K) ndarray
        """
        return self.log[:, :, LOG_CHANNELS.index(name)]

    @property
    def termination(self) -> list[str]:
        """Per-run termination names."""
        return [STATUS_NAMES[s] for s in self.status]


def _params_stack(params, N: int, vector=ControllerParams.as_array
                  ) -> tuple[list[ControllerParams], np.ndarray, np.ndarray]:
    """(distinct params list, (M, n_param) stack of ``vector(p)``, (N,) index)."""
    if params is None:
        params = ControllerParams()
    if isinstance(params, ControllerParams):
        return [params], np.array(vector(params), float)[None, :], np.zeros(N, dtype=np.int64)
    plist = list(params)
    if len(plist) != N or not all(isinstance(p, ControllerParams) for p in plist):
        raise ParameterError(f"params must be one ControllerParams or a sequence of {N}")
    uniq: dict[int, int] = {}
    distinct: list[ControllerParams] = []
    idx = np.empty(N, dtype=np.int64)
    for i, p in enumerate(plist):
        if id(p) not in uniq:
            uniq[id(p)] = len(distinct)
            distinct.append(p)
        idx[i] = uniq[id(p)]
    return distinct, np.stack([np.asarray(vector(p), float) for p in distinct]), idx


def _thrust_limits(limits, weight: float) -> tuple[float, float]:
    """The loop's clamp bounds of ``thrust_limits`` (None: -inf, inf, no clamp); ``T_hi`` at
    most :data:`~mrpquad_ctrl.vehicles.MAX_THRUST_TO_WEIGHT` times the plant's ``weight``."""
    from ..vehicles import MAX_THRUST_TO_WEIGHT

    if limits is None:
        return -math.inf, math.inf
    try:
        lo, hi = (float(v) for v in limits)
    except (TypeError, ValueError):
        raise ParameterError(f"thrust_limits must be two numbers (T_lo, T_hi) in N, got "
                             f"{limits!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"thrust_limits must be finite with T_lo < T_hi, got "
                             f"({lo:g}, {hi:g})")
    if hi > MAX_THRUST_TO_WEIGHT * weight:
        raise ParameterError(f"thrust_limits T_hi = {hi:g} N is more than "
                             f"{MAX_THRUST_TO_WEIGHT:g} times the plant's weight m g = "
                             f"{weight:.4g} N (the plausible thrust-to-weight); allowed: T_hi "
                             f"<= {MAX_THRUST_TO_WEIGHT * weight:.4g} N")
    return lo, hi


def simulate_batch(X0, trajectory: Trajectory | None = None, *, t_final: float,
                   references: np.ndarray | None = None, ref_index=None,
                   params: ControllerParams | list[ControllerParams] | None = None,
                   dt: float = 0.01, substeps: int = 10, controller: str = "mrp_hybrid",
                   h0=None, max_jumps: int = 100, log_every: int = 1, full_log: bool = False,
                   plant: PlantParams | RotorcraftParams | None = None, noise_std=None,
                   noise_keys=None, wind=None,
                   thrust_limits: tuple[float, float] | None = None) -> BatchResult:
    """Simulate N sampled-data closed-loop runs together (compiled, parallel over runs).

    Parameters
    ----------
    X0 : (N, 13) or (N, 17) array_like
        Initial plant states (unit quaternions): 13 for the rigid body, 17 (the rigid body's
        13 and the rotor speeds, rad/s; :func:`mrpquad_models.realistic_initial_state`) for
        the realistic plant.
    trajectory : Trajectory, optional
        Reference shared by every run; sampled once (:meth:`Trajectory.sample_many`).
    t_final : float
        Horizon (s); ``n = round(t_final / dt)`` samples after the first.
    references : (M, n+1, 25) array, optional
        Per-run reference samples instead of ``trajectory``.
    ref_index : (N,) int array_like, optional
        The block of ``references`` each run uses (default: run i uses block i, or block 0
        if M = 1).
    params : ControllerParams or sequence of N, optional
        Gains and model, shared or per run (default the paper's).
    dt, substeps : float, int
        Sample period (s) and plant RK4 steps per sample, as :func:`simulate_sampled`.
    controller : str
        A :data:`CONTROLLERS` name.
    h0 : None, +1, -1 or (N,) array
        Initial MRP sets; None (0): the shortest set at the first sample.
    max_jumps : int
        Zeno cap (the run stops with ``"jump_cap"``).
    log_every : int
        Log every ``log_every``-th sample (``n`` must be a multiple of it).
    full_log : bool
        Also keep the full state and commands at every sample (memory: ~150 B per sample
        and run).
    plant : PlantParams or RotorcraftParams, optional
        Plant of every run: the rigid body of eq (6) (default :class:`PlantParams`, the
        paper's vehicle) or the realistic plant of :mod:`mrpquad_models.realistic` (rotor
        lag and limits, mixer, drag), each run equal to :func:`mrpquad_ctrl.simulate_sampled`
        on :func:`mrpquad_models.realistic_iosys` of the same parameters.
    noise_std : (13,) array_like, optional
        Standard deviation of additive measurement noise per state component.
    noise_keys : (N,) uint64 array, optional
        Per-run noise keys (required with ``noise_std``); the noise of run i is a pure
        function of ``noise_keys[i]`` and the sample index.
    wind : (3,) array_like, optional
        Steady wind (m/s, inertial) of the realistic plant (default none).
    thrust_limits : (T_lo, T_hi), optional
        Plant option: the thrust applied is the command clamped to ``[T_lo, T_hi]`` (N) for
        every controller alike (an actuator that cannot give more or less), e.g.
        ``(0, T_max)`` of the rotors; the logs (``T``, ``u``) hold the thrust applied.
        ``T_hi`` is at most ``MAX_THRUST_TO_WEIGHT`` (20) times the plant's weight ``m g``
        (:data:`mrpquad_ctrl.vehicles.MAX_THRUST_TO_WEIGHT`).
        Default: applied as commanded (the loop clamps to ``[-inf, inf]``, bit for bit the
        command).

    Returns
    -------
    BatchResult

    Raises
    ------
    StateError
        Bad initial states. ParameterError for bad options.
    """
    plant = PlantParams() if plant is None else plant
    realistic = isinstance(plant, RotorcraftParams)
    if not (realistic or isinstance(plant, PlantParams)):
        raise ParameterError(f"plant must be a PlantParams (rigid body) or RotorcraftParams "
                             f"(realistic plant), got {type(plant).__name__}")
    nx = N_REALISTIC_STATE if realistic else N_STATE
    X = np.ascontiguousarray(np.asarray(X0, dtype=float))
    if X.ndim != 2 or X.shape[1] != nx or X.shape[0] == 0:
        raise StateError(f"X0 must have shape (N, {nx}) with N >= 1 for the "
                         f"{'realistic plant' if realistic else 'rigid body'}, got {X.shape}")
    if realistic and not np.all(np.isfinite(X[:, N_STATE:])):
        i = int(np.flatnonzero(~np.all(np.isfinite(X[:, N_STATE:]), axis=1))[0])
        raise StateError(f"the rotor speeds of run {i} are not finite: {X[i, N_STATE:]}")
    if realistic and not np.all((X[:, N_STATE:] >= 0.0) & (X[:, N_STATE:] <= plant.omega_max)):
        i = int(np.flatnonzero(~np.all((X[:, N_STATE:] >= 0.0)
                                       & (X[:, N_STATE:] <= plant.omega_max), axis=1))[0])
        raise StateError(f"the rotor speeds of run {i} must lie in [0, omega_max = "
                         f"{plant.omega_max:g}] rad/s, got {X[i, N_STATE:]}")
    N = X.shape[0]
    t_final = _check_time("t_final", t_final)
    dt = _check_time("dt", dt)
    if dt > t_final:
        raise ParameterError(f"dt = {dt:g} s is longer than t_final = {t_final:g} s")
    substeps = _check_count("substeps", substeps, 1, MAX_SUBSTEPS)
    max_jumps = _check_count("max_jumps", max_jumps, 0)
    n = round(t_final / dt)
    log_every = _check_count("log_every", log_every, 1)
    if n % log_every:
        raise ParameterError(f"the {n} samples after the first must be a multiple of "
                             f"log_every = {log_every}")
    spec = get_controller(controller)
    distinct, P, par_of = _params_stack(params, N, spec.param_vector)
    if spec.rule is None:
        rules = {p.jump_rule for p in distinct}
        if len(rules) != 1:
            raise ParameterError(f"runs of one batch must share the jump rule, got {rules}")
        rule = rules.pop()
    else:
        rule = spec.rule
    ts = np.arange(n + 1) * dt
    if references is None:
        if not isinstance(trajectory, Trajectory):
            raise ParameterError("give a trajectory or per-run reference samples")
        R = trajectory.sample_many(ts)[None]
    else:
        R = np.asarray(references, dtype=float)
        if R.ndim != 3 or R.shape[1:] != (n + 1, N_REF):
            raise ParameterError(f"references must have shape (M, {n + 1}, {N_REF}), "
                                 f"got {R.shape}")
    R = np.ascontiguousarray(R)
    if ref_index is None:
        ref_of = np.zeros(N, np.int64) if R.shape[0] == 1 else np.arange(N, dtype=np.int64)
    else:
        ref_of = np.asarray(ref_index, dtype=np.int64)
    if ref_of.shape != (N,) or ref_of.min() < 0 or ref_of.max() >= R.shape[0]:
        raise ParameterError(f"ref_index must be {N} indices into the {R.shape[0]} references")
    code, i = _input_status(np.ascontiguousarray(X[:, :N_STATE]), R[ref_of, 0], 1e-6)
    if code:
        raise StateError(f"initial state or reference of run {i} is not valid (non-finite "
                         f"or non-unit quaternion): x0 = {X[i]}")
    try:
        H0 = np.zeros(N) if h0 is None else np.broadcast_to(np.asarray(h0, float), (N,)).copy()
    except (TypeError, ValueError):
        raise StateError(f"h0 must be None, +1, -1 or {N} of them, got {h0!r}") from None
    if not np.all(np.isin(H0, (-1.0, 0.0, 1.0))):
        raise StateError("h0 must be None, +1 or -1")
    if realistic:
        PP = plant.as_vector()
        J, J_inv = plant.J, plant.J_inv
        m, g, k_norm = plant.mass, plant.g, plant.k_norm
    else:
        PP = np.zeros(N_PVEC)
        J, J_inv, m, g, k_norm = plant.J, plant.J_inv, plant.m, plant.g, plant.k_norm
    try:
        W = np.zeros(3) if wind is None else np.asarray(wind, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"wind must be 3 finite values (m/s), got {wind!r}") from None
    if W.shape != (3,) or not np.all(np.isfinite(W)):
        raise ParameterError(f"wind must be 3 finite values (m/s), got {wind!r}")
    if wind is not None and not realistic:
        raise ParameterError("wind acts on the realistic plant only (plant=RotorcraftParams)")
    ns = np.zeros(N_STATE) if noise_std is None else np.asarray(noise_std, dtype=float)
    if ns.shape != (N_STATE,) or not np.all(ns >= 0.0):
        raise ParameterError(f"noise_std must be {N_STATE} values >= 0")
    if noise_keys is None:
        if np.any(ns > 0):
            raise ParameterError("noise_std needs noise_keys (one seed per run)")
        keys = np.zeros(N, dtype=np.uint64)
    else:
        try:
            keys = np.asarray(noise_keys, dtype=np.uint64)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(f"noise_keys must be {N} integers in [0, 2**64), got "
                                 f"{noise_keys!r}") from None
        if keys.shape != (N,):
            raise ParameterError(f"noise_keys must have shape ({N},)")
    K = n // log_every + 1
    LOG = np.full((N, K, N_LOG), np.nan)
    LX = np.full((N, n + 1 if full_log else 0, nx), np.nan)
    LU = np.full((N, n + 1 if full_log else 0, 5), np.nan)
    status = np.empty(N, np.int64)
    last = np.empty(N, np.int64)
    njumps = np.empty(N)
    assert P.shape[1] >= N_PARAM
    T_lo, T_hi = _thrust_limits(thrust_limits, float(m) * float(g))
    with _BATCH_LOCK:
        batch_kernel(spec.step, spec.log_row, realistic)(
            X, R, ref_of, P, par_of, RULE_CODES[rule], H0, max_jumps, n, dt, substeps,
            float(m), J, J_inv, float(g), float(k_norm), PP, W, ns, keys, log_every,
            spec.n_out, LOG, LX, LU, status, last, njumps, T_lo, T_hi)
    return BatchResult(ts[::log_every], LOG, status, last, njumps.astype(np.int64), dt,
                       log_every, controller, LX if full_log else None,
                       LU if full_log else None)
