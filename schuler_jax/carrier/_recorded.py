"""Recorded trajectories replayed (natural cubic spline through the samples)."""

import jax
import jax.numpy as jnp

from .._custom_types import Array, ScalarLike, Vector3
from .._frames import east_north, geocentric_unit
from .._validate import as_float, check
from ._base import AbstractMotion
from ._earth import Earth, default_earth


def _natural_spline_m(x, y):
    """Second derivatives at the knots of the natural cubic spline through
    (x, y); y has shape (K, m)."""
    h = jnp.diff(x)
    rhs = 6 * (
        jnp.diff(y[1:], axis=0) / h[1:, None] - jnp.diff(y[:-1], axis=0) / h[:-1, None]
    )
    d = 2 * (h[:-1] + h[1:])
    dl = jnp.concatenate([jnp.zeros(1), h[1:-1]])
    du = jnp.concatenate([h[1:-1], jnp.zeros(1)])
    m = jax.lax.linalg.tridiagonal_solve(dl, d, du, rhs)
    zero = jnp.zeros((1, y.shape[1]))
    return jnp.concatenate([zero, m, zero])


def _spline_eval(x, y, m, t):
    i = jnp.clip(jnp.searchsorted(x, t, side="right") - 1, 0, x.shape[0] - 2)
    h = x[i + 1] - x[i]
    a = (x[i + 1] - t) / h
    b = (t - x[i]) / h
    return (
        a * y[i] + b * y[i + 1] + ((a**3 - a) * m[i] + (b**3 - b) * m[i + 1]) * h**2 / 6
    )


class RecordedTrack(AbstractMotion):
    """A recorded trajectory replayed: samples of latitude, longitude and height
    interpolated by a natural cubic spline (C^2, so the acceleration is
    continuous and piecewise linear between samples).

    **Arguments:**

    - `times`: strictly increasing sample times [s] (at least 3).
    - `lat`: geocentric latitude samples in [-90, 90] [deg].
    - `lon`: geographic longitude samples [deg] (unwrapped internally).
    - `height`: height above the sphere [m] (default 0: surface motion).
    - `earth`: the `Earth`.

    Outside [times[0], times[-1]] the end cubics extrapolate.
    """

    times: Array
    samples: Array
    # Second derivatives of the spline at the knots, solved once here (not in
    # every evaluation inside an ODE's right-hand side).
    curvatures: Array
    earth: Earth

    def __init__(self, times, lat, lon, height=None, earth: Earth | None = None):
        times = as_float("times", times)
        if times.ndim != 1 or times.shape[0] < 3:
            raise ValueError(
                f"`times` must be 1-d with >= 3 samples, got {times.shape}."
            )
        lat = as_float("lat", lat)
        lon = as_float("lon", lon)
        height = jnp.zeros_like(times) if height is None else as_float("height", height)
        for name, arr in (("lat", lat), ("lon", lon), ("height", height)):
            if arr.shape != times.shape:
                raise ValueError(
                    f"`{name}` must have the shape of `times` {times.shape}, got {arr.shape}."
                )
        times = check("times", times, jnp.all(jnp.isfinite(times)), "real [s]")
        self.times = check(
            "times", times, jnp.all(jnp.diff(times) > 0), "strictly increasing"
        )
        lat = check("lat", lat, jnp.all(jnp.isfinite(lat)), "real (no NaN)")
        lat = check("lat", lat, jnp.all(jnp.abs(lat) <= 90), "in [-90, 90] deg")
        lon = check("lon", lon, jnp.all(jnp.isfinite(lon)), "real (no NaN) [deg]")
        height = check("height", height, jnp.all(jnp.isfinite(height)), "real [m]")
        lon = jnp.unwrap(lon, period=360.0)
        self.samples = jnp.stack([jnp.deg2rad(lat), jnp.deg2rad(lon), height], axis=1)
        self.curvatures = _natural_spline_m(self.times, self.samples)
        self.earth = default_earth(earth)

    def _fixed(self, t):
        return _spline_eval(self.times, self.samples, self.curvatures, t)

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        lat, lon, h = self._fixed(t)
        return (self.earth.R + h) * geocentric_unit(lat, lon + self.earth.Omega * t)

    def forward(self, t: ScalarLike) -> Vector3:
        # Along the Earth-relative track; North when (nearly) at rest.
        t = jnp.asarray(t, dtype=float)
        (lat, lon, _), (dlat, dlon, _) = jax.jvp(self._fixed, (t,), (jnp.ones_like(t),))
        east, north = east_north(lon + self.earth.Omega * t, lat)
        ve, vn = dlon * jnp.cos(lat), dlat
        sp2 = ve**2 + vn**2
        moving = sp2 > 1e-30
        sp = jnp.sqrt(jnp.where(moving, sp2, 1.0))
        return (
            jnp.where(moving, ve / sp, 0.0) * east
            + jnp.where(moving, vn / sp, 1.0) * north
        )

    def breakpoints(self) -> Array:
        """The samples [s]: the spline's acceleration is piecewise linear,
        its jerk jumps at every sample (and `psi` integrates piece by piece)."""
        return self.times
