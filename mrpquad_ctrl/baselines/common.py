"""Shared machinery of the baseline controllers: outputs, the sampled controller, the block.

Every baseline is one compiled kernel ``<name>_kernel(x, r, h, P, out)`` with the calling
convention of :func:`mrpquad_ctrl.law.law_kernel` (``x`` the measured state, ``r`` the
reference sample, ``h`` the hybrid memory, ``P`` the baseline's parameter vector, ``out`` its
flat output, ``out[0:4] = T, tau`` then diagnostics in a layout table like
:data:`~mrpquad_ctrl.law.LAW_BLOCKS`). Around it this module supplies, once for all
baselines:

* :class:`KernelOutput`: named read access to one flat output (like
  :class:`~mrpquad_ctrl.law.LawOutput`);
* the sampled controller is :class:`~mrpquad_ctrl.hybrid.HybridController` itself: a
  baseline controller is a ``HybridController`` subclass whose compiled sample is
  :func:`~mrpquad_ctrl.hybrid.kernel_step` of its kernel (the same step the batch loop runs),
  keeping the memory (:class:`HybridMemory`), sign lift of ``q`` and ``q_r``, reset, Zeno cap
  and result type (:class:`HybridUpdate`);
* :func:`kernel_iosys`: the python-control block with the contract signal names.

Closed loops of any of them run through :func:`mrpquad_ctrl.simulate_sampled` (its
``controller`` argument) or the batch simulator of :mod:`mrpquad_ctrl.campaigns.batch`.

Every baseline's parameter vector starts with :meth:`ControllerParams.as_array` (the model
data ``m``, ``g``, ``J`` at the same indices as for the law, one source), followed by the
baseline's own gains from index :data:`N_PARAM`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import control as ct
import numpy as np
from numba import njit

from ..errors import StateError
from ..hybrid import HybridController, kernel_step
from ..iosys import _is_placeholder, output_selection
from ..law import N_PARAM, _all_finite, _check_inputs
from ..params import ControllerParams
from ..signals import N_REF, N_STATE, REF_NAMES, STATE_NAMES

__all__ = ["N_PARAM", "BaselineController", "KernelOutput", "block_slices", "geodesic_angle", "kernel_iosys",
           "settling_time", "unit4", "vec3"]



def block_slices(blocks: tuple[tuple[str, int], ...]) -> tuple[dict[str, slice], int]:
    """``name -> slice`` of a flat output layout, and its total length.

    Parameters
    ----------
    blocks : tuple of (str, int)
        The layout: block name and size, in order.

    Returns
    -------
    (dict, int)
        ``name -> slice`` and the total length.
    """
    out, k = {}, 0
    for name, n in blocks:
        out[name] = slice(k, k + n)
        k += n
    return out, k


@njit(cache=True, error_model="numpy")
def geodesic_angle(q):
    """Rotation angle in [0, pi] (rad) of the unit quaternion ``q`` (either sign):
    ``2 atan2(|q_v|, |q0|)``, the geodesic distance of its rotation from the identity.

    Parameters
    ----------
    q : (4,) ndarray
        Unit quaternion, either sign.

    Returns
    -------
    float
        The angle (rad).
    """
    return 2.0 * np.arctan2(np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), np.abs(q[0]))


@njit(cache=True, error_model="numpy")
def vec3(a, k):
    """``(a[k], a[k + 1], a[k + 2])``: a 3-vector of a flat array as a tuple.

    Parameters
    ----------
    a : ndarray
        Flat array.
    k : int
        Index of the first component.

    Returns
    -------
    tuple of 3 floats
    """
    return (a[k], a[k + 1], a[k + 2])


@njit(cache=True, error_model="numpy")
def unit4(a, k):
    """The quaternion ``a[k:k + 4]`` normalised, as a tuple.

    Parameters
    ----------
    a : ndarray
        Flat array.
    k : int
        Index of the scalar part.

    Returns
    -------
    tuple of 4 floats
    """
    n = np.sqrt(a[k] * a[k] + a[k + 1] * a[k + 1] + a[k + 2] * a[k + 2] + a[k + 3] * a[k + 3])
    return (a[k] / n, a[k + 1] / n, a[k + 2] / n, a[k + 3] / n)


class KernelOutput:
    """Thrust, torque and diagnostics of one kernel evaluation, read by name.

    A size-1 field reads as a float, a longer one as a view into :attr:`flat`.

    Parameters
    ----------
    flat : ndarray
        The kernel's output vector.
    slices : dict
        Its layout, ``name -> slice`` (from :func:`block_slices`).
    """

    __slots__ = ("flat", "slices")

    def __init__(self, flat: np.ndarray, slices: dict[str, slice]) -> None:
        self.flat = flat
        self.slices = slices

    def __getattr__(self, name: str):
        try:
            sl = self.slices[name]
        except KeyError:
            raise AttributeError(name) from None
        v = self.flat[sl]
        return float(v[0]) if sl.stop - sl.start == 1 else v

    def as_dict(self) -> dict:
        """All fields as a name -> float / array dictionary.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.slices}


class BaselineController(HybridController):
    """A baseline's sampled controller: :class:`~mrpquad_ctrl.hybrid.HybridController` whose
    sample is :func:`~mrpquad_ctrl.hybrid.kernel_step` of the baseline's kernel.

    Subclasses set :attr:`kernel`, :attr:`slices`, :attr:`h_index` and :attr:`margin_index`
    (see :func:`~mrpquad_ctrl.hybrid.kernel_step`). ``update(...).law`` is a
    :class:`KernelOutput` and ``jump`` is None.

    Parameters
    ----------
    params : ControllerParams
        Model data (and, where the baseline reuses the MRP law, its gains).
    P : ndarray
        The kernel's parameter vector (``params.as_array()`` followed by the baseline's gains).
    mrp_set : {None, +1, -1}
        Initial memory ``h``; None: the kernel's choice at the first sample.
    max_jumps : int, optional
        Zeno guard as in :class:`HybridController`.
    """

    #: The compiled kernel ``(x, r, h, P, out)``.
    kernel: ClassVar[Callable | None] = None
    #: Its output layout ``name -> slice``.
    slices: ClassVar[dict[str, slice]] = {}
    #: :func:`~mrpquad_ctrl.hybrid.kernel_step`'s ``h_index`` and ``margin_index``.
    h_index: ClassVar[int] = -1
    margin_index: ClassVar[int] = -1
    checks_assumption1: ClassVar[bool] = False

    def __init__(self, params: ControllerParams, P: np.ndarray, *, mrp_set: int | None = None,
                 max_jumps: int | None = None) -> None:
        super().__init__(params, mrp_set=mrp_set, max_jumps=max_jumps)
        self._use_kernel(kernel_step(type(self).kernel, self.h_index, self.margin_index), P,
                         max(s.stop for s in self.slices.values()))

    def _output(self, flat: np.ndarray) -> KernelOutput:
        return KernelOutput(flat, self.slices)

    def _refuse(self, flat: np.ndarray, x: np.ndarray, r: np.ndarray) -> None:
        raise StateError(f"{type(self).__name__}: controller output is not finite at "
                         f"x = {x}, r = {r} (degenerate thrust direction?)")

    def _jump_check(self, status, n, a, b) -> None:
        return None


def kernel_iosys(kernel: Callable, P: np.ndarray, slices: dict[str, slice], *, name: str,
                 mrp_set: int = 1, diagnostics: tuple[str, ...] = (),
                 params: ControllerParams | None = None) -> ct.NonlinearIOSystem:
    """A baseline kernel as a static python-control block with the contract signal names.

    Parameters
    ----------
    kernel : callable
        ``(x, r, h, P, out)``.
    P : ndarray
        Its parameter vector.
    slices : dict
        Its output layout.
    name : str
        System name.
    mrp_set : {+1, -1, 0}
        Default of the python-control parameter ``mrp_set`` (the memory ``h``; owned by the
        caller, as for :func:`~mrpquad_ctrl.iosys.controller_iosys`).
    diagnostics : tuple of str
        Extra outputs (names of ``slices``).
    params : ControllerParams, optional
        Recorded as ``sys.controller_params``.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``p, v, q, w`` and ``pd, vd, ad, jd, sd, qr, wr, dwr``; outputs ``T``,
        ``tau[0..2]`` and the diagnostics. python-control's all-zero placeholder evaluation
        (``q`` and ``qr`` both zero) returns zeros; any other bad input raises StateError.
        Attributes ``controller_params`` (``params``), ``kernel``, ``kernel_params`` (``P``)
        and ``kernel_n_out`` (its output length), for evaluations that bypass
        python-control.
    """
    idx, out_names = output_selection(slices, diagnostics, tuple(slices), mrp_set)
    zero = np.zeros(len(idx))
    Pa = np.array(P, dtype=float)
    n_out = max(s.stop for s in slices.values())

    def _outfcn(t, x, u, params=None):
        u = np.asarray(u, dtype=float)
        if _is_placeholder(u):
            return zero
        xa, ra = u[:N_STATE].copy(), u[N_STATE:].copy()
        _check_inputs(xa.reshape(1, N_STATE), ra.reshape(1, N_REF))
        out = np.empty(n_out)
        kernel(xa, ra, float((params or {}).get("mrp_set", mrp_set)), Pa, out)
        if not _all_finite(out):
            raise StateError(f"{name}: controller output is not finite")
        return out[idx]

    sys = ct.nlsys(None, _outfcn, inputs=STATE_NAMES + REF_NAMES, outputs=out_names,
                   name=name, params={"mrp_set": mrp_set})
    sys.controller_params = params
    # for evaluations that bypass python-control: kernel(x, r, h, kernel_params, out[n_out])
    sys.kernel, sys.kernel_params, sys.kernel_n_out = kernel, Pa, n_out
    return sys


def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """First time after which ``err`` stays below ``tol`` (inf if it never does).

    Parameters
    ----------
    t : (N,) ndarray
        Times (s).
    err : (N,) ndarray
        Error samples.
    tol : float
        Tolerance.

    Returns
    -------
    float
        Time (s), inf if never.
    """
    bad = np.nonzero(np.asarray(err) >= tol)[0]
    if bad.size == 0:
        return float(t[0])
    return math.inf if bad[-1] + 1 >= len(t) else float(t[bad[-1] + 1])
