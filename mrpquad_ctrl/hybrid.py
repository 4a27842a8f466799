"""Hybrid logic of the closed loop, eq (35): flow set, jump set, jump map and jump rules.

The hybrid memory is the MRP set ``h`` in {+1, -1} of the attitude error (see
:mod:`mrpquad_ctrl.law`). The jump map (35c) ``theta_err -> Upsilon(theta_err)`` is the
flip ``h -> -h``: the shadow MRP of ``q_err`` in one set is its MRP in the other.

Two jump rules:

``"paper"``
    Flow while ``|theta_err| <= 1 + delta`` (35b); jump when ``|theta_err| >= 1 + delta``
    (35d).
``"v2_decrease"``
    Jump only where ``|theta_err| >= 1 + delta`` *and* the physical V2 (36) drops at the
    switch. The vehicle's rate cannot jump, so the real ``w_err = w - w_star`` jumps by
    ``w_star(theta) - w_star(Upsilon(theta))`` and V2 can rise although its MRP part always
    drops by at least 4 ln(1 + delta) (DESIGN §3 fact 7). Under this rule the flow set is
    extended by the states where a switch would raise V2; V2 still decreases along flows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .law import LAW_SLICE, control_law_fast
from .params import JUMP_RULES

_TH = LAW_SLICE["theta_err"]
_V2 = LAW_SLICE["V2"].start


class JumpCheck(NamedTuple):
    """Evaluation of the jump rule at one state.

    Attributes
    ----------
    jump : bool
        Whether the rule switches the MRP set here.
    theta_norm : float
        ``|theta_err|`` in the current set.
    V2_before, V2_after : float
        Physical V2 (36) in the current set and after the switch (same w).
    V2_mrp_before, V2_mrp_after : float
        The MRP part ``2 ln(1 + |theta_err|^2)`` before and after (eq 38 predicts a drop of
        ``2 ln(|theta_err|^2)``).
    """

    jump: bool
    theta_norm: float
    V2_before: float
    V2_after: float
    V2_mrp_before: float
    V2_mrp_after: float


def in_flow_set(theta_err, delta: float) -> bool:
    """Flow set (35b) of the paper's rule: ``|theta_err| <= 1 + delta``."""
    return float(np.linalg.norm(theta_err)) <= 1.0 + delta


def in_jump_set(theta_err, delta: float) -> bool:
    """Jump set (35d) of the paper's rule: ``|theta_err| >= 1 + delta``."""
    return float(np.linalg.norm(theta_err)) >= 1.0 + delta


def jump_map(h: int) -> int:
    """Jump map (35c) on the memory: the other MRP set (``theta -> Upsilon(theta)``)."""
    if h not in (1, -1):
        raise ValueError(f"the MRP set must be +1 or -1 to jump, got {h!r}")
    return -h


def _check_rule(rule: str) -> None:
    if rule not in JUMP_RULES:
        raise ValueError(f"jump rule must be one of {JUMP_RULES}, got {rule!r}")


def jump_margin(y, r, h: int, P: np.ndarray, delta: float, rule: str) -> float:
    """Signed distance to the jump set of ``rule``: >= 0 exactly where the rule jumps.

    ``"paper"``: ``|theta_err| - (1 + delta)``. ``"v2_decrease"``:
    ``min(|theta_err| - (1 + delta), V2(h) - V2(-h))``, the second term evaluated only in the
    jump set (the other set is singular where the error vanishes). Used as the event function
    of the hybrid simulator; its sign is that of the rule's jump condition.
    """
    out = control_law_fast(y, r, h, P).flat
    g = float(np.sqrt(out[_TH] @ out[_TH])) - (1.0 + delta)
    if rule == "paper" or g < 0.0:
        return g
    _check_rule(rule)
    other = control_law_fast(y, r, -h, P).flat
    return min(g, float(out[_V2] - other[_V2]))


def check_jump(y, r, h: int, P: np.ndarray, delta: float, rule: str,
               located: bool = False) -> JumpCheck:
    """Evaluate the jump rule at one measured state ``y`` and reference sample ``r``.

    ``located=True`` (a root of :func:`jump_margin` found by an event locator) evaluates the
    values after the switch even if rounding left ``|theta_err|`` a hair below ``1 + delta``.
    """
    _check_rule(rule)
    a = control_law_fast(y, r, h, P).flat
    n = float(np.sqrt(a[_TH] @ a[_TH]))
    if n < 1.0 + delta and not located:
        # In the flow set: the other set is not evaluated (singular where the error vanishes).
        return JumpCheck(False, n, float(a[_V2]), float("nan"),
                         float(2.0 * np.log1p(n * n)), float("nan"))
    b = control_law_fast(y, r, -h, P).flat
    jump = n >= 1.0 + delta and (rule == "paper" or b[_V2] < a[_V2])
    return JumpCheck(
        jump=bool(jump), theta_norm=n, V2_before=float(a[_V2]), V2_after=float(b[_V2]),
        V2_mrp_before=float(2.0 * np.log1p(a[_TH] @ a[_TH])),
        V2_mrp_after=float(2.0 * np.log1p(b[_TH] @ b[_TH])),
    )


def shortest_set(y, r, P: np.ndarray) -> int:
    """The MRP set with ``|theta_err| <= 1`` at this state (initial memory; no jump)."""
    return int(control_law_fast(y, r, 0, P).h)
