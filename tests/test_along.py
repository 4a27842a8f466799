"""The sampled loop linearized along a reference (issue 18): Floquet multipliers against an
independent finite-difference monodromy of ``simulate_sampled`` itself, predictions against
simulation, frozen-time margins against the hover analysis, refusals, and the CLI."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.analysis import analyze_hover, floquet_multipliers, linearize_along
from mrpquad_ctrl.analysis.actuator import controller_for, vehicle_plant
from mrpquad_ctrl.analysis.along_margins import margins_along
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.errors import OrbitError
from mrpquad_ctrl.hybrid import HybridController, HybridMemory
from mrpquad_ctrl.law import N_Z
from mrpquad_ctrl.trajectory import FigureEight, Hover, PaperTrajectory
from mrpquad_models import quadrotor_iosys

#: A circle of 1 m at 0.25 Hz (period 4 s = 400 samples): short enough to difference.
CIRCLE = {"radius": 1.0, "f": 0.25, "z_amp": 0.0, "yaw_rate": 0.0}


def _rotvec(q_base, q):
    """Body rotation vector of ``q`` against ``q_base`` (scipy, scalar first)."""
    rb = Rotation.from_quat(q_base, scalar_first=True)
    return (rb.inv() * Rotation.from_quat(q, scalar_first=True)).as_rotvec()


def _perturb(x, d):
    y = x.copy()
    y[0:6] += d[0:6]
    r = Rotation.from_quat(x[6:10], scalar_first=True) * Rotation.from_rotvec(d[6:9])
    y[6:10] = r.as_quat(scalar_first=True) * np.linalg.norm(x[6:10])
    if y[6:10] @ x[6:10] < 0:
        y[6:10] *= -1
    y[10:] += d[9:]
    return y


def _fd_monodromy(cl, x0, z0, zi, h, T, dt, eps=1e-6):
    """Central differences of one period of ``simulate_sampled`` (plant state in the
    coordinates p, v, rotation vector, w, further states; the controller's active states
    through its memory): built only from the public simulator and scipy's rotations."""

    def period(x, z):
        ctrl = HybridController(cl.params, mrp_set=h)
        ctrl.memory = HybridMemory(mrp_set=h, z=tuple(z), dz=(0.0,) * N_Z, t_prev=0.0)
        res = mq.simulate_sampled(cl, x, T, dt=dt, controller=ctrl)
        assert res.completed and not res.jumps
        return res.x[-1], np.asarray(ctrl.memory.z)

    xe, ze = period(x0, z0)

    def coords(x, z):
        return np.r_[x[0:6] - xe[0:6], _rotvec(xe[6:10], x[6:10]), x[10:] - xe[10:],
                     (z - ze)[list(zi)]]

    m, nz = x0.size - 1, len(zi)
    M = np.empty((m + nz, m + nz))
    scale = np.r_[np.ones(12), np.maximum(1.0, np.abs(x0[13:])), np.maximum(
        1.0, np.abs(z0[list(zi)]))]
    for j in range(m + nz):
        cols = []
        for s in (1.0, -1.0):
            d = np.zeros(m + nz)
            d[j] = s * eps * scale[j]
            z = z0.copy()
            z[list(zi)] += d[m:]
            cols.append(coords(*period(_perturb(x0, d[:m]), z)))
        M[:, j] = (cols[0] - cols[1]) / (2.0 * eps * scale[j])
    return M


def _z_full(lin):
    z = np.zeros(N_Z)
    z[list(lin.z_index)] = lin.z[0]
    return z


def _dominant(mu, k):
    return mu[np.argsort(-np.abs(mu))][:k]


def _match(a, b):
    """Largest relative distance of the multipliers ``a`` to their nearest in ``b``."""
    return max(np.min(np.abs(b - z)) / abs(z) for z in a)


def test_floquet_equals_fd_monodromy_of_simulate_sampled_rigid():
    """Paper gains, paper body, a circle: the dominant multipliers (those above the
    differences' noise) equal the finite-difference monodromy's to 1e-6 relative."""
    circle = PaperTrajectory(**CIRCLE)
    lin = linearize_along(circle)
    assert lin.Phi.shape == (400, 12, 12) and lin.period == pytest.approx(4.0)
    cl = mq.closed_loop_iosys(circle)
    # the orbit is an orbit of simulate_sampled: it returns after a period
    back = mq.simulate_sampled(cl, lin.x[0], 4.0).x[-1]
    assert np.abs(back - lin.x[0]).max() < 1e-9
    M = _fd_monodromy(cl, lin.x[0], np.zeros(N_Z), (), lin.mrp_set, 4.0, 0.01)
    mu_fd = np.linalg.eigvals(M)
    mu = lin.multipliers()
    top = _dominant(mu, 3)
    assert np.all(np.abs(top) > 1e-3)  # well above the noise of the differences (~1e-9)
    assert _match(top, mu_fd) < 1e-6
    assert np.abs(mu).max() < 1.0
    _check_house_style(lin)


def _check_house_style(lin):
    """The figures follow the house style of mrpquad_ctrl.plots: text >= 9 pt, every axis
    label with a unit in brackets, one panel letter per panel."""
    import re

    from matplotlib.text import Text

    from mrpquad_ctrl import plots
    from mrpquad_ctrl.analysis.along_figures import (
        margins_along_figure,
        multiplier_figure,
        robust_map_figure,
    )
    from mrpquad_ctrl.analysis.robust import RobustGrid, RobustPoint

    pts = [RobustPoint({"mass_ratio": m, "inertia_ratio": i, "tau_m": None, "delay": 0.0},
                       m < 1.1, 0.99, 8.0 + i, 3.0) for m in (1.0, 1.1) for i in (0.5, 1.0)]
    grid = RobustGrid({"mass_ratio": [1.0, 1.1], "inertia_ratio": [0.5, 1.0], "tau_m": [None],
                       "delay": [0.0]}, pts, "hover", None, 0.01)
    figs = [multiplier_figure(lin), margins_along_figure(lin, margins_along(lin, points=3)),
            robust_map_figure(grid, "mass_ratio", "inertia_ratio")]
    for fig in figs:
        fig.canvas.draw()
        for t in fig.findobj(Text):
            if t.get_visible() and t.get_text().strip():
                assert t.get_fontsize() >= plots.MIN_FONT_PT, t.get_text()
        letters = []
        for ax in fig.axes:
            if ax.get_title():
                letters.append(ax.get_title()[:3])
            for lab in (ax.get_xlabel(), ax.get_ylabel()):
                if lab.strip() and ax.get_title():
                    assert re.search(r"[(\[][^)\]]+[)\]]", lab), lab
        assert len(letters) == len(set(letters))


def test_floquet_equals_fd_monodromy_with_rotors_and_controller_states():
    """The Crazyflie's realistic plant (rotor lag) with its preset gains (integral action
    xi and the lag compensation's actuator model u_act, D11, D13): 23 coordinates."""
    prm = controller_for("crazyflie", "vehicle")
    circle = PaperTrajectory(**CIRCLE, M_p=prm.M_p, M_v=prm.M_v)
    lin = linearize_along(circle, vehicle="crazyflie")
    assert len(lin.states) == 12 + 4 + len(lin.z_index) and len(lin.z_index) > 0
    cl = mq.closed_loop_iosys(circle, prm, plant=vehicle_plant("crazyflie"))
    M = _fd_monodromy(cl, lin.x[0], _z_full(lin), lin.z_index, lin.mrp_set, 4.0, 0.01)
    mu_fd = np.linalg.eigvals(M)
    top = _dominant(lin.multipliers(), 3)
    assert np.all(np.abs(top) > 1e-3)
    assert _match(top, mu_fd) < 1e-3
    assert np.abs(top).max() < 1.0


def test_predicted_instability_diverges_in_simulation():
    """The paper's gains on the Crazyflie (its mass and inertia, ideal rotors) along the
    circle: a multiplier far outside the unit circle (its per-sample root ~8), and
    simulate_sampled from 1e-12 m off the orbit leaves it growing by that factor per sample
    until it diverges."""
    prm = controller_for("crazyflie", "paper")
    circle = PaperTrajectory(**CIRCLE, M_p=prm.M_p, M_v=prm.M_v)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "does not settle": expected for an unstable loop
        lin = linearize_along(circle, prm)
    assert lin.log_multipliers()[0].real > 10.0
    assert lin.orbit_residual < 1e-8  # the unstable orbit was found all the same
    root = abs(lin.per_sample_factors()[0])
    cl = mq.closed_loop_iosys(circle, prm, plant=quadrotor_iosys(m=prm.m, J=prm.J))
    x0 = lin.x[0].copy()
    x0[0] += 1e-12
    res = mq.simulate_sampled(cl, x0, 4.0)
    assert res.termination == "diverged"
    dev = np.array([np.abs(res.x[k] - lin.x[k]).max() for k in range(13)])
    assert (dev[12] / dev[6]) ** (1 / 6) == pytest.approx(root, rel=1e-3)


def test_predicted_stability_converges_in_simulation():
    """The paper's gains on the paper body along the figure-eight: all multipliers inside
    the unit circle, and simulate_sampled from 0.2 m off the orbit returns to it, the
    deviation shrinking per period as the dominant multipliers say."""
    f8 = FigureEight()
    lin = linearize_along(f8)
    top = np.abs(_dominant(lin.multipliers(), 3))
    assert top.max() < 1.0
    cl = mq.closed_loop_iosys(f8)
    x0 = lin.x[0].copy()
    x0[0] += 0.2
    res = mq.simulate_sampled(cl, x0, 3 * 12.0)
    assert res.completed
    dev = [np.abs(res.x[k * 1200] - lin.x[0])[0:6].max() for k in (2, 3)]
    assert 0.9 * top.min() < dev[1] / dev[0] < 1.1 * top.max()


def test_frozen_margins_at_hover_equal_the_hover_analysis():
    """Along a hover reference (not periodic: over a horizon) every frozen model is the
    hover loop: its margins are the sampled margins of analyze_hover (ct.linearize + c2d)."""
    lin = linearize_along(Hover(position=(0.0, 0.0, 1.0)), t_final=0.05)
    assert lin.period is None
    ma = margins_along(lin, points=2)
    res = analyze_hover((0.0, 0.0, 1.0), 0.0, 0.0, continuous=False, outputs=False,
                        multiloop=False)
    for ch in ("T", "tau[0]", "tau[1]", "tau[2]"):
        ref = res.sampled.margins[ch]
        assert ma.disk_gm_db[ch] == pytest.approx(ref.disk_gm_db, rel=1e-6)
        assert ma.delay_margin_samples[ch] == pytest.approx(ref.delay_margin_samples, rel=1e-6)
    poles = np.sort(np.abs(res.sampled.poles_z()))
    frozen = np.sort(np.abs(np.linalg.eigvals(lin.Phi[0])))
    assert np.allclose(frozen, poles, atol=1e-7)


def test_refusals_name_what_is_allowed():
    with pytest.raises(OrbitError, match="not periodic.*figure8"):
        floquet_multipliers("hover")
    with pytest.raises(OrbitError, match=r"not a whole number of samples.*dt = T / "):
        floquet_multipliers(FigureEight(), dt=0.007)
    with pytest.raises(ValueError, match="neither a reference.*figure8.*nor a scenario"):
        floquet_multipliers("circle")
    # 175 deg from the reference and spinning further: past 180 deg |theta_err| leaves 1
    a = np.radians(175.0)
    spin = mq.initial_state(p=(0.0, 0.0, 1.0), q=(np.cos(a / 2), np.sin(a / 2), 0.0, 0.0),
                            w=(40.0, 0.0, 0.0))
    with pytest.raises(OrbitError, match="jump set"):
        linearize_along(Hover(position=(0.0, 0.0, 1.0)), t_final=1.0, x0=spin)


@pytest.mark.parametrize("argv, match", [
    (["--along", "hover"], "Floquet analysis needs a periodic reference"),
    (["--along", "circle"], "neither a reference of the registry"),
    (["--along", "paper", "--along-arg", "radius"], "--along-arg must be NAME=VALUE"),
    (["--along", "paper", "--along-arg", "wobble=1"], "has no argument(s) wobble"),
    (["--along", "figure8", "--dt", "0.007"], "not a whole number of samples"),
    (["--along", "figure8", "--sweeps"], "--sweeps belongs to the hover analysis"),
    (["--margin-points", "3"], "--margin-points belongs to the analysis along a reference"),
])
def test_cli_along_refusals(tmp_path, capsys, argv, match):
    out = tmp_path / "o"
    assert main(["linearize", *argv, "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not out.exists()


def test_cli_along(tmp_path):
    out = tmp_path / "circle"
    rc = main(["linearize", "--along", "paper", "--along-arg", "radius=1", "--along-arg",
               "f=0.25", "--along-arg", "z_amp=0", "--along-arg", "yaw_rate=0", "--out",
               str(out), "--margin-points", "3", "--save-transitions", "-q"])
    assert rc == 0
    npz = np.load(out / "transitions.npz")
    assert npz["Phi"].shape == (400, 12, 12) and list(npz["states"])[6] == "theta[0]"
    d = json.loads((out / "report.json").read_text())
    mu = np.linalg.eigvals(np.linalg.multi_dot(npz["Phi"][::-1]))  # the saved matrices
    assert np.abs(mu).max() == pytest.approx(d["floquet"]["abs"][0], rel=1e-9)
    assert d["floquet"]["stable"] is True and len(d["floquet"]["multipliers"]) == 12
    assert {"multipliers.png", "margins_along.png", "report.md", "transitions.npz"} <= {
        p.name for p in out.iterdir()}
    assert main(["linearize", "--along", "hover", "--out", str(tmp_path / "h"), "-q"]) == 2
    assert main(["linearize", "--along", "figure8", "--yaw", "1", "--out",
                 str(tmp_path / "y"), "-q"]) == 2
    assert main(["linearize", "--horizon", "1", "--out", str(tmp_path / "z"), "-q"]) == 2
    assert main(["linearize", "--along", "hover", "--horizon", "0.05", "--margin-points",
                 "1", "--no-figures", "--out", str(tmp_path / "hh"), "-q"]) == 0
    assert json.loads((tmp_path / "hh" / "report.json").read_text())["floquet"] is None


def test_robust_point_equals_the_hover_analysis_of_that_plant():
    """A grid point at hover (plant mass x 1.05, inertia x 1.2; with and without the
    one-sample delay) against analyze_hover of the same plant (ct.find_operating_point,
    ct.linearize, c2d): the same sampled spectral radius and plant-input disk margins; a mass
    error beyond the band has no equilibrium in both."""
    from mrpquad_ctrl.analysis.robust import robust_grid
    from mrpquad_ctrl.errors import TrimError
    from mrpquad_ctrl.params import ControllerParams

    prm = ControllerParams()
    grid = robust_grid(mass_ratio=1.05, inertia_ratio=1.2, delay=(0, 1), workers=1)
    for p in grid.points:
        plant = quadrotor_iosys(m=prm.m * 1.05, J=prm.J * 1.2, g=prm.g)
        ref = analyze_hover((0.0, 0.0, 1.0), 0.0, 0.0, prm, plant, continuous=False,
                            outputs=False, multiloop=False,
                            computation_delay=bool(p.values["delay"]))
        s = ref.sampled
        assert p.stable and p.radius == pytest.approx(np.abs(s.poles_z()).max(), rel=1e-7)
        gm = min(s.margins[ch].disk_gm_db for ch in ("T", "tau[0]", "tau[1]", "tau[2]"))
        assert p.disk_gm_db == pytest.approx(gm, rel=1e-6)
    far_grid = robust_grid(mass_ratio=1.2, inertia_ratio=1.0, workers=1)
    far = far_grid.points[0]
    assert not far.stable and "no equilibrium" in far.note
    assert far_grid.worst() is far and far_grid.worst_stable() is None
    with pytest.raises(TrimError):
        analyze_hover((0.0, 0.0, 1.0), 0.0, 0.0, prm, quadrotor_iosys(m=prm.m * 1.2, J=prm.J))


def test_robust_grid_parallel_equals_serial_and_cli(tmp_path):
    from mrpquad_ctrl.analysis.robust import robust_grid

    out = tmp_path / "r"
    spec = tmp_path / "grid.toml"
    spec.write_text("mass_ratio = [0.95, 1.05, 2]\ninertia_ratio = [0.8, 1.5, 2]\n")
    rc = main(["linearize", "--robust", "--robust-spec", str(spec), "--workers", "1", "--out",
               str(out), "-q"])
    assert rc == 0
    d = json.loads((out / "robust.json").read_text())
    assert d["stable_fraction"] == 1.0 and len(d["points"]) == 4
    assert d["worst"]["inertia_ratio"] == 1.5  # the heavier attitude loop is thinner
    assert (out / "robust_map.png").is_file() and (out / "robust.md").is_file()
    par = robust_grid(mass_ratio=(0.95, 1.05, 2), inertia_ratio=(0.8, 1.5, 2), workers=2)
    assert [p.to_dict() for p in par.points] == d["points"]
    assert main(["linearize", "--mass-range", "1", "2", "3", "--out", str(tmp_path / "x"),
                 "-q"]) == 2
    assert main(["linearize", "--robust", "--robust-spec", str(spec), "--mass-range", "1",
                 "2", "3", "--out", str(tmp_path / "x"), "-q"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("mass = [0.9, 1.1, 3]\n")
    assert main(["linearize", "--robust", "--robust-spec", str(bad), "--out",
                 str(tmp_path / "x"), "-q"]) == 2
    assert not (tmp_path / "x").exists()


def test_robust_grid_along_a_reference_is_the_floquet_radius_of_each_plant():
    """Along the circle: each point is the spectral radius of the multipliers of the loop
    with that plant (mass x 1.05: the orbit lies off the reference; its multipliers from
    linearize_along with the same plant)."""
    from mrpquad_ctrl.analysis.robust import robust_grid
    from mrpquad_ctrl.params import ControllerParams

    circle = PaperTrajectory(**CIRCLE)
    grid = robust_grid(mass_ratio=(1.0, 1.05, 2), inertia_ratio=1.0, trajectory=circle,
                       workers=1)
    prm = ControllerParams()
    for p in grid.points:
        plant = quadrotor_iosys(m=prm.m * p.values["mass_ratio"], J=prm.J, g=prm.g)
        mu = linearize_along(circle, plant=plant).multipliers()
        assert p.stable and p.radius == pytest.approx(np.abs(mu).max(), rel=1e-9)
    with pytest.raises(ValueError, match="computation delay is analysed at hover only"):
        robust_grid(trajectory=circle, delay=(0, 1))
    with pytest.raises(ValueError, match="needs a vehicle"):
        robust_grid(tau_m=(0.02, 0.05, 2))
