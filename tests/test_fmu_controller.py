"""The controller FMU ``MRPQuadController.fmu`` (pythonfmu, FMI 2.0 Co-Simulation).

The FMU is built once per session into a temporary folder. References are independent of the
FMU's code path: :func:`mrpquad_ctrl.law.control_law` and :mod:`mrpquad_ctrl.hybrid` called
in this process on the same numbers, the trajectories of :mod:`mrpquad_ctrl.trajectory`, and
closed-form facts (the MRP switch of a pure rotation about a fixed axis happens at the first
angle phi with tan(phi / 4) >= 1 + delta).

Tolerances: T and tau are compared bit for bit (the FMU calls the same compiled kernel on the
same doubles); the norms ``p_err_norm`` / ``theta_err_norm`` are recomputed here with
``numpy.linalg.norm`` and compared to 1e-12 relative; values computed in another process are
compared to 1e-12 relative.

Crash-prone paths (error statuses, fatal initialization, double terminate, free after error,
fresh-process use of the packaged FMU) run in subprocesses, so a crash shows up as a failed
exit code instead of killing the test session.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.validation import validate_fmu

from mrpquad_ctrl import ControllerParams, control_law
from mrpquad_ctrl.hybrid import check_jump
from mrpquad_ctrl.law import control_law_fast
from mrpquad_ctrl.signals import REF_NAMES, STATE_NAMES
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_fmu import VARIABLES, build_controller_fmu

DT = 0.01
REAL_OUT = ["T", "tau[1]", "tau[2]", "tau[3]", "p_err_norm", "theta_err_norm", "V2"]
INT_OUT = ["mrp_set", "n_jumps"]


def fmi_names(names: list[str]) -> list[str]:
    """0-based Python contract names ``p[0]`` -> 1-based FMI names ``p[1]``."""
    out = []
    for n in names:
        base, idx = n[:-1].split("[")
        out.append(f"{base}[{int(idx) + 1}]")
    return out


X_FMI = fmi_names(STATE_NAMES)
R_FMI = fmi_names(REF_NAMES)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rot_quat(angle: float, axis) -> np.ndarray:
    """Quaternion (scalar first) of a rotation by ``angle`` about ``axis``."""
    a = unit(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * a])


def random_state(rng: np.random.Generator, scale: float = 0.5) -> np.ndarray:
    x = np.empty(13)
    x[0:3] = rng.normal(0.0, scale, 3) + [0.0, 0.0, 1.0]
    x[3:6] = rng.normal(0.0, scale, 3)
    x[6:10] = unit(rng.normal(size=4))
    x[10:13] = rng.normal(0.0, scale, 3)
    return x


def hover_ref() -> np.ndarray:
    r = np.zeros(25)
    r[15] = 1.0
    return r


def hover_state(q) -> np.ndarray:
    x = np.zeros(13)
    x[6:10] = q
    return x


def expected(x, r, h, prm: ControllerParams | None = None) -> dict:
    out = control_law(x, r, h, prm)
    return {"T": out.T, "tau": np.array(out.tau), "p_err_norm": float(np.linalg.norm(out.p_err)),
            "theta_err_norm": float(np.linalg.norm(out.theta_err)), "V2": out.V2,
            "mrp_set": int(out.h)}


def assert_matches(got: dict, exp: dict, exact: bool = True) -> None:
    """FMU outputs ``got`` against the in-process law ``exp`` (see module docs)."""
    tau = np.array([got["tau[1]"], got["tau[2]"], got["tau[3]"]])
    if exact:
        assert got["T"] == exp["T"]
        np.testing.assert_array_equal(tau, exp["tau"])
    else:
        np.testing.assert_allclose(got["T"], exp["T"], rtol=1e-12, atol=0)
        np.testing.assert_allclose(tau, exp["tau"], rtol=1e-12, atol=1e-15)
    for k in ("p_err_norm", "theta_err_norm", "V2"):
        np.testing.assert_allclose(got[k], exp[k], rtol=1e-12, atol=1e-15, err_msg=k)
    assert got["mrp_set"] == exp["mrp_set"]


# ------------------------------------------------------------------------------------------
# Fixtures and an in-process FMU driver
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    return build_controller_fmu(tmp_path_factory.mktemp("ctrl_fmu"))


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), str(tmp_path_factory.mktemp("ctrl_fmu_x")))


@pytest.fixture(scope="session")
def md(fmu_path):
    return read_model_description(str(fmu_path), validate=True)


class Ctrl:
    """One controller instance driven through fmpy's FMU2Slave, with a capturing logger."""

    _count = 0

    def __init__(self, unzipdir: str, md, params: dict | None = None, x=None, r=None,
                 start_time: float = 0.0):
        Ctrl._count += 1
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.kind = {v.name: v.type for v in md.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def _logger(env, name, status, category, message):
            self.log.append((int(status), (category or b"").decode(), (message or b"").decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        self._cb = cb  # keep the ctypes callbacks alive
        self.f = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                           modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName=f"ctrl{Ctrl._count}")
        self.f.instantiate(callbacks=cb, loggingOn=True)
        self.f.setupExperiment(startTime=start_time)
        self.f.enterInitializationMode()
        self.set(params or {})
        if x is not None:
            self.set_inputs(x, r)
        self.f.exitInitializationMode()

    def set(self, values: dict) -> None:
        reals = {k: v for k, v in values.items() if self.kind[k] == "Real"}
        ints = {k: v for k, v in values.items() if self.kind[k] == "Integer"}
        if reals:
            self.f.setReal([self.vr[k] for k in reals], [float(v) for v in reals.values()])
        if ints:
            self.f.setInteger([self.vr[k] for k in ints], [int(v) for v in ints.values()])

    def set_inputs(self, x, r=None) -> None:
        names = X_FMI + (R_FMI if r is not None else [])
        vals = list(x) + (list(r) if r is not None else [])
        self.f.setReal([self.vr[n] for n in names], [float(v) for v in vals])

    def step(self, t: float, dt: float = DT) -> int:
        """doStep; returns the FMI status (0 ok)."""
        try:
            self.f.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            return 0
        except FMICallException as exc:
            return exc.status

    def outputs(self) -> dict:
        vals = self.f.getReal([self.vr[n] for n in REAL_OUT])
        ints = self.f.getInteger([self.vr[n] for n in INT_OUT])
        return dict(zip(REAL_OUT + INT_OUT, list(vals) + list(ints)))

    def close(self) -> None:
        self.f.terminate()
        self.f.freeInstance()


# ------------------------------------------------------------------------------------------
# Model description
# ------------------------------------------------------------------------------------------


def test_validate_fmu_reports_no_problems(fmu_path, md):
    assert validate_fmu(str(fmu_path)) == []
    with zipfile.ZipFile(fmu_path) as zf:  # FMI 2.0 section 2.2.1: what the host needs
        deps = zf.read("documentation/externalDependencies.txt").decode()
    for words in ("numpy, scipy and numba", "mrpquad ", "libpython", "first instantiation",
                  "--native"):
        assert words in deps, words
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None and md.modelExchange is None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.defaultExperiment.stepSize == "0.01"
    assert md.defaultExperiment.startTime == "0.0"


def test_interface_names_units_and_model_structure(fmu_path, md):
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    units = {u.get("name") for u in root.iter("Unit")}
    svs = root.find("ModelVariables").findall("ScalarVariable")
    inputs = [sv.get("name") for sv in svs if sv.get("causality") == "input"]
    outputs = [sv.get("name") for sv in svs if sv.get("causality") == "output"]
    params = {sv.get("name"): sv for sv in svs if sv.get("causality") == "parameter"}
    # the contract (docs/guide/fmu.md, mrpquad_ctrl.fmi), 1-based
    assert inputs == X_FMI + R_FMI
    assert outputs == ["T", "tau[1]", "tau[2]", "tau[3]", "p_err_norm", "theta_err_norm",
                       "mrp_set", "V2", "n_jumps"]
    assert [sv.get("name") for sv in svs] == [v.name for v in VARIABLES]
    assert [int(sv.get("valueReference")) for sv in svs] == list(range(len(svs)))
    for sv in svs:
        (typ,) = list(sv)
        assert sv.get("description"), sv.get("name")
        if typ.tag == "Real":
            assert typ.get("unit") in units, sv.get("name")
        if sv.get("causality") == "output":
            # FMI 2.0 forbids a start value on initial="calculated" outputs
            assert sv.get("initial") == "calculated" and typ.get("start") is None
        else:
            assert typ.get("start") is not None, sv.get("name")
    assert {v.name: v.unit for v in md.modelVariables if v.name in ("T", "tau[1]", "w[2]",
                                                                    "Jxy", "sd[3]")} == {
        "T": "N", "tau[1]": "N.m", "w[2]": "rad/s", "Jxy": "kg.m2", "sd[3]": "m/s4"}
    # parameters: start values are ControllerParams() defaults; all of them tunable
    d = ControllerParams()
    tunable = ["k_p", "k_v", "k_omega", "k_theta", "k_b", "M_p", "M_v", "delta", "k_q", "m",
               "g"]
    for name in tunable:
        assert params[name].get("variability") == "tunable"
        assert float(params[name][0].get("start")) == getattr(d, name), name
    for i, name in enumerate(["Jxx", "Jyy", "Jzz"]):
        assert float(params[name][0].get("start")) == d.J[i, i]
    for name in ("Jxy", "Jxz", "Jyz", "jump_rule", "yaw_rate"):
        assert params[name].get("variability") == "tunable"
    for name in ("reference", "hover_x", "hover_y", "hover_z", "hover_yaw", "mrp_set_start"):
        assert params[name].get("variability") == "fixed"
    # ModelStructure: every output (1-based index) in Outputs and InitialUnknowns
    out_idx = sorted(str(i + 1) for i, sv in enumerate(svs) if sv.get("causality") == "output")
    ms = root.find("ModelStructure")
    assert sorted(u.get("index") for u in ms.find("Outputs")) == out_idx
    assert sorted(u.get("index") for u in ms.find("InitialUnknowns")) == out_idx
    assert all(u.get("dependencies") == "" for u in ms.find("Outputs"))


# ------------------------------------------------------------------------------------------
# One step equals the law
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_equals_control_law(unzipdir, md, seed):
    rng = np.random.default_rng(seed)
    x = random_state(rng)
    r = PaperTrajectory().sample(3.7 + seed)
    c = Ctrl(unzipdir, md, x=x, r=r)
    # initialization: outputs computed from the inputs (InitialUnknowns)
    assert_matches(c.outputs(), expected(x, r, 0))
    assert c.outputs()["n_jumps"] == 0
    assert c.step(0.0) == 0
    exp = expected(x, r, 0)  # shortest set: |theta| <= 1 < 1 + delta, so no jump
    assert_matches(c.outputs(), exp)
    # a second state, same memory
    x2 = random_state(rng)
    x2[6:10] = unit(x[6:10] + 0.1 * rng.normal(size=4))
    c.set_inputs(x2, r)
    assert c.step(DT) == 0
    assert_matches(c.outputs(), expected(x2, r, exp["mrp_set"]))
    c.close()


def test_every_parameter_is_wired(unzipdir, md):
    """Non-default values of every gain and model parameter: the FMU equals the law with the
    same named values (a swapped or ignored parameter changes the numbers)."""
    J = np.array([[2.5e-3, 1e-4, -5e-5], [1e-4, 3.1e-3, 2e-4], [-5e-5, 2e-4, 5.0e-3]])
    vals = {"k_p": 4.0, "k_v": 2.5, "k_omega": 0.02, "k_theta": 80.0, "k_b": 0.002,
            "M_p": 0.8, "M_v": 0.9, "delta": 0.1, "k_q": 0.3, "m": 0.5, "g": 9.7}
    prm = ControllerParams(**vals, J=J, yaw_rate="paper", jump_rule="v2_decrease")
    fmu_vals = dict(vals, Jxx=J[0, 0], Jyy=J[1, 1], Jzz=J[2, 2], Jxy=J[0, 1], Jxz=J[0, 2],
                    Jyz=J[1, 2], yaw_rate=2, jump_rule=2)
    rng = np.random.default_rng(7)
    x = random_state(rng)
    r = PaperTrajectory(M_p=0.8, M_v=0.9, g=9.7).sample(12.3)
    c = Ctrl(unzipdir, md, params=fmu_vals, x=x, r=r)
    assert c.step(0.0) == 0
    got = c.outputs()
    assert_matches(got, expected(x, r, 0, prm))
    default = expected(x, r, 0)
    assert abs(got["tau[1]"] - default["tau"][0]) > 1e-6  # the parameters matter here
    # each parameter on its own, changed during the run (tunable), then restored
    base = ControllerParams()
    j_xy, j_zz = base.J.copy(), base.J.copy()
    j_xy[0, 1] = j_xy[1, 0] = 1e-4
    j_zz[2, 2] = 6e-3
    cases = [("k_p", 4.0, 6.0, {"k_p": 4.0}), ("k_v", 2.5, 3.0, {"k_v": 2.5}),
             ("k_omega", 0.02, 0.01, {"k_omega": 0.02}),
             ("k_theta", 80.0, 100.0, {"k_theta": 80.0}), ("k_b", 0.002, 0.001, {"k_b": 0.002}),
             ("M_p", 0.8, 1.0, {"M_p": 0.8}), ("M_v", 0.9, 1.0, {"M_v": 0.9}),
             ("k_q", 0.3, 1.0, {"k_q": 0.3}), ("m", 0.5, 0.46, {"m": 0.5}), ("g", 9.7, 9.81, {"g": 9.7}),
             ("Jxy", 1e-4, 0.0, {"J": j_xy}), ("Jzz", 6e-3, 5.3e-3, {"J": j_zz}),
             ("yaw_rate", 2, 1, {"yaw_rate": "paper"})]
    c2 = Ctrl(unzipdir, md, x=x, r=r)
    for k, (name, value, start, change) in enumerate(cases):
        c2.set({name: value})
        assert c2.step(k * DT) == 0, c2.log[-1:]  # time only goes forward (issue 19)
        got1 = c2.outputs()
        assert_matches(got1, expected(x, r, 0, base.replace(**change)))
        assert (got1["T"], got1["tau[1]"]) != (default["T"], default["tau"][0]), name
        c2.set({name: start})
    assert c2.step(len(cases) * DT) == 0
    assert_matches(c2.outputs(), default)
    c.close()
    c2.close()


def test_jump_rule_fires_beyond_180_degrees(unzipdir, md):
    """Rotate the attitude about a fixed axis from 150 to 260 deg in 5 deg steps (reference:
    hover, identity). With the memory of the FMU the set switches exactly once, at the first
    angle with tan(phi / 4) >= 1 + delta (190 deg), as mrpquad_ctrl.hybrid says."""
    axis = [0.3, -0.5, 0.8]
    r = hover_ref()
    prm = ControllerParams()
    P = prm.as_array()
    angles = np.deg2rad(np.arange(150.0, 261.0, 5.0))
    c = Ctrl(unzipdir, md, x=hover_state(rot_quat(angles[0], axis)), r=r)
    h, n = None, 0
    switched_at = []
    for k, phi in enumerate(angles):
        x = hover_state(rot_quat(phi, axis))
        c.set_inputs(x, r)
        assert c.step(k * DT) == 0
        if h is None:
            h = int(control_law(x, r, 0).h)
        chk = check_jump(x, r, h, P, prm.delta, "paper")
        if chk.jump:
            h, n = -h, n + 1
            switched_at.append(round(math.degrees(phi)))
        got = c.outputs()
        assert got["n_jumps"] == n
        assert_matches(got, expected(x, r, h))
        assert got["theta_err_norm"] <= 1.0 + prm.delta
    first = min(a for a in range(150, 261, 5) if math.tan(math.radians(a) / 4) >= 1.06)
    assert switched_at == [first] == [190]
    assert c.outputs()["mrp_set"] == -1
    c.close()


def test_start_set_and_jump_rules(unzipdir, md):
    """mrp_set_start = +1 on attitude errors beyond 186.7 deg: the first step switches under
    the paper's rule; under v2_decrease only where check_jump says the physical V2 drops
    (both outcomes occur among these states)."""
    prm = ControllerParams()
    P = prm.as_array()
    r = hover_ref()
    rng = np.random.default_rng(3)
    outcomes = set()
    for k in range(8):
        x = hover_state(rot_quat(math.radians(200.0 + 5 * k), rng.normal(size=3)))
        x[10:13] = rng.normal(0.0, 60.0, 3)  # fast tumbling: a switch can raise V2
        for rule_code, rule in ((1, "paper"), (2, "v2_decrease")):
            chk = check_jump(x, r, 1, P, prm.delta, rule)
            c = Ctrl(unzipdir, md, params={"mrp_set_start": 1, "jump_rule": rule_code},
                     x=x, r=r)
            assert c.step(0.0) == 0
            got = c.outputs()
            h = -1 if chk.jump else 1
            assert got["n_jumps"] == (1 if chk.jump else 0)
            assert_matches(got, expected(x, r, h))
            if rule == "paper":
                assert chk.jump
            else:
                outcomes.add(chk.jump)
            c.close()
    assert outcomes == {True, False}


def test_quaternion_sign_lift(unzipdir, md):
    """A host delivering -q after q: the FMU keeps q continuous (the MRP set stays
    meaningful); the memoryless law on -q in the same set gives the shadow error."""
    rng = np.random.default_rng(11)
    x = random_state(rng)
    r = PaperTrajectory().sample(1.0)
    c = Ctrl(unzipdir, md, params={"mrp_set_start": 1}, x=x, r=r)
    assert c.step(0.0) == 0
    first = c.outputs()
    h = first["mrp_set"]
    xm = x.copy()
    xm[6:10] = -x[6:10]
    c.set_inputs(xm, r)
    assert c.step(DT) == 0
    assert c.outputs() == first
    assert_matches(c.outputs(), expected(x, r, h))
    assert not np.allclose(expected(xm, r, h)["tau"], expected(x, r, h)["tau"])
    c.close()


@pytest.mark.parametrize("reference", ["paper", "hover"])
def test_internal_reference(unzipdir, md, reference):
    """reference = 2 / 3: the FMU samples its own trajectory at the communication time and
    ignores the reference inputs (set to NaN here)."""
    rng = np.random.default_rng(5)
    x = random_state(rng)
    params = {"reference": 2 if reference == "paper" else 3}
    if reference == "paper":
        traj = PaperTrajectory()
    else:
        params.update(hover_x=0.5, hover_y=-1.0, hover_z=2.0, hover_yaw=0.7)
        traj = Hover(position=(0.5, -1.0, 2.0), yaw=0.7)
    c = Ctrl(unzipdir, md, params=params, x=x, start_time=2.0)
    c.set({n: float("nan") for n in R_FMI})
    h = int(control_law(x, traj.sample(2.0), 0).h)
    for k in range(5):
        t = 2.0 + k * DT
        assert c.step(t) == 0
        assert_matches(c.outputs(), expected(x, traj.sample(t), h))
    c.close()


# ------------------------------------------------------------------------------------------
# FMU state, reset, several instances, tunable changes
# ------------------------------------------------------------------------------------------


def _sweep_inputs():
    axis = [0.1, 0.9, -0.4]
    r = hover_ref()
    return [(hover_state(rot_quat(math.radians(a), axis)), r) for a in range(160, 240, 4)]


def test_fmu_state_restores_hybrid_memory(unzipdir, md):
    """get state, step N, set state, step N again: bit-identical outputs and jump counts;
    the same through serialize / deserialize. The snapshot is taken at 184 deg, where the
    memory (set +1, |theta| = tan 46 deg < 1 + delta) differs from the shortest set (-1),
    and the host then delivers the quaternion with alternating sign, so the outputs after
    the restore depend on h and on the last lifted quaternion."""
    seq = _sweep_inputs()
    k0 = 7  # angles 160, 164, ..., 184 stepped before the snapshot
    c = Ctrl(unzipdir, md, x=seq[0][0], r=seq[0][1])
    for k in range(k0):
        c.set_inputs(*seq[k])
        assert c.step(k * DT) == 0
    assert c.outputs()["mrp_set"] == 1 and c.outputs()["n_jumps"] == 0
    state = c.f.getFMUstate()
    blob = c.f.serializeFMUstate(state)

    def run():
        rows = []
        for k in range(k0, len(seq)):
            x, r = seq[k][0].copy(), seq[k][1]
            if k % 2 == 1:
                x[6:10] = -x[6:10]
            c.set_inputs(x, r)
            assert c.step(k * DT) == 0
            rows.append(c.outputs())
        return rows

    a = run()
    assert a[0]["n_jumps"] == 1 and a[0]["mrp_set"] == -1  # 188 deg: tan 47 deg > 1.06
    assert a[-1]["n_jumps"] == 1
    c.f.setFMUstate(state)
    assert run() == a
    c.f.freeFMUstate(state)
    state2 = c.f.deSerializeFMUstate(blob)
    c.f.setFMUstate(state2)
    assert run() == a
    c.f.freeFMUstate(state2)
    # a snapshot after the switch (n_jumps = 1), then back towards 160 deg: still one switch
    state3 = c.f.getFMUstate()

    def back():
        rows = []
        for j, k in enumerate(range(len(seq) - 1, k0 - 1, -1)):
            c.set_inputs(*seq[k])
            assert c.step((len(seq) + j) * DT) == 0
            rows.append(c.outputs())
        return rows

    b = back()
    assert [row["n_jumps"] for row in b] == [1] * len(b)
    c.f.setFMUstate(state3)
    assert back() == b
    c.f.freeFMUstate(state3)
    c.close()


def test_reset_returns_to_start_values(unzipdir, md):
    seq = _sweep_inputs()
    c = Ctrl(unzipdir, md, params={"k_p": 4.0}, x=seq[0][0], r=seq[0][1])
    for k, (x, r) in enumerate(seq):
        c.set_inputs(x, r)
        assert c.step(k * DT) == 0
    assert c.outputs()["n_jumps"] == 1
    c.f.reset()
    assert c.f.getReal([c.vr["k_p"], c.vr["q[1]"]]) == [6.0, 1.0]
    assert c.outputs()["n_jumps"] == 0
    c.f.setupExperiment(startTime=0.0)
    c.f.enterInitializationMode()
    c.set_inputs(*seq[0])
    c.f.exitInitializationMode()
    assert c.step(0.0) == 0
    assert_matches(c.outputs(), expected(*seq[0], 0))
    assert c.outputs()["n_jumps"] == 0
    c.close()


def test_two_instances_different_gains(unzipdir, md):
    rng = np.random.default_rng(21)
    pa = ControllerParams()
    pb = ControllerParams(k_p=3.0, k_v=1.5, k_theta=50.0, k_omega=0.05, m=0.6)
    a = Ctrl(unzipdir, md)
    b = Ctrl(unzipdir, md, params={"k_p": 3.0, "k_v": 1.5, "k_theta": 50.0, "k_omega": 0.05,
                                   "m": 0.6})
    ha = hb = 0
    x0 = random_state(rng, 0.3)
    for k in range(4):
        x = x0 + rng.normal(0.0, 0.02, 13)  # a continuous measurement sequence
        x[6:10] = unit(x[6:10])
        r = PaperTrajectory().sample(k * DT)
        a.set_inputs(x, r)
        b.set_inputs(x, r)
        assert a.step(k * DT) == 0 and b.step(k * DT) == 0
        ga, gb = a.outputs(), b.outputs()
        ea = control_law_fast(x, r, ha, pa.as_array())
        eb = control_law_fast(x, r, hb, pb.as_array())
        ha, hb = ga["mrp_set"], gb["mrp_set"]
        for got, ref in ((ga, ea), (gb, eb)):
            np.testing.assert_allclose([got["T"], got["tau[1]"], got["tau[2]"], got["tau[3]"]],
                                       ref.flat[0:4], rtol=1e-12, atol=1e-15)
        assert abs(ga["T"] - gb["T"]) > 1e-3
    a.close()
    b.close()


def test_tunable_change_and_invalid_tunable(unzipdir, md):
    rng = np.random.default_rng(2)
    x = random_state(rng)
    r = PaperTrajectory().sample(0.5)
    c = Ctrl(unzipdir, md, x=x, r=r)
    assert c.step(0.0) == 0
    h = c.outputs()["mrp_set"]
    before = c.outputs()
    c.set({"k_v": 5.0})  # invalid: 0 < k_v < 4
    n = len(c.log)
    assert c.step(DT) == 2  # fmi2Discard
    errors = [m for s, _, m in c.log[n:] if s >= 3]
    assert errors and "k_v" in errors[0]
    assert c.outputs() == before  # outputs kept
    c.set({"k_v": 2.0})
    assert c.step(2 * DT) == 0
    assert_matches(c.outputs(), expected(x, r, h, ControllerParams(k_v=2.0)))
    c.close()


# ------------------------------------------------------------------------------------------
# Subprocesses: fresh process, error paths
# ------------------------------------------------------------------------------------------

_FRESH = textwrap.dedent(r"""
    import json, math, sys
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Slave

    fmu, x, unzipdir = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
    md = read_model_description(fmu, validate=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    extract(fmu, unzipdir)  # into the test's tmp_path (a bare extract() leaks a temp folder)
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fresh")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setInteger([vr["reference"]], [2])
    xs = ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q[1]", "q[2]", "q[3]", "q[4]",
          "w[1]", "w[2]", "w[3]"]
    f.setReal([vr[n] for n in xs], x)
    f.exitInitializationMode()
    outs = [vr[n] for n in ("T", "tau[1]", "tau[2]", "tau[3]", "V2")]
    rows = []
    for k in range(10):
        f.doStep(k * 0.01, 0.01)
        rows.append(f.getReal(outs) + f.getInteger([vr["mrp_set"]]))
    f.terminate()
    f.freeInstance()
    # a generic tool run: fmpy's simulate_fmu with the DefaultExperiment step, hover inside
    res = simulate_fmu(fmu, stop_time=0.05, output_interval=0.01, validate=True,
                       start_values={"reference": 3, "hover_z": 0.0}, output=["T", "tau[2]"])
    slave = [m.__file__ for n, m in sys.modules.items() if n.startswith("mrpquad_controller_")]
    print(json.dumps({
        "rows": rows, "sim_T": [float(v) for v in res["T"]],
        "control": "control" in sys.modules, "matplotlib": "matplotlib" in sys.modules,
        "slave_files": slave, "law": sys.modules["mrpquad_ctrl.law"].__file__}))
""")


def test_packaged_fmu_in_fresh_process(fmu_path, tmp_path):
    """The FMU used by a fresh interpreter: numbers equal the law here, python-control and
    matplotlib are never imported, the slave code comes from the FMU's resources."""
    rng = np.random.default_rng(8)
    x = random_state(rng)
    res = subprocess.run([sys.executable, "-c", _FRESH, str(fmu_path), json.dumps(x.tolist()),
                          str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["control"] is False and out["matplotlib"] is False
    assert len(out["slave_files"]) == 1
    assert os.sep + "resources" + os.sep in out["slave_files"][0]
    import mrpquad_ctrl.law

    assert out["law"] == mrpquad_ctrl.law.__file__  # the installed law, not a copy
    traj = PaperTrajectory()
    h = int(control_law(x, traj.sample(0.0), 0).h)
    for k, row in enumerate(out["rows"]):
        e = control_law(x, traj.sample(k * DT), h)
        np.testing.assert_allclose(row[:5], [e.T, *e.tau, e.V2], rtol=1e-12, atol=1e-15)
        assert row[5] == h
    m, g = ControllerParams().m, ControllerParams().g
    # hover at the origin with the defaults of the inputs (at rest, level): T = m g
    np.testing.assert_allclose(out["sim_T"], m * g, rtol=1e-12)


_ERRORS = textwrap.dedent(r"""
    import json, sys
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)

    unzipdir = sys.argv[1]
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []

    def _logger(env, name, status, category, message):
        log.append([int(status), (category or b"").decode(), (message or b"").decode()])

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

    def new(name):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate(callbacks=cb, loggingOn=True)
        f.setupExperiment(startTime=0.0)
        return f

    def errors_since(n):
        return [m[2] for m in log[n:] if m[0] >= 3]

    out = {}
    f = new("bad_inputs")
    f.enterInitializationMode()
    f.exitInitializationMode()
    out["ok"] = status(f.doStep, 0.0, 0.01)
    good = f.getReal([vr["T"], vr["tau[1]"]])
    t = 0.01  # steps only go forward from the last communication point (issue 19)
    for key, name, value in (("nan", "p[1]", float("nan")), ("inf", "w[3]", float("inf")),
                             ("nonunit", "q[1]", 2.0), ("ref_nan", "sd[2]", float("nan"))):
        n = len(log)
        f.setReal([vr[name]], [value])
        st = status(f.doStep, t, 0.01)  # discarded: the communication point stays at t
        kept = f.getReal([vr["T"], vr["tau[1]"]]) == good
        f.setReal([vr[name]], [1.0 if name == "q[1]" else 0.0])
        out[key] = [st, errors_since(n), kept, status(f.doStep, t, 0.01)]
        t += 0.01
    for key, h in (("h_zero", 0.0), ("h_neg", -0.01), ("h_nan", float("nan"))):
        n = len(log)
        out[key] = [status(f.doStep, t, h), errors_since(n), status(f.doStep, t, 0.01)]
        t += 0.01
    out["terminate1"] = status(f.terminate)
    out["terminate2"] = status(f.terminate)
    f.freeInstance()

    for key, pname, value in (("k_v", "k_v", 5.0), ("m", "m", -1.0), ("J", "Jxx", -1e-3)):
        f = new("bad_" + key)
        f.enterInitializationMode()
        f.setReal([vr[pname]], [value])
        n = len(log)
        st = status(f.exitInitializationMode)
        out["init_" + key] = [st, errors_since(n)]
        out["init_" + key + "_step"] = status(f.doStep, 0.0, 0.01)
        out["init_" + key + "_terminate"] = [status(f.terminate), status(f.terminate)]
        f.freeInstance()
    # more invalid values: accepted by the setters, refused at exitInitializationMode
    kind = {v.name: v.type for v in md.modelVariables}
    for key, pname, value in (("k_p_nan", "k_p", float("nan")), ("J_not_pd", "Jxy", 0.01),
                              ("jump_rule", "jump_rule", 7), ("reference", "reference", 9)):
        f = new("bad2_" + key)
        f.enterInitializationMode()
        n = len(log)
        setter = f.setInteger if kind[pname] == "Integer" else f.setReal
        st_set = status(setter, [vr[pname]], [value])
        st = status(f.exitInitializationMode)
        out["init2_" + key] = [st_set, st, errors_since(n), status(f.doStep, 0.0, 0.01),
                               status(f.terminate)]
        f.freeInstance()
    # a tunable code out of range during the run: the next doStep is discarded, then recovers
    f = new("bad_tunable_code")
    f.enterInitializationMode()
    f.exitInitializationMode()
    ok0 = status(f.doStep, 0.0, 0.01)
    n = len(log)
    st_set = status(f.setInteger, [vr["yaw_rate"]], [0])
    st_step = status(f.doStep, 0.01, 0.01)
    errs = errors_since(n)
    f.setInteger([vr["yaw_rate"]], [1])
    out["tunable_code"] = [ok0, st_set, st_step, errs, status(f.doStep, 0.02, 0.01)]
    f.terminate()
    f.freeInstance()
    # unknown value references (a host using another FMU's model description): refused with
    # a message; the instance and the host survive (twice: the second instance crashed once)
    for i in range(2):
        f = new(f"bad_vr{i}")
        f.enterInitializationMode()
        f.exitInitializationMode()
        n = len(log)
        sts = [status(f.setReal, [999], [1.0]), status(f.getReal, [vr["T"], 999]),
               status(f.setInteger, [999], [1]), status(f.getInteger, [10**6])]
        out[f"bad_vr{i}"] = [sts, errors_since(n), status(f.doStep, 0.0, 0.01),
                             status(f.terminate)]
        f.freeInstance()
    import gc
    gc.collect()
    for key, fn in (("fixed_after_init", lambda f: f.setInteger([vr["reference"]], [2])),
                    ("set_output", lambda f: f.setReal([vr["T"]], [1.0]))):
        f = new(key)
        f.enterInitializationMode()
        f.exitInitializationMode()
        n = len(log)
        out[key] = [status(fn, f), errors_since(n), status(f.terminate)]
        f.freeInstance()
    out["alive"] = True
    print(json.dumps(out))
""")


def test_error_paths_in_subprocess(unzipdir):
    res = subprocess.run([sys.executable, "-c", _ERRORS, unzipdir], capture_output=True,
                         text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr  # no crash, also not at interpreter exit
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["ok"] == 0 and out["alive"]
    for key, words in (("nan", "NaN or inf"), ("inf", "NaN or inf"), ("nonunit", "unit norm"),
                       ("ref_nan", "reference sample contains NaN")):
        st, errors, kept, after = out[key]
        assert st in (2, 3), key  # fmi2Discard (or fmi2Error)
        assert any(words in e for e in errors), (key, errors)
        assert kept, key  # outputs keep their last values
        assert after == 0, key  # the instance stays usable
    for key in ("h_zero", "h_neg", "h_nan"):  # FMI 2.0: communicationStepSize > 0
        st, errors, after = out[key]
        assert st in (2, 3) and after == 0, (key, out[key])
        assert any("step size must be a finite number > 0" in e for e in errors), (key, errors)
    assert out["terminate1"] == 0  # the second terminate (and free) only must not crash
    for key, name in (("k_v", "k_v"), ("m", "m"), ("J", "J")):
        st, errors = out["init_" + key]
        assert st >= 3, key  # pythonfmu reports a raised exception as fmi2Fatal
        assert any(f"{name} must" in e for e in errors), (key, errors)
        assert out["init_" + key + "_step"] != 0, key  # never runs with invalid parameters
    for key, words in (("fixed_after_init", "fixed parameter 'reference'"),
                       ("set_output", "'T' (causality output) cannot be set")):
        st, errors, _ = out[key]
        assert st >= 3 and any(words in e for e in errors), (key, out[key])
    refused = {"k_p_nan": "k_p must", "J_not_pd": "J must be positive definite",
               "jump_rule": "jump_rule must be one of 1 paper, 2 v2_decrease; got 7",
               "reference": "reference must be one of 1 external, 2 paper, 3 hover; got 9"}
    for key, words in refused.items():
        st_set, st, errors, st_step, st_term = out["init2_" + key]
        assert st_set == 0, key  # validated with the other parameters, like k_v = 5
        assert st >= 3 and any(words in e for e in errors), (key, errors)
        assert st_step != 0 and st_term == 0, key
    ok0, st_set, st_step, errors, after = out["tunable_code"]
    assert (ok0, st_set, st_step, after) == (0, 0, 2, 0), out["tunable_code"]
    assert any("yaw_rate must be one of 1 exact, 2 paper; got 0" in e for e in errors), errors
    for i in range(2):
        sts, errors, st_step, st_term = out[f"bad_vr{i}"]
        assert all(st >= 3 for st in sts), sts
        assert sum("value reference(s) [999] do not exist" in e for e in errors) == 3, errors
        assert any("value reference(s) [1000000] do not exist" in e for e in errors), errors
        assert st_step == 0 and st_term == 0  # the instance was not freed under the host


# ------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------


def test_cli_fmu_build(tmp_path, capsys):
    from mrpquad_ctrl.cli import main

    target = tmp_path / "sub" / "Ctrl.fmu"
    assert main(["fmu", "build", "--out", str(target)]) == 0
    assert target.is_file()
    assert "validate_fmu: 0 problems" in capsys.readouterr().out
    assert validate_fmu(str(target)) == []
    assert main(["fmu"]) == 2


@pytest.mark.skipif(shutil.which(os.environ.get("CC") or "gcc") is None, reason="no C compiler")
def test_cli_fmu_build_with_plant(tmp_path, capsys):
    from mrpquad_ctrl.cli import main

    assert main(["fmu", "build", "--out", str(tmp_path), "--plant"]) == 0
    assert (tmp_path / "MRPQuadController.fmu").is_file()
    assert (tmp_path / "QuadrotorPlant.fmu").is_file()
    assert capsys.readouterr().out.count("validate_fmu: 0 problems") == 2


_SIMULATE_BAD_PARAMETER = r"""
import sys
import fmpy
try:
    fmpy.simulate_fmu(sys.argv[1], stop_time=0.05, output_interval=0.01,
                      start_values={"k_v": -1.0})
except Exception as exc:
    print("RAISED", exc)
"""


def test_simulate_fmu_reports_a_bad_parameter_without_debug_logging(fmu_path):
    """fmpy's simulate_fmu instantiates with loggingOn off; pythonfmu then drops every message,
    so the slave hands its error to the host's logger itself (slave module docs)."""
    res = subprocess.run([sys.executable, "-c", _SIMULATE_BAD_PARAMETER, str(fmu_path)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert "RAISED" in res.stdout and "fmi2ExitInitializationMode" in res.stdout, res.stdout
    errors = [line for line in (res.stdout + res.stderr).splitlines() if "k_v" in line]
    assert any("[ERROR]" in line and "must be finite and > 0" in line for line in errors), (
        res.stdout, res.stderr)
