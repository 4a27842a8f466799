"""The figures of the flight guide (docs/guide/flight.md): mrpquad against lee_se3 per preset,
and the Pareto fronts of ``mrpquad tune``.

    python benchmarks/plot_flight.py --tune tune_crazyflie tune_hummingbird tune_ardrone2 \\
        --out docs/guide/img

``flight_side_by_side.png``: the cases of ``bench_flight.py`` flown on the realistic plant by
both controllers with the preset's recommended gains (the same runs as that script), error
per case on a log scale. ``pareto_fronts.png``: from each ``mrpquad tune --out DIR`` folder's
``front.csv`` and ``front.json``, the eligible candidates (input bar met, flies), the front,
the chosen point and the output bar.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_flight  # the cases and the runs of the benchmark, one source


def side_by_side(out: Path, vehicles, t_final: float) -> dict:
    """Fly the benchmark's cases and draw them; return the numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = {}
    for v in vehicles:
        rows = {}
        for name, (traj, off, wind) in bench_flight.cases().items():
            (em, _), (el, _) = bench_flight.fly_project(v, name, traj, off, wind, t_final)
            rows[name] = (em, el)
            print(f"{v:12s} {name:22s} mrpquad {em:.4f}  lee_se3 {el:.4f}  ratio "
                  f"{em / el:.2f}", flush=True)
        data[v] = rows
    fig, axes = plt.subplots(1, len(vehicles), figsize=(4.0 * len(vehicles), 3.8),
                             sharey=True, squeeze=False)
    for ax, v in zip(axes[0], vehicles):
        names = list(data[v])
        y = np.arange(len(names))
        em = np.array([data[v][n][0] for n in names])
        el = np.array([data[v][n][1] for n in names])
        floor = 1e-5  # a zero steady error is drawn at the axis floor
        ax.barh(y - 0.2, np.maximum(em, floor), 0.4, label="mrpquad (recommended gains)")
        ax.barh(y + 0.2, np.maximum(el, floor), 0.4, label="lee_se3")
        ax.set_xscale("log")
        ax.set_xlim(floor, 1.0)
        ax.set_yticks(y, names, fontsize=8)
        ax.invert_yaxis()
        ax.set_title(v, fontsize=10)
        ax.set_xlabel("position error (m)", fontsize=9)
        ax.grid(axis="x", lw=0.3)
    axes[0][0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Realistic plant, 100 Hz: mean error over the last 5 s of 20 s "
                 "(hover step: RMS over the first 5 s)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "flight_side_by_side.png", dpi=80)
    plt.close(fig)
    return data


def pareto_fronts(out: Path, tune_dirs) -> None:
    """One panel per ``mrpquad tune`` output folder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tune_dirs), figsize=(4.0 * len(tune_dirs), 3.6),
                             squeeze=False)
    for ax, d in zip(axes[0], tune_dirs):
        d = Path(d)
        meta = json.loads((d / "front.json").read_text(encoding="utf-8"))
        rows = list(csv.DictReader((d / "front.csv").open(encoding="utf-8")))
        bar = meta["constraints"]["output_multiloop_disk"]["gm_db"]

        def num(r, k):
            return float(r[k]) if r[k] not in ("", None) else np.nan

        el = [r for r in rows if not set(r["failed"].split()) - {"output_margin", "recheck"}]
        fr = sorted((r for r in rows if r["on_front"] == "1"),
                    key=lambda r: num(r, "score"))
        ax.plot([num(r, "output_disk_gm_db") for r in el], [num(r, "score") for r in el],
                "o", color="0.75", ms=3, label="input bar, delay floor met; flies")
        ax.plot([num(r, "output_disk_gm_db") for r in fr], [num(r, "score") for r in fr],
                "o-", color="C0", ms=4, label="Pareto front")
        ch = next((r for r in rows if r["name"] == meta["chosen"]), None)
        if ch is not None:
            ax.plot(num(ch, "output_disk_gm_db"), num(ch, "score"), "*", color="C3", ms=13,
                    label="chosen" if meta["meets_constraints"] else "best effort")
        rule = next(r for r in rows if r["name"] == "rule")
        if rule["score"]:
            ax.plot(num(rule, "output_disk_gm_db"), num(rule, "score"), "s", mfc="none",
                    color="C2", ms=8, label="tuning rule")
        ax.axvline(bar, ls="--", color="C3", lw=1.0, label=f"output bar {bar:g} dB")
        ax.set_title(f"{meta['vehicle']['name']} ({len(rows)} candidates)", fontsize=10)
        ax.set_xlabel("output multi-loop disk GM (dB)", fontsize=9)
        ax.set_ylabel("mean error ratio to lee_se3", fontsize=9)
        ax.grid(lw=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "pareto_fronts.png", dpi=80)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--out", type=Path, required=True, help="folder for the PNGs")
    ap.add_argument("--tune", nargs="*", default=[], metavar="DIR",
                    help="mrpquad tune output folders (one panel each)")
    ap.add_argument("--vehicles", nargs="+", default=list(bench_flight.VEHICLES),
                    choices=bench_flight.VEHICLES)
    ap.add_argument("--t-final", type=float, default=20.0)
    ap.add_argument("--no-flights", action="store_true", help="only the Pareto figure")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.no_flights:
        side_by_side(a.out, a.vehicles, a.t_final)
    if a.tune:
        pareto_fronts(a.out, a.tune)
    return 0


if __name__ == "__main__":
    sys.exit(main())
