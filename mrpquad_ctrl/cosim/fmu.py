"""FMU access for the master: :func:`check_fmu` and :class:`Slave`, an FMI 2.0 Co-Simulation
instance with its raw ctypes functions and its message log.
"""

from __future__ import annotations

import contextlib
import ctypes
import shutil
import sys
from pathlib import Path

from ..errors import CosimError, FMUFileError
from .names import FMI_STATUS_NAMES


def check_fmu(path, role: str = "FMU"):
    """Read and check an FMU file's model description before loading it.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    role : str
        Used in messages (``"controller"``, ``"plant"``).

    Returns
    -------
    fmpy.model_description.ModelDescription

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist or is not a file.
    FMUFileError
        ``path`` is not an FMU (not a zip archive, no readable ``modelDescription.xml``), is
        not an FMI 2.0 Co-Simulation FMU, or has no binary for this platform.
    """
    import zipfile

    from fmpy import platform, read_model_description, supported_platforms

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{role} FMU not found: {path}")
    if not zipfile.is_zipfile(path):
        raise FMUFileError(f"{role} FMU {path} is not an FMU (not a zip archive)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception / XML errors
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FMUFileError(f"{role} FMU {path} has no readable modelDescription.xml "
                           f"({msg})") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FMUFileError(f"{role} FMU {path} is not an FMI 2.0 Co-Simulation FMU "
                           f"(fmiVersion {md.fmiVersion})")
    if platform not in supported_platforms(str(path)):
        raise FMUFileError(f"{role} FMU {path} has no binary for platform {platform}")
    return md


class Slave:
    """One ``FMU2Slave`` instance: name lookup, a log sink, raw ctypes functions, clean-up.

    The FMU is extracted to a temporary folder that :meth:`close` removes.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    instance_name : str
        FMI instance name.
    log : list
        Receives the FMU's log messages.
    logging_on : bool
        Ask the FMU for debug logging.

    Attributes
    ----------
    fmu : fmpy.fmi2.FMU2Slave
        The instance (set-up calls).
    c : ctypes.c_void_p
        Its ``fmi2Component``, the first argument of the functions of :meth:`raw`.
    """

    def __init__(self, path, instance_name: str, log: list, logging_on: bool = False) -> None:
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.path = Path(path)
        self.md = check_fmu(self.path, instance_name)
        self.name = instance_name
        self.vars = {v.name: v for v in self.md.modelVariables}
        self._log = log
        self._alive = False
        self.dir = extract(str(self.path))

        def _logger(env, inst, status, category, message):
            # ``message`` is the FMU's printf format; both FMUs used here pass the text with
            # no variadic arguments (the C plant escapes '%' as '%%')
            text = message.decode("utf-8", "replace").replace("%%", "%") if message else ""
            self._log.append((inst.decode("utf-8", "replace") if inst else instance_name,
                              FMI_STATUS_NAMES[status] if 0 <= status < 6 else str(status),
                              category.decode("utf-8", "replace") if category else "", text))

        # No fmpy.logging.addLoggerProxy here: that proxy keeps ONE process-global target, so
        # registering this per-instance closure would redirect every other fmpy FMU's messages
        # here and leave a dangling pointer once this instance is freed (seen: a segfault in a
        # later, unrelated FMU's fmi2SetReal error message).
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb, self._logger_fn = cb, _logger  # keep the callbacks alive
        try:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier,
                                 instanceName=instance_name)
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception as exc:
            shutil.rmtree(self.dir, ignore_errors=True)
            raise CosimError(f"{self.path.name}: cannot instantiate: {exc} -- "
                             f"{self.messages()}") from exc
        self._alive = True
        self.c = ctypes.c_void_p(self.fmu.component)

    def raw(self, name: str):
        """The FMI function ``name`` as a bare ctypes function (hot loop; no fmpy wrapper).

        It has no ``argtypes`` (ctypes then converts nothing and checks nothing: about a
        third of the cost of a call through fmpy's typed function here), so every argument
        must already have its C type: :attr:`c` for the instance, ``ctypes.c_size_t`` for
        counts, ``ctypes.c_double`` for times, ctypes arrays for value references and
        values, a Python int for an ``fmi2Boolean``. The result is the ``fmi2Status``.

        Parameters
        ----------
        name : str
            E.g. ``"fmi2GetReal"``.

        Returns
        -------
        ctypes function pointer
        """
        dll = self.fmu.dll
        fn = dll._FuncPtr((name, dll))
        fn.restype = ctypes.c_int
        return fn

    def vrs(self, names) -> ctypes.Array:
        """ctypes array of the value references of ``names`` (all must exist).

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        ctypes.Array
        """
        missing = [n for n in names if n not in self.vars]
        if missing:
            raise CosimError(f"{self.path.name} has no variable(s) {missing}")
        return (ctypes.c_uint * len(names))(*[self.vars[n].valueReference for n in names])

    def set_values(self, values: dict) -> None:
        """Set variables by name with the setter of their type.

        Parameters
        ----------
        values : dict
            Variable name -> value.
        """
        for name, value in values.items():
            var = self.vars.get(name)
            if var is None:
                raise CosimError(f"{self.path.name} has no variable {name!r}")
            vr = [var.valueReference]
            if var.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])

    def messages(self) -> str:
        """This instance's logged messages with a status other than ok, joined.

        Returns
        -------
        str
        """
        return "; ".join(f"[{s}] {m}" for i, s, c, m in self._log if i == self.name
                         and s != "ok") or "(no log message)"

    def close(self) -> None:
        """Terminate, free the instance and remove the extracted files (idempotent)."""
        if self._alive:
            self._alive = False
            for call in (self.fmu.terminate, self.fmu.freeInstance):
                with contextlib.suppress(Exception):  # best effort: the run is over
                    call()
        res = str(Path(self.dir) / "resources")
        # pythonfmu puts the resources folder on sys.path; do not leave dead entries behind
        for entry in list(sys.path):
            if entry.rstrip("/\\") == res or entry.startswith(res + "/"):
                sys.path.remove(entry)
        shutil.rmtree(self.dir, ignore_errors=True)
