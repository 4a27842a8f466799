"""The one RK4 of the plant models (``mrpquad_models.rk4``).

* Structure: the four-stage RK4 combination ``k1 + 2 k2 + 2 k3 + k4`` appears in exactly one
  function of the models package, :func:`mrpquad_models.rk4.rk4`, and both plants' step
  kernels call it (the detector is shown to find the combination where it is written); in
  the C plant FMU sources it appears once, in ``plant_rk4``.
* Results: the rigid body's and the realistic plant's steps equal a plain-numpy RK4 written
  here, on the plants' right-hand sides (:func:`mrpquad_models.quadrotor_rhs` and the
  realistic plant's python-control ``dynamics``), on random states, commands and substeps.
* Caching: the plant kernels are served from numba's on-disk cache in a fresh process (a
  design that passes the right-hand side as a compiled argument cannot be cached).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrpquad_models import PlantParams, quadrotor_rhs, rk4_step
from mrpquad_models.realistic import (
    RotorcraftParams,
    realistic_initial_state,
    realistic_iosys,
    realistic_rk4,
)

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


@pytest.fixture
def rng():
    return np.random.default_rng(20261222)


def numpy_rk4(f, x, dt, substeps):
    """Textbook classic RK4 of ``x' = f(x)`` (vectorised numpy, independent of the models)."""
    h = dt / substeps
    x = np.array(x, dtype=float)
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# ------------------------------------------------------------------------------- structure


def _terms(node):
    """The summands of an addition chain."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _terms(node.left) + _terms(node.right)
    return [node]


def _weight(node) -> float:
    """The constant factor of a summand ``c * e`` / ``e * c`` (1 without one)."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
        for a, b in ((node.left, node.right), (node.right, node.left)):
            if isinstance(a, ast.Constant) and isinstance(a.value, (int, float)):
                return float(a.value) * _weight(b)
    return 1.0


def rk4_combinations(source: str) -> list[str]:
    """Names of the functions of ``source`` containing a sum of four terms weighted
    ``1, 2, 2, 1`` (the RK4 combination, in any spelling of the stage names)."""
    found = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
                terms = _terms(node)
                if len(terms) == 4 and [_weight(t) for t in terms] == [1.0, 2.0, 2.0, 1.0]:
                    found.append(fn.name)
                    break
    return found


def test_the_detector_finds_an_rk4_combination():
    """Not vacuous: the detector finds the combination in this file's reference and in the
    generic RK4 that simulate_sampled runs on a foreign plant's dynamics."""
    assert rk4_combinations(Path(__file__).read_text()) == ["numpy_rk4"]
    assert "step" in rk4_combinations((ROOT / "mrpquad_ctrl" / "simulate.py").read_text())
    assert rk4_combinations("def f(a, b, c, d):\n    return a + b + c + d\n") == []


def test_one_rk4_in_the_models_package():
    """Exactly one function of models/ combines four RK4 stages: mrpquad_models.rk4.rk4."""
    where = [(p.relative_to(MODELS).as_posix(), name)
             for p in sorted(MODELS.rglob("*.py")) for name in rk4_combinations(p.read_text())]
    assert where == [("rk4.py", "rk4")]


@pytest.mark.parametrize("path, kernel", [("quadrotor.py", "_rk4_kernel"),
                                          ("realistic.py", "_rl_rk4_kernel")])
def test_each_plant_kernel_calls_the_one_rk4(path, kernel):
    """The plants' step kernels (used by rk4_step, realistic_rk4, sampled_stepper, the
    compiled sampled loop and the batch) call rk4(...)."""
    tree = ast.parse((MODELS / path).read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == kernel)
    calls = {c.func.id for c in ast.walk(fn) if isinstance(c, ast.Call)
             and isinstance(c.func, ast.Name)}
    assert "rk4" in calls


#: ``a[i] + 2.0 * b[i] + 2.0 * c[i] + d[i]`` in C.
C_COMBINATION = re.compile(r"\w+\[i\]\s*\+\s*2\.0\s*\*\s*\w+\[i\]\s*\+\s*2\.0\s*\*\s*\w+\[i\]"
                           r"\s*\+\s*\w+\[i\]")


def test_one_rk4_in_the_c_plants():
    """The C plant FMU sources combine four RK4 stages once: plant_rk4 (quadrotor_model.c),
    which quad_rk4 and rl_rk4 call."""
    hits = [(p.relative_to(MODELS).as_posix(), m.start()) for p in sorted(MODELS.rglob("*.c"))
            for m in C_COMBINATION.finditer(p.read_text())]
    assert [h[0] for h in hits] == ["plant_fmu/quadrotor_model.c"]
    src = (MODELS / "plant_fmu" / "quadrotor_model.c").read_text()
    assert src.rfind("void plant_rk4(", 0, hits[0][1]) > src.rfind("\n}", 0, hits[0][1])
    for path, fn in [("plant_fmu/quadrotor_model.c", "quad_rk4"),
                     ("realistic_fmu/realistic_model.c", "rl_rk4")]:
        body = (MODELS / path).read_text().split(f"void {fn}(", 1)[1].split("\n}", 1)[0]
        assert "plant_rk4(" in body


# ---------------------------------------------------------------------------------- results


def _random_x13(rng, unit=True):
    q = rng.normal(size=4)
    if unit:
        q /= np.linalg.norm(q)
    return np.r_[rng.normal(size=6), q, rng.normal(size=3) * 3]


def test_rigid_step_equals_a_numpy_rk4(rng):
    """rk4_step equals the numpy RK4 on quadrotor_rhs (non-unit q too, 1e-13 relative)."""
    pp = PlantParams(m=0.9, J=[[0.01, 1e-4, 0], [1e-4, 0.012, 2e-4], [0, 2e-4, 0.02]])
    for sub in (1, 3, 10):
        for unit in (True, False):
            x = _random_x13(rng, unit)
            T, tau = rng.uniform(0, 20), rng.normal(size=3) * 0.05
            ref = numpy_rk4(lambda z, T=T, tau=tau: quadrotor_rhs(z, T, tau, pp.m, pp.J, pp.g,
                                                                  pp.k_norm), x, 0.01, sub)
            got = rk4_step(x, T, tau, 0.01, sub, pp)
            np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("vehicle", ["crazyflie", "ardrone2"])
def test_realistic_steps_equal_a_numpy_rk4(rng, vehicle):
    """realistic_rk4 and sampled_stepper equal the numpy RK4 on the plant's python-control
    dynamics with the inputs held (saturating commands, wind, rotor speeds off trim)."""
    rp = RotorcraftParams.from_vehicle(vehicle)
    wind0 = np.array([0.5, -1.0, 0.2])
    plant = realistic_iosys(rp, wind=wind0)
    for sub in (1, 4, 10):
        step = plant.sampled_stepper(sub)
        for _ in range(4):
            x = realistic_initial_state(_random_x13(rng), rp)
            x[13:] *= rng.uniform(0.5, 1.5, 4)
            u = np.r_[rng.uniform(0, 2.5) * rp.mass * rp.g, rng.normal(size=3) * 0.02,
                      rng.normal(size=3)]
            u_full = np.zeros(plant.ninputs)
            u_full[:7] = u
            ref = numpy_rk4(lambda z, u_full=u_full: plant.dynamics(0.0, z, u_full), x,
                            0.01, sub)
            np.testing.assert_allclose(step(0.0, x, u, 0.01), ref, rtol=1e-12, atol=1e-12)
            # realistic_rk4 has no steady wind of its own: the plant's is passed in u
            u_rl = u.copy()
            u_rl[4:7] += wind0
            np.testing.assert_allclose(realistic_rk4(x, u_rl, 0.01, sub, rp), ref,
                                       rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------- caching

_CACHE_PROBE = """
import numpy as np
from mrpquad_models import PlantParams, rk4_step
from mrpquad_models.quadrotor import _rk4_kernel
from mrpquad_models.realistic import (RotorcraftParams, _rl_rk4_kernel,
                                      realistic_initial_state, realistic_rk4)
x = np.r_[np.zeros(6), 1.0, 0.0, 0.0, 0.0, np.zeros(3)]
rk4_step(x, 5.0, np.zeros(3), 0.01, 2, PlantParams())
rp = RotorcraftParams.from_vehicle("crazyflie")
realistic_rk4(realistic_initial_state(x, rp), [0.3, 0, 0, 0], 0.01, 2, rp)
for k in (_rk4_kernel, _rl_rk4_kernel):
    print(k.__name__, sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()))
"""


def test_plant_kernels_load_from_the_disk_cache():
    """A second fresh process loads both step kernels from numba's cache (no compile)."""
    runs = [subprocess.run([sys.executable, "-c", _CACHE_PROBE], capture_output=True,
                           text=True, timeout=600, check=True) for _ in range(2)]
    assert "Cannot cache" not in runs[0].stderr + runs[1].stderr
    rows = [line.split() for line in runs[1].stdout.splitlines()]
    assert rows == [["_rk4_kernel", "1", "0"], ["_rl_rk4_kernel", "1", "0"]], runs[1].stdout
