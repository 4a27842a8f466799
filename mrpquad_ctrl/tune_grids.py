"""The search grids of ``mrpquad tune`` as plain constants (no numpy).

:mod:`mrpquad_ctrl.analysis.tune` searches them; the command-line parser reads them to state
in ``mrpquad tune --help`` how many candidates each grid evaluates, without importing the
analysis (one source: the count printed is the count evaluated, checked by
``tests/test_tune_pareto.py``).

Axes (multipliers of the tuning rule's gains, except ``k_theta`` and ``share``):

* ``k_p``, ``k_v`` -- position and velocity gains of (16);
* ``c_v`` -- the position loop's time scale (D14; values, not multipliers): the small-signal
  polynomial is ``s^2 + (c_v k_p + k_v) s + k_p``, so ``c_v < 1`` with a larger ``k_p``
  multiplier stiffens the loop without over-damping it (``c_v = 0.5`` with ``k_p`` x2 keeps
  the rule's damping coefficient at twice its stiffness);
* ``k_q`` -- attitude stiffness: ``k_q`` and ``k_b`` together (``omega*`` of (32) reads
  ``k_b / k_q`` and stays the same);
* ``k_omega`` -- angular-rate damping of (34);
* ``k_theta`` -- MRP error gain of (32), 1/s (values, not multipliers);
* ``share`` -- integral share: ``k_i = share * k_p (k_p + k_v)`` with the candidate's own
  ``k_p``, ``k_v`` (at ``c_v = 1`` the Routh limit is share 1; the rule takes 0.25; with
  ``c_v < 1`` the same expression is kept and the sampled poles decide).
"""

from __future__ import annotations

import math

__all__ = ["AXES", "GRIDS", "grid_size"]

#: The grid axes, in the order candidates are enumerated.
AXES = ("k_p", "k_v", "c_v", "k_q", "k_omega", "k_theta", "share")

#: Values per axis per grid. ``tiny`` is for tests; ``coarse`` a quick look (a few minutes
#: per vehicle); ``full`` the search behind the presets' stored gains.
GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "tiny": {"k_p": (1.0,), "k_v": (1.0,), "c_v": (1.0,), "k_q": (1.0,), "k_omega": (4.0,),
             "k_theta": (200.0,), "share": (0.05, 0.25)},
    "coarse": {"k_p": (0.5, 1.0, 2.0), "k_v": (1.0,), "c_v": (1.0, 0.5), "k_q": (1.0, 2.0),
               "k_omega": (1.0, 2.0), "k_theta": (100.0, 200.0), "share": (0.05, 0.25)},
    "full": {"k_p": (0.5, 1.0, 2.0, 3.0), "k_v": (1.0,), "c_v": (1.0, 0.5, 0.35),
             "k_q": (1.0, 1.5, 2.0), "k_omega": (1.0, 2.0, 4.0), "k_theta": (100.0, 200.0),
             "share": (0.05, 0.12, 0.25)},
}


def grid_size(grid: str) -> int:
    """Candidates of a grid, the rule's own gains included.

    Parameters
    ----------
    grid : {"tiny", "coarse", "full"}
        A key of :data:`GRIDS`.

    Returns
    -------
    int
        ``1 + `` the product of the grid's axis lengths (the full grid: 649).
    """
    return 1 + math.prod(len(GRIDS[grid][a]) for a in AXES)
