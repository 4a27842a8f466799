"""Pareto front of a two-objective search: an error to minimise against a margin to maximise.

Pure arithmetic on plain numbers (no project imports): :func:`pareto_front` is what
``mrpquad tune`` uses to mark the non-dominated candidates, and ``tests/test_tune_pareto.py``
checks it against the definition by brute force.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["dominates", "pareto_front"]


def dominates(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether point ``a = (error, margin)`` dominates ``b``.

    ``a`` dominates ``b`` when it is no worse in both objectives (error no larger, margin no
    smaller) and strictly better in at least one.

    Parameters
    ----------
    a, b : (float, float)
        ``(error, margin)``: the error is minimised, the margin maximised.

    Returns
    -------
    bool
        True if ``a`` dominates ``b``.
    """
    return a[0] <= b[0] and a[1] >= b[1] and (a[0] < b[0] or a[1] > b[1])


def pareto_front(errors: Sequence[float], margins: Sequence[float]) -> list[int]:
    """Indices of the non-dominated points, sorted by increasing error.

    Points whose error or margin is not a finite number (a candidate that diverged, or whose
    closed loop is unstable) are never on the front. Of several points with exactly the same
    ``(error, margin)``, the first (lowest index) is kept.

    Parameters
    ----------
    errors : sequence of float
        Objective to minimise, one per point.
    margins : sequence of float
        Objective to maximise, one per point (same length).

    Returns
    -------
    list of int
        Indices into the inputs; along the returned order the error increases and the
        margin strictly increases.

    Raises
    ------
    ValueError
        If the two sequences differ in length.

    Examples
    --------
    >>> pareto_front([1.0, 2.0, 3.0, 2.5], [1.0, 3.0, 2.0, 4.0])
    [0, 1, 3]
    """
    if len(errors) != len(margins):
        raise ValueError(f"errors and margins must have the same length, got {len(errors)} "
                         f"and {len(margins)}")
    pts = [(float(e), float(m), i) for i, (e, m) in enumerate(zip(errors, margins))
           if math.isfinite(float(e)) and math.isfinite(float(m))]
    # by error, then by margin descending, then by index: a sweep keeps the points whose
    # margin beats every point of smaller (or equal) error seen before
    pts.sort(key=lambda p: (p[0], -p[1], p[2]))
    front: list[int] = []
    best = -math.inf
    for e, m, i in pts:
        if m > best:
            front.append(i)
            best = m
    return front
