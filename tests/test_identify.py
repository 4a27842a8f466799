"""``mrpquad identify``: rotor-drag and thrust coefficients from flight logs.

Logs with known coefficients come from two simulators:

* the project's realistic plant (:func:`mrpquad_ctrl.flight_logs.realistic_flight_log`) flown
  by the preset's controller on :class:`~mrpquad_ctrl.flight_logs.ExcitationTrajectory` (a
  3 x 2 m figure-eight at up to 3 m/s with a +-0.4 m vertical oscillation), with coefficients
  set *away* from the preset's so that returning the base values fails;
* RotorPy's own ``Multirotor`` (aero on, RK45, 100 Hz) flown by RotorPy's ``SE3Control`` on a
  3-D Lissajous circle, with its Crazyflie and Hummingbird parameter sets.

Measured on this machine (``python tests/test_identify.py`` prints it; relative error of the
estimate; default window 0.15 s unless stated):

=========================================  ======  ======  ======  ======  ======  ======
log                                        k_eta   k_d     k_z     c_Dx    c_Dy    c_Dz
=========================================  ======  ======  ======  ======  ======  ======
realistic Crazyflie, no noise              8e-7    2e-5    2.1e-3  4e-5    2e-5    (0)
same, commanded speeds through tau_m       4e-7    3e-5    2.2e-3  5e-5    3e-5    (0)
realistic Crazyflie, sensor noise, 0.4 s   < 1e-3  < 1 %   < 1 %   1-2 %   < 1 %   (0)
RotorPy Crazyflie (c_D = k_h = 0)          3e-5    2e-5    3.6e-3  (0)     (0)     (0)
RotorPy Hummingbird (k_h = 3.39e-3)        6e-4    4e-5    1.4e-2  3e-4    5e-4    4.8e-2
=========================================  ======  ======  ======  ======  ======  ======

So RotorPy's k_d and k_eta are recovered to better than 0.1 %; its k_z to 0.4 % (Crazyflie)
and 1.4 % (Hummingbird); the Hummingbird's small vertical parasitic drag c_Dz (≈ 1 % of the
drag force in this flight) to 4.8 %, its translational lift k_h to 0.3 %. The intervals
account for noise (Newey-West), not for the differentiation bias (≈ 0.2 % on k_z without
noise).
"""

from __future__ import annotations

import dataclasses
import sys
import tomllib
import warnings

import numpy as np
import pytest

from mrpquad_ctrl.cli import main
from mrpquad_ctrl.errors import MissingDependency, ParameterError
from mrpquad_ctrl.flight_logs import (
    FlightLog,
    FlightLogError,
    from_rotorpy,
    read_log,
    realistic_flight_log,
    write_log,
)
from mrpquad_ctrl.identify import IdentificationError, identify, vehicle_toml
from mrpquad_ctrl.trajectory import Hover
from mrpquad_ctrl.vehicles import load_vehicle

#: The "true" plant of the realistic Crazyflie log: every coefficient away from the preset's
#: (k_eta 2.3e-8, k_d 1.025e-6, k_z 7.55e-7, c_D 0).
CF_TRUE = {"k_eta": 2.1e-8, "k_d": 1.6e-6, "k_z": 1.1e-6, "c_Dx": 0.004, "c_Dy": 0.006}


def _rel(res, truth: dict) -> dict:
    return {k: res.estimates[k] / v - 1.0 for k, v in truth.items()}


@pytest.fixture(scope="module")
def cf_log() -> FlightLog:
    return realistic_flight_log("crazyflie", k_eta=CF_TRUE["k_eta"], k_d=CF_TRUE["k_d"],
                                k_z=CF_TRUE["k_z"],
                                c_D=(CF_TRUE["c_Dx"], CF_TRUE["c_Dy"], 0.0))


@pytest.fixture(scope="module")
def cf_csv(cf_log, tmp_path_factory):
    return write_log(cf_log, tmp_path_factory.mktemp("logs") / "cf.csv")


# ------------------------------------------------------------------ the realistic plant


def test_realistic_log_recovers_known_coefficients(cf_log):
    res = identify(cf_log, "crazyflie")
    err = _rel(res, CF_TRUE)
    assert all(abs(e) < 0.05 for e in err.values()), err
    # in fact far better without noise (measured: <= 0.22 %)
    assert all(abs(e) < 0.01 for e in err.values()), err
    assert abs(res.estimates["c_Dz"]) < 1e-4 and abs(res.estimates["k_h"]) < 1e-5
    assert set(res.fitted) == {"k_eta", "k_d", "k_z", "c_Dx", "c_Dy", "c_Dz", "k_h"}
    assert res.thrust_scale == pytest.approx(2.1 / 2.3, rel=1e-3)
    # the fitted force explains the measured one (residual << drag force ~ 0.03 N)
    assert res.residual_rms_total < 1e-4
    # returning the preset's values would fail the 5 % check: the test can fail
    base = res.base_values
    assert any(abs(base[k] / v - 1.0) > 0.05 for k, v in CF_TRUE.items())


def test_commanded_rotor_speeds_through_the_lag(cf_log):
    """Only the mixer's commanded speeds: the preset's tau_m lag reconstructs the rotors."""
    res = identify(dataclasses.replace(cf_log, omega=None), "crazyflie")
    assert res.rotor_source.startswith("commanded rotor speeds")
    err = _rel(res, CF_TRUE)
    assert all(abs(e) < 0.05 for e in err.values()), err


def test_logged_wind_enters_the_airspeed():
    """A steady 2 m/s wind, logged: recovered as in still air; ignoring the wind columns
    biases the drag estimates (so the wind is really used)."""
    log = realistic_flight_log("crazyflie", k_d=CF_TRUE["k_d"], wind=(2.0, -1.0, 0.0),
                               t_final=16.0)
    assert log.wind is not None
    res = identify(log, "crazyflie")
    assert res.estimates["k_d"] == pytest.approx(CF_TRUE["k_d"], rel=0.05)
    assert res.estimates["k_eta"] == pytest.approx(load_vehicle("crazyflie").k_eta, rel=0.01)
    blind = identify(dataclasses.replace(log, wind=None), "crazyflie")
    assert abs(blind.estimates["k_d"] / CF_TRUE["k_d"] - 1.0) > 0.05


def test_noisy_log_recovers_within_5_percent():
    """Seeded sensor noise (2 mm, 0.02 m/s, 0.4 deg, gyro 0.75 deg/s + bias), 40 s, a
    longer window; the truth lies inside the 95 % intervals of k_eta, k_d, k_z."""
    truth = {k: CF_TRUE[k] for k in ("k_eta", "k_d", "k_z")}
    log = realistic_flight_log("crazyflie", noise=True, seed=3, t_final=40.0,
                               c_D=(CF_TRUE["c_Dx"], CF_TRUE["c_Dy"], 0.0), **truth)
    res = identify(log, "crazyflie", window=0.4)
    err = _rel(res, truth)
    assert all(abs(e) < 0.05 for e in err.values()), err
    for k, v in truth.items():
        lo, hi = res.ci95(k)
        assert lo < v < hi, (k, lo, v, hi)
    assert abs(_rel(res, {"c_Dx": CF_TRUE["c_Dx"]})["c_Dx"]) < 0.1


def test_hummingbird_plant_and_thrust_commands():
    """A second preset (its own c_D, k_d changed); and a log with only the commanded
    collective thrust, where the rotor speeds come from the preset's k_eta (here the
    plant's) split equally."""
    true = {"k_eta": 5.57e-6, "k_d": 2.0e-4, "k_z": 2.32e-4, "c_Dx": 5e-3, "c_Dy": 5e-3}
    log = realistic_flight_log("hummingbird", k_d=true["k_d"], t_final=16.0)
    res = identify(log, "hummingbird")
    err = _rel(res, true)
    assert all(abs(e) < 0.05 for e in err.values()), err
    res_T = identify(dataclasses.replace(log, omega=None, omega_cmd=None), "hummingbird")
    assert res_T.rotor_source.startswith("commanded thrust")
    err = _rel(res_T, {k: true[k] for k in ("k_eta", "k_d", "k_z")})
    assert all(abs(e) < 0.05 for e in err.values()), err


# ------------------------------------------------------------------------------ RotorPy


def _rotorpy_run(params: dict, t_final: float):
    pytest.importorskip("rotorpy")
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.multirotor import Multirotor

    traj = ThreeDCircularTraj(center=np.array([0.0, 0.0, 2.0]),
                              radius=np.array([2.0, 1.5, 0.4]),
                              freq=np.array([0.2, 0.3, 0.5]))
    f0 = traj.update(0.0)
    hover = np.sqrt(params["mass"] * 9.81 / (4 * params["k_eta"]))
    state = {"x": np.array(f0["x"], float), "v": np.array(f0["x_dot"], float),
             "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3), "wind": np.zeros(3),
             "rotor_speeds": np.full(4, hover)}
    vehicle = Multirotor(params, initial_state=state, aero=True)
    env = Environment(vehicle=vehicle, controller=SE3Control(params), trajectory=traj,
                      sim_rate=100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return env.run(t_final=t_final, terminate=False)


def test_rotorpy_crazyflie_log():
    """RotorPy's Crazyflie: k_d, k_eta (and k_z) within 5 % of RotorPy's own values
    (measured: 2e-5, 3e-5 and 3.6e-3)."""
    rotorpy = pytest.importorskip("rotorpy")
    from rotorpy.vehicles.crazyflie_params import quad_params as qp

    assert rotorpy is not None
    res_dict = _rotorpy_run(qp, 20.0)
    log = from_rotorpy(res_dict)
    # scalar-first conversion of RotorPy's scalar-last quaternion
    np.testing.assert_allclose(log.q[:, [1, 2, 3, 0]], res_dict["state"]["q"], atol=1e-15)
    res = identify(log, "crazyflie")
    err = _rel(res, {k: qp[k] for k in ("k_eta", "k_d", "k_z")})
    assert all(abs(e) < 0.05 for e in err.values()), err
    assert all(abs(e) < 0.01 for e in err.values()), err  # measured <= 0.4 %
    for k in ("c_Dx", "c_Dy", "c_Dz"):  # RotorPy's Crazyflie has no parasitic drag
        assert abs(res.estimates[k]) < 1e-4
    # the tuple of rotorpy.simulate converts the same way
    log2 = from_rotorpy((res_dict["time"], res_dict["state"], res_dict["control"]))
    np.testing.assert_array_equal(log2.p, log.p)


def test_rotorpy_hummingbird_log():
    """RotorPy's Hummingbird (parasitic drag and translational lift on): k_eta, k_d, k_z,
    c_Dx, c_Dy, k_h within 5 %; c_Dz (a small term here) measured at 4.8 %, checked < 10 %."""
    pytest.importorskip("rotorpy")
    from rotorpy.vehicles.hummingbird_params import quad_params as qp

    res = identify(from_rotorpy(_rotorpy_run(qp, 20.0)), "hummingbird")
    err = _rel(res, {k: qp[k] for k in ("k_eta", "k_d", "k_z", "c_Dx", "c_Dy", "k_h")})
    assert all(abs(e) < 0.05 for e in err.values()), err
    assert abs(_rel(res, {"c_Dz": qp["c_Dz"]})["c_Dz"]) < 0.1


# ------------------------------------------------------------------ excitation and holds


@pytest.fixture(scope="module")
def hover_log() -> FlightLog:
    return realistic_flight_log("crazyflie", trajectory=Hover(position=(0.0, 0.0, 1.0)),
                                t_final=6.0, k_eta=2.1e-8)


def test_hover_does_not_excite_drag(hover_log):
    with pytest.raises(IdentificationError, match=r"^k_d is not identifiable.*in-plane"):
        identify(hover_log, "crazyflie")
    # holding the drag terms leaves the thrust coefficient, which hover does identify
    res = identify(hover_log, "crazyflie", hold=["k_d", "k_z", "c_D", "k_h"])
    assert res.fitted == ("k_eta",)
    assert res.estimates["k_eta"] == pytest.approx(2.1e-8, rel=0.01)


def test_optional_terms_are_held_when_not_excited():
    """A slow level figure-eight (<= 0.63 m/s, no climb): little tilt, so little vertical
    body airspeed -- k_z unexcited is an error naming it, and can be held on request; the
    parasitic drag, not excited at this speed, is then held at the base value automatically.
    (A fast level flight does excite k_z: the tilted body sees the horizontal airspeed.)"""
    from mrpquad_ctrl.flight_logs import ExcitationTrajectory

    slow = ExcitationTrajectory(a=1.0, b=0.6, period=10.0, c=0.0, yaw_amp=0.3)
    log = realistic_flight_log("crazyflie", trajectory=slow, t_final=12.0)
    with pytest.raises(IdentificationError, match=r"^k_z is not identifiable.*vertical"):
        identify(log, "crazyflie")
    res = identify(log, "crazyflie", hold=["k_z"])
    assert {"c_Dx", "c_Dy", "c_Dz"} <= set(res.held)
    assert res.held["c_Dx"].startswith("not excited")
    assert res.estimates["c_Dx"] == 0.0 and res.std_errors["c_Dx"] == 0.0
    assert res.estimates["k_d"] == pytest.approx(load_vehicle("crazyflie").k_d, rel=0.05)


# --------------------------------------------------------------------------- the TOML


def test_vehicle_file_loads_and_round_trips(cf_log, tmp_path):
    from mrpquad_models.realistic import RotorcraftParams

    res = identify(cf_log, "crazyflie")
    text = vehicle_toml(res, command="mrpquad identify cf.csv --base crazyflie --out x")
    path = tmp_path / "cf_id.toml"
    path.write_text(text, encoding="utf-8")
    v = load_vehicle(path)
    base = load_vehicle("crazyflie")
    assert v.name == "crazyflie_identified"
    vals = res.toml_values()
    for k in ("k_eta", "k_d", "k_z", "k_h"):
        assert getattr(v, k) == pytest.approx(vals[k], rel=1e-5)
    assert v.drag == pytest.approx([vals["c_Dx"], vals["c_Dy"], vals["c_Dz"]], rel=1e-5)
    assert v.k_d == pytest.approx(CF_TRUE["k_d"], rel=0.05)
    # everything else is the base preset's
    for f in ("mass", "inertia", "rotor_positions", "rotor_directions", "k_m", "tau_m",
              "speed_min", "speed_max", "mixer", "arm_length"):
        assert getattr(v, f) == getattr(base, f), f
    assert v.controller == base.controller
    # the command and the fit statistics are recorded
    assert "# command: mrpquad identify cf.csv --base crazyflie" in text
    assert "residual RMS" in text and "95 %" in text
    # the rest of the tool chain reads it: the realistic plant of the identified vehicle
    prm = RotorcraftParams.from_vehicle(path)
    assert prm.k_d == pytest.approx(vals["k_d"], rel=1e-5)
    # writing the identified file back gives the same values (idempotent)
    res2 = dataclasses.replace(res, vehicle=v)
    v2 = tomllib.loads(vehicle_toml(res2))
    assert v2["rotors"]["k_d"] == pytest.approx(vals["k_d"], rel=1e-5)


@pytest.mark.parametrize("preset", ["ardrone2", "crazyflie", "hummingbird", "paper"])
def test_every_preset_file_can_be_rewritten(preset, cf_log, tmp_path):
    """The rewrite works on every shipped layout; values land in the right tables."""
    res = dataclasses.replace(identify(cf_log, "crazyflie"), vehicle=load_vehicle(preset))
    path = tmp_path / f"{preset}.toml"
    path.write_text(vehicle_toml(res), encoding="utf-8")
    if preset in ("ardrone2", "hummingbird"):
        # the Crazyflie's rotors on a heavier body cannot lift it: the vehicle schema
        # refuses the file (issue 19); check the rewritten tables as TOML instead
        with pytest.raises(ParameterError, match="thrust-to-weight"):
            load_vehicle(path)
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        assert data["name"] == f"{preset}_identified"
        assert data["rotors"]["k_d"] == pytest.approx(res.estimates["k_d"], rel=1e-5)
        assert data["body"]["drag"][1] == pytest.approx(res.estimates["c_Dy"], rel=1e-5)
        assert data["body"]["mass"] == load_vehicle(preset).mass
        return
    v = load_vehicle(path)
    assert v.name == f"{preset}_identified"
    assert v.k_d == pytest.approx(res.estimates["k_d"], rel=1e-5)
    assert v.drag[1] == pytest.approx(res.estimates["c_Dy"], rel=1e-5)
    assert v.mass == load_vehicle(preset).mass


# ------------------------------------------------------------------------------ the logs


def test_csv_and_parquet_round_trip(cf_log, tmp_path):
    back = read_log(write_log(cf_log, tmp_path / "a.csv"))
    for k in ("t", "p", "v", "q", "w", "omega", "omega_cmd", "thrust_cmd"):
        np.testing.assert_allclose(getattr(back, k), getattr(cf_log, k), rtol=1e-15)
    pytest.importorskip("pyarrow")
    back = read_log(write_log(cf_log, tmp_path / "a.parquet"))
    np.testing.assert_array_equal(back.omega, cf_log.omega)


def test_parquet_without_pyarrow_is_one_line(cf_csv, tmp_path, monkeypatch):
    pq = tmp_path / "x.parquet"
    pq.write_bytes(b"PAR1")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingDependency, match="pyarrow") as exc:
        read_log(pq)
    assert "\n" not in str(exc.value) and "pip install" in str(exc.value)


def _csv_with(src, dst, edit) -> str:
    lines = src.read_text(encoding="utf-8").splitlines()
    lines = [ln for ln in lines if not ln.startswith("#")]
    dst.write_text("\n".join(edit(lines)) + "\n", encoding="utf-8")
    return str(dst)


def _drop_column(name):
    def edit(lines):
        head = lines[0].split(",")
        j = head.index(name)
        return [",".join(c for i, c in enumerate(ln.split(",")) if i != j) for ln in lines]
    return edit


# ------------------------------------------------------------------------------ the CLI


def test_cli_writes_the_outputs(cf_csv, tmp_path, capsys):
    out = tmp_path / "id"
    rc = main(["identify", str(cf_csv), "--base", "crazyflie", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert sorted(p.name for p in out.iterdir()) == [".mrpquad-output.json", "confidence.png",
                                                     "report.json",
                                                     "report.md", "vehicle.toml"]
    assert "k_d" in cap.out and "95 %" in cap.out
    v = load_vehicle(out / "vehicle.toml")
    assert v.k_d == pytest.approx(CF_TRUE["k_d"], rel=0.05)
    # an existing output is kept without --overwrite
    rc = main(["identify", str(cf_csv), "--base", "crazyflie", "--out", str(out)])
    assert rc == 2 and "--overwrite" in capsys.readouterr().err
    rc = main(["identify", str(cf_csv), "--base", "crazyflie", "--out", str(out),
               "--overwrite", "--no-figures", "--hold", "c_D,k_h"])
    assert rc == 0 and not (out / "confidence.png").exists()


@pytest.mark.parametrize("case, expect", [
    ("missing", "lacks column(s) v_y"),
    ("no_rotors", "no rotor data"),
    ("nan", "w_x is not finite at row 5"),
    ("text", "is not a number"),
    ("short", "too few samples"),
    ("base", "unknown vehicle 'nosuch'"),
    ("suffix", "unknown format"),
    ("absent", "does not exist"),
    ("window", "--window must be"),
    ("hold", "cannot hold 'k_x'"),
])
def test_cli_bad_input_is_one_line_exit_2(case, expect, cf_csv, tmp_path, capsys):
    log, base, extra = str(cf_csv), "crazyflie", []
    if case == "missing":
        log = _csv_with(cf_csv, tmp_path / "m.csv", _drop_column("v_y"))
    elif case == "no_rotors":
        def strip(lines):
            for c in [*(f"omega_{i}" for i in range(4)), *(f"omega_cmd_{i}" for i in range(4)),
                      "T_cmd"]:
                lines = _drop_column(c)(lines)
            return lines
        log = _csv_with(cf_csv, tmp_path / "r.csv", strip)
    elif case in ("nan", "text"):
        def poke(lines, value="nan" if case == "nan" else "abc"):
            j = lines[0].split(",").index("w_x")
            cells = lines[6].split(",")
            cells[j] = value
            lines[6] = ",".join(cells)
            return lines
        log = _csv_with(cf_csv, tmp_path / "n.csv", poke)
    elif case == "short":
        log = _csv_with(cf_csv, tmp_path / "s.csv", lambda lines: lines[:60])
    elif case == "base":
        base = "nosuch"
    elif case == "suffix":
        log = str(tmp_path / "x.txt")
        (tmp_path / "x.txt").write_text("t\n", encoding="utf-8")
    elif case == "absent":
        log = str(tmp_path / "absent.csv")
    elif case == "window":
        extra = ["--window", "nan"]
    elif case == "hold":
        extra = ["--hold", "k_x"]
    out = tmp_path / "out"
    rc = main(["identify", log, "--base", base, "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert expect in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_cli_not_excited_names_the_coefficient(hover_log, tmp_path, capsys):
    log = write_log(hover_log, tmp_path / "hover.csv")
    rc = main(["identify", str(log), "--base", "crazyflie", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "k_d is not identifiable" in err and "--hold k_d" in err


def test_cli_negative_estimate_exits_1_without_vehicle_file(cf_log, tmp_path, capsys):
    """A log whose drag has the wrong sign (a wind column of twice the velocity flips the
    airspeed): k_d comes out negative with its interval below 0 -- a failure, not input."""
    bad = dataclasses.replace(cf_log, wind=2.0 * np.asarray(cf_log.v))
    log = write_log(bad, tmp_path / "bad.csv")
    out = tmp_path / "o"
    rc = main(["identify", str(log), "--base", "crazyflie", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "k_d" in err and "negative" in err
    assert (out / "report.json").is_file() and not (out / "vehicle.toml").exists()


def test_help_lists_identify(capsys):
    assert main(["identify", "--help"]) == 0
    assert "--base" in capsys.readouterr().out


def test_flight_log_validation():
    n = 5
    good = {"t": np.arange(n) * 0.01, "p": np.zeros((n, 3)), "v": np.zeros((n, 3)),
            "q": np.tile([1.0, 0, 0, 0], (n, 1)), "w": np.zeros((n, 3)),
            "thrust_cmd": np.ones(n)}
    FlightLog(**good)
    with pytest.raises(FlightLogError, match="strictly increasing"):
        FlightLog(**{**good, "t": np.zeros(n)})
    with pytest.raises(FlightLogError, match="quaternion .* zero at row 0"):
        FlightLog(**{**good, "q": np.zeros((n, 4))})
    with pytest.raises(FlightLogError, match=r"shape \(5, 2\)"):
        FlightLog(**{**good, "p": np.zeros((n, 2))})


def test_identify_refuses_bad_sampling_and_windows(cf_log):
    t = np.array(cf_log.t, dtype=float)
    t[100:] += 0.005  # one late sample
    with pytest.raises(IdentificationError, match="uniformly sampled.*row 100"):
        identify(dataclasses.replace(cf_log, t=t), "crazyflie")
    for w in (float("nan"), -0.1, 0.0):
        with pytest.raises(IdentificationError, match="window must be"):
            identify(cf_log, "crazyflie", window=w)
    with pytest.raises(IdentificationError, match="needs at least 5"):
        identify(cf_log, "crazyflie", window=0.02)


def test_time_range_leaves_out_ground_contact(cf_log, tmp_path, capsys):
    """The first 3 s replaced by a vehicle at rest with its rotors spinning (ground contact:
    a force the model does not have): the whole log is biased, --t-start 3.5 is not."""
    v = np.array(cf_log.v)
    ground = cf_log.t < 3.0
    v[ground] = 0.0
    omega = np.array(cf_log.omega)
    omega[ground] = 1500.0
    log = write_log(dataclasses.replace(cf_log, v=v, omega=omega), tmp_path / "g.csv")
    whole = identify(read_log(log), "crazyflie")
    assert abs(whole.estimates["k_eta"] / CF_TRUE["k_eta"] - 1.0) > 0.05
    out = tmp_path / "o"
    rc = main(["identify", str(log), "--base", "crazyflie", "--out", str(out), "--t-start",
               "3.5", "--no-figures"])
    assert rc == 0, capsys.readouterr().err
    vid = load_vehicle(out / "vehicle.toml")
    assert vid.k_eta == pytest.approx(CF_TRUE["k_eta"], rel=0.05)
    assert vid.k_d == pytest.approx(CF_TRUE["k_d"], rel=0.05)
    assert "--t-start 3.5" in (out / "vehicle.toml").read_text(encoding="utf-8")
    rc = main(["identify", str(log), "--base", "crazyflie", "--out", str(tmp_path / "x"),
               "--t-start", "100"])
    assert rc == 2 and "select no part of the log" in capsys.readouterr().err


def _table() -> None:  # pragma: no cover - measurement helper (python tests/test_identify.py)
    import dataclasses as dc

    def show(name, res, truth):
        print(f"{name:44s} " + "  ".join(f"{k} {res.estimates[k] / v - 1.0:+.2e}"
                                         for k, v in truth.items()))

    log = realistic_flight_log("crazyflie", k_eta=CF_TRUE["k_eta"], k_d=CF_TRUE["k_d"],
                               k_z=CF_TRUE["k_z"], c_D=(CF_TRUE["c_Dx"], CF_TRUE["c_Dy"], 0.0))
    show("realistic crazyflie", identify(log, "crazyflie"), CF_TRUE)
    show("  commanded speeds", identify(dc.replace(log, omega=None), "crazyflie"), CF_TRUE)
    truth = {k: CF_TRUE[k] for k in ("k_eta", "k_d", "k_z")}
    noisy = realistic_flight_log("crazyflie", noise=True, seed=3, t_final=40.0,
                                 c_D=(CF_TRUE["c_Dx"], CF_TRUE["c_Dy"], 0.0), **truth)
    show("realistic crazyflie, noise, window 0.4 s", identify(noisy, "crazyflie", window=0.4),
         {**truth, "c_Dx": CF_TRUE["c_Dx"], "c_Dy": CF_TRUE["c_Dy"]})
    from rotorpy.vehicles.crazyflie_params import quad_params as cf
    from rotorpy.vehicles.hummingbird_params import quad_params as hb

    show("rotorpy crazyflie", identify(from_rotorpy(_rotorpy_run(cf, 20.0)), "crazyflie"),
         {k: cf[k] for k in ("k_eta", "k_d", "k_z")})
    show("rotorpy hummingbird",
         identify(from_rotorpy(_rotorpy_run(hb, 20.0)), "hummingbird"),
         {k: hb[k] for k in ("k_eta", "k_d", "k_z", "c_Dx", "c_Dy", "c_Dz", "k_h")})


if __name__ == "__main__":  # pragma: no cover
    _table()
