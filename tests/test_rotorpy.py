"""The RotorPy adapter flown in RotorPy's own simulator (``Environment``, ``Multirotor`` with
rotor dynamics and aerodynamics on), with RotorPy's Crazyflie and Hummingbird parameter sets
and the AR.Drone 2.0-class preset.

Independent references: RotorPy's simulator, trajectories and parameter files, and its
``SE3Control`` (its allocation matrix; its behaviour from an upside-down start).

Measured on this machine (8 s simulated at 100 Hz, about 1.2 s of wall time per run; error
|x - x_d| in m; "2nd half" is t >= 4 s; saturation = share of samples with a clipped rotor):

============  ======  ==========================  =========================================
vehicle       run     this controller              SE3Control
============  ======  ==========================  =========================================
crazyflie     hover   2nd half RMS 0.011, final    2nd half RMS 1e-4
                      0.0012, sat 0
crazyflie     circle  2nd half RMS 0.10, max 0.66  2nd half RMS 0.013
crazyflie     180deg  final 0.028, sat 1.6 %       falls: OVER_SPEED (|v| > 20 m/s) at 2.0 s, sat 100 %
hummingbird   hover   2nd half RMS 0.016           2nd half RMS < 1e-4
hummingbird   circle  2nd half RMS 0.10, max 0.58  2nd half RMS 0.056
hummingbird   180deg  final 0.066, sat 0.6 %       falls: OVER_SPEED at 3.4 s, sat 100 %
ardrone2      hover   2nd half RMS 0.016           2nd half RMS 1e-4
ardrone2      180deg  final 0.041, sat 2.4 %       falls: OVER_SPEED at 3.8 s, sat 100 %
============  ======  ==========================  =========================================

The circle error of this controller is mostly the unmodelled rotor drag (about 0.3-0.6 m/s^2
at 1.26 m/s) against the saturated position law (16), which has no integral action.
SE3Control from 180 deg of roll: its thrust ``F_des . b3`` is negative, every rotor is
clipped to zero speed, no torque is left and the vehicle falls.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

try:
    import rotorpy  # noqa: F401
except ImportError:  # a hard failure in CI, where the [test] extra installs it
    if os.environ.get("CI", "").lower() == "true":
        raise
    pytest.skip("rotorpy is not installed (pip install 'mrpquad[rotorpy]')",
                allow_module_level=True)

from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.environments import Environment
from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
from rotorpy.trajectories.hover_traj import HoverTraj
from rotorpy.vehicles.crazyflie_params import quad_params as CRAZYFLIE
from rotorpy.vehicles.hummingbird_params import quad_params as HUMMINGBIRD
from rotorpy.vehicles.multirotor import Multirotor
from scipy.spatial.transform import Rotation

from mrpquad_ctrl import ControllerParams
from mrpquad_ctrl.adapters.rotorpy import (
    Controller,
    allocation_matrix,
    drag_feedforward_of,
    quad_params_from_vehicle,
)
from mrpquad_ctrl.errors import ParameterError
from mrpquad_ctrl.vehicles import load_vehicle

VEHICLES = {"crazyflie": CRAZYFLIE, "hummingbird": HUMMINGBIRD}
T_RUN = 8.0


def _hover():
    return HoverTraj(x0=np.zeros(3))


def _circle():
    return ThreeDCircularTraj(center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]),
                              freq=np.array([0.2, 0.2, 0.0]))


def fly(qp, controller, traj, roll_deg=0.0, x0=None, t_final=T_RUN):
    """One RotorPy run (aero on: rotor drag, parasitic drag); error metrics."""
    hover_w = np.sqrt(qp["mass"] * 9.81 / (4 * qp["k_eta"]))
    state = {"x": np.array(traj.update(0.0)["x"] if x0 is None else x0, float),
             "v": np.zeros(3), "q": Rotation.from_euler("x", roll_deg, degrees=True).as_quat(),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover_w)}
    vehicle = Multirotor(qp, initial_state=state, aero=True)
    assert vehicle.aero
    env = Environment(vehicle=vehicle, controller=controller, trajectory=traj, sim_rate=100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RotorPy's own runtime warnings
        res = env.run(t_final=t_final, terminate=False)
    t = res["time"]
    e = np.linalg.norm(res["state"]["x"] - res["flat"]["x"], axis=1)
    cmd = res["control"]["cmd_motor_speeds"]
    clipped = np.any((cmd >= qp["rotor_speed_max"]) | (cmd <= qp["rotor_speed_min"]), axis=1)
    tail = t >= t_final / 2
    out = {"exit": res["exit"].name, "t_end": float(t[-1]),
           "rms_2nd_half": float(np.sqrt(np.mean(e[tail] ** 2))) if tail.any() else np.inf,
           "max": float(e.max()), "final": float(e[-1]), "saturated": float(clipped.mean())}
    print(out)
    return out


def test_allocation_is_se3controls():
    for qp in VEHICLES.values():
        np.testing.assert_array_equal(allocation_matrix(qp), SE3Control(qp).f_to_TM)


def test_default_gains_follow_the_tuning_rule():
    for name, qp in VEHICLES.items():
        c = Controller(qp)
        J = np.diag([qp["Ixx"], qp["Iyy"], qp["Izz"]])
        assert c.params == ControllerParams.recommended(qp["mass"], J, qp["tau_m"],
                                                        **drag_feedforward_of(qp))
        assert c.params.drag_lin[0] > 0.0 and c.params.tau_c == qp["tau_m"]
        # RotorPy's parameter files and the shipped presets agree: the rule on the preset's
        # data is the adapter's default (the preset itself stores tuned gains, `mrpquad
        # tune`; pass ControllerParams.for_vehicle(name) to fly those)
        v = load_vehicle(name)
        np.testing.assert_allclose(c.params.as_array(), ControllerParams.recommended(
            v.mass, v.inertia, v.tau_m, **v.drag_feedforward).as_array(), rtol=1e-12)


def test_commands_are_the_laws_through_the_allocation():
    qp = CRAZYFLIE
    c = Controller(qp)
    state = {"x": np.array([0.1, 0.0, -0.1]), "v": np.zeros(3),
             "q": Rotation.from_euler("xyz", [10, -5, 30], degrees=True).as_quat(),
             "w": np.array([0.5, -0.2, 0.1])}
    cmd = c.update(0.0, state, _hover().update(0.0))
    TM = allocation_matrix(qp) @ cmd["cmd_motor_thrusts"]
    np.testing.assert_allclose(TM, np.r_[cmd["cmd_thrust"], cmd["cmd_moment"]], rtol=1e-12)
    speeds = np.sqrt(np.clip(cmd["cmd_motor_thrusts"], 0, None) / qp["k_eta"])
    np.testing.assert_allclose(cmd["cmd_motor_speeds"], np.clip(speeds, 0, 2500), rtol=1e-12)
    assert set(cmd) == {"cmd_motor_speeds", "cmd_motor_thrusts", "cmd_thrust", "cmd_moment",
                        "cmd_q", "cmd_w", "cmd_v", "cmd_acc"}
    # cmd_q is the desired attitude, scalar last, a unit quaternion
    assert np.linalg.norm(cmd["cmd_q"]) == pytest.approx(1.0)
    # upside down the thrust allocation asks for more than the rotors give: clipped
    down = dict(state, q=Rotation.from_euler("x", 180, degrees=True).as_quat())
    cmd = c.update(0.01, down, _hover().update(0.01))
    assert c.n_saturated >= 1 and np.all(cmd["cmd_motor_speeds"] <= 2500)
    with pytest.raises(ParameterError, match="rotor_pos"):
        Controller({"mass": 1.0})
    with pytest.raises(ParameterError, match="ideal actuators"):
        quad_params_from_vehicle("paper")


def test_cmd_v_is_where_the_position_law_asks_for_no_correction():
    """cmd_v = v_d - k_p p~ / (c_v k_p + k_v): at that velocity the arguments of sigma_p and
    sigma_v in (16) cancel (M_p = M_v), so u_p is g e3 exactly; with the Hummingbird's c_v =
    0.5 (D14), not the paper's k_p / (k_p + k_v). Checked with the law itself."""
    from mrpquad_ctrl import control_law
    from mrpquad_ctrl.trajectory import Hover

    prm = ControllerParams.for_vehicle("hummingbird").replace(
        tau_c=0.0, k_i=0.0, drag_lin=(0.0, 0.0, 0.0), drag_quad=(0.0, 0.0, 0.0))
    assert prm.c_v == 0.5
    c = Controller(HUMMINGBIRD, prm)
    p = np.array([0.2, -0.1, 0.1])
    state = {"x": p, "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3)}
    v_cmd = c.update(0.0, state, _hover().update(0.0))["cmd_v"]
    x = np.r_[p, v_cmd, 1.0, 0.0, 0.0, 0.0, np.zeros(3)]
    u = control_law(x, Hover((0.0, 0.0, 0.0)).sample(0.0), 0, prm).u_p
    np.testing.assert_allclose(u, [0.0, 0.0, prm.g], atol=1e-12)
    assert np.abs(control_law(np.r_[p, -prm.k_p * p / (prm.k_p + prm.k_v), x[6:]],
                              Hover((0.0, 0.0, 0.0)).sample(0.0), 0, prm).u_p[:2]).max() > 1e-3


def test_reset_forgets_the_last_run():
    """One Controller reused across runs: reset() clears the hybrid memory, the last sample
    and the counters, so the second run equals a fresh controller's."""
    qp = CRAZYFLIE
    down = {"x": np.zeros(3), "v": np.zeros(3), "w": np.array([0.0, 3.0, 0.0]),
            "q": Rotation.from_euler("x", 170, degrees=True).as_quat()}
    c = Controller(qp)
    for k in range(20):
        c.update(0.01 * k, down, _hover().update(0.01 * k))
    assert c.n_updates == 20 and c.last is not None and c.hybrid.memory.q_prev is not None
    c.reset()
    assert (c.n_updates, c.n_saturated, c.last) == (0, 0, None)
    assert c.hybrid.memory == Controller(qp).hybrid.memory
    a = c.update(0.0, down, _hover().update(0.0))
    b = Controller(qp).update(0.0, down, _hover().update(0.0))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


@pytest.mark.parametrize("name", list(VEHICLES))
def test_hover_from_an_offset(name):
    r = fly(VEHICLES[name], Controller(VEHICLES[name]), _hover(), x0=[0.3, -0.2, -0.2])
    assert r["exit"] == "TIMEOUT"
    assert r["rms_2nd_half"] < 0.03 and r["final"] < 0.01 and r["saturated"] == 0.0


@pytest.mark.parametrize("name", list(VEHICLES))
def test_circle(name):
    r = fly(VEHICLES[name], Controller(VEHICLES[name]), _circle())
    assert r["exit"] == "TIMEOUT"
    assert r["rms_2nd_half"] < 0.15 and r["max"] < 0.8


@pytest.mark.parametrize("name", [*VEHICLES, "ardrone2"])
def test_upside_down_start_recovers_where_se3_falls(name):
    """180 deg of roll at rest on the hover point. This controller rights the vehicle (a few
    percent of samples clip a rotor) and returns; SE3Control loses all thrust and falls."""
    qp = VEHICLES.get(name) or quad_params_from_vehicle(name)
    ours = fly(qp, Controller(qp), _hover(), roll_deg=180.0)
    assert ours["exit"] == "TIMEOUT" and ours["final"] < 0.1
    assert 0.0 < ours["saturated"] < 0.1
    se3 = fly(qp, SE3Control(qp), _hover(), roll_deg=180.0)
    assert se3["exit"] != "TIMEOUT" or se3["final"] > 1.0


@pytest.mark.parametrize("name", [*VEHICLES, "ardrone2"])
def test_upside_down_start_recovers_with_the_presets_gains(name):
    """The same start flown with the preset's recommended gains (``for_vehicle``: the
    Hummingbird's are tuned by ``mrpquad tune``, the others the rule's), not the adapter's
    default rule: rights the vehicle and returns to < 0.1 m."""
    qp = VEHICLES.get(name) or quad_params_from_vehicle(name)
    ours = fly(qp, Controller(qp, ControllerParams.for_vehicle(name)), _hover(), roll_deg=180.0)
    assert ours["exit"] == "TIMEOUT" and ours["final"] < 0.1


def test_ardrone2_preset_hovers_in_rotorpy():
    qp = quad_params_from_vehicle(load_vehicle("ardrone2"))
    r = fly(qp, Controller(qp, ControllerParams.for_vehicle("ardrone2")), _hover(),
            x0=[0.3, -0.2, -0.2])
    assert r["exit"] == "TIMEOUT" and r["rms_2nd_half"] < 0.03 and r["final"] < 0.01


@pytest.mark.parametrize("name", ["crazyflie", pytest.param("hummingbird",
                                                             marks=pytest.mark.slow)])
def test_tuning_rule_is_needed_on_the_crazyflie(name):
    """Rules 1 and 2 (size and lag): without the k_b scaling, or with the paper's k_p = 6,
    k_v = 3 at the 72 ms motor lag, the Crazyflie diverges in RotorPy; the Hummingbird (5 ms)
    flies with both. Checked with rules 3 and 4 off (no integral action, no lag
    compensation), the gains these two rules were measured with."""
    qp = VEHICLES[name]
    J = np.diag([qp["Ixx"], qp["Iyy"], qp["Izz"]])
    off = {"k_i": 0.0, "tau_c": 0.0}
    variants = {"k_b unscaled": ControllerParams.recommended(qp["mass"], J, qp["tau_m"],
                                                             k_b=0.001, **off),
                "k_p 6, k_v 3": ControllerParams.recommended(qp["mass"], J, 0.0, **off)}
    for label, prm in variants.items():
        r = fly(qp, Controller(qp, prm), _hover(), x0=[0.3, -0.2, -0.2])
        if name == "crazyflie":
            assert r["exit"] != "TIMEOUT" or r["final"] > 1.0, label
        else:
            assert r["exit"] == "TIMEOUT" and r["final"] < 0.01, label
