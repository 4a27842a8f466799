"""The baselines lee_se3 and quat_hybrid in the batch path: simulate_batch equals the
sampled controller objects run by run, and a campaign runs every controller name."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.campaigns.batch import CONTROLLERS, LOG_CHANNELS, simulate_batch
from mrpquad_ctrl.campaigns.campaign import run_campaign, write_outputs
from mrpquad_ctrl.controllers import CONTROLLER_NAMES, make_controller
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.trajectory import Hover
from mrpquad_models import PlantParams, quadrotor_output, rk4_step

T_RUN = 2.0
DT = 0.01
SUBSTEPS = 10


def _starts() -> np.ndarray:
    """Random SO(3) starts plus 170 deg spinning outward at 40 rad/s (quat_hybrid jumps)."""
    rng = np.random.default_rng(11)
    out = []
    for _ in range(3):
        q = Rotation.random(random_state=rng).as_quat(scalar_first=True)
        out.append(mq.initial_state(p=np.add((0.0, 0.0, 1.0), rng.normal(size=3)),
                                    v=rng.normal(size=3), q=q, w=rng.uniform(-3, 3, size=3)))
    a = math.radians(170.0)
    out.append(mq.initial_state(p=(0.0, 0.0, 1.0), q=(math.cos(a / 2), math.sin(a / 2), 0, 0),
                                w=(40.0, 0.0, 0.0)))
    return np.array(out)


def _one_run(name, params, traj, x0):
    """The sampled controller object around rk4_step: states, T/tau, memory, jumps."""
    ctrl = make_controller(name, params)
    pp = PlantParams()
    n = round(T_RUN / DT)
    x = np.array(x0, dtype=float)
    X, U, H = [], [], []
    for k in range(n + 1):
        t = k * DT
        u = ctrl.update(t, quadrotor_output(x), traj.sample(t))
        X.append(x), U.append(np.r_[u.T, u.tau]), H.append(u.mrp_set)
        if k < n:
            x = rk4_step(x, u.T, u.tau, DT, SUBSTEPS, pp)
    return np.array(X), np.array(U), np.array(H), ctrl.memory.n_jumps


@pytest.mark.parametrize("name", ["lee_se3", "quat_hybrid"])
def test_batch_baseline_equals_the_sampled_controller(name):
    params = ControllerParams()
    traj = Hover(position=(0.0, 0.0, 1.0))
    X0 = _starts()
    res = simulate_batch(X0, traj, t_final=T_RUN, params=params, dt=DT, substeps=SUBSTEPS,
                         controller=name, full_log=True)
    worst = 0.0
    for i, x0 in enumerate(X0):
        X, U, H, nj = _one_run(name, params, traj, x0)
        assert res.status[i] == 0 and res.last[i] == X.shape[0] - 1
        assert res.n_jumps[i] == nj
        assert np.array_equal(res.u[i, :, 4], H)
        worst = max(worst, float(np.max(np.abs(res.x[i] - X))),
                    float(np.max(np.abs(res.u[i, :, :4] - U))))
    assert worst <= 1e-9
    if name == "quat_hybrid":
        assert res.n_jumps[-1] >= 1  # the outward-spinning start jumps
        assert np.all(res.n_jumps[:-1] >= 0)
    # the log channels are the baseline's own diagnostics
    att = res.channel("att_err")
    assert np.all((att[:, 0] >= 0.0) & (att[:, 0] <= math.pi))
    rotors = LOG_CHANNELS.index("at_rotor_limit")  # no rotors on the rigid body: NaN
    assert np.all(np.isfinite(np.delete(res.log, rotors, axis=2)))
    assert np.all(np.isnan(res.log[:, :, rotors]))


def test_a_campaign_runs_every_controller_and_writes_its_outputs(tmp_path):
    assert set(CONTROLLER_NAMES) == set(CONTROLLERS)
    r = run_campaign("global", list(CONTROLLER_NAMES), runs=20, seed=0, t_final=2.0)
    s = write_outputs(r, tmp_path)
    assert s == json.loads((tmp_path / "summary.json").read_text())
    assert set(s["controllers"]) == set(CONTROLLER_NAMES)
    for c in CONTROLLER_NAMES:
        assert np.all(np.isfinite(r.metrics[c]["max_att_err"])), c
    for f in ("runs.csv", "runs.parquet", "success_rate.png"):
        assert (tmp_path / f).stat().st_size > 0
