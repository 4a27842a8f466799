"""Build the realistic plant (:mod:`mrpquad_models.realistic`) as a native FMI 2.0 FMU.

Co-Simulation, noise off. Sources (package data of ``mrpquad_models``)::

    realistic_fmu/realistic_model.c/.h   the equations (port of the numba kernels)
    realistic_fmu/config.h               value references and the binding for the glue
    plant_fmu/quadrotor_model.c/.h       the rigid body of eq (6), shared with the plant FMU
    plant_fmu/plant_binding.h            the fixed-step plant binding, shared with the plant FMU
    fmi_glue/fmi2_glue.c, *.h            the FMI 2.0 glue shared by every C FMU of mrpquad

The model description is generated here from :data:`VARIABLES` (one table: names, value
references, causality, start values, units), so it cannot drift from ``config.h`` unnoticed
(the tests parse both).

Variables (FMI names are 1-based)::

    p[1..3], v[1..3], w[1..3]   outputs = states; q[1..4] output q_state/|q_state|
    q_state[1..4], omega[1..4]  local states (omega: rotor speeds, rad/s)
    T, tau[1..3], wind[1..3]    inputs, held over a communication step
    m, Jxx .. Jyz, g, k_norm, k_eta, k_m, tau_m, omega_min, omega_max, k_d, k_z, c_D[1..3],
    rotor_x/y/z[1..4], rotor_dir[1..4]     fixed parameters (AR.Drone 2.0-class defaults)
    p0, v0, q0, w0, omega0      fixed parameters: initial state
    substeps                    Integer: RK4 steps per doStep

Build::

    python -m mrpquad_models.realistic_fmu_build --out DIR [--name RealisticPlant]
"""

from __future__ import annotations

import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

from . import fmu_build
from .fmu_build import (
    FMI_GLUE_DIR,
    GLUE_HEADERS,
    PLANT_FMU_DIR,
    FmuBuildError,
    package_fmu,
)
from .realistic import RotorcraftParams

__all__ = [
    "REALISTIC_FMU_DIR",
    "SOURCE_FILES",
    "VARIABLES",
    "build_realistic_plant_fmu",
    "main",
    "realistic_fmu_guid",
    "render_realistic_model_description",
]

#: Directory of the realistic plant's C model and config.
REALISTIC_FMU_DIR = Path(__file__).resolve().parent / "realistic_fmu"
#: Translation units, in build order.
#: Declared range |u| <= bound of the inputs T, tau[1..3] (N, N m) and wind[1..3] (m/s): as
#: INPUT_MAX_ABS in realistic_fmu/config.h (a test checks that the two agree).
INPUT_MAX_ABS = (1e6, 1e6, 1e6, 1e6, 1e3, 1e3, 1e3)

SOURCE_FILES = ("quadrotor_model.c", "realistic_model.c", "fmi2_glue.c")
_FILES = {"quadrotor_model.c": PLANT_FMU_DIR, "quadrotor_model.h": PLANT_FMU_DIR,
          "plant_binding.h": PLANT_FMU_DIR, "fmi2_glue.c": FMI_GLUE_DIR,
          **{h: FMI_GLUE_DIR for h in GLUE_HEADERS}, "realistic_model.c": REALISTIC_FMU_DIR,
          "realistic_model.h": REALISTIC_FMU_DIR, "config.h": REALISTIC_FMU_DIR,
          "param_ranges.h": REALISTIC_FMU_DIR}


def _variables() -> list[dict]:
    """The variable table (value references as in config.h)."""
    p = RotorcraftParams.ardrone2()
    axes = ("x", "y", "z")
    V: list[dict] = []

    def add(name, vr, causality, variability, desc, unit="", start=None, initial=None,
            vtype="Real", bound=None):
        V.append({"name": name, "vr": vr, "causality": causality, "variability": variability,
                  "description": desc, "unit": unit, "start": start, "initial": initial,
                  "type": vtype, "bound": bound})

    blocks = [("p", 3, "m", "Position (inertial, z up)", "output"),
              ("v", 3, "m/s", "Velocity (inertial)", "output"),
              ("q_state", 4, "", "Quaternion state (scalar first), not normalised", "local"),
              ("w", 3, "rad/s", "Body angular velocity", "output"),
              ("omega", 4, "rad/s", "Rotor speed", "local")]
    vr = 0
    for base, n, unit, desc, caus in blocks:
        for i in range(n):
            add(f"{base}[{i + 1}]", vr, caus, "continuous", f"{desc}, component {i + 1}; state",
                unit, initial="calculated")
            vr += 1
    for i in range(4):
        add(f"q[{i + 1}]", 34 + i, "output", "continuous",
            f"Attitude quaternion body->inertial (scalar first), q_state[{i + 1}]/|q_state|",
            initial="calculated")
    inputs = [("T", "N", "Collective thrust command (start: hover, m g)", round(p.mass * p.g, 12))]
    inputs += [(f"tau[{i + 1}]", "N.m", f"Body torque command about body {axes[i]}", 0.0)
               for i in range(3)]
    inputs += [(f"wind[{i + 1}]", "m/s", f"Wind velocity, inertial {axes[i]}", 0.0)
               for i in range(3)]
    for k, (name, unit, desc, start) in enumerate(inputs):
        # declared range |u| <= INPUT_MAX_ABS of realistic_fmu/config.h (fmi2SetReal refuses
        # a finite value outside it)
        add(name, 38 + k, "input", "continuous", desc + ", held over each communication step",
            unit, start=start, bound=INPUT_MAX_ABS[k])
    J = p.J
    params = [("m", "kg", "Mass (> 0)", p.mass)]
    params += [(n, "kg.m2", f"Inertia entry {n}; J symmetric positive definite", J[a, b])
               for n, (a, b) in zip(("Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"),
                                    ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))]
    params += [("g", "m/s2", "Gravity (> 0)", p.g),
               ("k_norm", "1/s", "Quaternion norm-stabiliser gain (>= 0)", p.k_norm),
               ("k_eta", "N/(rad/s)2", "Rotor thrust coefficient (> 0)", p.k_eta),
               ("k_m", "N.m/(rad/s)2", "Rotor yaw moment coefficient (> 0)", p.k_m),
               ("tau_m", "s", "Rotor first-order time constant (> 0)", p.tau_m),
               ("omega_min", "rad/s", "Minimum rotor speed (>= 0)", p.omega_min),
               ("omega_max", "rad/s", "Maximum rotor speed (> omega_min)", p.omega_max),
               ("k_d", "kg/rad", "In-plane rotor drag coefficient (>= 0)", p.k_d),
               ("k_z", "kg/rad", "Axial rotor drag coefficient (>= 0)", p.k_z)]
    params += [(f"c_D[{i + 1}]", "kg/m", f"Quadratic body drag along body {axes[i]} (>= 0)",
                p.c_D[i]) for i in range(3)]
    for a in range(3):
        params += [(f"rotor_{axes[a]}[{i + 1}]", "m", f"Hub {i + 1} position, body {axes[a]}",
                    p.rotor_positions[i, a]) for i in range(4)]
    params += [(f"rotor_dir[{i + 1}]", "", f"Reaction yaw-moment sign of rotor {i + 1} (+-1)",
                p.rotor_dirs[i]) for i in range(4)]
    for k, (name, unit, desc, start) in enumerate(params):
        add(name, 45 + k, "parameter", "fixed", desc, unit, start=start, initial="exact")
    x0 = [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 3 + [p.hover_omega] * 4
    k = 0
    for base, n, unit, desc, _ in blocks:
        name0 = "q0" if base == "q_state" else f"{base}0"
        for i in range(n):
            add(f"{name0}[{i + 1}]", 80 + k, "parameter", "fixed",
                f"Initial value of {base}[{i + 1}]", unit, start=x0[k], initial="exact")
            k += 1
    add("substeps", 97, "parameter", "fixed", "RK4 steps of h/substeps per doStep (>= 1)",
        start=10, initial="exact", vtype="Integer")
    return V


#: The variable table of the model description (dicts: name, vr, causality, variability,
#: description, unit, start, initial, type).
VARIABLES: list[dict] = _variables()

_UNITS = {"m": 'm="1"', "m/s": 'm="1" s="-1"', "m/s2": 'm="1" s="-2"',
          "rad/s": 'rad="1" s="-1"', "1/s": 's="-1"', "s": 's="1"', "N": 'kg="1" m="1" s="-2"',
          "N.m": 'kg="1" m="2" s="-2"', "kg": 'kg="1"', "kg.m2": 'kg="1" m="2"',
          "kg/m": 'kg="1" m="-1"', "kg/rad": 'kg="1" rad="-1"',
          "N/(rad/s)2": 'kg="1" m="1" rad="-2"', "N.m/(rad/s)2": 'kg="1" m="2" rad="-2"'}


def realistic_fmu_guid() -> str:
    """The GUID of the realistic plant FMU, read from its ``config.h``."""
    import re

    text = (REALISTIC_FMU_DIR / "config.h").read_text(encoding="utf-8")
    match = re.search(r'#define\s+MODEL_GUID\s+"([^"]+)"', text)
    if match is None:
        raise FmuBuildError("MODEL_GUID not found in realistic_fmu/config.h")
    return match.group(1)


def _fmt(value) -> str:
    return str(int(value)) if isinstance(value, int) else repr(float(value))


def render_realistic_model_description(name: str = "RealisticPlant") -> str:
    """modelDescription.xml of the realistic plant FMU (Co-Simulation) for model ``name``."""
    index = {v["name"]: i + 1 for i, v in enumerate(VARIABLES)}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fmiModelDescription fmiVersion="2.0" modelName=' + quoteattr(name),
             f'  guid="{realistic_fmu_guid()}"',
             ('  description="mrpquad realistic quadrotor plant: mixer (thrust &gt; roll/pitch '
             '&gt; yaw saturation priority), rotor lag and limits, rotor and body drag, wind; '
             'no sensor noise"'),
             '  generationTool="mrpquad_models.realistic_fmu_build" version="1.0"',
             '  variableNamingConvention="structured" numberOfEventIndicators="0">',
             (f'  <CoSimulation modelIdentifier="{name}" '
             'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
             'canNotUseMemoryManagementFunctions="true" '
             'maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" '
             'canSerializeFMUstate="true" providesDirectionalDerivative="false">'),
             '    <SourceFiles>', *[f'      <File name="{f}"/>' for f in SOURCE_FILES],
             '    </SourceFiles>', '  </CoSimulation>', '  <UnitDefinitions>']
    lines += [f'    <Unit name="{u}"><BaseUnit {b}/></Unit>' for u, b in _UNITS.items()]
    lines += ['  </UnitDefinitions>',
              '  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>',
              '  <ModelVariables>']
    for v in VARIABLES:
        attrs = (f'name={quoteattr(v["name"])} valueReference="{v["vr"]}" description='
                 f'{quoteattr(v["description"])} causality="{v["causality"]}" '
                 f'variability="{v["variability"]}"')
        if v["initial"]:
            attrs += f' initial="{v["initial"]}"'
        inner = f' unit="{v["unit"]}"' if v["unit"] else ""
        if v["start"] is not None:
            inner += f' start="{_fmt(v["start"])}"'
        if v["type"] == "Integer":
            inner += ' min="1"'
        if v.get("bound") is not None:
            inner += f' min="{_fmt(-v["bound"])}" max="{_fmt(v["bound"])}"'
        lines.append(f'    <ScalarVariable {attrs}><{v["type"]}{inner}/></ScalarVariable>')
    lines.append('  </ModelVariables>')

    def dep(out_name: str, state_prefix: str) -> str:
        base = out_name.split("[")[0]
        if base == "q":
            deps = [index[f"{state_prefix}[{i}]"] for i in range(1, 5)]
        else:
            deps = [index[out_name.replace(base, state_prefix, 1)]]
        return " ".join(str(d) for d in deps)

    outputs = [v["name"] for v in VARIABLES if v["causality"] == "output"]
    outputs.sort(key=lambda n: ("pvqw".index(n[0]), n))
    lines += ['  <ModelStructure>', '    <Outputs>']
    for n in outputs:
        sp = "q_state" if n.startswith("q") else n.split("[")[0]
        lines.append(f'      <Unknown index="{index[n]}" dependencies="{dep(n, sp)}"/>')
    lines += ['    </Outputs>', '    <InitialUnknowns>']
    for n in sorted(outputs, key=lambda n: index[n]):
        sp = "q0" if n.startswith("q") else n.split("[")[0] + "0"
        lines.append(f'      <Unknown index="{index[n]}" dependencies="{dep(n, sp)}"/>')
    lines += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(lines)


def _build_description(name: str) -> str:
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in SOURCE_FILES)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<!-- Compile the sources with the FMI 2.0 headers on the include path, e.g.
       cc -std=c99 -O2 -ffp-contract=off -fPIC -shared -fvisibility=hidden
          -I<fmi2-headers> -I. {" ".join(SOURCE_FILES)} -o {name}.so -lm -->
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{name}" description="realistic quadrotor plant, CS">
    <SourceFileSet language="C99" compilerOptions="-O2 -ffp-contract=off">
{files}
      <IncludeDirectory name="."/>
    </SourceFileSet>
    <Library name="m" external="true" description="C math library"/>
  </BuildConfiguration>
</fmiBuildDescription>
'''


def build_realistic_plant_fmu(out_dir, name: str = "RealisticPlant", *, cc: str | None = None,
                              extra_cflags=()) -> Path:
    """Compile the realistic plant and package it as ``<out_dir>/<name>.fmu``.

    Parameters, return value and errors as :func:`mrpquad_models.fmu_build.build_plant_fmu`;
    the FMU is FMI 2.0 Co-Simulation only, with ``sources/``.
    """
    md = render_realistic_model_description(fmu_build._check_name(name))
    files = {f: d / f for f, d in _FILES.items()}
    return package_fmu(out_dir, name, files, SOURCE_FILES, md, _build_description(name),
                       cc=cc, extra_cflags=extra_cflags)


def main(argv=None) -> int:
    """``python -m mrpquad_models.realistic_fmu_build --out DIR [--name NAME] [--cc CC]``."""
    return fmu_build.build_cli(argv, build_realistic_plant_fmu,
                               "python -m mrpquad_models.realistic_fmu_build",
                               "Build the mrpquad realistic plant FMU (FMI 2.0 Co-Simulation, "
                               "native C).", "RealisticPlant")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
