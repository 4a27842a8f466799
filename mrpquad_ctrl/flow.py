"""The flow of the hybrid closed loop (35), integrated in one compiled function.

:func:`~mrpquad_ctrl.simulate.simulate_hybrid` integrates each flow arc of the closed loop
(plant (6) + hybrid law (20)-(31) in a fixed MRP set) until ``t_final`` or until the state
reaches the jump set, where the MRP set flips. Through ``scipy.integrate.solve_ivp`` every
right-hand-side evaluation, every step and every dense-output row is a round trip through
Python; for the 60 s paper run that is ~50 000 evaluations and ~3 400 steps, and the
interpreter, not the arithmetic, sets the run time.

This module runs a whole arc compiled (numba), with the one set of kernels:

* the right-hand side :func:`closed_loop_rhs`: the plant's output kernel (``q`` normalised),
  :func:`~mrpquad_ctrl.law.law_kernel` in the set in force and the plant's ``_rhs_into`` --
  the operations of ``ClosedLoop.sys.dynamics``;
* the reference ``r(t)`` replayed from the trajectory's own recorded formula
  (:mod:`mrpquad_ctrl.reference_tape`);
* the jump margin :func:`~mrpquad_ctrl.hybrid.jump_margin_kernel` (the jump set is where it
  is >= 0).

The integrator is the Dormand-Prince 8(5,3) pair with its 7th-order dense output (Hairer,
Norsett & Wanner, *Solving Ordinary Differential Equations I*, Sec. II.5 and II.6), with the
step-size control, initial step and error norm of ``scipy.integrate.solve_ivp(method="DOP853")``
and scipy's own Butcher tableau (read from :class:`scipy.integrate.DOP853`, not retyped), so
for the same tolerances it takes the same steps as the scipy path up to round-off (checked by
``tests/test_flow.py``). The event is handled as solve_ivp handles a terminal event with
``direction = +1``: the margin is evaluated at the end of every accepted step; a sign change
``g_old <= 0 <= g_new`` is located on the dense output (bisection to 4 eps, where scipy uses
Brent's method to the same tolerance) and the arc ends there.

Work is done in slices of at most ``steps_per_call`` steps, so the caller can report progress
and Ctrl-C is honoured between slices; slicing does not change the result (the solver's state
carries over unchanged). A slice releases the GIL, so arcs run in parallel threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from mrpquad_models.quadrotor import _output_kernel, _rhs_into

from .errors import ParameterError
from .hybrid import jump_margin_kernel, jump_margin_of_law
from .law import N_LAW_OUT, N_Z, law_kernel
from .reference_tape import ReferenceTape, eval_tape
from .signals import N_REF

__all__ = ["FlowArc", "closed_loop_model", "flow_arc"]

#: Status codes of the compiled arc (:func:`_steps`).
FINISHED, EVENT, FAILED, STEP_TOO_SMALL, PAUSED = 0, 1, 2, -1, 3
#: Solver state vector ``st`` layout: time, |h|, margin at t, time of the end / failure,
#: evaluations, steps, index of the next output row.
_T, _H, _G, _TX, _NFEV, _NSTEP, _IEVAL = range(7)
_EPS = float(np.finfo(float).eps)
# Step-size control constants of scipy's explicit Runge-Kutta solvers (Hairer et al. II.4).
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
#: DOP853 error estimator order 7: error ~ h^8, exponent -1/8 of the step-size update.
_ERR_EXP = -1.0 / 8.0
#: Integral-action states of the compiled flow: none (zeros). A law with integral action
#: (``ControllerParams.has_integral``) flows through the python-control path, whose
#: controller block carries them as states (:func:`mrpquad_ctrl.controller_iosys`).
_Z0 = np.zeros(N_Z)


@njit(cache=True, error_model="numpy")
def closed_loop_rhs(x, r, h, P, m, J, J_inv, g, k_norm, law_out, dx):  # pragma: no cover
    """Compiled right-hand side of the closed loop with the rigid-body plant: the plant
    output (``q`` normalised, the plant's own output kernel), :func:`law_kernel` in set ``h``,
    the plant's ``_rhs_into`` with ``T, tau`` -- the operations of
    ``ClosedLoop.sys.dynamics``. Returns False if the state or the law's output is not
    finite."""
    for v in x:
        if not np.isfinite(v):
            return False
    law_kernel(_output_kernel(x), r, _Z0, h, P, law_out)
    for v in law_out:
        if not np.isfinite(v):
            return False
    _rhs_into(x, law_out, (m, g, k_norm), J, J_inv, dx)  # law_out[0:4] = T, tau
    return True


@njit(cache=True)
def plant_outputs(X):  # pragma: no cover - jit
    """The rigid-body plant's outputs (its output kernel: ``q`` normalised) of each row of
    ``X`` (N, 13)."""
    Y = np.empty_like(X)
    for i in range(X.shape[0]):
        Y[i] = _output_kernel(X[i])
    return Y


@lru_cache(maxsize=1)
def dop853_tableau() -> tuple[np.ndarray, ...]:
    """scipy's DOP853 coefficients ``(A, B, C, E3, E5, D, A_EXTRA, C_EXTRA)`` as arrays."""
    from scipy.integrate import DOP853

    out = []
    for k in ("A", "B", "C", "E3", "E5", "D", "A_EXTRA", "C_EXTRA"):
        a = np.array(getattr(DOP853, k), dtype=float)  # a copy, read-only: shared by all runs
        a.flags.writeable = False
        out.append(a)
    return tuple(out)


@njit(cache=True, error_model="numpy")
def _f(model, t, y, r, v, law_out, dy):  # pragma: no cover - jit
    """Closed-loop derivative at (t, y) into ``dy``; False where it is not finite."""
    ops, consts, cols, P, m, J, J_inv, g, k_norm, h, _delta, _paper = model
    eval_tape(ops, consts, cols, t, v, r)
    return closed_loop_rhs(y, r, h, P, m, J, J_inv, g, k_norm, law_out, dy)


@njit(cache=True, error_model="numpy")
def _stage(model, K, s, a, ts, h, y, ytmp, r, v, law_out):  # pragma: no cover - jit
    """Runge-Kutta stage ``s``: ``ytmp = y + h sum_{k<s} a[k] K[k]`` (scipy's order:
    the sum, then times h) and ``K[s] = f(ts, ytmp)``; False where f is not finite."""
    for i in range(y.size):
        acc = 0.0
        for k in range(s):
            acc += K[k, i] * a[k]
        ytmp[i] = y[i] + acc * h
    return _f(model, ts, ytmp, r, v, law_out, K[s])


@njit(cache=True, error_model="numpy")
def _margin(model, t, y, r, v, a, b):  # pragma: no cover - jit
    """Jump margin at (t, y) (>= 0 in the jump set, NaN where the law fails)."""
    ops, consts, cols, P, _m, _J, _J_inv, _g, _k, h, delta, paper = model
    eval_tape(ops, consts, cols, t, v, r)
    return jump_margin_kernel(_output_kernel(y), r, _Z0, h, P, delta, paper, a, b)


@njit(cache=True, error_model="numpy")
def _margin_of_stage(model, y, r, law_out, b):  # pragma: no cover - jit
    """:func:`_margin` at the point of the last right-hand-side evaluation, whose reference
    ``r`` and law output ``law_out`` are reused (the law is not evaluated there again)."""
    _ops, _c, _cols, P, _m, _J, _J_inv, _g, _k, h, delta, paper = model
    return jump_margin_of_law(law_out, _output_kernel(y), r, _Z0, h, P, delta, paper, b)


@njit(cache=True)
def _copy(src, dst):  # pragma: no cover - jit
    for i in range(src.size):
        dst[i] = src[i]


@njit(cache=True, error_model="numpy", inline="always")
def _init(model, t0, t_bound, rtol, atol, max_step, st, y, f, yx):  # pragma: no cover - jit
    """Derivative, initial step (Hairer et al. II.4, as scipy's ``select_initial_step``) and
    margin at (t0, y). FAILED (with the state in ``yx``) if the derivative is not finite."""
    n = y.size
    r, v = np.empty(N_REF), np.empty(model[0].shape[0] + 1)
    law_out, b = np.empty(N_LAW_OUT), np.empty(N_LAW_OUT)
    st[_NFEV], st[_NSTEP], st[_IEVAL] = 1.0, 0.0, 0.0
    if not _f(model, t0, y, r, v, law_out, f):
        st[_TX] = t0
        _copy(y, yx)
        return FAILED
    interval = abs(t_bound - t0)
    h_abs = 0.0
    if interval > 0.0:
        d0, d1 = 0.0, 0.0
        for i in range(n):
            sc = atol + abs(y[i]) * rtol
            d0 += (y[i] / sc) ** 2
            d1 += (f[i] / sc) ** 2
        d0, d1 = math.sqrt(d0) / math.sqrt(n), math.sqrt(d1) / math.sqrt(n)
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, interval)
        y1, f1 = np.empty(n), np.empty(n)
        for i in range(n):
            y1[i] = y[i] + h0 * f[i]
        st[_NFEV] = 2.0
        if not _f(model, t0 + h0, y1, r, v, law_out, f1):
            st[_TX] = t0 + h0
            _copy(y1, yx)
            return FAILED
        d2 = 0.0
        for i in range(n):
            d2 += ((f1[i] - f[i]) / (atol + abs(y[i]) * rtol)) ** 2
        d2 = math.sqrt(d2) / math.sqrt(n) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
        h_abs = min(100.0 * h0, h1, interval, max_step)
    st[_T], st[_H] = t0, h_abs
    st[_G] = _margin(model, t0, y, r, v, law_out, b)
    return PAUSED


@njit(cache=True, error_model="numpy")
def _dense(F, y_old, t_old, hd, tau, out):  # pragma: no cover - jit
    """DOP853 dense output at ``tau`` in the last step [t_old, t_old + hd] into ``out``."""
    x = (tau - t_old) / hd
    n = y_old.size
    for i in range(n):
        out[i] = 0.0
    for k in range(F.shape[0]):
        row = F.shape[0] - 1 - k
        fac = x if k % 2 == 0 else 1.0 - x
        for i in range(n):
            out[i] = (out[i] + F[row, i]) * fac
    for i in range(n):
        out[i] += y_old[i]


@njit(cache=True, error_model="numpy", nogil=True)
def _steps(model, tab, t_bound, rtol, atol, max_step, t_eval, y_eval, st, y, f, yx,
           max_steps):  # pragma: no cover - jit
    """Advance the arc by at most ``max_steps`` accepted steps; see the module docstring.

    Mutates ``st`` (solver state), ``y``/``f`` (state and derivative at ``st[_T]``) and
    ``y_eval`` rows ``st[_IEVAL]`` on (the dense output at ``t_eval``). Returns FINISHED
    (``t_bound`` reached), EVENT (the jump set reached at ``st[_TX]``, state in ``yx``),
    FAILED (the derivative at ``st[_TX]``, ``yx`` is not finite), STEP_TOO_SMALL or PAUSED.
    """
    if st[_NSTEP] < 0.0:  # first call: derivative, initial step and margin at st[_T]
        code = _init(model, st[_T], t_bound, rtol, atol, max_step, st, y, f, yx)
        if code != PAUSED:
            return code
    A, B, C, E3, E5, D, AX, CX = tab
    n = y.size
    n_st = B.size  # 12 stages
    K = np.empty((n_st + 1 + AX.shape[0], n))  # 13 stages of the step + 3 of the dense output
    F = np.empty((3 + D.shape[0], n))
    y_new, ytmp, y_old, f_old = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    r, v = np.empty(N_REF), np.empty(model[0].shape[0] + 1)
    law_out, b = np.empty(N_LAW_OUT), np.empty(N_LAW_OUT)
    n_eval = t_eval.size
    i_eval = int(st[_IEVAL])
    nfev = st[_NFEV]
    for _ in range(max_steps):
        t = st[_T]
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = st[_H]
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted, rejected = False, False
        h = 0.0
        while not accepted:
            if h_abs < min_step:
                st[_NFEV] = nfev
                return STEP_TOO_SMALL
            t_new = t + h_abs
            if t_new - t_bound > 0.0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            _copy(f, K[0])
            for s in range(1, n_st):
                nfev += 1.0
                if not _stage(model, K, s, A[s], t + C[s] * h, h, y, ytmp, r, v, law_out):
                    st[_TX], st[_NFEV] = t + C[s] * h, nfev
                    _copy(ytmp, yx)
                    return FAILED
            for i in range(n):
                acc = 0.0
                for k in range(n_st):
                    acc += K[k, i] * B[k]
                y_new[i] = y[i] + h * acc
            nfev += 1.0
            if not _f(model, t + h, y_new, r, v, law_out, K[n_st]):
                st[_TX], st[_NFEV] = t + h, nfev
                _copy(y_new, yx)
                return FAILED
            s5, s3 = 0.0, 0.0
            for i in range(n):
                scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                e5, e3 = 0.0, 0.0
                for k in range(n_st + 1):
                    e5 += K[k, i] * E5[k]
                    e3 += K[k, i] * E3[k]
                e5 /= scale
                e3 /= scale
                s5 += e5 * e5
                s3 += e3 * e3
            if s5 == 0.0 and s3 == 0.0:
                err = 0.0
            else:
                err = h_abs * s5 / math.sqrt((s5 + 0.01 * s3) * n)
            if err < 1.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** _ERR_EXP)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(_MIN_FACTOR, _SAFETY * err ** _ERR_EXP)
                rejected = True
        # accept
        t_old = t
        _copy(y, y_old)
        _copy(f, f_old)
        _copy(y_new, y)
        _copy(K[n_st], f)
        st[_T], st[_H] = t_new, h_abs
        st[_NSTEP] += 1.0
        g_old = st[_G]
        if t + h == t_new:  # the last stage was (t_new, y): r and law_out are the margin's
            g_new = _margin_of_stage(model, y, r, law_out, b)
        else:
            g_new = _margin(model, t_new, y, r, v, law_out, b)
        st[_G] = g_new
        event = g_old <= 0.0 and g_new >= 0.0  # scipy's find_active_events, direction +1
        t_end = t_new
        if event or (i_eval < n_eval and t_eval[i_eval] <= t_new):
            for j in range(AX.shape[0]):
                nfev += 1.0
                if not _stage(model, K, n_st + 1 + j, AX[j], t_old + CX[j] * h, h, y_old,
                              ytmp, r, v, law_out):
                    st[_TX], st[_NFEV] = t_old + CX[j] * h, nfev
                    _copy(ytmp, yx)
                    return FAILED
            for i in range(n):
                dy = y[i] - y_old[i]
                F[0, i] = dy
                F[1, i] = h * f_old[i] - dy
                F[2, i] = 2.0 * dy - h * (f[i] + f_old[i])
                for p in range(D.shape[0]):
                    acc = 0.0
                    for k in range(K.shape[0]):
                        acc += D[p, k] * K[k, i]
                    F[3 + p, i] = h * acc
            hd = t_new - t_old
            if event:  # bisection on the dense output: lo in the flow set, hi in the jump set
                lo, hi = t_old, t_new
                while hi - lo > 4.0 * _EPS + 4.0 * _EPS * abs(hi):
                    mid = lo + 0.5 * (hi - lo)
                    if mid <= lo or mid >= hi:
                        break
                    _dense(F, y_old, t_old, hd, mid, ytmp)
                    if _margin(model, mid, ytmp, r, v, law_out, b) >= 0.0:
                        hi = mid
                    else:
                        lo = mid
                t_end = hi
                _dense(F, y_old, t_old, hd, hi, yx)
            while i_eval < n_eval and t_eval[i_eval] <= t_end:
                _dense(F, y_old, t_old, hd, t_eval[i_eval], y_eval[i_eval])
                i_eval += 1
        st[_IEVAL], st[_NFEV] = float(i_eval), nfev
        if event:
            st[_TX] = t_end
            return EVENT
        if t_new - t_bound >= 0.0:
            return FINISHED
    return PAUSED


@dataclass(frozen=True)
class FlowArc:
    """One integrated flow arc.

    Attributes
    ----------
    t : (N,) array
        The output times reached (a prefix of ``t_eval``).
    y : (N, 13) array
        The state at ``t`` (dense output).
    status : {"t_final", "event", "failed", "step_too_small"}
        ``"event"``: the jump set was reached at ``t_end``; ``"failed"``: the right-hand side
        is not finite at ``(t_end, y_end)`` (the run diverged).
    t_end : float
        End of the arc (s): ``t_bound``, the jump time, or the failure time.
    y_end : (13,) array
        State at ``t_end``.
    nfev, nsteps : int
        Right-hand-side evaluations and accepted steps.
    """

    t: np.ndarray
    y: np.ndarray
    status: str
    t_end: float
    y_end: np.ndarray
    nfev: int
    nsteps: int


_STATUS = {FINISHED: "t_final", EVENT: "event", FAILED: "failed",
           STEP_TOO_SMALL: "step_too_small"}


def closed_loop_model(tape: ReferenceTape, P: np.ndarray, plant_params, h: int, delta: float,
                      paper: bool) -> tuple:
    """The closed loop of one flow arc, as the tuple the compiled integrator reads.

    Parameters
    ----------
    tape : ReferenceTape
        The reference, from :func:`~mrpquad_ctrl.reference_tape.record_tape`.
    P : (N_PARAM,) array
        Law parameters, ``ControllerParams.as_array()``.
    plant_params : PlantParams
        The rigid-body plant's parameters (:class:`mrpquad_models.quadrotor.PlantParams`).
    h : {+1, -1}
        The MRP set in force during the arc.
    delta : float
        Hysteresis of the jump set (eq 35).
    paper : bool
        True for the ``"paper"`` jump rule, False for ``"v2_decrease"``.

    Returns
    -------
    tuple
        ``(ops, consts, cols, P, m, J, J_inv, g, k_norm, h, delta, paper)``.
    """
    pp = plant_params
    return (tape.ops, tape.consts, tape.cols, np.ascontiguousarray(P, dtype=float),
            float(pp.m), pp.J, pp.J_inv, float(pp.g), float(pp.k_norm), float(h), float(delta),
            1.0 if paper else 0.0)


def flow_arc(model: tuple, t0: float, x0: np.ndarray, t_bound: float, t_eval: np.ndarray,
             rtol: float, atol: float, max_step: float = np.inf,
             progress: Callable[[float], None] | None = None,
             steps_per_call: int = 64) -> FlowArc:
    """Integrate one flow arc from ``(t0, x0)`` to ``t_bound`` or the jump set, compiled.

    Parameters
    ----------
    model : tuple
        From :func:`closed_loop_model`.
    t0, t_bound : float
        Start and end time (s), ``t0 < t_bound``.
    x0 : (13,) array
        Initial plant state.
    t_eval : (M,) array
        Increasing output times in ``(t0, t_bound]``.
    rtol, atol : float
        Tolerances, as for ``solve_ivp`` (``rtol`` >= 0, raised to 100 eps as solve_ivp
        does; ``atol`` > 0).
    max_step : float
        Largest step (s).
    progress : callable, optional
        Called with the time reached after every slice of ``steps_per_call`` steps.
    steps_per_call : int
        Steps per compiled call.

    Returns
    -------
    FlowArc
        The output rows and how the arc ended.

    Raises
    ------
    ParameterError
        Times, tolerances or ``steps_per_call`` out of range.
    """
    t0, t_bound = float(t0), float(t_bound)
    t_eval = np.ascontiguousarray(t_eval, dtype=float)
    if not (math.isfinite(t0) and math.isfinite(t_bound) and t0 < t_bound):
        raise ParameterError(f"need finite t0 < t_bound, got {t0!r}, {t_bound!r}")
    if t_eval.ndim != 1 or (t_eval.size and not (
            t_eval[0] > t0 and t_eval[-1] <= t_bound and np.all(np.diff(t_eval) > 0))):
        raise ParameterError("t_eval must be increasing times in (t0, t_bound]")
    if not (float(rtol) >= 0.0 and float(atol) > 0.0 and math.isfinite(rtol)
            and math.isfinite(atol) and float(max_step) > 0.0):
        raise ParameterError(f"need rtol >= 0, atol > 0 (finite) and max_step > 0, got "
                             f"{rtol!r}, {atol!r}, {max_step!r}")
    if isinstance(steps_per_call, bool) or not isinstance(steps_per_call, int) \
            or steps_per_call < 1:
        raise ParameterError(f"steps_per_call must be an integer >= 1, got {steps_per_call!r}")
    rtol, atol, max_step = max(float(rtol), 100.0 * _EPS), float(atol), float(max_step)
    tab = dop853_tableau()
    y = np.array(x0, dtype=float)
    f, yx = np.empty_like(y), np.empty_like(y)
    y_eval = np.empty((t_eval.size, y.size))
    st = np.zeros(7)
    st[_T], st[_NSTEP] = t0, -1.0  # _steps starts with _init
    code = PAUSED
    while code == PAUSED:
        code = _steps(model, tab, t_bound, rtol, atol, max_step, t_eval, y_eval, st, y,
                      f, yx, steps_per_call)
        if progress is not None:
            progress(float(st[_T]))
    n = int(st[_IEVAL])
    if code in (FINISHED, STEP_TOO_SMALL):
        t_end, y_end = float(st[_T]), y.copy()
    else:
        t_end, y_end = float(st[_TX]), yx.copy()
    return FlowArc(t_eval[:n].copy(), y_eval[:n], _STATUS[code], t_end, y_end,
                   int(st[_NFEV]), int(st[_NSTEP]))
