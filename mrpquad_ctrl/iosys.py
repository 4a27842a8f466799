"""python-control adapters: the controller and reference as ``NonlinearIOSystem`` blocks.

The controller block is a static map (no continuous states) from the measured state and the
reference to ``T`` and ``tau`` that calls :func:`mrpquad_ctrl.law.control_law_fast`; the
hybrid memory (MRP set) is the python-control parameter ``mrp_set``, owned by the hybrid
simulator. Gains and model data are baked into the block (not python-control ``params``):
``interconnect`` merges the params of all blocks into one dictionary, which would silently
tie a controller's ``m`` to the plant's (docs/guide/python-control.md). A plant/controller mismatch is therefore
expressed by building the two blocks with different numbers.

python-control evaluates every block once with all-zero internal signals before the real
pass (upstream issues #933, #1009). The controller recognises that placeholder -- both the
measured quaternion ``q`` and the reference quaternion ``qr`` exactly zero, which no real
signal can be since ``qr`` comes from a trajectory -- and returns zero thrust and torque for
it. Any other bad input (a zero ``q`` with a valid ``qr``, NaN, a non-unit quaternion) raises
:class:`~mrpquad_ctrl.errors.StateError` like the law itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .errors import ParameterTypeError
from .law import LAW_SLICE, N_LAW_OUT, N_Z, Z_BLOCKS, active_states, control_law_fast
from .params import ControllerParams
from .signals import INPUT_NAMES, N_STATE, REF_NAMES, REF_SLICE, STATE_NAMES, STATE_SLICE
from .trajectory import Trajectory

_Q = STATE_SLICE["q"]
_QR = slice(N_STATE + REF_SLICE["qr"].start, N_STATE + REF_SLICE["qr"].stop)

_DZ = LAW_SLICE["dz"]
#: State names of the controller block with integral action (D11).
Z_NAMES = [f"{b}[{i}]" for b, n in Z_BLOCKS for i in range(n)]

#: Diagnostics that :func:`controller_iosys` can expose as extra outputs.
DIAGNOSTIC_OUTPUTS = ("theta_err", "w_err", "p_err", "v_err", "sat_p", "sat_v", "h", "V2")


def _is_placeholder(u: np.ndarray) -> bool:
    return not u[_Q].any() and not u[_QR].any()


def output_selection(slices: dict[str, slice], diagnostics: tuple[str, ...],
                     allowed: tuple[str, ...], mrp_set: int) -> tuple[np.ndarray, list[str]]:
    """Indices into a controller's flat output and the block's output names: ``T``,
    ``tau[0..2]`` (the first four entries) then each diagnostic of ``slices`` (``name`` or
    ``name[i]``). Raises ValueError for a diagnostic not in ``allowed`` or a bad default
    ``mrp_set``."""
    for d in diagnostics:
        if d not in allowed:
            raise ValueError(f"unknown diagnostic {d!r}; choose from {allowed}")
    if mrp_set not in (1, -1, 0):
        raise ValueError(f"mrp_set must be +1, -1 or 0, got {mrp_set!r}")
    idx = np.concatenate([np.arange(4)] + [np.arange(slices[d].start, slices[d].stop)
                                           for d in diagnostics]).astype(int)
    out_names = list(INPUT_NAMES)
    for d in diagnostics:
        n = slices[d].stop - slices[d].start
        out_names += [d] if n == 1 else [f"{d}[{i}]" for i in range(n)]
    return idx, out_names


def controller_iosys(params: ControllerParams | None = None, mrp_set: int = 1,
                     name: str = "ctrl", diagnostics: tuple[str, ...] = ()
                     ) -> ct.NonlinearIOSystem:
    """The hybrid backstepping law, eqs (15), (16), (32)-(34), as a python-control block.

    Parameters
    ----------
    params : ControllerParams, optional
        Gains and the controller's model; the paper's defaults when omitted.
    mrp_set : {+1, -1, 0}
        Default value of the python-control parameter ``mrp_set`` (MRP set of the attitude
        error: +1 original eq 1a, -1 shadow eq 1b, 0 the shortest set chosen memorylessly).
    name : str
        System name.
    diagnostics : tuple of str
        Extra outputs from :data:`DIAGNOSTIC_OUTPUTS` (e.g. ``("theta_err", "V2")``), named
        ``theta_err[0..2]``, ``V2`` ...

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``p[0..2], v[0..2], q[0..3], w[0..2]`` (measured state) and ``pd, vd, ad, jd,
        sd, qr, wr, dwr`` (reference); outputs ``T`` (N), ``tau[0..2]`` (N m) and the
        requested diagnostics; parameter ``mrp_set``. No states, unless the law has
        integral action (D11): then the states ``xi[0..2]`` (m/s^2, when ``k_i > 0``) and
        ``zeta[0..2]`` (N m, when ``k_iw > 0``) of the force and torque estimators, and
        with rotor-lag compensation (``tau_c > 0``, D13) ``u_act[0..3]`` (N, N m), the
        controller's model of the rotors' wrench; their derivative is the law's ``dz``;
        they appear in trims and linearizations.

    Examples
    --------
    >>> import numpy as np
    >>> from mrpquad_ctrl.trajectory import Hover
    >>> ctrl = controller_iosys(diagnostics=("V2",))
    >>> ctrl.ninputs, ctrl.nstates, ctrl.output_labels
    (38, 0, ['T', 'tau[0]', 'tau[1]', 'tau[2]', 'V2'])
    >>> x = [0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]        # at the hover point, level
    >>> u = ctrl.output(0.0, [], np.concatenate([x, Hover((0, 0, 1)).sample(0.0)]))
    >>> np.round(u, 4).tolist()                          # T = m g = 4.5126 N, no torque
    [4.5126, 0.0, 0.0, 0.0, 0.0]
    """
    if params is not None and not isinstance(params, ControllerParams):
        raise ParameterTypeError(f"params must be a ControllerParams (or None for the "
                                 f"paper's), got {type(params).__name__}")
    prm = params or ControllerParams()
    P = prm.as_array()
    idx, out_names = output_selection(LAW_SLICE, diagnostics, DIAGNOSTIC_OUTPUTS, mrp_set)
    zero = np.zeros(len(idx))

    # only the estimators that are on are states (an estimator with zero gain would be a
    # constant, a pole at exactly 0 that no input reaches)
    active = active_states(prm)
    integral = active.size > 0
    dz_index = np.arange(_DZ.start, _DZ.stop)[active]

    def _z(x):
        z = np.zeros(N_Z)
        z[active] = np.asarray(x, dtype=float)
        return z

    def _outfcn(t, x, u, params=None):
        u = np.asarray(u, dtype=float)
        if _is_placeholder(u):
            return zero
        h = (params or {}).get("mrp_set", mrp_set)
        return control_law_fast(u[:N_STATE], u[N_STATE:], h, P,
                                _z(x) if integral else None).flat[idx]

    def _updfcn(t, x, u, params=None):
        u = np.asarray(u, dtype=float)
        if _is_placeholder(u):
            return np.zeros(active.size)
        h = (params or {}).get("mrp_set", mrp_set)
        return control_law_fast(u[:N_STATE], u[N_STATE:], h, P, _z(x)).flat[dz_index]

    sys = ct.nlsys(_updfcn if integral else None, _outfcn, inputs=STATE_NAMES + REF_NAMES,
                   outputs=out_names,
                   states=[Z_NAMES[i] for i in active] if integral else None,
                   name=name, params={"mrp_set": mrp_set})
    sys.controller_params = prm
    return sys


def reference_iosys(trajectory: Trajectory, name: str = "ref") -> ct.NonlinearIOSystem:
    """A reference trajectory r(t), eq (7), as a python-control block with no inputs.

    Outputs ``pd[0..2], vd, ad, jd, sd, qr[0..3], wr, dwr`` from ``trajectory.sample(t)``.

    Parameters
    ----------
    trajectory : Trajectory
        Any :class:`~mrpquad_ctrl.trajectory.Trajectory`.
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        No inputs, no states, the 25 reference outputs (m, m/s ... m/s^4, quaternion,
        rad/s, rad/s^2).
    """
    if not isinstance(trajectory, Trajectory):
        raise TypeError(f"trajectory must be a mrpquad_ctrl.trajectory.Trajectory, "
                        f"got {type(trajectory).__name__}")

    def _outfcn(t, x, u, params=None):
        return trajectory.sample(float(t))

    sys = ct.nlsys(None, _outfcn, inputs=0, outputs=list(REF_NAMES), name=name)
    sys.trajectory = trajectory
    return sys


#: External inputs of :func:`closed_loop_iosys`: additive disturbances at the plant input.
DISTURBANCE_NAMES = ["dT", "dtau[0]", "dtau[1]", "dtau[2]"]


@dataclass(frozen=True)
class ClosedLoop:
    """A closed loop and its parts, as built by :func:`closed_loop_iosys`.

    Attributes
    ----------
    sys : control.InterconnectedSystem
        Plant + controller + reference; states = the plant's; inputs ``dT, dtau[0..2]``
        (additive actuator disturbances, zero in nominal runs; they also make
        ``ct.linearize`` work, upstream #1176); outputs ``p, v, q, w, T, tau``.
    plant, ctrl, ref : control.NonlinearIOSystem
        The blocks.
    """

    sys: ct.InterconnectedSystem
    plant: ct.NonlinearIOSystem
    ctrl: ct.NonlinearIOSystem
    ref: ct.NonlinearIOSystem

    @property
    def params(self) -> ControllerParams:
        """The controller's parameters."""
        return self.ctrl.controller_params

    @property
    def trajectory(self) -> Trajectory:
        """The reference trajectory."""
        return self.ref.trajectory


def closed_loop_iosys(trajectory: Trajectory, params: ControllerParams | None = None,
                      plant: ct.NonlinearIOSystem | None = None, mrp_set: int = 1,
                      name: str = "closed_loop",
                      ctrl: ct.NonlinearIOSystem | None = None) -> ClosedLoop:
    """Close the loop by signal names: ``ct.interconnect([plant, ctrl, ref])``.

    Parameters
    ----------
    trajectory : Trajectory
        Reference; Assumption 1 is checked against the controller's bound
        (:attr:`ControllerParams.accel_bound`: ``M_p, M_v``, ``M_i`` with ``k_i > 0``, ``g``).
    params : ControllerParams, optional
        Controller parameters (paper defaults).
    plant : control.NonlinearIOSystem, optional
        A plant with inputs ``T, tau[0..2]`` and outputs ``p, v, q, w``; default
        :func:`mrpquad_models.quadrotor_iosys` with the paper's mass and inertia. Further
        plant inputs (e.g. ``wind[0..2]`` of :func:`mrpquad_models.realistic_iosys`) become
        external inputs of the closed loop under their own names, after ``dT, dtau[0..2]``.
    mrp_set : {+1, -1, 0}
        Initial value of the ``mrp_set`` parameter.
    name : str
        Name of the interconnected system.
    ctrl : control.NonlinearIOSystem, optional
        The controller block, named ``ctrl``, with the contract's inputs and outputs and a
        ``controller_params`` attribute (e.g. a baseline's block from
        :func:`mrpquad_ctrl.controllers.make_controller_iosys`); default
        :func:`controller_iosys` of ``params`` (the MRP law).

    Returns
    -------
    ClosedLoop
        ``(sys, plant, ctrl, ref)`` and the controller ``params``: ``sys`` has inputs ``dT``,
        ``dtau[0..2]`` (additive at the plant input, N and N m) and the plant's further
        inputs, states those of the plant, outputs ``p, v, q, w, T, tau``.

    Examples
    --------
    >>> from mrpquad_ctrl.trajectory import PaperTrajectory
    >>> cl = closed_loop_iosys(PaperTrajectory())
    >>> cl.sys.ninputs, cl.sys.nstates, cl.sys.output_labels[-4:]
    (4, 13, ['T', 'tau[0]', 'tau[1]', 'tau[2]'])
    """
    prm = params or ControllerParams()
    trajectory.check_controller(prm, "closed_loop_iosys: params")
    if plant is None:
        from mrpquad_models import quadrotor_iosys

        plant = quadrotor_iosys(name="plant")
    if ctrl is None:
        ctrl = controller_iosys(prm, mrp_set=mrp_set, name="ctrl")
    ref = reference_iosys(trajectory, name="ref")
    # plant inputs beyond the commands (wind, noise, ...) become external inputs by name
    extra = [u for u in plant.input_labels if u not in INPUT_NAMES]
    sys = ct.interconnect(
        [plant, ctrl, ref], name=name,
        inplist=[f"{plant.name}.T", *[f"{plant.name}.tau[{i}]" for i in range(3)],
                 *[f"{plant.name}.{u}" for u in extra]],
        inputs=[*DISTURBANCE_NAMES, *extra],
        outlist=[*[f"{plant.name}.{s}" for s in STATE_NAMES],
                 "ctrl.T", *[f"ctrl.tau[{i}]" for i in range(3)]],
        outputs=[*STATE_NAMES, *INPUT_NAMES],
        params={"mrp_set": mrp_set},
    )
    return ClosedLoop(sys=sys, plant=plant, ctrl=ctrl, ref=ref)


__all__ = [
    "DISTURBANCE_NAMES",
    "N_LAW_OUT",
    "ClosedLoop",
    "closed_loop_iosys",
    "controller_iosys",
    "reference_iosys",
]
