"""Tests of the quadrotor plant of eq (6) (``mrpquad_models.quadrotor``).

Every check compares against an independent computation (scipy rotations, solve_ivp, conserved
quantities) with the tolerance stated next to it.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mrpquad_ctrl.signals import INPUT_NAMES, STATE_NAMES, STATE_SLICE
from mrpquad_models import (
    DEFAULT_J,
    PlantParams,
    get_plant_params,
    quadrotor_iosys,
    quadrotor_output,
    quadrotor_rhs,
    rk4_step,
)

E3 = np.array([0.0, 0.0, 1.0])
#: A full (non-diagonal) symmetric positive-definite inertia, kg m^2.
J_FULL = np.array([[2.24e-3, 1.0e-4, -2.0e-4], [1.0e-4, 2.90e-3, 3.0e-4],
                   [-2.0e-4, 3.0e-4, 5.30e-3]])


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rot(q):
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


def random_state(rng, w_scale=3.0):
    x = np.empty(13)
    x[0:3] = rng.normal(size=3)
    x[3:6] = rng.normal(size=3)
    x[6:10] = Rotation.random(rng=rng).as_quat(scalar_first=True)
    x[10:13] = w_scale * rng.normal(size=3)
    return x


@pytest.fixture
def rng():
    return np.random.default_rng(20240601)


# ---------------------------------------------------------------------------------- kinematics


def test_quaternion_kinematics_match_R_wx(rng):
    """d/dt R(q(t)) by central differences equals R [w]x (eq 6b) to 1e-6."""
    h = 1e-6
    for _ in range(20):
        x = random_state(rng)
        xdot = quadrotor_rhs(x, 0.0, np.zeros(3), J=J_FULL)
        q, qdot = x[6:10], xdot[6:10]
        dR = (rot(q + h * qdot) - rot(q - h * qdot)) / (2.0 * h)
        assert np.max(np.abs(dR - rot(q) @ skew(x[10:13]))) < 1e-6


def test_translational_dynamics(rng):
    """p' = v and v' = -g e3 + R e3 T/m with R from scipy (scalar-first quaternion), 1e-12."""
    m, g = 0.7, 9.79
    for _ in range(20):
        x = random_state(rng)
        T = rng.uniform(0.0, 15.0)
        xdot = quadrotor_rhs(x, T, rng.normal(size=3), m=m, g=g)
        assert np.array_equal(xdot[0:3], x[3:6])
        expected = -g * E3 + rot(x[6:10]) @ E3 * T / m
        np.testing.assert_allclose(xdot[3:6], expected, rtol=0, atol=1e-12)


def test_thrust_direction_uses_normalised_quaternion(rng):
    """A non-unit state quaternion gives the rotation of q/|q| (no scaling of thrust), 1e-12."""
    x = random_state(rng)
    x[6:10] *= 1.3
    xdot = quadrotor_rhs(x, 5.0, np.zeros(3))
    expected = -9.81 * E3 + rot(x[6:10]) @ E3 * 5.0 / 0.46
    np.testing.assert_allclose(xdot[3:6], expected, rtol=0, atol=1e-12)


def test_euler_equation_full_inertia(rng):
    """w' = J^-1((J w) x w + tau) for a non-diagonal J, relative 1e-12."""
    J_inv = np.linalg.inv(J_FULL)
    for _ in range(20):
        x = random_state(rng, w_scale=10.0)
        tau = 0.05 * rng.normal(size=3)
        w = x[10:13]
        expected = J_inv @ (np.cross(J_FULL @ w, w) + tau)
        got = quadrotor_rhs(x, 1.0, tau, J=J_FULL)[10:13]
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
        # passing a precomputed inverse gives the same numbers
        got2 = quadrotor_rhs(x, 1.0, tau, J=J_FULL, J_inv=J_inv)[10:13]
        np.testing.assert_allclose(got2, got, rtol=1e-14, atol=0)


def test_torque_free_motion_conserves_momentum_and_energy(rng):
    """Torque-free RK4 flight (h = 1e-3 s, 2 s): inertial R J w and w'Jw/2 keep to 1e-8 rel."""
    pp = PlantParams(J=J_FULL)
    x = random_state(rng, w_scale=4.0)
    w0 = x[10:13].copy()
    L0 = rot(x[6:10]) @ J_FULL @ x[10:13]
    E0 = 0.5 * x[10:13] @ J_FULL @ x[10:13]
    for _ in range(200):
        x = rk4_step(x, 0.0, np.zeros(3), 0.01, 10, pp)
    L1 = rot(x[6:10]) @ J_FULL @ x[10:13]
    E1 = 0.5 * x[10:13] @ J_FULL @ x[10:13]
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-8
    assert abs(E1 - E0) / E0 < 1e-8
    # the motion was not trivial: w moved substantially in the body frame (full J, generic w)
    assert np.linalg.norm(x[10:13] - w0) > 0.1 * np.linalg.norm(w0)


# ---------------------------------------------------------------------------------- integrator


def _reference_solution(x0, T, tau, t_end, pp):
    sol = solve_ivp(lambda t, x: quadrotor_rhs(x, T, tau, pp.m, pp.J, pp.g, pp.k_norm,
                                               J_inv=pp.J_inv),
                    (0.0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


def test_rk4_step_matches_solve_ivp_over_one_sample(rng):
    """One 0.01 s RK4 step (1 substep) is within 1e-7 of DOP853 (rtol 1e-12)."""
    pp = PlantParams(J=J_FULL)
    for _ in range(5):
        x0 = random_state(rng)
        T, tau = rng.uniform(2.0, 8.0), 1e-3 * rng.normal(size=3)
        ref = _reference_solution(x0, T, tau, 0.01, pp)
        got = rk4_step(x0, T, tau, 0.01, 1, pp)
        assert np.max(np.abs(got - ref)) < 1e-7


def test_rk4_converges_at_fourth_order(rng):
    """Halving the RK4 step divides the global error over 0.5 s by ~16 (asserted 10..22)."""
    pp = PlantParams(J=J_FULL)
    x0 = random_state(rng, w_scale=4.0)
    T, tau = 6.0, np.array([2e-3, -1e-3, 5e-4])
    ref = _reference_solution(x0, T, tau, 0.5, pp)
    e1 = np.max(np.abs(rk4_step(x0, T, tau, 0.5, 10, pp) - ref))
    e2 = np.max(np.abs(rk4_step(x0, T, tau, 0.5, 20, pp) - ref))
    assert e2 > 1e-10  # far above the reference solution's own error
    assert 10.0 < e1 / e2 < 22.0


def test_rk4_substeps_equal_repeated_steps(rng):
    """substeps=n over dt equals n calls of dt/n (same arithmetic), to 1e-15 absolute."""
    pp = PlantParams()
    x0 = random_state(rng)
    a = rk4_step(x0, 4.0, np.zeros(3), 0.01, 4, pp)
    b = x0
    for _ in range(4):
        b = rk4_step(b, 4.0, np.zeros(3), 0.0025, 1, pp)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_rk4_step_rejects_bad_arguments():
    pp = PlantParams()
    x0 = np.zeros(13)
    x0[6] = 1.0
    with pytest.raises(ValueError, match="dt"):
        rk4_step(x0, 0.0, np.zeros(3), 0.0, 1, pp)
    with pytest.raises(ValueError, match="substeps"):
        rk4_step(x0, 0.0, np.zeros(3), 0.01, 0, pp)
    with pytest.raises(ValueError, match="shape"):
        rk4_step(x0[:12], 0.0, np.zeros(3), 0.01, 1, pp)


# ---------------------------------------------------------------------------------- norm term


def test_norm_term_is_zero_on_unit_sphere(rng):
    """At |q| = 1 the kinematics are exactly 0.5 q (x) (0, w): q'.q = 0 to 1e-14."""
    for _ in range(20):
        x = random_state(rng)
        qdot = quadrotor_rhs(x, 0.0, np.zeros(3))[6:10]
        q, w = x[6:10], x[10:13]
        quat_product = 0.5 * np.array([
            -q[1:] @ w,
            *(q[0] * w + np.cross(q[1:], w)),
        ])
        np.testing.assert_allclose(qdot, quat_product, rtol=0, atol=1e-14)
        assert abs(qdot @ q) < 1e-14
        # switching the stabiliser off changes nothing on the sphere
        qdot0 = quadrotor_rhs(x, 0.0, np.zeros(3), k_norm=0.0)[6:10]
        np.testing.assert_allclose(qdot0, qdot, rtol=0, atol=1e-15)


def test_norm_term_drives_norm_back_to_one(rng):
    """From |q| = 1.1, |q|^2 follows the logistic law d|q|^2/dt = -2k|q|^2(|q|^2-1) (1e-8)."""
    k = 1.0
    pp = PlantParams(k_norm=k)
    x = random_state(rng)
    x[6:10] *= 1.1
    s0 = 1.1**2
    t = 0.0
    norms = []
    for _ in range(300):  # 3 s
        x = rk4_step(x, 0.0, np.zeros(3), 0.01, 2, pp)
        t += 0.01
        s = x[6:10] @ x[6:10]
        s_exact = 1.0 / (1.0 - (1.0 - 1.0 / s0) * np.exp(-2.0 * k * t))
        assert abs(s - s_exact) < 1e-8
        norms.append(np.sqrt(s))
    assert np.all(np.diff(norms) < 0.0)
    assert abs(norms[-1] - 1.0) < 2e-3  # exact: 1.0024e-3 after 3 s
    # the rotation evolved only through w (cross-check: zero w keeps the rotation)
    x = random_state(rng)
    x[6:10] *= 1.1
    x[10:13] = 0.0
    R0 = rot(x[6:10])
    for _ in range(100):
        x = rk4_step(x, 0.0, np.zeros(3), 0.01, 1, pp)
    np.testing.assert_allclose(rot(x[6:10]), R0, rtol=0, atol=1e-13)


# ---------------------------------------------------------------------------------- iosys


def test_iosys_signal_names():
    plant = quadrotor_iosys()
    assert plant.name == "plant"
    assert plant.input_labels == ["T", "tau[0]", "tau[1]", "tau[2]"] == INPUT_NAMES
    expected = ["p[0]", "p[1]", "p[2]", "v[0]", "v[1]", "v[2]",
                "q[0]", "q[1]", "q[2]", "q[3]", "w[0]", "w[1]", "w[2]"]
    assert plant.state_labels == expected == STATE_NAMES
    assert plant.output_labels == expected
    assert plant.params == {}  # physical parameters are baked in, never python-control params


def test_iosys_dynamics_equal_rhs(rng):
    plant = quadrotor_iosys(m=0.5, J=J_FULL, g=9.8, k_norm=2.0)
    for _ in range(10):
        x = random_state(rng)
        x[6:10] *= rng.uniform(0.9, 1.1)
        u = np.array([rng.uniform(0, 10), *(1e-2 * rng.normal(size=3))])
        np.testing.assert_array_equal(
            plant.dynamics(0.0, x, u), quadrotor_rhs(x, u[0], u[1:], 0.5, J_FULL, 9.8, 2.0))


def test_iosys_output_unit_quaternion(rng):
    plant = quadrotor_iosys()
    x = random_state(rng)
    x[6:10] *= 1.07
    y = plant.output(0.0, x, np.zeros(4))
    assert abs(np.linalg.norm(y[STATE_SLICE["q"]]) - 1.0) < 1e-15
    np.testing.assert_allclose(y[6:10], x[6:10] / np.linalg.norm(x[6:10]), rtol=0, atol=1e-15)
    mask = np.ones(13, bool)
    mask[6:10] = False
    np.testing.assert_array_equal(y[mask], x[mask])
    np.testing.assert_array_equal(quadrotor_output(x), y)


def test_iosys_zero_state_is_finite():
    """python-control's all-zero placeholder pass must not produce NaN."""
    plant = quadrotor_iosys()
    y = plant.output(0.0, np.zeros(13), np.zeros(4))
    assert np.all(np.isfinite(y)) and np.all(y == 0.0)
    xdot = plant.dynamics(0.0, np.zeros(13), np.zeros(4))
    assert np.all(np.isfinite(xdot))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"m": 0.0}, "m"),
        ({"m": -1.0}, "m"),
        ({"m": np.nan}, "m"),
        ({"g": 0.0}, "g"),
        ({"g": np.inf}, "g"),
        ({"k_norm": -0.1}, "k_norm"),
        ({"J": np.diag([1e-3, 1e-3, -1e-3])}, "J"),
        ({"J": np.array([[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]])}, "J"),
        ({"J": np.zeros((3, 3))}, "J"),
        ({"J": np.eye(2)}, "J"),
        ({"J": np.diag([1e-3, np.nan, 1e-3])}, "J"),
    ],
)
def test_iosys_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        quadrotor_iosys(**kwargs)


def test_iosys_ignores_unrelated_params(rng):
    """interconnect pushes the merged params dict (e.g. the controller's) to every block."""
    plant = quadrotor_iosys()
    x = random_state(rng)
    u = np.array([4.0, 1e-3, 0.0, -1e-3])
    base = plant.dynamics(0.0, x, u)
    params = {"mrp_set": -1, "m": 99.0, "k_p": 6.0}
    np.testing.assert_array_equal(plant.updfcn(0.0, x, u, params), base)
    np.testing.assert_array_equal(plant.dynamics(0.0, x, u, params=params), base)
    np.testing.assert_array_equal(plant.outfcn(0.0, x, u, params), quadrotor_output(x))


def test_plant_params_exposed():
    plant = quadrotor_iosys(m=0.5, J=[1e-3, 2e-3, 3e-3], g=9.8, k_norm=0.5)
    pp = get_plant_params(plant)
    assert pp is plant.plant_params
    assert (pp.m, pp.g, pp.k_norm) == (0.5, 9.8, 0.5)
    np.testing.assert_array_equal(pp.J, np.diag([1e-3, 2e-3, 3e-3]))
    np.testing.assert_allclose(pp.J_inv @ pp.J, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError):
        pp.J[0, 0] = 1.0  # read-only
    default = get_plant_params(quadrotor_iosys())
    assert default.m == 0.46 and default.g == 9.81 and default.k_norm == 1.0
    np.testing.assert_array_equal(default.J, DEFAULT_J)
    with pytest.raises(TypeError):
        get_plant_params(ct.nlsys(lambda t, x, u, p: -x, None, states=1, inputs=1))


def test_hover_linearization_shows_norm_mode():
    """At hover (T = mg), the Jacobian has one eigenvalue -2 k_norm and twelve zeros (1e-6)."""
    k = 1.5
    plant = quadrotor_iosys(k_norm=k)
    x0 = np.zeros(13)
    x0[6] = 1.0
    u0 = np.array([0.46 * 9.81, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(plant.dynamics(0.0, x0, u0), 0.0, atol=1e-15)
    lin = ct.linearize(plant, x0, u0)
    eig = np.sort(np.linalg.eigvals(lin.A).real)
    assert abs(eig[0] + 2.0 * k) < 1e-5
    np.testing.assert_allclose(eig[1:], 0.0, atol=1e-5)
    # thrust input moves only v[2]; torques move only w (through J^-1)
    np.testing.assert_allclose(lin.B[5, 0], 1.0 / 0.46, rtol=1e-6)
    np.testing.assert_allclose(lin.B[10:13, 1:4], np.linalg.inv(DEFAULT_J), rtol=1e-6)


def test_interconnect_by_name_with_controller_params():
    """The plant closes a loop by signal names; the controller's ``m``/``mrp_set`` params pass
    through the plant untouched and the plant keeps its own mass (0.46 kg)."""

    def ctrl_out(t, x, u, params):
        # thrust m g (controller's own m), rate damping on w; inputs are the plant outputs
        return np.array([params["m"] * 9.81, *(-0.01 * u[10:13])])

    ctrl = ct.nlsys(None, ctrl_out, inputs=STATE_NAMES, outputs=INPUT_NAMES, name="ctrl",
                    params={"m": 0.46, "mrp_set": 1})
    plant = quadrotor_iosys()
    loop = ct.interconnect([plant, ctrl], inputs=[], outputs=STATE_NAMES, name="loop")
    x0 = np.zeros(13)
    x0[6] = 1.0
    x0[10:13] = [0.3, -0.2, 0.1]
    t = np.linspace(0.0, 1.0, 11)
    res = ct.input_output_response(loop, t, 0.0, x0, solve_ivp_kwargs={"rtol": 1e-10,
                                                                         "atol": 1e-12})
    y = res.outputs
    assert np.all(np.isfinite(y))
    # w decays (Euler eq with tau = -0.01 w), the norm of q stays 1, thrust balances gravity
    assert np.linalg.norm(y[10:13, -1]) < 0.5 * np.linalg.norm(x0[10:13])
    np.testing.assert_allclose(np.linalg.norm(res.states[6:10], axis=0), 1.0, atol=1e-9)
    assert abs(y[5, -1]) < 0.2  # only the tilt leaks thrust sideways/down
    # a controller mass different from the plant's is honoured by the controller only
    res2 = ct.input_output_response(loop, t, 0.0, x0, params={"m": 0.5, "mrp_set": -1})
    vz_expected = (0.5 / 0.46 - 1.0) * 9.81  # approx., tilt is small
    assert abs(res2.outputs[5, -1] - vz_expected) < 0.1 * vz_expected
