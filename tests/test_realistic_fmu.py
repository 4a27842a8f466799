"""The realistic plant as a native C FMU (models/realistic_fmu, realistic_fmu_build).

Checks: fmpy validation; value references of the generated model description equal config.h;
start values equal the C defaults and :meth:`RotorcraftParams.ardrone2`; Co-Simulation equals
the Python model (``realistic_rk4``) over 5 s of a deterministic command sequence with wind and
saturating torques; bad parameters give fmi2Error with a message naming them (in a subprocess,
with a capturing logger), and the instance stays usable.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from fmu_child import assert_rejected_then_usable, assert_start_values

from mrpquad_models import realistic_fmu_build as rfb
from mrpquad_models.realistic import (
    RotorcraftParams,
    mix,
    realistic_initial_state,
    realistic_rk4,
)

pytestmark = pytest.mark.skipif(
    shutil.which(os.environ.get("CC") or "gcc") is None, reason="no C compiler"
)

STATES = ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q_state[1]", "q_state[2]",
          "q_state[3]", "q_state[4]", "w[1]", "w[2]", "w[3]", "omega[1]", "omega[2]",
          "omega[3]", "omega[4]"]
INPUTS = ["T", "tau[1]", "tau[2]", "tau[3]", "wind[1]", "wind[2]", "wind[3]"]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    return rfb.build_realistic_plant_fmu(tmp_path_factory.mktemp("rlfmu"))


@pytest.fixture(scope="module")
def md(fmu):
    return read_model_description(str(fmu))


@pytest.fixture(scope="module")
def unzipdir(fmu, tmp_path_factory):
    return extract(str(fmu), str(tmp_path_factory.mktemp("rlfmu_x")))


@pytest.fixture(scope="module")
def vr(md):
    return {v.name: v.valueReference for v in md.modelVariables}


def _slave(md, unzipdir, name="rl"):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    return s


def test_validate_and_contents(fmu, md):
    assert validate_fmu(str(fmu)) == []
    assert md.coSimulation is not None and md.modelExchange is None
    assert md.guid == rfb.realistic_fmu_guid()
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    assert names == {"modelDescription.xml", "sources/buildDescription.xml",
                     f"binaries/{fmpy.platform}/RealisticPlant{fmpy.sharedLibraryExtension}",
                     *[f"sources/{f}" for f in ("quadrotor_model.c", "quadrotor_model.h",
                                                "realistic_model.c", "realistic_model.h",
                                                "fmi2_glue.c", "config.h", "param_ranges.h",
                                                "plant_binding.h", "fmi_glue.h",
                                                "fmi_model.h")]}
    outputs = [u.variable.name for u in md.outputs]
    assert outputs == ["p[1]", "p[2]", "p[3]", "v[1]", "v[2]", "v[3]", "q[1]", "q[2]", "q[3]",
                       "q[4]", "w[1]", "w[2]", "w[3]"]
    assert sorted(v.name for v in md.modelVariables if v.causality == "input") == sorted(INPUTS)


def test_value_references_match_config_h(md, vr):
    text = (rfb.REALISTIC_FMU_DIR / "config.h").read_text()
    d = {k: int(v) for k, v in re.findall(r"#define\s+(VR_\w+|N_\w+)\s+(\d+)", text)}
    assert [vr[n] for n in STATES] == list(range(d["VR_X"], d["VR_X"] + d["N_STATES"]))
    assert [vr[f"q[{i}]"] for i in range(1, 5)] == list(range(d["VR_COMPUTED"],
                                                            d["VR_COMPUTED"] + 4))
    assert [vr[n] for n in INPUTS] == list(range(d["VR_INPUT"], d["VR_PARAM"]))
    params = [v for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"]
    assert sorted(v.valueReference for v in params) == list(range(d["VR_PARAM"],
                                                                  d["VR_REAL_END"]))
    assert d["VR_X0"] - d["VR_PARAM"] == d["N_PARAMS"] and vr["substeps"] == d["VR_SUBSTEPS"]
    # the C parameter order (realistic_model.c NAMES) is the value-reference order
    csrc = (rfb.REALISTIC_FMU_DIR / "realistic_model.c").read_text()
    i0 = csrc.index("NAMES[RL_NPARAM]")
    cnames = re.findall(r'"([^"]+)"', csrc[i0:csrc.index("};", i0)])
    by_vr = sorted(params, key=lambda v: v.valueReference)
    assert [v.name for v in by_vr[:d["N_PARAMS"]]] == cnames


def test_start_values_equal_c_defaults_and_ardrone2(md, unzipdir, vr):
    s = _slave(md, unzipdir, "defaults")
    s.enterInitializationMode()
    assert_start_values(md, s)
    s.exitInitializationMode()
    s.terminate()
    s.freeInstance()
    p = RotorcraftParams.ardrone2()
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert start["k_eta"] == p.k_eta and start["k_m"] == p.k_m and start["tau_m"] == p.tau_m
    assert start["omega_max"] == p.omega_max and start["omega0[1]"] == p.hover_omega
    assert [start[f"rotor_x[{i}]"] for i in range(1, 5)] == list(p.rotor_positions[:, 0])
    assert [start[f"c_D[{i}]"] for i in range(1, 4)] == list(p.c_D)


def _command(k: int) -> np.ndarray:
    """Deterministic commands: thrust and torques sweeping into saturation, gusty wind."""
    t = 0.01 * k
    return np.array([4.6 + 2.0 * math.sin(1.3 * t), 0.03 * math.sin(2.0 * t),
                     -0.02 * math.cos(1.7 * t), 0.06 * math.sin(0.9 * t),
                     2.0 * math.sin(0.5 * t), -1.0, 0.3 * math.cos(2.2 * t)])


def test_cs_equals_python_model(md, unzipdir, vr):
    """5 s (500 steps of 10 ms, 10 RK4 substeps): FMU states equal realistic_rk4 to <= 1e-9
    (max abs over all 17 states; measured ~1e-13), outputs q normalised."""
    p = RotorcraftParams.ardrone2()
    x0 = realistic_initial_state(np.r_[0.1, -0.2, 1.0, 0.3, 0.1, -0.2, 1.0, 0, 0, 0,
                                       0.5, -0.3, 0.8], p)
    s = _slave(md, unzipdir, "cs")
    s.enterInitializationMode()
    x0_names = ["q0" + n[7:] if n.startswith("q_state") else n.replace("[", "0[", 1)
                for n in STATES]
    s.setReal([vr[n] for n in x0_names], list(x0))
    s.exitInitializationMode()
    svr = [vr[n] for n in STATES]
    x = x0.copy()
    worst = 0.0
    for k in range(500):
        u = _command(k)
        s.setReal([vr[n] for n in INPUTS], list(u))
        s.doStep(0.01 * k, 0.01)
        x = realistic_rk4(x, u, 0.01, 10, p)
        worst = max(worst, float(np.max(np.abs(np.array(s.getReal(svr)) - x))))
    q = np.array(s.getReal([vr[f"q[{i}]"] for i in range(1, 5)]))
    s.terminate()
    s.freeInstance()
    assert worst <= 1e-9, worst
    np.testing.assert_allclose(q, x[6:10] / np.linalg.norm(x[6:10]), rtol=0, atol=1e-9)
    sat = [mix(p, u[0], u[1:4])[1:] for u in map(_command, range(500))]
    assert min(a for _, a in sat) < 1.0  # the yaw saturation branch was exercised
    print(f"FMU vs Python max |dx| over 5 s: {worst:.3g}")


_CHILD = textwrap.dedent("""
    import json, sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from tests.fmu_child import capturing_callbacks, status

    unzipdir = sys.argv[1]
    md = read_model_description(unzipdir)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}

    cb, log = capturing_callbacks()

    cases = {"tau_m_zero": ("tau_m", 0.0), "k_eta_negative": ("k_eta", -1.0),
             "omega_max_below_min": ("omega_max", -5.0), "c_D_nan": ("c_D[2]", float("nan")),
             "rotor_dir_bad": ("rotor_dir[3]", 0.5), "mass_zero": ("m", 0.0),
             "coplanar_rotors": ("rotor_y[1]", 0.0), "omega0_negative": ("omega0[2]", -1.0)}
    out = {}
    for label, (name, value) in cases.items():
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=label)
        f.instantiate(callbacks=cb)
        f.setupExperiment(startTime=0.0)
        f.setReal([vr[name]], [value])
        if label == "coplanar_rotors":  # all hubs on the x axis: no roll authority
            f.setReal([vr[f"rotor_y[{i}]"] for i in range(1, 5)], [0.0] * 4)
        f.enterInitializationMode()
        n = len(log)
        st = status(f.exitInitializationMode)
        msgs = [m for m in log[n:] if m[0] >= 2]
        for k in ([name] if label != "coplanar_rotors" else
                  [f"rotor_y[{i}]" for i in range(1, 5)]):
            f.setReal([vr[k]], [float(start[k])])
        retry = status(f.exitInitializationMode)
        step = status(f.doStep, 0.0, 0.01)
        f.terminate()
        f.freeInstance()
        out[label] = {"status": st, "messages": msgs, "retry": retry, "step": step}
    print("RESULT" + json.dumps(out))
""")


def test_bad_parameters_rejected_with_named_message(unzipdir):
    proc = subprocess.run([sys.executable, "-c", _CHILD, unzipdir], capture_output=True,
                          text=True, timeout=120, check=False)
    assert proc.returncode == 0, f"child crashed ({proc.returncode}):\n{proc.stderr}"
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT"))
    out = json.loads(line[len("RESULT"):])
    expect = {"tau_m_zero": "parameter tau_m", "k_eta_negative": "parameter k_eta",
              "omega_max_below_min": "parameter omega_max", "c_D_nan": "parameter c_D[2]",
              "rotor_dir_bad": "parameter rotor_dir[3]", "mass_zero": "parameter m",
              "coplanar_rotors": "singular allocation",
              "omega0_negative": "parameter omega0[2]"}
    assert_rejected_then_usable(out, expect)


def test_command_line_builds(tmp_path):
    assert rfb.main(["--out", str(tmp_path), "--name", "RL2"]) == 0
    assert (tmp_path / "RL2.fmu").is_file()
    assert rfb.main(["--out", str(tmp_path), "--name", "not-an-identifier"]) == 1
