"""Plant models for mrpquad, kept apart from the controller (import name ``mrpquad_models``).

:mod:`.quadrotor` -- the rigid-body quadrotor of eq (6) of the paper: right-hand side, a fixed-step
RK4 integrator and the python-control plant IOSystem whose signal names match the controller's.

:mod:`.realistic` -- a realistic plant with the same signal contract: mixer with a saturation
priority, rotor lag and limits, rotor and body drag, wind, seeded sensor noise.

:mod:`.rk4` -- the one classic RK4 both plants step with (each plant's compiled step kernel
inlines it on its own right-hand side).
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
from .realistic import (
    NoiseParams,
    RotorcraftParams,
    realistic_initial_state,
    realistic_iosys,
    sensor_noise,
)

__all__ = [
    "DEFAULT_G",
    "DEFAULT_J",
    "DEFAULT_K_NORM",
    "DEFAULT_MASS",
    "NoiseParams",
    "PlantParams",
    "RotorcraftParams",
    "get_plant_params",
    "quadrotor_iosys",
    "quadrotor_output",
    "quadrotor_rhs",
    "realistic_initial_state",
    "realistic_iosys",
    "rk4_step",
    "sensor_noise",
]
