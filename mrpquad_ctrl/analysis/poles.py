"""Closed-loop pole tables (continuous and sampled), classified by dynamics group."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .common import jsonable
from .loops import LoopModel
from .trim import to_coords

#: Pole groups (state coordinates of each), used by :func:`pole_table`.
POLE_GROUPS: dict[str, tuple[int, ...]] = {
    "translation_x": (0, 3), "translation_y": (1, 4), "translation_z": (2, 5),
    "roll_pitch": (6, 7, 9, 10), "yaw": (8, 11), "norm": (12,),
}
_GROUP_LABEL = {
    "translational": "translational saturated PD",
    "roll_pitch": "attitude backstepping, roll/pitch (MRP/rate)",
    "yaw": "attitude backstepping, yaw (MRP/rate)",
    "norm": "quaternion-norm mode (artifact of the 4-parameter attitude state)",
    "actuator": "actuator (rotor speed lag)",
}
#: Group labels of the baselines' poles where the MRP law's words do not fit.
_CONTROLLER_LABEL = {
    "lee_se3": {"translational": "translational PD (geometric SE(3))",
                "roll_pitch": "attitude roll/pitch (geometric SO(3) PD)",
                "yaw": "attitude yaw (geometric SO(3) PD)"},
}


def _label(group: str, controller: str = "mrp_hybrid") -> str:
    return _CONTROLLER_LABEL.get(controller, {}).get(group, _GROUP_LABEL[group])



@dataclass(frozen=True)
class Pole:
    """One closed-loop pole (continuous time, or the s-plane equivalent of a z-plane pole).

    ``group`` is one of ``translational``, ``roll_pitch``, ``yaw``, ``norm``; ``axis`` names
    the translation axis for translational poles. ``participation`` gives the share of each
    state group (participation factors, summing to 1; invariant to state scaling).

    Attributes
    ----------
    re, im : float
        Real and imaginary part (1/s).
    damping : float
        Damping ratio ``-re / wn``.
    wn : float
        Natural frequency ``|s|`` (rad/s).
    group : str
        Mode group (above).
    label : str
        Short description, e.g. ``"x translation"``.
    axis : str or None
        ``"x"``, ``"y"``, ``"z"`` for translational poles, else None.
    participation : dict
        State group -> participation factor.
    z : (float, float) or None
        The z-plane pole (real, imaginary) of a sampled loop, else None.
    """

    re: float
    im: float
    damping: float
    wn: float
    group: str
    label: str
    axis: str | None
    participation: dict
    z: tuple[float, float] | None = None

    @property
    def value(self) -> complex:
        return complex(self.re, self.im)

    def to_dict(self) -> dict:
        """JSON form.

        Returns
        -------
        dict
            The fields by name (strict-JSON values).
        """
        return jsonable(asdict(self))


def _participation(A: np.ndarray):
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)  # rows: left eigenvectors with W V = I
    P = np.abs(V * W.T)  # P[k, i] = |r_ki l_ik|
    P = P / P.sum(axis=0, keepdims=True)
    return lam, P


def _classify(pcol: np.ndarray, extra: float = 0.0) -> tuple[str, str | None, dict]:
    """Group of a pole from its participation ``pcol`` (13: minimal coordinates and ``n``)
    and the total participation ``extra`` of the plant's further (actuator) states."""
    share = {g: float(pcol[list(ix)].sum()) for g, ix in POLE_GROUPS.items()}
    trans = share["translation_x"] + share["translation_y"] + share["translation_z"]
    big = {"translational": trans, "roll_pitch": share["roll_pitch"], "yaw": share["yaw"],
           "norm": share["norm"]}
    if extra > 0.0:
        share["actuator"] = big["actuator"] = float(extra)
    group = max(big, key=big.get)
    axis = None
    if group == "translational":
        axis = max(("x", "y", "z"), key=lambda a: share[f"translation_{a}"])
    return group, axis, share


def _split_rows(P: np.ndarray, n_extra: int) -> tuple[np.ndarray, np.ndarray]:
    """Participation rows ``(p, v, theta, w, e, n, ...)`` -> 13 rows (minimal, ``n``; ``n``
    zero when absent) and the actuator share ``sum(e)`` per pole."""
    ne = int(n_extra)
    base = np.zeros((13, P.shape[1]))
    base[:12] = P[:12]
    if P.shape[0] == 13 + ne:
        base[12] = P[12 + ne]
    return base, P[12:12 + ne].sum(axis=0)


def pole_table(A: np.ndarray, q0, dt: float | None = None, n_extra: int = 0,
               controller: str = "mrp_hybrid") -> list[Pole]:
    """Poles of a closed-loop state matrix with damping, natural frequency and dynamics.

    Parameters
    ----------
    A : ndarray, shape (13 + n_extra, 13 + n_extra) or (12 + n_extra, 12 + n_extra)
        State matrix on the plant states ``p, v, q, w, e`` (e.g. ``ct.linearize``'s A) or on
        the minimal coordinates ``p, v, theta, w, e``. For ``dt`` given, a discrete-time
        matrix (z-plane), reported through ``s = ln(z) / dt``.
    q0 : array_like, shape (4,)
        Trim attitude (for the change to ``theta, n`` coordinates).
    dt : float, optional
        Sampling period of a discrete-time ``A``.
    n_extra : int
        Plant states ``e`` after ``p, v, q, w`` (e.g. 4 rotor speeds; group ``actuator``).
    controller : str
        Controller in the loop (``"mrp_hybrid"`` or ``"lee_se3"``): the labels name its
        dynamics.

    Returns
    -------
    list of Pole
        Sorted by decreasing real part (dominant first; conjugate pairs adjacent).

    Notes
    -----
    Each eigenvalue is assigned to the state group with the largest total participation
    factor ``|r_k l_k|`` (right times left eigenvector entries): translation x/y/z
    ``(p_i, v_i)``, roll/pitch ``(theta_0, theta_1, w_0, w_1)``, yaw ``(theta_2, w_2)``, norm
    ``n``, actuator ``e``. Participation factors do not depend on the units of the states.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    ne = int(n_extra)
    if n == 13 + ne:
        lam, P = _participation(to_coords(A, q0)[0])
    elif n == 12 + ne:
        lam, P = _participation(A)
    else:
        raise ValueError(f"A must be {13 + ne} x {13 + ne} or {12 + ne} x {12 + ne}, got "
                         f"{A.shape}")
    P, act = _split_rows(P, ne)
    poles = []
    for k in range(lam.size):
        z = None
        lk = complex(lam[k])
        if dt is not None:
            z = (lk.real, lk.imag)
            lk = complex(np.log(lk)) / dt if lk != 0 else complex(-np.inf, 0.0)
        wn = abs(lk)
        damping = -lk.real / wn if 0 < wn < math.inf else 1.0
        group, axis, share = _classify(P[:, k], float(act[k]))
        label = _label(group, controller) + (f" ({axis})" if axis else "")
        poles.append(Pole(re=lk.real, im=lk.imag, damping=damping, wn=wn, group=group,
                          label=label, axis=axis, participation=share, z=z))
    poles.sort(key=lambda p: (-p.re, -abs(p.im), -p.im))
    return poles




def discrete_pole_table(dmod: LoopModel, controller: str = "mrp_hybrid") -> list[Pole]:
    """Pole table of a discrete model (s = ln(z) / dt); delay states form their own group,
    the plant's further states (rotor speeds) the ``actuator`` group.

    Parameters
    ----------
    dmod : LoopModel
        The discrete (sampled) loop model.
    controller : str
        Labels as :func:`pole_table` for that controller.

    Returns
    -------
    list of Pole
    """
    A = dmod.A_cl
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    nm = dmod.n_minimal
    base, act = _split_rows(P, nm - 12)
    out = []
    for k in range(lam.size):
        tot = P[:, k].sum()
        z = complex(lam[k])
        s = complex(np.log(z)) / dmod.dt if z != 0 else complex(-np.inf, 0.0)
        wn = abs(s)
        group, axis, share = _classify(base[:, k] / tot, float(act[k] / tot))
        share["delay"] = float(P[nm:, k].sum() / tot)
        if share["delay"] > max(v for kk, v in share.items() if kk != "delay"):
            group, axis, label = "delay", None, "computational delay"
        else:
            label = _label(group, controller) + (f" ({axis})" if axis else "")
        out.append(Pole(re=s.real, im=s.imag, damping=-s.real / wn if math.isfinite(wn) and
                        wn > 0 else 1.0, wn=wn, group=group, label=label, axis=axis,
                        participation=share, z=(z.real, z.imag)))
    out.sort(key=lambda p: (-p.re, -abs(p.im), -p.im))
    return out


def pole_summary(poles: list[Pole], dt: float | None = None) -> str:
    """Words that fit the poles: unstable ones as unstable, the slowest *stable* mode apart.

    Parameters
    ----------
    poles : list of Pole
        A pole table (:func:`pole_table`, or :func:`discrete_pole_table` with ``dt``).
    dt : float, optional
        Sampling period of a discrete table (stability then means ``|z| < 1``).

    Returns
    -------
    str
        E.g. ``"17 closed-loop poles, all stable: slowest mode -0.7727 1/s (translational
        saturated PD (z)), least damped zeta = 0.028 at 19.82 rad/s (...)"`` or ``"17
        closed-loop poles, 2 UNSTABLE (growth rate 18.24 1/s, ...); slowest stable mode ..."``.
        Growth rates are ``Re s`` (``ln|z| / dt`` for a discrete pole); the quaternion-norm
        artifact is left out of "slowest" and "least damped".
    """

    def unstable(p: Pole) -> bool:
        return abs(complex(*p.z)) >= 1.0 if dt is not None and p.z is not None else p.re >= 0.0

    bad = [p for p in poles if unstable(p)]
    good = [p for p in poles if not unstable(p) and p.group != "norm"]
    word = "sampled closed-loop poles" if dt is not None else "closed-loop poles"
    parts = []
    if bad:
        worst = max(bad, key=lambda p: p.re)
        n_pairs = sum(1 for p in bad if p.im > 0.0)
        kind = ("an oscillating pair; " if n_pairs == 1 and len(bad) == 2 else
                f"{n_pairs} oscillating pairs; " if 2 * n_pairs == len(bad) else "")
        where = (f", |z| = {abs(complex(*worst.z)):.4f}" if dt is not None and worst.z
                 else "")
        osc = f" at {abs(worst.im):.4g} rad/s" if worst.im else ""
        head = (f"{len(poles)} {word}, {len(bad)} UNSTABLE ({kind}fastest growth rate "
                f"{worst.re:.4g} 1/s{osc}{where}, {worst.label})")
    else:
        head = f"{len(poles)} {word}, all stable"
    if good:
        slow = max(good, key=lambda p: p.re)
        parts.append(f"slowest stable mode {slow.re:.4g} 1/s ({slow.label})")
        osc = [p for p in good if p.im > 0.0]
        if osc:
            ld = min(osc, key=lambda p: p.damping)
            parts.append(f"least damped stable pair zeta = {ld.damping:.3f} at "
                         f"{ld.wn:.4g} rad/s ({ld.label})")
    return head + ("; " + ", ".join(parts) if parts else "")
