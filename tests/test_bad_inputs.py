"""The bad-input catalogue: every input or fault a user can produce, and its exact outcome.

Each case asserts the outcome class -- a clear error (exception class and a message naming
the problem), a handled result (e.g. ``termination == "diverged"`` with the time), never a
crash, a hang or silent garbage. Cases that could crash or hang the interpreter run in a
subprocess with a timeout. Grow this file whenever a new input is added.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import control as ct
import numpy as np
import pytest

import mrpquad_ctrl as mq
from mrpquad_ctrl.errors import ParameterError, StateError
from mrpquad_ctrl.law import N_PARAM, control_law_batch, control_law_fast
from mrpquad_ctrl.trajectory import Hover, PaperTrajectory
from mrpquad_models import quadrotor_iosys

P = mq.ControllerParams().as_array()
X0 = mq.initial_state(yaw=1.5 * math.pi)
R0 = PaperTrajectory().sample(0.0)


@pytest.fixture(scope="module")
def hover_cl():
    return mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)))


# ------------------------------------------------------------------------------- the law
@pytest.mark.parametrize("P_bad", [P[:5], P[:-1], np.r_[P, 0.0], P.astype(np.float32),
                                   np.stack([P, P])])
def test_law_refuses_a_parameter_vector_of_the_wrong_layout(P_bad):
    """A short vector used to be read past its end by the compiled kernel."""
    with pytest.raises(ParameterError, match=f"{N_PARAM} float64 entries"):
        control_law_fast(X0, R0, 1, P_bad)


@pytest.mark.parametrize("which", ["x", "r"])
def test_law_refuses_complex_input(which):
    x, r = X0.astype(complex), R0
    if which == "r":
        x, r = X0, R0.astype(complex)
    with pytest.raises(StateError, match=f"{which} must be real"):
        control_law_fast(x, r, 1, P)
    with pytest.raises(StateError, match="must be real"):
        control_law_batch(np.atleast_2d(x), np.atleast_2d(r), 1)


def test_every_sample_entry_point_refuses_complex_input():
    """The hybrid controller (every loop's sample), the jump margin and the baselines share
    the law's input check: a complex state is refused, never silently made real."""
    from mrpquad_ctrl.controllers import make_controller
    from mrpquad_ctrl.hybrid import HybridController, jump_margin

    xc = X0.astype(complex)
    with pytest.raises(StateError, match="x must be real"):
        HybridController().update(0.0, xc, R0)
    with pytest.raises(StateError, match="x must be real"):
        jump_margin(xc, R0, 1, P, 0.06, "paper")
    for name in ("lee_se3", "quat_hybrid"):
        with pytest.raises(StateError, match="x must be real"):
            make_controller(name).update(0.0, xc, R0)


def test_law_refuses_non_numeric_input():
    with pytest.raises(StateError, match="real numbers"):
        control_law_fast(["a"] * 13, R0, 1, P)


def test_huge_finite_input_is_reported_as_overflow_not_singularity():
    x = X0.copy()
    x[0], x[10] = 1e300, 1e200
    with pytest.raises(StateError, match="overflows double precision"):
        control_law_fast(x, R0, 1, P)


# ---------------------------------------------------------------------------- simulators
@pytest.mark.parametrize("kwargs, match", [
    ({"t_final": -1.0}, "t_final must be finite and > 0"),
    ({"t_final": 0.0}, "t_final must be finite and > 0"),
    ({"t_final": math.nan}, "t_final must be finite and > 0"),
    ({"t_final": "10"}, "t_final must be a real number"),
    ({"t_final": 1.0, "dt": 2.0}, "longer than t_final"),
    ({"t_final": 1.0, "dt": 0.0}, "dt must be finite and > 0"),
    ({"t_final": 1.0, "max_jumps": -1}, "max_jumps must be >= 0"),
    ({"t_final": 1.0, "max_jumps": 2.5}, "max_jumps must be an integer"),
    ({"t_final": 1.0, "jump_rule": "sometimes"}, "jump rule must be one of"),
    ({"t_final": 1.0, "substeps": 10**9}, "substeps must be in 1 .. 10000"),
    ({"t_final": 1.0, "substeps": 0}, "substeps must be in 1 .. 10000"),
    ({"t_final": 1e9, "dt": 1e-3}, "more than the limit"),
])
def test_simulate_sampled_validation(hover_cl, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        mq.simulate_sampled(hover_cl, X0, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    ({"t_final": -1.0}, "t_final must be finite and > 0"),
    ({"t_final": 1.0, "log_dt": -0.01}, "log_dt must be finite and > 0"),
    ({"t_final": 1.0, "max_jumps": -3}, "max_jumps must be >= 0"),
    ({"t_final": 1.0, "jump_rule": "never"}, "jump_rule must be one of"),
    ({"t_final": 1e9, "log_dt": 1e-3}, "more than the limit"),
])
def test_simulate_hybrid_validation(hover_cl, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        mq.simulate_hybrid(hover_cl, X0, **kwargs)


def test_bad_initial_state_is_bad_input_not_divergence(hover_cl):
    x = X0.copy()
    x[6:10] = 0.0
    with pytest.raises(StateError, match="unit norm"):
        mq.simulate_sampled(hover_cl, x, 1.0)


def test_sampled_divergence_is_a_result(hover_cl):
    """10 Hz is far below what the paper's attitude loop needs: the run diverges, and says
    when, instead of raising a quaternion-norm error."""
    res = mq.simulate_sampled(hover_cl, X0, 10.0, dt=0.1)
    assert res.termination == "diverged" and not res.completed
    assert res.message.startswith("diverged at t = ")
    t_div = float(res.message.split("t = ")[1].split(" s")[0])
    assert 0.0 < t_div <= 10.0 and res.t[-1] < t_div
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.law))
    assert res.t.size == res.x.shape[0] == res.law.shape[0] == res.h.size


def test_continuous_divergence_is_a_result():
    """A plant whose attitude output drifts off the unit sphere: the law refuses it and the
    hybrid simulator ends the run as diverged, keeping the rows before."""
    base = quadrotor_iosys()

    def out(t, x, u, params=None):
        y = np.array(base.output(t, x, u), dtype=float)
        y[6:10] *= 1.0 + max(t - 0.5, 0.0)  # |q| leaves 1 after t = 0.5 s
        return y

    drifting = ct.nlsys(lambda t, x, u, params=None: base.dynamics(t, x, u), out,
                        inputs=base.input_labels, states=base.state_labels,
                        outputs=base.output_labels, name="plant")
    cl = mq.closed_loop_iosys(Hover(position=(0.0, 0.0, 1.0)), plant=drifting)
    res = mq.simulate_hybrid(cl, mq.initial_state(p=(0.0, 0.0, 1.0)), 2.0)
    assert res.termination == "diverged"
    assert "unit norm" in res.message and res.message.startswith("diverged at t = ")
    assert 0.45 < res.t[-1] <= 0.51
    assert np.all(np.isfinite(res.law))


def test_unknown_diagnostic_names_the_choices(hover_cl):
    res = mq.simulate_sampled(hover_cl, X0, 0.05)
    with pytest.raises(KeyError, match="theta_err"):
        res.diag("bad")


# ------------------------------------------------------------------ processes and threads
_FORK_AFTER_BATCH = textwrap.dedent("""
    import multiprocessing as mp, sys
    import numpy as np
    import mrpquad_ctrl as mq
    from mrpquad_ctrl.trajectory import PaperTrajectory
    X = np.tile(mq.initial_state(yaw=1.0), (64, 1))
    R = PaperTrajectory().sample_many(np.linspace(0.0, 1.0, 64))
    ref = mq.control_law_batch(X, R, 0)            # one parallel call in the parent
    def work(i):
        return float(mq.control_law_batch(X, R, 0)[i, 0])
    if __name__ == "__main__":
        method = sys.argv[1]
        with mp.get_context(method).Pool(2) as pool:
            got = pool.map_async(work, range(8)).get(timeout=120)
        assert got == [float(ref[i, 0]) for i in range(8)], got
        print("ok", method)
""")


@pytest.mark.parametrize("method", ["fork", "spawn", "forkserver"])
def test_multiprocessing_pool_after_a_parallel_batch(tmp_path, method):
    """numba's GNU OpenMP layer killed every forked worker after one batch call and
    Pool.map never returned; the library now runs its batches on the fork-safe layer."""
    script = tmp_path / "fork_after_batch.py"
    script.write_text(_FORK_AFTER_BATCH)
    proc = subprocess.run([sys.executable, str(script), method], capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"ok {method}" in proc.stdout


def test_concurrent_batches_from_threads():
    from concurrent.futures import ThreadPoolExecutor

    X = np.tile(X0, (256, 1))
    R = PaperTrajectory().sample_many(np.linspace(0.0, 5.0, 256))
    ref = control_law_batch(X, R, 0)
    with ThreadPoolExecutor(4) as ex:
        outs = list(ex.map(lambda _: control_law_batch(X, R, 0), range(16)))
    for out in outs:
        np.testing.assert_array_equal(out, ref)


# --------------------------------------------------------------------- the command line
def _cli(*argv: str, cwd=None, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mrpquad_ctrl", "-q", *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False)


def _snapshot(folder) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_cli_refuses_to_overwrite_without_the_flag(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    before = _snapshot(tmp_path)
    for argv in (["simulate", "--scenario", "hover", "--t-final", "0.05", "--no-continuous"],
                 ["linearize", "--continuous-only", "--no-figures"]):
        proc = _cli(*argv, "--out", str(out))
        assert proc.returncode == 2, proc.stderr
        assert "pass --overwrite" in proc.stderr and "Traceback" not in proc.stderr
        assert _snapshot(tmp_path) == before  # untouched, no staging folder left
    # --overwrite replaces only an mrpquad output: notes.txt is the user's (issue 19)
    proc = _cli("simulate", "--scenario", "hover", "--t-final", "0.05", "--no-continuous",
                "--out", str(out), "--overwrite")
    assert proc.returncode == 2 and "is not an mrpquad output folder" in proc.stderr
    assert _snapshot(tmp_path) == before
    (out / "notes.txt").unlink()
    for _ in range(2):  # an empty folder, then mrpquad's own output, are replaced
        proc = _cli("simulate", "--scenario", "hover", "--t-final", "0.05", "--no-continuous",
                    "--out", str(out), "--overwrite")
        assert proc.returncode == 0, proc.stderr
        assert sorted(p.name for p in out.iterdir()) == [
            ".mrpquad-output.json", "fig1.png", "fig2.png", "fig3.png", "metrics.json",
            "trajectory.csv"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--out", ""], "would write into the current folder"),
    (["linearize", "--out", ""], "would write into the current folder"),
    (["linearize", "--out", "x", "--position", "0", "0", "1e300"], "--position must be at most"),
    (["linearize", "--out", "x", "--dt", "1e6"], "--dt must be at most"),
    (["linearize", "--out", "x", "--plant-mass-ratio", "inf"], "--plant-mass-ratio must be"),
    (["simulate", "--out", "x", "--t-final", "-1"], "--t-final must be"),
    (["simulate", "--out", "x", "--dt", "5", "--t-final", "1"], "must not exceed"),
])
def test_cli_bad_numbers_and_paths(tmp_path, argv, match):
    proc = _cli(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert match in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_fmu_build_refuses_colliding_and_existing_paths(tmp_path):
    proc = _cli("fmu", "build", "--plant", "--out", str(tmp_path / "QuadrotorPlant.fmu"))
    assert proc.returncode == 2 and "name the same file" in proc.stderr
    existing = tmp_path / "MRPQuadController.fmu"
    existing.write_bytes(b"a good FMU")
    proc = _cli("fmu", "build", "--out", str(tmp_path))
    assert proc.returncode == 2 and "pass --overwrite" in proc.stderr
    assert existing.read_bytes() == b"a good FMU"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["MRPQuadController.fmu"]


def test_cli_cosim_refuses_an_ssp_over_an_input_fmu(tmp_path):
    ctrl, plant = tmp_path / "C.fmu", tmp_path / "P.fmu"
    for f in (ctrl, plant):
        f.write_bytes(b"PK\x05\x06" + b"\0" * 18)  # an empty zip: checked later than paths
    proc = _cli("cosim", "--controller", str(ctrl), "--plant", str(plant), "--ssp", str(ctrl),
                "--out", str(tmp_path / "o"))
    assert proc.returncode == 2, proc.stderr
    assert "--controller and --ssp name the same file" in proc.stderr
    assert ctrl.read_bytes().startswith(b"PK")


@pytest.mark.parametrize("substeps", ["0", "2000000000", "4294967297"])
def test_cli_cosim_substeps_range(tmp_path, substeps):
    proc = _cli("cosim", "--controller", "C.fmu", "--plant", "P.fmu", "--substeps", substeps,
                "--out", "o", cwd=tmp_path)
    assert proc.returncode == 2 and "--substeps must be in 1 .. 100000" in proc.stderr


def test_cli_diverging_run_writes_its_files_and_exits_1(tmp_path):
    out = tmp_path / "div"
    proc = _cli("simulate", "--scenario", "hover", "--dt", "0.1", "--no-continuous",
                "--out", str(out))
    assert proc.returncode == 1, proc.stderr
    assert "ended early (diverged)" in proc.stderr and "Traceback" not in proc.stderr
    import json

    rep = json.loads((out / "metrics.json").read_text())
    term = rep["termination"]["sampled"]
    assert term["termination"] == "diverged" and term["message"].startswith("diverged at t =")
    assert rep["sampled"]["termination"] == "diverged"


def test_cli_unstable_sampled_loops_warn_and_exit_1(tmp_path):
    out = tmp_path / "lin"
    proc = _cli("linearize", "--dt", "0.1", "--no-figures", "--out", str(out))
    assert proc.returncode == 1, proc.stderr
    warnings_ = [ln for ln in proc.stderr.splitlines() if "is unstable" in ln]
    assert len(warnings_) == 16  # 4 plant-input + 12 plant-output loops, all sampled
    import json

    rep = json.loads((out / "report.json").read_text())
    for m in rep["sampled"]["margins"].values():
        assert m["margins_applicable"] is False and m["delay_margin_s"] is None
        assert m["closed_loop_stable"] is False
    assert max(abs(complex(*z)) for z in rep["sampled"]["poles_z"]) > 1.0
    assert "outside the unit circle" in (out / "report.md").read_text()


def test_cli_ctrl_c_exits_130_without_traceback_or_partial_output(tmp_path):
    import signal
    import time

    # a short run first, so that the numba compile (cold on a fresh install, and longer on a
    # loaded machine) is cached and the interrupt below lands in the run, not in the compile
    warm = tmp_path.parent / f"{tmp_path.name}-warm"
    subprocess.run([sys.executable, "-m", "mrpquad_ctrl", "simulate", "--out", str(warm),
                    "--t-final", "0.1", "--quiet"], capture_output=True, timeout=600, check=True)
    out = tmp_path / "paper"
    # a 3600 s paper run: the compiled continuous simulator finishes the 60 s one in ~1 s
    proc = subprocess.Popen([sys.executable, "-m", "mrpquad_ctrl", "simulate", "--out",
                             str(out), "--t-final", "3600"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # well into the run (the compiled kernels are cached: see above)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("delay", [0.4, 1.0])
def test_cli_ctrl_c_while_starting_exits_130(tmp_path, delay):
    """A Ctrl-C while the command line imports its modules (CPython would otherwise turn an
    interrupt caught there into a death by SIGINT, status -2, under ``python -m``)."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "mrpquad_ctrl", "simulate", "--out",
                             str(tmp_path / "paper"), "--t-final", "3600"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_staged_output_survives_an_interrupt_while_writing(tmp_path):
    from mrpquad_ctrl.cli.output import staged_folder

    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("old run")
    with pytest.raises(KeyboardInterrupt), staged_folder(out) as tmp:
        (tmp / "metrics.json").write_text("new run, half written")
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "metrics.json").read_text() == "old run"
    with staged_folder(out) as tmp:
        (tmp / "metrics.json").write_text("new run")
    assert (out / "metrics.json").read_text() == "new run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# ------------------------------------------------------------------ optional dependencies
def test_missing_optional_dependency_names_the_extra():
    from mrpquad_ctrl.errors import MissingDependency, require_optional

    with pytest.raises(MissingDependency, match=r"pip install 'mrpquad\[fmu\]'"):
        require_optional("no_such_module_for_mrpquad", "fmu", "building the FMU")
    require_optional("numpy", "core", "anything")  # present: no error


_WITHOUT = textwrap.dedent("""
    import sys
    sys.modules[sys.argv[1]] = None        # as if the optional package were not installed
    from mrpquad_ctrl.cli import main
    sys.exit(main(sys.argv[2:]))
""")


@pytest.mark.parametrize("module, argv, extra", [
    ("pythonfmu", ["fmu", "build", "--out", "fmus"], "fmu"),
])
def test_cli_without_an_optional_dependency_exits_2_naming_the_extra(tmp_path, module, argv,
                                                                    extra):
    proc = subprocess.run([sys.executable, "-c", _WITHOUT, module, *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    assert f"pip install 'mrpquad[{extra}]'" in proc.stderr and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_native_fmu_package_imports_without_pythonfmu():
    code = ("import sys; sys.modules['pythonfmu'] = None; import mrpquad_fmu, "
            "mrpquad_fmu.native; print(mrpquad_fmu.MODEL_NAME)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "MRPQuadController"
