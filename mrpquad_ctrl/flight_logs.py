"""Flight logs for system identification (:mod:`mrpquad_ctrl.identify`).

A flight log is a table with one row per sample, uniformly sampled in time, in SI units:

=====================================  ====================================================
column                                 meaning
=====================================  ====================================================
``t``                                  time (s), strictly increasing, uniform step
``p_x, p_y, p_z``                      position (m), inertial frame, z up
``v_x, v_y, v_z``                      velocity (m/s), inertial frame
``q_w, q_x, q_y, q_z``                 attitude quaternion, **scalar first**, body -> inertial
``w_x, w_y, w_z``                      body rates (rad/s), body frame
``omega_0 .. omega_3``                 rotor speeds (rad/s), rotor i at the preset's
                                       ``positions[i]`` -- or, if not measured:
``omega_cmd_0 .. omega_cmd_3``         commanded rotor speeds (rad/s), held over each step
                                       (the rotor lag ``tau_m`` of the base preset is
                                       applied) -- or:
``T_cmd``                              commanded collective thrust (N), held over each step
                                       (split equally between the rotors)
``wind_x, wind_y, wind_z``             optional: the wind (m/s, inertial); still air if
                                       absent
=====================================  ====================================================

Where several rotor columns are present the measured speeds are used first, then the
commanded speeds, then the thrust. Logs are read from CSV (one header line, ``#`` comment
lines allowed) and from Parquet (needs ``pyarrow``).

Two helpers make logs from simulators: :func:`from_rotorpy` converts the result of RotorPy's
``simulate`` / ``Environment.run`` (quaternion scalar *last* there), and
:func:`realistic_flight_log` flies the project's realistic plant
(:mod:`mrpquad_models.realistic`) on an exciting trajectory (:class:`ExcitationTrajectory`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MRPQuadError, require_optional
from .trajectory import FigureEight, Trajectory

__all__ = [
    "LOG_COLUMNS",
    "ExcitationTrajectory",
    "FlightLog",
    "FlightLogError",
    "from_rotorpy",
    "read_log",
    "realistic_flight_log",
    "write_log",
]

#: Column blocks of a log: name -> column names (see the module docs).
LOG_COLUMNS: dict[str, tuple[str, ...]] = {
    "t": ("t",),
    "p": ("p_x", "p_y", "p_z"),
    "v": ("v_x", "v_y", "v_z"),
    "q": ("q_w", "q_x", "q_y", "q_z"),
    "w": ("w_x", "w_y", "w_z"),
    "omega": tuple(f"omega_{i}" for i in range(4)),
    "omega_cmd": tuple(f"omega_cmd_{i}" for i in range(4)),
    "thrust_cmd": ("T_cmd",),
    "wind": ("wind_x", "wind_y", "wind_z"),
}
_REQUIRED = ("t", "p", "v", "q", "w")
_ROTOR_BLOCKS = ("omega", "omega_cmd", "thrust_cmd")
_OPTIONAL = ("omega", "omega_cmd", "thrust_cmd", "wind")


class FlightLogError(MRPQuadError):
    """A flight log that cannot be used: unreadable, a missing column, a non-finite value,
    a bad time column (the message names the column and the row)."""


def _block(name: str, value, n: int | None) -> np.ndarray:
    cols = LOG_COLUMNS[name]
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise FlightLogError(f"log column(s) {', '.join(cols)} must be numbers") from None
    if len(cols) == 1:
        a = a.reshape(-1)
        shape_ok = a.ndim == 1
    else:
        shape_ok = a.ndim == 2 and a.shape[1] == len(cols)
    if not shape_ok or (n is not None and a.shape[0] != n):
        raise FlightLogError(f"log block {name!r} ({', '.join(cols)}) has shape {a.shape}; "
                             f"expected ({n if n is not None else 'N'}"
                             f"{'' if len(cols) == 1 else f', {len(cols)}'})")
    bad = ~np.isfinite(a)
    if bad.any():
        row, col = (np.argwhere(bad)[0].tolist() + [0])[:2]
        raise FlightLogError(f"log column {cols[col]} is not finite at row {row} "
                             f"({float(a.reshape(a.shape[0], -1)[row, col])!r}); remove or fill the "
                             f"gap before identification")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class FlightLog:
    """A flight log as arrays (see the module docs for the columns and frames).

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s), strictly increasing.
    p, v : array_like, shape (N, 3)
        Position (m) and velocity (m/s), inertial frame.
    q : array_like, shape (N, 4)
        Attitude quaternion, scalar first, body -> inertial (normalised here; a zero row is
        refused).
    w : array_like, shape (N, 3)
        Body rates (rad/s).
    omega : array_like, shape (N, 4), optional
        Measured rotor speeds (rad/s).
    omega_cmd : array_like, shape (N, 4), optional
        Commanded rotor speeds (rad/s), held over each step.
    thrust_cmd : array_like, shape (N,), optional
        Commanded collective thrust (N), held over each step.
    wind : array_like, shape (N, 3), optional
        Wind (m/s, inertial); still air if None.
    meta : dict
        Free-form description (source, vehicle, ...), kept by :func:`write_log` only as the
        CSV's comment line.

    Raises
    ------
    FlightLogError
        A block of the wrong shape, a non-finite value (naming the column and row), a time
        column that is not strictly increasing, a zero quaternion, or no rotor column at all.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    omega: np.ndarray | None = None
    omega_cmd: np.ndarray | None = None
    thrust_cmd: np.ndarray | None = None
    wind: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        put = object.__setattr__
        t = _block("t", self.t, None)
        n = t.size
        if n < 2:
            raise FlightLogError(f"a flight log needs at least 2 rows, got {n}")
        if np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(np.diff(t) <= 0.0))
            raise FlightLogError(f"log column t must be strictly increasing; row {k + 1} "
                                 f"({float(t[k + 1])!r}) follows {float(t[k])!r}")
        put(self, "t", t)
        for name in ("p", "v", "q", "w"):
            put(self, name, _block(name, getattr(self, name), n))
        norm = np.linalg.norm(self.q, axis=1)
        if np.any(norm < 1e-9):
            raise FlightLogError(f"log quaternion (q_w .. q_z) is zero at row "
                                 f"{int(np.argmax(norm < 1e-9))}")
        q = self.q / norm[:, None]
        q.setflags(write=False)
        put(self, "q", q)
        for name in _OPTIONAL:
            if getattr(self, name) is not None:
                put(self, name, _block(name, getattr(self, name), n))
        if all(getattr(self, b) is None for b in _ROTOR_BLOCKS):
            raise FlightLogError(
                "the log has no rotor data: give measured rotor speeds "
                f"({', '.join(LOG_COLUMNS['omega'])}), commanded rotor speeds "
                f"({', '.join(LOG_COLUMNS['omega_cmd'])}) or the commanded thrust (T_cmd)")

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.t.size)

    def columns(self) -> dict[str, np.ndarray]:
        """The log as named columns (the present blocks only).

        Returns
        -------
        dict of str to ndarray
            Column name -> (N,) array, in :data:`LOG_COLUMNS` order.
        """
        out: dict[str, np.ndarray] = {}
        for name, cols in LOG_COLUMNS.items():
            a = getattr(self, name)
            if a is None:
                continue
            a = a.reshape(self.n, -1)
            for i, c in enumerate(cols):
                out[c] = a[:, i]
        return out

    @classmethod
    def from_columns(cls, cols: Mapping[str, Any], meta: dict | None = None) -> FlightLog:
        """A log from named columns (e.g. a CSV's or a data frame's).

        Parameters
        ----------
        cols : mapping of str to array_like
            Column name -> values; unknown columns are ignored.
        meta : dict, optional
            Stored as :attr:`meta`.

        Returns
        -------
        FlightLog
            The validated log.

        Raises
        ------
        FlightLogError
            A required column is missing (the message lists every missing one), or a rotor
            block is incomplete.
        """
        missing = [c for b in _REQUIRED for c in LOG_COLUMNS[b] if c not in cols]
        if missing:
            raise FlightLogError(f"the log lacks column(s) {', '.join(missing)} (needed: "
                                 f"{', '.join(c for b in _REQUIRED for c in LOG_COLUMNS[b])}"
                                 f" and rotor speeds or T_cmd)")
        kw: dict[str, Any] = {}
        for b, names in LOG_COLUMNS.items():
            have = [c for c in names if c in cols]
            if not have:
                continue
            if len(have) != len(names):
                raise FlightLogError(f"the log has {', '.join(have)} but lacks "
                                     f"{', '.join(c for c in names if c not in cols)}")
            arr = np.column_stack([np.asarray(cols[c], dtype=object) for c in names])
            try:
                arr = arr.astype(float)
            except (TypeError, ValueError):
                raise FlightLogError(f"log column(s) {', '.join(names)} hold a value that "
                                     f"is not a number") from None
            kw[b] = arr[:, 0] if len(names) == 1 else arr
        return cls(**kw, meta=dict(meta or {}))


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightLogError(f"cannot read flight log {path}: {exc}") from None
    if not rows:
        raise FlightLogError(f"flight log {path} is empty (no header line)")
    header = [h.strip() for h in rows[0]]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise FlightLogError(f"flight log {path}: the header repeats column(s) "
                             f"{', '.join(dup)}; each column must appear once")
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for k, r in enumerate(rows[1:]):
        if len(r) != len(header):
            raise FlightLogError(f"{path}: data row {k} has {len(r)} fields, the header "
                                 f"{len(header)}")
        for j, cell in enumerate(r):
            try:
                data[k, j] = float(cell)
            except ValueError:
                raise FlightLogError(f"{path}: column {header[j]} of data row {k} is not a "
                                     f"number: {cell!r}") from None
    return {h: data[:, j] for j, h in enumerate(header)}


def _read_parquet(path: Path) -> dict[str, np.ndarray]:
    require_optional("pyarrow", "campaigns", f"reading the Parquet flight log {path}")
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as exc:  # pyarrow's errors derive from these
        raise FlightLogError(f"cannot read flight log {path}: {exc}") from None
    return {name: table.column(name).to_numpy(zero_copy_only=False)
            for name in table.column_names}


def read_log(path: str | Path) -> FlightLog:
    """Read a flight log from a CSV or Parquet file (columns in the module docs).

    Parameters
    ----------
    path : str or Path
        ``*.csv``, or ``*.parquet`` / ``*.pq`` (needs ``pyarrow``).

    Returns
    -------
    FlightLog
        The validated log (``meta["source"]`` is the path).

    Raises
    ------
    FlightLogError
        Unreadable file, unknown suffix, missing column, a value that is not a finite number.
    MissingDependency
        A Parquet file without ``pyarrow`` installed.
    """
    path = Path(path)
    if not path.is_file():
        raise FlightLogError(f"flight log {path} does not exist (or is not a file)")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        cols = _read_csv(path)
    elif suffix in (".parquet", ".pq"):
        cols = _read_parquet(path)
    else:
        raise FlightLogError(f"flight log {path}: unknown format {suffix or '(no suffix)'!r}; "
                             f"use .csv or .parquet")
    if not path.is_file():
        raise FlightLogError(f"flight log {path} does not exist")
    return FlightLog.from_columns(cols, meta={"source": str(path)})


def write_log(log: FlightLog, path: str | Path) -> Path:
    """Write a log as CSV (``*.csv``) or Parquet (``*.parquet``, needs ``pyarrow``).

    Parameters
    ----------
    log : FlightLog
        The log.
    path : str or Path
        Destination; the suffix picks the format.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    cols = log.columns()
    if path.suffix.lower() in (".parquet", ".pq"):
        require_optional("pyarrow", "campaigns", "writing a Parquet flight log")
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(cols), path)
        return path
    if path.suffix.lower() != ".csv":
        raise FlightLogError(f"{path}: use a .csv or .parquet suffix")
    data = np.column_stack(list(cols.values()))
    desc = "; ".join(f"{k}: {v}" for k, v in log.meta.items()).replace("\n", " ")
    head = (f"# {desc}\n" if desc else "") + ",".join(cols)
    np.savetxt(path, data, delimiter=",", header=head, comments="", fmt="%.17g")
    return path


# ------------------------------------------------------------------------------- RotorPy


def from_rotorpy(result: Mapping | tuple) -> FlightLog:
    """A flight log from a RotorPy simulation result.

    Parameters
    ----------
    result : dict or tuple
        What ``rotorpy.environments.Environment.run`` returns (a dict with ``time``,
        ``state``, ``control``), or the tuple of ``rotorpy.simulate.simulate`` (``time,
        state, control, ...``). ``state`` is a dict of arrays ``x, v, q, w`` and
        optionally ``wind``, ``rotor_speeds``; ``control`` a dict that may hold
        ``cmd_motor_speeds`` and ``cmd_thrust``.

    Returns
    -------
    FlightLog
        ``q`` reordered from RotorPy's scalar-last ``(x, y, z, w)`` to scalar first; the
        rotor speeds are the simulated ones (``state["rotor_speeds"]``), the commands are
        kept as ``omega_cmd`` and ``thrust_cmd``; ``wind`` from ``state["wind"]``.

    Raises
    ------
    FlightLogError
        A key is missing (named in the message) or a value is not finite.

    Notes
    -----
    RotorPy's multirotor (``rotorpy.vehicles.multirotor``) uses the drag model of
    :mod:`mrpquad_ctrl.identify`: per rotor ``H_i = -w_i diag(k_d, k_d, k_z) a_i``,
    parasitic ``-|v_B| diag(c_D) v_B``, plus translational lift ``k_h |a_i,xy|^2`` along
    body z (fitted as ``k_h``). Its rotor numbering is the presets' (``r1 .. r4`` ->
    ``omega_0 .. omega_3``).
    """
    if isinstance(result, tuple):
        if len(result) < 3:
            raise FlightLogError("a rotorpy.simulate result is a tuple (time, state, control, "
                                 "...)")
        result = {"time": result[0], "state": result[1], "control": result[2]}
    if not isinstance(result, Mapping):
        raise FlightLogError(f"expected RotorPy's result dict, got {type(result).__name__}")
    for key in ("time", "state"):
        if key not in result:
            raise FlightLogError(f"the RotorPy result lacks {key!r}")
    state = result["state"]
    missing = [k for k in ("x", "v", "q", "w") if k not in state]
    if missing:
        raise FlightLogError(f"the RotorPy result's 'state' lacks {', '.join(missing)}")
    q = np.asarray(state["q"], dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise FlightLogError(f"RotorPy's state['q'] must be (N, 4), got {q.shape}")
    control = result.get("control") or {}
    kw: dict[str, Any] = {"t": result["time"], "p": state["x"], "v": state["v"],
                          "q": q[:, [3, 0, 1, 2]], "w": state["w"]}
    if "rotor_speeds" in state:
        kw["omega"] = state["rotor_speeds"]
    if "wind" in state:
        kw["wind"] = state["wind"]
    if "cmd_motor_speeds" in control and control["cmd_motor_speeds"] is not None:
        kw["omega_cmd"] = control["cmd_motor_speeds"]
    if "cmd_thrust" in control and control["cmd_thrust"] is not None:
        kw["thrust_cmd"] = np.asarray(control["cmd_thrust"], dtype=float).reshape(-1)
    return FlightLog(**kw, meta={"source": "rotorpy"})


# ----------------------------------------------------------------- the realistic plant


class ExcitationTrajectory(FigureEight):
    """A figure-eight with a vertical oscillation: a reference that excites the drag terms.

    With w = 2 pi / period::

        p_d(t) = (a sin(w t), (b / 2) sin(2 w t), z + c sin(n w t)),  psi = yaw_amp sin(w t)

    The horizontal speed sweeps 0 .. about a w (in-plane rotor drag ``k_d``, parasitic drag),
    the climb rate c n w excites the axial term ``k_z``, the yaw turns the body axes.

    Parameters
    ----------
    a, b : float
        Horizontal x amplitude and y extent (m), as :class:`~mrpquad_ctrl.trajectory.FigureEight`.
    period : float
        Period (s), > 0.
    z : float
        Mean altitude (m).
    c : float
        Vertical amplitude (m), >= 0.
    n : int
        Vertical frequency multiple, >= 1.
    yaw_amp : float
        Yaw amplitude (rad).
    M_p, M_v, g : float
        Used to check Assumption 1 at construction.
    """

    name = "excitation"

    def __init__(self, a: float = 3.0, b: float = 2.0, period: float = 8.0, z: float = 2.0,
                 c: float = 0.4, n: int = 3, yaw_amp: float = 0.6, *, M_p: float = 1.0,
                 M_v: float = 1.0, g: float = 9.81) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise MRPQuadError(f"n must be an integer >= 1, got {n!r}")
        if not (math.isfinite(c) and c >= 0.0):
            raise MRPQuadError(f"c must be a finite number >= 0, got {c!r}")
        self.c = float(c)
        self.n = int(n)
        super().__init__(a=a, b=b, period=period, z=z, yaw_amp=yaw_amp, M_p=M_p, M_v=M_v,
                         g=g)
        self._params.update(c=self.c, n=self.n)

    def max_accel(self) -> float:
        """sup ||p_d''|| over one period, on the dense grid of the base class.

        Returns
        -------
        float
            m/s^2.
        """
        return Trajectory.max_accel(self)

    def _fill(self, t: Any, out: np.ndarray, cos, sin) -> None:
        super()._fill(t, out, cos, sin)
        k = self.n * self._w
        c = self.c
        s_, c_ = sin(k * t), cos(k * t)
        out[..., 2] = self.z + c * s_
        out[..., 5] = c * k * c_
        out[..., 8] = -c * k**2 * s_
        out[..., 11] = -c * k**3 * c_
        out[..., 14] = c * k**4 * s_


def realistic_flight_log(vehicle: str | Path = "crazyflie", *,
                         trajectory: Trajectory | None = None, t_final: float = 24.0,
                         dt: float = 0.01, noise: bool = False, seed: int | None = None,
                         wind=(0.0, 0.0, 0.0), path: str | Path | None = None,
                         **plant_overrides: Any) -> FlightLog:
    """Fly the project's realistic plant of a preset and log the flight.

    The controller is the preset's (recommended gains, its m and J), sampled at ``1/dt`` by
    :func:`~mrpquad_ctrl.simulate.simulate_sampled`; the plant is
    :class:`mrpquad_models.realistic.RotorcraftParams` of the preset with ``plant_overrides``
    (e.g. ``k_d=2e-6`` -- the "true" coefficients an identification should recover).

    Parameters
    ----------
    vehicle : str or Path
        Preset name or vehicle TOML with a rotor model.
    trajectory : Trajectory, optional
        Default :class:`ExcitationTrajectory` ().
    t_final : float
        Flight time (s).
    dt : float
        Sample period of the controller and of the log (s).
    noise : bool
        Log the plant's noisy sensor outputs (position, velocity, attitude, gyro; seeded);
        the rotor speeds are logged without noise.
    seed : int, optional
        Noise seed (default 0 with ``noise``).
    wind : array_like, shape (3,)
        Steady wind (m/s, inertial); logged as the ``wind`` columns when non-zero.
    path : str or Path, optional
        Also write the log there (:func:`write_log`: ``.csv`` or ``.parquet``).
    **plant_overrides
        Fields of :class:`~mrpquad_models.realistic.RotorcraftParams` to change in the plant.

    Returns
    -------
    FlightLog
        Measured rotor speeds (the plant's rotor states), the commanded rotor speeds of the
        mixer and the commanded thrust; ``meta`` records the vehicle and the plant's true
        ``k_eta, k_d, k_z, c_D``.

    Raises
    ------
    FlightLogError
        The flight diverged (the message quotes the simulator's).
    """
    from mrpquad_models.realistic import RotorcraftParams, mix_many, realistic_iosys

    from .iosys import closed_loop_iosys
    from .params import ControllerParams
    from .simulate import initial_state, simulate_sampled
    from .vehicles import load_vehicle

    v = load_vehicle(vehicle)
    prm = RotorcraftParams.from_vehicle(v, **plant_overrides)
    traj = trajectory if trajectory is not None else ExcitationTrajectory()
    if noise and seed is None:
        seed = 0
    plant = realistic_iosys(prm, noise=noise, seed=seed if noise else None, wind=wind)
    # a logging flight: the size and lag rules' gains without D11-D13 (never a file's stored
    # gains), so that a log does not change when the recommended gains do (the fit does not
    # depend on the controller)
    gains = ControllerParams.recommended(v.mass, v.inertia, v.tau_m, k_i=0.0, tau_c=0.0)
    cl = closed_loop_iosys(traj, gains, plant=plant)
    r0 = traj.sample(0.0)
    x0 = np.concatenate([initial_state(p=r0[0:3], v=r0[3:6], q=r0[15:19]),
                         np.full(4, prm.hover_omega)])
    res = simulate_sampled(cl, x0, t_final, dt=dt)
    if not res.completed:
        raise FlightLogError(f"the realistic flight did not complete: {res.message}")
    X = res.x
    cmd = res.law[:, :4]
    f, _, _ = mix_many(prm, cmd)
    omega_cmd = np.sqrt(f / prm.k_eta)
    if noise:
        u0 = np.zeros(plant.ninputs)
        Y = np.array([plant.output(t, x, u0) for t, x in zip(res.t, X)])
    else:
        Y = X[:, :13]
    wind_arr = np.broadcast_to(np.asarray(wind, dtype=float), (res.t.size, 3))
    meta = {"source": "mrpquad_models.realistic", "vehicle": v.name, "k_eta": prm.k_eta,
            "k_d": prm.k_d, "k_z": prm.k_z, "c_D": list(prm.c_D), "noise": noise,
            "seed": seed}
    log = FlightLog(t=res.t, p=Y[:, 0:3], v=Y[:, 3:6], q=Y[:, 6:10], w=Y[:, 10:13],
                    omega=X[:, 13:17], omega_cmd=omega_cmd, thrust_cmd=cmd[:, 0],
                    wind=wind_arr if np.any(wind_arr) else None, meta=meta)
    if path is not None:
        write_log(log, path)
    return log
