"""The project's tuning rule: the paper's gains carried over to another vehicle.

The paper tunes its law (Section VI) for one vehicle, ``m = 0.46 kg``,
``J_paper = diag(2.24, 2.90, 5.30) 1e-3 kg m^2``, with ideal actuators. Two measured effects
decide how the gains move to another vehicle (numbers in the vehicle presets'
``[controller]`` tables and in ``tests/test_vehicles.py``, ``tests/test_rotorpy.py``):

1. **Size.** For small errors the torque law (34) is ``tau ~ -k_q theta~ - k_omega omega~``
   with ``theta~ ~ angle / 4``: the attitude stiffness per unit inertia is ``k_q / (4 J)``
   and the damping ``k_omega / J``. With the paper's ``k_q = 1``, ``k_omega = 0.01`` a 30 g
   Crazyflie (``J_xx = 1.43e-5``) gets 17 500 s^-2, which the 100 Hz sampled loop cannot
   follow (it diverges). Scaling ``k_q``, ``k_omega`` and ``k_b`` by
   ``s = lambda_min(J) / lambda_min(J_paper)`` leaves ``omega*`` (32) unchanged (it reads
   ``k_b / k_q``) and multiplies every term of (34) by ``s`` except ``J omega*'`` and
   ``omega x J omega``, which scale with J themselves: the closed-loop attitude dynamics
   ``J^-1 tau`` are then the paper's vehicle's (exactly so for a J proportional to
   ``J_paper``; the smallest principal inertia sets ``s`` because it is the fastest axis).
2. **Rotor lag.** ``u_p'`` and ``u_p''`` use the measured attitude and rate, so the attitude
   feeds back through ``omega_d``, ``omega_d'`` with a gain of about ``k_p + k_v``. With a
   first-order rotor time constant ``tau_m`` the loop keeps the paper's margin when
   ``(k_p + k_v) tau_m <= 0.216 s`` (the paper's 6 + 3 at 24 ms; 2 + 1 at the Crazyflie's
   72 ms, which flies where 6 + 3 diverges). The rule keeps the paper's ratio
   ``k_v = k_p / 2`` and ``k_p = min(6, 0.144 s / tau_m)``.

3. **Integral action** (D11). The small-signal position loop with the force estimator is
   ``s^3 + (k_p + k_v) s^2 + k_p s + k_i``, stable for ``k_i < k_p (k_p + k_v)`` (Routh);
   the rule takes a quarter of that limit, ``k_i = k_p (k_p + k_v) / 4``, with the estimate
   bounded by ``M_i = 1.5 m/s^2`` (a 3 m/s wind on the Hummingbird is about 1.4 m/s^2 of
   drag). The share trades tracking against output disk margin (Crazyflie in RotorPy, 1 m
   circle at 0.2 Hz and sampled multi-loop output disk margin, with rule 4: share 0.05 gives
   0.024 m and 3.26 dB, 0.25 gives 0.003 m and 2.39 dB; SE3Control 0.0125 m, 0.60 dB). The
   torque estimator stays off (``k_iw = 0``).
4. **Rotor-lag compensation** (D13). ``tau_c = tau_m``: the law is evaluated at the state
   and reference predicted one rotor time constant ahead. Measured (sampled multi-loop disk
   margin at the plant input, Crazyflie, 72 ms): 0.41 dB / 2.7 deg without, 7.8 dB / 45.7
   deg with. ``benchmarks/bench_flight.py`` flies the result beside lee_se3 and SE3Control.

``k_theta``, ``M_p``, ``M_v`` and ``delta`` stay the paper's (``k_theta`` is a rate, 1/s, and
the saturation levels are accelerations, neither depends on the vehicle's size).

This module is the rule's arithmetic only and imports no other project module but
:mod:`mrpquad_ctrl.errors`: :meth:`ControllerParams.recommended
<mrpquad_ctrl.params.ControllerParams.recommended>` applies it, and
:meth:`ControllerParams.for_vehicle <mrpquad_ctrl.params.ControllerParams.for_vehicle>` applies
it to a preset (params -> vehicles, params -> tuning_rule: one way, no import cycle).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError

#: Principal inertias of the paper's vehicle (Section VI), kg m^2.
PAPER_INERTIA = (2.24e-3, 2.90e-3, 5.30e-3)
#: Gain-lag product (k_p + k_v) tau_m kept from the paper's gains at a 24 ms rotor lag (s).
GAIN_LAG_PRODUCT = 0.216
#: Rule 3: k_i as a fraction of the small-signal Routh limit k_p (k_p + k_v).
INTEGRAL_FRACTION = 0.25
#: Rule 3: bound of the force-disturbance estimate (m/s^2).
INTEGRAL_BOUND = 1.5


def inertia_scale(inertia) -> float:
    """``s = lambda_min(J) / lambda_min(J_paper)``, the size ratio of rule 1 (module docs).

    Parameters
    ----------
    inertia : (3, 3) or (3,) array_like
        Inertia tensor (kg m^2) or its diagonal; symmetric positive definite.

    Returns
    -------
    float
        ``s``.
    """
    J = np.array(inertia, dtype=float)
    if J.shape == (3,):
        J = np.diag(J)
    if J.shape != (3, 3) or not np.all(np.isfinite(J)) or not np.allclose(J, J.T):
        raise ParameterError(f"inertia must be a finite symmetric 3x3 matrix or 3 diagonal "
                             f"entries, got {J}")
    lam = float(np.linalg.eigvalsh(J).min())
    if lam <= 0.0:
        raise ParameterError(f"inertia must be positive definite, got {J}")
    return lam / min(PAPER_INERTIA)


def position_gains(tau_m: float) -> tuple[float, float]:
    """``(k_p, k_v)`` for a rotor time constant ``tau_m`` (s), rule 2 of the module docs.

    ``k_p = min(6, 0.144 / tau_m)``, ``k_v = k_p / 2`` (``tau_m = 0``: ideal actuators, the
    paper's 6 and 3).

    Parameters
    ----------
    tau_m : float
        Rotor time constant (s), >= 0.

    Returns
    -------
    (float, float)
        ``(k_p, k_v)``.
    """
    if isinstance(tau_m, bool) or not isinstance(tau_m, (int, float, np.floating)) \
            or not math.isfinite(tau_m) or tau_m < 0.0:
        raise ParameterError(f"tau_m must be a finite time constant >= 0 s, got {tau_m!r}")
    k_p = 6.0 if tau_m == 0.0 else min(6.0, (2.0 / 3.0) * GAIN_LAG_PRODUCT / tau_m)
    return k_p, k_p / 2.0
