"""Monte-Carlo campaigns: a compiled batch simulator, per-run metrics and a campaign runner
over the scenarios of :mod:`mrpquad_ctrl.scenarios` that scales from one machine (``prange``
over runs) to a Dask cluster.

* :mod:`.batch` -- :func:`simulate_batch`: N sampled-data runs advanced together by one
  compiled loop (:func:`mrpquad_ctrl.hybrid.hybrid_step_kernel` per sample, the plant's own
  compiled RK4), equal run by run to :func:`mrpquad_ctrl.simulate_sampled`.
* :mod:`.metrics` -- per-run metrics, vectorised over runs.
* :mod:`.campaign` -- :func:`run_campaign` (seeded, chunking-independent; local or Dask) and
  its outputs (CSV, Parquet, summary JSON, figures).
"""

from __future__ import annotations

__all__ = ["CONTROLLERS", "run_campaign", "simulate_batch"]


def __getattr__(name: str):
    if name in ("CONTROLLERS", "simulate_batch"):
        from . import batch
        return getattr(batch, name)
    if name == "run_campaign":
        from .campaign import run_campaign
        return run_campaign
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
