"""Simulators of the closed loop: hybrid (event-located jumps) and sampled-data (ZOH).

Both run a :class:`~mrpquad_ctrl.iosys.ClosedLoop` -- the python-control interconnection of
plant, controller and reference -- and own the hybrid memory (the controller's ``mrp_set``).

* :func:`simulate_hybrid`: flows integrated by DOP853 -- for the rigid-body plant in one
  compiled function (:mod:`mrpquad_ctrl.flow`: the kernels of ``sys.dynamics``, solve_ivp's
  step control), otherwise by ``scipy.integrate.solve_ivp`` on the interconnection's own
  right-hand side ``sys.dynamics`` (not a second model); the jump set of the chosen rule is
  an event located on the dense output; the jump flips the MRP set; the log is a hybrid arc
  in (t, j); a jump cap guards against Zeno behaviour. Jumps have priority over flows on the
  boundary, as in the HyEQ convention.
* :func:`simulate_sampled`: the controller block evaluated at a fixed rate (default 0.01 s,
  Section VI) with its output held (zero-order hold); the plant integrated between samples
  by the plant's fixed-step RK4 (:func:`mrpquad_models.rk4_step`, the same right-hand side
  kernel as the plant block); the jump rule checked at each sample.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from mrpquad_models.quadrotor import PlantParams, _output_kernel, _rk4_kernel

from .errors import ParameterError, StateError
from .flow import _Z0, closed_loop_model, closed_loop_rhs, flow_arc, plant_outputs
from .hybrid import (
    _M_H,
    _M_NJ,
    STEP_CAPPED,
    STEP_JUMPED,
    HybridController,
    JumpCheck,
    check_jump,
    hybrid_step_kernel,
    jump_margin,
    jump_margin_kernel,
    memory_array,
    memory_from_array,
    shortest_set,
)
from .iosys import ClosedLoop
from .law import (
    LAW_SLICE,
    N_LAW_OUT,
    QUAT_TOL,
    _input_status,
    control_law_batch,
    control_law_fast,
)
from .params import JUMP_RULES
from .reference_tape import record_tape
from .signals import INPUT_NAMES, N_STATE, STATE_SLICE

_Q = STATE_SLICE["q"]
#: The jump record of a controller that reports no V2 (a baseline): NaN values.
_NO_CHECK = JumpCheck(True, *(float("nan"),) * 5)
_TH = LAW_SLICE["theta_err"]


@dataclass(frozen=True)
class JumpEvent:
    """One switch of the MRP set (under ``"v2_decrease"``, a refused one is not logged).

    Attributes
    ----------
    t : float
        The switching time (s).
    j : int
        The jump counter after it.
    h_before, h_after : int
        The MRP sets before and after.
    theta_norm : float
        ``|theta_err|`` in the set before the switch.
    V2_before, V2_after, V2_mrp_before, V2_mrp_after : float
        As in :class:`~mrpquad_ctrl.hybrid.JumpCheck` (NaN for a controller without V2).
    """

    t: float
    j: int
    h_before: int
    h_after: int
    theta_norm: float
    V2_before: float
    V2_after: float
    V2_mrp_before: float
    V2_mrp_after: float


@dataclass
class SimResult:
    """A simulated hybrid arc.

    Attributes
    ----------
    kind : {"continuous", "sampled"}
    t, j : (N,) arrays
        Hybrid time: ordinary time and jump count. A jump appears as two rows with equal
        ``t`` and consecutive ``j``.
    x : (N, 13) array
        Plant state (``p, v, q, w``).
    h : (N,) array
        MRP set in force at each row.
    ref : (N, 25) array
        Reference samples.
    law : (N, N_LAW_OUT) array
        Law diagnostics at each row (:data:`~mrpquad_ctrl.law.LAW_SLICE`). For the sampled
        simulator these are exactly the values whose ``T, tau`` were applied (ZOH).
    jumps : list of JumpEvent
    termination : str
        ``"t_final"``; ``"jump_cap"``; ``"diverged"`` (the state or the law's output stopped
        being finite, or the law refused the measured state: see ``message``); or
        ``"solver_failure: ..."``. The rows up to the last good sample are kept.
    dt : float or None
        Sample period (sampled) or None.
    message : str
        Why the run ended early ("" for ``"t_final"``), with the time.
    solver : str
        How a continuous run integrated its flows (``SOLVER_COMPILED``,
        ``SOLVER_SCIPY_FAST`` or ``SOLVER_SCIPY`` of this module); "" for sampled runs.
    """

    kind: str
    t: np.ndarray
    j: np.ndarray
    x: np.ndarray
    h: np.ndarray
    ref: np.ndarray
    law: np.ndarray
    jumps: list[JumpEvent] = field(default_factory=list)
    termination: str = "t_final"
    dt: float | None = None
    message: str = ""
    solver: str = ""

    @property
    def completed(self) -> bool:
        """Whether the run reached ``t_final``."""
        return self.termination == "t_final"

    def diag(self, name: str) -> np.ndarray:
        """Column(s) of the law diagnostics, e.g. ``res.diag("theta_err")`` -> (N, 3).

        Parameters
        ----------
        name : str
            A block of :data:`~mrpquad_ctrl.law.LAW_BLOCKS` (``"T"``, ``"tau"``,
            ``"theta_err"``, ``"V2"`` ...).

        Returns
        -------
        ndarray
            (N,) for a scalar block, (N, n) otherwise; rows as :attr:`t`.

        Raises
        ------
        KeyError
            ``name`` is not a diagnostic; the message lists the ones there are.
        """
        if name not in LAW_SLICE:
            raise KeyError(f"no diagnostic {name!r}; the law's diagnostics are "
                           f"{', '.join(LAW_SLICE)}")
        sl = LAW_SLICE[name]
        col = self.law[:, sl]
        return col[:, 0] if sl.stop - sl.start == 1 else col


def initial_state(p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), yaw: float = 0.0, q=None,
                  w=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Plant state vector from position, velocity, attitude (yaw about z, or a quaternion).

    Parameters
    ----------
    p : (3,) array_like
        Position (m, inertial, z up).
    v : (3,) array_like
        Velocity (m/s, inertial).
    yaw : float
        Heading about the inertial z axis (rad), used when ``q`` is None.
    q : (4,) array_like, optional
        Attitude quaternion body -> inertial (Hamilton, scalar first).
    w : (3,) array_like
        Angular velocity (rad/s, body frame).

    Returns
    -------
    (13,) ndarray
        ``p, v, q, w`` (:mod:`mrpquad_ctrl.signals`).

    Raises
    ------
    StateError
        Wrong sizes, an entry (or ``yaw``) that is NaN or infinite, or a quaternion ``q``
        that is not unit norm to within :data:`~mrpquad_ctrl.law.QUAT_TOL` (the message
        names the argument).
    """
    from .law import QUAT_TOL

    parts = {}
    for name, val, size in (("p", p, 3), ("v", v, 3), ("q", q, 4), ("w", w, 3)):
        if name == "q" and q is None:
            try:
                yaw_f = float(yaw)
            except (TypeError, ValueError):
                raise StateError(f"yaw must be a real number of radians, got {yaw!r}") from None
            if not np.isfinite(yaw_f):
                raise StateError(f"yaw must be finite, got {yaw!r}")
            val = (np.cos(yaw_f / 2.0), 0.0, 0.0, np.sin(yaw_f / 2.0))
        try:
            a = np.asarray(val, dtype=float)
        except (TypeError, ValueError):
            raise StateError(f"{name} must be {size} real numbers, got {val!r}") from None
        if a.shape != (size,):
            raise StateError(f"{name} must have {size} entries, got shape {a.shape} "
                             f"(initial state must have {N_STATE} entries)")
        if not np.all(np.isfinite(a)):
            raise StateError(f"{name} must be finite, got {a.tolist()}")
        parts[name] = a
    nq = float(np.linalg.norm(parts["q"]))
    if abs(nq - 1.0) > QUAT_TOL:
        raise StateError(f"q must be a unit quaternion (scalar first) to within {QUAT_TOL:g}, "
                         f"got |q| = {nq:.12g}; normalise it")
    return np.concatenate([parts["p"], parts["v"], parts["q"], parts["w"]])


#: Upper bound on the samples / log rows of one run (memory: ~1 kB per row).
MAX_ROWS = 10_000_000
#: Upper bound on the plant RK4 steps per sample (one compiled call cannot be interrupted).
MAX_SUBSTEPS = 10_000


def _check_time(name: str, value, *, allow_inf: bool = False) -> float:
    """A finite (or +inf where allowed) time > 0, else ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a real number of seconds, got {value!r}")
    v = float(value)
    if not (v > 0.0 and (np.isfinite(v) or (allow_inf and v == np.inf))):
        raise ParameterError(f"{name} must be {'> 0' if allow_inf else 'finite and > 0'} s, "
                             f"got {value!r}")
    return v


def _check_count(name: str, value, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"in {lo} .. {hi}"
        raise ParameterError(f"{name} must be {bound}, got {value}")
    return int(value)


def _check_rows(n: float, what: str) -> None:
    if n > MAX_ROWS:
        raise ParameterError(f"{what} would need {n:.3g} rows, more than the limit "
                             f"{MAX_ROWS:.0e}: shorten the run or use a longer step")


def check_initial_state(x0, nstates: int = N_STATE) -> np.ndarray:
    """Validated copy of an initial plant state.

    Parameters
    ----------
    x0 : array_like
        The initial state.
    nstates : int
        The plant's number of states; for the rigid-body layout (13) the quaternion
        ``x0[6:10]`` must also be unit norm.

    Returns
    -------
    ndarray
        A float copy.

    Raises
    ------
    StateError
        Wrong length, non-finite entries, or a non-unit quaternion.
    """
    x = np.array(x0, dtype=float)
    if x.shape != (nstates,) or not np.all(np.isfinite(x)):
        raise StateError(f"x0 must be a finite vector of {nstates} entries, got {x0!r}")
    if nstates == N_STATE:
        nq = np.linalg.norm(x[_Q])
        if abs(nq - 1.0) > 1e-6:
            raise StateError(f"x0 quaternion must be unit norm, got |q| = {nq:.6g}")
    return x


def _measure(cl: ClosedLoop, t: float, x: np.ndarray) -> np.ndarray:
    """Plant outputs (the controller's measured-state inputs)."""
    return cl.plant.output(t, x, np.zeros(cl.plant.ninputs))


def _diagnostics(cl: ClosedLoop, t, x, h):
    if _compiled_plant(cl) is not None and len(t):
        Y = plant_outputs(np.ascontiguousarray(x, dtype=float))  # the plant's output kernel
    else:
        Y = np.array([_measure(cl, ti, xi) for ti, xi in zip(t, x)])
    R = cl.trajectory.sample_many(np.asarray(t))
    return R, control_law_batch(Y, R, np.asarray(h, dtype=float), cl.params)


def _jump_event(cl, t, x, h, j, rule, located=False) -> tuple[bool, JumpEvent | None]:
    """Jump rule at (t, x). ``located``: x is an event root of the jump margin, so the
    switch is due even if rounding left the margin a hair below zero."""
    P = cl.params.as_array()
    y = _measure(cl, t, x)
    chk = check_jump(y, cl.trajectory.sample(t), h, P, cl.params.delta, rule, located)
    if not (chk.jump or located):
        return False, None
    return True, JumpEvent(t=t, j=j + 1, h_before=h, h_after=-h, theta_norm=chk.theta_norm,
                           V2_before=chk.V2_before, V2_after=chk.V2_after,
                           V2_mrp_before=chk.V2_mrp_before, V2_mrp_after=chk.V2_mrp_after)


def _compiled_plant(cl: ClosedLoop):
    """The plant's :class:`~mrpquad_models.quadrotor.PlantParams` when the closed loop's
    plant is the compiled rigid body without extra inputs, else None."""
    from mrpquad_models.quadrotor import PlantParams

    pp = getattr(cl.plant, "plant_params", None)
    if isinstance(pp, PlantParams) and list(cl.plant.input_labels) == list(INPUT_NAMES):
        return pp
    return None


def _fast_dynamics(cl: ClosedLoop, pp, delta: float, rule: str):
    """``(dynamics(t, x, h), margin(t, x, h))``: the flow equal to ``cl.sys.dynamics`` (same
    kernels, same order of operations) and the jump margin of :func:`jump_margin`, compiled,
    without python-control's per-call overhead. ``dynamics`` raises StateError (the law's
    message) where the law refuses the state; ``margin`` returns NaN there."""
    P = cl.params.as_array()
    sample = cl.trajectory.sample
    law_out = np.empty(N_LAW_OUT)
    scratch = np.empty(N_LAW_OUT)
    paper = float(rule == "paper")

    def dynamics(t, x, h):
        xa = np.ascontiguousarray(x, dtype=float)
        dx = np.empty(N_STATE)
        r = sample(float(t))
        if not closed_loop_rhs(xa, r, float(h), P, pp.m, pp.J, pp.J_inv, pp.g, pp.k_norm,
                                law_out, dx):
            control_law_fast(_measure(cl, t, xa), r, h, P)  # raises the law's StateError
            raise StateError("control law output is not finite")
        return dx

    def margin(t, x, h):
        y = _output_kernel(np.ascontiguousarray(x, dtype=float))
        return jump_margin_kernel(y, sample(float(t)), _Z0, float(h), P, delta, paper, law_out,
                                  scratch)

    return dynamics, margin


def _check_tol(name: str, value, positive: bool):
    """A tolerance: a finite real (``> 0`` if ``positive``, else ``>= 0``) or a (13,) array
    of them (per state component, as solve_ivp accepts), else ParameterError naming it."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number or a ({N_STATE},) array, "
                             f"got {value!r}") from None
    if isinstance(value, (bool, np.bool_, str, bytes)) or arr.shape not in ((), (N_STATE,)):
        raise ParameterError(f"{name} must be a real number or a ({N_STATE},) array, "
                             f"got {value!r}")
    bad = ~np.isfinite(arr) | ((arr <= 0.0) if positive else (arr < 0.0))
    if np.any(bad):
        raise ParameterError(f"{name} must be finite and {'> 0' if positive else '>= 0'}, "
                             f"got {value!r}")
    return float(arr) if arr.ndim == 0 else arr


#: rtol floor of solve_ivp (and of the compiled flow): 100 machine epsilons.
_RTOL_FLOOR = 100.0 * float(np.finfo(float).eps)

#: ``SimResult.solver`` of the three ways the continuous simulator can integrate a flow.
SOLVER_COMPILED = "compiled DOP853 (flow.flow_arc)"
SOLVER_SCIPY_FAST = "solve_ivp + compiled right-hand side"
SOLVER_SCIPY = "solve_ivp + python-control dynamics"


def _flow_plan(cl: ClosedLoop, fast: bool | None, method, scalar_tol: bool
               ) -> tuple[object, object, str]:
    """``(plant params or None, reference tape or None, solver)`` for simulate_hybrid."""
    pp = _compiled_plant(cl)
    if fast and pp is None:
        raise ParameterError("fast=True needs the compiled rigid-body plant "
                             "(mrpquad_models.quadrotor_iosys) without extra inputs")
    if pp is None or fast is False:
        return None, None, SOLVER_SCIPY
    if method != "DOP853" or not scalar_tol:
        return pp, None, SOLVER_SCIPY_FAST
    tape, _why = record_tape(cl.trajectory)
    return pp, tape, SOLVER_COMPILED if tape is not None else SOLVER_SCIPY_FAST


def simulate_hybrid(cl: ClosedLoop, x0, t_final: float, h0: int | None = None,
                    jump_rule: str | None = None, max_jumps: int = 100, log_dt: float = 0.01,
                    rtol: float = 1e-9, atol: float = 1e-10, method: str = "DOP853",
                    max_step: float = np.inf,
                    progress: Callable[[float], None] | None = None,
                    fast: bool | None = None) -> SimResult:
    """Simulate the hybrid closed loop (35): flows integrated, jumps located as events.

    Each flow arc (the MRP set fixed) is integrated until ``t_final`` or until the state
    reaches the jump set of the rule (the event ``jump_margin >= 0``, located on the
    solver's dense output); there the set flips and the next arc starts.

    Parameters
    ----------
    cl : ClosedLoop
        From :func:`~mrpquad_ctrl.iosys.closed_loop_iosys`.
    x0 : (13,) array_like
        Initial plant state.
    t_final : float
        End time (s).
    h0 : {+1, -1}, optional
        Initial MRP set; default the shortest set at ``x0`` (no initial jump).
    jump_rule : {"paper", "v2_decrease"}, optional
        Default ``cl.params.jump_rule``.
    max_jumps : int
        Jump cap (Zeno guard); the run stops with ``termination = "jump_cap"``.
    log_dt : float
        Spacing of logged rows (s), plus a row at ``t_final``; jumps are logged in addition.
    rtol, atol, method, max_step
        Solver settings as for ``scipy.integrate.solve_ivp``: ``rtol >= 0`` (below 100
        machine epsilons it is raised to that floor with a warning, as solve_ivp does),
        ``atol > 0`` (the state has exact zeros, so a zero atol has no error scale); either
        may be a (13,) array per state component (then solve_ivp integrates). The jump time
        is located on the dense output to about 4 machine epsilons.
    progress : callable, optional
        Called now and then with the simulated time reached (s), e.g. to draw a bar.
    fast : bool, optional
        Default (None): when the plant is the compiled rigid body
        (:func:`mrpquad_models.quadrotor_iosys`) the flow is integrated compiled, without
        Python in the loop -- with ``method="DOP853"`` and a reference whose ``_fill`` can be
        recorded (:mod:`mrpquad_ctrl.reference_tape`; the built-in trajectories can) by
        :func:`mrpquad_ctrl.flow.flow_arc` (the whole arc, DOP853 with solve_ivp's step
        control, one set of kernels); otherwise by ``solve_ivp`` on the compiled closed-loop
        right-hand side :func:`mrpquad_ctrl.flow.closed_loop_rhs`. ``False``: ``solve_ivp``
        on python-control's ``cl.sys.dynamics``. ``True`` for another plant raises
        ParameterError. All three integrate the same equations; :attr:`SimResult.solver`
        says which one ran.

    Returns
    -------
    SimResult
        ``kind = "continuous"``: the hybrid arc in (t, j) with the jumps. A run the law
        refuses on the way (its state diverged) is returned with ``termination =
        "diverged"`` and the time and reason in ``message``.

    Examples
    --------
    >>> import numpy as np
    >>> import mrpquad_ctrl as mq
    >>> from mrpquad_ctrl.trajectory import PaperTrajectory
    >>> cl = mq.closed_loop_iosys(PaperTrajectory())
    >>> res = mq.simulate_hybrid(cl, mq.initial_state(yaw=1.5 * np.pi), t_final=2.0)
    >>> res.termination, len(res.jumps), res.t.size, res.solver
    ('t_final', 0, 201, 'compiled DOP853 (flow.flow_arc)')
    """
    if cl.params.has_integral:
        raise ParameterError(
            "the continuous hybrid simulator integrates the plant's 13 states only; the "
            "law's integral action (k_i > 0 or k_iw > 0, D11) has controller states, which "
            "simulate_sampled (HybridController) carries: run simulate_sampled, or pass "
            "params.replace(k_i=0.0, k_iw=0.0) for a continuous run without them")
    rtol, atol = _check_tol("rtol", rtol, False), _check_tol("atol", atol, True)
    pp, tape, solver = _flow_plan(cl, fast, method,
                                  np.ndim(rtol) == 0 and np.ndim(atol) == 0)
    x = check_initial_state(x0)
    t_final = _check_time("t_final", t_final)
    log_dt = _check_time("log_dt", log_dt)
    max_step = _check_time("max_step", max_step, allow_inf=True)
    max_jumps = _check_count("max_jumps", max_jumps, 0)
    _check_rows(t_final / log_dt, f"t_final / log_dt = {t_final:g} / {log_dt:g}")
    rule = cl.params.jump_rule if jump_rule is None else jump_rule
    if rule not in JUMP_RULES:
        raise ParameterError(f"jump_rule must be one of {JUMP_RULES}, got {rule!r}")
    if tape is not None and rtol < _RTOL_FLOOR:
        warnings.warn(f"rtol = {rtol:g} is below 100 machine epsilons; using "
                      f"{_RTOL_FLOOR:g}", UserWarning, stacklevel=2)
        rtol = _RTOL_FLOOR
    P = cl.params.as_array()
    delta = cl.params.delta
    dynamics = margin = None
    if pp is not None and tape is None:
        dynamics, margin = _fast_dynamics(cl, pp, delta, rule)
    h = shortest_set(_measure(cl, 0.0, x), cl.trajectory.sample(0.0), P) if h0 is None else h0
    if h not in (1, -1):
        raise StateError(f"h0 must be +1 or -1, got {h0!r}")
    u_dist = np.zeros(cl.sys.ninputs)
    ts, js, xs, hs, jumps = [0.0], [0], [x.copy()], [h], []
    t, j, termination, located = 0.0, 0, "t_final", False
    message = ""
    failure: list[str] = []  # why the right-hand side could not be evaluated (divergence)
    next_report = [0.0]  # next simulated time at which to call progress
    grid = np.arange(0.0, t_final + 0.5 * log_dt, log_dt)[1:]
    grid = grid[grid < t_final - 1e-9 * log_dt]
    grid = np.append(grid, t_final)  # an arc that reaches t_final logs its end state there

    def law_refusal(tt: float, xx: np.ndarray, hh: int) -> str:
        """Why the right-hand side is not finite at (tt, xx): the law's own message."""
        try:
            control_law_fast(_measure(cl, tt, xx), cl.trajectory.sample(tt), hh, P)
        except StateError as exc:
            return f"t = {tt:.6g} s: {exc}"
        return f"t = {tt:.6g} s: control law output is not finite"

    while True:
        # Jump priority on the boundary (HyEQ): apply any jump due at the current point.
        jumped, ev = _jump_event(cl, t, x, h, j, rule, located)
        located = False
        if jumped:
            if j >= max_jumps:
                termination = "jump_cap"
                break
            jumps.append(ev)
            h, j = -h, j + 1
            ts.append(t), js.append(j), xs.append(x.copy()), hs.append(h)
        if t >= t_final:
            break
        t_eval = grid[grid > t]
        if tape is not None:
            arc = flow_arc(closed_loop_model(tape, P, pp, h, delta, rule == "paper"), t, x,
                           t_final, t_eval, rtol, atol, max_step, progress=progress)
            sol_t, sol_y = arc.t, arc.y
            if arc.status == "failed":
                failure.append(law_refusal(arc.t_end, arc.y_end, h))
            status = {"t_final": 0, "event": 1}.get(arc.status, -1)
            solver_message = "Required step size is less than spacing between numbers."
            t_ev, x_ev = arc.t_end, arc.y_end
        else:
            sol_t, sol_y, status, solver_message, t_ev, x_ev = _scipy_arc(
                cl, t, x, h, t_final, t_eval, dynamics, margin, u_dist, P, delta, rule,
                failure, progress, next_report,
                {"method": method, "rtol": rtol, "atol": atol, "max_step": max_step})
        ts.extend(sol_t), js.extend([j] * sol_t.size), hs.extend([h] * sol_t.size)
        xs.extend(sol_y)
        if failure:
            termination, message = "diverged", f"diverged at {failure[0]}"
            break
        if status == -1:
            termination = f"solver_failure: {solver_message}"
            message = f"solver failure after t = {ts[-1]:.6g} s: {solver_message}"
            break
        if status == 1:  # jump set reached
            t, x = float(t_ev), np.array(x_ev, dtype=float)
            located = True
            if not (sol_t.size and sol_t[-1] == t):  # the root is not already a logged row
                ts.append(t), js.append(j), xs.append(x.copy()), hs.append(h)
            continue
        t, x = t_final, np.array(x_ev, dtype=float)  # = the last row (t_final is in t_eval)
        break
    if termination == "jump_cap":
        message = f"jump cap of {max_jumps} reached at t = {t:.6g} s"
    t_arr, x_arr, h_arr, j_arr = np.array(ts), np.array(xs), np.array(hs), np.array(js)
    if termination == "diverged":  # keep the rows the law still accepts
        ok = np.ones(t_arr.size, dtype=bool)
        for i in range(t_arr.size):
            try:
                control_law_fast(_measure(cl, t_arr[i], x_arr[i]),
                                 cl.trajectory.sample(t_arr[i]), h_arr[i], P)
            except StateError:
                ok[i:] = False
                break
        t_arr, x_arr, h_arr, j_arr = t_arr[ok], x_arr[ok], h_arr[ok], j_arr[ok]
    ref, law = _diagnostics(cl, t_arr, x_arr, h_arr)
    return SimResult("continuous", t_arr, j_arr, x_arr, h_arr, ref, law, jumps,
                     termination, message=message, solver=solver)


def _scipy_arc(cl, t, x, hh, t_final, t_eval, dynamics, margin, u_dist, P, delta, rule,
               failure, progress, next_report, solver_kw):
    """One flow arc by ``solve_ivp``: ``(t, y (N, 13), status, solver message, t_end,
    x_end)`` with status 0 (t_final), 1 (jump set reached at t_end) or -1 (solver failure).
    A right-hand side the law refuses appends its reason to ``failure``."""

    def rhs(tt, xx):
        if progress is not None and tt >= next_report[0]:
            progress(tt)
            next_report[0] = tt + t_final / 200.0
        # A state the law refuses (non-finite, |q| far from 1) means the run diverged:
        # a NaN derivative makes the solver stop with the accepted steps kept.
        try:
            if dynamics is not None:
                return dynamics(tt, xx, hh)
            return cl.sys.dynamics(tt, xx, u_dist, params={"mrp_set": hh})
        except StateError as exc:
            failure.append(f"t = {tt:.6g} s: {exc}")
            return np.full(xx.shape, np.nan)

    def event(tt, xx):
        if margin is not None:
            return margin(tt, xx, hh)
        try:
            return jump_margin(_measure(cl, tt, xx), cl.trajectory.sample(tt), hh, P,
                               delta, rule)
        except StateError:
            return np.nan

    event.terminal = True
    event.direction = 1.0
    sol = solve_ivp(rhs, (t, t_final), x, t_eval=t_eval, events=event, **solver_kw)
    sol_t = np.asarray(sol.t, dtype=float)  # scipy returns [] if no t_eval point was reached
    sol_y = np.asarray(sol.y, dtype=float).reshape(N_STATE, sol_t.size).T
    if sol.status == 1:
        return sol_t, sol_y, 1, sol.message, float(sol.t_events[0][0]), sol.y_events[0][0]
    # status 0: t_eval ends at t_final, so the last row is the end state
    return sol_t, sol_y, sol.status, sol.message, t_final, sol_y[-1] if sol_t.size else x


def _plant_stepper(plant, substeps: int):
    """``step(t, x, u, dt) -> x_next``: ``substeps`` RK4 steps with the command ``u`` (``T,
    tau[0..2]``) held.

    In order of preference: a plant built by :func:`mrpquad_models.quadrotor_iosys` runs its
    compiled RK4 kernel; a plant with a ``sampled_stepper(substeps)`` method (e.g.
    :func:`mrpquad_models.realistic_iosys`) supplies its own compiled stepper; any other
    python-control system runs a generic RK4 on its own update function
    ``plant.dynamics(t, x, u)``, its inputs other than ``T, tau[0..2]`` (wind, noise ...)
    held at zero.
    """
    from mrpquad_models import rk4_step
    from mrpquad_models.quadrotor import PlantParams

    pp = getattr(plant, "plant_params", None)
    if isinstance(pp, PlantParams):
        def step(t, x, u, dt):
            return rk4_step(x, u[0], u[1:4], dt, substeps, pp)
        return step
    hook = getattr(plant, "sampled_stepper", None)
    if callable(hook):
        return hook(substeps)
    labels = list(plant.input_labels)
    missing = [s for s in INPUT_NAMES if s not in labels]
    if missing:
        raise ParameterError(f"the plant {plant.name!r} has no input(s) {missing}: a plant "
                             f"for mrpquad takes the commands {INPUT_NAMES}")
    idx = [labels.index(s) for s in INPUT_NAMES]
    u_full = np.zeros(len(labels))

    def f(t, x, u):
        u_full[idx] = u
        return np.asarray(plant.dynamics(t, x, u_full), dtype=float)

    def step(t, x, u, dt):
        h = dt / substeps
        for i in range(substeps):
            ti = t + i * h
            k1 = f(ti, x, u)
            k2 = f(ti + 0.5 * h, x + 0.5 * h * k1, u)
            k3 = f(ti + 0.5 * h, x + 0.5 * h * k2, u)
            k4 = f(ti + h, x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x
    return step


_U64 = np.uint64


@njit(cache=True)
def _normal(key, counter):  # pragma: no cover - jit
    """Standard normal number from (key, counter): splitmix64 hashing + Box-Muller. A pure
    function of its arguments, so a run's noise does not depend on threads or chunking."""
    out = np.empty(2)
    for j in range(2):
        z = key + _U64(2 * counter + j + 1) * _U64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> _U64(30))) * _U64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> _U64(27))) * _U64(0x94D049BB133111EB)
        z = z ^ (z >> _U64(31))
        out[j] = (float(z >> _U64(11)) + 1.0) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(out[0])) * math.cos(2.0 * math.pi * out[1])


@njit(cache=True)
def _measure_noisy(x, k, noise_std, key, y):  # pragma: no cover - jit
    """Rigid-body plant output (q normalised) of sample ``k`` into ``y``, plus seeded noise
    ``noise_std`` (q re-normalised): the measurement of the compiled sampled loops (one run
    here, the batch of :mod:`mrpquad_ctrl.campaigns.batch`)."""
    y[:] = _output_kernel(x)
    noisy = False
    for c in range(N_STATE):
        if noise_std[c] > 0.0:
            y[c] += noise_std[c] * _normal(key, k * N_STATE + c)
            noisy = True
    if noisy:
        n = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
        for c in range(6, 10):
            y[c] /= n


#: Outcomes of one call of :func:`_sampled_chunk`.
_RUN_ON, _RUN_DONE, _RUN_BAD_INPUT, _RUN_BAD_LAW, _RUN_CAPPED, _RUN_PLANT = range(6)
_LAW_H = LAW_SLICE["h"].start
_LAW_TH = LAW_SLICE["theta_err"].start
_LAW_V2 = LAW_SLICE["V2"].start


@njit(cache=True, error_model="numpy", nogil=True)
def _sampled_chunk(k0, k1, n, x, mem, R, P, delta, rule_code, max_jumps, stop_on_cap, dt,
                   substeps, m, J, J_inv, g, k_norm, noise_std, noise_key, X, H, LAW,
                   JINFO, JFLAG, MEAS, out):  # pragma: no cover - jit
    """Samples ``k0 .. k1 - 1`` of the sampled-data loop of :func:`simulate_sampled`.

    Per sample: measure (:func:`_measure_noisy`), validate the measurement and the reference
    as the law's entry points do, one controller sample by :func:`hybrid_step_kernel` (the
    one call of the law here: jump rule, at most one switch, law in the set in force), log,
    then the plant's RK4 (:func:`mrpquad_models.quadrotor._rk4_kernel`) with ``T, tau``
    held. ``x`` (state at ``t_k0``) and ``mem`` (hybrid memory) are carried in place.

    Returns ``(code, k)``: ``_RUN_ON`` (chunk done), ``_RUN_DONE`` (sample ``n`` logged),
    or the stop at sample ``k``: ``_RUN_BAD_INPUT`` / ``_RUN_BAD_LAW`` (the sample is
    refused; the caller reproduces the law's message), ``_RUN_CAPPED`` (a due jump refused
    by the cap, ``stop_on_cap``), ``_RUN_PLANT`` (the state after the step is not finite).
    ``JINFO[k] = (theta_norm, V2, theta_err)`` of the set in force before a jump.
    """
    y2 = np.empty((1, N_STATE))
    r2 = np.empty((1, R.shape[1]))
    y = y2[0]
    r = r2[0]
    other = np.empty(out.size)
    mem_out = np.empty(mem.size)
    for k in range(k0, k1):
        for i in range(x.size):
            X[k, i] = x[i]
        _measure_noisy(x, k, noise_std, noise_key, y)
        for i in range(N_STATE):
            MEAS[k, i] = y[i]
        for i in range(r.size):
            r[i] = R[k, i]
        code, _row = _input_status(y2, r2, QUAT_TOL)
        if code != 0:
            return _RUN_BAD_INPUT, k
        status, nrm = hybrid_step_kernel(y, r, k * dt, mem, P, delta, rule_code, max_jumps,
                                         out, other, mem_out)
        if status < 0:
            return _RUN_BAD_LAW, k
        app = other if status & STEP_JUMPED else out
        for i in range(app.size):
            LAW[k, i] = app[i]
        H[k] = mem_out[_M_H]
        if status & STEP_JUMPED:
            JFLAG[k] = True
            JINFO[k, 0] = nrm
            JINFO[k, 1] = out[_LAW_V2]
            JINFO[k, 2] = out[_LAW_TH]
            JINFO[k, 3] = out[_LAW_TH + 1]
            JINFO[k, 4] = out[_LAW_TH + 2]
            JINFO[k, 5] = mem_out[_M_NJ]
        for i in range(mem.size):
            mem[i] = mem_out[i]
        if status & STEP_CAPPED and stop_on_cap:
            return _RUN_CAPPED, k
        if k == n:
            return _RUN_DONE, k
        xn = _rk4_kernel(x, app[0], app[1], app[2], app[3], dt, substeps, m, J, J_inv, g,
                         k_norm)
        for i in range(x.size):
            x[i] = xn[i]
            if not np.isfinite(xn[i]):
                return _RUN_PLANT, k
    return _RUN_ON, k1 - 1


def _compiled_sampled(cl: ClosedLoop, x: np.ndarray, n: int, dt: float, substeps: int,
                      ctrl: HybridController, stop_on_cap: bool, max_jumps: int,
                      progress, noise_std, noise_key: int) -> SimResult:
    """:func:`simulate_sampled` of the rigid-body plant and a :class:`HybridController` as
    one compiled loop (:func:`_sampled_chunk`), sliced for progress reports and Ctrl-C."""
    pp = cl.plant.plant_params
    ts = np.arange(n + 1) * dt
    R = np.ascontiguousarray(cl.trajectory.sample_many(ts), dtype=float)
    X = np.empty((n + 1, x.size))
    MEAS = np.empty((n + 1, N_STATE))
    H = np.empty(n + 1)
    LAW = np.empty((n + 1, N_LAW_OUT))
    JINFO = np.empty((n + 1, 6))
    JFLAG = np.zeros(n + 1, dtype=np.bool_)
    mem = memory_array(ctrl.memory, ctrl.start_set)
    ns = np.zeros(N_STATE) if noise_std is None else np.ascontiguousarray(noise_std, float)
    xc = np.array(x, dtype=float)
    out = np.empty(N_LAW_OUT)
    every = max(n // 100, 1)
    k, code = 0, _RUN_ON
    while code == _RUN_ON:
        if progress is not None:
            progress(float(ts[k]))
        k1 = min(k + every, n + 1)
        code, k = _sampled_chunk(
            k, k1, n, xc, mem, R, ctrl.param_vector, float(ctrl.params.delta),
            ctrl.rule_code, max_jumps, stop_on_cap, float(dt), int(substeps), float(pp.m),
            pp.J, pp.J_inv, float(pp.g), float(pp.k_norm), ns, _U64(noise_key), X, H, LAW,
            JINFO, JFLAG, MEAS, out)
        k += 1
    k -= 1  # the sample the loop stopped at
    termination, message, last = "t_final", "", k
    if code in (_RUN_BAD_INPUT, _RUN_BAD_LAW):
        try:  # the same sample through the Python entry point: the law's own StateError
            probe = HybridController(ctrl.params, jump_rule=ctrl.jump_rule)
            probe.memory = memory_from_array(mem)
            probe.update(ts[k], MEAS[k], R[k])
            why = "control law output is not finite"
        except StateError as exc:
            if k == 0:
                raise  # bad initial input is bad input, not a divergence
            why = str(exc)
        termination, last = "diverged", k - 1
        message = f"diverged at t = {ts[k]:.6g} s: {why}"
    elif code == _RUN_CAPPED:
        termination = "jump_cap"
        message = f"jump cap of {max_jumps} reached at t = {ts[k]:.6g} s"
    elif code == _RUN_PLANT:
        termination = "diverged"
        message = f"diverged at t = {ts[k + 1]:.6g} s: the plant state is no longer finite"
    reached = k if code in (_RUN_DONE, _RUN_CAPPED, _RUN_PLANT) else k - 1
    ctrl.memory = memory_from_array(mem)
    if ctrl.checks_assumption1 and not ctrl.assumption_warned and reached >= 0:
        ctrl._warn_first_violation(ts[:reached + 1], R[:reached + 1])
    jumps = []
    for i in np.flatnonzero(JFLAG[:last + 1]):
        th_a, b = JINFO[i, 2:5], LAW[i]
        jumps.append(JumpEvent(
            t=float(ts[i]), j=int(JINFO[i, 5]), h_before=-int(H[i]), h_after=int(H[i]),
            theta_norm=float(JINFO[i, 0]), V2_before=float(JINFO[i, 1]),
            V2_after=float(b[_LAW_V2]), V2_mrp_before=float(2.0 * np.log1p(th_a @ th_a)),
            V2_mrp_after=float(2.0 * np.log1p(b[_TH] @ b[_TH]))))
    sl = slice(0, last + 1)
    jcount = np.cumsum(JFLAG[sl]).astype(int)
    return SimResult("sampled", ts[sl], jcount, X[sl], H[sl], R[sl], LAW[sl], jumps,
                     termination, dt, message=message)


def _check_noise(noise_std) -> np.ndarray | None:
    """``noise_std`` as a (13,) array of values >= 0 (or None), else ParameterError."""
    if noise_std is None:
        return None
    ns = np.asarray(noise_std, dtype=float)
    if ns.shape != (N_STATE,) or not np.all(np.isfinite(ns)) or not np.all(ns >= 0.0):
        raise ParameterError(f"noise_std must be {N_STATE} finite values >= 0, "
                             f"got {noise_std!r}")
    return ns


def simulate_sampled(cl: ClosedLoop, x0, t_final: float, dt: float = 0.01,
                     substeps: int = 10, h0: int | None = None, jump_rule: str | None = None,
                     max_jumps: int = 100,
                     progress: Callable[[float], None] | None = None,
                     controller=None, noise_std=None, noise_key: int = 0) -> SimResult:
    """Sampled-data simulation: controller at rate ``1/dt`` with zero-order hold.

    At each sample ``t_k = k dt``: measure the plant outputs, sample the reference, run one
    controller sample (:func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel`, the one
    implementation of a sample that :meth:`~mrpquad_ctrl.hybrid.HybridController.update`
    also calls: jump rule, at most one switch, law in the set in force), then advance the
    plant over ``dt`` by ``substeps`` RK4 steps with ``T, tau`` held.

    With the rigid-body plant of :func:`mrpquad_models.quadrotor_iosys` and a
    :class:`~mrpquad_ctrl.hybrid.HybridController` (the default) the whole run is one
    compiled loop (measurement, input checks, step kernel, RK4, logging; sliced only to
    report progress and honour Ctrl-C); the Assumption-1 check runs on the reference samples
    of the run with :meth:`HybridController.update`'s rule (one warning, at the first
    violating sample reached). Any other plant or controller object runs the same steps
    sample by sample in Python through ``update`` (equal results, tested). Row ``k`` of the
    result holds the state at ``t_k`` and the law diagnostics whose ``T, tau`` were applied on
    ``[t_k, t_k + dt)``.

    The plant may be any python-control system that honours the signal contract (inputs
    ``T, tau[0..2]``; states integrated from ``x0``; outputs ``p, v, q, w``): a plant built
    by :func:`mrpquad_models.quadrotor_iosys` runs its compiled RK4 kernel, any other its own
    update function under a generic RK4.

    Parameters
    ----------
    cl : ClosedLoop
        From :func:`~mrpquad_ctrl.iosys.closed_loop_iosys`.
    x0 : (nstates,) array_like
        Initial plant state (13 entries for the rigid-body plant).
    t_final : float
        End time (s).
    dt : float
        Sample period (s); default 0.01 as in Section VI.
    substeps : int
        RK4 steps of the plant per sample.
    h0 : {+1, -1}, optional
        Initial MRP set; default the shortest set at ``x0``.
    jump_rule : {"paper", "v2_decrease"}, optional
        Default ``cl.params.jump_rule``.
    max_jumps : int
        Jump cap (Zeno guard); the run stops with ``termination = "jump_cap"``.
    progress : callable, optional
        Called every 1 % of the run with the simulated time reached (s).
    controller : object, optional
        The controller sampled instead of a new
        :class:`~mrpquad_ctrl.hybrid.HybridController` of ``cl.params``: anything with its
        ``update(t, x, r) -> HybridUpdate`` and ``n_jumps`` (e.g. the memoryless variant of
        :mod:`mrpquad_ctrl.studies.hysteresis`). It owns its memory and jump logic, so
        ``h0`` and ``jump_rule`` must then be None and ``max_jumps`` is not used (a jump
        the controller's own cap refuses does not end the run). The baselines of
        :mod:`mrpquad_ctrl.baselines` are such controllers (``res.law`` then holds their
        flat output, in their own layout).
    noise_std : (13,) array_like, optional
        Standard deviation of additive measurement noise per state component (``q``
        re-normalised), seeded by ``noise_key``: the noise of
        :func:`mrpquad_ctrl.campaigns.batch.simulate_batch`, so a run equals the batch's run
        with the same key. Rigid-body plant and :class:`HybridController` only.
    noise_key : int
        The noise's key (a pure function of key and sample index).

    Returns
    -------
    SimResult
        ``kind = "sampled"``. A run that diverges is returned (not raised) with
        ``termination = "diverged"`` and the time and reason in ``message``.

    Examples
    --------
    >>> import mrpquad_ctrl as mq
    >>> from mrpquad_ctrl.trajectory import PaperTrajectory
    >>> cl = mq.closed_loop_iosys(PaperTrajectory())
    >>> res = mq.simulate_sampled(cl, mq.initial_state(yaw=4.71), t_final=1.0)
    >>> res.t.size, res.termination
    (101, 't_final')
    """
    x = check_initial_state(x0, cl.plant.nstates)
    t_final = _check_time("t_final", t_final)
    dt = _check_time("dt", dt)
    if dt > t_final:
        raise ParameterError(f"dt = {dt:g} s is longer than t_final = {t_final:g} s: the run "
                             f"would have no sample after the first")
    substeps = _check_count("substeps", substeps, 1, MAX_SUBSTEPS)
    max_jumps = _check_count("max_jumps", max_jumps, 0)
    _check_rows(t_final / dt, f"t_final / dt = {t_final:g} / {dt:g}")
    if h0 is not None and h0 not in (1, -1):
        raise StateError(f"h0 must be +1 or -1, got {h0!r}")
    step = _plant_stepper(cl.plant, substeps)
    n = round(t_final / dt)
    if controller is None:
        ctrl = HybridController(cl.params, mrp_set=h0, jump_rule=jump_rule,
                                max_jumps=max_jumps)
    elif h0 is not None or jump_rule is not None:
        raise ParameterError("h0 and jump_rule belong to the controller passed as "
                             "controller=; leave them None")
    else:
        ctrl = controller
    if (isinstance(getattr(cl.plant, "plant_params", None), PlantParams)
            and type(ctrl).update is HybridController.update
            and ctrl.step_kernel is hybrid_step_kernel):
        return _compiled_sampled(cl, x, n, dt, substeps, ctrl, controller is None,
                                 max_jumps if controller is None else
                                 (-1 if ctrl.max_jumps is None else ctrl.max_jumps),
                                 progress, _check_noise(noise_std), noise_key)
    if noise_std is not None:
        raise ParameterError("noise_std needs the compiled rigid-body plant "
                             "(mrpquad_models.quadrotor_iosys) and a HybridController")
    ts = np.arange(n + 1) * dt
    R = cl.trajectory.sample_many(ts)
    X = np.empty((n + 1, x.size))
    H = np.empty(n + 1)
    LAW = np.empty((n + 1, getattr(ctrl, "n_out", N_LAW_OUT)))
    jumps: list[JumpEvent] = []
    termination, last, message = "t_final", n, ""
    every = max(n // 100, 1)
    for k in range(n + 1):
        if progress is not None and k % every == 0:
            progress(float(ts[k]))
        X[k] = x
        try:
            u = ctrl.update(ts[k], _measure(cl, ts[k], x), R[k])
        except StateError as exc:
            if k == 0:
                raise  # bad initial input is bad input, not a divergence
            termination, last = "diverged", k - 1
            message = f"diverged at t = {ts[k]:.6g} s: {exc}"
            break
        H[k], LAW[k] = u.mrp_set, u.law.flat
        if u.capped and controller is None:  # a passed controller's own cap just refuses
            termination, last = "jump_cap", k
            message = f"jump cap of {max_jumps} reached at t = {ts[k]:.6g} s"
            break
        if u.jumped:
            chk = u.jump if u.jump is not None else _NO_CHECK
            jumps.append(JumpEvent(
                t=float(ts[k]), j=ctrl.n_jumps, h_before=-u.mrp_set, h_after=u.mrp_set,
                theta_norm=chk.theta_norm, V2_before=chk.V2_before, V2_after=chk.V2_after,
                V2_mrp_before=chk.V2_mrp_before, V2_mrp_after=chk.V2_mrp_after))
        if k == n:
            break
        x = step(ts[k], x, LAW[k, :4], dt)  # T, tau held over [t_k, t_k + dt)
        if not np.all(np.isfinite(x)):
            termination, last = "diverged", k
            message = (f"diverged at t = {ts[k + 1]:.6g} s: the plant state is no longer "
                       f"finite")
            break
    ts, X, H, R, LAW = ts[:last + 1], X[:last + 1], H[:last + 1], R[:last + 1], LAW[:last + 1]
    jcount = np.zeros(ts.size, dtype=int)
    for ev in jumps:
        jcount[ts >= ev.t - 1e-12] += 1
    return SimResult("sampled", ts, jcount, X, H, R, LAW, jumps, termination, dt,
                     message=message)
