"""mrpquad: the MRP-based hybrid backstepping quadrotor controller as a Python library."""

from .errors import AssumptionViolation, MRPQuadError, ParameterError, StateError
from .law import LAW_SLICE, LawOutput, control_law, control_law_batch
from .params import ControllerParams

__all__ = [
    "LAW_SLICE",
    "AssumptionViolation",
    "ControllerParams",
    "LawOutput",
    "MRPQuadError",
    "ParameterError",
    "StateError",
    "control_law",
    "control_law_batch",
]
__version__ = "0.1.0"
