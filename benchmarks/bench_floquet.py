"""Floquet multipliers of the sampled loop against a finite-difference monodromy of
``simulate_sampled``, on references the tests do not use, and the analysis' run time.

For each case: :func:`mrpquad_ctrl.analysis.linearize_along` (periodic orbit, per-sample
Jacobians, monodromy), then an independent monodromy: central differences of one period of
``simulate_sampled`` from the orbit's start (plant perturbed with scipy's rotations, the
controller's active states through its memory). Prints the dominant multipliers of both and
their largest relative distance.

Run: ``python benchmarks/bench_floquet.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_along import _dominant, _fd_monodromy, _match, _z_full

import mrpquad_ctrl as mq
from mrpquad_ctrl.analysis import linearize_along
from mrpquad_ctrl.analysis.actuator import controller_for, vehicle_plant
from mrpquad_ctrl.trajectory import FigureEight, PaperTrajectory


def case(label, traj, vehicle=None, eps=1e-6):
    t0 = time.perf_counter()
    lin = linearize_along(traj, vehicle=vehicle)
    t_lin = time.perf_counter() - t0
    prm = lin.params
    plant = vehicle_plant(vehicle) if vehicle else None
    cl = mq.closed_loop_iosys(traj, prm, plant=plant)
    M = _fd_monodromy(cl, lin.x[0], _z_full(lin), lin.z_index, lin.mrp_set, lin.period,
                      lin.dt, eps)
    mu_fd = np.linalg.eigvals(M)
    top = _dominant(lin.multipliers(), 3)
    print(f"{label}: {len(lin.states)} coordinates, period {lin.period:g} s, analysis "
          f"{t_lin:.1f} s")
    print(f"  analysis |mu|: {', '.join(f'{abs(z):.6g}' for z in top)}")
    print(f"  FD       |mu|: {', '.join(f'{abs(z):.6g}' for z in _dominant(mu_fd, 3))}")
    print(f"  largest relative distance: {_match(top, mu_fd):.2e}")


if __name__ == "__main__":
    case("figure8, paper gains, paper body", FigureEight())
    hb = controller_for("hummingbird", "vehicle")
    tilted = PaperTrajectory(radius=1.0, f=0.25, z_amp=0.1, f_z=0.5, yaw_rate=np.pi,
                             M_p=hb.M_p, M_v=hb.M_v)
    case("1 m circle + altitude wave + yaw at pi rad/s (T = 4 s), hummingbird realistic, "
         "preset gains", tilted, "hummingbird")
