"""Progress reporting for long commands: a bar on a terminal, silence elsewhere.

The library's long functions take an optional ``progress`` callback; the command line builds
one with :func:`progress_bar` (tqdm, on standard error) only when standard error is a
terminal and ``--quiet`` was not given. :func:`compile_note` prints a one-line note when the
compiled law is not in numba's on-disk cache yet, so the first run's pause is explained.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = ["compile_note", "progress_bar", "wants_progress"]


def wants_progress(quiet: bool) -> bool:
    """Whether to show progress: standard error is a terminal and not ``--quiet``.

    Parameters
    ----------
    quiet : bool
        The ``--quiet`` flag.

    Returns
    -------
    bool
    """
    return not quiet and sys.stderr.isatty()


@contextlib.contextmanager
def progress_bar(total: float, desc: str, unit: str = "s", enabled: bool = True
                 ) -> Iterator[Callable[[float], None]]:
    """A callback ``update(done)`` (``done`` in ``unit``, monotone) drawing a tqdm bar.

    Yields a no-op when ``enabled`` is false.

    Parameters
    ----------
    total : float
        The quantity at 100 %.
    desc : str
        Label.
    unit : str
        Unit shown.
    enabled : bool
        Whether to draw a bar (else a no-op callback).

    Returns
    -------
    context manager
        Yields ``update(value)``.
    """
    if not enabled:
        yield lambda done: None
        return
    from tqdm import tqdm

    bar = tqdm(total=float(total), desc=desc, unit=unit, file=sys.stderr, leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} " + unit
               + " [{elapsed}<{remaining}]")
    last = [0.0]

    def update(done: float) -> None:
        step = min(float(done), float(total)) - last[0]
        if step > 0:
            bar.update(step)
            last[0] += step

    try:
        yield update
    finally:
        bar.close()


def _law_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled law kernel (no compile pending)."""
    from . import law

    folder = getattr(getattr(law.law_kernel, "_cache", None), "_cache_path", None)
    if not folder or not Path(folder).is_dir():
        return False
    return any(Path(folder).glob("law.law_kernel-*.nbi"))


def compile_note(enabled: bool) -> None:
    """Print one line on standard error if the law will be compiled on first use.

    Parameters
    ----------
    enabled : bool
        Whether to print at all.
    """
    if enabled and not _law_cached():
        print("mrpquad: compiling the control law on first use (numba, about 15 s; cached "
              "afterwards)...", file=sys.stderr, flush=True)
