"""The sampled map of the closed loop, its nominal runs and its per-sample Jacobians (the
machinery of :mod:`.along`).

One sample of :func:`~mrpquad_ctrl.simulate_sampled`'s map at ``t_k``: measure, one controller
sample by :func:`~mrpquad_ctrl.hybrid.hybrid_step_kernel` (the MRP set held: rule
``"never"``; the controller states ``z`` as the memory holds them), the plant's stepper over
``dt`` with ``u_k`` held, ``z_{k+1} = z_k + S dz_k`` (:func:`~mrpquad_ctrl.law.z_step`).
Tangent coordinates of a plant state: ``p, v``, the body rotation vector ``theta`` against a
base attitude (``q = q_base ⊗ exp(theta / 2)``), ``w``, then the plant's further states.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mrpquad_models.quadrotor import _output_kernel, _rk4_kernel

from ..errors import OrbitError
from ..hybrid import (
    _M_HASQ,
    _M_HASQR,
    _M_HAST,
    _M_Q,
    _M_QR,
    _M_T,
    _M_Z,
    N_MEM,
    RULE_CODES,
    hybrid_step_kernel,
)
from ..iosys import ClosedLoop
from ..law import LAW_SLICE, N_LAW_OUT, N_Z, control_law_batch, z_step
from .common import richardson_jacobian

#: Relative step of the Richardson differences (``h max(1, |x|)`` per coordinate).
REL_STEP = 1e-4
_DZ = LAW_SLICE["dz"]
_RULE_NEVER = RULE_CODES["never"]
_M_DZ = _M_Z + N_Z


class Run(NamedTuple):
    """A nominal run of the sampled map over samples ``k0 .. k0 + n - 1``.

    Attributes
    ----------
    X : (n + 1, ns) ndarray
        Plant states at the samples (``X[n]`` after the last, or the closing node).
    Xn : (n, ns) ndarray
        The map's image of each ``X[k]`` (``X[k + 1]`` for a sequential run).
    Y : (n, 13) ndarray
        Measurements, the quaternion lifted as the controller saw it.
    R : (n, 25) ndarray
        Reference samples (lifted).
    Z : (n + 1, N_Z) ndarray
        Controller states used at each sample.
    Zn : (n, N_Z) ndarray
        Their images.
    U : (n, 4) ndarray
        Commands ``T, tau``.
    TH : (n,) ndarray
        ``|theta_err|`` in the set in force.
    h : int
        The MRP set held.
    k0 : int
        Index of the first sample.
    """

    X: np.ndarray
    Xn: np.ndarray
    Y: np.ndarray
    R: np.ndarray
    Z: np.ndarray
    Zn: np.ndarray
    U: np.ndarray
    TH: np.ndarray
    h: int
    k0: int


@njit(cache=True)
def _retract(x: np.ndarray, d: np.ndarray) -> np.ndarray:  # pragma: no cover - jit
    """The plant (or measurement) state at tangent coordinates ``d`` about ``x``:
    ``p + dp, v + dv, q ⊗ exp(theta / 2), w + dw`` and the further states plus theirs."""
    y = x.copy()
    for i in range(6):
        y[i] += d[i]
    ang = math.sqrt(d[6] * d[6] + d[7] * d[7] + d[8] * d[8])
    c = math.cos(0.5 * ang)
    s = 0.5 if ang < 1e-300 else math.sin(0.5 * ang) / ang
    b0, b1, b2, b3 = c, s * d[6], s * d[7], s * d[8]
    a0, a1, a2, a3 = x[6], x[7], x[8], x[9]
    y[6] = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    y[7] = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    y[8] = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    y[9] = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    for i in range(10, x.size):
        y[i] += d[i - 1]
    return y


@njit(cache=True)
def _chart(base: np.ndarray, x: np.ndarray) -> np.ndarray:  # pragma: no cover - jit
    """Tangent coordinates of ``x`` about ``base`` (inverse of :func:`_retract` on the unit
    sphere: the rotation vector of the normalised ``base_q* ⊗ x_q``, either sign of ``x_q``)."""
    d = np.empty(base.size - 1)
    for i in range(6):
        d[i] = x[i] - base[i]
    na = math.sqrt(base[6] ** 2 + base[7] ** 2 + base[8] ** 2 + base[9] ** 2)
    nb = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    a0, a1, a2, a3 = base[6] / na, -base[7] / na, -base[8] / na, -base[9] / na
    b0, b1, b2, b3 = x[6] / nb, x[7] / nb, x[8] / nb, x[9] / nb
    e0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    e1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    e2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    e3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    if e0 < 0.0:
        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
    s = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
    f = 2.0 if s < 1e-300 else 2.0 * math.atan2(s, e0) / s
    d[6], d[7], d[8] = f * e1, f * e2, f * e3
    for i in range(10, x.size):
        d[i - 1] = x[i] - base[i]
    return d


def _steps(x: np.ndarray) -> np.ndarray:
    """Richardson steps of the tangent coordinates of ``x``."""
    mag = np.r_[np.abs(x[0:6]), np.ones(3), np.abs(x[10:])]
    return REL_STEP * np.maximum(1.0, mag)


class SampledMap:
    """The sampled closed loop's map with the MRP set held (see the module docstring).

    Parameters
    ----------
    cl : ClosedLoop
        Plant, controller parameters and reference.
    dt : float
        Sample period (s).
    substeps : int
        Plant RK4 steps per sample.
    zi : tuple of int
        Active controller states (:func:`~mrpquad_ctrl.law.active_states`).
    """

    def __init__(self, cl: ClosedLoop, dt: float, substeps: int, zi: tuple[int, ...]):
        from ..simulate import _plant_stepper

        self.cl, self.dt, self.substeps, self.zi = cl, float(dt), int(substeps), tuple(zi)
        self.step = _plant_stepper(cl.plant, substeps)
        self.P = cl.params.as_array()
        self.delta = float(cl.params.delta)
        tc = float(cl.params.tau_c)
        self.S_full = np.array([z_step(self.dt, tc, i) for i in range(N_Z)])
        self.S = self.S_full[list(self.zi)]

    def measure(self, x: np.ndarray) -> np.ndarray:
        """The plant's outputs at ``x`` (its output function; time and inputs unused).

        Parameters
        ----------
        x : ndarray
            Plant state.

        Returns
        -------
        (13,) ndarray
            ``p, v, q, w`` as the controller measures them.
        """
        from ..simulate import _measure

        return np.ascontiguousarray(_measure(self.cl, 0.0, x), dtype=float)

    def run(self, x0, mem0, k0: int, n: int) -> Run:
        """The sequential run from ``x0`` with memory ``mem0`` (:data:`~mrpquad_ctrl.hybrid.
        MEM_LAYOUT`) over samples ``k0 .. k0 + n - 1``, the memory evolving as in
        ``simulate_sampled`` (sign lifts, controller states) but the MRP set held.

        Parameters
        ----------
        x0 : ndarray
            Plant state at sample ``k0``.
        mem0 : ndarray
            Controller memory before it.
        k0, n : int
            First sample and number of samples.

        Returns
        -------
        Run
        """
        ns = self.cl.plant.nstates
        X = np.empty((n + 1, ns))
        Y = np.empty((n, 13))
        R = np.empty((n, 25))
        Z = np.empty((n + 1, N_Z))
        U = np.empty((n, 4))
        TH = np.empty(n)
        x = np.array(x0, dtype=float)
        mem = np.array(mem0, dtype=float)
        out = np.empty(N_LAW_OUT)
        other = np.empty(N_LAW_OUT)
        mem_out = np.empty(N_MEM)
        for i in range(n):
            t = (k0 + i) * self.dt
            X[i] = x
            y = self.measure(x)
            r = np.ascontiguousarray(self.cl.trajectory.sample(t), dtype=float)
            status, nrm = hybrid_step_kernel(y, r, t, mem, self.P, self.delta, _RULE_NEVER, -1,
                                             out, other, mem_out)
            if status < 0:
                raise OrbitError(f"the nominal run diverged at t = {t:.6g} s (the law's "
                                 f"output is not finite)")
            Y[i], R[i], U[i], TH[i] = y, r, out[0:4], nrm
            Z[i] = mem_out[_M_Z:_M_Z + N_Z]
            mem[:] = mem_out
            x = self.step(t, x, out[0:4], self.dt)
            if not np.all(np.isfinite(x)):
                raise OrbitError(f"the nominal run diverged at t = {t + self.dt:.6g} s")
        X[n] = x
        Z[n] = mem[_M_Z:_M_Z + N_Z] + mem[_M_DZ:_M_DZ + N_Z] * self.S_full
        h = int(mem[0])
        return Run(X, X[1:].copy(), Y, R, Z, Z[1:].copy(), U, TH, h, k0)

    def image(self, k: int, x: np.ndarray, z: np.ndarray, h: int):
        """One sample of the map at sample index ``k`` from plant state ``x`` and controller
        states ``z`` (all N_Z), the quaternions taken as they are (no sign lift).

        Parameters
        ----------
        k : int
            Absolute sample index (time ``k dt``).
        x : ndarray
            Plant state.
        z : (N_Z,) ndarray
            Controller states used at the sample.
        h : int
            MRP set.

        Returns
        -------
        x_next, z_next, y, r, u, theta_norm
        """
        t = k * self.dt
        y = self.measure(x)
        r = np.ascontiguousarray(self.cl.trajectory.sample(t), dtype=float)
        mem = np.zeros(N_MEM)
        mem[0] = h
        mem[_M_Q:_M_Q + 4] = y[6:10]
        mem[_M_QR:_M_QR + 4] = r[15:19]
        mem[_M_HASQ] = mem[_M_HASQR] = mem[_M_HAST] = 1.0
        mem[_M_T] = t
        mem[_M_Z:_M_Z + N_Z] = z
        out = np.empty(N_LAW_OUT)
        other = np.empty(N_LAW_OUT)
        mem_out = np.empty(N_MEM)
        status, nrm = hybrid_step_kernel(y, r, t, mem, self.P, self.delta, _RULE_NEVER, -1,
                                         out, other, mem_out)
        if status < 0:
            raise OrbitError(f"the law's output is not finite at t = {t:.6g} s")
        xn = self.step(t, x, out[0:4], self.dt)
        zn = z + out[_DZ] * self.S_full
        return xn, zn, y, r, out[0:4].copy(), nrm

    def shoot(self, k0: int, X: np.ndarray, Z: np.ndarray, h: int) -> Run:
        """The map applied to every node ``X[k], Z[k]`` (samples ``k0 + k``) at once (multiple
        shooting): a :class:`Run` whose ``Xn, Zn`` are the images.

        Parameters
        ----------
        k0 : int
            Sample index of the first node.
        X, Z : ndarrays
            Nodes, shapes (n + 1, ns) and (n + 1, N_Z) (the last one closes the run).
        h : int
            MRP set.

        Returns
        -------
        Run
        """
        n = X.shape[0] - 1
        Xn = np.empty((n, X.shape[1]))
        Zn = np.empty((n, N_Z))
        Y = np.empty((n, 13))
        R = np.empty((n, 25))
        U = np.empty((n, 4))
        TH = np.empty(n)
        for k in range(n):
            Xn[k], Zn[k], Y[k], R[k], U[k], TH[k] = self.image(k0 + k, X[k], Z[k], h)
            if not np.all(np.isfinite(Xn[k])):
                raise OrbitError(f"the map is not finite at t = {(k0 + k + 1) * self.dt:.6g} s")
        return Run(X, Xn, Y, R, Z, Zn, U, TH, h, k0)

    def _plant_jacobians(self, xk, xn, uk, yk, hx, hu):
        """``A, B, C`` of one sample through the plant's own stepper and output function."""
        step, dt, m = self.step, self.dt, xk.size - 1

        def fx(d):
            return _chart(xn, step(0.0, _retract(xk, d), uk, dt))

        def fu(du):
            return _chart(xn, step(0.0, xk, uk + du, dt))

        def fy(d):
            return _chart(yk, self.measure(_retract(xk, d)))

        return (richardson_jacobian(fx, np.zeros(m), hx),
                richardson_jacobian(fu, np.zeros(4), hu),
                richardson_jacobian(fy, np.zeros(m), hx))

    def jacobians(self, run: Run):
        """Per-sample Jacobians ``A, B, C, K, Kc, Ka, Kb`` of the map about ``run``.

        Parameters
        ----------
        run : Run
            The nodes and their images.

        Returns
        -------
        tuple of ndarrays
            ``A (n, m, m), B (n, m, 4), C (n, 12, m), K (n, 4, 12), Kc (n, 4, nz),
            Ka (n, nz, nz), Kb (n, nz, 12)`` (``m`` plant coordinates).
        """
        X, Xn, Y, U = run.X, run.Xn, run.Y, run.U
        n = U.shape[0]
        m = X.shape[1] - 1
        A = np.zeros((n, m, m))
        B = np.zeros((n, m, 4))
        C = np.zeros((n, 12, m))
        hxs = np.array([_steps(x) for x in X[:n]])
        hus = np.array([_u_steps(u) for u in U])
        pp = _rigid_params(self.cl)
        if pp is not None:
            _rigid_jacobians(X, Xn, Y, U, hxs, hus, self.dt, self.substeps, float(pp.m), pp.J,
                             pp.J_inv, float(pp.g), float(pp.k_norm), A, B, C)
        else:
            for k in range(n):
                A[k], B[k], C[k] = self._plant_jacobians(X[k], Xn[k], U[k], Y[k], hxs[k],
                                                         hus[k])
        K, Kc, Ka, Kb = _controller_jacobians(self.cl, Y, run.R, run.Z, run.h, self.zi,
                                              self.S)
        return A, B, C, K, Kc, Ka, Kb


@njit(cache=True)
def _rigid_jacobians(X, Xn, Y, U, hx, hu, dt, substeps, m, J, J_inv, g, k_norm, A, B,
                     C):  # pragma: no cover - jit
    """``A, B, C`` of the rigid-body plant's sampled step (its compiled RK4 and output
    kernels) at every sample, by the Richardson differences of
    :func:`~.common.richardson_jacobian` (the same stencil and weights)."""
    n = U.shape[0]
    for k in range(n):
        xk, xn, yk = X[k], Xn[k], Y[k]
        u = U[k]
        for j in range(12 + 4):
            col = np.zeros(12)
            for si in range(4):
                s = (1.0, -1.0, 0.5, -0.5)[si]
                uu = u.copy()
                d = np.zeros(12)
                if j < 12:
                    d[j] = s * hx[k, j]
                else:
                    uu[j - 12] += s * hu[k, j - 12]
                xs = _retract(xk, d)
                f = _chart(xn, _rk4_kernel(xs, uu[0], uu[1], uu[2], uu[3], dt, substeps, m, J,
                                           J_inv, g, k_norm))
                w = (-1.0 / 3.0, 1.0 / 3.0, 8.0 / 3.0, -8.0 / 3.0)[si]
                hj = hx[k, j] if j < 12 else hu[k, j - 12]
                for i in range(12):
                    col[i] += w * f[i] / (2.0 * hj)
                if j < 12:
                    fy = _chart(yk, _output_kernel(xs))
                    for i in range(12):
                        C[k, i, j] += w * fy[i] / (2.0 * hj)
            for i in range(12):
                if j < 12:
                    A[k, i, j] = col[i]
                else:
                    B[k, i, j - 12] = col[i]


def _u_steps(u: np.ndarray) -> np.ndarray:
    """Richardson steps of the commands ``T, tau`` (torques on the thrust's scale)."""
    return REL_STEP * np.maximum(np.abs(u), max(abs(u[0]), 1e-12) * 1e-3)


def _rigid_params(cl: ClosedLoop):
    """The compiled rigid-body plant's parameters (its plant block), else None."""
    from mrpquad_models.quadrotor import PlantParams

    from ..signals import INPUT_NAMES

    pp = getattr(cl.plant, "plant_params", None)
    if isinstance(pp, PlantParams) and list(cl.plant.input_labels) == list(INPUT_NAMES):
        return pp
    return None


def _controller_jacobians(cl, Y, R, Z, h, zi, S, chunk: int = 400):
    """``K, Kc, Ka, Kb`` at every sample, the law in batches (Richardson stencils)."""
    n = Y.shape[0]
    nz = len(zi)
    nd = 12 + nz
    K = np.empty((n, 4, 12))
    Kc = np.empty((n, 4, nz))
    Ka = np.empty((n, nz, nz))
    Kb = np.empty((n, nz, 12))
    stencil = (1.0, -1.0, 0.5, -0.5)
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        rows_y, rows_z, rows_r = [], [], []
        steps = np.empty((b - a, nd))
        for k in range(a, b):
            hy = _steps(Y[k])
            hz = REL_STEP * np.maximum(1.0, np.abs(Z[k, zi])) if nz else np.zeros(0)
            steps[k - a] = np.r_[hy, hz]
            for j in range(nd):
                for s in stencil:
                    d = np.zeros(nd)
                    d[j] = s * steps[k - a, j]
                    rows_y.append(_retract(Y[k], d[:12]))
                    z = Z[k].copy()
                    z[list(zi)] += d[12:]
                    rows_z.append(z)
                    rows_r.append(R[k])
        out = control_law_batch(np.array(rows_y), np.array(rows_r), float(h), cl.params,
                                Z=np.array(rows_z))
        f = np.concatenate([out[:, 0:4], out[:, _DZ][:, list(zi)]], axis=1)
        f = f.reshape(b - a, nd, 4, 4 + nz)
        for k in range(a, b):
            hk = steps[k - a]
            d1 = (f[k - a, :, 0] - f[k - a, :, 1]) / (2.0 * hk[:, None])
            d2 = (f[k - a, :, 2] - f[k - a, :, 3]) / hk[:, None]
            J = ((4.0 * d2 - d1) / 3.0).T  # (4 + nz, nd)
            K[k], Kc[k] = J[:4, :12], J[:4, 12:]
            Ka[k] = np.eye(nz) + S[:, None] * J[4:, 12:]
            Kb[k] = S[:, None] * J[4:, :12]
    return K, Kc, Ka, Kb


def transitions(A, B, C, K, Kc, Ka, Kb) -> np.ndarray:
    """Closed-loop transitions ``Phi_k = [[A + B K C, B Kc], [Kb C, Ka]]`` per sample.

    Parameters
    ----------
    A, B, C, K, Kc, Ka, Kb : ndarrays
        As returned by :meth:`SampledMap.jacobians`.

    Returns
    -------
    (n, m + nz, m + nz) ndarray
    """
    n, m = A.shape[0], A.shape[1]
    nz = Ka.shape[1]
    Phi = np.zeros((n, m + nz, m + nz))
    Phi[:, :m, :m] = A + B @ K @ C
    Phi[:, :m, m:] = B @ Kc
    Phi[:, m:, :m] = Kb @ C
    Phi[:, m:, m:] = Ka
    return Phi
