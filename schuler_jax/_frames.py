"""Frames on the sphere and complex helpers, written once: geocentric unit
vectors, East/North axes, rotation about the polar axis, latitude/longitude of a
direction, $e^{i\\phi}$ and real -> complex128 (strict dtype promotion).
"""

import jax
import jax.numpy as jnp

from ._custom_types import Scalar, Vector3


def geocentric_unit(lat: Scalar, lon: Scalar) -> Vector3:
    """Unit radial vector n at latitude/longitude [rad] in Earth-fixed axes."""
    cl = jnp.cos(lat)
    return jnp.stack([cl * jnp.cos(lon), cl * jnp.sin(lon), jnp.sin(lat)])


def east_north(lon: Scalar, lat: Scalar) -> tuple[Vector3, Vector3]:
    """Unit East and North vectors at (lat, lon) [rad] (same axes as lon)."""
    sl, cl = jnp.sin(lon), jnp.cos(lon)
    sp, cp = jnp.sin(lat), jnp.cos(lat)
    east = jnp.stack([-sl, cl, jnp.zeros_like(sl)])
    north = jnp.stack([-sp * cl, -sp * sl, cp])
    return east, north


def rot_z(angle: Scalar, x: Vector3) -> Vector3:
    """Rotate `x` by `angle` [rad] about the polar axis (Earth-fixed -> inertial)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])


def latlon(x: Vector3) -> tuple[Scalar, Scalar]:
    """Latitude and longitude [rad] of the direction `x` (lon = 0 on the axis)."""
    rho2 = x[0] ** 2 + x[1] ** 2
    # Safe hypot: its derivative is undefined on the axis, where lon is anyway.
    rho = jnp.where(rho2 > 0, jnp.sqrt(jnp.where(rho2 > 0, rho2, 1.0)), 0.0)
    lat = jnp.arctan2(x[2], rho)
    on_axis = rho2 == 0
    lon = jnp.arctan2(jnp.where(on_axis, 0.0, x[1]), jnp.where(on_axis, 1.0, x[0]))
    return lat, lon


def cis(angle):
    """$e^{i\\,angle}$ as complex128 (strict dtype promotion forbids 1j * float)."""
    return jax.lax.complex(jnp.cos(angle), jnp.sin(angle))


def wrap(angle):
    """Wrap an angle [rad] into (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2 * jnp.pi)


def as_complex(x):
    """Real float64 -> complex128, explicitly (strict dtype promotion)."""
    x = jnp.asarray(x)
    return jax.lax.complex(x, jnp.zeros_like(x))
