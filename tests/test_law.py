"""Tests of the control law ``mrpquad_ctrl.law`` (eqs 10-37, departures D1-D7 and D10 of docs/theory/departures.md).

Independent references used here (never the law's own outputs checked against themselves):

* the reference r(t) of eqs (45)-(46) with analytic derivatives up to snap, written in this file;
* the closed-loop plant (6) integrated with ``solve_ivp`` (rtol 1e-10, atol 1e-12);
* eq (16) recomputed in numpy, scipy rotation matrices, a dense search for eq (10);
* finite differences along the closed-loop vector field f(x, t), time advanced with the state.

Finite-difference choices (measured on these states, stated once here):

* derivative checks: Richardson extrapolation of central differences with eps = 1e-4 and
  eps/2 (error O(eps^4)); observed relative error <= ~1e-9 against the 1e-6 bound. A plain
  central difference with eps = 1e-5 gives ~2e-6 on du_p (fast tanh saturation), so it is not
  used.
* Lyapunov checks: 6th-order central stencil (offsets +-1, +-2, +-3) with eps = 1e-4;
  observed absolute error ~1e-9 on V2' (|V2'| up to ~200), against the 1e-8 tolerance.

The state is moved along the straight line x + k eps f(x) (q renormalised), which gives the
directional derivative along the flow to the stencil's order; the MRP set h is held fixed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mrpquad_ctrl import LAW_SLICE, ControllerParams, control_law, control_law_batch
from mrpquad_ctrl.errors import ParameterError, StateError
from mrpquad_ctrl.rotations import mrp_to_matrix, shadow_mrp

P = ControllerParams()
E3 = np.array([0.0, 0.0, 1.0])

# ------------------------------------------------------------------ reference, eqs (45)-(46)
OMEGA = 2.0 * np.pi / 20.0  # circle, f = 1/20 Hz
OMEGA_Z = 2.0 * np.pi / 10.0  # altitude, f_z = 1/10 Hz
YAW_RATE = 2.0 * np.pi / 90.0


def paper_ref(t):
    """r(t) = (pd, vd, ad, jd, sd, qr, wr, dwr) of eqs (45)-(46); t scalar -> (25,), (N,) -> (N, 25)."""
    t = np.asarray(t, dtype=float)
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    cz, sz = np.cos(OMEGA_Z * t), np.sin(OMEGA_Z * t)
    z, one = np.zeros_like(t), np.ones_like(t)
    w, wz = OMEGA, OMEGA_Z
    psi = YAW_RATE * t
    cols = [
        2 * c, 2 * s, 2.5 - 2 * cz,  # pd
        -2 * w * s, 2 * w * c, 2 * wz * sz,  # vd
        -2 * w**2 * c, -2 * w**2 * s, 2 * wz**2 * cz,  # ad
        2 * w**3 * s, -2 * w**3 * c, -2 * wz**3 * sz,  # jd
        2 * w**4 * c, 2 * w**4 * s, -2 * wz**4 * cz,  # sd
        np.cos(psi / 2), z, z, np.sin(psi / 2),  # qr = Rz(psi)
        z, z, YAW_RATE * one,  # wr
        z, z, z,  # dwr
    ]
    return np.stack(cols, axis=-1)


# ------------------------------------------------------------------ closed-loop plant, eq (6)
def quat_Re3(q):
    """R(q) e3 for (N, 4) scalar-first quaternions, written out."""
    q0, q1, q2, q3 = q.T
    return np.stack([2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1),
                     q0**2 - q1**2 - q2**2 + q3**2], axis=-1)


def closed_loop_field(X, OUT, params=P):
    """f(x) of eq (6) with T, tau taken from the law outputs OUT (rows: LAW_SLICE layout)."""
    X, OUT = np.atleast_2d(X), np.atleast_2d(OUT)
    q, w = X[:, 6:10], X[:, 10:13]
    T, tau = OUT[:, LAW_SLICE["T"]], OUT[:, LAW_SLICE["tau"]]
    dv = quat_Re3(q) * T / params.m
    dv[:, 2] -= params.g
    q0, q1, q2, q3 = q.T
    w1, w2, w3 = w.T
    dq = 0.5 * np.stack([-q1 * w1 - q2 * w2 - q3 * w3, q0 * w1 + q2 * w3 - q3 * w2,
                         q0 * w2 - q1 * w3 + q3 * w1, q0 * w3 + q1 * w2 - q2 * w1], axis=-1)
    Jw = w @ params.J.T
    dw = np.linalg.solve(params.J, (np.cross(Jw, w) + tau).T).T
    return np.hstack([X[:, 3:6], dv, dq, dw])


def simulate(x0, t0, t1, t_eval=None, params=P):
    """Integrate the closed loop (6) + law with h fixed to the set chosen at t0 by h = 0."""
    h = int(control_law(x0, paper_ref(t0), 0, params).h)

    def rhs(t, x):
        x = x.copy()
        x[6:10] /= np.linalg.norm(x[6:10])
        out = control_law(x, paper_ref(t), h, params)
        return closed_loop_field(x, out.flat, params)[0]

    sol = solve_ivp(rhs, (t0, t1), x0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t_eval, dense_output=True)
    assert sol.success, sol.message
    return sol, h


def axis_angle_quat(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def qmul_ref(a, b):
    a0, av, b0, bv = a[0], a[1:], b[0], b[1:]
    return np.r_[a0 * b0 - av @ bv, a0 * bv + b0 * av + np.cross(av, bv)]


def rotm(q):
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


def random_states(rng, n, p_scale=5.0, v_max=5.0, w_max=10.0):
    """Random p (box), v (|v| <= v_max), uniform q on S^3, w (|w| <= w_max), t in [0, 180]."""
    def ball(radius):
        d = rng.normal(size=(n, 3))
        return d * (radius * rng.uniform(size=n) ** (1 / 3) / np.linalg.norm(d, axis=1))[:, None]

    X = np.empty((n, 13))
    X[:, 0:3] = rng.uniform(-p_scale, p_scale, (n, 3))
    X[:, 3:6] = ball(v_max)
    q = rng.normal(size=(n, 4))
    X[:, 6:10] = q / np.linalg.norm(q, axis=1)[:, None]
    X[:, 10:13] = ball(w_max)
    return X, rng.uniform(0.0, 180.0, n)


def up_eq16(X, t, params=P):
    """u_p of eq (16) with sigma(s) = M tanh(s / M), computed here."""
    r = np.atleast_2d(paper_ref(t))
    X = np.atleast_2d(X)
    pe, ve = X[:, 0:3] - r[:, 0:3], X[:, 3:6] - r[:, 3:6]
    sp = params.M_p * np.tanh(params.k_p * (pe + ve) / params.M_p)
    sv = params.M_v * np.tanh(params.k_v * ve / params.M_v)
    return -sp - sv + params.g * E3 + r[:, 6:9], pe, ve, sp, sv


# ------------------------------------------------------------------ flow finite differences
def flow_samples(X, t, H, offsets, eps, params=P):
    """Law outputs at (x + k eps f(x), t + k eps) for k in offsets (h fixed to H)."""
    X = np.atleast_2d(X)
    t = np.atleast_1d(t)
    base = control_law_batch(X, paper_ref(t), H, params)
    F = closed_loop_field(X, base, params)
    res = {}
    for k in offsets:
        Xk = X + k * eps * F
        Xk[:, 6:10] /= np.linalg.norm(Xk[:, 6:10], axis=1)[:, None]
        res[k] = control_law_batch(Xk, paper_ref(t + k * eps), H, params)
    return base, res


def richardson(g, X, t, H, eps=1e-4, params=P):
    """d/dt g(out) along the flow: Richardson of central differences at eps and eps/2."""
    base, s = flow_samples(X, t, H, (-1.0, -0.5, 0.5, 1.0), eps, params)
    d1 = (g(s[1.0]) - g(s[-1.0])) / (2 * eps)
    d2 = (g(s[0.5]) - g(s[-0.5])) / eps
    return base, (4 * d2 - d1) / 3


W6 = {-3: -1 / 60, -2: 9 / 60, -1: -45 / 60, 1: 45 / 60, 2: -9 / 60, 3: 1 / 60}


def stencil6(g, X, t, H, eps=1e-4, params=P):
    """d/dt g(out) along the flow, 6th-order central stencil."""
    base, s = flow_samples(X, t, H, tuple(W6), eps, params)
    return base, sum(W6[k] * g(s[k]) for k in W6) / eps


def col(name):
    return lambda out: out[:, LAW_SLICE[name]]


def rel_err(a, b):
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return np.linalg.norm(a - b, axis=1) / np.maximum(np.linalg.norm(b, axis=1), 1e-3)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def transient():
    """Closed-loop run from a 150 deg attitude error, spinning, at rest at the origin.

    Returns the states at SAMPLE_TIMES (early transient included), their times and h.
    """
    t0 = 0.0
    q_d0 = control_law(np.r_[np.zeros(6), 1.0, 0, 0, 0, np.zeros(3)], paper_ref(t0)).q_d
    x0 = np.zeros(13)
    x0[6:10] = qmul_ref(q_d0, axis_angle_quat([1.0, -2.0, 0.5], np.deg2rad(150.0)))
    x0[10:13] = [2.0, -1.5, 1.0]
    sol, h = simulate(x0, t0, 3.0)
    ts = np.array([0.0, 0.01, 0.03, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0])
    X = sol.sol(ts).T
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    return X, ts, np.full(len(ts), float(h))


def test_transient_starts_with_large_error(transient):
    X, ts, H = transient
    out = control_law(X[0], paper_ref(ts[0]), int(H[0]))
    angle = 4.0 * np.arctan(np.linalg.norm(out.theta_err))
    assert np.rad2deg(angle) > 149.0
    assert np.linalg.norm(X[0, 10:13]) > 1.0
    # and it converges (so the samples cover transient and near-tracking states)
    out_end = control_law(X[-1], paper_ref(ts[-1]), int(H[-1]))
    assert np.linalg.norm(out_end.theta_err) < 0.01


# ------------------------------------------------------------------ desired attitude, eq (10)
def test_desired_attitude_solves_eq10():
    rng = np.random.default_rng(101)
    X, t = random_states(rng, 50)
    phis = np.linspace(-np.pi, np.pi, 3600, endpoint=False)
    for x, ti in zip(X, t):
        r = paper_ref(ti)
        out = control_law(x, r)
        Rd = rotm(out.q_d)
        np.testing.assert_allclose(Rd.T @ Rd, np.eye(3), atol=1e-12)
        assert abs(np.linalg.det(Rd) - 1.0) < 1e-12
        up = up_eq16(x, ti)[0][0]
        np.testing.assert_allclose(out.u_p, up, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out.alpha, up / np.linalg.norm(up), atol=1e-12)
        np.testing.assert_allclose(Rd @ E3, out.alpha, atol=1e-12)
        Rr = rotm(r[15:19])
        a = up / np.linalg.norm(up)
        rots = Rotation.from_rotvec(np.outer(phis, a)).as_matrix() @ Rd  # all R with R e3 = a
        costs = 0.5 * np.trace(np.eye(3) - rots @ Rr.T, axis1=1, axis2=2)
        cost_d = 0.5 * np.trace(np.eye(3) - Rd @ Rr.T)
        assert costs.min() >= cost_d - 1e-12


# ------------------------------------------------------------------ exact derivatives
DERIV_PAIRS = [("u_p", "du_p"), ("du_p", "ddu_p"), ("alpha", "dalpha"), ("dalpha", "ddalpha"),
               ("w_d", "dw_d"), ("theta_err", "dtheta_err"), ("w_star", "dw_star")]


#: attitude weights for the derivative checks (1 = the paper's law)
KQ_DERIV = [1.0, 0.2, 5.0]


@pytest.mark.parametrize("k_q", KQ_DERIV)
@pytest.mark.parametrize("name,dname", DERIV_PAIRS)
def test_exact_derivative_along_closed_loop(transient, name, dname, k_q):
    """At the transient's states, along the closed-loop flow of the law with weight k_q."""
    X, ts, H = transient
    base, fd = richardson(col(name), X, ts, H, params=P.replace(k_q=k_q))
    err = rel_err(base[:, LAW_SLICE[dname]], fd)
    assert err.max() <= 1e-6, (dname, err)


@pytest.mark.parametrize("k_q", KQ_DERIV)
@pytest.mark.parametrize("h", [1.0, -1.0])
@pytest.mark.parametrize("name,dname", DERIV_PAIRS)
def test_exact_derivative_random_states(name, dname, h, k_q):
    """Same check at random states, in each MRP set (states near the set's singularity skipped)."""
    rng = np.random.default_rng(202)
    X, t = random_states(rng, 40)
    prm = P.replace(k_q=k_q)
    out = control_law_batch(X, paper_ref(t), h, prm)
    keep = np.linalg.norm(out[:, LAW_SLICE["theta_err"]], axis=1) < 5.0
    X, t = X[keep], t[keep]
    assert len(t) >= 15
    base, fd = richardson(col(name), X, t, np.full(len(t), h), params=prm)
    err = rel_err(base[:, LAW_SLICE[dname]], fd)
    assert err.max() <= 1e-6, (dname, err)


def _rd_matrices(out):
    return Rotation.from_quat(out[:, LAW_SLICE["q_d"]], scalar_first=True).as_matrix()


def _vee(m):
    return 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                           m[..., 1, 0] - m[..., 0, 1]], axis=-1)


def test_w_d_is_angular_velocity_of_R_d(transient):
    """R_d^T dR_d/dt = [w_d]x with R_d from q_d (FD of the matrix), departure D5."""
    X, ts, H = transient
    base, dR = richardson(lambda o: _rd_matrices(o).reshape(-1, 9), X, ts, H)
    Rd = _rd_matrices(base)
    A = np.einsum("nji,njk->nik", Rd, dR.reshape(-1, 3, 3))
    np.testing.assert_allclose(A + np.swapaxes(A, 1, 2), 0.0, atol=1e-8)
    err = rel_err(base[:, LAW_SLICE["w_d"]], _vee(A))
    assert err.max() <= 1e-6, err


def test_w_d_satisfies_eq27_eq28(transient):
    X, ts, H = transient
    out = control_law_batch(X, paper_ref(ts), H)
    Rd = _rd_matrices(out)
    up, dup = out[:, LAW_SLICE["u_p"]], out[:, LAW_SLICE["du_p"]]
    nu = np.linalg.norm(up, axis=1)[:, None]
    a = up / nu
    dalpha27 = dup / nu - a * np.sum(a * dup, axis=1)[:, None] / nu  # (27)
    np.testing.assert_allclose(out[:, LAW_SLICE["dalpha"]], dalpha27, atol=1e-12)
    lhs = np.cross(out[:, LAW_SLICE["w_d"]], E3)  # (28): [w_d]x e3 = R_d^T alpha'
    rhs = np.einsum("nji,nj->ni", Rd, out[:, LAW_SLICE["dalpha"]])
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


# ------------------------------------------------------------------ yaw-rate option (fact 5)
def test_paper_yaw_rate_option():
    paper = ControllerParams(yaw_rate="paper")
    rng = np.random.default_rng(303)
    X, t = random_states(rng, 30)
    R = paper_ref(t)
    ex = control_law_batch(X, R, 0)
    pp = control_law_batch(X, R, 0, paper)
    wd_ex, wd_pp = ex[:, LAW_SLICE["w_d"]], pp[:, LAW_SLICE["w_d"]]
    # e3' w_d = e3' w_r, e3' w_d' = e3' w_r' (to round-off of the kernel's blend of both modes)
    np.testing.assert_allclose(wd_pp[:, 2], R[:, 21], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pp[:, LAW_SLICE["dw_d"]][:, 2], R[:, 24], rtol=0, atol=1e-15)
    np.testing.assert_allclose(wd_pp[:, :2], wd_ex[:, :2], rtol=1e-12, atol=1e-12)
    # quantities before w_d are unaffected by the option
    for name in ("u_p", "du_p", "ddu_p", "q_d", "q_err"):
        np.testing.assert_array_equal(pp[:, LAW_SLICE[name]], ex[:, LAW_SLICE[name]])
    # tilted, moving thrust direction: the true yaw rate of R_d is not the reference's
    assert np.max(np.abs(wd_ex[:, 2] - R[:, 21])) > 1e-2


def test_paper_yaw_rate_is_not_angular_velocity_of_R_d(transient):
    """Departure D5: with the paper's e3 part, R_d^T R_d' != [w_d]x at a tilted state."""
    X, ts, H = transient
    paper = ControllerParams(yaw_rate="paper")
    k = 2  # t = 0.03 s: strongly tilted alpha, fast turning
    base, dR = richardson(lambda o: _rd_matrices(o).reshape(-1, 9), X[k:k + 1], ts[k:k + 1],
                          H[k:k + 1], params=paper)
    w_true = _vee(_rd_matrices(base)[0].T @ dR.reshape(3, 3))
    w_pp = base[0, LAW_SLICE["w_d"]]
    np.testing.assert_allclose(w_pp[:2], w_true[:2], rtol=1e-6, atol=1e-9)
    assert abs(w_pp[2] - w_true[2]) > 1e-2
    assert abs(1.0 - (rotm(base[0, LAW_SLICE["q_d"]]) @ E3)[2]) > 1e-2  # tilted


# ------------------------------------------------------------------ Lyapunov, eqs (20)-(37)
N_LYAP = 1200


@pytest.fixture(scope="module")
def lyap_states():
    rng = np.random.default_rng(404)
    X, t = random_states(rng, N_LYAP)
    out = control_law_batch(X, paper_ref(t), 0)
    return X, t, out[:, LAW_SLICE["h"]].ravel().copy()  # h fixed to the shortest set


#: attitude weights of the Lyapunov checks (1 = the paper's law)
KQ_LYAP = [0.01, 0.2, 1.0, 5.0, 10.0]


@pytest.mark.parametrize("k_q", KQ_LYAP)
def test_V_functions_match_formulas(lyap_states, k_q):
    """V1 (20) with upper limit k_p e_i'(p~ + v~) (fact 4), W (22), V2 (36) and the bound (37),
    both with the attitude weight: V2 = k_b V1 + 2 k_q ln(1 + |th|^2) + w~'J w~ / 2."""
    X, t, H = lyap_states
    prm = P.replace(k_q=k_q)
    out = control_law_batch(X, paper_ref(t), H, prm)
    _, pe, ve, sp, sv = up_eq16(X, t)
    s = P.k_p * (pe + ve) / P.M_p
    logcosh = np.abs(s) + np.log1p(np.exp(-2 * np.abs(s))) - np.log(2.0)
    V1 = 0.5 * P.k_p * np.sum(ve**2, axis=1) + P.M_p**2 * np.sum(logcosh, axis=1)
    W = P.k_p * np.sum(sp**2 + sp * sv + sv**2 / P.k_v, axis=1)
    th, we = out[:, LAW_SLICE["theta_err"]], out[:, LAW_SLICE["w_err"]]
    V2 = P.k_b * V1 + 2 * k_q * np.log1p(np.sum(th**2, axis=1)) + 0.5 * np.einsum(
        "ni,ij,nj->n", we, P.J, we)
    bound = (-P.k_b * W - k_q * P.k_theta * np.sum(th**2, axis=1)
             - P.k_omega * np.sum(we**2, axis=1))
    np.testing.assert_allclose(out[:, LAW_SLICE["V1"]].ravel(), V1, rtol=1e-12)
    np.testing.assert_allclose(out[:, LAW_SLICE["W"]].ravel(), W, rtol=1e-12)
    np.testing.assert_allclose(out[:, LAW_SLICE["V2"]].ravel(), V2, rtol=1e-12)
    np.testing.assert_allclose(out[:, LAW_SLICE["V2dot_bound"]].ravel(), bound, rtol=1e-12)
    np.testing.assert_allclose(out[:, LAW_SLICE["w_err"]],
                               X[:, 10:13] - out[:, LAW_SLICE["w_star"]], atol=1e-12)


@pytest.mark.parametrize("k_q", KQ_LYAP)
def test_lyapunov_decrease_random_states(lyap_states, k_q):
    """V2' (FD along the closed-loop flow) <= -k_b W - k_q k_th |th|^2 - k_w |w~|^2 (37).

    Tolerance: 1e-8 absolute at the paper's k_q = 1 (FD error ~1e-9 there); the FD error
    grows with the size of V2' (k_q |th|^2 k_th and the varsigma term of w* scaled by 1/k_q),
    so the tolerance is 1e-8 max(1, max|V2'| / 200), 200 being the paper's max|V2'|.
    """
    X, t, H = lyap_states
    prm = P.replace(k_q=k_q)
    base, dV2 = stencil6(col("V2"), X, t, H, params=prm)
    dV2 = dV2.ravel()
    tol = 1e-8 * max(1.0, np.abs(dV2).max() / 200.0)
    bound = base[:, LAW_SLICE["V2dot_bound"]].ravel()
    assert np.max(dV2 - bound) <= tol
    # stronger: V2' = k_b V1'_nominal - k_q k_th |th|^2 - k_w |w~|^2 exactly, with V1'_nominal
    # the right-hand side of (21) (the coupling term is cancelled by varsigma)
    _, _, ve, sp, sv = up_eq16(X, t)
    v1dot_nom = -P.k_p * np.sum(sp**2 + ve * sv + sp * sv, axis=1)
    th, we = base[:, LAW_SLICE["theta_err"]], base[:, LAW_SLICE["w_err"]]
    expected = (P.k_b * v1dot_nom - k_q * P.k_theta * np.sum(th**2, axis=1)
                - P.k_omega * np.sum(we**2, axis=1))
    np.testing.assert_allclose(dV2, expected, rtol=1e-10, atol=tol)
    assert np.all(np.abs(base[:, LAW_SLICE["theta_err"]]).max(axis=1) <= 1.0)


def test_V1_derivative_eq21_with_coupling(lyap_states):
    """V1' = (21) + dV1/dv~' (|u_p| R e3 - u_p), and that coupling equals theta~' varsigma."""
    X, t, H = lyap_states
    base, dV1 = stencil6(col("V1"), X, t, H)
    dV1 = dV1.ravel()
    up, _, ve, sp, sv = up_eq16(X, t)
    v1dot_nom = -P.k_p * np.sum(sp**2 + ve * sv + sp * sv, axis=1)
    grad_v = P.k_p * (ve + sp)
    coupling = np.sum(grad_v * (np.linalg.norm(up, axis=1)[:, None] * quat_Re3(X[:, 6:10]) - up),
                      axis=1)
    scale = np.maximum(1.0, np.abs(v1dot_nom) + np.abs(coupling))
    assert np.max(np.abs(dV1 - (v1dot_nom + coupling)) / scale) <= 1e-8
    th_vs = np.sum(base[:, LAW_SLICE["theta_err"]] * base[:, LAW_SLICE["varsigma"]], axis=1)
    np.testing.assert_allclose(th_vs, coupling, rtol=1e-9, atol=1e-9 * np.abs(coupling).max())


def test_V2_nonincreasing_along_simulated_flow():
    """Start far off (175 deg, |v| ~ 4 m/s, |w| ~ 9 rad/s, 5 m away) and integrate 4 s."""
    t0 = 0.0
    q_d0 = control_law(np.r_[np.zeros(6), 1.0, 0, 0, 0, np.zeros(3)], paper_ref(t0)).q_d
    x0 = np.r_[-3.0, 4.0, -1.0, 3.0, -2.0, 1.0,
               qmul_ref(q_d0, axis_angle_quat([0.2, 1.0, -0.4], np.deg2rad(175.0))),
               6.0, -5.0, 4.0]
    ts = np.linspace(t0, 4.0, 2001)
    sol, h = simulate(x0, t0, 4.0, t_eval=ts)
    X = sol.y.T.copy()
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    out = control_law_batch(X, paper_ref(ts), float(h))
    V2 = out[:, LAW_SLICE["V2"]].ravel()
    assert V2[0] > 10.0
    # increase tolerance 1e-9 (integration error at rtol 1e-10 is far below it)
    assert np.max(np.diff(V2)) <= 1e-9
    assert V2[-1] < 1e-2 * V2[0]


# ------------------------------------------------------------------ thrust, eqs (15), (19)
def test_thrust_bounds_and_magnitude():
    rng = np.random.default_rng(505)
    X, t = random_states(rng, 1500, p_scale=20.0, v_max=20.0)
    out = control_law_batch(X, paper_ref(t), 0)
    T = out[:, LAW_SLICE["T"]].ravel()
    up = up_eq16(X, t)[0]
    np.testing.assert_allclose(out[:, LAW_SLICE["u_p"]], up, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(T, P.m * np.linalg.norm(up, axis=1), rtol=1e-12)
    assert np.all(T > 0.0) and np.all(T < 2 * P.m * P.g)
    # the states reach deep saturation, where T approaches its extremes
    # m (g -+ (sqrt3 (M_p + M_v) + sup|p_d''|)) = 0.56 m g, 1.44 m g
    assert T.min() < 0.75 * P.m * P.g and T.max() > 1.25 * P.m * P.g


# ------------------------------------------------------------------ batch == scalar
def test_batch_equals_scalar():
    rng = np.random.default_rng(606)
    X, t = random_states(rng, 500)
    R = paper_ref(t)
    H = rng.choice([1.0, -1.0, 0.0], size=500)
    batch = control_law_batch(X, R, H)
    for i in range(500):
        scalar = control_law(X[i], R[i], int(H[i])).flat
        np.testing.assert_allclose(batch[i], scalar, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ hybrid memory h
def test_h_semantics():
    rng = np.random.default_rng(707)
    X, t = random_states(rng, 200)
    for x, ti in zip(X, t):
        r = paper_ref(ti)
        o0, op, om = control_law(x, r, 0), control_law(x, r, 1), control_law(x, r, -1)
        assert op.h == 1.0 and om.h == -1.0 and o0.h in (1.0, -1.0)
        assert np.linalg.norm(o0.theta_err) <= 1.0 + 1e-12
        np.testing.assert_allclose(om.theta_err, shadow_mrp(op.theta_err), rtol=1e-9,
                                   atol=1e-12)
        chosen = op if o0.h == 1.0 else om
        np.testing.assert_array_equal(o0.flat, chosen.flat)
        assert np.linalg.norm(chosen.theta_err) <= np.linalg.norm(
            (om if o0.h == 1.0 else op).theta_err) + 1e-12
        # body-frame error E = R_d^T R (fact 2) with R(theta) of fact 1, in both sets
        E = rotm(op.q_d).T @ rotm(x[6:10])
        for o in (op, om):
            np.testing.assert_allclose(mrp_to_matrix(o.theta_err), E, atol=1e-9)


# ------------------------------------------------------------------ equilibrium
def _equilibrium(t):
    r = paper_ref(t)
    x = np.r_[r[0:6], 1.0, 0.0, 0.0, 0.0, np.zeros(3)]
    x[6:10] = control_law(x, r).q_d  # R_d depends on p, v, t only
    x[10:13] = control_law(x, r).w_d  # w_d depends on q through u_p'
    return x, r


def test_equilibrium_at_reference():
    for t in (0.0, 1.3, 7.7, 44.0):
        x, r = _equilibrium(t)
        out = control_law(x, r, 0)
        np.testing.assert_array_equal(out.p_err, 0.0)
        np.testing.assert_array_equal(out.v_err, 0.0)
        np.testing.assert_allclose(out.theta_err, 0.0, atol=1e-15)
        np.testing.assert_allclose(out.w_err, 0.0, atol=1e-13)
        np.testing.assert_allclose(out.T, P.m * np.linalg.norm(P.g * E3 + r[6:9]), rtol=1e-14)
        Jwd = P.J @ out.w_d
        np.testing.assert_allclose(out.tau, P.J @ out.dw_d - np.cross(Jwd, out.w_d), atol=1e-13)
        assert abs(out.V2) < 1e-20


def test_equilibrium_is_invariant():
    """From the reference itself, the closed loop tracks exactly (needs exact w_d, w_d')."""
    t0 = 1.3
    x0, _ = _equilibrium(t0)
    ts = np.linspace(t0, t0 + 3.0, 61)
    sol, h = simulate(x0, t0, t0 + 3.0, t_eval=ts)
    X = sol.y.T.copy()
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    out = control_law_batch(X, paper_ref(ts), float(h))
    assert np.abs(out[:, LAW_SLICE["p_err"]]).max() < 1e-7
    assert np.abs(out[:, LAW_SLICE["theta_err"]]).max() < 1e-7


# ------------------------------------------------------------------ bad input
def _good():
    x = np.r_[0.1, -0.2, 0.3, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, -0.1]
    return x, paper_ref(2.0)


def _bad_inputs():
    cases = {}
    x, r = _good()
    for label, idx, val in [("nan_p", 0, np.nan), ("inf_v", 4, np.inf), ("nan_w", 12, np.nan),
                            ("nan_q", 7, np.nan)]:
        xb = x.copy()
        xb[idx] = val
        cases[label] = (xb, r, 0)
    for label, idx, val in [("nan_pd", 1, np.nan), ("inf_sd", 13, -np.inf),
                            ("nan_qr", 16, np.nan)]:
        rb = r.copy()
        rb[idx] = val
        cases[label] = (x, rb, 0)
    xb = x.copy()
    xb[6:10] = 0.0
    cases["zero_q"] = (xb, r, 0)
    xb = x.copy()
    xb[6:10] = [1.1, 0.0, 0.0, 0.0]
    cases["q_norm_1.1"] = (xb, r, 0)
    rb = r.copy()
    rb[15:19] *= 1.1
    cases["qr_not_unit"] = (x, rb, 0)
    rb = r.copy()
    rb[15:19] = 0.0
    cases["qr_zero"] = (x, rb, 0)
    cases["h_2"] = (x, r, 2)
    cases["h_half"] = (x, r, 0.5)
    cases["x_short"] = (x[:12], r, 0)
    return cases


BAD = _bad_inputs()


@pytest.mark.parametrize("label", list(BAD))
def test_bad_state_raises(label):
    x, r, h = BAD[label]
    with pytest.raises(StateError):
        control_law(x, r, h)
    if label not in ("h_half", "x_short"):
        with pytest.raises(StateError):
            control_law_batch(np.vstack([_good()[0], x]), np.vstack([_good()[1], r]), [0, h])


@pytest.mark.parametrize("kw,name", [
    ({"k_v": 4.0}, "k_v"), ({"k_v": 0.0}, "k_v"), ({"k_p": -1.0}, "k_p"),
    ({"k_theta": float("nan")}, "k_theta"), ({"k_omega": float("inf")}, "k_omega"),
    ({"delta": 0.0}, "delta"), ({"M_p": 0.0}, "M_p"), ({"M_v": -1.0}, "M_v"),
    ({"m": 0.0}, "m"), ({"k_b": "x"}, "k_b"),
    ({"J": np.array([[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]])}, "J"),
    ({"J": np.diag([1e-3, -1e-3, 1e-3])}, "J"), ({"J": np.eye(2)}, "J"),
    ({"yaw_rate": "fast"}, "yaw_rate"), ({"jump_rule": "always"}, "jump_rule"),
    ({"k_q": 0.0}, "k_q"), ({"k_q": -1.0}, "k_q"), ({"k_q": float("nan")}, "k_q"),
    ({"k_q": float("inf")}, "k_q"), ({"k_q": True}, "k_q"),
])
def test_bad_parameters_raise(kw, name):
    with pytest.raises(ParameterError, match=name):
        ControllerParams(**kw)
    with pytest.raises(ParameterError, match=name):
        P.replace(**kw)


def test_parameter_defaults_are_the_papers():
    d = ControllerParams()
    expected = {"k_p": 6.0, "k_v": 3.0, "k_omega": 0.01, "k_theta": 100.0, "k_b": 0.001,
                "M_p": 1.0, "M_v": 1.0, "delta": 0.06, "m": 0.46, "g": 9.81}
    for k, v in expected.items():
        assert getattr(d, k) == v, k
    np.testing.assert_array_equal(d.J, np.diag([2.24e-3, 2.90e-3, 5.30e-3]))
    assert d.yaw_rate == "exact" and d.jump_rule == "paper"
    assert d.k_q == 1.0  # the paper's V2 (36) and torque (34)
    # control_law() without params uses them: T at hover-like state scales with m
    x, r = _good()
    heavier = d.replace(m=0.92)
    assert control_law(x, r, 0, heavier).T == pytest.approx(2 * control_law(x, r).T, rel=1e-14)


# ------------------------------------------------------------------ k_q = 1 is the old law
REFERENCE_FILE = Path(__file__).parent / "data" / "law_reference_e4dd054.json"


@pytest.mark.parametrize("case", [0, 1])
def test_kq_one_is_the_previous_law_bit_for_bit(case):
    """The stored points were computed by the committed law of e4dd054 (before the attitude
    weight existed) at 12 random states of this file's ``random_states`` (seed 909) on the
    paper's reference, in the sets 0, +1, -1: case 0 the paper's parameters, case 1 other
    gains and inertia with ``yaw_rate="paper"``. JSON floats round-trip exactly, so every
    output of the law (thrust, torque and all diagnostics) must be equal, not just close."""
    data = json.loads(REFERENCE_FILE.read_text())
    c = data["cases"][case]
    prm = ControllerParams(**c["params"])
    assert prm.k_q == 1.0  # stored without k_q: the default
    out = control_law_batch(np.array(data["X"]), np.array(data["R"]), np.array(data["H"]), prm)
    old = np.array(c["out"])
    # the blocks of e4dd054 come first, unchanged; the integral-action and drag blocks
    # (D11, D12) that follow are exactly zero with those terms off
    np.testing.assert_array_equal(out[:, :old.shape[1]], old)
    assert old.shape[1] == LAW_SLICE["d_hat"].start
    assert not np.any(out[:, old.shape[1]:])
    # the weight is not inert: another k_q changes torque and V2 at the same points
    other = control_law_batch(np.array(data["X"]), np.array(data["R"]), np.array(data["H"]),
                              prm.replace(k_q=0.5))
    out = out[:, :old.shape[1]]
    other = other[:, :old.shape[1]]
    assert np.all(other[:, LAW_SLICE["V2"]] != out[:, LAW_SLICE["V2"]])
    assert np.all(np.any(other[:, LAW_SLICE["tau"]] != out[:, LAW_SLICE["tau"]], axis=1))
    np.testing.assert_array_equal(other[:, LAW_SLICE["T"]], out[:, LAW_SLICE["T"]])
