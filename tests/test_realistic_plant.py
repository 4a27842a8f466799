"""Tests of the realistic plant (``mrpquad_models.realistic``).

References are independent of the code under test: the allocation is rebuilt here from
``numpy.cross``; the rotor lag and the drag fall are compared with their closed-form solutions;
the ideal plant of eq (6) is the limit ``tau_m -> 0`` without drag; noise statistics are checked
against confidence bounds.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.signals import STATE_NAMES
from mrpquad_ctrl.simulate import _plant_stepper
from mrpquad_ctrl.trajectory import Hover
from mrpquad_models import PlantParams, quadrotor_iosys, rk4_step
from mrpquad_models.realistic import (
    NOISE_NAMES,
    NoiseParams,
    NoiseSchedule,
    RotorcraftParams,
    mix,
    realistic_initial_state,
    realistic_iosys,
    realistic_rk4,
    sensor_noise,
)

ARD = RotorcraftParams.ardrone2()
#: The same vehicle with the attitude-first (PX4) saturation priority.
ARD_ATT = ARD.replace(mixer_priority="attitude")
HOVER_X13 = np.array([0.0, 0.0, 1.0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0])


def reference_allocation(p: RotorcraftParams) -> np.ndarray:
    """(T, tau) = A f from first principles: sum of f_i e3, r_i x f_i e3, d_i k_m/k_eta f_i."""
    A = np.zeros((4, 4))
    for i in range(4):
        A[0, i] = 1.0
        A[1:4, i] = np.cross(p.rotor_positions[i], [0.0, 0.0, 1.0])
        A[3, i] = p.rotor_dirs[i] * p.k_m / p.k_eta
    return A


def wrench(p, f):
    return reference_allocation(p) @ f


def largest_feasible(p, command) -> float:
    """Largest s in [0, 1] whose command(s) maps into the rotor limits (bisection on the
    independent allocation inverse)."""
    Minv = np.linalg.inv(reference_allocation(p))

    def feasible(s):
        f = Minv @ np.asarray(command(s), dtype=float)
        return np.all(f >= p.f_min - 1e-12) and np.all(f <= p.f_max + 1e-12)

    lo, hi = 0.0, 1.0
    if feasible(hi):
        return 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


def no_drag(p: RotorcraftParams, **kw) -> RotorcraftParams:
    return p.replace(k_d=0.0, k_z=0.0, c_D=(0.0, 0.0, 0.0), **kw)


# ---------------------------------------------------------------------------------- parameters


def test_ardrone2_figures():
    p = ARD
    assert p.k_eta == 8.048e-6 and p.tau_m == 0.03 and p.arm == 0.1785
    assert p.k_m / p.k_eta == pytest.approx(0.030, rel=1e-12)
    assert p.f_max == pytest.approx(1.9, rel=1e-12) and p.f_min == 0.0
    # X layout: every hub at 0.1785 m, at +-45 deg
    np.testing.assert_allclose(np.linalg.norm(p.rotor_positions, axis=1), 0.1785, rtol=1e-14)
    np.testing.assert_allclose(np.abs(p.rotor_positions[:, :2]), 0.1785 / math.sqrt(2),
                               rtol=1e-14)
    assert 4 * p.f_max / (p.mass * p.g) == pytest.approx(1.684, abs=1e-3)  # thrust/weight


@pytest.mark.parametrize("kw, word", [({"mass": 0.0}, "mass"), ({"tau_m": -1.0}, "tau_m"),
                                      ({"omega_max": 0.0}, "omega_max"),
                                      ({"rotor_dirs": (1, 1, 1, -1)}, "rotor_dirs"),
                                      ({"c_D": (0, -1, 0)}, "c_D"), ({"layout": "y"}, "layout"),
                                      ({"k_d": float("nan")}, "k_d")])
def test_bad_parameters_named(kw, word):
    with pytest.raises(ValueError, match=word):
        RotorcraftParams.ardrone2(**kw)


# ---------------------------------------------------------------------------------- mixer


@pytest.mark.parametrize("layout", ["x", "+"])
def test_mixer_round_trip(layout):
    """Inside the limits: T, tau -> rotor thrusts -> T, tau is the identity (1e-13)."""
    p = ARD.replace(layout=layout)
    rng = np.random.default_rng(1)
    for _ in range(200):
        T = rng.uniform(2.0, 5.0)
        tau = rng.uniform(-0.02, 0.02, 3) * np.array([1, 1, 0.3])
        f, beta, alpha = mix(p, T, tau)
        assert beta == 1.0 and alpha == 1.0
        np.testing.assert_allclose(wrench(p, f), [T, *tau], rtol=0, atol=1e-13)


def test_saturation_sheds_yaw_first():
    """A yaw demand beyond the rotors' margin: T and roll/pitch delivered exactly, yaw scaled
    by alpha < 1, a rotor at a limit; alpha is the largest feasible scale (checked by
    bisection on the independent allocation)."""
    p = ARD
    T, tau = 4.5, np.array([0.05, -0.03, 0.2])
    f, beta, alpha = mix(p, T, tau)
    w = wrench(p, f)
    assert beta == 1.0 and 0.0 < alpha < 1.0
    np.testing.assert_allclose(w[:3], [T, *tau[:2]], rtol=0, atol=1e-12)
    assert w[3] == pytest.approx(alpha * tau[2], abs=1e-12)
    assert np.all(f >= p.f_min - 1e-15) and np.all(f <= p.f_max + 1e-15)
    assert np.isclose(f, p.f_min, atol=1e-12).any() or np.isclose(f, p.f_max, atol=1e-12).any()
    assert alpha == pytest.approx(largest_feasible(p, lambda a: [T, *tau[:2], a * tau[2]]),
                                  abs=1e-9)


def test_saturation_scales_roll_pitch_keeps_thrust_and_direction():
    """A roll/pitch demand beyond the limits: T exact, (tau_x, tau_y) scaled by the largest
    feasible beta < 1 (direction kept); yaw then gets the largest alpha the remaining margin
    allows -- all of it when its sign unloads the saturated rotor, none when it loads it."""
    p = ARD
    T = 4.5
    for tz, alpha_expected in [(0.01, 1.0), (-0.01, 0.0)]:
        tau = np.array([0.6, 0.3, tz])
        f, beta, alpha = mix(p, T, tau)
        w = wrench(p, f)
        assert beta == pytest.approx(largest_feasible(p, lambda b, tau=tau: [T, *(b * tau[:2]),
                                                                             0.0]), abs=1e-9)
        assert 0.0 < beta < 1.0
        assert w[0] == pytest.approx(T, abs=1e-12)
        np.testing.assert_allclose(w[1:3], beta * tau[:2], rtol=0, atol=1e-12)
        assert alpha == alpha_expected
        assert w[3] == pytest.approx(alpha * tz, abs=1e-12)
        assert alpha == 1.0 or np.isclose(f, [[p.f_min], [p.f_max]]).any()


@pytest.mark.parametrize("T, level", [(50.0, "f_max"), (-3.0, "f_min")])
def test_collective_thrust_clipped(T, level):
    """T outside [4 f_min, 4 f_max]: every rotor at the limit, no torque (roll/pitch and yaw
    have no margin)."""
    p = ARD
    f, beta, alpha = mix(p, T, [0.1, -0.1, 0.05])
    np.testing.assert_allclose(f, getattr(p, level), rtol=0, atol=1e-15)
    assert beta == pytest.approx(0.0, abs=1e-12) and alpha == pytest.approx(0.0, abs=1e-12)


def _lp_reference(p, T, tau):
    """Independent reference of the saturation priority by a linear program (scipy's HiGHS
    on the independent allocation inverse): the largest roll/pitch scale beta for which some
    thrust fits, the thrust lowered into the range that delivers it (near idle: the thrust
    kept and beta found by bisection), then the largest yaw scale alpha (bisection)."""
    from scipy.optimize import linprog

    Minv = np.linalg.inv(reference_allocation(p))
    c, d = Minv[:, 0], Minv[:, 1:3] @ np.asarray(tau[:2], dtype=float)
    # variables (beta, T'): maximise beta s.t. f_min <= c T' + beta d <= f_max
    A = np.vstack([np.column_stack([d, c]), -np.column_stack([d, c])])
    b = np.concatenate([np.full(4, p.f_max), np.full(4, -p.f_min)])
    lp = linprog([-1.0, 0.0], A_ub=A, b_ub=b, bounds=[(0.0, 1.0), (None, None)],
                 method="highs")
    assert lp.status == 0
    beta = lp.x[0]
    lo = max((p.f_min - beta * d[i]) / c[i] for i in range(4))
    hi = min((p.f_max - beta * d[i]) / c[i] for i in range(4))
    Tc = min(T, hi)
    if Tc < lo:  # the thrust is never raised: roll/pitch gives way at the (floored) thrust
        Tc = max(Tc, max(p.f_min / ci for ci in c))
        beta = min(beta, largest_feasible(p, lambda s: [Tc, *(s * np.asarray(tau[:2])), 0.0]))
    alpha = largest_feasible(p, lambda a: [Tc, *(beta * np.asarray(tau[:2])), a * tau[2]])
    return beta, Tc, alpha


def test_roll_pitch_kept_first_by_lowering_the_thrust():
    """Roll/pitch before thrust (PX4's desaturation order, air mode off): near full thrust
    the collective thrust comes down so that the whole roll/pitch torque is delivered, to the
    largest thrust that allows it (linear-program reference); near idle the thrust is not
    raised and roll/pitch is scaled instead."""
    p = ARD_ATT
    tau = np.array([0.08, -0.05, 0.0])
    T = 3.98 * p.f_max
    f, beta, _ = mix(p, T, tau)
    w = wrench(p, f)
    b_ref, T_ref, _ = _lp_reference(p, T, tau)
    assert beta == 1.0 == pytest.approx(b_ref, abs=1e-9)
    np.testing.assert_allclose(w[1:3], tau[:2], rtol=0, atol=1e-12)
    assert w[0] == pytest.approx(T_ref, abs=1e-9) and w[0] < T - 0.01
    assert np.isclose(f, p.f_max, atol=1e-12).any()
    T = 0.3  # N: below the thrust the torque needs (4 f_min + the rotor spread)
    f, beta, _ = mix(p, T, tau)
    w = wrench(p, f)
    b_ref, T_ref, _ = _lp_reference(p, T, tau)
    assert w[0] == pytest.approx(max(T, 4 * p.f_min), abs=1e-12) == pytest.approx(T_ref)
    assert 0.0 <= beta < 1.0 and beta == pytest.approx(b_ref, abs=1e-8)
    np.testing.assert_allclose(w[1:3], beta * tau[:2], rtol=0, atol=1e-12)


def test_roll_pitch_beyond_the_rotor_spread_is_scaled_with_its_direction():
    """A roll/pitch demand no thrust can deliver: scaled by the largest feasible beta < 1
    (direction kept), the thrust moved into the one range that delivers it; yaw then gets
    the margin left, which is none: the rotor spread is used up."""
    p = ARD_ATT
    for tz in (0.01, -0.01):
        tau = np.array([0.6, 0.3, tz])
        f, beta, alpha = mix(p, 4.5, tau)
        w = wrench(p, f)
        b_ref, T_ref, a_ref = _lp_reference(p, 4.5, tau)
        assert 0.0 < beta < 1.0 and beta == pytest.approx(b_ref, abs=1e-9)
        np.testing.assert_allclose(w[1:3], beta * tau[:2], rtol=0, atol=1e-12)
        assert w[0] == pytest.approx(T_ref, abs=1e-9)
        assert alpha == pytest.approx(0.0, abs=1e-12) and a_ref == pytest.approx(0.0, abs=1e-9)
        assert w[3] == pytest.approx(alpha * tz, abs=1e-12)


@pytest.mark.parametrize("layout", ["x", "+"])
def test_mixer_matches_the_linear_program_reference(layout):
    """300 random commands, inside and far outside the limits: beta, the delivered thrust and
    alpha equal the linear-program reference, every rotor stays inside its limits."""
    p = ARD_ATT.replace(layout=layout)
    rng = np.random.default_rng(7)
    for _ in range(300):
        T = rng.uniform(-2.0, 5.0 * p.f_max)
        tau = rng.uniform(-1.0, 1.0, 3) * rng.choice([0.01, 0.1, 1.0]) * np.array([1, 1, 0.3])
        f, beta, alpha = mix(p, T, tau)
        b_ref, T_ref, a_ref = _lp_reference(p, T, tau)
        w = wrench(p, f)
        assert beta == pytest.approx(b_ref, abs=1e-8)
        assert w[0] == pytest.approx(T_ref, abs=1e-8)
        assert alpha == pytest.approx(a_ref, abs=1e-8)
        np.testing.assert_allclose(w[1:], [beta * tau[0], beta * tau[1], alpha * tau[2]],
                                   rtol=0, atol=1e-10)
        assert np.all(f >= p.f_min - 1e-15) and np.all(f <= p.f_max + 1e-15)


def test_the_two_priorities_agree_inside_the_limits_and_bad_names_are_refused():
    """Inside the limits both priorities deliver the command exactly; an unknown priority is
    refused with the allowed names."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        T = rng.uniform(2.0, 5.0)
        tau = rng.uniform(-0.02, 0.02, 3) * np.array([1, 1, 0.3])
        f_t, _, _ = mix(ARD, T, tau)
        f_a, _, _ = mix(ARD_ATT, T, tau)
        np.testing.assert_allclose(f_a, f_t, rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="mixer_priority must be one of"):
        ARD.replace(mixer_priority="px4")


def test_a_rotor_that_does_not_push_is_refused():
    """A geometry whose mixer gives a rotor a non-positive thrust share is refused."""
    pos = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [3.0, -1.0, 0.0]])
    with pytest.raises(ValueError, match="share of the collective thrust|singular"):
        ARD.replace(rotor_pos=0.1 * pos)


# ---------------------------------------------------------------------------------- rotor lag


def test_rotor_lag_step_matches_first_order_closed_form():
    """Rotor speeds after a thrust step: w(t) = w_c + (w_0 - w_c) exp(-t / tau_m) (1e-6 rad/s
    on ~400 rad/s, RK4 with h = 1 ms, tau_m = 30 ms)."""
    p = ARD
    T1 = 6.0
    w_c = math.sqrt(T1 / 4.0 / p.k_eta)
    x = realistic_initial_state(HOVER_X13, p)
    w0 = x[13]
    worst = 0.0
    for k in range(1, 21):
        x = realistic_rk4(x, [T1, 0, 0, 0], 0.01, 10, p)
        ref = w_c + (w0 - w_c) * math.exp(-0.01 * k / p.tau_m)
        worst = max(worst, float(np.max(np.abs(x[13:17] - ref))))
    assert worst < 1e-6, worst


# ---------------------------------------------------------------------------------- ideal limit


def _command(k):
    """A deterministic command sequence inside the rotor limits (held 10 ms each)."""
    t = 0.01 * k
    return np.array([4.6 + 0.6 * math.sin(2.0 * t), 5e-4 * math.sin(3.0 * t),
                     -4e-4 * math.sin(2.5 * t), 2e-4 * math.sin(1.5 * t)])


def _ideal_vs_realistic(tau_m, n=300, substeps=20):
    p = no_drag(ARD, tau_m=tau_m)
    pp = PlantParams(m=p.mass, J=p.J, g=p.g, k_norm=p.k_norm)
    x_id = HOVER_X13.copy()
    f0, _, _ = mix(p, *_command(0)[:1], _command(0)[1:])
    x_rl = realistic_initial_state(HOVER_X13, p, omega=np.sqrt(f0 / p.k_eta))
    err = 0.0
    for k in range(n):
        u = _command(k)
        x_id = rk4_step(x_id, u[0], u[1:], 0.01, substeps, pp)
        x_rl = realistic_rk4(x_rl, u, 0.01, substeps, p)
        err = max(err, float(np.max(np.abs(x_rl[:13] - x_id))))
    return err


def test_small_lag_no_drag_reproduces_ideal_plant():
    """tau_m -> 0, no drag, no wind, no noise: the realistic plant follows the ideal plant of
    eq (6) under the same commands, with a deviation proportional to tau_m (the lag acts as a
    delay of about tau_m; 3 s run reaching 1.5 m/s: measured 3.1e-3 at tau_m = 1e-3 s and
    3.1e-4 at 1e-4 s, max over all 13 states)."""
    e1 = _ideal_vs_realistic(1e-3)
    e2 = _ideal_vs_realistic(1e-4, substeps=100)
    assert e2 < 5e-4, (e1, e2)
    assert 9.5 < e1 / e2 < 10.5, (e1, e2)


def test_iosys_dynamics_equal_ideal_rhs_when_rotors_at_command():
    """With w = w_cmd and no drag, the state derivative equals the ideal plant's (1e-12)."""
    p = no_drag(ARD)
    ideal = quadrotor_iosys(m=p.mass, J=p.J)
    plant = realistic_iosys(p)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x13 = np.r_[rng.normal(size=6), Rotation.random(rng=rng).as_quat(scalar_first=True),
                    rng.normal(size=3)]
        u = _command(int(rng.integers(0, 500)))
        f, _, _ = mix(p, u[0], u[1:])
        x = realistic_initial_state(x13, p, omega=np.sqrt(f / p.k_eta))
        dx = plant.dynamics(0.0, x, u)
        np.testing.assert_allclose(dx[:13], ideal.dynamics(0.0, x13, u), rtol=0, atol=1e-12)
        assert np.all(np.abs(dx[13:]) < 1e-9)


# ---------------------------------------------------------------------------------- drag, wind


def test_body_drag_terminal_velocity():
    """Rotors stopped, level attitude, quadratic drag along z only: v_z(t) = -v_t tanh(g t /
    v_t) with v_t = sqrt(m g / c_Dz) (1e-8 m/s over 4 s)."""
    c_Dz = 0.1
    p = ARD.replace(k_d=0.0, k_z=0.0, c_D=(0.0, 0.0, c_Dz))
    v_t = math.sqrt(p.mass * p.g / c_Dz)
    x = realistic_initial_state(HOVER_X13, p, omega=0.0)
    worst = 0.0
    for k in range(1, 401):
        x = realistic_rk4(x, [0.0, 0, 0, 0], 0.01, 10, p)
        ref = -v_t * math.tanh(p.g * 0.01 * k / v_t)
        worst = max(worst, abs(x[5] - ref))
    assert worst < 1e-8, worst
    assert x[5] == pytest.approx(-v_t, rel=1e-3)  # terminal velocity reached


def test_rotor_and_body_drag_in_wind():
    """Hovering at rest in a horizontal wind: the horizontal force is 4 k_d w_h (wind) plus
    c_D |wind| wind (both push downwind), the vertical balance is unchanged, no torque."""
    p = ARD
    wind = np.array([3.0, -2.0, 0.0])
    plant = realistic_iosys(p)
    x = realistic_initial_state(HOVER_X13, p)
    dx = plant.dynamics(0.0, x, [p.mass * p.g, 0, 0, 0, *wind])
    w_h = p.hover_omega
    F = 4.0 * p.k_d * w_h * wind + np.linalg.norm(wind) * p.c_D[:2].mean() * wind
    np.testing.assert_allclose(dx[3:5], F[:2] / p.mass, rtol=1e-12)
    assert abs(dx[5]) < 1e-12 and np.all(np.abs(dx[10:13]) < 1e-12)
    # the same wind as the plant's steady wind gives the same derivative
    dx2 = realistic_iosys(p, wind=wind).dynamics(0.0, x, [p.mass * p.g, 0, 0, 0])
    np.testing.assert_array_equal(dx, dx2)


def test_rotor_drag_yaw_rate_damping_and_roll_moment():
    """A body rate moves the hubs through the air: rotor drag H_i = -w_i k_d (w x r_i) gives
    a moment sum r_i x H_i; checked against an explicit sum (1e-12)."""
    p = ARD
    x = realistic_initial_state(HOVER_X13, p)
    x[10:13] = [0.5, -0.3, 2.0]
    dx = realistic_iosys(p).dynamics(0.0, x, [p.mass * p.g, 0, 0, 0])
    M = np.zeros(3)
    for i in range(4):
        r = p.rotor_positions[i]
        a = np.cross(x[10:13], r)
        H = -x[13 + i] * np.array([p.k_d, p.k_d, p.k_z]) * a
        M += np.cross(r, H + [0, 0, p.k_eta * x[13 + i] ** 2])
        M[2] += p.rotor_dirs[i] * p.k_m * x[13 + i] ** 2
    w = x[10:13]
    expected = p.J_inv @ (np.cross(p.J @ w, w) + M)
    np.testing.assert_allclose(dx[10:13], expected, rtol=0, atol=1e-12)
    assert M[2] < 0.0  # yaw rate 2 rad/s > 0 is damped by the hubs' in-plane drag


# ---------------------------------------------------------------------------------- noise


def test_sensor_noise_statistics():
    """White noise: mean within 4 sigma/sqrt(N), std within 4 sigma/sqrt(2N) (relative 4/sqrt(
    2N)); bias walk increments std sigma_walk sqrt(dt)."""
    prm = NoiseParams()
    t = np.arange(40000) * 0.01
    s = sensor_noise(t, seed=11)
    N = t.size
    for arr, sig in [(s.n_p, prm.sigma_p), (s.n_v, prm.sigma_v), (s.n_att, prm.sigma_att),
                     (s.gyro_white, prm.sigma_gyro)]:
        assert np.all(np.abs(arr.mean(axis=0)) < 4 * sig / math.sqrt(N))
        assert np.all(np.abs(arr.std(axis=0) / sig - 1.0) < 4 / math.sqrt(2 * N))
    inc = np.diff(s.gyro_bias, axis=0)
    sig_inc = prm.sigma_bias_walk * math.sqrt(0.01)
    assert np.all(np.abs(inc.std(axis=0) / sig_inc - 1.0) < 4 / math.sqrt(2 * (N - 1)))
    assert np.all(np.abs(inc.mean(axis=0)) < 4 * sig_inc / math.sqrt(N - 1))


def test_sensor_noise_reproducible_and_extendable():
    t = np.arange(500) * 0.01
    a, b, c = sensor_noise(t, 5), sensor_noise(t, 5), sensor_noise(t, 6)
    np.testing.assert_array_equal(a.rows, b.rows)
    assert not np.allclose(a.rows, c.rows)
    longer = sensor_noise(np.arange(2000) * 0.01, 5)
    np.testing.assert_array_equal(longer.rows[:500], a.rows)
    sched = NoiseSchedule(5, dt=0.01, horizon=1.0)
    np.testing.assert_array_equal(sched.at(0.0), a.rows[0])
    np.testing.assert_array_equal(sched.at(0.01 * 123), a.rows[123])
    np.testing.assert_array_equal(sched.at(0.01 * 123 + 0.004), a.rows[123])
    np.testing.assert_array_equal(sched.at(19.99), longer.rows[1999])  # extended on demand


def test_noisy_outputs():
    """Outputs: p + n_p, v + n_v, gyro w + n_w, q rotated by n_att (angle |n_att| to 1e-9),
    unit norm; with a seed the schedule adds the same noise when the inputs are zero."""
    p = ARD
    plant = realistic_iosys(p, noise=True)
    assert plant.input_labels[7:] == NOISE_NAMES and plant.output_labels == STATE_NAMES
    rng = np.random.default_rng(2)
    x = realistic_initial_state(HOVER_X13, p)
    x[6:10] = Rotation.random(rng=rng).as_quat(scalar_first=True)
    x[10:13] = [0.1, 0.2, -0.3]
    n = rng.normal(size=12) * 1e-2
    y = plant.output(0.0, x, np.r_[np.zeros(7), n])
    np.testing.assert_allclose(y[0:6], x[0:6] + n[0:6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(y[10:13], x[10:13] + n[9:12], rtol=0, atol=1e-15)
    assert np.linalg.norm(y[6:10]) == pytest.approx(1.0, abs=1e-15)
    rel = (Rotation.from_quat(x[6:10], scalar_first=True).inv()
           * Rotation.from_quat(y[6:10], scalar_first=True)).as_rotvec()
    np.testing.assert_allclose(rel, 2 * np.arctan(np.linalg.norm(n[6:9]) / 2)
                               * n[6:9] / np.linalg.norm(n[6:9]), atol=1e-9)
    assert np.dot(y[6:10], x[6:10]) > 0  # same sign as the state quaternion
    seeded = realistic_iosys(p, noise=True, seed=9)
    y0 = seeded.output(0.37, x, np.zeros(19))
    expect = plant.output(0.37, x, np.r_[np.zeros(7), NoiseSchedule(9).at(0.37)])
    np.testing.assert_array_equal(y0, expect)


# ---------------------------------------------------------------------------------- stepper


def test_sampled_stepper_equals_generic_rk4():
    """The compiled stepper (hook for simulate_sampled) equals the generic RK4 that
    simulate_sampled runs on plant.dynamics (1e-12)."""
    plant = realistic_iosys(ARD, wind=(1.0, 0.5, 0.0))
    fast, generic = plant.sampled_stepper(10), _plant_stepper(plant, 10)
    x = realistic_initial_state(HOVER_X13, ARD)
    x[10:13] = [0.2, -0.1, 0.3]
    y = x.copy()
    for k in range(100):
        u = _command(k) * np.array([1, 100, 100, 300])  # saturating yaw too
        x, y = fast(0.01 * k, x, u, 0.01), generic(0.01 * k, y, u, 0.01)
    np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------- closed loop


def _hover_run(noise=False, seed=None, t_final=15.0):
    p = ARD
    traj = Hover((0.0, 0.0, 1.0), yaw=0.0)
    with warnings.catch_warnings():  # the plant's wind/noise inputs are left unconnected
        warnings.filterwarnings("ignore", message="Unused input")
        cl = mq.closed_loop_iosys(traj, ControllerParams(m=p.mass, J=p.J),
                                  plant=realistic_iosys(p, noise=noise, seed=seed))
    x0 = realistic_initial_state(mq.initial_state(p=(0.5, -0.3, 0.6), yaw=0.5), p)
    res = mq.simulate_sampled(cl, x0, t_final=t_final)
    e = np.linalg.norm(res.x[:, :3] - [0.0, 0.0, 1.0], axis=1)
    yaw = Rotation.from_quat(res.x[:, 6:10], scalar_first=True).as_euler("ZYX")[:, 0]
    return res, e, yaw


def test_closed_loop_hover_converges_with_paper_gains():
    """AR.Drone-class plant (30 ms rotor lag, limits, drag), paper's gains, 0.01 s sampling:
    from 0.67 m and 0.5 rad yaw off, the position error is < 1 mm and yaw < 1e-3 rad at 15 s,
    rotor speeds stay within the limits, no jump."""
    res, e, yaw = _hover_run()
    assert res.termination == "t_final" and not res.jumps
    assert e[-1] < 1e-3, e[-1]
    assert abs(yaw[-1]) < 1e-3, yaw[-1]
    om = res.x[:, 13:17]
    assert om.min() >= ARD.omega_min - 1e-9 and om.max() <= ARD.omega_max + 1e-9
    assert np.max(np.abs(res.x[res.t >= 10.0, 10:13])) < 0.05


def test_closed_loop_hover_with_seeded_noise():
    """Same run with seeded sensor noise: stays within 2 cm of the hover point after 8 s, and
    the run is reproducible (same seed -> same trajectory)."""
    res, e, _ = _hover_run(noise=True, seed=4, t_final=12.0)
    assert res.termination == "t_final"
    assert e[res.t >= 8.0].max() < 0.02, e[res.t >= 8.0].max()
    res2, _, _ = _hover_run(noise=True, seed=4, t_final=2.0)
    np.testing.assert_array_equal(res2.x, res.x[: res2.x.shape[0]])
