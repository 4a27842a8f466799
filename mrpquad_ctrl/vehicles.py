"""Vehicle presets as data: ``mrpquad_ctrl/vehicle_data/<name>.toml``.

Each file describes one quadrotor -- body, rotors and the project's recommended controller
gains -- with the source of every value (or the word ASSUMPTION) in a comment beside it. The
controller reads the mass, inertia and gains (:meth:`ControllerParams.for_vehicle
<mrpquad_ctrl.params.ControllerParams.for_vehicle>`, which imports this module; this module
imports no other project module but :mod:`mrpquad_ctrl.errors`); physical plant models and simulator
adapters read the rotor data from the same files.

File layout (units SI)::

    name = "crazyflie"              description = "..."
    [body]       mass (kg), inertia (3x3, kg m^2, body frame), drag (c_Dx, c_Dy, c_Dz,
                 N/(m/s)^2, parasitic drag along the body axes)
    [rotors]     mixer ("x" or "+"), arm_length (m), positions (4x3, m, body frame),
                 directions (+1/-1: sign of each rotor's yaw moment k_m w_i^2),
                 k_eta (thrust N/(rad/s)^2), k_m (yaw moment N m/(rad/s)^2),
                 k_d (rotor drag, kg/rad), k_z (induced inflow, kg/rad),
                 k_h (translational lift, kg/m), k_flap (flapping moment, kg m/rad),
                 tau_m (first-order motor time constant, s), speed_min, speed_max (rad/s)
    [controller] k_p, k_v, k_omega, k_theta, k_b, k_q, M_p, M_v, delta, k_i, M_i, k_iw, M_iw
    [tuning]     written by ``mrpquad tune --write-vehicle``: command (the command line that
                 produced the [controller] table), fingerprint (of the physical data above,
                 :func:`fingerprint`), tuned_for (the main values it covers, readable),
                 and the tuning's result (meets_constraints, score, margins)

A ``[controller]`` table under a ``[tuning]`` record is used only while the vehicle's
physical data still match the fingerprint; otherwise (a copy with another ``tau_m``, say) the
gains are re-derived from the tuning rule with a :class:`~mrpquad_ctrl.errors.StaleGainsWarning`
(:meth:`Vehicle.stored_gains`). A ``[controller]`` table without a record (written by hand,
as the paper preset's) is always used.

The rotor terms follow RotorPy's multirotor model (rotor thrust ``k_eta w^2``, yaw moment
``k_m w^2``, rotor drag ``-w diag(k_d, k_d, k_z) v_body``, motor ``w' = (w_cmd - w)/tau_m``).
This module imports neither numba nor any simulator.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ParameterError, ParameterTypeError, StaleGainsWarning

#: Keys of a preset's ``[controller]`` table (fields of ControllerParams).
CONTROLLER_KEYS = ("k_p", "k_v", "k_omega", "k_theta", "k_b", "k_q", "M_p", "M_v", "delta",
                   "k_i", "M_i", "k_iw", "M_iw", "c_v", "xy_scale", "z_up_scale")
#: Gains that may be 0 (the term switched off): the integral action's (D11).
_MAY_BE_ZERO = ("k_i", "k_iw")
MIXERS = ("x", "+")
#: Saturation priorities of a mixer (``[rotors] mixer_priority``; the realistic plant's
#: ``RotorcraftParams.mixer_priority``): ``"thrust"`` keeps the collective thrust first,
#: ``"attitude"`` keeps roll/pitch torque first (PX4's order with air mode off).
MIXER_PRIORITIES = ("thrust", "attitude")
_ROTOR_SCALARS = ("arm_length", "k_eta", "k_m", "k_d", "k_z", "k_h", "k_flap", "tau_m")

#: The keys a vehicle file may hold, per table (``None``: the top level). Anything else is
#: refused (a misspelt ``masss`` must not fall back silently).
SCHEMA: dict[str | None, tuple[str, ...]] = {
    None: ("name", "description", "body", "rotors", "controller", "tuning"),
    "body": ("mass", "inertia", "drag"),
    "rotors": ("mixer", "arm_length", "positions", "directions", "speed_min", "speed_max",
               "mixer_priority", *_ROTOR_SCALARS),
    "controller": CONTROLLER_KEYS,
    "tuning": ("command", "fingerprint", "tuned_for", "tool_version", "date", "grid",
               "meets_constraints", "score", "input_disk_gm_db", "input_disk_pm_deg",
               "output_disk_gm_db", "output_disk_pm_deg"),
}

#: The physical data a fingerprint covers (:func:`fingerprint`): everything but the names,
#: the description and the gains.
FINGERPRINT_FIELDS = ("mass", "inertia", "drag", "mixer", "arm_length", "rotor_positions",
                      "rotor_directions", "k_eta", "k_m", "k_d", "k_z", "k_h", "k_flap",
                      "tau_m", "speed_min", "speed_max")
#: The values a ``[tuning]`` record repeats readably (``tuned_for``), to name what changed.
TUNED_FOR_FIELDS = ("mass", "inertia", "k_eta", "k_m", "k_d", "k_z", "tau_m", "speed_max")

#: Plausible ranges (inclusive) of the physical data: a multirotor from a 1 g micro drone
#: to a 1 t cargo vehicle. A value outside is a typo or a unit error, refused with its range.
RANGES: dict[str, tuple[float, float]] = {
    "mass": (1e-3, 1e3),              # kg
    "inertia": (1e-9, 1e3),           # kg m^2, each principal moment
    "drag": (0.0, 10.0),              # N/(m/s)^2
    "arm_length": (1e-3, 10.0),       # m
    "k_eta": (1e-12, 1e-1),           # N/(rad/s)^2
    "k_m": (0.0, 1e-2),               # N m/(rad/s)^2
    "k_d": (0.0, 1.0),                # kg/rad
    "k_z": (0.0, 1.0),                # kg/rad
    "k_h": (0.0, 1.0),                # kg/m
    "k_flap": (0.0, 1.0),             # kg m/rad
    "tau_m": (0.0, 1.0),              # s (0: ideal actuators)
    "speed_max": (1.0, 1e5),          # rad/s, when finite
}
#: Largest magnitude of a vector component of a state (m, m/s, rad/s), in scenario files and
#: FMU start values alike: beyond it a float64 state cannot resolve the motion (the ulp of
#: 1e300 is 1e284).
VEC_MAX = 1e6
#: Smallest accepted ratio of the rotors' maximum total thrust to the weight (g = 9.81).
MIN_THRUST_TO_WEIGHT = 1.0
#: Largest plausible ratio of maximum total thrust to weight: racing quadrotors reach about
#: 10-15 (the Hummingbird preset: 10.2); above 20 a thrust limit is a typo or a unit error,
#: for a vehicle's rotors and for a thrust clamp (``thrust_max``, ``thrust_limits``) alike.
MAX_THRUST_TO_WEIGHT = 20.0


def _data_dir():
    return resources.files("mrpquad_ctrl").joinpath("vehicle_data")


def list_vehicles() -> tuple[str, ...]:
    """Names of the shipped presets (``vehicle_data/*.toml``), sorted.

    Returns
    -------
    tuple of str
        E.g. ``("ardrone2", "crazyflie", "hummingbird", "paper")``.
    """
    return tuple(sorted(p.name[:-5] for p in _data_dir().iterdir() if p.name.endswith(".toml")))


def _real(where: str, value, *, lower: float | None = None, strict: bool = False,
          finite: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where} must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (finite and not math.isfinite(v)):
        raise ParameterError(f"{where} must be finite, got {value!r}")
    if lower is not None and (v < lower or (strict and v == lower)):
        raise ParameterError(f"{where} must be {'>' if strict else '>='} {lower}, got {v}")
    return v


def _in_range(where: str, key: str, v: float, unit: str = "") -> float:
    lo, hi = RANGES[key]
    if not lo <= v <= hi:
        u = f" {unit}" if unit else ""
        raise ParameterError(f"{where} = {v:g}{u} is outside the plausible range "
                             f"[{lo:g}, {hi:g}]{u}")
    return v


def _check_keys(data: dict, source: str) -> None:
    for table, allowed in SCHEMA.items():
        t = data if table is None else data.get(table)
        if not isinstance(t, dict):
            continue
        unknown = sorted(set(t) - set(allowed))
        if unknown:
            where = f"{source}" if table is None else f"{source} [{table}]"
            raise ParameterError(f"{where} has unknown keys {', '.join(map(repr, unknown))}; "
                                 f"allowed: {', '.join(allowed)}")


def _matrix(where: str, value, shape: tuple[int, int]) -> tuple[tuple[float, ...], ...]:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{where} must be a {shape[0]}x{shape[1]} array of numbers") from None
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ParameterError(f"{where} must be a finite {shape[0]}x{shape[1]} array, "
                             f"got {value!r}")
    return tuple(tuple(float(c) for c in row) for row in a)


@dataclass(frozen=True)
class Vehicle:
    """One vehicle preset (see the module docs for the file layout and units).

    Attributes
    ----------
    name, description : str
    mass : float
        kg.
    inertia : 3x3 tuple
        kg m^2, body frame, symmetric positive definite.
    drag : 3-tuple
        Parasitic drag coefficients c_Dx, c_Dy, c_Dz (N/(m/s)^2), body axes.
    mixer : {"x", "+"}
        Rotors on the diagonals or on the body axes.
    arm_length : float
        m, centre to each rotor axis.
    rotor_positions : 4x3 tuple
        m, body frame.
    rotor_directions : 4-tuple of +1/-1
        Sign of each rotor's yaw moment.
    k_eta, k_m, k_d, k_z, k_h, k_flap : float
        Thrust, yaw-moment, rotor drag, induced inflow, translational lift and flapping
        coefficients (units in the module docs).
    tau_m : float
        Motor time constant (s), 0 for ideal actuators.
    speed_min, speed_max : float
        Rotor speed limits (rad/s), possibly infinite (ideal actuators).
    controller : dict
        The gains of the file's ``[controller]`` table (:data:`CONTROLLER_KEYS`); read them
        through :meth:`stored_gains`, which checks the tuning record.
    source : str
        The file it was read from.
    tuning : dict
        The file's ``[tuning]`` record (empty: the gains, if any, were set by hand).
    mixer_priority : {"thrust", "attitude"}
        What the vehicle's mixer keeps first when the rotors saturate (:data:`MIXER_PRIORITIES`,
        ``[rotors] mixer_priority``, default ``"thrust"``); the realistic plant's mixer.
    """

    name: str
    description: str
    mass: float
    inertia: tuple
    drag: tuple
    mixer: str
    arm_length: float
    rotor_positions: tuple
    rotor_directions: tuple
    k_eta: float
    k_m: float
    k_d: float
    k_z: float
    k_h: float
    k_flap: float
    tau_m: float
    speed_min: float
    speed_max: float
    controller: dict = field(default_factory=dict, compare=False)
    source: str = ""
    tuning: dict = field(default_factory=dict, compare=False)
    mixer_priority: str = "thrust"

    @property
    def inertia_matrix(self) -> np.ndarray:
        """The inertia as a (3, 3) array (kg m^2)."""
        return np.array(self.inertia)

    @property
    def max_thrust(self) -> float:
        """Total thrust of the rotors at full speed, ``n k_eta speed_max^2`` (N; inf for
        ideal actuators)."""
        return len(self.rotor_positions) * self.k_eta * self.speed_max ** 2

    @property
    def hover_speed(self) -> float:
        """Rotor speed (rad/s) at which the four rotors carry the weight (g = 9.81)."""
        return math.sqrt(self.mass * 9.81 / (len(self.rotor_positions) * self.k_eta))

    @property
    def drag_feedforward(self) -> dict:
        """The law's drag feed-forward coefficients (D12) from this vehicle's drag model.

        RotorPy's H-force summed over the rotors at hover speed, ``sum_i w_i diag(k_d, k_d,
        k_z) v_B ~ n w_hover diag(k_d, k_d, k_z) v_B``, per unit mass; the parasitic drag
        ``|v_B| diag(c_D) v_B`` per unit mass.

        Returns
        -------
        dict
            ``drag_lin`` (1/s) and ``drag_quad`` (1/m), 3 body-axis values each.
        """
        n_w = len(self.rotor_positions) * self.hover_speed / self.mass
        return {"drag_lin": (n_w * self.k_d, n_w * self.k_d, n_w * self.k_z),
                "drag_quad": tuple(float(c) / self.mass for c in self.drag)}

    def stored_gains(self) -> dict:
        """The ``[controller]`` gains that apply to this vehicle's physical data.

        Returns
        -------
        dict
            ``controller`` when there is no tuning record or its fingerprint matches
            :func:`fingerprint` of this vehicle; else ``{}`` (the caller derives the gains
            from the tuning rule), with a :class:`~mrpquad_ctrl.errors.StaleGainsWarning`
            naming the values that changed.
        """
        if not self.tuning or not self.controller:
            return dict(self.controller)
        now = fingerprint(self)
        if self.tuning.get("fingerprint") == now:
            return dict(self.controller)
        was = self.tuning.get("tuned_for", {})
        cur = tuned_for(self)
        changed = [f"{k} {was[k]!r} -> {cur[k]!r}" for k in cur
                   if k in was and was[k] != cur[k]]
        what = "; ".join(changed) if changed else "a value not listed in tuned_for"
        warnings.warn(
            f"{self.source or self.name}: the stored [controller] gains were tuned for other "
            f"vehicle parameters (fingerprint {self.tuning.get('fingerprint')}, now {now}; "
            f"changed: {what}); not using them: gains re-derived from the tuning rule. "
            f"Re-run `mrpquad tune --vehicle FILE --write-vehicle FILE` to tune for the new "
            f"parameters", StaleGainsWarning, stacklevel=3)
        return {}

    @property
    def thrust_to_weight(self) -> float:
        """Maximum total thrust over weight (inf for ideal actuators)."""
        return self.max_thrust / (self.mass * 9.81)


def _plain(x):
    if isinstance(x, tuple):
        return [_plain(a) for a in x]
    return x


def _values(vehicle: Vehicle, fields: tuple[str, ...]) -> dict:
    return {k: _plain(getattr(vehicle, k)) for k in fields}


def tuned_for(vehicle: Vehicle) -> dict:
    """The readable summary of a tuning record (:data:`TUNED_FOR_FIELDS`).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.

    Returns
    -------
    dict
        Field -> value (the inertia as nested lists), TOML-writable.
    """
    return _values(vehicle, TUNED_FOR_FIELDS)


def fingerprint(vehicle: Vehicle) -> str:
    """A short hash of a vehicle's physical data (:data:`FINGERPRINT_FIELDS`).

    Two vehicles have the same fingerprint exactly when all those values are equal (as
    floats): the name, description, file and gains do not enter.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.

    Returns
    -------
    str
        ``"sha256:"`` and the first 16 hex digits of the SHA-256 of the values' JSON.
    """
    text = json.dumps(_values(vehicle, FINGERPRINT_FIELDS), sort_keys=True, allow_nan=True)
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _tuning_record(t, source: str) -> dict:
    if t is None:
        return {}
    where = f"{source} [tuning]"
    if not isinstance(t, dict):
        raise ParameterError(f"{where} must be a table")
    for key in ("command", "fingerprint"):
        if not isinstance(t.get(key), str) or not t[key]:
            raise ParameterError(f"{where} lacks {key!r} (a non-empty string): a tuning "
                                 f"record without it cannot tell whether the gains fit")
    if "tuned_for" in t and not isinstance(t["tuned_for"], dict):
        raise ParameterError(f"{where} tuned_for must be a table")
    return dict(t)


def _parse(data: dict, source: str) -> Vehicle:
    def table(key: str) -> dict:
        t = data.get(key)
        if not isinstance(t, dict):
            raise ParameterError(f"{source}: missing table [{key}]")
        return t

    def need(t: dict, tname: str, key: str):
        if key not in t:
            raise ParameterError(f"{source}: [{tname}] lacks {key!r}")
        return t[key]

    body, rot, ctl = table("body"), table("rotors"), table("controller")
    _check_keys(data, source)
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ParameterError(f"{source}: 'name' must be a non-empty string")
    where = f"{source} [body]"
    mass = _real(f"{where} mass", need(body, "body", "mass"), lower=0.0, strict=True)
    _in_range(f"{where} mass", "mass", mass, "kg")
    inertia = _matrix(f"{where} inertia", need(body, "body", "inertia"), (3, 3))
    J = np.array(inertia)
    if not np.allclose(J, J.T, rtol=0.0, atol=1e-12 * np.abs(J).max()) \
            or np.linalg.eigvalsh(J).min() <= 0.0:
        raise ParameterError(f"{where} inertia must be symmetric positive definite, got {J}")
    for ev in np.linalg.eigvalsh(J):
        _in_range(f"{where} inertia (principal moment)", "inertia", float(ev), "kg m^2")
    drag_in = need(body, "body", "drag")
    if not isinstance(drag_in, list):
        raise ParameterError(f"{where} drag must be a list of 3 numbers, got {drag_in!r}")
    drag = tuple(_in_range(f"{where} drag", "drag", _real(f"{where} drag", c, lower=0.0),
                           "N/(m/s)^2") for c in drag_in)
    if len(drag) != 3:
        raise ParameterError(f"{where} drag must have 3 entries (c_Dx, c_Dy, c_Dz)")
    where = f"{source} [rotors]"
    sc = {k: _real(f"{where} {k}", need(rot, "rotors", k), lower=0.0) for k in _ROTOR_SCALARS}
    for k in ("arm_length", "k_eta"):
        if sc[k] <= 0.0:
            raise ParameterError(f"{where} {k} must be > 0, got {sc[k]}")
    for k in _ROTOR_SCALARS:
        _in_range(f"{where} {k}", k, sc[k])
    mixer = need(rot, "rotors", "mixer")
    if mixer not in MIXERS:
        raise ParameterError(f"{where} mixer must be one of {MIXERS}, got {mixer!r}")
    prio = rot.get("mixer_priority", "thrust")
    if isinstance(prio, bool) or prio not in MIXER_PRIORITIES:
        raise ParameterError(f"{where} mixer_priority must be one of {MIXER_PRIORITIES} "
                             f"(thrust kept first, or roll/pitch torque first), got {prio!r}")
    pos = _matrix(f"{where} positions", need(rot, "rotors", "positions"), (4, 3))
    P = np.array(pos)
    if not np.allclose(np.hypot(P[:, 0], P[:, 1]), sc["arm_length"], rtol=1e-6):
        raise ParameterError(f"{where} positions must lie at arm_length = {sc['arm_length']} "
                             f"from the centre, got {P}")
    on_axes = np.isclose(np.abs(P[:, 0]) * np.abs(P[:, 1]), 0.0, atol=1e-9 * sc["arm_length"])
    diag = np.isclose(np.abs(P[:, 0]), np.abs(P[:, 1]), rtol=1e-6)
    if not np.all(diag if mixer == "x" else on_axes):
        raise ParameterError(f"{where} positions do not match the {mixer!r} layout: {P}")
    dirs = need(rot, "rotors", "directions")
    if (not isinstance(dirs, list) or len(dirs) != 4 or any(d not in (1, -1) for d in dirs)
            or sum(dirs) != 0 or any(isinstance(d, bool) for d in dirs)):
        raise ParameterError(f"{where} directions must be four +1/-1 summing to 0, got {dirs!r}")
    lo = _real(f"{where} speed_min", need(rot, "rotors", "speed_min"), finite=False)
    hi = _real(f"{where} speed_max", need(rot, "rotors", "speed_max"), finite=False)
    if not lo < hi or hi <= 0.0:
        raise ParameterError(f"{where} needs speed_min < speed_max, speed_max > 0; "
                             f"got {lo}, {hi}")
    if math.isfinite(hi):
        _in_range(f"{where} speed_max", "speed_max", hi, "rad/s")
        tw = 4 * sc["k_eta"] * hi ** 2 / (mass * 9.81)
        if tw < MIN_THRUST_TO_WEIGHT:
            raise ParameterError(
                f"{where}: thrust-to-weight 4 k_eta speed_max^2 / (m g) = {tw:.3g} is below "
                f"{MIN_THRUST_TO_WEIGHT:g} (k_eta = {sc['k_eta']:g}, speed_max = {hi:g} rad/s, "
                f"mass = {mass:g} kg): the rotors cannot carry the vehicle")
        if tw > MAX_THRUST_TO_WEIGHT:
            raise ParameterError(
                f"{where}: thrust-to-weight 4 k_eta speed_max^2 / (m g) = {tw:.3g} is above "
                f"the plausible {MAX_THRUST_TO_WEIGHT:g} (k_eta = {sc['k_eta']:g}, speed_max = "
                f"{hi:g} rad/s, mass = {mass:g} kg): a typo or a unit error?")
    unknown = sorted(set(ctl) - set(CONTROLLER_KEYS))
    if unknown:
        raise ParameterError(f"{source} [controller] has unknown keys {unknown}; "
                             f"allowed {CONTROLLER_KEYS}")
    gains = {k: _real(f"{source} [controller] {k}", v, lower=0.0,
                      strict=k not in _MAY_BE_ZERO)
             for k, v in ctl.items()}
    return Vehicle(name=name, description=str(data.get("description", "")), mass=mass,
                   inertia=inertia, drag=drag, mixer=mixer, rotor_positions=pos,
                   rotor_directions=tuple(int(d) for d in dirs), speed_min=lo, speed_max=hi,
                   controller=gains, source=source,
                   tuning=_tuning_record(data.get("tuning"), source), mixer_priority=prio,
                   **sc)


def load_vehicle(name: str | Path | Vehicle) -> Vehicle:
    """Read a preset by name (:func:`list_vehicles`) or a TOML file of the same layout.

    Parameters
    ----------
    name : str, Path or Vehicle
        A preset name, or a path ending in ``.toml`` (a :class:`Vehicle` is returned as it
        is).

    Returns
    -------
    Vehicle
        The validated vehicle data (SI units).

    Raises
    ------
    ParameterError
        Unknown name (the message lists the presets), a file that is not valid TOML, or a
        value that is missing or out of range (the message names the file, table and key).
    """
    if isinstance(name, Vehicle):
        return name
    if not isinstance(name, (str, Path)):
        raise ParameterTypeError(f"expected a preset name (str), the path of a .toml file or "
                                 f"a Vehicle, got {type(name).__name__}")
    if isinstance(name, Path) or (isinstance(name, str) and name.endswith(".toml")):
        path = Path(name)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ParameterError(f"cannot read vehicle file {path}: {exc}") from None
        except UnicodeDecodeError as exc:
            raise ParameterError(f"vehicle file {path} is not UTF-8 text (byte "
                                 f"{exc.object[exc.start]:#04x} at offset {exc.start}); TOML "
                                 f"files must be UTF-8") from None
        source = str(path)
    else:
        presets = list_vehicles()
        if name not in presets:
            raise ParameterError(f"unknown vehicle {name!r}; presets: {', '.join(presets)} "
                                 f"(or the path of a .toml file)")
        text = _data_dir().joinpath(f"{name}.toml").read_text(encoding="utf-8")
        source = f"vehicle_data/{name}.toml"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source} is not valid TOML: {exc}") from None
    return _parse(data, source)
