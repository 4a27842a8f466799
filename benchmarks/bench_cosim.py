"""Benchmark of the co-simulation master: controller FMU (pythonfmu) + C plant FMU.

Run: ``python benchmarks/bench_cosim.py [--repeats 5] [--t-final 10] [--no-libcosim]
[--native]``.

Both FMUs are built into a temporary folder (the controller: pythonfmu, or with ``--native``
the C one of ``fmu_export/native``). On the paper scenario (Section VI, 0.01 s step,
plant RK4 with 10 substeps) it measures

* ``cosimulate`` (fmpy ``FMU2Slave``, Gauss-Seidel and Jacobi): the stepping loop
  (``CosimResult.wall_time``) as us per communication step and real-time factor, and the
  whole call (extraction, instantiation, initialization, post-processing);
* the baseline in the same run: ``simulate_sampled`` in-process (the python-control
  closed loop, one law evaluation per sample, ``rk4_step``) over the same horizon;
* OSP libcosim running the SSP package (``libcosim_cosimulate``, a child process; its
  stepping time without the first step, which initializes the FMUs);
* a breakdown of one master step into its FMI calls (each timed alone, 2000 calls).

Printed: min and median over the repeats, ratios against the baseline, the target
(>= 200x real time). Not a test: nothing is asserted. Every path runs once before timing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from mrpquad_ctrl import cosim
from mrpquad_ctrl.cosim.fmu import Slave
from mrpquad_ctrl.cosim.master import _Wires
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.scenarios import get_scenario
from mrpquad_ctrl.simulate import simulate_sampled
from mrpquad_fmu import build_controller_fmu
from mrpquad_fmu.native.build import build_native_controller_fmu
from mrpquad_models.fmu_build import build_plant_fmu

DT = 0.01
SUBSTEPS = 10
TARGET_RTF = 200.0


def _stats(values: list[float]) -> tuple[float, float]:
    return min(values), statistics.median(values)


def _row(name: str, us: list[float], base_us: float | None, sim_t: float, steps: int) -> str:
    mn, med = _stats(us)
    rtf = 1e6 * sim_t / (mn * steps)
    ratio = f"{base_us / mn:8.2f}x" if base_us else "      --"
    return f"{name:<44} {mn:9.1f} {med:9.1f} {rtf:9.0f}x {ratio}"


def _breakdown(controller: Path, plant: Path, sc) -> list[tuple[str, float]]:
    """us per FMI call of one Gauss-Seidel step, each call timed alone on the same data.

    The calls are those of the master's loop (its bare ctypes functions on its buffers,
    ``master._Wires``), each in a Python loop of its own.
    """
    log: list = []
    pl = Slave(plant, "plant", log)
    ct = Slave(controller, "controller", log)
    try:
        for sl, vals in ((pl, cosim.plant_values(pl.vars, sc.x0, SUBSTEPS, None)),
                         (ct, cosim.controller_parameters(sc.params))):
            sl.fmu.setupExperiment(startTime=0.0)
            sl.set_values(vals)
            sl.fmu.enterInitializationMode()
            sl.fmu.exitInitializationMode()
        w = _Wires(pl, ct, 1, DT, sc.trajectory.sample_many(np.array([0.0, DT])))
        row, uk, ik = w.bxr[0], w.bu[0], w.bi[0]
        w.initial_exchange(False)
        w.c_step(w.cc, w.t, w.dt, 1)
        w.c_get(w.cc, w.cu_vr, w.n_u, uk)
        calls = [
            ("plant fmi2GetReal (13 outputs)", lambda: w.p_get(w.pc, w.x_vr, w.n_x, row)),
            ("controller fmi2SetReal (13 state + 25 ref.)",
             lambda: w.c_set(w.cc, w.cin_vr, w.n_in, row)),
            ("controller fmi2DoStep (same inputs)", lambda: w.c_step(w.cc, w.t, w.dt, 1)),
            ("controller fmi2GetReal (7 outputs)", lambda: w.c_get(w.cc, w.cu_vr, w.n_u, uk)),
            ("controller fmi2GetInteger (2 outputs)",
             lambda: w.c_geti(w.cc, w.ci_vr, w.n_i, ik)),
            ("plant fmi2SetReal (4 inputs)", lambda: w.p_set(w.pc, w.pu_vr, w.n_cmd, uk)),
            ("plant fmi2DoStep (RK4 x 10)", lambda: w.p_step(w.pc, w.t, w.dt, 1)),
        ]
        out = []
        for name, fn in calls:
            best = float("inf")
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(400):
                    fn()
                best = min(best, (time.perf_counter() - t0) / 400)
            out.append((name, 1e6 * best))
        return out
    finally:
        ct.close()
        pl.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--t-final", type=float, default=10.0)
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--native", action="store_true",
                    help="the native (C) controller FMU instead of the pythonfmu one")
    args = ap.parse_args()
    sc = get_scenario("paper")
    steps = round(args.t_final / DT)
    sim_t = steps * DT
    print(f"paper scenario, {sim_t:g} s = {steps} steps of {DT} s, plant RK4 x {SUBSTEPS}; "
          f"min / median of {args.repeats}; load average {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory(prefix="bench_cosim_") as td:
        t0 = time.perf_counter()
        build = build_native_controller_fmu if args.native else build_controller_fmu
        controller, plant = build(Path(td) / "controller"), build_plant_fmu(td)
        print(f"built both FMUs ({'native' if args.native else 'pythonfmu'} controller) in {time.perf_counter() - t0:.2f} s")
        cl = closed_loop_iosys(sc.trajectory, sc.params)

        def run_sampled():
            return simulate_sampled(cl, sc.x0, sim_t, dt=DT, substeps=SUBSTEPS)

        def run_cosim(order):
            return cosim.cosimulate(controller, plant, sc, t_final=sim_t, dt=DT,
                                    substeps=SUBSTEPS, order=order)

        # warm-up (numba dispatch, the FMU's first import of the law)
        run_sampled()
        run_cosim("gauss-seidel")
        res: dict[str, list[float]] = {k: [] for k in (
            "sampled", "gs_loop", "gs_call", "jac_loop", "jac_call")}
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            run_sampled()
            res["sampled"].append(1e6 * (time.perf_counter() - t0) / steps)
            for order, key in (("gauss-seidel", "gs"), ("jacobi", "jac")):
                t0 = time.perf_counter()
                r = run_cosim(order)
                res[f"{key}_call"].append(1e6 * (time.perf_counter() - t0) / steps)
                res[f"{key}_loop"].append(1e6 * r.wall_time / steps)
        lc_us: list[float] = []
        if not args.no_libcosim:
            from mrpquad_ctrl.cosim import libcosim_cosimulate

            for _ in range(max(1, min(args.repeats, 3))):
                r = libcosim_cosimulate(controller, plant, sc, t_final=sim_t, dt=DT,
                                        substeps=SUBSTEPS)
                lc_us.append(1e6 * r.wall_time / steps)
        base = min(res["sampled"])
        print()
        print(f"{'path (us per step)':<44} {'min':>9} {'median':>9} {'RT factor':>10} "
              f"{'vs in-proc':>9}")
        print(_row("simulate_sampled in-process (baseline)", res["sampled"], base, sim_t,
                   steps))
        print(_row("cosimulate gauss-seidel: stepping loop", res["gs_loop"], base, sim_t,
                   steps))
        print(_row("cosimulate gauss-seidel: whole call", res["gs_call"], base, sim_t, steps))
        print(_row("cosimulate jacobi: stepping loop", res["jac_loop"], base, sim_t, steps))
        print(_row("cosimulate jacobi: whole call", res["jac_call"], base, sim_t, steps))
        if lc_us:
            print(_row("libcosim (SSP, child process): stepping", lc_us, base, sim_t, steps))
        rtf = 1e6 * sim_t / (min(res["gs_loop"]) * steps)
        print(f"\ntarget: >= {TARGET_RTF:.0f}x real time for the fmpy master's stepping loop "
              f"-> {rtf:.0f}x ({'met' if rtf >= TARGET_RTF else 'NOT met'})")
        print("\none Gauss-Seidel step, each FMI call timed alone (us, min of 5 x 400 calls)")
        parts = _breakdown(controller, plant, sc)
        for name, us in parts:
            print(f"  {name:<46} {us:7.2f}")
        total = sum(us for _, us in parts)
        print(f"  {'sum of the calls':<46} {total:7.2f}   (loop: {min(res['gs_loop']):.2f}; "
              f"the rest is Python loop overhead)")


if __name__ == "__main__":
    main()
