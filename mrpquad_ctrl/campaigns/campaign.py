"""Monte-Carlo campaigns: seeded runs of library scenarios, locally or on a Dask cluster.

Reproducibility: run ``i`` of a campaign with seed ``s`` draws its initial state and noise
key from child ``i`` of ``numpy.random.SeedSequence(s).spawn(runs)`` only, and every run is
simulated independently of the others (the batch loop has no cross-run state), so the same
seed gives the same campaign and a run's result does not depend on the chunking or on the
backend (tested: a Dask ``LocalCluster`` equals the local result).

Backends: ``"local"`` runs chunks in this process, each chunk one parallel batch over all
cores (numba ``prange``); ``"dask"`` submits the chunks as tasks to a ``dask.distributed``
scheduler (``scheduler``: its address or a ``Client``), each worker running its chunk's
batch on its own cores.

Simulators: ``"sampled"`` (default) is the batch simulator of the sampled-data loop (100 Hz
ZOH, RK4 plant; every controller). ``"continuous"`` runs each start through
:func:`~mrpquad_ctrl.simulate_hybrid` -- the continuous hybrid closed loop (35) of the paper,
jumps located as events, the flow integrated by the compiled DOP853 of
:mod:`mrpquad_ctrl.flow` -- for ``mrp_hybrid`` on the rigid-body plant without measurement
noise; the metrics are computed on the same ``dt`` grid. Locally the chunks run in worker
processes (``workers``, default one per core; :func:`run_campaign`): a thread per core
scaled only 1.3x on 2 cores, because the Python between the compiled flow slices (event
handling, logs, metrics) holds the GIL. Each worker runs numba on one thread, and every run
is independent of the others, so the result does not depend on the number of workers. Memoryless switching (``delta = 0``) has no
continuous-time meaning (the jump map lands back in the jump set: Zeno), and the baselines
have no continuous hybrid simulator here, so a continuous campaign of those is refused.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import ParameterError
from ..scenarios import Scenario, draw_initial_states, get_scenario
from .batch import LOG_CHANNELS, get_controller, simulate_batch
from .metrics import METRIC_NAMES, batch_metrics, run_metrics

__all__ = ["SIMULATORS", "CampaignResult", "run_campaign", "run_chunk", "summarize",
           "write_outputs"]

#: Quantiles reported in ``summary.json`` (with ``min`` and ``max``, the worst run either
#: way).
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95, 0.99)
#: Default runs per chunk (a task of the Dask backend; one batch launch locally).
DEFAULT_CHUNK = 250
#: Default runs per chunk of a continuous campaign (a thread's unit of work).
DEFAULT_CHUNK_CONTINUOUS = 25
#: The campaign simulators (see the module notes).
SIMULATORS = ("sampled", "continuous")


@dataclass
class CampaignResult:
    """Per-run metrics of a campaign.

    Attributes
    ----------
    scenario : str
    seed : int
    runs : int
    controllers : list of str
    metrics : dict controller -> dict metric -> (runs,) array
    x0 : (runs, 13) array
        The initial states drawn (shared by all controllers).
    t_final : float
        Horizon (s).
    simulator : {"sampled", "continuous"}
        Which simulator ran (see the module notes).
    thrust_limits : (0, T_max) or None
        The scenario's thrust clamp (:attr:`~mrpquad_ctrl.scenarios.Scenario.thrust_limits`).
    plant : str
        The scenario's plant (``"rigid"`` or ``"realistic:<vehicle>"``).
    mixer_priority : {"thrust", "attitude"} or None
        The realistic plant's mixer priority (None: the rigid body, which has no rotors).
    """

    scenario: str
    seed: int
    runs: int
    controllers: list[str]
    metrics: dict[str, dict[str, np.ndarray]]
    x0: np.ndarray
    t_final: float
    simulator: str = "sampled"
    thrust_limits: tuple[float, float] | None = None
    plant: str = "rigid"
    mixer_priority: str | None = None

    def success_rate(self, controller: str) -> float:
        """Fraction of successful runs (see :mod:`.metrics`).

        Parameters
        ----------
        controller : str
            A controller of the campaign.

        Returns
        -------
        float
        """
        return float(np.mean(self.metrics[controller]["success"]))


def _one_run_channels(res, params, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The batch log channels (1, len(rows)) of rows ``rows`` of a one-run
    :class:`~mrpquad_ctrl.simulate.SimResult`."""
    from .batch import log_rows

    out = np.empty((rows.size, len(LOG_CHANNELS)))
    log_rows(np.ascontiguousarray(res.x[rows]), np.ascontiguousarray(res.law[rows]),
             float(params.M_p), np.ascontiguousarray(res.j[rows], dtype=float), out)
    return {c: out[None, :, i] for i, c in enumerate(LOG_CHANNELS)}


def _grid_rows(t: np.ndarray, dt: float, K: int) -> np.ndarray:
    """Indices of the rows of a run's log on the grid ``k dt``, k = 0 .. K-1 (a prefix:
    up to the first grid time the run did not reach). Where a jump logs two rows at one
    grid time, the post-jump row is taken."""
    k = np.rint(np.asarray(t) / dt).astype(np.int64)
    on = (np.abs(t - k * dt) <= 1e-6 * dt) & (k >= 0) & (k < K)
    rows = np.full(K, -1, dtype=np.int64)
    np.maximum.at(rows, k[on], np.flatnonzero(on))  # of two rows at one time, the later
    missing = np.flatnonzero(rows < 0)
    return rows[:missing[0]] if missing.size else rows


def _runs_metrics(results, params, t_final: float, dt: float) -> dict[str, np.ndarray]:
    """:func:`run_metrics` of one-run :class:`~mrpquad_ctrl.simulate.SimResult` s on the
    ``dt`` grid (NaN after a run stopped)."""
    K = round(t_final / dt) + 1
    cols: dict[str, list] = {}
    for res in results:
        rows = _grid_rows(res.t, dt, K)
        ch = _one_run_channels(res, params, rows)
        for c, v in ch.items():
            pad = np.full((1, K), np.nan)
            pad[0, :rows.size] = v[0]
            ch[c] = pad
        m = run_metrics(np.arange(K) * dt, ch, np.array([res.completed]),
                        np.array([len(res.jumps)]))
        for k, v in m.items():
            cols.setdefault(k, []).append(v[0])
    return {k: np.array(v) for k, v in cols.items()}


def _run_realistic(sc: Scenario, controller: str, X0: np.ndarray, keys: np.ndarray,
                   t_final: float, dt: float, substeps: int, log_every: int
                   ) -> dict[str, np.ndarray]:
    """Runs of a scenario on a realistic plant: the compiled batch with that plant (each run
    equal to :func:`~mrpquad_ctrl.simulate_sampled` on it), rotors starting at hover speed."""
    from mrpquad_models.realistic import realistic_initial_state

    rp = sc.rotorcraft_params
    X = np.array([realistic_initial_state(x0, rp) for x0 in X0])
    res = simulate_batch(X, sc.trajectory, t_final=t_final, params=sc.params, dt=dt,
                         substeps=substeps, controller=controller, log_every=log_every,
                         h0=sc.mrp_set, plant=rp, noise_std=sc.noise_std, noise_keys=keys)
    return batch_metrics(res)


def check_continuous(sc: Scenario, controller: str) -> None:
    """Raise ParameterError if ``controller`` on ``sc`` has no continuous campaign (see the
    module notes).

    Parameters
    ----------
    sc : Scenario
        The scenario.
    controller : str
        A controller name.

    Raises
    ------
    ParameterError
        With the reason and what to use instead.
    """
    if controller != "mrp_hybrid":
        why = ("memoryless switching (delta = 0) is Zeno in continuous time"
               if controller == "mrp_memoryless" else
               "only mrp_hybrid has a continuous hybrid simulator")
        raise ParameterError(f"--simulator continuous runs mrp_hybrid only, not {controller!r}"
                             f" ({why}); use --simulator sampled for it")
    if sc.vehicle is not None or sc.noise_std is not None:
        what = f"plant {sc.plant}" if sc.vehicle is not None else "measurement noise"
        raise ParameterError(f"scenario {sc.name!r} ({what}) is a sampled-data scenario; "
                             f"--simulator continuous needs the rigid-body plant and exact "
                             f"measurements")


def _run_continuous(sc: Scenario, X0: np.ndarray, t_final: float, dt: float
                    ) -> dict[str, np.ndarray]:
    """Runs of ``mrp_hybrid`` by :func:`~mrpquad_ctrl.simulate_hybrid`, one each."""
    from ..iosys import closed_loop_iosys
    from ..simulate import simulate_hybrid

    cl = closed_loop_iosys(sc.trajectory, sc.params)
    results = [simulate_hybrid(cl, x0, t_final, h0=sc.mrp_set, log_dt=dt) for x0 in X0]
    m = _runs_metrics(results, sc.params, t_final, dt)
    if sc.thrust_limits is not None:  # the continuous loop has no clamp: it must not bind
        lo, hi = sc.thrust_limits
        bad = np.flatnonzero((m["thrust_min"] < lo) | (m["thrust_max"] > hi))
        if bad.size:
            raise ParameterError(
                f"scenario {sc.name!r} clamps the thrust to [{lo:g}, {hi:g}] N, which the "
                f"continuous simulator does not model, and {bad.size} run(s) commanded thrust "
                f"outside it (e.g. [{m['thrust_min'][bad[0]]:.4g}, "
                f"{m['thrust_max'][bad[0]]:.4g}] N); use --simulator sampled")
    return m


def run_chunk(scenario: Scenario, controller: str, X0: np.ndarray, keys: np.ndarray,
              t_final: float, dt: float = 0.01, substeps: int = 10, log_every: int = 1,
              simulator: str = "sampled") -> dict[str, np.ndarray]:
    """Metrics of the runs ``X0`` (with noise keys ``keys``) of a library scenario under one
    controller: the unit of work of both backends (a Dask task).

    Parameters
    ----------
    scenario : Scenario
        The scenario, resolved once by the campaign (:func:`~mrpquad_ctrl.scenarios.get_scenario`)
        and passed to every chunk as it is (pickled to a Dask worker or a worker process).
    controller : str
        Controller name.
    X0 : (N, 13) array
        Initial states.
    keys : (N,) uint64 array
        Measurement-noise keys.
    t_final, dt, substeps, log_every
        As :func:`run_campaign`.
    simulator : {"sampled", "continuous"}
        See the module notes.

    Returns
    -------
    dict of (N,) arrays
        The metrics (:data:`~mrpquad_ctrl.campaigns.metrics.METRIC_NAMES`).
    """
    sc = scenario
    if not isinstance(sc, Scenario):
        raise ParameterError(f"run_chunk needs a resolved Scenario, got {scenario!r}")
    get_controller(controller)
    if simulator == "continuous":
        check_continuous(sc, controller)
        return _run_continuous(sc, X0, t_final, dt)
    if sc.vehicle is not None:
        return _run_realistic(sc, controller, X0, keys, t_final, dt, substeps, log_every)
    res = simulate_batch(X0, sc.trajectory, t_final=t_final, params=sc.params, dt=dt,
                         substeps=substeps, controller=controller, log_every=log_every,
                         h0=sc.mrp_set, noise_std=sc.noise_std, noise_keys=keys,
                         thrust_limits=sc.thrust_limits)
    return batch_metrics(res)


def _worker_init() -> None:
    """Initializer of a campaign worker process: numba on one thread (the workers are the
    parallelism)."""
    import numba

    numba.set_num_threads(1)


def _process_pool(workers: int):
    """A process pool of ``workers`` campaign workers (fork where the platform has it: the
    children inherit the loaded kernels; numba's workqueue layer is fork-safe)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)


def _chunks(runs: int, size: int) -> list[slice]:
    return [slice(a, min(a + size, runs)) for a in range(0, runs, size)]


def run_campaign(scenario: str | Scenario, controllers, runs: int, seed: int = 0, *,
                 backend: str = "local", scheduler=None, chunk_size: int | None = None,
                 t_final: float | None = None, dt: float = 0.01, substeps: int = 10,
                 log_every: int = 1, simulator: str = "sampled",
                 progress: Callable[[int], None] | None = None,
                 workers: int | None = None) -> CampaignResult:
    """Run ``runs`` seeded runs of a library scenario under each controller.

    Parameters
    ----------
    scenario : str or Scenario
        A :func:`~mrpquad_ctrl.scenarios.scenario_names` entry, or a scenario resolved by
        :func:`~mrpquad_ctrl.scenarios.get_scenario` (e.g. from a library file of one's own).
        It is resolved once here; every chunk receives the same :class:`Scenario`.
    controllers : sequence of str
        :data:`~mrpquad_ctrl.campaigns.batch.CONTROLLERS` names.
    runs : int
        Runs per controller (the same initial states for every controller).
    seed : int
        ``SeedSequence(seed).spawn(runs)``: one child per run.
    backend : {"local", "dask"}
        ``"dask"`` needs ``scheduler``.
    scheduler : str or dask.distributed.Client, optional
        The Dask scheduler: an address such as ``"tcp://host:8786"`` or a client.
    chunk_size : int, optional
        Runs per task (default :data:`DEFAULT_CHUNK`); the results do not depend on it.
    t_final : float, optional
        Horizon (s); default the scenario's.
    dt, substeps, log_every
        As :func:`~mrpquad_ctrl.campaigns.batch.simulate_batch` (``dt``: also the metrics
        grid of a continuous campaign).
    simulator : {"sampled", "continuous"}
        See the module notes; ``"continuous"`` runs ``mrp_hybrid`` only.
    progress : callable, optional
        Called with the number of runs finished so far (all controllers), e.g. a tqdm bar.
    workers : int, optional
        Worker processes of a local continuous campaign (default: one per core; 1 runs the
        chunks in this process). The results do not depend on it. A sampled campaign is one
        compiled parallel batch per chunk and ignores it.

    Returns
    -------
    CampaignResult
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ParameterError(f"runs must be an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be an integer >= 0, got {seed!r}")
    controllers = list(controllers)
    if not controllers:
        raise ParameterError("give at least one controller")
    if simulator not in SIMULATORS:
        raise ParameterError(f"simulator must be one of {SIMULATORS}, got {simulator!r}")
    continuous = simulator == "continuous"
    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    for c in controllers:
        get_controller(c)
        if continuous:
            check_continuous(sc, c)
    tf = sc.t_final if t_final is None else float(t_final)
    X0, keys = draw_initial_states(sc, np.random.SeedSequence(int(seed)).spawn(int(runs)))
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
    if chunk_size is None and continuous:  # about four chunks per worker, for the balance
        chunk_size = max(1, min(DEFAULT_CHUNK_CONTINUOUS, -(-int(runs) // (4 * int(workers)))))
    parts = _chunks(int(runs), chunk_size or DEFAULT_CHUNK)
    tasks = [(c, s) for c in controllers for s in parts]
    done = [0]

    def tick(s: slice) -> None:
        done[0] += s.stop - s.start
        if progress is not None:
            progress(done[0])

    results: dict[tuple[str, int], dict] = {}
    if backend == "local" and continuous and workers > 1 and len(tasks) > 1:
        from concurrent.futures import as_completed

        pool = _process_pool(min(int(workers), len(tasks)))
        try:
            futs = {pool.submit(run_chunk, sc, c, X0[s], keys[s], tf, dt, substeps,
                                log_every, simulator): (c, s) for c, s in tasks}
            for fut in as_completed(futs):
                c, s = futs[fut]
                results[c, s.start] = fut.result()
                tick(s)
        finally:  # on an error or Ctrl-C, queued chunks are dropped (running ones finish)
            pool.shutdown(wait=True, cancel_futures=True)
    elif backend == "local":
        for c, s in tasks:
            results[c, s.start] = run_chunk(sc, c, X0[s], keys[s], tf, dt, substeps,
                                            log_every, simulator)
            tick(s)
    elif backend == "dask":
        if scheduler is None:
            raise ParameterError("backend 'dask' needs a scheduler address or Client")
        from dask.distributed import Client, as_completed

        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            futs = {client.submit(run_chunk, sc, c, X0[s], keys[s], tf, dt, substeps,
                                  log_every, simulator, pure=False): (c, s) for c, s in tasks}
            for fut in as_completed(futs):
                c, s = futs[fut]
                results[c, s.start] = fut.result()
                tick(s)
        finally:
            if client is not scheduler:
                client.close()
    else:
        raise ParameterError(f"backend must be 'local' or 'dask', got {backend!r}")
    metrics = {c: {k: np.concatenate([results[c, s.start][k] for s in parts])
                   for k in METRIC_NAMES} for c in controllers}
    prio = None if sc.vehicle is None else sc.rotorcraft_params.mixer_priority
    return CampaignResult(sc.name, int(seed), int(runs), controllers, metrics, X0, tf,
                          simulator, sc.thrust_limits, sc.plant, prio)


def _q(v: np.ndarray) -> dict[str, float | int | None]:
    n = int(np.isfinite(v).sum())
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {**{f"q{round(q * 100):02d}": None for q in QUANTILES}, "min": None,
                "max": None, "n": 0}
    return {**{f"q{round(q * 100):02d}": float(x)
               for q, x in zip(QUANTILES, np.quantile(v, QUANTILES))},
            "min": float(v.min()), "max": float(v.max()), "n": n}


def summarize(res: CampaignResult) -> dict:
    """``summary.json``'s content: per controller the runs, success rate and metric quantiles
    (NaN-free: a metric without finite values gives ``null``).

    Parameters
    ----------
    res : CampaignResult
        The campaign.

    Returns
    -------
    dict
    """
    out = {"mrpquad_version": __version__, "scenario": res.scenario, "seed": res.seed,
           "runs": res.runs, "t_final": res.t_final, "simulator": res.simulator,
           "success_definition": "reached t_final, final |p~| < 5 cm and attitude error "
                                 "< 5 deg (mrpquad_ctrl.campaigns.metrics)",
           "quantiles_over": "the runs where the metric has a value (n; e.g. settle_time: "
                             "the runs that settled); min/max: the extremes",
           "plant": res.plant, "mixer_priority": res.mixer_priority,
           "thrust_limits": (None if res.thrust_limits is None
                             else list(res.thrust_limits)),
           "controllers": {}}
    for c in res.controllers:
        m = res.metrics[c]
        out["controllers"][c] = {
            "runs": res.runs,
            "success_rate": float(np.mean(m["success"])),
            "completed_rate": float(np.mean(m["completed"])),
            "metrics": {k: {"unit": u, **_q(m[k])} for k, u in METRIC_NAMES.items()
                        if k not in ("success", "completed")},
        }
    return out


def _columns(res: CampaignResult) -> dict[str, np.ndarray]:
    """The per-run table: ``controller``, ``run`` and every metric of :data:`METRIC_NAMES`."""
    cols = {"controller": np.repeat(np.array(res.controllers, dtype=object), res.runs),
            "run": np.tile(np.arange(res.runs), len(res.controllers))}
    for k in METRIC_NAMES:
        cols[k] = np.concatenate([res.metrics[c][k] for c in res.controllers])
    return cols


def _write_csv(cols: dict[str, np.ndarray], path: Path) -> None:
    """``runs.csv`` with the standard library (no optional dependency): repr-exact floats,
    booleans as true/false, NaN/inf as ``nan``/``inf``."""
    import csv

    def cell(v):
        if isinstance(v, (bool, np.bool_)):
            return "true" if v else "false"
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        return v if isinstance(v, str) else int(v)

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(cols))
        for row in zip(*cols.values()):
            w.writerow([cell(v) for v in row])


#: The note printed when the optional Parquet writer is missing.
PARQUET_SKIPPED = ("runs.parquet not written: the Parquet writer pyarrow is not installed "
                   "(pip install 'mrpquad[campaigns]'); runs.csv has the same table")


def _write_parquet(cols: dict[str, np.ndarray], path: Path) -> bool:
    """``runs.parquet`` if pyarrow is importable; False (nothing written) if it is not."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    arrays = {k: pa.array(list(v) if v.dtype == object else v) for k, v in cols.items()}
    pq.write_table(pa.table(arrays), path)
    return True


def _plots(res: CampaignResult, folder: Path) -> list[Path]:
    from ..plots import LINESTYLES, PALETTE, new_figure, save_figure

    paths = []
    names = res.controllers
    fig = new_figure(1.2 + 1.1 * len(names), 3.2)
    ax = fig.add_subplot()
    rates = [100.0 * res.success_rate(c) for c in names]
    bars = ax.bar(range(len(names)), rates, color=[PALETTE[i % len(PALETTE)]
                                                   for i in range(len(names))])
    for b, h in zip(bars, [r"//", r"\\", "..", "xx", "--", "++"]):
        b.set_hatch(h)
    ax.set_xticks(range(len(names)), names)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.set_title(f"{res.scenario}: {res.runs} runs, seed {res.seed}")
    paths.append(save_figure(fig, folder / "success_rate.png"))
    for key, label, fname in (("settle_time", "settling time, 5 cm (s)", "settling_time.png"),
                              ("rotation_travelled", "rotation travelled ∫|ω̃|dt (rad)",
                               "rotation_travelled.png")):
        fig = new_figure(5.0, 3.2)
        ax = fig.add_subplot()
        for i, c in enumerate(names):
            v = np.sort(res.metrics[c][key][np.isfinite(res.metrics[c][key])])
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / res.runs * 100.0, where="post",
                        color=PALETTE[i % len(PALETTE)], ls=LINESTYLES[i % len(LINESTYLES)],
                        lw=1.6, label=c)
        if key == "rotation_travelled":
            ax.axvline(math.pi, color="black", ls=":", lw=1.0, label="π rad")
        ax.set_xlabel(label)
        ax.set_ylabel("runs below (%)")
        ax.set_ylim(0, 100)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="lower right")
        if not any(np.isfinite(res.metrics[c][key]).any() for c in names):
            ax.text(0.5, 0.5, "no run has a value", transform=ax.transAxes, ha="center")
        ax.grid(alpha=0.3)
        paths.append(save_figure(fig, folder / fname))
    return paths


def write_outputs(res: CampaignResult, folder: Path) -> dict:
    """Write ``runs.csv``, ``runs.parquet`` (if pyarrow is installed), ``summary.json`` and
    the figures into ``folder`` (which must exist).

    Parameters
    ----------
    res : CampaignResult
        The campaign.
    folder : Path
        Existing output folder.

    Returns
    -------
    dict
        The summary (:func:`summarize`); its ``notes`` list says what was not written and
        why (the Parquet file without pyarrow).
    """
    cols = _columns(res)
    _write_csv(cols, folder / "runs.csv")
    notes = [] if _write_parquet(cols, folder / "runs.parquet") else [PARQUET_SKIPPED]
    summary = summarize(res)
    summary["notes"] = notes
    (folder / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False)
                                         + "\n")
    _plots(res, folder)
    return summary

