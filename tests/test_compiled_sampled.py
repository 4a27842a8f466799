"""``simulate_sampled`` as one compiled loop per run, against the per-sample Python path.

With the rigid-body plant and a :class:`~mrpquad_ctrl.hybrid.HybridController` the run is one
compiled loop (measurement, input checks, ``hybrid_step_kernel``, RK4, logging); any other
controller object takes the per-sample path through ``update``. A ``HybridController``
subclass that only forwards ``update`` takes the per-sample path with the same controller,
so the two paths are compared bit for bit: state, law rows, MRP sets, jump counts, jump
events, termination and message, the Assumption-1 warning, progress reports and the
controller's memory afterwards. The noisy measurement equals the batch simulator's run with
the same key. (Speed is measured by ``benchmarks/bench_sim.py``, not here.)
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import mrpquad_ctrl as mq
from mrpquad_ctrl.campaigns.batch import simulate_batch
from mrpquad_ctrl.errors import AssumptionWarning, ParameterError, StateError
from mrpquad_ctrl.hybrid import HybridController
from mrpquad_ctrl.scenarios import get_scenario
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory

HOVER = Hover(position=(0.0, 0.0, 1.0))


class PerSample(HybridController):
    """The same controller; overriding ``update`` selects the per-sample Python path."""

    def update(self, t, x, r):
        return super().update(t, x, r)


def axis_angle(axis, deg: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[math.cos(math.radians(deg) / 2), math.sin(math.radians(deg) / 2) * a]


def assert_same(a, b) -> None:
    assert (a.termination, a.message) == (b.termination, b.message)
    for k in ("t", "j", "x", "h", "ref", "law"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.jumps == b.jumps


def both(cl, x0, t_final, *, mrp_set=None, jump_rule=None, max_jumps=100, **kw):
    a = mq.simulate_sampled(cl, x0, t_final, h0=mrp_set, jump_rule=jump_rule,
                            max_jumps=max_jumps, **kw)
    ctrl = PerSample(cl.params, mrp_set=mrp_set, jump_rule=jump_rule, max_jumps=max_jumps)
    b = mq.simulate_sampled(cl, x0, t_final, controller=ctrl, **kw)
    return a, b


def test_paper_run_equals_the_per_sample_path():
    sc = get_scenario("paper")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    a, b = both(cl, sc.x0, 8.0)
    assert a.completed and a.t.size == 801
    assert_same(a, b)


@pytest.mark.parametrize("rule", ["paper", "v2_decrease"])
def test_jumps_equal_the_per_sample_path(rule):
    """200 deg in the original set, spinning: a switch at the first sample and more."""
    cl = mq.closed_loop_iosys(HOVER)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 200.0), w=(8.0, 0, 0))
    a, b = both(cl, x0, 3.0, mrp_set=1, jump_rule=rule)
    assert len(a.jumps) >= 1 and a.jumps[0].t == 0.0 and a.j[-1] == len(a.jumps)
    assert_same(a, b)


def test_jump_cap_and_its_stop():
    """simulate_sampled's own cap stops the run at the refused jump, on both paths alike;
    a passed controller's own cap only refuses (the run goes on)."""
    cl = mq.closed_loop_iosys(HOVER)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 200.0))
    a = mq.simulate_sampled(cl, x0, 2.0, h0=1, max_jumps=0)
    assert a.termination == "jump_cap" and a.t.size == 1 and "jump cap of 0" in a.message
    c = mq.simulate_sampled(cl, x0, 2.0, controller=HybridController(mrp_set=1, max_jumps=0))
    d = mq.simulate_sampled(cl, x0, 2.0, controller=PerSample(mrp_set=1, max_jumps=0))
    assert c.completed and not c.jumps
    assert_same(c, d)


def test_divergence_is_reported_alike():
    cl = mq.closed_loop_iosys(HOVER)
    a, b = both(cl, mq.initial_state(w=(1e150, 0.0, 0.0)), 1.0)
    assert a.termination == "diverged" and "no longer finite" in a.message
    assert_same(a, b)


def test_a_refused_sample_raises_at_the_start_and_diverges_later():
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)))  # its sampling is patched
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0))
    bad_first = cl.trajectory.sample_many

    def nan_at(k):
        def sample_many(ts):
            R = bad_first(ts)
            R[k:, 15] = np.nan
            return R
        return sample_many

    cl.trajectory.sample_many = nan_at(0)
    for ctrl in (None, PerSample(max_jumps=100)):
        with pytest.raises(StateError, match="reference sample contains NaN"):
            mq.simulate_sampled(cl, x0, 1.0, controller=ctrl)
    cl.trajectory.sample_many = nan_at(37)
    a, b = both(cl, x0, 1.0)
    assert a.termination == "diverged" and a.t.size == 37
    assert "t = 0.37 s: reference sample contains NaN" in a.message
    assert_same(a, b)


def test_assumption1_warning_once_at_the_first_violating_sample():
    cl = mq.closed_loop_iosys(PaperTrajectory())
    sample_many = cl.trajectory.sample_many

    def fast_from_half_a_second(ts):
        R = sample_many(ts)
        R[ts >= 0.5, 6:9] = (0.0, 0.0, 7.0)  # |p_d''| = 7 >= 9.81 - 2 sqrt 3
        return R

    cl.trajectory.sample_many = fast_from_half_a_second
    x0 = mq.initial_state()
    msgs = []
    for ctrl in (HybridController(), PerSample()):
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            mq.simulate_sampled(cl, x0, 1.0, controller=ctrl)
        assert [w.category for w in rec] == [AssumptionWarning] and ctrl.assumption_warned
        msgs.append(str(rec[0].message))
    assert msgs[0] == msgs[1] and "t = 0.5 s" in msgs[0]
    with warnings.catch_warnings(record=True) as rec:  # a run that stops before: no warning
        warnings.simplefilter("always")
        mq.simulate_sampled(cl, x0, 0.4)
    assert not rec


def test_progress_and_controller_memory_as_the_per_sample_path():
    cl = mq.closed_loop_iosys(HOVER)
    x0 = mq.initial_state(p=(0.0, 0.0, 1.0), q=axis_angle((1, 0, 0), 200.0), w=(8.0, 0, 0))
    seen: dict[str, list[float]] = {"c": [], "p": []}
    c, p = HybridController(mrp_set=1), PerSample(mrp_set=1)
    a = mq.simulate_sampled(cl, x0, 2.0, controller=c, progress=seen["c"].append)
    b = mq.simulate_sampled(cl, x0, 2.0, controller=p, progress=seen["p"].append)
    assert_same(a, b)
    assert seen["c"] == seen["p"] and len(seen["c"]) == 101
    assert c.memory == p.memory and c.n_jumps == len(a.jumps) >= 1


def test_measurement_noise_equals_the_batch_run_with_the_same_key():
    sc = get_scenario("noisy")
    cl = mq.closed_loop_iosys(sc.trajectory, sc.params)
    x0, key = sc.draw(np.random.SeedSequence(0).spawn(1)[0])
    a = mq.simulate_sampled(cl, x0, 2.0, noise_std=sc.noise_std, noise_key=int(key))
    b = simulate_batch(x0[None], sc.trajectory, t_final=2.0, params=sc.params,
                       noise_std=sc.noise_std, noise_keys=np.array([key]), full_log=True)
    np.testing.assert_array_equal(a.x, b.x[0])
    np.testing.assert_array_equal(a.law[:, :4], b.u[0, :, :4])
    quiet = mq.simulate_sampled(cl, x0, 2.0)
    assert not np.array_equal(quiet.x, a.x)
    with pytest.raises(ParameterError, match="noise_std"):
        mq.simulate_sampled(cl, x0, 1.0, noise_std=np.ones(3))
    with pytest.raises(ParameterError, match="noise_std needs"):
        mq.simulate_sampled(cl, x0, 1.0, controller=PerSample(), noise_std=sc.noise_std)
