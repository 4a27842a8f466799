"""Baseline controllers behind the interface of the MRP hybrid law (issue #11).

* :mod:`~mrpquad_ctrl.baselines.lee_se3`: geometric tracking on SE(3), Lee, Leok and
  McClamroch, CDC 2010 (exact desired rates).
* :mod:`~mrpquad_ctrl.baselines.quat_hybrid`: hysteretic hybrid quaternion attitude control,
  Mayhew, Sanfelice and Teel, IEEE TAC 2011, on the MRP law's saturated position loop.

Each is a compiled kernel ``<name>_kernel(x, r, h, P, out)`` (the calling convention of
:func:`mrpquad_ctrl.law.law_kernel`), a sampled controller with the
:class:`~mrpquad_ctrl.hybrid.HybridController` interface and a python-control block builder;
:mod:`mrpquad_ctrl.controllers` lists them with the MRP configurations by name.
"""

from .common import BaselineController, KernelOutput
from .lee_se3 import LeeGains, LeeSE3Controller, lee_se3_iosys, lee_se3_kernel
from .quat_hybrid import QuatGains, QuatHybridController, quat_hybrid_iosys, quat_hybrid_kernel

__all__ = ["BaselineController", "KernelOutput", "LeeGains", "LeeSE3Controller", "QuatGains",
           "QuatHybridController", "lee_se3_iosys", "lee_se3_kernel", "quat_hybrid_iosys",
           "quat_hybrid_kernel"]
