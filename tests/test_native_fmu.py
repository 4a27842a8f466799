"""The native controller FMU (C generated from the law's Python source, FMI 2.0 CS).

The FMU is built once per session. References are independent of its code path:
:meth:`mrpquad_ctrl.HybridController.update` on the same numbers in this process (the numba
kernel), :func:`mrpquad_ctrl.simulate_sampled` for the closed loop, and the pythonfmu FMU's
interface table (:data:`mrpquad_ctrl.fmi.VARIABLES`).

Measured on the development machine (2026-12-12): step vs HybridController max deviation
1.2e-15 (relative to max(1, |value|)) on 6 x 10 000 random samples (about 3 700 jumps per
case); co-simulation with the C plant vs simulate_sampled 2.2e-16 on the plant outputs and
1.7e-16 on the commands (paper, 10 s), 4.4e-16 / 2.2e-16 on the spinning start (same jump
samples); libcosim vs the fmpy Jacobi master 5e-15; the FMI 3 variant equals the FMI 2 one
bit for bit.

Calls that could crash (the bad-call catalogue, the plain C master) run in subprocesses.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.spatial.transform import Rotation
from test_cosim import _compare, spinning_start

from mrpquad_ctrl import ControllerParams, HybridController
from mrpquad_ctrl.cosim import cosimulate
from mrpquad_ctrl.fmi import UNITS, VARIABLES, VR
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.scenarios import get_scenario
from mrpquad_ctrl.simulate import simulate_sampled
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_fmu.native.build import NATIVE_DIR, build_native_controller_fmu, native_guid
from mrpquad_models.fmu_build import build_plant_fmu, fmi2_header_dir

DT = 0.01
REAL_OUT = ["T", "tau[1]", "tau[2]", "tau[3]", "p_err_norm", "theta_err_norm", "V2"]
N_RANDOM = 10_000


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    return build_native_controller_fmu(tmp_path_factory.mktemp("native"))


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory):
    return build_plant_fmu(tmp_path_factory.mktemp("plant"))


@pytest.fixture(scope="session")
def native_dir(native_fmu, tmp_path_factory):
    return extract(str(native_fmu), str(tmp_path_factory.mktemp("native_x")))


def _slave(unzipdir: str, values: dict | None = None, name: str = "c") -> FMU2Slave:
    md = read_model_description(unzipdir)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation
                  .modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for k, v in (values or {}).items():
        (s.setInteger if isinstance(v, int) else s.setReal)([VR[k]], [v])
    s.exitInitializationMode()
    return s


# ------------------------------------------------------------------- one source (1)
def test_generated_c_is_current():
    """Re-tracing the law gives the committed C (CasADi's version banner aside)."""
    pytest.importorskip("casadi")
    from mrpquad_fmu.native.generate import GENERATED_FILES, stale_files

    assert stale_files() == []
    for name in GENERATED_FILES:
        head = (NATIVE_DIR / "generated" / name).read_text(encoding="utf-8")[:400]
        assert "python -m mrpquad_fmu.native.generate" in head


# ------------------------------------------------------------- interface (2), GUID
def test_model_description_matches_the_interface_table(native_fmu):
    assert validate_fmu(str(native_fmu)) == []
    md = read_model_description(str(native_fmu))
    assert md.guid == native_guid() and md.modelExchange is None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    got = [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit)
           for v in md.modelVariables]
    exp = [(v.name, v.vr, v.type, v.causality, v.variability, v.unit or None)
           for v in VARIABLES]
    assert got == exp
    for v, var in zip(md.modelVariables, VARIABLES, strict=True):
        if var.start is not None:
            assert float(v.start) == float(var.start), v.name
    assert {u.name for u in md.unitDefinitions} == set(UNITS)
    assert len(md.outputs) == 9 and all(u.dependencies == [] for u in md.outputs)


def test_binary_links_libc_and_libm_only(native_dir):
    lib = os.path.join(native_dir, "binaries", "linux64", "MRPQuadController.so")
    out = subprocess.run(["readelf", "-d", lib], capture_output=True, text=True,
                         check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line}
    assert needed == {"libc.so.6", "libm.so.6"}, needed
    assert "python" not in out.lower()


# --------------------------------------------------------- step = HybridController (1)
def _random_samples(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.empty((n, 13))
    X[:, 0:3] = rng.uniform(-3.0, 3.0, (n, 3))
    X[:, 3:6] = rng.normal(0.0, 2.0, (n, 3))
    X[:, 6:10] = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    X[:, 10:13] = rng.normal(0.0, 5.0, (n, 3))
    R = PaperTrajectory().sample_many(rng.uniform(0.0, 180.0, n))
    return X, R


@pytest.mark.parametrize("rule", ["paper", "v2_decrease"])
@pytest.mark.parametrize("start", [0, 1, -1])
def test_step_equals_hybrid_controller(native_dir, rule, start):
    """10 000 random states per case: outputs within 1e-12 of HybridController.update
    (relative to max(1, |value|)), same MRP sets and jump counts."""
    rng = np.random.default_rng(zlib.crc32(f"{rule}{start}".encode()))
    X, R = _random_samples(rng, N_RANDOM)
    prm = ControllerParams(jump_rule=rule)
    ctrl = HybridController(prm, mrp_set=start or None)
    s = _slave(native_dir, {"jump_rule": 1 + (rule != "paper"), "mrp_set_start": start})
    vin = list(range(38))
    vout = [VR[n] for n in REAL_OUT]
    vint = [VR["mrp_set"], VR["n_jumps"]]
    worst = 0.0
    for k in range(N_RANDOM):
        s.setReal(vin, [*X[k], *R[k]])
        s.doStep(k * DT, DT)
        got = np.array(s.getReal(vout))
        u = ctrl.update(k * DT, X[k], R[k])
        exp = np.array([u.T, *u.tau, np.linalg.norm(u.law.p_err),
                        np.linalg.norm(u.law.theta_err), u.law.V2])
        worst = max(worst, float(np.max(np.abs(got - exp) / np.maximum(1.0, np.abs(exp)))))
        assert s.getInteger(vint) == [u.mrp_set, ctrl.n_jumps], k
    s.terminate()
    s.freeInstance()
    print(f"rule {rule} start {start}: max deviation {worst:.3e}, {ctrl.n_jumps} jumps")
    assert worst <= 1e-12
    assert 0 < ctrl.n_jumps < N_RANDOM  # the jump rule decided both ways


def test_singular_unselected_set_does_not_leak(native_dir):
    """At zero attitude error the other MRP set is singular (1 - q0 = 0: inf / NaN in that
    branch of the generated C); the selected set's outputs are exact and finite."""
    x = np.zeros(13)
    x[2], x[6] = 0.9, 1.0
    r = Hover(position=(0.0, 0.0, 1.0)).sample(0.0)
    s = _slave(native_dir, {"mrp_set_start": 1})
    s.setReal(list(range(38)), [*x, *r])
    s.doStep(0.0, DT)
    got = s.getReal([VR[n] for n in REAL_OUT])
    u = HybridController(mrp_set=1).update(0.0, x, r)
    assert np.all(np.isfinite(got)) and got[0] == u.T and got[5] == 0.0
    np.testing.assert_allclose(got[1:4], u.tau, rtol=0, atol=1e-15)
    s.terminate()
    s.freeInstance()


# ----------------------------------------------------------- co-simulation (5) in fmpy
@pytest.fixture(scope="module")
def paper():
    return get_scenario("paper")


def test_cosim_paper_equals_sampled_data_simulation(native_fmu, plant_fmu, paper):
    ref = simulate_sampled(closed_loop_iosys(paper.trajectory, paper.params), paper.x0, 10.0,
                           dt=DT, substeps=10)
    res = cosimulate(native_fmu, plant_fmu, paper, t_final=10.0, dt=DT, substeps=10)
    err = _compare(res, ref)
    print("paper co-simulation vs simulate_sampled:", err)
    internal = cosimulate(native_fmu, plant_fmu, paper, t_final=10.0, substeps=10,
                          reference="internal")
    assert np.max(np.abs(internal.x - res.x)) <= 1e-12
    assert np.max(np.abs(internal.fmu_u - res.fmu_u)) <= 1e-12


def test_cosim_jump_start_equals_sampled_data_simulation(native_fmu, plant_fmu):
    hover = Hover(position=(0.0, 0.0, 1.0))
    ref = simulate_sampled(closed_loop_iosys(hover), spinning_start(), 2.0, dt=DT,
                           substeps=10, h0=1)
    assert len(ref.jumps) >= 1 and ref.jumps[0].t > 0.0
    for reference in ("external", "internal"):
        res = cosimulate(native_fmu, plant_fmu, trajectory=hover, x0=spinning_start(),
                         t_final=2.0, dt=DT, substeps=10, h0=1, reference=reference)
        err = _compare(res, ref)
        print(f"spinning start ({reference} reference):", err)
        assert [round(j.t / DT) for j in res.jumps] == [round(j.t / DT) for j in ref.jumps]


def test_simulate_fmu_and_hover_thrust_before_valid_input(native_fmu):
    """fmpy.simulate_fmu runs it; an importer's q = 0 at initialization gives the hover thrust
    m g (with a warning), never zero thrust."""
    res = simulate_fmu(str(native_fmu), stop_time=0.5, output_interval=DT,
                       start_values={"reference": 3, "hover_z": 1.0, "p[3]": 0.9},
                       output=REAL_OUT + ["mrp_set"])
    assert np.all(np.isfinite(res["T"])) and res["mrp_set"][-1] == 1
    np.testing.assert_allclose(res["T"][0], res["T"][-1])
    s = FMU2Slave(guid=native_guid(), unzipDirectory=extract(str(native_fmu)),
                  modelIdentifier="MRPQuadController", instanceName="q0")
    s.instantiate()
    s.enterInitializationMode()
    s.setReal([VR["q[1]"], VR["m"]], [0.0, 0.5])
    assert s.getReal([VR["T"]]) == [0.5 * 9.81]
    s.setReal([VR["q[1]"]], [1.0])
    s.exitInitializationMode()
    assert s.getReal([VR["T"]])[0] == pytest.approx(0.5 * 9.81)  # at rest at the reference
    s.terminate()
    s.freeInstance()


@pytest.mark.slow
def test_fmpy_compile_rebuilds_the_source_fmu(native_fmu, tmp_path):
    """The FMU is a source FMU: ``python -m fmpy compile`` rebuilds it (needs cmake)."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    fmu = tmp_path / "src.fmu"
    shutil.copyfile(native_fmu, fmu)
    subprocess.run(["zip", "-q", "-d", str(fmu), "binaries/*"], check=True)
    subprocess.run([sys.executable, "-m", "fmpy", "compile", str(fmu)], check=True,
                   capture_output=True)
    a = simulate_fmu(str(native_fmu), stop_time=1.0, output_interval=DT,
                     start_values={"reference": 2})
    b = simulate_fmu(str(fmu), stop_time=1.0, output_interval=DT,
                     start_values={"reference": 2})
    np.testing.assert_allclose(b["T"], a["T"], rtol=1e-13)


# ---------------------------------------------------------------- plain C master (5)
def test_c_master_with_empty_environment(native_fmu, native_dir, plant_fmu, paper, tmp_path):
    """A C program dlopens both FMUs and runs 10 s of the paper loop with env={}; its final
    position error equals the fmpy co-simulation's."""
    exe = tmp_path / "mrpq_master"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-I", str(fmi2_header_dir()),
                    str(NATIVE_DIR / "master" / "master.c"), "-o", str(exe), "-ldl", "-lm"],
                   check=True)
    plant_dir = extract(str(plant_fmu), str(tmp_path / "plant"))
    args = [f"{v:.17g}" for v in paper.x0]
    run = subprocess.run([str(exe), native_dir, plant_dir, "10", "0.01", *args], env={},
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    err = float(run.stdout.split("final position error")[1].split()[0])
    ref = cosimulate(native_fmu, plant_fmu, paper, t_final=10.0, substeps=10,
                     reference="internal")
    assert err == pytest.approx(ref.fmu_diag[-1, 0], rel=1e-9, abs=1e-12)
    assert err < 0.05


# ------------------------------------------------------------ bad-call catalogue (4)
_CATALOGUE = textwrap.dedent(r'''
    import ctypes as C, json, math, sys
    lib = C.CDLL(sys.argv[1]); guid = sys.argv[2].encode(); VR = json.loads(sys.argv[3])
    log = []
    LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
    @LOGGER
    def logger(env, name, status, category, message):
        log.append((status, category.decode() if category else None, message.decode()))
    class CB(C.Structure):
        _fields_ = [("logger", LOGGER), ("alloc", C.c_void_p), ("free", C.c_void_p),
                    ("step", C.c_void_p), ("env", C.c_void_p)]
    cb = CB(logger, None, None, None, None)
    lib.fmi2Instantiate.restype = C.c_void_p
    lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p,
                                    C.POINTER(CB), C.c_int, C.c_int]
    P, S, D, I = C.c_void_p, C.c_size_t, C.c_double, C.c_int
    SIGNATURES = {
        "fmi2SetupExperiment": [P, I, D, D, I, D], "fmi2DoStep": [P, D, D, I],
        "fmi2SetDebugLogging": [P, I, S, P], "fmi2SerializedFMUstateSize": [P, P, P],
        "fmi2SerializeFMUstate": [P, P, P, S], "fmi2DeSerializeFMUstate": [P, P, S, P],
        "fmi2GetFMUstate": [P, P], "fmi2SetFMUstate": [P, P], "fmi2FreeFMUstate": [P, P],
        "fmi2GetDirectionalDerivative": [P, P, S, P, S, P, P]}
    for f in ("fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger",
              "fmi2GetBoolean", "fmi2GetString"):
        SIGNATURES[f] = [P, P, S, P]
    for f, a in SIGNATURES.items():
        getattr(lib, f).argtypes = a
    out = {}
    def rec(key, st):
        new = log[rec.n:]; rec.n = len(log)
        out[key] = [st, [m for _, _, m in new]]
    rec.n = 0
    U = C.c_uint
    def arr(t, vals): return (t * len(vals))(*vals)
    def inst(name=b"c", typ=1, g=guid, cbp=C.byref(cb)):
        return lib.fmi2Instantiate(name, typ, g, b"", cbp, 0, 0)
    def setr(c, names, vals):
        return lib.fmi2SetReal(C.c_void_p(c), arr(U, [VR[n] for n in names]), len(names),
                               arr(C.c_double, vals))
    def seti(c, names, vals):
        return lib.fmi2SetInteger(C.c_void_p(c), arr(U, [VR[n] for n in names]), len(names),
                                  arr(C.c_int, vals))
    def getr(c, names):
        buf = (C.c_double * len(names))()
        st = lib.fmi2GetReal(C.c_void_p(c), arr(U, [VR[n] for n in names]), len(names), buf)
        return st, list(buf)
    def init(c):
        lib.fmi2SetupExperiment(C.c_void_p(c), 0, C.c_double(0), C.c_double(0), 0,
                                C.c_double(0))
        lib.fmi2EnterInitializationMode(C.c_void_p(c))
    step = lambda c, t, h=0.01: lib.fmi2DoStep(C.c_void_p(c), t, h, 1)
    # instantiation
    rec("inst_wrong_guid", inst(g=b"{nope}") is None)
    rec("inst_model_exchange", inst(typ=0) is None)
    rec("inst_no_name", inst(name=None) is None)
    rec("inst_no_callbacks", inst(cbp=None) is None)
    c = inst()
    # NULL component and wrong states
    rec("null_component", [lib.fmi2DoStep(None, C.c_double(0), C.c_double(0.01), 1),
                           lib.fmi2EnterInitializationMode(None), lib.fmi2Terminate(None)])
    rec("get_in_instantiated", getr(c, ["T"])[0])
    rec("step_in_instantiated", step(c, 0.0))
    rec("exit_before_enter", lib.fmi2ExitInitializationMode(C.c_void_p(c)))
    init(c)
    rec("enter_twice", lib.fmi2EnterInitializationMode(C.c_void_p(c)))
    rec("init_preview_T", getr(c, ["T"]))
    # bad parameters -> exitInitializationMode fails naming the parameter, then recovers
    for name, val, default in (("k_v", 5.0, 3.0), ("k_p", float("nan"), 6.0),
                               ("Jxy", 0.1, 0.0), ("m", -1.0, 0.46),
                               ("delta", float("inf"), 0.06)):
        setr(c, [name], [val])
        rec("param_" + name, lib.fmi2ExitInitializationMode(C.c_void_p(c)))
        setr(c, [name], [default])
    for name, val, default in (("jump_rule", 7, 1), ("yaw_rate", 0, 1), ("reference", 9, 1),
                               ("mrp_set_start", 2, 0)):
        seti(c, [name], [val])
        rec("param_" + name, lib.fmi2ExitInitializationMode(C.c_void_p(c)))
        seti(c, [name], [default])
    seti(c, ["reference"], [2]); setr(c, ["M_p"], [5.0])
    rec("param_assumption1", lib.fmi2ExitInitializationMode(C.c_void_p(c)))
    seti(c, ["reference"], [1]); setr(c, ["M_p"], [1.0])
    # wrong types, unknown references, NULL arrays
    rec("unknown_vr", [lib.fmi2SetReal(C.c_void_p(c), arr(U, [999]), 1, arr(C.c_double, [1])),
                       lib.fmi2GetInteger(C.c_void_p(c), arr(U, [10**6]), 1,
                                          (C.c_int * 1)())])
    rec("wrong_type", [lib.fmi2GetReal(C.c_void_p(c), arr(U, [VR["mrp_set"]]), 1,
                                       (C.c_double * 1)()),
                       lib.fmi2SetInteger(C.c_void_p(c), arr(U, [VR["k_p"]]), 1,
                                          arr(C.c_int, [1]))])
    rec("set_output", setr(c, ["T"], [1.0]))
    rec("null_arrays", [lib.fmi2GetReal(C.c_void_p(c), None, 1, None),
                        lib.fmi2SetReal(C.c_void_p(c), arr(U, [0]), 1, None)])
    rec("boolean_string", [lib.fmi2GetBoolean(C.c_void_p(c), arr(U, [0]), 1,
                                              (C.c_int * 1)()),
                           lib.fmi2GetString(C.c_void_p(c), arr(U, [0]), 1,
                                             (C.c_char_p * 1)())])
    rec("bad_log_category", lib.fmi2SetDebugLogging(C.c_void_p(c), 1, 1,
                                                   (C.c_char_p * 1)(b"nonsense")))
    rec("exit_ok", lib.fmi2ExitInitializationMode(C.c_void_p(c)))
    rec("set_fixed_after_init", seti(c, ["reference"], [2]))
    rec("step_ok", step(c, 0.0))
    # NaN / non-unit inputs -> discard (time stays), instance usable after; each retry
    # starts at the last communication point (time cannot go backwards, issue 19)
    t = 0.01
    for key, names, vals in (("nan_input", ["p[1]"], [float("nan")]),
                             ("inf_reference", ["ad[3]"], [float("inf")]),
                             ("zero_q", ["q[1]"], [0.0]),
                             ("nonunit_q", ["q[1]"], [1.1])):
        setr(c, names, vals)
        rec(key, step(c, t))
        setr(c, ["p[1]", "ad[3]", "q[1]"], [0.0, 0.0, 1.0])
        rec(key + "_after", step(c, t))
        t += 0.01
    rec("step_size", [step(c, t, 0.0), step(c, t, -1.0), step(c, float("nan"))])
    rec("step_back", step(c, t - 0.02))
    setr(c, ["k_v"], [4.5])
    rec("tunable_invalid", step(c, t))
    setr(c, ["k_v"], [3.0])
    rec("tunable_fixed", step(c, t))
    # FMU state: garbage bytes, wrong sizes, corrupted checksum, round trip
    st = C.c_void_p()
    rec("get_state", lib.fmi2GetFMUstate(C.c_void_p(c), C.byref(st)))
    size = C.c_size_t()
    lib.fmi2SerializedFMUstateSize(C.c_void_p(c), st, C.byref(size))
    buf = (C.c_char * size.value)()
    rec("serialize", lib.fmi2SerializeFMUstate(C.c_void_p(c), st, buf, size))
    new = C.c_void_p()
    garbage = (C.c_char * size.value)(*([0x5a] * size.value))
    rec("deserialize_garbage", lib.fmi2DeSerializeFMUstate(C.c_void_p(c), garbage, size,
                                                           C.byref(new)))
    rec("deserialize_short", lib.fmi2DeSerializeFMUstate(C.c_void_p(c), buf, 7, C.byref(new)))
    flipped = (C.c_char * size.value).from_buffer_copy(buf)
    flipped[100] = bytes([flipped[100][0] ^ 1])
    rec("deserialize_flipped", lib.fmi2DeSerializeFMUstate(C.c_void_p(c), flipped, size,
                                                           C.byref(new)))
    fake = (C.c_char * 64)(*([0x11] * 64))
    rec("set_garbage_state", lib.fmi2SetFMUstate(C.c_void_p(c), fake))
    rec("serialize_small_buffer", lib.fmi2SerializeFMUstate(C.c_void_p(c), st, buf, 3))
    rec("deserialize_ok", lib.fmi2DeSerializeFMUstate(C.c_void_p(c), buf, size, C.byref(new)))
    rec("set_state_ok", lib.fmi2SetFMUstate(C.c_void_p(c), new))
    rec("free_states", [lib.fmi2FreeFMUstate(C.c_void_p(c), C.byref(st)),
                        lib.fmi2FreeFMUstate(C.c_void_p(c), C.byref(new))])
    rec("unsupported", [lib.fmi2CancelStep(C.c_void_p(c)),
                        lib.fmi2GetDirectionalDerivative(C.c_void_p(c), None, 0, None, 0,
                                                         None, None)])
    rec("terminate", [lib.fmi2Terminate(C.c_void_p(c)), lib.fmi2Terminate(C.c_void_p(c))])
    rec("step_after_terminate", step(c, 0.03))
    rec("reset", lib.fmi2Reset(C.c_void_p(c)))
    lib.fmi2FreeInstance(C.c_void_p(c))
    out["categories"] = sorted({cat for _, cat, _ in log if cat is not None})
    out["null_categories"] = sum(cat is None for _, cat, _ in log)
    print(json.dumps(out))
''')


def test_bad_call_catalogue(native_dir):
    """Wrong states, types, references, NULL pointers, bad parameters, NaN inputs, garbage
    FMU states: the documented status with a logged message, never a crash."""
    lib = os.path.join(native_dir, "binaries", "linux64", "MRPQuadController.so")
    run = subprocess.run([sys.executable, "-c", _CATALOGUE, lib, native_guid(), json.dumps(VR)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    ok, discard, error = 0, 2, 3

    def expect(key, status, *words):
        st, msgs = out[key]
        assert st == status, (key, out[key])
        text = " ".join(msgs)
        if status != ok:
            assert msgs, f"{key}: no message logged"
        for w in words:
            assert w in text, (key, w, msgs)

    for key in ("inst_wrong_guid", "inst_model_exchange", "inst_no_name"):
        expect(key, True, "fmi2Instantiate")
    assert out["inst_no_callbacks"][0] is True
    assert out["null_component"][0] == [error] * 3
    expect("get_in_instantiated", error, "fmi2GetReal", "instantiated")
    expect("step_in_instantiated", error, "fmi2DoStep")
    expect("exit_before_enter", error, "fmi2ExitInitializationMode")
    expect("enter_twice", error, "initialization mode")
    assert out["init_preview_T"][0] == [ok, [0.46 * 9.81]]
    for name in ("k_v", "k_p", "m", "delta", "jump_rule", "yaw_rate", "reference",
                 "mrp_set_start"):
        expect("param_" + name, error, name)
    expect("param_Jxy", error, "positive definite")
    expect("param_assumption1", error, "Assumption 1", "reference")
    assert out["unknown_vr"][0] == [error, error] and "999" in out["unknown_vr"][1][0]
    assert out["wrong_type"][0] == [error, error] and "mrp_set" in out["wrong_type"][1][0]
    expect("set_output", error, "output")
    assert out["null_arrays"][0] == [error, error]
    assert out["boolean_string"][0] == [error, error]
    expect("bad_log_category", error, "nonsense")
    expect("exit_ok", ok)
    expect("set_fixed_after_init", error, "reference", "fixed")
    expect("step_ok", ok)
    expect("nan_input", discard, "NaN")
    expect("inf_reference", discard, "reference sample")
    expect("zero_q", discard, "|q| = 0")
    expect("nonunit_q", discard, "|q| = 1.1")
    for key in ("nan_input", "inf_reference", "zero_q", "nonunit_q"):
        expect(key + "_after", ok)
    # a step size <= 0 or a non-finite time is a caller error (as the Reference-FMUs)
    assert out["step_size"][0] == [error] * 3 and "step size" in out["step_size"][1][0]
    expect("step_back", error, "time cannot go backwards")
    expect("tunable_invalid", discard, "k_v")
    expect("tunable_fixed", ok)
    for key in ("get_state", "serialize", "deserialize_ok", "set_state_ok"):
        expect(key, ok)
    for key in ("deserialize_garbage", "deserialize_short", "deserialize_flipped",
                "set_garbage_state", "serialize_small_buffer"):
        expect(key, error, "FMUstate")
    assert out["free_states"][0] == [ok, ok]
    assert out["unsupported"][0] == [error, error]
    assert out["terminate"][0] == [ok, error]
    expect("step_after_terminate", error, "terminated")
    expect("reset", ok)
    assert out["null_categories"] == 0
    assert set(out["categories"]) <= {"logStatusWarning", "logStatusDiscard",
                                      "logStatusError", "logAll"}


def test_fmu_state_carries_the_hybrid_memory(native_dir):
    """Serialize after a jump, restore into a fresh instance: identical continuation."""
    q = Rotation.from_rotvec([math.radians(200.0), 0.0, 0.0]).as_quat(scalar_first=True)
    x = np.zeros(13)
    x[6:10] = q
    r = np.zeros(25)
    r[15] = 1.0
    a = _slave(native_dir, {"mrp_set_start": 1}, "a")
    a.setReal(list(range(38)), [*x, *r])
    a.doStep(0.0, DT)
    assert a.getInteger([VR["mrp_set"], VR["n_jumps"]]) == [-1, 1]
    blob = a.serializeFMUstate(a.getFMUstate())
    b = _slave(native_dir, {}, "b")
    b.setFMUstate(b.deSerializeFMUstate(blob))
    x2 = x.copy()
    x2[6:10] = -Rotation.from_rotvec([math.radians(205.0), 0, 0]).as_quat(scalar_first=True)
    for s in (a, b):
        s.setReal(list(range(13)), list(x2))  # sign flipped: the lift must undo it
        s.doStep(DT, DT)
    outs = [s.getReal([VR[n] for n in REAL_OUT]) + s.getInteger([VR["mrp_set"]])
            for s in (a, b)]
    assert outs[0] == outs[1] and outs[0][-1] == -1
    for s in (a, b):
        s.terminate()
        s.freeInstance()


def test_cli_builds_native_fmu(tmp_path, capsys):
    from mrpquad_ctrl import cli

    rc = cli.main(["fmu", "build", "--native", "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    assert "0 problems" in capsys.readouterr().out
    assert read_model_description(str(tmp_path / "MRPQuadController.fmu")).guid == native_guid()


def test_libcosim_runs_the_native_fmu(native_fmu, plant_fmu, paper, tmp_path):
    """OSP libcosim (the SSP path of mrpquad_ctrl.cosim, unchanged) runs the native FMU: equal
    to the fmpy Jacobi master within 1e-9."""
    from mrpquad_ctrl.cosim import libcosim_cosimulate

    res = libcosim_cosimulate(native_fmu, plant_fmu, paper, t_final=10.0, dt=DT, substeps=10,
                              ssp_path=tmp_path / "native.ssp")
    ref = cosimulate(native_fmu, plant_fmu, paper, t_final=10.0, dt=DT, substeps=10,
                     order="jacobi", reference="internal")
    assert res.termination == "t_final"
    assert np.max(np.abs(res.x - ref.x)) <= 1e-9
    assert np.max(np.abs(res.fmu_u - ref.fmu_u)) <= 1e-9


# ------------------------------------------------------------------------- FMI 3.0 (3)
@pytest.fixture(scope="session")
def native3_dir(tmp_path_factory):
    fmu = build_native_controller_fmu(tmp_path_factory.mktemp("native3"), fmi_version=3)
    assert validate_fmu(str(fmu)) == []
    return extract(str(fmu), str(tmp_path_factory.mktemp("native3_x")))


def _slave3(unzipdir: str, values: dict | None = None, name: str = "c3"):
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(unzipdir)
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    vr3 = {v.name: v.valueReference for v in md.modelVariables}
    for k, v in (values or {}).items():
        (s.setInt32 if isinstance(v, int) else s.setFloat64)([vr3[k]], [v])
    s.exitInitializationMode()
    return s, vr3


def test_fmi3_arrays_and_steps_equal_fmi2(native3_dir, native_dir):
    """FMI 3.0 from the same model file: array variables, same outputs as the FMI 2 FMU
    (bit for bit: same model code and generated law) on random states, both rules."""
    md = read_model_description(native3_dir)
    dims = {v.name: [d.start for d in v.dimensions] for v in md.modelVariables}
    assert dims["p"] == [3] and dims["q"] == [4] and dims["qr"] == [4] and dims["tau"] == [3]
    assert [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    rng = np.random.default_rng(3)
    X, R = _random_samples(rng, 2000)
    blocks = ("p", "v", "q", "w", "pd", "vd", "ad", "jd", "sd", "qr", "wr", "dwr")
    for rule in (1, 2):
        s3, vr3 = _slave3(native3_dir, {"jump_rule": rule})
        s2 = _slave(native_dir, {"jump_rule": rule})
        out3 = [vr3[n] for n in ("T", "tau", "p_err_norm", "theta_err_norm", "V2")]
        for k in range(X.shape[0]):
            s3.setFloat64([vr3[b] for b in blocks], [*X[k], *R[k]])
            s2.setReal(list(range(38)), [*X[k], *R[k]])
            s3.doStep(k * DT, DT)
            s2.doStep(k * DT, DT)
            assert s3.getFloat64(out3, 7) == s2.getReal([VR[n] for n in REAL_OUT])
            assert s3.getInt32([vr3["mrp_set"], vr3["n_jumps"]]) == s2.getInteger(
                [VR["mrp_set"], VR["n_jumps"]])
        assert s3.getFloat64([vr3["time"]]) == [(X.shape[0] - 1) * DT + DT]
        assert s2.getInteger([VR["n_jumps"]])[0] > 0
        blob = s3.serializeFMUState(s3.getFMUState())
        s3b, _ = _slave3(native3_dir, {}, "c3b")
        s3b.setFMUState(s3b.deserializeFMUState(blob))
        assert s3b.getInt32([vr3["n_jumps"]]) == s3.getInt32([vr3["n_jumps"]])
        for s in (s3, s3b, s2):
            s.terminate()
            s.freeInstance()


_CATALOGUE3 = textwrap.dedent(r'''
    import ctypes as C, json, sys
    lib = C.CDLL(sys.argv[1]); token = sys.argv[2].encode(); VR = json.loads(sys.argv[3])
    log = []
    LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)
    @LOGGER
    def logger(env, status, category, message):
        log.append((status, category.decode() if category else None, message.decode()))
    P, S, D, I, B = C.c_void_p, C.c_size_t, C.c_double, C.c_int, C.c_bool
    lib.fmi3InstantiateCoSimulation.restype = P
    lib.fmi3InstantiateCoSimulation.argtypes = [C.c_char_p, C.c_char_p, C.c_char_p, B, B, B,
                                                B, P, S, P, LOGGER, P]
    for f in ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32"):
        getattr(lib, f).argtypes = [P, P, S, P, S]
    lib.fmi3EnterInitializationMode.argtypes = [P, B, D, D, B, D]
    lib.fmi3DoStep.argtypes = [P, D, D, B, P, P, P, P]
    lib.fmi3DeserializeFMUState.argtypes = [P, P, S, P]
    out = {}
    def rec(key, st):
        new = log[rec.n:]; rec.n = len(log)
        out[key] = [st, [m for _, _, m in new]]
    rec.n = 0
    inst = lambda t=token: lib.fmi3InstantiateCoSimulation(b"c3", t, None, 0, 0, 0, 0, None,
                                                           0, None, logger, None)
    U = lambda *v: (C.c_uint * len(v))(*v)
    F = lambda *v: (C.c_double * len(v))(*v)
    rec("wrong_token", inst(b"{x}") is None)
    c = C.c_void_p(inst())
    rec("get_before_init", lib.fmi3GetFloat64(c, U(VR["T"]), 1, F(0), 1))
    lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0)
    rec("bad_k_v", lib.fmi3SetFloat64(c, U(VR["k_v"]), 1, F(7.0), 1))
    rec("exit_bad_k_v", lib.fmi3ExitInitializationMode(c))
    lib.fmi3SetFloat64(c, U(VR["k_v"]), 1, F(3.0), 1)
    rec("exit_ok", lib.fmi3ExitInitializationMode(c))
    rec("wrong_count", lib.fmi3SetFloat64(c, U(VR["q"]), 1, F(1, 0, 0), 3))
    rec("wrong_type", lib.fmi3GetInt32(c, U(VR["T"]), 1, (C.c_int * 1)(), 1))
    rec("unknown_vr", lib.fmi3GetFloat64(c, U(999), 1, F(0), 1))
    rec("set_time", lib.fmi3SetFloat64(c, U(VR["time"]), 1, F(1.0), 1))
    rec("null_values", lib.fmi3GetFloat64(c, U(VR["T"]), 1, None, 1))
    lib.fmi3SetFloat64(c, U(VR["q"]), 1, F(float("nan"), 0, 0, 0), 4)
    rec("nan_q", lib.fmi3DoStep(c, 0.0, 0.01, 1, None, None, None, None))
    lib.fmi3SetFloat64(c, U(VR["q"]), 1, F(1, 0, 0, 0), 4)
    rec("step_ok", lib.fmi3DoStep(c, 0.0, 0.01, 1, None, None, None, None))
    rec("garbage_state", lib.fmi3DeserializeFMUState(c, (C.c_char * 64)(), 64,
                                                      C.byref(C.c_void_p())))
    rec("me_function", lib.fmi3GetNumberOfContinuousStates(c, C.byref(C.c_size_t())))
    rec("float32_empty", lib.fmi3GetFloat32(c, None, 0, None, 0))
    rec("terminate", [lib.fmi3Terminate(c), lib.fmi3Terminate(c)])
    lib.fmi3FreeInstance(c)
    out["null_categories"] = sum(cat is None for _, cat, _ in log)
    print(json.dumps(out))
''')


def test_fmi3_bad_call_catalogue(native3_dir):
    md = read_model_description(native3_dir)
    vr3 = {v.name: v.valueReference for v in md.modelVariables}
    lib = os.path.join(native3_dir, "binaries", "x86_64-linux", "MRPQuadController.so")
    run = subprocess.run([sys.executable, "-c", _CATALOGUE3, lib, md.guid, json.dumps(vr3)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    ok, discard, error = 0, 2, 3
    expected = {"wrong_token": True, "get_before_init": error, "bad_k_v": ok,
                "exit_bad_k_v": error, "exit_ok": ok, "wrong_count": error,
                "wrong_type": error, "unknown_vr": error, "set_time": error,
                "null_values": error, "nan_q": discard, "step_ok": ok,
                "garbage_state": error, "me_function": error, "float32_empty": ok,
                "terminate": [ok, error]}
    for key, st in expected.items():
        assert out[key][0] == st, (key, out[key])
        if st not in (ok, [ok, error]) or key == "terminate":
            assert out[key][1], f"{key}: no message"
    assert "k_v" in out["exit_bad_k_v"][1][0] and "NaN" in out["nan_q"][1][0]
    assert out["null_categories"] == 0
