"""Tests of mrpquad_ctrl.trajectory: exact derivatives, attitude kinematics, Assumption 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrpquad_ctrl.errors import AssumptionViolation
from mrpquad_ctrl.signals import N_REF, REF_SLICE
from mrpquad_ctrl.trajectory import (
    TRAJECTORIES,
    FigureEight,
    Hover,
    PaperTrajectory,
    Trajectory,
    make_trajectory,
    yaw_quaternion,
)

G = 9.81
TIMES = [0.0, 0.37, 3.1, 7.77, 13.0, 41.2, 97.5]
#: Central-difference step (s). Truncation error ~ h^2 |f'''| / 6 ~ 1e-10 and round-off
#: ~ eps |f| / h ~ 1e-10 for these sinusoids, far below the 1e-6 tolerance.
H = 1e-5
TOL = 1e-6


def _cases() -> list[Trajectory]:
    return [
        PaperTrajectory(),
        PaperTrajectory(radius=1.0, f=0.15, z0=1.0, z_amp=0.5, f_z=0.3, yaw_rate=-0.4),
        Hover(),
        Hover(position=(1.0, -2.0, 3.0), yaw=1.0, climb_rate=0.3),
        FigureEight(),
        FigureEight(a=3.0, b=0.5, period=9.0, z=2.0, yaw_amp=1.2),
    ]


CASES = _cases()
IDS = [repr(c) for c in CASES]


def _quat_xyzw(q: np.ndarray) -> np.ndarray:
    """Scalar-first -> scalar-last (scipy's default order, works on every scipy version)."""
    return np.roll(q, -1)


def _rotmat(q: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(_quat_xyzw(q)).as_matrix()


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _close(actual: np.ndarray, expected: np.ndarray, tol: float = TOL) -> None:
    err = np.abs(actual - expected)
    assert np.all(err <= tol * np.maximum(1.0, np.abs(expected))), (actual, expected, err)


# --------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("tr", CASES, ids=IDS)
@pytest.mark.parametrize("t", TIMES)
@pytest.mark.parametrize(
    ("lower", "upper"), [("pd", "vd"), ("vd", "ad"), ("ad", "jd"), ("jd", "sd"), ("wr", "dwr")]
)
def test_derivative_matches_central_difference(tr, t, lower, upper):
    fd = (tr.sample(t + H)[REF_SLICE[lower]] - tr.sample(t - H)[REF_SLICE[lower]]) / (2 * H)
    _close(tr.sample(t)[REF_SLICE[upper]], fd)


@pytest.mark.parametrize("tr", CASES, ids=IDS)
@pytest.mark.parametrize("t", TIMES)
def test_attitude_unit_quaternion_and_body_rate(tr, t):
    r = tr.sample(t)
    q = r[REF_SLICE["qr"]]
    assert abs(np.linalg.norm(q) - 1.0) <= 1e-12
    # dR_r/dt = R_r [wr]x  <=>  R_r' dR_r/dt = skew(wr)
    dR = (_rotmat(tr.sample(t + H)[REF_SLICE["qr"]]) - _rotmat(tr.sample(t - H)[REF_SLICE["qr"]]))
    omega = _rotmat(q).T @ (dR / (2 * H))
    _close(omega, _skew(r[REF_SLICE["wr"]]))


def test_yaw_quaternion_matches_scipy():
    psi = np.array([-2.0, 0.0, 0.3, 3.0, 7.0])
    q = yaw_quaternion(psi)
    for k, p in enumerate(psi):
        np.testing.assert_allclose(_rotmat(q[k]), Rotation.from_euler("z", p).as_matrix(),
                                   atol=1e-14)
    np.testing.assert_allclose(yaw_quaternion(0.3), q[2], atol=0)


# --------------------------------------------------------------------------- vectorised path
@pytest.mark.parametrize("tr", CASES, ids=IDS)
def test_sample_many_equals_stacked_sample(tr):
    t = np.array(TIMES + [-3.0, 1234.5])
    many = tr.sample_many(t)
    assert many.shape == (t.size, N_REF)
    stacked = np.stack([tr.sample(x) for x in t])
    np.testing.assert_allclose(many, stacked, rtol=1e-13, atol=1e-13)
    assert tr.sample_many(np.array([])).shape == (0, N_REF)


def test_sample_returns_fresh_array():
    tr = PaperTrajectory()
    a = tr.sample(1.0)
    a[:] = 0.0
    assert tr.sample(1.0)[0] != 0.0


# --------------------------------------------------------------------------- paper (45)-(46)
def test_paper_closed_form_and_values():
    tr = PaperTrajectory()
    assert tr.name == "paper"
    r0 = tr.sample(0.0)
    np.testing.assert_allclose(r0[REF_SLICE["pd"]], [2.0, 0.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(r0[REF_SLICE["qr"]], [1.0, 0.0, 0.0, 0.0], atol=1e-15)
    f, fz, psi_rate = 1 / 20, 1 / 10, 2 * math.pi / 90
    for t in TIMES:
        r = tr.sample(t)
        expected_p = [2 * math.cos(2 * math.pi * f * t), 2 * math.sin(2 * math.pi * f * t),
                      2.5 - 2 * math.cos(2 * math.pi * fz * t)]
        np.testing.assert_allclose(r[REF_SLICE["pd"]], expected_p, atol=1e-12)
        Rz = Rotation.from_euler("z", psi_rate * t).as_matrix()  # eq (46)
        np.testing.assert_allclose(_rotmat(r[REF_SLICE["qr"]]), Rz, atol=1e-12)
        np.testing.assert_allclose(r[REF_SLICE["wr"]], [0, 0, psi_rate], atol=1e-15)
        np.testing.assert_allclose(r[REF_SLICE["dwr"]], [0, 0, 0], atol=1e-15)


def test_paper_max_accel_satisfies_eq9():
    # independent closed form of p_d'' from eq (45), on a dense grid of one 20 s period
    t = np.linspace(0.0, 20.0, 200001)
    w, wz = 2 * math.pi / 20, 2 * math.pi / 10
    ad = np.stack([-2 * w**2 * np.cos(w * t), -2 * w**2 * np.sin(w * t),
                   2 * wz**2 * np.cos(wz * t)], axis=1)
    expected = np.max(np.linalg.norm(ad, axis=1))
    tr = PaperTrajectory()
    assert tr.max_accel() == pytest.approx(expected, rel=1e-9)
    assert tr.max_accel() == pytest.approx(0.8138684, rel=1e-6)
    assert tr.max_accel() < G - math.sqrt(3) * 2.0  # eq (9) with M_p = M_v = 1
    # the grid-based base implementation agrees with the analytic one
    assert Trajectory.max_accel(tr) == pytest.approx(tr.max_accel(), rel=1e-6)


def test_periods():
    assert PaperTrajectory().period == pytest.approx(180.0, rel=1e-12)
    assert PaperTrajectory(yaw_rate=0.0).period == pytest.approx(20.0, rel=1e-12)
    assert PaperTrajectory(f_z=1 / (10 * math.sqrt(2))).period is None
    assert PaperTrajectory(radius=0.0, z_amp=0.0, yaw_rate=0.0).period is None
    assert Hover().period is None
    assert FigureEight(period=7.0).period == 7.0
    for tr in CASES:
        T = tr.period
        if T is not None:
            for t in (0.0, 1.7, 5.3):
                np.testing.assert_allclose(tr.sample(t + T), tr.sample(t), atol=1e-9)


# --------------------------------------------------------------------------- other shapes
@pytest.mark.parametrize(("a", "b", "period"), [(1.5, 1.0, 12.0), (3.0, 0.5, 9.0),
                                                (2.0, 0.0, 10.0), (0.0, 1.0, 6.0)])
def test_figure8_max_accel_against_dense_grid(a, b, period):
    tr = FigureEight(a=a, b=b, period=period)
    t = np.linspace(0.0, period, 400001)
    w = 2 * math.pi / period
    ax = -a * w**2 * np.sin(w * t)
    ay = -(b / 2) * (2 * w) ** 2 * np.sin(2 * w * t)
    assert tr.max_accel() == pytest.approx(np.max(np.hypot(ax, ay)), rel=1e-8, abs=1e-14)
    r = tr.sample(period / 4)
    np.testing.assert_allclose(r[REF_SLICE["pd"]], [a, 0.0, 1.5], atol=1e-12)


def test_hover_values():
    tr = Hover(position=(1.0, 2.0, 3.0), yaw=0.7, climb_rate=-0.2)
    r = tr.sample(5.0)
    np.testing.assert_allclose(r[REF_SLICE["pd"]], [1.0, 2.0, 2.0], atol=1e-15)
    np.testing.assert_allclose(r[REF_SLICE["vd"]], [0.0, 0.0, -0.2], atol=1e-15)
    assert np.all(r[6:15] == 0.0) and np.all(r[REF_SLICE["wr"]] == 0.0)
    np.testing.assert_allclose(r[REF_SLICE["qr"]], yaw_quaternion(0.7), atol=1e-15)
    assert tr.max_accel() == 0.0


# --------------------------------------------------------------------------- Assumption 1
def test_too_fast_circle_violates_eq9():
    with pytest.raises(AssumptionViolation, match=r"\(9\)") as exc:
        PaperTrajectory(f=0.5)
    amax = math.hypot(2 * math.pi**2, 2 * (2 * math.pi / 10) ** 2)
    assert f"{amax:.4g}" in str(exc.value)
    assert f"{G - 2 * math.sqrt(3):.4g}" in str(exc.value)


@pytest.mark.parametrize("cls", [PaperTrajectory, Hover, FigureEight])
def test_large_saturation_levels_violate_eq9(cls):
    with pytest.raises(AssumptionViolation, match=r"\(9\)"):
        cls(M_p=3.0, M_v=3.0)  # g - sqrt(3) * 6 < 0
    with pytest.raises(AssumptionViolation, match=r"\(9\)"):
        PaperTrajectory(M_p=2.7, M_v=2.7)  # bound 0.457 < 0.814
    PaperTrajectory(M_p=2.5, M_v=2.5)  # bound 1.15 > 0.814: fine


def test_check_assumption1_method_and_g():
    tr = PaperTrajectory()
    tr.check_assumption1(1.0, 1.0, 9.81)
    with pytest.raises(AssumptionViolation, match=r"\(9\)"):
        tr.check_assumption1(1.0, 1.0, 4.0)
    with pytest.raises(AssumptionViolation, match=r"\(9\)"):
        FigureEight(period=1.0)  # 24.7 m/s^2


class _Tilted(Trajectory):
    """Hover under a constant roll ``theta`` about e1 (general, non-yaw attitude)."""

    name = "tilted"

    def __init__(self, theta: float, **kw):
        self.theta = theta
        super().__init__(**kw)

    def _fill(self, t, out, cos, sin):
        out[..., REF_SLICE["pd"].start + 2] = 1.0
        out[..., REF_SLICE["qr"].start] = cos(0.5 * self.theta)
        out[..., REF_SLICE["qr"].start + 1] = sin(0.5 * self.theta)


def test_attitude_tilt_condition():
    _Tilted(math.radians(80.0))  # e3' R_r e3 = cos(80 deg) > 0
    _Tilted(math.radians(90.0))  # = 0 (to round-off): allowed
    with pytest.raises(AssumptionViolation, match=r"e3' R_r\(t\) e3 = -0\.1736 < 0 at t = "):
        _Tilted(math.radians(100.0))
    c, _ = _Tilted(math.radians(60.0)).min_tilt_cosine()
    assert c == pytest.approx(0.5, abs=1e-12)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("cls", "kwargs", "arg"),
    [
        (PaperTrajectory, {"radius": -1.0}, "radius"),
        (PaperTrajectory, {"radius": float("nan")}, "radius"),
        (PaperTrajectory, {"f": 0.0}, "f"),
        (PaperTrajectory, {"f_z": -0.1}, "f_z"),
        (PaperTrajectory, {"z0": float("inf")}, "z0"),
        (PaperTrajectory, {"yaw_rate": float("nan")}, "yaw_rate"),
        (PaperTrajectory, {"z_amp": "big"}, "z_amp"),
        (FigureEight, {"period": 0.0}, "period"),
        (FigureEight, {"period": -2.0}, "period"),
        (FigureEight, {"period": float("inf")}, "period"),
        (FigureEight, {"a": -1.0}, "a"),
        (FigureEight, {"yaw_amp": float("nan")}, "yaw_amp"),
        (Hover, {"position": (0.0, 1.0)}, "position"),
        (Hover, {"position": (0.0, float("nan"), 1.0)}, "position"),
        (Hover, {"yaw": float("inf")}, "yaw"),
        (Hover, {"M_p": float("nan")}, "M_p"),
        (Hover, {"M_v": -1.0}, "M_v"),
        (Hover, {"g": 0.0}, "g"),
    ],
)
def test_bad_constructor_arguments(cls, kwargs, arg):
    with pytest.raises(ValueError, match=rf"\b{arg}\b") as exc:
        cls(**kwargs)
    assert not isinstance(exc.value, AssumptionViolation)


@pytest.mark.parametrize("t", [float("nan"), float("inf"), "soon"])
def test_non_finite_time_rejected(t):
    tr = PaperTrajectory()
    with pytest.raises(ValueError, match="t must"):
        tr.sample(t)


def test_non_finite_time_rejected_many():
    tr = FigureEight()
    with pytest.raises(ValueError, match="finite"):
        tr.sample_many(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="1-D"):
        tr.sample_many(np.zeros((2, 2)))


# --------------------------------------------------------------------------- registry
def test_registry_and_factory():
    assert TRAJECTORIES == {"paper": PaperTrajectory, "hover": Hover, "figure8": FigureEight}
    for name, cls in TRAJECTORIES.items():
        tr = make_trajectory(name)
        assert isinstance(tr, cls) and tr.name == name
    tr = make_trajectory("paper", radius=1.0, M_p=0.5)
    assert tr.sample(0.0)[0] == pytest.approx(1.0)


def test_factory_unknown_name():
    with pytest.raises(ValueError, match="figure8, hover, paper") as exc:
        make_trajectory("circle")
    assert "circle" in str(exc.value)
    with pytest.raises(ValueError, match="valid names"):
        make_trajectory("paper ")
