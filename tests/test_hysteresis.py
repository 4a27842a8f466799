"""The hysteresis study (mrpquad_ctrl.studies.hysteresis): the memoryless controller, the
chattering metrics, and the qualitative result near 180 deg under seeded attitude noise."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mrpquad_ctrl as mq
from mrpquad_ctrl.controllers import MemorylessMRPController
from mrpquad_ctrl.scenarios import PlantChoice
from mrpquad_ctrl.studies.hysteresis import (
    chatter_metrics,
    hysteresis_study,
    write_report,
)
from mrpquad_ctrl.trajectory import Hover

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _hover_loop(delta=0.06):
    # the switching logic at the measured attitude: no rotor-lag compensation (D13), whose
    # prediction moves the attitude the law sees by tau_c w (the study does the same)
    prm = mq.ControllerParams.for_vehicle("ardrone2").replace(delta=delta, tau_c=0.0)
    choice = PlantChoice("realistic", "ardrone2")
    return choice, mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)), prm,
                                        plant=choice.plant())


def test_memoryless_equals_the_hybrid_controller_away_from_180_deg():
    """From 150 deg the shortest set is never left: the memoryless run is the hybrid one."""
    choice, cl = _hover_loop()
    q = Rotation.from_euler("x", 150, degrees=True).as_quat(scalar_first=True)
    x0 = choice.initial_state(mq.initial_state(p=(0.0, 0.0, 1.0), q=q))
    hyb = mq.simulate_sampled(cl, x0, 1.0)
    mem = mq.simulate_sampled(cl, x0, 1.0, controller=MemorylessMRPController(cl.params))
    assert len(hyb.jumps) == len(mem.jumps) == 0
    np.testing.assert_array_equal(mem.law, hyb.law)


def test_memoryless_switches_where_the_hybrid_controller_keeps_its_set():
    """Started in the long set (h0 = -1 at 150 deg, |theta_err| = 1 / tan(37.5 deg) = 1.30
    > 1 + delta): the hybrid controller jumps once at the first sample; the memoryless one
    is in the shortest set from the start. Both then fly the same arc."""
    choice, cl = _hover_loop()
    q = Rotation.from_euler("x", 150, degrees=True).as_quat(scalar_first=True)
    x0 = choice.initial_state(mq.initial_state(p=(0.0, 0.0, 1.0), q=q))
    short = mq.simulate_sampled(cl, x0, 0.5).h[0]
    hyb = mq.simulate_sampled(cl, x0, 0.5, h0=-int(short))
    assert len(hyb.jumps) == 1 and hyb.h[0] == short
    with pytest.raises(mq.ParameterError, match="controller="):
        mq.simulate_sampled(cl, x0, 0.5, h0=1, controller=MemorylessMRPController(cl.params))


def test_memoryless_reports_each_change_of_the_shortest_set():
    """A rate that carries the vehicle through 180 deg: the shortest set changes at the
    crossing, the memoryless controller reports it as a jump (with the V2 of both sets)."""
    choice, cl = _hover_loop()
    q = Rotation.from_euler("x", 170, degrees=True).as_quat(scalar_first=True)
    x0 = choice.initial_state(mq.initial_state(p=(0.0, 0.0, 1.0), q=q, w=(8.0, 0.0, 0.0)))
    res = mq.simulate_sampled(cl, x0, 0.3, controller=MemorylessMRPController(cl.params))
    flips = np.count_nonzero(np.diff(res.h))
    assert flips >= 1 and len(res.jumps) == flips
    ev = res.jumps[0]
    assert ev.h_after == -ev.h_before and ev.theta_norm >= 1.0
    assert np.all(np.linalg.norm(res.diag("theta_err"), axis=1) <= 1.0 + 1e-12)
    m = chatter_metrics(res, 0.3)
    assert m["switches"] == flips


@pytest.fixture(scope="module")
def study():
    """A reduced study: 6 seeds, two sensor-class and one large noise level."""
    return hysteresis_study(noise_levels_deg=(0.3, 1.0, 10.0), seeds=range(6))


def _cell(rows, delta, noise):
    (r,) = [r for r in rows if r.delta == delta and r.noise_deg == noise]
    return r


def test_memoryless_chatters_far_more_than_the_papers_hysteresis(study):
    for noise in (0.3, 1.0):
        mem, pap = _cell(study, 0.0, noise), _cell(study, 0.06, noise)
        assert pap.switches == 0.0 and mem.switches >= 1.0
        assert mem.torque_tv_per_s > 2.0 * pap.torque_tv_per_s
        assert mem.sign_changes > pap.sign_changes
    assert all(r.diverged == 0 for r in study)


def test_larger_delta_switches_less(study):
    for noise in (0.3, 1.0, 10.0):
        sw = [_cell(study, d, noise).switches for d in (0.0, 0.06, 0.2, 0.5)]
        assert sw == sorted(sw, reverse=True), (noise, sw)
    # at 10 deg of noise the paper's band (186.7 deg) is crossed, the widest is not
    assert _cell(study, 0.06, 10.0).switches > _cell(study, 0.5, 10.0).switches == 0.0


def test_report_files(study, tmp_path):
    files = write_report(study, tmp_path / "h", window_s=0.5)
    assert [f.name for f in files] == ["hysteresis.md", "hysteresis.json", "hysteresis.png"]
    rep = json.loads(files[1].read_text(encoding="utf-8"))
    assert rep["setup"] == {"window_s": 0.5} and len(rep["rows"]) == len(study)
    assert "0 (memoryless)" in files[0].read_text(encoding="utf-8")
    data = files[2].read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000
    assert math.isfinite(rep["rows"][0]["torque_tv_per_s"])
