"""HybridController: the one sampled hybrid controller, in a hand-written loop as a user would.

Checks that a user's own loop around :class:`~mrpquad_ctrl.HybridController` reproduces
:func:`~mrpquad_ctrl.simulate_sampled` bit for bit (paper scenario and a start that jumps),
that both equal an independent loop written from the law and the jump rule directly (the
algorithm before the object existed), the memory semantics (initial set, sign lift, reset,
get/set, failed updates leave it unchanged, the Zeno cap), and that ``simulate_sampled``
accepts a plant that is not the compiled one.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

import mrpquad_ctrl as mq
from mrpquad_ctrl.errors import ParameterError, StateError
from mrpquad_ctrl.hybrid import HybridController, HybridMemory, check_jump, shortest_set
from mrpquad_ctrl.law import LAW_SLICE, control_law_fast
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_models import get_plant_params, quadrotor_iosys, quadrotor_output, rk4_step

DT, SUBSTEPS = 0.01, 10
HOVER_AT = (0.0, 0.0, 1.0)


def _axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[math.cos(angle / 2.0), math.sin(angle / 2.0) * a]


def spinning_start() -> np.ndarray:
    """120 deg about x, spinning outward at 100 rad/s in the original set: jumps at t = 0.02 s."""
    return mq.initial_state(p=HOVER_AT, q=_axis_angle((1, 0, 0), math.radians(120.0)),
                            w=(100.0, 0.0, 0.0))


def hand_loop(traj, x0, t_final, h0=None, rule="paper"):
    """What a user writes around an outside simulator: measure, update, hold, integrate."""
    prm = mq.ControllerParams()
    ctrl = HybridController(prm, mrp_set=h0, jump_rule=rule)
    pp = get_plant_params(quadrotor_iosys())
    n = round(t_final / DT)
    x = np.array(x0, float)
    X, U, H, J = [], [], [], []
    for k in range(n + 1):
        t = k * DT
        u = ctrl.update(t, quadrotor_output(x), traj.sample(t))
        X.append(x), U.append(np.r_[u.T, u.tau]), H.append(u.mrp_set), J.append(u.jumped)
        if k < n:
            x = rk4_step(x, u.T, u.tau, DT, SUBSTEPS, pp)
    return np.array(X), np.array(U), np.array(H), np.array(J)


def reference_loop(traj, x0, t_final, h0=None, rule="paper"):
    """Independent of HybridController: the law and check_jump called directly."""
    prm = mq.ControllerParams()
    P = prm.as_array()
    pp = get_plant_params(quadrotor_iosys())
    n = round(t_final / DT)
    x = np.array(x0, float)
    h = h0 or shortest_set(quadrotor_output(x), traj.sample(0.0), P)
    X, U, H = [], [], []
    for k in range(n + 1):
        t = k * DT
        y, r = quadrotor_output(x), traj.sample(t)
        if check_jump(y, r, h, P, prm.delta, rule).jump:
            h = -h
        out = control_law_fast(y, r, h, P)
        X.append(x), U.append(out.flat[:4].copy()), H.append(h)
        if k < n:
            x = rk4_step(x, out.T, out.tau, DT, SUBSTEPS, pp)
    return np.array(X), np.array(U), np.array(H)


@pytest.mark.parametrize("case", ["paper", "jumping"])
def test_hand_loop_equals_simulate_sampled_bit_for_bit(case):
    if case == "paper":
        traj, x0, t_final, h0 = PaperTrajectory(), mq.initial_state(yaw=1.5 * np.pi), 20.0, None
    else:
        traj, x0, t_final, h0 = Hover(position=HOVER_AT), spinning_start(), 2.0, 1
    X, U, H, J = hand_loop(traj, x0, t_final, h0)
    res = mq.simulate_sampled(mq.closed_loop_iosys(traj), x0, t_final, dt=DT,
                              substeps=SUBSTEPS, h0=h0)
    np.testing.assert_array_equal(X, res.x)
    np.testing.assert_array_equal(U, res.law[:, :4])
    np.testing.assert_array_equal(H, res.h)
    assert [k * DT for k in np.flatnonzero(J)] == [ev.t for ev in res.jumps]
    Xr, Ur, Hr = reference_loop(traj, x0, t_final, h0)
    np.testing.assert_array_equal(X, Xr)
    np.testing.assert_array_equal(U, Ur)
    np.testing.assert_array_equal(H, Hr)
    if case == "jumping":
        assert J.sum() >= 1 and not J[0]  # a jump after the first sample
    else:
        assert J.sum() == 0


def test_update_result_and_first_set():
    traj = PaperTrajectory()
    x = mq.initial_state(yaw=1.5 * np.pi)
    r = traj.sample(0.0)
    c = HybridController()
    assert c.mrp_set == 0 and c.memory == HybridMemory()
    u = c.update(0.0, x, r)
    P = mq.ControllerParams().as_array()
    h = shortest_set(x, r, P)
    ref = control_law_fast(x, r, h, P)
    assert u.mrp_set == h == c.mrp_set and not u.jumped and u.jump is None and not u.capped
    assert u.T == ref.T and np.array_equal(u.tau, ref.tau)
    assert np.array_equal(u.law.flat, ref.flat)
    assert np.linalg.norm(u.law.theta_err) <= 1.0
    # an explicit start set is honoured even where the shortest set is the other one: the
    # first sample evaluates it (|theta| > 1 + delta there) and the paper rule switches back
    u2 = HybridController(mrp_set=-h).update(0.0, x, r)
    other = control_law_fast(x, r, -h, P)
    assert u2.jump.theta_norm == pytest.approx(np.linalg.norm(other.theta_err), rel=1e-15)
    assert u2.jumped and u2.mrp_set == h and np.array_equal(u2.law.flat, ref.flat)


def test_sign_lift_keeps_the_set_meaningful():
    """An antipodal measured quaternion (same rotation) gives the same commands and set."""
    traj = Hover(position=HOVER_AT)
    x = spinning_start()
    r = traj.sample(0.0)
    a, b = HybridController(mrp_set=1), HybridController(mrp_set=1)
    ua = a.update(0.0, x, r)
    b.update(0.0, x, r)
    xf = x.copy()
    xf[6:10] *= -1.0
    ub = b.update(0.01, xf, r)
    ua2 = a.update(0.01, x, r)
    assert ub.T == ua2.T and np.array_equal(ub.tau, ua2.tau) and ub.mrp_set == ua2.mrp_set
    assert b.memory.q_prev == tuple(x[6:10])  # the lifted sign is what is remembered
    # without memory the flip means the other MRP set: the lift is what prevents that
    P = mq.ControllerParams().as_array()
    raw = control_law_fast(xf, r, 1, P)
    assert not np.allclose(raw.tau, ua.tau)


def test_memory_get_set_reset_and_failed_update():
    traj = Hover(position=HOVER_AT)
    X = hand_loop(traj, spinning_start(), 0.1, h0=1)[0]
    c = HybridController(mrp_set=1)
    for k in range(5):
        c.update(k * DT, quadrotor_output(X[k]), traj.sample(k * DT))
    mem = c.memory
    assert mem.n_jumps == 1 and mem.mrp_set == -1
    bad = spinning_start()
    bad[6] = np.nan
    with pytest.raises(StateError, match="NaN"):
        c.update(0.05, bad, traj.sample(0.05))
    assert c.memory == mem  # unchanged by the failed update
    d = HybridController(mrp_set=1)
    d.memory = HybridMemory.from_dict(mem.to_dict())
    y5 = quadrotor_output(X[5])
    ud, uc = d.update(0.05, y5, traj.sample(0.05)), c.update(0.05, y5, traj.sample(0.05))
    assert ud.T == uc.T and np.array_equal(ud.tau, uc.tau) and d.memory == c.memory
    c.reset()
    assert c.memory == HybridMemory(mrp_set=1)
    with pytest.raises(StateError, match="mrp_set"):
        HybridMemory(mrp_set=2)
    with pytest.raises(StateError, match="n_jumps"):
        HybridMemory(n_jumps=-1)
    with pytest.raises(StateError, match="q_prev"):
        HybridMemory(q_prev=(1.0, 0.0))
    with pytest.raises(StateError, match="HybridMemory"):
        c.memory = {"mrp_set": 1}


def test_constructor_validation():
    with pytest.raises(ParameterError, match="jump rule"):
        HybridController(jump_rule="sometimes")
    with pytest.raises(ParameterError, match="mrp_set"):
        HybridController(mrp_set=0)
    with pytest.raises(ParameterError, match="max_jumps"):
        HybridController(max_jumps=-1)
    with pytest.raises(ParameterError, match="ControllerParams"):
        HybridController(params={"k_p": 6.0})
    with pytest.raises(StateError, match="shape"):
        HybridController().update(0.0, np.zeros(12), np.zeros(25))


def test_jump_cap_refuses_and_reports():
    traj = Hover(position=HOVER_AT)
    X = hand_loop(traj, spinning_start(), 0.1, h0=1)[0]
    c = HybridController(mrp_set=1, max_jumps=0)
    capped = [c.update(k * DT, quadrotor_output(X[k]), traj.sample(k * DT)) for k in range(5)]
    assert c.n_jumps == 0 and any(u.capped for u in capped)
    assert all(u.mrp_set == 1 and not u.jumped for u in capped)
    res = mq.simulate_sampled(mq.closed_loop_iosys(traj), spinning_start(), 1.0, h0=1,
                              max_jumps=0)
    assert res.termination == "jump_cap" and res.jumps == []


def test_v2_decrease_rule_consults_the_other_set():
    traj = Hover(position=HOVER_AT)
    x, r = spinning_start(), traj.sample(0.0)
    # at t = 0.02 s the loop jumps under the paper rule; evaluate the decision there
    X, _, _, J = hand_loop(traj, x, 0.05, h0=1, rule="paper")
    k = int(np.flatnonzero(J)[0])
    y = quadrotor_output(X[k])
    for rule in ("paper", "v2_decrease"):
        c = HybridController(mrp_set=1, jump_rule=rule)
        u = c.update(k * DT, y, traj.sample(k * DT))
        chk = check_jump(y, traj.sample(k * DT), 1, mq.ControllerParams().as_array(),
                         0.06, rule)
        assert u.jumped == chk.jump and u.jump.V2_before == chk.V2_before
        assert u.jump.V2_after == chk.V2_after
    assert r.shape == (25,)


def test_simulate_sampled_with_a_plant_that_is_not_the_compiled_one():
    """The same rigid body as a plain python-control system (no plant_params): the generic
    RK4 path gives the compiled plant's run to rounding."""
    ref_plant = quadrotor_iosys()
    plain = ct.nlsys(lambda t, x, u, params=None: ref_plant.dynamics(t, x, u),
                     lambda t, x, u, params=None: ref_plant.output(t, x, u),
                     inputs=ref_plant.input_labels, states=ref_plant.state_labels,
                     outputs=ref_plant.output_labels, name="plant")
    assert getattr(plain, "plant_params", None) is None
    traj = PaperTrajectory()
    x0 = mq.initial_state(yaw=1.5 * np.pi)
    fast = mq.simulate_sampled(mq.closed_loop_iosys(traj), x0, 2.0)
    slow = mq.simulate_sampled(mq.closed_loop_iosys(traj, plant=plain), x0, 2.0)
    np.testing.assert_allclose(slow.x, fast.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(slow.law[:, :4], fast.law[:, :4], rtol=0, atol=1e-9)


def test_lazy_package_namespace():
    names = dir(mq)
    for name in ("HybridController", "controller_iosys", "simulate_sampled", "ControllerParams",
                 "__version__"):
        assert name in names
    assert mq.HybridController is HybridController
    assert LAW_SLICE is mq.LAW_SLICE
    with pytest.raises(AttributeError):
        mq.no_such_name  # noqa: B018


def test_realistic_plant_swaps_in_by_name_and_uses_its_compiled_stepper():
    """The realistic plant closes the loop by signal names with no "unused input" warning
    (wind becomes an external input) and simulate_sampled runs its compiled stepper; the
    result equals a hand loop of HybridController around that stepper."""
    import warnings

    from mrpquad_models import RotorcraftParams, realistic_iosys

    rc = RotorcraftParams.ardrone2()
    plant = realistic_iosys(rc)
    params = mq.ControllerParams(m=rc.mass, J=rc.J, g=rc.g)
    traj = Hover(position=HOVER_AT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cl = mq.closed_loop_iosys(traj, params, plant=plant)
    assert [u for u in cl.sys.input_labels if u.startswith("wind")] == [
        "wind[0]", "wind[1]", "wind[2]"]
    from mrpquad_models.realistic import realistic_initial_state

    x0 = realistic_initial_state(mq.initial_state(p=(0.3, 0.0, 0.8)), rc)
    res = mq.simulate_sampled(cl, x0, 1.0)
    step = plant.sampled_stepper(SUBSTEPS)
    ctrl = HybridController(params)
    x = np.array(x0, float)
    for k in range(res.t.size):
        t = k * DT
        np.testing.assert_array_equal(x, res.x[k])
        u = ctrl.update(t, plant.output(t, x, np.zeros(plant.ninputs)), traj.sample(t))
        np.testing.assert_array_equal(u.law.flat, res.law[k])
        x = step(t, x, np.r_[u.T, u.tau], DT)
    assert res.completed


def test_levels_no_reference_can_satisfy_are_refused_at_construction():
    """M_p = M_v = 100 leaves g - sqrt(3)(M_p + M_v) < 0: no reference, not even hover,
    satisfies eq (9), so the controller is refused when built (not warned per sample); the
    message names the source and the allowed sum. A feasible set of levels is accepted."""
    from mrpquad_ctrl.errors import AssumptionViolation

    with pytest.raises(AssumptionViolation, match=r"HybridController params: Assumption 1.*"
                                                  r"allowed: M_p \+ M_v < g / sqrt\(3\)"):
        HybridController(mq.ControllerParams(M_p=100.0, M_v=100.0))
    assert HybridController(mq.ControllerParams(M_p=2.7, M_v=2.7)).params.M_p == 2.7
