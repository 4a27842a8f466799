"""The result of a co-simulation (:class:`CosimResult`) and the writer of its output files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..hybrid import check_jump
from ..law import N_LAW_OUT, control_law_batch
from ..params import ControllerParams
from ..signals import STATE_SLICE
from ..simulate import JumpEvent, SimResult


@dataclass
class CosimResult(SimResult):
    """A co-simulated run (a :class:`SimResult` with ``kind="sampled"``) plus FMU data.

    The attributes below come in addition to those of :class:`SimResult`.

    Attributes
    ----------
    fmu_u : (N, 4) array
        ``T, tau`` as output by the controller FMU at each row (for ``gauss-seidel`` the
        command held over ``[t_k, t_k + dt)``).
    fmu_diag : (N, 3) array
        The FMU's ``p_err_norm, theta_err_norm, V2``.
    u_applied : (N, 4) array
        The command the plant held over ``[t_k, t_k + dt)``: ``fmu_u[k]`` for
        ``gauss-seidel``, ``fmu_u[k - 1]`` for ``jacobi`` (row 0: the controller's
        initialization output); the last row is NaN (no step after ``t_final``).
    order, reference_mode : str
    log : list of (instance, status, category, message)
        Messages the FMUs logged.
    wall_time : float
        Seconds spent in the stepping loop (excluding set-up and post-processing).
    """

    fmu_u: np.ndarray | None = None
    fmu_diag: np.ndarray | None = None
    u_applied: np.ndarray | None = None
    order: str = "gauss-seidel"
    reference_mode: str = "external"
    log: list = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def law_mismatch(self) -> float:
        """max |fmu_u - law(x_k, r_k, h_k)[T, tau]| over the rows (the host's recomputation
        of the FMU's command; 0 up to rounding)."""
        return float(np.max(np.abs(self.fmu_u - self.law[:, 0:4]))) if self.t.size else 0.0




def make_result(ts, X, U, I, UA, R, prm, termination, dt, order, reference, log,
            wall) -> CosimResult:
    """Assemble a :class:`CosimResult` (law diagnostics and jump events recomputed here).

    Parameters
    ----------
    ts : (N,) ndarray
        Communication times (s).
    X : (N, 13) ndarray
        Plant states.
    U : (N, 4) ndarray
        The controller FMU's commands.
    I : (N, 2) ndarray
        Its integer outputs (MRP set, jump count).
    UA : (N, 4) ndarray
        The command the plant held.
    R : (N, 25) ndarray
        Reference samples.
    prm : ControllerParams
        The controller's parameters.
    termination : str
        How the run ended.
    dt : float
        Communication step (s).
    order : str
        Exchange order.
    reference : str
        Reference mode (external / internal).
    log : list
        The FMUs' log messages.
    wall : float
        Wall time of the stepping loop (s).

    Returns
    -------
    CosimResult
    """
    H = I[:, 0].astype(float)
    nj = I[:, 1].astype(int)
    if ts.size:
        law = control_law_batch(X, R, H, prm)
    else:
        law = np.empty((0, N_LAW_OUT))
    P = prm.as_array()
    jumps = []
    prev = 0
    for k in range(ts.size):
        if nj[k] > prev:
            hb = -int(H[k])
            chk = check_jump(X[k], R[k], hb, P, prm.delta, prm.jump_rule, located=True)
            jumps.append(JumpEvent(t=float(ts[k]), j=int(nj[k]), h_before=hb, h_after=int(H[k]),
                                   theta_norm=chk.theta_norm, V2_before=chk.V2_before,
                                   V2_after=chk.V2_after, V2_mrp_before=chk.V2_mrp_before,
                                   V2_mrp_after=chk.V2_mrp_after))
        prev = nj[k]
    return CosimResult("sampled", ts, nj, X, H, R, law, jumps, termination, dt,
                       fmu_u=U[:, 0:4].copy(), fmu_diag=U[:, 4:7].copy(), u_applied=UA,
                       order=order, reference_mode=reference, log=log, wall_time=wall)



CSV_HEADER = ("t,j,h,p_x,p_y,p_z,pd_x,pd_y,pd_z,theta_err_norm,T,tau_x,tau_y,tau_z,"
              "v_x,v_y,v_z,q_0,q_1,q_2,q_3,w_x,w_y,w_z,p_err_norm,V2")

#: Files :func:`write_cosim_outputs` writes (those of ``mrpquad simulate``).
OUTPUT_FILES = ("trajectory.csv", "fig1.png", "fig2.png", "fig3.png", "metrics.json")


def write_cosim_outputs(res: CosimResult, out, params: ControllerParams | None = None,
                        info: dict | None = None) -> list[Path]:
    """Write ``trajectory.csv``, ``fig1-3.png`` and ``metrics.json`` into folder ``out``.

    Parameters
    ----------
    res : CosimResult
    out : str or Path
        Output folder (created).
    params : ControllerParams, optional
        For the saturation levels in the figures and metrics (default: the paper's).
    info : dict, optional
        Extra entries of the report's ``cosim`` block (FMU paths, scenario, host, ...).

    Returns
    -------
    list of Path
        The files written, in the order of :data:`OUTPUT_FILES`.

    Notes
    -----
    The first 14 CSV columns are those of ``mrpquad simulate``'s ``trajectory.csv`` with
    ``T, tau`` as output by the controller FMU; then the plant outputs ``v, q, w`` and the
    diagnostics ``p_err_norm, V2``. ``metrics.json`` has ``cosim`` (run data: order, step,
    timing, termination, ...) and ``sampled`` (:func:`~mrpquad_ctrl.metrics.tracking_metrics`,
    the block ``mrpquad simulate`` reports for its sampled-data run).
    """
    from .. import __version__
    from ..metrics import tracking_metrics
    from ..plots import fig1_path, fig2_errors, fig3_saturation

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params or ControllerParams()
    S = STATE_SLICE
    cols = np.column_stack([
        res.t, res.j, res.h, res.x[:, S["p"]], res.ref[:, 0:3],
        np.linalg.norm(res.diag("theta_err"), axis=1), res.fmu_u, res.x[:, S["v"]],
        res.x[:, S["q"]], res.x[:, S["w"]], np.linalg.norm(res.diag("p_err"), axis=1),
        res.diag("V2")])
    paths = [out / name for name in OUTPUT_FILES]
    np.savetxt(paths[0], cols, delimiter=",", header=CSV_HEADER, comments="", fmt="%.17g")
    fig1_path(res, paths[1])
    fig2_errors(res, paths[2], params=prm)
    fig3_saturation(res, paths[3], params=prm)
    steps = int(max(res.t.size - 1, 0))
    sim_t = steps * (res.dt or 0.0)
    report = {
        "mrpquad_version": __version__,
        "cosim": {**(info or {}), "order": res.order, "reference": res.reference_mode,
                  "dt": res.dt, "steps": steps, "t_end": float(res.t[-1]) if steps else 0.0,
                  "termination": res.termination, "n_jumps": len(res.jumps),
                  "wall_time_s": res.wall_time,
                  "us_per_step": 1e6 * res.wall_time / steps if steps else None,
                  "real_time_factor": (sim_t / res.wall_time if res.wall_time > 0 else None),
                  "law_mismatch": res.law_mismatch},
        "sampled": tracking_metrics(res, params=prm),
    }
    paths[4].write_text(json.dumps(report, indent=2, ensure_ascii=False, allow_nan=False)
                        + "\n", encoding="utf-8")
    return paths
