"""Shared pieces of the hover analysis: loop channel names, quaternion helpers, strict-JSON
conversion and the Richardson Jacobian.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..signals import INPUT_NAMES

#: Break points at the plant input (controller outputs).
INPUT_CHANNELS: tuple[str, ...] = tuple(INPUT_NAMES)
#: Break points at the plant output (minimal measurement coordinates).
OUTPUT_CHANNELS: tuple[str, ...] = tuple(
    f"{b}[{i}]" for b in ("p", "v", "theta", "w") for i in range(3))
#: Minimal state / measurement coordinates, in order.
MINIMAL_STATES: tuple[str, ...] = OUTPUT_CHANNELS
#: Coordinates of the 13-state plant after :func:`coordinate_map`.
STATE_COORDS: tuple[str, ...] = (*MINIMAL_STATES, "n")


def qleft(a: np.ndarray) -> np.ndarray:
    """Matrix Q(a) with ``a ⊗ b = Q(a) b`` (Hamilton, scalar first).

    Parameters
    ----------
    a : (4,) ndarray
        Scalar-first quaternion.

    Returns
    -------
    (4, 4) ndarray
    """
    a0, a1, a2, a3 = a
    return np.array([[a0, -a1, -a2, -a3],
                     [a1, a0, -a3, a2],
                     [a2, a3, a0, -a1],
                     [a3, -a2, a1, a0]])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` as ``Q(a) b`` (:func:`qleft`).

    Parameters
    ----------
    a, b : (4,) ndarray
        Scalar-first quaternions.

    Returns
    -------
    (4,) ndarray
    """
    return qleft(a) @ b


def qexp_half(theta: np.ndarray) -> np.ndarray:
    """``exp(theta / 2)``: unit quaternion of the rotation vector ``theta``.

    Parameters
    ----------
    theta : (3,) ndarray
        Rotation vector (rad).

    Returns
    -------
    (4,) ndarray
        Scalar first.
    """
    ang = float(np.linalg.norm(theta))
    if ang < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(0.5 * ang)], math.sin(0.5 * ang) * theta / ang])


def _finite_or_none(x: Any) -> float | None:
    """JSON number: a finite float, or None for inf / NaN / missing."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def jsonable(obj: Any) -> Any:
    """Recursively convert numpy / dataclass values into JSON-valid Python values.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, numpy values, dataclasses.

    Returns
    -------
    object
        Dicts, lists, floats (NaN as None), ints, str, bool, None.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite_or_none(obj)
    if isinstance(obj, complex):
        return [_finite_or_none(obj.real), _finite_or_none(obj.imag)]
    return obj


def richardson_jacobian(f, x0: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Jacobian of ``f`` at ``x0``: central differences, one Richardson step (error O(h^4)).

    Parameters
    ----------
    f : callable
        ``f(x) -> array``.
    x0 : ndarray
        Point of the Jacobian.
    h : ndarray
        Step per component of ``x0``.

    Returns
    -------
    (m, n) ndarray
    """
    x0 = np.asarray(x0, dtype=float)
    f0 = np.asarray(f(x0), dtype=float)
    J = np.empty((f0.size, x0.size))
    for k in range(x0.size):
        e = np.zeros_like(x0)
        e[k] = h[k]
        d1 = (f(x0 + e) - f(x0 - e)) / (2.0 * h[k])
        d2 = (f(x0 + 0.5 * e) - f(x0 - 0.5 * e)) / h[k]
        J[:, k] = (4.0 * d2 - d1) / 3.0
    return J
