"""Integral action (D11) and the drag feed-forward (D12): exact derivatives, the Lyapunov
statement under an unknown constant force and torque, the bounds, and closed-loop behaviour.

References are independent of the kernel: finite differences in time and along the flow of a
plant written here (eq 6 plus a constant force and torque), closed forms for the estimates.
"""

from __future__ import annotations

import numpy as np
import pytest

from mrpquad_ctrl import LAW_SLICE, ControllerParams, control_law, control_law_batch
from mrpquad_ctrl.errors import ParameterError, StateError
from mrpquad_ctrl.hybrid import HybridController
from mrpquad_ctrl.law import N_Z, drag_feedforward
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory

E3 = np.array([0.0, 0.0, 1.0])
TRAJ = PaperTrajectory()
#: Every new term on, at sizes that matter (force bound 1.5 m/s^2, torque bound 0.05 N m).
FULL = ControllerParams(k_i=2.0, M_i=1.5, k_iw=0.01, M_iw=0.05, drag_lin=(0.3, 0.25, 0.1),
                        drag_quad=(0.02, 0.02, 0.04))
#: The same with the position-loop time scale (D14: a stiff position gain, c_v k_v = 1.4 < 4),
#: horizontal saturation levels 1.6 times the vertical ones (D15) and vertical levels twice as
#: high where they raise the thrust (D16).
TIMESCALED = FULL.replace(k_p=16.0, k_v=3.5, c_v=0.4, xy_scale=1.6, z_up_scale=2.0)


def ref(t):
    t = np.atleast_1d(t)
    return np.array([TRAJ.sample(float(s)) for s in t])


def quat_Re3(q):
    q0, q1, q2, q3 = q.T
    return np.stack([2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1),
                     q0**2 - q1**2 - q2**2 + q3**2], axis=-1)


def field(X, Z, out, prm, d, tau_d):
    """(x', z') of the true plant: v' = T/m R e3 - g e3 - f(t) + d (the drag equal to the
    feed-forward's model, plus a force d per unit mass), J w' = J w x w + tau + tau_d, and the
    controller states' z' = dz."""
    q, w = X[:, 6:10], X[:, 10:13]
    T, tau = out[:, LAW_SLICE["T"]], out[:, LAW_SLICE["tau"]]
    dv = quat_Re3(q) * T / prm.m - prm.g * E3 - out[:, LAW_SLICE["f_drag"]] + d
    q0, q1, q2, q3 = q.T
    w1, w2, w3 = w.T
    dq = 0.5 * np.stack([-q1 * w1 - q2 * w2 - q3 * w3, q0 * w1 + q2 * w3 - q3 * w2,
                         q0 * w2 - q1 * w3 + q3 * w1, q0 * w3 + q1 * w2 - q2 * w1], axis=-1)
    Jw = w @ prm.J.T
    dw = np.linalg.solve(prm.J, (np.cross(Jw, w) + tau + tau_d).T).T
    return np.hstack([X[:, 3:6], dv, dq, dw]), out[:, LAW_SLICE["dz"]]


W6 = {-3: -1 / 60, -2: 9 / 60, -1: -45 / 60, 1: 45 / 60, 2: -9 / 60, 3: 1 / 60}


def flow_derivative(name, X, Z, t, H, prm, d_of, tau_d, eps=1e-4):
    """d/dt of the law output block ``name`` along the true flow (6th-order stencil);
    ``d_of(out)`` the force per unit mass acting (a function of the law's output, so that the
    'model-consistent' plant d = d_hat can be written)."""
    base = control_law_batch(X, ref(t), H, prm, Z)
    F, dZ = field(X, Z, base, prm, d_of(base), tau_d)
    acc = 0.0
    for k, wk in W6.items():
        Xk = X + k * eps * F
        Xk[:, 6:10] /= np.linalg.norm(Xk[:, 6:10], axis=1)[:, None]
        acc = acc + wk * control_law_batch(Xk, ref(t + k * eps), H, prm, Z + k * eps * dZ)[
            :, LAW_SLICE[name]]
    return base, acc / eps


def random_states(rng, n):
    X = np.empty((n, 13))
    t = rng.uniform(0.0, 60.0, n)
    R = ref(t)
    X[:, 0:3] = R[:, 0:3] + rng.normal(0, 1.0, (n, 3))
    X[:, 3:6] = R[:, 3:6] + rng.normal(0, 1.0, (n, 3))
    q = rng.normal(size=(n, 4))
    X[:, 6:10] = q / np.linalg.norm(q, axis=1)[:, None]
    X[:, 10:13] = rng.normal(0, 2.0, (n, 3))
    Z = np.column_stack([rng.normal(0, 1.0, (n, 3)), rng.normal(0, 0.03, (n, 3)),
                         np.zeros((n, 4))])
    H = control_law_batch(X, R, 0, FULL, Z)[:, LAW_SLICE["h"]].ravel().copy()
    return X, Z, t, H


@pytest.fixture(scope="module")
def states():
    return random_states(np.random.default_rng(2026), 150)


def _rel(a, b):
    return np.max(np.linalg.norm(a - b, axis=1) / np.maximum(np.linalg.norm(b, axis=1), 1e-2))


# ------------------------------------------------------------------ feed-forward derivatives
def test_drag_feedforward_derivatives_are_exact():
    """f', f'' of D12 equal central differences of f (and f') in time along the reference."""
    P = FULL.as_array()
    ts = np.linspace(0.3, 59.0, 37)
    eps = 1e-4
    for t in ts:
        f, df, ddf = (np.array(a) for a in drag_feedforward(TRAJ.sample(t), P))
        fp = [np.array(drag_feedforward(TRAJ.sample(t + k * eps), P)) for k in (-1, 1)]
        np.testing.assert_allclose((fp[1][0] - fp[0][0]) / (2 * eps), df, rtol=1e-6,
                                   atol=1e-9)
        np.testing.assert_allclose((fp[1][1] - fp[0][1]) / (2 * eps), ddf, rtol=1e-6,
                                   atol=1e-9)
        assert np.linalg.norm(f) > 0.0


def test_drag_feedforward_closed_form_at_hover_speed():
    """Level flight at constant velocity (a_d = 0, R_r = I): f = (drag_lin + |v| drag_quad) v
    (s = 1 at hover thrust), with n = sqrt(|v|^2 + eps^2)."""
    from mrpquad_ctrl.law import DRAG_V_EPS

    r = Hover((0.0, 0.0, 1.0)).sample(0.0).copy()
    v = np.array([1.2, -0.4, 0.3])
    r[3:6] = v
    f, df, ddf = (np.array(a) for a in drag_feedforward(r, FULL.as_array()))
    n = np.sqrt(v @ v + DRAG_V_EPS**2)
    s = np.sqrt(np.sqrt(FULL.g**2 + (1e-3 * FULL.g) ** 2) / FULL.g)
    np.testing.assert_allclose(f, (s * np.array(FULL.drag_lin) + n * np.array(FULL.drag_quad))
                               * v, rtol=1e-14)
    np.testing.assert_allclose(df, 0.0, atol=1e-15)
    np.testing.assert_allclose(ddf, 0.0, atol=1e-15)


# ------------------------------------------------------------------ law derivatives stay exact
@pytest.mark.parametrize("prm", [FULL, TIMESCALED], ids=["paper-loop", "time-scaled"])
@pytest.mark.parametrize("name,dname", [("u_p", "du_p"), ("du_p", "ddu_p"),
                                        ("w_star", "dw_star"), ("w_d", "dw_d"),
                                        ("theta_err", "dtheta_err")])
def test_exact_derivatives_with_integral_and_drag(states, name, dname, prm):
    """With the force acting equal to the estimate (the controller's model, d = d_hat) the
    law's analytic derivatives equal finite differences along the flow, every term on (and
    with the position-loop time scale of D14)."""
    X, Z, t, H = states
    base, fd = flow_derivative(name, X, Z, t, H, prm,
                               lambda out: out[:, LAW_SLICE["d_hat"]], np.zeros(3))
    assert _rel(base[:, LAW_SLICE[dname]], fd) < 1e-6


@pytest.mark.parametrize("FULL", [FULL, TIMESCALED], ids=["paper-loop", "time-scaled"])
def test_estimator_states_follow_their_laws(states, FULL):
    """xi' = (k_i / k_p^2) dV1/dv~ - leak(xi), zeta' = k_iw w~ - leak(zeta), d_hat = M_i
    tanh(xi / M_i), tau_hat = M_iw tanh(zeta / M_iw), written out here; dV1/dv~ = k_p (v~ +
    c_v sigma_p) with the time scale of D14."""
    X, Z, t, H = states
    out = control_law_batch(X, ref(t), H, FULL, Z)

    def leak(s, M):
        e = np.maximum(np.abs(s) - 2 * M, 0.0)
        return np.sign(s) * e * e / M

    gv = FULL.k_p * (out[:, LAW_SLICE["v_err"]] + FULL.c_v * out[:, LAW_SLICE["sat_p"]])
    xi_dot = FULL.k_i / FULL.k_p**2 * gv - leak(Z[:, :3], FULL.M_i)
    zeta_dot = FULL.k_iw * out[:, LAW_SLICE["w_err"]] - leak(Z[:, 3:6], FULL.M_iw)
    np.testing.assert_allclose(out[:, LAW_SLICE["dz"]][:, :6], np.hstack([xi_dot, zeta_dot]),
                               rtol=1e-12, atol=1e-15)
    assert not np.any(out[:, LAW_SLICE["dz"]][:, 6:])  # tau_c = 0: no actuator model
    np.testing.assert_allclose(out[:, LAW_SLICE["d_hat"]], FULL.M_i * np.tanh(Z[:, :3] /
                                                                              FULL.M_i))
    np.testing.assert_allclose(out[:, LAW_SLICE["tau_hat"]],
                               FULL.M_iw * np.tanh(Z[:, 3:6] / FULL.M_iw))


# ------------------------------------------------------------------ Lyapunov (D11)
def _composite_rate(X, Z, t, H, prm, d, tau_d):
    """V' of V = V2 + k_b sum E(xi_i) / gamma + sum E_tau(zeta_i) / k_iw along the true flow,
    with E' = (sigma(xi) - d) xi' (and likewise for the torque), and the bound."""
    base, dV2 = flow_derivative("V2", X, Z, t, H, prm, lambda out: d, tau_d)
    dV2 = dV2.ravel()
    gam = prm.k_i / prm.k_p**2
    dz = base[:, LAW_SLICE["dz"]][:, :6]
    dV = (dV2 + prm.k_b * np.sum((base[:, LAW_SLICE["d_hat"]] - d) * dz[:, :3], axis=1) / gam
          + np.sum((base[:, LAW_SLICE["tau_hat"]] - tau_d) * dz[:, 3:], axis=1) / prm.k_iw)
    ve, sp, sv = (base[:, LAW_SLICE[k]] for k in ("v_err", "sat_p", "sat_v"))
    # V1' of (21) with the ideal thrust direction, written out (D14: c_v weighs the sigma_p
    # terms; c_v = 1 is the paper's -k_p (|sigma_p|^2 + v~' sigma_v + sigma_p' sigma_v))
    c = prm.c_v
    v1dot_nom = -prm.k_p * np.sum(c * sp**2 + ve * sv + c * sp * sv, axis=1)
    th, we = base[:, LAW_SLICE["theta_err"]], base[:, LAW_SLICE["w_err"]]
    exact = (prm.k_b * v1dot_nom - prm.k_q * prm.k_theta * np.sum(th**2, axis=1)
             - prm.k_omega * np.sum(we**2, axis=1))
    return dV, exact, base[:, LAW_SLICE["V2dot_bound"]].ravel()


def _band_states(rng, n, d, prm):
    """Random states whose force estimate equals the true d (xi = M_i artanh(d / M_i)) and
    whose torque estimator is anywhere inside its leak-free band |zeta| <= 2 M_iw."""
    X, _, t, _ = random_states(rng, n)
    Z = np.empty((n, N_Z))
    Z[:, :3] = prm.M_i * np.arctanh(d / prm.M_i)
    Z[:, 3:6] = rng.uniform(-2 * prm.M_iw, 2 * prm.M_iw, (n, 3))
    Z[:, 6:] = 0.0
    H = control_law_batch(X, ref(t), 0, prm, Z)[:, LAW_SLICE["h"]].ravel().copy()
    return X, Z, t, H


@pytest.mark.parametrize("prm", [FULL, TIMESCALED], ids=["paper-loop", "time-scaled"])
def test_lyapunov_decrease_under_unknown_constant_force_and_torque(prm):
    """Where the force estimate has converged (d_hat = d) and for ANY torque estimate, the
    composite V' equals k_b V1'(21) - k_q k_th |th|^2 - k_w |w~|^2 <= -k_b W - ... (37): the
    torque estimator cancels its error exactly, the thrust coupling is cancelled by varsigma
    (with the time scale of D14, W is D14's)."""
    rng = np.random.default_rng(11)
    d = np.array([0.6, -0.4, 0.3])  # m/s^2: a 3 m/s wind on a small vehicle is about this
    tau_d = np.array([0.02, -0.015, 0.005])  # N m, a centre-of-mass offset
    X, Z, t, H = _band_states(rng, 120, d, prm)
    dV, exact, bound = _composite_rate(X, Z, t, H, prm, d, tau_d)
    tol = 1e-7 * max(1.0, np.abs(dV).max())
    np.testing.assert_allclose(dV, exact, atol=tol)
    assert np.max(dV - bound) <= tol


def test_lyapunov_mismatch_is_linear_in_the_estimate_error():
    """Away from d_hat = d the composite V' differs from the exact decrease by a term that is
    linear in the estimate error d~ (the model error in u_p' and u_p''; D11 says what is and is
    not proven): halving d~ halves it."""
    rng = np.random.default_rng(12)
    d = np.array([0.5, -0.3, 0.2])
    tau_d = np.zeros(3)
    X, Z, t, H = _band_states(rng, 60, d, FULL)
    gaps = []
    for eps in (0.02, 0.01):
        dd = d + eps * np.array([1.0, -2.0, 0.5])
        Zs = Z.copy()
        Zs[:, :3] = FULL.M_i * np.arctanh(dd / FULL.M_i)
        dV, exact, _ = _composite_rate(X, Zs, t, H, FULL, d, tau_d)
        gaps.append(dV - exact)
    big = np.abs(gaps[0]) > 1e-6
    assert big.sum() > 30
    ratio = gaps[0][big] / gaps[1][big]
    assert np.median(np.abs(ratio - 2.0)) < 0.05


def test_leak_only_acts_outside_its_band_and_towards_zero():
    """The anti-windup leak is zero for |xi| <= 2 M_i and opposes xi beyond, so it can only
    lower the composite V while the disturbance is below 0.96 M_i (D11)."""
    x = np.r_[np.zeros(6), 1.0, 0, 0, 0, np.zeros(3)]
    r = Hover((0.0, 0.0, 0.0)).sample(0.0)  # zero error: xi' = -leak(xi)
    for xi, expect_zero in ((2.9, True), (-2.99, True), (3.5, False), (-8.0, False)):
        out = control_law(x, r, 0, FULL, np.r_[xi, np.zeros(N_Z - 1)])
        rate = out.dz[0]
        if expect_zero:
            assert rate == 0.0
        else:
            assert rate * xi < 0.0
            assert abs(rate) == pytest.approx((abs(xi) - 2 * FULL.M_i) ** 2 / FULL.M_i)
    assert FULL.M_i * np.tanh(2.0) > 0.96 * FULL.M_i


def test_thrust_bound_with_integral_action():
    """|u_p| <= |p_d''| + g + sqrt(3) (M_p + M_v + M_i) for any estimator state (drag off),
    and > 0 under the extended Assumption 1 (accel_bound includes M_i)."""
    prm = FULL.replace(drag_lin=(0, 0, 0), drag_quad=(0, 0, 0), M_p=0.8, M_v=0.8, M_i=1.5)
    rng = np.random.default_rng(5)
    X, _, t, _ = random_states(rng, 400)
    Z = np.column_stack([rng.normal(0, 20.0, (400, 3)), np.zeros((400, N_Z - 3))])
    R = ref(t)
    out = control_law_batch(X, R, 0, prm, Z)
    nu = out[:, LAW_SLICE["T"]].ravel() / prm.m
    ad = np.linalg.norm(R[:, 6:9], axis=1)
    assert np.all(nu <= ad + prm.g + np.sqrt(3) * (prm.M_p + prm.M_v + prm.M_i) + 1e-12)
    assert prm.accel_bound == pytest.approx(prm.g - np.sqrt(3) * (0.8 + 0.8 + 1.5))
    assert np.all(ad < prm.accel_bound) and np.all(nu > 0.0)


# ------------------------------------------------------------------ parameters and inputs
@pytest.mark.parametrize("kw", [{"k_i": -1.0}, {"k_i": float("nan")}, {"M_i": 0.0},
                                {"k_iw": float("inf")}, {"drag_lin": (0.1, 0.1)},
                                {"drag_quad": (0.1, -0.1, 0.0)}, {"drag_lin": "abc"}])
def test_bad_integral_or_drag_parameters_are_refused(kw):
    name = next(iter(kw))
    with pytest.raises(ParameterError, match=name):
        ControllerParams(**kw)


def test_bad_integral_state_is_refused():
    x = np.r_[np.zeros(6), 1.0, 0, 0, 0, np.zeros(3)]
    r = Hover((0.0, 0.0, 1.0)).sample(0.0)
    with pytest.raises(StateError, match="z"):
        control_law(x, r, 0, FULL, np.zeros(5))
    with pytest.raises(StateError, match="NaN"):
        control_law(x, r, 0, FULL, np.r_[np.nan, np.zeros(N_Z - 1)])


# ------------------------------------------------------------------ sampled closed loop
def _hover_in_wind(prm, wind, t_final=25.0):
    from mrpquad_ctrl import closed_loop_iosys, initial_state, simulate_sampled
    from mrpquad_models.realistic import RotorcraftParams, realistic_initial_state, realistic_iosys

    rp = RotorcraftParams.from_vehicle("hummingbird")
    traj = Hover((0.0, 0.0, 1.0))
    cl = closed_loop_iosys(traj, prm, plant=realistic_iosys(rp, wind=wind))
    x0 = realistic_initial_state(initial_state(p=(0.0, 0.0, 1.0)), rp)
    return simulate_sampled(cl, x0, t_final, dt=0.01)


def test_integral_action_removes_the_wind_offset_on_the_realistic_plant():
    """Hummingbird preset, realistic plant (rotor lag, RotorPy's rotor drag), 3 m/s wind:
    without integral action the drag leaves a standing offset; with it the error goes to
    zero (the estimate converges to the drag per unit mass)."""
    base = ControllerParams.for_vehicle("hummingbird").replace(k_i=0.0, k_iw=0.0)
    wind = (3.0, 0.0, 0.0)
    off = _hover_in_wind(base, wind)
    on = _hover_in_wind(base.replace(k_i=1.5, M_i=2.5), wind)

    def tail_err(res):
        e = res.x[:, 0:3] - np.array([0.0, 0.0, 1.0])
        return np.linalg.norm(e[res.t > res.t[-1] - 5.0], axis=1).mean()

    assert tail_err(off) > 0.1
    assert tail_err(on) < 0.01 * tail_err(off)


def test_hybrid_controller_integrates_its_states_between_samples():
    """z_k = z_{k-1} + dz_{k-1} (t_k - t_{k-1}) (forward Euler over the sample interval), the
    memory round-trips through to_dict, and reset() forgets the states."""
    ctrl = HybridController(FULL)
    traj = Hover((0.0, 0.0, 1.0))
    x = np.r_[0.3, -0.2, 0.8, np.zeros(3), 1.0, 0, 0, 0, 0.1, 0.0, -0.1]
    u0 = ctrl.update(0.0, x, traj.sample(0.0))
    dz0 = u0.law.dz.copy()
    assert np.any(dz0 != 0.0)
    u1 = ctrl.update(0.02, x, traj.sample(0.02))
    np.testing.assert_allclose(ctrl.memory.z, 0.02 * dz0, rtol=1e-15)
    assert np.all(u1.law.d_hat != 0.0)
    from mrpquad_ctrl.hybrid import HybridMemory

    again = HybridMemory.from_dict(ctrl.memory.to_dict())
    assert again == ctrl.memory
    ctrl.reset()
    assert ctrl.memory.z is None
