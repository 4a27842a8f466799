"""The one classic fixed-step RK4 of the plant models, inputs held over the step.

Both plants step with :func:`rk4`: the rigid body of eq (6)
(:func:`mrpquad_models.quadrotor.rk4_step`, its kernel ``_rk4_kernel``) and the realistic
plant (:func:`mrpquad_models.realistic.realistic_rk4`,
:meth:`~mrpquad_models.realistic.RealisticPlant.sampled_stepper`, its kernel
``_rl_rk4_kernel``, which evaluates the mixer once per held command and then calls
:func:`rk4`). Each plant passes its right-hand side and the held quantities.

Why ``inline="always"``: a compiled function that receives another compiled function as an
argument cannot be stored in numba's on-disk cache ("uses dynamic globals"), and without the
cache every process compiles for seconds. Inlined at numba's IR level into each plant's own
``njit(cache=True)`` kernel, the right-hand side is a compile-time constant there, so each
kernel is cached as before and runs the same instructions as a hand-written loop. Calling
:func:`rk4` from Python works but compiles it anew in every process; call a plant's kernel or
public function instead.

``rhs`` is the plant's own right-hand side kernel, written in this form (``_rhs_into``,
``_rl_rhs_into``), not an adapter around another signature: an adapter inlined here, or a tuple
of arrays unpacked in the loop, costs reference-count updates per array and stage (measured
~8 % of the rigid body's step), a called adapter more.

Numba's cache keys a kernel on its own source file only: after editing this file, delete the
``__pycache__/*.nbi``/``*.nbc`` files of the models so the plant kernels are rebuilt.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["rk4"]


@njit(inline="always")
def rk4(rhs, x, n, u, P, J, J_inv, dt, substeps):  # pragma: no cover - jit
    """Advance ``x' = rhs(x, u, P, J, J_inv)`` by ``dt`` with ``substeps`` classic RK4 steps.

    Parameters
    ----------
    rhs : numba dispatcher
        ``rhs(x, u, P, J, J_inv, out)``: writes the right-hand side at state ``x`` into
        ``out`` (both of the state's length); must not depend on time.
    x : ndarray, shape (n,)
        State at the start of the interval (not modified).
    n : int
        The state's length, written as a constant by the caller: the compiler then knows the
        loops' trip count (``x.size`` here instead makes the rigid body's step ~10 % slower).
    u, P : ndarray or tuple of floats
        Inputs held over ``dt`` and the plant's parameters, passed to ``rhs`` unchanged.
    J, J_inv : ndarray, shape (3, 3)
        Inertia and its inverse, passed to ``rhs`` unchanged.
    dt : float
        Interval (s), > 0.
    substeps : int
        Number of equal steps ``h = dt / substeps`` (>= 1).

    Returns
    -------
    x_next : ndarray, shape (n,)
        State after ``dt``.

    Notes
    -----
    Exact order of operations (the C plant FMUs copy it to reproduce results bit for bit,
    up to compiler contraction)::

        h = dt / substeps;  h_half = 0.5 * h;  h_sixth = h / 6.0
        repeat substeps times:
            k1 = f(x)
            xt[i] = x[i] + h_half * k1[i];   k2 = f(xt)
            xt[i] = x[i] + h_half * k2[i];   k3 = f(xt)
            xt[i] = x[i] + h * k3[i];        k4 = f(xt)
            x[i]  = x[i] + h_sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    """
    h = dt / substeps
    h_half = 0.5 * h
    h_sixth = h / 6.0
    xs = x.copy()
    xt = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    for _ in range(substeps):
        rhs(xs, u, P, J, J_inv, k1)
        for i in range(n):
            xt[i] = xs[i] + h_half * k1[i]
        rhs(xt, u, P, J, J_inv, k2)
        for i in range(n):
            xt[i] = xs[i] + h_half * k2[i]
        rhs(xt, u, P, J, J_inv, k3)
        for i in range(n):
            xt[i] = xs[i] + h * k3[i]
        rhs(xt, u, P, J, J_inv, k4)
        for i in range(n):
            xs[i] = xs[i] + h_sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return xs
