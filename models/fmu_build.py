"""Build the quadrotor plant as a native FMI 2.0 FMU (Co-Simulation and Model Exchange).

The plant of eq (6) (:mod:`mrpquad_models.quadrotor`) is ported line by line to C in
``models/plant_fmu/`` (package data of ``mrpquad_models``):

``quadrotor_model.c/.h``
    the equations (right-hand side, fixed-step RK4, output normalisation), no FMI;
``config.h``, ``plant_binding.h``
    the value references, names and start values, and the binding of a fixed-step plant to
    the FMI glue shared by every C FMU of mrpquad (``fmi_glue/fmi2_glue.c`` with
    ``fmi_glue.h`` and ``fmi_model.h``: state machine, variable access, FMU state, logging);
``modelDescription.xml``, ``buildDescription.xml``
    templates; ``@MODEL_IDENTIFIER@`` and ``@GUID@`` (from ``config.h``) are substituted here.

Build (needs a C compiler, ``gcc`` by default or ``$CC``, and the FMI 2.0 headers that fmpy ships
in ``fmpy/c-code``)::

    python -m mrpquad_models.fmu_build --out DIR [--name QuadrotorPlant]

or :func:`build_plant_fmu`. The FMU contains ``binaries/<platform>/<name>.so`` and ``sources/``
(the C files and ``buildDescription.xml``), so it is also a source FMU.

Variables (FMI structured names are 1-based; the Python contract is 0-based)::

    FMU name        Python contract   kind
    p[1..3]         p[0..2]           output = continuous state (m)
    v[1..3]         v[0..2]           output = continuous state (m/s)
    q[1..4]         q[0..3]           output, q_state / |q_state| (scalar first)
    w[1..3]         w[0..2]           output = continuous state (rad/s, body)
    q_state[1..4]   state x[6..9]     local continuous state, not normalised
    T, tau[1..3]    T, tau[0..2]      inputs (N, N m), held over a communication step
    m, Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, g, k_norm, substeps      fixed parameters
    p0[1..3], v0[1..3], q0[1..4], w0[1..3]                    fixed parameters: initial state

A master sets the initial state through the parameters ``p0, v0, q0, w0`` (before
``fmi2ExitInitializationMode``); the states themselves are ``initial="calculated"`` from them.
``doStep(t, h)`` integrates ``substeps`` classic RK4 steps of ``h / substeps`` with the inputs
held, in the order of operations of :func:`mrpquad_models.rk4_step`; compiled with
``-O2 -ffp-contract=off`` (no fused multiply-add, no fast-math) the result equals the Python
loop to rounding (bit-identical for a diagonal J in the tests).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from mrpquad_ctrl.errors import FmuBuildError

__all__ = [
    "CFLAGS",
    "FMI_GLUE_DIR",
    "GLUE_HEADERS",
    "GLUE_SOURCES",
    "HEADER_FILES",
    "PLANT_FMU_DIR",
    "SOURCE_FILES",
    "FmuBuildError",
    "build_cli",
    "build_plant_fmu",
    "compile_shared_library",
    "fmi2_header_dir",
    "fmu_variable_name",
    "main",
    "package_fmu",
    "plant_fmu_guid",
    "python_variable_name",
    "render_model_description",
    "source_path",
    "write_fmu_archive",
]

#: Directory of the plant FMU sources and templates (package data of ``mrpquad_models``).
PLANT_FMU_DIR = Path(__file__).resolve().parent / "plant_fmu"
#: Directory of the FMI glue shared by every C FMU of mrpquad (package data of
#: ``mrpquad_models``): ``fmi2_glue.c``, ``fmi3_glue.c`` and their headers.
FMI_GLUE_DIR = Path(__file__).resolve().parent / "fmi_glue"
#: The glue's translation unit per FMI version, and its headers.
GLUE_SOURCES = {2: "fmi2_glue.c", 3: "fmi3_glue.c"}
GLUE_HEADERS = ("fmi_model.h", "fmi_glue.h")
#: C translation units of the FMU, in build order.
SOURCE_FILES = ("quadrotor_model.c", "fmi2_glue.c")
#: Headers shipped with the sources (the FMI 2.0 standard headers come from the importer).
HEADER_FILES = ("quadrotor_model.h", "config.h", "param_ranges.h", "plant_binding.h",
                *GLUE_HEADERS)
#: Compiler flags. ``-ffp-contract=off`` and no ``-ffast-math`` keep the floating-point results
#: equal to the Python/numba reference; ``-fvisibility=hidden`` exports only the fmi2 functions.
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-fPIC", "-shared",
          "-fvisibility=hidden", "-Wall", "-Wextra")

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed timestamps: reproducible archives


def plant_fmu_guid() -> str:
    """The GUID of the plant FMU, read from ``config.h`` (its single definition)."""
    text = (PLANT_FMU_DIR / "config.h").read_text(encoding="utf-8")
    match = re.search(r'#define\s+MODEL_GUID\s+"([^"]+)"', text)
    if match is None:
        raise FmuBuildError(f"MODEL_GUID not found in {PLANT_FMU_DIR / 'config.h'}")
    return match.group(1)


def source_path(name: str) -> Path:
    """Where a plant FMU's C file lives: the shared glue's folder or ``plant_fmu/``.

    Parameters
    ----------
    name : str
        File name, e.g. ``"fmi2_glue.c"`` or ``"quadrotor_model.c"``.

    Returns
    -------
    Path
        :data:`FMI_GLUE_DIR` ``/ name`` for the glue's files, else :data:`PLANT_FMU_DIR`
        ``/ name``.
    """
    if name in GLUE_HEADERS or name in GLUE_SOURCES.values():
        return FMI_GLUE_DIR / name
    return PLANT_FMU_DIR / name


def fmi2_header_dir() -> Path:
    """Directory holding the FMI 2.0 headers: ``$FMI2_INCLUDE_DIR`` or fmpy's ``c-code``."""
    env = os.environ.get("FMI2_INCLUDE_DIR")
    candidates = [Path(env)] if env else []
    try:
        import fmpy

        candidates.append(Path(fmpy.__file__).resolve().parent / "c-code")
    except ImportError:  # pragma: no cover - fmpy is a dependency
        pass
    for cand in candidates:
        if all((cand / h).is_file() for h in _FMI2_HEADERS):
            return cand
    raise FmuBuildError("FMI 2.0 headers (fmi2Functions.h, ...) not found; install fmpy or set "
                        "FMI2_INCLUDE_DIR")


def _check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(f"name must be a C identifier (it is the model identifier and the "
                         f"shared library's file name), got {name!r}")
    return name


def render_model_description(name: str = "QuadrotorPlant") -> str:
    """modelDescription.xml for model identifier ``name`` (template with GUID filled in)."""
    text = (PLANT_FMU_DIR / "modelDescription.xml").read_text(encoding="utf-8")
    return (text.replace("@MODEL_IDENTIFIER@", _check_name(name))
            .replace("@GUID@", plant_fmu_guid()))


def _platform() -> tuple[str, str]:
    import fmpy

    if fmpy.system == "windows":
        raise FmuBuildError("building the plant FMU is implemented for Linux and macOS "
                            "(gcc/clang) only")
    return fmpy.platform, fmpy.sharedLibraryExtension


def compile_shared_library(cc: str, sources, include_dirs, out: Path,
                           extra: tuple[str, ...] = ()) -> None:
    """Compile C ``sources`` into the shared library ``out`` with :data:`CFLAGS` and libm.

    Parameters
    ----------
    cc : str
        C compiler.
    sources : sequence of path-like
        Translation units.
    include_dirs : sequence of path-like
        Include directories, after the FMI 2.0 headers' (:func:`fmi2_header_dir`).
    out : Path
        The library to write.
    extra : tuple of str
        Flags appended after :data:`CFLAGS`.

    Raises
    ------
    FmuBuildError
        The compiler is missing or fails (the message quotes the command and its stderr).
    """
    cmd = [cc, *CFLAGS, *extra, "-I", str(fmi2_header_dir())]
    for inc in include_dirs:
        cmd += ["-I", str(inc)]
    cmd += [str(f) for f in sources]
    if sys.platform.startswith("linux"):
        cmd.append("-Wl,-z,defs")  # fail on unresolved symbols at link time, not at load time
    cmd += ["-o", str(out), "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        raise FmuBuildError(f"C compiler {cc!r} not found (set CC or pass cc=)") from None
    if res.returncode != 0:
        raise FmuBuildError(f"compilation failed ({' '.join(cmd)}):\n{res.stderr}")


def write_fmu_archive(root: Path, members, dest: Path) -> Path:
    """Zip the files ``members`` (paths relative to ``root``) into ``dest`` reproducibly
    (fixed timestamps and modes), replacing it atomically."""
    tmp = dest.with_name(f".{dest.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for arc in members:
            info = zipfile.ZipInfo(arc, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, (root / arc).read_bytes())
    os.replace(tmp, dest)
    return dest


def package_fmu(out_dir, name: str, files: dict[str, Path], sources: tuple[str, ...],
                model_description: str, build_description: str, *, cc: str | None = None,
                extra_cflags=()) -> Path:
    """Compile C sources and zip them with the descriptions as ``<out_dir>/<name>.fmu``.

    Parameters
    ----------
    out_dir : path-like
        Output directory (created if needed); an existing ``<name>.fmu`` is replaced.
    name : str
        Model identifier (C identifier), the shared library's file name.
    files : dict of str -> Path
        Files of ``sources/`` (file name -> where to copy it from): C sources and headers.
    sources : tuple of str
        The translation units among ``files``, in build order.
    model_description, build_description : str
        Texts of ``modelDescription.xml`` and ``sources/buildDescription.xml``.
    cc, extra_cflags
        As :func:`build_plant_fmu`.

    Returns
    -------
    fmu : pathlib.Path
    """
    name = _check_name(name)
    cc = cc or os.environ.get("CC") or "gcc"
    platform, ext = _platform()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{name}-", dir=out_dir) as tmp:
        root = Path(tmp)
        srcdir = root / "sources"
        binaries = root / "binaries" / platform
        srcdir.mkdir()
        binaries.mkdir(parents=True)
        for f, src in files.items():
            if not src.is_file():
                raise FmuBuildError(f"FMU source {src} is missing (package data not installed?)")
            shutil.copyfile(src, srcdir / f)
        (srcdir / "buildDescription.xml").write_text(build_description, encoding="utf-8")
        (root / "modelDescription.xml").write_text(model_description, encoding="utf-8")
        compile_shared_library(cc, [srcdir / f for f in sources], [srcdir],
                               binaries / f"{name}{ext}", tuple(extra_cflags))
        members = ["modelDescription.xml", f"binaries/{platform}/{name}{ext}",
                   "sources/buildDescription.xml", *[f"sources/{f}" for f in files]]
        fmu = write_fmu_archive(root, members, out_dir / f"{name}.fmu")
    return fmu


def build_plant_fmu(out_dir, name: str = "QuadrotorPlant", *, cc: str | None = None,
                    extra_cflags=()) -> Path:
    """Compile the quadrotor plant and package it as ``<out_dir>/<name>.fmu``.

    Parameters
    ----------
    out_dir : path-like
        Output directory (created if needed). An existing ``<name>.fmu`` is replaced.
    name : str
        Model identifier: the shared library is ``binaries/<platform>/<name>.so`` (``.dylib``
        on macOS). A C identifier.
    cc : str, optional
        C compiler; default ``$CC`` or ``gcc``.
    extra_cflags : sequence of str
        Additional compiler flags (appended after :data:`CFLAGS`).

    Returns
    -------
    fmu : pathlib.Path
        The FMU (FMI 2.0, Co-Simulation and Model Exchange, with ``sources/``).

    Raises
    ------
    FmuBuildError
        If the compiler or the FMI headers are missing or the compilation fails.
    ValueError
        If ``name`` is not a C identifier.
    """
    model_description = render_model_description(name)
    build_description = (PLANT_FMU_DIR / "buildDescription.xml").read_text(
        encoding="utf-8").replace("@MODEL_IDENTIFIER@", name)
    files = {f: source_path(f) for f in SOURCE_FILES + HEADER_FILES}
    return package_fmu(out_dir, name, files, SOURCE_FILES, model_description,
                       build_description, cc=cc, extra_cflags=extra_cflags)


_CONTRACT_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]\Z")


def fmu_variable_name(name: str) -> str:
    """Python contract name -> FMU variable name: ``"p[0]"`` -> ``"p[1]"``, ``"T"`` -> ``"T"``."""
    match = _CONTRACT_RE.match(name)
    if match is None:
        return name
    return f"{match.group(1)}[{int(match.group(2)) + 1}]"


def python_variable_name(name: str) -> str:
    """FMU variable name -> Python contract name: ``"p[1]"`` -> ``"p[0]"``."""
    match = _CONTRACT_RE.match(name)
    if match is None:
        return name
    index = int(match.group(2))
    if index < 1:
        raise ValueError(f"FMI structured names are 1-based, got {name!r}")
    return f"{match.group(1)}[{index - 1}]"


def build_cli(argv, builder, prog: str, description: str, default_name: str) -> int:
    """Command line of an FMU builder: ``--out DIR [--name NAME] [--cc CC]``.

    ``builder(out_dir, name=..., cc=...)`` builds the FMU; its path is printed. Returns the
    exit status (1 with a message on stderr if the build fails or the name is invalid).
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--name", default=default_name, help="model identifier")
    parser.add_argument("--cc", default=None, help="C compiler (default $CC or gcc)")
    args = parser.parse_args(argv)
    try:
        fmu = builder(args.out, name=args.name, cc=args.cc)
    except (FmuBuildError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(fmu)
    return 0


def main(argv=None) -> int:
    """Command line: ``python -m mrpquad_models.fmu_build --out DIR [--name NAME] [--cc CC]``."""
    return build_cli(argv, build_plant_fmu, "python -m mrpquad_models.fmu_build",
                     "Build the mrpquad quadrotor plant FMU (FMI 2.0 Co-Simulation + Model "
                     "Exchange, native C).", "QuadrotorPlant")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
