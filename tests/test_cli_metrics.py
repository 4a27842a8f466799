"""Tests of mrpquad_ctrl.metrics (on synthetic arcs with hand-computed answers), the scenarios
registry, the plots and the ``mrpquad simulate`` command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrpquad_ctrl.cli import main
from mrpquad_ctrl.law import LAW_SLICE, N_LAW_OUT
from mrpquad_ctrl.metrics import METRIC_KEYS, heading, rms, settle_time, tracking_metrics
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.plots import fig2_errors
from mrpquad_ctrl.scenarios import (
    PAPER_INITIAL_STATE,
    SCENARIOS,
    get_scenario,
    paper_scenario,
)
from mrpquad_ctrl.signals import N_REF, N_STATE, REF_SLICE, STATE_SLICE
from mrpquad_ctrl.simulate import JumpEvent, SimResult
from mrpquad_ctrl.trajectory import PaperTrajectory

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- synthetic arcs
def _yaw_quat(yaw, roll=0.0):
    yaw = np.atleast_1d(yaw)
    roll = np.broadcast_to(roll, yaw.shape)
    eul = np.column_stack([yaw, np.zeros_like(yaw), roll])
    return Rotation.from_euler("ZYX", eul).as_quat(scalar_first=True)


def _arc(t, p_err=None, yaw=None, yaw_ref=None, j=None, roll=0.0, **diag) -> SimResult:
    """A SimResult with chosen diagnostics (columns not given are zero / identity)."""
    t = np.asarray(t, dtype=float)
    n = t.size
    x = np.zeros((n, N_STATE))
    ref = np.zeros((n, N_REF))
    law = np.zeros((n, N_LAW_OUT))
    x[:, STATE_SLICE["q"]] = _yaw_quat(np.zeros(n) if yaw is None else yaw, roll)
    ref[:, REF_SLICE["qr"]] = _yaw_quat(np.zeros(n) if yaw_ref is None else yaw_ref)
    if p_err is not None:
        law[:, LAW_SLICE["p_err"].start] = p_err
    for name, val in diag.items():
        sl = LAW_SLICE[name]
        law[:, sl] = np.asarray(val, dtype=float).reshape(n, -1)
    jj = np.zeros(n, dtype=int) if j is None else np.asarray(j)
    return SimResult("continuous", t, jj, x, np.ones(n), ref, law)


def test_exponential_error_settle_time_and_rms():
    t = np.linspace(0.0, 20.0, 20001)
    m = tracking_metrics(_arc(t, p_err=np.exp(-t)))
    assert m["settle_time_5cm"] == pytest.approx(math.log(20.0), abs=1e-6)
    # RMS = sqrt( int_0^20 e^{-2t} dt / 20 )
    assert m["rms_pos_err"] == pytest.approx(math.sqrt((1 - math.exp(-40)) / 2 / 20), rel=1e-6)
    # RMS after 10 s = sqrt( int_10^20 e^{-2t} dt / 10 )
    late = math.sqrt((math.exp(-20) - math.exp(-40)) / 2 / 10)
    assert m["rms_pos_err_after_10s"] == pytest.approx(late, rel=1e-5)
    assert m["final_pos_err"] == pytest.approx(math.exp(-20), rel=1e-12)
    assert m["n_jumps"] == 0
    assert list(m) == list(METRIC_KEYS)
    json.dumps(m, allow_nan=False)
    for k, v in m.items():
        assert v is None or type(v) in (float, int, str), (k, type(v))


def test_rms_after_interpolates_the_window_start():
    # e^2 = t on [0, 4]: int_1.5^4 t dt / 2.5 = (16 - 2.25) / 2 / 2.5 = 2.75 (trapezoid exact)
    t = np.linspace(0.0, 4.0, 5)
    assert rms(t, np.sqrt(t), after=1.5) == pytest.approx(math.sqrt(2.75), rel=1e-12)
    assert rms(t, np.sqrt(t), after=4.0) is None


def test_settle_edge_cases_are_null_not_nan():
    t = np.linspace(0.0, 5.0, 51)
    assert settle_time(t, np.full(51, 0.01), 0.05) == 0.0
    never = tracking_metrics(_arc(t, p_err=np.full(51, 0.1)))
    assert never["settle_time_5cm"] is None
    assert never["rms_pos_err_after_10s"] is None  # 5 s run
    assert never["sat_p_active_until"] is None
    assert "NaN" not in json.dumps(never, allow_nan=False)
    # other tolerance / window -> other key names
    m = tracking_metrics(_arc(t, p_err=np.exp(-t)), settle_tol=0.1, after=2.0)
    assert m["settle_time_10cm"] == pytest.approx(math.log(10.0), abs=2e-3)
    assert m["rms_pos_err_after_2s"] is not None


def test_extremes_and_saturation_activity():
    t = np.linspace(0.0, 3.0, 3001)
    T = 4.0 + np.sin(t)
    tau = np.column_stack([np.zeros_like(t), 3 * np.exp(-t), 4 * np.exp(-t)])  # |tau| = 5e^-t
    sat = np.column_stack([np.zeros_like(t), -np.exp(-t), np.zeros_like(t)])
    theta = np.column_stack([np.zeros_like(t), np.zeros_like(t), 0.4 * np.exp(-t)])
    m = tracking_metrics(_arc(t, T=T, tau=tau, sat_p=sat, theta_err=theta))
    assert m["thrust_min"] == pytest.approx(4.0)
    assert m["thrust_max"] == pytest.approx(4.0 + math.sin(t[np.argmax(T)]))
    assert m["max_tau"] == pytest.approx(5.0)
    assert m["max_theta_err"] == pytest.approx(0.4)
    assert m["final_theta_err"] == pytest.approx(0.4 * math.exp(-3.0))
    # |sigma_p| > 0.9 M_p while e^-t > 0.9, i.e. t < ln(1/0.9) = 0.10536 -> last grid row 0.105
    assert m["sat_p_active_until"] == pytest.approx(0.105)
    # a larger M_p lowers the threshold past the start of the run
    m2 = tracking_metrics(_arc(t, sat_p=sat), params=ControllerParams(M_p=1.2))
    assert m2["sat_p_active_until"] is None


@pytest.mark.parametrize("turn, expected", [
    (0.5 * math.pi, 0.5 * math.pi),     # short way 3pi/2 -> 2pi (= reference 0)
    (-1.5 * math.pi, -1.5 * math.pi),   # long way 3pi/2 -> 0
    (2.0 * math.pi, 2.0 * math.pi),     # a full extra turn is not folded away by unwrap
])
def test_net_yaw_rotation_of_a_yaw_ramp(turn, expected):
    t = np.linspace(0.0, 10.0, 1001)
    yaw_ref = 2 * math.pi / 90 * t  # the paper's reference yaw ramp is subtracted
    yaw = 1.5 * math.pi + yaw_ref + turn * t / 10.0
    m = tracking_metrics(_arc(t, yaw=yaw, yaw_ref=yaw_ref))
    assert m["net_yaw_rotation"] == pytest.approx(expected, abs=1e-9)


def test_heading_is_the_projected_body_x_axis():
    # a roll about the body x axis leaves the heading of body x unchanged
    yaw = np.linspace(-3.0, 3.0, 7)
    assert np.allclose(heading(_yaw_quat(yaw, roll=0.7)), yaw)
    t = np.linspace(0.0, 1.0, 101)
    m = tracking_metrics(_arc(t, yaw=np.pi * t, roll=1.0))
    assert m["net_yaw_rotation"] == pytest.approx(math.pi, abs=1e-9)


def test_one_jump_and_V2_along_flows():
    # flow on [0, 1] with j = 0, a jump at t = 1 (two rows, equal t), flow on [1, 2] with j = 1
    t1 = np.linspace(0.0, 1.0, 11)
    t2 = np.linspace(1.0, 2.0, 11)
    t = np.concatenate([t1, t2])
    j = np.concatenate([np.zeros(11, int), np.ones(11, int)])
    V2 = np.concatenate([np.exp(-t1), 5.0 + np.exp(-t2)])  # rises by 5 at the jump only
    V2[15] += 0.3  # one flow increase of V2[15] - V2[14] = 0.3 + e^-1.4 - e^-1.3
    e = np.concatenate([np.exp(-t1), np.exp(-t2)])
    res = _arc(t, p_err=e, j=j, V2=V2)
    res.jumps.append(JumpEvent(1.0, 1, 1, -1, 1.06, 0.0, 5.0, 0.0, 0.0))
    m = tracking_metrics(res)
    assert m["n_jumps"] == 1
    assert m["max_V2_increase_along_flows"] == pytest.approx(
        0.3 + math.exp(-1.4) - math.exp(-1.3), rel=1e-12)
    # the duplicate jump row adds no area: same RMS as the same signal without it
    assert m["rms_pos_err"] == pytest.approx(rms(np.delete(t, 11), np.delete(e, 11)), rel=1e-12)


def test_fig2_draws_jumps_and_two_runs(tmp_path):
    t = np.linspace(0.0, 2.0, 21)
    res = _arc(t, p_err=np.exp(-t), j=(t >= 1.0).astype(int),
               theta_err=np.column_stack([np.exp(-t), 0 * t, 0 * t]))
    res.jumps.append(JumpEvent(1.0, 1, 1, -1, 1.06, 0.0, 0.0, 0.0, 0.0))
    out = fig2_errors(res, tmp_path / "sub" / "f2.png", res_sampled=res, zoom=1.0)
    assert out.read_bytes()[:8] == PNG_MAGIC


# --------------------------------------------------------------------------- scenarios
def test_scenarios_registry():
    traj, prm, x0, tf = paper_scenario()
    assert isinstance(traj, PaperTrajectory) and tf == 60.0
    assert prm.to_dict() == ControllerParams().to_dict()
    assert np.allclose(x0[:6], 0.0) and np.allclose(x0[10:], 0.0)
    assert heading(x0[None, 6:10])[0] == pytest.approx(1.5 * math.pi - 2 * math.pi)
    assert not PAPER_INITIAL_STATE.flags.writeable
    assert {"paper", "hover", "figure8"} <= set(SCENARIOS)
    hov = get_scenario("hover")
    assert np.allclose(hov.x0[:3], (1.0, -1.0, 0.5))
    assert np.allclose(hov.trajectory.sample(0.0)[:3], (0.0, 0.0, 1.0))
    assert heading(hov.x0[None, 6:10])[0] == pytest.approx(0.5 * math.pi)
    with pytest.raises(ValueError, match="paper.*hover.*figure8"):
        get_scenario("nope")


# --------------------------------------------------------------------------- CLI
def test_cli_simulate_short_run(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "paper", "--out", str(out), "--t-final", "3"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    for name in ("fig1.png", "fig2.png", "fig3.png"):
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000
    rep = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    for block in ("continuous", "sampled"):
        assert set(METRIC_KEYS) <= set(rep[block]), block
        assert rep[block]["termination"] == "t_final"
        assert rep[block]["rms_pos_err_after_10s"] is None  # 3 s run
        assert rep[block]["net_yaw_rotation"] == pytest.approx(0.5 * math.pi, abs=0.05)
    sc = rep["scenario"]
    assert sc["name"] == "paper" and sc["t_final"] == 3.0 and sc["dt"] == 0.01
    assert "PaperTrajectory" in sc["trajectory"]
    assert sc["params"]["k_p"] == 6.0 and sc["params"]["delta"] == 0.06
    ini = sc["initial_state"]
    assert "yaw 3π/2" in ini["description"] and "only the initial yaw" in ini["description"]
    assert ini["p"] == [0.0, 0.0, 0.0] and len(ini["q"]) == 4
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",")[:4] == ["t", "j", "h", "p_x"] and "theta_err_norm" in lines[0]
    assert len(lines) == 1 + 301
    assert "continuous" in cap.out and "sampled" in cap.out and "rms_pos_err" in cap.out


def test_cli_simulate_flies_a_library_scenario_from_compares_start(tmp_path, capsys):
    """``simulate --scenario upside_down`` (a campaign scenario) flies run 0 of seed 0 of the
    library's start distribution: the start ``compare --seed 0`` flies."""
    from mrpquad_ctrl.scenarios import draw_initial_states, get_scenario

    out = tmp_path / "ud"
    rc = main(["-q", "simulate", "--scenario", "upside_down", "--out", str(out),
               "--t-final", "1", "--no-continuous"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "continuous hybrid run: skipped" in cap.out and "run run" not in cap.out
    rep = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    sc = get_scenario("upside_down")
    x0 = draw_initial_states(sc, np.random.SeedSequence(0).spawn(3))[0][0]
    ini = rep["scenario"]["initial_state"]
    np.testing.assert_array_equal(np.r_[ini["p"], ini["v"], ini["q"], ini["w"]], x0)
    assert rep["scenario"]["name"] == "upside_down" and rep["scenario"]["t_final"] == 1.0


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--scenario", "nope", "--out", "X"], "unknown scenario"),
    (["simulate", "--scenario", "paper"], "--out DIR is required"),
    (["simulate", "--out", "X", "--dt", "-0.01"], "--dt"),
    (["simulate", "--out", "X", "--t-final", "nan"], "--t-final"),
    (["simulate", "--out", "X", "--dt", "abc"], "invalid float"),
    (["simulate"], "--out"),
    ([], "simulate"),
])
def test_cli_bad_input_exit_2(argv, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "X").exists()


def test_python_dash_m_entry_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mrpquad_ctrl", "simulate", "--scenario",
                           "nope", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 2
    assert "unknown scenario" in proc.stderr and "Traceback" not in proc.stderr
