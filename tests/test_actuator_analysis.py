"""Actuator-aware hover analysis (realistic plant in the loop) against simulation, and
``mrpquad tune``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mrpquad_ctrl.analysis.actuator import (
    analyze_vehicle_hover,
    controller_for,
    hover_recovery,
    sampled_verdict,
    stability_boundary,
    tau_m_sweep,
)
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.errors import ParameterError
from mrpquad_ctrl.law import active_states
from mrpquad_ctrl.params import ControllerParams

FAST = {"continuous": False, "outputs": False, "multiloop": False, "check_jacobian": False}


@pytest.mark.parametrize("vehicle, gains, stable", [
    ("ardrone2", "paper", True), ("ardrone2", "vehicle", True),
    ("crazyflie", "paper", False), ("crazyflie", "vehicle", True)])
def test_prediction_agrees_with_simulation(vehicle, gains, stable):
    res = analyze_vehicle_hover(vehicle, gains, dt=0.01, **FAST)
    prm = controller_for(vehicle, gains)
    n_c = len(active_states(prm))  # the controller's states follow the plant's 17
    assert res.trim.states.size == 17 + n_c and (n_c > 0) == (gains == "vehicle")
    np.testing.assert_allclose(res.trim.states[13:17], res.vehicle["hover_omega"], rtol=1e-9)
    if n_c:  # at the hover trim: no force estimate; the rotor model delivers m g, no torque
        z = dict(zip(active_states(prm), res.trim.states[17:]))
        assert all(abs(z[i]) < 1e-9 for i in (0, 1, 2))
        assert z[6] == pytest.approx(prm.m * prm.g, rel=1e-9)
        assert all(abs(z[i]) < 1e-9 * prm.m * prm.g for i in (7, 8, 9))
    v = sampled_verdict(res)
    assert v.stable is stable
    sim = hover_recovery(res, offset=0.05, tilt_deg=5.0, t_final=10.0, tol=0.01)
    assert sim["converged"] is stable, sim


def test_rotor_poles_and_report_fields():
    res = analyze_vehicle_hover("ardrone2", "vehicle", **FAST)
    n_c = len(active_states(controller_for("ardrone2", "vehicle")))
    assert n_c == 7  # xi (3) and the rotor model u_act (4)
    assert len(res.poles) == 17 + n_c and res.model.n_minimal == 16 and res.model.n_ctrl == n_c
    assert any(p.group == "actuator" for p in res.poles)
    # the plant-only rotor pole -1/tau_m is there before the loop is closed
    lam = np.linalg.eigvals(res.model.A)
    assert np.min(np.abs(lam + 1.0 / 0.03)) < 1e-6 * 33.3
    d = res.to_dict()
    assert d["vehicle"]["name"] == "ardrone2" and d["vehicle"]["tau_m"] == 0.03
    assert d["trim"]["state"]["omega[0]"] == pytest.approx(d["vehicle"]["hover_omega"])
    assert d["plant_params"]["actuator"]["tau_m"] == 0.03


def test_tau_m_sweep_boundary_checked_by_simulation():
    sweep = tau_m_sweep("ardrone2", [0.03, 0.05, 0.06, 0.07, 0.09], "paper")
    lo, hi = stability_boundary(sweep)
    assert (lo, hi) == (0.06, 0.07)
    for tau, expect in ((lo, True), (hi, False)):
        res = analyze_vehicle_hover("ardrone2", "paper", tau_m=tau, **FAST)
        assert hover_recovery(res)["converged"] is expect


def test_paper_preset_has_no_rotor_model():
    with pytest.raises(ParameterError, match="no rotor model"):
        analyze_vehicle_hover("paper")
    assert controller_for("crazyflie", "paper").k_p == ControllerParams().k_p
    with pytest.raises(ParameterError, match="gains"):
        controller_for("crazyflie", "best")


def test_linearize_cli_vehicle(tmp_path, capsys):
    out = tmp_path / "lin"
    rc = main(["-q", "linearize", "--vehicle", "crazyflie", "--gains", "paper", "--out",
               str(out), "--no-figures"])
    assert rc == 1  # the paper's gains on the Crazyflie: unstable sampled loop
    io = capsys.readouterr()
    # words fit the numbers: the right-half-plane poles are unstable, not "the slowest"
    cont = next(ln for ln in io.out.splitlines() if ln.startswith("continuous: "))
    assert "UNSTABLE" in cont and "growth rate" in cont and "slowest stable mode -" in cont
    assert "slowest stable mode" in cont.split("UNSTABLE")[1]
    assert "margin check: every loop fails, the closed loop being unstable" in io.err
    d = json.loads((out / "report.json").read_text())
    assert d["vehicle"]["name"] == "crazyflie" and d["vehicle"]["gains"] == "paper"
    assert len(d["linearization"]["states"]) == 17
    md = (out / "report.md").read_text()
    assert "tau_m = 0.072 s" in md and "outside the unit circle" in md
    assert main(["linearize", "--vehicle", "paper", "--out", str(tmp_path / "p")]) == 2
    assert "no rotor model" in capsys.readouterr().err
    assert main(["linearize", "--vehicle", "ardrone2", "--sweeps",
                 "--out", str(tmp_path / "s")]) == 2


def test_tune_bad_vehicle_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[body]\nmass = -1\n', encoding="utf-8")
    assert main(["tune", "--vehicle", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and not (tmp_path / "o").exists()
