"""Flight quality side by side: mrpquad (recommended gains) against lee_se3 on each preset.

Both controllers fly the same vehicle on the project's realistic plant (rotor lag and limits,
mixer, RotorPy's rotor and parasitic drag, wind as an input), 100 Hz zero-order hold, in the
same run; with ``--rotorpy`` the same cases are also flown in RotorPy's own simulator
(``Multirotor`` with aerodynamics on) by the project's adapter and by RotorPy's
``SE3Control``. Printed per case: the mean position error over the last 5 s (steady
tracking; for the hover step the RMS error over the first 5 s), the largest error, and the
ratio mrpquad / baseline (< 1: mrpquad is better).

    python benchmarks/bench_flight.py                 # the project's realistic plant
    python benchmarks/bench_flight.py --rotorpy       # and RotorPy (needs the rotorpy extra)
    python benchmarks/bench_flight.py --vehicles crazyflie --t-final 15

The cases: circles of 1 m radius at 0.1, 0.2, 0.35 Hz and of 0.5 m at 0.5 Hz, the
figure-eight of the trajectory registry, a hover step (start 0.5 m off in x and z) and hover
in a 3 m/s wind.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np

from mrpquad_ctrl import ControllerParams, closed_loop_iosys, initial_state, simulate_sampled
from mrpquad_ctrl.controllers import make_controller
from mrpquad_ctrl.errors import AssumptionWarning
from mrpquad_ctrl.trajectory import FigureEight, Hover, PaperTrajectory

VEHICLES = ("ardrone2", "crazyflie", "hummingbird")


def cases() -> dict:
    """Case name -> (reference, start offset (m), wind (m/s))."""
    def circle(radius, f):
        return PaperTrajectory(radius=radius, f=f, z0=1.0, z_amp=0.0, f_z=1.0, yaw_rate=0.0)

    zero = np.zeros(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AssumptionWarning)
        return {
            "circle 1 m 0.10 Hz": (circle(1.0, 0.10), zero, zero),
            "circle 1 m 0.20 Hz": (circle(1.0, 0.20), zero, zero),
            "circle 1 m 0.35 Hz": (circle(1.0, 0.35), zero, zero),
            "circle 0.5 m 0.50 Hz": (circle(0.5, 0.50), zero, zero),
            "figure-eight": (FigureEight(), zero, zero),
            "hover step 0.5 m": (Hover((0.0, 0.0, 1.0)), np.array([0.5, 0.0, -0.5]), zero),
            "hover, wind 3 m/s": (Hover((0.0, 0.0, 1.0)), zero, np.array([3.0, 0.0, 0.0])),
        }


#: The hover step is judged by its transient: the RMS error over the first 5 s (the tail of
#: both controllers is ~0 there); every other case by the mean error over the last 5 s.
TRANSIENT_CASES = ("hover step 0.5 m",)


def _errors(t, p, pd, t_final, transient=False):
    e = np.linalg.norm(p - pd, axis=1)
    if transient:
        return float(np.sqrt(np.mean(e[t <= 5.0] ** 2))), float(e.max())
    return float(e[t >= t_final - 5.0].mean()), float(e.max())


def fly_project(vehicle: str, name: str, traj, offset, wind, t_final: float) -> tuple:
    """(mean tail error, max error) on the realistic plant, for mrp_hybrid and lee_se3."""
    from mrpquad_models.realistic import RotorcraftParams, realistic_initial_state, realistic_iosys

    prm = ControllerParams.for_vehicle(vehicle)
    rp = RotorcraftParams.from_vehicle(vehicle)
    r0 = traj.sample(0.0)
    x13 = initial_state(p=tuple(r0[0:3] + offset), v=tuple(r0[3:6]))
    out = []
    for ctrl in ("mrp_hybrid", "lee_se3"):
        cl = closed_loop_iosys(traj, prm, plant=realistic_iosys(rp, wind=tuple(wind)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AssumptionWarning)
            res = simulate_sampled(cl, realistic_initial_state(x13, rp), t_final, dt=0.01,
                                   controller=make_controller(ctrl, prm))
        pd = np.array([traj.sample(float(t))[0:3] for t in res.t])
        out.append(_errors(res.t, res.x[:, 0:3], pd, t_final, name in TRANSIENT_CASES))
    return tuple(out)


def fly_rotorpy(vehicle: str, name: str, traj, offset, wind, t_final: float) -> tuple:
    """(mean tail error, max error) in RotorPy for the adapter and for SE3Control."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import ConstantWind

    from mrpquad_ctrl.adapters.rotorpy import Controller, quad_params_from_vehicle

    qp = quad_params_from_vehicle(vehicle)

    class Flat:  # the project's reference as a RotorPy trajectory (flat outputs)
        def update(self, t):
            r = traj.sample(float(t))
            q0, q3 = r[15], r[18]
            psi = 2.0 * np.arctan2(q3, q0)
            return {"x": r[0:3], "x_dot": r[3:6], "x_ddot": r[6:9], "x_dddot": r[9:12],
                    "x_ddddot": r[12:15], "yaw": psi, "yaw_dot": r[21], "yaw_ddot": r[24]}

    out = []
    # the preset's recommended (stored, tuned) gains, as on the project's plant; the
    # adapter's own default would be the tuning rule on qp
    for ctrl in (Controller(qp, ControllerParams.for_vehicle(vehicle)), SE3Control(qp)):
        hw = np.sqrt(qp["mass"] * 9.81 / (4 * qp["k_eta"]))
        r0 = traj.sample(0.0)
        state = {"x": r0[0:3] + offset, "v": r0[3:6].copy(), "q": np.array([0, 0, 0, 1.0]),
                 "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hw)}
        env = Environment(vehicle=Multirotor(qp, initial_state=state, aero=True),
                          controller=ctrl, trajectory=Flat(), sim_rate=100,
                          wind_profile=ConstantWind(*wind))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = env.run(t_final=t_final, terminate=False)
        out.append(_errors(res["time"], res["state"]["x"], res["flat"]["x"], t_final,
                           name in TRANSIENT_CASES))
    return tuple(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--vehicles", nargs="+", default=list(VEHICLES), choices=VEHICLES)
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--rotorpy", action="store_true", help="also fly the cases in RotorPy")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    # the fast circles exceed Assumption 1's bound with the integral share (a warning, not a
    # refusal: the law stays defined on a level circle, D15); said once here
    warnings.simplefilter("ignore", AssumptionWarning)
    print(f"mean position error over the last 5 s of {a.t_final:g} s (max error), m; "
          f"ratio = mrpquad / baseline (AssumptionWarning of the fast circles not shown)")
    for v in a.vehicles:
        print(f"\n## {v}")
        head = f"{'case':22s} | {'mrpquad':>17s} | {'lee_se3':>17s} | ratio"
        if a.rotorpy and v != "ardrone2":
            head += f" | {'adapter (RotorPy)':>17s} | {'SE3Control':>17s} | ratio"
        print(head)
        for name, (traj, off, wind) in cases().items():
            (em, mm), (el, ml) = fly_project(v, name, traj, off, wind, a.t_final)
            row = f"{name:22s} | {em:8.4f} ({mm:6.3f}) | {el:8.4f} ({ml:6.3f}) | {em / el:5.2f}"
            if a.rotorpy and v != "ardrone2":
                (ea, ma), (es, ms) = fly_rotorpy(v, name, traj, off, wind, a.t_final)
                row += f" | {ea:8.4f} ({ma:6.3f}) | {es:8.4f} ({ms:6.3f}) | {ea / es:5.2f}"
            print(row, flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
