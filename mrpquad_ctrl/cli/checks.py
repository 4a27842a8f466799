"""Checks of command-line numbers shared by the command handlers."""

from __future__ import annotations

import math

from ..errors import CLIError


def finite_number(name: str, x: float, positive: bool = False,
                  error: type[CLIError] = CLIError) -> float:
    """``x`` as a float if it is finite (and > 0 with ``positive``), else raise ``error``.

    Parameters
    ----------
    name : str
        The option, quoted in the message (``"--dt"``).
    x : float
        Its value.
    positive : bool
        Also require ``x > 0``.
    error : type
        The :class:`~mrpquad_ctrl.errors.CLIError` subclass raised.

    Returns
    -------
    float
        ``float(x)``.
    """
    if not math.isfinite(x) or (positive and x <= 0.0):
        what = "a finite number > 0" if positive else "a finite number"
        raise error(f"{name} must be {what}, got {x!r}")
    return float(x)


def check_step(dt: float, t_final: float, step: str = "--dt") -> None:
    """Raise :class:`~mrpquad_ctrl.errors.CLIError` if the step ``--dt`` exceeds the horizon
    or the horizon is not a whole number of steps (the run would end at ``round(t_final /
    dt) dt``, not at the ``t_final`` its outputs record).

    Parameters
    ----------
    dt : float
        The step (s).
    t_final : float
        The horizon (s).
    step : str
        How to name the step in messages.
    """
    if dt > t_final:
        raise CLIError(f"{step} ({dt:g} s) must not exceed the horizon ({t_final:g} s)")
    n = round(t_final / dt)
    if abs(n * dt - t_final) > 1e-9 * t_final:
        raise CLIError(f"the horizon ({t_final:.12g} s) must be a whole number of steps of "
                       f"{step} ({dt:g} s), t_final / dt = {t_final / dt:.6g}; e.g. --t-final "
                       f"{n * dt:.12g}")
