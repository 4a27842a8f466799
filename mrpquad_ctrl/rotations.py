"""Rotations, unit quaternions and modified Rodrigues parameters (MRP), eqs (1)-(4).

Two layers, one source:

* **kernel primitives** (``cross``, ``qmul``, ``qrot`` ...): ``numba.njit`` functions on
  tuples of floats. The control law (:mod:`mrpquad_ctrl.law`) is built from them, so they
  allocate nothing and run in nanoseconds inside compiled code. Uncompiled (with
  ``NUMBA_DISABLE_JIT=1``) the same source also broadcasts over tuples of numpy arrays.
* **public helpers** (``quat_to_matrix``, ``mrp_from_quat``, ``shadow_mrp`` ...): numpy in,
  numpy out, for users and tests. Those that have a kernel twin call it.

Conventions (docs/theory/frames.md): quaternions are Hamilton, scalar first ``(q0, q1, q2, q3)``,
rotating body -> inertial; the MRP of ``q`` is ``theta = q_v / (1 + q0)`` (eq 1a), the shadow
MRP ``-q_v / (1 - q0)`` (eq 1b). ``R(theta)`` is the rotation matrix of the *Hamilton*
quaternion (docs/theory/departures.md, D1: the printed eq (4) is its transpose for the body-frame
kinematics (3)/(6b)).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import StateError

# --------------------------------------------------------------------------------------
# Kernel primitives on float tuples (compiled; also usable from Python with tuples).
# --------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def dot(a, b):
    """Inner product of two 3-tuples.

    Parameters
    ----------
    a, b : tuple of 3 floats
        The vectors.

    Returns
    -------
    float
    """
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy")
def cross(a, b):
    """Cross product ``a x b`` of two 3-tuples (``[a]x b``).

    Parameters
    ----------
    a, b : tuple of 3 floats
        The vectors.

    Returns
    -------
    tuple of 3 floats
    """
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy")
def add(a, b):
    """``a + b`` for 3-tuples.

    Parameters
    ----------
    a, b : tuple of 3 floats
        The vectors.

    Returns
    -------
    tuple of 3 floats
    """
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, error_model="numpy")
def sub(a, b):
    """``a - b`` for 3-tuples.

    Parameters
    ----------
    a, b : tuple of 3 floats
        The vectors.

    Returns
    -------
    tuple of 3 floats
    """
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, error_model="numpy")
def scale(s, a):
    """``s * a`` for a scalar ``s`` and a 3-tuple ``a``.

    Parameters
    ----------
    s : float
        The scalar.
    a : tuple of 3 floats
        The vector.

    Returns
    -------
    tuple of 3 floats
    """
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, error_model="numpy")
def axpy(s, a, b):
    """``s * a + b`` for a scalar ``s`` and 3-tuples ``a``, ``b``.

    Parameters
    ----------
    s : float
        The scalar.
    a, b : tuple of 3 floats
        The vectors.

    Returns
    -------
    tuple of 3 floats
    """
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@njit(cache=True, error_model="numpy")
def qmul(a, b):
    """Hamilton product ``a ⊗ b`` of two scalar-first 4-tuples.

    Parameters
    ----------
    a, b : tuple of 4 floats
        Scalar-first quaternions.

    Returns
    -------
    tuple of 4 floats
    """
    return (
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@njit(cache=True, error_model="numpy")
def qconj(a):
    """Conjugate (inverse for unit norm) of a scalar-first quaternion 4-tuple.

    Parameters
    ----------
    a : tuple of 4 floats
        Scalar-first quaternion.

    Returns
    -------
    tuple of 4 floats
    """
    return (a[0], -a[1], -a[2], -a[3])


@njit(cache=True, error_model="numpy")
def qrot(q, v):
    """Rotate the 3-tuple ``v`` by the unit quaternion ``q``: ``R(q) v``.

    Uses ``v + 2 q0 (q_v x v) + 2 q_v x (q_v x v)`` (no matrix is formed).

    Parameters
    ----------
    q : tuple of 4 floats
        Unit quaternion, scalar first.
    v : tuple of 3 floats
        The vector.

    Returns
    -------
    tuple of 3 floats
    """
    qv = (q[1], q[2], q[3])
    t = cross(qv, v)
    u = cross(qv, t)
    return (
        v[0] + 2.0 * (q[0] * t[0] + u[0]),
        v[1] + 2.0 * (q[0] * t[1] + u[1]),
        v[2] + 2.0 * (q[0] * t[2] + u[2]),
    )


@njit(cache=True, error_model="numpy")
def qrot_inv(q, v):
    """Rotate ``v`` by the inverse of the unit quaternion ``q``: ``R(q)^T v``.

    Parameters
    ----------
    q : tuple of 4 floats
        Unit quaternion, scalar first.
    v : tuple of 3 floats
        The vector.

    Returns
    -------
    tuple of 3 floats
    """
    return qrot(qconj(q), v)


@njit(cache=True, error_model="numpy")
def mrp_rate(theta, w):
    """MRP kinematics, eq (3): ``theta' = T(theta) w`` without forming ``T``.

    ``T(theta) w = ((1 - |theta|^2) w + 2 theta x w + 2 theta (theta' w)) / 4``.

    Parameters
    ----------
    theta : tuple of 3 floats
        The MRP.
    w : tuple of 3 floats
        Body angular velocity (rad/s).

    Returns
    -------
    tuple of 3 floats
        ``theta'``.
    """
    n2 = dot(theta, theta)
    c = cross(theta, w)
    d = dot(theta, w)
    return (
        0.25 * ((1.0 - n2) * w[0] + 2.0 * c[0] + 2.0 * theta[0] * d),
        0.25 * ((1.0 - n2) * w[1] + 2.0 * c[1] + 2.0 * theta[1] * d),
        0.25 * ((1.0 - n2) * w[2] + 2.0 * c[2] + 2.0 * theta[2] * d),
    )


@njit(cache=True, error_model="numpy")
def mrp_of_quat(q, h):
    """MRP of the quaternion ``q`` in the set ``h`` (+1 original eq 1a, -1 shadow eq 1b).

    ``theta = h q_v / (1 + h q0)``; singular where ``h q0 = -1``.

    Parameters
    ----------
    q : tuple of 4 floats
        Quaternion, scalar first.
    h : float
        +1 original set, -1 shadow set.

    Returns
    -------
    tuple of 3 floats
    """
    d = 1.0 + h * q[0]
    return (h * q[1] / d, h * q[2] / d, h * q[3] / d)


# --------------------------------------------------------------------------------------
# Public numpy helpers.
# --------------------------------------------------------------------------------------


def _as_vec(a, n: int, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.shape != (n,):
        raise StateError(f"{what} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{what} must be finite, got {arr}")
    return arr


def check_unit_quaternion(q, what: str = "quaternion", tol: float = 1e-6) -> np.ndarray:
    """Return ``q`` as an array after checking it is finite with ``| |q| - 1 | <= tol``.

    Parameters
    ----------
    q : array_like
        The quaternion.
    what : str
        Its name in the error message.
    tol : float
        Accepted | |q| - 1 |.

    Returns
    -------
    (4,) ndarray

    Raises
    ------
    StateError
        If ``q`` is not a finite 4-vector of unit norm (a zero quaternion included).
    """
    arr = _as_vec(q, 4, what)
    nrm = float(np.sqrt(arr @ arr))
    if abs(nrm - 1.0) > tol:
        raise StateError(f"{what} must be a unit quaternion, got norm {nrm:.6g} ({arr})")
    return arr


def skew(v) -> np.ndarray:
    """The matrix ``[v]x`` with ``[v]x s = v x s``.

    Parameters
    ----------
    v : (3,) array_like
        The vector.

    Returns
    -------
    (3, 3) ndarray
    """
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(m) -> np.ndarray:
    """Inverse of :func:`skew` (reads the skew-symmetric part of ``m``).

    Parameters
    ----------
    m : (3, 3) array_like
        The matrix.

    Returns
    -------
    (3,) ndarray
    """
    m = np.asarray(m, dtype=float)
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of scalar-first quaternions.

    Parameters
    ----------
    a, b : (4,) array_like
        Scalar-first quaternions.

    Returns
    -------
    (4,) ndarray
    """
    return np.array(qmul(tuple(map(float, a)), tuple(map(float, b))))


def quat_conjugate(q) -> np.ndarray:
    """Conjugate of a scalar-first quaternion.

    Parameters
    ----------
    q : (4,) array_like
        Scalar-first quaternion.

    Returns
    -------
    (4,) ndarray
    """
    q = np.asarray(q, dtype=float)
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_rotate(q, v) -> np.ndarray:
    """``R(q) v`` for a unit quaternion ``q`` (kernel :func:`qrot`).

    Parameters
    ----------
    q : (4,) array_like
        Unit quaternion, scalar first.
    v : (3,) array_like
        The vector.

    Returns
    -------
    (3,) ndarray
    """
    return np.array(qrot(tuple(map(float, q)), tuple(map(float, v))))


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix ``R(q)`` (body -> inertial) of a unit quaternion; columns ``R e_i``.

    Parameters
    ----------
    q : (4,) array_like
        Unit quaternion, scalar first.

    Returns
    -------
    (3, 3) ndarray
    """
    qt = tuple(map(float, check_unit_quaternion(q)))
    return np.column_stack([qrot(qt, e) for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                  (0.0, 0.0, 1.0))])


def matrix_to_quat(rot, q_prev=None) -> np.ndarray:
    """Unit quaternion (scalar first) of a rotation matrix, by Shepperd's method.

    Parameters
    ----------
    rot : (3, 3) array_like
        A rotation matrix (orthonormal, det +1; checked to 1e-6).
    q_prev : (4,) array_like, optional
        If given, the sign of the result is chosen continuous with ``q_prev``
        (``q . q_prev >= 0``) -- the quaternion lift used when an attitude arrives as a matrix.

    Returns
    -------
    (4,) ndarray
        Unit quaternion, scalar first.
    """
    r = np.asarray(rot, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise StateError(f"rotation matrix must be a finite 3x3 array, got {r}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
        raise StateError("matrix is not a rotation (R^T R != I or det R < 0)")
    tr = np.trace(r)
    cands = np.array([tr, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(cands))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[m, m])
        q = np.empty(4)
        q[0] = (r[m, j] - r[j, m]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + m] = (r[m, i] + r[i, m]) / s
    q /= np.linalg.norm(q)
    if q_prev is not None:
        if np.dot(q, np.asarray(q_prev, dtype=float)) < 0.0:
            q = -q
    elif q[0] < 0.0:
        q = -q
    return q


def mrp_from_quat(q, h: int = 1) -> np.ndarray:
    """MRP of ``q`` in the original (``h = +1``, eq 1a) or shadow (``h = -1``, eq 1b) set.

    ``h = 0`` picks the set with ``|theta| <= 1`` (the shortest rotation).

    Parameters
    ----------
    q : (4,) array_like
        Unit quaternion, scalar first.
    h : {+1, -1, 0}
        The MRP set (0: the shortest).

    Returns
    -------
    (3,) ndarray
    """
    qa = check_unit_quaternion(q)
    if h == 0:
        h = 1 if qa[0] >= 0.0 else -1
    if h not in (1, -1):
        raise StateError(f"MRP set h must be +1, -1 or 0, got {h}")
    if 1.0 + h * qa[0] == 0.0:
        raise StateError(f"MRP set h={h} is singular at q = {qa}: use the other set")
    return np.array(mrp_of_quat(tuple(qa), float(h)))


def quat_from_mrp(theta) -> np.ndarray:
    """Unit quaternion of an MRP: ``q = ((1 - |theta|^2), 2 theta) / (1 + |theta|^2)``.

    Parameters
    ----------
    theta : (3,) array_like
        The MRP.

    Returns
    -------
    (4,) ndarray
    """
    th = _as_vec(theta, 3, "MRP")
    n2 = th @ th
    return np.concatenate([[1.0 - n2], 2.0 * th]) / (1.0 + n2)


def shadow_mrp(theta) -> np.ndarray:
    """Shadow map Upsilon, eq (2): ``theta -> -theta / |theta|^2`` (same rotation).

    Parameters
    ----------
    theta : (3,) array_like
        The MRP, not zero.

    Returns
    -------
    (3,) ndarray
    """
    th = _as_vec(theta, 3, "MRP")
    n2 = th @ th
    if n2 == 0.0:
        raise StateError("the shadow map is undefined at theta = 0")
    return -th / n2


def mrp_kinematics_matrix(theta) -> np.ndarray:
    """``T(theta)`` of eq (3), with ``theta' = T(theta) w`` for body-frame ``w``.

    Parameters
    ----------
    theta : (3,) array_like
        The MRP.

    Returns
    -------
    (3, 3) ndarray
    """
    th = _as_vec(theta, 3, "MRP")
    return 0.25 * ((1.0 - th @ th) * np.eye(3) + 2.0 * skew(th) + 2.0 * np.outer(th, th))


def mrp_to_matrix(theta) -> np.ndarray:
    """Rotation ``R(theta)`` consistent with eqs (3) and (6b) (departure D1, docs/theory/departures.md).

    ``R = I + (8 [theta]x^2 + 4 (1 - |theta|^2) [theta]x) / (1 + |theta|^2)^2``: the printed
    eq (4) has the opposite sign on the linear term, i.e. its transpose.

    Parameters
    ----------
    theta : (3,) array_like
        The MRP.

    Returns
    -------
    (3, 3) ndarray
    """
    th = _as_vec(theta, 3, "MRP")
    n2 = th @ th
    s = skew(th)
    return np.eye(3) + (8.0 * s @ s + 4.0 * (1.0 - n2) * s) / (1.0 + n2) ** 2


# --------------------------------------------------------------------------------------
# Quaternion order conversions (other libraries store the scalar last).
# --------------------------------------------------------------------------------------


def _quat_array(q, what: str) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 4:
        raise StateError(f"{what} must have shape (4,) or (N, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{what} must be finite, got {arr}")
    return arr


def quat_scalar_last(q) -> np.ndarray:
    """Reorder scalar-first ``(q0, q1, q2, q3)`` (this package) to scalar-last
    ``(q1, q2, q3, q0)`` (scipy's default, RotorPy, ROS).

    Parameters
    ----------
    q : (4,) or (N, 4) array_like
        Scalar-first quaternion(s); not normalised or sign-changed.

    Returns
    -------
    ndarray
        Same shape, scalar last (a new array).
    """
    arr = _quat_array(q, "q (scalar first)")
    return np.concatenate([arr[..., 1:], arr[..., :1]], axis=-1)


def quat_scalar_first(q) -> np.ndarray:
    """Inverse of :func:`quat_scalar_last`: scalar-last ``(x, y, z, w)`` -> ``(w, x, y, z)``.

    Parameters
    ----------
    q : (4,) or (N, 4) array_like
        Scalar-last quaternion(s).

    Returns
    -------
    ndarray
        Scalar first, same shape.
    """
    arr = _quat_array(q, "q (scalar last)")
    return np.concatenate([arr[..., 3:], arr[..., :3]], axis=-1)


def quat_from_rotation(rot) -> np.ndarray:
    """Scalar-first unit quaternion(s) of a ``scipy.spatial.transform.Rotation``.

    The sign is scipy's (its canonical choice is not continuous in time; lift it against the
    previous sample where continuity matters -- :class:`~mrpquad_ctrl.HybridController`
    does that itself).

    Parameters
    ----------
    rot : scipy.spatial.transform.Rotation
        One rotation or a stack.

    Returns
    -------
    (4,) or (N, 4) ndarray
    """
    return quat_scalar_first(rot.as_quat())


def quat_to_rotation(q):
    """``scipy.spatial.transform.Rotation`` of scalar-first unit quaternion(s) (checked to
    1e-6 of unit norm, not silently normalised).

    Parameters
    ----------
    q : (4,) or (N, 4) array_like
        Scalar-first unit quaternion(s).

    Returns
    -------
    scipy.spatial.transform.Rotation
    """
    from scipy.spatial.transform import Rotation

    arr = _quat_array(q, "q (scalar first)")
    nrm = np.linalg.norm(arr, axis=-1)
    if np.any(np.abs(nrm - 1.0) > 1e-6):
        raise StateError(f"q must be unit quaternion(s), got norm(s) {nrm}")
    return Rotation.from_quat(quat_scalar_last(arr))
