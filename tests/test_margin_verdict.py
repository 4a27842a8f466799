"""Margin verdict of ``mrpquad linearize`` and the ``lee_se3`` baseline in the same analysis.

The verdict is checked on cases whose margins are known to be thin (the Crazyflie preset's
recommended gains with its 72 ms rotor lag) and good (the paper's body and gains at the plant
input); the baseline's linearization is checked against closed forms and against a
finite-difference Jacobian of the sampled closed-loop map built here from the plant's own
right-hand side, the baseline's compiled kernel and an RK4 integration over one sample --
not through python-control or the loop models under test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mrpquad_ctrl.analysis import analyze_hover
from mrpquad_ctrl.analysis.actuator import analyze_vehicle_hover
from mrpquad_ctrl.analysis.loops import discretize_loop_model
from mrpquad_ctrl.analysis.poles import pole_summary
from mrpquad_ctrl.analysis.trim import LINEARIZABLE_CONTROLLERS
from mrpquad_ctrl.analysis.verdict import (
    DEFAULT_MIN_DELAY_SAMPLES,
    DEFAULT_MIN_DISK_GM_DB,
    DEFAULT_MIN_DISK_PM_DEG,
    MarginThresholds,
    margin_verdict,
)
from mrpquad_ctrl.baselines.lee_se3 import LeeGains
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.cli.parser import LINEARIZE_CONTROLLERS, MARGIN_DEFAULTS
from mrpquad_ctrl.errors import ParameterError
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.vehicles import load_vehicle

#: Sampled loop only, with the output loops and multi-loop margins the verdict needs.
SAMPLED = {"continuous": False, "check_jacobian": False}


#: The Crazyflie gains whose margins are thin (0.44 dB at the input): the tuning rule's for
#: its data without integral action and lag compensation (the preset's recommended gains
#: before D11 and D13; the preset now stores tuned ones).
_CF = load_vehicle("crazyflie")
THIN = ControllerParams.recommended(_CF.mass, _CF.inertia, _CF.tau_m, **_CF.drag_feedforward,
                                    k_i=0.0, tau_c=0.0)


@pytest.fixture(scope="module")
def crazyflie():
    """The Crazyflie's size and lag rules' gains without integral action and without the
    rotor-lag compensation (the recommended gains before D11 and D13, thin margins) on its
    realistic plant (72 ms rotor lag)."""
    return analyze_vehicle_hover("crazyflie", params=THIN, **SAMPLED)


@pytest.fixture(scope="module")
def paper():
    """The paper's body and gains, ideal actuators, 100 Hz."""
    return analyze_hover(**SAMPLED)


def test_parser_constants_agree_with_the_analysis():
    assert LINEARIZE_CONTROLLERS == LINEARIZABLE_CONTROLLERS
    assert MARGIN_DEFAULTS == {"min_disk_gm_db": DEFAULT_MIN_DISK_GM_DB,
                               "min_disk_pm_deg": DEFAULT_MIN_DISK_PM_DEG,
                               "min_delay_samples": DEFAULT_MIN_DELAY_SAMPLES}
    assert (DEFAULT_MIN_DISK_GM_DB, DEFAULT_MIN_DISK_PM_DEG, DEFAULT_MIN_DELAY_SAMPLES) == (
        6.0, 35.0, 2.0)


@pytest.mark.parametrize("field, value", [
    ("min_disk_gm_db", -1.0), ("min_disk_gm_db", math.nan), ("min_disk_pm_deg", 180.0),
    ("min_delay_samples", math.inf), ("min_output_disk_gm_db", -0.1), ("min_disk_gm_db", True),
    ("min_disk_pm_deg", "35")])
def test_thresholds_reject_bad_values(field, value):
    with pytest.raises(ParameterError, match=field):
        MarginThresholds(**{field: value})


def test_output_floors_default_to_the_input_ones():
    th = MarginThresholds(min_disk_gm_db=4.0, min_disk_pm_deg=25.0)
    assert th.disk_floor("output") == (4.0, 25.0)
    th = MarginThresholds(min_output_disk_gm_db=3.0)
    assert th.disk_floor("output") == (3.0, 35.0) and th.disk_floor("input") == (6.0, 35.0)
    assert th.to_dict()["min_output_disk_gm_db"] == 3.0


def test_verdict_fails_for_crazyflie_vehicle_gains(crazyflie):
    v = crazyflie.verdict
    assert v.domain == "sampled" and v.stable and not v.passed
    assert "rotor lag tau_m = 0.072 s" in v.covers and "ZOH at 0.01 s" in v.covers
    ml = {x.location: x for x in v.multiloop}
    # the numbers the verdict judges are the analysis' multi-loop disk margins
    assert ml["input"].disk_gm_db == pytest.approx(crazyflie.sampled.multiloop["input"].gm_db)
    assert ml["input"].disk_gm_db == pytest.approx(0.44, abs=0.02)
    assert ml["output"].disk_gm_db == pytest.approx(0.30, abs=0.02)
    assert not ml["input"].passed and not ml["output"].passed
    loops = {x.loop: x for x in v.loops}
    assert set(loops) == set(crazyflie.sampled.margins)
    for ch in ("tau[0]", "tau[1]"):  # roll/pitch torque: 0.44 dB, a quarter of a sample
        assert not loops[ch].passed and len(loops[ch].failures) == 2
        assert loops[ch].delay_margin_samples < 0.5
    assert loops["T"].passed and loops["p[0]"].passed
    warn = v.warnings()
    assert len(warn) == len(v.failed()) >= 4
    assert any("loop tau[0] (plant input)" in w and "< 6 dB / 35 deg" in w for w in warn)
    assert any("multi-loop disk margin at the plant output" in w for w in warn)
    d = crazyflie.to_dict()["verdict"]
    assert d["passed"] is False and d["thresholds"]["min_delay_samples"] == 2.0
    assert d["warnings"] == warn and "FAIL" in d["summary"]


def test_verdict_passes_for_the_paper_at_the_plant_input(paper):
    v = paper.verdict
    assert v.stable and v.covers == ("ZOH at 0.01 s", "ideal actuators")
    inputs = [x for x in (*v.loops, *v.multiloop) if x.location == "input"]
    assert len(inputs) == 5 and all(x.passed for x in inputs)
    ml = {x.location: x for x in v.multiloop}
    assert ml["input"].disk_gm_db == pytest.approx(10.6, abs=0.1)
    # at the plant output the paper's own gains have 3.47 dB / 22.3 deg (all outputs of an
    # axis at once): below the default 6 dB floor, the only failure
    assert [x.name() for x in v.failed()] == ["multi-loop disk margin at the plant output"]
    assert ml["output"].disk_gm_db == pytest.approx(3.47, abs=0.05)
    # judged against the paper's own output bar, everything passes; raising the floor fails
    sm = paper.sampled
    poles = sm.model.closed_loop_poles()
    kw = {"dt": 0.01, "discrete": True}
    ok = margin_verdict(sm.margins, sm.multiloop, poles, **kw, thresholds=MarginThresholds(
        min_output_disk_gm_db=3.4, min_output_disk_pm_deg=22.0))
    assert ok.passed and "PASS" in ok.summary() and ok.warnings() == []
    strict = margin_verdict(sm.margins, sm.multiloop, poles, **kw,
                            thresholds=MarginThresholds(min_delay_samples=3.0))
    assert any(x.loop == "tau[0]" and "delay margin" in x.failures[0]
               for x in strict.failed())


def test_unstable_loop_fails_as_unstable_not_as_margins():
    # the Crazyflie's thin-margin gains with one sample of computation delay: unstable
    res = analyze_vehicle_hover("crazyflie", params=THIN, computation_delay=True, **SAMPLED)
    v = res.verdict
    assert not v.stable and not v.passed and "1-sample computation delay" in v.covers
    assert all(not x.passed and "unstable" in x.failures[0] for x in (*v.loops, *v.multiloop))
    assert len(v.warnings()) == 1 and "unstable" in v.warnings()[0]
    ml = res.to_dict()["sampled"]["multiloop_disk_margins"]
    assert ml["input"]["margins_applicable"] is False and ml["input"]["gm_db"] is None
    words = pole_summary(res.sampled.poles, 0.01)
    assert "UNSTABLE" in words and "growth rate" in words and "slowest stable mode" in words
    growth = max(p.re for p in res.sampled.poles)
    assert growth > 0 and f"{growth:.4g} 1/s" in words


def test_cli_warns_and_require_margins_exits_1(tmp_path, capsys):
    out = tmp_path / "cf"
    args = ["-q", "linearize", "--vehicle", "crazyflie", "--continuous-only", "--no-figures",
            "--out", str(out)]
    assert main(args) == 0  # stable: warnings only
    io = capsys.readouterr()
    assert "margin verdict (continuous loop" in io.out and "FAIL" in io.out
    # the recommended gains (D11-D13) pass at the input and fail the output floor
    assert "warning: continuous multi-loop disk margin at the plant output" in io.err
    d = json.loads((out / "report.json").read_text())
    assert d["verdict"]["passed"] is False and d["verdict"]["domain"] == "continuous"
    md = (out / "report.md").read_text()
    assert "## Margin verdict" in md and "**FAIL**" in md and "**warning:**" in md
    assert main([*args, "--overwrite", "--require-margins"]) == 1
    assert "--require-margins" in capsys.readouterr().err
    # the same vehicle passes floors low enough for its margins (exit 0 with the flag)
    assert main([*args, "--overwrite", "--require-margins", "--min-disk-gm-db", "0",
                 "--min-disk-pm-deg", "0", "--min-delay-samples", "0"]) == 0
    d = json.loads((out / "report.json").read_text())
    assert d["verdict"]["passed"] is True and d["verdict"]["thresholds"]["min_disk_gm_db"] == 0


@pytest.mark.parametrize("opt, value", [
    ("--min-disk-gm-db", "-1"), ("--min-disk-gm-db", "nan"), ("--min-disk-pm-deg", "180"),
    ("--min-delay-samples", "inf"), ("--min-output-disk-pm-deg", "-5"),
    ("--min-output-disk-gm-db", "1e9")])
def test_cli_rejects_bad_thresholds(tmp_path, capsys, opt, value):
    out = tmp_path / "x"
    assert main(["linearize", "--out", str(out), opt, value]) == 2
    assert opt in capsys.readouterr().err and not out.exists()


def test_cli_rejects_sweeps_with_a_baseline(tmp_path, capsys):
    assert main(["linearize", "--out", str(tmp_path / "x"), "--controller", "lee_se3",
                 "--sweeps"]) == 2
    assert "--sweeps" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------
# lee_se3 in the same analysis
# ------------------------------------------------------------------------------------------


def test_lee_se3_continuous_linearization_closed_forms():
    prm = ControllerParams()
    res = analyze_hover(controller="lee_se3", sampled=False, outputs=False, multiloop=False)
    assert res.jacobian_check["max_rel_pole_error"] < 1e-5  # through the baseline's kernel
    assert res.loop_check["max_rel_pole_error_vs_linearize"] < 1e-5
    g = LeeGains.scaled(prm)
    # altitude: m z'' = -k_x z - k_v z' (thrust along e3 at hover, eq (15))
    z = np.roots([1.0, g.k_v / prm.m, g.k_x / prm.m])
    lam = res.poles_array()
    for r in z:
        assert np.min(np.abs(lam - r)) < 1e-6 * abs(r)
    # yaw: J_zz psi'' = -k_R psi - k_Omega psi' (e_R = vee(...)/2 ~ psi for a small yaw)
    y = np.roots([1.0, g.k_Omega / prm.J[2, 2], g.k_R / prm.J[2, 2]])
    for r in y:
        assert np.min(np.abs(lam - r)) < 1e-6 * abs(r)
    d = res.to_dict()
    assert d["controller"]["name"] == "lee_se3"
    assert d["controller"]["gains"]["k_x"] == pytest.approx(g.k_x)
    assert all("MRP" not in p.label and "saturated" not in p.label for p in res.poles)


def _sampled_map_jacobian(res, delay: int, substeps: int = 40) -> np.ndarray:
    """Jacobian of x[k+1] = Phi(x[k]) (ZOH, optional one-sample delay) by central
    differences: the plant's updfcn/outfcn and the baseline kernel, RK4 over one sample."""
    cl, trim = res.cl, res.trim
    plant, ctrl = cl.plant, cl.ctrl
    pp = plant.params
    r0 = cl.trajectory.sample(0.0)
    out = np.empty(ctrl.kernel_n_out)
    nu = plant.ninputs
    dt = 0.01

    def law(x):
        y = np.asarray(plant.outfcn(0.0, x, np.zeros(nu), pp), dtype=float)
        ctrl.kernel(y[:13].copy(), r0.copy(), 1.0, ctrl.kernel_params, out)
        return out[:4].copy()

    def flow(x, u4):
        u = np.zeros(nu)
        u[:4] = u4
        h = dt / substeps
        for _ in range(substeps):
            k1 = plant.updfcn(0.0, x, u, pp)
            k2 = plant.updfcn(0.0, x + 0.5 * h * k1, u, pp)
            k3 = plant.updfcn(0.0, x + 0.5 * h * k2, u, pp)
            k4 = plant.updfcn(0.0, x + h * k3, u, pp)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    n = trim.states.size
    if delay:
        def phi(z):
            return np.concatenate([flow(z[:n], z[n:]), law(z[:n])])
        z0 = np.concatenate([trim.states, trim.controls])
    else:
        def phi(z):
            return flow(z, law(z))
        z0 = trim.states
    step = 1e-6 * np.maximum(1.0, np.abs(z0))
    J = np.empty((z0.size, z0.size))
    for k in range(z0.size):
        e = np.zeros_like(z0)
        e[k] = step[k]
        J[:, k] = (phi(z0 + e) - phi(z0 - e)) / (2.0 * step[k])
    return J


@pytest.mark.parametrize("delay", [0, 1])
def test_lee_se3_sampled_poles_match_the_sampled_map(delay):
    """The sampled closed-loop poles of the analysis (ZOH, rotor lag, delay) equal the
    eigenvalues of the finite-difference Jacobian of the sampled closed-loop map."""
    res = analyze_vehicle_hover("ardrone2", controller="lee_se3", sampled=False,
                                outputs=False, multiloop=False, check_jacobian=False)
    dmod = discretize_loop_model(res.model, 0.01, delay)
    mine = np.concatenate([dmod.closed_loop_poles(), [dmod.norm_pole]])
    ref = np.linalg.eigvals(_sampled_map_jacobian(res, delay))
    assert mine.size == ref.size == 17 + 4 * delay
    for z in ref:
        assert np.min(np.abs(mine - z)) < 2e-5, (z, mine)
    for z in mine:
        assert np.min(np.abs(ref - z)) < 2e-5, (z, ref)


def test_lee_se3_cli_side_by_side(tmp_path, capsys):
    out = tmp_path / "lee"
    assert main(["-q", "linearize", "--controller", "lee_se3", "--no-figures",
                 "--out", str(out)]) == 0
    io = capsys.readouterr()
    assert io.out.startswith("controller lee_se3: k_x = ")
    assert "margin verdict (sampled loop" in io.out
    d = json.loads((out / "report.json").read_text())
    assert d["controller"]["name"] == "lee_se3" and d["verdict"] is not None
    assert "Controller **lee_se3**" in (out / "report.md").read_text()
