"""Courses on the rotating Earth: great circles, manoeuvring courses with
turns and speed changes, rhumb lines (loxodromes).
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Array, Scalar, ScalarLike, Vector3
from .._frames import east_north, exp_map, geocentric_unit, rot_z
from .._validate import check, constrained, finite
from ._base import (
    AbstractEarthFixedMotion,
    AbstractMotion,
    _integral,
    _latitude,
    is_zero,
)
from ._earth import Earth, default_earth


def _smoothstep(x):
    """Quintic smoothstep: 0 for x <= 0, 1 for x >= 1, C^2 (so manoeuvre
    accelerations built from its derivative are C^1). The pieces are selected
    by `where`, not `clip`: at the ends JAX's derivative of a clip or maximum
    averages the two sides, which under jit halved the heading rate at the end
    of a turn's ramp; `where` gives the one-sided (outer) derivative."""
    inner = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    return jnp.where(x <= 0.0, 0.0, jnp.where(x >= 1.0, 1.0, inner))


def _smoothstep_integral(x):
    """$\\int_0^x$ smoothstep, exact for all x (slope 1 beyond x = 1);
    pieces by `where` (see `_smoothstep`)."""
    inner = x**4 * (2.5 - 3.0 * x + x**2)
    return jnp.where(x <= 0.0, 0.0, jnp.where(x >= 1.0, x - 0.5, inner))


def _smoothstep_rate(x):
    """Derivative of the quintic smoothstep, $30x^2(1 - x)^2$ on [0, 1], else 0."""
    inner = 30.0 * x**2 * (1.0 - x) ** 2
    return jnp.where((x <= 0.0) | (x >= 1.0), 0.0, inner)


# The fields every course shares: start point, heading, speed, speed changes.
_COURSE_CONSTRAINTS = {
    "lat_deg": ("deg", "[-90, 90]", "geocentric start latitude, `lat`"),
    "lon_deg": ("deg", "(-inf, inf)", "start longitude, `lon`"),
    "heading_deg": ("deg", "(-inf, inf)", "initial heading clockwise from North"),
    "speed": ("m/s", "[0, inf)", "initial speed over ground"),
    "sc_start": ("s", "(-inf, inf)", "start of each speed change"),
    "sc_delta": ("m/s", "(-inf, inf)", "size of each speed change"),
    "sc_duration": ("s", "(0, inf)", "duration of each speed change"),
}


class SpeedChange(eqx.Module):
    """A smooth change of speed: $V \\to V + \\Delta V$ along a quintic smoothstep.

    **Arguments:**

    - `start`: time the change begins [s].
    - `delta`: speed change [m/s] (negative: slowing down).
    - `duration`: time the change takes [s], > 0. The along-track acceleration
        peaks at $1.875\\,\\Delta V/\\mathrm{duration}$ and is C^1 in time.
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "start": ("s", "(-inf, inf)", "time the change begins"),
        "delta": ("m/s", "(-inf, inf)", "speed change"),
        "duration": ("s", "(0, inf)", "time the change takes"),
    }

    start: Scalar
    delta: Scalar
    duration: Scalar

    def __init__(self, start: ScalarLike, delta: ScalarLike, duration: ScalarLike):
        # Each field against its constraint (`__constraints__`, stated once).
        self.start = constrained(SpeedChange, "start", start)
        self.delta = constrained(SpeedChange, "delta", delta)
        self.duration = constrained(SpeedChange, "duration", duration)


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

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "start": ("s", "(-inf, inf)", "time the rate starts to build up"),
        "angle": ("deg", "(-inf, inf)", "total heading change"),
        "rate": ("deg/s", "(0, inf)", "plateau turn rate"),
        "ramp": ("s", "(0, inf)", "duration of the rate build-up and roll-out"),
    }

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
        # Each field against its constraint (`__constraints__`, stated once).
        self.start = constrained(Turn, "start", start)
        self.angle = constrained(Turn, "angle", angle)
        self.rate = constrained(Turn, "rate", rate)
        self.ramp = constrained(Turn, "ramp", ramp)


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

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        **_COURSE_CONSTRAINTS,
        "turn_start": ("s", "(-inf, inf)", "start of each turn"),
        "turn_angle": ("deg", "(-inf, inf)", "heading change of each turn"),
        "turn_rate": ("deg/s", "(0, inf)", "plateau rate of each turn"),
        "turn_ramp": ("s", "(0, inf)", "rate build-up time of each turn"),
    }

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

    def undisturbed_reason(self) -> str | None:
        if is_zero(self.sc_delta) and is_zero(self.turn_angle):
            return "a Course without speed changes or turns"
        return None

    def breakpoints(self) -> Array:
        """The starts and ends of the speed changes and of the turns' ramps
        (roll-in and roll-out) [s]."""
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
        east, north = east_north(lon, lat)
        return geocentric_unit(lat, lon), east, north

    def _n_fixed(self, t):
        n0, e0, u0 = self._frame0()
        p = self.planar(t)
        return exp_map(n0, p[0] * e0 + p[1] * u0, self.earth.R)

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return self.earth.R * rot_z(self.earth.Omega * t, self._n_fixed(t))

    def n(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return rot_z(self.earth.Omega * t, self._n_fixed(t))

    def forward(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        n0, e0, u0 = self._frame0()
        p = self.planar(t)
        chi = self.heading_at(t)
        # The image of the planar heading under the map's differential.
        _, f = jax.jvp(
            lambda q: exp_map(n0, q[0] * e0 + q[1] * u0, self.earth.R),
            (p,),
            (jnp.stack([jnp.sin(chi), jnp.cos(chi)]),),
        )
        return rot_z(self.earth.Omega * t, f / jnp.linalg.norm(f))


def course_without_turns(
    lat: ScalarLike,
    lon: ScalarLike = 0.0,
    heading: ScalarLike = 0.0,
    speed: ScalarLike = 10.0,
    speed_changes: tuple[SpeedChange, ...] = (),
    earth: Earth | None = None,
) -> Course:
    """A `Course` without turns: a great circle, exact for any speed profile,
    computed as `Course` computes every course (the planar path by
    Gauss-Legendre quadrature, then mapped onto the sphere); see `Course` for
    the arguments. The same track in closed form, cheaper to simulate and
    differentiate through, is `GreatCircleCourse`; this one shares `Course`'s
    pytree structure, so it batches with courses that do turn.

    `great_circle` is its former name, kept as an alias.
    """
    return Course(lat, lon, heading, speed, speed_changes, (), earth)


# The name before `course_without_turns`.
great_circle = course_without_turns


class GreatCircleCourse(AbstractEarthFixedMotion):
    """A great-circle course with smooth speed changes, in CLOSED FORM: the
    same track as `course_without_turns` (a `Course` without turns), but position,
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

    **Arguments:** as `course_without_turns`: `lat`, `lon` [deg] (geocentric, at
    t = 0), `heading` [deg, clockwise from North], `speed` [m/s] >= 0,
    `speed_changes` (a tuple of `SpeedChange`), `earth`.

    `steady()` is the same course at the constant initial speed: the
    undisturbed carrier, with the same pytree structure (the natural
    `reference` of a `TimeScenario`, simulated in one batch with it).
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = _COURSE_CONSTRAINTS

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
        e0, u0 = east_north(lon, lat)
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
        return rot_z(self.earth.Omega * t, p / self.earth.R)

    def forward(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        return rot_z(self.earth.Omega * t, self._axes(t)[1])

    def undisturbed_reason(self) -> str | None:
        if is_zero(self.sc_delta):
            return "a GreatCircleCourse without speed changes"
        return None

    def breakpoints(self) -> Array:
        """The starts and ends of the speed changes [s]."""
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

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = _COURSE_CONSTRAINTS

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
        east, north = east_north(lon + self.earth.Omega * t, lat)
        chi = jnp.deg2rad(self.heading_deg)
        return jnp.sin(chi) * east + jnp.cos(chi) * north

    def breakpoints(self) -> Array:
        """The starts and ends of the speed changes [s]."""
        return jnp.concatenate([self.sc_start, self.sc_start + self.sc_duration])
