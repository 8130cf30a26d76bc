"""Free fall and throw on the rotating Earth, Bucerius (1950): the problem, its
range of validity and its closed-form solutions.

Frame at geographic latitude $\\varphi$: $e_1$ south, $e_2$ east, $e_3$ zenith;
coordinates $\\xi$ (south), $\\eta$ (east), $\\zeta$ (up) [m]. The rotation vector is
$\\omega(-\\cos\\varphi\\, e_1 + \\sin\\varphi\\, e_3)$ and gravity is $-\\bar g\\, e_3$,
constant, with the constant centrifugal terms $R\\omega^2$ absorbed into $\\bar g$
(Bucerius, eq. (4)). The equations of motion (3) keep the remaining centrifugal
terms $\\omega^2 \\xi, \\omega^2 \\eta, \\omega^2 \\zeta$.

Four solutions (`FreeFall.position`), all `jit`-, `vmap`- and `grad`-able:

- `"exact"`: the strict solution, eq. (18) (fall from rest) and eq. (20) (throw)
    with the corrected $\\eta$ line of `physics.md` (the printed one violates (3)).
- `"series"`: Bucerius's small-$\\omega t$ expansion (19) of (18), fall from rest.
- `"coriolis"`: the exact solution of the Coriolis-only equations (centrifugal
    terms dropped, as in Sommerfeld's textbook), for any throw.
- `"sommerfeld"`: Sommerfeld's series (19a), extended to a throw at the same
    orders ($\\xi, \\zeta$ through $\\omega^2$, $\\eta$ through $\\omega^3$).

Each is evaluated as the flat-Earth parabola plus a deviation written in the
entire functions of `_functions.py`, so that no component loses digits, the
micrometre south deviation included.

**Range of validity.** Bucerius's gravity is uniform. The real field falls off
with height and points to the Earth's centre; relative to $\\bar g$ the terms
this drops are $2z/R$ at height $z$ (inverse-square law) and, along a path of
speed $v$, $v^2/(\\bar g R)$ (the ground curves away by $\\rho^2/2R$ at distance
$\\rho$, and the field lines converge). `FreeFall` accepts a launch only where
both stay below 1 %:

- apex height $z_{max} = h + \\max(v_0\\cos\\gamma, 0)^2/(2\\bar g) \\le R/200$
    (31.9 km for $R$ = 6371 km);
- launch speed $v_0 \\le \\sqrt{\\bar g R}/10$, a tenth of the orbital speed
    (790 m/s), which a vertical throw needs to reach $R/200$.

There the landing time and the east deviation (the range, for a throw) differ
from those of a point-mass Earth by about 1 % at most (1.2 % in the worst corner
of the range; a drop from $R/200$: 0.42 % and 0.30 %; in uniform gravity a drop
lands early by $\\tfrac56 h/R$), and no flight lasts longer than 161 s on the
Earth ($\\omega t < 0.012$). The south deviation
is not: it is of order $\\omega^2$, and so is what uniform gravity drops from the
real field's gradient (tilted by $\\omega^2 R\\sin\\varphi\\cos\\varphi/\\bar g$
against the plumb line: a south-up coupling $3\\omega^2\\sin\\varphi\\cos\\varphi$
beside the centrifugal $\\omega^2\\sin\\varphi\\cos\\varphi$). For a point-mass
Earth a drop lands $4\\omega^2h^2\\sin\\varphi\\cos\\varphi/\\bar g$ south, not
$\\tfrac32\\omega^2h^2\\sin\\varphi\\cos\\varphi/\\bar g$
(tests/test_freefall_validity.py): the "exact" south deviation is exact for
eq. (3), not for the Earth.

??? cite "References"

    H. Bucerius, "Der freie Fall auf der rotierenden Erde", Sitzungsberichte der
    math.-naturw. Klasse der Bayerischen Akademie der Wissenschaften (1950),
    77-83. A. Sommerfeld, Vorlesungen ueber theoretische Physik, Bd. I, 162-165.
"""

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp

from .._constants import G_STANDARD, OMEGA_EARTH, R_EARTH
from .._custom_types import Array, Float, Scalar, ScalarLike, Vector3
from .._validate import as_scalar, check, finite, is_concrete, positive
from ._functions import coriolis_functions, exact_functions, one_minus_cos

# The default g_bar: standard gravity, the apparent gravity that Bucerius's
# g_bar stands for (`_constants.py` says why it is not the carrier's g).
# OMEGA_EARTH and R_EARTH (only the range of validity needs R) are the
# carrier's.
G_BAR = G_STANDARD
# One sidereal day [s]: the default horizon within which a throw must land.
SIDEREAL_DAY = 86164.0905
# The terms uniform gravity drops (2 z/R, v^2/(g R)) are accepted up to this
# relative size: apex <= R/200, v0 <= sqrt(g R)/10 (see the module docstring).
_VALIDITY = 1e-2

Model = Literal["exact", "series", "coriolis", "sommerfeld"]
MODELS = ("exact", "series", "coriolis", "sommerfeld")
# What each `model` is, for messages that a user reads.
MODEL_NAMES = {
    "exact": "the exact solution, Bucerius (18)/(20)",
    "series": "Bucerius's series (19)",
    "coriolis": "the exact Coriolis-only solution",
    "sommerfeld": "Sommerfeld's series (19a)",
}

# Direction cosines must have unit norm to this tolerance (typed by hand, so
# not to round-off).
_UNIT_NORM_TOL = 1e-6


def check_model(model: str, v0=None) -> None:
    """Raise `ValueError` for an unknown `model`, or for `"series"` (eq. (19),
    a fall from rest) with a concrete `v0` != 0.
    """
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")
    if model == "series" and v0 is not None and is_concrete(v0) and bool(v0 != 0):
        raise ValueError(
            "`model='series'` is Bucerius's eq. (19), the fall from rest: it needs "
            "`v0` = 0 (use 'exact' or 'sommerfeld' for a throw)."
        )


def require(value, ok, message, traced: str | None = None):
    """Return `value`, raising `ValueError(message)` now if `ok` is concrete and
    false, or at run time (`eqx.error_if`, message `traced`) if it is traced.

    `message` may be a callable, called only when the values are concrete (to
    format them).
    """
    if is_concrete(value, ok):
        if not bool(ok):
            raise ValueError(message() if callable(message) else message)
        return value
    if traced is None:
        traced = message if isinstance(message, str) else "invalid input"
    return eqx.error_if(value, jnp.logical_not(ok), traced + " (checked under jit).")


def _validity_limits(g, radius):
    """The highest apex [m] and the fastest launch [m/s] of the model's range."""
    return _VALIDITY * radius / 2, jnp.sqrt(_VALIDITY * g * radius)


class FreeFall(eqx.Module):
    """A fall or throw from height `height` at latitude `latitude`, Bucerius (1950).

    The body starts at $\\xi = \\eta = 0$, $\\zeta = h$ with velocity
    $v_0(\\cos\\alpha\\, e_1 + \\cos\\beta\\, e_2 + \\cos\\gamma\\, e_3)$ (south, east,
    up); the ground is $\\zeta = 0$. The default is the fall from rest.

    **Arguments:**

    - `height`: launch height $h$ above the ground [m], in $[0, R/200]$ ($= 0$
        only for an upward throw; $R/200$ = 31.9 km on the Earth).
    - `latitude`: geographic latitude $\\varphi$ [rad], in $[-\\pi/2, \\pi/2]$
        (`FreeFall.from_degrees` takes degrees).
    - `v0`: launch speed $v_0$ [m/s], in $[0, \\sqrt{\\bar g R}/10]$ (790 m/s on
        the Earth), and slow enough upward that the apex stays below $R/200$.
    - `cos_alpha`, `cos_beta`, `cos_gamma`: direction cosines of the initial
        velocity to south, east and up [-]; unit norm (to 1e-6).
    - `g`: effective gravity $\\bar g$, centrifugal part included [m/s^2]
        (standard gravity by default).
    - `omega`: rotation rate of the Earth $\\omega$ [rad/s] (any sign; 0 gives
        the flat, non-rotating parabola).
    - `horizon`: the longest flight accepted [s] (one sidereal day): a throw
        that has not landed by then is an error.
    - `radius`: radius $R$ of the Earth [m] (mean radius), used only for the
        range of validity (see the module docstring): uniform gravity holds to
        1 % only for an apex below $R/200$ and a speed below $\\sqrt{\\bar g R}/10$.

    Raises `ValueError` naming the argument, its value and its allowed range
    (under `jit`, a run-time error with the same sentence).
    """

    height: Scalar
    latitude: Scalar
    v0: Scalar
    cos_alpha: Scalar
    cos_beta: Scalar
    cos_gamma: Scalar
    g: Scalar
    omega: Scalar
    horizon: Scalar
    radius: Scalar

    def __init__(
        self,
        height: ScalarLike,
        latitude: ScalarLike,
        v0: ScalarLike = 0.0,
        cos_alpha: ScalarLike = 0.0,
        cos_beta: ScalarLike = 0.0,
        cos_gamma: ScalarLike = 1.0,
        *,
        g: ScalarLike = G_BAR,
        omega: ScalarLike = OMEGA_EARTH,
        horizon: ScalarLike = SIDEREAL_DAY,
        radius: ScalarLike = R_EARTH,
    ):
        g = positive("g", g, "m/s^2")
        radius = positive("radius", radius, "m")
        z_max, v_max = _validity_limits(g, radius)
        h = as_scalar("height", height)
        h = check("height", h, jnp.isfinite(h) & (h >= 0), ">= 0 m (above the ground)")
        h = require(
            h,
            h <= z_max,
            lambda: (
                f"`height` must be in [0, {float(z_max):.6g}] m, at most R/200 "
                f"(R = {float(radius):.6g} m, `radius`): higher, the uniform "
                "gravity of Bucerius's model is off by more than 1 % (real gravity "
                f"falls off as 1 - 2z/R); got {float(h):.6g} m."
            ),
            "`height` must be at most R/200 (31.9 km on the Earth), where the "
            "uniform gravity of Bucerius's model holds to 1 %",
        )
        lat = as_scalar("latitude", latitude)
        lat = check(
            "latitude",
            lat,
            jnp.isfinite(lat) & (jnp.abs(lat) <= jnp.pi / 2),
            "in [-pi/2, pi/2] rad (-90 to 90 deg)",
        )
        v = as_scalar("v0", v0)
        v = check("v0", v, jnp.isfinite(v) & (v >= 0), ">= 0 m/s (a speed)")
        v = require(
            v,
            v <= v_max,
            lambda: (
                f"`v0` must be in [0, {float(v_max):.6g}] m/s, at most sqrt(g R)/10, "
                "a tenth of the orbital speed: faster, the Earth's curvature under "
                "the path (v0^2/(g R) > 1 %) breaks the model's flat ground and "
                f"uniform gravity; got {float(v):.6g} m/s."
            ),
            "`v0` must be at most sqrt(g R)/10 (790 m/s on the Earth), where the "
            "model's flat ground and uniform gravity hold to 1 %",
        )
        ca = finite("cos_alpha", cos_alpha)
        cb = finite("cos_beta", cos_beta)
        cg = finite("cos_gamma", cos_gamma)
        norm2 = ca**2 + cb**2 + cg**2
        ca = require(
            ca,
            jnp.abs(norm2 - 1) <= _UNIT_NORM_TOL,
            lambda: (
                "`cos_alpha`, `cos_beta`, `cos_gamma` must have unit norm, "
                "cos_alpha^2 + cos_beta^2 + cos_gamma^2 = 1 (to 1e-6); got a "
                f"squared norm of {float(norm2)}."
            ),
            "`cos_alpha`, `cos_beta`, `cos_gamma` must have unit norm (to 1e-6)",
        )
        up = jnp.maximum(v * cg, 0.0)
        apex = h + up**2 / (2 * g)
        v = require(
            v,
            apex <= z_max,
            lambda: (
                f"`v0` * `cos_gamma` = {float(up):.6g} m/s upward from `height` = "
                f"{float(h):.6g} m rises to an apex {float(apex):.6g} m above the "
                f"ground, above R/200 = {float(z_max):.6g} m, where the uniform "
                "gravity of Bucerius's model holds to 1 %: from this height the "
                "upward speed must be at most "
                f"{float(jnp.sqrt(2 * g * (z_max - h))):.6g} m/s."
            ),
            "the apex height `height` + (`v0` * `cos_gamma`)^2/(2 g) must be at "
            "most R/200 (31.9 km on the Earth), where the uniform gravity of "
            "Bucerius's model holds to 1 %",
        )
        h = require(
            h,
            (h > 0) | (v * cg > 0),
            lambda: (
                "`height` must be > 0 m unless the throw goes upward "
                "(v0 * cos_gamma > 0): from 0 m with no upward velocity there is "
                f"nothing to fall; got {float(h)}."
            ),
            "`height` must be > 0 m unless the throw goes upward",
        )
        self.height = h
        self.latitude = lat
        self.v0 = v
        self.cos_alpha = ca
        self.cos_beta = cb
        self.cos_gamma = cg
        self.g = g
        self.omega = finite("omega", omega, "rad/s")
        self.horizon = positive("horizon", horizon, "s")
        self.radius = radius

    @classmethod
    def from_degrees(
        cls, height: ScalarLike, latitude_deg: ScalarLike, *args, **kwargs
    ) -> "FreeFall":
        """As `FreeFall(...)`, with the latitude in degrees, in [-90, 90] [deg]."""
        lat = as_scalar("latitude_deg", latitude_deg)
        lat = check(
            "latitude_deg",
            lat,
            jnp.isfinite(lat) & (jnp.abs(lat) <= 90),
            "in [-90, 90] deg",
        )
        return cls(height, jnp.deg2rad(lat), *args, **kwargs)

    @classmethod
    def from_angles(
        cls,
        height: ScalarLike,
        latitude: ScalarLike,
        v0: ScalarLike,
        elevation: ScalarLike,
        azimuth: ScalarLike,
        **kwargs,
    ) -> "FreeFall":
        """A throw at `elevation` above the horizon [rad] and `azimuth` measured from
        south towards east [rad] (0: south, pi/2: east, -pi/2: west).
        """
        e = finite("elevation", elevation, "rad")
        a = finite("azimuth", azimuth, "rad")
        return cls(height, latitude, v0, *direction_cosines(e, a), **kwargs)

    # -- derived quantities -------------------------------------------------

    @property
    def cos_delta(self) -> Scalar:
        """$\\cos\\delta = \\cos\\alpha\\sin\\varphi + \\cos\\gamma\\cos\\varphi$ [-], the
        initial-velocity component perpendicular to the Earth's axis, in the
        meridian plane (Bucerius, before eq. (20)).
        """
        return self.cos_alpha * jnp.sin(self.latitude) + self.cos_gamma * jnp.cos(
            self.latitude
        )

    @property
    def from_rest(self) -> jax.Array:
        return self.v0 == 0

    @property
    def max_height(self) -> Scalar:
        """The highest apex of the model's range of validity, $R/200$ [m]."""
        return _validity_limits(self.g, self.radius)[0]

    @property
    def max_speed(self) -> Scalar:
        """The fastest launch of the model's range of validity, $\\sqrt{\\bar g R}/10$
        [m/s].
        """
        return _validity_limits(self.g, self.radius)[1]

    def parabola(self, t: Float[Array, "*t"]) -> Float[Array, "*t 3"]:
        """The flat, non-rotating trajectory (south, east, up) [m] at time `t` [s]."""
        u = self.v0
        return jnp.stack(
            [
                u * self.cos_alpha * t,
                u * self.cos_beta * t,
                self.height + u * self.cos_gamma * t - self.g * t**2 / 2,
            ],
            axis=-1,
        )

    def parabola_time(self) -> Scalar:
        """Flight time of the parabola [s], the first guess for every landing time."""
        vu = self.v0 * self.cos_gamma
        disc = jnp.sqrt(vu**2 + 2 * self.g * self.height)
        # Two forms of the same root, each free of cancellation on its side.
        up = (vu + disc) / self.g
        den = disc - vu
        down = 2 * self.height / jnp.where(den > 0, den, 1.0)
        return jnp.where(vu >= 0, up, down)

    def length_scale(self, t) -> Scalar:
        """The size of the terms of $\\zeta(t)$, $h + v_0 t + \\bar g t^2/2$ [m]: the
        unit in which a landing ($\\zeta = 0$) is found to round-off.
        """
        return self.height + self.v0 * t + self.g * t**2 / 2

    def inertial_terms(self, r: Vector3, v: Vector3) -> Vector3:
        """The centrifugal and Coriolis terms of Bucerius's eq. (3) [m/s^2] at
        position `r` [m] and velocity `v` [m/s] (south, east, up): the right-hand
        side of (3) without the constant gravity $-\\bar g e_3$.
        """
        s, c = self._trig()
        w = self.omega
        return jnp.stack(
            [
                w**2 * s**2 * r[0] + w**2 * s * c * r[2] + 2 * w * s * v[1],
                w**2 * r[1] - 2 * w * s * v[0] - 2 * w * c * v[2],
                w**2 * s * c * r[0] + w**2 * c**2 * r[2] + 2 * w * c * v[1],
            ]
        )

    # -- the four solutions, as deviations from the parabola ----------------

    def deviation(
        self, t: Float[Array, "*t"], model: Model = "exact"
    ) -> Float[Array, "*t 3"]:
        """Position minus the parabola (south, east, up) [m] at time `t` [s].

        See `position` for `model`. This is where all the physics is: each
        component is accurate to a few ulp, relative, for any $\\omega t$.
        """
        if model == "exact":
            return self._deviation_exact(t)
        if model == "coriolis":
            return self._deviation_coriolis(t)
        if model == "sommerfeld":
            return self._deviation_sommerfeld(t)
        if model == "series":
            return self._deviation_series(t)
        raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")

    def position(
        self, t: Float[Array, "*t"], model: Model = "exact"
    ) -> Float[Array, "*t 3"]:
        """Position (south $\\xi$, east $\\eta$, up $\\zeta$) [m] at time `t` [s].

        **Arguments:**

        - `t`: time since launch [s], any shape.
        - `model`: `"exact"` (eq. (18) from rest, corrected eq. (20) for a throw),
            `"series"` (eq. (19), from rest only), `"coriolis"` (exact solution
            without the centrifugal terms) or `"sommerfeld"` (series (19a),
            extended to a throw).

        **Returns:** an array of shape `t.shape + (3,)`.
        """
        return self.parabola(t) + self.deviation(t, model)

    def velocity(
        self, t: Float[Array, "*t"], model: Model = "exact"
    ) -> Float[Array, "*t 3"]:
        """Velocity (south, east, up) [m/s] at time `t` [s], by forward-mode AD."""
        tt = jnp.asarray(t, dtype=jnp.float64)
        return jax.jvp(lambda s: self.position(s, model), (tt,), (jnp.ones_like(tt),))[
            1
        ]

    def _trig(self):
        return jnp.sin(self.latitude), jnp.cos(self.latitude)

    def _deviation_exact(self, t):
        # Bucerius (1950), eqs. (18) and (20), eta line as corrected in physics.md:
        #   xi   = v0 t ca + v0 t s (cb sin - cd (1 - cos)) + s c K f1 + g s c t^2/2
        #   eta  = v0 t (cb cos - cd sin) + (c/w^2)(g - h w^2)(sin - th cos)
        #   zeta = h + v0 t cg + v0 t c (cb sin - cd (1 - cos)) + c^2 K f1 - g s^2 t^2/2
        # with K = (g - h w^2)/w^2, f1 = 1 - cos th - th sin th, th = w t. The
        # g t^2/2 terms cancel against K f1; with f1 = -th^2 G(th) and
        # G = 1/2 - th^2 F(th) the cancellation is done analytically:
        #   s c (K f1 + g t^2/2) = s c th^2 (g t^2 F + h G).
        s, c = self._trig()
        w, g, h, u = self.omega, self.g, self.height, self.v0
        cb, cd = self.cos_beta, self.cos_delta
        th = w * t
        sin, omc = jnp.sin(th), one_minus_cos(th)
        F, G, H = exact_functions(th)
        grav = th**2 * (g * t**2 * F + h * G)
        vel = u * t * (cb * sin - cd * omc)
        dxi = s * vel + s * c * grav
        deta = -u * t * (cb * omc + cd * sin) + c * (g - h * w**2) * t**2 * th * H
        dzeta = c * vel + c**2 * grav
        return jnp.stack([dxi, deta, dzeta], axis=-1)

    def _deviation_coriolis(self, t):
        # Exact solution of r'' = -g e3 - 2 w x r' (no centrifugal terms): the
        # velocity turns about the Earth's axis at rate 2w. With ph = 2 w t,
        # sin(ph)/ph = 1 - ph^2 Q, (1 - cos ph)/ph = ph P, and the g t^2/2
        # cancellation done through P2 = (1/2 - P)/ph^2:
        #   xi   = v0 t ca + v0 t s (cb ph P - cd ph^2 Q) + s c g t^2 ph^2 P2
        #   eta  = v0 t cb - v0 t (cb ph^2 Q + cd ph P) + c g t^2 ph Q
        #   zeta = h + v0 t cg - g t^2/2 + v0 t c (cb ph P - cd ph^2 Q)
        #          + c^2 g t^2 ph^2 P2
        s, c = self._trig()
        w, g, u = self.omega, self.g, self.v0
        cb, cd = self.cos_beta, self.cos_delta
        ph = 2 * w * t
        p2, p, q = coriolis_functions(ph)
        vel = u * t * (cb * ph * p - cd * ph**2 * q)
        grav = g * t**2 * ph**2 * p2
        dxi = s * vel + s * c * grav
        deta = -u * t * (cb * ph**2 * q + cd * ph * p) + c * g * t**2 * ph * q
        dzeta = c * vel + c**2 * grav
        return jnp.stack([dxi, deta, dzeta], axis=-1)

    def _deviation_sommerfeld(self, t):
        # Sommerfeld's series, Bucerius eq. (19a) (g read as g_bar), for a throw:
        # the Coriolis-only solution to the same orders (xi, zeta through w^2,
        # eta through w^3). For v0 = 0 it is (19a) term by term.
        s, c = self._trig()
        w, g, u = self.omega, self.g, self.v0
        cb, cd = self.cos_beta, self.cos_delta
        vel = u * (cb * w * t**2 - 2 / 3 * cd * w**2 * t**3)
        grav = g * w**2 * t**4 / 6
        dxi = s * vel + s * c * grav
        deta = -u * (
            2 / 3 * cb * w**2 * t**3 + cd * (w * t**2 - w**3 * t**4 / 3)
        ) + c * g * (w * t**3 / 3 - w**3 * t**5 / 15)
        dzeta = c * vel + c**2 * grav
        return jnp.stack([dxi, deta, dzeta], axis=-1)

    def _deviation_series(self, t):
        # Bucerius eq. (19), the small-w t expansion of (18), fall from rest.
        s, c = self._trig()
        w, g, h = self.omega, self.g, self.height
        core = w**2 * t**2 / 2 * (h + g * t**2 / 4)
        dxi = s * c * core
        deta = w * t**3 * c / 3 * (g - h * w**2 - g * w**2 * t**2 / 10)
        dzeta = c**2 * core
        dev = jnp.stack([dxi, deta, dzeta], axis=-1)
        check_model("series", self.v0)
        return eqx.error_if(
            dev, self.v0 != 0, "`model='series'` needs `v0` = 0 (fall from rest)."
        )


def direction_cosines(elevation, azimuth):
    """(cos_alpha, cos_beta, cos_gamma) [-] of a launch at `elevation` above the
    horizon [rad] and `azimuth` from south towards east [rad].
    """
    ce = jnp.cos(elevation)
    return ce * jnp.cos(azimuth), ce * jnp.sin(azimuth), jnp.sin(elevation)
