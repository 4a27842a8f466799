"""Every preset with a rotor model flown on the realistic plant (rotor lag and limits, mixer
with saturation priority, drag) by ``simulate_sampled`` at 100 Hz.

Three 10 s cases per preset: a hover step (0.5 m and 90 deg of yaw), the paper's trajectory
(eqs 45-46, started at rest on its first point) and an upside-down start (180 deg of roll at
the hover point). The recommended gains (``ControllerParams.for_vehicle``) converge in all
three and the rotor commands stay inside the limits once the first transient (2 s) is over;
the paper's gains on the Crazyflie (attitude stiffness k_q / (4 J) = 17 500 s^-2 against a
72 ms rotor lag) saturate the rotors on almost every sample and lose the vehicle.

Measured 2026-12-12, the Crazyflie's "vehicle" rows again 2026-12-22 with its tuned gains
(``mrpquad tune``) (``python tests/test_presets_realistic.py`` prints it): RMS = RMS of
|p~| over the run and over its second half [5, 10] s, final = |p~| at 10 s, sat = share of
the samples with a clipped rotor command over the run / after 2 s, w_max = highest rotor
speed / its limit.

===========  =======  ==========  ==========  ===========  =========  =============  =====
preset       gains    case        RMS (m)     RMS 5-10 s   final (m)  sat all / 2 s  w_max
===========  =======  ==========  ==========  ===========  =========  =============  =====
ardrone2     vehicle  step        0.170       0.010        0.0010     0.030 / 0      0.999
ardrone2     vehicle  circle      0.177       0.153        0.160      0 / 0          0.846
ardrone2     vehicle  upsidedown  1.52        0.584        0.069      0.015 / 0      0.998
crazyflie    vehicle  step        0.158       0.0032       0.00074    0.001 / 0      0.788
crazyflie    vehicle  circle      0.073       0.020        0.0054     0 / 0          0.753
crazyflie    vehicle  upsidedown  1.27        0.211        0.068      0.002 / 0      0.836
hummingbird  vehicle  step        0.169       0.010        0.0010     0.026 / 0      0.462
hummingbird  vehicle  circle      0.174       0.147        0.154      0 / 0          0.367
hummingbird  vehicle  upsidedown  1.02        0.231        0.023      0.009 / 0      0.486
ardrone2     paper    step        0.170       0.010        0.0010     0.032 / 0      0.999
ardrone2     paper    circle      0.153       0.131        0.135      0 / 0          0.847
ardrone2     paper    upsidedown  1.58        0.725        0.107      0.015 / 0      0.998
crazyflie    paper    step        136         188          275        1.000 / 1.000  0.990
crazyflie    paper    circle      142         197          298        1.000 / 1.000  0.994
crazyflie    paper    upsidedown  148         204          316        0.999 / 1.000  0.993
hummingbird  paper    step        0.174       0.012        0.0013     0.018 / 0      0.455
hummingbird  paper    circle      0.193       0.166        0.175      0 / 0          0.356
hummingbird  paper    upsidedown  2.13        1.14         0.185      0.007 / 0      0.486
===========  =======  ==========  ==========  ===========  =========  =============  =====

No run switches the MRP set except the Crazyflie with the paper's gains (34-38 jumps in 10 s).
The circle's 0.11-0.16 m is a steady lag behind the moving reference (the law has no integral
action; rotor lag and drag act on a 0.63 m/s, 0.8 m/s^2 reference), not a divergence. The
upside-down start falls about a metre while it turns over, hence its large RMS; it is back
within 7 cm at 10 s. Tolerances below are 1.5-3x the recommended gains' values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.metrics import rotor_metrics
from mrpquad_ctrl.scenarios import PlantChoice
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory

ROTOR_PRESETS = ("ardrone2", "crazyflie", "hummingbird")
T_FINAL = 10.0
_FLIP = Rotation.from_euler("x", 180.0, degrees=True).as_quat(scalar_first=True)

#: case -> (reference, rigid-body initial state, tail RMS bound (m), final bound (m))
CASES = {
    "step": (Hover(position=(0.0, 0.0, 1.0), yaw=0.0),
             mq.initial_state(p=(0.5, 0.0, 1.0), yaw=0.5 * math.pi), 0.02, 0.005),
    "circle": (PaperTrajectory(), mq.initial_state(p=(2.0, 0.0, 0.5)), 0.25, 0.25),
    "upsidedown": (Hover(position=(0.0, 0.0, 1.0)), mq.initial_state(p=(0.0, 0.0, 1.0),
                                                                     q=_FLIP), 1.0, 0.15),
}


def fly(vehicle: str, gains: str, case: str, t_final: float = T_FINAL) -> dict:
    """One case on the realistic plant of ``vehicle``: the run and its numbers.

    Returns
    -------
    dict
        ``res`` (SimResult), ``tail_rms`` (m, over the second half), ``final`` (m) and the
        :func:`~mrpquad_ctrl.metrics.rotor_metrics` keys.
    """
    traj, x13, _, _ = CASES[case]
    choice = PlantChoice("realistic", vehicle)
    prm = choice.controller_params(gains)
    cl = mq.closed_loop_iosys(traj, prm, plant=choice.plant())
    res = mq.simulate_sampled(cl, choice.initial_state(x13), t_final, dt=0.01)
    pe = np.linalg.norm(res.diag("p_err"), axis=1)
    tail = res.t >= 0.5 * t_final
    return {"res": res, "tail_rms": float(np.sqrt(np.mean(pe[tail] ** 2))),
            "final": float(pe[-1]), **rotor_metrics(res, choice.rotorcraft_params)}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("vehicle", ROTOR_PRESETS)
def test_recommended_gains_fly_every_preset(vehicle, case):
    _, _, tail_bound, final_bound = CASES[case]
    r = fly(vehicle, "vehicle", case)
    res = r["res"]
    assert res.termination == "t_final", res.message
    assert r["tail_rms"] < tail_bound and r["final"] < final_bound, (r["tail_rms"], r["final"])
    # the rotor commands are inside the limits once the first transient is over
    assert r["rotor_saturation_share_after_2s"] == 0.0
    assert r["rotor_saturation_share"] < 0.05
    assert r["max_rotor_speed"] <= r["rotor_speed_max"] * (1 + 1e-9)
    # attitude settled at the end: calm body rates (rad/s) and a small MRP error
    assert np.abs(res.x[-1, 10:13]).max() < 0.5
    assert np.linalg.norm(res.diag("theta_err")[-1]) < 0.05


def test_upside_down_start_turns_over_without_a_jump():
    """From exactly 180 deg the shortest set is kept: one half-turn, no MRP-set switch."""
    for vehicle in ROTOR_PRESETS:
        res = fly(vehicle, "vehicle", "upsidedown", t_final=3.0)["res"]
        angle = 4.0 * np.arctan(np.linalg.norm(res.diag("theta_err"), axis=1))
        assert angle[0] == pytest.approx(math.pi, abs=1e-6)
        assert len(res.jumps) == 0 and angle[-1] < math.radians(5.0), vehicle


def test_paper_gains_lose_the_crazyflie():
    """The known failure: the paper's k_q = 1, k_omega = 0.01 on a 30 g vehicle (stiffness
    1 / (4 J_xx) = 17 500 s^-2, 72 ms rotor lag): the torque demand saturates the mixer on
    nearly every sample, the MRP set switches back and forth and the vehicle is lost."""
    r = fly("crazyflie", "paper", "step")
    res = r["res"]
    pe = np.linalg.norm(res.diag("p_err"), axis=1)
    lost = res.termination != "t_final" or pe[-1] > 10.0
    assert lost, pe[-1]
    assert r["rotor_saturation_share"] > 0.9
    assert len(res.jumps) > 5


def _table() -> None:  # pragma: no cover - measurement helper
    rows = [(v, "vehicle", c) for v in ROTOR_PRESETS for c in CASES]
    rows += [(v, "paper", c) for v in ROTOR_PRESETS for c in CASES]
    for v, g, c in rows:
        r = fly(v, g, c)
        pe = np.linalg.norm(r["res"].diag("p_err"), axis=1)
        print(f"{v:12s} {g:8s} {c:11s} rms={np.sqrt(np.mean(pe ** 2)):.4g} tail={r['tail_rms']:.4g} final={r['final']:.4g} "
              f"sat={r['rotor_saturation_share']:.3f}/{r['rotor_saturation_share_after_2s']:.3f} "
              f"wmax={r['max_rotor_speed'] / r['rotor_speed_max']:.3f} "
              f"jumps={len(r['res'].jumps)} {r['res'].termination}")


if __name__ == "__main__":  # pragma: no cover
    _table()
