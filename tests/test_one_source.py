"""One source, three execution paths of the law: compiled scalar, compiled batch (prange), and
the same source uncompiled (NUMBA_DISABLE_JIT=1) broadcasting over numpy arrays."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
from scipy.spatial.transform import Rotation

from mrpquad_ctrl.law import N_LAW_OUT, control_law_batch, law_kernel
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.trajectory import PaperTrajectory


def _random_states(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    traj = PaperTrajectory()
    t = rng.uniform(0.0, 60.0, n)
    R = traj.sample_many(t)
    q = Rotation.random(n, random_state=seed).as_quat(scalar_first=True)
    X = np.column_stack([R[:, 0:3] + rng.normal(0, 2, (n, 3)), rng.normal(0, 2, (n, 3)), q,
                         rng.normal(0, 4, (n, 3))])
    H = rng.choice([-1.0, 0.0, 1.0], n)
    return X, R, H


def test_scalar_kernel_equals_batch():
    X, R, H = _random_states(300)
    P = ControllerParams().as_array()
    batch = control_law_batch(X, R, H)
    out = np.empty(N_LAW_OUT)
    for i in range(X.shape[0]):
        law_kernel(X[i], R[i], H[i], P, out)
        np.testing.assert_array_equal(out, batch[i])


def test_uncompiled_broadcast_source_equals_compiled(tmp_path):
    """The same kernel source, interpreted by CPython on (n, batch) arrays, gives the compiled
    numbers to rounding (1e-9 relative: different operation fusion, same formulas)."""
    X, R, H = _random_states(400)
    np.save(tmp_path / "X.npy", X)
    np.save(tmp_path / "R.npy", R)
    np.save(tmp_path / "H.npy", H)
    code = textwrap.dedent(f"""
        import numpy as np
        from mrpquad_ctrl.law import N_LAW_OUT, law_kernel
        from mrpquad_ctrl.params import ControllerParams
        assert not hasattr(law_kernel, "py_func"), "JIT was not disabled"
        d = {str(tmp_path)!r}
        X, R, H = (np.load(f"{{d}}/{{k}}.npy") for k in "XRH")
        out = np.empty((N_LAW_OUT, X.shape[0]))
        law_kernel(X.T, R.T, H, ControllerParams().as_array(), out)
        np.save(f"{{d}}/out.npy", out.T)
    """)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    plain = np.load(tmp_path / "out.npy")
    compiled = control_law_batch(X, R, H)
    scale = np.maximum(np.abs(compiled), 1.0)
    assert np.max(np.abs(plain - compiled) / scale) < 1e-9
