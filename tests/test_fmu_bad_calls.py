"""Bad-call catalogue of both FMUs: no FMI call sequence may crash or hang the host.

Each FMU is built once per module. The calls run in child processes (one per group of cases,
so a crash shows up as a failed exit code of that group instead of killing pytest); every
case asserts the FMI status returned, that a message naming the problem was logged (with a
category, never NULL), and that the instance still steps afterwards where it should -- for
the controller, to the same outputs as an instance that never saw the bad call.

Three faults of pythonfmu 0.7.0's binary (out of the slave's reach) are fixed by the C guard
layer in front of it (``fmu_export/guard/guard.c``, Linux): a wrong GUID is refused (pythonfmu
ignores ``fmuGUID``), a second ``fmi2FreeInstance`` of the same instance is ignored (pythonfmu
deletes its C++ component again: SIGABRT), and pythonfmu's own "Fatal py exception" line reaches
the host with a category (pythonfmu passes NULL).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from fmpy import extract

from mrpquad_fmu import VARIABLES, build_controller_fmu
from mrpquad_models.fmu_build import build_plant_fmu


@pytest.fixture(scope="module")
def ctrl_dir(tmp_path_factory):
    fmu = build_controller_fmu(tmp_path_factory.mktemp("bad_ctrl"))
    return extract(str(fmu), str(tmp_path_factory.mktemp("bad_ctrl_x")))


@pytest.fixture(scope="module")
def plant_dir(tmp_path_factory):
    fmu = build_plant_fmu(tmp_path_factory.mktemp("bad_plant"))
    return extract(str(fmu), str(tmp_path_factory.mktemp("bad_plant_x")))


# the harness shared by both children: a logging fmpy host; `status` turns an FMI call into its
# status, `messages_since` lists the logged problems [status, category, message]
_HOST = textwrap.dedent(r"""
    import gc, json, os, pickle, random, struct, sys
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)

    unzipdir, cases = sys.argv[1], json.loads(sys.argv[2])
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []

    def _logger(env, name, status, category, message):
        log.append([int(status), category.decode() if category else None,
                    (message or b"").decode()])

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(_logger)
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory

    def status(fn, *args):
        try:
            fn(*args)
            return 0
        except FMICallException as e:
            return e.status

    def new(name, init=True, guid=None):
        f = FMU2Slave(guid=guid or md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate(callbacks=cb, loggingOn=True)
        f.setupExperiment(startTime=0.0)
        if init:
            f.enterInitializationMode()
            f.exitInitializationMode()
        return f

    def messages_since(n):
        return [m for m in log[n:] if m[0] >= 2]

    def terminated(f, *more):  # terminate twice, then a getter, `more`, and a step
        return [status(f.terminate), status(f.terminate), status(f.getReal, [vr["T"]]),
                *(status(*m) for m in more), status(f.doStep, 0.01, 0.01)]

    def double_free(label):
        f = new(label)
        f.terminate()
        f.fmi2FreeInstance(f.component)
        f.fmi2FreeInstance(f.component)
        return None, 0

    def free_then_call(label):  # calls with a freed component never reach the FMU's code
        f = new(label)
        f.terminate()
        f.fmi2FreeInstance(f.component)
        return None, [status(f.doStep, 0.0, 0.01), status(f.getReal, [0]),
                      status(f.terminate)]

    def wrong_guid(label):
        try:
            new(label, init=False, guid="{00000000-0000-0000-0000-000000000000}")
        except Exception:
            return None, "refused"
        return None, "instantiated"

    def run(table, after):
        out = {}
        for name in cases:
            n = len(log)
            f, st = table[name](name)
            gc.collect()  # a freed-under-the-host instance crashed here
            out[name] = {"status": st, "messages": messages_since(n), "after": after(f)}
        print("RESULT" + json.dumps(out))
""")

# ------------------------------------------------------------------------------------------
# Controller (pythonfmu)
# ------------------------------------------------------------------------------------------

_CTRL = _HOST + textwrap.dedent(r"""
    OUT = ["T", "tau[1]", "tau[2]", "tau[3]", "V2"]

    def outputs(f):
        return f.getReal([vr[n] for n in OUT]) + f.getInteger([vr["mrp_set"], vr["n_jumps"]])

    def stepped(f, k0=0, k1=2):
        sts = [status(f.doStep, k * 0.01, 0.01) for k in range(k0, k1)]
        return sts, outputs(f)

    ref = new("reference")
    REF = stepped(ref)
    ref.terminate()
    ref.freeInstance()

    def call(fn):  # a fresh instance that stepped once, then the bad call
        def case(name):
            f = new(name)
            f.doStep(0.0, 0.01)
            return f, fn(f)
        return case

    def state_bytes(f, edit=None):
        state = json.loads(bytes(f.serializeFMUstate(f.getFMUstate())))
        if edit:
            edit(state)
        return json.dumps(state).encode()

    def restore(data):  # deserialize + set: [status of each]
        def fn(f):
            try:
                s = f.deSerializeFMUstate(data(f))
            except FMICallException as e:
                return [e.status, None]
            return [0, status(f.setFMUstate, s)]
        return call(fn)

    def edit(key, value):
        def fn(state):
            if isinstance(key, tuple):
                state[key[0]][key[1]] = value
            else:
                state[key] = value
        return fn

    def serialize_refused(f):
        garbage = b"\x00not json\xff"
        s = f.deSerializeFMUstate(garbage)
        return [bytes(f.serializeFMUstate(s)) == garbage, status(f.setFMUstate, s)]

    rnd = random.Random(8).randbytes(97)
    T = {
        "get_boolean_real": call(lambda f: status(f.getBoolean, [vr["T"]])),
        "set_boolean_integer": call(lambda f: status(f.setBoolean, [vr["jump_rule"]], [True])),
        "get_string_integer": call(lambda f: status(f.getString, [vr["n_jumps"]])),
        "set_string_real": call(lambda f: status(f.setString, [vr["k_p"]], ["1"])),
        "get_boolean_unknown": call(lambda f: status(f.getBoolean, [999])),
        "set_string_unknown": call(lambda f: status(f.setString, [999], ["x"])),
        "set_integer_vr_2**32-1": call(lambda f: status(f.setInteger, [2**32 - 1], [2])),
        "get_real_vr_2**31": call(lambda f: status(f.getReal, [2**31])),
        "deserialize_random": restore(lambda f: rnd),
        "deserialize_truncated": restore(lambda f: state_bytes(f)[:150]),
        "deserialize_pickle": restore(lambda f: pickle.dumps({"val": [0.0] * 71})),
        "deserialize_json_list": restore(lambda f: b"[1, 2, 3]"),
        "deserialize_other_fmu": restore(lambda f: json.dumps({"x": 1.0, "y": 2}).encode()),
        "deserialize_val_short": restore(lambda f: state_bytes(f, edit("val", [0.0] * 5))),
        "deserialize_val_str": restore(lambda f: state_bytes(f, edit(("val", 0), "0.0"))),
        "deserialize_int_as_float": restore(lambda f: state_bytes(
            f, edit(("val", vr["mrp_set_start"]), 1.5))),
        "deserialize_memory": restore(lambda f: state_bytes(f, edit(("memory", "mrp_set"), 7))),
        "deserialize_memory_q": restore(lambda f: state_bytes(
            f, edit(("memory", "q_prev"), "abcd"))),
        "deserialize_mode": restore(lambda f: state_bytes(f, edit("mode", "flying"))),
        "deserialize_start_time": restore(lambda f: state_bytes(
            f, edit("start_time", float("inf")))),
        "deserialize_valid": restore(lambda f: state_bytes(f)),
        "serialize_refused_state": call(serialize_refused),
        "terminate_twice_and_after": call(lambda f: terminated(
            f, (f.setReal, [vr["p[1]"]], [0.0]))),
        "double_free": double_free,
        "free_then_call": free_then_call,
        "wrong_guid": wrong_guid,
    }

    def after(f):
        if f is None:
            return None
        sts, outs = stepped(f, 1, 2)
        f.terminate()
        f.freeInstance()
        return [sts, outs == REF[1]]

    run(T, after)
""")

#: controller cases: name -> (group, expected status, words in an error message,
#: doStep status afterwards (None: not checked)). A step afterwards must give the outputs of
#: an instance that never saw the bad call.
_STATE_REFUSED = "the state deserialized by fmi2DeSerializeFMUstate is not a state of this FMU"
CTRL_CASES = {
    "get_boolean_real": ("types", 4, "variable 'T' is not of type Boolean", 0),
    "set_boolean_integer": ("types", 4, "variable 'jump_rule' is not of type Boolean", 0),
    "get_string_integer": ("types", 4, "variable 'n_jumps' is not of type String", 0),
    "set_string_real": ("types", 4, "variable 'k_p' is not of type String", 0),
    "get_boolean_unknown": ("types", 4, "fmi2GetBoolean: value reference(s) [999] do not", 0),
    "set_string_unknown": ("types", 4, "fmi2SetString: value reference(s) [999] do not", 0),
    "set_integer_vr_2**32-1": ("types", 4, "value reference(s) [4294967295] do not exist", 0),
    "get_real_vr_2**31": ("types", 4, "value reference(s) [2147483648] do not exist", 0),
    "deserialize_random": ("state", [0, 4], _STATE_REFUSED, 0),
    "deserialize_truncated": ("state", [0, 4], "JSONDecodeError", 0),
    "deserialize_pickle": ("state", [0, 4], "UnicodeDecodeError", 0),
    "deserialize_json_list": ("state", [0, 4], "expected a dict with the keys", 0),
    "deserialize_other_fmu": ("state", [0, 4], "got ['x', 'y']", 0),
    "deserialize_val_short": ("state", [0, 4],
                              f"'val' must be a list of {len(VARIABLES)} values, got 5", 0),
    "deserialize_val_str": ("state", [0, 4], "'val' entry of 'p[1]' (Real) is '0.0'", 0),
    "deserialize_int_as_float": ("state", [0, 4], "'mrp_set_start' (Integer) is 1.5", 0),
    "deserialize_memory": ("state", [0, 4], "invalid hybrid memory", 0),
    "deserialize_memory_q": ("state", [0, 4], "invalid hybrid memory", 0),
    "deserialize_mode": ("state", [0, 4], "unknown mode 'flying'", 0),
    "deserialize_start_time": ("state", [0, 4], "'start_time' must be a finite number", 0),
    "deserialize_valid": ("state", [0, 0], None, 0),
    "serialize_refused_state": ("state", [True, 4], _STATE_REFUSED, 0),
    "terminate_twice_and_after": ("life", [0, 0, 0, 0, 2], "the instance is terminated", 2),
}
#: cases of pythonfmu faults the C guard layer fixes: name -> (expected status, words)
GUARD_CASES = {
    "wrong_guid": ("refused", "wrong GUID {00000000-0000-0000-0000-000000000000}, this FMU is {"),
    "double_free": (0, None),
    "free_then_call": ([3, 3, 3], None),
}


def _run(script: str, unzipdir: str, cases: list[str]) -> dict:
    """Run ``cases`` in one child; the results by case, or a failure text for each case."""
    try:
        proc = subprocess.run([sys.executable, "-c", script, unzipdir, json.dumps(cases)],
                              capture_output=True, text=True, timeout=60, check=False)
    except subprocess.TimeoutExpired:
        return dict.fromkeys(cases, f"child hung (> 60 s) running {cases}")
    if proc.returncode != 0:
        return dict.fromkeys(cases, f"child died ({proc.returncode}):\n{proc.stderr[-3000:]}")
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT"))
    return json.loads(line[len("RESULT"):])


def _result(results: dict, case: str) -> dict:
    res = results[case]
    assert isinstance(res, dict), res
    return res


def _group_runner(script: str, unzipdir: str, cases: dict):
    """Results of a case, running its whole group in one child on first use."""
    cache: dict[str, dict] = {}

    def get(case: str) -> tuple[dict, tuple]:
        group = cases[case][0]
        if group not in cache:
            cache[group] = _run(script, unzipdir, [n for n, c in cases.items() if c[0] == group])
        return _result(cache[group], case), cases[case][1:]

    return get


def _check(res: dict, expected, words: str | None):
    """Status and messages of one case; returns the doStep check afterwards."""
    assert res["status"] == expected, res
    msgs = res["messages"]
    assert all(cat for _, cat, _ in msgs), msgs  # never a NULL category
    if words is None:
        assert not msgs, res
    else:
        assert any(words in text and cat for _, cat, text in msgs), msgs
    return res["after"]


@pytest.fixture(scope="module")
def ctrl_results(ctrl_dir):
    return _group_runner(_CTRL, ctrl_dir, CTRL_CASES)


@pytest.mark.parametrize("case", list(CTRL_CASES))
def test_controller_bad_call(ctrl_results, case):
    res, (expected, words, after) = ctrl_results(case)
    step = _check(res, expected, words)
    if after is not None:
        step_status, same_outputs = step
        assert step_status == [after], res
        if after == 0:
            assert same_outputs, res  # the bad call left no trace


@pytest.fixture(scope="module")
def guard_results(ctrl_dir):
    return _run(_CTRL, ctrl_dir, list(GUARD_CASES))


@pytest.mark.parametrize("case", list(GUARD_CASES))
def test_controller_guard(guard_results, case):
    """The guard's fixes: the child survived (exit 0) and each call returned as FMI says."""
    expected, words = GUARD_CASES[case]
    assert _check(_result(guard_results, case), expected, words) is None


def test_controller_wrong_guid_names_both(ctrl_dir, guard_results):
    from fmpy import read_model_description

    guid = read_model_description(ctrl_dir).guid
    msgs = _result(guard_results, "wrong_guid")["messages"]
    assert any(st == 3 and cat == "logStatusError" and guid in text
               and "{00000000-0000-0000-0000-000000000000}" in text
               for st, cat, text in msgs), msgs


def test_controller_fatal_line_has_category(ctrl_results):
    """pythonfmu's own line for a raised exception (NULL category in its binary) reaches the
    host as ``logStatusFatal``, and no message of any case has a NULL category."""
    msgs = [m for case in CTRL_CASES for m in ctrl_results(case)[0]["messages"]]
    fatal_lines = [m for m in msgs if m[2].startswith("Fatal py exception")]
    assert fatal_lines, msgs  # the cases do raise into pythonfmu
    assert all(st == 4 and cat == "logStatusFatal" for st, cat, _ in fatal_lines), fatal_lines
    assert all(cat for _, cat, _ in msgs), msgs


def test_controller_fmu_is_guarded(ctrl_dir):
    from pathlib import Path

    from mrpquad_fmu.build import REAL_BINARY

    binaries = Path(ctrl_dir) / "binaries" / "linux64"
    guard, real = binaries / "MRPQuadController.so", binaries / REAL_BINARY
    assert real.is_file() and guard.is_file()
    assert guard.stat().st_size < real.stat().st_size / 4  # the small C guard in front


# ------------------------------------------------------------------------------------------
# Plant (C)
# ------------------------------------------------------------------------------------------

_PLANT = _HOST + textwrap.dedent(r"""
    STATES = [vr[n] for n in ("p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "w[1]")]
    GOOD = {"m": 0.46, "Jxx": 2.24e-3, "Jzz": 5.3e-3, "Jyz": 0.0, "g": 9.81, "k_norm": 1.0,
            "q0[1]": 1.0, "p0[3]": 0.0}

    def param(name, value):  # set before initialization; exit must refuse; fix and retry
        def case(label):
            f = new(label, init=False)
            if name == "substeps":
                f.setInteger([vr[name]], [value])
            else:
                f.setReal([vr[name]], [value])
            f.enterInitializationMode()
            st = status(f.exitInitializationMode)
            if st:
                if name == "substeps":
                    f.setInteger([vr[name]], [10])
                else:
                    f.setReal([vr[name]], [GOOD[name]])
                status(f.exitInitializationMode)
            return f, st
        return case

    def call(fn, init=True):
        def case(label):
            f = new(label, init=init)
            return f, fn(f)
        return case

    def raw(fname, *args):  # an FMI function called with raw (possibly NULL) arguments
        def fn(f):
            return status(getattr(f, fname), f.component, *args)
        return fn

    def marked_state(f):  # serialized state with m = 0.4567, substeps = 12345 (to find them)
        f2 = new("marked", init=False)
        f2.setReal([vr["m"]], [0.4567])
        f2.setInteger([vr["substeps"]], [12345])
        f2.enterInitializationMode()
        f2.exitInitializationMode()
        b = bytearray(f2.serializeFMUstate(f2.getFMUstate()))
        f2.terminate()
        f2.freeInstance()
        return b

    def checksum(b):  # FNV-1a 64 of the snapshot after the 24-byte header (fmi_glue.h)
        h = 1469598103934665603
        for x in bytes(b[24:]):
            h = ((h ^ x) * 1099511628211) % 2**64
        struct.pack_into("<Q", b, 16, h)

    def crafted(mutate):  # a valid checksum, so the content checks behind it are reached
        def fn(f):
            b = marked_state(f)
            mutate(b)
            checksum(b)
            try:
                s = f.deSerializeFMUstate(bytes(b))
            except FMICallException as e:
                return e.status
            return ["deserialized", status(f.setFMUstate, s)]
        return fn

    def put_int(old, new):
        def m(b):
            i = b.index(struct.pack("<i", old))
            struct.pack_into("<i", b, i, new)
        return m

    def put_double(old, new):
        def m(b):
            i = b.index(struct.pack("<d", old))
            struct.pack_into("<d", b, i, new)
        return m

    def put_mode(b):
        struct.pack_into("<i", b, 28, 77)  # GlueSnapshot.state: header (24 bytes), magic

    def deserialize_flipped(f):  # one bit of the parameters flipped, checksum not updated
        b = marked_state(f)
        i = b.index(struct.pack("<d", 0.4567))
        b[i] ^= 1
        try:
            f.deSerializeFMUstate(bytes(b))
        except FMICallException as e:
            return e.status
        return 0

    def deserialize(data):
        def fn(f):
            try:
                f.deSerializeFMUstate(data)
            except FMICallException as e:
                return e.status
            return 0
        return fn

    T = {
        "substeps_2**31-1": param("substeps", 2**31 - 1),
        "substeps_100001": param("substeps", 100001),
        "substeps_zero": param("substeps", 0),
        "substeps_negative": param("substeps", -5),
        "substeps_100000": param("substeps", 100000),
        "m_nan": param("m", float("nan")),
        "m_inf": param("m", float("inf")),
        "m_zero": param("m", 0.0),
        "Jxx_nan": param("Jxx", float("nan")),
        "Jzz_negative": param("Jzz", -1e-3),
        "J_indefinite": param("Jyz", 1.0),
        "g_inf": param("g", float("inf")),
        "g_negative": param("g", -9.81),
        "k_norm_nan": param("k_norm", float("nan")),
        "k_norm_negative": param("k_norm", -1.0),
        "q0_zero": param("q0[1]", 0.0),
        "p0_inf": param("p0[3]", float("-inf")),
        "step_before_init": call(lambda f: status(f.doStep, 0.0, 0.01), init=False),
        "set_output": call(lambda f: status(f.setReal, [vr["p[1]"]], [1.0])),
        "set_fixed_after_init": call(lambda f: status(f.setReal, [vr["m"]], [1.0])),
        "set_substeps_after_init": call(lambda f: status(f.setInteger, [vr["substeps"]], [5])),
        "get_real_unknown": call(lambda f: status(f.getReal, [999])),
        "get_integer_real_vr": call(lambda f: status(f.getInteger, [vr["m"]])),
        "get_boolean": call(lambda f: status(f.getBoolean, [vr["m"]])),
        "set_string": call(lambda f: status(f.setString, [0], ["x"])),
        "get_real_null": call(raw("fmi2GetReal", None, 1, None)),
        "set_integer_null": call(raw("fmi2SetInteger", None, 1, None)),
        "deserialize_null": call(raw("fmi2DeSerializeFMUstate", None, 10, None)),
        "deserialize_random": call(deserialize(random.Random(8).randbytes(97))),
        "deserialize_wrong_tag": call(crafted(lambda b: b.__setitem__(0, ord("X")))),
        "deserialize_bad_checksum": call(deserialize_flipped),
        "deserialize_substeps": call(crafted(put_int(12345, 2**31 - 1))),
        "deserialize_m": call(crafted(put_double(0.4567, -1.0))),
        "deserialize_mode": call(crafted(put_mode)),
        "deserialize_valid": call(crafted(lambda b: None)),
        "terminate_twice_and_after": call(terminated),
        "double_free": double_free,
        "wrong_guid": wrong_guid,
    }

    def after(f):
        if f is None:
            return None
        sts = [status(f.doStep, 0.0, 0.01)]
        try:  # fmi2GetReal before initialization is refused (step_before_init)
            moved = f.getReal(STATES) != [0.0] * len(STATES)
        except FMICallException:
            moved = None
        status(f.terminate)  # refused (logged) if the case left the instance terminated
        f.freeInstance()
        return [sts, moved]

    run(T, after)
""")

_NOT_IN_STATE = "must not be called in state"
PLANT_CASES = {
    "substeps_2**31-1": ("params", 3, "substeps must be in 1 .. 100000, got 2147483647", 0),
    "substeps_100001": ("params", 3, "substeps must be in 1 .. 100000, got 100001", 0),
    "substeps_zero": ("params", 3, "substeps must be in 1 .. 100000, got 0", 0),
    "substeps_negative": ("params", 3, "substeps must be in 1 .. 100000, got -5", 0),
    "substeps_100000": ("params", 0, None, 0),
    "m_nan": ("params", 3, "parameter m must be finite", 0),
    "m_inf": ("params", 3, "parameter m must be finite", 0),
    "m_zero": ("params", 3, "parameter m (mass) must be > 0", 0),
    "Jxx_nan": ("params", 3, "parameter Jxx must be finite", 0),
    "Jzz_negative": ("params", 3, "must be symmetric positive definite", 0),
    "J_indefinite": ("params", 3, "must be symmetric positive definite", 0),
    "g_inf": ("params", 3, "parameter g must be finite", 0),
    "g_negative": ("params", 3, "parameter g must be > 0", 0),
    "k_norm_nan": ("params", 3, "parameter k_norm must be finite", 0),
    "k_norm_negative": ("params", 3, "parameter k_norm must be >= 0", 0),
    "q0_zero": ("params", 3, "q0 (initial quaternion) must not be zero", 0),
    "p0_inf": ("params", 3, "parameter p0[3] (initial state) must be finite", 0),
    "step_before_init": ("calls", 3, f"fmi2DoStep {_NOT_IN_STATE} instantiated", None),
    "set_output": ("calls", 3, "value reference 0 is calculated", 0),
    "set_fixed_after_init": ("calls", 3, "value reference 34 is a fixed parameter", 0),
    "set_substeps_after_init": ("calls", 3, 'fixed parameter (variable "substeps")', 0),
    "get_real_unknown": ("calls", 3, "fmi2GetReal: unknown value reference 999", 0),
    "get_integer_real_vr": ("calls", 3, "fmi2GetInteger: value reference 34 is not of", 0),
    "get_boolean": ("calls", 3, "fmi2GetBoolean: the model has no variables of this type", 0),
    "set_string": ("calls", 3, "fmi2SetString: the model has no variables of this type", 0),
    "get_real_null": ("calls", 3, "fmi2GetReal: NULL argument", 0),
    "set_integer_null": ("calls", 3, "fmi2SetInteger: NULL argument", 0),
    "deserialize_null": ("calls", 3, "fmi2DeSerializeFMUstate: NULL argument", 0),
    "deserialize_random": ("calls", 3, "fmi2DeSerializeFMUstate: wrong size 97", 0),
    "deserialize_wrong_tag": ("calls", 3, "not a serialized state of this FMU version", 0),
    "deserialize_bad_checksum": ("calls", 3, "checksum mismatch", 0),
    "deserialize_substeps": ("calls", 3, "substeps must be in 1 .. 100000, got 2147483647", 0),
    "deserialize_m": ("calls", 3, "corrupt state: parameter m (mass) must be > 0", 0),
    "deserialize_mode": ("calls", 3, "corrupt state: unknown mode 77", 0),
    "deserialize_valid": ("calls", ["deserialized", 0], None, 0),
    "terminate_twice_and_after": ("life", [0, 3, 0, 3], f"fmi2DoStep {_NOT_IN_STATE} terminated",
                                  None),
    "double_free": ("life", 0, None, None),
    "wrong_guid": ("life", "refused", "fmi2Instantiate: wrong GUID {00000000-", None),
}


@pytest.fixture(scope="module")
def plant_results(plant_dir):
    return _group_runner(_PLANT, plant_dir, PLANT_CASES)


@pytest.mark.parametrize("case", list(PLANT_CASES))
def test_plant_bad_call(plant_results, case):
    res, (expected, words, after) = plant_results(case)
    step = _check(res, expected, words)
    if after is not None:
        step_status, moved = step
        assert step_status == [after] and moved, res


_EXIT_CHILD = textwrap.dedent(r"""
    import sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from tests.fmu_child import capturing_callbacks

    md = read_model_description(sys.argv[1])
    cb, log = capturing_callbacks()
    f = FMU2Slave(guid=md.guid, unzipDirectory=sys.argv[1], instanceName="exit",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate(callbacks=cb, loggingOn=True)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 0.01)
    f.terminate()
    f.freeInstance()
    print("NOTES", [m[2] for m in log if "exit guard" in m[2]])
""")


def test_exit_guard_finds_pythonfmu_binary_behind_the_guard(ctrl_dir):
    """The slave's exit hook loads pythonfmu's binary under its new name (the guard has no
    ``finalizePythonInterpreter``); the process then exits cleanly."""
    proc = subprocess.run([sys.executable, "-c", _EXIT_CHILD, ctrl_dir], capture_output=True,
                          text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "exit guard: installed" in proc.stdout, proc.stdout


def test_build_without_compiler_is_unguarded(tmp_path, monkeypatch):
    """No C compiler: the FMU is built with pythonfmu's binary alone and a warning."""
    import zipfile

    from fmpy.validation import validate_fmu

    from mrpquad_fmu.build import REAL_BINARY

    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.warns(RuntimeWarning, match="WITHOUT the C guard layer"):
        fmu = build_controller_fmu(tmp_path)
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
    assert "binaries/linux64/MRPQuadController.so" in names
    assert f"binaries/linux64/{REAL_BINARY}" not in names
    assert validate_fmu(str(fmu)) == []
