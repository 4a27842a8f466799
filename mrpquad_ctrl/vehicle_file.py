"""Write tuned gains into a vehicle TOML file, keeping everything else of the file as written.

:func:`with_tuned_gains` replaces the ``[controller]`` table of a vehicle file's text by the
given gains and the ``[tuning]`` table by the record of how they were produced (the command,
the fingerprint of the vehicle's physical data, :func:`mrpquad_ctrl.vehicles.fingerprint`).
Every other line -- the other tables, their comments -- is kept byte for byte, and the
previous ``[controller]`` lines are kept as comments under the new table, so nothing written
by hand is lost. The result is parsed again and compared with the input before it is
returned (the other tables must read back unchanged, the new gains exactly).

Imports :mod:`mrpquad_ctrl.vehicles` and :mod:`mrpquad_ctrl.errors` only.
"""

from __future__ import annotations

import math
import re
import tomllib

from .errors import ParameterError
from .vehicles import CONTROLLER_KEYS, Vehicle, _parse, fingerprint, tuned_for

__all__ = ["tuning_record", "with_tuned_gains"]

_HEADER = re.compile(r"^\[\s*([A-Za-z0-9_.\-]+)\s*\]\s*(#.*)?$")


def _value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float)):
        x = float(x)
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        if math.isnan(x):
            raise ParameterError("cannot write nan into a vehicle file")
        return repr(x)
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_value(a) for a in x) + "]"
    if isinstance(x, dict):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in x.items()) + " }"
    raise ParameterError(f"cannot write {x!r} into a vehicle file")


def tuning_record(vehicle: Vehicle, command: str, **result) -> dict:
    """The ``[tuning]`` table for gains tuned on a vehicle.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle the gains were tuned for.
    command : str
        The exact command line that produced them.
    **result
        Further keys of :data:`mrpquad_ctrl.vehicles.SCHEMA` ``["tuning"]`` (``grid``,
        ``meets_constraints``, ``score``, the margins, ``tool_version``, ``date``).

    Returns
    -------
    dict
        ``command``, ``fingerprint``, ``tuned_for`` and ``result``'s keys.
    """
    return {"command": command, "fingerprint": fingerprint(vehicle),
            "tuned_for": tuned_for(vehicle), **result}


def _sections(lines: list[str]) -> list[tuple[str | None, int, int]]:
    """(table name or None for the top, first line, end line) of each section."""
    heads = [(i, m.group(1)) for i, ln in enumerate(lines) if (m := _HEADER.match(ln))]
    out: list[tuple[str | None, int, int]] = [(None, 0, heads[0][0] if heads else len(lines))]
    for k, (i, name) in enumerate(heads):
        out.append((name, i, heads[k + 1][0] if k + 1 < len(heads) else len(lines)))
    return out


def with_tuned_gains(text: str, gains: dict, record: dict, source: str = "<vehicle>") -> str:
    """The vehicle file ``text`` with ``[controller]`` = ``gains`` and ``[tuning]`` = ``record``.

    Parameters
    ----------
    text : str
        The vehicle file's TOML text.
    gains : dict
        Gain name (:data:`~mrpquad_ctrl.vehicles.CONTROLLER_KEYS`) -> value.
    record : dict
        The ``[tuning]`` table (:func:`tuning_record`).
    source : str
        Name of the file in error messages.

    Returns
    -------
    str
        The new text; it parses (:func:`mrpquad_ctrl.vehicles.load_vehicle`'s checks) to the
        same vehicle with the new gains and record.

    Raises
    ------
    ParameterError
        An unknown gain name, a text that is not a valid vehicle file, or a result that does
        not read back as intended (nothing is written then).
    """
    bad = sorted(set(gains) - set(CONTROLLER_KEYS))
    if bad:
        raise ParameterError(f"unknown gains {bad}; allowed: {', '.join(CONTROLLER_KEYS)}")
    try:
        before = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source} is not valid TOML: {exc}") from None
    _parse(before, source)
    lines = text.splitlines()
    secs = _sections(lines)
    names = [s[0] for s in secs]
    for table in ("controller", "tuning"):
        if names.count(table) > 1:
            raise ParameterError(f"{source}: [{table}] appears more than once")
    old_ctl: list[str] = []
    kept: list[str] = []
    for name, a, b in secs:
        if name == "controller":
            old_ctl = lines[a + 1:b]
        elif name != "tuning":
            kept.extend(lines[a:b])
    while kept and not kept[-1].strip():
        kept.pop()
    ctl = ["[controller]",
           "# Written by `mrpquad tune` (the command and the vehicle data it was tuned for are",
           "# in [tuning] below). These gains are used only while the physical data above",
           "# match the fingerprint; otherwise the tuning rule's are, with a warning.",
           *(f"{k} = {_value(gains[k])}" for k in CONTROLLER_KEYS if k in gains)]
    prev = [ln for ln in old_ctl if ln.strip()]
    if prev:
        ctl += ["# Previous [controller] lines, kept as comments:",
                *(("# " + ln) if not ln.lstrip().startswith("#") else ("#" + ln)
                  for ln in prev)]
    tun = ["[tuning]", *(f"{k} = {_value(v)}" for k, v in record.items())]
    out = "\n".join([*kept, "", *ctl, "", *tun]) + "\n"
    after = tomllib.loads(out)
    for key in set(before) | set(after):
        if key in ("controller", "tuning"):
            continue
        if before.get(key) != after.get(key):
            raise ParameterError(f"{source}: rewriting [controller] would change {key!r}; "
                                 f"nothing written")
    if after.get("controller") != {k: float(v) for k, v in gains.items()}:
        raise ParameterError(f"{source}: the gains do not read back exactly; nothing written")
    _parse(after, source)
    return out
