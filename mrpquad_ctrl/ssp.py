"""SSP 1.0 package of the closed loop (controller FMU + plant FMU) and an OSP libcosim host.

:func:`write_ssp` writes a ``.ssp`` archive (a zip)::

    SystemStructure.ssd                SSP 1.0 system: components, connectors, connections,
                                       parameter bindings, default experiment
    resources/<controller>.fmu         the two FMUs, referenced as ``resources/...``
    resources/<plant>.fmu

with the components ``controller`` and ``plant`` connected by name: the 13 plant outputs
``plant.p[1] -> controller.p[1]`` ... ``plant.w[3] -> controller.w[3]`` and the 4 commands
``controller.T -> plant.T``, ``controller.tau[i] -> plant.tau[i]``. The system has no
reference source, so the controller's ``reference`` parameter selects its internal copy of
the trajectory (the paper's or a hover, :func:`mrpquad_ctrl.cosim.internal_reference`);
gains, model data, the plant's initial state ``p0, v0, q0, w0`` and its RK4 ``substeps`` are
parameter bindings. The ``DefaultExperiment`` carries the OSP annotation
``osp:FixedStepAlgorithm`` (``baseStepSize`` = dt) that libcosim reads. The controller's coded
parameters are FMI Integers (libcosim ignores FMI Enumeration variables and its SSP parser
cannot set them).

:func:`libcosim_run` runs such a package with libcosimpy (OSP libcosim 0.0.6 here) in the
calling process and returns the observed signals; :func:`libcosim_cosimulate` writes the
package for a scenario, runs it in a fresh Python process (``python -m mrpquad_ctrl.ssp``;
libcosim steps the pythonfmu controller from its own worker thread, and a crash of either
then cannot take the caller down) and returns a :class:`~mrpquad_ctrl.cosim.CosimResult`.

Exchange order of libcosim's fixed-step algorithm: every step, all FMUs ``doStep`` over
``[t_k, t_k + dt)`` on their current inputs, then outputs are copied to the connected inputs
(Jacobi). The plant therefore holds over ``[t_k, t_k + dt)`` the command the controller
computed from the state at ``t_(k-1)`` (over ``[t_0, t_1)``: the controller's initialization
output, computed from ``x_0``) -- one sample more delay than the Gauss-Seidel order of the
fmpy master. Compare with ``cosimulate(..., order="jacobi")``, which is this order.
"""

from __future__ import annotations

import argparse
import datetime
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, tostring

import numpy as np

from .params import ControllerParams
from .trajectory import Trajectory

__all__ = [
    "CONTROLLER_DIAG",
    "CONTROLLER_INT",
    "PLANT_INPUTS",
    "SSD_FILE",
    "SSD_NS",
    "STATE_NAMES_FMU",
    "libcosim_cosimulate",
    "libcosim_run",
    "write_ssp",
]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: Name of the system structure description inside the archive (SSP 1.0 default).
SSD_FILE = "SystemStructure.ssd"

STATE_NAMES_FMU = ([f"p[{i}]" for i in (1, 2, 3)] + [f"v[{i}]" for i in (1, 2, 3)]
                   + [f"q[{i}]" for i in (1, 2, 3, 4)] + [f"w[{i}]" for i in (1, 2, 3)])
PLANT_INPUTS = ["T", "tau[1]", "tau[2]", "tau[3]"]
CONTROLLER_DIAG = ["p_err_norm", "theta_err_norm", "V2"]
CONTROLLER_INT = ["mrp_set", "n_jumps"]


def _fmu_variables(fmu: Path) -> dict:
    from .cosim import check_fmu

    return {v.name: v for v in check_fmu(fmu).modelVariables}


def _connector(parent: Element, name: str, kind: str, vtype: str) -> None:
    c = SubElement(parent, "ssd:Connector", {"name": name, "kind": kind})
    SubElement(c, f"ssc:{vtype}")


def _type_of(var) -> str:
    return "Real" if var.type == "Real" else "Integer"


def _binding(comp: Element, set_name: str, values: dict, variables: dict) -> None:
    pb = SubElement(SubElement(comp, "ssd:ParameterBindings"), "ssd:ParameterBinding")
    pv = SubElement(pb, "ssd:ParameterValues")
    ps = SubElement(pv, "ssv:ParameterSet", {"version": "1.0", "name": set_name})
    params = SubElement(ps, "ssv:Parameters")
    for name, value in values.items():
        p = SubElement(params, "ssv:Parameter", {"name": name})
        if _type_of(variables[name]) == "Real":
            SubElement(p, "ssv:Real", {"value": repr(float(value))})
        else:
            SubElement(p, "ssv:Integer", {"value": str(int(value))})


def write_ssp(path, controller_fmu, plant_fmu, scenario=None, *,
              trajectory: Trajectory | None = None, x0=None, t_final: float | None = None,
              dt: float = 0.01, params: ControllerParams | None = None,
              substeps: int | None = None, plant_params: dict | None = None, h0: int = 0,
              name: str = "mrpquad_closed_loop") -> Path:
    """Write the SSP 1.0 archive of the controller + plant loop (module docs).

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` file to write (parent folders are created).
    controller_fmu, plant_fmu : str or Path
        The FMUs (copied into the archive's ``resources/``; their file names must differ).
    scenario : str or Scenario, optional
        Supplies trajectory, params, x0 and t_final as in
        :func:`~mrpquad_ctrl.cosim.cosimulate`; default ``"paper"`` when neither it nor a
        trajectory is given.
    trajectory : Trajectory, optional
        Must have an internal copy in the controller FMU (the paper trajectory or a hover).
    x0 : (13,) array_like, optional
        Initial plant state (bound to ``p0, v0, q0, w0``).
    t_final : float, optional
        ``DefaultExperiment`` stop time (s).
    dt : float
        Fixed step (s), the ``osp:FixedStepAlgorithm`` ``baseStepSize``.
    params : ControllerParams, optional
        Controller parameters.
    substeps : int, optional
        Plant RK4 substeps; default 10 as in :func:`~mrpquad_ctrl.cosim.plant_values`.
    plant_params : dict, optional
        Further plant parameter values by FMU variable name.
    h0 : {0, +1, -1}
        The controller's ``mrp_set_start``.
    name : str
        SSD name.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        No internal copy of the trajectory, unknown parameter names, equal FMU file names.
    FileNotFoundError, mrpquad_ctrl.cosim.FMUFileError
        An FMU is missing or not a Co-Simulation FMU.
    """
    from .cosim import _resolve, _steps, controller_parameters, internal_reference, plant_values

    if scenario is None and trajectory is None:
        scenario = "paper"
    traj, prm, x0, t_final = _resolve(scenario, trajectory, params, x0, t_final)
    _steps(t_final, dt)
    path = Path(path)
    controller_fmu, plant_fmu = Path(controller_fmu), Path(plant_fmu)
    cvars, pvars = _fmu_variables(controller_fmu), _fmu_variables(plant_fmu)
    cvals = controller_parameters(prm, h0)
    cvals.update(internal_reference(traj))
    pvals = plant_values(pvars, x0, substeps, plant_params)
    for vals, vars_, who in ((cvals, cvars, "controller"), (pvals, pvars, "plant")):
        missing = [k for k in vals if k not in vars_]
        if missing:
            raise ValueError(f"the {who} FMU has no parameter(s) {missing}")
    for names, vars_, who in ((STATE_NAMES_FMU + PLANT_INPUTS, cvars, "controller"),
                              (STATE_NAMES_FMU + PLANT_INPUTS, pvars, "plant")):
        missing = [k for k in names if k not in vars_]
        if missing:
            raise ValueError(f"the {who} FMU has no variable(s) {missing}")
    c_src = f"resources/{controller_fmu.name}"
    p_src = f"resources/{plant_fmu.name}"
    if c_src == p_src:
        raise ValueError("the two FMUs must have different file names")

    root = Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": SSD_NS, "xmlns:ssc": SSC_NS, "xmlns:ssv": SSV_NS, "xmlns:osp": OSP_NS,
        "version": "1.0", "name": name, "generationTool": "mrpquad",
        "generationDateAndTime": datetime.datetime.now(datetime.timezone.utc).strftime(
            "%Y-%m-%dT%H:%M:%SZ")})
    system = SubElement(root, "ssd:System", {
        "name": "closed_loop",
        "description": "MRP hybrid backstepping controller closing the loop around a "
                       "quadrotor plant at a fixed communication step"})
    elements = SubElement(system, "ssd:Elements")
    comps = {}
    for cname, src, desc in (("controller", c_src, "controller FMU (internal reference)"),
                             ("plant", p_src, "plant FMU")):
        comps[cname] = SubElement(elements, "ssd:Component", {
            "name": cname, "type": "application/x-fmu-sharedlibrary", "source": src,
            "description": desc})
    cc = SubElement(comps["controller"], "ssd:Connectors")
    pc = SubElement(comps["plant"], "ssd:Connectors")
    for n in STATE_NAMES_FMU:
        _connector(cc, n, "input", "Real")
        _connector(pc, n, "output", "Real")
    for n in PLANT_INPUTS:
        _connector(cc, n, "output", "Real")
        _connector(pc, n, "input", "Real")
    for n in CONTROLLER_DIAG:
        _connector(cc, n, "output", "Real")
    for n in CONTROLLER_INT:
        _connector(cc, n, "output", "Integer")
    for n in cvals:
        _connector(cc, n, "parameter", _type_of(cvars[n]))
    for n in pvals:
        _connector(pc, n, "parameter", _type_of(pvars[n]))
    _binding(comps["controller"], "controller_parameters", cvals, cvars)
    _binding(comps["plant"], "plant_parameters", pvals, pvars)
    conns = SubElement(system, "ssd:Connections")
    for n in STATE_NAMES_FMU:
        SubElement(conns, "ssd:Connection", {"startElement": "plant", "startConnector": n,
                                             "endElement": "controller", "endConnector": n})
    for n in PLANT_INPUTS:
        SubElement(conns, "ssd:Connection", {"startElement": "controller", "startConnector": n,
                                             "endElement": "plant", "endConnector": n})
    de = SubElement(root, "ssd:DefaultExperiment", {"startTime": "0.0",
                                                    "stopTime": repr(float(t_final))})
    ann = SubElement(SubElement(de, "ssd:Annotations"), "ssc:Annotation",
                     {"type": "com.opensimulationplatform"})
    alg = SubElement(ann, "osp:Algorithm")
    SubElement(alg, "osp:FixedStepAlgorithm", {"baseStepSize": repr(float(dt))})

    xml = parseString(tostring(root, encoding="UTF-8")).toprettyxml(indent="  ",
                                                                    encoding="UTF-8")
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_FILE, xml)
        zf.write(controller_fmu, c_src)
        zf.write(plant_fmu, p_src)
    return path


def libcosim_run(ssp_path, n_steps: int, dt: float = 0.01, log_level: str = "warning"
                 ) -> dict[str, np.ndarray]:
    """Run an SSP written by :func:`write_ssp` with OSP libcosim for ``n_steps`` steps.

    Parameters
    ----------
    ssp_path : str or Path
        The ``.ssp`` archive.
    n_steps : int
        Number of fixed steps of ``dt``.
    dt : float
        Step (s), rounded to whole nanoseconds (libcosim's time unit).
    log_level : {"trace", "debug", "info", "warning", "error", "fatal"}
        libcosim's console log level.

    Returns
    -------
    dict of arrays, row ``k`` = after ``k`` libcosim steps (row 0: after initialization)
        ``t`` (N,), ``x`` (N, 13) plant outputs ``p, v, q, w`` (the state at ``t_k``),
        ``u`` (N, 4) controller ``T, tau`` (what the plant holds over ``[t_k, t_k + dt)``:
        computed from the state at ``t_(k-1)``; row 0: the initialization output), ``diag``
        (N, 3) ``p_err_norm, theta_err_norm, V2`` and ``ints`` (N, 2) ``mrp_set, n_jumps``
        of that same controller step; ``first_step_time`` (s: libcosim's initialization of
        both FMUs and the first step) and ``wall_time`` (s: steps 2 .. ``n_steps``).

    Raises
    ------
    RuntimeError
        libcosim refused a step or did not record every step.
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel[log_level.upper()])
    step_ns = round(dt * 1e9)
    ex = CosimExecution.from_ssp_file(str(ssp_path), step_size=step_ns)
    obs = CosimObserver.create_time_series(buffer_size=n_steps + 1)
    ex.add_observer(obs)
    c = ex.slave_index_from_instance_name("controller")
    p = ex.slave_index_from_instance_name("plant")
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
    real = [(p, pv[n]) for n in STATE_NAMES_FMU] + [(c, cv[n]) for n in
                                                     PLANT_INPUTS + CONTROLLER_DIAG]
    ints = [(c, cv[n]) for n in CONTROLLER_INT]
    for s, vr in real:
        obs.start_time_series(s, vr, CosimVariableType.REAL)
    for s, vr in ints:
        obs.start_time_series(s, vr, CosimVariableType.INTEGER)
    # libcosim initializes the FMUs in the first step call: time it apart from the others
    w0 = time.perf_counter()
    ok = ex.step(1)
    w1 = time.perf_counter()
    if ok and n_steps > 1:
        ok = ex.step(n_steps - 1)
    w2 = time.perf_counter()
    if not ok:
        st = ex.status()
        raise RuntimeError(f"libcosim stopped before step {n_steps}: error code "
                           f"{st.error_code}, t = {st.current_time * 1e-9:g} s")
    N = n_steps + 1
    cols, steps0 = [], None
    for (s, vr), kind in [(r, "real") for r in real] + [(i, "int") for i in ints]:
        get = obs.time_series_real_samples if kind == "real" else \
            obs.time_series_integer_samples
        times, steps, values = _samples(get, s, vr, N)
        if list(steps) != list(range(N)):
            raise RuntimeError(f"libcosim recorded steps {steps[:3]}...{steps[-3:]} "
                               f"({len(steps)}), expected 0..{n_steps}")
        steps0 = times if steps0 is None else steps0
        cols.append(np.asarray(values, dtype=float))
    A = np.column_stack(cols)
    return {"t": np.asarray(steps0, dtype=float) * 1e-9, "x": A[:, 0:13], "u": A[:, 13:17],
            "diag": A[:, 17:20], "ints": A[:, 20:22].astype(int),
            "first_step_time": np.array(w1 - w0), "wall_time": np.array(w2 - w1)}


def _samples(get, slave: int, vr: int, count: int) -> tuple[list, list, list]:
    """All ``count`` time-series samples from step 0.

    libcosimpy 0.0.6 returns at most ``count - 1`` samples per read from step 0 after
    ``count - 1`` steps (measured: the sample of the last step is only returned by a read
    starting later), so read on from the first missing step until nothing new arrives.
    """
    times: list = []
    steps: list = []
    values: list = []
    while len(steps) < count:
        t, s, v = get(slave, vr, len(steps), count - len(steps))
        new = [i for i, k in enumerate(s) if k >= len(steps)]
        if not new:
            break
        times += [t[i] for i in new]
        steps += [s[i] for i in new]
        values += [v[i] for i in new]
    return times, steps, values


def libcosim_cosimulate(controller_fmu, plant_fmu, scenario=None, *,
                        trajectory: Trajectory | None = None, x0=None,
                        t_final: float | None = None, dt: float = 0.01,
                        params: ControllerParams | None = None, substeps: int | None = None,
                        plant_params: dict | None = None, h0: int = 0, ssp_path=None,
                        timeout: float = 600.0):
    """The loop of :func:`mrpquad_ctrl.cosim.cosimulate` run by OSP libcosim instead of fmpy.

    Writes the SSP package (:func:`write_ssp`; to ``ssp_path`` if given, else a temporary
    file), runs it in a fresh ``python -m mrpquad_ctrl.ssp`` process for ``n + 1`` steps and
    maps libcosim's rows onto a :class:`~mrpquad_ctrl.cosim.CosimResult` laid out as
    ``cosimulate(..., order="jacobi", reference="internal")``: row ``k`` has the state at
    ``t_k``, the controller's output computed from it (libcosim's row ``k + 1``) and in
    ``u_applied`` the command the plant held over ``[t_k, t_k + dt)`` (libcosim's row ``k``).
    Parameters are those of :func:`write_ssp`; ``timeout`` bounds the child process (s).

    Returns
    -------
    CosimResult
        ``order="jacobi"``, ``reference_mode="internal"``; ``wall_time`` = libcosim's
        stepping time in the child, without its first step (which initializes the FMUs),
        scaled to all steps.

    Raises
    ------
    mrpquad_ctrl.cosim.CosimError
        The libcosim process failed (its stderr is quoted).
    """
    from .cosim import CosimError, _resolve, _result, _steps

    if scenario is None and trajectory is None:
        scenario = "paper"
    traj, prm, x0, t_final = _resolve(scenario, trajectory, params, x0, t_final)
    n = _steps(t_final, dt)
    with tempfile.TemporaryDirectory(prefix="mrpquad_libcosim_") as td:
        ssp = Path(ssp_path) if ssp_path is not None else Path(td) / "closed_loop.ssp"
        write_ssp(ssp, controller_fmu, plant_fmu, trajectory=traj, x0=x0, t_final=t_final,
                  dt=dt, params=prm, substeps=substeps, plant_params=plant_params, h0=h0)
        out = Path(td) / "libcosim.npz"
        cmd = [sys.executable, "-m", "mrpquad_ctrl.ssp", str(ssp), "--steps", str(n + 1),
               "--dt", repr(float(dt)), "--out", str(out)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"}, check=False)
        except subprocess.TimeoutExpired as exc:
            raise CosimError(f"libcosim run timed out after {timeout:g} s") from exc
        if proc.returncode != 0 or not out.is_file():
            tail = "\n".join((proc.stderr or "").strip().splitlines()[-8:])
            raise CosimError(f"libcosim run failed (exit {proc.returncode}): {tail}")
        with np.load(out) as d:
            lc = {k: d[k] for k in d.files}
    ts = np.arange(n + 1) * dt
    R = traj.sample_many(ts)
    X = lc["x"][: n + 1]
    U = np.column_stack([lc["u"], lc["diag"]])[1:]
    ints = lc["ints"][1:]
    UA = lc["u"][: n + 1].copy()
    UA[n] = np.nan
    # stepping time of all n + 1 steps, extrapolated from steps 2 .. n + 1 (the first
    # libcosim step also initializes the FMUs, which cosimulate's wall_time excludes)
    wall = float(lc["wall_time"]) * (n + 1) / n
    return _result(ts, X, U, ints, UA, R, prm, "t_final", dt, "jacobi", "internal", [], wall)


def main(argv: list[str] | None = None) -> int:
    """``python -m mrpquad_ctrl.ssp SSP --steps N --dt S --out FILE.npz``: run an SSP with
    libcosim in this process and save :func:`libcosim_run`'s arrays."""
    ap = argparse.ArgumentParser(prog="python -m mrpquad_ctrl.ssp",
                                 description="Run an SSP package with OSP libcosim.")
    ap.add_argument("ssp", type=Path)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--log-level", default="warning")
    args = ap.parse_args(argv)
    res = libcosim_run(args.ssp, args.steps, args.dt, args.log_level)
    np.savez(args.out, **res)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
