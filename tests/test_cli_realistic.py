"""``mrpquad simulate --plant realistic``: vehicle, gains, noise, the gain comparison, and the
rotor-usage metrics (mixer saturation share, rotor speed against its limit)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mrpquad_ctrl as mq
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.metrics import METRIC_KEYS
from mrpquad_ctrl.scenarios import PlantChoice, vehicle_gains
from mrpquad_models.realistic import RotorcraftParams, mix, mixer_saturated

ROTOR_KEYS = ("rotor_saturation_share", "rotor_saturation_share_after_2s", "max_rotor_speed",
              "rotor_speed_max")


def _report(out):
    return json.loads((out / "metrics.json").read_text(encoding="utf-8"))


def test_mixer_saturated_flags_exactly_the_commands_the_mixer_changes():
    rp = RotorcraftParams.from_vehicle("ardrone2")
    hover = rp.mass * rp.g
    cmds = np.array([[hover, 0.0, 0.0, 0.0],          # inside: delivered exactly
                     [hover, 0.05, -0.03, 0.002],     # inside
                     [4.0 * rp.f_max + 1.0, 0, 0, 0],  # collective above the limit
                     [hover, 2.0, 0.0, 0.0],          # roll torque beyond the rotors
                     [hover, 0.0, 0.0, 0.2]])         # yaw torque beyond the rotors
    sat = mixer_saturated(rp, cmds)
    assert sat.tolist() == [False, False, True, True, True]
    for row, s in zip(cmds, sat):
        f, beta, alpha = mix(rp, row[0], row[1:])
        delivered = rp.allocation @ f
        assert np.allclose(delivered, row, rtol=1e-9, atol=1e-12) == (not s)
        assert (beta < 1.0 or alpha < 1.0 or abs(delivered[0] - row[0]) > 1e-9) == s


def test_plant_choice_rejects_what_cannot_be_built():
    with pytest.raises(ValueError, match="no rotor model"):
        PlantChoice("realistic", "paper")
    with pytest.raises(ValueError, match="only on the realistic plant"):
        PlantChoice("ideal", "paper", noise=True, seed=0)
    with pytest.raises(ValueError, match="needs a seed"):
        PlantChoice("realistic", "ardrone2", noise=True)
    paper_cf = vehicle_gains("crazyflie", "paper")
    rec_cf = vehicle_gains("crazyflie", "vehicle")
    assert paper_cf.m == rec_cf.m == 0.03 and np.array_equal(paper_cf.J, rec_cf.J)
    assert paper_cf.k_q == 1.0 and rec_cf.k_q < 0.01 and rec_cf.k_p == 2.0


def test_cli_realistic_run_writes_the_plant_block_and_rotor_usage(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "hover", "--plant", "realistic", "--t-final", "4",
               "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    rep = _report(out)
    assert rep["plant"] == {"kind": "realistic", "vehicle": "ardrone2", "noise": False,
                            "seed": None, "gains": "vehicle", "mixer_priority": "thrust",
                            "continuous_run": rep["plant"]["continuous_run"]}
    assert rep["plant"]["continuous_run"].startswith("skipped")
    assert rep["continuous"] is None and rep["termination"]["continuous"] is None
    m = rep["sampled"]
    assert set(METRIC_KEYS) | set(ROTOR_KEYS) <= set(m)
    assert 0.0 <= m["rotor_saturation_share"] <= 1.0
    assert 0.0 < m["max_rotor_speed"] <= m["rotor_speed_max"]
    assert m["rotor_speed_max"] == pytest.approx(RotorcraftParams.from_vehicle(
        "ardrone2").omega_max)
    # the preset's recommended gains
    assert rep["scenario"]["params"]["k_p"] == mq.ControllerParams.for_vehicle("ardrone2").k_p
    assert (out / "fig4_rotors.png").stat().st_size > 10_000
    assert "skipped" in cap.out and "rotor_saturation_share" in cap.out


def test_cli_noise_is_seeded(tmp_path, capsys):
    finals = []
    for name, seed in (("a", "5"), ("b", "5"), ("c", "6")):
        rc = main(["simulate", "--scenario", "hover", "--plant", "realistic", "--noise",
                   "--seed", seed, "--t-final", "1", "--out", str(tmp_path / name)])
        assert rc == 0, capsys.readouterr().err
        rep = _report(tmp_path / name)
        assert rep["plant"]["noise"] is True and rep["plant"]["seed"] == int(seed)
        finals.append(rep["sampled"]["final_theta_err"])
    assert finals[0] == finals[1] != finals[2]


def test_cli_compare_gains_on_the_crazyflie(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["simulate", "--scenario", "hover", "--plant", "realistic", "--vehicle",
               "crazyflie", "--compare-gains", "--t-final", "3", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc in (0, 1), cap.err
    rep = _report(out)
    rec, paper = rep["sampled"], rep["sampled_paper_gains"]
    assert rep["plant"]["gains"] == "compare" and rep["continuous"] is None
    assert rep["scenario"]["params"]["k_q"] < 0.01
    assert rep["scenario"]["params_paper_gains"]["k_q"] == 1.0
    # the known failure: the paper's stiffness 1/(4 J) saturates the Crazyflie's rotors
    assert paper["rotor_saturation_share"] > 0.5 > rec["rotor_saturation_share"]
    assert rec["final_pos_err"] < paper["final_pos_err"]
    assert "sampled (vehicle gains)" in cap.out and "sampled (paper gains)" in cap.out
    for name in ("fig1.png", "fig2.png", "fig3.png", "fig4_rotors.png", "trajectory.csv",
                 "trajectory_paper_gains.csv"):
        assert (out / name).is_file(), name


@pytest.mark.parametrize("argv, needle", [
    (["--plant", "realistic", "--vehicle", "paper"], "no rotor model"),
    (["--noise"], "only on the realistic plant"),
    (["--plant", "realistic", "--seed", "3"], "--seed needs --noise"),
    (["--plant", "realistic", "--compare-gains", "--gains", "paper"], "drop --gains"),
    (["--plant", "realistic", "--vehicle", "nope"], "unknown vehicle"),
    (["--plant", "fancy"], "invalid choice"),
])
def test_cli_bad_plant_options_exit_2(argv, needle, tmp_path, capsys):
    out = tmp_path / "X"
    assert main(["simulate", "--scenario", "hover", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not out.exists()
