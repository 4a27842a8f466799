"""The native C plant FMU (models/plant_fmu, built by mrpquad_models.fmu_build).

The FMU is built once per module in a temporary directory with the system C compiler. Checks:
fmpy validation; model description consistent with config.h and with the C start values;
Co-Simulation equal to the Python ``rk4_step`` loop (<= 1e-12; bit-identical for a diagonal J);
Model Exchange derivatives equal to ``quadrotor_rhs`` and a CVode run close to ``solve_ivp``;
FMU state get/set/serialize; reset; two instances in one process; bad parameters and
non-finite inputs (in a subprocess, with a capturing logger); the source FMU rebuilds.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu
from fmu_child import assert_rejected_then_usable, assert_start_values

from mrpquad_models import PlantParams, fmu_build, quadrotor_output, quadrotor_rhs, rk4_step

pytestmark = pytest.mark.skipif(
    shutil.which(os.environ.get("CC") or "gcc") is None, reason="no C compiler"
)

STATE_FMU = ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q_state[1]", "q_state[2]",
             "q_state[3]", "q_state[4]", "w[1]", "w[2]", "w[3]"]
X0_FMU = ["p0[1]", "p0[2]", "p0[3]", "v0[1]", "v0[2]", "v0[3]", "q0[1]", "q0[2]", "q0[3]",
          "q0[4]", "w0[1]", "w0[2]", "w0[3]"]
Q_OUT = ["q[1]", "q[2]", "q[3]", "q[4]"]
U_FMU = ["T", "tau[1]", "tau[2]", "tau[3]"]
J_FMU = ["Jxx", "Jyy", "Jzz", "Jxy", "Jxz", "Jyz"]

# a tumbling, accelerating flight: every term of eq (6) is exercised
X0 = np.array([0.1, -0.2, 1.0, 0.3, 0.1, -0.2, 0.98, 0.1, -0.15, 0.05, 0.5, -0.3, 0.8])
X0[6:10] /= np.linalg.norm(X0[6:10])
T_CONST = 5.0
TAU_CONST = np.array([1e-4, -2e-4, 3e-5])
J_FULL = np.array([[2.24e-3, 1e-4, -5e-5], [1e-4, 2.9e-3, 2e-4], [-5e-5, 2e-4, 5.3e-3]])


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    return fmu_build.build_plant_fmu(tmp_path_factory.mktemp("plant_fmu"))


@pytest.fixture(scope="module")
def md(plant_fmu):
    return read_model_description(plant_fmu, validate=True)


@pytest.fixture(scope="module")
def unzipdir(plant_fmu, tmp_path_factory):
    return extract(plant_fmu, unzipdir=str(tmp_path_factory.mktemp("plant_fmu_x")))


@pytest.fixture(scope="module")
def vr(md):
    return {v.name: v.valueReference for v in md.modelVariables}


def _j_entries(J):
    J = np.asarray(J, dtype=float)
    return [J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]]


def _slave(md, unzipdir, vr, name="plant", m=0.46, J=None, x0=X0, substeps=None,
           u=(T_CONST, *TAU_CONST)):
    """A Co-Simulation instance, initialised."""
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.setReal([vr[n] for n in X0_FMU], list(x0))
    s.setReal([vr["m"]], [m])
    if J is not None:
        s.setReal([vr[n] for n in J_FMU], _j_entries(J))
    if substeps is not None:
        s.setInteger([vr["substeps"]], [substeps])
    s.setReal([vr[n] for n in U_FMU], list(u))
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def _state(s, vr):
    return np.array(s.getReal([vr[n] for n in STATE_FMU]))


# ------------------------------------------------------------------------------------------
# Build, validation, model description
# ------------------------------------------------------------------------------------------


def test_validate_fmu(plant_fmu, md):
    assert validate_fmu(str(plant_fmu)) == []
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.coSimulation.modelIdentifier == "QuadrotorPlant"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.modelExchange.canGetAndSetFMUstate
    assert md.numberOfContinuousStates == 13 and md.numberOfEventIndicators == 0
    assert float(md.defaultExperiment.stepSize) == 0.01
    assert md.guid == fmu_build.plant_fmu_guid()


def test_fmu_contents_source_and_no_stray_files(plant_fmu):
    import zipfile

    with zipfile.ZipFile(plant_fmu) as zf:
        names = set(zf.namelist())
    assert names == {
        "modelDescription.xml",
        f"binaries/{fmpy.platform}/QuadrotorPlant{fmpy.sharedLibraryExtension}",
        "sources/buildDescription.xml",
        "sources/quadrotor_model.c", "sources/quadrotor_model.h", "sources/fmi2_glue.c",
        "sources/config.h", "sources/param_ranges.h", "sources/plant_binding.h",
        "sources/fmi_glue.h", "sources/fmi_model.h"}
    from fmpy.model_description import read_build_description

    (bc,) = read_build_description(str(plant_fmu), validate=True)
    assert bc.modelIdentifier == "QuadrotorPlant"
    assert bc.sourceFileSets[0].sourceFiles == list(fmu_build.SOURCE_FILES)


def test_model_structure(md):
    by_name = {v.name: v for v in md.modelVariables}
    outputs = [u.variable.name for u in md.outputs]
    assert outputs == ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", *Q_OUT,
                       "w[1]", "w[2]", "w[3]"]
    # ME state order = the Python state layout x[0..12]
    assert [u.variable.derivative.name for u in md.derivatives] == STATE_FMU
    assert [u.variable.name for u in md.derivatives] == [f"der({n})" for n in STATE_FMU]
    assert sorted(v.name for v in md.modelVariables if v.causality == "input") == sorted(U_FMU)
    # no direct feedthrough: outputs depend on states only (no algebraic loop for a master)
    inputs = {by_name[n] for n in U_FMU}
    for u in md.outputs:
        assert u.dependencies is not None and not inputs & set(u.dependencies)
    assert [d.name for d in md.outputs[6].dependencies] == ["q_state[1]", "q_state[2]",
                                                           "q_state[3]", "q_state[4]"]
    der_w1 = next(u for u in md.derivatives if u.variable.name == "der(w[1])")
    assert {d.name for d in der_w1.dependencies} == {"w[1]", "w[2]", "w[3]", "tau[1]",
                                                     "tau[2]", "tau[3]"}
    for v in md.modelVariables:
        assert v.description, v.name
        if not (v.name.startswith(("q", "der(q")) or v.name == "substeps"):
            assert v.unit, v.name
    assert by_name["substeps"].type == "Integer" and by_name["substeps"].variability == "fixed"
    for n in ["m", *J_FMU, "g", "k_norm", *X0_FMU]:
        assert (by_name[n].causality, by_name[n].variability) == ("parameter", "fixed")


def test_value_references_match_config_h(md):
    text = (fmu_build.PLANT_FMU_DIR / "config.h").read_text()
    d = {k: int(v) for k, v in re.findall(r"#define\s+(VR_\w+)\s+(\d+)", text)}
    expected = {n: d["VR_X"] + i for i, n in enumerate(STATE_FMU)}
    expected.update({f"der({n})": d["VR_DER"] + i for i, n in enumerate(STATE_FMU)})
    expected.update({n: d["VR_Q_OUT"] + i for i, n in enumerate(Q_OUT)})
    expected.update({"T": d["VR_T"], "m": d["VR_M"], "g": d["VR_G"],
                     "k_norm": d["VR_K_NORM"], "substeps": d["VR_SUBSTEPS"]})
    expected.update({f"tau[{i + 1}]": d["VR_TAU"] + i for i in range(3)})
    expected.update({n: d["VR_J"] + i for i, n in enumerate(J_FMU)})
    expected.update({n: d["VR_X0"] + i for i, n in enumerate(X0_FMU)})
    actual = {v.name: v.valueReference for v in md.modelVariables}
    assert actual == expected
    assert d["VR_REAL_END"] == d["VR_X0"] + 13


def test_start_values_match_c_defaults(md, unzipdir, vr):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="defaults")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    assert_start_values(md, s)
    # initial unknowns follow the start parameters during initialization
    assert _state(s, vr).tolist() == [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 3
    s.exitInitializationMode()
    s.terminate()
    s.freeInstance()
    pp = PlantParams()
    assert float(md.modelVariables[[v.name for v in md.modelVariables].index("T")].start) \
        == pytest.approx(pp.m * pp.g, abs=1e-12)


def test_name_mapping_and_bad_name(tmp_path):
    assert fmu_build.fmu_variable_name("p[0]") == "p[1]"
    assert fmu_build.fmu_variable_name("tau[2]") == "tau[3]"
    assert fmu_build.fmu_variable_name("T") == "T"
    assert fmu_build.python_variable_name("q[4]") == "q[3]"
    with pytest.raises(ValueError):
        fmu_build.python_variable_name("q[0]")
    with pytest.raises(ValueError, match="C identifier"):
        fmu_build.build_plant_fmu(tmp_path, name="bad name")
    with pytest.raises(fmu_build.FmuBuildError, match="not found"):
        fmu_build.build_plant_fmu(tmp_path, cc="/nonexistent/cc")


# ------------------------------------------------------------------------------------------
# Co-Simulation against the Python sampled-data integrator
# ------------------------------------------------------------------------------------------


def _python_run(x0, n, h, substeps, pp, u=(T_CONST, *TAU_CONST)):
    xs = [np.array(x0, dtype=float)]
    for _ in range(n):
        xs.append(rk4_step(xs[-1], u[0], np.array(u[1:]), h, substeps, pp))
    return np.array(xs)


@pytest.mark.parametrize(
    "J, substeps, h",
    [(None, 10, 0.01), (J_FULL, 10, 0.01), (J_FULL, 3, 0.02)],
    ids=["diagonal-J", "full-J", "full-J-3-substeps"],
)
def test_cs_equals_python_rk4(md, unzipdir, vr, J, substeps, h):
    n = round(1.0 / h)
    pp = PlantParams(J=PlantParams().J if J is None else J)
    s = _slave(md, unzipdir, vr, J=J, substeps=substeps)
    t, xs, ys = 0.0, [_state(s, vr)], []
    for _ in range(n):
        s.doStep(t, h)
        t += h
        xs.append(_state(s, vr))
        ys.append(s.getReal([vr[q] for q in Q_OUT]))
    s.terminate()
    s.freeInstance()
    ref = _python_run(X0, n, h, substeps, pp)
    err_x = float(np.max(np.abs(np.array(xs) - ref)))
    err_q = float(np.max(np.abs(np.array(ys) - np.array([quadrotor_output(x)[6:10]
                                                         for x in ref[1:]]))))
    print(f"\nCS vs rk4_step ({substeps} substeps, h={h}): max|dx| = {err_x:.3e}, "
          f"max|dq_out| = {err_q:.3e}")
    assert err_x <= 1e-12 and err_q <= 1e-12
    assert np.max(np.abs(ref[-1] - ref[0])) > 0.5  # the run really moves


def test_simulate_fmu_cs_equals_python(plant_fmu):
    start = dict(zip(X0_FMU, X0.tolist()))
    start.update(dict(zip(U_FMU, [T_CONST, *TAU_CONST.tolist()])))
    res = simulate_fmu(str(plant_fmu), fmi_type="CoSimulation", start_values=start,
                       stop_time=1.0, output_interval=0.01, output=STATE_FMU + Q_OUT)
    X = np.column_stack([res[n] for n in STATE_FMU])
    ref = _python_run(X0, 100, 0.01, 10, PlantParams())
    assert X.shape == ref.shape
    err = float(np.max(np.abs(X - ref)))
    print(f"\nsimulate_fmu CS vs rk4_step: max|dx| = {err:.3e}")
    assert err <= 1e-12
    Q = np.column_stack([res[n] for n in Q_OUT])
    np.testing.assert_allclose(np.linalg.norm(Q, axis=1), 1.0, rtol=0, atol=1e-15)


# ------------------------------------------------------------------------------------------
# Model Exchange
# ------------------------------------------------------------------------------------------


def test_me_derivatives_equal_quadrotor_rhs(md, unzipdir, vr):
    m = FMU2Model(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.setReal([vr[n] for n in J_FMU], _j_entries(J_FULL))
    m.setReal([vr[n] for n in U_FMU], [T_CONST, *TAU_CONST])
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.newDiscreteStates()
    m.enterContinuousTimeMode()
    pp = PlantParams(J=J_FULL)
    rng = np.random.default_rng(3)
    nx = 13
    dx = (ctypes.c_double * nx)()
    for _ in range(20):
        x = rng.normal(size=nx)  # includes non-unit quaternions
        m.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        m.getDerivatives(dx, nx)
        ref = quadrotor_rhs(x, T_CONST, TAU_CONST, pp.m, pp.J, pp.g, pp.k_norm, J_inv=pp.J_inv)
        np.testing.assert_allclose(np.array(dx), ref, rtol=1e-14, atol=1e-16)
        ref_y = quadrotor_output(x)
        assert np.array(m.getReal([vr[q] for q in Q_OUT])) == pytest.approx(ref_y[6:10],
                                                                            abs=1e-15)
        xs = (ctypes.c_double * nx)()
        m.getContinuousStates(xs, nx)
        assert list(xs) == list(x)
    m.terminate()
    m.freeInstance()


def test_me_simulation_matches_solve_ivp(plant_fmu):
    from scipy.integrate import solve_ivp

    start = dict(zip(X0_FMU, X0.tolist()))
    start.update(dict(zip(U_FMU, [T_CONST, *TAU_CONST.tolist()])))
    res = simulate_fmu(str(plant_fmu), fmi_type="ModelExchange", start_values=start,
                       stop_time=1.0, output_interval=0.01, relative_tolerance=1e-10,
                       output=STATE_FMU)
    X = np.column_stack([res[n] for n in STATE_FMU])
    sol = solve_ivp(lambda t, x: quadrotor_rhs(x, T_CONST, TAU_CONST), (0.0, 1.0), X0,
                    method="DOP853", rtol=1e-13, atol=1e-13, t_eval=res["time"])
    err = float(np.max(np.abs(X - sol.y.T)))
    print(f"\nME (CVode rtol 1e-10) vs solve_ivp (DOP853 1e-13): max|dx| = {err:.3e}")
    assert err < 1e-7


# ------------------------------------------------------------------------------------------
# FMU state, reset, several instances
# ------------------------------------------------------------------------------------------


def test_get_set_and_serialize_fmu_state(md, unzipdir, vr):
    s = _slave(md, unzipdir, vr, J=J_FULL)
    t, h = 0.0, 0.01
    for _ in range(50):
        s.doStep(t, h)
        t += h
    saved = s.getFMUstate()
    blob = s.serializeFMUstate(saved)
    x_saved = _state(s, vr)

    def run_on(t0):
        tt, out = t0, []
        for k in range(50):
            if k == 20:  # inputs are part of the state too
                s.setReal([vr["T"]], [3.0])
            s.doStep(tt, h)
            tt += h
            out.append(_state(s, vr))
        return np.array(out)

    first = run_on(t)
    s.setReal([vr["T"]], [T_CONST])
    s.setFMUstate(saved)
    assert _state(s, vr).tolist() == x_saved.tolist()
    assert s.getRealStatus(2) == pytest.approx(t)  # fmi2LastSuccessfulTime
    second = run_on(t)
    assert np.array_equal(first, second)

    restored = s.deSerializeFMUstate(blob)
    s.setReal([vr["T"]], [1.0])
    s.setFMUstate(restored)
    assert s.getReal([vr["T"]]) == [T_CONST]
    third = run_on(t)
    assert np.array_equal(first, third)
    s.freeFMUstate(saved)
    s.freeFMUstate(restored)
    s.terminate()
    s.freeInstance()


def test_reset_restores_defaults_and_reruns(md, unzipdir, vr):
    def run(s):
        t, out = 0.0, []
        for _ in range(30):
            s.doStep(t, 0.01)
            t += 0.01
            out.append(_state(s, vr))
        return np.array(out)

    s = _slave(md, unzipdir, vr, m=0.7, J=J_FULL, substeps=4)
    first = run(s)
    s.terminate()
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    assert s.getReal([vr["m"], vr["Jxy"], vr["T"]]) == [0.46, 0.0, 4.5126]
    assert s.getInteger([vr["substeps"]]) == [10]
    s.setReal([vr[n] for n in X0_FMU], list(X0))
    s.setReal([vr["m"]], [0.7])
    s.setReal([vr[n] for n in J_FMU], _j_entries(J_FULL))
    s.setInteger([vr["substeps"]], [4])
    s.setReal([vr[n] for n in U_FMU], [T_CONST, *TAU_CONST])
    s.exitInitializationMode()
    second = run(s)
    s.terminate()
    s.freeInstance()
    assert np.array_equal(first, second)


def test_two_instances_different_masses(md, unzipdir, vr):
    a = _slave(md, unzipdir, vr, name="light", m=0.46)
    b = _slave(md, unzipdir, vr, name="heavy", m=0.92)
    t = 0.0
    for _ in range(100):  # interleaved: no shared state between instances
        a.doStep(t, 0.01)
        b.doStep(t, 0.01)
        t += 0.01
    xa, xb = _state(a, vr), _state(b, vr)
    for s in (a, b):
        s.terminate()
        s.freeInstance()
    ra = _python_run(X0, 100, 0.01, 10, PlantParams(m=0.46))[-1]
    rb = _python_run(X0, 100, 0.01, 10, PlantParams(m=0.92))[-1]
    assert np.max(np.abs(xa - ra)) <= 1e-12 and np.max(np.abs(xb - rb)) <= 1e-12
    assert abs(xa[2] - xb[2]) > 0.1


def test_fixed_and_calculated_variables_cannot_be_set(md, unzipdir, vr):
    from fmpy.fmi1 import FMICallException

    s = _slave(md, unzipdir, vr)
    with pytest.raises(FMICallException):
        s.setReal([vr["m"]], [1.0])
    with pytest.raises(FMICallException):
        s.setReal([vr["p[1]"]], [1.0])
    with pytest.raises(FMICallException):
        s.setInteger([vr["substeps"]], [2])
    assert s.getReal([vr["m"]]) == [0.46]
    s.doStep(0.0, 0.01)  # still usable
    s.terminate()
    s.freeInstance()


# ------------------------------------------------------------------------------------------
# Bad parameters and inputs (in a subprocess, so a crash could not take pytest down)
# ------------------------------------------------------------------------------------------

_CHILD = textwrap.dedent(r"""
    import json, math, sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from tests.fmu_child import capturing_callbacks, status

    unzipdir, case = sys.argv[1], sys.argv[2]
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}

    cb, log = capturing_callbacks()

    def new(cls=FMU2Slave, name="child"):
        f = cls(guid=md.guid, unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate(callbacks=cb)
        f.setupExperiment(startTime=0.0)
        return f

    def messages_since(n):
        return [m for m in log[n:] if m[0] >= 2]

    out = {}
    if case == "bad_params":
        cases = {
            "m_negative": ([("m", -1.0)], []),
            "m_nan": ([("m", float("nan"))], []),
            "J_indefinite": ([("Jxy", 0.01)], []),
            "J_negative_entry": ([("Jyy", -2.9e-3)], []),
            "g_zero": ([("g", 0.0)], []),
            "k_norm_inf": ([("k_norm", float("inf"))], []),
            "q0_zero": ([("q0[1]", 0.0)], []),
            "p0_nan": ([("p0[2]", float("nan"))], []),
            "substeps_zero": ([], [("substeps", 0)]),
        }
        good = {"m": 0.46, "Jxy": 0.0, "Jyy": 2.9e-3, "g": 9.81, "k_norm": 1.0, "q0[1]": 1.0,
                "p0[2]": 0.0}
        for label, (reals, ints) in cases.items():
            f = new(name=label)
            for k, v in reals:
                f.setReal([vr[k]], [v])
            for k, v in ints:
                f.setInteger([vr[k]], [v])
            f.enterInitializationMode()
            n = len(log)
            st = status(f.exitInitializationMode)
            msgs = messages_since(n)
            # correct the parameter and retry: the instance must still be usable
            for k, _ in reals:
                f.setReal([vr[k]], [good[k]])
            for k, _ in ints:
                f.setInteger([vr[k]], [10])
            retry = status(f.exitInitializationMode)
            step = status(f.doStep, 0.0, 0.01)
            f.terminate()
            f.freeInstance()
            out[label] = {"status": st, "messages": msgs, "retry": retry, "step": step}
    elif case == "bad_inputs":
        f = new()
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.doStep(0.0, 0.01)
        states = [vr[k] for k in ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]",
                                  "q_state[1]", "q_state[2]", "q_state[3]", "q_state[4]",
                                  "w[1]", "w[2]", "w[3]"]]
        x1 = f.getReal(states)
        n = len(log)  # outside the declared range |T| <= 1e6: refused when set (issue 19)
        out["T_overflow"] = {"status": status(f.setReal, [vr["T"]], [1e308]),
                             "messages": messages_since(n), "T": f.getReal([vr["T"]])}
        for label, name, value in [("T_nan", "T", float("nan")),
                                   ("tau2_inf", "tau[2]", float("inf"))]:
            f.setReal([vr[name]], [value])
            n = len(log)
            st = status(f.doStep, 0.01, 0.01)
            out[label] = {"status": st, "messages": messages_since(n),
                          "unchanged": f.getReal(states) == x1,
                          "time": f.getRealStatus(2)}
            f.setReal([vr[name]], [4.5126 if name == "T" else 0.0])
        out["recovered"] = status(f.doStep, 0.01, 0.01)
        out["moved"] = f.getReal(states) != x1
        n = len(log)
        out["negative_step"] = status(f.doStep, 0.02, -0.01)
        out["negative_step_messages"] = messages_since(n)
        f.terminate()
        f.freeInstance()
        # Model Exchange: non-finite input -> error from fmi2GetDerivatives
        import ctypes
        me = new(FMU2Model, name="me_child")
        me.enterInitializationMode()
        me.exitInitializationMode()
        me.newDiscreteStates()
        me.enterContinuousTimeMode()
        me.setReal([vr["tau[1]"]], [float("nan")])
        dx = (ctypes.c_double * 13)()
        n = len(log)
        out["me_nan"] = {"status": status(me.getDerivatives, dx, 13),
                         "messages": messages_since(n)}
        me.terminate()
        me.freeInstance()
        # a wrong GUID is refused without crashing
        bad = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}",
                        unzipDirectory=unzipdir,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
        try:
            bad.instantiate(callbacks=cb)
            out["bad_guid"] = "instantiated"
        except Exception:
            out["bad_guid"] = "refused"
        out["bad_guid_logged"] = any("GUID" in m[2] for m in log)
    print("RESULT" + json.dumps(out))
""")


def _run_child(unzipdir, case):
    proc = subprocess.run([sys.executable, "-c", _CHILD, unzipdir, case], capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, f"child crashed ({proc.returncode}):\n{proc.stderr}"
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT"))
    return json.loads(line[len("RESULT"):])


def test_bad_parameters_rejected_with_named_message(unzipdir):
    out = _run_child(unzipdir, "bad_params")
    expect = {"m_negative": "parameter m", "m_nan": "parameter m", "J_indefinite": "parameter J",
              "J_negative_entry": "parameter J", "g_zero": "parameter g",
              "k_norm_inf": "parameter k_norm", "q0_zero": "parameter q0",
              "p0_nan": "parameter p0[2]", "substeps_zero": "parameter substeps"}
    assert_rejected_then_usable(out, expect)


def test_non_finite_inputs_rejected_and_process_survives(unzipdir):
    out = _run_child(unzipdir, "bad_inputs")
    for label, needle in [("T_nan", "input T"), ("tau2_inf", "input tau[2]")]:
        r = out[label]
        assert r["status"] == 3, (label, r)
        assert any(needle in m[2] for m in r["messages"]), (label, r)
        assert r["unchanged"] and r["time"] == pytest.approx(0.01)
    r = out["T_overflow"]  # beyond the declared range: refused by fmi2SetReal, T kept
    assert r["status"] == 3 and r["T"] == [pytest.approx(4.5126)], r
    assert any("input T = 1e+308 is outside its declared range" in m[2]
               for m in r["messages"]), r
    assert out["recovered"] == 0 and out["moved"]
    assert out["negative_step"] == 3 and out["negative_step_messages"]
    assert out["me_nan"]["status"] == 3
    assert any("input tau[1]" in m[2] for m in out["me_nan"]["messages"])
    assert out["bad_guid"] == "refused" and out["bad_guid_logged"]


# ------------------------------------------------------------------------------------------
# Source FMU and command line
# ------------------------------------------------------------------------------------------


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not available")
def test_source_fmu_rebuilds_with_fmpy(plant_fmu, tmp_path):
    from fmpy.build import build_platform_binary

    d = extract(plant_fmu, unzipdir=str(tmp_path / "src"))
    shutil.rmtree(os.path.join(d, "binaries"))
    (tmp_path / "build").mkdir()
    build_platform_binary(d, build_dir=tmp_path / "build")
    md = read_model_description(d)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = _slave(md, d, vr)
    t = 0.0
    for _ in range(100):
        s.doStep(t, 0.01)
        t += 0.01
    x = _state(s, vr)
    s.terminate()
    s.freeInstance()
    ref = _python_run(X0, 100, 0.01, 10, PlantParams())[-1]
    assert np.max(np.abs(x - ref)) <= 1e-12


def test_command_line_builds(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mrpquad_models.fmu_build", "--out",
                           str(tmp_path), "--name", "Plant2"], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    fmu = tmp_path / "Plant2.fmu"
    assert proc.stdout.strip() == str(fmu) and fmu.is_file()
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(fmu).coSimulation.modelIdentifier == "Plant2"
