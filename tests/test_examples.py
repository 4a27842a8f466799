"""The scripts of ``examples/`` run and print what their docstrings promise.

Each runs in a fresh interpreter (the tree under test on ``PYTHONPATH``, see
``tests/conftest.py``) in a scratch folder, with ``--short`` (shorter simulated spans), and
must exit with status 0 and print its key line. Every script has a module docstring with
"Expected output".
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: script -> text its --short run prints
KEY_LINES = {
    "01_interconnect_linearize.py": "delay margin 31.4 ms",
    "02_own_trajectory.py": "Assumption 1 holds on 801 samples",
    "03_own_plant.py": "lag 30 ms        17",
    "04_hand_written_loop.py": "jump at t = 0.010 s: set -1 -> +1",
    "05_fmu_cosimulation.py": "(<= 1e-9)",
    "06_any_vehicle.py": "paper gains, ideal plant:              diverged",
    "07_along_reference.py": "worst disk gain margin 6.79 dB at inertia ratio 2",
}


def test_every_example_is_tested_and_documented():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9]*.py"))
    assert scripts == sorted(KEY_LINES)
    for name in scripts:
        doc = ast.get_docstring(ast.parse((EXAMPLES / name).read_text(encoding="utf-8")))
        assert doc and "Expected output" in doc, name


@pytest.mark.parametrize("name", sorted(KEY_LINES))
def test_example_runs(name, tmp_path):
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), "--short"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, check=False,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert KEY_LINES[name] in proc.stdout, proc.stdout
