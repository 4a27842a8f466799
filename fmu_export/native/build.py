"""Build the native ``MRPQuadController.fmu``: FMI 2.0 or 3.0 Co-Simulation compiled from C.

The FMU contains ``modelDescription.xml`` (from :func:`mrpquad_ctrl.fmi.fmi2_model_description`,
the same table as the pythonfmu FMU, with the GUID of the generated C),
``binaries/<platform>/MRPQuadController.so`` (libc and libm only) and ``sources/`` (the model
layer, the FMI glue, the generated law and ``buildDescription.xml``), so it is also a source
FMU that ``python -m fmpy compile`` rebuilds without extra compiler options.

The FMI glue (``fmi2_glue.c`` or ``fmi3_glue.c``, with ``fmi_glue.h`` and ``fmi_model.h``)
is the one every C FMU of mrpquad uses, package data of ``mrpquad_models``
(:data:`mrpquad_models.fmu_build.FMI_GLUE_DIR`); ``config.h`` binds the model layer to it.
``fmi_version=3`` compiles the same model layer and generated law with ``fmi3_glue.c``
instead of ``fmi2_glue.c`` and writes the FMI 3.0 description of :mod:`.fmi3` (array
variables ``p``, ``v``, ``q``, ``w``, the reference blocks and ``tau``).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path
from xml.etree.ElementTree import SubElement, indent, tostring

from mrpquad_ctrl.fmi import MODEL_NAME, fmi2_model_description
from mrpquad_models.fmu_build import (
    FMI_GLUE_DIR,
    GLUE_HEADERS,
    GLUE_SOURCES,
    FmuBuildError,
    compile_shared_library,
    write_fmu_archive,
)

__all__ = ["HEADER_FILES", "LOG_CATEGORIES", "NATIVE_DIR", "SOURCE_FILES",
           "build_native_controller_fmu", "native_guid"]

#: Folder of the native FMU's sources.
NATIVE_DIR = Path(__file__).resolve().parent
#: Translation units (FMI 2; FMI 3 uses fmi3_glue.c): the model layer, the FMI glue shared
#: with the plant FMUs (:data:`mrpquad_models.fmu_build.FMI_GLUE_DIR`), the generated law.
SOURCE_FILES = ("model.c", "fmi2_glue.c", "generated/mrpq_law.c")
GLUE = GLUE_SOURCES
#: Headers shipped with the sources (``config.h`` binds the model layer to the glue).
HEADER_FILES = ("model.h", "config.h", "generated/mrpq_law.h", "generated/mrpq_interface.h",
                *GLUE_HEADERS)
#: Log categories of the FMU (the shared glue's, fmi_glue.h).
LOG_CATEGORIES = {
    "logStatusWarning": "warnings (e.g. the initialization preview could not be computed)",
    "logStatusDiscard": "discarded steps (NaN/inf or non-unit quaternion inputs, invalid "
                        "tunable parameters, singular evaluations)",
    "logStatusError": "errors (invalid parameters, calls in a wrong state, bad arguments)",
    "logStatusFatal": "fatal errors (never issued)",
    "logAll": "debug messages",
}


def _source_path(name: str) -> Path:
    """The shared glue's files come from mrpquad_models, the rest from :data:`NATIVE_DIR`."""
    if name in GLUE_HEADERS or name in GLUE_SOURCES.values():
        return FMI_GLUE_DIR / name
    return NATIVE_DIR / name


def native_guid() -> str:
    """The GUID of the native FMU, read from the generated ``mrpq_interface.h``."""
    text = (NATIVE_DIR / "generated" / "mrpq_interface.h").read_text(encoding="utf-8")
    match = re.search(r'#define MRPQ_GUID "([^"]+)"', text)
    if match is None:
        raise FmuBuildError("MRPQ_GUID not found in generated/mrpq_interface.h "
                            "(run python -m mrpquad_fmu.native.generate)")
    return match.group(1)


_TOOL = "mrpquad_fmu.native (C generated from mrpquad_ctrl by CasADi)"


def _model_description(sources: list[str], fmi_version: int) -> str:
    from mrpquad_ctrl import __version__

    if fmi_version == 3:
        from .fmi3 import fmi3_model_description, fmi3_token

        return fmi3_model_description(MODEL_NAME, fmi3_token(native_guid()),
                                      version=__version__, generation_tool=_TOOL,
                                      log_categories=LOG_CATEGORIES)
    root = fmi2_model_description(
        MODEL_NAME, native_guid(), version=__version__,
        generation_tool=_TOOL,
        cs_options={"canNotUseMemoryManagementFunctions": True},
        log_categories=LOG_CATEGORIES)
    files = SubElement(root.find("CoSimulation"), "SourceFiles")
    for name in sources:
        SubElement(files, "File", {"name": name})
    indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


def build_native_controller_fmu(out_path: str | Path, fmi_version: int = 2, *,
                                cc: str | None = None) -> Path:
    """Compile the native controller and package ``MRPQuadController.fmu``.

    Parameters
    ----------
    out_path : path-like
        A folder (created if needed; the FMU is ``<folder>/MRPQuadController.fmu``) or a file
        name ending in ``.fmu``. An existing file is replaced.
    fmi_version : {2, 3}
        FMI version of the FMU (both Co-Simulation only).
    cc : str, optional
        C compiler; default ``$CC`` or ``gcc``.

    Returns
    -------
    Path
        The written FMU.

    Raises
    ------
    FmuBuildError
        Compiler or FMI headers missing, or the compilation failed.
    ValueError
        Unsupported ``fmi_version``.
    """
    if fmi_version not in GLUE:
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    import fmpy

    out_path = Path(out_path)
    dest = out_path if out_path.suffix == ".fmu" else out_path / f"{MODEL_NAME}.fmu"
    dest.parent.mkdir(parents=True, exist_ok=True)
    cc = cc or os.environ.get("CC") or "gcc"
    sources = tuple(GLUE[fmi_version] if f == GLUE[2] else f for f in SOURCE_FILES)
    names = [Path(f).name for f in sources]
    platform = fmpy.platform if fmi_version == 2 else fmpy.platform_tuple
    lib = f"binaries/{platform}/{MODEL_NAME}{fmpy.sharedLibraryExtension}"
    with tempfile.TemporaryDirectory(prefix=".mrpq-native-", dir=dest.parent) as tmp:
        root = Path(tmp)
        (root / "sources").mkdir()
        (root / lib).parent.mkdir(parents=True)
        for f in sources + HEADER_FILES:
            shutil.copyfile(_source_path(f), root / "sources" / Path(f).name)
        (root / "sources" / "buildDescription.xml").write_text(
            (NATIVE_DIR / "buildDescription.xml").read_text(encoding="utf-8")
            .replace("@GLUE@", GLUE[fmi_version]).replace("@FMI_VERSION@", f"{fmi_version}.0"),
            encoding="utf-8")
        (root / "modelDescription.xml").write_text(_model_description(names, fmi_version),
                                                   encoding="utf-8")
        compile_shared_library(cc, [root / "sources" / n for n in names], [root / "sources"],
                               root / lib)
        members = ["modelDescription.xml", lib, "sources/buildDescription.xml",
                   *[f"sources/{Path(f).name}" for f in sources + HEADER_FILES]]
        return write_fmu_archive(root, members, dest)
