"""MRPQuadController: the MRP hybrid backstepping law as an FMI 2.0 Co-Simulation slave.

This file is the pythonfmu slave script. :func:`mrpquad_fmu.build_controller_fmu` copies it
into the FMU's ``resources/`` under a content-hashed module name
(``mrpquad_controller_<hash>.py``), so two different builds loaded in one process never share a
module (pythonfmu upstream #228). It is also importable as :mod:`mrpquad_fmu.slave` so the slave
logic can be unit-tested without an FMI host.

Where the law comes from
------------------------
The slave imports the **installed** ``mrpquad_ctrl`` package (``hybrid.HybridController``,
the one sampled hybrid controller every loop uses; ``fmi``, the interface table;
``params.ControllerParams``; ``trajectory``): the FMU carries no copy of the law or of the
sampled step. Reasons (see docs/guide/fmu.md):

* a bundled copy of ``mrpquad_ctrl`` in ``resources/`` would be silently shadowed by a host that
  already imported the package (the co-simulation master, any Python tool using mrpquad), so
  the bundled code would not be what runs; and if the FMU were loaded first it would become the
  host's ``mrpquad_ctrl`` (a partial, possibly stale package) -- both traps are avoided by
  having exactly one copy per interpreter;
* the numba kernels then cache where the installed package caches (its ``__pycache__``, or
  numba's user-wide cache), so a new extraction of the FMU does not recompile (first
  instantiation on a machine ≈ 5 s with an empty cache, later ones ≈ 0.6 s including the
  numpy / numba imports of a fresh process, measured on 2 busy cores); only if neither place is writable is ``NUMBA_CACHE_DIR`` pointed into the
  extracted ``resources/numba_cache`` (``MRPQUAD_FMU_NUMBA_CACHE=resources`` forces that).

The FMU records a fingerprint of the law's source files at build time
(``resources/mrpquad_fmu_build.json``); at instantiation it compares it with the imported
package and logs a warning naming both if they differ (the FMU then runs the installed law).
The interface (variables, value references, exchange semantics) is frozen in this bundled
script, consistent with the FMU's ``modelDescription.xml``.

Variables (FMI structured names are 1-based; the Python contract of :mod:`mrpquad_ctrl.signals`
is 0-based: FMU ``p[1]`` is ``p[0]``, ``q[1]`` the scalar part ``q[0]``, ...)
------------------------------------------------------------------------------------------------
inputs (Real, continuous)
    measured state ``p[1..3]`` (m), ``v[1..3]`` (m/s), ``q[1..4]`` (unit quaternion body ->
    inertial, Hamilton, scalar first; start 1, 0, 0, 0), ``w[1..3]`` (rad/s, body); reference
    ``pd[1..3]``, ``vd[1..3]``, ``ad[1..3]``, ``jd[1..3]``, ``sd[1..3]``, ``qr[1..4]`` (start
    identity), ``wr[1..3]``, ``dwr[1..3]`` (read only when ``reference = external``).
outputs (discrete: piecewise constant between communication points)
    ``T`` (N), ``tau[1..3]`` (N m), diagnostics ``p_err_norm`` (m), ``theta_err_norm``,
    ``V2``, and the Integers ``mrp_set`` (+1 / -1) and ``n_jumps``.
parameters
    tunable (a change takes effect at the next doStep, after validation; an invalid value makes
    that doStep return ``fmi2Discard`` with the message): gains ``k_p, k_v, k_omega, k_theta,
    k_b, M_p, M_v, delta, k_q``, the model ``m, Jxx, Jyy, Jzz, Jxy, Jxz, Jyz, g``, the Integers
    ``jump_rule`` (1 paper, 2 v2_decrease) and ``yaw_rate`` (1 exact, 2 paper); fixed
    (structural, set before ``fmi2ExitInitializationMode``): ``reference`` (1 external, 2 the
    paper's trajectory, 3 hover), ``hover_x, hover_y, hover_z, hover_yaw`` and
    ``mrp_set_start`` (0 shortest set, +1, -1). With ``reference`` 2 or 3 the FMU needs only
    the measured-state inputs.

Exchange semantics (one communication step ``[t, t + dt)``)
---------------------------------------------------------
``doStep(t, dt)`` reads the inputs currently set (the measured state at ``t`` and, if external,
the reference at ``t``; otherwise it samples its own reference at ``t``), lifts the measured
and reference quaternions to the sign continuous with the previous step, applies the jump rule
(at most one switch of the MRP set), evaluates the law and sets the outputs. A master holds
those outputs over ``[t, t + dt)``: with the order *plant outputs -> controller inputs ->
controller doStep(t) -> controller outputs -> plant inputs -> plant doStep(t)* this is exactly
the sampled-data loop of :func:`mrpquad_ctrl.simulate_sampled`. In FMI terms the outputs have
no direct feedthrough (``ModelStructure/Outputs`` dependencies are empty): they change only in
doStep. During initialization the outputs are computed from the current inputs (a preview in
the initial MRP set, no memory committed), so a master that propagates initial values
(e.g. libcosim) starts with consistent commands.

Hybrid memory (the FMU state)
-----------------------------
The MRP set ``h`` (0 until the first step, which picks ``mrp_set_start`` or the shortest set),
the jump counter, and the last measured and reference quaternions used for the sign lift.
``fmi2GetFMUstate`` / ``fmi2SetFMUstate`` (and serialisation) cover all of it together with
every variable value.

Errors
------
A NaN / inf input, a non-unit quaternion or a singular evaluation makes doStep return
``fmi2Discard`` with an error message in the log; outputs and memory keep their last values
and the instance stays usable. Invalid parameters (e.g. ``k_v = 5``, a NaN gain, ``J`` not
positive definite, or a code out of range such as ``jump_rule = 7`` / ``reference = 9``) are
accepted by the setters and fail ``fmi2ExitInitializationMode`` with a message naming the
parameter; pythonfmu 0.7.0 reports every Python exception as ``fmi2Fatal`` (it has no path to
``fmi2Error``); a later doStep of that instance is discarded with the same message, and
terminate / free stay safe. An invalid tunable change during the run (including a code out
of range) makes the next doStep return ``fmi2Discard`` with the message. Calls the FMU must
refuse outright (an unknown value reference, a wrong type, setting an output or a fixed
parameter after initialization) fail with ``fmi2Fatal`` and a logged message naming the
reference / variable; every exception raised into pythonfmu is compensated for its
reference-count bug (``_pin_before_raise``), so the host survives them. The FMU has no Boolean
or String variables: ``fmi2Get/SetBoolean`` and ``fmi2Get/SetString`` with any reference fail
the same way (pythonfmu's default accessors raised uncompensated exceptions: SIGSEGV later).
Every message the slave logs has a category (``logStatus...``); the extra "Fatal py exception
encountered" line pythonfmu adds for a raised exception has a NULL category (its code, not
changeable from the slave), which the C guard layer (see *C guard layer* below) replaces by the
category of the status (``logStatusFatal``) before the host sees it. A value reference >= 2**31 (which pythonfmu hands over as a
negative C ``int``) is refused like any unknown one.

FMU state: ``fmi2SetFMUstate`` validates the state fully (keys and types, the hybrid memory
through ``HybridMemory.from_dict``, one value of the right type per variable) and refuses an
invalid one with the reason, the instance unchanged. ``fmi2DeSerializeFMUstate`` of bytes that
are not a serialized state of this FMU (random or truncated bytes, another FMU's state, a
pickle) returns ``fmi2OK`` with a placeholder that ``fmi2SetFMUstate`` then refuses with the
reason: pythonfmu calls the deserializer on the slave class, so an exception there could not be
compensated for the calling instance (it crashed the host later).

C guard layer
-------------
Three faults sit in pythonfmu 0.7.0's C++ binary, out of the slave's reach: its
``fmi2Instantiate`` ignores ``fmuGUID`` (it passes only ``instance_name``, ``resources``,
``logger`` and ``visible`` to the slave), a second ``fmi2FreeInstance`` of a component is a C++
double delete (glibc aborts the host), and its own fatal line has a NULL category (a host that
calls ``strlen`` on it, such as OMSimulator, crashes). On Linux the FMU's
``binaries/linux64/MRPQuadController.so`` is therefore a small C guard (``fmu_export/guard/
guard.c``, compiled at build time) that loads pythonfmu's binary, kept beside it as
:data:`GUARDED_BINARY`, and forwards every FMI 2.0 Co-Simulation function to it. The guard
refuses a wrong GUID (an error naming both GUIDs, ``fmi2Instantiate`` returns NULL), keeps a
registry of live components (a free of an unknown or already freed component is ignored, any
other call with one returns ``fmi2Error``) and hands pythonfmu a logger wrapper that never
passes a NULL category on. Other platforms, and a build without a C compiler (a warning), get
pythonfmu's binary alone and keep these three limits (``tests/test_fmu_bad_calls.py``).

Error messages and ``loggingOn``
--------------------------------
pythonfmu 0.7.0's binary forwards the slave's log queue to the host only while debug logging is
on (``loggingOn`` of ``fmi2Instantiate`` / ``fmi2SetDebugLogging``); with it off every message
is dropped, errors included, and a host such as ``fmpy.simulate_fmu`` (``debug_logging=False``
by default) sees only "status 4 (fatal)". FMI 2.0 makes ``loggingOn`` switch *debug* logging;
an FMU reports why a call failed through the logger callback regardless (the Reference FMUs
and this project's C FMUs do). So messages with status discard, error or fatal that pythonfmu
would drop are handed to the host's logger callback directly (:class:`_DirectLogger`, which
reads the callback from pythonfmu's logger object after checking its layout); where that
layout cannot be confirmed they go to ``sys.stderr``. With debug logging on nothing changes.

Process exit
------------
pythonfmu 0.7.0's binary double-frees a static at process exit (Linux), which aborts roughly
every second Python process that used the FMU *after* its work is done; the slave registers an
``atexit`` hook that defuses it (:func:`_guard_pythonfmu_exit`).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import importlib.util
import json
import math
import os
import sys
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Integer, Real

from mrpquad_ctrl.fmi import (
    CODES,
    MODEL_NAME,
    N_FMI_REF,
    N_FMI_STATE,
    VARIABLES,
    VR,
    Var,
    fmi2_model_description,
    params_from_values,
)

#: Source files of mrpquad_ctrl the controller FMU executes (law, jump rule, parameters,
#: references and their helpers); their hash is the build fingerprint.
LAW_SOURCES = ("law.py", "hybrid.py", "params.py", "rotations.py", "signals.py", "errors.py",
               "trajectory.py", "fmi.py")
BUILD_INFO_FILE = "mrpquad_fmu_build.json"
#: pythonfmu's binary in ``binaries/linux64/`` of an FMU whose binary is the C guard layer
#: (``fmu_export/guard/guard.c``, :func:`mrpquad_fmu.build.install_guard`).
GUARDED_BINARY = f"{MODEL_NAME}_pythonfmu.so"


def _writable_dir(d: Path) -> bool:
    """Whether files can be created in ``d`` (created if missing)."""
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".mrpquad_probe_{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def _configure_numba_cache(resources: Path) -> str:
    """Make sure the law's numba kernels can cache; return where (for the log).

    Must run before ``mrpquad_ctrl.law`` is first imported in the process (the cache locator is
    chosen when the ``@njit(cache=True)`` decorators run). Order: ``NUMBA_CACHE_DIR`` if set;
    the installed package's ``__pycache__``; numba's user-wide cache; else (or with
    ``MRPQUAD_FMU_NUMBA_CACHE=resources``) ``<resources>/numba_cache``.
    """
    if "mrpquad_ctrl.law" in sys.modules:
        return "host process (law already imported)"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return f"NUMBA_CACHE_DIR={os.environ['NUMBA_CACHE_DIR']}"
    target = None
    if os.environ.get("MRPQUAD_FMU_NUMBA_CACHE", "") == "resources":
        target = resources / "numba_cache"
    else:
        spec = importlib.util.find_spec("mrpquad_ctrl")
        if spec is not None and spec.origin and _writable_dir(Path(spec.origin).parent
                                                              / "__pycache__"):
            return "package __pycache__"
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        if _writable_dir(Path(xdg) / "numba"):
            return "numba user-wide cache"
        target = resources / "numba_cache"
    target.mkdir(parents=True, exist_ok=True)
    if "numba" in sys.modules:
        import numba

        numba.config.CACHE_DIR = str(target)
    else:
        os.environ["NUMBA_CACHE_DIR"] = str(target)
    return f"FMU resources ({target})"


_EXIT_GUARDED: set[str] = set()


def _guard_pythonfmu_exit(resources: Path) -> str:
    """Work around pythonfmu 0.7's double free at process exit (Linux, Python host).

    The FMU binary keeps its ``PyState`` in a static ``std::shared_ptr`` and also resets it
    from an ELF destructor (``finalizePythonInterpreter``). The binary exports GNU-unique
    symbols, so ``dlclose`` never unloads it; at process exit the C++ static destructor runs
    first and the ELF destructor then releases the already destroyed pointer a second time:
    a double free that glibc reports ("corrupted double-linked list", SIGABRT) in about half
    of the runs, *after* the host's work is done (measured with valgrind; an exit code 134 in
    CI). Calling the exported ``finalizePythonInterpreter`` from a Python ``atexit`` hook
    resets the pointer while everything is alive, so both exit-time releases become no-ops.
    Live instances hold their own reference, and in a Python host ``PyState`` owns no
    interpreter (its worker thread has already returned), so the call has no other effect.
    Skipped when the interpreter is embedded in a non-Python host (``/proc/self/exe`` is not
    ``sys.executable``): there pythonfmu itself finalizes Python in that destructor.
    """
    if not sys.platform.startswith("linux"):
        return "exit guard: not needed on this platform"
    binaries = resources.parent / "binaries" / "linux64"
    # pythonfmu's binary: behind the C guard layer (GUARDED_BINARY) or, in an FMU built
    # without the guard (or before it existed), the FMU's binary itself
    lib = binaries / GUARDED_BINARY
    if not lib.is_file():
        lib = binaries / f"{MODEL_NAME}.so"
    key = str(lib)
    if key in _EXIT_GUARDED:
        return "exit guard: installed"
    if not lib.is_file():
        return "exit guard: not packaged"
    try:
        embedded = os.path.realpath("/proc/self/exe") != os.path.realpath(sys.executable)
    except OSError:
        embedded = True
    if embedded:
        return "exit guard: skipped (embedded interpreter)"
    import atexit
    import ctypes

    try:
        fn = ctypes.CDLL(key).finalizePythonInterpreter
    except (OSError, AttributeError):
        return "exit guard: unavailable (binary without finalizePythonInterpreter)"
    fn.argtypes, fn.restype = [], None
    atexit.register(fn)
    _EXIT_GUARDED.add(key)
    return "exit guard: installed"


def law_fingerprint(package_dir: Path | None = None) -> str:
    """sha256 of :data:`LAW_SOURCES` of the ``mrpquad_ctrl`` package (the installed one).

    Parameters
    ----------
    package_dir : Path, optional
        The ``mrpquad_ctrl`` folder (default: the installed one).

    Returns
    -------
    str
        Hex digest.
    """
    if package_dir is None:
        spec = importlib.util.find_spec("mrpquad_ctrl")
        package_dir = Path(spec.origin).parent
    h = hashlib.sha256()
    for name in LAW_SOURCES:
        h.update(name.encode())
        h.update((Path(package_dir) / name).read_bytes())
    return h.hexdigest()


_N_X, _N_R = N_FMI_STATE, N_FMI_REF
_VR_T = VR["T"]
_VR_PERR, _VR_THERR, _VR_V2 = VR["p_err_norm"], VR["theta_err_norm"], VR["V2"]
_VR_H, _VR_NJ = VR["mrp_set"], VR["n_jumps"]


class _ValueView:
    """The slave's value list read by FMI name (for :func:`params_from_values`)."""

    __slots__ = ("_val",)

    def __init__(self, val: list) -> None:
        self._val = val

    def __getitem__(self, name: str):
        return self._val[VR[name]]

    def __contains__(self, name: str) -> bool:
        return name in VR


# set permissions: 0 free (input), 1 tunable parameter, 2 fixed parameter, 3 not settable
_PERM = [0 if v.causality == "input" else 1 if v.variability == "tunable"
         else 2 if v.causality == "parameter" else 3 for v in VARIABLES]
_IS_REAL = [v.type == "Real" for v in VARIABLES]
_IS_INT = [v.type == "Integer" for v in VARIABLES]


def _unknown_vrs(call: str, vrs) -> str:
    """The message for the value references in ``vrs`` this FMU does not have ('' if none).

    References are shown unsigned (pythonfmu hands them over as a signed C ``int``).
    """
    bad = [vr & 0xFFFFFFFF for vr in vrs if not 0 <= vr < len(VARIABLES)]
    if not bad:
        return ""
    return f"{call}: value reference(s) {bad} do not exist (this FMU has 0 .. {len(VARIABLES) - 1})"


# ---- FMU state validation ------------------------------------------------------------------
#: every value ``MRPQuadController._mode`` takes
_MODES = ("instantiated", "init", "step", "terminated", "not initialized (invalid parameters)",
          "not initialized (initialization failed)")
_STATE_KEYS = frozenset(("val", "mode", "memory", "start_time"))
#: Optional key of a state: the last communication point (end of the last step; None
#: before the first), so that a restored state steps on from where it was saved.
_STATE_TIME = "time"


def _checked_state(state) -> tuple:
    """Validate an FMU state (the dict of :meth:`MRPQuadController._get_fmu_state`).

    Returns
    -------
    tuple
        ``(val, mode, memory, start_time, time)`` ready to commit: a fresh value list with
        Reals as float, the mode, a :class:`mrpquad_ctrl.hybrid.HybridMemory`, the start
        time and the last communication point (``None`` if not recorded).

    Raises
    ------
    ValueError
        Naming the first problem: not a dict with exactly the keys ``val, mode, memory,
        start_time`` (and optionally ``time``, a finite number or null); ``val`` not a list of one number per variable (an Integer an int, a Real
        an int or float, never a bool); an unknown mode; a memory that
        ``HybridMemory.from_dict`` refuses (``StateError``); a start time that is not a
        finite number.
    """
    from mrpquad_ctrl.hybrid import HybridMemory

    if not isinstance(state, dict) or set(state) - {_STATE_TIME} != _STATE_KEYS:
        keys = sorted(map(str, state)) if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"expected a dict with the keys {sorted(_STATE_KEYS)}, got {keys}")
    raw = state["val"]
    if not isinstance(raw, list) or len(raw) != len(VARIABLES):
        n = len(raw) if isinstance(raw, list) else type(raw).__name__
        raise ValueError(f"'val' must be a list of {len(VARIABLES)} values, got {n}")
    val = []
    for var, x in zip(VARIABLES, raw):
        ok = (isinstance(x, int) if var.type == "Integer" else isinstance(x, (int, float)))
        if not ok or isinstance(x, bool):
            raise ValueError(f"'val' entry of {var.name!r} ({var.type}) is {x!r}")
        val.append(x if var.type == "Integer" else float(x))
    mode = state["mode"]
    if mode not in _MODES:
        raise ValueError(f"unknown mode {mode!r}")
    try:
        memory = HybridMemory.from_dict(state["memory"])
    except (ValueError, TypeError) as exc:  # StateError, or numpy refusing the quaternions
        raise ValueError(f"invalid hybrid memory: {exc}") from exc
    t0 = state["start_time"]
    if isinstance(t0, bool) or not isinstance(t0, (int, float)) or not math.isfinite(t0):
        raise ValueError(f"'start_time' must be a finite number, got {t0!r}")
    te = state.get(_STATE_TIME)
    if te is not None and (isinstance(te, bool) or not isinstance(te, (int, float))
                           or not math.isfinite(te) or te < t0):
        raise ValueError(f"'time' must be null or a finite number >= start_time, got {te!r}")
    return val, mode, memory, float(t0), None if te is None else float(te)


class _RefusedState:
    """What ``fmi2DeSerializeFMUstate`` returns for bytes that are not a state of this FMU.

    pythonfmu calls the deserializer on the slave *class*, so an exception there cannot be
    compensated for the calling instance (:meth:`MRPQuadController._pin_before_raise`) and
    crashes the host later; the deserializer therefore never raises and returns this
    placeholder, which ``fmi2SetFMUstate`` refuses with the reason (and serializing it gives
    back the same bytes).
    """

    __slots__ = ("data", "reason")

    def __init__(self, data: bytes, reason: str):
        self.data, self.reason = data, reason


def model_description(model_name: str = MODEL_NAME, guid: str | None = None,
                      options: dict | None = None) -> Element:
    """The complete ``modelDescription.xml`` (:func:`mrpquad_ctrl.fmi.fmi2_model_description`
    with pythonfmu's log categories and capability flags).

    Parameters
    ----------
    model_name : str
        The model name.
    guid : str, optional
        The GUID (braces included).
    options : dict, optional
        pythonfmu capability flags to set.

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    from pythonfmu._version import __version__ as pfmu_version

    cs = {"needsExecutionTool": "true", "canNotUseMemoryManagementFunctions": "true"}
    cs.update(options or {})
    return fmi2_model_description(
        model_name, guid or f"{{{uuid.uuid4()}}}", version=_mrpquad_version(),
        generation_tool=f"mrpquad_fmu (pythonfmu {pfmu_version})", cs_options=cs,
        log_categories=Fmi2Slave.log_categories)


def _mrpquad_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mrpquad")
    except PackageNotFoundError:  # not installed as a distribution
        return "unknown"


# --------------------------------------------------------------------------------------
# The slave
# --------------------------------------------------------------------------------------


class _DirectLogger:
    """The host's ``fmi2CallbackLogger``, read from pythonfmu 0.7.0's logger object.

    The binary passes the address of its ``Fmi2Logger`` (a ``PyLogger``) to the slave as the
    ``logger`` keyword. Its layout (Itanium C++ ABI, libstdc++, 64 bit): vtable pointer,
    ``bool debugLogging_`` at 8, ``std::string instanceName_`` at 16 (data pointer, size),
    ``std::vector<std::string> categories_`` at 48 (three pointers), and
    ``const fmi2CallbackFunctions* f_`` at 72, whose first member is the logger and fifth the
    ``componentEnvironment``. The layout is used only if the object proves it: the string at
    16 must be this instance's name and the vector's pointers ordered; otherwise
    :attr:`ok` is False. (The upstream source, ``src/pythonfmu/Logger.hpp`` and ``fmi2.cpp``
    of NTNU-IHB/PythonFMU, gates every message on ``debugLogging_``.)

    Parameters
    ----------
    address : int or None
        The ``logger`` keyword pythonfmu gave the slave.
    instance_name : str
        The instance's name (the layout check).
    """

    _LOGGER_T = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                 ctypes.c_char_p, ctypes.c_char_p)

    def __init__(self, address, instance_name: str) -> None:
        self.ok = False
        #: True inside an FMU (pythonfmu gave an address); False for a slave made in Python
        self.hosted = isinstance(address, int) and address > 0
        self._flag = None
        if not self.hosted or sys.maxsize <= 2**32:
            return
        with contextlib.suppress(Exception):  # any doubt: not ok (stderr fallback)
            name = instance_name.encode()
            word = ctypes.c_uint64.from_address
            data, size = word(address + 16).value, word(address + 24).value
            begin, end, cap = (word(address + off).value for off in (48, 56, 64))
            funcs = word(address + 72).value
            if (size != len(name) or not data or ctypes.string_at(data, size) != name
                    or not begin <= end <= cap or (end - begin) % 32 or not funcs):
                return
            fn, env = word(funcs).value, word(funcs + 32).value
            if not fn:
                return
            self._flag = ctypes.c_bool.from_address(address + 8)
            self._fn, self._env, self._name = self._LOGGER_T(fn), env, name
            self.ok = True

    def debug_logging(self) -> bool:
        """pythonfmu's own flag: True if it forwards the log queue itself."""
        return bool(self._flag.value) if self.ok else False

    def __call__(self, status: int, category: str, msg: str) -> None:
        """Call the host's logger (``msg`` is escaped: the logger takes a printf format)."""
        self._fn(self._env, self._name, int(status), category.encode(),
                 msg.replace("%", "%%").encode("utf-8", "replace"))


class MRPQuadController(Fmi2Slave):
    """FMI 2.0 Co-Simulation slave running :class:`mrpquad_ctrl.hybrid.HybridController`.

    The methods below are pythonfmu's ``Fmi2Slave`` entry points (one per FMI 2.0 function);
    pythonfmu calls them, a user does not.

    Parameters
    ----------
    **kwargs
        pythonfmu's instantiation arguments (``instance_name``, ``resources``, ``logger``
        ...), passed to ``Fmi2Slave``.
    """

    author = "mrpquad"
    description = "MRP hybrid backstepping quadrotor controller"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._direct = _DirectLogger(kwargs.get("logger"), self.instance_name)
        self.modelName = MODEL_NAME
        res = kwargs.get("resources")
        self._resources = Path(res) if res else Path(__file__).resolve().parent
        cache_note = _configure_numba_cache(self._resources)
        try:
            import numpy as np

            from mrpquad_ctrl.hybrid import HybridController, HybridMemory
            from mrpquad_ctrl.law import LAW_SLICE
            from mrpquad_ctrl.params import ControllerParams
            from mrpquad_ctrl.trajectory import Hover, PaperTrajectory, check_accel_bound
        except ImportError as exc:
            raise ImportError(
                f"{MODEL_NAME}.fmu runs the control law of the Python package mrpquad "
                f"(mrpquad_ctrl), which the host's Python cannot import ({exc}); install "
                f"mrpquad (with numpy, scipy and numba) into the interpreter at "
                f"{sys.executable} / sys.path {sys.path}") from exc
        self._np = np
        self._Controller = HybridController
        self._Memory = HybridMemory
        self._Params = ControllerParams
        self._traj_classes = (PaperTrajectory, Hover)
        self._check_accel_bound = check_accel_bound
        self._th = LAW_SLICE["theta_err"]
        self._pe = LAW_SLICE["p_err"]
        self._v2 = LAW_SLICE["V2"].start

        self._val: list = [v.start if v.start is not None else (0.0 if v.type == "Real" else 0)
                           for v in VARIABLES]
        self._mode = "instantiated"
        self._t_end: float | None = None  # last communication point (end of the last step)
        self._prm = None  # ControllerParams in force
        self._dirty = True  # tunable parameters changed since the last validation
        self._traj = None  # internal reference (None: external)
        # the hybrid controller (its memory is the FMU's hidden state); built from the
        # parameters at initialization, rebuilt with the same memory when a tunable changes
        self._ctrl = None
        self._memory = HybridMemory()
        self._preview_stale = True
        for var in VARIABLES:
            self._register(var)
        self._notes = [f"numba cache: {cache_note}", _guard_pythonfmu_exit(self._resources)]
        self._check_build_info()

    # ---- registration (pythonfmu bookkeeping; the hot paths below bypass it) ------------
    def _register(self, var: Var) -> None:
        vr = var.vr
        caus = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
                "parameter": Fmi2Causality.parameter}[var.causality]
        varb = getattr(Fmi2Variability, var.variability)
        cls = Real if var.type == "Real" else Integer

        def getter(vr=vr):
            return self._val[vr]

        def setter(value, vr=vr):
            self._set_checked(vr, value)

        self.register_variable(cls(var.name, causality=caus, variability=varb,
                                   description=var.description, getter=getter,
                                   setter=None if var.causality == "output" else setter),
                               nested=False)

    def to_xml(self, model_options: dict | None = None) -> Element:
        """The model description (:func:`model_description`), units and structure included.

        Parameters
        ----------
        model_options : dict, optional
            pythonfmu's capability flags.

        Returns
        -------
        xml.etree.ElementTree.Element
        """
        return model_description(self.modelName, f"{{{self.guid}}}", model_options)

    def _check_build_info(self) -> None:
        info_path = self._resources / BUILD_INFO_FILE
        try:
            info = json.loads(info_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return  # not packaged (unit tests import this module directly)
        try:
            now = law_fingerprint()
        except (OSError, AttributeError) as exc:  # pragma: no cover - unreadable package
            self._notes.append(f"cannot fingerprint the installed mrpquad_ctrl: {exc}")
            return
        if now != info.get("law_fingerprint"):
            msg = (f"the installed mrpquad_ctrl law (fingerprint {now[:12]}, mrpquad "
                   f"{_mrpquad_version()}) differs from the one this FMU was built with "
                   f"({str(info.get('law_fingerprint'))[:12]}, mrpquad "
                   f"{info.get('mrpquad_version')}); running the installed law")
            self._notes.append(msg)
            self.log(msg, Fmi2Status.warning)

    # ---- errors ------------------------------------------------------------------------
    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None,
            debug=None) -> None:
        """pythonfmu's ``log``; a discard / error / fatal message also reaches a host that
        turned debug logging off (module docs, "Error messages and loggingOn").

        Parameters
        ----------
        msg : str
            The message.
        status : Fmi2Status
            Its FMI status.
        category : str, optional
            Log category (default from the status).
        debug : bool, optional
            Whether it is a debug message (pythonfmu's meaning).
        """
        super().log(msg, status, category)
        if status < Fmi2Status.discard or self._direct.debug_logging():
            return
        category = self.log_queue[-1].category or "logAll"
        if self._direct.ok:
            self._direct(status, category, msg)
        elif self._direct.hosted:
            print(f"[{Fmi2Status(status).name}] {msg}", file=sys.stderr)

    def _pin_before_raise(self) -> None:
        """Compensate pythonfmu 0.7's reference-count bug before raising into it.

        On a Python exception the binary calls ``cleanPyObject()``, which drops its
        references to the slave class, the instance and the log queue without clearing the
        pointers; ``fmi2FreeInstance`` drops them again. The second release frees objects
        still in use and the interpreter crashes later (SIGSEGV in the garbage collector at
        exit, measured in about 2 of 3 runs after one failed initialization). One extra
        reference per raise, taken here, balances the first release: the instance stays valid
        until ``fmi2FreeInstance`` (so terminate / free after an error are safe). Were the bug
        fixed, this would leak one instance per error, nothing worse.
        """
        import ctypes

        incref = ctypes.PYFUNCTYPE(None, ctypes.py_object)(("Py_IncRef", ctypes.pythonapi))
        for obj in (type(self), self, self.log_queue):
            incref(obj)

    def _fail(self, exc_type: type[Exception], msg: str) -> Exception:
        """Log ``msg`` as an error and return the exception to raise.

        pythonfmu turns a raised exception into ``fmi2Fatal`` with the text "unknown error",
        so the message must reach the host through the log first.
        """
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.error)
        self._pin_before_raise()
        exc = exc_type(msg)
        exc._mrpquad_pinned = True
        return exc

    def _escaping(self, exc: Exception, call: str, vrs=()) -> None:
        """Log and pin an exception about to propagate into pythonfmu from ``call``.

        Every exception that reaches the binary must be pinned exactly once
        (:meth:`_pin_before_raise`), or the instance is freed under the host's feet (an
        out-of-range value reference raised a bare ``IndexError`` here and crashed the host
        later). Exceptions from :meth:`_fail` are already logged and pinned.
        """
        if getattr(exc, "_mrpquad_pinned", False):
            return
        msg = _unknown_vrs(call, vrs) or f"{call} failed: {type(exc).__name__}: {exc}"
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.error)
        self._pin_before_raise()
        with contextlib.suppress(AttributeError):
            exc._mrpquad_pinned = True

    # ---- value access ------------------------------------------------------------------

    def _set_checked(self, vr: int, value) -> None:
        var = VARIABLES[vr]
        perm = _PERM[vr]
        if perm == 3:
            raise self._fail(ValueError, f"variable {var.name!r} (causality {var.causality}) "
                                         f"cannot be set")
        if perm == 2 and self._mode not in ("instantiated", "init"):
            raise self._fail(ValueError, f"fixed parameter {var.name!r} can only be set before "
                                         f"fmi2ExitInitializationMode")
        # values are validated with the other parameters (fmi2ExitInitializationMode, or the
        # next doStep for a tunable), so a coded Integer out of range behaves like k_v = 5
        self._val[vr] = float(value) if var.type == "Real" else int(value)
        if perm:
            self._dirty = True
        self._preview_stale = True

    def _check_vrs(self, vrs) -> None:
        """Refuse value references pythonfmu turned negative.

        The binary passes the unsigned ``fmi2ValueReference`` as a C ``int``: a reference
        >= 2**31 arrives negative, and Python's negative indexing would silently address
        the last variables (``fmi2SetInteger`` of 4294967295 set ``mrp_set_start``).
        """
        if vrs and min(vrs) < 0:
            raise IndexError("negative value reference")

    def _not_type(self, vr: int, typ: str) -> Exception:
        return self._fail(TypeError, f"variable {VARIABLES[vr].name!r} is not of type {typ}")

    def set_real(self, vrs, values):
        """``fmi2SetReal``: set inputs and parameters (refused outside their causality).

        Parameters
        ----------
        vrs : sequence of int
            Value references.
        values : sequence
            Values, one per reference.
        """
        val = self._val
        try:
            self._check_vrs(vrs)
            for vr, value in zip(vrs, values):
                if _PERM[vr] == 0 and _IS_REAL[vr]:
                    val[vr] = value
                elif _IS_REAL[vr]:
                    self._set_checked(vr, value)
                else:
                    raise self._not_type(vr, "Real")
        except Exception as exc:
            self._escaping(exc, "fmi2SetReal", vrs)
            raise
        finally:
            self._preview_stale = True

    def set_integer(self, vrs, values):
        """``fmi2SetInteger``: set the integer parameters (code tables).

        Parameters
        ----------
        vrs : sequence of int
            Value references.
        values : sequence
            Values, one per reference.
        """
        try:
            self._check_vrs(vrs)
            for vr, value in zip(vrs, values):
                if not _IS_INT[vr]:
                    raise self._not_type(vr, "Integer")
                self._set_checked(vr, value)
        except Exception as exc:
            self._escaping(exc, "fmi2SetInteger", vrs)
            raise

    def _maybe_preview(self) -> None:
        if self._mode == "init" and self._preview_stale:
            self._preview()

    def get_real(self, vrs):
        """``fmi2GetReal``.

        Parameters
        ----------
        vrs : sequence of int
            Value references.

        Returns
        -------
        list of float
        """
        try:
            self._check_vrs(vrs)
            self._maybe_preview()
            val = self._val
            out = []
            for vr in vrs:
                if not _IS_REAL[vr]:
                    raise self._not_type(vr, "Real")
                out.append(val[vr])
        except Exception as exc:
            self._escaping(exc, "fmi2GetReal", vrs)
            raise
        return out

    def get_integer(self, vrs):
        """``fmi2GetInteger``.

        Parameters
        ----------
        vrs : sequence of int
            Value references.

        Returns
        -------
        list of int
        """
        try:
            self._check_vrs(vrs)
            self._maybe_preview()
            out = []
            for vr in vrs:
                if not _IS_INT[vr]:
                    raise self._not_type(vr, "Integer")
                out.append(self._val[vr])
        except Exception as exc:
            self._escaping(exc, "fmi2GetInteger", vrs)
            raise
        return out

    # ---- Boolean / String access: this FMU has no such variables -----------------------
    def _refuse_type(self, call: str, typ: str, vrs) -> Exception:
        """Log and return (pinned) the refusal of a Boolean / String access to ``vrs``.

        pythonfmu's default accessors raise an unpinned ``TypeError`` / ``KeyError`` here,
        which freed the instance under the host (SIGSEGV at the next step or collection).
        """
        msg = _unknown_vrs(call, vrs) or (
            f"{call}: variable {VARIABLES[vrs[0]].name!r} is not of type {typ} (this FMU has "
            f"no {typ} variables)")
        return self._fail(TypeError, msg)

    def get_boolean(self, vrs):
        """``fmi2GetBoolean``: the FMU has no Boolean variables (refused).

        Parameters
        ----------
        vrs : sequence of int
            Value references.

        Returns
        -------
        list
        """
        if vrs:
            raise self._refuse_type("fmi2GetBoolean", "Boolean", vrs)
        return []

    def set_boolean(self, vrs, values):
        """``fmi2SetBoolean``: refused (no Boolean variables).

        Parameters
        ----------
        vrs : sequence of int
            Value references.
        values : sequence
            Values, one per reference.
        """
        if vrs:
            raise self._refuse_type("fmi2SetBoolean", "Boolean", vrs)

    def get_string(self, vrs):
        """``fmi2GetString``: the FMU has no String variables (refused).

        Parameters
        ----------
        vrs : sequence of int
            Value references.

        Returns
        -------
        list
        """
        if vrs:
            raise self._refuse_type("fmi2GetString", "String", vrs)
        return []

    def set_string(self, vrs, values):
        """``fmi2SetString``: refused (no String variables).

        Parameters
        ----------
        vrs : sequence of int
            Value references.
        values : sequence
            Values, one per reference.
        """
        if vrs:
            raise self._refuse_type("fmi2SetString", "String", vrs)

    # ---- parameters --------------------------------------------------------------------
    def _code(self, name: str) -> int:
        """The value of the coded Integer parameter ``name`` (raises ValueError if out of
        its range 1 .. len(codes))."""
        value = self._val[VR[name]]
        table = CODES[VARIABLES[VR[name]].codes]
        if not 1 <= value <= len(table):
            items = ", ".join(f"{k + 1} {item}" for k, (item, _) in enumerate(table))
            raise ValueError(f"{name} must be one of {items}; got {value}")
        return value

    def _build_params(self):
        """Validated ControllerParams from the parameter values (raises ParameterError, or
        ValueError for a code out of range)."""
        self._code("yaw_rate"), self._code("jump_rule")  # range errors name the variable
        return params_from_values(_ValueView(self._val))

    def _refresh_params(self) -> None:
        """Validate changed parameters and rebuild the parameter vector and the internal
        reference (its Assumption-1 check depends on ``M_p``, ``M_v``, ``g``).

        Nothing is committed if validation fails (raises ``ValueError``); the parameters then
        stay flagged as changed, so every later evaluation reports the problem again.
        """
        if self._dirty or self._prm is None:
            prm = self._build_params()
            # Assumption 1 with any reference, the external one included: a bound <= 0
            # (e.g. M_p = M_v = 100) leaves no feasible reference, not even hover
            self._check_accel_bound(prm, "parameters M_p, M_v, M_i, k_i, g")
            traj = self._build_trajectory(prm)
            if traj is not None:
                traj.check_controller(prm, "internal reference", strict=True)
            h0 = self._val[VR["mrp_set_start"]]
            self._ctrl = self._Controller(prm, mrp_set=h0 or None)
            self._prm, self._traj = prm, traj
            self._dirty = False

    def _build_trajectory(self, prm):
        """The internal reference selected by ``reference`` (None: external inputs)."""
        ref = CODES["Reference"][self._code("reference") - 1][0]
        paper_cls, hover_cls = self._traj_classes
        if ref == "paper":
            return paper_cls(M_p=prm.M_p, M_v=prm.M_v, g=prm.g)
        if ref == "hover":
            val = self._val
            return hover_cls(position=(val[VR["hover_x"]], val[VR["hover_y"]],
                                       val[VR["hover_z"]]),
                             yaw=val[VR["hover_yaw"]], M_p=prm.M_p, M_v=prm.M_v, g=prm.g)
        return None

    # ---- FMI life cycle ----------------------------------------------------------------
    def enter_initialization_mode(self):
        """``fmi2EnterInitializationMode``."""
        self._mode = "init"
        self._preview_stale = True

    def exit_initialization_mode(self):
        """``fmi2ExitInitializationMode``: validate the parameters and build the controller.

        Returns
        -------
        bool
            False when a parameter is invalid (logged, naming it).
        """
        if self._mode != "init":  # e.g. a second fmi2ExitInitializationMode
            self.log(f"{self.instance_name}: fmi2ExitInitializationMode refused: the instance "
                     f"is {self._mode}, not in initialization mode (call "
                     f"fmi2EnterInitializationMode first; initialization ends once)",
                     Fmi2Status.error)
            self._pin_before_raise()
            raise RuntimeError("fmi2ExitInitializationMode outside initialization mode")
        try:
            h0 = self._val[VR["mrp_set_start"]]
            if h0 not in (-1, 0, 1):
                raise ValueError(f"mrp_set_start must be 0 (shortest set), +1 or -1, got {h0}")
            self._dirty = True
            self._refresh_params()
        except ValueError as exc:
            self._mode = "not initialized (invalid parameters)"
            self.log(f"{self.instance_name}: invalid parameters: {exc}", Fmi2Status.error)
            self._pin_before_raise()
            raise
        except Exception as exc:
            self._mode = "not initialized (initialization failed)"
            self._escaping(exc, "fmi2ExitInitializationMode")
            raise
        for note in self._notes:
            self.log(note, Fmi2Status.ok)
        self._preview()
        self._mode = "step"

    def _inputs(self, t: float):
        """Measured state and reference sample (numpy) at time t, before the sign lift."""
        np = self._np
        val = self._val
        x = np.array(val[0:_N_X], dtype=float)
        if self._traj is None:
            r = np.array(val[_N_X:_N_X + _N_R], dtype=float)
        else:
            r = self._traj.sample(t)
        return x, r

    def _preview(self) -> None:
        """Outputs from the current inputs during initialization: the first sample's
        commands, computed on a copy of the controller (no memory committed)."""
        self._preview_stale = False
        try:
            self._refresh_params()
            t0 = getattr(self, "_start_time", 0.0)
            x, r = self._inputs(t0)
            self._ctrl.memory = self._memory
            u = self._ctrl.update(t0, x, r)
        except ValueError as exc:
            self.log(f"initial outputs not computed: {exc}", Fmi2Status.warning)
            return
        self._write_outputs(u.law.flat, u.mrp_set, self._ctrl.n_jumps)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """``fmi2SetupExperiment``.

        Parameters
        ----------
        start_time : float
            Start time (s).
        stop_time : float, optional
            Stop time (s).
        tolerance : float, optional
            Not used.
        """
        self._start_time = float(start_time)
        self._t_end = None

    def _write_outputs(self, flat, h: int, n_jumps: int) -> None:
        val = self._val
        val[_VR_T:_VR_T + 4] = flat[0:4].tolist()
        pe = flat[self._pe]
        th = flat[self._th]
        val[_VR_PERR] = math.sqrt(float(pe @ pe))
        val[_VR_THERR] = math.sqrt(float(th @ th))
        val[_VR_V2] = float(flat[self._v2])
        val[_VR_H] = h
        val[_VR_NJ] = n_jumps

    def do_step(self, current_time, step_size):
        """``fmi2DoStep``: one controller sample, ``T, tau`` held over the step.

        Parameters
        ----------
        current_time : float
            Communication point (s).
        step_size : float
            Step (s).

        Returns
        -------
        bool
            False when the step is discarded (logged).
        """
        if self._mode != "step":
            self.log(f"{self.instance_name}: doStep at t = {current_time:.6g} s discarded: the "
                     f"instance is {self._mode} (fmi2ExitInitializationMode must succeed "
                     f"first)", Fmi2Status.error)
            return False
        if not (math.isfinite(step_size) and step_size > 0.0 and math.isfinite(current_time)):
            self.log(f"{self.instance_name}: doStep discarded: communication step size must be "
                     f"a finite number > 0 at a finite time, got t = {current_time!r}, "
                     f"h = {step_size!r}", Fmi2Status.error)
            return False
        last = self._t_end
        if last is not None and current_time < last - 1e-9 * max(1.0, abs(last)):
            self.log(f"{self.instance_name}: doStep at t = {current_time:.9g} s refused: a step "
                     f"must start at the last communication point t = {last:.9g} s (time "
                     f"cannot go backwards; restore an FMU state to repeat a step)",
                     Fmi2Status.error)
            return False
        try:
            done = self._step(current_time)
            if done:
                self._t_end = float(current_time) + float(step_size)
            return done
        except Exception as exc:
            self.log(f"{self.instance_name}: doStep at t = {current_time:.6g} s failed: "
                     f"{type(exc).__name__}: {exc}", Fmi2Status.fatal)
            self._pin_before_raise()
            raise

    def _step(self, current_time: float) -> bool:
        """One communication step: one :meth:`HybridController.update` (see the module
        docs); False = discarded, with the memory unchanged."""
        try:
            self._refresh_params()
            x, r = self._inputs(current_time)
            self._ctrl.memory = self._memory
            u = self._ctrl.update(current_time, x, r)
        except ValueError as exc:  # MRPQuadError: NaN/inf, non-unit quaternion, bad params
            self.log(f"{self.instance_name}: doStep at t = {current_time:.6g} s discarded: "
                     f"{exc}", Fmi2Status.error)
            return False
        self._memory = self._ctrl.memory
        self._write_outputs(u.law.flat, u.mrp_set, self._memory.n_jumps)
        return True

    def terminate(self):
        """``fmi2Terminate``."""
        self._mode = "terminated"

    # ---- FMU state ---------------------------------------------------------------------
    def _get_fmu_state(self):
        return {
            "val": list(self._val),
            "mode": self._mode,
            "memory": self._memory.to_dict(),
            "start_time": getattr(self, "_start_time", 0.0),
            _STATE_TIME: self._t_end,
        }

    def _set_fmu_state(self, state):
        try:
            if isinstance(state, _RefusedState):
                raise self._fail(ValueError, f"fmi2SetFMUstate: the state deserialized by "
                                             f"fmi2DeSerializeFMUstate is not a state of this "
                                             f"FMU ({state.reason}); the instance is unchanged")
            try:
                checked = _checked_state(state)
            except ValueError as exc:
                raise self._fail(ValueError, f"fmi2SetFMUstate: not a state of this FMU "
                                             f"({exc}); the instance is unchanged") from None
            self._restore(*checked)
        except Exception as exc:
            self._escaping(exc, "fmi2SetFMUstate")
            raise

    def _restore(self, val: list, mode: str, memory, start_time: float,
                 t_end: float | None = None) -> None:
        """Commit a state validated by :func:`_checked_state`."""
        self._val, self._mode, self._memory, self._start_time = val, mode, memory, start_time
        self._t_end = t_end
        self._dirty = True
        self._preview_stale = True
        if self._mode == "step":
            try:
                self._refresh_params()
            except ValueError:
                pass  # restored invalid tunables: the next doStep discards with the message

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        """JSON of a state; never raises (pythonfmu calls it on the class, see
        :class:`_RefusedState`): a refused state gives back its bytes, anything else that
        is not serializable gives ``b""``, which deserialization refuses."""
        if isinstance(state, _RefusedState):
            return state.data
        try:
            return json.dumps(state).encode("utf-8")
        except Exception:  # noqa: BLE001 - must not reach pythonfmu
            return b""

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        """Parse and validate (:func:`_checked_state`) serialized bytes; never raises: bytes
        that are not a state of this FMU give a :class:`_RefusedState`, refused by
        ``fmi2SetFMUstate`` with the reason."""
        try:
            state = json.loads(bytes(data).decode("utf-8"))
            _checked_state(state)
        except Exception as exc:  # noqa: BLE001 - must not reach pythonfmu
            return _RefusedState(bytes(data), f"{type(exc).__name__}: {exc}")
        return state
