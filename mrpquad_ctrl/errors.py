"""Every exception class of mrpquad.

Input errors derive from :class:`MRPQuadError`, itself a ``ValueError`` so callers can catch
broadly; the ``mrpquad`` command line reports them as a one-line message with exit code 2.
:class:`CosimError` and :class:`FmuBuildError` are failures of an FMU or of the tool chain
(``RuntimeError``), not of the input.
"""

from __future__ import annotations

__all__ = [
    "AssumptionViolation",
    "AssumptionWarning",
    "CLIError",
    "CosimError",
    "CosimInputError",
    "FMUFileError",
    "FmuBuildError",
    "LinearizeInputError",
    "MRPQuadError",
    "MissingDependency",
    "OrbitError",
    "OutputError",
    "ParameterError",
    "ParameterTypeError",
    "ScenarioError",
    "StateError",
    "TrimError",
    "require_optional",
]


class MRPQuadError(ValueError):
    """Base class of every input error raised by mrpquad."""


class ParameterError(MRPQuadError):
    """A gain, saturation level or physical parameter is outside the paper's bounds."""


class ParameterTypeError(ParameterError, TypeError):
    """An argument of the wrong type (the message names the expected one); both a
    :class:`ParameterError` and a ``TypeError``."""


class StateError(MRPQuadError):
    """A state or reference sample is not finite, or a quaternion is zero or not unit norm."""


class AssumptionViolation(MRPQuadError):
    """A reference trajectory violates Assumption 1 (eq 9, or e3' R_r e3 >= 0)."""


class ScenarioError(MRPQuadError):
    """An unknown scenario name (:func:`mrpquad_ctrl.scenarios.get_scenario`)."""


class CLIError(MRPQuadError):
    """A user error reported as a one-line message with exit code 2."""


class OutputError(CLIError):
    """An output path the command refuses: it exists (no ``--overwrite``), it is empty or it
    collides with an input or another output. Nothing was written."""


class LinearizeInputError(CLIError):
    """A bad command-line value of ``mrpquad linearize`` (exit code 2)."""


class TrimError(MRPQuadError):
    """No hover equilibrium was found (or it does not exist)."""


class OrbitError(MRPQuadError):
    """No smooth nominal run to linearize the sampled loop about (along a reference): the
    reference is not periodic or its period is not a whole number of samples (Floquet
    analysis), the nominal run enters the jump set (the MRP set would switch), diverges, or
    its periodic orbit cannot be found."""


class FMUFileError(MRPQuadError):
    """A file given as an FMU is not a usable FMI 2.0 Co-Simulation FMU."""


class CosimInputError(MRPQuadError):
    """A co-simulation request the FMUs or the master cannot run (bad step, horizon, option)."""


class MissingDependency(MRPQuadError):
    """A feature needs an optional dependency that is not installed (the message names the
    ``pip install 'mrpquad[extra]'`` that brings it)."""


def require_optional(module: str, extra: str, purpose: str) -> None:
    """Raise :class:`MissingDependency` unless ``module`` can be imported.

    Parameters
    ----------
    module : str
        Top-level import name (``"pythonfmu"``).
    extra : str
        The mrpquad extra that installs it (``"fmu"``).
    purpose : str
        What needs it, for the message (``"building the pythonfmu controller FMU"``).
    """
    from importlib.util import find_spec

    try:
        missing = find_spec(module) is None
    except ValueError:  # present in sys.modules as None: blocked on purpose
        missing = True
    if missing:
        raise MissingDependency(f"{purpose} needs the optional package {module!r}, which is "
                                f"not installed: pip install 'mrpquad[{extra}]'")


class CosimError(RuntimeError):
    """An FMU rejected a call during set-up or initialization (message quotes its log)."""


class FmuBuildError(RuntimeError):
    """The FMU could not be built (compiler missing or failing, sources missing, ...)."""


class AssumptionWarning(UserWarning):
    """A reference sample met by a running controller violates Assumption 1 of the paper
    (``|p_d''| >= g - sqrt(3)(M_p + M_v)``, eq 9, or ``e3' R_r e3 < 0``): the thrust
    direction may be undefined and the convergence guarantee is void from there on."""


class StaleGainsWarning(UserWarning):
    """A vehicle file's stored gains were tuned (``mrpquad tune``) for other vehicle
    parameters than the ones loaded (its ``[tuning]`` fingerprint no longer matches, e.g.
    ``tau_m`` was raised): they are not used; the gains are re-derived from the tuning rule."""
