"""The periodic orbit of the sampled closed loop along a periodic reference.

Found in two stages. (1) ``simulate_sampled`` (the real jump rule) from the tracking state for
a settling time of whole periods; if it completes without a switch of the MRP set in its last
period, one more period of the sampled map from its end is the first guess. Otherwise (an
unstable loop runs away from its orbit) the first guess is the tracking state at every sample.
(2) Newton's method with every sample a shooting node: the nodes ``W_k`` (plant state and
active controller states) are corrected by ``delta`` solving the cyclic block system
``delta_{k+1} - Phi_k delta_k = chart(W_{k+1}, F_k(W_k))`` (sparse LU), so an unstable orbit
is found as reliably as a stable one.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ..errors import OrbitError
from ..hybrid import _M_T, HybridController, memory_array
from ..iosys import ClosedLoop
from ..law import LAW_SLICE, N_Z, control_law_batch
from .along_map import Run, SampledMap, _chart, _retract, transitions

#: Newton iterations on the orbit, and the return error they aim at (tangent norm, relative
#: to ``1 + |state|``).
NEWTON_ITER = 8
ORBIT_TOL = 1e-10
#: Return error above which the orbit is refused (relative, as ORBIT_TOL).
ORBIT_REFUSE = 1e-6


def tracking_state(cl: ClosedLoop, t: float, z: np.ndarray | None = None) -> np.ndarray:
    """A plant state on the reference at ``t``: its position and velocity, the law's desired
    attitude and rate there; rotor speeds (if any) at hover.

    Parameters
    ----------
    cl : ClosedLoop
    t : float
        Time (s).
    z : (N_Z,) ndarray, optional
        Controller states the law is evaluated with (default zeros, the actuator model at
        hover thrust).

    Returns
    -------
    ndarray
        The plant state.
    """
    return tracking_states(cl, np.array([t]), None if z is None else z[None])[0][0]


def tracking_states(cl: ClosedLoop, ts: np.ndarray, Z: np.ndarray | None = None):
    """:func:`tracking_state` at every time of ``ts`` (quaternion signs made continuous) and
    the controller states ``Z`` with the actuator model at the law's command there.

    Parameters
    ----------
    cl : ClosedLoop
    ts : (n,) ndarray
        Times (s).
    Z : (n, N_Z) ndarray, optional
        Controller states to evaluate the law with.

    Returns
    -------
    X : (n, ns) ndarray
    Z : (n, N_Z) ndarray
    """
    prm = cl.params
    R = cl.trajectory.sample_many(ts)
    n = ts.size
    if Z is None:
        Z = np.zeros((n, N_Z))
        if prm.tau_c > 0.0:
            Z[:, 6] = prm.m * prm.g
    X = np.concatenate([R[:, 0:6], R[:, 15:19], np.zeros((n, 3))], axis=1)
    for _ in range(3):  # the desired attitude depends (weakly) on the attitude itself
        out = control_law_batch(X, R, 0.0, prm, Z=Z)
        X[:, 6:10] = out[:, LAW_SLICE["q_d"]]
        X[:, 10:13] = out[:, LAW_SLICE["w_d"]]
        if prm.tau_c > 0.0:
            Z = Z.copy()
            Z[:, 6:10] = out[:, 0:4]
    for k in range(1, n):
        if X[k, 6:10] @ X[k - 1, 6:10] < 0.0:
            X[k, 6:10] *= -1.0
    ne = cl.plant.nstates - 13
    if ne:
        rp = getattr(cl.plant, "rotorcraft_params", None)
        om = rp.hover_omega if rp is not None else 0.0
        X = np.concatenate([X, np.full((n, ne), om)], axis=1)
    return X, Z


def _settled_guess(smap: SampledMap, n: int, periods: int) -> tuple[Run, int] | None:
    """One period of the map after ``periods`` simulated ones, or None if the simulation does
    not settle (diverges, or switches the MRP set in its last period)."""
    from ..simulate import simulate_sampled

    cl = smap.cl
    ctrl = HybridController(cl.params)
    x0 = tracking_state(cl, 0.0)
    res = simulate_sampled(cl, x0, periods * n * smap.dt, dt=smap.dt, substeps=smap.substeps,
                           controller=ctrl)
    T = n * smap.dt
    if not res.completed or (res.jumps and res.jumps[-1].t > (periods - 1) * T - 1e-9):
        return None
    mem = memory_array(ctrl.memory, ctrl.start_set)
    mem[_M_T] = periods * n * smap.dt
    try:
        return smap.run(res.x[-1], mem, periods * n, n), periods * n
    except OrbitError:
        return None


def _residuals(smap: SampledMap, run: Run) -> np.ndarray:
    """``chart(W_{k+1}, F_k(W_k))`` per node, the last closing on node 0."""
    n = run.U.shape[0]
    zi = list(smap.zi)
    res = np.empty((n, run.X.shape[1] - 1 + len(zi)))
    for k in range(n):
        j = (k + 1) % n
        res[k] = np.r_[_chart(run.X[j], run.Xn[k]), run.Zn[k, zi] - run.Z[j, zi]]
    return res


def _newton_step(Phi: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Solve ``delta_{k+1} - Phi_k delta_k = r_k`` (cyclic, ``delta_n = delta_0``)."""
    n, d = r.shape
    shift = sp.csr_matrix((np.ones(n), (np.arange(n), (np.arange(n) + 1) % n)), shape=(n, n))
    Msys = (sp.kron(shift, sp.identity(d)) - sp.block_diag(list(Phi))).tocsc()
    return np.asarray(spsolve(Msys, r.reshape(-1))).reshape(n, d)


def find_orbit(smap: SampledMap, n: int, settle: float,
               say: Callable[[str], None]) -> tuple[Run, tuple, np.ndarray, float, int]:
    """The periodic orbit over one period of ``n`` samples.

    Parameters
    ----------
    smap : SampledMap
    n : int
        Samples per period.
    settle : float
        Simulated settling time (s; whole periods, at least two).
    say : callable
        Progress messages.

    Returns
    -------
    run : Run
        The orbit's nodes and images.
    jac : tuple
        :meth:`SampledMap.jacobians` about it.
    Phi : ndarray
        Its transitions.
    residual : float
        Largest return error of a node (tangent norm).
    iterations : int
        Newton iterations used.

    Raises
    ------
    OrbitError
        Newton's method does not converge, the orbit's attitude returns with the opposite
        quaternion sign, or the orbit enters the jump set.
    """
    T = n * smap.dt
    periods = max(2, math.ceil(settle / T))
    say(f"settling {periods} periods of {T:g} s")
    guess = _settled_guess(smap, n, periods)
    if guess is not None:
        run0, k0 = guess
        X, Z, h = run0.X.copy(), run0.Z.copy(), run0.h
    else:
        warnings.warn("the sampled loop does not settle on its orbit in simulation "
                      "(unstable?): looking for the orbit by Newton's method from the "
                      "tracking state", stacklevel=3)
        k0 = 0
        ts = np.arange(n + 1) * smap.dt
        X, Z = tracking_states(smap.cl, ts)
        h = 1
    X[n], Z[n] = X[0], Z[0]
    m = X.shape[1] - 1
    zi = list(smap.zi)
    scale = 1.0 + float(np.abs(X).max())
    for it in range(NEWTON_ITER + 1):
        run = smap.shoot(k0, X, Z, h)
        r = _residuals(smap, run)
        rn = float(np.linalg.norm(r, axis=1).max())
        say(f"orbit return error {rn:.3g} (Newton iteration {it})")
        jac = smap.jacobians(run)
        Phi = transitions(*jac)
        if rn <= ORBIT_TOL * scale or it == NEWTON_ITER:
            break
        d = _newton_step(Phi, r)
        for k in range(n):
            X[k] = _retract(X[k], d[k, :m])
            Z[k, zi] += d[k, m:]
        X[n], Z[n] = X[0], Z[0]
    if rn > ORBIT_REFUSE * scale or not np.isfinite(rn):
        raise OrbitError(f"the periodic orbit was not found: return error {rn:.3g} after "
                         f"{NEWTON_ITER} Newton iterations")
    if float(run.Xn[-1, 6:10] @ run.X[0, 6:10]) < 0.0:
        raise OrbitError("the orbit's attitude quaternion returns with the opposite sign "
                         "after one period: with the MRP memory the loop's period is twice "
                         "the reference's")
    return run, jac, Phi, rn, it
