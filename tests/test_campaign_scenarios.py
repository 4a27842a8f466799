"""Campaign metrics against closed forms, the thrust clamp, the scenario-file schema and the
library's hybrid-memory scenarios (issue 16, parts 3 and 5)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import mrpquad_ctrl as mq
from mrpquad_ctrl.campaigns.batch import CONTROLLERS, simulate_batch
from mrpquad_ctrl.campaigns.campaign import run_campaign
from mrpquad_ctrl.campaigns.metrics import batch_metrics, run_metrics
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.errors import ParameterError, ScenarioError
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.scenarios import get_scenario, scenario_names
from mrpquad_ctrl.trajectory import Hover
from mrpquad_ctrl.vehicles import list_vehicles, load_vehicle


def _channels(t: np.ndarray, **over) -> dict[str, np.ndarray]:
    K = t.size
    base = {"pos_err": np.full(K, 0.01), "att_err": np.zeros(K), "att_rate": np.zeros(K),
            "T": np.full(K, 5.0), "tau_sq": np.zeros(K), "sat_p": np.zeros(K)}
    base.update(over)
    return {k: np.asarray(v, float).reshape(1, K) for k, v in base.items()}


def _m(t, **over):
    return run_metrics(t, _channels(t, **over), np.array([True]), np.array([0]))


# ------------------------------------------------------------------ metrics, closed forms

def test_altitude_loss_is_the_lowest_height_below_the_start():
    t = np.linspace(0.0, 6.0, 61)  # z = (t - 3)^2 - 3: starts at 6, lowest -3 at t = 3
    assert _m(t, z=(t - 3.0) ** 2 - 3.0)["altitude_loss"][0] == pytest.approx(9.0)
    assert _m(t, z=1.0 + t)["altitude_loss"][0] == 0.0  # climbing: nothing lost
    assert np.isnan(_m(t)["altitude_loss"][0])  # no height channel: no value
    z = (t - 3.0) ** 2 - 3.0
    z[31:] = np.nan  # stopped at t = 3.0 (NaN after the stop)
    assert _m(t, z=z)["altitude_loss"][0] == pytest.approx(9.0)


def test_time_upright_interpolates_the_30_degree_crossing():
    t = np.arange(10.0)
    lin = np.radians(90.0 - 10.0 * t)  # 90 deg falling 10 deg/s: 30 deg at t = 6 s
    assert _m(t, att_err=np.clip(lin, 0.0, None))["time_upright"][0] == pytest.approx(6.0)
    # a crossing between samples: 45 deg at t = 2, 25 deg at t = 3 -> 30 deg at 2.75 s
    a = np.radians(np.r_[90.0, 60.0, 45.0, 25.0, np.zeros(6)])
    assert _m(t, att_err=a)["time_upright"][0] == pytest.approx(2.75)
    assert _m(t, att_err=np.radians(np.full(10, 10.0)))["time_upright"][0] == 0.0
    assert np.isnan(_m(t, att_err=np.radians(np.full(10, 170.0)))["time_upright"][0])


def test_excursion_is_the_largest_distance_from_the_reference():
    t = np.linspace(0.0, 4.0, 401)
    e = 2.0 * t * np.exp(-t)  # largest 2/e at t = 1 (on the grid)
    assert _m(t, pos_err=e)["max_pos_err"][0] == pytest.approx(2.0 / math.e, rel=1e-12)


def test_negative_thrust_and_rotor_limit_shares_of_the_duration():
    t = np.linspace(0.0, 10.0, 10001)
    m = _m(t, T=np.cos(2.0 * math.pi * t / 10.0),  # negative on (2.5, 7.5): half the time
           at_rotor_limit=(t < 2.5).astype(float))
    assert m["negative_thrust_share"][0] == pytest.approx(0.5, abs=2e-3)
    assert m["rotor_limit_share"][0] == pytest.approx(0.25, abs=2e-3)
    assert np.isnan(_m(t)["rotor_limit_share"][0])  # the rigid body: no rotors, no value
    T = np.where(t < 4.0, -1.0, 5.0)
    T[6001:] = np.nan  # stopped at 6 s: 4 of the 6 logged seconds negative
    assert _m(t, T=T)["negative_thrust_share"][0] == pytest.approx(4.0 / 6.0, abs=2e-3)


def test_set_switches_count_the_changes_of_the_applied_set():
    t = np.arange(8.0)
    h = np.array([1, 1, -1, -1, 1, -1, -1, np.nan])
    assert _m(t, h=h)["set_switches"][0] == 3.0
    assert np.isnan(_m(t)["set_switches"][0])


# ------------------------------------------------------------------ thrust clamp

def _demanding_starts() -> np.ndarray:
    """Upside down, tumbling, falling fast: starts where an unclamped law leaves [0, 7.6 N]."""
    out = []
    for ang, w, v in ((180.0, (0.0, 0.0, 0.0), (0.0, 0.0, -5.0)),
                      (150.0, (8.0, -3.0, 2.0), (3.0, 0.0, 4.0)),
                      (100.0, (0.0, 9.0, 0.0), (0.0, 0.0, -5.0))):
        a = math.radians(ang)
        out.append(mq.initial_state(p=(0.5, -0.5, 1.0), v=v, w=w,
                                    q=(math.cos(a / 2), math.sin(a / 2), 0.0, 0.0)))
    return np.array(out)


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_thrust_clamp_is_honoured_by_every_controller(controller):
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = _demanding_starts()
    lim = (0.0, 7.6)
    kw = {"t_final": 2.0, "controller": controller, "full_log": True, "h0": 1}
    free = simulate_batch(X0, traj, **kw)
    res = simulate_batch(X0, traj, thrust_limits=lim, **kw)
    T = res.u[..., 0][np.isfinite(res.u[..., 0])]
    assert T.size and T.min() >= lim[0] and T.max() <= lim[1]
    logged = res.channel("T")[np.isfinite(res.channel("T"))]
    assert logged.min() >= lim[0] and logged.max() <= lim[1]
    Tf = free.u[..., 0]
    if np.nanmin(Tf) >= lim[0] and np.nanmax(Tf) <= lim[1]:
        # never binding: the clamp changes nothing, bit for bit
        assert np.array_equal(free.x, res.x, equal_nan=True)
    else:
        assert not np.array_equal(free.x, res.x, equal_nan=True)


def test_lee_se3_needs_negative_thrust_that_the_clamp_takes_away():
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = _demanding_starts()
    free = simulate_batch(X0, traj, t_final=2.0, controller="lee_se3")
    assert np.nanmin(free.channel("T")) < -1.0  # what no rotor can give
    from mrpquad_ctrl.campaigns.metrics import batch_metrics

    assert batch_metrics(free)["negative_thrust_share"].max() > 0.0
    res = simulate_batch(X0, traj, t_final=2.0, controller="lee_se3", thrust_limits=(0, 7.6))
    assert np.all(batch_metrics(res)["negative_thrust_share"] == 0.0)


def test_thrust_limits_are_checked():
    traj = Hover(position=(0.0, 0.0, 1.0))
    for bad in ((5.0, 1.0), (0.0, math.inf), "high", (1.0,)):
        with pytest.raises(ParameterError, match="thrust_limits"):
            simulate_batch(_demanding_starts(), traj, t_final=0.1, thrust_limits=bad)


def test_the_global_scenarios_clamp_to_the_ardrone2_rotors():
    v = load_vehicle("ardrone2")
    t_max = 4 * v.k_eta * v.speed_max ** 2
    assert t_max == pytest.approx(4 * 1.9)  # 1.9 N per rotor (vehicle_data/ardrone2.toml)
    for name in ("global", "long_set", "spin_through_180", "noisy_switching_surface"):
        assert get_scenario(name).thrust_limits == (0.0, pytest.approx(t_max))


# ------------------------------------------------------------------ library

def test_a_global_scenario_for_every_realistic_preset():
    presets = [n for n in list_vehicles()
               if math.isfinite(load_vehicle(n).speed_max) and load_vehicle(n).tau_m > 0]
    assert set(presets) == {"ardrone2", "crazyflie", "hummingbird"}
    ref = get_scenario("global")
    for v in presets:
        sc = get_scenario(f"global_{v}")
        assert sc.plant == f"realistic:{v}" and sc.vehicle == v
        assert sc.initial == ref.initial  # the same start distribution
        assert sc.params == ControllerParams.for_vehicle(v)
        assert np.allclose(sc.trajectory.sample(0.0)[0:3], (0.0, 0.0, 1.0))
        assert sc.t_final == 20.0


def test_the_packaged_library_passes_its_own_schema():
    from mrpquad_ctrl.scenario_schema import validate_library
    from mrpquad_ctrl.scenarios import _table

    validate_library(_table(None), "packaged")
    assert "long_set" in scenario_names()


# ------------------------------------------------------------------ scenario files

_GOOD = """
[a]
description = "hover from 200 deg"
trajectory = "hover"
t_final = 1.0
thrust_max = 7.0
[a.trajectory_args]
position = [0.0, 0.0, 1.0]
[a.initial]
position = "reference"
attitude = "axis_angle"
angle_deg = [200.0, 220.0]
axis = [1.0, 0.0, 0.0]
mrp_set = 1

[b]
description = "hover from level"
trajectory = "hover"
t_final = 0.5
[b.initial]
position = [1.0, 0.0, 0.5]
"""


@pytest.mark.parametrize(("edit", "needles"), [
    (("t_final = 1.0", "t_final = -1.0"), ["[a] t_final", "> 0", "-1.0"]),
    (("t_final = 1.0", 't_final = "long"'), ["[a] t_final", "a number", "'long'"]),
    (('trajectory = "hover"\nt_final = 1.0', 'trajectory = "circle"\nt_final = 1.0'),
     ["[a] trajectory", "'hover'", "'paper'", "'circle'"]),
    (("thrust_max = 7.0", "thrust_maximum = 7.0"), ["unknown key 'thrust_maximum'",
                                                    "thrust_max"]),
    (("thrust_max = 7.0", 'thrust_max = "paper"'), ["thrust_max", "ardrone2"]),
    (("mrp_set = 1", "mrp_set = 0"), ["[a.initial] mrp_set", "1, -1"]),
    (("mrp_set = 1", "spin = 1"), ["[a.initial]", "unknown key 'spin'", "rate_max"]),
    (('attitude = "axis_angle"', 'attitude = "sideways"'),
     ["[a.initial] attitude", "'uniform'", "'sideways'"]),
    (("angle_deg = [200.0, 220.0]", "angle_deg = [220.0, 200.0]"),
     ["[a.initial] angle_deg", "lo <= hi"]),
    (("angle_deg = [200.0, 220.0]\n", ""), ["axis_angle", "needs angle_deg"]),
    (('description = "hover from level"\n', ""),
     ["[b] misses the required key 'description'"]),
    (('[a.trajectory_args]\nposition', '[a.trajectory_args]\nradius'),
     ["[a.trajectory_args] unknown key 'radius'", "'hover'", "position"]),
    (('thrust_max = 7.0', 'thrust_max = 7.0\nplant = "realistic:paper"'),
     ["[a] plant", "realistic:<vehicle>", "crazyflie"]),
    (("[a.trajectory_args]", "[a.controller]\nM_pos = 2.0\n[a.trajectory_args]"),
     ["[a.controller]", "unknown key 'M_pos'", "M_p", "k_theta"]),
    (("[a.trajectory_args]", "[a.controller]\nk_v = 5.0\n[a.trajectory_args]"),
     ["[a.controller]", "k_v", "5.0"]),
    (("[a.trajectory_args]", "[a.controller]\nm = 1.0\n[a.trajectory_args]"),
     ["[a.controller]", "unknown key 'm'"]),
])
def test_scenario_file_errors_name_the_field_and_the_allowed_values(tmp_path, edit, needles):
    text = _GOOD.replace(*edit, 1)
    assert text != _GOOD
    f = tmp_path / "mine.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as err:
        get_scenario("a", library=f)
    msg = str(err.value)
    assert str(f) in msg
    for n in needles:
        assert n in msg, msg


def test_scenario_file_without_the_table_or_any_table(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(_GOOD)
    with pytest.raises(ScenarioError, match=r"unknown scenario 'c'.*has the tables.*a, b"):
        get_scenario("c", library=f)
    empty = tmp_path / "empty.toml"
    empty.write_text("# nothing\n")
    with pytest.raises(ScenarioError, match="holds no scenario"):
        get_scenario("a", library=empty)
    flat = tmp_path / "flat.toml"
    flat.write_text('description = "x"\n')
    with pytest.raises(ScenarioError, match="top-level key 'description' must be a scenario"):
        get_scenario("description", library=flat)


def test_angle_range_is_drawn_per_run(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(_GOOD)
    sc = get_scenario("a", library=f)
    assert sc.thrust_limits == (0.0, 7.0)
    from mrpquad_ctrl.scenarios import draw_initial_states

    X0, _ = draw_initial_states(sc, np.random.SeedSequence(3).spawn(200))
    ang = np.degrees(2.0 * np.arccos(np.clip(np.abs(X0[:, 6]), 0.0, 1.0)))
    # 200-220 deg about x is 140-160 deg the short way
    assert ang.min() >= 140.0 - 1e-9 and ang.max() <= 160.0 + 1e-9
    assert ang.max() - ang.min() > 15.0


def test_cli_picks_a_table_of_a_two_table_file(tmp_path, capsys):
    f = tmp_path / "mine.toml"
    f.write_text(_GOOD)
    out = tmp_path / "o"
    rc = main(["-q", "compare", "--scenario-file", str(f), "--scenario", "b", "--controllers",
               "mrp_hybrid,lee_se3", "--out", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "b" and s["t_final"] == 0.5 and s["thrust_limits"] is None
    assert "q99" in s["controllers"]["lee_se3"]["metrics"]["max_pos_err"]
    assert "no clamp" in capsys.readouterr().out
    rc = main(["-q", "sweep", "--scenario-file", str(f), "--scenario", "a", "--runs", "2",
               "--controllers", "mrp_hybrid", "--out", str(tmp_path / "s")])
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert rc == 0 and s["scenario"] == "a" and s["thrust_limits"] == [0.0, 7.0]
    # two tables and no --scenario: refused, naming the tables
    rc = main(["-q", "compare", "--scenario-file", str(f), "--out", str(tmp_path / "x")])
    assert rc == 2 and "pick one with --scenario" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(_GOOD.replace("t_final = 0.5", "t_final = 0"))
    rc = main(["-q", "compare", "--scenario-file", str(bad), "--scenario", "a", "--out",
               str(tmp_path / "y")])
    err = capsys.readouterr().err
    assert rc == 2 and "[b] t_final must be a number > 0" in err and "Traceback" not in err


# ------------------------------------------------------------------ hybrid memory

def test_long_set_hybrid_jumps_to_the_short_way_no_switching_unwinds():
    """Deep in the long set (200-340 deg in set +1): the hybrid law jumps at once (one jump
    a run) and turns the short way, 360 deg - angle; without switching it turns the long
    way, at least the angle (more than 180 deg) -- and is upright later."""
    r = run_campaign("long_set", ["mrp_hybrid", "mrp_noswitch"], runs=6, seed=1, t_final=4.0)
    hyb, nos = r.metrics["mrp_hybrid"], r.metrics["mrp_noswitch"]
    long_way = 2.0 * math.pi - hyb["initial_att_err"]  # the angle in set +1
    assert np.all(hyb["n_jumps"] == 1) and np.all(nos["n_jumps"] == 0)
    assert np.all(nos["rotation_travelled"] >= long_way - 0.05)
    assert np.all(hyb["rotation_travelled"] < long_way - 0.5)
    assert np.all(hyb["time_upright"] < np.where(np.isnan(nos["time_upright"]), np.inf,
                                                 nos["time_upright"]))  # NaN: never upright


def test_spin_through_180_hybrid_goes_on_no_switching_turns_back():
    r = run_campaign("spin_through_180", ["mrp_hybrid", "mrp_noswitch"], runs=6, seed=0,
                     t_final=4.0)
    hyb, nos = r.metrics["mrp_hybrid"], r.metrics["mrp_noswitch"]
    assert np.all(hyb["n_jumps"] == 1) and np.all(hyb["set_switches"] == 1)
    assert np.all(nos["n_jumps"] == 0)
    assert np.all(nos["rotation_travelled"] > hyb["rotation_travelled"] + 0.5)


def test_noise_at_the_switching_surface_memoryless_chatters_hysteresis_does_not():
    r = run_campaign("noisy_switching_surface", ["mrp_hybrid", "mrp_memoryless"], runs=40,
                     seed=0, t_final=1.0)
    hyb, mem = r.metrics["mrp_hybrid"], r.metrics["mrp_memoryless"]
    assert np.array_equal(hyb["n_jumps"], hyb["set_switches"])
    assert mem["set_switches"].mean() > 2.0 * max(hyb["set_switches"].mean(), 0.1)


def test_cli_thrust_clamp_overrides_the_scenario(tmp_path, capsys):
    kw = ["--controllers", "lee_se3", "--t-final", "0.5"]
    assert main(["-q", "compare", "--scenario", "global", *kw, "--thrust-clamp", "off",
                 "--out", str(tmp_path / "off")]) == 0
    assert json.loads((tmp_path / "off" / "summary.json").read_text())["thrust_limits"] is None
    assert main(["-q", "compare", "--scenario", "hover", *kw, "--thrust-clamp", "on",
                 "--out", str(tmp_path / "on")]) == 0
    lim = json.loads((tmp_path / "on" / "summary.json").read_text())["thrust_limits"]
    assert lim == [0.0, pytest.approx(7.6)]  # the AR.Drone 2 rotors: hover has no thrust_max
    assert "clamped to [0, 7.6] N" in capsys.readouterr().out
    rc = main(["-q", "compare", "--scenario", "realistic_crazyflie", "--controllers",
               "mrp_hybrid", "--thrust-clamp", "on", "--out", str(tmp_path / "r")])
    assert rc == 2 and "limit the thrust themselves" in capsys.readouterr().err


def test_rotor_limit_share_on_the_realistic_plant():
    """The share of samples whose command the mixer cannot deliver, against the one-run
    simulation and the mixer's own check; NaN on the rigid body."""
    from mrpquad_models import RotorcraftParams, realistic_iosys
    from mrpquad_models.realistic import mixer_saturated, realistic_initial_state

    sc = get_scenario("realistic_crazyflie")
    r = run_campaign(sc, ["mrp_hybrid"], runs=1, seed=0, t_final=1.0)
    share = r.metrics["mrp_hybrid"]["rotor_limit_share"][0]
    rp = RotorcraftParams.from_vehicle("crazyflie")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params, plant=realistic_iosys(rp))
    one = mq.simulate_sampled(cl, realistic_initial_state(r.x0[0], rp), 1.0)
    sat = mixer_saturated(rp, one.law[:, 0:4])
    assert sat.size == 101 and 0.0 < sat[:-1].mean() < 1.0  # recovering from 120 deg
    assert share == pytest.approx(sat[:-1].mean(), abs=1e-12)  # each held over one dt
    rigid = run_campaign("upside_down", ["mrp_hybrid"], runs=1, t_final=0.5)
    assert np.isnan(rigid.metrics["mrp_hybrid"]["rotor_limit_share"][0])


# ------------------------------------------------------------------ recovery profile


def test_a_scenario_file_sets_the_controller_gains(tmp_path):
    """``[<name>.controller]`` applies over the scenario's default gains (the trajectory is
    built with them too); an explicit ``params`` argument still wins."""
    f = tmp_path / "mine.toml"
    f.write_text(_GOOD.replace("[a.trajectory_args]",
                               "[a.controller]\nM_p = 1.5\nk_theta = 80.0\n[a.trajectory_args]"))
    sc = get_scenario("a", library=f)
    assert sc.params == ControllerParams().replace(M_p=1.5, k_theta=80.0)
    assert get_scenario("a", ControllerParams(), library=f).params == ControllerParams()


def test_recovery_profile_keeps_assumption_1_and_settles_sooner():
    """global_fast: the time-scaled stiff position loop (D14) with raised and horizontally
    scaled saturation levels (D15). Assumption 1 still holds in hover, the small-signal
    polynomial is s^2 + (c_v k_p + k_v) s + k_p, every run of a 40-run campaign recovers, and
    the median settling time is below half the paper's levels' on the same starts (measured
    on 1000 runs: 1.96 s against 10.4 s)."""
    fast, paper = get_scenario("global_fast"), get_scenario("global")
    assert fast.params == paper.params.replace(k_p=25.0, k_v=2.0, c_v=0.25, M_p=2.7, M_v=2.7,
                                               xy_scale=1.6)
    assert fast.params.accel_bound > 0.4
    roots = np.roots([1.0, fast.params.c_v * fast.params.k_p + fast.params.k_v,
                      fast.params.k_p])
    assert np.all(roots.real < -4.0)
    r_fast = run_campaign(fast, ["mrp_hybrid"], runs=40, seed=2)
    r_paper = run_campaign(paper, ["mrp_hybrid"], runs=40, seed=2)
    np.testing.assert_array_equal(r_fast.x0, r_paper.x0)
    m_fast, m_paper = r_fast.metrics["mrp_hybrid"], r_paper.metrics["mrp_hybrid"]
    assert np.all(m_fast["success"] == 1.0)
    # its thrust bound (9.0 N) is above the 7.6 N clamp, and the clamp does bind: the logged
    # (applied) thrust reaches it in some runs, and never in the paper's levels' (6.1 N bound)
    assert np.any(m_fast["thrust_max"] >= fast.thrust_limits[1] - 1e-9)
    assert np.all(m_paper["thrust_max"] < fast.thrust_limits[1] - 0.5)
    assert np.nanmedian(m_fast["settle_time"]) < 0.5 * np.nanmedian(m_paper["settle_time"])


def test_hummingbird_recovery_profile_keeps_the_hover_loop_and_shrinks_the_excursion():
    """global_fast_hummingbird: the tuning rule's gains (not the preset's tuned ones) with
    only the saturation levels raised (M_p = M_v = 2, xy_scale 2.5, z_up_scale 3), so the
    law's small-signal Jacobian at hover is the rule's (finite differences);
    Assumption 1 with the integral bound holds; on the same 40 starts every run recovers and
    the largest excursion is smaller than with the rule's gains at the paper's levels."""
    from mrpquad_ctrl import control_law
    from mrpquad_ctrl.trajectory import Hover
    from mrpquad_ctrl.vehicles import load_vehicle

    fast, base = get_scenario("global_fast_hummingbird"), get_scenario("global_hummingbird")
    v = load_vehicle("hummingbird")
    rule = mq.ControllerParams.recommended(v.mass, v.inertia, v.tau_m, **v.drag_feedforward)
    assert fast.params == rule.replace(M_p=2.0, M_v=2.0, xy_scale=2.5, z_up_scale=3.0)
    base = dataclasses.replace(base, params=rule)  # the same starts with the rule's levels
    assert fast.params.accel_bound > 0.2
    r = Hover((0.0, 0.0, 1.0)).sample(0.0)
    x0 = np.r_[0.0, 0.0, 1.0, np.zeros(3), 1.0, np.zeros(6)]
    z0 = np.zeros(10)
    z0[6] = base.params.m * base.params.g  # the actuator model's trim: hover thrust (D13)
    h = 1e-6
    for k in range(6):
        dx = np.zeros(13)
        dx[k] = h
        cols = [(control_law(x0 + dx, r, 0, p, z0).u_p - control_law(x0 - dx, r, 0, p, z0).u_p)
                / (2 * h) for p in (fast.params, base.params)]
        np.testing.assert_allclose(cols[0], cols[1], atol=1e-7)
    r_fast = run_campaign(fast, ["mrp_hybrid"], runs=40, seed=3)
    r_base = run_campaign(base, ["mrp_hybrid"], runs=40, seed=3)
    np.testing.assert_array_equal(r_fast.x0, r_base.x0)
    m_fast, m_base = r_fast.metrics["mrp_hybrid"], r_base.metrics["mrp_hybrid"]
    assert np.all(m_fast["success"] == 1.0)
    assert np.max(m_fast["max_pos_err"]) < np.max(m_base["max_pos_err"])


# ------------------------------------------------------------------ mixer priority (issue 16)
_REALISTIC = """
[r]
description = "hover recovery from 170 deg on the realistic AR.Drone 2"
trajectory = "hover"
t_final = 2.0
plant = "realistic:ardrone2"
{extra}
[r.trajectory_args]
position = [0.0, 0.0, 1.0]
[r.initial]
position = "reference"
attitude = "axis_angle"
angle_deg = [150.0, 175.0]
axis = [1.0, 0.0, 0.0]
"""


def test_scenario_mixer_priority_reaches_the_campaign_plant(tmp_path):
    """``mixer_priority = "attitude"`` in a scenario file is the realistic plant's mixer in a
    campaign: the runs equal simulate_batch on RotorcraftParams(mixer_priority="attitude")
    and differ from the vehicle's default thrust-first mixer on the same starts."""
    from mrpquad_models.realistic import RotorcraftParams, realistic_initial_state

    f = tmp_path / "mix.toml"
    f.write_text(_REALISTIC.format(extra='mixer_priority = "attitude"'))
    sc = get_scenario("r", library=f)
    assert sc.mixer_priority == "attitude"
    assert sc.rotorcraft_params.mixer_priority == "attitude"
    res = run_campaign(sc, ["mrp_hybrid"], runs=4, seed=5)
    assert res.mixer_priority == "attitude"
    from mrpquad_ctrl.campaigns.campaign import summarize

    assert summarize(res)["mixer_priority"] == "attitude"
    rp = RotorcraftParams.from_vehicle("ardrone2", mixer_priority="attitude")
    X = np.array([realistic_initial_state(x, rp) for x in res.x0])
    ref = simulate_batch(X, sc.trajectory, t_final=2.0, params=sc.params, plant=rp)
    want = batch_metrics(ref)
    np.testing.assert_array_equal(res.metrics["mrp_hybrid"]["max_pos_err"],
                                  want["max_pos_err"])
    g = tmp_path / "default.toml"
    g.write_text(_REALISTIC.format(extra=""))
    assert get_scenario("r", library=g).rotorcraft_params.mixer_priority == "thrust"
    other = run_campaign(get_scenario("r", library=g), ["mrp_hybrid"], runs=4, seed=5)
    assert not np.array_equal(other.metrics["mrp_hybrid"]["max_pos_err"],
                              res.metrics["mrp_hybrid"]["max_pos_err"])


@pytest.mark.parametrize("extra,plant,words", [
    ('mixer_priority = "px4"', None, "mixer_priority must be one of 'thrust', 'attitude'"),
    ('mixer_priority = "attitude"', "rigid", "mixer_priority applies to a realistic plant"),
])
def test_scenario_mixer_priority_is_checked(tmp_path, extra, plant, words):
    f = tmp_path / "bad.toml"
    text = _REALISTIC.format(extra=extra)
    if plant:
        text = text.replace('plant = "realistic:ardrone2"', f'plant = "{plant}"')
    f.write_text(text)
    with pytest.raises(mq.errors.ScenarioError, match=words):
        get_scenario("r", library=f)


def test_vehicle_file_mixer_priority(tmp_path):
    """``[rotors] mixer_priority`` of a vehicle file sets the realistic plant's mixer; a
    value outside the two is refused with the key and the allowed values."""
    from importlib import resources

    from mrpquad_ctrl.vehicles import load_vehicle
    from mrpquad_models.realistic import RotorcraftParams

    text = (resources.files("mrpquad_ctrl") / "vehicle_data" / "crazyflie.toml").read_text()
    assert "mixer_priority" not in text
    good = tmp_path / "cf_att.toml"
    good.write_text(text.replace('[rotors]\n', '[rotors]\nmixer_priority = "attitude"\n', 1))
    assert load_vehicle(good).mixer_priority == "attitude"
    assert RotorcraftParams.from_vehicle(good).mixer_priority == "attitude"
    assert RotorcraftParams.from_vehicle("crazyflie").mixer_priority == "thrust"
    bad = tmp_path / "cf_bad.toml"
    bad.write_text(text.replace('[rotors]\n', '[rotors]\nmixer_priority = "yaw"\n', 1))
    with pytest.raises(mq.errors.ParameterError,
                       match=r"\[rotors\] mixer_priority must be one of"):
        load_vehicle(bad)


def test_thrust_max_preset_below_the_rigid_bodys_weight_is_refused(tmp_path):
    """thrust_max = "crazyflie" would clamp the 0.46 kg rigid body to the Crazyflie's 0.575 N,
    below its weight 4.51 N: refused with both numbers and the presets that carry it."""
    f = tmp_path / "cf.toml"
    f.write_text(_GOOD.replace("thrust_max = 7.0", 'thrust_max = "crazyflie"'))
    with pytest.raises(mq.errors.ScenarioError,
                       match=r"thrust_max must be a preset whose rotors carry the rigid body "
                             r"\(m g = 4\.513 N\); 'crazyflie' gives 0\.575 N.*ardrone2"):
        get_scenario("a", library=f)
