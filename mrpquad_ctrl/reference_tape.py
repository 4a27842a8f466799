"""A reference trajectory recorded as a tape of scalar operations, evaluated compiled.

The compiled continuous simulator (:mod:`mrpquad_ctrl.flow`) integrates the whole closed loop
inside one compiled function, so it cannot call :meth:`Trajectory.sample` (Python) at every
right-hand-side evaluation. Instead of a second, hand-written copy of each reference, the one
formula -- the trajectory's own :meth:`~mrpquad_ctrl.trajectory.Trajectory._fill` -- is run
once with a *tracer* in place of ``t``: every operation that depends on ``t`` (``+ - * / **``,
unary minus, ``cos``, ``sin``) is appended to a tape, while everything that does not (the
trajectory's constants, ``r * w**2`` ...) is evaluated by Python as usual and enters the tape
as a constant. :func:`eval_tape` replays the tape for a numeric ``t`` with the same
floating-point operations in the same order, so it returns the numbers of ``sample(t)``.

A ``_fill`` that does anything else with ``t`` -- branches on it, calls ``math.sqrt`` or a
NumPy function on it, writes a slice -- cannot be recorded; :func:`record_tape` then returns
``None`` with the reason, and the simulators call ``sample`` as before. Every recorded tape is
checked against ``sample`` at a few times before it is used.

(This is the technique of operator-overloading automatic differentiation, without the
derivatives: the tape is a straight-line program.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from .signals import N_REF

__all__ = ["ReferenceTape", "record_tape"]

# Opcodes of a tape row ``(op, a, b)``; the row's value goes to slot ``row index + 1`` (slot 0
# holds ``t``). ``a`` is a constant index for OP_CONST, else an operand slot.
OP_CONST, OP_ADD, OP_SUB, OP_MUL, OP_DIV, OP_POW, OP_NEG, OP_COS, OP_SIN = range(9)

#: Times at which a recorded tape is compared with ``sample`` (s); spread over short and
#: long horizons so that a ``_fill`` reading ``t`` behind the tracer's back is caught (the
#: simulators evaluate the reference only at t >= 0).
CHECK_TIMES = (0.0, 0.137, 1.0, 2.718281828, 13.7, 61.25, 333.3)


class TapeError(Exception):
    """``_fill`` did something with ``t`` the tape cannot record (internal; see
    :func:`record_tape`)."""


@dataclass(frozen=True)
class ReferenceTape:
    """A recorded reference ``r(t)``: the arrays :func:`eval_tape` replays.

    Attributes
    ----------
    ops : (n, 3) int64 array
        Rows ``(opcode, a, b)``; row ``i`` writes slot ``i + 1``.
    consts : (k,) float array
        Constants of the OP_CONST rows.
    cols : (25,) int64 array
        Slot holding each column of the sample (``signals.REF_BLOCKS`` order), or -1 for a
        column ``_fill`` never wrote (zero).
    """

    ops: np.ndarray
    consts: np.ndarray
    cols: np.ndarray

    def sample(self, t: float) -> np.ndarray:
        """Replay the tape at ``t`` (s); equals the trajectory's ``sample(t)``.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        ndarray, shape (25,)
            The reference sample.
        """
        out = np.empty(N_REF)
        eval_tape(self.ops, self.consts, self.cols, float(t), np.empty(self.ops.shape[0] + 1),
                  out)
        return out


class _Recorder:
    """The tape under construction."""

    def __init__(self) -> None:
        self.ops: list[tuple[int, int, int]] = []
        self.consts: list[float] = []
        self.refused = ""  # set when an operation was refused, even if _fill caught it

    def emit(self, op: int, a: int, b: int = 0) -> _Node:
        self.ops.append((op, a, b))
        return _Node(self, len(self.ops))

    def operand(self, x: Any) -> int:
        """Slot of a tracer, or of a new constant for a real number."""
        if isinstance(x, _Node):
            if x.rec is not self:
                self.refused = "a tracer of another recording was mixed in"
                raise TapeError(self.refused)
            return x.slot
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            self.refused = f"operation with a {type(x).__name__}"
            raise TapeError(self.refused)
        self.consts.append(float(x))
        return self.emit(OP_CONST, len(self.consts) - 1).slot


class _Node:
    """Tracer: a value of the tape that depends on ``t``."""

    __array_ufunc__ = None  # NumPy functions and operators defer to (and fail on) the tracer

    def __init__(self, rec: _Recorder, slot: int) -> None:
        self.rec, self.slot = rec, slot

    def _bin(self, op: int, a: Any, b: Any) -> _Node:
        ia, ib = self.rec.operand(a), self.rec.operand(b)
        return self.rec.emit(op, ia, ib)

    def __add__(self, o): return self._bin(OP_ADD, self, o)
    def __radd__(self, o): return self._bin(OP_ADD, o, self)
    def __sub__(self, o): return self._bin(OP_SUB, self, o)
    def __rsub__(self, o): return self._bin(OP_SUB, o, self)
    def __mul__(self, o): return self._bin(OP_MUL, self, o)
    def __rmul__(self, o): return self._bin(OP_MUL, o, self)
    def __truediv__(self, o): return self._bin(OP_DIV, self, o)
    def __rtruediv__(self, o): return self._bin(OP_DIV, o, self)
    def __pow__(self, o): return self._bin(OP_POW, self, o)
    def __rpow__(self, o): return self._bin(OP_POW, o, self)
    def __neg__(self): return self.rec.emit(OP_NEG, self.slot)
    def __pos__(self): return self

    def _refuse(self, *_args: Any) -> Any:
        self.rec.refused = "t is used in a comparison, a conversion or an unsupported function"
        raise TapeError(self.rec.refused)

    __bool__ = __float__ = __int__ = __index__ = __complex__ = _refuse
    __lt__ = __le__ = __gt__ = __ge__ = __eq__ = __ne__ = _refuse
    __abs__ = __floordiv__ = __rfloordiv__ = __mod__ = __rmod__ = __round__ = _refuse
    __hash__ = None  # type: ignore[assignment]


def _traced(fn_num, op: int):
    def f(x: Any) -> Any:
        if isinstance(x, _Node):
            return x.rec.emit(op, x.slot)
        return fn_num(x)  # a constant argument: evaluated as in sample()
    return f


_COS, _SIN = _traced(math.cos, OP_COS), _traced(math.sin, OP_SIN)


class _Out:
    """Stands for the zeroed (25,) sample ``out``; takes ``out[..., k] = value``."""

    def __init__(self, rec: _Recorder) -> None:
        self.rec = rec
        self.cols: dict[int, int] = {}

    def _col(self, key: Any) -> int:
        if isinstance(key, tuple) and len(key) == 2 and key[0] is Ellipsis:
            key = key[1]
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool) \
                and 0 <= int(key) < N_REF:
            return int(key)
        self.rec.refused = f"out is indexed with {key!r} (only out[..., k] is recorded)"
        raise TapeError(self.rec.refused)

    def __setitem__(self, key: Any, value: Any) -> None:
        self.cols[self._col(key)] = self.rec.operand(value)

    def __getitem__(self, key: Any) -> Any:
        slot = self.cols.get(self._col(key))
        return 0.0 if slot is None else _Node(self.rec, slot)


def record_tape(trajectory: Any) -> tuple[ReferenceTape | None, str]:
    """Record ``trajectory._fill`` as a tape and check it against ``trajectory.sample``.

    Parameters
    ----------
    trajectory : Trajectory
        The reference; any object whose ``_fill(t, out, cos, sin)`` writes the sample
        column by column (:class:`~mrpquad_ctrl.trajectory.Trajectory`'s contract).

    Returns
    -------
    (ReferenceTape or None, str)
        The tape and ``""``; or ``None`` and why the trajectory cannot be recorded (its
        ``_fill`` branches on ``t``, calls a function other than ``cos``/``sin`` on it, or
        the replayed tape differs from ``sample``).
    """
    fill = getattr(trajectory, "_fill", None)
    if not callable(fill) or not callable(getattr(trajectory, "sample", None)):
        return None, f"{type(trajectory).__name__} has no _fill(t, out, cos, sin) to record"
    rec = _Recorder()
    out = _Out(rec)
    name = type(trajectory).__name__
    try:
        fill(_Node(rec, 0), out, _COS, _SIN)
    except TapeError as exc:
        return None, f"{name}._fill cannot be recorded: {exc}"
    except Exception as exc:  # noqa: BLE001 - any failure of the trace means: do not record
        return None, f"{name}._fill cannot be recorded: {type(exc).__name__}: {exc}"
    if rec.refused:  # _fill caught the tracer's refusal and went on: the tape is not _fill
        return None, f"{name}._fill cannot be recorded: {rec.refused}"
    cols = np.full(N_REF, -1, dtype=np.int64)
    for k, slot in out.cols.items():
        cols[k] = slot
    ops = np.array(rec.ops, dtype=np.int64).reshape(-1, 3)
    tape = ReferenceTape(ops, np.array(rec.consts, dtype=float), cols)
    for t in CHECK_TIMES:
        try:
            want = np.asarray(trajectory.sample(t), dtype=float)
        except Exception as exc:  # noqa: BLE001 - the reference itself fails at a check time
            return None, (f"{name}: sample({t:g}) raised {type(exc).__name__}: {exc}; the tape "
                          f"is not checked, so not used")
        got = tape.sample(t)
        if want.shape != got.shape or not np.allclose(got, want, rtol=1e-13, atol=1e-13):
            return None, (f"{name}: the recorded tape differs from sample() at t = {t:g} s "
                          f"(does _fill read t another way?)")
    return tape, ""


@njit(cache=True, error_model="numpy")
def eval_tape(ops, consts, cols, t, v, out):  # pragma: no cover - jit
    """Replay a tape at time ``t`` into ``out`` (25,), ``v`` (n + 1,) scratch slots."""
    v[0] = t
    for i in range(ops.shape[0]):
        op, a, b = ops[i, 0], ops[i, 1], ops[i, 2]
        if op == OP_CONST:
            x = consts[a]
        elif op == OP_ADD:
            x = v[a] + v[b]
        elif op == OP_SUB:
            x = v[a] - v[b]
        elif op == OP_MUL:
            x = v[a] * v[b]
        elif op == OP_DIV:
            x = v[a] / v[b]
        elif op == OP_POW:
            x = v[a] ** v[b]
        elif op == OP_NEG:
            x = -v[a]
        elif op == OP_COS:
            x = math.cos(v[a])
        else:
            x = math.sin(v[a])
        v[i + 1] = x
    for k in range(cols.size):
        s = cols[k]
        out[k] = 0.0 if s < 0 else v[s]
