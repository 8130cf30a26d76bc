"""Motion of the suspension point A on the rotating Earth.

Every carrier motion gives, in the INERTIAL (non-rotating, Earth-centred) frame,
the position $R(t)$ of A, its velocity $v = \\dot R$ and acceleration
$\\dot v = \\ddot R$, Earth rotation included. Inertial axes: z along the polar
axis, x through the prime meridian at t = 0.

The linear model, Magnus (1966) eq. (17), needs the horizontal parts of the
inertial $v$ and $\\dot v$ in a horizontal frame carried along WITHOUT TWISTING
about the vertical (parallel transport, physics.md section 1). `horizontal(t)`
returns them as complex numbers in that frame, together with the angle $\\psi$
from geographic East to its first axis $f_1$. Geographic East/North axes twist
about the vertical at $w_z = (\\Omega + \\dot\\lambda)\\sin\\varphi$ relative to
inertial space; the transported frame does not, so, seen from East/North, it
turns the other way: $\\dot\\psi = -w_z$ (a Foucault pendulum's swing plane:
clockwise seen from above in the northern hemisphere). At t = 0 the two frames
coincide, $\\psi(0) = 0$.

$\\psi(t) = -\\int_0^t w_z\\,ds$ has no closed form for a general course. It is
computed by Gauss-Legendre quadrature on each interval between the breakpoints
of the manoeuvre profiles (where every profile is analytic, so the rule
converges geometrically): 24 nodes per interval give ~1e-15 rad for the
one-hour scenarios. Its time derivative is supplied exactly ($-w_z$) by a custom
JVP, so the frame's twist rate is exact, not a quadrature derivative.
"""

import abc
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from ._custom_types import Array, Scalar, ScalarLike, Vector3
from ._earth import Earth, default_earth
from ._validate import as_float, as_scalar, check, finite, positive

# Gauss-Legendre nodes for the per-interval quadratures (psi, and the planar
# development of a manoeuvring course). The integrands are analytic on each
# interval and vary slowly (minutes), so 24 nodes is far beyond convergence.
_GL_N = 24
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_N)

# Below this distance from the polar axis (as sin of colatitude) East/North are
# undefined; quantities referring to them fail with a message instead of NaN.
_POLE_EPS = 1e-9


# --------------------------------------------------------------------------
# Quadrature with an exact time derivative
# --------------------------------------------------------------------------


def _segment_quadrature(integrand, edges, t):
    """$\\int_0^t$ integrand, by Gauss-Legendre on each interval between `edges`."""
    t = jnp.asarray(t, dtype=float)
    lo = jnp.minimum(0.0, t)
    hi = jnp.maximum(0.0, t)
    cut = jnp.clip(jnp.sort(edges), lo, hi)
    e = jnp.concatenate([lo[None], cut, hi[None]])
    a, b = e[:-1], e[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * jnp.asarray(_GL_X)[None, :]
    weights = (half[:, None] * jnp.asarray(_GL_W)[None, :]).ravel()
    values = jax.vmap(integrand)(nodes.ravel())
    total = jnp.tensordot(weights, values, axes=1)
    return jnp.where(t >= 0, total, -total)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _integral(integrand, edges_of, params, t):
    """$\\int_0^t$ integrand(params, s) ds with the exact derivative in t.

    The primal is a quadrature; its t-derivative is the integrand itself, so
    velocities and accelerations built on it are exact, not differentiated
    quadrature rules.
    """
    return _segment_quadrature(lambda s: integrand(params, s), edges_of(params), t)


def _integral_jvp(integrand, edges_of, primals, tangents):
    params, t = primals
    dparams, dt = tangents
    is_zero = lambda x: isinstance(x, SymbolicZero)
    leaves = jax.tree.leaves(dparams, is_leaf=is_zero)
    if all(is_zero(x) for x in leaves):
        # Differentiating in time only (velocity, acceleration): skip the
        # parameter tangent of the quadrature, which would double the graph.
        out = _integral(integrand, edges_of, params, t)
        dout = jnp.zeros_like(out)
    else:
        dparams = jax.tree.map(
            lambda d, p: jnp.zeros_like(p) if is_zero(d) else d,
            dparams,
            params,
            is_leaf=is_zero,
        )
        out, dout = jax.jvp(
            lambda p: _segment_quadrature(lambda s: integrand(p, s), edges_of(p), t),
            (params,),
            (dparams,),
        )
    if is_zero(dt):
        return out, dout
    return out, dout + integrand(params, t) * dt


_integral.defjvp(_integral_jvp, symbolic_zeros=True)


# --------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------


def geocentric_unit(lat: Scalar, lon: Scalar) -> Vector3:
    """Unit radial vector n at latitude/longitude [rad] in Earth-fixed axes."""
    cl = jnp.cos(lat)
    return jnp.stack([cl * jnp.cos(lon), cl * jnp.sin(lon), jnp.sin(lat)])


def _east_north(lon: Scalar, lat: Scalar) -> tuple[Vector3, Vector3]:
    """Unit East and North vectors at (lat, lon) [rad] (same axes as lon)."""
    sl, cl = jnp.sin(lon), jnp.cos(lon)
    sp, cp = jnp.sin(lat), jnp.cos(lat)
    east = jnp.stack([-sl, cl, jnp.zeros_like(sl)])
    north = jnp.stack([-sp * cl, -sp * sl, cp])
    return east, north


def _rot_z(angle: Scalar, x: Vector3) -> Vector3:
    """Rotate `x` by `angle` [rad] about the polar axis (Earth-fixed -> inertial)."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]])


def _latlon(x: Vector3) -> tuple[Scalar, Scalar]:
    """Latitude and longitude [rad] of the direction `x` (lon = 0 on the axis)."""
    rho2 = x[0] ** 2 + x[1] ** 2
    # Safe hypot: its derivative is undefined on the axis, where lon is anyway.
    rho = jnp.where(rho2 > 0, jnp.sqrt(jnp.where(rho2 > 0, rho2, 1.0)), 0.0)
    lat = jnp.arctan2(x[2], rho)
    on_axis = rho2 == 0
    lon = jnp.arctan2(jnp.where(on_axis, 0.0, x[1]), jnp.where(on_axis, 1.0, x[0]))
    return lat, lon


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


def _exp_map(n0: Vector3, tangent: Vector3, radius: Scalar) -> Vector3:
    """Unit vector reached from `n0` along the great circle of `tangent` [m]
    (tangent at n0) for a distance |tangent| on a sphere of `radius` [m]."""
    u = jnp.sum(tangent**2) / radius**2
    c, sc = _cos_sinc_sqrt(u)
    return c * n0 + sc * tangent / radius


def _smoothstep(x):
    """Quintic smoothstep: 0 for x <= 0, 1 for x >= 1, C^2 (so manoeuvre
    accelerations built from its derivative are C^1)."""
    x = jnp.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def _smoothstep_integral(x):
    """$\\int_0^x$ smoothstep, exact for all x (slope 1 beyond x = 1)."""
    xc = jnp.clip(x, 0.0, 1.0)
    return xc**4 * (2.5 - 3.0 * xc + xc**2) + jnp.maximum(x - 1.0, 0.0)


def _pole_guard(value, rho2, what: str):
    return eqx.error_if(
        value,
        rho2 < _POLE_EPS**2,
        f"{what}: the suspension point is at a pole, where East/North (and so "
        "`psi`, `lon`, `to_east_north`) are undefined. The inertial kinematics "
        "(`position`, `velocity`, `acceleration`) remain valid there.",
    )


ArrayLikeC = Array | complex | float

# --------------------------------------------------------------------------
# Interface
# --------------------------------------------------------------------------


class HorizontalKinematics(eqx.Module):
    """Horizontal kinematics of A for the linear model, Magnus (1966) eq. (17).

    **Fields:**

    - `v`: inertial horizontal velocity of A in the non-twisting transported
        frame, $v\\cdot f_1 + i\\,v\\cdot f_2$ [m/s] (complex128; $f_2 = n\\times f_1$,
        so multiplying by i is $n\\times$, anticlockwise seen from above).
    - `vdot`: inertial horizontal acceleration, same frame [m/s^2].
    - `psi`: angle from geographic East to $f_1$, anticlockwise [rad]; East/North
        components are `exp(1j * psi) * z` (x = east, y = north). $\\psi(0) = 0$
        and $\\dot\\psi = -(\\Omega + \\dot\\lambda)\\sin\\varphi$.
    - `lat`, `lon`: geocentric latitude and geographic (Earth-fixed) longitude
        of A [rad].
    - `twist`: $w_z = (\\Omega + \\dot\\lambda)\\sin\\varphi$ [rad/s], the rate at which
        East/North axes turn about the vertical in inertial space ($= -\\dot\\psi$).
    """

    v: Array
    vdot: Array
    psi: Scalar
    lat: Scalar
    lon: Scalar
    twist: Scalar


class AbstractMotion(eqx.Module):
    """A motion of the suspension point. Subclasses implement `position`;
    `velocity` and `acceleration` default to forward-mode autodiff of it (exact,
    not finite differences) and may be overridden by closed forms.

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

    def n(self, t: ScalarLike) -> Vector3:
        """Unit radial vector $n = R/|R|$ at A (geocentric zenith), inertial."""
        r = self.position(t)
        return r / jnp.linalg.norm(r)

    def forward(self, t: ScalarLike) -> Vector3:
        """Unit horizontal vector along the carrier's heading (inertial); the
        body axes of short-period perturbations (roll, pitch) hang on it.
        Default: geographic North."""
        lat, lon_in = _latlon(self.position(t))
        return _east_north(lon_in, lat)[1]

    def twist(self, t: ScalarLike) -> Scalar:
        """Vertical angular velocity of the East/North axes at A,
        $w_z = (\\Omega + \\dot\\lambda)\\sin\\varphi$ [rad/s] (physics.md, section 1).

        Written as $n_z (n_x \\dot n_y - n_y \\dot n_x)/(n_x^2 + n_y^2)$ in inertial
        axes, which is $\\dot\\lambda_{inertial} \\sin\\varphi$; fails at a pole.
        """
        t = jnp.asarray(t, dtype=float)
        nn, dn = jax.jvp(self.n, (t,), (jnp.ones_like(t),))
        rho2 = nn[0] ** 2 + nn[1] ** 2
        safe = jnp.where(rho2 > 0, rho2, 1.0)
        w = nn[2] * (nn[0] * dn[1] - nn[1] * dn[0]) / safe
        return _pole_guard(w, rho2, "twist")

    def _psi_breakpoints(self) -> Array:
        """Times [s] where a profile of the motion is not analytic (quadrature
        interval edges for `psi`). Default: none."""
        return jnp.zeros((0,))

    def psi(self, t: ScalarLike) -> Scalar:
        """Angle $\\psi$ from East to the transported axis $f_1$ [rad]:
        $\\psi(t) = -\\int_0^t w_z\\,ds$, by per-interval Gauss-Legendre quadrature
        (see the module docstring); $\\dot\\psi = -w_z$ exactly."""
        return -_integral(
            _twist_integrand, type(self)._psi_breakpoints, self, as_scalar("t", t)
        )

    def horizontal(self, t: ScalarLike) -> HorizontalKinematics:
        """Horizontal kinematics of A in the non-twisting transported frame, the
        forcing of Magnus (1966) eq. (17): see `HorizontalKinematics`.

        **Arguments:**

        - `t`: time [s].

        **Returns:** a `HorizontalKinematics`.
        """
        t = as_scalar("t", t)
        r, v, a = self.position(t), self.velocity(t), self.acceleration(t)
        lat, lon_in = _latlon(r)
        east, north = _east_north(lon_in, lat)
        psi = self.psi(t)
        rot = _cis(-psi)
        return HorizontalKinematics(
            v=jax.lax.complex(v @ east, v @ north) * rot,
            vdot=jax.lax.complex(a @ east, a @ north) * rot,
            psi=psi,
            lat=lat,
            lon=_wrap(lon_in - self.earth.Omega * t),
            twist=self.twist(t),
        )

    def to_east_north(self, z: ArrayLikeC, t: ScalarLike) -> Array:
        """Transported-frame complex horizontal vector -> East + i North."""
        return _cis(self.psi(t)) * jnp.asarray(z, dtype=complex)

    def from_east_north(self, z: ArrayLikeC, t: ScalarLike) -> Array:
        """East + i North complex horizontal vector -> transported frame."""
        return _cis(-self.psi(t)) * jnp.asarray(z, dtype=complex)


def _twist_integrand(motion, s):
    return motion.twist(s)


def _cis(angle):
    """$e^{i\\,angle}$ as complex128 (strict dtype promotion forbids 1j * float)."""
    return jax.lax.complex(jnp.cos(angle), jnp.sin(angle))


def _wrap(angle):
    """Wrap an angle [rad] into (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2 * jnp.pi)


def _latitude(name: str, value) -> Array:
    lat = finite(name, value, "deg")
    return check(name, lat, jnp.abs(lat) <= 90, "in [-90, 90] deg")


# --------------------------------------------------------------------------
# Carriers
# --------------------------------------------------------------------------


class AtRest(AbstractMotion):
    """A at rest on the rotating Earth at geocentric latitude `lat` [deg] and
    longitude `lon` [deg]: uniform circular motion about the polar axis,
    $|v| = \\Omega R \\cos(\\mathrm{lat})$, centripetal $\\dot v$. Closed forms
    throughout, including $\\psi = -\\Omega t \\sin(\\mathrm{lat})$.
    """

    lat_deg: Scalar
    lon_deg: Scalar
    earth: Earth

    def __init__(
        self, lat: ScalarLike, lon: ScalarLike = 0.0, earth: Earth | None = None
    ):
        self.lat_deg = _latitude("lat", lat)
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

    def twist(self, t: ScalarLike) -> Scalar:
        return (
            self.earth.Omega
            * jnp.sin(jnp.deg2rad(self.lat_deg))
            * jnp.ones_like(jnp.asarray(t, dtype=float))
        )

    def psi(self, t: ScalarLike) -> Scalar:
        return -self.twist(t) * jnp.asarray(t, dtype=float)

    def horizontal(self, t: ScalarLike) -> HorizontalKinematics:
        # East/North: v = Omega R cos(lat) east; the centripetal acceleration
        # Omega^2 R cos(lat), towards the axis, has horizontal part
        # Omega^2 R cos(lat) sin(lat) to the north.
        t = as_scalar("t", t)
        lat = jnp.deg2rad(self.lat_deg)
        wR = self.earth.Omega * self.earth.R * jnp.cos(lat)
        psi = self.psi(t)
        rot = _cis(-psi)
        zero = jnp.zeros_like(wR)
        return HorizontalKinematics(
            v=jax.lax.complex(wR, zero) * rot,
            vdot=jax.lax.complex(zero, self.earth.Omega * wR * jnp.sin(lat)) * rot,
            psi=psi,
            lat=lat,
            lon=_wrap(jnp.deg2rad(self.lon_deg)),
            twist=self.twist(t),
        )


class SpeedChange(eqx.Module):
    """A smooth change of speed: $V \\to V + \\Delta V$ along a quintic smoothstep.

    **Arguments:**

    - `start`: time the change begins [s].
    - `delta`: speed change [m/s] (negative: slowing down).
    - `duration`: time the change takes [s], > 0. The along-track acceleration
        peaks at $1.875\\,\\Delta V/\\mathrm{duration}$ and is C^1 in time.
    """

    start: Scalar
    delta: Scalar
    duration: Scalar

    def __init__(self, start: ScalarLike, delta: ScalarLike, duration: ScalarLike):
        self.start = finite("start", start, "s")
        self.delta = finite("delta", delta, "m/s")
        self.duration = positive("duration", duration, "s")


class Turn(eqx.Module):
    """A coordinated turn of given rate and angle, with smooth rate ramps.

    **Arguments:**

    - `start`: time the rate starts to build up [s].
    - `angle`: total heading change [deg]; positive turns to starboard
        (clockwise seen from above, heading increasing).
    - `rate`: plateau turn rate [deg/s], > 0.
    - `ramp`: duration of the rate build-up and of the roll-out [s], > 0 (quintic
        smoothstep: the centripetal acceleration is C^2 in time).

    The rate profile is $r(t) = \\pm r_0 [S((t - t_0)/\\tau) - S((t - t_0 - D)/\\tau)]$,
    $D = |\\mathrm{angle}|/r_0$, whose integral is exactly `angle`; the turn ends
    at $t_0 + D + \\tau$.
    """

    start: Scalar
    angle: Scalar
    rate: Scalar
    ramp: Scalar

    def __init__(
        self,
        start: ScalarLike,
        angle: ScalarLike,
        rate: ScalarLike = 0.5,
        ramp: ScalarLike = 20.0,
    ):
        self.start = finite("start", start, "s")
        self.angle = finite("angle", angle, "deg")
        self.rate = positive("rate", rate, "deg/s")
        self.ramp = positive("ramp", ramp, "s")


def _stack(items, cls, fields):
    for item in items:
        if not isinstance(item, cls):
            raise ValueError(f"expected `{cls.__name__}` objects, got {item!r}.")
    if not items:
        return tuple(jnp.zeros((0,)) for _ in fields)
    return tuple(jnp.stack([getattr(i, f) for i in items]) for f in fields)


def _speed_profile(speed, starts, deltas, durations, t):
    steps = _smoothstep((t - starts) / durations)
    return speed + jnp.sum(deltas * steps)


def _check_speeds(speed, starts, deltas):
    """The speed after each change (in start order) must stay >= 0."""
    if deltas.shape[0] == 0:
        return deltas
    order = jnp.argsort(starts)
    after = speed + jnp.cumsum(deltas[order])
    return check(
        "speed_changes",
        deltas,
        jnp.all(after >= 0),
        "such that the speed stays >= 0 m/s after every change",
    )


def _course_fields(lat, lon, heading, speed, speed_changes):
    """Validated start point and heading [deg], speed [m/s] and stacked speed
    changes (start, delta, duration) of a course; shared by `Course`,
    `GreatCircleCourse` and `RhumbLine`."""
    lat = _latitude("lat", lat)
    lon = finite("lon", lon, "deg")
    heading = finite("heading", heading, "deg")
    speed = finite("speed", speed, "m/s")
    speed = check("speed", speed, speed >= 0, ">= 0 m/s")
    start, delta, duration = _stack(
        tuple(speed_changes), SpeedChange, ("start", "delta", "duration")
    )
    return lat, lon, heading, speed, start, _check_speeds(speed, start, delta), duration


class Course(AbstractMotion):
    """Sailing or flying on the surface of the rotating Earth from a start point,
    on a course at a speed, with smooth speed changes and turns.

    Without turns the track is a GREAT CIRCLE, exactly, for any speed profile.
    With turns, the track is the development of the planar path
    $\\int V(t)(\\sin\\chi, \\cos\\chi)\\,dt$ (heading $\\chi$, clockwise from North)
    onto the sphere by the azimuthal-equidistant (exponential) map about the
    start point: radial lines are great circles, so the first leg is exact, and
    speeds and turn rates after a turn are exact to $O((d/R)^2)$ at distance d
    (5e-6 for 36 km, one hour at 10 m/s). $|R| = R$ exactly in all cases. The
    planar path is a Gauss-Legendre quadrature per profile interval (machine
    precision) whose time derivative is supplied exactly, so $v$ and $\\dot v$ are
    exact derivatives of $R(t)$.

    **Arguments:**

    - `lat`, `lon`: start point, geocentric latitude in [-90, 90] and longitude
        [deg], at t = 0.
    - `heading`: initial heading, clockwise from geographic North [deg].
    - `speed`: initial speed over ground (Earth-relative) [m/s], >= 0.
    - `speed_changes`: a tuple of `SpeedChange`.
    - `turns`: a tuple of `Turn`.
    - `earth`: the `Earth` (default: `Earth()`).

    Through a pole the inertial kinematics stay regular; only the East/North
    quantities (`psi`, `horizontal`) fail there, with a message.
    """

    lat_deg: Scalar
    lon_deg: Scalar
    heading_deg: Scalar
    speed: Scalar
    sc_start: Array
    sc_delta: Array
    sc_duration: Array
    turn_start: Array
    turn_angle: Array
    turn_rate: Array
    turn_ramp: Array
    earth: Earth

    def __init__(
        self,
        lat: ScalarLike,
        lon: ScalarLike = 0.0,
        heading: ScalarLike = 0.0,
        speed: ScalarLike = 10.0,
        speed_changes: tuple[SpeedChange, ...] = (),
        turns: tuple[Turn, ...] = (),
        earth: Earth | None = None,
    ):
        (
            self.lat_deg,
            self.lon_deg,
            self.heading_deg,
            self.speed,
            self.sc_start,
            self.sc_delta,
            self.sc_duration,
        ) = _course_fields(lat, lon, heading, speed, speed_changes)
        self.turn_start, self.turn_angle, self.turn_rate, self.turn_ramp = _stack(
            tuple(turns), Turn, ("start", "angle", "rate", "ramp")
        )
        self.earth = default_earth(earth)

    # -- profiles ---------------------------------------------------------
    def speed_at(self, t: ScalarLike) -> Scalar:
        """Speed over ground $V(t)$ [m/s]."""
        return _speed_profile(
            self.speed, self.sc_start, self.sc_delta, self.sc_duration, t
        )

    def heading_at(self, t: ScalarLike) -> Scalar:
        """Heading $\\chi(t)$ in the development plane, clockwise from North [rad]."""
        rate = jnp.deg2rad(self.turn_rate)
        tau = self.turn_ramp
        dur = jnp.deg2rad(jnp.abs(self.turn_angle)) / rate
        x = (t - self.turn_start) / tau
        turned = (
            jnp.sign(self.turn_angle)
            * rate
            * tau
            * (_smoothstep_integral(x) - _smoothstep_integral(x - dur / tau))
        )
        return jnp.deg2rad(self.heading_deg) + jnp.sum(turned)

    def _planar_velocity(self, t):
        chi = self.heading_at(t)
        return self.speed_at(t) * jnp.stack([jnp.sin(chi), jnp.cos(chi)])

    def _breakpoints(self) -> Array:
        dur = jnp.deg2rad(jnp.abs(self.turn_angle)) / jnp.deg2rad(self.turn_rate)
        return jnp.concatenate(
            [
                self.sc_start,
                self.sc_start + self.sc_duration,
                self.turn_start,
                self.turn_start + self.turn_ramp,
                self.turn_start + dur,
                self.turn_start + dur + self.turn_ramp,
            ]
        )

    def _psi_breakpoints(self) -> Array:
        return self._breakpoints()

    def planar(self, t: ScalarLike) -> Array:
        """Displacement (east, north) [m] in the development plane at the start."""
        return _integral(
            type(self)._planar_velocity,
            type(self)._breakpoints,
            self,
            jnp.asarray(t, dtype=float),
        )

    def _frame0(self):
        lat, lon = jnp.deg2rad(self.lat_deg), jnp.deg2rad(self.lon_deg)
        east, north = _east_north(lon, lat)
        return geocentric_unit(lat, lon), east, north

    def _n_fixed(self, t):
        n0, e0, u0 = self._frame0()
        p = self.planar(t)
        return _exp_map(n0, p[0] * e0 + p[1] * u0, self.earth.R)

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return self.earth.R * _rot_z(self.earth.Omega * t, self._n_fixed(t))

    def n(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return _rot_z(self.earth.Omega * t, self._n_fixed(t))

    def forward(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        n0, e0, u0 = self._frame0()
        p = self.planar(t)
        chi = self.heading_at(t)
        # The image of the planar heading under the map's differential.
        _, f = jax.jvp(
            lambda q: _exp_map(n0, q[0] * e0 + q[1] * u0, self.earth.R),
            (p,),
            (jnp.stack([jnp.sin(chi), jnp.cos(chi)]),),
        )
        return _rot_z(self.earth.Omega * t, f / jnp.linalg.norm(f))


def great_circle(
    lat: ScalarLike,
    lon: ScalarLike = 0.0,
    heading: ScalarLike = 0.0,
    speed: ScalarLike = 10.0,
    speed_changes: tuple[SpeedChange, ...] = (),
    earth: Earth | None = None,
) -> Course:
    """A great-circle course (a `Course` without turns): exact for any speed
    profile; see `Course` for the arguments."""
    return Course(lat, lon, heading, speed, speed_changes, (), earth)


def _smoothstep_rate(x):
    """Derivative of the quintic smoothstep, $30x^2(1 - x)^2$ on [0, 1], else 0."""
    xc = jnp.clip(x, 0.0, 1.0)
    return 30.0 * xc**2 * (1.0 - xc) ** 2


class AbstractEarthFixedMotion(AbstractMotion):
    """A motion given in closed form in Earth-fixed axes: subclasses implement
    `_fixed(t)`, the Earth-fixed position $p$, $\\dot p$, $\\ddot p$
    [m, m/s, m/s^2]. The inertial kinematics follow exactly from the rotation
    about the polar axis, $R = \\mathrm{Rot}_z(\\Omega t)p$,
    $v = \\mathrm{Rot}_z(\\Omega t)[\\dot p + \\Omega\\hat z\\times p]$,
    $\\dot v = \\mathrm{Rot}_z(\\Omega t)[\\ddot p + 2\\Omega\\hat z\\times\\dot p +
    \\Omega\\hat z\\times(\\Omega\\hat z\\times p)]$ (no autodiff)."""

    @abc.abstractmethod
    def _fixed(self, t):
        """Earth-fixed $p$, $\\dot p$, $\\ddot p$ at time `t` [m, m/s, m/s^2]."""

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, _, _ = self._fixed(t)
        return _rot_z(self.earth.Omega * t, p)

    def velocity(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, pd, _ = self._fixed(t)
        w = self.earth.Omega * jnp.array([0.0, 0.0, 1.0])
        return _rot_z(self.earth.Omega * t, pd + jnp.cross(w, p))

    def acceleration(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, pd, pdd = self._fixed(t)
        w = self.earth.Omega * jnp.array([0.0, 0.0, 1.0])
        a = pdd + 2 * jnp.cross(w, pd) + jnp.cross(w, jnp.cross(w, p))
        return _rot_z(self.earth.Omega * t, a)


class GreatCircleCourse(AbstractEarthFixedMotion):
    """A great-circle course with smooth speed changes, in CLOSED FORM: the
    same track as `great_circle` (a `Course` without turns), but position,
    velocity and acceleration are explicit formulas, with no quadrature and no
    nested autodiff, so simulations through it (and their gradients) compile
    in seconds. The cheap manoeuvre motion for time-domain objectives.

    With the start point $n_0$, the unit East/North vectors $e_0$, $u_0$
    there, and the initial direction $f_0 = \\sin\\chi\\,e_0 + \\cos\\chi\\,u_0$
    (heading $\\chi$ clockwise from North), in Earth-fixed axes:

    - speed $V(t) = V_0 + \\sum_j \\Delta V_j S((t - t_j)/\\tau_j)$ (quintic
      smoothstep S, as `SpeedChange`), rate
      $\\dot V = \\sum_j (\\Delta V_j/\\tau_j) S'((t - t_j)/\\tau_j)$;
    - arc length $s(t) = V_0 t + \\sum_j \\Delta V_j\\tau_j
      [S_1((t - t_j)/\\tau_j) - S_1(-t_j/\\tau_j)]$ ($S_1 = \\int_0 S$, exact),
      angle $\\sigma = s/R$;
    - $p = R(\\cos\\sigma\\,n_0 + \\sin\\sigma\\,f_0)$, $\\dot p = V f$ with the
      direction of travel $f = -\\sin\\sigma\\,n_0 + \\cos\\sigma\\,f_0$, and
      $\\ddot p = \\dot V f - (V^2/R)\\,p/R$.

    Inertial (Earth rotation $\\Omega\\hat z$): $R = \\mathrm{Rot}_z(\\Omega t)p$,
    $v = \\mathrm{Rot}_z(\\Omega t)[\\dot p + \\Omega\\hat z\\times p]$,
    $\\dot v = \\mathrm{Rot}_z(\\Omega t)[\\ddot p + 2\\Omega\\hat z\\times\\dot p
    + \\Omega\\hat z\\times(\\Omega\\hat z\\times p)]$, all exact; $|R| = R$.

    **Arguments:** as `great_circle`: `lat`, `lon` [deg] (geocentric, at
    t = 0), `heading` [deg, clockwise from North], `speed` [m/s] >= 0,
    `speed_changes` (a tuple of `SpeedChange`), `earth`.

    `steady()` is the same course at the constant initial speed: the
    undisturbed carrier, with the same pytree structure (the natural
    `reference` of a `TimeScenario`, simulated in one batch with it).
    """

    lat_deg: Scalar
    lon_deg: Scalar
    heading_deg: Scalar
    speed: Scalar
    sc_start: Array
    sc_delta: Array
    sc_duration: Array
    earth: Earth

    def __init__(
        self,
        lat: ScalarLike,
        lon: ScalarLike = 0.0,
        heading: ScalarLike = 0.0,
        speed: ScalarLike = 10.0,
        speed_changes: tuple[SpeedChange, ...] = (),
        earth: Earth | None = None,
    ):
        (
            self.lat_deg,
            self.lon_deg,
            self.heading_deg,
            self.speed,
            self.sc_start,
            self.sc_delta,
            self.sc_duration,
        ) = _course_fields(lat, lon, heading, speed, speed_changes)
        self.earth = default_earth(earth)

    def steady(self) -> "GreatCircleCourse":
        """The same course without its speed changes (all $\\Delta V_j = 0$)."""
        return eqx.tree_at(lambda m: m.sc_delta, self, jnp.zeros_like(self.sc_delta))

    def speed_at(self, t: ScalarLike) -> Scalar:
        """Speed over ground $V(t)$ [m/s]."""
        return _speed_profile(
            self.speed, self.sc_start, self.sc_delta, self.sc_duration, t
        )

    def distance(self, t: ScalarLike) -> Scalar:
        """Arc length sailed since t = 0, $s(t)$ [m] (closed form)."""
        T = self.sc_duration
        jump = _smoothstep_integral((t - self.sc_start) / T) - _smoothstep_integral(
            -self.sc_start / T
        )
        return self.speed * t + jnp.sum(self.sc_delta * T * jump)

    def _axes(self, t):
        """Earth-fixed radial unit vector n and unit heading f after the arc
        s(t): the start axes $n_0$, $f_0$ turned by $\\sigma = s/R$."""
        lat, lon = jnp.deg2rad(self.lat_deg), jnp.deg2rad(self.lon_deg)
        chi = jnp.deg2rad(self.heading_deg)
        n0 = geocentric_unit(lat, lon)
        e0, u0 = _east_north(lon, lat)
        f0 = jnp.sin(chi) * e0 + jnp.cos(chi) * u0
        sigma = self.distance(t) / self.earth.R
        c, s = jnp.cos(sigma), jnp.sin(sigma)
        return c * n0 + s * f0, -s * n0 + c * f0

    def _fixed(self, t):
        """Earth-fixed $p$, $\\dot p$, $\\ddot p$ [m, m/s, m/s^2]."""
        R = self.earth.R
        n, f = self._axes(t)
        V = self.speed_at(t)
        T = self.sc_duration
        Vdot = jnp.sum(self.sc_delta / T * _smoothstep_rate((t - self.sc_start) / T))
        return R * n, V * f, Vdot * f - (V**2 / R) * n

    def n(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, _, _ = self._fixed(t)
        return _rot_z(self.earth.Omega * t, p / self.earth.R)

    def forward(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return _rot_z(self.earth.Omega * t, self._axes(t)[1])

    def _psi_breakpoints(self) -> Array:
        return jnp.concatenate([self.sc_start, self.sc_start + self.sc_duration])


def _merc(lat):
    """Mercator ordinate $\\mathrm{atanh}(\\sin\\varphi)$ [-]."""
    return jnp.arctanh(jnp.sin(lat))


def _merc_divided(lat0, lat1):
    """$(\\mathrm{merc}(\\varphi_1) - \\mathrm{merc}(\\varphi_0))/(\\varphi_1 - \\varphi_0)$,
    smooth through $\\varphi_1 = \\varphi_0$ (an east-west rhumb line)."""
    h = lat1 - lat0
    small = jnp.abs(h) < 1e-3
    hs = jnp.where(small, 1.0, h)
    big = (_merc(lat1) - _merc(lat0)) / hs
    m = 0.5 * (lat0 + lat1)
    sec, tan = 1 / jnp.cos(m), jnp.tan(m)
    # Midpoint expansion: merc' = sec, merc''' = sec (sec^2 + tan^2); next term
    # ~ h^4/1920 * merc^(5) < 1e-15 relative for |h| < 1e-3 away from the pole.
    series = sec + sec * (sec**2 + tan**2) * h**2 / 24
    return jnp.where(small, series, big)


class RhumbLine(AbstractMotion):
    """Sailing on a constant heading (a rhumb line, loxodrome) on the rotating
    Earth, with smooth speed changes. Closed form:
    $\\varphi = \\varphi_0 + s\\cos\\chi/R$,
    $\\lambda = \\lambda_0 + \\tan\\chi\\,[\\mathrm{merc}(\\varphi) - \\mathrm{merc}(\\varphi_0)]$
    with the distance s(t) integrated exactly.

    **Arguments:** as `Course`, without `turns`: `lat`, `lon` [deg], `heading`
    [deg, clockwise from North], `speed` [m/s], `speed_changes`, `earth`.

    A rhumb line spirals into a pole and cannot pass it: evaluating at or past
    the time it reaches a pole fails with a message (never NaN).
    """

    lat_deg: Scalar
    lon_deg: Scalar
    heading_deg: Scalar
    speed: Scalar
    sc_start: Array
    sc_delta: Array
    sc_duration: Array
    earth: Earth

    def __init__(
        self,
        lat: ScalarLike,
        lon: ScalarLike = 0.0,
        heading: ScalarLike = 90.0,
        speed: ScalarLike = 10.0,
        speed_changes: tuple[SpeedChange, ...] = (),
        earth: Earth | None = None,
    ):
        (
            self.lat_deg,
            self.lon_deg,
            self.heading_deg,
            self.speed,
            self.sc_start,
            self.sc_delta,
            self.sc_duration,
        ) = _course_fields(lat, lon, heading, speed, speed_changes)
        self.earth = default_earth(earth)

    def speed_at(self, t: ScalarLike) -> Scalar:
        """Speed over ground $V(t)$ [m/s]."""
        return _speed_profile(
            self.speed, self.sc_start, self.sc_delta, self.sc_duration, t
        )

    def distance(self, t: ScalarLike) -> Scalar:
        """Distance sailed since t = 0, $s(t) = \\int_0^t V$ [m] (closed form)."""
        T = self.sc_duration
        jump = _smoothstep_integral((t - self.sc_start) / T) - _smoothstep_integral(
            -self.sc_start / T
        )
        return self.speed * t + jnp.sum(self.sc_delta * T * jump)

    def _latlon_fixed(self, t):
        chi = jnp.deg2rad(self.heading_deg)
        lat0, lon0 = jnp.deg2rad(self.lat_deg), jnp.deg2rad(self.lon_deg)
        sigma = self.distance(t) / self.earth.R
        lat = lat0 + sigma * jnp.cos(chi)
        reached = jnp.abs(lat) >= jnp.pi / 2 - 1e-9
        lat_safe = jnp.where(reached, lat0, lat)
        lon = lon0 + sigma * jnp.sin(chi) * _merc_divided(lat0, lat_safe)
        lat = eqx.error_if(
            lat,
            reached,
            "RhumbLine: the constant-heading course has reached a pole; a rhumb "
            "line spirals into the pole and cannot pass it. Use `Course` (a great "
            "circle) to cross a pole.",
        )
        return lat, lon

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        lat, lon = self._latlon_fixed(t)
        return self.earth.R * geocentric_unit(lat, lon + self.earth.Omega * t)

    def forward(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        lat, lon = self._latlon_fixed(t)
        east, north = _east_north(lon + self.earth.Omega * t, lat)
        chi = jnp.deg2rad(self.heading_deg)
        return jnp.sin(chi) * east + jnp.cos(chi) * north

    def _psi_breakpoints(self) -> Array:
        return jnp.concatenate([self.sc_start, self.sc_start + self.sc_duration])


# --------------------------------------------------------------------------
# Short-period motion of A relative to the carrier
# --------------------------------------------------------------------------


def _multisine_arrays(amplitude, period, phase, amp_name, unit):
    amplitude = jnp.atleast_1d(as_float(amp_name, amplitude))
    period = jnp.atleast_1d(as_float("period", period))
    phase = jnp.broadcast_to(jnp.atleast_1d(as_float("phase", phase)), period.shape)
    if amplitude.shape != period.shape:
        raise ValueError(
            f"`{amp_name}` and `period` must have the same shape (one entry per "
            f"sine); got {amplitude.shape} and {period.shape}."
        )
    amplitude = check(
        amp_name,
        amplitude,
        jnp.all(jnp.isfinite(amplitude) & (amplitude >= 0)),
        f">= 0 {unit}",
    )
    period = check(
        "period", period, jnp.all(jnp.isfinite(period) & (period > 0)), "> 0 s"
    )
    phase = check("phase", phase, jnp.all(jnp.isfinite(phase)), "real [rad]")
    return amplitude, period, phase


def _sines(amplitude, period, phase, t):
    return jnp.sum(amplitude * jnp.sin(2 * jnp.pi * t / period + phase))


class AbstractPerturbation(eqx.Module):
    """Short-period motion of A relative to its carrier, superposed in `Composite`.

    `offset(t)` is the displacement of A [m] in the carrier's body axes
    (forward, left, up) when `frame == "body"`, or in geographic axes
    (east, north, up) when `frame == "geographic"`. Offsets add (valid for the
    small angles of ship motion).
    """

    frame = "body"

    @abc.abstractmethod
    def offset(self, t: ScalarLike) -> Vector3:
        """Displacement of A [m] in the perturbation's `frame`."""


class Roll(AbstractPerturbation):
    """Roll of the carrier about its forward axis, seen at a lever arm.

    $\theta(t) = \\sum_k \theta_k \\sin(2\\pi t/T_k + \\phi_k)$ (multi-sine with
    arrays); A at body position `lever` from the roll centre moves by
    $R_x(\theta)\\,l - l$ (exact rotation, not linearised).

    **Arguments:**

    - `amplitude`: roll amplitude(s) [deg], >= 0.
    - `period`: period(s) [s], > 0 (ship roll: 5-20 s).
    - `phase`: phase(s) [rad].
    - `lever`: (forward, left, up) position of A relative to the roll centre [m].
    """

    amplitude: Array
    period: Array
    phase: Array
    lever: Vector3

    def __init__(self, amplitude, period, phase=0.0, lever=(0.0, 0.0, 10.0)):
        self.amplitude, self.period, self.phase = _multisine_arrays(
            amplitude, period, phase, "amplitude", "deg"
        )
        lever = as_float("lever", lever)
        if lever.shape != (3,):
            raise ValueError(f"`lever` must have shape (3,), got {lever.shape}.")
        self.lever = check("lever", lever, jnp.all(jnp.isfinite(lever)), "real [m]")

    def angle(self, t: ScalarLike) -> Scalar:
        """Roll angle [rad], positive to port-up (right-handed about forward)."""
        return jnp.deg2rad(_sines(self.amplitude, self.period, self.phase, t))

    def offset(self, t):
        th = self.angle(t)
        c, s = jnp.cos(th), jnp.sin(th)
        f, left, u = self.lever[0], self.lever[1], self.lever[2]
        return jnp.stack([0.0 * f, left * (c - 1) - u * s, left * s + u * (c - 1)])


class Pitch(Roll):
    """Pitch of the carrier about its left (athwartship) axis, seen at a lever
    arm: as `Roll`, rotating about the left axis (positive: bow down,
    right-handed). Arguments as `Roll`; `lever` default 20 m forward."""

    def __init__(self, amplitude, period, phase=0.0, lever=(20.0, 0.0, 0.0)):
        super().__init__(amplitude, period, phase, lever)

    def offset(self, t):
        th = self.angle(t)
        c, s = jnp.cos(th), jnp.sin(th)
        f, left, u = self.lever[0], self.lever[1], self.lever[2]
        return jnp.stack([f * (c - 1) + u * s, 0.0 * left, -f * s + u * (c - 1)])


class Heave(AbstractPerturbation):
    """Vertical oscillation of A: $h(t) = \\sum_k h_k\\sin(2\\pi t/T_k + \\phi_k)$
    along the radial (|R| varies, so the model sees $\\dot v \\cdot n \ne 0$).

    **Arguments:** `amplitude` [m] >= 0, `period` [s] > 0, `phase` [rad]
    (scalars or equal-length arrays).
    """

    amplitude: Array
    period: Array
    phase: Array

    def __init__(self, amplitude, period, phase=0.0):
        self.amplitude, self.period, self.phase = _multisine_arrays(
            amplitude, period, phase, "amplitude", "m"
        )

    def offset(self, t):
        h = _sines(self.amplitude, self.period, self.phase, t)
        return jnp.stack([0.0 * h, 0.0 * h, h])


class Vibration(AbstractPerturbation):
    r"""Machinery vibration of A: $\sum_k a_k \sin(2\pi f_k t + \phi_k)$ with
    a displacement amplitude vector $a_k$ in body axes.

    **Arguments:**

    - `amplitude`: (k, 3) displacement amplitudes (forward, left, up) [m].
    - `frequency`: (k,) frequencies [Hz], > 0.
    - `phase`: (k,) phases [rad].
    """

    amplitude: Array
    frequency: Array
    phase: Array

    def __init__(self, amplitude, frequency, phase=0.0):
        amplitude = jnp.atleast_2d(as_float("amplitude", amplitude))
        frequency = jnp.atleast_1d(as_float("frequency", frequency))
        if amplitude.shape != frequency.shape + (3,):
            raise ValueError(
                "`amplitude` must have shape (k, 3) for k = len(frequency); got "
                f"{amplitude.shape} and {frequency.shape}."
            )
        self.amplitude = check(
            "amplitude", amplitude, jnp.all(jnp.isfinite(amplitude)), "real [m]"
        )
        self.frequency = check(
            "frequency",
            frequency,
            jnp.all(jnp.isfinite(frequency) & (frequency > 0)),
            "> 0 Hz",
        )
        phase = jnp.broadcast_to(
            jnp.atleast_1d(as_float("phase", phase)), frequency.shape
        )
        self.phase = check("phase", phase, jnp.all(jnp.isfinite(phase)), "real [rad]")

    def offset(self, t):
        s = jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)
        return jnp.sum(self.amplitude * s[:, None], axis=0)


class GeographicDisturbance(AbstractPerturbation):
    r"""A realised horizontal disturbance (e.g. `realise_lines(spectrum, key)`)
    as Earth-relative displacement of A in East/North: the displacement is the
    exact double integral of the multi-sine acceleration, $x = -\sum c_k
    e^{iW_kt}/W_k^2$ (East + i North).

    **Arguments:**

    - `multisine`: a `MultiSine` (complex acceleration [m/s^2], East + i North).
    """

    frame = "geographic"
    multisine: eqx.Module

    def offset(self, t):
        x = self.multisine.displacement(t)
        return jnp.stack([jnp.real(x), jnp.imag(x), jnp.zeros(())])


class Composite(AbstractMotion):
    """A carrier with short-period motions of A superposed: roll, pitch, heave,
    vibration, realised disturbances.

    The offsets are summed; the horizontal part is carried onto the sphere
    along a great circle from the carrier's point (exponential map) and the
    vertical part changes the radius, so without vertical offsets |R| stays
    the carrier's. Velocity and acceleration are exact derivatives.

    `psi` is the carrier's plus a closed-form first-order correction for the
    longitude offset, $-[\\delta\\lambda\\sin\varphi]_0^t$; what it leaves is
    bounded by $\\Omega |\\delta|/R$ times the offset's period (~1e-11 rad for a
    10 m lever arm and 10 s roll) plus $O(|\\delta|^2/R^2)$.

    **Arguments:**

    - `carrier`: the motion of the carrier (any `AbstractMotion`).
    - `perturbations`: a tuple of `AbstractPerturbation`.
    """

    carrier: AbstractMotion
    perturbations: tuple

    def __init__(self, carrier: AbstractMotion, perturbations=()):
        if not isinstance(carrier, AbstractMotion):
            raise ValueError(f"`carrier` must be an AbstractMotion, got {carrier!r}.")
        perturbations = tuple(perturbations)
        for p in perturbations:
            if not isinstance(p, AbstractPerturbation):
                raise ValueError(f"`perturbations` must hold perturbations, got {p!r}.")
        self.carrier = carrier
        self.perturbations = perturbations

    @property
    def earth(self) -> Earth:
        return self.carrier.earth

    def _offsets(self, t):
        body = jnp.zeros(3)
        geo = jnp.zeros(3)
        for p in self.perturbations:
            if p.frame == "geographic":
                geo = geo + p.offset(t)
            else:
                body = body + p.offset(t)
        return body, geo

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        c = self.carrier.position(t)
        r = jnp.linalg.norm(c)
        nc = c / r
        fwd = self.carrier.forward(t)
        left = jnp.cross(nc, fwd)
        lat, lon_in = _latlon(c)
        east, north = _east_north(lon_in, lat)
        body, geo = self._offsets(t)
        tangent = body[0] * fwd + body[1] * left + geo[0] * east + geo[1] * north
        return (r + body[2] + geo[2]) * _exp_map(nc, tangent, r)

    def forward(self, t: ScalarLike) -> Vector3:
        return self.carrier.forward(t)

    def _dlon_sinlat(self, t):
        lat_c, lon_c = _latlon(self.carrier.position(t))
        _, lon_a = _latlon(self.position(t))
        return _wrap(lon_a - lon_c) * jnp.sin(lat_c)

    def psi(self, t: ScalarLike) -> Scalar:
        t = as_scalar("t", t)
        return (
            self.carrier.psi(t)
            - self._dlon_sinlat(t)
            + self._dlon_sinlat(jnp.zeros_like(t))
        )


def ship_scenario(
    lat: ScalarLike = 45.0,
    lon: ScalarLike = 0.0,
    heading: ScalarLike = 0.0,
    speed: ScalarLike = 10.0,
    speed_change: ScalarLike = 5.0,
    speed_change_start: ScalarLike = 600.0,
    speed_change_duration: ScalarLike = 120.0,
    turn: ScalarLike = 90.0,
    turn_start: ScalarLike = 1800.0,
    turn_rate: ScalarLike = 0.5,
    turn_ramp: ScalarLike = 30.0,
    roll_period: ScalarLike = 10.0,
    roll_amplitude: ScalarLike = 5.0,
    roll_lever: tuple = (0.0, 0.0, 10.0),
    earth: Earth | None = None,
) -> Composite:
    """The one-hour ship scenario used by the later models and benchmarks.

    A ship at `lat` [deg N] heading `heading` [deg] at `speed` [m/s] on a great
    circle speeds up by `speed_change` [m/s] from `speed_change_start` [s] over
    `speed_change_duration` [s], turns by `turn` [deg] from `turn_start` [s] at
    `turn_rate` [deg/s] with `turn_ramp` [s] ramps, and rolls with
    `roll_amplitude` [deg] and `roll_period` [s], seen at `roll_lever` [m]
    (forward, left, up) from the roll centre. All accelerations are C^1 in
    time (quintic smoothsteps); everything happens within the first hour.

    **Returns:** a `Composite` of a `Course` and a `Roll`.
    """
    course = Course(
        lat,
        lon,
        heading,
        speed,
        (SpeedChange(speed_change_start, speed_change, speed_change_duration),),
        (Turn(turn_start, turn, turn_rate, turn_ramp),),
        earth,
    )
    return Composite(course, (Roll(roll_amplitude, roll_period, 0.0, roll_lever),))


# --------------------------------------------------------------------------
# Recorded trajectories
# --------------------------------------------------------------------------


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
        self.earth = default_earth(earth)

    def _fixed(self, t):
        m = _natural_spline_m(self.times, self.samples)
        return _spline_eval(self.times, self.samples, m, t)

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        lat, lon, h = self._fixed(t)
        return (self.earth.R + h) * geocentric_unit(lat, lon + self.earth.Omega * t)

    def forward(self, t: ScalarLike) -> Vector3:
        # Along the Earth-relative track; North when (nearly) at rest.
        t = jnp.asarray(t, dtype=float)
        (lat, lon, _), (dlat, dlon, _) = jax.jvp(self._fixed, (t,), (jnp.ones_like(t),))
        east, north = _east_north(lon + self.earth.Omega * t, lat)
        ve, vn = dlon * jnp.cos(lat), dlat
        sp2 = ve**2 + vn**2
        moving = sp2 > 1e-30
        sp = jnp.sqrt(jnp.where(moving, sp2, 1.0))
        return (
            jnp.where(moving, ve / sp, 0.0) * east
            + jnp.where(moving, vn / sp, 1.0) * north
        )

    def _psi_breakpoints(self) -> Array:
        return self.times


__all__ = [
    "AbstractMotion",
    "AbstractPerturbation",
    "AtRest",
    "Composite",
    "Course",
    "GeographicDisturbance",
    "GreatCircleCourse",
    "Heave",
    "Pitch",
    "RecordedTrack",
    "Roll",
    "Vibration",
    "ship_scenario",
    "HorizontalKinematics",
    "RhumbLine",
    "SpeedChange",
    "Turn",
    "geocentric_unit",
    "great_circle",
]
