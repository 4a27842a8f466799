"""The scenarios: one library, read by every command (``simulate``, ``compare``, ``sweep``,
``cosim``) and every campaign.

A scenario is a reference, controller parameters, a horizon, a plant and a *distribution* of
initial states, written as data in ``mrpquad_ctrl/scenario_library.toml`` (its header
documents every field; ``mrpquad compare --list`` or ``mrpquad simulate --list`` prints the
library). :func:`get_scenario` resolves a name to a :class:`Scenario`;
:meth:`Scenario.draw` draws one run's initial state (and measurement-noise key) from a
``numpy.random.SeedSequence`` child, so a campaign run depends only on its own child -- never
on how runs are chunked. A single run (``mrpquad simulate``, :attr:`Scenario.x0`) flies run 0
of seed 0 -- the start ``mrpquad compare --seed 0`` flies; for the deterministic scenarios
(``paper``, ``hover``, ``figure8`` ...) that is simply the scenario's start.

``paper``
    Section VI of the paper: the trajectory of eqs (45)-(46), the paper's gains and model,
    60 s. The paper gives only the initial yaw (3 pi/2); the initial position, velocity,
    tilt and rates are not stated, so :data:`PAPER_INITIAL_STATE` chooses the vehicle at rest
    at the origin, level, with yaw 3 pi/2 (the reference starts at (2, 0, 0.5) with yaw 0, so
    the initial position error is sqrt(4.25) = 2.06 m and the yaw error 3 pi/2, i.e. pi/2
    the short way).
``hover``
    Hover at (0, 0, 1) with reference yaw 0, starting at rest at (1, -1, 0.5), level, with
    yaw pi/2; 20 s.
``figure8``
    The default :class:`~mrpquad_ctrl.trajectory.FigureEight` (1.5 m x 1 m at 1.5 m altitude,
    12 s period, yaw oscillating +-0.5 rad), starting at rest at the origin, level, yaw 0;
    36 s (three laps).

and the recovery and campaign cases (``upside_down``, ``beyond_180``, ``tumbling``,
``aggressive``, ``noisy``, ``global``, ``realistic_<vehicle>``) described in the file.

Every scenario's trajectory is built with the controller's ``M_p, M_v, g`` so Assumption 1 is
checked for the gains it is flown with. A library of one's own (same schema) is read with
``get_scenario(name, library=path)``.

A scenario can be flown on another vehicle and plant (:class:`PlantChoice`): the rigid body of
eq (6) with a preset's mass and inertia (``"ideal"``), or the realistic plant of
:func:`mrpquad_models.realistic.realistic_iosys` (rotor lag and limits, mixer, drag, seeded
sensor noise) built from the preset's rotor data (``"realistic"``); the controller then takes
the preset's ``m, J`` and either the paper's gains or the preset's recommended ones
(:func:`vehicle_gains`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import AssumptionViolation, ParameterError, ScenarioError
from .params import ControllerParams
from .scenario_schema import has_rotor_model as _has_rotor_model
from .scenario_schema import validate_library
from .signals import N_STATE
from .simulate import initial_state
from .trajectory import Trajectory, check_accel_bound, make_trajectory
from .vehicles import MIXER_PRIORITIES, list_vehicles, load_vehicle

__all__ = [
    "GAIN_SETS",
    "PAPER_INITIAL_STATE",
    "PAPER_INITIAL_STATE_DESCRIPTION",
    "PLANT_KINDS",
    "SCENARIOS",
    "PlantChoice",
    "Scenario",
    "draw_initial_states",
    "figure8_scenario",
    "get_scenario",
    "hover_scenario",
    "paper_scenario",
    "scenario_names",
    "thrust_limits",
    "vehicle_gains",
]


def _frozen(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    x.setflags(write=False)
    return x


#: Initial plant state of the paper scenario (``p, v, q, w``): at rest at the origin, level,
#: yaw 3 pi/2 -- q = (cos(3 pi/4), 0, 0, sin(3 pi/4)). Section VI states only the yaw; the
#: rest is our choice. Read-only.
PAPER_INITIAL_STATE: np.ndarray = _frozen(initial_state(yaw=1.5 * math.pi))
PAPER_INITIAL_STATE_DESCRIPTION = (
    "at rest at the origin, level, yaw 3π/2 (the paper gives only the initial yaw)")

_FILE = "scenario_library.toml"


@cache
def _table(library: str | None = None) -> dict:
    """The parsed library file (the packaged one, or the TOML file ``library``)."""
    try:
        if library is None:
            with resources.files("mrpquad_ctrl").joinpath(_FILE).open("rb") as f:
                table = tomllib.load(f)
        else:
            with open(library, "rb") as f:
                table = tomllib.load(f)
        validate_library(table, library or _FILE)
        return table
    except OSError as exc:
        raise ScenarioError(f"cannot read the scenario library {library}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario library {library or _FILE} is not valid TOML: "
                            f"{exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario file {library} is not UTF-8 text (byte "
                            f"{exc.object[exc.start]:#04x} at offset {exc.start}); TOML files "
                            f"must be UTF-8") from None


def _library_key(library) -> str | None:
    return None if library is None else str(Path(library))


def scenario_names(library: str | Path | None = None) -> tuple[str, ...]:
    """Scenario names of the library, in file order.

    Parameters
    ----------
    library : str or Path, optional
        A TOML file of the library's schema; default the packaged
        ``mrpquad_ctrl/scenario_library.toml``.

    Returns
    -------
    tuple of str
    """
    return tuple(_table(_library_key(library)))


@dataclass(frozen=True)
class Scenario:
    """A scenario of the library (see the library file's header for the fields).

    Attributes
    ----------
    name : str
        Library name.
    description : str
        One line describing the case.
    trajectory : Trajectory
        The reference, built with ``params``' ``M_p, M_v, g``.
    params : ControllerParams
        Gains and model it is flown with.
    t_final : float
        Horizon (s).
    plant : str
        ``"rigid"`` (eq 6; the compiled batch path of campaigns) or
        ``"realistic:<vehicle>"``.
    initial : dict
        The initial-state distribution (the ``[<name>.initial]`` table).
    noise_std : (13,) array or None
        Standard deviations of seeded measurement noise per state component.
    mrp_set : {None, +1, -1}
        Initial MRP set of the hybrid memory (``initial.mrp_set``); None: the shortest set.
    x0 : (13,) read-only array
        The start of a single run: run 0 of seed 0 of the distribution (:meth:`draw`).
    initial_state_description : str
        One sentence describing ``x0`` (recorded in run reports).
    noise_key : int
        The measurement-noise key of that single run (used where ``noise_std`` is set).
    thrust_limits : (0, T_max) or None
        The plant option of the rigid body: thrust applied clamped to ``[0, T_max]`` (N) for
        every controller (the ``thrust_max`` field: a number, or a preset's rotor total
        ``4 k_eta speed_max^2``); None: applied as commanded.
    mixer_priority : {"thrust", "attitude"} or None
        The realistic plant's mixer priority (the ``mixer_priority`` field); None: the
        vehicle file's (``[rotors] mixer_priority``, default ``"thrust"``).
    """

    name: str
    description: str
    trajectory: Trajectory
    params: ControllerParams
    t_final: float
    plant: str
    initial: dict = field(repr=False)
    noise_std: np.ndarray | None = None
    mrp_set: int | None = None
    x0: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    initial_state_description: str = ""
    noise_key: int = field(default=0, repr=False)
    thrust_limits: tuple[float, float] | None = None
    mixer_priority: str | None = None

    def __post_init__(self) -> None:
        if self.x0 is None:
            x0, key = self.draw(_SINGLE_RUN)
            object.__setattr__(self, "x0", _frozen(x0))
            object.__setattr__(self, "noise_key", int(key))
        if not self.initial_state_description:
            object.__setattr__(self, "initial_state_description",
                               _describe(self.initial))

    @property
    def vehicle(self) -> str | None:
        """The vehicle of a realistic plant, else None."""
        return self.plant.split(":", 1)[1] if self.plant.startswith("realistic:") else None

    @property
    def rotorcraft_params(self):
        """:class:`mrpquad_models.realistic.RotorcraftParams` of a realistic plant (with the
        scenario's ``mixer_priority`` over the vehicle's), else None."""
        if self.vehicle is None:
            return None
        return PlantChoice("realistic", self.vehicle,
                           mixer_priority=self.mixer_priority).rotorcraft_params

    def draw(self, seed: np.random.SeedSequence) -> tuple[np.ndarray, np.uint64]:
        """One run's initial state and noise key from its own seed sequence child.

        Parameters
        ----------
        seed : numpy.random.SeedSequence
            The run's child (``SeedSequence(s).spawn(runs)[i]`` for run ``i`` of seed ``s``).

        Returns
        -------
        x0 : (13,) ndarray
            Initial plant state ``p, v, q, w``.
        key : numpy.uint64
            The run's measurement-noise key.
        """
        rng = np.random.default_rng(seed)
        x0 = _draw_state(self.initial, self.trajectory, rng)
        key = rng.integers(0, np.iinfo(np.int64).max, dtype=np.int64).astype(np.uint64)
        return x0, key

    def as_tuple(self) -> tuple[Trajectory, ControllerParams, np.ndarray, float]:
        """``(trajectory, params, x0, t_final)``.

        Returns
        -------
        tuple
        """
        return self.trajectory, self.params, self.x0, self.t_final


#: The seed child of a single run: run 0 of seed 0.
_SINGLE_RUN = np.random.SeedSequence(0).spawn(1)[0]


def _describe(spec: dict) -> str:
    """The initial-state table in words (when the file gives no ``initial_description``)."""
    parts = [f"{k} = {v}" for k, v in spec.items()]
    return "start drawn from: " + (", ".join(parts) if parts else "the defaults")


def _ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    """Uniform in the 3-D ball of ``radius``."""
    d = rng.normal(size=3)
    return radius * rng.uniform() ** (1.0 / 3.0) * d / np.linalg.norm(d)


def _axis_angle_quat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return np.r_[math.cos(angle / 2.0), math.sin(angle / 2.0) * a]


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from .rotations import quat_multiply
    return np.asarray(quat_multiply(a, b), dtype=float)


def _draw_state(spec: dict, traj: Trajectory, rng: np.random.Generator) -> np.ndarray:
    r0 = traj.sample(0.0)
    qr = r0[15:19]
    pos = spec.get("position", "reference")
    p = r0[0:3].copy() if pos == "reference" else np.asarray(pos, dtype=float)
    if spec.get("position_std", 0.0):
        p = p + spec["position_std"] * rng.normal(size=3)
    vel = spec.get("velocity", [0.0, 0.0, 0.0])
    v = r0[3:6].copy() if vel == "reference" else np.asarray(vel, dtype=float)
    if spec.get("velocity_max", 0.0):
        v = v + _ball(rng, spec["velocity_max"])
    att = spec.get("attitude", "level")
    axis = None
    if att == "paper":
        q = np.array(PAPER_INITIAL_STATE[6:10])
    elif att == "level":
        q = _qmul(qr, _axis_angle_quat((0.0, 0.0, 1.0), math.radians(spec.get("yaw_deg", 0.0))))
    elif att == "uniform":
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
    elif att == "axis_angle":
        ax = spec.get("axis", "horizontal_random")
        if ax == "horizontal_random":
            phi = rng.uniform(0.0, 2.0 * math.pi)
            ax = (math.cos(phi), math.sin(phi), 0.0)
        axis = np.asarray(ax, dtype=float) / np.linalg.norm(ax)
        ang = spec["angle_deg"]
        if isinstance(ang, list):  # a range: uniform per run
            ang = rng.uniform(float(ang[0]), float(ang[1]))
        q = _qmul(qr, _axis_angle_quat(axis, math.radians(ang)))
    else:
        raise ScenarioError(f"unknown attitude kind {att!r}")
    rate = spec.get("rate", [0.0, 0.0, 0.0])
    if rate == "outward":  # spin about the error axis, increasing the error angle
        if axis is None:
            raise ScenarioError("rate = 'outward' needs attitude = 'axis_angle'")
        w = spec["rate_norm"] * axis
    else:
        w = np.asarray(rate, dtype=float)
    if spec.get("rate_max", 0.0):
        w = w + _ball(rng, spec["rate_max"])
    x = np.concatenate([p, v, q, w])
    assert x.shape == (N_STATE,)
    return x


def _trajectory(entry: dict, prm: ControllerParams) -> Trajectory:
    kw = dict(entry.get("trajectory_args", {}))
    base = {"M_p": prm.M_p, "M_v": prm.M_v, "g": prm.g}
    traj = make_trajectory(entry["trajectory"], **kw, **base)
    frac = entry.get("accel_fraction")
    if frac is not None:  # scale the circle frequency: r^2 W^4 = (frac bound)^2 - (A Wz^2)^2
        if entry["trajectory"] != "paper":
            raise ScenarioError("accel_fraction applies to the paper trajectory only")
        target = frac * prm.accel_bound
        zpart = traj.z_amp * (2.0 * math.pi * traj.f_z) ** 2
        W = ((target ** 2 - zpart ** 2) ** 0.5 / traj.radius) ** 0.5
        traj = make_trajectory("paper", **kw, f=W / (2.0 * math.pi), **base)
    return traj


@cache
def _library_scenario(name: str, library: str | None) -> Scenario:
    return _build(name, library, None)


def _build(name: str, library: str | None, params: ControllerParams | None) -> Scenario:
    table = _table(library)
    if not isinstance(name, str) or name not in table:
        where = "the library" if library is None else f"scenario file {library}"
        raise ScenarioError(f"unknown scenario {name!r}; {where} has the tables (valid "
                            f"names): {', '.join(table)}")
    e = table[name]
    plant = e.get("plant", "rigid")
    if params is not None:
        prm = params
    elif plant.startswith("realistic:"):
        prm = ControllerParams.for_vehicle(plant.split(":", 1)[1])
    elif plant == "rigid":
        prm = ControllerParams()
    else:
        raise ScenarioError(f"scenario {name!r}: unknown plant {plant!r}")
    if not (plant == "rigid" or plant.startswith("realistic:")):
        raise ScenarioError(f"scenario {name!r}: unknown plant {plant!r}")
    if params is None and "controller" in e:  # the scenario's own gains over the default ones
        prm = prm.replace(**e["controller"])
    ns = e.get("noise_std")
    noise = None
    if ns is not None:
        sp, sv, sq, sw = (float(s) for s in ns)
        noise = np.array([sp] * 3 + [sv] * 3 + [sq] * 4 + [sw] * 3)
    initial = dict(e.get("initial", {}))
    h0 = initial.get("mrp_set")
    if h0 not in (None, 1, -1):
        raise ScenarioError(f"scenario {name!r}: initial.mrp_set must be 1 or -1, got {h0!r}")
    where = "the library" if library is None else f"scenario file {library}"
    gains = (f"[{name}.controller]" if params is None and "controller" in e
             else f"[{name}] with the given params" if params is not None
             else f"[{name}] (the plant's gains)")
    check_accel_bound(prm, f"{where}: {gains}")
    try:
        traj = _trajectory(e, prm)
    except AssumptionViolation as exc:
        raise AssumptionViolation(f"{where}: {gains}: {exc}") from None
    except ScenarioError:
        raise
    except ParameterError as exc:
        raise ScenarioError(f"{where}: [{name}] trajectory {e['trajectory']!r} "
                            f"(trajectory_args, gains): {exc}") from None
    traj.check_controller(prm, f"{where}: {gains}")  # with M_i when k_i > 0
    return Scenario(name, e["description"], traj, prm, float(e["t_final"]),
                    plant, initial, noise, h0,
                    initial_state_description=e.get("initial_description", ""),
                    thrust_limits=thrust_limits(e.get("thrust_max")),
                    mixer_priority=e.get("mixer_priority"))


def thrust_limits(thrust_max: float | str | None) -> tuple[float, float] | None:
    """The clamp ``(0, T_max)`` of a scenario's ``thrust_max`` field.

    Parameters
    ----------
    thrust_max : float, str or None
        ``T_max`` in N; or a vehicle preset with rotors, whose four rotors at full speed give
        ``T_max = 4 k_eta speed_max^2`` (``"ardrone2"``: 7.6 N); None: no clamp.

    Returns
    -------
    (0.0, T_max) or None
    """
    if thrust_max is None:
        return None
    if isinstance(thrust_max, str):
        v = load_vehicle(thrust_max)
        if not _has_rotor_model(v):
            raise ScenarioError(f"thrust_max: vehicle {thrust_max!r} has no rotor limit")
        return 0.0, float(v.max_thrust)
    return 0.0, float(thrust_max)


def get_scenario(name: str, params: ControllerParams | None = None, *,
                 library: str | Path | None = None) -> Scenario:
    """The library scenario ``name`` (the one way every command and campaign resolves one).

    Parameters
    ----------
    name : str
        A :func:`scenario_names` entry.
    params : ControllerParams, optional
        Controller parameters to fly it with (the trajectory is built with their ``M_p, M_v,
        g``); default the scenario's own (the paper's on the rigid plant, the preset's
        recommended ones on a realistic plant).
    library : str or Path, optional
        A TOML file of the library's schema instead of the packaged library.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If ``name`` is unknown (a ``ValueError``; the message lists the valid names) or the
        entry is malformed.
    """
    key = _library_key(library)
    if params is None:
        if not isinstance(name, str):
            raise ScenarioError(f"unknown scenario {name!r}; the library has (valid names): "
                                f"{', '.join(_table(key))}")
        return _library_scenario(name, key)
    return _build(name, key, params)


def draw_initial_states(sc: Scenario, seeds: list[np.random.SeedSequence]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Initial states and noise keys of a campaign, one per seed child.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    seeds : list of numpy.random.SeedSequence
        One child per run.

    Returns
    -------
    X0 : (N, 13) ndarray
        Initial states.
    keys : (N,) uint64 ndarray
        Measurement-noise keys.
    """
    draws = [sc.draw(s) for s in seeds]
    return (np.array([d[0] for d in draws]).reshape(len(seeds), N_STATE),
            np.array([d[1] for d in draws], dtype=np.uint64))


#: The library's scenario names, in file order (:func:`scenario_names`).
SCENARIOS: tuple[str, ...] = scenario_names()


def paper_scenario() -> tuple[Trajectory, ControllerParams, np.ndarray, float]:
    """The paper's Section VI case: ``(trajectory, params, x0, t_final=60.0)``.

    ``x0`` is :data:`PAPER_INITIAL_STATE` (at rest at the origin, level, yaw 3 pi/2).

    Returns
    -------
    tuple
    """
    return get_scenario("paper").as_tuple()


def hover_scenario() -> tuple[Trajectory, ControllerParams, np.ndarray, float]:
    """The ``hover`` case as ``(trajectory, params, x0, t_final)``.

    Returns
    -------
    tuple
    """
    return get_scenario("hover").as_tuple()


def figure8_scenario() -> tuple[Trajectory, ControllerParams, np.ndarray, float]:
    """The ``figure8`` case as ``(trajectory, params, x0, t_final)``.

    Returns
    -------
    tuple
    """
    return get_scenario("figure8").as_tuple()


# --------------------------------------------------------------------------------------------
# Vehicle and plant
# --------------------------------------------------------------------------------------------

#: Plants a scenario can be flown on (:class:`PlantChoice`).
PLANT_KINDS = ("ideal", "realistic")
#: Gain sets of :func:`vehicle_gains`.
GAIN_SETS = ("paper", "vehicle")


def vehicle_gains(vehicle: str, gains: str = "vehicle") -> ControllerParams:
    """Controller parameters for a vehicle preset: its ``m, J`` with the chosen gains.

    Parameters
    ----------
    vehicle : str
        A preset name (:func:`mrpquad_ctrl.vehicles.list_vehicles`) or a TOML file.
    gains : {"paper", "vehicle"}
        ``"paper"``: the paper's gains (Section VI) with the vehicle's mass (kg) and inertia
        (kg m^2); ``"vehicle"``: the preset's recommended gains
        (:meth:`ControllerParams.for_vehicle`, the tuning rule of
        :mod:`mrpquad_ctrl.tuning_rule`).

    Returns
    -------
    ControllerParams

    Raises
    ------
    ParameterError
        Unknown gain set or vehicle.
    """
    if gains not in GAIN_SETS:
        raise ParameterError(f"gains must be one of {GAIN_SETS}, got {gains!r}")
    v = load_vehicle(vehicle)
    if gains == "vehicle":
        return ControllerParams.for_vehicle(v)
    return ControllerParams().replace(m=v.mass, J=v.inertia_matrix)


def for_ideal_plant(params: ControllerParams) -> ControllerParams:
    """``params`` for the ideal rigid body of eq (6): no drag and no rotors, so without the
    drag feed-forward (D12) and the rotor-lag compensation (D13) that a vehicle's drag and
    rotor model give (they would compensate a drag and a lag that plant does not have).

    Parameters
    ----------
    params : ControllerParams
        Any gains.

    Returns
    -------
    ControllerParams
        The same with ``drag_lin = drag_quad = (0, 0, 0)`` and ``tau_c = 0``.
    """
    return params.replace(drag_lin=(0.0, 0.0, 0.0), drag_quad=(0.0, 0.0, 0.0), tau_c=0.0)


@dataclass(frozen=True)
class PlantChoice:
    """The plant a scenario is flown on.

    Parameters
    ----------
    kind : {"ideal", "realistic"}
        ``"ideal"``: the rigid body of eq (6) (:func:`mrpquad_models.quadrotor_iosys`) with
        the vehicle's mass and inertia, commands applied exactly; ``"realistic"``:
        :func:`mrpquad_models.realistic.realistic_iosys` of the vehicle (rotor lag, rotor
        limits through the mixer, drag).
    vehicle : str
        Preset name or TOML file (:mod:`mrpquad_ctrl.vehicles`). The realistic plant needs a
        rotor model (finite speed limit, ``tau_m > 0``), which the ``paper`` preset has not.
    noise : bool
        Seeded sensor noise (realistic plant only).
    seed : int, optional
        Seed of the noise (required with ``noise``).
    mixer_priority : {"thrust", "attitude"}, optional
        The realistic plant's mixer priority over the vehicle file's (realistic plant only).

    Raises
    ------
    ParameterError
        Unknown kind or vehicle, a realistic plant of a vehicle without rotor model, noise on
        the ideal plant, noise without seed or a seed without noise.
    """

    kind: str = "ideal"
    vehicle: str = "paper"
    noise: bool = False
    seed: int | None = None
    mixer_priority: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise ParameterError(f"plant must be one of {PLANT_KINDS}, got {self.kind!r}")
        v = load_vehicle(self.vehicle)
        if self.kind == "realistic" and not _has_rotor_model(v):
            rotors = [n for n in list_vehicles() if _has_rotor_model(load_vehicle(n))]
            raise ParameterError(
                f"vehicle {self.vehicle!r} has no rotor model (ideal actuators: no speed "
                f"limit or rotor lag), so the realistic plant cannot be built for it; "
                f"presets with rotors: {', '.join(rotors)}")
        if self.noise and self.kind != "realistic":
            raise ParameterError("sensor noise exists only on the realistic plant")
        if self.mixer_priority is not None and self.kind != "realistic":
            raise ParameterError("mixer_priority exists only on the realistic plant (the "
                                 "ideal plant has no rotors to mix)")
        if self.mixer_priority not in (None, *MIXER_PRIORITIES):
            raise ParameterError(f"mixer_priority must be one of {MIXER_PRIORITIES}, got "
                                 f"{self.mixer_priority!r}")
        if self.noise != (self.seed is not None):
            raise ParameterError("sensor noise needs a seed, and a seed needs noise "
                                 f"(noise={self.noise}, seed={self.seed!r})")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, (int, np.integer))
                                      or self.seed < 0):
            raise ParameterError(f"seed must be an integer >= 0, got {self.seed!r}")

    @property
    def rotorcraft_params(self):
        """:class:`mrpquad_models.realistic.RotorcraftParams` of the realistic plant, or None
        for the ideal one."""
        if self.kind != "realistic":
            return None
        from mrpquad_models.realistic import RotorcraftParams

        over = {} if self.mixer_priority is None else {"mixer_priority": self.mixer_priority}
        return RotorcraftParams.from_vehicle(self.vehicle, **over)

    def controller_params(self, gains: str = "vehicle") -> ControllerParams:
        """:func:`vehicle_gains` of this vehicle; on the ideal plant, which has no drag and
        no rotors, :func:`for_ideal_plant` of them (no drag feed-forward, no rotor-lag
        compensation).

        Parameters
        ----------
        gains : {"paper", "vehicle"}
            The gain set.

        Returns
        -------
        ControllerParams
        """
        prm = vehicle_gains(self.vehicle, gains)
        if self.kind == "ideal":
            prm = for_ideal_plant(prm)
        return prm

    def plant(self, noise_params=None):
        """A new plant block (python-control, named ``"plant"``).

        Parameters
        ----------
        noise_params : mrpquad_models.realistic.NoiseParams, optional
            Noise levels of the seeded noise (default :class:`NoiseParams`' figures).

        Returns
        -------
        control.NonlinearIOSystem
        """
        if self.kind == "ideal":
            from mrpquad_models import quadrotor_iosys

            v = load_vehicle(self.vehicle)
            return quadrotor_iosys(m=v.mass, J=v.inertia_matrix, name="plant")
        from mrpquad_models.realistic import realistic_iosys

        return realistic_iosys(self.rotorcraft_params, noise=self.noise, seed=self.seed,
                               noise_params=noise_params)

    def initial_state(self, x13) -> np.ndarray:
        """The plant's initial state for a rigid-body state ``p, v, q, w`` (13): the realistic
        plant adds its rotor speeds at hover (rad/s).

        Parameters
        ----------
        x13 : (13,) array_like
            Rigid-body state ``p, v, q, w``.

        Returns
        -------
        ndarray
        """
        x13 = np.asarray(x13, dtype=float)
        if self.kind == "ideal":
            return x13.copy()
        from mrpquad_models.realistic import realistic_initial_state

        return realistic_initial_state(x13, self.rotorcraft_params)

    def to_dict(self) -> dict:
        """JSON-friendly record (``kind, vehicle, noise, seed``; ``mixer_priority`` of the
        realistic plant).

        Returns
        -------
        dict
        """
        out = {"kind": self.kind, "vehicle": str(self.vehicle), "noise": self.noise,
               "seed": self.seed}
        if self.kind == "realistic":
            out["mixer_priority"] = self.rotorcraft_params.mixer_priority
        return out
