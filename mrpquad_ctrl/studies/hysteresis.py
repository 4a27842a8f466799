"""Hysteresis robustness near 180 deg: MRP-set switches and torque chattering under noise.

At an attitude error of 180 deg both MRP sets have ``|theta_err| = 1``: the original and the
shadow set ask for opposite half-turns. A memoryless controller (the shortest set chosen anew
at every sample, delta = 0) lets measurement noise pick the set, so the torque can flip sign
from one sample to the next; the hysteresis of eq (35) keeps the set until ``|theta_err| >= 1
+ delta``, i.e. until the error is ``4 atan(1 + delta)`` (186.7 deg for the paper's 0.06).

:func:`hysteresis_study` starts the vehicle at rest at its hover point, upside down (180 deg
of roll: the worst case), and flies it on the realistic plant of a preset at 100 Hz with
seeded attitude noise only (white, per body axis, ``sigma_att``), for each delta and noise
level and several seeds. Over the first ``window`` seconds it counts

* MRP-set switches (changes of the set in force between consecutive samples);
* torque total variation per second ``sum_k |tau_{k+1} - tau_k| / window`` (N m/s);
* sign changes of the dominant torque component (the body axis with the largest
  ``sum |tau_i|``);

and records when the error first falls below 90 deg (s). :func:`write_report` writes the
table (``hysteresis.md``, ``hysteresis.json``) and a figure (``hysteresis.png``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..controllers import MemorylessMRPController
from ..iosys import closed_loop_iosys
from ..params import ControllerParams
from ..plots import new_figure, panel_title, save_figure, signal_style
from ..scenarios import PlantChoice
from ..simulate import SimResult, initial_state, simulate_sampled
from ..trajectory import Hover

__all__ = [
    "DELTAS",
    "NOISE_LEVELS_DEG",
    "SEEDS",
    "WINDOW",
    "HysteresisRow",
    "chatter_metrics",
    "draw_hysteresis",
    "hysteresis_study",
    "main",
    "markdown_table",
    "write_report",
]

#: Hysteresis widths of the study; 0 is the memoryless controller.
DELTAS = (0.0, 0.06, 0.2, 0.5)
#: Attitude noise levels of the study (deg, std per body axis): 0.3-2 deg is sensor-class
#: noise; 5 and 10 deg reach the paper's band (delta = 0.06 switches at 186.7 deg).
NOISE_LEVELS_DEG = (0.3, 1.0, 2.0, 5.0, 10.0)
#: Counting window (s): the turn-over from 180 deg takes about 0.25 s; later samples are
#: hover, where attitude noise alone moves the torque.
WINDOW = 0.5
#: Seeds of the report.
SEEDS = tuple(range(16))


def chatter_metrics(res: SimResult, window: float) -> dict[str, float | int | None]:
    """Switching and torque chattering of a sampled run over ``[0, window]``.

    Parameters
    ----------
    res : SimResult
        A sampled run.
    window : float
        Length of the window (s) from the start of the run.

    Returns
    -------
    dict
        ``switches`` (MRP-set changes between consecutive samples), ``torque_tv_per_s``
        (N m/s), ``sign_changes`` (of the dominant torque component), ``dominant_axis``
        (0, 1, 2 = body x, y, z), ``t_below_90deg`` (s; None if the attitude error stays
        above 90 deg in the window).
    """
    w = res.t <= window + 1e-9
    h = np.asarray(res.h[w])
    tau = res.diag("tau")[w]
    axis = int(np.argmax(np.abs(tau).sum(axis=0)))
    s = np.sign(tau[:, axis])
    s = s[s != 0]
    angle = 4.0 * np.arctan(np.linalg.norm(res.diag("theta_err")[w], axis=1))
    below = np.flatnonzero(angle < 0.5 * math.pi)
    return {
        "switches": int(np.count_nonzero(np.diff(h))),
        "torque_tv_per_s": float(np.linalg.norm(np.diff(tau, axis=0), axis=1).sum() / window),
        "sign_changes": int(np.count_nonzero(np.diff(s))),
        "dominant_axis": axis,
        "t_below_90deg": float(res.t[w][below[0]]) if below.size else None,
    }


@dataclass(frozen=True)
class HysteresisRow:
    """One (delta, noise level) cell of the study, averaged over the seeds.

    Attributes
    ----------
    delta : float
        Hysteresis width (0: memoryless).
    noise_deg : float
        Attitude noise std per body axis (deg).
    seeds : int
        Number of seeded runs averaged.
    switches : float
        Mean MRP-set switches in the window.
    switches_max : int
        Largest count over the seeds.
    torque_tv_per_s : float
        Mean torque total variation per second (N m/s).
    sign_changes : float
        Mean sign changes of the dominant torque component in the window.
    t_below_90deg : float or None
        Mean time (s) to bring the error below 90 deg, over the runs that did in the window
        (None if none did).
    stuck : int
        Runs whose error never fell below 90 deg in the window.
    diverged : int
        Runs that ended before the window did.
    """

    delta: float
    noise_deg: float
    seeds: int
    switches: float
    switches_max: int
    torque_tv_per_s: float
    sign_changes: float
    t_below_90deg: float | None
    stuck: int
    diverged: int


def _run(choice: PlantChoice, params: ControllerParams, delta: float, sigma_deg: float,
         window: float) -> SimResult:
    from mrpquad_models.realistic import NoiseParams

    noise = NoiseParams(sigma_p=0.0, sigma_v=0.0, sigma_att=math.radians(sigma_deg),
                        sigma_gyro=0.0, sigma_bias0=0.0, sigma_bias_walk=0.0)
    flip = (0.0, 1.0, 0.0, 0.0)  # 180 deg about body x
    p0 = (0.0, 0.0, 1.0)
    prm = params if delta == 0.0 else params.replace(delta=delta)
    cl = closed_loop_iosys(Hover(position=p0, M_p=prm.M_p, M_v=prm.M_v, g=prm.g), prm,
                           plant=choice.plant(noise_params=noise))
    ctrl = MemorylessMRPController(prm) if delta == 0.0 else None
    x0 = choice.initial_state(initial_state(p=p0, q=flip))
    return simulate_sampled(cl, x0, window, dt=0.01, controller=ctrl,
                            max_jumps=10_000)


def hysteresis_study(deltas: Sequence[float] = DELTAS,
                     noise_levels_deg: Sequence[float] = NOISE_LEVELS_DEG,
                     seeds: Sequence[int] = SEEDS, window: float = WINDOW,
                     vehicle: str = "ardrone2", gains: str = "vehicle") -> list[HysteresisRow]:
    """Run the study (module docs): every delta x noise level x seed.

    Parameters
    ----------
    deltas : sequence of float
        Hysteresis widths (0 = :class:`~mrpquad_ctrl.controllers.MemorylessMRPController`; others replace the gains'
        ``delta``).
    noise_levels_deg : sequence of float
        Attitude noise std per body axis (deg).
    seeds : sequence of int
        Noise seeds; the same seeds for every delta, so the cells differ only in delta.
    window : float
        Simulated time and counting window (s) from the upside-down start.
    vehicle : str
        Preset with a rotor model (realistic plant).
    gains : {"vehicle", "paper"}
        Gain set (:func:`~mrpquad_ctrl.scenarios.vehicle_gains`).

    Returns
    -------
    list of HysteresisRow
        In the order delta-major, noise level minor.
    """
    if not seeds:
        raise ValueError("seeds must not be empty")
    rows = []
    for delta in deltas:
        for sigma in noise_levels_deg:
            cells, diverged = [], 0
            for seed in seeds:
                choice = PlantChoice("realistic", vehicle, noise=True, seed=int(seed))
                # the study is about the MRP switching logic at the measured attitude: the
                # rotor-lag compensation (D13) would move the attitude the law sees by
                # tau_c w, i.e. where the set changes, so it is off here
                res = _run(choice, choice.controller_params(gains).replace(tau_c=0.0),
                           float(delta), float(sigma), window)
                diverged += not res.completed
                cells.append(chatter_metrics(res, window))
            t90 = [c["t_below_90deg"] for c in cells if c["t_below_90deg"] is not None]
            rows.append(HysteresisRow(
                delta=float(delta), noise_deg=float(sigma), seeds=len(cells),
                switches=float(np.mean([c["switches"] for c in cells])),
                switches_max=int(max(c["switches"] for c in cells)),
                torque_tv_per_s=float(np.mean([c["torque_tv_per_s"] for c in cells])),
                sign_changes=float(np.mean([c["sign_changes"] for c in cells])),
                t_below_90deg=float(np.mean(t90)) if t90 else None,
                stuck=len(cells) - len(t90), diverged=diverged))
    return rows


def _delta_name(delta: float) -> str:
    return "0 (memoryless)" if delta == 0.0 else f"{delta:g}"


def markdown_table(rows: Sequence[HysteresisRow]) -> str:
    """The rows as a markdown table (units in the header).

    Parameters
    ----------
    rows : sequence of HysteresisRow
        The study's rows.

    Returns
    -------
    str
    """
    head = ("| δ | attitude noise σ (deg) | switches (mean / max) | torque TV (N·m/s) | "
            "sign changes of dominant τ | t to < 90° (s) | runs still > 90° |")
    out = [head, "|---|---|---|---|---|---|---|"]
    for r in rows:
        t90 = "-" if r.t_below_90deg is None else f"{r.t_below_90deg:.2f}"
        out.append(f"| {_delta_name(r.delta)} | {r.noise_deg:g} | {r.switches:.2f} / "
                   f"{r.switches_max} | {r.torque_tv_per_s:.3g} | {r.sign_changes:.2f} | "
                   f"{t90} | {r.stuck} / {r.seeds} |")
    return "\n".join(out)


def draw_hysteresis(rows: Sequence[HysteresisRow]):
    """Figure: switches and torque total variation against the noise level, one line per
    delta (distinct colour and line style).

    Parameters
    ----------
    rows : sequence of HysteresisRow
        The study's rows.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(11.0, 4.4)
    a, b = fig.subplots(1, 2)
    deltas = sorted({r.delta for r in rows})
    for k, d in enumerate(deltas):
        rr = sorted((r for r in rows if r.delta == d), key=lambda r: r.noise_deg)
        x = [r.noise_deg for r in rr]
        sty = {**signal_style(k), "marker": "os^D"[k % 4]}
        a.plot(x, [r.switches for r in rr], **sty, label=f"δ = {_delta_name(d)}")
        b.plot(x, [r.torque_tv_per_s for r in rr], **sty, label=f"δ = {_delta_name(d)}")
    a.set_ylabel("MRP-set switches in the window (count)")
    b.set_ylabel("torque total variation (N·m/s)")
    b.set_yscale("log")
    for ax in (a, b):
        ax.set_xlabel("attitude noise σ per axis (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=9)
    panel_title(a, 0, "MRP-set switches (mean over seeds)")
    panel_title(b, 1, "torque chattering (mean over seeds)")
    fig.suptitle("Hysteresis robustness: upside-down start under attitude noise (a delta "
                 "that never switches flies the same run: its line lies on the next one's)",
                 fontsize=11)
    return fig


def write_report(rows: Sequence[HysteresisRow], out_dir, **setup) -> list[Path]:
    """Write ``hysteresis.md``, ``hysteresis.json`` and ``hysteresis.png`` into ``out_dir``.

    Parameters
    ----------
    rows : sequence of HysteresisRow
    out_dir : str or Path
        Folder (created).
    **setup
        Recorded in the JSON and the markdown (e.g. ``window=1.5, vehicle="ardrone2"``).

    Returns
    -------
    list of Path
        The written files.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = out / "hysteresis.md"
    setup_line = ", ".join(f"{k} = {v}" for k, v in setup.items())
    md.write_text("# Hysteresis robustness near 180°\n\n" + (f"Setup: {setup_line}.\n\n"
                  if setup else "") + markdown_table(rows) + "\n", encoding="utf-8")
    js = out / "hysteresis.json"
    js.write_text(json.dumps({"setup": setup, "rows": [asdict(r) for r in rows]}, indent=2,
                             allow_nan=False) + "\n", encoding="utf-8")
    png = save_figure(draw_hysteresis(rows), out / "hysteresis.png")
    return [md, js, png]


def main(out_dir="hysteresis_out") -> list[HysteresisRow]:
    """Run the study with its defaults, write the report into ``out_dir`` and print the table
    (``python -m mrpquad_ctrl.studies.hysteresis [OUT_DIR]``).

    Parameters
    ----------
    out_dir : str or Path
        Output folder.

    Returns
    -------
    list of HysteresisRow
    """
    rows = hysteresis_study()
    write_report(rows, out_dir, vehicle="ardrone2 (realistic plant)", gains="vehicle",
                 start="at rest at (0, 0, 1) m, 180 deg roll", window_s=WINDOW,
                 seeds=len(SEEDS), dt_s=0.01, noise="attitude only, white, per body axis")
    print(markdown_table(rows))
    return rows


if __name__ == "__main__":  # pragma: no cover
    import sys

    main(*sys.argv[1:2])
