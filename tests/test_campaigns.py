"""Campaigns: the batch simulator equals simulate_sampled run by run; metrics on constructed
signals; the scenario library; seeded campaigns independent of chunking and backend."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.campaigns.batch import (
    CONTROLLERS,
    LOG_CHANNELS,
    STATUS_BAD_START,
    STATUS_DIVERGED,
    STATUS_OK,
    simulate_batch,
)
from mrpquad_ctrl.campaigns.campaign import run_campaign, summarize, write_outputs
from mrpquad_ctrl.campaigns.metrics import run_metrics
from mrpquad_ctrl.errors import ParameterError, ScenarioError, StateError
from mrpquad_ctrl.scenarios import get_scenario, scenario_names
from mrpquad_ctrl.trajectory import Hover

T_SHORT = 3.0


def _random_starts(n: int, seed: int, p0=(0.0, 0.0, 1.0)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = Rotation.random(random_state=rng).as_quat(scalar_first=True)
        out.append(mq.initial_state(p=np.add(p0, rng.normal(size=3)), v=rng.normal(size=3),
                                    q=q, w=rng.uniform(-10, 10, size=3)))
    return np.array(out)


def _spinning() -> np.ndarray:
    """120 deg about x spinning outward at 100 rad/s (jumps at t = 0.02 s)."""
    a = math.radians(120.0)
    return mq.initial_state(p=(0.0, 0.0, 1.0), q=(math.cos(a / 2), math.sin(a / 2), 0.0, 0.0),
                            w=(100.0, 0.0, 0.0))


def _assert_equal_to_one_run(cl, X0, res, h0=None, tol=1e-9):
    worst = 0.0
    for i, x0 in enumerate(X0):
        r = mq.simulate_sampled(cl, x0, T_SHORT, h0=h0)
        n = r.t.size
        assert res.last[i] == n - 1
        assert res.n_jumps[i] == len(r.jumps)
        worst = max(worst, float(np.max(np.abs(r.x - res.x[i, :n]))),
                    float(np.max(np.abs(r.law[:, :4] - res.u[i, :n, :4]))))
        assert np.array_equal(r.h, res.u[i, :n, 4])
        assert np.all(np.isnan(res.x[i, n:]))
    assert worst <= tol
    return worst


def test_batch_equals_simulate_sampled_paper_and_random_starts():
    sc = get_scenario("paper")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    X0 = np.vstack([np.asarray(sc.x0)[None], _random_starts(5, 3, p0=(2.0, 0.0, 0.5))])
    res = simulate_batch(X0, sc.trajectory, t_final=T_SHORT, params=sc.params, full_log=True)
    assert np.all(res.status == STATUS_OK)
    _assert_equal_to_one_run(cl, X0, res)


def test_batch_equals_simulate_sampled_with_jumps():
    traj = Hover(position=(0.0, 0.0, 1.0))
    cl = mq.closed_loop_iosys(traj)
    X0 = np.vstack([_spinning()[None], _random_starts(6, 11)])
    res = simulate_batch(X0, traj, t_final=T_SHORT, h0=1, full_log=True)
    assert res.n_jumps.sum() >= 3  # the test must exercise the jump path
    _assert_equal_to_one_run(cl, X0, res, h0=1)


def test_variants_differ_as_defined_and_memoryless_takes_the_shortest_set():
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = np.vstack([_spinning()[None]] * 1)
    out = {c: simulate_batch(X0, traj, t_final=1.0, controller=c, h0=1, full_log=True)
           for c in CONTROLLERS}
    assert out["mrp_hybrid"].n_jumps[0] >= 1
    assert out["mrp_noswitch"].n_jumps[0] == 0
    assert np.all(out["mrp_noswitch"].u[0, :, 4] == 1.0)
    # memoryless: the set of the law with h = 0 at every sample (|theta| <= 1)
    res = out["mrp_memoryless"]
    for k in (0, 10, 50):
        y = res.x[0, k].copy()
        y[6:10] /= np.linalg.norm(y[6:10])
        assert res.u[0, k, 4] == mq.control_law(y, traj.sample(k * 0.01), 0).h


def test_divergence_is_flagged_per_run_and_leaves_the_others_alone():
    traj = Hover(position=(0.0, 0.0, 1.0))
    good = _random_starts(2, 5)
    bad = mq.initial_state(p=(0.0, 0.0, 1.0), w=(1e154, 0.0, 0.0))
    X0 = np.vstack([good[0], bad, good[1]])
    res = simulate_batch(X0, traj, t_final=1.0, full_log=True)
    assert res.status[1] in (STATUS_DIVERGED, STATUS_BAD_START)
    assert res.status[0] == res.status[2] == STATUS_OK
    ref = simulate_batch(good, traj, t_final=1.0, full_log=True)
    assert np.array_equal(ref.x[1], res.x[2])


def test_batch_rejects_bad_input():
    traj = Hover()
    with pytest.raises(StateError):
        simulate_batch(np.zeros((2, 13)), traj, t_final=1.0)
    with pytest.raises(ParameterError, match="unknown controller"):
        simulate_batch(_random_starts(1, 0), traj, t_final=1.0, controller="pid")
    with pytest.raises(ParameterError, match="log_every"):
        simulate_batch(_random_starts(1, 0), traj, t_final=1.0, log_every=7)
    with pytest.raises(ParameterError, match="noise_keys"):
        simulate_batch(_random_starts(1, 0), traj, t_final=1.0, noise_std=np.ones(13))


def test_decimated_log_is_the_full_log_subsampled():
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = _random_starts(3, 8)
    full = simulate_batch(X0, traj, t_final=1.0)
    dec = simulate_batch(X0, traj, t_final=1.0, log_every=10)
    assert dec.t.size == 11 and dec.t[-1] == pytest.approx(1.0)
    assert np.array_equal(full.log[:, ::10], dec.log, equal_nan=True)


# ------------------------------------------------------------------ metrics, known answers


def _channels(K: int, **over) -> dict[str, np.ndarray]:
    base = {"pos_err": np.full((1, K), 0.01), "att_err": np.zeros((1, K)),
            "att_rate": np.zeros((1, K)), "T": np.full((1, K), 5.0),
            "tau_sq": np.zeros((1, K)), "sat_p": np.zeros((1, K))}
    base.update({k: np.asarray(v, float).reshape(1, K) for k, v in over.items()})
    return base


def test_metrics_on_constructed_signals():
    t = np.arange(11.0)  # 0 .. 10 s, 1 s apart
    ch = _channels(11, pos_err=np.full(11, 2.0), att_err=np.r_[math.pi / 2, np.zeros(10)],
                   att_rate=np.full(11, math.pi / 10), sat_p=np.r_[np.ones(3), np.zeros(8)],
                   tau_sq=np.full(11, 0.5))
    m = run_metrics(t, ch, np.array([True]), np.array([2]))
    assert m["rms_pos_err"][0] == pytest.approx(2.0)
    assert m["max_pos_err"][0] == 2.0 and m["final_pos_err"][0] == 2.0
    assert np.isnan(m["settle_time"][0])  # never below 5 cm
    assert m["int_T2"][0] == pytest.approx(250.0)  # 25 N^2 held over 10 s
    assert m["int_tau2"][0] == pytest.approx(5.0)
    assert m["time_saturated"][0] == pytest.approx(3.0)
    assert m["rotation_travelled"][0] == pytest.approx(math.pi)
    assert m["excess_rotation"][0] == pytest.approx(math.pi / 2)
    assert m["max_att_err"][0] == pytest.approx(90.0)
    assert m["n_jumps"][0] == 2 and m["success"][0] == 0.0
    assert m["thrust_min"][0] == m["thrust_max"][0] == 5.0


def test_settling_time_interpolates_and_success_needs_completion():
    t = np.arange(6.0)
    e = np.array([0.1, 0.08, 0.06, 0.04, 0.02, 0.0])
    m = run_metrics(t, _channels(6, pos_err=e), np.array([True]), np.array([0]))
    assert m["settle_time"][0] == pytest.approx(2.5)  # 0.06 -> 0.04 crosses 5 cm half way
    assert m["rms_pos_err"][0] == pytest.approx(math.sqrt(
        np.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2)) / 5.0))
    assert m["success"][0] == 1.0
    stopped = e.copy()
    stopped[4:] = np.nan  # a diverged run: rows after the stop are NaN
    m = run_metrics(t, _channels(6, pos_err=stopped), np.array([False]), np.array([0]))
    assert m["success"][0] == 0.0 and np.isnan(m["settle_time"][0])
    assert m["final_pos_err"][0] == 0.04 and m["max_pos_err"][0] == 0.1
    att = _channels(6, pos_err=e, att_err=np.full(6, math.radians(6.0)))
    assert run_metrics(t, att, np.array([True]), np.array([0]))["success"][0] == 0.0


# ------------------------------------------------------------------ library and campaigns


def test_library_lists_the_scenarios_and_aggressive_is_at_90_percent_of_the_bound():
    names = scenario_names()
    for n in ("paper", "upside_down", "beyond_180", "tumbling", "aggressive", "noisy",
              "global", "realistic_ardrone2"):
        assert n in names
    sc = get_scenario("aggressive")
    assert sc.trajectory.max_accel() == pytest.approx(0.9 * sc.params.accel_bound)
    with pytest.raises(ScenarioError, match="library has"):
        get_scenario("nope")
    x0, _ = get_scenario("beyond_180").draw(np.random.SeedSequence(0))
    assert 2.0 * math.degrees(math.acos(abs(x0[6]))) == pytest.approx(175.0)  # 185 = -175
    assert x0[10] == pytest.approx(5.0)
    assert get_scenario("beyond_180").mrp_set == 1  # 185 deg in the original set: |θ| < 1 + δ
    g, _ = get_scenario("global").draw(np.random.SeedSequence(1))
    assert np.linalg.norm(g[3:6]) <= 5.0 and np.linalg.norm(g[10:13]) <= 10.0


def test_campaign_is_reproducible_and_independent_of_chunking(tmp_path):
    kw = {"runs": 20, "seed": 7, "t_final": 3.0}
    a = run_campaign("global", ["mrp_hybrid", "mrp_noswitch"], chunk_size=20, **kw)
    b = run_campaign("global", ["mrp_hybrid", "mrp_noswitch"], chunk_size=6, **kw)
    for c in a.controllers:
        for k, v in a.metrics[c].items():
            assert np.array_equal(v, b.metrics[c][k], equal_nan=True), (c, k)
    other = run_campaign("global", ["mrp_hybrid"], runs=20, seed=8, t_final=3.0)
    assert not np.array_equal(a.x0, other.x0)
    s = write_outputs(a, tmp_path)
    assert s == json.loads((tmp_path / "summary.json").read_text())
    assert set(s["controllers"]) == {"mrp_hybrid", "mrp_noswitch"}
    for f in ("runs.csv", "runs.parquet", "success_rate.png", "settling_time.png",
              "rotation_travelled.png"):
        assert (tmp_path / f).stat().st_size > 0
    import pyarrow.parquet as pq

    tab = pq.read_table(tmp_path / "runs.parquet")
    assert tab.num_rows == 40
    assert summarize(a)["controllers"]["mrp_hybrid"]["success_rate"] == a.success_rate(
        "mrp_hybrid")


def test_noisy_runs_depend_on_their_own_seed_only():
    a = run_campaign("noisy", ["mrp_hybrid"], runs=4, seed=3, t_final=1.0, chunk_size=4)
    b = run_campaign("noisy", ["mrp_hybrid"], runs=4, seed=3, t_final=1.0, chunk_size=1)
    m, n = a.metrics["mrp_hybrid"], b.metrics["mrp_hybrid"]
    assert np.array_equal(m["rms_pos_err"], n["rms_pos_err"])
    assert np.unique(m["rms_pos_err"]).size == 4  # same x0, different noise


def test_dask_backend_equals_local():
    distributed = pytest.importorskip("dask.distributed")
    kw = {"runs": 8, "seed": 5, "t_final": 1.0, "chunk_size": 3}
    local = run_campaign("tumbling", ["mrp_hybrid"], **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  worker_dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_campaign("tumbling", ["mrp_hybrid"], backend="dask", scheduler=client,
                              **kw)
    for k, v in local.metrics["mrp_hybrid"].items():
        assert np.array_equal(v, remote.metrics["mrp_hybrid"][k], equal_nan=True), k


@pytest.mark.parametrize("vehicle", ["crazyflie", "ardrone2"])
def test_realistic_batch_equals_simulate_sampled_run_by_run(vehicle):
    """The realistic plant in the compiled batch: every run equal to ``simulate_sampled`` on
    ``realistic_iosys`` (state, rotor speeds, commands, MRP set), on random global starts that
    drive the rotors into their limits (the rotor-limit channel must see it)."""
    from mrpquad_models import RotorcraftParams, realistic_iosys
    from mrpquad_models.realistic import mixer_saturated, realistic_initial_state

    rp = RotorcraftParams.from_vehicle(vehicle)
    params = mq.ControllerParams.for_vehicle(vehicle)
    traj = Hover(position=(0.0, 0.0, 1.0))
    cl = mq.closed_loop_iosys(traj, params, plant=realistic_iosys(rp))
    X0 = np.array([realistic_initial_state(x, rp) for x in _random_starts(5, 21)])
    res = simulate_batch(X0, traj, t_final=T_SHORT, params=params, full_log=True, plant=rp)
    assert np.all(res.status == STATUS_OK)
    worst = 0.0
    limit = LOG_CHANNELS.index("at_rotor_limit")
    for i, x0 in enumerate(X0):
        r = mq.simulate_sampled(cl, x0, T_SHORT)
        n = r.t.size
        assert res.last[i] == n - 1 and res.x.shape[2] == 17
        worst = max(worst, float(np.max(np.abs(r.x - res.x[i, :n]))),
                    float(np.max(np.abs(r.law[:, :4] - res.u[i, :n, :4]))))
        assert np.array_equal(r.h, res.u[i, :n, 4])
        sat = mixer_saturated(rp, r.law[:, :4])
        np.testing.assert_array_equal(res.log[i, :n, limit], sat.astype(float))
    assert worst == 0.0  # the same kernels in the same order: bit for bit
    # the law's thrust bound at a hover reference (no reference acceleration, no drag
    # feed-forward): T = m |u_p| <= m (g + sqrt(3) (M_p + M_v + M_i)), below the rotors' total
    bound = params.m * (params.g + math.sqrt(3.0) * (params.M_p + params.M_v + params.M_i))
    T = res.log[:, :, LOG_CHANNELS.index("T")]
    assert np.nanmax(T) <= bound * (1.0 + 1e-12) and bound <= 4.0 * rp.f_max
    assert np.nansum(res.log[:, :, limit]) >= 5  # the rotors did hit their limits
    rigid = simulate_batch(X0[:, :13], traj, t_final=0.1, params=params)
    assert np.all(np.isnan(rigid.log[:, :, limit]))


def test_realistic_batch_rejects_bad_input():
    from mrpquad_models import RotorcraftParams

    rp = RotorcraftParams.from_vehicle("crazyflie")
    traj = Hover(position=(0.0, 0.0, 1.0))
    x13 = mq.initial_state(p=(0.0, 0.0, 1.0))
    with pytest.raises(StateError, match=r"\(N, 17\).*realistic plant"):
        simulate_batch(x13[None], traj, t_final=0.1, plant=rp)
    with pytest.raises(StateError, match="rotor speeds of run 0"):
        simulate_batch(np.r_[x13, [np.nan] * 4][None], traj, t_final=0.1, plant=rp)
    with pytest.raises(ParameterError, match="realistic plant only"):
        simulate_batch(x13[None], traj, t_final=0.1, wind=(1.0, 0.0, 0.0))
    with pytest.raises(ParameterError, match="PlantParams.*RotorcraftParams"):
        simulate_batch(x13[None], traj, t_final=0.1, plant="crazyflie")


def test_realistic_scenarios_run_every_controller_in_the_batch():
    """A realistic library scenario runs under every controller (the compiled batch)."""
    r = run_campaign("realistic_ardrone2", list(CONTROLLERS), runs=2, seed=0, t_final=0.5)
    for c in CONTROLLERS:
        assert np.all(np.isfinite(r.metrics[c]["max_pos_err"])), c


def test_mrp_hybrid_succeeds_in_every_run_of_a_small_global_campaign():
    """The paper's global claim on a small campaign: 40 hover recoveries from attitudes
    uniform on SO(3) (incl. upside down), |v| <= 5 m/s, |w| <= 10 rad/s, all within 30 s."""
    r = run_campaign("global", ["mrp_hybrid"], runs=40, seed=11)
    m = r.metrics["mrp_hybrid"]
    assert r.success_rate("mrp_hybrid") == 1.0, m["final_pos_err"][m["success"] == 0]


@pytest.mark.slow
def test_global_campaign_1000_runs():
    r = run_campaign("global", list(CONTROLLERS), runs=1000, seed=0)
    assert r.success_rate("mrp_hybrid") == 1.0
    for c in r.controllers:
        assert r.success_rate(c) > 0.5


def test_beyond_180_hysteresis_keeps_the_set_while_memoryless_takes_the_short_way():
    r = run_campaign("beyond_180", ["mrp_hybrid", "mrp_memoryless"], runs=1, seed=0,
                     t_final=4.0)
    hyb, mem = r.metrics["mrp_hybrid"], r.metrics["mrp_memoryless"]
    assert hyb["n_jumps"][0] == 0
    # the hybrid memory keeps set +1 (185 deg and more), the memoryless law turns 175 deg
    assert hyb["rotation_travelled"][0] > math.radians(185.0)
    assert mem["rotation_travelled"][0] < math.radians(180.0)


def test_a_law_kernel_joins_the_table_through_kernel_step(monkeypatch):
    """The plug-in path of the baselines: a law-signature kernel wrapped by kernel_step (the
    sample every baseline controller runs). With the MRP law itself (no controller states),
    no jump margin and the start set +1 it is the no-switching variant, bit for bit."""
    from numba import njit

    from mrpquad_ctrl.campaigns import batch
    from mrpquad_ctrl.hybrid import kernel_step
    from mrpquad_ctrl.law import N_Z, law_kernel

    z0 = np.zeros(N_Z)

    @njit
    def mrp_law(x, r, h, P, out):  # the law-signature kernel: no controller states
        law_kernel(x, r, z0, h, P, out)

    monkeypatch.setitem(batch.CONTROLLERS, "mrp_law_only",
                        batch.BatchController(kernel_step(mrp_law, -1, -1), "never", "test"))
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = np.vstack([_spinning()[None], _random_starts(2, 4)])
    a = simulate_batch(X0, traj, t_final=0.5, controller="mrp_law_only", full_log=True)
    b = simulate_batch(X0, traj, t_final=0.5, controller="mrp_noswitch", h0=1, full_log=True)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)


# --------------------------------------------------------------------------- continuous campaigns
def test_grid_rows_take_the_grid_prefix_and_the_post_jump_row():
    from mrpquad_ctrl.campaigns.campaign import _grid_rows

    t = np.array([0.0, 0.01, 0.015, 0.015, 0.02, 0.03, 0.03, 0.04])  # jump rows at 0.015, 0.03
    assert _grid_rows(t, 0.01, 5).tolist() == [0, 1, 4, 6, 7]
    assert _grid_rows(t, 0.01, 8).tolist() == [0, 1, 4, 6, 7]  # stops where the run stopped
    assert _grid_rows(np.array([0.0, 0.02]), 0.01, 3).tolist() == [0]


def test_continuous_campaign_succeeds_and_agrees_with_the_sampled_one():
    """The same 16 starts of the ``global`` scenario, continuous hybrid loop (jumps located
    as events, compiled DOP853) against the 100 Hz sampled batch: both succeed everywhere,
    no run jumps, and settling times agree to the ZOH effect (< 1 s; the sampled loop
    converges to the continuous one at first order in dt, tests/test_flow.py)."""
    kw = {"runs": 16, "seed": 5}
    c = run_campaign("global", ["mrp_hybrid"], simulator="continuous", chunk_size=3, **kw)
    s = run_campaign("global", ["mrp_hybrid"], **kw)
    mc, ms = c.metrics["mrp_hybrid"], s.metrics["mrp_hybrid"]
    assert c.simulator == "continuous" and summarize(c)["simulator"] == "continuous"
    assert mc["success"].all() and ms["success"].all()
    assert np.array_equal(mc["n_jumps"], ms["n_jumps"])
    assert np.max(np.abs(mc["settle_time"] - ms["settle_time"])) < 1.0
    assert np.max(np.abs(mc["initial_att_err"] - ms["initial_att_err"])) < 1e-12
    # chunking and worker processes do not change a continuous campaign
    c2 = run_campaign("global", ["mrp_hybrid"], simulator="continuous", chunk_size=16,
                      workers=1, **kw)
    c3 = run_campaign("global", ["mrp_hybrid"], simulator="continuous", workers=3, **kw)
    for k in mc:
        np.testing.assert_array_equal(mc[k], c2.metrics["mrp_hybrid"][k])
        np.testing.assert_array_equal(mc[k], c3.metrics["mrp_hybrid"][k])
    with pytest.raises(ParameterError, match="workers"):
        run_campaign("global", ["mrp_hybrid"], simulator="continuous", workers=0, **kw)


@pytest.mark.parametrize(("scenario", "controller", "match"), [
    ("global", "mrp_memoryless", "Zeno"),
    ("global", "lee_se3", "only mrp_hybrid has a continuous"),
    ("noisy", "mrp_hybrid", "measurement noise"),
    ("realistic_ardrone2", "mrp_hybrid", "plant realistic:ardrone2"),
])
def test_continuous_campaign_refuses_what_it_cannot_run(scenario, controller, match):
    with pytest.raises(ParameterError, match=match):
        run_campaign(scenario, [controller], runs=1, simulator="continuous")
    with pytest.raises(ParameterError, match="simulator must be one of"):
        run_campaign("global", ["mrp_hybrid"], runs=1, simulator="rk4")
