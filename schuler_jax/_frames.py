"""Frames on the sphere and complex helpers, written once: geocentric unit
vectors, the exponential map along great circles (courses, perturbations and
the smoothed tracks of `voyage/` use it), East/North axes, rotation about the
polar axis, latitude/longitude of a direction, $e^{i\\phi}$ and real ->
complex128 (strict dtype promotion).
"""

import jax
import jax.numpy as jnp

from ._custom_types import Scalar, Vector3


def geocentric_unit(lat: Scalar, lon: Scalar) -> Vector3:
    """Unit radial vector n at latitude/longitude [rad] in Earth-fixed axes."""
    cl = jnp.cos(lat)
    return jnp.stack([cl * jnp.cos(lon), cl * jnp.sin(lon), jnp.sin(lat)])


def _cos_sinc_sqrt(u: Scalar) -> tuple[Scalar, Scalar]:
    """$\\cos\\sqrt u$ and $\\sin\\sqrt u/\\sqrt u$, smooth (and differentiable) at u = 0."""
    small = u < 1e-2
    r = jnp.sqrt(jnp.where(small, 1.0, u))
    # Taylor series to u^5: the next term is < 3e-21 for u < 1e-2.
    us = jnp.where(small, u, 0.0)
    c_small = 1 - us / 2 + us**2 / 24 - us**3 / 720 + us**4 / 40320 - us**5 / 3628800
    s_small = (
        1 - us / 6 + us**2 / 120 - us**3 / 5040 + us**4 / 362880 - us**5 / 39916800
    )
    return (
        jnp.where(small, c_small, jnp.cos(r)),
        jnp.where(small, s_small, jnp.sin(r) / r),
    )


def exp_map(n0: Vector3, tangent: Vector3, radius: Scalar) -> Vector3:
    """Unit vector reached from `n0` along the great circle of `tangent` [m]
    (tangent at n0) for a distance |tangent| on a sphere of `radius` [m]."""
    u = jnp.sum(tangent**2) / radius**2
    c, sc = _cos_sinc_sqrt(u)
    return c * n0 + sc * tangent / radius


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
