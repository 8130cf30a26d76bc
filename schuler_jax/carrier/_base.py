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
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

from .._custom_types import Array, Scalar, ScalarLike, Vector3
from .._frames import cis, east_north, geocentric_unit, latlon, rot_z, wrap
from .._quadrature import panel_nodes
from .._validate import as_scalar, check, finite
from ._earth import Earth, default_earth

# Gauss-Legendre nodes for the per-interval quadratures (psi, and the planar
# development of a manoeuvring course). The integrands are analytic on each
# interval and vary slowly (minutes), so 24 nodes is far beyond convergence.
_GL_N = 24

# Below this distance from the polar axis (as sin of colatitude) East/North are
# undefined; quantities referring to them fail with a message instead of NaN.
_POLE_EPS = 1e-9


def _segment_quadrature(integrand, edges, t):
    """$\\int_0^t$ integrand, by Gauss-Legendre on each interval between `edges`."""
    t = jnp.asarray(t, dtype=float)
    lo = jnp.minimum(0.0, t)
    hi = jnp.maximum(0.0, t)
    cut = jnp.clip(jnp.sort(edges), lo, hi)
    e = jnp.concatenate([lo[None], cut, hi[None]])
    nodes, weights = panel_nodes(e[:-1], e[1:], _GL_N)
    values = jax.vmap(integrand)(nodes.ravel())
    total = jnp.tensordot(weights.ravel(), values, axes=1)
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


def _pole_guard(value, rho2, what: str):
    return eqx.error_if(
        value,
        rho2 < _POLE_EPS**2,
        f"{what}: the suspension point is at a pole, where East/North (and so "
        "`psi`, `lon`, `to_east_north`) are undefined. The inertial kinematics "
        "(`position`, `velocity`, `acceleration`) remain valid there.",
    )


ArrayLikeC = Array | complex | float


def is_zero(x) -> bool:
    """Whether `x` is concretely all zeros (False for traced values: a check
    that cannot tell gives the benefit of the doubt)."""
    try:
        return not bool(jnp.any(jnp.asarray(x) != 0))
    except jax.errors.ConcretizationTypeError:
        return False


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
    # Whether `horizontal` is a closed form of this class (psi included), which
    # the linear solvers then use instead of carrying psi themselves. Set
    # automatically for a class that defines its own `horizontal` (a closed
    # form, or user-supplied forcing), unless the class sets it explicitly.
    closed_form_horizontal: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if (
            "horizontal" in cls.__dict__
            and "closed_form_horizontal" not in cls.__dict__
        ):
            cls.closed_form_horizontal = True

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
        lat, lon_in = latlon(self.position(t))
        return east_north(lon_in, lat)[1]

    def case_angular_velocity(self, t: ScalarLike) -> Vector3:
        r"""Inertial angular velocity $\omega_{case}$ of the instrument's case
        [rad/s]: the carrier's body axes (`forward`, left $= n\times$ forward,
        up $= n$), which turn with the Earth, the transport over the sphere and
        the heading, plus the roll and pitch of the carrier where the motion
        has them (`Composite`). The rate a case-referenced damper acts against
        (`GyroPendulum.damping_reference`) and a turn-rate cut-off of the
        erection reads.

        Default: the rate of the orthonormal frame
        $(f, l, n)$ at A, $\omega = \tfrac12\sum_i b_i\times\dot b_i$
        (exact for a rigid frame), by forward-mode differentiation of `n` and
        `forward` (the latter made perpendicular to $n$). Its horizontal part
        is exactly $n\times\dot n$, the rate of the non-twisting level frame;
        its vertical part, $\omega\cdot n$, is the inertial yaw rate
        ($\Omega\sin\varphi$ at rest, plus the turn rate).
        """
        t = jnp.asarray(t, dtype=float)

        def frame(s):
            n = self.n(s)
            f = self.forward(s)
            f = f - jnp.dot(f, n) * n
            return n, f / jnp.linalg.norm(f)

        (n, f), (nd, fd) = jax.jvp(frame, (t,), (jnp.ones_like(t),))
        left, left_dot = jnp.cross(n, f), jnp.cross(nd, f) + jnp.cross(n, fd)
        return 0.5 * (jnp.cross(f, fd) + jnp.cross(left, left_dot) + jnp.cross(n, nd))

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

    def undisturbed_reason(self) -> str | None:
        """Why this motion carries no disturbance at all (no manoeuvre, no
        perturbation), or None: it does, or cannot tell (traced values, or a
        motion type that does not say). Objectives use it to refuse a scenario
        with nothing to optimise."""
        return None

    def breakpoints(self) -> Array:
        """Times [s] where the acceleration of A or one of its low time
        derivatives has a kink or a jump (the starts and ends of manoeuvre
        ramps). The simulators step onto them, so that no solver stage
        straddles one (a straddled kink costs a method its order). Any order,
        duplicates allowed. Default: none (a smooth motion)."""
        return jnp.zeros((0,))

    def harmonic_frequencies(self) -> Array:
        """Angular frequencies $\\omega_k$ [rad/s], shape `(k,)`, of the
        harmonic lines of A's motion that the exponential solver `FastGyro`
        propagates exactly (each line an oscillator inside its linear part), so
        that its step is set by the slow dynamics and not by the line (a 50 Hz
        machinery vibration). Their contribution to the kinematics is
        `harmonic_kinematics`. Default: none (shape `(0,)`), and the solver
        treats the whole motion as forcing, as before."""
        return jnp.zeros((0,))

    def harmonic_kinematics(self, t: ScalarLike) -> tuple[Array, Array]:
        """The lines' part of A's inertial velocity and acceleration at `t` [s],
        as coefficients of $\\cos\\omega_k t$ and $\\sin\\omega_k t$: arrays
        `V`, `A` of shape `(k, 2, 3)` [m/s, m/s^2] with
        $v_{lines}(t) = \\sum_k V_{k0}(t)\\cos\\omega_k t + V_{k1}(t)\\sin\\omega_k t$
        (`harmonic_sum(V, harmonic_phasors(w, t))`), $\\dot v_{lines}$ likewise.
        The contract: the coefficients, and the rest `velocity(t) - v_lines(t)`,
        `acceleration(t) - a_lines(t)`, vary on the carrier's time scales
        only (the rest is what the solver's step resolves). Default: no lines.
        """
        del t
        return jnp.zeros((0, 2, 3)), jnp.zeros((0, 2, 3))

    def harmonic_case_rates(self, t: ScalarLike) -> Array:
        """The lines' part of `case_angular_velocity` at `t` [s], as
        coefficients `(k, 2, 3)` [rad/s] of $\\cos\\omega_k t$, $\\sin\\omega_k t$
        at the `harmonic_frequencies` (the same contract as
        `harmonic_kinematics`: the coefficients and the rest vary on the
        carrier's time scales). Default: zero coefficients (no line turns the
        case)."""
        del t
        k = self.harmonic_frequencies().shape[0]
        return jnp.zeros((k, 2, 3))

    def _psi_breakpoints(self) -> Array:
        """Times [s] where a profile of the motion is not analytic (quadrature
        interval edges for `psi`). Default: `breakpoints()`."""
        return self.breakpoints()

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
        lat, lon_in = latlon(r)
        east, north = east_north(lon_in, lat)
        psi = self.psi(t)
        rot = cis(-psi)
        return HorizontalKinematics(
            v=jax.lax.complex(v @ east, v @ north) * rot,
            vdot=jax.lax.complex(a @ east, a @ north) * rot,
            psi=psi,
            lat=lat,
            lon=wrap(lon_in - self.earth.Omega * t),
            twist=self.twist(t),
        )

    def to_east_north(self, z: ArrayLikeC, t: ScalarLike) -> Array:
        """Transported-frame complex horizontal vector -> East + i North."""
        return cis(self.psi(t)) * jnp.asarray(z, dtype=complex)

    def from_east_north(self, z: ArrayLikeC, t: ScalarLike) -> Array:
        """East + i North complex horizontal vector -> transported frame."""
        return cis(-self.psi(t)) * jnp.asarray(z, dtype=complex)


def harmonic_phasors(omega: Array, t: ScalarLike) -> Array:
    """$(\\cos\\omega_k t, \\sin\\omega_k t)$ of the lines at angular
    frequencies `omega` [rad/s] at time `t` [s], shape `(k, 2)`: the state of
    the lines' oscillators, which `harmonic_sum` turns into kinematics."""
    ph = omega * jnp.asarray(t, dtype=float)
    return jnp.stack([jnp.cos(ph), jnp.sin(ph)], axis=-1)


def harmonic_sum(coefficients: Array, u: Array) -> Vector3:
    """$\\sum_k C_{k0} u_{k0} + C_{k1} u_{k1}$: the lines' part of a 3-vector
    from its coefficients `(k, 2, 3)` (`AbstractMotion.harmonic_kinematics`)
    and the oscillator state `u`, shape `(k, 2)` (`harmonic_phasors`); linear
    in `u`."""
    return jnp.einsum("kjc,kj->c", coefficients, u)


def _twist_integrand(motion, s):
    return motion.twist(s)


def _latitude(name: str, value) -> Array:
    lat = finite(name, value, "deg")
    return check(name, lat, jnp.abs(lat) <= 90, "in [-90, 90] deg")


class AtRest(AbstractMotion):
    """A at rest on the rotating Earth at geocentric latitude `lat` [deg] and
    longitude `lon` [deg]: uniform circular motion about the polar axis,
    $|v| = \\Omega R \\cos(\\mathrm{lat})$, centripetal $\\dot v$. Closed forms
    throughout, including $\\psi = -\\Omega t \\sin(\\mathrm{lat})$.
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "lat_deg": ("deg", "[-90, 90]", "geocentric latitude, `lat`"),
        "lon_deg": ("deg", "(-inf, inf)", "longitude, `lon`"),
    }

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

    def undisturbed_reason(self) -> str | None:
        return "at rest (no manoeuvre, no perturbation)"

    def case_angular_velocity(self, t: ScalarLike) -> Vector3:
        r"""The Earth's rotation, $\Omega\hat z$ [rad/s] (the body axes are
        East/North/up, fixed to the Earth)."""
        w = self.earth.Omega * jnp.ones_like(jnp.asarray(t, dtype=float))
        return jnp.stack([jnp.zeros_like(w), jnp.zeros_like(w), w])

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
        rot = cis(-psi)
        zero = jnp.zeros_like(wR)
        return HorizontalKinematics(
            v=jax.lax.complex(wR, zero) * rot,
            vdot=jax.lax.complex(zero, self.earth.Omega * wR * jnp.sin(lat)) * rot,
            psi=psi,
            lat=lat,
            lon=wrap(jnp.deg2rad(self.lon_deg)),
            twist=self.twist(t),
        )


class AbstractEarthFixedMotion(AbstractMotion):
    """A motion given in closed form in Earth-fixed axes: subclasses implement
    `_fixed(t)`, the Earth-fixed position $p$, $\\dot p$, $\\ddot p$
    [m, m/s, m/s^2]. The inertial kinematics follow exactly from the rotation
    about the polar axis, $R = \\mathrm{Rot}_z(\\Omega t)p$,
    $v = \\mathrm{Rot}_z(\\Omega t)[\\dot p + \\Omega\\hat z\\times p]$,
    $\\dot v = \\mathrm{Rot}_z(\\Omega t)[\\ddot p + 2\\Omega\\hat z\\times\\dot p +
    \\Omega\\hat z\\times(\\Omega\\hat z\\times p)]$ (no autodiff)."""

    @abc.abstractmethod
    def _fixed(self, t: ScalarLike) -> tuple[Vector3, Vector3, Vector3]:
        """Earth-fixed $p$, $\\dot p$, $\\ddot p$ at time `t` [m, m/s, m/s^2]."""

    def position(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, _, _ = self._fixed(t)
        return rot_z(self.earth.Omega * t, p)

    def velocity(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, pd, _ = self._fixed(t)
        w = self.earth.Omega * jnp.array([0.0, 0.0, 1.0])
        return rot_z(self.earth.Omega * t, pd + jnp.cross(w, p))

    def acceleration(self, t: ScalarLike) -> Vector3:
        t = jnp.asarray(t, dtype=float)
        p, pd, pdd = self._fixed(t)
        w = self.earth.Omega * jnp.array([0.0, 0.0, 1.0])
        a = pdd + 2 * jnp.cross(w, pd) + jnp.cross(w, jnp.cross(w, p))
        return rot_z(self.earth.Omega * t, a)


def local_axes(
    motion: AbstractMotion, t: ScalarLike
) -> tuple[Vector3, Vector3, Vector3]:
    """The local geocentric vertical $n = R/|R|$ and the unit East and North
    vectors at A at time `t` [s], inertial axes (East = $\\hat z\\times n$
    normalised; undefined at the poles)."""
    R = motion.position(t)
    n = R / jnp.linalg.norm(R)
    # Inertial z is the polar axis: east = z x n, normalised.
    z = jnp.array([0.0, 0.0, 1.0])
    east = jnp.cross(z, n)
    east = east / jnp.linalg.norm(east)
    return n, east, jnp.cross(n, east)
