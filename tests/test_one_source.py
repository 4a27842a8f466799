"""One source, three execution paths of the law: compiled scalar, compiled batch (prange), and
the same source uncompiled (NUMBA_DISABLE_JIT=1) broadcasting over numpy arrays."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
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


#: Integral action and drag feed-forward on (D11, D12), so the one-source checks cover them.
_FULL = ControllerParams(k_i=2.0, M_i=1.5, k_iw=0.01, M_iw=0.05, drag_lin=(0.3, 0.25, 0.1),
                         drag_quad=(0.02, 0.02, 0.04), tau_c=0.03)


def _random_z(n, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.normal(0, 2.0, (n, 3)), rng.normal(0, 0.08, (n, 3)),
                            rng.normal(4.5, 1.0, (n, 1)), rng.normal(0, 0.05, (n, 3))])


@pytest.mark.parametrize("prm", [ControllerParams(), _FULL], ids=["paper", "integral+drag"])
def test_scalar_kernel_equals_batch(prm):
    X, R, H = _random_states(300)
    Z = _random_z(300)
    P = prm.as_array()
    batch = control_law_batch(X, R, H, prm, Z)
    out = np.empty(N_LAW_OUT)
    for i in range(X.shape[0]):
        law_kernel(X[i], R[i], Z[i], H[i], P, out)
        np.testing.assert_array_equal(out, batch[i])


def test_uncompiled_broadcast_source_equals_compiled(tmp_path):
    """The same kernel source, interpreted by CPython on (n, batch) arrays, gives the compiled
    numbers to rounding (1e-9 relative: different operation fusion, same formulas)."""
    X, R, H = _random_states(400)
    Z = _random_z(400)
    np.save(tmp_path / "X.npy", X)
    np.save(tmp_path / "R.npy", R)
    np.save(tmp_path / "H.npy", H)
    np.save(tmp_path / "Z.npy", Z)
    np.save(tmp_path / "P.npy", _FULL.as_array())
    code = textwrap.dedent(f"""
        import numpy as np
        from mrpquad_ctrl.law import N_LAW_OUT, law_kernel
        assert not hasattr(law_kernel, "py_func"), "JIT was not disabled"
        d = {str(tmp_path)!r}
        X, R, H, Z, P = (np.load(f"{{d}}/{{k}}.npy") for k in "XRHZP")
        out = np.empty((N_LAW_OUT, X.shape[0]))
        law_kernel(X.T, R.T, Z.T, H, P, out)
        np.save(f"{{d}}/out.npy", out.T)
    """)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    plain = np.load(tmp_path / "out.npy")
    compiled = control_law_batch(X, R, H, _FULL, Z)
    scale = np.maximum(np.abs(compiled), 1.0)
    assert np.max(np.abs(plain - compiled) / scale) < 1e-9
