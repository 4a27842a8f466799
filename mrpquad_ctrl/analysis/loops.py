"""Loop models at hover: the minimal-state model, its ZOH discretisation, the loops broken at
the plant input and output (SISO and MIMO) and the w-plane map of discrete loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..iosys import ClosedLoop
from ..law import active_states, z_step
from .common import (
    INPUT_CHANNELS,
    MINIMAL_STATES,
    OUTPUT_CHANNELS,
    qexp_half,
    qleft,
    qmul,
    richardson_jacobian,
)
from .trim import Trim, coordinate_map, extra_state_names


@dataclass(frozen=True, eq=False)
class LoopModel:
    """Linear plant (minimal coordinates) and controller gain at a trim.

    Attributes
    ----------
    A, B, C : ndarray, shapes (n, n), (n, 4), (12, n)
        Plant (n = 12 + ``len(extra_states)`` + 4 ``delay``): 12 states ``p, v, theta, w``, then the plant's further states
        (:attr:`extra_states`, e.g. rotor speeds) and the delay states; inputs ``T, tau``
        (the controller's command: for a plant with a mixer and rotor lag, the break point is
        before them); outputs the 12 measured coordinates (``C`` restricted to the first 12
        states is the identity up to differentiation error).
    K : ndarray, shape (4, 12)
        Controller gain ``du = K dy + Kc dz`` (its static part; the reference is held at its
        t = 0 sample).
    Ka, Kb, Kc : ndarray, shapes (nz, nz), (nz, 12), (4, nz)
        The controller's own dynamics, ``dz' = Ka dz + Kb dy`` (continuous) or
        ``dz[k+1] = Ka dz[k] + Kb dy[k]`` (discrete: the step of
        :func:`mrpquad_ctrl.law.z_step`, as :class:`~mrpquad_ctrl.HybridController`
        integrates them), for a law with controller states (D11, D13); empty (nz = 0) for
        the paper's static law.
    z_index : tuple of int
        Which entries of the law's ``z`` these states are (:func:`~mrpquad_ctrl.law.
        active_states`).
    tau_c : float
        The law's rotor-lag compensation time constant (s; 0 = off).
    dt : float or None
        Sampling period (None: continuous time).
    delay : int
        Computational delay in samples (0 or 1; discrete models only).
    n_delay : int
        Extra delay states appended to the plant (4 * delay).
    extra_states : tuple of str
        Names of the plant states after ``p, v, q, w`` kept as minimal coordinates (e.g.
        ``omega[0..3]``, rotor speeds in rad/s); empty for the rigid-body plant.
    norm_pole : float
        The dropped quaternion-norm pole (continuous: ``-2 k_norm``, 1/s; discrete: its z
        value ``exp(-2 k_norm dt)``).
    norm_coupling : float
        Largest absolute entry coupling the dropped norm state ``n`` to the minimal
        coordinates (its row and column of ``A``, its row of ``B``, its column of ``C``
        before the reduction); ~0 up to differentiation error, which justifies dropping it.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    dt: float | None = None
    delay: int = 0
    norm_pole: float = float("nan")
    norm_coupling: float = 0.0
    extra_states: tuple[str, ...] = ()
    Ka: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    Kb: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    Kc: np.ndarray = field(default_factory=lambda: np.zeros((4, 0)))
    z_index: tuple[int, ...] = ()
    tau_c: float = 0.0

    @property
    def n_ctrl(self) -> int:
        """States of the controller (0, or 6 with integral action)."""
        return self.Ka.shape[0]

    def augmented(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plant and controller states together, ``X = (x, z)``: ``(A_X, B_X, C_u)`` with
        ``X' = A_X X + B_X u`` for the plant input ``u`` and the controller's command
        ``u_ctrl = C_u X`` (its measurement taken from the plant's output).

        Returns
        -------
        A_X, B_X, C_u : ndarray
            Shapes (n + nz, n + nz), (n + nz, 4), (4, n + nz).
        """
        n, nz = self.A.shape[0], self.n_ctrl
        A_X = np.zeros((n + nz, n + nz))
        A_X[:n, :n] = self.A
        A_X[n:, :n] = self.Kb @ self.C
        A_X[n:, n:] = self.Ka
        B_X = np.vstack([self.B, np.zeros((nz, self.B.shape[1]))])
        C_u = np.hstack([self.K @ self.C, self.Kc])
        return A_X, B_X, C_u

    @property
    def n_minimal(self) -> int:
        """Plant coordinates before the delay states: 12 + ``len(extra_states)``."""
        return 12 + len(self.extra_states)

    @property
    def n_delay(self) -> int:
        """Delay states appended to the plant (4 ``delay``)."""
        return self.A.shape[0] - self.n_minimal

    @property
    def A_cl(self) -> np.ndarray:
        """Closed-loop state matrix ``A + B K C`` (plant and controller states, ``A_X + B_X
        C_u`` of :meth:`augmented`, with integral action)."""
        A_X, B_X, C_u = self.augmented()
        return A_X + B_X @ C_u

    def plant(self) -> ct.StateSpace:
        """The plant as a named ``StateSpace`` (``dt`` 0 or the sampling period).

        Returns
        -------
        control.StateSpace
            ``A, B, C`` with ``D = 0``, named ``plant_lin``: inputs ``T, tau[0..2]``, outputs
            ``p[0]`` ... ``w[2]``, states the minimal coordinates, :attr:`extra_states` and
            ``u_delay[0..3]`` for a delayed model.
        """
        states = [*MINIMAL_STATES, *self.extra_states,
                  *(f"u_delay[{i}]" for i in range(self.n_delay))]
        return ct.ss(self.A, self.B, self.C, 0.0, dt=0 if self.dt is None else self.dt,
                     inputs=list(INPUT_CHANNELS), outputs=list(OUTPUT_CHANNELS),
                     states=states, name="plant_lin")

    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of :attr:`A_cl` (z-plane for a discrete model).

        Returns
        -------
        ndarray of complex, shape (n,)
            Closed-loop poles on the minimal coordinates and the controller's states (1/s,
            or z values), without the dropped norm pole (:attr:`norm_pole`).
        """
        return np.linalg.eigvals(self.A_cl)


def _plant_jacobians(plant, x0: np.ndarray, u0: np.ndarray, h: float) -> ct.StateSpace:
    """``A, B`` (command columns ``T, tau``), ``C`` of a plant with actuator states, by
    :func:`richardson_jacobian` with steps relative to each entry.

    Used instead of ``ct.linearize`` for such plants: its absolute forward step leaves a
    relative error of about 1e-6 on the rotor-speed columns (speeds of 1e2..1e3 rad/s), which
    shows up as a spurious coupling between axes that are decoupled at hover (and makes the
    multi-loop disk margin's channel split, :func:`~.margins.loop_components`, fail).
    """
    prm = plant.params

    def f_x(x):
        return np.asarray(plant.updfcn(0.0, x, u0, prm), dtype=float)

    def f_u(u):
        uu = u0.copy()
        uu[:4] = u
        return np.asarray(plant.updfcn(0.0, x0, uu, prm), dtype=float)

    def g_x(x):
        return np.asarray(plant.outfcn(0.0, x, u0, prm), dtype=float)

    sx = h * np.maximum(1.0, np.abs(x0))
    su = h * np.maximum(np.abs(u0[:4]), np.abs(u0[0]))  # torques scaled by the thrust
    return ct.ss(richardson_jacobian(f_x, x0, sx), richardson_jacobian(f_u, u0[:4], su),
                 richardson_jacobian(g_x, x0, sx), 0.0)


def loop_model(cl: ClosedLoop, trim: Trim, eps: float = 1e-7, h: float = 1e-4) -> LoopModel:
    """Linear plant (``ct.linearize`` of the plant block) and controller gain at a trim.

    The plant's states are mapped to ``(p, v, theta, w, e, n)`` (:func:`coordinate_map`; ``e``
    the states after ``p, v, q, w``, such as rotor speeds) and the decoupled norm state ``n``
    dropped. The plant is linearized with its further inputs (wind) at zero and only the
    command columns ``T, tau`` of ``B`` are kept (a plant with actuator states by
    :func:`_plant_jacobians`, the rigid-body plant by ``ct.linearize``). ``K`` is the Jacobian of the controller
    block's output with respect to the minimal measurement, the attitude perturbed on the
    unit sphere (``q0 ⊗ exp(theta / 2)``), by central differences with a Richardson step.

    Parameters
    ----------
    cl : ClosedLoop
        The closed loop (:func:`~.trim.hover_closed_loop`); its controller block is the law
        of eqs (15), (16), (32)-(34) with the reference held at its t = 0 sample.
    trim : Trim
        The trim to linearize about (:func:`~.trim.trim_hover`).
    eps : float
        Forward-difference step of ``ct.linearize`` for the rigid-body plant (eq (6)).
    h : float
        Relative step of the Richardson differences: for ``K`` (all plants) and for the plant
        Jacobians of a plant with actuator states (steps ``h max(1, |x|)``).

    Returns
    -------
    LoopModel
        Continuous-time model (``dt`` None): ``A`` (12 + n_e) square, ``B`` (12 + n_e) x 4,
        ``C`` 12 x (12 + n_e), ``K`` 4 x 12, with ``norm_pole`` and ``norm_coupling`` of the
        dropped norm state (n_e = plant states after ``p, v, q, w``).
    """
    plant, ctrl = cl.plant, cl.ctrl
    x_all = trim.states
    x0 = x_all[:plant.nstates]
    u0 = np.zeros(plant.ninputs)
    u0[:4] = trim.controls
    ne = x0.size - 13
    P = ct.linearize(plant, x0, u0, t=0.0, eps=eps) if ne == 0 else _plant_jacobians(
        plant, x0, u0, h)
    q0 = x0[6:10]
    nm = 12 + ne  # minimal coordinates; the norm state is the last one
    M = coordinate_map(q0, ne)
    Minv = np.linalg.inv(M)
    Az = Minv @ P.A @ M
    Bz = Minv @ np.asarray(P.B)[:, :4]
    # output map: p, v, theta = 2 vec(q0* ⊗ dq_out), w
    Ny = np.zeros((12, 13))
    Ny[0:6, 0:6] = np.eye(6)
    Ny[6:9, 6:10] = 2.0 * qleft(q0).T[1:4]
    Ny[9:12, 10:13] = np.eye(3)
    Cz = Ny @ P.C @ M
    coupling = float(max(np.abs(Az[nm, :nm]).max(), np.abs(Az[:nm, nm]).max(),
                         np.abs(Bz[nm]).max(), np.abs(Cz[:, nm]).max()))
    r0 = cl.trajectory.sample(0.0)
    h_set = float(cl.sys.params.get("mrp_set", 1)) if cl.sys.params else 1.0
    cparams = {"mrp_set": h_set}
    y0 = np.asarray(plant.outfcn(0.0, x0, u0, plant.params), dtype=float)

    nz = ctrl.nstates
    xc0 = x_all[plant.nstates:plant.nstates + nz]

    def meas(dy):
        y = y0.copy()
        y[0:6] += dy[0:6]
        y[6:10] = qmul(y0[6:10], qexp_half(dy[6:9]))
        y[10:13] += dy[9:12]
        return np.concatenate([y, r0])

    def ctrl_out(dy):
        return np.asarray(ctrl.outfcn(0.0, xc0, meas(dy), cparams))[:4]

    sy = h * np.maximum(1.0, np.r_[np.abs(y0[0:6]), np.ones(3), np.abs(y0[10:13])])
    K = richardson_jacobian(ctrl_out, np.zeros(12), sy)
    if nz == 0:
        Ka, Kb, Kc = np.zeros((0, 0)), np.zeros((0, 12)), np.zeros((4, 0))
    else:  # the law's integral states (D11): dz' = Ka dz + Kb dy, du = K dy + Kc dz
        sz = h * np.maximum(1.0, np.abs(xc0))
        u_y0 = meas(np.zeros(12))
        Ka = richardson_jacobian(
            lambda z: np.asarray(ctrl.updfcn(0.0, z, u_y0, cparams), dtype=float), xc0, sz)
        Kb = richardson_jacobian(
            lambda dy: np.asarray(ctrl.updfcn(0.0, xc0, meas(dy), cparams), dtype=float),
            np.zeros(12), sy)
        Kc = richardson_jacobian(
            lambda z: np.asarray(ctrl.outfcn(0.0, z, u_y0, cparams))[:4], xc0, sz)
    return LoopModel(A=Az[:nm, :nm], B=Bz[:nm], C=Cz[:, :nm], K=K,
                     norm_pole=float(Az[nm, nm]), norm_coupling=coupling,
                     extra_states=extra_state_names(plant), Ka=Ka, Kb=Kb, Kc=Kc,
                     z_index=tuple(int(i) for i in active_states(cl.params)) if nz else (),
                     tau_c=float(cl.params.tau_c))


def discretize_loop_model(model: LoopModel, dt: float = 0.01, delay: int = 0) -> LoopModel:
    """ZOH discretisation of the plant (the static controller is unchanged).

    ``delay = 1`` appends a one-sample computational delay on every plant input
    (``u_plant[k] = u[k - 1]``, 4 extra states). The controller's integral states, if any,
    are discretised by forward Euler (``Ka -> I + dt Ka``, ``Kb -> dt Kb``), the update of
    :class:`~mrpquad_ctrl.HybridController`.

    Parameters
    ----------
    model : LoopModel
        Continuous-time model (:func:`loop_model`).
    dt : float
        Sampling period (s), finite and > 0.
    delay : {0, 1}
        Computational delay in samples.

    Returns
    -------
    LoopModel
        The discrete model: ``dt`` and ``delay`` set, ``A, B, C`` the ZOH equivalents (plus
        the 4 delay states), the same ``K``, ``norm_pole = exp(norm_pole dt)``.

    Raises
    ------
    ValueError
        If ``model`` is already discrete, ``dt`` is not finite and > 0, or ``delay`` is not
        0 or 1.
    """
    if model.dt is not None:
        raise ValueError("model is already discrete")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if delay not in (0, 1):
        raise ValueError(f"delay must be 0 or 1 sample, got {delay!r}")
    sysd = ct.c2d(ct.ss(model.A, model.B, model.C, 0.0), dt, method="zoh")
    Ad, Bd, Cd = np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C)
    if delay:
        n, m = Ad.shape[0], Bd.shape[1]
        A2 = np.zeros((n + m, n + m))
        A2[:n, :n] = Ad
        A2[:n, n:] = Bd
        B2 = np.zeros((n + m, m))
        B2[n:] = np.eye(m)
        C2 = np.hstack([Cd, np.zeros((Cd.shape[0], m))])
        Ad, Bd, Cd = A2, B2, C2
    nz = model.n_ctrl
    # the controller's own update, as HybridController: z += step_i dz (law.z_step)
    S = np.diag([z_step(float(dt), model.tau_c, int(i)) for i in model.z_index])
    return LoopModel(A=Ad, B=Bd, C=Cd, K=model.K, dt=float(dt), delay=int(delay),
                     norm_pole=math.exp(model.norm_pole * dt),
                     norm_coupling=model.norm_coupling, extra_states=model.extra_states,
                     Ka=np.eye(nz) + S @ model.Ka, Kb=S @ model.Kb, Kc=model.Kc,
                     z_index=model.z_index, tau_c=model.tau_c)


def _ss(model: LoopModel, A, B, C, D, name: str, inputs, outputs) -> ct.StateSpace:
    return ct.ss(A, B, C, D, dt=0 if model.dt is None else model.dt, name=name,
                 inputs=inputs, outputs=outputs)


def input_loop(model: LoopModel, channel: str) -> ct.StateSpace:
    """Loop transfer function broken at plant input ``channel`` (others closed).

    ``L_i = -K_i C (sI - A - B_{-i} K_{-i} C)^{-1} B_i`` (negative-feedback convention:
    ``feedback(L_i, 1)`` is the closed loop). For a discrete model, the break is at the
    controller output (before the computational delay, if any).

    Parameters
    ----------
    model : LoopModel
        Continuous or discrete loop model.
    channel : {"T", "tau[0]", "tau[1]", "tau[2]"}
        Plant input at which the loop is broken.

    Returns
    -------
    control.StateSpace
        SISO ``L_in_<channel>`` (input ``<channel>_in``, output ``<channel>_ctrl``), with the
        model's ``dt`` (0 for continuous time).

    Raises
    ------
    ValueError
        If ``channel`` is not a plant input.
    """
    i = INPUT_CHANNELS.index(channel)
    others = [k for k in range(4) if k != i]
    A_X, B_X, C_u = model.augmented()
    A = A_X + B_X[:, others] @ C_u[others]
    return _ss(model, A, B_X[:, [i]], -C_u[[i]], 0.0, f"L_in_{channel}",
               [f"{channel}_in"], [f"{channel}_ctrl"])


def output_loop(model: LoopModel, channel: str) -> ct.StateSpace:
    """Loop transfer function broken at plant output ``channel`` (others closed).

    ``L_j = -C_j (sI - A - B K_{:,-j} C_{-j})^{-1} B K_{:,j}``.

    Parameters
    ----------
    model : LoopModel
        Continuous or discrete loop model.
    channel : str
        Plant output at which the loop is broken: ``"p[0]"`` ... ``"w[2]"`` (position m,
        velocity m/s, attitude rotation vector ``theta`` rad, body rate rad/s).

    Returns
    -------
    control.StateSpace
        SISO ``L_out_<channel>`` (input ``<channel>_meas``, output ``<channel>_plant``), with
        the model's ``dt`` (0 for continuous time).

    Raises
    ------
    ValueError
        If ``channel`` is not a plant output.
    """
    j = OUTPUT_CHANNELS.index(channel)
    others = [k for k in range(12) if k != j]
    A, B, C = _output_broken(model, others)
    return _ss(model, A, B[:, [j]], -C[[j]], 0.0, f"L_out_{channel}",
               [f"{channel}_meas"], [f"{channel}_plant"])


def _output_broken(model: LoopModel, closed: list[int]):
    """Plant and controller with the measurements ``closed`` fed back and the others
    entering as inputs: ``(A, B, C)`` with ``B`` the 12 measurement columns and ``C`` the 12
    plant outputs (controller states after the plant's)."""
    n, nz = model.A.shape[0], model.n_ctrl
    Kd, Kb = np.zeros_like(model.K), np.zeros_like(model.Kb)
    Kd[:, closed], Kb[:, closed] = model.K[:, closed], model.Kb[:, closed]
    A = np.zeros((n + nz, n + nz))
    A[:n, :n] = model.A + model.B @ Kd @ model.C
    A[:n, n:] = model.B @ model.Kc
    A[n:, :n] = Kb @ model.C
    A[n:, n:] = model.Ka
    B = np.vstack([model.B @ model.K, model.Kb])
    C = np.hstack([model.C, np.zeros((model.C.shape[0], nz))])
    return A, B, C


def input_loop_mimo(model: LoopModel) -> ct.StateSpace:
    """All four plant-input loops broken at once: ``L = -K C (sI - A)^{-1} B`` (4 x 4).

    Parameters
    ----------
    model : LoopModel
        Continuous or discrete loop model.

    Returns
    -------
    control.StateSpace
        ``L_in`` with inputs ``<c>_in`` and outputs ``<c>_ctrl`` for ``c`` in ``T,
        tau[0..2]``, with the model's ``dt``.
    """
    A_X, B_X, C_u = model.augmented()
    return _ss(model, A_X, B_X, -C_u, np.zeros((4, 4)), "L_in",
               [f"{c}_in" for c in INPUT_CHANNELS], [f"{c}_ctrl" for c in INPUT_CHANNELS])


def output_loop_mimo(model: LoopModel) -> ct.StateSpace:
    """All twelve plant-output loops broken at once: ``L = -C (sI - A)^{-1} B K`` (12 x 12).

    Parameters
    ----------
    model : LoopModel
        Continuous or discrete loop model.

    Returns
    -------
    control.StateSpace
        ``L_out`` with inputs ``<c>_meas`` and outputs ``<c>_plant`` for ``c`` in ``p[0]``
        ... ``w[2]``, with the model's ``dt``.
    """
    A, B, C = _output_broken(model, [])
    return _ss(model, A, B, -C, np.zeros((12, 12)), "L_out",
               [f"{c}_meas" for c in OUTPUT_CHANNELS], [f"{c}_plant" for c in OUTPUT_CHANNELS])




def wplane(L: ct.StateSpace) -> ct.StateSpace:
    """Continuous w-plane equivalent of a discrete loop (inverse Tustin map, exact).

    With ``z = (1 + s dt/2) / (1 - s dt/2)`` the unit circle maps onto the imaginary axis and
    ``L_w(j w_w) = L(e^{j w dt})`` exactly, with ``w_w = (2 / dt) tan(w dt / 2)``: gains and
    phases at corresponding frequencies are identical, so crossings (and margins) of the
    discrete loop are those of ``L_w`` with the frequencies mapped back by
    :func:`unwarp`. (python-control 0.10.2's ``stability_margins`` on the discrete 12-state
    loops themselves returns spurious crossings -- the z-domain polynomials with poles
    clustered at z = 1 are ill-conditioned -- while the w-plane system is well conditioned.)
    Requires no pole at ``z = -1``.

    Parameters
    ----------
    L : control.StateSpace
        Discrete-time loop (``L.dt`` the sampling period, s).

    Returns
    -------
    control.StateSpace
        Continuous-time ``L_w`` (named ``<L.name>_w``, same input and output labels):
        ``A_c = (2/dt) (A - I)(I + A)^-1``, ``B_c = B``, ``C_c = (4/dt) C (I + A)^-2``,
        ``D_c = D - C (I + A)^-1 B``.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``L`` has a pole at ``z = -1`` (``I + A`` singular).
    """
    dt = float(L.dt)
    Ad, Bd, Cd, Dd = (np.asarray(M, dtype=float) for M in (L.A, L.B, L.C, L.D))
    n = Ad.shape[0]
    E = np.linalg.inv(np.eye(n) + Ad)
    Ac = (2.0 / dt) * (Ad - np.eye(n)) @ E
    Cc = (4.0 / dt) * Cd @ E @ E
    Dc = Dd - Cd @ E @ Bd
    return ct.ss(Ac, Bd, Cc, Dc, inputs=L.input_labels, outputs=L.output_labels,
                 name=f"{L.name}_w")


def unwarp(omega_w, dt: float):
    """Map w-plane frequencies back to the discrete loop's frequencies (rad/s).

    The inverse of ``w_w = (2 / dt) tan(w dt / 2)`` (:func:`wplane`).

    Parameters
    ----------
    omega_w : float or array_like
        w-plane frequencies (rad/s).
    dt : float
        Sampling period (s).

    Returns
    -------
    ndarray
        ``w = (2 / dt) arctan(w_w dt / 2)`` (rad/s), same shape as ``omega_w``; in ``[0, pi
        / dt)`` for non-negative finite ``omega_w`` (``pi / dt`` for ``inf``).
    """
    return (2.0 / dt) * np.arctan(np.asarray(omega_w, dtype=float) * dt / 2.0)
