"""The hybrid controller as a RotorPy controller (``update(t, state, flat_output) -> dict``).

RotorPy (PyPI ``rotorpy``, MIT) simulates multirotors with rotor dynamics, rotor drag and
parasitic drag; its controllers receive the true (or mocap) state and the trajectory's flat
outputs and return a command dictionary read according to the vehicle's
``control_abstraction``. :class:`Controller` returns the same keys as RotorPy's own
``SE3Control``. It flies the abstractions in which the vehicle applies the hybrid law's own
thrust and torque -- ``cmd_motor_speeds``, ``cmd_motor_thrusts``, ``cmd_ctbm`` -- and refuses
the others at construction (:data:`SUPPORTED_ABSTRACTIONS`): under ``cmd_ctbr``, ``cmd_ctatt``,
``cmd_vel`` and ``cmd_acc`` RotorPy's own rate or attitude loop replaces the torque law (34)
and the hybrid switch, so neither the global recovery nor the tracking of this law would be
what flies (measured: ``cmd_ctbr`` ends the Crazyflie's run with OVER_SPEED, under
``cmd_acc`` the Hummingbird's hover step ends 2 m off). The keys:

``cmd_motor_speeds`` (rad/s)
    The rotor speeds that produce ``T``, ``tau`` through the vehicle's allocation matrix
    (built from ``quad_params`` exactly as ``SE3Control`` builds it), clipped to
    ``[rotor_speed_min, rotor_speed_max]``.
``cmd_motor_thrusts`` (N)
    The allocated rotor thrusts before clipping (as ``SE3Control`` reports them).
``cmd_thrust`` (N), ``cmd_moment`` (N m)
    ``T`` (15) and ``tau`` (34) of the hybrid law.
``cmd_q`` (scalar last), ``cmd_w`` (rad/s)
    The desired attitude ``R_d`` (25) and the virtual body rate ``omega*`` (32).
``cmd_v`` (m/s), ``cmd_acc`` (m/s^2)
    ``v_d - k_p p~ / (c_v k_p + k_v)`` (the velocity at which (16) asks for no correction, in
    its linear range; ``c_v`` the time scale of D14) and ``u_p`` (16), the mass-normalised
    thrust vector.

RotorPy's state is ``x, v`` (inertial), ``q`` body -> world **scalar last**, ``w`` body rate;
its flat outputs are ``x, x_dot, x_ddot, x_dddot, x_ddddot, yaw, yaw_dot, yaw_ddot``
(:func:`mrpquad_ctrl.flat.reference_from_flat`). With ``params=None`` the gains come from
:meth:`ControllerParams.recommended <mrpquad_ctrl.params.ControllerParams.recommended>` with the vehicle's mass, inertia and
rotor time constant.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import ParameterError, StateError
from ..flat import reference_from_flat
from ..hybrid import HybridController, HybridUpdate
from ..law import LAW_SLICE
from ..params import ControllerParams
from ..rotations import quat_scalar_first, quat_scalar_last

#: RotorPy control abstractions in which the vehicle applies the law's T and tau.
SUPPORTED_ABSTRACTIONS = ("cmd_motor_speeds", "cmd_motor_thrusts", "cmd_ctbm")
#: Abstractions whose RotorPy-side loop would replace the law (refused, with the reason).
REFUSED_ABSTRACTIONS = {
    "cmd_ctbr": "RotorPy's body-rate loop would replace the torque law (34)",
    "cmd_ctatt": "RotorPy's attitude loop would replace the hybrid MRP attitude law (32)-(35)",
    "cmd_vel": "RotorPy's velocity and attitude loops would replace the whole law",
    "cmd_acc": "RotorPy's attitude loop would replace the hybrid MRP attitude law (32)-(35)",
}

_REQUIRED = ("mass", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "rotor_pos", "rotor_directions",
             "k_eta", "k_m", "rotor_speed_min", "rotor_speed_max")
_FLAT = ("x", "x_dot", "x_ddot", "x_dddot", "x_ddddot", "yaw", "yaw_dot", "yaw_ddot")
_QD, _WS, _UP, _PE = (LAW_SLICE[k] for k in ("q_d", "w_star", "u_p", "p_err"))


def inertia_of(quad_params: Mapping) -> np.ndarray:
    """The inertia tensor (kg m^2) of a RotorPy ``quad_params`` dictionary.

    Parameters
    ----------
    quad_params : mapping
        A RotorPy ``quad_params`` dictionary (``Ixx``, ``Iyy``, ``Izz``, ``Ixy``, ``Ixz``,
        ``Iyz``, kg m^2).

    Returns
    -------
    (3, 3) ndarray
        The symmetric inertia matrix (kg m^2).
    """
    q = quad_params
    return np.array([[q["Ixx"], q["Ixy"], q["Ixz"]], [q["Ixy"], q["Iyy"], q["Iyz"]],
                     [q["Ixz"], q["Iyz"], q["Izz"]]], dtype=float)


def allocation_matrix(quad_params: Mapping) -> np.ndarray:
    """``f_to_TM`` of RotorPy's ``SE3Control``: ``(T, tau) = A f`` for rotor thrusts ``f``.

    Row 0 sums the thrusts; rows 1-2 are the roll and pitch moments ``(r_i x e3)[0:2]`` of
    rotor ``i`` at ``rotor_pos['r<i>']``; row 3 the yaw moment ``(k_m / k_eta) dir_i``.

    Parameters
    ----------
    quad_params : mapping
        A RotorPy ``quad_params`` dictionary (``rotor_pos``, ``rotor_directions``, ``k_eta``,
        ``k_m``).

    Returns
    -------
    (4, 4) ndarray
        ``A`` with ``(T, tau) = A f``: rows N, N m, N m, N m per N of rotor thrust.
    """
    pos = quad_params["rotor_pos"]
    k = quad_params["k_m"] / quad_params["k_eta"]
    arms = np.column_stack([np.cross(pos[key], (0.0, 0.0, 1.0))[0:2] for key in pos])
    return np.vstack([np.ones((1, len(pos))), arms,
                      (k * np.asarray(quad_params["rotor_directions"], float)).reshape(1, -1)])


def quad_params_from_vehicle(vehicle, **extra) -> dict:
    """A RotorPy ``quad_params`` dictionary from a :class:`~mrpquad_ctrl.vehicles.Vehicle`
    (or a preset name), so that any preset can be flown in RotorPy's ``Multirotor``.

    ``extra`` adds or overrides keys (e.g. RotorPy's lower-level gains ``k_w``, ``kp_att``
    for its other control abstractions; defaults are RotorPy's Crazyflie values).

    Parameters
    ----------
    vehicle : str, path or mrpquad_ctrl.vehicles.Vehicle
        A preset name, a TOML file of the preset layout, or a loaded vehicle.
    **extra
        Keys to add to or override in the dictionary.

    Returns
    -------
    dict
        RotorPy ``quad_params`` (mass kg, inertia kg m^2, rotor geometry m, rotor
        coefficients, speed limits rad/s, ``tau_m`` s).
    """
    from ..vehicles import load_vehicle

    v = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    if v.tau_m <= 0.0 or not (math.isfinite(v.speed_min) and math.isfinite(v.speed_max)):
        raise ParameterError(f"vehicle {v.name!r} has ideal actuators (tau_m = {v.tau_m}, "
                             f"speeds {v.speed_min} .. {v.speed_max}); RotorPy's motor model "
                             f"needs tau_m > 0 and finite rotor speed limits")
    J = v.inertia_matrix
    qp = {"mass": v.mass, "Ixx": J[0, 0], "Iyy": J[1, 1], "Izz": J[2, 2], "Ixy": J[0, 1],
          "Iyz": J[1, 2], "Ixz": J[0, 2], "num_rotors": len(v.rotor_positions),
          "rotor_pos": {f"r{i + 1}": np.array(p) for i, p in enumerate(v.rotor_positions)},
          "rotor_directions": np.array(v.rotor_directions), "rI": np.zeros(3),
          "c_Dx": v.drag[0], "c_Dy": v.drag[1], "c_Dz": v.drag[2], "k_eta": v.k_eta,
          "k_m": v.k_m, "k_d": v.k_d, "k_z": v.k_z, "k_h": v.k_h, "k_flap": v.k_flap,
          "tau_m": v.tau_m, "rotor_speed_min": v.speed_min, "rotor_speed_max": v.speed_max,
          "motor_noise_std": 0.0, "k_w": 1.0, "k_v": 10.0, "kp_att": 310.0, "kd_att": 57.0}
    qp.update(extra)
    return qp


def drag_feedforward_of(quad_params: Mapping) -> dict:
    """The law's drag feed-forward (D12) from a RotorPy vehicle's aerodynamic coefficients.

    Parameters
    ----------
    quad_params : mapping
        RotorPy ``quad_params``: ``mass``, ``k_eta``, ``num_rotors`` (default 4) and, when
        present, ``k_d``, ``k_z`` (rotor H-force, kg/rad), ``c_Dx, c_Dy, c_Dz`` (parasitic,
        kg/m); missing coefficients count as 0.

    Returns
    -------
    dict
        ``drag_lin = n w_hover (k_d, k_d, k_z) / m`` (1/s), ``drag_quad = c_D / m`` (1/m).
    """
    m = float(quad_params["mass"])
    n = int(quad_params.get("num_rotors", 4))
    w_h = math.sqrt(m * 9.81 / (n * float(quad_params["k_eta"])))
    k_d, k_z = float(quad_params.get("k_d", 0.0)), float(quad_params.get("k_z", 0.0))
    c = [float(quad_params.get(k, 0.0)) / m for k in ("c_Dx", "c_Dy", "c_Dz")]
    return {"drag_lin": (n * w_h * k_d / m, n * w_h * k_d / m, n * w_h * k_z / m),
            "drag_quad": tuple(c)}


class Controller:
    """RotorPy controller running :class:`~mrpquad_ctrl.HybridController`.

    Parameters
    ----------
    quad_params : mapping
        A RotorPy vehicle parameter dictionary (e.g.
        ``rotorpy.vehicles.crazyflie_params.quad_params``): mass, inertia, rotor geometry,
        ``k_eta``, ``k_m``, rotor speed limits and (for ``params=None``) ``tau_m``.
    params : ControllerParams, optional
        Gains and model. Default :meth:`~mrpquad_ctrl.params.ControllerParams.recommended` of
        the vehicle's ``mass``, inertia and ``tau_m``, with the drag feed-forward of its
        aerodynamic coefficients (:func:`drag_feedforward_of`).
    mrp_set, jump_rule, max_jumps
        Passed to :class:`~mrpquad_ctrl.HybridController`.
    control_abstraction : str
        The vehicle's ``control_abstraction`` (RotorPy's ``Multirotor`` argument), one of
        :data:`SUPPORTED_ABSTRACTIONS`; the others raise ParameterError with the reason.

    Attributes
    ----------
    hybrid : HybridController
        The controller (memory, jump count, :attr:`~HybridController.params`).
    last : HybridUpdate or None
        The result of the last sample (all law diagnostics).
    n_updates, n_saturated : int
        Samples so far, and those where at least one rotor speed was clipped.
    """

    def __init__(self, quad_params: Mapping, params: ControllerParams | None = None, *,
                 mrp_set: int | None = None, jump_rule: str | None = None,
                 max_jumps: int | None = None,
                 control_abstraction: str = "cmd_motor_speeds") -> None:
        if control_abstraction in REFUSED_ABSTRACTIONS:
            raise ParameterError(
                f"control_abstraction {control_abstraction!r} is not supported: "
                f"{REFUSED_ABSTRACTIONS[control_abstraction]}; use one of "
                f"{SUPPORTED_ABSTRACTIONS}, in which the vehicle applies the law's thrust "
                f"and torque")
        if control_abstraction not in SUPPORTED_ABSTRACTIONS:
            raise ParameterError(f"unknown control_abstraction {control_abstraction!r}; "
                                 f"supported: {SUPPORTED_ABSTRACTIONS}")
        self.control_abstraction = control_abstraction
        missing = [k for k in _REQUIRED if k not in quad_params]
        if missing:
            raise ParameterError(f"quad_params lacks {missing} (a RotorPy vehicle dictionary "
                                 f"such as rotorpy.vehicles.crazyflie_params.quad_params)")
        if params is None:
            params = ControllerParams.recommended(
                float(quad_params["mass"]), inertia_of(quad_params),
                float(quad_params.get("tau_m", 0.0)), **drag_feedforward_of(quad_params))
        self.hybrid = HybridController(params, mrp_set=mrp_set, jump_rule=jump_rule,
                                       max_jumps=max_jumps)
        self._TM_to_f = np.linalg.inv(allocation_matrix(quad_params))
        self._k_eta = float(quad_params["k_eta"])
        self._w_min = float(quad_params["rotor_speed_min"])
        self._w_max = float(quad_params["rotor_speed_max"])
        self._kv = params.k_p / (params.c_v * params.k_p + params.k_v)  # (16) with D14
        self.last: HybridUpdate | None = None
        self.n_updates = 0
        self.n_saturated = 0

    @property
    def params(self) -> ControllerParams:
        """The controller's gains and model."""
        return self.hybrid.params

    def reset(self) -> None:
        """Forget the last run: hybrid memory (MRP set, jump count, quaternion lift, the
        controller states of the integral action and the lag compensation), :attr:`last`
        and the counters back to their state right after construction.

        Call it between two ``env.run`` calls that reuse one controller object; otherwise
        the second run starts with the first one's MRP set and quaternion signs.
        """
        self.hybrid.reset()
        self.last = None
        self.n_updates = 0
        self.n_saturated = 0

    def update(self, t: float, state: Mapping, flat_output: Mapping) -> dict:
        """One controller sample (RotorPy's controller interface).

        Parameters
        ----------
        t : float
            Time (s).
        state : mapping
            ``x`` (m), ``v`` (m/s), ``q`` (body -> world, scalar last), ``w`` (rad/s, body).
        flat_output : mapping
            ``x, x_dot, x_ddot, x_dddot, x_ddddot`` (m .. m/s^4), ``yaw`` (rad),
            ``yaw_dot`` (rad/s), ``yaw_ddot`` (rad/s^2).

        Returns
        -------
        dict
            ``cmd_motor_speeds, cmd_motor_thrusts, cmd_thrust, cmd_moment, cmd_q, cmd_w,
            cmd_v, cmd_acc`` (module docs).
        """
        try:
            x = np.concatenate([np.asarray(state["x"], float), np.asarray(state["v"], float),
                                quat_scalar_first(state["q"]), np.asarray(state["w"], float)])
            r = reference_from_flat(*(flat_output[k] for k in _FLAT))
        except KeyError as exc:
            raise StateError(f"RotorPy state needs x, v, q, w and the flat output "
                             f"{', '.join(_FLAT)}; missing {exc}") from None
        u = self.hybrid.update(t, x, r)
        self.last = u
        f = self._TM_to_f @ np.r_[u.T, u.tau]
        speeds = np.sign(f) * np.sqrt(np.abs(f) / self._k_eta)
        clipped = np.clip(speeds, self._w_min, self._w_max)
        self.n_updates += 1
        self.n_saturated += bool(np.any(clipped != speeds))
        out = u.law.flat
        return {"cmd_motor_speeds": clipped, "cmd_motor_thrusts": f, "cmd_thrust": u.T,
                "cmd_moment": u.tau.copy(), "cmd_q": quat_scalar_last(out[_QD]),
                "cmd_w": out[_WS].copy(),
                "cmd_v": np.asarray(flat_output["x_dot"], float) - self._kv * out[_PE],
                "cmd_acc": out[_UP].copy()}
