"""Co-simulation of the controller FMU with the C plant FMU (mrpquad_ctrl.cosim, .ssp).

Both FMUs are built once per session. References are independent of the master:

* Gauss-Seidel (the default order) against the project's sampled-data simulation of the
  python-control systems, ``simulate_sampled`` (same 0.01 s step, ZOH, plant RK4 with 10
  substeps): <= 1e-9 on states and commands, identical MRP sets and jump samples -- for 10 s
  of the paper scenario and for a spinning start whose first jump is at a later sample;
* Jacobi order against a plain loop written here (law + ``rk4_step``, command delayed by one
  sample);
* OSP libcosim (libcosimpy, a second FMI host, run from the SSP package in a child process)
  against ``cosimulate(order="jacobi")``: <= 1e-9 on states and commands;
* the SSP's SystemStructure.ssd: well-formed XML, valid against the SSP 1.0 XSD that fmpy
  ships (and read by fmpy's SSP reader), both FMUs referenced and packed, one connection
  for every signal, parameter bindings matching the run;
* ``mrpquad cosim`` end to end (files, CSV = the API's result) and its bad-input exits.

Measured on the development machine (2026-12-12): Gauss-Seidel vs simulate_sampled 0.0 on
the plant outputs (1.8e-12 vs the raw, unnormalised state) and 0.0 on the commands; libcosim
vs fmpy Jacobi 5.2e-15 on the states, 1.2e-14 on the commands (libcosim passes
``t = k * 1e7 ns`` converted to seconds, which differs from ``k * 0.01`` in the last bit,
and the internal reference is sampled at that time).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy.ssp
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from lxml import etree

from mrpquad_ctrl import cli
from mrpquad_ctrl.cosim import (
    CONTROLLER_DIAG,
    CONTROLLER_INT,
    PLANT_INPUTS,
    SSD_FILE,
    SSD_NS,
    STATE_NAMES_FMU,
    CosimError,
    FMUFileError,
    check_fmu,
    cosimulate,
    internal_reference,
    libcosim_cosimulate,
)
from mrpquad_ctrl.cosim.ssp import OMS_NS
from mrpquad_ctrl.hybrid import check_jump, shortest_set
from mrpquad_ctrl.iosys import closed_loop_iosys
from mrpquad_ctrl.law import LAW_SLICE, control_law_fast
from mrpquad_ctrl.metrics import tracking_metrics
from mrpquad_ctrl.scenarios import get_scenario
from mrpquad_ctrl.simulate import initial_state, simulate_sampled
from mrpquad_ctrl.trajectory import Hover
from mrpquad_fmu import build_controller_fmu
from mrpquad_models import get_plant_params, quadrotor_output, rk4_step
from mrpquad_models.fmu_build import build_plant_fmu

DT = 0.01
SUBSTEPS = 10          # simulate_sampled's default
T_PAPER = 10.0         # s of the paper scenario compared
EQ_TOL = 1e-9          # co-simulation vs sampled-data simulation (issue requirement)
HOST_TOL = 1e-9        # libcosim vs the fmpy master, same exchange order
HOVER_AT = (0.0, 0.0, 1.0)


def _axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    return np.r_[math.cos(angle / 2.0), math.sin(angle / 2.0) * a]


def spinning_start() -> np.ndarray:
    """At the hover point, 120 deg attitude error about x, spinning outward at 100 rad/s:
    in the original set (h0 = +1) the sampled loop first jumps at the sample t = 0.02 s
    (|theta| crosses 1 + delta between samples); the samples before it do not jump."""
    return initial_state(p=HOVER_AT, q=_axis_angle((1, 0, 0), math.radians(120.0)),
                         w=(100.0, 0.0, 0.0))


def _outputs(x: np.ndarray) -> np.ndarray:
    """Plant outputs (q normalised) of each logged state row."""
    return np.array([quadrotor_output(xi) for xi in x])


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("cosim_fmus")
    return build_controller_fmu(d), build_plant_fmu(d)


@pytest.fixture(scope="module")
def paper():
    return get_scenario("paper")


@pytest.fixture(scope="module")
def paper_sampled(paper):
    cl = closed_loop_iosys(paper.trajectory, paper.params)
    return simulate_sampled(cl, paper.x0, T_PAPER, dt=DT, substeps=SUBSTEPS)


@pytest.fixture(scope="module")
def paper_gs(fmus, paper):
    return cosimulate(*fmus, paper, t_final=T_PAPER, dt=DT, substeps=SUBSTEPS)


@pytest.fixture(scope="module")
def paper_jacobi(fmus, paper):
    return cosimulate(*fmus, paper, t_final=T_PAPER, dt=DT, substeps=SUBSTEPS,
                      order="jacobi", reference="internal")


@pytest.fixture(scope="module")
def hover():
    return Hover(position=HOVER_AT)


@pytest.fixture(scope="module")
def spin_sampled(hover):
    cl = closed_loop_iosys(hover)
    return simulate_sampled(cl, spinning_start(), 2.0, dt=DT, substeps=SUBSTEPS, h0=1)


@pytest.fixture(scope="module")
def libcosim_paper(fmus, paper, tmp_path_factory):
    ssp = tmp_path_factory.mktemp("ssp") / "paper_loop.ssp"
    res = libcosim_cosimulate(*fmus, paper, t_final=T_PAPER, dt=DT, substeps=SUBSTEPS,
                              ssp_path=ssp)
    return res, ssp


def _compare(res, ref, tol: float = EQ_TOL) -> dict[str, float]:
    """Max abs differences of a co-simulation vs a simulate_sampled result, asserted."""
    assert res.termination == "t_final", res.termination
    np.testing.assert_array_equal(res.t, ref.t)
    err = {
        # the plant FMU's outputs against the python-control plant's outputs of the logged
        # states (q normalised on both sides; the raw states' q norm drifts, see x_state)
        "x_outputs": float(np.max(np.abs(res.x - _outputs(ref.x)))),
        "u": float(np.max(np.abs(res.fmu_u - ref.law[:, 0:4]))),
        "p_err_norm": float(np.max(np.abs(res.fmu_diag[:, 0] - np.linalg.norm(
            ref.diag("p_err"), axis=1)))),
        "V2": float(np.max(np.abs(res.fmu_diag[:, 2] - ref.diag("V2")))),
    }
    for k, v in err.items():
        assert v <= tol, f"{k}: {v:.3e} > {tol:g}"
    np.testing.assert_array_equal(res.h, ref.h)
    np.testing.assert_array_equal(res.j, ref.j)
    # not asserted here: outputs vs the reference's raw (unnormalised) state
    err["x_state"] = float(np.max(np.abs(res.x - ref.x)))
    return err


# --------------------------------------------------------------------- equivalence (4)
def test_gauss_seidel_equals_sampled_data_simulation(paper_gs, paper_sampled):
    """10 s of the paper scenario: every state and command within 1e-9 of simulate_sampled."""
    assert LAW_SLICE["T"] == slice(0, 1) and LAW_SLICE["tau"] == slice(1, 4)
    assert paper_gs.t.size == round(T_PAPER / DT) + 1
    err = _compare(paper_gs, paper_sampled)
    assert err["x_state"] < 1e-10  # |q| of the reference's raw state drifts ~1e-12 here
    # ZOH: the plant held exactly the command the FMU output at each sample
    np.testing.assert_array_equal(paper_gs.u_applied[:-1], paper_gs.fmu_u[:-1])
    assert np.all(np.isnan(paper_gs.u_applied[-1]))
    assert paper_gs.law_mismatch <= 1e-12
    assert paper_gs.jumps == [] and paper_sampled.jumps == []
    # the run is not trivial: 10 s of the circle, commands vary by a lot
    assert np.ptp(paper_gs.fmu_u[:, 0]) > 1.0 and np.ptp(paper_gs.x[:, 0]) > 1.0


def test_internal_reference_equals_external(fmus, paper, paper_gs):
    """The FMU's own copy of the paper trajectory gives the same run as the fed reference."""
    res = cosimulate(*fmus, paper, t_final=T_PAPER, substeps=SUBSTEPS, reference="internal")
    assert res.reference_mode == "internal"
    assert np.max(np.abs(res.x - paper_gs.x)) <= 1e-12
    assert np.max(np.abs(res.fmu_u - paper_gs.fmu_u)) <= 1e-12


def test_jump_start_equivalence(fmus, hover, spin_sampled):
    """A start that jumps: same jump samples, count, sets and V2 values; states <= 1e-9."""
    ref = spin_sampled
    assert len(ref.jumps) >= 1 and ref.jumps[0].t > 0.0  # a jump after the first sample
    res = cosimulate(*fmus, trajectory=hover, x0=spinning_start(), t_final=2.0, dt=DT,
                     substeps=SUBSTEPS, h0=1)
    _compare(res, ref)
    assert len(res.jumps) == len(ref.jumps)
    for a, b in zip(res.jumps, ref.jumps):
        assert round(a.t / DT) == round(b.t / DT)
        assert (a.j, a.h_before, a.h_after) == (b.j, b.h_before, b.h_after)
        assert a.V2_before == pytest.approx(b.V2_before, rel=1e-9, abs=1e-12)
        assert a.V2_after == pytest.approx(b.V2_after, rel=1e-9, abs=1e-12)
    # the FMU's own counter is the one logged (no host recomputation of the jump rule)
    assert res.j[-1] == len(ref.jumps)


def test_substeps_matter(fmus, paper, paper_sampled):
    """With a plant integrator different from the reference's the runs differ measurably:
    the 1e-9 agreement above comes from matching the substeps, not from a loose check."""
    res = cosimulate(*fmus, paper, t_final=1.0, substeps=1)
    ref = paper_sampled
    n = res.t.size
    assert np.max(np.abs(res.x - _outputs(ref.x[:n]))) > 1e-8


# ------------------------------------------------------------------------- Jacobi order
def _jacobi_reference(sc, t_final: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plain loop: x_(k+1) = RK4(x_k; u_(k-1)), u_k = law(y_k) (+ jump rule), u_(-1) =
    law(y_0) in the shortest set (the controller's initialization output)."""
    cl = closed_loop_iosys(sc.trajectory, sc.params)
    pp = get_plant_params(cl.plant)
    P = sc.params.as_array()
    n = round(t_final / DT)
    ts = np.arange(n + 1) * DT
    R = sc.trajectory.sample_many(ts)
    x = np.array(sc.x0, float)
    h = shortest_set(quadrotor_output(x), R[0], P)
    u_prev = control_law_fast(quadrotor_output(x), R[0], h, P).flat[0:4].copy()
    X, U, UA = np.empty((n + 1, 13)), np.empty((n + 1, 4)), np.full((n + 1, 4), np.nan)
    for k in range(n + 1):
        y = quadrotor_output(x)
        X[k] = y
        if check_jump(y, R[k], h, P, sc.params.delta, sc.params.jump_rule).jump:
            h = -h
        U[k] = control_law_fast(y, R[k], h, P).flat[0:4]
        if k < n:
            UA[k] = u_prev
            x = rk4_step(x, u_prev[0], u_prev[1:4], DT, SUBSTEPS, pp)
            u_prev = U[k].copy()
    return X, U, UA


def test_jacobi_order_is_one_sample_delayed(fmus, paper, paper_gs):
    res = cosimulate(*fmus, paper, t_final=2.0, substeps=SUBSTEPS, order="jacobi")
    X, U, UA = _jacobi_reference(paper, 2.0)
    assert res.termination == "t_final"
    assert np.max(np.abs(res.x - X)) <= EQ_TOL
    assert np.max(np.abs(res.fmu_u - U)) <= EQ_TOL
    assert np.max(np.abs(res.u_applied[:-1] - UA[:-1])) <= EQ_TOL
    np.testing.assert_array_equal(res.u_applied[1:-1], res.fmu_u[:-2])
    # and it is a different loop from Gauss-Seidel (the delay shows)
    n = res.t.size
    assert np.max(np.abs(res.x - paper_gs.x[:n])) > 1e-4


# ------------------------------------------------------------------ libcosim and SSP (5)
def test_libcosim_matches_fmpy_jacobi(libcosim_paper, paper_jacobi):
    lc, _ = libcosim_paper
    assert lc.order == "jacobi" and lc.termination == "t_final"
    np.testing.assert_array_equal(lc.t, paper_jacobi.t)
    dx = np.max(np.abs(lc.x - paper_jacobi.x))
    du = np.max(np.abs(lc.fmu_u - paper_jacobi.fmu_u))
    dua = np.max(np.abs(lc.u_applied[:-1] - paper_jacobi.u_applied[:-1]))
    assert dx <= HOST_TOL and du <= HOST_TOL and dua <= HOST_TOL, (dx, du, dua)
    np.testing.assert_array_equal(lc.h, paper_jacobi.h)
    np.testing.assert_array_equal(lc.j, paper_jacobi.j)
    # libcosim really ran the loop: the state moved along the circle
    assert np.ptp(lc.x[:, 0]) > 1.0


def test_libcosim_jump_start(fmus, hover, tmp_path):
    """The jumping start under libcosim: jumps at the same samples as the fmpy master."""
    kw = {"trajectory": hover, "x0": spinning_start(), "t_final": 1.0, "dt": DT,
          "substeps": SUBSTEPS, "h0": 1}
    lc = libcosim_cosimulate(*fmus, ssp_path=tmp_path / "spin.ssp", **kw)
    ref = cosimulate(*fmus, order="jacobi", reference="internal", **kw)
    assert len(ref.jumps) >= 1
    assert [round(e.t / DT) for e in lc.jumps] == [round(e.t / DT) for e in ref.jumps]
    np.testing.assert_array_equal(lc.j, ref.j)
    assert np.max(np.abs(lc.x - ref.x)) <= HOST_TOL


def _q(tag: str, ns: str = SSD_NS) -> str:
    return f"{{{ns}}}{tag}"


def test_ssd_well_formed_and_complete(libcosim_paper, fmus, paper):
    _, ssp = libcosim_paper
    ssv = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    osp = "http://opensimulationplatform.com/SSP/OSPAnnotations"
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        xml = zf.read(SSD_FILE)
        packed = {n: zf.read(n) for n in names if n.endswith(".fmu")}
    root = ET.fromstring(xml)  # raises on malformed XML
    # valid against the SSP 1.0 schema (the XSDs fmpy ships), and fmpy's SSP reader takes it
    schema = etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema"
                                      / "SystemStructureDescription.xsd"))
    assert schema.validate(etree.fromstring(xml)), str(schema.error_log)
    ssd = read_ssd(str(ssp), validate=True)
    assert [e.name for e in ssd.system.elements] == ["controller", "plant"]
    assert len(ssd.system.connections) == 17
    assert root.tag == _q("SystemStructureDescription") and root.get("version") == "1.0"
    assert root.get("name")
    comps = {c.get("name"): c for c in root.iter(_q("Component"))}
    assert set(comps) == {"controller", "plant"}
    fmu_of = {"controller": fmus[0], "plant": fmus[1]}
    variables = {}
    for name, comp in comps.items():
        src = comp.get("source")
        assert comp.get("type") == "application/x-fmu-sharedlibrary"
        assert src in names and packed[src] == Path(fmu_of[name]).read_bytes()
        variables[name] = {v.name: v for v in
                           read_model_description(str(fmu_of[name])).modelVariables}
    assert len(packed) == 2
    # connectors exist in the FMU with the same causality and type
    kinds = {}
    for cname, comp in comps.items():
        for con in comp.find(_q("Connectors")):
            var = variables[cname][con.get("name")]
            assert con.get("kind") == var.causality, (cname, con.get("name"))
            (vtype,) = list(con)
            assert vtype.tag.split("}")[1] == ("Real" if var.type == "Real" else "Integer")
            kinds[(cname, con.get("name"))] = con.get("kind")
    # one connection for every signal, nothing else
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
              c.get("endConnector")) for c in root.iter(_q("Connection"))]
    expected = ({("plant", n, "controller", n) for n in STATE_NAMES_FMU}
                | {("controller", n, "plant", n) for n in PLANT_INPUTS})
    assert len(conns) == len(set(conns)) == len(expected) == 17
    assert set(conns) == expected
    for se, sc_, ee, ec in conns:
        assert kinds[(se, sc_)] == "output" and kinds[(ee, ec)] == "input"
    plant_inputs = {n for n, v in variables["plant"].items() if v.causality == "input"}
    assert plant_inputs == set(PLANT_INPUTS)  # every plant input is driven
    for n in CONTROLLER_DIAG + CONTROLLER_INT:
        assert kinds[("controller", n)] == "output"
    # parameter bindings: names are parameter connectors, values those of the run
    bound = {}
    for cname, comp in comps.items():
        for par in comp.iter(_q("Parameter", ssv)):
            (val,) = list(par)
            assert kinds[(cname, par.get("name"))] == "parameter"
            bound[(cname, par.get("name"))] = float(val.get("value"))
    x0_names = [f"{b}0[{i}]" for b, m in (("p", 3), ("v", 3), ("q", 4), ("w", 3))
                for i in range(1, m + 1)]
    assert [bound[("plant", n)] for n in x0_names] == paper.x0.tolist()
    assert bound[("plant", "substeps")] == SUBSTEPS
    assert bound[("controller", "reference")] == internal_reference(paper.trajectory)[
        "reference"]
    assert bound[("controller", "k_theta")] == paper.params.k_theta
    de = root.find(_q("DefaultExperiment"))
    assert float(de.get("stopTime")) == T_PAPER
    assert float(next(de.iter(f"{{{osp}}}FixedStepAlgorithm")).get("baseStepSize")) == DT
    # OMSimulator's system annotation (it loads an SSP only with it): a fixed-step master
    (ann,) = root.find(_q("System")).find(_q("Annotations"))
    assert ann.get("type") == "org.openmodelica"
    master = ann.find(f"{{{OMS_NS}}}Annotations/{{{OMS_NS}}}SimulationInformation/"
                      f"{{{OMS_NS}}}FixedStepMaster")
    assert master.get("description") == "oms-ma" and float(master.get("stepSize")) == DT


# ------------------------------------------------------------------------------ CLI (3)
def _cosim_args(fmus, *extra) -> list[str]:
    return ["cosim", "--controller", str(fmus[0]), "--plant", str(fmus[1]), *extra]


def test_cli_end_to_end(fmus, paper, tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(_cosim_args(fmus, "--t-final", "0.5", "--out", str(out), "--ssp",
                              str(out / "loop.ssp")))
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "co-simulated paper" in captured.out
    for name in ("trajectory.csv", "fig1.png", "fig2.png", "fig3.png", "metrics.json",
                 "loop.ssp"):
        assert (out / name).stat().st_size > 0, name
    for name in ("fig1.png", "fig2.png", "fig3.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = cosimulate(*fmus, paper, t_final=0.5, substeps=SUBSTEPS)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    # the first 14 columns are those of `mrpquad simulate`'s trajectory.csv
    assert header[:14] == ["t", "j", "h", "p_x", "p_y", "p_z", "pd_x", "pd_y", "pd_z",
                           "theta_err_norm", "T", "tau_x", "tau_y", "tau_z"]
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (51, len(header))
    np.testing.assert_array_equal(data[:, 0], res.t)
    np.testing.assert_array_equal(data[:, 3:6], res.x[:, 0:3])   # %.17g round-trips
    np.testing.assert_array_equal(data[:, 10:14], res.fmu_u)
    report = json.loads((out / "metrics.json").read_text())
    assert report["cosim"]["steps"] == 50 and report["cosim"]["order"] == "gauss-seidel"
    assert report["cosim"]["termination"] == "t_final"
    expect = tracking_metrics(res, params=paper.params)
    assert report["sampled"]["rms_pos_err"] == pytest.approx(expect["rms_pos_err"],
                                                             rel=1e-12)
    with zipfile.ZipFile(out / "loop.ssp") as zf:
        assert SSD_FILE in zf.namelist()


def test_cli_libcosim_host(fmus, paper, tmp_path, capsys):
    out = tmp_path / "lc"
    rc = cli.main(_cosim_args(fmus, "--t-final", "0.3", "--out", str(out), "--host",
                              "libcosim"))
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    report = json.loads((out / "metrics.json").read_text())
    assert report["cosim"]["host"] == "libcosim" and report["cosim"]["order"] == "jacobi"
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    ref = cosimulate(*fmus, paper, t_final=0.3, order="jacobi", reference="internal")
    assert np.max(np.abs(data[:, 3:6] - ref.x[:, 0:3])) <= HOST_TOL


@pytest.fixture
def not_fmus(tmp_path):
    text = tmp_path / "notes.fmu"
    text.write_text("not an FMU\n")
    nomd = tmp_path / "empty.fmu"
    with zipfile.ZipFile(nomd, "w") as zf:
        zf.writestr("readme.txt", "a zip without modelDescription.xml")
    return text, nomd


@pytest.mark.parametrize("case", ["missing", "text", "zip_without_md", "dt0", "dt_neg",
                                  "dt_nan", "t_final0", "dt_gt_horizon", "substeps0",
                                  "unknown_scenario", "libcosim_external",
                                  "libcosim_figure8", "dt_tiny"])
def test_cli_bad_input_exits_2(case, fmus, not_fmus, tmp_path, capsys):
    c, p = str(fmus[0]), str(fmus[1])
    args = {
        "missing": ["--controller", str(tmp_path / "nope.fmu"), "--plant", p],
        "text": ["--controller", str(not_fmus[0]), "--plant", p],
        "zip_without_md": ["--controller", c, "--plant", str(not_fmus[1])],
        "dt0": ["--controller", c, "--plant", p, "--dt", "0"],
        "dt_neg": ["--controller", c, "--plant", p, "--dt", "-0.01"],
        "dt_nan": ["--controller", c, "--plant", p, "--dt", "nan"],
        "t_final0": ["--controller", c, "--plant", p, "--t-final", "0"],
        "dt_gt_horizon": ["--controller", c, "--plant", p, "--t-final", "0.1", "--dt", "1"],
        "substeps0": ["--controller", c, "--plant", p, "--substeps", "0"],
        "dt_tiny": ["--controller", c, "--plant", p, "--dt", "1e-9"],  # 6e10 steps: refused
        "unknown_scenario": ["--controller", c, "--plant", p, "--scenario", "loop"],
        "libcosim_external": ["--controller", c, "--plant", p, "--host", "libcosim",
                              "--reference", "external"],
        "libcosim_figure8": ["--controller", c, "--plant", p, "--host", "libcosim",
                             "--scenario", "figure8"],
    }[case]
    rc = cli.main(["cosim", *args, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("mrpquad cosim: error:") and len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cli_bad_input_console_script(not_fmus, fmus, tmp_path):
    """The same in a real process: exit status 2, one line on stderr, no traceback."""
    cmd = [sys.executable, "-m", "mrpquad_ctrl", "cosim", "--controller", str(not_fmus[0]),
           "--plant", str(fmus[1]), "--out", str(tmp_path / "o")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"}, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "is not an FMU" in lines[0], proc.stderr


def test_cli_unwritable_output_exits_2_before_the_run(fmus, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc = cli.main(_cosim_args(fmus, "--t-final", "0.05", "--out", str(blocker / "sub")))
    err = capsys.readouterr().err
    assert rc == 2 and "is not a folder" in err and "Traceback" not in err


# ------------------------------------------------------------------ API error handling
def test_api_errors(fmus, not_fmus, paper, tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        check_fmu(tmp_path / "nope.fmu")
    with pytest.raises(FMUFileError, match="not a zip"):
        check_fmu(not_fmus[0])
    with pytest.raises(FMUFileError, match="modelDescription"):
        check_fmu(not_fmus[1])
    with pytest.raises(ValueError, match="dt"):
        cosimulate(*fmus, paper, t_final=1.0, dt=0.0)
    with pytest.raises(ValueError, match="order"):
        cosimulate(*fmus, paper, t_final=1.0, order="parallel")
    with pytest.raises(ValueError, match="no internal copy"):
        cosimulate(*fmus, "figure8", t_final=1.0, reference="internal")
    # the FMU refuses an invalid gain at initialization; its log message is quoted
    with pytest.raises(CosimError, match="k_v"):
        cosimulate(*fmus, paper, t_final=0.1, controller_values={"k_v": 5.0})
    # ... also with loggingOn off (pythonfmu alone would drop the message)
    with pytest.raises(CosimError, match=r"\[error\] controller: invalid parameters: k_v"):
        cosimulate(*fmus, paper, t_final=0.1, controller_values={"k_v": 5.0},
                   logging_on=False)
    # controller and plant swapped: the plant has no controller parameters
    with pytest.raises(CosimError, match="has no variable"):
        cosimulate(fmus[1], fmus[0], paper, t_final=0.1)


class _ReferenceWithHole:
    """The paper reference with NaN position samples from row ``k_bad`` on (the master
    feeds them; the controller FMU must refuse the step)."""

    def __init__(self, traj, k_bad: int) -> None:
        self.traj, self.k_bad = traj, k_bad

    def sample_many(self, ts):
        R = np.array(self.traj.sample_many(ts))
        R[self.k_bad:, 0] = np.nan
        return R


def test_discarded_step_ends_the_arc(fmus, paper, paper_gs):
    res = cosimulate(*fmus, trajectory=_ReferenceWithHole(paper.trajectory, 7), x0=paper.x0,
                     t_final=0.5, substeps=SUBSTEPS)
    assert res.termination.startswith("controller discard at t = 0.07 s"), res.termination
    assert "NaN" in res.termination or "finite" in res.termination, res.termination
    assert res.t.size == 7  # rows 0..6 complete; nothing logged from the refused step
    np.testing.assert_array_equal(res.x, paper_gs.x[:7])
    np.testing.assert_array_equal(res.fmu_u, paper_gs.fmu_u[:7])


def test_full_paper_run_equivalence(fmus, paper):
    """The whole 60 s paper scenario, Gauss-Seidel vs simulate_sampled (about 1 s)."""
    cl = closed_loop_iosys(paper.trajectory, paper.params)
    ref = simulate_sampled(cl, paper.x0, paper.t_final, dt=DT, substeps=SUBSTEPS)
    res = cosimulate(*fmus, paper, dt=DT, substeps=SUBSTEPS)
    _compare(res, ref)


_LOG_ISOLATION_CHILD = r"""
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from mrpquad_ctrl.cosim.fmu import Slave as _Slave

plant, unzipdir = sys.argv[1], sys.argv[2]
log = []
s = _Slave(plant, "cosim_plant", log)      # the master's per-instance logger
md = read_model_description(plant)
d = extract(plant, unzipdir)               # the test's tmp_path (a bare extract() leaks)
other = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="other_plant")
other.instantiate()                        # fmpy's default callbacks
vr = {v.name: v.valueReference for v in md.modelVariables}
other.setupExperiment(startTime=0.0)
other.enterInitializationMode()
other.exitInitializationMode()

def provoke():
    try:
        other.setReal([vr["m"]], [1.0])    # fixed after initialization: an error message
    except FMICallException:
        pass


provoke()                                  # while the master instance is alive
s.close()
del s
gc.collect()
provoke()                                  # after it is freed
stolen = [entry for entry in log if entry[0] == "other_plant"]
other.terminate(); other.freeInstance()
print("STOLEN", len(stolen))
"""


def test_master_logger_does_not_capture_other_fmus(fmus, tmp_path):
    """The master's logger stays per instance: another fmpy FMU in the process keeps its own
    (fmpy's) logger while a master instance is alive and after it is freed. Registering the
    master's closure with fmpy.logging.addLoggerProxy (one process-global target) made the
    other FMU's messages land in the master's log, then crash once that closure was freed."""
    out = subprocess.run([sys.executable, "-c", _LOG_ISOLATION_CHILD, str(fmus[1]),
                          str(tmp_path / "x")],
                         check=False, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "STOLEN 0" in out.stdout, out.stdout
