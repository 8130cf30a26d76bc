"""The Earth model: a homogeneous rotating sphere."""

import equinox as eqx
import jax.numpy as jnp

from .._constants import G_MAGNUS, OMEGA_EARTH, R_EARTH
from .._custom_types import Scalar, ScalarLike
from .._validate import constrained

# The default g of the `Earth`: Magnus's mass attraction on the sphere
# (`_constants.py` says why it is not standard gravity).
G_EARTH = G_MAGNUS


class Earth(eqx.Module):
    """A spherical, rotating Earth with homogeneous gravity at its surface.

    **Arguments:**

    - `R`: radius of the sphere on which the suspension point moves [m].
    - `g`: gravitational acceleration at radius `R` (mass attraction only, no
        centrifugal part) [m/s^2].
    - `Omega`: rotation rate about the polar axis [rad/s]; 0 for a non-rotating Earth.

    The defaults reproduce Magnus (1966): $T_S = 2\\pi\\sqrt{R/g} = 84.39$ min.
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "R": ("m", "(0, inf)", "radius of the sphere"),
        "g": ("m/s^2", "(0, inf)", "gravitational acceleration at radius R"),
        "Omega": ("rad/s", "(-inf, inf)", "rotation rate about the polar axis"),
    }

    R: Scalar
    g: Scalar
    Omega: Scalar

    def __init__(
        self,
        R: ScalarLike = R_EARTH,
        g: ScalarLike = G_EARTH,
        Omega: ScalarLike = OMEGA_EARTH,
    ):
        # Each field against its constraint (`__constraints__`, stated once).
        self.R = constrained(Earth, "R", R)
        self.g = constrained(Earth, "g", g)
        self.Omega = constrained(Earth, "Omega", Omega)

    @property
    def mu(self) -> Scalar:
        """Gravitational parameter $g R^2$ [m^3/s^2] (for heave, $g(r) = \\mu/r^2$)."""
        return self.g * self.R**2

    @property
    def schuler_frequency(self) -> Scalar:
        """Schuler angular frequency $\\omega_S = \\sqrt{g/R}$ [rad/s]."""
        return jnp.sqrt(self.g / self.R)

    @property
    def schuler_period(self) -> Scalar:
        """Schuler period $T_S = 2\\pi\\sqrt{R/g}$ [s] (84.39 min by default)."""
        return 2 * jnp.pi * jnp.sqrt(self.R / self.g)

    @property
    def orbital_speed(self) -> Scalar:
        """$\\sqrt{g R}$ [m/s], the speed scale of the linear theory (7905.66 m/s)."""
        return jnp.sqrt(self.g * self.R)


def default_earth(earth: Earth | None) -> Earth:
    """`earth`, or the default Earth (built lazily, after the user enabled x64)."""
    return Earth() if earth is None else earth


__all__ = ["Earth", "default_earth", "R_EARTH", "G_EARTH", "OMEGA_EARTH"]
