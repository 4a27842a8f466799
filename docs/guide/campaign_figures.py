"""Regenerate the figures and numbers of docs/guide/campaigns.md from the CLI's outputs.

Runs ``mrpquad sweep`` for each campaign of :data:`CAMPAIGNS` (skipped where the output
folder already holds a ``summary.json`` of the same runs and seed, unless ``--rerun``), then
reads each ``runs.csv`` and ``summary.json`` and writes into ``--figures``:

* ``<vehicle>_success_vs_attitude.png``: success rate and settle time against the initial
  attitude error (30 deg bins; settle time of every run, failures on the top edge);
* ``<vehicle>_excursion.png``: the distribution of the excursion ``max_pos_err``;
* ``numbers.md``: the table the page includes (success, settle median/q95, excursion
  q99/worst, ... per campaign and controller, with the command of each campaign).

Usage (from the repository root; about an hour on 2 cores)::

    python docs/guide/campaign_figures.py --out results/campaigns \\
        --figures docs/guide/figures/campaigns
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import subprocess
import sys
from pathlib import Path

#: (folder, scenario, controllers, runs, extra CLI options, vehicle label of the figures).
CAMPAIGNS = (
    ("global", "global", "mrp_hybrid,lee_se3", 1000, (),
     "rigid body, paper's vehicle, thrust clamped to [0, 7.6 N]"),
    ("global_unclamped", "global", "mrp_hybrid,lee_se3", 1000, ("--thrust-clamp", "off"),
     None),
    ("global_fast", "global_fast", "mrp_hybrid,lee_se3", 1000, (), None),
    ("global_fast_hummingbird", "global_fast_hummingbird", "mrp_hybrid,lee_se3", 1000, (),
     None),
    ("global_ardrone2", "global_ardrone2", "mrp_hybrid,lee_se3", 1000, (), "AR.Drone 2 (realistic)"),
    ("global_crazyflie", "global_crazyflie", "mrp_hybrid,lee_se3", 1000, (), "Crazyflie (realistic)"),
    ("global_hummingbird", "global_hummingbird", "mrp_hybrid,lee_se3", 1000, (),
     "Hummingbird (realistic)"),
    ("long_set", "long_set", "mrp_hybrid,mrp_noswitch,mrp_memoryless,lee_se3", 200, (), None),
    ("spin_through_180", "spin_through_180", "mrp_hybrid,mrp_noswitch,mrp_memoryless,lee_se3",
     200, (), None),
    ("noisy_switching_surface", "noisy_switching_surface",
     "mrp_hybrid,mrp_noswitch,mrp_memoryless,lee_se3", 200, (), None),
)
SEED = 0


def command(scenario: str, controllers: str, runs: int, extra, out: Path) -> list[str]:
    """The ``mrpquad sweep`` command line of one campaign."""
    return ["mrpquad", "-q", "sweep", "--scenario", scenario, "--controllers", controllers,
            "--runs", str(runs), "--seed", str(SEED), *extra, "--out", str(out),
            "--overwrite"]


def _fresh(folder: Path, runs: int) -> bool:
    try:
        s = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return s.get("runs") == runs and s.get("seed") == SEED


def read_runs(folder: Path) -> dict[str, dict[str, list[float]]]:
    """``runs.csv`` as controller -> column -> values (floats; true/false as 1/0)."""
    out: dict[str, dict[str, list[float]]] = {}
    with (folder / "runs.csv").open() as fh:
        for row in csv.DictReader(fh):
            cols = out.setdefault(row["controller"], {})
            for k, v in row.items():
                if k == "controller":
                    continue
                cols.setdefault(k, []).append(1.0 if v == "true" else 0.0 if v == "false"
                                              else float(v))
    return out


def _small_png(path: Path) -> None:
    """Rewrite a PNG with a 256-colour palette (a third of the size; Pillow comes with
    matplotlib)."""
    from PIL import Image

    with Image.open(path) as im:
        small = im.convert("RGB").quantize(256)
    small.save(path, optimize=True)


def _fig_success(name: str, label: str, runs, path: Path) -> None:
    import numpy as np

    from mrpquad_ctrl.plots import LINESTYLES, PALETTE, new_figure, save_figure

    fig = new_figure(6.4, 4.6)
    top, ax = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    edges = np.arange(0.0, 181.0, 30.0)
    settled = [np.asarray(c["settle_time"]) for c in runs.values()]
    ymax = max([float(np.nanmax(v)) for v in settled if np.isfinite(v).any()] or [1.0])
    for i, (c, cols) in enumerate(runs.items()):
        a = np.degrees(np.asarray(cols["initial_att_err"]))
        ok = np.asarray(cols["success"]) > 0
        st = np.asarray(cols["settle_time"])
        col = PALETTE[i % len(PALETTE)]
        idx = np.clip(np.digitize(a, edges) - 1, 0, len(edges) - 2)
        rate = [100.0 * ok[idx == b].mean() if (idx == b).any() else np.nan
                for b in range(len(edges) - 1)]
        top.step(edges, [*rate, rate[-1]], where="post", color=col,
                 ls=LINESTYLES[i % len(LINESTYLES)], lw=1.6,
                 label=f"{c}: {100 * ok.mean():.1f} % of {ok.size}")
        ax.scatter(a[ok], st[ok], s=5, color=col, alpha=0.45, marker="os^v"[i % 4],
                   label=f"{c} (settled)")
        if (~ok).any():
            ax.scatter(a[~ok], np.full((~ok).sum(), ymax * 1.08), s=12, marker="x",
                       color=col, lw=0.8, label=f"{c}: failed ({(~ok).sum()})")
    top.set_ylabel("success per\n30° bin (%)")
    top.set_ylim(0, 105)
    top.legend(loc="lower left", fontsize=7)
    top.grid(alpha=0.3)
    top.set_title(f"{label} ({name})")
    ax.axhline(ymax * 1.04, color="black", lw=0.6, ls=":")
    ax.set_ylim(0, ymax * 1.12)
    ax.set_xlim(0, 180)
    ax.set_xticks(edges)
    ax.set_xlabel("initial attitude error (deg)")
    ax.set_ylabel("settle time, 5 cm (s)\n(failed runs above the dotted line)")
    ax.legend(loc="upper left", fontsize=7, ncol=2, markerscale=2)
    ax.grid(alpha=0.3)
    _small_png(save_figure(fig, path))


def _fig_excursion(name: str, label: str, runs, path: Path) -> None:
    import numpy as np

    from mrpquad_ctrl.plots import LINESTYLES, PALETTE, new_figure, save_figure

    fig = new_figure(5.0, 3.2)
    ax = fig.add_subplot()
    for i, (c, cols) in enumerate(runs.items()):
        v = np.sort(np.asarray(cols["max_pos_err"]))
        ax.step(v, 100.0 * np.arange(1, v.size + 1) / v.size, where="post",
                color=PALETTE[i % len(PALETTE)], ls=LINESTYLES[i % len(LINESTYLES)], lw=1.6,
                label=c)
    ax.set_xscale("log")
    ax.set_xlabel("excursion max |p − p_d| (m)")
    ax.set_ylabel("runs below (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"{label} ({name})")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3, which="both")
    _small_png(save_figure(fig, path))


def _f(v, scale: float = 1.0, fmt: str = ".3g") -> str:
    return "–" if v is None else format(v * scale, fmt)


def numbers_table(results) -> str:
    """The Markdown table of :data:`CAMPAIGNS`' summaries."""
    head = ("| campaign | controller | success | settle q50 / q95 (s) | excursion q50 / q99 / "
            "worst (m) | altitude loss q99 (m) | upright q50 (s) | excess rotation q50 "
            "(rad) | jumps / set switches (mean) | T < 0 share q99 | rotor-limit share q50 |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|---|"]
    for folder, summary, runs in results:
        for c, d in summary["controllers"].items():
            m = d["metrics"]
            jumps = sum(runs[c]["n_jumps"]) / len(runs[c]["n_jumps"])
            sw = sum(runs[c]["set_switches"]) / len(runs[c]["set_switches"])
            lines.append(
                f"| {folder} | {c} | {100 * d['success_rate']:.1f} % | "
                f"{_f(m['settle_time']['q50'])} / {_f(m['settle_time']['q95'])} | "
                f"{_f(m['max_pos_err']['q50'])} / {_f(m['max_pos_err']['q99'])} / "
                f"{_f(m['max_pos_err']['max'])} | {_f(m['altitude_loss']['q99'])} | "
                f"{_f(m['time_upright']['q50'])} | {_f(m['excess_rotation']['q50'])} | "
                f"{jumps:.2f} / {sw:.2f} | {_f(m['negative_thrust_share']['q99'])} | "
                f"{_f(m['rotor_limit_share']['q50'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the campaigns (where needed) and write the figures and ``numbers.md``.

    Parameters
    ----------
    argv : list of str, optional
        Command line (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/campaigns"))
    ap.add_argument("--figures", type=Path, default=Path("docs/guide/figures/campaigns"))
    ap.add_argument("--rerun", action="store_true", help="rerun campaigns already written")
    args = ap.parse_args(argv)
    results, cmds = [], []
    for folder, scenario, ctrls, runs, extra, label in CAMPAIGNS:
        out = args.out / folder
        cmd = command(scenario, ctrls, runs, extra, out)
        cmds.append(shlex.join(cmd))
        if args.rerun or not _fresh(out, runs):
            print("+", shlex.join(cmd), file=sys.stderr, flush=True)
            subprocess.run(cmd, check=True)
        summary = json.loads((out / "summary.json").read_text())
        rr = read_runs(out)
        results.append((folder, summary, rr))
        if label is not None:
            _fig_success(folder, label, rr, args.figures / f"{folder}_success_vs_attitude.png")
            _fig_excursion(folder, label, rr, args.figures / f"{folder}_excursion.png")
    text = (numbers_table(results) + "\n\nMeasured with (seed 0, `mrpquad` "
            f"{results[0][1]['mrpquad_version']}):\n\n```text\n" + "\n".join(cmds)
            + "\n```\n")
    args.figures.mkdir(parents=True, exist_ok=True)
    (args.figures / "numbers.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
