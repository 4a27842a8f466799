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


def check_step(dt: float, t_final: float) -> None:
    """Raise :class:`~mrpquad_ctrl.errors.CLIError` if the step ``--dt`` exceeds the horizon.

    Parameters
    ----------
    dt : float
        The step (s).
    t_final : float
        The horizon (s).
    """
    if dt > t_final:
        raise CLIError(f"--dt ({dt:g} s) must not exceed the horizon ({t_final:g} s)")
