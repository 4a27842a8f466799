"""Ctrl-C for the command line: the first one interrupts, later ones cannot break clean-up.

:func:`sigint_guard` (entered by :func:`mrpquad_ctrl.cli.main`) installs a SIGINT handler
that raises :class:`KeyboardInterrupt` on the first Ctrl-C and only counts the later ones, so
a second Ctrl-C while the staging folder is removed neither leaves it behind nor turns the
exit status 130 into a death by signal. Code that may swallow the first interrupt (a Python
FMU's ``doStep`` turns any exception into ``fmi2Error``) is covered by
:func:`raise_if_interrupted`, called before an output set is moved into place and after a
co-simulation returns.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["interrupted", "raise_if_interrupted", "sigint_guard"]

_count = 0


def _on_sigint(signum, frame) -> None:
    global _count
    _count += 1
    if _count == 1:
        raise KeyboardInterrupt


def interrupted() -> bool:
    """Whether a Ctrl-C arrived since :func:`sigint_guard` was entered.

    Returns
    -------
    bool
        ``True`` after the first SIGINT.
    """
    return _count > 0


def raise_if_interrupted() -> None:
    """Raise :class:`KeyboardInterrupt` if a Ctrl-C arrived (even if something caught it)."""
    if _count:
        raise KeyboardInterrupt


@contextlib.contextmanager
def sigint_guard() -> Iterator[None]:
    """Install the command line's SIGINT handler for the block (main thread only).

    After a real Ctrl-C, SIGINT is left ignored (the process is about to exit 130, and at
    interpreter shutdown Python resets a Python-level handler to the default action, so a
    further Ctrl-C would kill it by signal: exit status -2); otherwise the previous handler
    is restored.

    Yields
    ------
    None
        Control inside the guarded block.
    """
    global _count
    _count = 0
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN if _count else previous)
