"""Plant models for mrpquad, kept apart from the controller (import name ``mrpquad_models``).

:mod:`.quadrotor` -- the rigid-body quadrotor of eq (6) of the paper: right-hand side, a fixed-step
RK4 integrator and the python-control plant IOSystem whose signal names match the controller's.
"""

from .quadrotor import (
    DEFAULT_G,
    DEFAULT_J,
    DEFAULT_K_NORM,
    DEFAULT_MASS,
    PlantParams,
    get_plant_params,
    quadrotor_iosys,
    quadrotor_output,
    quadrotor_rhs,
    rk4_step,
)

__all__ = [
    "DEFAULT_G",
    "DEFAULT_J",
    "DEFAULT_K_NORM",
    "DEFAULT_MASS",
    "PlantParams",
    "get_plant_params",
    "quadrotor_iosys",
    "quadrotor_output",
    "quadrotor_rhs",
    "rk4_step",
]
