"""The position loop's time scale (D14) and horizontal saturation levels (D15).

Independent references: finite differences of the kernel's u_p at hover (the small-signal
loop), the closed forms of W and of the thrust bound written out here, and the paper's law
reproduced exactly when both are 1. The exact derivatives and the Lyapunov decrease with both
on are checked along the flow in tests/test_integral_drag.py (its ``TIMESCALED`` cases).
"""

from __future__ import annotations

import numpy as np
import pytest

from mrpquad_ctrl import LAW_SLICE, ControllerParams, control_law, control_law_batch
from mrpquad_ctrl.errors import ParameterError
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory

HOVER = Hover((0.0, 0.0, 1.0)).sample(0.0)
X_HOVER = np.r_[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def _u_p(prm, dx):
    return control_law(X_HOVER + dx, HOVER, 0, prm).u_p


@pytest.mark.parametrize("k_p,k_v,c_v", [(6.0, 3.0, 1.0), (25.0, 2.0, 0.25), (12.0, 2.0, 0.33)])
def test_small_signal_position_loop_is_the_closed_form(k_p, k_v, c_v):
    """At hover du_p/dp = -k_p I and du_p/dv = -(c_v k_p + k_v) I (finite differences), so each
    axis is s^2 + (c_v k_p + k_v) s + k_p (D14); xy_scale does not enter (slope 1 at 0)."""
    prm = ControllerParams(k_p=k_p, k_v=k_v, c_v=c_v, xy_scale=1.6)
    h = 1e-6
    for axis in range(3):
        for block, expect in ((0, -k_p), (3, -(c_v * k_p + k_v))):
            dx = np.zeros(13)
            dx[block + axis] = h
            col = (_u_p(prm, dx) - _u_p(prm, -dx)) / (2 * h)
            ref = np.zeros(3)
            ref[axis] = expect
            np.testing.assert_allclose(col, ref, atol=1e-6 * max(1.0, abs(expect)))


def test_paper_law_is_reproduced_with_all_three_one():
    """With c_v = xy_scale = z_up_scale = 1 (the defaults) u_p is the paper's (16) written out
    here, M tanh(s / M) in every axis; each of the three changes it. (Bit for bit against the
    law of an earlier commit: tests/test_law.py::test_kq_one_is_the_previous_law_bit_for_bit.)"""
    rng = np.random.default_rng(3)
    traj = PaperTrajectory()
    t = rng.uniform(0, 60, 200)
    R = np.array([traj.sample(float(s)) for s in t])
    X = np.c_[R[:, :6] + rng.normal(0, 1, (200, 6)), rng.normal(size=(200, 4)),
              rng.normal(0, 2, (200, 3))]
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    prm = ControllerParams()
    a = control_law_batch(X, R, 0, prm)
    pe, ve = X[:, :3] - R[:, :3], X[:, 3:6] - R[:, 3:6]
    u16 = (-prm.M_p * np.tanh(prm.k_p * (pe + ve) / prm.M_p)
           - prm.M_v * np.tanh(prm.k_v * ve / prm.M_v) + prm.g * np.array([0, 0, 1.0])
           + R[:, 6:9])
    np.testing.assert_allclose(a[:, LAW_SLICE["u_p"]], u16, rtol=1e-14, atol=1e-14)
    for kw in ({"c_v": 0.5}, {"xy_scale": 1.5}, {"z_up_scale": 1.5}):
        b = control_law_batch(X, R, 0, ControllerParams(**kw))
        assert np.abs(b[:, LAW_SLICE["u_p"]] - u16).max() > 0.1


def test_w_and_v1_are_the_closed_forms_with_per_axis_levels():
    """W = k_p (c_v |s_p|^2 + c_v s_p' s_v + |s_v|^2 / k_v) and V1 = k_p |v~|^2 / 2 + sum_i
    M_i^2 log cosh(k_p (p~_i + c_v v~_i) / M_i), with M = xy_scale M_p in x, y (D14, D15) and
    in z M_p or z_up_scale M_p by the sign of the argument (D16)."""
    prm = ControllerParams(k_p=12.0, k_v=2.0, c_v=0.33, M_p=2.7, M_v=2.7, xy_scale=1.6,
                           z_up_scale=1.5)
    rng = np.random.default_rng(4)
    X = np.tile(X_HOVER, (300, 1))
    X[:, :6] += rng.normal(0, 3.0, (300, 6))
    R = np.tile(HOVER, (300, 1))
    out = control_law_batch(X, R, 0, prm)
    pe, ve = X[:, :3] - R[:, :3], X[:, 3:6] - R[:, 3:6]

    def levels(arg):  # x, y: 1.6 M; z: M where the argument is >= 0, 1.5 M where < 0 (D16)
        return np.column_stack([np.full(len(arg), 1.6 * 2.7), np.full(len(arg), 1.6 * 2.7),
                                np.where(arg[:, 2] < 0, 1.5 * 2.7, 2.7)])

    a_p, a_v = prm.k_p * (pe + prm.c_v * ve), prm.k_v * ve
    Mp, Mv = levels(a_p), levels(a_v)
    assert np.any(a_p[:, 2] < 0) and np.any(a_p[:, 2] > 0)
    sp = Mp * np.tanh(a_p / Mp)
    sv = Mv * np.tanh(a_v / Mv)
    np.testing.assert_allclose(out[:, LAW_SLICE["sat_p"]], sp, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(out[:, LAW_SLICE["sat_v"]], sv, rtol=1e-13, atol=1e-14)
    W = prm.k_p * np.sum(prm.c_v * sp * sp + prm.c_v * sp * sv + sv * sv / prm.k_v, axis=1)
    np.testing.assert_allclose(out[:, LAW_SLICE["W"]].ravel(), W, rtol=1e-12)
    V1 = 0.5 * prm.k_p * np.sum(ve * ve, axis=1) + np.sum(Mp**2 * np.log(np.cosh(a_p / Mp)),
                                                          axis=1)
    np.testing.assert_allclose(out[:, LAW_SLICE["V1"]].ravel(), V1, rtol=1e-10)
    # W's quadratic form [[c, c/2], [c/2, 1/k_v]] is positive definite: W > 0 off the origin
    assert np.all(W > 0)


def test_thrust_bound_and_positive_vertical_part_with_horizontal_levels():
    """|u_p| <= sqrt(2 (a + x S)^2 + (g + a + u S)^2) with S = M_p + M_v, x = xy_scale,
    u = z_up_scale, and u_p's vertical part >= g - a - S > 0 under Assumption 1: accel_bound is
    unchanged by D15 and D16, which raise only levels Assumption 1 does not bound."""
    prm = ControllerParams(M_p=2.7, M_v=2.7, xy_scale=1.6, k_p=25.0, k_v=2.0, c_v=0.25,
                           z_up_scale=2.0)
    assert prm.accel_bound == pytest.approx(9.81 - np.sqrt(3) * 5.4)
    rng = np.random.default_rng(6)
    traj = PaperTrajectory()
    t = rng.uniform(0, 60, 500)
    R = np.array([traj.sample(float(s)) for s in t])
    X = np.c_[R[:, :6] + rng.normal(0, 20, (500, 6)), rng.normal(size=(500, 4)),
              rng.normal(0, 5, (500, 3))]
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    out = control_law_batch(X, R, 0, prm)
    u = out[:, LAW_SLICE["u_p"]]
    a = np.abs(R[:, 6:9])
    S = prm.M_p + prm.M_v
    bound = np.sqrt((a[:, 0] + 1.6 * S) ** 2 + (a[:, 1] + 1.6 * S) ** 2
                    + (prm.g + a[:, 2] + 2.0 * S) ** 2)
    assert np.all(np.linalg.norm(u, axis=1) <= bound * (1 + 1e-12))
    assert np.all(u[:, 2] >= prm.g - a[:, 2] - S - 1e-12)
    assert np.all(u[:, 2] > 0)
    # the raised levels are reached: far errors saturate x, y at 1.6 S and z upwards at 2 S,
    # not S; downwards z stays within S (the side Assumption 1 bounds)
    assert np.abs(u[:, :2] - R[:, 6:8]).max() > 1.5 * S
    dz = u[:, 2] - prm.g - R[:, 8]
    assert dz.max() > 1.9 * S and dz.min() >= -S - 1e-12


@pytest.mark.parametrize("kw,words", [
    ({"c_v": 0.0}, "c_v must be finite and > 0"),
    ({"c_v": float("nan")}, "c_v must be finite and > 0"),
    ({"c_v": 2.0, "k_v": 2.0}, "c_v k_v < 4"),
    ({"xy_scale": -1.0}, "xy_scale must be finite and > 0"),
    ({"z_up_scale": 0.0}, "z_up_scale must be finite and > 0"),
    ({"k_v": 4.0}, "0 < k_v < 4"),
])
def test_bad_time_scale_or_levels_are_refused(kw, words):
    with pytest.raises(ParameterError, match=words.replace("(", r"\(")):
        ControllerParams(**kw)


def test_stiff_velocity_gain_allowed_by_the_time_scale():
    """k_v = 6 is refused by the paper's bound but allowed with c_v = 0.5 (c_v k_v = 3 < 4)."""
    with pytest.raises(ParameterError):
        ControllerParams(k_v=6.0)
    assert ControllerParams(k_v=6.0, c_v=0.5).k_v == 6.0
