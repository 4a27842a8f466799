"""``mrpquad compare`` / ``mrpquad sweep``: outputs, exit statuses, bad input."""

from __future__ import annotations

import json

import pytest

from mrpquad_ctrl.cli import main


def test_compare_list_prints_the_library(capsys):
    assert main(["compare", "--list"]) == 0
    out = capsys.readouterr().out
    assert "global" in out and "realistic_ardrone2" in out and "beyond_180" in out


def test_sweep_writes_the_outputs_and_min_success_sets_the_exit_status(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["-q", "sweep", "--scenario", "upside_down", "--runs", "3", "--t-final", "4",
            "--controllers", "mrp_hybrid,mrp_noswitch", "--out", str(out)]
    assert main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 3 and set(s["controllers"]) == {"mrp_hybrid", "mrp_noswitch"}
    assert (out / "runs.parquet").exists() and (out / "success_rate.png").exists()
    assert "mrp_noswitch" in capsys.readouterr().out
    assert main(argv) == 2  # exists without --overwrite
    assert main([*argv, "--overwrite", "--min-success", "1.0", "--t-final", "0.5"]) == 1


def test_compare_runs_once_per_controller(tmp_path):
    out = tmp_path / "cmp"
    assert main(["-q", "compare", "--scenario", "beyond_180", "--t-final", "1",
                 "--controllers", "mrp_hybrid,mrp_memoryless", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["runs"] == 1


@pytest.mark.parametrize("extra", [
    ["--controllers", "lqr"], ["--scenario", "nope"], ["--runs", "0"], ["--seed", "-1"],
    ["--min-success", "2"], ["--t-final", "-1"], ["--workers", "0"], ["--chunk", "0"],
])
def test_sweep_bad_input_exits_2_and_writes_nothing(tmp_path, extra):
    out = tmp_path / "bad"
    assert main(["-q", "sweep", "--runs", "2", "--out", str(out), *extra]) == 2
    assert not out.exists()


def test_continuous_sweep_on_worker_processes(tmp_path):
    """``--workers 2`` runs a continuous sweep in two worker processes; the summary equals
    the one-worker sweep's."""
    outs = []
    for w in ("1", "2"):
        out = tmp_path / f"w{w}"
        assert main(["-q", "sweep", "--scenario", "global", "--runs", "6", "--t-final", "2",
                     "--controllers", "mrp_hybrid", "--simulator", "continuous",
                     "--workers", w, "--out", str(out)]) == 0
        outs.append(json.loads((out / "summary.json").read_text()))
    outs[0].pop("mrpquad_version"), outs[1].pop("mrpquad_version")
    assert outs[0] == outs[1]


def test_sweep_needs_out():
    assert main(["-q", "sweep", "--runs", "2"]) == 2


def test_sweep_continuous_writes_the_simulator_and_refuses_baselines(tmp_path, capsys):
    out = tmp_path / "cont"
    argv = ["-q", "sweep", "--scenario", "upside_down", "--runs", "2", "--controllers",
            "mrp_hybrid", "--simulator", "continuous", "--out", str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["simulator"] == "continuous"
    assert summary["controllers"]["mrp_hybrid"]["success_rate"] == 1.0
    bad = tmp_path / "bad"
    assert main(["-q", "sweep", "--runs", "2", "--controllers", "mrp_hybrid,lee_se3",
                 "--simulator", "continuous", "--out", str(bad)]) == 2
    assert "lee_se3" in capsys.readouterr().err and not bad.exists()


def test_compare_and_sweep_write_their_outputs_without_the_optional_packages(tmp_path):
    """With the README's plain install (no pyarrow, no dask) both commands write runs.csv,
    summary.json and the figures, and say in one line why runs.parquet is missing; the
    computed campaign is never lost to a traceback. pyarrow is hidden from a subprocess by a
    module of that name that refuses to import."""
    import csv
    import os
    import subprocess
    import sys

    block = tmp_path / "block"
    block.mkdir()
    for name in ("pyarrow", "dask", "distributed"):
        (block / f"{name}.py").write_text(f"raise ImportError('{name} hidden by the test')\n")
    env = dict(os.environ, PYTHONPATH=str(block))
    for cmd in (["compare", "--scenario", "beyond_180", "--t-final", "1"],
                ["sweep", "--scenario", "upside_down", "--runs", "2", "--t-final", "1"]):
        out = tmp_path / cmd[0]
        p = subprocess.run([sys.executable, "-m", "mrpquad_ctrl", "-q", *cmd,
                            "--controllers", "mrp_hybrid,lee_se3", "--out", str(out)],
                           env=env, capture_output=True, text=True, timeout=600, check=False)
        assert p.returncode == 0, p.stderr
        assert "Traceback" not in p.stderr
        assert "runs.parquet not written" in p.stderr and "pyarrow" in p.stderr
        assert not (out / "runs.parquet").exists()
        rows = list(csv.DictReader((out / "runs.csv").open()))
        s = json.loads((out / "summary.json").read_text())
        assert len(rows) == 2 * s["runs"] and {r["controller"] for r in rows} == {
            "mrp_hybrid", "lee_se3"}
        assert s["notes"] and (out / "success_rate.png").exists()
