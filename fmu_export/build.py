"""Build ``MRPQuadController.fmu`` (FMI 2.0 Co-Simulation) from :mod:`mrpquad_fmu.slave`.

The FMU contains

* ``resources/mrpquad_controller_<hash>.py`` -- :mod:`mrpquad_fmu.slave` under a module name
  hashed from its own source and the law's fingerprint (two different builds in one process
  never share a module, pythonfmu #228; identical builds share identical code);
* ``resources/mrpquad_fmu_build.json`` -- versions, build time and the fingerprint of the
  ``mrpquad_ctrl`` sources the FMU was built against (checked at instantiation);
* ``resources/pythonfmu/`` and ``binaries/<platform>/MRPQuadController.so|dll`` -- pythonfmu's
  runtime; on Linux ``binaries/linux64/MRPQuadController.so`` is instead a small C guard
  (``fmu_export/guard/guard.c``, compiled at build time) in front of pythonfmu's binary, which
  is kept beside it as ``MRPQuadController_pythonfmu.so`` (:func:`install_guard`);
* ``modelDescription.xml`` written by :func:`mrpquad_fmu.slave.model_description` (units, start
  values, ``ModelStructure`` with Outputs and InitialUnknowns);
* ``documentation/externalDependencies.txt`` (FMI 2.0 section 2.2.1: the FMU's external
  dependencies) -- what the host must provide (:func:`external_dependencies`).

The control law itself is *not* bundled: the slave imports the installed ``mrpquad_ctrl``
(see the module docs of :mod:`mrpquad_fmu.slave` for why).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import shutil
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from mrpquad_ctrl.fmi import MODEL_NAME

__all__ = ["GUARD_SOURCE", "REAL_BINARY", "build_controller_fmu", "external_dependencies",
           "install_guard", "slave_module_name"]

#: Where the FMU says what its host must provide (FMI 2.0 section 2.2.1).
EXTERNAL_DEPENDENCIES_FILE = "documentation/externalDependencies.txt"

_SLAVE_SRC = Path(__file__).with_name("slave.py")
#: The C source of the guard layer in front of pythonfmu's binary (Linux).
GUARD_SOURCE = Path(__file__).with_name("guard") / "guard.c"
#: File name pythonfmu's binary gets in ``binaries/linux64/`` when the guard takes its place.
REAL_BINARY = f"{MODEL_NAME}_pythonfmu.so"


def slave_module_name() -> str:
    """Module name of the slave script inside the FMU.

    Returns
    -------
    str
        ``mrpquad_controller_<hash>``, the hash of the slave's source and the law's
        fingerprint (two different builds in one process never share a module).
    """
    from .slave import law_fingerprint  # pythonfmu is imported only for a build

    h = hashlib.sha256(_SLAVE_SRC.read_bytes())
    h.update(law_fingerprint().encode())
    return f"mrpquad_controller_{h.hexdigest()[:12]}"


def external_dependencies(info: dict) -> str:
    """The text of the FMU's ``documentation/externalDependencies.txt``.

    Parameters
    ----------
    info : dict
        The build record (``resources/mrpquad_fmu_build.json``): ``mrpquad_version``,
        ``python``, ``pythonfmu_version``.

    Returns
    -------
    str
    """
    return f"""\
{MODEL_NAME}.fmu -- external dependencies
{"=" * (len(MODEL_NAME) + 29)}

This FMU is a pythonfmu {info["pythonfmu_version"]} FMU: its binary embeds a Python interpreter
and runs the slave script in resources/. The control law is NOT bundled; the host must
provide:

1. A CPython {info["python"].rsplit(".", 1)[0]} interpreter (the one the FMU was built with:
   {info["python"]}) in which these packages are importable:
   - mrpquad {info["mrpquad_version"]} (import name mrpquad_ctrl), the version this FMU was
     built against (a different law source is reported with a warning at instantiation,
     and the installed law then runs);
   - numpy, scipy and numba (mrpquad's dependencies).
2. In a host that is not itself Python (a C/C++ tool such as fmusim, the FMU Compliance
   Checker or OMSimulator), the Python runtime library libpython{info["python"].rsplit(".", 1)[0]}
   (.so / .dll) must be loadable by the FMU's binary (e.g. LD_PRELOAD it on Linux) and
   PYTHONPATH / PYTHONHOME must point at the interpreter's packages. Without it the binary
   fails to load (undefined Python symbols). With an editable install of mrpquad
   (pip install -e), site-packages holds only a .pth hook that a PYTHONPATH entry does not
   run: PYTHONPATH must then also name the source tree (the folder that holds
   mrpquad_ctrl/, models/ and fmu_export/).{_editable_note(info)}
3. Time at the first instantiation: the law's numba kernels compile once per machine
   (about 5 s with an empty numba cache); later instantiations take about 0.6 s, most of
   it importing numpy and numba. The cache goes where mrpquad caches, or into the
   extracted resources/numba_cache if that is not writable.

For a host without Python use the native controller FMU instead
(`mrpquad fmu build --native`): plain C, no external dependencies beyond libc and libm.
"""


def _editable_note(info: dict) -> str:
    """The source tree of an editable install recorded in ``info`` (``source_tree``), as a
    sentence for :func:`external_dependencies`; "" for a regular install."""
    tree = info.get("source_tree")
    if not tree:
        return ""
    return f"\n   This FMU was built from an editable install whose source tree is {tree}."


def _source_tree(package_dir: Path) -> str | None:
    """The folder above ``package_dir`` when it is not in a site-packages directory (an
    editable install or a plain checkout on sys.path), else None."""
    import site

    sites = [Path(p).resolve() for p in site.getsitepackages() + [site.getusersitepackages()]]
    root = package_dir.resolve().parent
    return None if any(root == s or s in root.parents for s in sites) else str(root)


def install_guard(fmu: Path, cc: str | None = None) -> str:
    """Put the C guard layer in front of pythonfmu's binary in ``fmu`` (rewritten in place).

    pythonfmu 0.7.0's binary aborts the host on a second ``fmi2FreeInstance`` of a component
    (C++ double delete), ignores ``fmuGUID`` and logs its own fatal line with a NULL category.
    The guard (:data:`GUARD_SOURCE`, see its header comment) becomes
    ``binaries/linux64/MRPQuadController.so`` and forwards every FMI 2.0 Co-Simulation
    function to pythonfmu's binary, renamed :data:`REAL_BINARY`, adding a registry of live
    components (an unknown or already freed component is ignored by ``fmi2FreeInstance`` and
    refused with ``fmi2Error`` by every other call), the GUID check (written in from
    ``modelDescription.xml``) and a logger wrapper that never passes a NULL category.

    Linux only: elsewhere the FMU is left unchanged. Without a working C compiler the FMU is
    left unchanged too, with a :class:`RuntimeWarning` (the guard is a hardening, the FMU works
    without it).

    Parameters
    ----------
    fmu : Path
        The FMU built by pythonfmu.
    cc : str, optional
        C compiler; default ``$CC`` or ``gcc``.

    Returns
    -------
    str
        What was done: ``"guarded"``, ``"not on this platform"`` or ``"unguarded: <why>"``.
    """
    if not sys.platform.startswith("linux"):
        return "not on this platform"
    from mrpquad_ctrl.errors import FmuBuildError
    from mrpquad_models.fmu_build import compile_shared_library

    binary = f"binaries/linux64/{MODEL_NAME}.so"
    with zipfile.ZipFile(fmu) as zf:
        members = {i.filename: (i, zf.read(i)) for i in zf.infolist()}
    if binary not in members:
        return "unguarded: no Linux binary in the FMU"
    guid = ET.fromstring(members["modelDescription.xml"][1]).get("guid", "")
    if not guid or any(c in guid for c in '"\\\n'):
        raise FmuBuildError(f"unexpected GUID {guid!r} in the FMU's modelDescription.xml")
    with tempfile.TemporaryDirectory(prefix="mrpquad_guard_") as td:
        out = Path(td) / f"{MODEL_NAME}.so"
        try:
            compile_shared_library(
                cc or os.environ.get("CC", "gcc"), [GUARD_SOURCE], [], out,
                extra=(f'-DMRPQ_GUID="{guid}"', f'-DMRPQ_REAL_LIB="{REAL_BINARY}"',
                       "-Wl,--no-as-needed", "-ldl"))
        except FmuBuildError as e:
            warnings.warn(f"{MODEL_NAME}.fmu built WITHOUT the C guard layer (a second "
                          f"fmi2FreeInstance aborts the host, a wrong GUID is accepted): {e}",
                          RuntimeWarning, stacklevel=3)
            return f"unguarded: {e}"
        guard = out.read_bytes()
    real = f"binaries/linux64/{REAL_BINARY}"
    members[real] = (real, members.pop(binary)[1])
    members[binary] = (binary, guard)
    tmp = fmu.with_name(f".{fmu.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for info, data in members.values():
            zf.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
    os.replace(tmp, fmu)
    return "guarded"


def build_controller_fmu(out_dir: str | Path = ".", filename: str | None = None) -> Path:
    """Build the controller FMU.

    Parameters
    ----------
    out_dir : str or Path
        Folder to write into (created if needed).
    filename : str, optional
        File name; default ``MRPQuadController.fmu``.

    Returns
    -------
    Path
        The written ``.fmu`` file.

    Notes
    -----
    On Linux the FMU's binary is the C guard layer of :func:`install_guard` (compiled with
    ``$CC`` or ``gcc``); without a working compiler the FMU is built unguarded with a
    :class:`RuntimeWarning`.

    Examples
    --------
    >>> import tempfile
    >>> from mrpquad_fmu import build_controller_fmu
    >>> build_controller_fmu(tempfile.mkdtemp()).name
    'MRPQuadController.fmu'
    """
    from mrpquad_ctrl.errors import require_optional

    require_optional("pythonfmu", "fmu", "building the pythonfmu controller FMU (or use the "
                     "native one: mrpquad fmu build --native)")
    from pythonfmu import FmuBuilder
    from pythonfmu import __version__ as pfmu_version

    from .slave import BUILD_INFO_FILE, law_fingerprint

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / (filename or f"{MODEL_NAME}.fmu")
    module = slave_module_name()
    import mrpquad_ctrl

    info = {
        "model": MODEL_NAME,
        "slave_module": module,
        "law_fingerprint": law_fingerprint(),
        "law_package": str(Path(mrpquad_ctrl.__file__).parent),
        "source_tree": _source_tree(Path(mrpquad_ctrl.__file__).parent),
        "mrpquad_version": getattr(mrpquad_ctrl, "__version__", "unknown"),
        "pythonfmu_version": pfmu_version,
        "python": sys.version.split()[0],
        "built": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"),
    }
    with tempfile.TemporaryDirectory(prefix="mrpquad_fmu_") as td:
        tdir = Path(td)
        script = tdir / f"{module}.py"
        shutil.copyfile(_SLAVE_SRC, script)
        info_file = tdir / "data" / BUILD_INFO_FILE
        info_file.parent.mkdir()
        info_file.write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
        try:
            fmu = FmuBuilder.build_FMU(
                script, dest=dest, project_files=[info_file],
                canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        finally:
            # the builder leaves the script's folder on sys.path and the module imported;
            # drop both so a later load of the FMU in this process imports the packaged copy
            while str(tdir) in sys.path:
                sys.path.remove(str(tdir))
            sys.modules.pop(module, None)
    fmu = Path(fmu)
    install_guard(fmu)
    with zipfile.ZipFile(fmu, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(EXTERNAL_DEPENDENCIES_FILE, external_dependencies(info))
    return Path(fmu)
