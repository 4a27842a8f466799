"""Registry of the sampled controllers compared in issue #11, by name.

=================  ======================================================================
name               controller
=================  ======================================================================
``mrp_hybrid``     :class:`~mrpquad_ctrl.hybrid.HybridController`: the paper's hybrid law,
                   jump rule (35) with hysteresis ``delta``.
``mrp_memoryless`` :class:`MemorylessMRPController`: the MRP law in the shortest set
                   (``h = 0``) at every sample, i.e. ``delta = 0`` memoryless switching.
``mrp_noswitch``   :class:`~mrpquad_ctrl.hybrid.HybridController` that never switches
                   (``max_jumps = 0``; initial set the one given or +1, the original): a due
                   jump is refused and reported as ``capped``; exposes unwinding.
``lee_se3``        :class:`~mrpquad_ctrl.baselines.lee_se3.LeeSE3Controller`.
``quat_hybrid``    :class:`~mrpquad_ctrl.baselines.quat_hybrid.QuatHybridController`.
=================  ======================================================================

Every object has ``update(t, x, r)`` (``T``, ``tau``, ``mrp_set``, ``jumped``, ``law``),
``reset()`` and the ``memory`` property; :func:`make_controller_iosys` gives the matching
python-control block (the memory is then its ``mrp_set`` parameter, owned by the caller).
"""

from __future__ import annotations

from dataclasses import replace

import control as ct
import numpy as np

from .errors import ParameterError, StateError
from .hybrid import HybridController, HybridUpdate, check_jump
from .iosys import controller_iosys
from .params import ControllerParams
from .signals import REF_SLICE, STATE_SLICE

CONTROLLER_NAMES: tuple[str, ...] = ("mrp_hybrid", "mrp_memoryless", "mrp_noswitch",
                                     "lee_se3", "quat_hybrid")


class MemorylessMRPController(HybridController):
    """The MRP law with the shortest MRP set chosen afresh at every sample (``h = 0``).

    Equivalent to the hybrid rule with ``delta = 0`` and no memory: ``|theta_err| <= 1``
    always, so the jump set (35d) is never reached. A change of the set between samples is
    reported as ``jumped`` and counted in ``n_jumps`` (a memoryless switch).

    Parameters
    ----------
    params : ControllerParams, optional
        Gains and model.
    """

    def __init__(self, params: ControllerParams | None = None) -> None:
        super().__init__(params, mrp_set=None)

    def update(self, t: float, x, r) -> HybridUpdate:
        """As :meth:`HybridController.update` with the memory's set forgotten first.

        Parameters
        ----------
        t : float
            Sample time (s).
        x : (13,) array_like
            Measured state.
        r : (25,) array_like
            Reference sample.

        Returns
        -------
        HybridUpdate
        """
        mem = self.memory
        # _memory, not the memory setter: the setter also forgets the previous sample time
        self._memory = replace(mem, mrp_set=0)  # "not chosen": the update takes the shortest
        try:
            u = super().update(t, x, r)
        except StateError:
            self._memory = mem
            raise
        if not mem.mrp_set or u.mrp_set == mem.mrp_set:
            return u
        # the shortest set changed: report it as a switch, with the V2 of both sets at the
        # (sign-lifted) inputs of this sample
        new = self.memory
        xl, rl = np.array(x, dtype=float), np.array(r, dtype=float)
        xl[STATE_SLICE["q"]], rl[REF_SLICE["qr"]] = new.q_prev, new.qr_prev
        chk = check_jump(xl, rl, mem.mrp_set, self.params.as_array(), self.params.delta,
                         "paper", located=True)._replace(jump=True)
        self._memory = replace(new, n_jumps=mem.n_jumps + 1)
        return u._replace(jumped=True, jump=chk)


def _check_name(name: str) -> None:
    if name not in CONTROLLER_NAMES:
        raise ParameterError(f"unknown controller {name!r}; choose from {CONTROLLER_NAMES}")


def make_controller(name: str, /, params: ControllerParams | None = None, **kw):
    """The sampled controller ``name`` of :data:`CONTROLLER_NAMES`.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    params : ControllerParams, optional
        Gains and model (the paper's by default); the baselines read its model data and,
        for ``quat_hybrid``, its position-loop gains and ``delta``.
    **kw
        Passed to the constructor: ``mrp_set``, ``jump_rule``, ``max_jumps`` for
        ``mrp_hybrid``; ``mrp_set`` for ``mrp_noswitch``; ``gains`` for ``lee_se3``;
        ``gains``, ``mrp_set``, ``max_jumps`` for ``quat_hybrid``.

    Returns
    -------
    HybridController or BaselineController
    """
    _check_name(name)
    prm = params or ControllerParams()
    if name == "mrp_hybrid":
        return HybridController(prm, **kw)
    if name == "mrp_memoryless":
        return MemorylessMRPController(prm, **kw)
    if name == "mrp_noswitch":
        return HybridController(prm, mrp_set=kw.pop("mrp_set", None) or 1, max_jumps=0, **kw)
    if name == "lee_se3":
        from .baselines.lee_se3 import LeeSE3Controller

        return LeeSE3Controller(prm, **kw)
    from .baselines.quat_hybrid import QuatHybridController

    return QuatHybridController(prm, **kw)


def make_controller_iosys(name: str, /, params: ControllerParams | None = None,
                          **kw) -> ct.NonlinearIOSystem:
    """The python-control block of controller ``name`` (contract signal names).

    The MRP names give :func:`~mrpquad_ctrl.iosys.controller_iosys` (``mrp_memoryless``
    with ``mrp_set = 0``, the others +1 by default); the baselines their own builders. A
    hybrid memory is the block's ``mrp_set`` parameter, owned by the caller. ``**kw`` goes
    to the builder (``name``, ``diagnostics``, ``mrp_set``, ``gains``).

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    params : ControllerParams, optional
        Gains and model (the paper's by default).
    **kw
        Passed to the builder (``name``, ``diagnostics``, ``mrp_set``, ``gains``).

    Returns
    -------
    control.NonlinearIOSystem
    """
    _check_name(name)
    prm = params or ControllerParams()
    if name == "mrp_memoryless":
        return controller_iosys(prm, mrp_set=0, **kw)
    if name in ("mrp_hybrid", "mrp_noswitch"):
        return controller_iosys(prm, **kw)
    if name == "lee_se3":
        from .baselines.lee_se3 import lee_se3_iosys

        return lee_se3_iosys(prm, **kw)
    from .baselines.quat_hybrid import quat_hybrid_iosys

    return quat_hybrid_iosys(prm, **kw)


__all__ = ["CONTROLLER_NAMES", "MemorylessMRPController", "make_controller",
           "make_controller_iosys"]
