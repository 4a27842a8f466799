"""Beyond hover: the sampled loop along a circle -- Floquet multipliers, margins against time.

Shows: :func:`mrpquad_ctrl.analysis.linearize_along` finds the periodic orbit of the 100 Hz
loop (ZOH, RK4 substeps, the controller's own states, with a vehicle its rotor states) along
a 1 m circle flown in 4 s, and linearizes it sample by sample; the eigenvalues of the product
over one period (the Floquet multipliers) decide stability. The prediction is checked against
``simulate_sampled``: from 1e-12 m off the orbit, the unstable loop (the paper's gains on the
Crazyflie's mass and inertia) grows by the per-sample root of its largest multiplier every
sample, and the stable one (the paper's gains on the paper's body) contracts by its largest
multiplier every period. ``margins_along`` gives the frozen-time disk margins against time,
``robust_grid`` the worst disk margin over a grid of plant mass and inertia at hover; the
figures are written (``multipliers.png``, ``margins_along.png``, ``robust_map.png``). Without
``--short`` the
Crazyflie's recommended gains are also analysed on its realistic plant (rotor lag, 23
coordinates with the integral and lag-compensation states).

Expected output (``--short``: the first five lines, the grid 2 x 2)::

    paper body, paper gains: largest |mu| = 0.05498 over 4 s (stable)
      simulation: deviation per period 0.0539 (predicted <= 0.05498)
    crazyflie (ideal rotors), paper gains: ln |mu| = 830.2 (unstable), per-sample root 7.968
      simulation: growth per sample 7.968 -> diverged
    robust grid (25 points): worst disk gain margin 6.79 dB at inertia ratio 2
    crazyflie (realistic plant), recommended gains: largest |mu| = 0.127 over 4 s (stable)

Run: ``python 07_along_reference.py [--short]``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from _common import short

import mrpquad_ctrl as mq
from mrpquad_ctrl import plots
from mrpquad_ctrl.analysis import linearize_along, margins_along
from mrpquad_ctrl.analysis.along_figures import robust_map_figure, write_along_figures
from mrpquad_ctrl.analysis.robust import robust_grid
from mrpquad_ctrl.trajectory import PaperTrajectory
from mrpquad_models import quadrotor_iosys

circle = PaperTrajectory(radius=1.0, f=0.25, z_amp=0.0, yaw_rate=0.0)   # period 4 s

# 1. the paper's gains on the paper's body: stable
lin = linearize_along(circle)
mu = lin.multipliers()
print(f"paper body, paper gains: largest |mu| = {abs(mu[0]):.4g} over {lin.period:g} s "
      f"({'stable' if abs(mu[0]) < 1 else 'unstable'})")
cl = mq.closed_loop_iosys(circle)
x0 = lin.x[0].copy()
x0[0] += 0.05                                                       # 5 cm off the orbit
res = mq.simulate_sampled(cl, x0, 3 * lin.period)
dev = [np.abs(res.x[k * lin.t.size] - lin.x[0])[0:6].max() for k in (1, 2)]
print(f"  simulation: deviation per period {dev[1] / dev[0]:.3g} "
      f"(predicted <= {abs(mu[0]):.4g})")
write_along_figures(lin, margins_along(lin, points=5 if short() else 50), Path("."))

# 2. the paper's gains on the Crazyflie's mass and inertia: unstable
veh = mq.load_vehicle("crazyflie")
cf = mq.ControllerParams(m=veh.mass, J=veh.inertia_matrix)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")          # "does not settle in simulation": expected
    bad = linearize_along(circle, cf)
root = abs(bad.per_sample_factors()[0])
print(f"crazyflie (ideal rotors), paper gains: ln |mu| = {bad.log_multipliers()[0].real:.1f} "
      f"(unstable), per-sample root {root:.4g}")
cl_cf = mq.closed_loop_iosys(circle, cf, plant=quadrotor_iosys(m=cf.m, J=cf.J))
x0 = bad.x[0].copy()
x0[0] += 1e-12
run = mq.simulate_sampled(cl_cf, x0, 1.0)
d = [np.abs(run.x[k] - bad.x[k]).max() for k in (6, 12)]
print(f"  simulation: growth per sample {(d[1] / d[0]) ** (1 / 6):.4g} -> {run.termination}")

# 3. the robust-stability map at hover: plant mass and inertia off the controller's model
n = 2 if short() else 5
grid = robust_grid(mass_ratio=(0.95, 1.05, n), inertia_ratio=(0.5, 2.0, n))
w = grid.worst()
print(f"robust grid ({len(grid.points)} points): worst disk gain margin {w.disk_gm_db:.2f} dB "
      f"at inertia ratio {w.values['inertia_ratio']:g}")
plots.save_figure(robust_map_figure(grid, "mass_ratio", "inertia_ratio"), "robust_map.png")

# 4. the Crazyflie's recommended gains on its realistic plant (rotor lag, mixer)
if not short():
    good = linearize_along(circle, vehicle="crazyflie")
    print(f"crazyflie (realistic plant), recommended gains: largest |mu| = "
          f"{abs(good.multipliers()[0]):.3g} over {good.period:g} s "
          f"({'stable' if abs(good.multipliers()[0]) < 1 else 'unstable'})")
