"""Benchmark of the control law: compiled kernel vs the same source run as plain numpy.

Run: ``python benchmarks/bench_law.py`` (about a minute on a 2-core machine).

"Speed from one source" (README.md): :func:`mrpquad_ctrl.law.law_kernel` is written once on
scalars and tuples and compiled with numba; with ``NUMBA_DISABLE_JIT=1`` the *same source*
runs as plain Python/numpy -- on a (13,) state (numpy scalars) or broadcast over (13, N)
arrays. Those uncompiled runs are the baselines of every ratio printed here; they execute in
a subprocess (the environment variable must be set before numba is imported) and the inputs
and outputs travel through temporary ``.npy`` files, so the same states are also used to
check that compiled and uncompiled outputs agree ("one source, many paths").

Printed: (a) µs per scalar evaluation, (b) µs per state in a batch of 10 000, (c) the
compiled-vs-uncompiled differences, (d) first-call (compile / cache-load) times in fresh
processes with an empty and a populated numba cache (``NUMBA_CACHE_DIR`` points at a
temporary directory, so the project's own ``__pycache__`` is neither used nor touched).

This is a benchmark, not a test: nothing is asserted; targets are printed next to results.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

N_BATCH = 10_000  # batch size of part (b) and of the broadcast baseline
N_SCALAR = 200  # distinct states cycled through in the scalar timings
SEED = 20261212
TARGET_SCALAR_US = 20.0
TARGET_BATCH_US = 1.0


# --------------------------------------------------------------------------------------
# Inputs: random states around the paper reference.
# --------------------------------------------------------------------------------------


def paper_kernels():
    """``law_kernel`` and ``law_kernel_batch`` of the paper's law (no controller states, z = 0)
    with the signatures these benchmarks time: ``(x, r, h, P, out)`` and
    ``(X, R, H, P, OUT)``."""
    from numba import njit

    from mrpquad_ctrl.law import N_Z
    from mrpquad_ctrl.law import law_kernel as _lk
    from mrpquad_ctrl.law import law_kernel_batch as _lkb

    z0 = np.zeros(N_Z)

    @njit
    def law_kernel(x, r, h, P, out):
        _lk(x, r, z0, h, P, out)

    def law_kernel_batch(X, R, H, P, OUT):
        _lkb(X, R, np.zeros((X.shape[0], N_Z)), H, P, OUT)

    return law_kernel, law_kernel_batch


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamilton product of (N, 4) scalar-first quaternions."""
    a0, a1, a2, a3 = a.T
    b0, b1, b2, b3 = b.T
    return np.stack([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0], axis=1)


def make_inputs(n: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States scattered around the paper reference at random times in [0, 60] s.

    Position/velocity errors ~ N(0, 0.5^2) per axis, attitude = R_r times a rotation about a
    random axis by an angle uniform in [0, 120] deg, body rate = w_r + N(0, 0.5^2); the MRP
    set is drawn from {+1, -1, 0}.
    """
    from mrpquad_ctrl.trajectory import PaperTrajectory

    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 60.0, n)
    R = PaperTrajectory().sample_many(t)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.deg2rad(rng.uniform(0.0, 120.0, n))
    dq = np.column_stack([np.cos(ang / 2), np.sin(ang / 2)[:, None] * axis])
    q = _quat_mul(R[:, 15:19], dq)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    X = np.empty((n, 13))
    X[:, 0:3] = R[:, 0:3] + rng.normal(0.0, 0.5, (n, 3))
    X[:, 3:6] = R[:, 3:6] + rng.normal(0.0, 0.5, (n, 3))
    X[:, 6:10] = q
    X[:, 10:13] = R[:, 19:22] + rng.normal(0.0, 0.5, (n, 3))
    H = rng.choice(np.array([1.0, -1.0, 0.0]), n)
    return X, R, H


# --------------------------------------------------------------------------------------
# Timing helpers.
# --------------------------------------------------------------------------------------


def _time(fn, repeats: int) -> tuple[float, float]:
    """(median, min) wall time in s of ``fn()`` over ``repeats`` runs (after one warm-up)."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts)


def _scalar_loop(f, xs, rs, hs, *extra):
    """A closure calling ``f(x, r, h, *extra)`` once per state (returns nothing)."""
    def run():
        for x, r, h in zip(xs, rs, hs, strict=True):
            f(x, r, h, *extra)
    return run


# --------------------------------------------------------------------------------------
# Baseline: the same source uncompiled (runs in a subprocess with NUMBA_DISABLE_JIT=1).
# --------------------------------------------------------------------------------------


def baseline_main(workdir: Path) -> None:
    """Time and evaluate the uncompiled kernel; write outputs and timings into ``workdir``."""
    import numba

    from mrpquad_ctrl.law import N_LAW_OUT
    from mrpquad_ctrl.params import ControllerParams

    law_kernel, _ = paper_kernels()
    if not numba.config.DISABLE_JIT:
        raise SystemExit("baseline mode needs NUMBA_DISABLE_JIT=1")
    X = np.load(workdir / "X.npy")
    R = np.load(workdir / "R.npy")
    H = np.load(workdir / "H.npy")
    P = ControllerParams().as_array()
    n = X.shape[0]

    # Scalar: the kernel on one (13,) state at a time (numpy scalars, plain Python).
    k = N_SCALAR
    xs, rs, hs = list(X[:k]), list(R[:k]), [float(h) for h in H[:k]]
    out1 = np.empty(N_LAW_OUT)
    med_s, min_s = _time(_scalar_loop(law_kernel, xs, rs, hs, P, out1), repeats=5)
    scalar_out = np.empty((k, N_LAW_OUT))
    for i in range(k):
        law_kernel(X[i], R[i], float(H[i]), P, scalar_out[i])

    # Broadcast: the kernel once on (13, N) / (25, N) arrays, out (N_LAW_OUT, N).
    XT, RT = np.ascontiguousarray(X.T), np.ascontiguousarray(R.T)
    outT = np.empty((N_LAW_OUT, n))
    with np.errstate(all="ignore"):
        med_b, min_b = _time(lambda: law_kernel(XT, RT, H, P, outT), repeats=7)
    np.save(workdir / "out_scalar_nojit.npy", scalar_out)
    np.save(workdir / "out_bcast_nojit.npy", outT.T)
    (workdir / "timings_nojit.json").write_text(json.dumps({
        "scalar_med_us": med_s / k * 1e6, "scalar_min_us": min_s / k * 1e6,
        "bcast_med_us": med_b / n * 1e6, "bcast_min_us": min_b / n * 1e6,
    }))


def run_baseline(workdir: Path) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, __file__, "--baseline", str(workdir)], env=env, check=True)
    return json.loads((workdir / "timings_nojit.json").read_text())


# --------------------------------------------------------------------------------------
# First-call (compile / cache) times, each in a fresh process.
# --------------------------------------------------------------------------------------


def first_call_main() -> None:
    """Print JSON: import time and the first-call time of each entry point, in order."""
    t0 = time.perf_counter()
    from mrpquad_ctrl.law import N_LAW_OUT, control_law
    from mrpquad_ctrl.params import ControllerParams
    law_kernel, law_kernel_batch = paper_kernels()
    t_import = time.perf_counter() - t0
    X, R, H = make_inputs(4)
    P = ControllerParams().as_array()
    res = {"import": t_import}
    out = np.empty(N_LAW_OUT)
    t0 = time.perf_counter()
    law_kernel(X[0], R[0], 0.0, P, out)
    res["law_kernel"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    control_law(X[1], R[1], 0)
    res["control_law"] = time.perf_counter() - t0
    OUT = np.empty((4, N_LAW_OUT))
    t0 = time.perf_counter()
    law_kernel_batch(X, R, H, P, OUT)
    res["law_kernel_batch"] = time.perf_counter() - t0
    print(json.dumps(res))


def run_first_call(cache_dir: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    env.pop("NUMBA_DISABLE_JIT", None)
    p = subprocess.run([sys.executable, __file__, "--first-call"], env=env, check=True,
                       capture_output=True, text=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------------
# Main: compiled paths, in this process.
# --------------------------------------------------------------------------------------


def _fmt_target(value: float, target: float) -> str:
    return f"<= {target:g} ({'met' if value <= target else 'MISSED'})"


def main() -> None:
    import numba

    from mrpquad_ctrl.law import (
        N_LAW_OUT,
        control_law,
        control_law_batch,
        control_law_fast,
    )
    from mrpquad_ctrl.params import ControllerParams

    law_kernel, law_kernel_batch = paper_kernels()

    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, numba {numba.__version__}, "
          f"{os.cpu_count()} CPUs, load average before start "
          f"{'/'.join(f'{v:.2f}' for v in os.getloadavg())}")
    X, R, H = make_inputs(N_BATCH)
    params = ControllerParams()
    P = params.as_array()

    with tempfile.TemporaryDirectory(prefix="mrpquad_bench_") as tmp:
        work = Path(tmp)
        for name, a in (("X", X), ("R", R), ("H", H)):
            np.save(work / f"{name}.npy", a)
        print("running the uncompiled baseline (NUMBA_DISABLE_JIT=1 subprocess) ...",
              flush=True)
        base = run_baseline(work)
        out_scalar_nojit = np.load(work / "out_scalar_nojit.npy")
        out_bcast_nojit = np.load(work / "out_bcast_nojit.npy")

    # ---- (a) scalar ------------------------------------------------------------------
    k = N_SCALAR
    xs, rs = list(X[:k]), list(R[:k])
    hs_f = [float(h) for h in H[:k]]
    hs_i = [int(h) for h in H[:k]]
    out1 = np.empty(N_LAW_OUT)
    law_kernel(xs[0], rs[0], hs_f[0], P, out1)  # compile (or load from cache)
    reps = 15
    scalar = {
        "law_kernel (compiled, direct)":
            _time(_scalar_loop(law_kernel, xs, rs, hs_f, P, out1), reps),
        "control_law_fast(x, r, h, P)":
            _time(_scalar_loop(control_law_fast, xs, rs, hs_i, P), reps),
        "control_law(x, r, h, params)":
            _time(_scalar_loop(control_law, xs, rs, hs_i, params), reps),
    }
    base_s = base["scalar_med_us"]
    print()
    print("(a) one state per call, µs per call (median / min of "
          f"{reps} runs x {k} states); baseline = same source uncompiled on a (13,) state")
    hdr = f"{'path':34s} {'median':>9s} {'min':>9s} {'speed-up':>9s}  target µs"
    print(hdr)
    print("-" * len(hdr))
    print(f"{'plain numpy, uncompiled (baseline)':34s} {base_s:9.2f} "
          f"{base['scalar_min_us']:9.2f} {1.0:8.1f}x")
    for name, (med, mn) in scalar.items():
        us, us_min = med / k * 1e6, mn / k * 1e6
        print(f"{name:34s} {us:9.2f} {us_min:9.2f} {base_s / us:8.1f}x  "
              f"{_fmt_target(us, TARGET_SCALAR_US)}")
    bb = base["bcast_med_us"]
    print(f"{'(numpy broadcast, per state)':34s} {bb:9.2f} {base['bcast_min_us']:9.2f} "
          f"{base_s / bb:8.1f}x  (N = {N_BATCH}; not a scalar path)")

    # ---- (b) batch -------------------------------------------------------------------
    n = N_BATCH
    OUT = np.empty((n, N_LAW_OUT))
    nthreads = numba.config.NUMBA_NUM_THREADS
    law_kernel_batch(X, R, H, P, OUT)  # compile (or load from cache)
    rows = []
    for nt in sorted({min(2, nthreads), 1}, reverse=True):
        numba.set_num_threads(nt)
        rows.append((f"law_kernel_batch, {nt} thread(s)",
                     _time(lambda: law_kernel_batch(X, R, H, P, OUT), 30)))
        rows.append((f"control_law_batch, {nt} thread(s)",
                     _time(lambda: control_law_batch(X, R, H, params), 30)))
    numba.set_num_threads(nthreads)
    o2 = np.empty(N_LAW_OUT)
    rows.append(("python loop of law_kernel (1 thr)",
                 _time(lambda: [law_kernel(X[i], R[i], H[i], P, o2) for i in range(n)], 3)))
    print()
    print(f"(b) batch of {n} states, µs per state (median / min); baseline = same source "
          f"uncompiled, numpy-broadcast over (13, {n}); threading layer "
          f"{numba.threading_layer()}, {nthreads} threads available")
    print(hdr)
    print("-" * len(hdr))
    print(f"{'numpy broadcast, uncompiled (base)':34s} {bb:9.3f} "
          f"{base['bcast_min_us']:9.3f} {1.0:8.1f}x")
    for name, (med, mn) in rows:
        us, us_min = med / n * 1e6, mn / n * 1e6
        print(f"{name:34s} {us:9.3f} {us_min:9.3f} {bb / us:8.1f}x  "
              f"{_fmt_target(us, TARGET_BATCH_US)}")

    # ---- (c) one source, many paths: compiled == uncompiled --------------------------
    law_kernel_batch(X, R, H, P, OUT)
    out_scalar = np.empty((k, N_LAW_OUT))
    for i in range(k):
        law_kernel(X[i], R[i], float(H[i]), P, out_scalar[i])

    def diff(a, b):
        d = np.abs(a - b)
        rel = d / np.maximum(1.0, np.abs(b))
        return d[:, :4].max(), d.max(), rel.max()

    print()
    print("(c) compiled vs uncompiled outputs on the same inputs (all", N_LAW_OUT,
          "outputs; rel = |d| / max(1, |uncompiled|))")
    print(f"{'pair':52s} {'max|d| T,tau':>13s} {'max|d| all':>11s} {'max rel':>9s}")
    for name, a, b in (
        (f"law_kernel_batch vs numpy broadcast (N = {n})", OUT, out_bcast_nojit),
        (f"law_kernel vs uncompiled scalar (N = {k})", out_scalar, out_scalar_nojit),
        (f"uncompiled scalar vs uncompiled broadcast (N = {k})", out_scalar_nojit,
         out_bcast_nojit[:k]),
    ):
        d_u, d_all, d_rel = diff(a, b)
        print(f"{name:52s} {d_u:13.2e} {d_all:11.2e} {d_rel:9.2e}")

    print(f"load average after (a)-(c): {'/'.join(f'{v:.2f}' for v in os.getloadavg())} "
          "(other processes on the cores inflate the 2-thread medians most)")

    # ---- (d) first-call times --------------------------------------------------------
    with tempfile.TemporaryDirectory(prefix="mrpquad_numba_cache_") as cache:
        cold = run_first_call(cache)  # empty cache: compiles, then writes the cache
        warm = run_first_call(cache)  # populated cache: loads
    print()
    print("(d) first call in a fresh process, s (NUMBA_CACHE_DIR = a temporary directory)")
    print(f"{'step (in this order)':34s} {'empty cache':>12s} {'warm cache':>11s}")
    for key, label in (("import", "import mrpquad_ctrl.law"),
                       ("law_kernel", "first law_kernel call"),
                       ("control_law", "then first control_law call"),
                       ("law_kernel_batch", "then first law_kernel_batch call")):
        print(f"{label:34s} {cold[key]:12.3f} {warm[key]:11.3f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", metavar="DIR", help=argparse.SUPPRESS)
    ap.add_argument("--first-call", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.baseline:
        baseline_main(Path(a.baseline))
    elif a.first_call:
        first_call_main()
    else:
        main()
