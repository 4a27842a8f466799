"""The search grids of ``mrpquad tune`` as plain constants (no numpy).

:mod:`mrpquad_ctrl.analysis.tune` searches them; the command-line parser reads them to state
in ``mrpquad tune --help`` how many candidates each grid evaluates, without importing the
analysis.
"""

from __future__ import annotations

import math

__all__ = ["GRIDS", "grid_size"]

#: Multipliers of the tuning rule's gains per grid: k_p, k_v, attitude (k_q and k_b together),
#: k_omega; and k_theta values (1/s).
GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "small": {"k_p": (0.5,), "k_v": (0.5, 1.0), "k_q": (0.03, 0.1), "k_omega": (0.2,),
              "k_theta": (20.0,)},
    "full": {"k_p": (0.5, 1.0), "k_v": (0.5, 1.0), "k_q": (0.03, 0.1, 1.0),
             "k_omega": (0.2, 1.0), "k_theta": (20.0, 50.0, 100.0)},
}


def grid_size(grid: str) -> int:
    """Candidates of a grid, the rule's own gains included.

    Parameters
    ----------
    grid : {"small", "full"}
        A key of :data:`GRIDS`.

    Returns
    -------
    int
        ``1 + `` the product of the grid's axis lengths (the full grid: 73).
    """
    return 1 + math.prod(len(v) for v in GRIDS[grid].values())
