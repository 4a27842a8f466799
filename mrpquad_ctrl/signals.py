"""Signal names and vector layouts shared by every adapter (the public contract).

The control law works on three flat float vectors:

``x`` (13) -- measured vehicle state, eq (6):
    ``p[0..2]`` position (m, inertial frame, z up), ``v[0..2]`` velocity (m/s, inertial),
    ``q[0..3]`` unit quaternion body -> inertial (Hamilton, scalar first, the order of
    ``scipy.spatial.transform.Rotation.as_quat(scalar_first=True)``), ``w[0..2]`` angular
    velocity (rad/s, body frame).

``r`` (25) -- one sample of the reference r(t), eq (7), extended to snap:
    ``pd`` (m), ``vd`` (m/s), ``ad`` (m/s^2), ``jd`` (jerk, m/s^3), ``sd`` (snap, m/s^4),
    ``qr[0..3]`` reference attitude R_r (same quaternion convention), ``wr[0..2]`` its body
    angular velocity (R_r' = R_r [wr]x, rad/s) and ``dwr[0..2]`` its derivative (rad/s^2).

``u`` (4) -- actuator command: ``T`` (N), ``tau[0..2]`` (N m, body frame).
"""

from __future__ import annotations


def vector_names(name: str, n: int) -> list[str]:
    """Return python-control style element names ``name[0] .. name[n-1]``.

    Parameters
    ----------
    name : str
        Signal name.
    n : int
        Its size.

    Returns
    -------
    list of str
        ``name[0]`` .. ``name[n-1]``.
    """
    return [f"{name}[{i}]" for i in range(n)]


#: Measured state blocks in order, with their sizes.
STATE_BLOCKS: tuple[tuple[str, int], ...] = (("p", 3), ("v", 3), ("q", 4), ("w", 3))
#: Reference blocks in order, with their sizes.
REF_BLOCKS: tuple[tuple[str, int], ...] = (
    ("pd", 3), ("vd", 3), ("ad", 3), ("jd", 3), ("sd", 3), ("qr", 4), ("wr", 3), ("dwr", 3),
)

STATE_NAMES: list[str] = [s for b, n in STATE_BLOCKS for s in vector_names(b, n)]
REF_NAMES: list[str] = [s for b, n in REF_BLOCKS for s in vector_names(b, n)]
INPUT_NAMES: list[str] = ["T", *vector_names("tau", 3)]

N_STATE = len(STATE_NAMES)  # 13
N_REF = len(REF_NAMES)  # 25


def _slices(blocks: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    out, k = {}, 0
    for name, n in blocks:
        out[name] = slice(k, k + n)
        k += n
    return out


#: ``STATE_SLICE["q"]`` -> slice(6, 10), etc.
STATE_SLICE: dict[str, slice] = _slices(STATE_BLOCKS)
#: ``REF_SLICE["qr"]`` -> slice(15, 19), etc.
REF_SLICE: dict[str, slice] = _slices(REF_BLOCKS)
