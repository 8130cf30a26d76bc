"""The float64 policy: schuler-jax refuses to compute physics in float32.

Deviations of a vertical indicator are micro-radians, the centre-of-mass offset
$z_M$ is tens of micrometres and a fall's south deviation is micrometres: float32
(7 digits) silently returns wrong numbers for all of them. Rather than compute
them badly, every public entry point calls `ensure_x64()`.
"""

import jax

X64_HELP = (
    "schuler-jax computes in float64, but JAX is in float32 mode. Enable float64 "
    "before creating any array, with `jax.config.update('jax_enable_x64', True)` "
    "at the top of your script, or set the environment variable JAX_ENABLE_X64=1."
)


class Float64RequiredError(RuntimeError):
    """Raised when JAX's float64 mode (`jax_enable_x64`) is off."""


def ensure_x64() -> None:
    """Raise `Float64RequiredError` unless `jax_enable_x64` is on."""
    if not jax.config.read("jax_enable_x64"):
        raise Float64RequiredError(X64_HELP)
