"""schuler-jax: differentiable simulation of Schuler-tuned vertical indicators.

The public API is what this file re-exports. SI units throughout; float64 is
required (`jax.config.update("jax_enable_x64", True)`).
"""

import importlib.metadata

from ._design import GyroPendulum as GyroPendulum
from ._earth import Earth as Earth
from ._motion import AbstractMotion as AbstractMotion, AtRest as AtRest
from ._x64 import Float64RequiredError as Float64RequiredError, ensure_x64 as ensure_x64

__version__ = importlib.metadata.version("schuler-jax")
