"""Baseline controllers (issue #11): lee_se3, quat_hybrid and the MRP configurations.

Closed loops are :func:`mrpquad_ctrl.simulate_sampled` with the controller object passed in
(ZOH at 100 Hz, compiled RK4 plant, the paper's vehicle). Checked: convergence on hover (0.5 m and 60
deg off) and on the paper trajectory within 30 s; Lee's exact W_d, W_d' against finite
differences along a continuous-time run; the quaternion jump rule at its threshold and the
recovery from just beyond 180 deg with an outward spin; unwinding of ``mrp_noswitch`` against
``mrp_hybrid``; Lee from 170 deg roll; the IOSystems against the objects at random states;
the registry.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mrpquad_ctrl as mq
from mrpquad_ctrl.baselines import LeeSE3Controller, QuatHybridController
from mrpquad_ctrl.baselines.common import settling_time
from mrpquad_ctrl.baselines.lee_se3 import LEE_SLICE, N_LEE_OUT, lee_param_vector, lee_se3_kernel
from mrpquad_ctrl.baselines.quat_hybrid import QH_SLICE, QuatGains
from mrpquad_ctrl.controllers import (
    CONTROLLER_NAMES,
    MemorylessMRPController,
    make_controller,
    make_controller_iosys,
)
from mrpquad_ctrl.errors import ParameterError, StateError
from mrpquad_ctrl.hybrid import HybridController
from mrpquad_ctrl.law import LAW_SLICE
from mrpquad_ctrl.rotations import quat_conjugate, quat_rotate
from mrpquad_ctrl.scenarios import PAPER_INITIAL_STATE
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_models import PlantParams, quadrotor_iosys, quadrotor_output, quadrotor_rhs

HOVER = Hover(position=(0.0, 0.0, 1.0))
BASELINES = ("lee_se3", "quat_hybrid")


def axis_angle(axis, angle_deg: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(angle_deg) / 2.0
    return np.r_[math.cos(h), math.sin(h) * a]


class Run:
    """A sampled closed loop of a controller object: ``t``, ``x``, ``h``, the per-sample
    ``jumped`` flags and ``diag`` (the controller's flat output) of a SimResult."""

    def __init__(self, res) -> None:
        assert res.completed, res.message
        self.t, self.x, self.h, self.diag = res.t, res.x, res.h, res.law
        self.jumped = np.diff(res.j, prepend=0) > 0


def run_sampled(ctrl, trajectory, x0, t_final: float) -> Run:
    """``simulate_sampled`` of ``ctrl`` on the paper's rigid body (the one sampled loop)."""
    cl = mq.closed_loop_iosys(trajectory, ctrl.params)
    return Run(mq.simulate_sampled(cl, x0, t_final, controller=ctrl))


def slices_of(name: str) -> dict:
    return {"lee_se3": LEE_SLICE, "quat_hybrid": QH_SLICE}.get(name, LAW_SLICE)


def pos_err(name: str, run) -> np.ndarray:
    return np.linalg.norm(run.diag[:, slices_of(name)["p_err"]], axis=1)


def att_err(name: str, run) -> np.ndarray:
    """Geodesic angle of R_d^T R (rad)."""
    if name in BASELINES:
        return run.diag[:, slices_of(name)["att_err"]][:, 0]
    qe = run.diag[:, LAW_SLICE["q_err"]]
    return 2.0 * np.arctan2(np.linalg.norm(qe[:, 1:], axis=1), np.abs(qe[:, 0]))


def err_rate(name: str, run) -> np.ndarray:
    """Body rate of the attitude error E = R_d^T R: w - E^T w_d (rad/s)."""
    if name == "lee_se3":
        return run.diag[:, LEE_SLICE["e_W"]]
    if name == "quat_hybrid":
        return run.diag[:, QH_SLICE["w_err"]]
    qe, wd = run.diag[:, LAW_SLICE["q_err"]], run.diag[:, LAW_SLICE["w_d"]]
    return run.x[:, 10:13] - np.array([quat_rotate(quat_conjugate(a), b)
                                       for a, b in zip(qe, wd)])


def travel(name: str, run) -> float:
    """Rotation travelled by the error, the integral of |w~| (rad)."""
    return float(np.sum(np.linalg.norm(err_rate(name, run), axis=1)) * (run.t[1] - run.t[0]))


# ------------------------------------------------------------------ convergence
CASES = {
    "hover": (HOVER, mq.initial_state(p=(0.5, 0.0, 1.0), q=axis_angle((1, 1, 0), 60.0))),
    "paper": (PaperTrajectory(), PAPER_INITIAL_STATE),
}


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("case", list(CASES))
def test_baseline_converges_within_30s(name, case):
    traj, x0 = CASES[case]
    run = run_sampled(make_controller(name), traj, x0, 30.0)
    pe, ang = pos_err(name, run), att_err(name, run)
    ts_p, ts_a = settling_time(run.t, pe, 0.05), settling_time(run.t, ang, math.radians(1.0))
    rms = float(np.sqrt(np.mean(pe[run.t >= 20.0] ** 2)))
    print(f"{name} {case}: settle |p~| < 5 cm at {ts_p:.2f} s, angle < 1 deg at {ts_a:.2f} s, "
          f"RMS |p~| over 20-30 s {rms:.2e} m, final angle {ang[-1]:.1e} rad")
    assert ts_p < 15.0 and ts_a < 15.0
    assert rms < 1e-3 and ang[run.t >= 20.0].max() < 1e-4
    assert pe[0] > 0.4 and ang[0] > math.radians(30.0)  # the start was really off


# ------------------------------------------------------------------ Lee: exact W_d, W_d'
def _vee_skew(A: np.ndarray) -> np.ndarray:
    S = 0.5 * (A - A.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def test_lee_desired_rates_are_exact_along_a_run():
    """W_d = vee(R_d^T R_d') and W_d' against central differences of R_d and W_d along a
    continuous-time closed loop (the law evaluated in the right-hand side), paper trajectory
    from the paper's start (large transient: W_d is far from zero)."""
    traj, pp = PaperTrajectory(), PlantParams()
    P = lee_param_vector()
    out = np.empty(N_LEE_OUT)

    def law(t, x):
        lee_se3_kernel(quadrotor_output(x), traj.sample(t), 1.0, P, out)
        return out.copy()

    def rhs(t, x):
        o = law(t, x)
        return quadrotor_rhs(x, o[0], o[1:4], pp.m, pp.J, pp.g)

    sol = solve_ivp(rhs, (0.0, 3.0), PAPER_INITIAL_STATE, method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=True)
    assert sol.success
    h = 1e-4
    errs_w, errs_dw, scale_w, scale_dw = [], [], [], []
    for t in np.linspace(0.1, 2.9, 57):
        o, op, om = law(t, sol.sol(t)), law(t + h, sol.sol(t + h)), law(t - h, sol.sol(t - h))

        def Rd(v):
            return np.column_stack([v[LEE_SLICE[k]] for k in ("b1_d", "b2_d", "b3_d")])

        w_fd = _vee_skew(Rd(o).T @ (Rd(op) - Rd(om)) / (2 * h))
        dw_fd = (op[LEE_SLICE["W_d"]] - om[LEE_SLICE["W_d"]]) / (2 * h)
        errs_w.append(np.abs(w_fd - o[LEE_SLICE["W_d"]]).max())
        errs_dw.append(np.abs(dw_fd - o[LEE_SLICE["dW_d"]]).max())
        scale_w.append(np.abs(o[LEE_SLICE["W_d"]]).max())
        scale_dw.append(np.abs(o[LEE_SLICE["dW_d"]]).max())
    rw, rdw = max(errs_w) / max(scale_w), max(errs_dw) / max(scale_dw)
    print(f"lee W_d: max |W_d| {max(scale_w):.3g} rad/s, FD residual {max(errs_w):.2e} "
          f"(rel {rw:.1e}); W_d': max {max(scale_dw):.3g} rad/s^2, FD residual "
          f"{max(errs_dw):.2e} (rel {rdw:.1e})")
    assert max(scale_w) > 0.3 and max(scale_dw) > 1.0  # the check is not about zeros
    assert rw < 1e-5 and rdw < 1e-5


# ------------------------------------------------------------------ quat_hybrid jumps
@pytest.mark.parametrize("h", [1, -1])
@pytest.mark.parametrize("beyond", [True, False])
def test_quat_jumps_exactly_when_h_q0_below_minus_delta(h, beyond):
    """At hover (R_d = R_r = I) the error quaternion is q itself: q0 = -h (delta +- 1e-3)."""
    delta = QuatGains.scaled().delta
    q0 = -h * (delta + (1e-3 if beyond else -1e-3))
    q = np.r_[q0, 0.0, 0.0, math.sqrt(1.0 - q0 * q0)]
    x = mq.initial_state(p=(0.0, 0.0, 1.0), q=q)
    ctrl = QuatHybridController(mrp_set=h)
    u = ctrl.update(0.0, x, HOVER.sample(0.0))
    assert u.law.q_err == pytest.approx(q, abs=1e-12)
    assert u.jumped is beyond
    assert u.mrp_set == (-h if beyond else h) and ctrl.n_jumps == int(beyond)
    assert (u.law.jump_margin > 0.0) is False  # after the decision, in the flow set


def test_quat_recovers_from_beyond_180_with_outward_spin_without_unwinding():
    """185 deg in the memory's frame (h = +1), spinning further out at 20 rad/s: the
    controller switches once and continues the rotation; never switching (max_jumps = 0)
    it brakes and turns back, travelling more than the long way round."""
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 185.0), w=(20.0, 0, 0))
    geo0 = math.radians(175.0)
    run = run_sampled(QuatHybridController(mrp_set=1), HOVER, x0, 20.0)
    stuck = run_sampled(QuatHybridController(mrp_set=1, max_jumps=0), HOVER, x0, 10.0)
    t_hyb, t_stuck = travel("quat_hybrid", run), travel("quat_hybrid", stuck)
    ang = att_err("quat_hybrid", run)
    print(f"quat_hybrid beyond 180: {run.jumped.sum()} jump at t = {run.t[run.jumped][0]:.2f} "
          f"s, travel {math.degrees(t_hyb):.1f} deg (no switch: {math.degrees(t_stuck):.1f}), "
          f"angle < 1 deg at {settling_time(run.t, ang, math.radians(1.0)):.2f} s")
    assert run.jumped.sum() == 1 and run.h[-1] == -1
    assert t_hyb < 2 * math.pi - geo0 < t_stuck
    assert ang[-1] < math.radians(1.0) and pos_err("quat_hybrid", run)[-1] < 0.05


# ------------------------------------------------------------------ unwinding
@pytest.mark.parametrize("angle", [200.0, 270.0])
def test_noswitch_unwinds_where_hybrid_does_not(angle):
    """Start beyond 180 deg in the original set, at rest: geodesic angle 360 - angle. The
    controller stuck in the original set travels the long way (> 2 pi - geodesic, up to 2
    deg of slack for the position loop's motion of R_d); the hybrid one starts in the shortest
    set and travels about the geodesic angle."""
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), angle))
    geo = math.radians(360.0 - angle)
    res = {}
    for name in ("mrp_hybrid", "mrp_noswitch", "quat_hybrid", "lee_se3"):
        run = run_sampled(make_controller(name), HOVER, x0, 10.0)
        assert att_err(name, run)[-1] < 0.05, name
        res[name] = travel(name, run)
    print(f"start {angle:.0f} deg (geodesic {math.degrees(geo):.0f}): travel " + ", ".join(
        f"{k} {math.degrees(v):.1f} deg" for k, v in res.items()))
    assert res["mrp_noswitch"] > 2 * math.pi - geo - math.radians(2.0)
    for name in ("mrp_hybrid", "quat_hybrid", "lee_se3"):
        assert res[name] < geo + math.radians(20.0), name


def test_lee_from_170_deg_roll_converges_almost_globally():
    """Almost global: the attitude error e_R = sin(angle) axis is small near 180 deg, so the
    recovery starts slowly; it still converges (the 180 deg set is unstable, measure zero)."""
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 170.0))
    run = run_sampled(LeeSE3Controller(), HOVER, x0, 30.0)
    ang = att_err("lee_se3", run)
    e_R0 = np.linalg.norm(run.diag[0, LEE_SLICE["e_R"]])
    t90 = float(run.t[np.argmax(ang < math.radians(90.0))])
    ts = settling_time(run.t, ang, math.radians(1.0))
    print(f"lee_se3 from 170 deg roll: |e_R(0)| = {e_R0:.3f}, below 90 deg at {t90:.2f} s, "
          f"below 1 deg at {ts:.2f} s, final |p~| {pos_err('lee_se3', run)[-1]:.1e} m")
    assert e_R0 == pytest.approx(math.sin(math.radians(170.0)), rel=1e-9)
    assert ts < 30.0 and pos_err("lee_se3", run)[-1] < 1e-3


# ------------------------------------------------------------------ MRP configurations
def test_registry_names_and_types():
    assert CONTROLLER_NAMES == ("mrp_hybrid", "mrp_memoryless", "mrp_noswitch", "lee_se3",
                                "quat_hybrid")
    assert type(make_controller("mrp_hybrid")) is HybridController
    assert isinstance(make_controller("mrp_memoryless"), MemorylessMRPController)
    assert make_controller("mrp_noswitch").mrp_set == 1
    assert make_controller("mrp_noswitch", mrp_set=-1).mrp_set == -1
    with pytest.raises(ParameterError, match="unknown controller"):
        make_controller("pid")


def test_memoryless_takes_the_shortest_set_every_sample():
    """120 deg spinning outward at 100 rad/s: the memoryless law switches at 180 deg with no
    hysteresis (reported as jumps), |theta~| <= 1 always, and not later than the hybrid one
    (which waits for |theta~| >= 1 + delta)."""
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 120.0), w=(100.0, 0, 0))
    ml = run_sampled(make_controller("mrp_memoryless"), HOVER, x0, 0.2)
    hy = run_sampled(make_controller("mrp_hybrid"), HOVER, x0, 0.2)
    th_ml = np.linalg.norm(ml.diag[:, LAW_SLICE["theta_err"]], axis=1)
    assert th_ml.max() <= 1.0 + 1e-12 and ml.jumped.sum() >= 1 and hy.jumped.sum() >= 1
    assert np.argmax(ml.jumped) <= np.argmax(hy.jumped)  # no hysteresis: not later
    assert np.all(ml.h == ml.diag[:, LAW_SLICE["h"].start])


def test_noswitch_refuses_due_jumps():
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 200.0))
    u = make_controller("mrp_noswitch").update(0.0, x0, HOVER.sample(0.0))
    assert u.capped and not u.jumped and u.mrp_set == 1


# ------------------------------------------------------------------ object interface
@pytest.mark.parametrize("name", BASELINES)
def test_baseline_memory_reset_and_bad_input(name):
    ctrl = make_controller(name)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 200.0))
    u = ctrl.update(0.0, x0, HOVER.sample(0.0))
    mem = ctrl.memory
    assert mem.q_prev == pytest.approx(tuple(x0[6:10])) and mem.mrp_set == u.mrp_set
    flipped = x0.copy()
    flipped[6:10] *= -1.0  # the same attitude, other sign: lifted, same commands
    u2 = ctrl.update(0.01, flipped, HOVER.sample(0.01))
    assert u2.T == pytest.approx(u.T) and u2.tau == pytest.approx(u.tau, abs=1e-9)
    bad = x0.copy()
    bad[0] = np.nan
    before = ctrl.memory
    with pytest.raises(StateError):
        ctrl.update(0.02, bad, HOVER.sample(0.02))
    assert ctrl.memory is before
    ctrl.reset()
    assert ctrl.memory.q_prev is None and ctrl.n_jumps == 0


# ------------------------------------------------------------------ IOSystems
@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_iosys_matches_object_at_random_states(name):
    rng = np.random.default_rng(11)
    sys = make_controller_iosys(name)
    traj = PaperTrajectory()
    zero = sys.output(0.0, None, np.zeros(sys.ninputs))  # python-control's placeholder
    assert not np.any(zero)
    for _ in range(20):
        q = rng.normal(size=4)
        x = np.r_[rng.normal(size=3), rng.normal(size=3), q / np.linalg.norm(q),
                  3.0 * rng.normal(size=3)]
        r = traj.sample(float(rng.uniform(0.0, 60.0)))
        u = make_controller(name).update(0.0, x, r)
        y = sys.output(0.0, None, np.r_[x, r], params={"mrp_set": u.mrp_set})
        np.testing.assert_allclose(y, np.r_[u.T, u.tau], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", BASELINES)
def test_iosys_closes_the_loop_by_names(name):
    """interconnect with the plant and the reference (its all-zero placeholder pass) and a
    short python-control run that agrees with the sampled object at t = 0."""
    ref = mq.reference_iosys(HOVER, name="ref")
    ctrl = make_controller_iosys(name, name="ctrl")
    plant = quadrotor_iosys(name="plant")
    cl = ct.interconnect([plant, ctrl, ref], inputs=[], outlist=["ctrl.T"], outputs=["T"])
    x0 = mq.initial_state(p=(0.5, 0.0, 1.0), q=axis_angle((1, 1, 0), 60.0))
    resp = ct.input_output_response(cl, [0.0, 0.05], 0.0, x0)
    u = make_controller(name).update(0.0, x0, HOVER.sample(0.0))
    T = np.asarray(resp.outputs).reshape(-1)
    assert T[0] == pytest.approx(u.T, rel=1e-12) and np.all(np.isfinite(T))
