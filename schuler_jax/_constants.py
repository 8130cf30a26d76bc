"""Physical constants, each defined once, with its source. Every one is only
a default: the `Earth` and `FreeFall` take them as parameters.

Two values of g, because the two seeds need two different quantities:

- `G_MAGNUS` = 9.81 m/s^2 is the mass attraction at the surface of Magnus's
  homogeneous sphere. The carrier's `Earth` adds the Earth's rotation itself
  (the inertial acceleration of the suspension point, through `OMEGA_EARTH`),
  so its g must not contain the centrifugal part. With `R_EARTH` it gives
  Magnus's Schuler period, $2\\pi\\sqrt{R/g}$ = 5063.48 s = 84.39 min (he
  prints 84.4).
- `G_STANDARD` = 9.80665 m/s^2 is standard gravity: the apparent gravity
  (attraction plus centrifugal) that Bucerius's $\\bar g$ stands for, since in
  his rotating frame the constant centrifugal terms are absorbed into it; he
  gives no number, and the conventional value is the natural default. It is
  also the unit "g" in which accelerometer logs are written.
"""

R_EARTH = 6.371e6
"""Radius of the spherical Earth [m]: the IUGG mean radius (6371.0088 km) to
the four digits Magnus's Schuler period needs; the sphere of the carrier's
`Earth` and the range of validity of free fall."""

G_MAGNUS = 9.81
"""Gravitational attraction at the surface of the sphere [m/s^2], Magnus
(1966): mass attraction only, the rotation is the `Earth`'s (module
docstring). The default `Earth.g`."""

G_STANDARD = 9.80665
"""Standard gravity [m/s^2], exact by definition (3rd CGPM, 1901): the
default apparent gravity $\\bar g$ of Bucerius (1950) (module docstring), and
the unit "g" of accelerometer logs."""

OMEGA_EARTH = 7.292115e-5
"""Sidereal rotation rate of the Earth [rad/s] (IERS Conventions; the
GRS 80 / WGS 84 value): the default `Earth.Omega` and `FreeFall` rate."""
