"""schuler-jax: differentiable simulation of Schuler-tuned vertical indicators.

The public API is what this file re-exports. SI units throughout; float64 is
required (`jax.config.update("jax_enable_x64", True)`).
"""

import importlib.metadata

from ._closed_forms import (
    Modes as Modes,
    Tuning as Tuning,
    body_pendulum_period as body_pendulum_period,
    body_pendulum_stable as body_pendulum_stable,
    body_pendulum_tuning as body_pendulum_tuning,
    fast_gyro_modes as fast_gyro_modes,
    modes as modes,
    stiffness as stiffness,
    tuning as tuning,
    tuning_cubic as tuning_cubic,
    tuning_residual as tuning_residual,
)
from ._design import GyroPendulum as GyroPendulum
from ._earth import Earth as Earth
from ._motion import AbstractMotion as AbstractMotion, AtRest as AtRest
from ._x64 import Float64RequiredError as Float64RequiredError, ensure_x64 as ensure_x64

__version__ = importlib.metadata.version("schuler-jax")
