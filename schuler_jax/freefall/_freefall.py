"""Free fall and throw on the rotating Earth, Bucerius (1950).

Frame at geographic latitude $\\varphi$: $e_1$ south, $e_2$ east, $e_3$ zenith;
coordinates $\\xi$ (south), $\\eta$ (east), $\\zeta$ (up) [m]. The rotation vector is
$\\omega(-\\cos\\varphi\\, e_1 + \\sin\\varphi\\, e_3)$ and gravity is $-\\bar g\\, e_3$,
constant, with the constant centrifugal terms $R\\omega^2$ absorbed into $\\bar g$
(Bucerius, eq. (4)). The equations of motion (3) keep the remaining centrifugal
terms $\\omega^2 \\xi, \\omega^2 \\eta, \\omega^2 \\zeta$.

Four solutions, all `jit`-, `vmap`- and `grad`-able:

- `"exact"`: the strict solution, eq. (18) (fall from rest) and eq. (20) (throw)
    with the corrected $\\eta$ line of `physics.md` (the printed one violates (3)).
- `"series"`: Bucerius's small-$\\omega t$ expansion (19) of (18), fall from rest.
- `"coriolis"`: the exact solution of the Coriolis-only equations (centrifugal
    terms dropped, as in Sommerfeld's textbook), for any throw.
- `"sommerfeld"`: Sommerfeld's series (19a), extended to a throw at the same
    orders ($\\xi, \\zeta$ through $\\omega^2$, $\\eta$ through $\\omega^3$).

plus `solve_freefall`, the diffrax solution of (3).

Every real fall has $\\omega t \\ll 1$, where the closed forms are differences of
large, nearly equal terms ($\\bar g/\\omega^2$ times $1 - \\cos\\omega t - \\dots$).
They are evaluated here as the flat-Earth parabola plus a deviation written as
$(\\omega t)^n$ times entire functions of $\\omega t$ (`_exact_functions`, ...), each
computed by its Taylor series for $|\\omega t| < 1$ and by its closed form
otherwise. No component loses digits, the micrometre south deviation included.

??? cite "References"

    H. Bucerius, "Der freie Fall auf der rotierenden Erde", Sitzungsberichte der
    math.-naturw. Klasse der Bayerischen Akademie der Wissenschaften (1950),
    77-83. A. Sommerfeld, Vorlesungen ueber theoretische Physik, Bd. I, 162-165.
"""

import math
from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._custom_types import Array, Float, Scalar, ScalarLike, Vector3
from .._validate import as_scalar, check, finite, is_concrete, positive

# Standard gravity (CGPM 1901), the natural g_bar for Bucerius, who gives no
# numbers; sidereal rotation rate of the Earth (IERS).
G_BAR = 9.80665
OMEGA_EARTH = 7.292115e-5
# One sidereal day [s]: the default horizon within which a throw must land.
SIDEREAL_DAY = 86164.0905

Model = Literal["exact", "series", "coriolis", "sommerfeld"]
MODELS = ("exact", "series", "coriolis", "sommerfeld")

# Direction cosines must have unit norm to this tolerance (typed by hand, so
# not to round-off).
_UNIT_NORM_TOL = 1e-6


# ---------------------------------------------------------------------------
# Entire functions of x = omega t, by series for |x| < 1, closed form otherwise.
# With 12 terms the series truncation at |x| = 1 is below 1e-24 (relative);
# the closed forms lose at most a factor ~10 to cancellation for |x| >= 1.
# ---------------------------------------------------------------------------

_SWITCH = 1.0
_NTERMS = 10


def _coeffs(term) -> tuple[float, ...]:
    return tuple(term(j) for j in range(_NTERMS))


# F(x) = (1 - cos x - x sin x + x^2/2)/x^4 = 1/8 - x^2/144 + ...; and
# G(x) = (x sin x - (1 - cos x))/x^2 = 1/2 - x^2 F(x).
_F_C = _coeffs(lambda j: (-1) ** j * (2 * j + 3) / math.factorial(2 * j + 4))
# H(x) = (sin x - x cos x)/x^3 = 1/3 - x^2/30 + ...
_H_C = _coeffs(lambda j: (-1) ** j * (2 * j + 2) / math.factorial(2 * j + 3))
# P2(x) = (cos x - 1 + x^2/2)/x^4 = 1/24 - ...; and P(x) = (1 - cos x)/x^2
# = 1/2 - x^2 P2(x).
_P2_C = _coeffs(lambda j: (-1) ** j / math.factorial(2 * j + 4))
# Q(x) = (x - sin x)/x^3 = 1/6 - x^2/120 + ...
_Q_C = _coeffs(lambda j: (-1) ** j / math.factorial(2 * j + 3))


def _even_series(x2, coeffs):
    acc = coeffs[-1] * jnp.ones_like(x2)
    for c in reversed(coeffs[:-1]):
        acc = acc * x2 + c
    return acc


def _one_minus_cos(x):
    return 2 * jnp.sin(x / 2) ** 2


def _exact_functions(x):
    """F, G, H of x = omega t (see above): series for |x| < 1, closed form
    otherwise, both branches NaN-free (the series truncation at |x| = 1 is
    ~1e-20 relative; the closed forms lose at most a factor ~10 for |x| >= 1).
    """
    small = jnp.abs(x) < _SWITCH
    xs = jnp.where(small, x, 0.0)
    xb = jnp.where(small, _SWITCH, x)
    sin, cos = jnp.sin(xb), jnp.cos(xb)
    g_closed = (xb * sin - _one_minus_cos(xb)) / xb**2
    f = jnp.where(small, _even_series(xs**2, _F_C), (0.5 - g_closed) / xb**2)
    h = jnp.where(small, _even_series(xs**2, _H_C), (sin - xb * cos) / xb**3)
    return f, 0.5 - x**2 * f, h


def _coriolis_functions(x):
    """P2, P, Q of x = 2 omega t (see above), as `_exact_functions`."""
    small = jnp.abs(x) < _SWITCH
    xs = jnp.where(small, x, 0.0)
    xb = jnp.where(small, _SWITCH, x)
    p_closed = _one_minus_cos(xb) / xb**2
    p2 = jnp.where(small, _even_series(xs**2, _P2_C), (0.5 - p_closed) / xb**2)
    q = jnp.where(small, _even_series(xs**2, _Q_C), (xb - jnp.sin(xb)) / xb**3)
    return p2, 0.5 - x**2 * p2, q


# ---------------------------------------------------------------------------
# The problem
# ---------------------------------------------------------------------------


def _require(value, ok, msg: str, shown=None, label: str = "got"):
    """`check` with a message of its own: `ValueError` now, or a run-time error."""
    if is_concrete(value, ok, shown):
        if not bool(ok):
            got = "" if shown is None else f"; {label} {float(shown)}"
            raise ValueError(f"{msg}{got}.")
        return value
    return eqx.error_if(value, jnp.logical_not(ok), msg + " (checked under jit).")


class FreeFall(eqx.Module):
    """A fall or throw from height `height` at latitude `latitude`, Bucerius (1950).

    The body starts at $\\xi = \\eta = 0$, $\\zeta = h$ with velocity
    $v_0(\\cos\\alpha\\, e_1 + \\cos\\beta\\, e_2 + \\cos\\gamma\\, e_3)$ (south, east,
    up); the ground is $\\zeta = 0$. The default is the fall from rest.

    **Arguments:**

    - `height`: launch height $h$ above the ground [m], $\\ge 0$ ($= 0$ only for
        an upward throw).
    - `latitude`: geographic latitude $\\varphi$ [rad], in $[-\\pi/2, \\pi/2]$
        (`FreeFall.from_degrees` takes degrees).
    - `v0`: launch speed $v_0 \\ge 0$ [m/s].
    - `cos_alpha`, `cos_beta`, `cos_gamma`: direction cosines of the initial
        velocity to south, east and up [-]; unit norm (to 1e-6).
    - `g`: effective gravity $\\bar g$, centrifugal part included [m/s^2]
        (standard gravity by default).
    - `omega`: rotation rate of the Earth $\\omega$ [rad/s] (any sign; 0 gives
        the flat, non-rotating parabola).
    - `horizon`: the longest flight accepted [s] (one sidereal day): a throw
        that has not landed by then is an error.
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
    ):
        h = as_scalar("height", height)
        h = check("height", h, jnp.isfinite(h) & (h >= 0), ">= 0 m (above the ground)")
        lat = as_scalar("latitude", latitude)
        lat = check(
            "latitude",
            lat,
            jnp.isfinite(lat) & (jnp.abs(lat) <= jnp.pi / 2),
            "in [-pi/2, pi/2] rad (-90 to 90 deg)",
        )
        v = as_scalar("v0", v0)
        v = check("v0", v, jnp.isfinite(v) & (v >= 0), ">= 0 m/s (a speed)")
        ca = finite("cos_alpha", cos_alpha)
        cb = finite("cos_beta", cos_beta)
        cg = finite("cos_gamma", cos_gamma)
        norm2 = ca**2 + cb**2 + cg**2
        ca = _require(
            ca,
            jnp.abs(norm2 - 1) <= _UNIT_NORM_TOL,
            "`cos_alpha`, `cos_beta`, `cos_gamma` must have unit norm, "
            "cos_alpha^2 + cos_beta^2 + cos_gamma^2 = 1 (to 1e-6)",
            norm2,
            "got a squared norm of",
        )
        h = _require(
            h,
            (h > 0) | (v * cg > 0),
            "`height` must be > 0 m unless the throw goes upward "
            "(v0 * cos_gamma > 0): from 0 m with no upward velocity there is "
            "nothing to fall",
            h,
        )
        self.height = h
        self.latitude = lat
        self.v0 = v
        self.cos_alpha = ca
        self.cos_beta = cb
        self.cos_gamma = cg
        self.g = positive("g", g, "m/s^2")
        self.omega = finite("omega", omega, "rad/s")
        self.horizon = positive("horizon", horizon, "s")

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
        return cls(
            height,
            latitude,
            v0,
            jnp.cos(e) * jnp.cos(a),
            jnp.cos(e) * jnp.sin(a),
            jnp.sin(e),
            **kwargs,
        )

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
        sin, omc = jnp.sin(th), _one_minus_cos(th)
        F, G, H = _exact_functions(th)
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
        p2, p, q = _coriolis_functions(ph)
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
        if is_concrete(self.v0) and not bool(jnp.all(self.v0 == 0)):
            raise ValueError(
                "`model='series'` is Bucerius's eq. (19), the fall from rest: it "
                "needs `v0` = 0 (use 'exact' or 'sommerfeld' for a throw)."
            )
        return eqx.error_if(
            dev, self.v0 != 0, "`model='series'` needs `v0` = 0 (fall from rest)."
        )

    def velocity(
        self, t: Float[Array, "*t"], model: Model = "exact"
    ) -> Float[Array, "*t 3"]:
        """Velocity (south, east, up) [m/s] at time `t` [s], by forward-mode AD."""
        tt = jnp.asarray(t, dtype=jnp.float64)
        return jax.jvp(lambda s: self.position(s, model), (tt,), (jnp.ones_like(tt),))[
            1
        ]


def eta_as_printed(ff: FreeFall, t: Float[Array, "*t"]) -> Float[Array, "*t"]:
    """The eta line of Bucerius's eq. (20) AS PRINTED [m]. It is wrong.

    $\\eta = (v_0\\cos\\delta/\\omega)(1 - \\cos\\omega t - \\omega t\\sin\\omega t) +
    v_0 t \\cos\\beta\\cos\\omega t + (\\cos\\varphi/\\omega^2)(\\bar g - h\\omega^2)
    (\\sin\\omega t - \\omega t\\cos\\omega t)$ starts with half the Coriolis
    acceleration $-2\\omega v_0\\cos\\delta$ that (3) demands, and sends a vertical
    throw east instead of west. Kept only so that a test can show its residual in
    (3) (`residual_eq3`); use `FreeFall.position` instead.
    """
    _, c = ff._trig()
    w, g, h, u = ff.omega, ff.g, ff.height, ff.v0
    th = w * t
    _, G, H = _exact_functions(th)
    # (1/w)(1 - cos - th sin) = -w t^2 G(th), without the 1/w.
    return (
        -u * ff.cos_delta * w * t**2 * G
        + u * t * ff.cos_beta * jnp.cos(th)
        + c * (g - h * w**2) * t**2 * th * H
    )


def printed_trajectory(ff: FreeFall, t: Scalar) -> Vector3:
    """(xi, eta, zeta) [m] of eq. (20) as printed: the correct xi and zeta lines
    with the wrong printed eta line (`eta_as_printed`). For tests only.
    """
    return ff.position(t).at[1].set(eta_as_printed(ff, t))


def residual_eq3(ff: FreeFall, t: ScalarLike, trajectory=None) -> Vector3:
    """Residual of the equations of motion (3) [m/s^2] of a trajectory at time `t`.

    `trajectory(ff, t) -> (xi, eta, zeta)` [m] (default: the exact solution,
    `FreeFall.position`) is differentiated twice by AD; the result is its
    acceleration minus the right-hand side of Bucerius's eq. (3) (constant
    centrifugal terms absorbed into $\\bar g$), zero for a solution.
    """
    if trajectory is None:
        trajectory = lambda f, t: f.position(t)
    traj = lambda t: trajectory(ff, t)
    s, c = ff._trig()
    w, g = ff.omega, ff.g
    t = jnp.asarray(t, dtype=jnp.float64)
    r = traj(t)
    v = jax.jacfwd(traj)(t)
    a = jax.jacfwd(jax.jacfwd(traj))(t)
    rhs = jnp.stack(
        [
            w**2 * s**2 * r[0] + w**2 * s * c * r[2] + 2 * w * s * v[1],
            w**2 * r[1] - 2 * w * s * v[0] - 2 * w * c * v[2],
            -g + w**2 * s * c * r[0] + w**2 * c**2 * r[2] + 2 * w * c * v[1],
        ]
    )
    return a - rhs


# ---------------------------------------------------------------------------
# Landing time: Newton on stop-gradient'ed values, then one implicit step
# ---------------------------------------------------------------------------

_GRID = 256  # log-spaced scan for the first downward crossing
_POLISH_ITERS = 48  # Newton kept in the bracket; bisection alone: 2^-48


def _length_scale(ff: FreeFall, t) -> Scalar:
    return ff.height + ff.v0 * t + ff.g * t**2 / 2


def _landing_core(ff: FreeFall, model: str):
    ffc = jax.lax.stop_gradient(ff)
    pos_c = lambda t: ffc.position(t, model)
    zdz = lambda t: jax.jvp(lambda s: pos_c(s)[2], (t,), (jnp.ones_like(t),))

    # 1. The first downward crossing of zeta = 0 on a log-spaced grid from
    # 1e-3 of the parabola's flight time to the horizon (spacing 7 % for a 100 m
    # fall and a one-day horizon: only a dip below ground and back up within
    # one spacing could hide an earlier landing).
    t_p = ffc.parabola_time()
    t_lo = 1e-3 * jnp.minimum(t_p, ffc.horizon)
    u = jnp.linspace(0.0, 1.0, _GRID)
    grid = t_lo * (ffc.horizon / t_lo) ** u
    below = pos_c(grid)[:, 2] <= 0
    found = jnp.any(below)
    k = jnp.argmax(below)
    b = grid[k]
    a = jnp.where(k > 0, grid[jnp.maximum(k - 1, 0)], 0.0)

    # 2. Newton inside the bracket (bisection where Newton would leave it),
    # from the parabola's landing if it lies inside, on stop_gradient'ed values.
    def polish(_, abt):
        a, b, t = abt
        z, dz = zdz(t)
        a, b = jnp.where(z > 0, t, a), jnp.where(z > 0, b, t)
        t_new = t - z / jnp.where(dz != 0, dz, 1.0)
        inside = (t_new > a) & (t_new < b) & (dz != 0)
        return a, b, jnp.where(inside, t_new, (a + b) / 2)

    t0 = jnp.where((t_p > a) & (t_p < b), t_p, (a + b) / 2)
    _, _, t = jax.lax.fori_loop(0, _POLISH_ITERS, polish, (a, b, t0))
    p, v = jax.jvp(pos_c, (t,), (jnp.ones_like(t),))
    ok = (
        found
        & jnp.isfinite(t)
        & (t > 0)
        & (t <= ffc.horizon)
        & (v[2] < 0)
        & (jnp.abs(p[2]) <= 1e-10 * _length_scale(ffc, t))
    )
    # One implicit-function step: its value is t (zeta(t) = 0 to round-off), its
    # derivative -d(zeta)/d(params) / zeta'(t), exactly the implicit derivative.
    # The landing point follows to first order in the (round-off) step.
    p_live = ff.position(t, model)
    dz = jnp.where(ok, v[2], -1.0)
    t_star = t - p_live[2] / dz
    return t_star, ok, p_live + v * (t_star - t)


_landing_core_jit = eqx.filter_jit(_landing_core)


def landing_time(ff: FreeFall, model: Model = "exact") -> Scalar:
    """Landing time [s], the root of $\\zeta(t) = 0$ for the solution `model`.

    Newton's method kept inside a bracket (fixed iterations, no gradient), then one implicit step, so `grad` gives the exact implicit
    derivative without differentiating the iteration. The root is bracketed as the
    first downward crossing on a log-spaced grid of 256 times up to `horizon`
    (so an earlier landing hides only if the body dips below ground and back up
    between two of them).

    Raises `ValueError` (or, under `jit`, a run-time error) naming `horizon` if
    the body does not come down within `ff.horizon` seconds.
    """
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")
    if model == "series" and is_concrete(ff.v0) and bool(ff.v0 != 0):
        raise ValueError(
            "`model='series'` is Bucerius's eq. (19), the fall from rest: it needs "
            "`v0` = 0 (use 'exact' or 'sommerfeld' for a throw)."
        )
    return _landing_checked(ff, model)[0]


def _landing_checked(ff: FreeFall, model: str):
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {MODELS}, got {model!r}.")
    if model == "series" and is_concrete(ff.v0) and bool(ff.v0 != 0):
        raise ValueError(
            "`model='series'` is Bucerius's eq. (19), the fall from rest: it needs "
            "`v0` = 0 (use 'exact' or 'sommerfeld' for a throw)."
        )
    t, ok, p = _landing_core_jit(ff, model)
    within = f" = {float(ff.horizon)} s" if is_concrete(ff.horizon) else " seconds"
    t = _require(
        t,
        ok,
        "`horizon` must be longer than the flight: the body does not come down to "
        f"the ground (zeta = 0, model {model!r}) within `horizon`{within} (raise "
        "`horizon`, or lower `v0`)",
        t if is_concrete(t) and bool(jnp.isfinite(t)) else None,
        "the landing-time estimate [s] is",
    )
    return t, p


class Landing(eqx.Module):
    """Where and when a fall or throw lands.

    **Fields:**

    - `t`: landing time [s].
    - `south`, `east`: landing point [m] (west is negative east).
    - `position`: (south, east, up) at `t` [m]; up is 0 to round-off.
    """

    t: Scalar
    south: Scalar
    east: Scalar
    position: Vector3


def landing(ff: FreeFall, model: Model = "exact") -> Landing:
    """Landing time and point of the solution `model` (see `FreeFall.position`).

    Differentiable in every field of `ff` (implicitly through the landing time).
    """
    t, p = _landing_checked(ff, model)
    return Landing(t=t, south=p[0], east=p[1], position=p)


def east_coriolis_leading(ff: FreeFall, t: Float[Array, "*t"]) -> Float[Array, "*t"]:
    """Leading east deviation of a fall, $\\tfrac13 \\bar g t^3 \\omega\\cos\\varphi$ [m],
    shared by the exact and Coriolis-only solutions (Bucerius (19), (19a)).
    """
    return ff.g * t**3 * ff.omega * jnp.cos(ff.latitude) / 3


def classical_deviation(ff: FreeFall) -> Scalar:
    """The textbook leading-order east deviation at landing [m], from rest or for a
    vertical throw from the ground.

    Fall from height $h$: $+\\tfrac13\\omega\\cos\\varphi\\sqrt{8h^3/\\bar g}$ (east).
    Vertical throw with speed $v_0$ from $h = 0$:
    $-\\tfrac43\\omega\\cos\\varphi\\, v_0^3/\\bar g^2$ (west). For other launches the
    formula for the matching case is returned: the fall if `v0` = 0, the throw
    otherwise (the height is then ignored).
    """
    c = jnp.cos(ff.latitude)
    fall = ff.omega * c * jnp.sqrt(8 * ff.height**3 / ff.g) / 3
    throw = -4 / 3 * ff.omega * c * ff.v0**3 / ff.g**2
    return jnp.where(ff.v0 == 0, fall, throw)


# ---------------------------------------------------------------------------
# The diffrax solution of (3)
# ---------------------------------------------------------------------------


class FreeFallSolution(eqx.Module):
    """The numerical solution of Bucerius's eq. (3), from `solve_freefall`.

    **Fields:**

    - `ts`: the requested save times [s] (`inf` for those after the landing when
        the solve stopped there).
    - `position`, `velocity`: (south, east, up) at `ts` [m], [m/s].
    - `deviation`: `position` minus the flat parabola [m] (the integrated state).
    - `t_end`: where the solve ended [s]: the landing time (diffrax event with a
        root find) when it stopped at the landing, else `ts[-1]`.
    - `end_position`, `end_velocity`: the state at `t_end` [m], [m/s].
    - `result`: diffrax's `RESULTS` (`event_occurred` at a landing).
    - `num_steps`: accepted + rejected steps.
    """

    ts: Float[Array, " n"]
    position: Float[Array, "n 3"]
    velocity: Float[Array, "n 3"]
    deviation: Float[Array, "n 3"]
    t_end: Scalar
    end_position: Vector3
    end_velocity: Vector3
    result: diffrax.RESULTS
    num_steps: jax.Array


def _state_scales(ff: FreeFall, T):
    """Natural size of each deviation component (and of its rate) over a flight of
    `T` seconds: the ODE is integrated in these units, so that one rtol = atol
    is a relative tolerance per component, micrometre south deviation included.
    """
    s, c = jnp.abs(jnp.sin(ff.latitude)), jnp.abs(jnp.cos(ff.latitude))
    w, g, h, u = jnp.abs(ff.omega), ff.g, ff.height, ff.v0
    th = w * T
    cb, cd = jnp.abs(ff.cos_beta), jnp.abs(ff.cos_delta)
    core = th**2 * (g * T**2 / 8 + h / 2)
    vel = u * T * (cb * th + cd * th**2 / 2)
    sx = s * (vel + c * core)
    se = u * T * (cb * th**2 / 2 + cd * th) + c * (g + h * w**2) * T**2 * th / 3
    sz = c * (vel + c * core)
    pos = jnp.stack([sx, se, sz])
    # A component with no forcing at all stays exactly 0; any unit will do.
    pos = jnp.where(pos > 0, pos, 1.0)
    return jnp.concatenate([pos, pos / T])


def _vector_field(t, Y, args):
    ff, S = args
    s, c = ff._trig()
    w = ff.omega
    y = Y * S
    par = ff.parabola(t)
    vpar = jnp.stack(
        [ff.v0 * ff.cos_alpha, ff.v0 * ff.cos_beta, ff.v0 * ff.cos_gamma - ff.g * t]
    )
    r = par + y[:3]
    v = vpar + y[3:]
    # Eq. (3) minus the parabola's acceleration (0, 0, -g): only small terms left.
    a = jnp.stack(
        [
            w**2 * s**2 * r[0] + w**2 * s * c * r[2] + 2 * w * s * v[1],
            w**2 * r[1] - 2 * w * s * v[0] - 2 * w * c * v[2],
            w**2 * s * c * r[0] + w**2 * c**2 * r[2] + 2 * w * c * v[1],
        ]
    )
    return jnp.concatenate([y[3:], a]) / S


def _full(ff, t, Y, S):
    y = Y * jnp.reshape(S, (1,) * (Y.ndim - 1) + (6,))
    vpar = jnp.stack(
        [
            ff.v0 * ff.cos_alpha * jnp.ones_like(t),
            ff.v0 * ff.cos_beta * jnp.ones_like(t),
            ff.v0 * ff.cos_gamma - ff.g * t,
        ],
        axis=-1,
    )
    return ff.parabola(t) + y[..., :3], vpar + y[..., 3:], y[..., :3]


_DOPRI8 = diffrax.Dopri8()


@eqx.filter_jit
def solve_freefall(
    ff: FreeFall,
    ts: Float[Array, " n"] | None = None,
    *,
    stop_at_landing: bool = True,
    solver: diffrax.AbstractSolver = _DOPRI8,
    rtol: float = 1e-13,
    atol: float = 1e-13,
    max_steps: int = 16384,
    throw: bool = True,
) -> FreeFallSolution:
    """Solve Bucerius's eq. (3) numerically with diffrax (independent of the closed
    forms).

    The state is the deviation from the flat parabola, in units of its natural
    size per component (`rtol`, `atol` are relative per component).

    **Arguments:**

    - `ff`: the problem.
    - `ts`: save times [s], increasing, from 0 (optional when stopping at the
        landing).
    - `stop_at_landing`: stop at the first downward crossing of $\\zeta = 0$
        (diffrax event, root found by Newton on the dense output); `False`
        integrates to `ts[-1]` regardless of the ground.
    - `solver`, `rtol`, `atol`, `max_steps`, `throw`: as in `diffrax.diffeqsolve`.

    **Returns:** a `FreeFallSolution`.
    """
    T = jnp.minimum(ff.parabola_time(), ff.horizon)
    S = _state_scales(ff, T)
    if ts is None:
        if not stop_at_landing:
            raise ValueError("`ts` is needed when `stop_at_landing` is False.")
        ts_ = jnp.reshape(T, (1,))
    else:
        ts_ = jnp.asarray(ts, dtype=jnp.float64)
    if stop_at_landing:
        t1 = ff.horizon

        def cond_fn(t, y, args, **kwargs):
            return (ff.parabola(t)[2] + y[2] * S[2]) / _length_scale(ff, T)

        event = diffrax.Event(
            cond_fn, root_finder=optx.Newton(rtol=1e-14, atol=1e-14), direction=False
        )
    else:
        t1 = ts_[-1]
        event = None
    # Two sub-saves: diffrax drops the `ts` after an event, so `t1` must not
    # share their buffer.
    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(ts=ts_), diffrax.SubSaveAt(t1=True)]
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        solver,
        t0=0.0,
        t1=t1,
        dt0=T / 32,
        y0=jnp.zeros(6),
        args=(ff, S),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=event,
        max_steps=max_steps,
        throw=throw,
    )
    (ts_out, t_end), (ys_out, y_end) = sol.ts, sol.ys
    finite_t = jnp.where(jnp.isfinite(ts_out), ts_out, 0.0)
    pos, vel, dev = _full(ff, finite_t, ys_out, S)
    keep = jnp.isfinite(ts_out)[:, None]
    pos, vel, dev = (jnp.where(keep, x, jnp.inf) for x in (pos, vel, dev))
    t_end = t_end[0]
    end_pos, end_vel, _ = _full(ff, t_end, y_end[0], S)
    return FreeFallSolution(
        ts=ts_out,
        position=pos,
        velocity=vel,
        deviation=dev,
        t_end=t_end,
        end_position=end_pos,
        end_velocity=end_vel,
        result=sol.result,
        num_steps=sol.stats["num_steps"],
    )


# ---------------------------------------------------------------------------
# Inverse problems and sensitivities
# ---------------------------------------------------------------------------


def landing_sensitivity(ff: FreeFall, model: Model = "exact") -> Landing:
    """Derivatives of the landing (time and point) with respect to every field of
    `ff`, by forward-mode AD through the implicit landing time.

    **Returns:** a `Landing` whose fields are `FreeFall`s of derivatives: e.g.
    `landing_sensitivity(ff).east.height` is $\\partial\\eta_{land}/\\partial h$
    [m/m] and `.east.latitude` is $\\partial\\eta_{land}/\\partial\\varphi$ [m/rad].
    """
    return _sensitivity_jit(ff, model)


@eqx.filter_jit
def _sensitivity_jit(ff: FreeFall, model: str) -> Landing:
    return jax.jacfwd(lambda f: landing(f, model))(ff)


class Aim(eqx.Module):
    """A throw aimed at a ground point, from `aim_throw`.

    **Fields:**

    - `throw`: the `FreeFall` that lands there.
    - `elevation`, `azimuth`: launch direction [rad] (azimuth from south to east).
    - `landing`: its `Landing` (exact solution).
    - `miss`: distance from the target [m] (round-off when converged).
    """

    throw: FreeFall
    elevation: Scalar
    azimuth: Scalar
    landing: Landing
    miss: Scalar


def aim_throw(
    height: ScalarLike,
    latitude: ScalarLike,
    v0: ScalarLike,
    target_south: ScalarLike,
    target_east: ScalarLike,
    *,
    n_iter: int = 8,
    **kwargs,
) -> Aim:
    """The launch direction (low arc) that lands exactly on a ground point, on the
    rotating Earth (exact solution): Newton on (elevation, azimuth) with the
    Jacobian of the landing point by AD, from the flat-Earth aim.

    **Arguments:**

    - `height` [m], `latitude` [rad], `v0` [m/s]: as in `FreeFall`.
    - `target_south`, `target_east`: the target on the ground [m].
    - `n_iter`: Newton iterations (quadratic convergence; 8 is plenty).
    - `**kwargs`: `g`, `omega`, `horizon` for `FreeFall`.

    **Returns:** an `Aim`. Raises `ValueError` naming the target if the flat-Earth
    throw cannot reach it.
    """
    h = as_scalar("height", height)
    v = positive("v0", v0, "m/s")
    xs = finite("target_south", target_south, "m")
    xe = finite("target_east", target_east, "m")
    g = as_scalar("g", kwargs.get("g", G_BAR))
    dist = jnp.hypot(xs, xe)
    # Flat Earth, launch h above the target: tan(e) = (v^2 - sqrt(D))/(g d).
    disc = v**4 - g * (g * dist**2 - 2 * h * v**2)
    dist = check(
        "target_south, target_east",
        dist,
        (disc >= 0) & (dist > 0),
        "a ground point away from the launch point and within the reach of `v0` "
        "(flat-Earth range); got a distance [m] of",
    )
    e0 = jnp.arctan2(v**2 - jnp.sqrt(jnp.maximum(disc, 0.0)), g * dist)
    a0 = jnp.arctan2(xe, xs)

    fields = {
        k: as_scalar(k, kwargs.pop(k)) for k in ("g", "omega", "horizon") if k in kwargs
    }
    if kwargs:
        raise ValueError(f"`aim_throw` got unexpected arguments {sorted(kwargs)}.")
    lat = as_scalar("latitude", latitude)
    p0 = jnp.stack([e0, a0])
    p = _aim_newton(h, lat, v, jnp.stack([xs, xe]), p0, fields, n_iter)
    ff = FreeFall.from_angles(h, lat, v, p[0], p[1], **fields)
    ld = landing(ff)
    miss = jnp.hypot(ld.south - xs, ld.east - xe)
    return Aim(throw=ff, elevation=p[0], azimuth=p[1], landing=ld, miss=miss)


@eqx.filter_jit
def _aim_newton(h, lat, v, target, p0, fields, n_iter):
    def point(p):
        ld = landing(FreeFall.from_angles(h, lat, v, p[0], p[1], **fields))
        return jnp.stack([ld.south, ld.east])

    def step(_, p):
        J = jax.jacfwd(point)(p)
        return p - jnp.linalg.solve(J, point(p) - target)

    return jax.lax.fori_loop(0, n_iter, step, p0)


__all__ = [
    "Aim",
    "FreeFall",
    "FreeFallSolution",
    "G_BAR",
    "Landing",
    "MODELS",
    "OMEGA_EARTH",
    "SIDEREAL_DAY",
    "aim_throw",
    "classical_deviation",
    "east_coriolis_leading",
    "eta_as_printed",
    "landing",
    "landing_sensitivity",
    "landing_time",
    "printed_trajectory",
    "residual_eq3",
    "solve_freefall",
]
