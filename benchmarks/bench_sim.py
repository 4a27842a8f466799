"""Benchmark of the closed-loop simulators against python-control on the same interconnection.

Run: ``python benchmarks/bench_sim.py [--repeats 3] [--t-final 60]``.

The paper run of Section VI (:class:`~mrpquad_ctrl.trajectory.PaperTrajectory`, initial state
``initial_state(yaw=3 pi / 2)``, 60 s) is simulated by

* ``simulate_sampled`` (controller at 100 Hz with zero-order hold, plant by RK4): one
  compiled loop per run (Assumption-1 check, jump rule, law, plant RK4, logging), and for
  comparison the same run sample by sample in Python (a ``HybridController`` subclass passed
  as ``controller=``, which takes the per-sample path),
* ``simulate_hybrid`` (continuous flows by ``solve_ivp`` DOP853, rtol 1e-9, atol 1e-10,
  jumps located as events),

and the baseline is ``control.input_output_response`` on the same ``cl.sys`` with the MRP set
fixed to the shortest set at ``x0`` and the same solver and tolerances. Printed: wall time
(min over repeats), the ratio baseline / ours, and the maximum position difference on the
common time points (continuous vs continuous should agree to ~1e-6 m; sampled ZOH vs
continuous differs by design -- printed, not judged). Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import time

import control as ct
import numpy as np

from mrpquad_ctrl.hybrid import HybridController, shortest_set
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.simulate import initial_state, simulate_hybrid, simulate_sampled
from mrpquad_ctrl.trajectory import PaperTrajectory

DT = 0.01
#: Ratio python-control / simulate_sampled the compiled sampled run must reach, and the goal.
TARGET_SAMPLED_RATIO, GOAL_SAMPLED_RATIO = 300.0, 700.0
SOLVER = {"method": "DOP853", "rtol": 1e-9, "atol": 1e-10}
SLOW_BASELINE_S = 20.0  # a baseline slower than this is run once only


def _timed(fn):
    t0 = time.perf_counter()
    res = fn()
    return time.perf_counter() - t0, res


def _best_of(fn, repeats: int):
    """(min time, all times, last result)."""
    times, res = [], None
    for _ in range(repeats):
        dt, res = _timed(fn)
        times.append(dt)
    return min(times), times, res


def _pos_diff(t, x, t_ref, x_ref) -> tuple[float, int]:
    """Max |p - p_ref| over the rows of (t, x) whose time is on the grid t_ref."""
    k = np.rint(t / DT).astype(int)
    on = (np.abs(t - k * DT) < 1e-9) & (k >= 0) & (k < t_ref.size)
    d = np.linalg.norm(x[on, 0:3] - x_ref[k[on], 0:3], axis=1)
    return float(d.max()), int(on.sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=60.0)
    a = ap.parse_args()
    tf, reps = a.t_final, a.repeats

    print(f"python-control {ct.__version__}, {os.cpu_count()} CPUs, load average "
          f"{'/'.join(f'{v:.2f}' for v in os.getloadavg())}")
    tr = PaperTrajectory()
    t_build, cl = _timed(lambda: closed_loop_iosys(tr))
    x0 = initial_state(yaw=3 * np.pi / 2)
    h = shortest_set(x0, tr.sample(0.0), cl.params.as_array())
    print(f"paper run: {tf:g} s, x0 = initial_state(yaw=3*pi/2), shortest MRP set at x0: "
          f"h = {h:+d}; closed_loop_iosys built in {t_build:.3f} s")

    # Warm-up: compile / load every numba kernel on both paths (not timed).
    t_warm, _ = _timed(lambda: (simulate_sampled(cl, x0, 0.1, dt=DT),
                                simulate_hybrid(cl, x0, 0.1)))
    print(f"warm-up (0.1 s of each simulator, includes numba compile/cache load): "
          f"{t_warm:.2f} s")

    t_s, ts_all, res_s = _best_of(lambda: simulate_sampled(cl, x0, tf, dt=DT), reps)

    class PerSample(HybridController):
        """The same controller; overriding update sends simulate_sampled down its
        per-sample Python path."""

        def update(self, t, x, r):
            return super().update(t, x, r)

    t_p, _, res_p = _best_of(lambda: simulate_sampled(cl, x0, tf, dt=DT,
                                                      controller=PerSample()), 1)
    same = (np.array_equal(res_p.x, res_s.x) and np.array_equal(res_p.law, res_s.law))
    t_h, th_all, res_h = _best_of(lambda: simulate_hybrid(cl, x0, tf), reps)

    T = np.arange(0.0, tf + 0.5 * DT, DT)

    def baseline():
        return ct.input_output_response(cl.sys, T=T, U=0, X0=x0, params={"mrp_set": h},
                                        solve_ivp_kwargs=SOLVER)

    t_b1, resp = _timed(baseline)
    b_times = [t_b1]
    if t_b1 < SLOW_BASELINE_S:
        for _ in range(reps - 1):
            b_times.append(_timed(baseline)[0])
    t_b = min(b_times)
    xb = np.asarray(resp.states).T  # (N, 13)
    tb = np.asarray(resp.time)

    d_s, n_s = _pos_diff(res_s.t, res_s.x, tb, xb)
    d_h, n_h = _pos_diff(res_h.t, res_h.x, tb, xb)
    d_s10, _ = _pos_diff(res_s.t[res_s.t >= 10.0], res_s.x[res_s.t >= 10.0], tb, xb)
    if len(b_times) > 1:
        base_note = f"min of {len(b_times)}"
    elif reps > 1:
        base_note = f"run once: first run took > {SLOW_BASELINE_S:g} s"
    else:
        base_note = "run once"

    print()
    print(f"wall time of one {tf:g} s run, s (ours: min of {reps}); "
          f"ratio = python-control time / ours")
    hdr = (f"{'simulator':44s} {'time s':>8s} {'ratio':>7s} {'max|dp| m vs ct':>16s} "
           f"{'points':>7s} {'jumps':>6s}  target")
    print(hdr)
    print("-" * len(hdr))
    print(f"{'ct.input_output_response (DOP853, baseline)':44s} {t_b:8.2f} {1.0:6.1f}x "
          f"{'-':>16s} {tb.size:7d} {'-':>6s}  ({base_note})")
    ratio = t_b / t_s
    verdict = ("goal met" if ratio >= GOAL_SAMPLED_RATIO else
               "met" if ratio >= TARGET_SAMPLED_RATIO else "MISSED")
    print(f"{'simulate_sampled (100 Hz ZOH, RK4 x10)':44s} {t_s:8.3f} {ratio:6.0f}x "
          f"{d_s:16.2e} {n_s:7d} {len(res_s.jumps):6d}  >= {TARGET_SAMPLED_RATIO:.0f}x, "
          f"goal {GOAL_SAMPLED_RATIO:.0f}x ({verdict})")
    print(f"{'  same run, per-sample Python path':44s} {t_p:8.3f} {t_b / t_p:6.1f}x "
          f"{'-':>16s} {res_p.t.size:7d} {len(res_p.jumps):6d}  "
          f"{'bit-identical' if same else 'DIFFERS'}; compiled loop {t_p / t_s:.0f}x faster")
    print(f"{'simulate_hybrid (DOP853, events)':44s} {t_h:8.2f} {t_b / t_h:6.1f}x "
          f"{d_h:16.2e} {n_h:7d} {len(res_h.jumps):6d}")
    print()
    print("all times, s: sampled " + ", ".join(f"{v:.3f}" for v in ts_all)
          + "; hybrid " + ", ".join(f"{v:.2f}" for v in th_all)
          + "; python-control " + ", ".join(f"{v:.2f}" for v in b_times))
    print(f"per 10 ms sample (sampled): {t_s / round(tf / DT) * 1e6:.0f} µs; "
          f"terminations: sampled {res_s.termination}, hybrid {res_h.termination}; "
          f"python-control success: {getattr(resp, 'success', '?')}")
    print(f"sampled vs python-control after the transient (t >= 10 s): max|dp| = "
          f"{d_s10:.2e} m")
    print(f"final position error |p - pd| at t = {tf:g} s: sampled "
          f"{np.linalg.norm(res_s.diag('p_err')[-1]):.2e} m, hybrid "
          f"{np.linalg.norm(res_h.diag('p_err')[-1]):.2e} m")


if __name__ == "__main__":
    main()
