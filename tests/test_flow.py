"""The compiled continuous simulator: reference tapes (``reference_tape``) and the compiled
DOP853 flow (``flow``), checked against ``Trajectory.sample`` and against
``scipy.integrate.solve_ivp`` on the same right-hand side."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mrpquad_ctrl as mq
from mrpquad_ctrl.flow import closed_loop_model, flow_arc
from mrpquad_ctrl.hybrid import jump_margin, shortest_set
from mrpquad_ctrl.reference_tape import record_tape
from mrpquad_ctrl.scenarios import get_scenario
from mrpquad_ctrl.signals import REF_SLICE
from mrpquad_ctrl.simulate import (
    SOLVER_COMPILED,
    SOLVER_SCIPY,
    SOLVER_SCIPY_FAST,
    _compiled_plant,
    _fast_dynamics,
)
from mrpquad_ctrl.trajectory import FigureEight, Hover, PaperTrajectory, Trajectory
from mrpquad_models import quadrotor_output

_PZ = REF_SLICE["pd"].start + 2
_VZ = REF_SLICE["vd"].start + 2
_QR = REF_SLICE["qr"].start


# --------------------------------------------------------------------------- user trajectories
class _Spiral(Trajectory):
    """A climbing spiral written with every recordable operation (/, **, unary minus,
    reflected operators, reading back a written column)."""

    name = "spiral"

    def __init__(self, **kw):
        self.rho, self.w, self.climb = 1.5, 0.4, 0.2
        super().__init__(**kw)

    def _fill(self, t, out, cos, sin):
        w = self.w
        c, s = cos(w * t), sin(w * t)
        out[..., 0] = self.rho * c
        out[..., 1] = self.rho * s
        out[..., _PZ] = 1.0 + self.climb * t / 2.0 - (t / 100.0) ** 2
        out[..., _VZ] = self.climb / 2.0 - 2.0 * t / 100.0**2
        out[..., 3] = -self.rho * w * s
        out[..., 4] = out[..., 0] * w  # reads back a written column
        out[..., 6] = -self.rho * w**2 * c
        out[..., 7] = -self.rho * w**2 * s
        out[..., 9] = self.rho * w**3 * s
        out[..., 10] = -self.rho * w**3 * c * (2.0 / (1.0 + 1.0 + 0.0 * t))  # factor 1
        out[..., _QR] = 1.0


class _Branching(Trajectory):
    name = "branching"

    def _fill(self, t, out, cos, sin):
        out[..., _PZ] = np.where(t < 5.0, 1.0, 2.0)
        out[..., _QR] = 1.0


class _NumpyInside(Trajectory):
    name = "numpy"

    def _fill(self, t, out, cos, sin):
        out[..., _PZ] = 1.0 + 0.1 * np.tanh(t)
        out[..., _QR] = 1.0


class _SliceWriter(Trajectory):
    name = "slice"

    def _fill(self, t, out, cos, sin):
        out[..., 0:3] = 1.0
        out[..., _QR] = 1.0 + 0.0 * t


class _Stateful(Trajectory):
    """Reads a counter behind the tracer's back: the replayed tape cannot follow it."""

    name = "stateful"

    def __init__(self, **kw):
        self.calls = 0
        super().__init__(**kw)

    def _fill(self, t, out, cos, sin):
        self.calls += 1
        out[..., _PZ] = 1.0 + 1e-3 * (self.calls % 7) + 0.0 * t
        out[..., _QR] = 1.0


# --------------------------------------------------------------------------- tapes
@pytest.mark.parametrize("traj", [PaperTrajectory(), Hover(position=(1.0, -2.0, 3.0),
                                                            yaw=0.7, climb_rate=-0.3),
                                  FigureEight(), _Spiral()], ids=lambda tr: tr.name)
def test_tape_replays_sample(traj):
    tape, why = record_tape(traj)
    assert tape is not None, why
    ts = np.r_[np.random.default_rng(3).uniform(-50.0, 500.0, 3000), 0.0, 1e-300, 1e6]
    want = np.array([traj.sample(t) for t in ts])
    got = np.array([tape.sample(t) for t in ts])
    # the same IEEE operations in the same order: equal to the last bit on this platform,
    # and in any case to round-off
    np.testing.assert_allclose(got, want, rtol=0.0, atol=4e-15 * (1.0 + np.abs(want)).max())
    assert np.array_equal(got, want)


@pytest.mark.parametrize(("traj", "reason"), [
    (_Branching(), "comparison"),
    (_NumpyInside(), "cannot be recorded"),
    (_SliceWriter(), "only out[..., k]"),
    (_Stateful(), "differs from sample()"),
], ids=["branch", "numpy", "slice", "stateful"])
def test_unrecordable_trajectories_say_why(traj, reason):
    tape, why = record_tape(traj)
    assert tape is None and reason in why and type(traj).__name__ in why


def test_object_without_fill_is_not_recorded():
    tape, why = record_tape(object())
    assert tape is None and "no _fill" in why


def test_unrecordable_trajectory_runs_on_the_scipy_path_with_equal_results():
    traj = _Branching()
    cl = mq.closed_loop_iosys(traj)
    x0 = mq.initial_state(p=(0.3, 0.0, 1.2), yaw=0.4)
    fast = mq.simulate_hybrid(cl, x0, 7.0)
    slow = mq.simulate_hybrid(cl, x0, 7.0, fast=False)
    assert fast.solver == SOLVER_SCIPY_FAST and slow.solver == SOLVER_SCIPY
    assert np.max(np.abs(fast.x - slow.x)) <= 1e-12
    z5 = fast.x[np.searchsorted(fast.t, 5.0), 2]
    assert abs(z5 - 1.0) < 0.05 and fast.x[-1, 2] > z5 + 0.3  # it follows the step at 5 s


def test_user_trajectory_runs_compiled_and_equals_python_control():
    cl = mq.closed_loop_iosys(_Spiral())
    x0 = mq.initial_state(p=(1.5, 0.0, 1.0))
    fast = mq.simulate_hybrid(cl, x0, 5.0)
    slow = mq.simulate_hybrid(cl, x0, 5.0, fast=False)
    assert fast.solver == SOLVER_COMPILED
    assert fast.t.size == slow.t.size
    assert np.max(np.abs(fast.x - slow.x)) <= 1e-9


# --------------------------------------------------------------------------- the compiled flow
def _paper_model():
    sc = get_scenario("paper")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    x0 = np.asarray(sc.x0, dtype=float)
    P = cl.params.as_array()
    h = shortest_set(x0, sc.trajectory.sample(0.0), P)
    pp = _compiled_plant(cl)
    tape, _ = record_tape(sc.trajectory)
    return cl, x0, P, h, pp, closed_loop_model(tape, P, pp, h, cl.params.delta, True)


@pytest.mark.parametrize(("rtol", "atol"), [(1e-9, 1e-10), (1e-6, 1e-8), (1e-12, 1e-12)])
def test_compiled_dop853_takes_scipys_steps(rtol, atol):
    """Same right-hand side (the compiled closed loop), same tolerances: the compiled
    integrator accepts the same steps as solve_ivp(method="DOP853") and lands on the same
    states (to round-off accumulated over the run)."""
    cl, x0, _, h, pp, model = _paper_model()
    dynamics, _ = _fast_dynamics(cl, pp, cl.params.delta, "paper")
    t_final = 8.0
    ref = solve_ivp(lambda t, x: dynamics(t, x, h), (0.0, t_final), x0, method="DOP853",
                    rtol=rtol, atol=atol)
    assert ref.status == 0
    arc = flow_arc(model, 0.0, x0, t_final, ref.t[1:], rtol, atol)
    assert arc.status == "t_final" and arc.t_end == t_final
    assert arc.nsteps == ref.t.size - 1  # the same accepted steps
    assert np.array_equal(arc.t, ref.t[1:])
    scale = np.abs(ref.y.T[1:]).max(axis=0) + 1.0
    assert np.max(np.abs(arc.y - ref.y.T[1:]) / scale) <= 1e-10


def test_dense_output_between_steps_matches_scipy():
    cl, x0, _, h, pp, model = _paper_model()
    dynamics, _ = _fast_dynamics(cl, pp, cl.params.delta, "paper")
    t_eval = np.linspace(0.001, 3.0, 777)
    ref = solve_ivp(lambda t, x: dynamics(t, x, h), (0.0, 3.0), x0, method="DOP853",
                    rtol=1e-9, atol=1e-10, t_eval=t_eval)
    arc = flow_arc(model, 0.0, x0, 3.0, t_eval, 1e-9, 1e-10)
    assert np.max(np.abs(arc.y - ref.y.T)) <= 1e-11


def test_slicing_and_progress_do_not_change_the_arc():
    _, x0, _, _, _, model = _paper_model()
    t_eval = np.arange(1, 201) * 0.01
    seen: list[float] = []
    a = flow_arc(model, 0.0, x0, 2.0, t_eval, 1e-9, 1e-10, progress=seen.append,
                 steps_per_call=1)
    b = flow_arc(model, 0.0, x0, 2.0, t_eval, 1e-9, 1e-10, steps_per_call=10_000)
    assert np.array_equal(a.y, b.y) and a.nsteps == b.nsteps == len(seen)
    assert seen == sorted(seen) and seen[-1] == 2.0


def test_located_jump_is_on_the_jump_set_boundary():
    """A start spinning outward at 100 rad/s from 120 deg: the arc ends where the paper's
    jump margin |theta| - (1 + delta) crosses zero, to round-off."""
    a = math.radians(120.0)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=(math.cos(a / 2), math.sin(a / 2), 0.0, 0.0),
                          w=(100.0, 0.0, 0.0))
    traj = Hover(position=(0.0, 0.0, 1.0))
    cl = mq.closed_loop_iosys(traj)
    P = cl.params.as_array()
    model = closed_loop_model(record_tape(traj)[0], P, _compiled_plant(cl), 1,
                              cl.params.delta, True)
    arc = flow_arc(model, 0.0, x0, 0.3, np.arange(1, 31) * 0.01, 1e-9, 1e-10)
    assert arc.status == "event" and 0.0 < arc.t_end < 0.3
    y = quadrotor_output(arc.y_end)
    g = jump_margin(y, traj.sample(arc.t_end), 1, P, cl.params.delta, "paper")
    assert 0.0 <= g <= 1e-12
    assert np.all(arc.t <= arc.t_end)
    res = mq.simulate_hybrid(cl, x0, 0.3, h0=1)
    assert res.solver == SOLVER_COMPILED and res.jumps
    assert res.jumps[0].t == arc.t_end


def _failing_tape():
    """A hand-written tape: p_z = sqrt(0.1 - t) (NaN from t = 0.1 s on), q_r = 1."""
    from mrpquad_ctrl.reference_tape import OP_CONST, OP_POW, OP_SUB, ReferenceTape

    ops = np.array([(OP_CONST, 0, 0), (OP_SUB, 1, 0), (OP_CONST, 1, 0), (OP_POW, 2, 3),
                    (OP_CONST, 2, 0)], dtype=np.int64)
    cols = np.full(25, -1, dtype=np.int64)
    cols[_PZ], cols[_QR] = 4, 5
    return ReferenceTape(ops, np.array([0.1, 0.5, 1.0]), cols)


def test_a_right_hand_side_that_stops_being_finite_ends_the_arc():
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 0.3)))
    P = cl.params.as_array()
    tape = _failing_tape()
    assert tape.sample(0.0)[_PZ] == math.sqrt(0.1) and np.isnan(tape.sample(0.2)[_PZ])
    model = closed_loop_model(tape, P, _compiled_plant(cl), 1, cl.params.delta, True)
    x0 = mq.initial_state(p=(0.0, 0.0, math.sqrt(0.1)))
    arc = flow_arc(model, 0.0, x0, 1.0, np.arange(1, 101) * 0.01, 1e-9, 1e-10)
    assert arc.status == "failed"
    assert 0.0 < arc.t_end and arc.t[-1] <= 0.1 < arc.t_end + 0.05
    assert np.all(np.isfinite(arc.y))


def test_divergence_on_the_compiled_path_is_a_result(monkeypatch):
    """The compiled flow reports a non-finite right-hand side as a divergence (with the time
    and the law's reason) and keeps the rows before it, as the scipy paths do."""
    import mrpquad_ctrl.simulate as sim

    monkeypatch.setattr(sim, "record_tape", lambda traj: (_failing_tape(), ""))
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, math.sqrt(0.1))))
    res = mq.simulate_hybrid(cl, mq.initial_state(p=(0.0, 0.0, math.sqrt(0.1))), 1.0)
    assert res.solver == SOLVER_COMPILED
    assert res.termination == "diverged"
    assert res.message.startswith("diverged at t = 0.1")
    assert res.message.endswith("control law output is not finite")
    assert res.t[-1] <= 0.1 and res.t.size >= 10 and np.all(np.isfinite(res.law))


def test_tolerances_are_checked_and_floored():
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)))
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0))
    for bad in (float("nan"), -1.0, "1e-9", np.ones(3), None):
        with pytest.raises(mq.ParameterError, match="rtol"):
            mq.simulate_hybrid(cl, x0, 0.1, rtol=bad)
        with pytest.raises(mq.ParameterError, match="atol"):
            mq.simulate_hybrid(cl, x0, 0.1, atol=bad)
    with pytest.raises(mq.ParameterError, match="atol must be finite and > 0"):
        mq.simulate_hybrid(cl, x0, 0.1, atol=0.0)  # exact zeros in the state: no error scale
    with pytest.warns(UserWarning, match="below 100 machine epsilons"):
        res = mq.simulate_hybrid(cl, x0, 0.1, rtol=1e-20)
    assert res.completed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mq.simulate_hybrid(cl, x0, 0.1, rtol=1e-13)


def test_other_methods_use_solve_ivp_on_the_compiled_rhs():
    sc = get_scenario("paper")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    a = mq.simulate_hybrid(cl, sc.x0, 1.0, method="RK45")
    b = mq.simulate_hybrid(cl, sc.x0, 1.0, method="RK45", fast=False)
    assert a.solver == SOLVER_SCIPY_FAST and b.solver == SOLVER_SCIPY
    assert np.max(np.abs(a.x - b.x)) <= 1e-12


def test_sampled_loop_converges_to_the_continuous_one_at_first_order():
    """Independent check that the compiled continuous flow and the sampled simulator (ZOH,
    RK4 plant, HybridController) integrate the same closed loop: on a tumbling, falling
    start of the ``global`` scenario the sampled trajectory approaches the continuous one as
    the sample period shrinks, the gap falling tenfold per tenfold smaller dt (the
    first-order effect of the hold)."""
    from mrpquad_ctrl.scenarios import draw_initial_states, get_scenario

    sc = get_scenario("global")
    x0 = draw_initial_states(sc, np.random.SeedSequence(0).spawn(10))[0][9]
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    cont = mq.simulate_hybrid(cl, x0, 12.0)
    assert cont.solver == SOLVER_COMPILED and not cont.jumps
    gaps = []
    for dt, substeps in ((0.01, 10), (0.001, 1)):
        samp = mq.simulate_sampled(cl, x0, 12.0, dt=dt, substeps=substeps)
        on_grid = samp.x[::round(0.01 / dt)]
        assert on_grid.shape == cont.x.shape
        gaps.append(np.max(np.linalg.norm(on_grid[:, :3] - cont.x[:, :3], axis=1)))
    assert gaps[0] > 0.1  # a visible hold effect on this start (0.32 m)
    assert 8.0 < gaps[0] / gaps[1] < 12.0


def test_per_component_tolerances_run_on_solve_ivp_with_the_same_result():
    sc = get_scenario("paper")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    a = mq.simulate_hybrid(cl, sc.x0, 1.0, atol=np.full(13, 1e-10), rtol=np.full(13, 1e-9))
    b = mq.simulate_hybrid(cl, sc.x0, 1.0)
    assert a.solver == SOLVER_SCIPY_FAST and b.solver == SOLVER_COMPILED
    assert np.max(np.abs(a.x - b.x)) <= 1e-11


@pytest.mark.parametrize(("t_final", "log_dt"), [(0.25, 0.1), (0.3, 0.1), (0.005, 0.01),
                                                  (0.7, 0.01)])
@pytest.mark.parametrize("how", [{}, {"method": "RK45"}, {"fast": False}],
                         ids=["compiled", "solve_ivp-fast", "python-control"])
def test_the_last_row_is_the_state_at_t_final(t_final, log_dt, how):
    """Whatever t_final / log_dt, the run ends with a row at t_final holding the state there
    (checked against an independent tight integration of the same right-hand side)."""
    cl, x0, _, h, pp, _ = _paper_model()
    dynamics, _ = _fast_dynamics(cl, pp, cl.params.delta, "paper")
    res = mq.simulate_hybrid(cl, x0, t_final, log_dt=log_dt, **how)
    ref = solve_ivp(lambda t, x: dynamics(t, x, h), (0.0, t_final), x0, method="DOP853",
                    rtol=1e-12, atol=1e-13)
    assert res.t[-1] == t_final and res.completed
    assert np.all(np.diff(res.t) > 0)
    tol = 1e-6 if how.get("method") == "RK45" else 1e-8
    assert np.max(np.abs(res.x[-1] - ref.y[:, -1])) <= tol


class _Sqrt(Trajectory):
    """p_z = 1 + 0.1 sqrt(t): complex for t < 0 in Python, NaN in the replay (never used)."""

    name = "sqrt"

    def _fill(self, t, out, cos, sin):
        out[..., _PZ] = 1.0 + 0.1 * t ** 0.5
        out[..., _QR] = 1.0


class _Pole(Trajectory):
    """p_z = 1 + 0.01 / (t - 1): raises ZeroDivisionError in sample(1.0)."""

    name = "pole"
    check_horizon = 0.5
    grid_points = 11

    def _fill(self, t, out, cos, sin):
        out[..., _PZ] = 1.0 + 0.01 / (t - 1.0)
        out[..., _QR] = 1.0


class _CatchesTheTracer(Trajectory):
    """A _fill that swallows the tracer's refusal and goes on with a fallback."""

    name = "catches"

    def _fill(self, t, out, cos, sin):
        try:
            z = 1.0 + 1e-3 * min(t, 400.0)
        except Exception:  # noqa: BLE001 - the point of this trajectory
            z = 1.0 + 1e-3 * t
        out[..., _PZ] = z
        out[..., _QR] = 1.0


def test_references_the_check_cannot_evaluate_fall_back_instead_of_crashing():
    tape, _ = record_tape(_Sqrt())
    assert tape is not None  # checked at t >= 0 only, where it is defined
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0))
    res = mq.simulate_hybrid(mq.closed_loop_iosys(_Sqrt()), x0, 0.5)
    assert res.solver == SOLVER_COMPILED and res.completed
    tape, why = record_tape(_Pole())
    assert tape is None and "sample(1) raised ZeroDivisionError" in why
    res = mq.simulate_hybrid(mq.closed_loop_iosys(_Pole()), x0, 0.5)
    assert res.solver == SOLVER_SCIPY_FAST and res.completed
    tape, why = record_tape(_CatchesTheTracer())
    assert tape is None and "comparison" in why


def test_flow_arc_checks_its_arguments_and_counts_a_failed_start():
    _, x0, _, _, _, model = _paper_model()
    te = np.array([0.1, 0.2])
    for kw, match in (({"t_bound": 0.0}, "t0 < t_bound"),
                      ({"t_eval": np.array([0.2, 0.1])}, "increasing"),
                      ({"t_eval": np.array([0.1, 2.0])}, "increasing"),
                      ({"atol": 0.0}, "atol > 0"),
                      ({"steps_per_call": 0}, "steps_per_call")):
        args = {"model": model, "t0": 0.0, "x0": x0, "t_bound": 1.0, "t_eval": te,
                "rtol": 1e-9, "atol": 1e-10, **kw}
        with pytest.raises(mq.ParameterError, match=match):
            flow_arc(**args)
    bad = x0.copy()
    bad[0] = np.nan
    arc = flow_arc(model, 0.0, bad, 1.0, te, 1e-9, 1e-10)
    assert arc.status == "failed" and arc.t_end == 0.0 and arc.nsteps == 0 and arc.t.size == 0


@pytest.mark.parametrize("t_final", [0.3, 0.015845026042632028])
def test_no_row_is_logged_twice(t_final):
    """Every (t, j) row appears once, also when the jump lands exactly on t_final (the
    second value puts the located jump there on this machine)."""
    a = math.radians(120.0)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=(math.cos(a / 2), math.sin(a / 2), 0.0, 0.0),
                          w=(100.0, 0.0, 0.0))
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)))
    for how in ({}, {"fast": False}):
        res = mq.simulate_hybrid(cl, x0, t_final, **how)
        rows = list(zip(res.t.tolist(), res.j.tolist()))
        assert len(rows) == len(set(rows)) and res.t[-1] == t_final
        if t_final == 0.3:  # well after the jump (t = 0.0158 s)
            assert res.jumps
