"""Trim, linearization and stability margins at hover (mrpquad_ctrl.analysis, issue 3).

Reference values are computed here independently of the code under test: the closed-loop
right-hand side is assembled from the plant kernel and the control law, differentiated by
central differences; frequency responses are C (jwI - A)^-1 B + D evaluated with numpy and
their crossings located by bisection; closed forms for the altitude loop and the mass-mismatch
offset come from the paper's law (15)-(16).
"""

from __future__ import annotations

import itertools
import json
import math

import control as ct
import numpy as np
import pytest
import scipy.linalg

from mrpquad_ctrl import analysis as an
from mrpquad_ctrl.analysis.margins import _freqresp_mimo
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.iosys import DISTURBANCE_NAMES
from mrpquad_ctrl.law import control_law_fast
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.signals import STATE_NAMES
from mrpquad_ctrl.trajectory import yaw_quaternion
from mrpquad_models import quadrotor_iosys, quadrotor_output, quadrotor_rhs

PRM = ControllerParams()
POS = (0.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def hover():
    """The full analysis at the paper's hover point (continuous and 100 Hz)."""
    return an.analyze_hover(POS, 0.0)


def _rhs(cl, m_plant=PRM.m, J_plant=PRM.J):
    """Closed-loop x' = f(x) from the plant kernel and the law (not through python-control)."""
    r0 = cl.trajectory.sample(0.0)
    P = PRM.as_array()

    def f(x):
        u = np.asarray(control_law_fast(quadrotor_output(x), r0, 1, P)).ravel()[:4]
        return quadrotor_rhs(x, u[0], u[1:4], m=m_plant, J=J_plant)

    return f


def _jacobian(f, x0, h=1e-5):
    J = np.empty((x0.size, x0.size))
    for k in range(x0.size):
        e = np.zeros_like(x0)
        e[k] = h
        J[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * h)
    return J


def _match(a, b):
    """Max relative distance between two eigenvalue sets (greedy nearest matching)."""
    b = list(np.asarray(b, complex))
    worst = 0.0
    for x in sorted(np.asarray(a, complex), key=abs, reverse=True):
        d = np.abs(np.array(b) - x)
        k = int(np.argmin(d))
        worst = max(worst, d[k] / abs(x))
        b.pop(k)
    return worst


def _fresp(L, w):
    """Independent frequency response C (sI - A)^-1 B + D (s = jw or e^{jw dt})."""
    A, B, C, D = (np.asarray(M, complex) for M in (L.A, L.B, L.C, L.D))
    w = np.atleast_1d(np.asarray(w, float))
    s = np.exp(1j * w * L.dt) if L.dt else 1j * w
    out = np.empty(w.size, complex)
    n = A.shape[0]
    for k, sk in enumerate(s):
        out[k] = (C @ np.linalg.solve(sk * np.eye(n) - A, B))[0, 0] + D[0, 0]
    return out


def _bisect(g, a, b, n=80):
    ga = g(a)
    for _ in range(n):
        m = math.sqrt(a * b)
        gm = g(m)
        if (gm > 0) == (ga > 0):
            a, ga = m, gm
        else:
            b = m
    return math.sqrt(a * b)


def _numpy_crossings(L, wmin=1e-4, wmax=None, n=6000):
    """Gain crossovers (w, PM deg) and phase crossovers (w, GM dB) from a dense grid."""
    wmax = wmax or (0.9999 * math.pi / L.dt if L.dt else 1e4)
    w = np.geomspace(wmin, wmax, n)
    H = _fresp(L, w)
    gains, phases = [], []
    for k in np.flatnonzero(np.diff(np.sign(np.abs(H) - 1.0))):
        wc = _bisect(lambda x: abs(_fresp(L, x)[0]) - 1.0, w[k], w[k + 1])
        Hc = _fresp(L, wc)[0]
        pm = (math.degrees(np.angle(Hc)) + 180.0 + 180.0) % 360.0 - 180.0
        gains.append((wc, pm))
    for k in np.flatnonzero(np.diff(np.sign(H.imag))):
        if H.real[k] < 0 and abs(H[k]) < 1e6:
            wp = _bisect(lambda x: _fresp(L, x)[0].imag, w[k], w[k + 1])
            phases.append((wp, -20 * math.log10(abs(_fresp(L, wp)[0]))))
    if L.dt:  # L(-1) is real: a phase crossover at the Nyquist frequency when negative
        Hn = _fresp(L, math.pi / L.dt)[0]
        if Hn.real < 0 and abs(Hn) > 1e-6:  # smaller: ZOH sampling zero at z = -1
            phases.append((math.pi / L.dt, -20 * math.log10(abs(Hn))))
    return gains, phases


def _numpy_disk_alpha(L, wmin=1e-3, wmax=None, n=4000):
    wmax = wmax or (0.999 * math.pi / L.dt if L.dt else 1e4)
    w = np.geomspace(wmin, wmax, n)
    val = np.abs(1.0 / (1.0 + _fresp(L, w)) - 0.5)
    k = int(np.argmax(val))
    fine = np.geomspace(w[max(k - 1, 0)], w[min(k + 1, n - 1)], 400)
    return 1.0 / max(val.max(), np.abs(1.0 / (1.0 + _fresp(L, fine)) - 0.5).max())


# ------------------------------------------------------------------------------------------
# Trim
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("pos,yaw,climb", [(POS, 0.0, 0.0), ((1.0, -2.0, 3.0), 0.7, 0.5)])
def test_trim_residual_and_closed_form(pos, yaw, climb):
    cl = an.hover_closed_loop(pos, yaw, climb)
    tr = an.trim_hover(cl)
    x = tr.states
    # residual evaluated independently: plant kernel + law, and python-control's interconnect
    f = _rhs(cl)(x)
    expect = np.zeros(13)
    expect[2] = climb
    assert np.max(np.abs(f - expect)) < 1e-9
    assert np.max(np.abs(cl.sys.dynamics(0.0, x, np.zeros(4)) - expect)) < 1e-9
    # hover on the reference, level with the reference yaw, thrust = m g, no torque
    np.testing.assert_allclose(x[0:3], pos, atol=1e-9)
    np.testing.assert_allclose(x[3:6], [0, 0, climb], atol=1e-9)
    q = x[6:10] * np.sign(x[6])
    np.testing.assert_allclose(q, yaw_quaternion(yaw), atol=1e-9)
    np.testing.assert_allclose(tr.controls, [PRM.m * PRM.g, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("ratio", [1.05, 0.93])
def test_mass_mismatch_trim_offset_and_stability(ratio):
    plant = quadrotor_iosys(m=PRM.m * ratio, name="plant")
    res = an.analyze_hover(POS, 0.0, plant=plant, sampled=False, outputs=False,
                           multiloop=False)
    tr = res.trim
    # u_pz = -sigma_p(k_p dz) + g, T = m_c |u_p| = m_p g  =>  sigma_p(k_p dz) = g (1 - r)
    dz = PRM.M_p * math.atanh(PRM.g * (1.0 - ratio) / PRM.M_p) / PRM.k_p
    assert tr.position_offset[2] == pytest.approx(dz, abs=1e-9)
    assert (dz < 0) == (ratio > 1)  # a heavier plant hangs below the set point
    assert tr.controls[0] == pytest.approx(PRM.m * ratio * PRM.g, rel=1e-12)
    assert tr.residual < 1e-9
    lam = res.poles_array()
    assert np.all(lam.real < -0.1)
    # independent Jacobian of the mismatched loop
    A = _jacobian(_rhs(res.cl, m_plant=PRM.m * ratio), tr.states)
    assert _match(lam, np.linalg.eigvals(A)) < 1e-5
    assert all(m.closed_loop_stable for m in res.margins.values())


@pytest.mark.parametrize("ratio", [1.2, 0.85])
def test_trim_failure_outside_band_is_clear(ratio):
    plant = quadrotor_iosys(m=PRM.m * ratio, name="plant")
    cl = an.hover_closed_loop(POS, plant=plant)
    with pytest.raises(an.TrimError, match="no hover equilibrium exists") as exc:
        an.trim_hover(cl)
    assert isinstance(exc.value, ValueError)
    assert f"{ratio:.4g}" in str(exc.value) and "M_p/g" in str(exc.value)


# ------------------------------------------------------------------------------------------
# Linearization and poles
# ------------------------------------------------------------------------------------------


def test_linearize_matches_independent_jacobian(hover):
    lin = hover.linsys
    assert list(lin.state_labels) == [f"plant_{s}" for s in STATE_NAMES]  # interconnect names
    assert list(lin.input_labels) == DISTURBANCE_NAMES
    A_ind = _jacobian(_rhs(hover.cl), hover.trim.states)
    lam = np.linalg.eigvals(np.asarray(lin.A))
    assert _match(lam, np.linalg.eigvals(A_ind)) < 1e-5
    assert _match(lam, np.linalg.eigvals(an.closed_loop_jacobian(hover.cl, hover.trim))) < 1e-5
    assert hover.jacobian_check["max_rel_pole_error"] < 1e-5


def test_pole_table_groups_and_closed_forms(hover):
    poles = hover.poles
    groups = [p.group for p in poles]
    assert groups.count("translational") == 6
    assert groups.count("roll_pitch") == 4
    assert groups.count("yaw") == 2
    assert groups.count("norm") == 1
    for p in poles:
        assert p.wn == pytest.approx(abs(p.value), rel=1e-12)
        assert p.damping == pytest.approx(-p.re / abs(p.value), rel=1e-12)
    # quaternion-norm mode at -2 k_norm
    (norm,) = [p for p in poles if p.group == "norm"]
    assert norm.value == pytest.approx(-2.0 * hover.cl.plant.plant_params.k_norm, abs=1e-5)
    # altitude: z'' = -k_p z - (k_p + k_v) z'  (linearized eq 16, T along e3 at hover)
    z = sorted(p.re for p in poles if p.axis == "z")
    expect = sorted(np.roots([1.0, PRM.k_p + PRM.k_v, PRM.k_p]).real)
    np.testing.assert_allclose(z, expect, rtol=1e-6)
    # the loop model (12 minimal states) + the dropped norm pole = ct.linearize's poles
    lam_model = np.concatenate([hover.model.closed_loop_poles(), [hover.model.norm_pole]])
    assert _match(hover.poles_array(), lam_model) < 1e-5


# ------------------------------------------------------------------------------------------
# Loop breaking
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("channel", an.INPUT_CHANNELS + an.OUTPUT_CHANNELS)
def test_closing_each_broken_loop_gives_closed_loop_poles(hover, channel):
    f = an.input_loop if channel in an.INPUT_CHANNELS else an.output_loop
    L = f(hover.model, channel)
    cl_poles = ct.feedback(L, 1).poles()
    ref = [p.value for p in hover.poles if p.group != "norm"]  # from ct.linearize
    assert _match(cl_poles, ref) < 1e-5
    # sampled loop: same break, compared with an independent ZOH (matrix exponential)
    Ld = f(hover.sampled.model, channel)
    m = hover.model
    n, k = m.B.shape
    E = scipy.linalg.expm(np.block([[m.A, m.B], [np.zeros((k, n + k))]]) * 0.01)
    Acl_d = E[:n, :n] + E[:n, n:] @ m.K @ m.C
    assert _match(ct.feedback(Ld, 1).poles(), np.linalg.eigvals(Acl_d)) < 1e-8


def test_multiloop_disk_margins(hover):
    # at hover the input loops decouple (T <-> z, tau_x <-> y, tau_y <-> x, tau_z <-> yaw)
    Lin = an.input_loop_mimo(hover.model)
    assert sorted(map(sorted, an.loop_components(Lin))) == [[0], [1], [2], [3]]
    siso = min(m.disk.alpha for k, m in hover.margins.items() if k in an.INPUT_CHANNELS)
    assert hover.multiloop["input"].alpha == pytest.approx(siso, rel=1e-6)
    # output: four coupled groups (x axis, y axis, z, yaw); simultaneous perturbations of a
    # group can only be worse than any single channel
    Lout = an.output_loop_mimo(hover.model)
    comps = sorted(map(sorted, an.loop_components(Lout)))
    assert comps == [[0, 3, 7, 10], [1, 4, 6, 9], [2, 5], [8, 11]]
    siso_out = min(m.disk.alpha for k, m in hover.margins.items() if k in an.OUTPUT_CHANNELS)
    assert 0.0 < hover.multiloop["output"].alpha < siso_out
    # a small irreducible block checked against the mu bound: the (z, v_z) pair is 2x2 and
    # its disk margin (alpha) equals 1 / max_w mu(S - I/2) <= 1 / max rho(S - I/2)
    sub = Lout[[2, 5], [2, 5]]
    w = np.geomspace(1e-2, 1e3, 300)
    rho = []
    for wk in w:
        G = (np.asarray(sub.C) @ np.linalg.solve(1j * wk * np.eye(sub.nstates)
                                                  - np.asarray(sub.A), np.asarray(sub.B)))
        S = np.linalg.inv(np.eye(2) + G)
        rho.append(np.max(np.abs(np.linalg.eigvals(S - 0.5 * np.eye(2)))))
    alpha_sub = an.multiloop_disk_margin(sub).alpha
    assert alpha_sub <= 1.0 / max(rho) * (1 + 1e-6)


def test_multiloop_grouping_at_yaw_and_climb():
    """At yaw 0.7 rad and 0.5 m/s climb the inertial x/y output loops couple into one group.

    Input loops stay decoupled (body-axis torques, yaw-rotation symmetry), and the split
    multi-loop input margin equals slycot's mu bound on the unsplit 4 x 4 loop.
    """
    cl = an.hover_closed_loop((1.0, -2.0, 3.0), 0.7, 0.5)
    model = an.loop_model(cl, an.trim_hover(cl))
    Lout = an.output_loop_mimo(model)
    comps = sorted(map(sorted, an.loop_components(Lout)))
    assert comps == [[0, 1, 3, 4, 6, 7, 9, 10], [2, 5], [8, 11]]
    # the x/y coupling is physical, not round-off: |L(p[0] <- p[1])| is O(1) relative
    G = np.abs(_freqresp_mimo(Lout, np.array([0.5])))[0]
    assert G[0, 1] > 1e-2 * G.max() and G[1, 0] > 1e-2 * G.max()
    Lin = an.input_loop_mimo(model)
    assert len(an.loop_components(Lin)) == 4
    w = an.DEFAULT_OMEGA
    full = np.min(ct.disk_margins(Lin, w, skew=0.0, returnall=True)[0])
    assert an.multiloop_disk_margin(Lin).alpha == pytest.approx(full, rel=1e-5)


def test_bad_dt_rejected_before_the_analysis():
    for dt in (-0.01, 0.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="dt must be finite and > 0"):
            an.analyze_hover(POS, dt=dt)
    with pytest.raises(ValueError, match="computation_delay"):
        an.analyze_hover(POS, computation_delay=2)


# ------------------------------------------------------------------------------------------
# Margins against an independent frequency response
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sampled", [False, True])
@pytest.mark.parametrize("channel", ["T", "tau[0]", "tau[2]", "p[0]", "theta[1]", "w[0]"])
def test_margins_match_numpy_frequency_response(hover, channel, sampled):
    """Crossings, PM, GM, delay and disk margins vs numpy FR + bisection.

    Tolerances: crossover frequencies 1e-6 relative, PM 1e-4 deg, GM 1e-4 dB, delay
    margin 1e-6 relative, disk alpha 1e-4 relative (grid + local refinement on both sides).
    """
    model = hover.sampled.model if sampled else hover.model
    margins = hover.sampled.margins if sampled else hover.margins
    f = an.input_loop if channel in an.INPUT_CHANNELS else an.output_loop
    L = f(model, channel)
    m = margins[channel]
    gains, phases = _numpy_crossings(L)
    assert len(gains) == len(m.gain_crossovers) >= 1
    for (wc, pm), g in zip(sorted(gains), m.gain_crossovers):
        assert g["omega"] == pytest.approx(wc, rel=1e-6)
        assert g["pm_deg"] == pytest.approx(pm, abs=1e-4)
        assert g["delay_margin_s"] == pytest.approx(math.radians(pm % 360) / wc, rel=1e-6)
    assert len(phases) == len(m.phase_crossovers)
    for (wp, gm), p in zip(sorted(phases), m.phase_crossovers):
        assert p["omega"] == pytest.approx(wp, rel=1e-6)
        assert p["gm_db"] == pytest.approx(gm, abs=1e-4)
    if phases:
        assert m.gm_db == pytest.approx(min((g for _, g in phases), key=abs), abs=1e-4)
    else:
        assert m.gm_db == math.inf
    pm_sel = min((pm for _, pm in gains), key=lambda p: (abs(p), -p))
    assert m.pm_deg == pytest.approx(pm_sel, abs=1e-4)
    dm = min(math.radians(pm % 360) / wc for wc, pm in gains)
    assert m.delay_margin_s == pytest.approx(dm, rel=1e-6)
    assert m.disk.alpha == pytest.approx(_numpy_disk_alpha(L), rel=1e-4)
    a = m.disk.alpha
    assert m.disk_pm_deg == pytest.approx(math.degrees(2 * math.atan(a / 2)), rel=1e-6)
    if a < 2:
        assert m.disk_gm_db == pytest.approx(20 * math.log10((1 + a / 2) / (1 - a / 2)),
                                             rel=1e-6)


@pytest.mark.parametrize("channel", ["T", "tau[0]", "tau[1]", "tau[2]", "w[0]"])
def test_delay_margin_brackets_instability(hover, channel):
    """A delay 3 % below DM keeps the loop stable, 3 % above destabilises (Pade order 12)."""
    f = an.input_loop if channel in an.INPUT_CHANNELS else an.output_loop
    L = f(hover.model, channel)
    m = hover.margins[channel]
    dm, wc = m.delay_margin_s, m.delay_margin_omega
    k = [g["omega"] for g in m.gain_crossovers].index(wc)
    assert dm == pytest.approx(math.radians(m.gain_crossovers[k]["pm_deg"] % 360) / wc,
                               rel=1e-12)

    def stable(tau):
        num, den = ct.pade(tau, 12)
        return bool(np.all(ct.feedback(L * ct.tf(num, den), 1).poles().real < 0))

    assert stable(0.97 * dm)
    assert not stable(1.03 * dm)


@pytest.mark.parametrize("channel", ["tau[0]", "tau[2]", "T"])
def test_sampled_delay_margin_in_samples(hover, channel):
    """Whole-sample delays z^-k on the sampled loop: stable below DM, unstable above."""
    Ld = an.input_loop(hover.sampled.model, channel)
    n_dm = hover.sampled.margins[channel].delay_margin_samples
    lo, hi = math.floor(n_dm), math.ceil(n_dm)
    assert lo < n_dm - 0.05 and hi > n_dm + 0.05  # not too close to a whole sample

    def stable(k):
        delay = ct.tf([1.0], [1.0] + [0.0] * k, dt=Ld.dt)
        return bool(np.all(np.abs(ct.feedback(Ld * delay, 1).poles()) < 1.0))

    assert stable(lo)
    assert not stable(hi)


def _first_unstable_gain(L, k_end, n=400):
    """Smallest gain factor between 1 and ``k_end`` that destabilises ``feedback(k L, 1)``.

    Closed-loop eigenvalues of ``A - k B C`` (D = 0), scanned on a log grid and bisected;
    None if the loop stays stable up to ``k_end``.
    """
    A, B, C = (np.asarray(M, float) for M in (L.A, L.B, L.C))
    assert np.all(np.asarray(L.D) == 0)

    def unstable(k):
        lam = np.linalg.eigvals(A - k * B @ C)
        return bool(np.any(np.abs(lam) >= 1.0)) if L.dt else bool(np.any(lam.real >= 0.0))

    ks = np.geomspace(1.0, k_end, n)
    assert not unstable(ks[0])
    for a, b in itertools.pairwise(ks):
        if unstable(b):
            for _ in range(60):
                m = math.sqrt(a * b)
                a, b = (a, m) if unstable(m) else (m, b)
            return math.sqrt(a * b)
    return None


@pytest.mark.parametrize("sampled", [False, True])
def test_gain_margins_match_brute_force_gain_scaling(hover, sampled):
    """gm_up/gm_down = the smallest gain increase/decrease that destabilises (eigenvalues).

    Covers the discrete phase crossover at the Nyquist frequency (z = -1), which the w-plane
    crossings alone miss (sampled T and tau loops: GM +27 / +14 dB, not inf). Tolerance
    1e-6 dB; inf when the loop stays stable over a factor 1e4 (80 dB) either way.
    """
    model = hover.sampled.model if sampled else hover.model
    margins = hover.sampled.margins if sampled else hover.margins
    for ch in an.INPUT_CHANNELS + an.OUTPUT_CHANNELS:
        f = an.input_loop if ch in an.INPUT_CHANNELS else an.output_loop
        L = f(model, ch)
        m = margins[ch]
        up, down = _first_unstable_gain(L, 1e4), _first_unstable_gain(L, 1e-4)
        if up is None:
            assert m.gm_up_db > 80.0, ch
        else:
            assert m.gm_up_db == pytest.approx(20 * math.log10(up), abs=1e-6), ch
        if down is None:
            assert m.gm_down_db < -80.0, ch
        else:
            assert m.gm_down_db == pytest.approx(20 * math.log10(down), abs=1e-6), ch
    if sampled:  # the Nyquist crossing is what limits the torque loops at 100 Hz
        m = margins["tau[0]"]
        assert m.phase_crossovers[-1]["omega"] == pytest.approx(math.pi / 0.01, rel=1e-12)
        assert math.isfinite(margins["T"].gm_up_db)


def _sampled_input_delay_rho(model, i, tau, dt=0.01):
    """Spectral radius of the sampled-data loop with an extra continuous delay ``tau`` on
    plant input ``i`` (after the ZOH): ``tau = d dt + e`` splits each sample's input into
    ``u[k-d-1]`` on ``[0, e)`` and ``u[k-d]`` on ``[e, dt)`` (matrix exponentials)."""
    A, B, C, K = model.A, model.B, model.C, model.K
    n = A.shape[0]

    def phi_gamma(t, b):
        M = np.zeros((n + b.shape[1],) * 2)
        M[:n, :n], M[:n, n:] = A, b
        E = scipy.linalg.expm(M * t)
        return E[:n, :n], E[:n, n:]

    d = math.floor(tau / dt + 1e-12)
    e = tau - d * dt
    others = [k for k in range(B.shape[1]) if k != i]
    Phi, G = phi_gamma(dt, B)
    P1, G0 = phi_gamma(dt - e, B[:, [i]])
    G1 = P1 @ phi_gamma(e, B[:, [i]])[1]
    Kx = K @ C
    N = n + d + 1  # registers u_i[k-1] ... u_i[k-d-1]
    Acl = np.zeros((N, N))
    Acl[:n, :n] = Phi + G[:, others] @ Kx[others]
    if d == 0:
        Acl[:n, :n] += G0 @ Kx[[i]]
    else:
        Acl[:n, n + d - 1] += G0[:, 0]
    Acl[:n, n + d] += G1[:, 0]
    Acl[n, :n] = Kx[i]
    for r in range(1, d + 1):
        Acl[n + r, n + r - 1] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


@pytest.mark.parametrize("channel", ["T", "tau[0]", "tau[2]"])
def test_sampled_delay_margin_vs_fractional_delay_brute_force(hover, channel):
    """The discrete DM (s) vs the exact sampled-data loop with a continuous input delay.

    Phase-based DM is exact for whole samples only; with a fractional delay inside the ZOH
    interval the exact destabilising delay is found by bisection on the spectral radius.
    Measured at hover: T 0.03 %, tau[0] 0.7 %, tau[2] 0.4 % apart; tolerance 1.5 %.
    """
    i = an.INPUT_CHANNELS.index(channel)
    dm = hover.sampled.margins[channel].delay_margin_s
    lo, hi = 0.9 * dm, 1.1 * dm
    assert _sampled_input_delay_rho(hover.model, i, lo) < 1.0
    assert _sampled_input_delay_rho(hover.model, i, hi) > 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _sampled_input_delay_rho(hover.model, i, mid) < 1.0 else (lo, mid)
    assert dm == pytest.approx(lo, rel=0.015)


def test_sampling_costs_phase_like_half_a_sample(hover):
    """ZOH at dt: about w_c dt / 2 of extra lag at the torque crossovers, DM drops ~dt/2."""
    for ch in ("tau[0]", "tau[1]", "tau[2]"):
        c, d = hover.margins[ch], hover.sampled.margins[ch]
        lag = math.degrees(d.wgc * 0.01 / 2)
        assert c.pm_deg - d.pm_deg == pytest.approx(lag, rel=0.1)
        assert c.delay_margin_s - d.delay_margin_s == pytest.approx(0.005, rel=0.15)


def test_wplane_is_exact(hover):
    Ld = an.input_loop(hover.sampled.model, "tau[0]")
    Lw = an.wplane(Ld)
    w = np.geomspace(0.1, 300, 50)
    ww = (2 / 0.01) * np.tan(w * 0.01 / 2)
    np.testing.assert_allclose(_fresp(Lw, ww), _fresp(Ld, w), rtol=1e-9)
    np.testing.assert_allclose(an.unwarp(ww, 0.01), w, rtol=1e-12)


# ------------------------------------------------------------------------------------------
# Sweeps and CLI
# ------------------------------------------------------------------------------------------


def test_sweep_small_grid_marks_missing_trim():
    pts = an.sweep("mass_ratio", [0.8, 1.05], sampled=False)
    assert [p.ok for p in pts] == [False, True]
    assert "no hover equilibrium" in pts[0].error
    dz = PRM.M_p * math.atanh(PRM.g * (1 - 1.05) / PRM.M_p) / PRM.k_p
    assert pts[1].position_offset_z == pytest.approx(dz, abs=1e-9)
    pts = an.sweep("k_theta", [50.0], sampled=False)
    res = an.analyze_hover(POS, params=PRM.replace(k_theta=50.0), sampled=False,
                           outputs=False, multiloop=False)
    assert pts[0].margins["tau[0]"]["pm_deg"] == pytest.approx(res.margins["tau[0]"].pm_deg)


def _strict(s):
    def bad(c):
        raise ValueError(f"non-strict JSON constant {c}")

    return json.loads(s, parse_constant=bad)


def test_cli_writes_report(tmp_path, hover):
    out = tmp_path / "lin"
    assert main(["linearize", "--out", str(out)]) == 0
    d = _strict((out / "report.json").read_text())
    for key in ("trim", "poles", "margins", "pole_table", "margins_sampled",
                "multiloop_disk_margins"):
        assert key in d
    assert d["trim"]["residual"] < 1e-9
    poles = np.array([complex(re, im) for re, im in d["poles"]])
    A_ind = _jacobian(_rhs(hover.cl), hover.trim.states)
    assert _match(poles, np.linalg.eigvals(A_ind)) < 1e-5
    assert set(d["margins"]) == set(an.INPUT_CHANNELS + an.OUTPUT_CHANNELS)
    for m in d["margins"].values():
        for k in ("gm_db", "pm_deg", "disk_gm_db", "disk_pm_deg", "delay_margin_s"):
            assert k in m
        assert m["delay_margin_s"] > 0
    assert d["margins"]["T"]["gm_db"] is None  # no finite gain margin: JSON null, not inf
    md = (out / "report.md").read_text()
    assert "quaternion-norm mode" in md and "sampled, ZOH dt = 0.01 s" in md
    pngs = {p.name for p in out.glob("*.png")}
    expected = {f"bode_{c.replace('[', '').replace(']', '')}.png"
                for c in an.INPUT_CHANNELS + an.OUTPUT_CHANNELS}
    expected |= {"nyquist_input.png", "nyquist_output.png", "disk_margins.png", "poles.png"}
    assert expected <= pngs
    for p in expected:
        assert (out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_errors(tmp_path, capsys):
    assert main(["linearize", "--out", str(tmp_path / "a"), "--dt", "-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--dt" in err and len(err.splitlines()) == 1
    assert main(["linearize", "--out", str(tmp_path / "b"), "--plant-mass-ratio", "1.3"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no hover equilibrium" in err and len(err.splitlines()) == 1
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # an existing path is refused before any work unless --overwrite is given ...
    rc = main(["linearize", "--out", str(blocker), "--continuous-only", "--no-figures"])
    assert rc == 2 and "pass --overwrite" in capsys.readouterr().err
    # ... and a file that mrpquad did not write is not replaced even with it: exit 2, the
    # file untouched, no staging folder left behind
    rc = main(["linearize", "--out", str(blocker), "--continuous-only", "--no-figures",
               "--overwrite"])
    assert rc == 2
    assert "is not an FMU or SSP package generated by mrpquad" in capsys.readouterr().err
    assert blocker.read_text() == "x"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["file"]


@pytest.mark.slow
def test_full_sweeps(tmp_path):
    """Default grids: trim exists exactly inside |m_p/m_c - 1| < M_p/g; margins finite."""
    sw = an.sensitivity_sweeps()
    band = PRM.M_p / PRM.g
    for p in sw["mass_ratio"]:
        assert p.ok == (abs(p.value - 1.0) < band), p.value
    for name in ("inertia_ratio", "k_theta", "k_omega"):
        for p in sw[name]:
            assert p.ok
            assert all(m["closed_loop_stable"] for m in p.margins.values())
            assert p.dominant_pole[0] < 0
    # torque-loop crossover rises with k_theta, so the delay margin shrinks
    dms = [p.margins["tau[0]"]["delay_margin_s"] for p in sw["k_theta"]]
    assert dms[-1] < dms[0]
    out = tmp_path / "sw"
    assert main(["linearize", "--out", str(out), "--sweeps", "--sweep-points", "3"]) == 0
    d = _strict((out / "report.json").read_text())
    assert set(d["sweeps"]) == {"mass_ratio", "inertia_ratio", "k_theta", "k_omega"}
    assert (out / "sweep_mass_ratio.png").exists()
