"""Tests of the python-control adapters (``mrpquad_ctrl.iosys``).

Every numerical check compares the adapters against an independent evaluation built from the
pieces (plant right-hand side + law) or against a closed-form prediction, with the tolerance
stated next to it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrpquad_ctrl import ControllerParams, StateError, control_law
from mrpquad_ctrl.iosys import (
    DISTURBANCE_NAMES,
    closed_loop_iosys,
    controller_iosys,
    reference_iosys,
)
from mrpquad_ctrl.simulate import initial_state, simulate_sampled
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_models import DEFAULT_G, DEFAULT_J, DEFAULT_K_NORM, quadrotor_iosys, quadrotor_rhs
from mrpquad_models import quadrotor_output as plant_output

E3 = np.array([0.0, 0.0, 1.0])


def names(base, n):
    return [f"{base}[{i}]" for i in range(n)]


STATE = names("p", 3) + names("v", 3) + names("q", 4) + names("w", 3)
REF = (names("pd", 3) + names("vd", 3) + names("ad", 3) + names("jd", 3) + names("sd", 3)
       + names("qr", 4) + names("wr", 3) + names("dwr", 3))


def rot(q):
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


def random_state(rng, p_scale=2.0, v_scale=2.0, w_scale=3.0):
    x = np.empty(13)
    x[0:3] = p_scale * rng.normal(size=3)
    x[3:6] = v_scale * rng.normal(size=3)
    x[6:10] = Rotation.random(rng=rng).as_quat(scalar_first=True)
    x[10:13] = w_scale * rng.normal(size=3)
    return x


@pytest.fixture(scope="module")
def traj():
    return PaperTrajectory()


@pytest.fixture(scope="module")
def cl(traj):
    return closed_loop_iosys(traj)


# ------------------------------------------------------------------ signal names and wiring
def test_controller_signal_names():
    ctrl = controller_iosys()
    assert ctrl.input_labels == STATE + REF
    assert ctrl.output_labels == ["T", "tau[0]", "tau[1]", "tau[2]"]
    assert ctrl.nstates == 0


def test_reference_block_names(traj):
    ref = reference_iosys(traj)
    assert ref.ninputs == 0
    assert ref.nstates == 0
    assert ref.output_labels == REF
    t = 7.3
    np.testing.assert_array_equal(ref.output(t, [], []), traj.sample(t))


def test_reference_rejects_non_trajectory():
    with pytest.raises(TypeError, match="Trajectory"):
        reference_iosys(lambda t: np.zeros(25))


def test_controller_bad_arguments():
    with pytest.raises(ValueError, match="mrp_set"):
        controller_iosys(mrp_set=2)
    with pytest.raises(ValueError, match="diagnostic"):
        controller_iosys(diagnostics=("not_a_signal",))


def test_closed_loop_connected_by_name(cl):
    sys = cl.sys
    assert sys.nstates == 13
    assert sys.input_labels == DISTURBANCE_NAMES == ["dT", "dtau[0]", "dtau[1]", "dtau[2]"]
    assert sys.output_labels == STATE + ["T", "tau[0]", "tau[1]", "tau[2]"]
    # Every controller input is driven (by the plant or the reference), none is left open:
    # the interconnection's connection map has a nonzero row for every internal input of ctrl
    # and the plant.
    assert cl.plant.ninputs + cl.ctrl.ninputs == 4 + 38
    connect = np.asarray(sys.connect_map)
    n_ext = np.asarray(sys.input_map)
    driven = (np.abs(connect).sum(axis=1) + np.abs(n_ext).sum(axis=1)) > 0
    assert driven.all(), "some block input is not connected"


# ------------------------------------------------------------------ controller = law
def test_controller_output_equals_law(traj):
    rng = np.random.default_rng(1)
    prm = ControllerParams()
    ctrl = controller_iosys(prm)
    for _ in range(30):
        x = random_state(rng)
        t = rng.uniform(0.0, 60.0)
        r = traj.sample(t)
        for h in (1, -1, 0):
            got = ctrl.output(t, [], np.concatenate([x, r]), params={"mrp_set": h})
            law = control_law(x, r, h, prm)
            np.testing.assert_allclose(got[0], law.T, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(got[1:4], law.tau, rtol=1e-12, atol=1e-12)


def test_controller_default_mrp_set_is_used(traj):
    """Without a params dict, the block's own mrp_set default decides the MRP set."""
    rng = np.random.default_rng(2)
    x, r = random_state(rng), traj.sample(1.0)
    u = np.concatenate([x, r])
    for h in (1, -1):
        got = controller_iosys(mrp_set=h).output(1.0, [], u)
        np.testing.assert_allclose(got[1:4], control_law(x, r, h).tau, rtol=1e-12, atol=1e-12)
    # The two sets give different torques away from zero error (else the check is vacuous).
    assert not np.allclose(control_law(x, r, 1).tau, control_law(x, r, -1).tau)


def test_controller_diagnostic_outputs(traj):
    ctrl = controller_iosys(diagnostics=("theta_err", "V2"))
    assert ctrl.output_labels == ["T", *names("tau", 3), *names("theta_err", 3), "V2"]
    rng = np.random.default_rng(3)
    x, r = random_state(rng), traj.sample(2.0)
    got = ctrl.output(2.0, [], np.concatenate([x, r]), params={"mrp_set": -1})
    law = control_law(x, r, -1)
    np.testing.assert_allclose(got[4:7], law.theta_err, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(got[7], law.V2, rtol=1e-12)


# ------------------------------------------------------------------ placeholder pass
def test_placeholder_pass_returns_finite_zeros():
    ctrl = controller_iosys()
    out = ctrl.output(0.0, [], np.zeros(38))
    assert out.shape == (4,)
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out, 0.0)


def test_zero_q_with_valid_qr_raises(traj):
    ctrl = controller_iosys()
    u = np.concatenate([np.zeros(13), traj.sample(0.0)])
    with pytest.raises(StateError, match="quaternion"):
        ctrl.output(0.0, [], u)


def test_nan_input_raises(traj):
    ctrl = controller_iosys()
    x = initial_state(p=(0.0, 0.0, 1.0))
    x[0] = np.nan
    with pytest.raises(StateError, match="NaN"):
        ctrl.output(0.0, [], np.concatenate([x, traj.sample(0.0)]))
    x = initial_state(p=(0.0, 0.0, 1.0))
    r = traj.sample(0.0)
    r[3] = np.nan
    with pytest.raises(StateError, match="NaN"):
        ctrl.output(0.0, [], np.concatenate([x, r]))


def test_non_unit_q_raises(traj):
    ctrl = controller_iosys()
    x = initial_state()
    x[6:10] = (0.5, 0.0, 0.0, 0.0)  # initial_state itself refuses it (issue 19)
    with pytest.raises(StateError, match="unit"):
        ctrl.output(0.0, [], np.concatenate([x, traj.sample(0.0)]))


# ------------------------------------------------------------------ closed-loop derivative
def independent_rhs(t, x, h, traj, prm, m=0.46, J=DEFAULT_J, g=DEFAULT_G, k_norm=DEFAULT_K_NORM):
    """Plant rhs (6) driven by the law evaluated at the plant's measured outputs."""
    law = control_law(plant_output(x), traj.sample(t), h, prm)
    return quadrotor_rhs(x, law.T, law.tau, m, J, g, k_norm)


def test_interconnection_derivative_equals_independent_rhs(cl, traj):
    """The interconnection = plant rhs with (T, tau) from the law at plant outputs.

    60 random states (including slightly non-unit state quaternions, which the plant output
    normalises), both MRP sets; relative tolerance 1e-10 on the 13-vector norm.
    """
    rng = np.random.default_rng(4)
    prm = ControllerParams()
    n_checked = 0
    for k in range(60):
        x = random_state(rng)
        if k % 3 == 0:
            x[6:10] *= 1.0 + 1e-4 * rng.normal()
        t = rng.uniform(0.0, 90.0)
        for h in (1, -1):
            f_ref = independent_rhs(t, x, h, traj, prm)
            f_cl = cl.sys.dynamics(t, x, np.zeros(4), params={"mrp_set": h})
            err = np.linalg.norm(f_cl - f_ref)
            assert err <= 1e-10 * np.linalg.norm(f_ref), (k, h, err)
            n_checked += 1
    assert n_checked == 120


def test_interconnection_mrp_set_param_matters(cl, traj):
    """The mrp_set passed to sys.dynamics reaches the controller (h = +1 vs -1 differ)."""
    rng = np.random.default_rng(5)
    x = random_state(rng)
    f1 = cl.sys.dynamics(3.0, x, np.zeros(4), params={"mrp_set": 1})
    f2 = cl.sys.dynamics(3.0, x, np.zeros(4), params={"mrp_set": -1})
    assert np.linalg.norm(f1[10:] - f2[10:]) > 1e-3 * np.linalg.norm(f1[10:])


def test_disturbance_inputs_add_to_plant(cl):
    """dT adds R e3 dT / m to v'; dtau adds J^-1 dtau to w'; nothing else changes."""
    rng = np.random.default_rng(6)
    J_inv = np.linalg.inv(DEFAULT_J)
    for _ in range(5):
        x = random_state(rng)
        t = rng.uniform(0.0, 30.0)
        f0 = cl.sys.dynamics(t, x, np.zeros(4), params={"mrp_set": 1})
        dT, dtau = 0.7, np.array([0.01, -0.02, 0.005])
        f1 = cl.sys.dynamics(t, x, np.r_[dT, 0.0, 0.0, 0.0], params={"mrp_set": 1})
        d = f1 - f0
        np.testing.assert_allclose(d[3:6], rot(x[6:10]) @ E3 * dT / 0.46, rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(np.r_[d[:3], d[6:]], 0.0, atol=1e-12)
        f2 = cl.sys.dynamics(t, x, np.r_[0.0, dtau], params={"mrp_set": 1})
        d = f2 - f0
        np.testing.assert_allclose(d[10:], J_inv @ dtau, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(d[:10], 0.0, atol=1e-12)
        # Closed-loop outputs T, tau are the controller's, not the disturbed plant input.
        y0 = cl.sys.output(t, x, np.zeros(4), params={"mrp_set": 1})
        y1 = cl.sys.output(t, x, np.r_[dT, dtau], params={"mrp_set": 1})
        np.testing.assert_allclose(y1, y0, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ plant/controller mismatch
def test_plant_and_controller_mass_independent(traj):
    """Plant m = 0.6 and controller m = 0.46 in one interconnection stay distinct.

    v' = -g e3 + R e3 T / 0.6 with T = 0.46 |u_p| (|u_p| from the law's diagnostics).
    """
    plant = quadrotor_iosys(m=0.6, name="plant")
    prm = ControllerParams(m=0.46)
    cl = closed_loop_iosys(traj, prm, plant=plant)
    assert "m" not in cl.sys.params
    assert cl.plant.plant_params.m == 0.6
    assert cl.params.m == 0.46
    rng = np.random.default_rng(7)
    for _ in range(10):
        x = random_state(rng)
        t = rng.uniform(0.0, 60.0)
        law = control_law(plant_output(x), traj.sample(t), 1, prm)
        T = 0.46 * np.linalg.norm(law.u_p)
        assert law.T == pytest.approx(T, rel=1e-12)
        f = cl.sys.dynamics(t, x, np.zeros(4), params={"mrp_set": 1})
        vdot = -9.81 * E3 + rot(x[6:10]) @ E3 * T / 0.6
        np.testing.assert_allclose(f[3:6], vdot, rtol=1e-9, atol=1e-12)
        # and the closed-loop thrust output is the controller's (0.46 |u_p|)
        y = cl.sys.output(t, x, np.zeros(4), params={"mrp_set": 1})
        assert y[13] == pytest.approx(T, rel=1e-12)
    # Evaluating with the interconnection's params dict does not change either mass.
    f_a = cl.sys.dynamics(1.0, x, np.zeros(4), params=dict(cl.sys.params))
    law = control_law(plant_output(x), traj.sample(1.0), 1, prm)
    np.testing.assert_allclose(
        f_a[3:6], -9.81 * E3 + rot(x[6:10]) @ E3 * 0.46 * np.linalg.norm(law.u_p) / 0.6,
        rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("ratio", [1.1, 1 / 1.1])
def test_mass_mismatch_hover_offset_matches_prediction(ratio):
    """Plant mass m_p = ratio * m_c (10 % heavier / lighter than the controller's model), hover.

    No integral action: at rest T = m_c |u_p| must equal m_p g, so sigma_p(k_p z~) supplies
    -(m_p/m_c - 1) g and the steady altitude error is
    z~ = -M_p atanh((m_p/m_c - 1) g / M_p) / k_p  (-0.3872 m heavier, +0.2383 m lighter;
    horizontal error 0). With the heavier plant sigma_p sits at 98 % of saturation, where its
    slope is 0.04, so the approach is slow (time constant ~15 s): the run starts at the
    predicted altitude 0.2 m off sideways and is compared after 35 s. Tolerance 1.5 mm.
    """
    m_c = 0.46
    m_p = m_c * ratio
    cl = closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)), ControllerParams(m=m_c),
                           plant=quadrotor_iosys(m=m_p, name="plant"))
    z_pred = -np.arctanh((m_p / m_c - 1.0) * 9.81 / 1.0) / 6.0
    assert z_pred == pytest.approx(-0.3872 if ratio > 1 else 0.2385, abs=1e-4)
    res = simulate_sampled(cl, initial_state(p=(0.2, -0.1, 1.0 + z_pred)), 40.0)
    p_err = res.diag("p_err")
    tail = res.t >= 35.0
    np.testing.assert_allclose(p_err[tail, 2], z_pred, atol=1.5e-3)
    np.testing.assert_allclose(p_err[tail, :2], 0.0, atol=1.5e-3)
    # thrust balances the real weight
    np.testing.assert_allclose(res.diag("T")[tail], m_p * 9.81, rtol=1e-3)


def test_mass_mismatch_paper_trajectory_bounded_offset():
    """Plant 10 % heavier, paper trajectory: converges to a bounded offset (no divergence).

    Bound 0.5 m: the hover analysis above gives 0.39 m; along the trajectory the vertical
    acceleration (|a_z| <= 0.79 m/s^2) moves the needed correction 0.1 (g + a_z) by up to
    +-0.08 m/s^2, i.e. the offset by a few cm around 0.39 m; the near-saturated sigma_p makes
    the approach slow (time constant ~15 s), so over 20-40 s the measured offset is 0.36-0.46 m.
    Bound 5e-3 rad on the attitude error: the controller's feed-forward du_p, ddu_p predicts
    the acceleration with its own mass, so w_d is slightly wrong and a small attitude error
    remains (measured 1.7e-3 rad).
    """
    m_c, m_p = 0.46, 0.46 * 1.1
    cl = closed_loop_iosys(PaperTrajectory(), ControllerParams(m=m_c),
                           plant=quadrotor_iosys(m=m_p, name="plant"))
    res = simulate_sampled(cl, initial_state(yaw=1.5 * np.pi), 40.0)
    tail = res.t >= 20.0
    off = np.linalg.norm(res.diag("p_err")[tail], axis=1)
    assert off.max() < 0.5
    assert off.min() > 0.2  # the offset is real (the mismatch is felt)
    ang = 4.0 * np.arctan(np.linalg.norm(res.diag("theta_err")[tail], axis=1))
    assert ang.max() < 5e-3
