"""Frozen-time loop margins along a reference.

At a sample ``k`` of an :class:`~.along.AlongLinearization` the sampled loop's Jacobians
``A_k, B_k, C_k, K_k`` (and the controller-state ones) are frozen into a discrete
:class:`~.loops.LoopModel`, whose loops are broken at each plant input ``T, tau[0..2]`` and
judged by :func:`~.margins.loop_margins` -- the same margins as the hover analysis, which a
frozen model at hover reproduces. Frozen-time margins are a guide, not a guarantee, for a
time-varying loop: they say where along the reference the loop is thinnest; stability of a
periodic orbit is decided by its Floquet multipliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .along import AlongLinearization
from .common import INPUT_CHANNELS, jsonable
from .loops import LoopModel, input_loop
from .margins import loop_margins

__all__ = ["MarginsAlong", "frozen_loop_model", "frozen_model", "margins_along"]


def frozen_loop_model(lin: AlongLinearization, k: int) -> LoopModel:
    """The discrete loop model of sample ``k`` with its Jacobians frozen.

    Parameters
    ----------
    lin : AlongLinearization
        The linearization along the reference.
    k : int
        Sample index, ``0 <= k < len(lin.t)``.

    Returns
    -------
    LoopModel
        ``dt = lin.dt``; plant ``A_k, B_k, C_k``, gain ``K_k``, controller states
        ``Ka_k, Kb_k, Kc_k``.
    """
    n_extra = lin.n_plant - 12
    jac = (lin.A, lin.B, lin.C, lin.K, lin.Kc, lin.Ka, lin.Kb)
    return frozen_model(jac, k, lin.dt, tuple(lin.states[12:12 + n_extra]), lin.z_index,
                        float(lin.params.tau_c))


def frozen_model(jac: tuple, k: int, dt: float, extra_states: tuple[str, ...] = (),
                 z_index: tuple[int, ...] = (), tau_c: float = 0.0) -> LoopModel:
    """A discrete :class:`~.loops.LoopModel` from sample ``k`` of per-sample Jacobians.

    Parameters
    ----------
    jac : tuple
        ``A, B, C, K, Kc, Ka, Kb`` (:meth:`~.along_map.SampledMap.jacobians`).
    k : int
        Sample index.
    dt : float
        Sample period (s).
    extra_states : tuple of str
        Names of the plant's further coordinates.
    z_index : tuple of int
        Active controller states.
    tau_c : float
        The law's lag-compensation time constant (s).

    Returns
    -------
    LoopModel
    """
    A, B, C, K, Kc, Ka, Kb = jac
    return LoopModel(A=A[k], B=B[k], C=C[k], K=K[k], dt=dt, extra_states=tuple(extra_states),
                     Ka=Ka[k], Kb=Kb[k], Kc=Kc[k], z_index=tuple(z_index), tau_c=float(tau_c))


@dataclass(frozen=True)
class MarginsAlong:
    """Frozen-time margins of the plant-input loops at samples along the reference.

    Attributes
    ----------
    t : (M,) ndarray
        Times of the evaluated samples (s).
    disk_gm_db, disk_pm_deg, delay_margin_samples : dict of str -> (M,) ndarray
        Per plant-input channel: balanced disk gain margin (dB), disk phase margin (deg),
        delay margin (samples of ``dt``); NaN where the frozen closed loop is unstable.
    frozen_radius : (M,) ndarray
        Spectral radius of the frozen closed-loop transition ``Phi_k`` (< 1: the frozen
        loop is stable).
    thinnest : dict
        ``t``, ``channel`` and ``disk_gm_db`` of the smallest disk gain margin over all
        channels and samples (NaN margin if some frozen loop is unstable: then ``t`` is the
        first such sample).
    dt : float
    """

    t: np.ndarray
    disk_gm_db: dict
    disk_pm_deg: dict
    delay_margin_samples: dict
    frozen_radius: np.ndarray
    thinnest: dict
    dt: float

    def to_dict(self) -> dict:
        """JSON-ready form.

        Returns
        -------
        dict
        """
        return jsonable({"t": self.t, "disk_gm_db": self.disk_gm_db,
                         "disk_pm_deg": self.disk_pm_deg,
                         "delay_margin_samples": self.delay_margin_samples,
                         "frozen_radius": self.frozen_radius, "thinnest": self.thinnest,
                         "dt": self.dt})


def margins_along(lin: AlongLinearization, points: int = 50) -> MarginsAlong:
    """Frozen-time disk and delay margins of the plant-input loops along the reference.

    Parameters
    ----------
    lin : AlongLinearization
        From :func:`~.along.linearize_along`.
    points : int
        Number of samples evaluated, spread evenly over the run (at most every sample).

    Returns
    -------
    MarginsAlong

    Raises
    ------
    ValueError
        ``points`` is not an integer >= 1.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 1:
        raise ValueError(f"points must be an integer >= 1, got {points!r}")
    n = lin.t.size
    ks = np.unique(np.linspace(0, n - 1, min(int(points), n)).round().astype(int))
    gm = {ch: np.full(ks.size, np.nan) for ch in INPUT_CHANNELS}
    pm = {ch: np.full(ks.size, np.nan) for ch in INPUT_CHANNELS}
    dm = {ch: np.full(ks.size, np.nan) for ch in INPUT_CHANNELS}
    rad = np.array([float(np.abs(np.linalg.eigvals(lin.Phi[k])).max()) for k in ks])
    for i, k in enumerate(ks):
        model = frozen_loop_model(lin, int(k))
        for ch in INPUT_CHANNELS:
            m = loop_margins(input_loop(model, ch), ch, "input")
            if m.closed_loop_stable:
                gm[ch][i] = m.disk_gm_db
                pm[ch][i] = m.disk_pm_deg
                dm[ch][i] = m.delay_margin_samples
    unstable = np.flatnonzero(rad >= 1.0)
    if unstable.size:
        thin = {"t": float(lin.t[ks[unstable[0]]]), "channel": None, "disk_gm_db": math.nan,
                "frozen_unstable": True}
    else:
        allgm = np.array([gm[ch] for ch in INPUT_CHANNELS])
        c, i = np.unravel_index(int(np.nanargmin(allgm)), allgm.shape)
        thin = {"t": float(lin.t[ks[i]]), "channel": INPUT_CHANNELS[c],
                "disk_gm_db": float(allgm[c, i]), "frozen_unstable": False}
    return MarginsAlong(t=lin.t[ks], disk_gm_db=gm, disk_pm_deg=pm, delay_margin_samples=dm,
                        frozen_radius=rad, thinnest=thin, dt=lin.dt)
