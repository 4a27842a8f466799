"""The native controller FMU: C generated from the law's one source, FMI 2.0 Co-Simulation.

* :mod:`mrpquad_fmu.native.generate` -- traces :func:`mrpquad_ctrl.law.law_kernel`,
  :func:`mrpquad_ctrl.hybrid.jump_due` and the internal references with CasADi and writes
  the committed C in ``generated/``;
* :func:`build_native_controller_fmu` -- compiles ``model.c``, the FMI glue shared with the
  plant FMUs (``mrpquad_models/fmi_glue/fmi2_glue.c``, or ``fmi3_glue.c``) and the generated
  C with gcc into ``MRPQuadController.fmu`` (also a source FMU).

See ``README.md`` in this folder for the behaviour (exchange semantics, errors, FMU state).
"""

from __future__ import annotations

__all__ = ["build_native_controller_fmu"]


def __getattr__(name: str):
    if name == "build_native_controller_fmu":
        from .build import build_native_controller_fmu

        return build_native_controller_fmu
    raise AttributeError(name)
