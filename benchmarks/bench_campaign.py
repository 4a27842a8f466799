"""Benchmark of the campaign batch simulator and of the compiled continuous right-hand side.

Run: ``python benchmarks/bench_campaign.py [--runs 1000] [--t-final 30] [--subset 20]``.

1. ``simulate_batch``: ``--runs`` runs of the ``global`` library scenario (hover recovery from
   uniform SO(3) attitudes), ``--t-final`` s sampled at 100 Hz, plant RK4 x10, all cores
   (numba ``prange``), against ``simulate_sampled`` run one at a time on ``--subset`` of the
   same runs, scaled to ``--runs``. The batch is timed after one warm-up call (compilation
   excluded; printed separately). The maximum deviation batch vs one-run on the subset is
   printed (the batch is the same computation: 0 expected, <= 1e-9 required by the tests).
2. The continuous paper run (60 s, DOP853 rtol 1e-9, atol 1e-10): ``simulate_hybrid`` with
   its compiled flow (``mrpquad_ctrl.flow``: integrator, law, plant and reference compiled
   together) vs ``control.input_output_response`` on the same ``cl.sys`` (MRP set fixed to
   the shortest one at x0, same solver and tolerances), vs ``simulate_hybrid(fast=False)``
   (solve_ivp on python-control's dynamics) and vs ``solve_ivp`` on the compiled right-hand
   side alone (the previous fast path).

3. The realistic plant in the batch (``--realistic crazyflie ...``): the same starts and
   gains on the rigid batch and on the realistic batch (the target: realistic <= 3x rigid per
   simulated run-second), and the one-run path (``simulate_sampled`` on ``realistic_iosys``).

4. A continuous campaign: ``--continuous-runs`` runs of ``global`` (30 s) by
   ``run_campaign(simulator="continuous")`` on one worker and on one worker process per
   core (the scaling, same run), and against the same starts with python-control's
   right-hand side (``simulate_hybrid(fast=False)``, measured on ``--subset`` runs, scaled).

Not a test: nothing is asserted; targets are printed with "met" / "MISSED".
"""

from __future__ import annotations

import argparse
import os
import time

import control as ct
import numba
import numpy as np
from scipy.integrate import solve_ivp

from mrpquad_ctrl.campaigns.batch import simulate_batch
from mrpquad_ctrl.campaigns.campaign import run_campaign
from mrpquad_ctrl.hybrid import shortest_set
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.scenarios import draw_initial_states, get_scenario
from mrpquad_ctrl.simulate import (
    _compiled_plant,
    _fast_dynamics,
    simulate_hybrid,
    simulate_sampled,
)
from mrpquad_models.quadrotor import PlantParams

TARGET_BATCH_S = 5.0
TARGET_CONT_RATIO = 10.0
SOLVER = {"method": "DOP853", "rtol": 1e-9, "atol": 1e-10}


def _timed(fn):
    t0 = time.perf_counter()
    res = fn()
    return time.perf_counter() - t0, res


def bench_batch(runs: int, t_final: float, subset: int) -> None:
    sc = get_scenario("global")
    X0, _ = draw_initial_states(sc, np.random.SeedSequence(0).spawn(runs))
    t_c, _ = _timed(lambda: simulate_batch(X0[:2], sc.trajectory, t_final=0.02))
    t_b, res = _timed(lambda: simulate_batch(X0, sc.trajectory, t_final=t_final,
                                             params=sc.params))
    sub = simulate_batch(X0[:subset], sc.trajectory, t_final=t_final, params=sc.params,
                         full_log=True)
    cl = closed_loop_iosys(sc.trajectory, sc.params)
    t_one, dev = 0.0, 0.0
    for i in range(subset):
        dt, r = _timed(lambda i=i: simulate_sampled(cl, X0[i], t_final))
        t_one += dt
        n = r.t.size
        dev = max(dev, float(np.max(np.abs(r.x - sub.x[i, :n]))))
    t_one_all = t_one / subset * runs
    samples = runs * (round(t_final / 0.01) + 1)
    print(f"batch: {runs} runs x {t_final:g} s at 100 Hz, RK4 x10, {numba.get_num_threads()} "
          f"threads on {os.cpu_count()} cores")
    print(f"  compile + first call          {t_c:8.2f} s")
    print(f"  simulate_batch                {t_b:8.2f} s  ({samples / t_b / 1e6:.2f} M samples/s;"
          f" target <= {TARGET_BATCH_S:g} s: {'met' if t_b <= TARGET_BATCH_S else 'MISSED'})")
    print(f"  simulate_sampled one by one   {t_one_all:8.1f} s  (measured on {subset} runs, "
          f"{t_one / subset * 1e3:.0f} ms each, scaled)")
    print(f"  ratio                         {t_one_all / t_b:8.1f} x")
    print(f"  max |x_batch - x_one-run| on the subset: {dev:.3g}")
    print(f"  completed {np.mean(res.status == 0) * 100:.1f} %, jumps in "
          f"{np.mean(res.n_jumps > 0) * 100:.1f} % of runs")


def bench_realistic_batch(runs: int, t_final: float, subset: int, vehicle: str) -> None:
    """The realistic plant in the batch against the rigid batch on the same starts and gains
    (cost per simulated run-second, same run), and against the one-run path it replaced
    (``simulate_sampled`` on ``realistic_iosys``, measured on ``subset`` runs, scaled)."""
    from mrpquad_models import RotorcraftParams, realistic_iosys
    from mrpquad_models.realistic import realistic_initial_state

    sc = get_scenario("global")
    rp = RotorcraftParams.from_vehicle(vehicle)
    prm = ControllerParams.for_vehicle(vehicle)
    X0, _ = draw_initial_states(sc, np.random.SeedSequence(0).spawn(runs))
    XR = np.array([realistic_initial_state(x, rp) for x in X0])
    pp = PlantParams(m=rp.mass, J=rp.J, g=rp.g, k_norm=rp.k_norm)
    simulate_batch(X0[:2], sc.trajectory, t_final=0.02, params=prm, plant=pp)
    simulate_batch(XR[:2], sc.trajectory, t_final=0.02, params=prm, plant=rp)
    t_rig, _ = _timed(lambda: simulate_batch(X0, sc.trajectory, t_final=t_final, params=prm,
                                             plant=pp))
    t_rl, res = _timed(lambda: simulate_batch(XR, sc.trajectory, t_final=t_final,
                                              params=prm, plant=rp))
    cl = closed_loop_iosys(sc.trajectory, prm, plant=realistic_iosys(rp))
    t_one = sum(_timed(lambda i=i: simulate_sampled(cl, XR[i], t_final))[0]
                for i in range(subset)) / subset * runs
    per = runs * t_final
    print(f"realistic batch ({vehicle}): {runs} runs x {t_final:g} s, recommended gains")
    print(f"  rigid batch                   {t_rig:8.2f} s  ({t_rig / per * 1e6:.1f} us per "
          f"simulated run-second)")
    print(f"  realistic batch               {t_rl:8.2f} s  ({t_rl / per * 1e6:.1f} us per "
          f"simulated run-second)")
    ratio = t_rl / t_rig
    print(f"  realistic / rigid             {ratio:8.2f} x  (target <= 3: "
          f"{'met' if ratio <= 3.0 else 'MISSED'})")
    print(f"  one-run path (scaled)         {t_one:8.1f} s  ({t_one / t_rl:.0f} x the batch)")
    print(f"  completed {np.mean(res.status == 0) * 100:.1f} %")


def bench_continuous(t_final: float) -> None:
    sc = get_scenario("paper")
    cl = closed_loop_iosys(sc.trajectory, sc.params)
    x0 = np.asarray(sc.x0)
    h = shortest_set(x0, sc.trajectory.sample(0.0), sc.params.as_array())
    T = np.arange(0.0, t_final + 0.005, 0.01)
    t_comp = time.perf_counter()
    simulate_hybrid(cl, x0, 0.05)  # compile (or load the compiled kernels from the cache)
    t_comp = time.perf_counter() - t_comp
    runs = [_timed(lambda: simulate_hybrid(cl, x0, t_final, **SOLVER)) for _ in range(3)]
    t_fast, res_f = min(runs, key=lambda r: r[0])
    dynamics, _ = _fast_dynamics(cl, _compiled_plant(cl), cl.params.delta, "paper")
    t_rhs = min(_timed(lambda: solve_ivp(lambda t, x: dynamics(t, x, h), (0.0, t_final), x0,
                                         t_eval=T[1:], **SOLVER))[0] for _ in range(2))
    t_slow, res_s = _timed(lambda: simulate_hybrid(cl, x0, t_final, fast=False, **SOLVER))
    t_ct, resp = _timed(lambda: ct.input_output_response(
        cl.sys, T=T, U=0, X0=x0, params={"mrp_set": h}, solve_ivp_kwargs=SOLVER))
    n = min(res_f.t.size, res_s.t.size)
    ratio = t_ct / t_fast
    print(f"continuous paper run, {t_final:g} s, DOP853 rtol 1e-9 ({len(res_f.jumps)} jumps)")
    print(f"  ct.input_output_response      {t_ct:8.3f} s")
    print(f"  simulate_hybrid(fast=False)   {t_slow:8.3f} s  (solve_ivp on cl.sys.dynamics)")
    print(f"  solve_ivp + compiled rhs      {t_rhs:8.3f} s  (best of 2; no event function)")
    print(f"  simulate_hybrid (compiled)    {t_fast:8.3f} s  (best of 3; {res_f.solver}; "
          f"first call {t_comp:.2f} s)")
    print(f"  ratio vs input_output_response {ratio:7.1f} x  (target >= {TARGET_CONT_RATIO:g}x: "
          f"{'met' if ratio >= TARGET_CONT_RATIO else 'MISSED'}); {t_slow / t_fast:.1f}x vs "
          f"fast=False, {t_rhs / t_fast:.1f}x vs solve_ivp + compiled rhs")
    print(f"  max |x_fast - x_slow|: {np.max(np.abs(res_f.x[:n] - res_s.x[:n])):.3g}; "
          f"vs input_output_response (no jumps there): "
          f"{np.max(np.abs(res_f.x[:T.size, :3] - resp.states.T[:res_f.t.size, :3])):.3g} m")


def _spin(n: int) -> int:
    """Pure-Python busy work (the machine's parallel-capacity probe)."""
    acc = 0
    for i in range(n):
        acc += i * i
    return acc


def machine_scaling(workers: int, n: int = 4_000_000) -> float:
    """Speed-up of ``workers`` processes over one on trivially parallel busy work, measured
    now: the most any process-parallel campaign can show on this machine at this moment."""
    import multiprocessing as mp

    t_serial = _timed(lambda: [_spin(n) for _ in range(workers)])[0]
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Pool(workers) as pool:
        t_par = _timed(lambda: pool.map(_spin, [n] * workers))[0]
    return t_serial / t_par


def bench_continuous_campaign(runs: int, subset: int) -> None:
    """A continuous campaign (``run_campaign(simulator="continuous")``) on one worker and on
    one worker process per core, measured in the same run (the scaling, target >= 1.8x on
    2 cores), against the same starts one at a time with python-control's right-hand side
    (``simulate_hybrid(fast=False)``, measured on ``subset`` runs and scaled)."""
    sc = get_scenario("global")
    X0, _ = draw_initial_states(sc, np.random.SeedSequence(0).spawn(runs))
    cores = os.cpu_count() or 1
    run_campaign("global", ["mrp_hybrid"], 2, 0, simulator="continuous", t_final=0.1,
                 workers=1)
    t_one, res1 = _timed(lambda: run_campaign("global", ["mrp_hybrid"], runs, 0,
                                              simulator="continuous", workers=1))
    t_c, res = _timed(lambda: run_campaign("global", ["mrp_hybrid"], runs, 0,
                                           simulator="continuous", workers=cores))
    same = all(np.array_equal(res1.metrics["mrp_hybrid"][k], res.metrics["mrp_hybrid"][k],
                              equal_nan=True) for k in res.metrics["mrp_hybrid"])
    cl = closed_loop_iosys(sc.trajectory, sc.params)
    t_slow = _timed(lambda: [simulate_hybrid(cl, x, sc.t_final, fast=False)
                             for x in X0[:subset]])[0]
    scale = runs / subset
    print(f"continuous campaign: {runs} runs of 'global' x {sc.t_final:g} s, mrp_hybrid, "
          f"events located; load average {'/'.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"  run_campaign(..., workers=1)         {t_one:8.2f} s  "
          f"(success {100 * res1.success_rate('mrp_hybrid'):.1f} %)")
    print(f"  run_campaign(..., workers={cores})         {t_c:8.2f} s  "
          f"(results {'identical' if same else 'DIFFER'})")
    probe = machine_scaling(cores)
    target = 1.8 if cores >= 2 else 1.0
    print(f"  scaling {cores} workers / 1 worker     {t_one / t_c:8.2f} x  (target >= "
          f"{target:g}x on 2 cores: {'met' if t_one / t_c >= target else 'MISSED'})")
    print(f"  machine probe: trivially parallel busy work scales {probe:.2f} x on {cores} "
          f"processes right now (the ceiling any campaign can show here)")
    print(f"  python-control rhs (fast=False)      {t_slow * scale:8.1f} s  (measured on "
          f"{subset} runs, scaled); ratio {t_slow * scale / t_c:.1f} x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--t-final", type=float, default=30.0)
    ap.add_argument("--subset", type=int, default=20)
    ap.add_argument("--continuous-t-final", type=float, default=60.0)
    ap.add_argument("--skip-continuous", action="store_true")
    ap.add_argument("--continuous-runs", type=int, default=200)
    ap.add_argument("--realistic", nargs="*", default=["crazyflie"],
                    help="presets whose realistic plant is benchmarked in the batch")
    a = ap.parse_args()
    bench_batch(a.runs, a.t_final, a.subset)
    for vehicle in a.realistic:
        bench_realistic_batch(a.runs, a.t_final, min(a.subset, 10), vehicle)
    if not a.skip_continuous:
        bench_continuous(a.continuous_t_final)
        bench_continuous_campaign(a.continuous_runs, min(a.subset, a.continuous_runs))


if __name__ == "__main__":
    main()
