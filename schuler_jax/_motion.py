"""Motion of the suspension point A on the rotating Earth (base interface).

Every carrier motion gives, in the INERTIAL (non-rotating, Earth-centred) frame,
the position $R(t)$ of A, its velocity $v = \\dot R$ and acceleration
$\\dot v = \\ddot R$, Earth rotation included. Inertial axes: z along the polar
axis, x through the prime meridian at t = 0.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp

from ._custom_types import Scalar, ScalarLike, Vector3
from ._earth import Earth, default_earth
from ._validate import check, finite


class AbstractMotion(eqx.Module):
    """A motion of the suspension point. Subclasses implement `position`;
    `velocity` and `acceleration` default to forward-mode autodiff of it and may
    be overridden by closed forms.

    All methods take one scalar time `t` [s] and are written for one trajectory;
    batch with `jax.vmap`.
    """

    earth: eqx.AbstractVar[Earth]

    @abc.abstractmethod
    def position(self, t: ScalarLike) -> Vector3:
        """Inertial position $R(t)$ of A [m]."""

    def velocity(self, t: ScalarLike) -> Vector3:
        """Inertial velocity $v = \\dot R$ [m/s]."""
        return jax.jacfwd(self.position)(jnp.asarray(t, dtype=float))

    def acceleration(self, t: ScalarLike) -> Vector3:
        """Inertial acceleration $\\dot v = \\ddot R$ [m/s^2]."""
        return jax.jacfwd(self.velocity)(jnp.asarray(t, dtype=float))


def geocentric_unit(lat: Scalar, lon: Scalar) -> Vector3:
    """Unit radial vector n at latitude/longitude [rad] in Earth-fixed axes."""
    cl = jnp.cos(lat)
    return jnp.stack([cl * jnp.cos(lon), cl * jnp.sin(lon), jnp.sin(lat)])


class AtRest(AbstractMotion):
    """A at rest on the rotating Earth at geocentric latitude `lat` [deg] and
    longitude `lon` [deg]: uniform circular motion about the polar axis,
    $|v| = \\Omega R \\cos(\\mathrm{lat})$, centripetal $\\dot v$.
    """

    lat_deg: Scalar
    lon_deg: Scalar
    earth: Earth

    def __init__(
        self, lat: ScalarLike, lon: ScalarLike = 0.0, earth: Earth | None = None
    ):
        lat = finite("lat", lat, "deg")
        self.lat_deg = check("lat", lat, jnp.abs(lat) <= 90, "in [-90, 90] deg")
        self.lon_deg = finite("lon", lon, "deg")
        self.earth = default_earth(earth)

    def position(self, t: ScalarLike) -> Vector3:
        lat = jnp.deg2rad(self.lat_deg)
        lon = jnp.deg2rad(self.lon_deg) + self.earth.Omega * t
        return self.earth.R * geocentric_unit(lat, lon)

    def velocity(self, t: ScalarLike) -> Vector3:
        lat = jnp.deg2rad(self.lat_deg)
        lon = jnp.deg2rad(self.lon_deg) + self.earth.Omega * t
        s = self.earth.Omega * self.earth.R * jnp.cos(lat)
        return jnp.stack([-s * jnp.sin(lon), s * jnp.cos(lon), jnp.zeros_like(s)])

    def acceleration(self, t: ScalarLike) -> Vector3:
        lat = jnp.deg2rad(self.lat_deg)
        lon = jnp.deg2rad(self.lon_deg) + self.earth.Omega * t
        a = self.earth.Omega**2 * self.earth.R * jnp.cos(lat)
        return jnp.stack([-a * jnp.cos(lon), -a * jnp.sin(lon), jnp.zeros_like(a)])


__all__ = ["AbstractMotion", "AtRest", "geocentric_unit"]
