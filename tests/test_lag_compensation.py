"""Rotor-lag compensation (D13): the law evaluated one rotor time constant ahead.

Checked against independent references: finite differences of the command along the
controller's model, the closed-form zero-order-hold step of a first-order lag, the sampled
loop's margins with the rotor states, and closed-loop recoveries on the realistic plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl import LAW_SLICE, ControllerParams, control_law
from mrpquad_ctrl.law import N_Z
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory

TRAJ = PaperTrajectory()


def _states(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        t = rng.uniform(0, 60)
        r = TRAJ.sample(t)
        q = Rotation.from_rotvec(rng.normal(0, 0.5, 3)).as_quat(scalar_first=True)
        x = np.r_[r[0:3] + rng.normal(0, 0.3, 3), r[3:6] + rng.normal(0, 0.3, 3), q,
                  rng.normal(0, 1.0, 3)]
        out.append((t, x))
    return out


def test_prediction_is_the_identity_at_tau_c_zero():
    """With tau_c = 0 the actuator-model states are ignored: any u_act gives the outputs of
    u_act = 0, bit for bit, and their rate is zero."""
    prm = ControllerParams.for_vehicle("crazyflie").replace(tau_c=0.0)
    rng = np.random.default_rng(1)
    for t, x in _states(40, 2):
        z0 = np.zeros(N_Z)
        z1 = z0.copy()
        z1[6:] = rng.normal(0, 1.0, 4)
        a = control_law(x, TRAJ.sample(t), 0, prm, z0).flat
        b = control_law(x, TRAJ.sample(t), 0, prm, z1).flat
        np.testing.assert_array_equal(a, b)
        assert not np.any(a[LAW_SLICE["dz"]][6:])


def _model_rate(x, ua, prm):
    """x' of the controller's model (6) with the wrench ua (no drag, no estimate)."""
    q, w = x[6:10], x[10:13]
    R = Rotation.from_quat(q, scalar_first=True)
    dv = R.apply([0.0, 0.0, ua[0] / prm.m]) - [0.0, 0.0, prm.g]
    q0, q1, q2, q3 = q
    dq = 0.5 * np.array([-q1 * w[0] - q2 * w[1] - q3 * w[2], q0 * w[0] + q2 * w[2] - q3 * w[1],
                         q0 * w[1] - q1 * w[2] + q3 * w[0], q0 * w[2] + q1 * w[1] - q2 * w[0]])
    dw = np.linalg.solve(prm.J, ua[1:4] - np.cross(w, prm.J @ w))
    return np.r_[x[3:6], dv, dq, dw]


def test_command_leads_by_tau_c_to_first_order():
    """u(tau_c) = u(0) + tau_c du/dt + O(tau_c^2), du/dt the central difference of the
    command along the model flow (the actuator delivering u_act = u(0)) and the reference."""
    prm = ControllerParams()  # paper law; only tau_c changes
    for t, x in _states(12, 3):
        r = TRAJ.sample(t)
        u0 = control_law(x, r, 1, prm).flat[:4]
        z = np.zeros(N_Z)
        z[6:] = u0
        f = _model_rate(x, u0, prm)
        h = 1e-5
        up = control_law(x + h * f, TRAJ.sample(t + h), 1, prm).flat[:4]
        um = control_law(x - h * f, TRAJ.sample(t - h), 1, prm).flat[:4]
        du = (up - um) / (2 * h)
        errs = []
        for eps in (1e-4, 5e-5, 2.5e-5):
            ue = control_law(x, r, 1, prm.replace(tau_c=eps), z).flat[:4]
            errs.append(np.linalg.norm((ue - u0) / eps - du))
        # the remainder is O(tau_c): it halves with tau_c, and is small
        assert 1.8 < errs[0] / errs[1] < 2.2 and 1.8 < errs[1] / errs[2] < 2.2, errs
        assert errs[2] <= 3e-3 * max(1.0, np.linalg.norm(du)), (errs, du)


def test_actuator_model_takes_the_exact_zoh_step():
    """The sampled controller starts its actuator model at hover thrust and advances it by
    u_a + (1 - exp(-dt / tau_c)) (u - u_a), stable for dt / tau_c > 2 (the Hummingbird's
    5 ms rotors at 100 Hz), where forward Euler would diverge."""
    prm = ControllerParams.for_vehicle("hummingbird")
    assert prm.tau_c == pytest.approx(0.005)
    ctrl = mq.HybridController(prm)
    traj = Hover((0.0, 0.0, 1.0))
    x = mq.initial_state(p=(0.1, 0.0, 0.95))
    u0 = ctrl.update(0.0, x, traj.sample(0.0))
    ua0 = np.array(ctrl.memory.z[6:])
    assert ua0[0] == pytest.approx(prm.m * prm.g) and not np.any(ua0[1:])
    dt = 0.01
    ctrl.update(dt, x, traj.sample(dt))
    phi = 1.0 - math.exp(-dt / prm.tau_c)
    expected = ua0 + phi * (np.r_[u0.T, u0.tau] - ua0)
    np.testing.assert_allclose(ctrl.memory.z[6:], expected, rtol=1e-12, atol=1e-15)


def test_margins_recovered_on_the_crazyflie():
    """Sampled loop (ZOH 100 Hz, the 72 ms rotor lag, the controller's states): the
    multi-loop disk margin at the plant input is below 1 dB without the compensation and
    at least 6 dB / 35 deg with it (the recommended gains)."""
    from mrpquad_ctrl.analysis.actuator import analyze_vehicle_hover

    rec = ControllerParams.for_vehicle("crazyflie")
    assert rec.tau_c == pytest.approx(0.072)

    def input_margin(prm):
        res = analyze_vehicle_hover("crazyflie", params=prm, continuous=False, outputs=False,
                                    check_jacobian=False)
        m = res.sampled.multiloop["input"]
        return m.gm_db, m.pm_deg

    off = input_margin(rec.replace(tau_c=0.0))
    on = input_margin(rec)
    assert off[0] < 1.0 and off[1] < 10.0
    assert on[0] >= 6.0 and on[1] >= 35.0


@pytest.mark.parametrize("vehicle", ["ardrone2", "crazyflie", "hummingbird"])
def test_upside_down_recovery_with_every_preset(vehicle):
    """180 deg of roll at rest, hover reference, the realistic plant (rotor lag and limits,
    drag): the recommended gains (integral action, drag feed-forward, lag compensation)
    recover to below 0.1 m within 10 s."""
    from mrpquad_models.realistic import RotorcraftParams, realistic_initial_state, realistic_iosys

    prm = ControllerParams.for_vehicle(vehicle)
    assert prm.tau_c > 0.0 and prm.k_i > 0.0
    rp = RotorcraftParams.from_vehicle(vehicle)
    traj = Hover((0.0, 0.0, 1.0))
    flipped = Rotation.from_euler("x", 180, degrees=True).as_quat(scalar_first=True)
    cl = mq.closed_loop_iosys(traj, prm, plant=realistic_iosys(rp))
    x0 = realistic_initial_state(mq.initial_state(p=(0.0, 0.0, 1.0), q=flipped), rp)
    res = mq.simulate_sampled(cl, x0, 10.0, dt=0.01)
    e = np.linalg.norm(res.x[:, 0:3] - [0.0, 0.0, 1.0], axis=1)
    assert res.termination == "t_final" and e.max() > 0.2 and e[-1] < 0.1, (e.max(), e[-1])
