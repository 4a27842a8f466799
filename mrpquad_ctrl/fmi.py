"""The controller FMU's interface as one table: names, types, units, value references, codes.

Every controller FMU (the pythonfmu one and any native one), the co-simulation master and the
SSP writer read their FMI variable names and integer codes from here. The table is derived
from the signal contract (:mod:`mrpquad_ctrl.signals`: blocks, sizes, order) and the
parameters (:mod:`mrpquad_ctrl.params`: defaults, units, meanings, the jump-rule and
yaw-rate modes), so a new signal or gain appears in every adapter at once.

FMI structured names are 1-based; the Python contract is 0-based: FMU ``p[1]`` is the
contract's ``p[0]``, ``q[1]`` the quaternion's scalar part ``q[0]``. The value reference of a
variable is its index in :data:`VARIABLES`.

Importing this module loads neither numba nor pythonfmu.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from .params import JUMP_RULES, PARAM_INFO, VECTOR_PARAM_INFO, YAW_RATE_MODES, ControllerParams
from .signals import REF_BLOCKS, STATE_BLOCKS

__all__ = [
    "CODES",
    "DIAG_FMU_NAMES",
    "FMI_STATUS_NAMES",
    "FMI_WARNING",
    "GAIN_NAMES",
    "INERTIA_ENTRIES",
    "INT_FMU_NAMES",
    "LATE_GAIN_NAMES",
    "MODEL_NAME",
    "N_FMI_REF",
    "N_FMI_STATE",
    "REFERENCE_CODES",
    "REF_FMU_NAMES",
    "STATE_FMU_NAMES",
    "UNITS",
    "U_FMU_NAMES",
    "VARIABLES",
    "VR",
    "Var",
    "code_of",
    "fmi2_model_description",
    "item_of",
    "model_description_head",
    "parameter_values",
    "params_from_values",
    "variable_attributes",
]

#: modelIdentifier / modelName of the controller FMU.
MODEL_NAME = "MRPQuadController"

_XYZ = ("x", "y", "z")
_QUAT = ("scalar part", "vector x", "vector y", "vector z")

#: Unit and meaning of each contract block (mrpquad_ctrl.signals) as an FMU input.
BLOCK_INFO: dict[str, tuple[str, str]] = {
    "p": ("m", "measured position, inertial frame (z up)"),
    "v": ("m/s", "measured velocity, inertial frame"),
    "q": ("1", "measured attitude quaternion body->inertial (Hamilton, scalar first, "
               + "unit norm)"),
    "w": ("rad/s", "measured angular velocity, body frame"),
    "pd": ("m", "reference position p_d (used if reference=external)"),
    "vd": ("m/s", "reference velocity p_d'"),
    "ad": ("m/s2", "reference acceleration p_d''"),
    "jd": ("m/s3", "reference jerk p_d'''"),
    "sd": ("m/s4", "reference snap p_d''''"),
    "qr": ("1", "reference attitude R_r as a unit quaternion"),
    "wr": ("rad/s", "reference body angular velocity (R_r' = R_r [wr]x)"),
    "dwr": ("rad/s2", "derivative of wr"),
}

#: Integer code tables: name -> ((item, description), ...), coded 1, 2, ... (Integer, not FMI
#: Enumeration variables: OSP libcosim ignores Enumeration variables and cannot set them from
#: an SSP, so these are Integers with min/max and the codes in their description).
CODES: dict[str, tuple[tuple[str, str], ...]] = {
    "JumpRule": tuple(zip(JUMP_RULES, (
        "switch when |theta_err| >= 1 + delta (eq 35d)",
        "switch only if additionally the physical V2 drops"), strict=True)),
    "YawRate": tuple(zip(YAW_RATE_MODES, (
        "the true rate of R_d", "the reference yaw rate, Section VI"), strict=True)),
    "Reference": (("external", "reference from the pd ... dwr inputs"),
                  ("paper", "internal: the trajectory of eqs (45)-(46)"),
                  ("hover", "internal: hover at (hover_x, hover_y, hover_z), yaw hover_yaw")),
}

#: Units used: name -> SI base-unit exponents.
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "1/s": {"s": -1},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "1/s3": {"s": -3},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "1/m": {"m": -1},
}


def code_of(table: str, item: str) -> int:
    """FMI integer code (1-based) of ``item`` in the code table ``table``.

    Parameters
    ----------
    table : str
        A code table of :data:`CODES`.
    item : str
        An item of it.

    Returns
    -------
    int
    """
    for k, (name, _) in enumerate(CODES[table]):
        if name == item:
            return k + 1
    raise KeyError(f"{item!r} is not in the code table {table}: "
                   f"{[name for name, _ in CODES[table]]}")


def item_of(table: str, code: int) -> str:
    """Inverse of :func:`code_of`; raises ValueError naming the allowed codes.

    Parameters
    ----------
    table : str
        A code table of :data:`CODES`.
    code : int
        A 1-based code.

    Returns
    -------
    str
    """
    items = CODES[table]
    if isinstance(code, bool) or not isinstance(code, int) or not 1 <= code <= len(items):
        allowed = ", ".join(f"{k + 1} {name}" for k, (name, _) in enumerate(items))
        raise ValueError(f"{table} code must be one of {allowed}; got {code!r}")
    return items[code - 1][0]


@dataclass
class Var:
    """One scalar FMI variable of the controller interface.

    Attributes
    ----------
    name : str
        FMI name (structured, 1-based indices).
    type : {"Real", "Integer"}
    causality : {"input", "output", "parameter"}
    variability : {"continuous", "discrete", "fixed", "tunable"}
    start : float, int or None
        Start value (None for calculated outputs: FMI forbids a start there).
    unit : str
        Key of :data:`UNITS`, or "" for Integers.
    description : str
    codes : str or None
        Key of :data:`CODES` for coded Integer parameters.
    vr : int
        Value reference (index in :data:`VARIABLES`).
    """

    name: str
    type: str
    causality: str
    variability: str
    start: float | int | None
    unit: str
    description: str
    codes: str | None = None
    vr: int = -1


#: The gains of :class:`ControllerParams` that are FMU parameters, in value-reference order.
GAIN_NAMES = ("k_p", "k_v", "k_omega", "k_theta", "k_b", "M_p", "M_v", "delta", "k_q")
#: The FMU's inertia parameters and their entry (row, column) of ``J`` (symmetric).
#: Integral action (D11) and drag feed-forward (D12) parameters, appended after the others so
#: that the earlier value references stay: scalar gains, then 3-vectors ``name0..name2``.
EXTRA_GAIN_NAMES = ("k_i", "M_i", "k_iw", "M_iw", "tau_c")
VECTOR_NAMES = ("drag_lin", "drag_quad")
#: The position-loop time scale (D14) and the saturation scales (D15, D16), appended after the vectors so that every earlier value
#: reference stays.
LATE_GAIN_NAMES = ("c_v", "xy_scale", "z_up_scale")
INERTIA_ENTRIES = (("Jxx", (0, 0)), ("Jyy", (1, 1)), ("Jzz", (2, 2)), ("Jxy", (0, 1)),
                   ("Jxz", (0, 2)), ("Jyz", (1, 2)))


def parameter_values(params: ControllerParams, mrp_set_start: int = 0
                     ) -> dict[str, float | int]:
    """The controller FMU's parameter values (by FMI name) that reproduce ``params``.

    Parameters
    ----------
    params : ControllerParams
    mrp_set_start : {0, +1, -1}
        Initial MRP set (0: the shortest set at the first step).

    Returns
    -------
    dict
        Gains, model data (``m``, ``J..``, ``g``), the coded ``jump_rule`` / ``yaw_rate`` and
        ``mrp_set_start``; the inverse of :func:`params_from_values`.
    """
    out: dict[str, float | int] = {n: getattr(params, n) for n in GAIN_NAMES}
    out.update({"m": params.m, "g": params.g})
    out.update({n: float(params.J[i, j]) for n, (i, j) in INERTIA_ENTRIES})
    out["jump_rule"] = code_of("JumpRule", params.jump_rule)
    out["yaw_rate"] = code_of("YawRate", params.yaw_rate)
    out["mrp_set_start"] = int(mrp_set_start)
    out.update({n: getattr(params, n) for n in EXTRA_GAIN_NAMES})
    for n in VECTOR_NAMES:
        out.update({f"{n}{k}": float(c) for k, c in enumerate(getattr(params, n))})
    out.update({n: getattr(params, n) for n in LATE_GAIN_NAMES})
    return out


def params_from_values(values) -> ControllerParams:
    """Validated :class:`ControllerParams` from FMU parameter values (a mapping by FMI name).

    Parameters
    ----------
    values : mapping
        FMI variable name -> value.

    Returns
    -------
    ControllerParams

    Raises
    ------
    mrpquad_ctrl.errors.ParameterError
        A gain or model value out of its bounds (``ControllerParams`` validation).
    ValueError
        A code of ``jump_rule`` / ``yaw_rate`` out of range.
    """
    J = [[0.0] * 3 for _ in range(3)]
    for n, (i, j) in INERTIA_ENTRIES:
        J[i][j] = J[j][i] = values[n]
    extra = {n: values[n] for n in (*EXTRA_GAIN_NAMES, *LATE_GAIN_NAMES) if n in values}
    for n in VECTOR_NAMES:
        if f"{n}0" in values:
            extra[n] = tuple(values[f"{n}{k}"] for k in range(3))
    return ControllerParams(
        **{n: values[n] for n in GAIN_NAMES}, m=values["m"], J=J, g=values["g"],
        yaw_rate=item_of("YawRate", values["yaw_rate"]),
        jump_rule=item_of("JumpRule", values["jump_rule"]), **extra)


def _contract_inputs() -> list[Var]:
    out = []
    for block, n in (*STATE_BLOCKS, *REF_BLOCKS):
        unit, what = BLOCK_INFO[block]
        for i in range(n):
            comp = _QUAT[i] if n == 4 else _XYZ[i]
            start = 1.0 if n == 4 and i == 0 else 0.0  # quaternions start at the identity
            out.append(Var(f"{block}[{i + 1}]", "Real", "input", "continuous", start, unit,
                           f"{what}, {comp} (Python contract {block}[{i}])"))
    return out


def _interface() -> list[Var]:
    d = ControllerParams()
    v = _contract_inputs()
    v.append(Var("T", "Real", "output", "discrete", None, "N",
                 "thrust command along body z, eq (15), held over the step"))
    v += [Var(f"tau[{i + 1}]", "Real", "output", "discrete", None, "N.m",
              f"body torque command {_XYZ[i]}, eq (34), held over the step "
              f"(Python contract tau[{i}])") for i in range(3)]
    v.append(Var("p_err_norm", "Real", "output", "discrete", None, "m",
                 "position error norm |p - p_d| at the step start"))
    v.append(Var("theta_err_norm", "Real", "output", "discrete", None, "1",
                 "MRP attitude error norm |theta~| in the set in force"))
    v.append(Var("mrp_set", "Integer", "output", "discrete", None, "",
                 "MRP set in force over the step: +1 original, -1 shadow"))
    v.append(Var("V2", "Real", "output", "discrete", None, "1",
                 "Lyapunov function V2 of eq (36) at the step start"))
    v.append(Var("n_jumps", "Integer", "output", "discrete", None, "",
                 "number of MRP-set switches so far"))
    for name in GAIN_NAMES:
        unit, what = PARAM_INFO[name]
        v.append(Var(name, "Real", "parameter", "tunable", getattr(d, name), unit, what))
    rules = ", ".join(f"{k + 1} {n} ({what})" for k, (n, what) in enumerate(CODES["JumpRule"]))
    v.append(Var("jump_rule", "Integer", "parameter", "tunable",
                 code_of("JumpRule", d.jump_rule), "", f"jump rule: {rules}", "JumpRule"))
    v.append(Var("m", "Real", "parameter", "tunable", d.m, "kg", PARAM_INFO["m"][1]))
    for name, (i, j) in INERTIA_ENTRIES:
        v.append(Var(name, "Real", "parameter", "tunable", float(d.J[i, j]), "kg.m2",
                     f"inertia tensor entry {name[1:]} assumed (body frame, SPD)"))
    v.append(Var("g", "Real", "parameter", "tunable", d.g, "m/s2", PARAM_INFO["g"][1]))
    modes = ", ".join(f"{k + 1} {n} ({what})" for k, (n, what) in enumerate(CODES["YawRate"]))
    v.append(Var("yaw_rate", "Integer", "parameter", "tunable",
                 code_of("YawRate", d.yaw_rate), "", f"e3 part of omega_d: {modes}", "YawRate"))
    refs = ", ".join(f"{k + 1} {n} ({what})" for k, (n, what) in enumerate(CODES["Reference"]))
    v.append(Var("reference", "Integer", "parameter", "fixed", 1, "",
                 f"reference source: {refs}", "Reference"))
    for name, s, unit, what in (("hover_x", 0.0, "m", "hover point x (reference=hover)"),
                                ("hover_y", 0.0, "m", "hover point y (reference=hover)"),
                                ("hover_z", 1.0, "m", "hover point z (reference=hover)"),
                                ("hover_yaw", 0.0, "rad", "hover yaw (reference=hover)")):
        v.append(Var(name, "Real", "parameter", "fixed", s, unit, what))
    v.append(Var("mrp_set_start", "Integer", "parameter", "fixed", 0, "",
                 "initial MRP set: 0 the shortest set at the first step, +1 or -1"))
    for name in EXTRA_GAIN_NAMES:
        unit, what = PARAM_INFO[name]
        v.append(Var(name, "Real", "parameter", "tunable", getattr(d, name), unit, what))
    for name in VECTOR_NAMES:
        unit, what = VECTOR_PARAM_INFO[name]
        for k in range(3):
            v.append(Var(f"{name}{k}", "Real", "parameter", "tunable",
                         float(getattr(d, name)[k]), unit, f"{what}; body {_XYZ[k]}"))
    for name in LATE_GAIN_NAMES:
        unit, what = PARAM_INFO[name]
        v.append(Var(name, "Real", "parameter", "tunable", getattr(d, name), unit, what))
    for i, var in enumerate(v):
        var.vr = i
    return v


#: The interface, in value-reference order.
VARIABLES: tuple[Var, ...] = tuple(_interface())
#: FMI name -> value reference.
VR: dict[str, int] = {var.name: var.vr for var in VARIABLES}
#: Number of measured-state inputs (value references 0 .. 12) and reference inputs (13 .. 37).
N_FMI_STATE = sum(n for _, n in STATE_BLOCKS)
N_FMI_REF = sum(n for _, n in REF_BLOCKS)
#: FMI names of the measured-state inputs, the reference inputs, the commands (T, tau), the
#: Real diagnostics and the Integer outputs, in value-reference order.
STATE_FMU_NAMES: tuple[str, ...] = tuple(v.name for v in VARIABLES[:N_FMI_STATE])
REF_FMU_NAMES: tuple[str, ...] = tuple(
    v.name for v in VARIABLES[N_FMI_STATE:N_FMI_STATE + N_FMI_REF])
U_FMU_NAMES: tuple[str, ...] = ("T", "tau[1]", "tau[2]", "tau[3]")
DIAG_FMU_NAMES: tuple[str, ...] = tuple(
    v.name for v in VARIABLES if v.causality == "output" and v.type == "Real"
    and v.name not in U_FMU_NAMES)
INT_FMU_NAMES: tuple[str, ...] = tuple(
    v.name for v in VARIABLES if v.causality == "output" and v.type == "Integer")
#: Codes of the Integer parameter ``reference``: item -> code.
REFERENCE_CODES: dict[str, int] = {name: k + 1 for k, (name, _) in enumerate(CODES["Reference"])}

#: Names of the FMI status codes 0 .. 5 (fmi2OK ... fmi2Pending; FMI 3 uses 0 .. 4 alike).
FMI_STATUS_NAMES: tuple[str, ...] = ("ok", "warning", "discard", "error", "fatal", "pending")
#: fmi2Warning: a status above it is a failed call.
FMI_WARNING = 1


def model_description_head(fmi_version: str, model_name: str, identity: dict[str, str], *,
                           version: str, generation_tool: str, cs_attributes: dict[str, str],
                           log_categories: dict[str, str] | None = None) -> Element:
    """The part of a controller ``modelDescription.xml`` that FMI 2.0 and 3.0 share.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
    model_name : str
        ``modelName``.
    identity : dict
        Version-specific root attributes (``guid`` / ``instantiationToken``, ...).
    version, generation_tool : str
        Written to the attributes of the same names.
    cs_attributes : dict
        The ``<CoSimulation>`` attributes.
    log_categories : dict, optional
        ``name -> description`` of the FMU's log categories.

    Returns
    -------
    xml.etree.ElementTree.Element
        The root with ``CoSimulation``, ``UnitDefinitions`` (:data:`UNITS`), ``LogCategories``
        and ``DefaultExperiment``, in the order both standards require.
    """
    now = datetime.datetime.now(datetime.timezone.utc)
    root = Element("fmiModelDescription", {
        "fmiVersion": fmi_version, "modelName": model_name, **identity,
        "description": "MRP-based hybrid backstepping trajectory-tracking controller for "
                       "quadrotors (sampled-data, 1 evaluation per communication step)",
        "author": "mrpquad", "version": version, "generationTool": generation_tool,
        "generationDateAndTime": now.isoformat(timespec="seconds").replace("+00:00", "Z"),
        "variableNamingConvention": "structured"})
    SubElement(root, "CoSimulation", cs_attributes)
    units = SubElement(root, "UnitDefinitions")
    for name, exps in UNITS.items():
        u = SubElement(units, "Unit", {"name": name})
        SubElement(u, "BaseUnit", {k: str(e) for k, e in exps.items()})
    if log_categories:
        cats = SubElement(root, "LogCategories")
        for cat, desc in log_categories.items():
            SubElement(cats, "Category", {"name": cat, "description": desc})
    SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "60.0",
                                           "stepSize": "0.01"})
    return root


def variable_attributes(var) -> tuple[dict[str, str], dict[str, str]]:
    """The ``initial`` attribute and the ``min`` / ``max`` / ``unit`` attributes of a variable.

    Parameters
    ----------
    var : Var or any object with ``name``, ``causality``, ``codes`` and ``unit``
        An interface variable (FMI 2 and FMI 3 write these the same way).

    Returns
    -------
    (dict, dict)
        ``{"initial": ...}`` (exact for parameters, calculated for outputs, else empty) and
        the range (coded Integers: 1 .. number of codes; ``mrp_set_start``: -1 .. 1) and unit.
    """
    initial = {"parameter": {"initial": "exact"},
               "output": {"initial": "calculated"}}.get(var.causality, {})
    t = {}
    if var.codes:
        t["min"], t["max"] = "1", str(len(CODES[var.codes]))
    elif var.name == "mrp_set_start":
        t["min"], t["max"] = "-1", "1"
    if var.unit:
        t["unit"] = var.unit
    return initial, t


def fmi2_model_description(model_name: str, guid: str, *, version: str, generation_tool: str,
                           cs_options: dict | None = None,
                           log_categories: dict[str, str] | None = None) -> Element:
    """The FMI 2.0 ``modelDescription.xml`` of a controller FMU built on :data:`VARIABLES`.

    Parameters
    ----------
    model_name : str
        ``modelName`` and the Co-Simulation ``modelIdentifier``.
    guid : str
        The FMU's GUID (with braces).
    version, generation_tool : str
        Written to the attributes of the same names.
    cs_options : dict, optional
        Extra or overriding ``<CoSimulation>`` attributes (booleans become "true"/"false").
    log_categories : dict, optional
        ``name -> description`` of the FMU's log categories.

    Returns
    -------
    xml.etree.ElementTree.Element
        Units, start values, ``ModelStructure`` with Outputs (no direct feedthrough: the
        outputs change only in doStep) and InitialUnknowns.
    """
    cs = {"modelIdentifier": model_name,
          "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
          "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
          "canSerializeFMUstate": "true"}
    cs.update({k: str(v).lower() for k, v in (cs_options or {}).items()})
    root = model_description_head("2.0", model_name, {"guid": guid,
                                                      "numberOfEventIndicators": "0"},
                                  version=version, generation_tool=generation_tool,
                                  cs_attributes=cs, log_categories=log_categories)
    mv = SubElement(root, "ModelVariables")
    for var in VARIABLES:
        a = {"name": var.name, "valueReference": str(var.vr), "description": var.description,
             "causality": var.causality, "variability": var.variability}
        initial, t = variable_attributes(var)
        sv = SubElement(mv, "ScalarVariable", {**a, **initial})
        if var.start is not None:
            t["start"] = f"{var.start:.17g}" if var.type == "Real" else str(var.start)
        SubElement(sv, var.type, t)
    ms = SubElement(root, "ModelStructure")
    outs = SubElement(ms, "Outputs")
    inits = SubElement(ms, "InitialUnknowns")
    for var in VARIABLES:
        if var.causality == "output":
            SubElement(outs, "Unknown", {"index": str(var.vr + 1), "dependencies": ""})
            SubElement(inits, "Unknown", {"index": str(var.vr + 1)})
    return root
