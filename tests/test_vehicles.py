"""Vehicle presets (TOML data), the tuning rule, and why the attitude weight k_q is needed.

Independent references: RotorPy's own parameter files (when rotorpy is installed), the
closed loop of the ideal plant (``mrpquad_models.quadrotor_iosys``) in ``simulate_sampled``.

Measured with ``simulate_sampled`` at 100 Hz on the ideal plant with each preset's
recommended gains (error |p - p_d| in m; "2nd half" = last half of the run):

===========  =====================  ==============================================
preset       run                    result
===========  =====================  ==============================================
paper        hover from 0.71 m off  2nd half RMS 8.6e-3, final 6.1e-4 (10 s)
paper        179 deg roll, hover    final 7.7e-3 (10 s), no jump
paper        paper trajectory       2nd half RMS 2.2e-4 (30 s)
ardrone2     hover / 179 / paper    8.0e-3, final 5.3e-4 / 6.6e-3 / 2.7e-4
crazyflie    hover / 179 / paper    1.1e-2, final 3.6e-3 / 1.3e-2 / 2.3e-4
hummingbird  hover / 179 / paper    8.6e-3, final 6.0e-4 / 7.7e-3 / 2.2e-4
===========  =====================  ==============================================

(The realistic presets with the drag feed-forward and the lag compensation off,
``for_ideal_plant``; the Crazyflie's tuned gains, ``mrpquad tune``, end the hover 3.6e-3 m
off against the rule's 7.8e-5: its integral share is 0.12 instead of 0.25, the slow mode
traded for output margin.)

The Crazyflie with the paper's gains (k_q = 1, k_omega = 0.01) diverges within a second at
100 Hz (the state turns NaN); k_q and k_omega scaled by J_xx / 2.24e-3 converge.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.errors import ParameterError, StaleGainsWarning, StateError
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.scenarios import for_ideal_plant
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_ctrl.tuning_rule import inertia_scale, position_gains
from mrpquad_ctrl.vehicles import CONTROLLER_KEYS, fingerprint, list_vehicles, load_vehicle
from mrpquad_models import quadrotor_iosys

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "mrpquad_ctrl" / "vehicle_data"
PRESETS = ("ardrone2", "crazyflie", "hummingbird", "paper")
CF_M, CF_J = 0.03, np.diag([1.43e-5, 1.43e-5, 2.89e-5])  # RotorPy's Crazyflie


def test_presets_are_listed_and_shipped():
    assert list_vehicles() == PRESETS
    assert sorted(p.stem for p in DATA.glob("*.toml")) == list(PRESETS)
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "vehicle_data/*.toml" in pyproject["tool"]["setuptools"]["package-data"][
        "mrpquad_ctrl"]


@pytest.mark.parametrize("name", PRESETS)
def test_every_value_has_a_source_or_is_an_assumption(name):
    """Each ``key = value`` line carries a comment (a source, or ASSUMPTION), except the
    [controller] gains, whose table has a comment block saying how they were obtained, and
    the [tuning] record (written by ``mrpquad tune``: its command is the source)."""
    table, uncommented = None, []
    for line in (DATA / f"{name}.toml").read_text().splitlines():
        if line.startswith("["):
            table = line.strip("[]")
        elif re.match(r"^\w+\s*=", line) and table not in (None, "controller", "tuning") \
                and "#" not in line:
            uncommented.append(line)
    assert not uncommented


@pytest.mark.parametrize("name", ["crazyflie", "hummingbird"])
def test_rotorpy_presets_match_rotorpys_files(name):
    mod = pytest.importorskip(f"rotorpy.vehicles.{name}_params")
    qp, v = mod.quad_params, load_vehicle(name)
    J = np.array([[qp["Ixx"], qp["Ixy"], qp["Ixz"]], [qp["Ixy"], qp["Iyy"], qp["Iyz"]],
                  [qp["Ixz"], qp["Iyz"], qp["Izz"]]])
    assert v.mass == qp["mass"]
    np.testing.assert_array_equal(v.inertia_matrix, J)
    np.testing.assert_allclose(np.array(v.rotor_positions),
                               np.array([qp["rotor_pos"][f"r{i}"] for i in range(1, 5)]),
                               rtol=1e-9)
    assert v.rotor_directions == tuple(qp["rotor_directions"])
    for key in ("k_eta", "k_m", "k_d", "k_z", "k_h", "k_flap", "tau_m"):
        assert getattr(v, key) == pytest.approx(qp[key], rel=1e-12), key
    assert (v.speed_min, v.speed_max) == (qp["rotor_speed_min"], qp["rotor_speed_max"])
    assert v.drag == (qp["c_Dx"], qp["c_Dy"], qp["c_Dz"])


@pytest.mark.parametrize("name", PRESETS)
def test_controller_tables_are_tuned_for_the_files_own_data(name):
    """The realistic presets store the gains `mrpquad tune` chose, with the command that
    produced them and the fingerprint of the data they were tuned for (which matches: they
    apply); for_vehicle gives them on the rule's base (mass, inertia, tau_c = tau_m, drag
    feed-forward). The paper body stores the paper's gains by hand (no record, no integral)."""
    v = load_vehicle(name)
    assert set(v.controller) <= set(CONTROLLER_KEYS)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGainsWarning)
        p = mq.ControllerParams.for_vehicle(name)
    rule = ControllerParams.recommended(v.mass, v.inertia, v.tau_m, **v.drag_feedforward,
                                        **v.controller)
    assert p.m == v.mass
    np.testing.assert_array_equal(p.J, v.inertia_matrix)
    assert p == rule
    if name == "paper":
        assert p == mq.ControllerParams() and not p.has_integral and v.tuning == {}
    elif v.tuning:  # tuned (the Crazyflie): the record fits the file's own data
        assert v.tuning["fingerprint"] == fingerprint(v)
        assert v.tuning["command"].startswith(f"mrpquad tune --vehicle {name} ")
        assert set(v.controller) == set(CONTROLLER_KEYS) and p.has_integral
        assert p.tau_c == v.tau_m
    else:  # no stored gains: the rule's
        assert v.controller == {} and p.has_integral and p.tau_c == v.tau_m


def test_a_preset_copy_with_another_rotor_lag_gets_gains_that_fit_it(tmp_path):
    """The Crazyflie file with tuned gains stored (as `mrpquad tune --write-vehicle` writes
    them) and then a slower motor (0.1 s instead of 72 ms): the stored gains no longer match
    the data, so they are not used; k_p, k_v follow the lag (rule 2) with a warning. (Last
    round's bug: stored gains were kept, which failed there.)"""
    from mrpquad_ctrl.vehicle_file import tuning_record, with_tuned_gains

    path = Path(mq.__file__).parent / "vehicle_data" / "crazyflie.toml"
    base = mq.ControllerParams.for_vehicle("crazyflie")
    gains = {k: getattr(base, k) for k in CONTROLLER_KEYS}
    gains["k_theta"] = 200.0  # what the tuner chose for this vehicle (margins met)
    record = tuning_record(load_vehicle("crazyflie"),
                           "mrpquad tune --vehicle crazyflie --out tune_crazyflie")
    src = with_tuned_gains(path.read_text(), gains, record, str(path))
    tuned = tmp_path / "tuned_crazyflie.toml"
    tuned.write_text(src)
    assert mq.ControllerParams.for_vehicle(str(tuned)).k_theta == 200.0
    slow = tmp_path / "slow_crazyflie.toml"
    slow.write_text(src.replace("tau_m = 0.072 ", "tau_m = 0.1   ", 1))
    assert load_vehicle(str(slow)).tau_m == 0.1
    with pytest.warns(StaleGainsWarning, match=r"tau_m 0\.072 -> 0\.1"):
        p = mq.ControllerParams.for_vehicle(str(slow))
    assert (p.k_p, p.k_v, p.tau_c) == pytest.approx((1.44, 0.72, 0.1))
    assert p.k_theta == mq.ControllerParams.for_vehicle("crazyflie").k_theta == 100.0


def test_paper_preset_is_the_papers_parameters():
    assert mq.ControllerParams.for_vehicle("paper") == mq.ControllerParams()


def test_tuning_rule_values():
    """Rule 1: s = lambda_min(J) / 2.24e-3; rule 2: k_p = min(6, 0.144 / tau_m), k_v = k_p/2."""
    assert inertia_scale(np.diag([2.24e-3, 2.90e-3, 5.30e-3])) == 1.0
    assert inertia_scale(CF_J) == pytest.approx(1.43e-5 / 2.24e-3, rel=1e-14)
    R = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()  # rotated J, same eigenvalues
    assert inertia_scale(R @ CF_J @ R.T) == pytest.approx(1.43e-5 / 2.24e-3, rel=1e-9)
    assert position_gains(0.0) == (6.0, 3.0) and position_gains(0.005) == (6.0, 3.0)
    assert position_gains(0.072) == pytest.approx((2.0, 1.0), rel=1e-12)
    assert position_gains(0.03) == pytest.approx((4.8, 2.4), rel=1e-12)
    p = ControllerParams.recommended(CF_M, CF_J, 0.072, k_theta=80.0)
    s = 1.43e-5 / 2.24e-3
    assert (p.k_q, p.k_omega, p.k_b, p.k_theta) == pytest.approx((s, 0.01 * s, 0.001 * s, 80))
    for bad in (-0.01, math.nan, math.inf, True):
        with pytest.raises(ParameterError, match="tau_m"):
            position_gains(bad)
    with pytest.raises(ParameterError, match="positive definite"):
        inertia_scale([1e-3, -1e-3, 1e-3])


def test_unknown_vehicle_lists_the_presets():
    with pytest.raises(ParameterError, match="ardrone2, crazyflie, hummingbird, paper"):
        mq.ControllerParams.for_vehicle("mavic")


def _edited(tmp_path, old, new):
    text = (DATA / "crazyflie.toml").read_text()
    assert old in text
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old,new,match", [
    ("mass = 0.03 ", "mass = -0.03 ", "mass must be >"),
    ('mixer = "x"', 'mixer = "+"', "do not match the '\\+' layout"),
    ('mixer = "x"', 'mixer = "h"', "mixer must be one of"),
    ("arm_length = 0.043", "arm_length = 0.05", "arm_length"),
    ("directions = [1, -1, 1, -1]", "directions = [1, 1, 1, -1]", "directions"),
    ("speed_max = 2500.0", "speed_max = -1.0", "speed_min < speed_max"),
    ("k_eta = 2.3e-8", "k_eta = nan", "k_eta must be finite"),
    ("[controller]\n", "[controller]\nk_pp = 2.0\n", "unknown keys"),
    ("[rotors]", "[rotor]", "missing table \\[rotors\\]"),
    ("tau_m = 0.072", "tau_m = [0.072]", "tau_m must be a number"),
    ("mass = 0.03 ", "mass = ", "not valid TOML"),
])
def test_bad_vehicle_files_raise(tmp_path, old, new, match):
    with pytest.raises(ParameterError, match=match):
        load_vehicle(_edited(tmp_path, old, new))


def test_vehicle_file_path_loads(tmp_path):
    v = load_vehicle(_edited(tmp_path, 'name = "crazyflie"', 'name = "cf-copy"'))
    assert v.name == "cf-copy" and v.mass == 0.03
    assert v.hover_speed == pytest.approx(math.sqrt(0.03 * 9.81 / (4 * 2.3e-8)))
    assert v.thrust_to_weight == pytest.approx(4 * 2.3e-8 * 2500**2 / (0.03 * 9.81))


def test_vehicles_module_imports_no_numba():
    code = ("import sys, mrpquad_ctrl.vehicles, mrpquad_ctrl.tuning_rule as t; "
            "mrpquad_ctrl.params.ControllerParams.recommended(0.5, [1e-3, 1e-3, 2e-3]); "
            "mrpquad_ctrl.params.ControllerParams.for_vehicle('crazyflie'); "
            "assert 'numba' not in sys.modules, 'numba imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


# ------------------------------------------------------------------ closed loops
def _hover_run(prm, m, J, t_final=5.0, x0=None):
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)), prm,
                              plant=quadrotor_iosys(m=m, J=J))
    x0 = mq.initial_state(p=(0.3, -0.2, 0.8), yaw=0.3) if x0 is None else x0
    return mq.simulate_sampled(cl, x0, t_final, dt=0.01)


def test_crazyflie_needs_the_attitude_weight():
    """With the paper's k_q = 1, k_omega = 0.01 the small-angle attitude stiffness of the
    Crazyflie is 1 / (4 J_xx) = 17 500 s^-2: the 100 Hz sampled loop diverges (the state
    becomes NaN, which the law rejects, or grows without bound). k_q = J_xx / 2.24e-3 with
    k_omega scaled likewise (the paper's attitude dynamics) converges on hover."""
    paper = mq.ControllerParams(m=CF_M, J=CF_J)
    try:
        res = _hover_run(paper, CF_M, CF_J, t_final=2.0)
        diverged = not np.all(np.abs(res.x[:, 10:13]) < 1e3)
    except StateError:
        diverged = True
    assert diverged
    s = CF_J[0, 0] / 2.24e-3
    for prm in (paper.replace(k_q=s, k_omega=0.01 * s), for_ideal_plant(
            mq.ControllerParams.for_vehicle("crazyflie"))):
        res = _hover_run(prm, CF_M, CF_J)
        pe = np.linalg.norm(res.diag("p_err"), axis=1)
        assert res.termination == "t_final" and pe[0] > 0.3 and pe[-1] < 0.02
        assert np.abs(res.x[:, 10:13]).max() < 5.0  # rad/s: a calm attitude loop


@pytest.mark.parametrize("name", PRESETS)
def test_presets_converge_on_the_ideal_plant(name):
    """Each preset's recommended gains in simulate_sampled (100 Hz): hover from 0.71 m off
    and from 179 deg of roll, and the paper's trajectory (thresholds ~3x the measured
    values of the module docstring)."""
    v = load_vehicle(name)
    # the ideal plant has no drag and no rotors: no drag feed-forward (D12), no lag
    # compensation (D13)
    prm = for_ideal_plant(mq.ControllerParams.for_vehicle(name))
    plant = quadrotor_iosys(m=v.mass, J=v.inertia_matrix)
    flipped = Rotation.from_euler("x", 179, degrees=True).as_quat(scalar_first=True)
    runs = [(Hover(position=(0.0, 0.0, 1.0)), mq.initial_state(p=(0.5, -0.3, 0.6), yaw=0.5),
             10.0, 0.03, 1e-2),
            (Hover(position=(0.0, 0.0, 1.0)), mq.initial_state(p=(0, 0, 1), q=flipped), 10.0,
             0.35, 0.025),
            (PaperTrajectory(), mq.initial_state(p=(2.0, 0.0, 0.5)), 30.0, 3e-3, 3e-3)]
    for traj, x0, t_final, rms_tail, final in runs:
        res = mq.simulate_sampled(mq.closed_loop_iosys(traj, prm, plant=plant), x0, t_final)
        pe = np.linalg.norm(res.diag("p_err"), axis=1)
        tail = res.t >= t_final / 2
        assert res.termination == "t_final"
        assert np.sqrt(np.mean(pe[tail] ** 2)) < rms_tail and pe[-1] < final, (traj, pe[-1])
