"""The plausible ranges of the plant FMUs' parameters and start values, generated into C.

The plant FMUs (``plant_fmu/``, ``realistic_fmu/``) refuse at ``fmi2ExitInitializationMode``
a parameter or initial-state value outside the range a vehicle file could hold, with
``fmi2Error`` and a message naming the variable, the value and the range (``parameter m =
1e+300 kg is outside its plausible range [0.001, 1000] kg``). The ranges are not typed into
C: each FMU's ``param_ranges.h`` is generated here from the tables the Python side checks,

* :data:`mrpquad_ctrl.vehicles.RANGES` (mass, principal moments of inertia, rotor
  coefficients, time constant, body drag, rotor speed, arm length: the vehicle TOML schema),
* :data:`mrpquad_ctrl.vehicles.VEC_MAX` (position, velocity and rate components of an
  initial state),

so they cannot drift apart (a test compares the committed headers with :func:`render`).
A parameter without a range there (``g``, ``k_norm``, ``rotor_dir``) keeps only the model's
own checks (finite, sign, positive definite J). Regenerate with::

    python -m mrpquad_models.fmu_ranges          # writes both headers
    python -m mrpquad_models.fmu_ranges --check  # exit 1 if a header is stale
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mrpquad_ctrl.vehicles import RANGES, VEC_MAX

__all__ = ["HEADER", "PLANT_PARAMS", "X0_RANGES", "main", "param_ranges", "render",
           "stale_headers"]

#: File name of the generated header in each FMU's source folder.
HEADER = "param_ranges.h"
_HERE = Path(__file__).resolve().parent
_COMMAND = "python -m mrpquad_models.fmu_ranges"

#: Largest magnitude of a component of the initial quaternion q0: a unit quaternion's lie in
#: [-1, 1]; twice that leaves room for an unnormalised q0, which the FMUs warn about and use.
Q0_MAX_ABS = 2.0

#: Parameter names of each FMU, in value-reference order (the C tables PARAM_NAMES /
#: RL_PARAM_NAMES; tests/test_fault_catalogue.py checks them against the model descriptions).
_RIGID = ("m", "Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz", "g", "k_norm")
PLANT_PARAMS: dict[str, tuple[str, ...]] = {
    "plant_fmu": _RIGID,
    "realistic_fmu": (*_RIGID, "k_eta", "k_m", "tau_m", "omega_min", "omega_max", "k_d", "k_z",
                      *(f"c_D[{i}]" for i in (1, 2, 3)),
                      *(f"rotor_{a}[{i}]" for a in "xyz" for i in (1, 2, 3, 4)),
                      *(f"rotor_dir[{i}]" for i in (1, 2, 3, 4))),
}
_UNITS = {"mass": "kg", "inertia": "kg m^2", "drag": "N/(m/s)^2", "arm_length": "m",
          "k_eta": "N/(rad/s)^2", "k_m": "N m/(rad/s)^2", "k_d": "kg/rad", "k_z": "kg/rad",
          "tau_m": "s", "speed_max": "rad/s"}


def _range(key: str, symmetric: bool = False) -> tuple[float, float, str]:
    lo, hi = RANGES[key]
    return (-hi if symmetric else lo), hi, _UNITS[key]


def param_ranges(name: str) -> tuple[float, float, str]:
    """The plausible range of an FMU parameter (``-inf, inf`` where there is none).

    Parameters
    ----------
    name : str
        An FMU parameter name of :data:`PLANT_PARAMS`.

    Returns
    -------
    lo, hi : float
        Inclusive bounds.
    unit : str
        Unit shown in messages ('' without a range).
    """
    base = name.split("[")[0]
    if name == "m":
        return _range("mass")
    if name in ("Jxx", "Jyy", "Jzz"):  # diagonal entries lie between the principal moments
        return _range("inertia")
    if name in ("Jxy", "Jxz", "Jyz"):
        return _range("inertia", symmetric=True)
    if name in ("k_eta", "k_m", "tau_m", "k_d", "k_z"):
        return _range(name)
    if name in ("omega_min", "omega_max"):
        lo, hi, unit = _range("speed_max")
        return (0.0 if name == "omega_min" else lo), hi, unit
    if base == "c_D":
        return _range("drag")
    if base in ("rotor_x", "rotor_y", "rotor_z"):  # a hub lies within the longest arm
        return _range("arm_length", symmetric=True)
    return -math.inf, math.inf, ""


#: Range of each initial-state block (FMU name prefix -> lo, hi, unit).
X0_RANGES: dict[str, tuple[float, float, str]] = {
    "p0": (-VEC_MAX, VEC_MAX, "m"), "v0": (-VEC_MAX, VEC_MAX, "m/s"),
    "q0": (-Q0_MAX_ABS, Q0_MAX_ABS, ""), "w0": (-VEC_MAX, VEC_MAX, "rad/s"),
    "omega0": (0.0, RANGES["speed_max"][1], "rad/s"),
}
_X0_BLOCKS = {"plant_fmu": (("p0", 3), ("v0", 3), ("q0", 4), ("w0", 3)),
              "realistic_fmu": (("p0", 3), ("v0", 3), ("q0", 4), ("w0", 3), ("omega0", 4))}


def _c(x: float) -> str:
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    return repr(float(x))


def _table(ctype: str, name: str, size: str, items: list[str], names) -> list[str]:
    lines = [f"static const {ctype} {name}[{size}] = {{"]
    lines += [f"    {it}, /* {n} */" for it, n in zip(items, names)]
    return lines + ["};"]


def render(fmu: str) -> str:
    """The text of ``<fmu>/param_ranges.h``.

    Parameters
    ----------
    fmu : {"plant_fmu", "realistic_fmu"}
        The FMU's source folder.

    Returns
    -------
    str
        C source: PARAM_LO, PARAM_HI, PARAM_UNIT [N_PARAMS] and X0_LO, X0_HI, X0_UNIT
        [N_STATES], included by the FMU's ``config.h``.
    """
    names = PLANT_PARAMS[fmu]
    params = [param_ranges(n) for n in names]
    x0_names = [f"{b}[{i + 1}]" for b, n in _X0_BLOCKS[fmu] for i in range(n)]
    x0 = [X0_RANGES[n.split("[")[0]] for n in x0_names]
    guard = f"MRPQUAD_{fmu.upper()}_PARAM_RANGES_H"
    lines = [f"/* {HEADER} -- GENERATED by {_COMMAND}",
             " * from mrpquad_ctrl.vehicles.RANGES (the vehicle files' plausible ranges) and",
             " * mrpquad_ctrl.vehicles.VEC_MAX;",
             " * do not edit. Inclusive ranges of the parameters and initial-state values,",
             " * checked at fmi2ExitInitializationMode (plant_binding.h); +-HUGE_VAL: no range",
             " * (the model's own checks only). */",
             f"#ifndef {guard}", f"#define {guard}", "", "#include <math.h>", ""]
    lines += _table("double", "PARAM_LO", "N_PARAMS", [_c(p[0]) for p in params], names)
    lines += _table("double", "PARAM_HI", "N_PARAMS", [_c(p[1]) for p in params], names)
    lines += _table("char *const", "PARAM_UNIT", "N_PARAMS", [f'"{p[2]}"' for p in params],
                    names)
    lines += [""]
    lines += _table("double", "X0_LO", "N_STATES", [_c(r[0]) for r in x0], x0_names)
    lines += _table("double", "X0_HI", "N_STATES", [_c(r[1]) for r in x0], x0_names)
    lines += _table("char *const", "X0_UNIT", "N_STATES", [f'"{r[2]}"' for r in x0],
                    x0_names)
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def stale_headers() -> list[Path]:
    """The committed headers that differ from :func:`render` (or are missing).

    Returns
    -------
    list of Path
    """
    out = []
    for fmu in PLANT_PARAMS:
        path = _HERE / fmu / HEADER
        if not path.is_file() or path.read_text(encoding="utf-8") != render(fmu):
            out.append(path)
    return out


def main(argv=None) -> int:
    """``python -m mrpquad_models.fmu_ranges [--check]``: write (or check) both headers.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 with ``--check`` when a header is stale.
    """
    ap = argparse.ArgumentParser(prog=_COMMAND, description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a header is stale")
    args = ap.parse_args(argv)
    if args.check:
        stale = stale_headers()
        for path in stale:
            print(f"stale: {path} (run {_COMMAND})", file=sys.stderr)
        return 1 if stale else 0
    for fmu in PLANT_PARAMS:
        path = _HERE / fmu / HEADER
        path.write_text(render(fmu), encoding="utf-8")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
