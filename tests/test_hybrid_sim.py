"""Tests of the hybrid logic (``mrpquad_ctrl.hybrid``) and the simulators (``simulate``).

Checks against the paper's claims (eqs 35-39, Section VI) and against independent
computations (re-integration with an independent right-hand side, closed-form V2 changes).
Tolerances are stated next to each check. Large Monte-Carlo campaigns are marked ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mrpquad_ctrl import ControllerParams, StateError, control_law
from mrpquad_ctrl.hybrid import (
    check_jump,
    in_flow_set,
    in_jump_set,
    jump_map,
    jump_margin,
    shortest_set,
)
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.rotations import shadow_mrp
from mrpquad_ctrl.simulate import initial_state, simulate_hybrid, simulate_sampled
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_models import DEFAULT_J, quadrotor_output, quadrotor_rhs

PRM = ControllerParams()
P = PRM.as_array()
DELTA = PRM.delta
BOUND = 1.0 + DELTA
HOVER_AT = (0.0, 0.0, 1.0)


def axis_angle_quat(axis, angle):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.r_[np.cos(angle / 2.0), np.sin(angle / 2.0) * a]


def angle_of(theta):
    """Rotation angle of an MRP: 4 atan |theta|."""
    return 4.0 * np.arctan(np.linalg.norm(theta, axis=-1))


def rows_of_jump(res, ev):
    """Indices of the logged pre-jump and post-jump rows of a JumpEvent."""
    pre = np.flatnonzero((res.t == ev.t) & (res.j == ev.j - 1))
    post = np.flatnonzero((res.t == ev.t) & (res.j == ev.j))
    assert pre.size >= 1 and post.size == 1, (pre, post)
    return pre[-1], post[0]


def independent_rhs(traj, h):
    """Plant rhs (6) with T, tau from the law at the plant outputs (not cl.sys)."""
    def f(t, x):
        law = control_law(quadrotor_output(x), traj.sample(t), h, PRM)
        return quadrotor_rhs(x, law.T, law.tau, 0.46, DEFAULT_J, 9.81, 1.0)
    return f


# ------------------------------------------------------------------ scenarios
@pytest.fixture(scope="module")
def hover():
    return Hover(position=HOVER_AT)


@pytest.fixture(scope="module")
def hover_cl(hover):
    return closed_loop_iosys(hover)


@pytest.fixture(scope="module")
def paper_cl():
    return closed_loop_iosys(PaperTrajectory())


def outward_start():
    """Hover reference; 175 deg attitude error about x in the original set (|theta| = 0.92),
    spinning outward at 40 rad/s about the same axis: the error grows past 186.7 deg
    (|theta| = 1 + delta) before the torque turns it around, so the paper rule jumps.
    (From 170 deg at 8 rad/s the torque stops the spin after ~4 deg and nothing jumps.)"""
    return initial_state(p=HOVER_AT, q=axis_angle_quat((1, 0, 0), np.deg2rad(175.0)),
                         w=(40.0, 0.0, 0.0))


def v2_raising_start():
    """A state on the switching boundary (|theta| = (1 + delta)(1 + 1e-9) in the original set,
    about a tilted axis) spinning at 40 rad/s sideways (omega perpendicular to the error axis),
    at the hover point at rest. Found by a seeded random search over axes and spin directions
    on the boundary; the paper rule's jump raises the physical V2 here (departure D8, docs/theory/departures.md)."""
    ax = np.array([0.72, -0.27, -0.64])
    ax /= np.linalg.norm(ax)
    wd = np.array([0.60, -0.23, 0.77])
    wd -= (wd @ ax) * ax
    wd /= np.linalg.norm(wd)
    phi = 4.0 * np.arctan(BOUND * (1.0 + 1e-9))
    return initial_state(p=HOVER_AT, q=axis_angle_quat(ax, phi), w=40.0 * wd)


@pytest.fixture(scope="module")
def outward_runs(hover_cl):
    return {rule: simulate_hybrid(hover_cl, outward_start(), 2.0, h0=1, jump_rule=rule,
                                  log_dt=1e-3, rtol=1e-10, atol=1e-12)
            for rule in ("paper", "v2_decrease")}


@pytest.fixture(scope="module")
def raising_runs(hover_cl):
    return {rule: simulate_hybrid(hover_cl, v2_raising_start(), 2.0, h0=1, jump_rule=rule,
                                  log_dt=1e-3, rtol=1e-10, atol=1e-12)
            for rule in ("paper", "v2_decrease")}


@pytest.fixture(scope="module")
def paper_runs(paper_cl):
    """The paper's scenario: at rest at the origin, level, yaw 3 pi/2 (the paper gives only the
    yaw); 60 s, continuous (default tolerances) and sampled at 100 Hz."""
    x0 = initial_state(yaw=1.5 * np.pi)
    return {"continuous": simulate_hybrid(paper_cl, x0, 60.0),
            "sampled": simulate_sampled(paper_cl, x0, 60.0)}


# ------------------------------------------------------------------ sets and jump map
def test_sets_and_jump_map():
    assert in_flow_set([BOUND, 0, 0], DELTA) and in_jump_set([BOUND, 0, 0], DELTA)
    assert in_flow_set([0.0, 1.0, 0.0], DELTA) and not in_jump_set([0.0, 1.0, 0.0], DELTA)
    assert not in_flow_set([0.0, 0.0, 1.07], DELTA) and in_jump_set([0.0, 0.0, 1.07], DELTA)
    assert jump_map(1) == -1 and jump_map(-1) == 1
    with pytest.raises(ValueError, match="MRP set"):
        jump_map(0)


def test_jump_margin_sign_and_shortest_set(hover):
    r = hover.sample(0.0)
    for ang, h_short in ((170.0, 1), (190.0, -1)):
        x = initial_state(p=HOVER_AT, q=axis_angle_quat((0, 1, 0), np.deg2rad(ang)))
        assert shortest_set(x, r, P) == h_short
        n_short = np.tan(np.deg2rad(min(ang, 360.0 - ang)) / 4.0)  # tan(170/4)
        n_long = np.tan(np.deg2rad(max(ang, 360.0 - ang)) / 4.0)  # tan(190/4) = 1/n_short
        assert jump_margin(x, r, h_short, P, DELTA, "paper") == pytest.approx(
            n_short - BOUND, abs=1e-12)
        assert jump_margin(x, r, -h_short, P, DELTA, "paper") == pytest.approx(
            n_long - BOUND, abs=1e-12)
        assert n_long - BOUND > 0 > n_short - BOUND
    with pytest.raises(ValueError, match="jump rule"):
        check_jump(x, r, 1, P, DELTA, "sometimes")


# ------------------------------------------------------------------ jump location
@pytest.mark.parametrize("rule", ["paper", "v2_decrease"])
def test_jump_located_precisely(outward_runs, hover, rule):
    res = outward_runs[rule]
    assert res.termination == "t_final"
    assert len(res.jumps) >= 1
    ev = res.jumps[0]
    pre, post = rows_of_jump(res, ev)
    th, dth = res.diag("theta_err"), res.diag("dtheta_err")
    n = np.linalg.norm(th[pre])
    rate = th[pre] @ dth[pre] / n  # d|theta|/dt along the flow
    assert rate > 0.0  # crossing outward
    dt_loc = abs(n - BOUND) / abs(rate)
    assert dt_loc <= 1e-9, dt_loc
    # Independent check of the located point: re-integrate from the last flow row before it
    # with an independent rhs at rtol 1e-13 and measure the margin there.
    assert res.j[pre - 1] == res.j[pre] and res.t[pre - 1] < ev.t
    sol = solve_ivp(independent_rhs(hover, int(res.h[pre])), (res.t[pre - 1], ev.t),
                    res.x[pre - 1], method="DOP853", rtol=1e-13, atol=1e-14)
    n_ind = np.linalg.norm(control_law(quadrotor_output(sol.y[:, -1]), hover.sample(ev.t),
                                       int(res.h[pre]), PRM).theta_err)
    assert abs(n_ind - BOUND) / rate <= 1e-9, abs(n_ind - BOUND) / rate
    # post-jump row: shadow MRP, same plant state, same t, j + 1, other set.
    np.testing.assert_allclose(th[post], shadow_mrp(th[pre]), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.x[post], res.x[pre])
    assert res.t[post] == res.t[pre] == ev.t
    assert res.j[post] == res.j[pre] + 1 == ev.j
    assert res.h[post] == -res.h[pre] == ev.h_after and ev.h_before == res.h[pre]
    assert np.linalg.norm(th[post]) == pytest.approx(1.0 / BOUND, rel=1e-9)


def test_hybrid_time_domain(outward_runs):
    for res in outward_runs.values():
        assert np.all(np.diff(res.t) >= 0.0)
        assert np.all(np.diff(res.j) >= 0)
        jumped = np.diff(res.j) > 0
        assert jumped.sum() == len(res.jumps)
        # a jump has zero duration; a flow row advances t
        assert np.all(np.diff(res.t)[jumped] == 0.0)
        assert np.all(np.diff(res.t)[~jumped] > 0.0)
        # h flips exactly at the jumps
        assert np.array_equal(np.diff(res.h) != 0, jumped)


@pytest.mark.parametrize("rule", ["paper", "v2_decrease"])
def test_theta_continuous_on_flows(outward_runs, rule):
    """Between consecutive rows of one flow, |d theta| <= 1.5 dt max_rows|theta'| + 1e-12.

    (The factor 1.5 covers the rate peaking between rows; measured ratio 0.97.) Across the
    logged jump the change is ~2, which this bound would flag — so the check can fail.
    """
    res = outward_runs[rule]
    th = res.diag("theta_err")
    max_rate = np.linalg.norm(res.diag("dtheta_err"), axis=1).max()
    d = np.linalg.norm(np.diff(th, axis=0), axis=1)
    dt = np.diff(res.t)
    flows = np.diff(res.j) == 0
    assert np.all(d[flows] <= 1.5 * dt[flows] * max_rate + 1e-12)
    assert np.all(d[~flows] > 1.0)  # the jumps are discontinuities of theta


def test_theta_bounded_under_paper_rule(outward_runs, raising_runs, paper_runs):
    """|theta~| <= 1 + delta + 1e-9 at every row after t = 0 (the V2-raising start is placed
    1e-9 relative inside the jump set on purpose; it jumps at t = 0)."""
    for res in (outward_runs["paper"], raising_runs["paper"], *paper_runs.values()):
        n = np.linalg.norm(res.diag("theta_err"), axis=1)
        assert n[res.t > 0.0].max() <= BOUND + 1e-9
        assert n[0] <= BOUND * (1.0 + 2e-9)


# ------------------------------------------------------------------ V2 at jumps
def v2_from_parts(x, law):
    """V2 (36) from its parts with the *physical* rate: w_err = w_state - w_star."""
    we = x[10:13] - law.w_star
    return PRM.k_b * law.V1 + 2.0 * np.log1p(law.theta_err @ law.theta_err) + 0.5 * we @ (
        DEFAULT_J @ we)


@pytest.mark.parametrize("which", ["outward", "raising"])
@pytest.mark.parametrize("rule", ["paper", "v2_decrease"])
def test_jump_V2_logged(outward_runs, raising_runs, hover, rule, which):
    res = (outward_runs if which == "outward" else raising_runs)[rule]
    if which == "raising" and rule == "v2_decrease":
        assert res.jumps == []  # the rule refuses the V2-raising switch
    assert all(ev.theta_norm >= BOUND - 1e-12 for ev in res.jumps)
    V2 = res.diag("V2")
    th = res.diag("theta_err")
    for ev in res.jumps:
        pre, post = rows_of_jump(res, ev)
        assert ev.V2_before == pytest.approx(V2[pre], rel=1e-12)
        assert ev.V2_after == pytest.approx(V2[post], rel=1e-12)
        r = hover.sample(ev.t)
        y = quadrotor_output(res.x[pre])
        assert ev.V2_before == pytest.approx(
            v2_from_parts(res.x[pre], control_law(y, r, ev.h_before, PRM)), rel=1e-12)
        assert ev.V2_after == pytest.approx(
            v2_from_parts(res.x[pre], control_law(y, r, ev.h_after, PRM)), rel=1e-12)
        n = np.linalg.norm(th[pre])
        drop = ev.V2_mrp_after - ev.V2_mrp_before
        assert drop <= -4.0 * np.log(1.0 + DELTA) + 1e-12  # eq (39)
        assert drop == pytest.approx(2.0 * np.log(1.0 / n**2), abs=1e-12)  # eq (38)
        assert ev.V2_mrp_before == pytest.approx(2.0 * np.log1p(n * n), abs=1e-12)
        if rule == "v2_decrease":
            assert ev.V2_after < ev.V2_before


def test_paper_rule_jump_can_raise_V2(hover):
    """Departure D8 (docs/theory/departures.md): at a boundary state spinning 40 rad/s sideways the paper rule's jump
    raises the physical V2 (the vehicle's w cannot jump, so w_err jumps by
    w_star(theta) - w_star(Upsilon(theta)), ~200 rad/s). Measured: V2 18.16 -> 26.10 (+7.94)
    while its MRP part drops 1.506 -> 1.273 (= -4 ln 1.06)."""
    x, r = v2_raising_start(), hover.sample(0.0)
    assert abs(x[10:13] @ np.array([0.72, -0.27, -0.64])) < 1e-12  # sideways spin
    assert np.linalg.norm(x[10:13]) == pytest.approx(40.0)
    chk = check_jump(x, r, 1, P, DELTA, "paper")
    assert chk.theta_norm == pytest.approx(BOUND, rel=1e-8) and chk.theta_norm >= BOUND
    assert chk.jump
    assert chk.V2_after - chk.V2_before > 5.0
    assert chk.V2_mrp_after - chk.V2_mrp_before == pytest.approx(-4.0 * np.log(BOUND), abs=1e-7)
    # independent value of the rise from the law's parts with the physical rate
    a, b = control_law(x, r, 1, PRM), control_law(x, r, -1, PRM)
    assert chk.V2_after - chk.V2_before == pytest.approx(
        v2_from_parts(x, b) - v2_from_parts(x, a), rel=1e-10)
    # the physical rate is the same in both sets; w_err jumps by ~200 rad/s
    np.testing.assert_allclose(a.w_err + a.w_star, x[10:13], atol=1e-12)
    np.testing.assert_allclose(b.w_err + b.w_star, x[10:13], atol=1e-12)
    assert np.linalg.norm(b.w_err - a.w_err) > 150.0
    # the V2-decrease rule refuses this switch
    assert not check_jump(x, r, 1, P, DELTA, "v2_decrease").jump


def test_paper_rule_V2_raising_jump_in_simulation(raising_runs):
    res = raising_runs["paper"]
    assert len(res.jumps) == 1 and res.jumps[0].t == 0.0
    ev = res.jumps[0]
    assert ev.V2_after > ev.V2_before + 5.0
    # the refusing rule flows on with |theta| > 1 + delta until it re-enters the flow set
    ref = raising_runs["v2_decrease"]
    n = np.linalg.norm(ref.diag("theta_err"), axis=1)
    assert n[0] >= BOUND and n[-1] < 1e-2


# ------------------------------------------------------------------ V2 along flows
def assert_v2_nonincreasing_on_flows(res, tol=1e-7):
    V2 = res.diag("V2")
    flows = np.diff(res.j) == 0
    inc = np.diff(V2)[flows]
    lim = tol * np.maximum(1.0, V2[:-1][flows])
    assert np.all(inc <= lim), (inc - lim).max()
    return inc.max()


def test_V2_nonincreasing_on_flows(outward_runs, raising_runs, paper_cl):
    """rtol 1e-10: increase of V2 between flow rows <= 1e-7 max(1, V2) (integration error of
    V2 ~ rtol times its magnitude; the real decrease rate is far larger than that)."""
    for res in (*outward_runs.values(), *raising_runs.values()):
        assert_v2_nonincreasing_on_flows(res)
    res = simulate_hybrid(paper_cl, initial_state(yaw=1.5 * np.pi), 10.0, rtol=1e-10,
                          atol=1e-12)
    assert_v2_nonincreasing_on_flows(res)


# ------------------------------------------------------------------ jump cap
def test_jump_cap(hover_cl):
    x0 = initial_state(p=HOVER_AT, q=axis_angle_quat((0, 1, 0), 4.0 * np.arctan(1.2)))
    res = simulate_hybrid(hover_cl, x0, 1.0, h0=1, max_jumps=0)
    assert res.termination == "jump_cap"
    assert res.jumps == [] and res.t[-1] == 0.0
    res = simulate_sampled(hover_cl, x0, 1.0, h0=1, max_jumps=0)
    assert res.termination == "jump_cap"
    assert res.jumps == [] and res.t[-1] == 0.0
    # with one jump allowed it switches at t = 0 and completes
    res = simulate_hybrid(hover_cl, x0, 1.0, h0=1, max_jumps=1)
    assert res.termination == "t_final" and len(res.jumps) == 1 and res.jumps[0].t == 0.0


# ------------------------------------------------------------------ the paper's scenario
@pytest.mark.parametrize("kind", ["continuous", "sampled"])
def test_paper_scenario_claims(paper_runs, kind):
    """Section VI: convergence, short-way rotation, no jump, saturation early, thrust range.

    Measured (continuous): |p~| 3.7e-3 m at 10 s, 1.7e-9 m at 30 s; max |theta~| 0.4166 (t=0);
    max |sigma_p| 1.0 before 2 s, 6e-3 after 10 s; T in [4.15, 5.42] N (2mg = 9.03 N).
    Sampled: the ZOH leaves a steady |p~| ~ 3e-4 m.
    """
    res = paper_runs[kind]
    t = res.t
    assert res.termination == "t_final" and t[-1] == pytest.approx(60.0)
    pe = np.linalg.norm(res.diag("p_err"), axis=1)
    ang = angle_of(res.diag("theta_err"))
    assert pe[t >= 10.0].max() < 1e-2
    assert pe[t >= 30.0].max() < (1e-6 if kind == "continuous" else 1e-3)
    assert ang[t >= 30.0].max() < (1e-6 if kind == "continuous" else 1e-5)
    # short way: the initial error is the 90 deg yaw offset plus the tilt of R_d towards the
    # saturated u_p (p~(0) = (-2, 0, -0.5) m): |theta~(0)| = 0.4166 >= tan(pi/8) = 0.4142, the
    # largest of the run; the long way would need |theta~| > 1.
    n = np.linalg.norm(res.diag("theta_err"), axis=1)
    assert np.tan(np.pi / 8.0) <= n[0] < 0.42
    assert n.max() == n[0] and n.max() <= 1.0
    assert len(res.jumps) == 0 and np.all(res.j == 0) and np.unique(res.h).size == 1
    # yaw of the vehicle relative to the reference moves by +pi/2 (3pi/2 -> 2pi), not -3pi/2
    yaw = Rotation.from_quat(res.x[:, 6:10], scalar_first=True).as_euler("ZYX")[:, 0]
    rel = np.unwrap(yaw - 2.0 * np.pi / 90.0 * t)
    assert rel[-1] - rel[0] == pytest.approx(np.pi / 2.0, abs=1e-3)
    # saturation early, not later
    sp = np.abs(res.diag("sat_p"))
    assert sp[t <= 2.0].max() > 0.9
    assert sp[t >= 10.0].max() < 0.05
    T = res.diag("T")
    assert T.min() > 0.0 and T.max() < 2.0 * 0.46 * 9.81


def test_sampled_vs_continuous_paper(paper_runs, paper_cl):
    """Sampled (ZOH, 100 Hz) vs continuous position over the paper run.

    Measured: max difference 3.9e-3 m (at t = 0.74 s, in the saturated transient), 3.1e-4 m
    after 10 s; halving dt halves it (1.97e-3 m at 200 Hz): the gap is the ZOH's first-order
    error, not a model difference.
    """
    cont, samp = paper_runs["continuous"], paper_runs["sampled"]

    def gap(s):
        xi = np.column_stack([np.interp(s.t, cont.t, cont.x[:, k]) for k in range(3)])
        return np.linalg.norm(xi - s.x[:, :3], axis=1)

    d = gap(samp)
    assert d.max() < 5e-3
    assert d[samp.t >= 10.0].max() < 5e-4
    d2 = gap(simulate_sampled(paper_cl, initial_state(yaw=1.5 * np.pi), 5.0, dt=0.005,
                              substeps=5))
    assert d.max() / d2.max() == pytest.approx(2.0, rel=0.1)


# ------------------------------------------------------------------ global tracking
def random_starts(n, seed, pd0):
    """Attitudes uniform on SO(3) (the first one upside down, q = (0, 1, 0, 0)), |v| <= 5 m/s,
    |w| <= 10 rad/s, positions within 3 m of p_d(0) (uniform in the balls)."""
    rng = np.random.default_rng(seed)

    def ball(radius):
        d = rng.normal(size=3)
        return radius * rng.uniform() ** (1.0 / 3.0) * d / np.linalg.norm(d)

    qs = Rotation.random(n, rng=rng).as_quat(scalar_first=True)
    qs[0] = (0.0, 1.0, 0.0, 0.0)
    return [initial_state(p=pd0 + ball(3.0), v=ball(5.0), q=qs[i], w=ball(10.0))
            for i in range(n)]


def run_global(cl, starts, sim):
    """Worst position error (m) and attitude error (rad) at t = 30 s over the starts."""
    worst_p = worst_a = 0.0
    for x0 in starts:
        res = sim(cl, x0, 30.0)
        assert res.termination == "t_final" and res.t[-1] == pytest.approx(30.0)
        assert np.linalg.norm(res.diag("theta_err"), axis=1).max() <= BOUND + 1e-9
        worst_p = max(worst_p, float(np.linalg.norm(res.diag("p_err")[-1])))
        worst_a = max(worst_a, float(angle_of(res.diag("theta_err")[-1])))
    return worst_p, worst_a


@pytest.fixture(scope="module")
def pd0():
    return PaperTrajectory().sample(0.0)[:3]


def test_global_tracking_sampled(paper_cl, pd0):
    """50 starts, 100 Hz sampled: |p~(30)| < 1 cm, angle(30) < 1e-3 rad.
    Measured worst: 2.2e-4 m, 4.6e-8 rad (slow variant, 200 other starts: 3.0e-3 m, 8.7e-7 rad)."""
    starts = random_starts(50, 12345, pd0)
    assert np.array_equal(starts[0][6:10], [0.0, 1.0, 0.0, 0.0])
    worst_p, worst_a = run_global(paper_cl, starts, simulate_sampled)
    assert worst_p < 1e-2 and worst_a < 1e-3


def test_global_tracking_continuous(paper_cl, pd0):
    """5 of the same starts (incl. upside down) with the continuous hybrid simulator.
    Measured worst: 1.1e-6 m, 3.9e-9 rad (slow variant, 50 other starts: 3.9e-5 m, 2.6e-8 rad)."""
    worst_p, worst_a = run_global(paper_cl, random_starts(50, 12345, pd0)[:5], simulate_hybrid)
    assert worst_p < 1e-2 and worst_a < 1e-3


@pytest.mark.slow
def test_global_tracking_sampled_200(paper_cl, pd0):
    worst_p, worst_a = run_global(paper_cl, random_starts(200, 777, pd0), simulate_sampled)
    assert worst_p < 1e-2 and worst_a < 1e-3


@pytest.mark.slow
def test_global_tracking_continuous_50(paper_cl, pd0):
    worst_p, worst_a = run_global(paper_cl, random_starts(50, 777, pd0), simulate_hybrid)
    assert worst_p < 1e-2 and worst_a < 1e-3


# ------------------------------------------------------------------ bad inputs
@pytest.mark.parametrize("sim", [simulate_hybrid, simulate_sampled])
def test_bad_inputs(hover_cl, sim):
    x_nan = initial_state(p=HOVER_AT)
    x_nan[3] = np.nan
    with pytest.raises(StateError, match="finite"):
        sim(hover_cl, x_nan, 0.1)
    x_zero_q = initial_state(p=HOVER_AT)
    x_zero_q[6:10] = 0.0  # initial_state itself refuses it (issue 19)
    with pytest.raises(StateError, match="unit norm"):
        sim(hover_cl, x_zero_q, 0.1)
    with pytest.raises(StateError, match="13"):
        sim(hover_cl, np.zeros(12), 0.1)
    with pytest.raises(StateError, match="h0 must be"):
        sim(hover_cl, initial_state(p=HOVER_AT), 0.1, h0=2)
    with pytest.raises(ValueError, match="h0 must be"):
        sim(hover_cl, initial_state(p=HOVER_AT), 0.1, h0=0)


def test_bad_dt(hover_cl):
    with pytest.raises(ValueError, match="dt"):
        simulate_sampled(hover_cl, initial_state(p=HOVER_AT), 0.1, dt=0.0)
