"""The schema of a scenario library file, checked field by field.

The packaged library (``mrpquad_ctrl/scenario_library.toml``) and a user's file
(``mrpquad compare --scenario-file FILE.toml``, ``get_scenario(name, library=FILE)``) are
checked alike by :func:`validate_library`: every table, key and value, before any scenario
is built. An error names the file, the scenario, the field (``global.initial.rate_max``)
and what is allowed, e.g. ``scenario file my.toml: [spin.initial] rate_max must be a number
>= 0 (rad/s), got -1``. The schema is documented in docs/guide/scenarios.md and in the
library file's header.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable

from .errors import ScenarioError
from .vehicles import MIXER_PRIORITIES, VEC_MAX

__all__ = ["ATTITUDES", "CONTROLLER_KEYS", "INITIAL_KEYS", "SCENARIO_KEYS", "has_rotor_model", "validate_library"]

#: Attitude kinds of ``[<name>.initial] attitude``.
ATTITUDES = ("paper", "level", "uniform", "axis_angle")

_Check = Callable[[str, object], None]


class _Bad(Exception):
    """A value outside the schema: ``allowed`` says what would be accepted."""

    def __init__(self, allowed: str) -> None:
        super().__init__(allowed)
        self.allowed = allowed


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _num(lo: float | None = None, hi: float | None = None, *, strict_lo: bool = False,
         unit: str = "") -> _Check:
    """A finite number in a range."""
    rng = []
    if lo is not None:
        rng.append(f"{'>' if strict_lo else '>='} {lo:g}")
    if hi is not None:
        rng.append(f"<= {hi:g}")
    text = "a number" + (" " + " and ".join(rng) if rng else "") + (f" ({unit})" if unit else "")

    def check(_key: str, v) -> None:
        if not _number(v):
            raise _Bad(text)
        if lo is not None and (v <= lo if strict_lo else v < lo):
            raise _Bad(text)
        if hi is not None and v > hi:
            raise _Bad(text)
    check.allowed = text  # type: ignore[attr-defined]
    return check


def _text(_key: str, v) -> None:
    if not isinstance(v, str) or not v.strip():
        raise _Bad("a non-empty string")




def _vec3(v) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(_number(c) and abs(c) <= VEC_MAX
                                                       for c in v)


def _vec_or(word: str, unit: str) -> _Check:
    def check(_key: str, v) -> None:
        if v != word and not _vec3(v):
            raise _Bad(f'"{word}" or a list of 3 numbers [x, y, z] ({unit}), each within '
                       f'+-{VEC_MAX:g}')
    return check


def _axis(_key: str, v) -> None:
    if v == "horizontal_random":
        return
    if not _vec3(v) or math.hypot(*v) == 0.0:
        raise _Bad('"horizontal_random" or a non-zero list of 3 numbers [x, y, z]')


def _angle(_key: str, v) -> None:
    text = ("a number in [0, 360] (deg) or a range [lo, hi] with 0 <= lo <= hi <= 360 "
            "(drawn uniformly per run)")
    if _number(v):
        if not 0.0 <= v <= 360.0:
            raise _Bad(text)
        return
    if not (isinstance(v, list) and len(v) == 2 and all(_number(c) for c in v)
            and 0.0 <= v[0] <= v[1] <= 360.0):
        raise _Bad(text)


def _one_of(*choices) -> _Check:
    text = "one of " + ", ".join(repr(c) for c in choices)

    def check(_key: str, v) -> None:
        if isinstance(v, bool) or v not in choices:
            raise _Bad(text)
    return check


def _noise(_key: str, v) -> None:
    if not (isinstance(v, list) and len(v) == 4 and all(_number(c) and c >= 0 for c in v)):
        raise _Bad("a list of 4 numbers >= 0: the [p (m), v (m/s), q, w (rad/s)] standard "
                   "deviations")


def _trajectory(_key: str, v) -> None:
    from .trajectory import TRAJECTORIES

    if v not in TRAJECTORIES:
        raise _Bad("one of " + ", ".join(repr(n) for n in TRAJECTORIES))


def has_rotor_model(v) -> bool:
    """A finite rotor speed limit and a rotor lag: what the realistic plant is built from.

    Parameters
    ----------
    v : mrpquad_ctrl.vehicles.Vehicle
        A loaded vehicle.

    Returns
    -------
    bool
    """
    return math.isfinite(v.speed_max) and v.tau_m > 0.0


def _rotor_presets() -> list[str]:
    from .vehicles import list_vehicles, load_vehicle

    return [n for n in list_vehicles() if has_rotor_model(load_vehicle(n))]


def _plant(_key: str, v) -> None:
    presets = _rotor_presets()
    text = '"rigid" or "realistic:<vehicle>" with <vehicle> one of ' + ", ".join(presets)
    if v == "rigid":
        return
    if not (isinstance(v, str) and v.startswith("realistic:")
            and v.split(":", 1)[1] in presets):
        raise _Bad(text)


def _thrust_max(_key: str, v) -> None:
    presets = _rotor_presets()
    text = ("a number > 0 (N) or a vehicle preset whose rotors give it (4 k_eta speed_max^2): "
            + ", ".join(presets))
    if _number(v):
        if v <= 0:
            raise _Bad(text)
        from .params import ControllerParams
        from .vehicles import MAX_THRUST_TO_WEIGHT

        weight = ControllerParams().m * ControllerParams().g
        if v < weight:
            raise _Bad(f"a number >= the rigid body's weight m g = {weight:.4g} N "
                       f"(thrust-to-weight >= 1), or a vehicle preset: " + ", ".join(presets))
        if v > MAX_THRUST_TO_WEIGHT * weight:
            raise _Bad(f"a number in [{weight:.4g}, {MAX_THRUST_TO_WEIGHT * weight:.4g}] N "
                       f"(thrust-to-weight of the rigid body, m g = {weight:.4g} N, from 1 to "
                       f"the plausible {MAX_THRUST_TO_WEIGHT:g}), or a vehicle preset: "
                       + ", ".join(presets))
        return
    if v not in presets:
        raise _Bad(text)
    from .params import ControllerParams
    from .vehicles import load_vehicle

    weight = ControllerParams().m * ControllerParams().g
    t_max = load_vehicle(v).max_thrust
    if t_max < weight:
        others = [p for p in presets if load_vehicle(p).max_thrust >= weight]
        raise _Bad(f"a preset whose rotors carry the rigid body (m g = {weight:.4g} N); "
                   f"{v!r} gives {t_max:.4g} N, below its weight: "
                   + (", ".join(others) or "none") + ", or a number (N)")


#: Keys of a scenario table: checker and whether the key is required.
SCENARIO_KEYS: dict[str, tuple[_Check | None, bool]] = {
    "description": (_text, True),
    "initial_description": (_text, False),
    "trajectory": (_trajectory, True),
    "trajectory_args": (None, False),  # a table, checked against the trajectory's arguments
    "accel_fraction": (_num(0.0, 1.0, strict_lo=True), False),
    "t_final": (_num(0.0, 1e5, strict_lo=True, unit="s"), True),
    "plant": (_plant, False),
    "initial": (None, False),  # a table, INITIAL_KEYS
    "noise_std": (_noise, False),
    "thrust_max": (_thrust_max, False),
    "mixer_priority": (_one_of(*MIXER_PRIORITIES), False),
    "controller": (None, False),  # a table, CONTROLLER_KEYS
}

#: Keys of a ``[<name>.controller]`` table: the gains and saturation levels of
#: :class:`~mrpquad_ctrl.params.ControllerParams` that a scenario may set (applied over the
#: scenario's own: the paper's on the rigid plant, the preset's recommended ones on a realistic
#: plant). The vehicle model (``m``, ``J``, ``g``) comes from the plant, not from the scenario.
CONTROLLER_KEYS: tuple[str, ...] = (
    "k_p", "k_v", "k_omega", "k_theta", "k_b", "M_p", "M_v", "delta", "yaw_rate", "jump_rule",
    "k_q", "k_i", "M_i", "k_iw", "M_iw", "drag_lin", "drag_quad", "tau_c", "c_v",
    "xy_scale", "z_up_scale")

#: Keys of a ``[<name>.initial]`` table.
INITIAL_KEYS: dict[str, _Check] = {
    "position": _vec_or("reference", "m"),
    "position_std": _num(0.0, 1e3, unit="m"),
    "velocity": _vec_or("reference", "m/s"),
    "velocity_max": _num(0.0, 1e3, unit="m/s"),
    "attitude": _one_of(*ATTITUDES),
    "yaw_deg": _num(-360.0, 360.0, unit="deg"),
    "angle_deg": _angle,
    "axis": _axis,
    "rate": _vec_or("outward", "rad/s"),
    "rate_norm": _num(0.0, 1e3, unit="rad/s"),
    "rate_max": _num(0.0, 1e3, unit="rad/s"),
    "mrp_set": _one_of(1, -1),
}


def _shown(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _unknown(where: str, key: str, allowed) -> ScenarioError:
    return ScenarioError(f"{where}: unknown key {key!r}; allowed keys: {', '.join(allowed)}")


def _trajectory_args(where: str, name: str, traj: str, args) -> None:
    from .trajectory import TRAJECTORIES

    if not isinstance(args, dict):
        raise ScenarioError(f"{where}: [{name}.trajectory_args] must be a table, got "
                            f"{_shown(args)}")
    cls = TRAJECTORIES.get(traj)
    if cls is None:
        return
    params = inspect.signature(cls.__init__).parameters
    allowed = [p for p in params if p not in ("self", "M_p", "M_v", "g")
               and params[p].kind in (params[p].KEYWORD_ONLY, params[p].POSITIONAL_OR_KEYWORD)]
    for k in args:
        if k not in allowed:
            raise ScenarioError(f"{where}: [{name}.trajectory_args] unknown key {k!r} for the "
                                f"{traj!r} trajectory; allowed keys: {', '.join(allowed)}")


def _initial(where: str, name: str, spec) -> None:
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where}: [{name}.initial] must be a table, got {_shown(spec)}")
    for k, v in spec.items():
        check = INITIAL_KEYS.get(k)
        if check is None:
            raise _unknown(f"{where}: [{name}.initial]", k, INITIAL_KEYS)
        try:
            check(k, v)
        except _Bad as bad:
            raise ScenarioError(f"{where}: [{name}.initial] {k} must be {bad.allowed}, got "
                                f"{_shown(v)}") from None
    att = spec.get("attitude", "level")
    if att == "axis_angle" and "angle_deg" not in spec:
        raise ScenarioError(f"{where}: [{name}.initial] attitude = \"axis_angle\" needs "
                            f"angle_deg (a number in [0, 360] or a range [lo, hi])")
    for k in ("angle_deg", "axis"):
        if k in spec and att != "axis_angle":
            raise ScenarioError(f"{where}: [{name}.initial] {k} applies to attitude = "
                                f"\"axis_angle\" only (attitude is {att!r})")
    if "yaw_deg" in spec and att != "level":
        raise ScenarioError(f"{where}: [{name}.initial] yaw_deg applies to attitude = "
                            f"\"level\" only (attitude is {att!r})")
    if spec.get("rate") == "outward":
        if att != "axis_angle" or "rate_norm" not in spec:
            raise ScenarioError(f"{where}: [{name}.initial] rate = \"outward\" needs "
                                f"attitude = \"axis_angle\" and rate_norm (rad/s)")
    elif "rate_norm" in spec:
        raise ScenarioError(f"{where}: [{name}.initial] rate_norm applies to rate = "
                            f"\"outward\" only")


def _controller(where: str, name: str, spec) -> None:
    """``[<name>.controller]``: known keys, values a valid ControllerParams accepts."""
    from .errors import ParameterError
    from .params import ControllerParams

    if not isinstance(spec, dict):
        raise ScenarioError(f"{where}: [{name}] controller must be a table of "
                            f"{', '.join(CONTROLLER_KEYS)}, got {_shown(spec)}")
    for k in spec:
        if k not in CONTROLLER_KEYS:
            raise _unknown(f"{where}: [{name}.controller]", k, CONTROLLER_KEYS)
    try:
        ControllerParams().replace(**spec)
    except (ParameterError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: [{name}.controller] {exc}") from None


def _scenario(where: str, name: str, e: dict) -> None:
    for k in e:
        if k not in SCENARIO_KEYS:
            raise _unknown(f"{where}: [{name}]", k, SCENARIO_KEYS)
    for k, (check, required) in SCENARIO_KEYS.items():
        if k not in e:
            if required:
                raise ScenarioError(f"{where}: [{name}] misses the required key {k!r} "
                                    f"(required: {', '.join(_required())})")
            continue
        if check is None:
            continue
        try:
            check(k, e[k])
        except _Bad as bad:
            raise ScenarioError(f"{where}: [{name}] {k} must be {bad.allowed}, got "
                                f"{_shown(e[k])}") from None
    if "trajectory_args" in e:
        _trajectory_args(where, name, e["trajectory"], e["trajectory_args"])
    if "initial" in e:
        _initial(where, name, e["initial"])
    if "controller" in e:
        _controller(where, name, e["controller"])
    if "accel_fraction" in e and e["trajectory"] != "paper":
        raise ScenarioError(f"{where}: [{name}] accel_fraction applies to trajectory = "
                            f"\"paper\" only (trajectory is {e['trajectory']!r})")
    if "thrust_max" in e and e.get("plant", "rigid") != "rigid":
        raise ScenarioError(f"{where}: [{name}] thrust_max applies to plant = \"rigid\" only: "
                            f"the realistic plant {e['plant']!r} limits its rotors itself")
    if "mixer_priority" in e and not e.get("plant", "rigid").startswith("realistic:"):
        raise ScenarioError(f"{where}: [{name}] mixer_priority applies to a realistic plant "
                            f"only (plant = \"realistic:<vehicle>\"): the rigid body has no "
                            f"rotors to mix")
    if "noise_std" in e and e.get("plant", "rigid") != "rigid":
        raise ScenarioError(f"{where}: [{name}] noise_std applies to plant = \"rigid\" only "
                            f"(the realistic plant has its own sensor noise model)")


def _required() -> list[str]:
    return [k for k, (_, req) in SCENARIO_KEYS.items() if req]


def validate_library(table: dict, source: str) -> None:
    """Check a parsed library file against the schema.

    Parameters
    ----------
    table : dict
        The parsed TOML file: one table per scenario.
    source : str
        How to name the file in messages.

    Raises
    ------
    ScenarioError
        At the first field outside the schema, naming the scenario, the field and the
        allowed values; or if the file holds no scenario table.
    """
    where = f"scenario file {source}"
    if not table:
        raise ScenarioError(f"{where} holds no scenario: give at least one table [name] with "
                            f"the keys {', '.join(_required())}")
    for name, e in table.items():
        if not isinstance(e, dict):
            raise ScenarioError(f"{where}: top-level key {name!r} must be a scenario table "
                                f"[{name}], got {_shown(e)}")
        _scenario(where, name, e)
