"""Short-period perturbations of a carrier (roll, pitch, heave, vibration,
geographic disturbances), their composition with a base motion, and the
canonical ship scenario; `DisturbedRest`, a realised disturbance at rest in
closed form.
"""

import abc
import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._custom_types import Scalar, ScalarLike, Vector3
from .._frames import east_north, exp_map, geocentric_unit, latlon, wrap
from .._validate import as_float, as_scalar, check
from ._base import AbstractEarthFixedMotion, AbstractMotion, AtRest, is_zero
from ._courses import Course, SpeedChange, Turn
from ._earth import Earth
from ._spectrum import MultiSine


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

    @abc.abstractmethod
    def is_zero(self) -> bool:
        """Whether the perturbation concretely moves nothing (all amplitudes
        zero); False where it cannot tell (traced values)."""

    def angular_velocity(self, t: ScalarLike) -> Vector3:
        """The rate at which the perturbation turns the carrier's body [rad/s],
        in the carrier's body axes (forward, left, up): nonzero for a rotation
        (`Roll`, `Pitch`), which turns the instrument's case with it
        (`Composite.case_angular_velocity`). Default: zero (a translation)."""
        return jnp.zeros(3) * jnp.asarray(t, dtype=float)

    def harmonic_rates(self) -> Array:
        r"""The lines of `angular_velocity` at the frequencies of
        `harmonic_lines`: coefficients `(k, 2, 3)` [rad/s] (body axes) of
        $\cos\omega_k t$, $\sin\omega_k t$. Default: zeros (no rotation)."""
        return jnp.zeros(self.harmonic_lines()[1].shape)

    def harmonic_lines(self) -> tuple[Array, Array]:
        r"""The lines of the offset that `FastGyro` propagates exactly:
        angular frequencies $\omega_k$ [rad/s], shape `(k,)`, and coefficients
        $P$ [m], shape `(k, 2, 3)`, in the perturbation's `frame`, with
        $\delta_{lines}(t) = \sum_k P_{k0}\cos\omega_k t + P_{k1}\sin\omega_k t$
        (constant coefficients). `Composite` carries them into the inertial
        kinematics (`AbstractMotion.harmonic_kinematics`). Default: none (the
        offset is forcing that the solver's step resolves)."""
        return jnp.zeros((0,)), jnp.zeros((0, 2, 3))


class AbstractRotation(AbstractPerturbation):
    r"""A multi-sine rotation of the carrier about one of its body axes, seen at
    a lever arm: the shared fields and validation of `Roll` and `Pitch`, whose
    `offset` says about which axis it turns.

    $\theta(t) = \sum_k \theta_k \sin(2\pi t/T_k + \phi_k)$ [deg] (multi-sine
    with arrays).
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "amplitude": ("deg", "[0, inf)", "rotation amplitude of each sine"),
        "period": ("s", "(0, inf)", "period of each sine"),
        "phase": ("rad", "(-inf, inf)", "phase of each sine"),
        "lever": ("m", "(-inf, inf)", "position of A from the rotation centre"),
    }

    amplitude: eqx.AbstractVar[Array]
    period: eqx.AbstractVar[Array]
    phase: eqx.AbstractVar[Array]
    lever: eqx.AbstractVar[Vector3]

    def is_zero(self) -> bool:
        return is_zero(self.amplitude)

    _axis: ClassVar[int]

    def angle(self, t: ScalarLike) -> Scalar:
        """Rotation angle [rad] (right-handed about the body axis)."""
        return jnp.deg2rad(_sines(self.amplitude, self.period, self.phase, t))

    def offset(self, t):
        return _rotated(self.lever, self.angle(t), self._axis)

    def rate(self, t: ScalarLike) -> Scalar:
        r"""$\dot\theta(t)$ [rad/s], in closed form."""
        w = 2 * jnp.pi / self.period
        return jnp.deg2rad(jnp.sum(self.amplitude * w * jnp.cos(w * t + self.phase)))

    def angular_velocity(self, t: ScalarLike) -> Vector3:
        r"""$\dot\theta$ about the rotation's body axis [rad/s] (body axes)."""
        th = self.rate(t)
        return jnp.zeros(3, dtype=th.dtype).at[self._axis].set(th)

    def harmonic_rates(self) -> Array:
        r"""The rate's lines: $\dot\theta = \sum_k a_k\omega_k
        \cos(\omega_kt + \phi_k)$, each sine one line at its $\omega_k$
        (coefficients $a_k\omega_k\cos\phi_k$, $-a_k\omega_k\sin\phi_k$ about
        the body axis), exactly; for one sine the line $j = 1$ of
        `harmonic_lines`, the higher harmonics zero."""
        w, _ = self.harmonic_lines()
        a = jnp.deg2rad(self.amplitude) * 2 * jnp.pi / self.period
        coef = jnp.stack([a * jnp.cos(self.phase), -a * jnp.sin(self.phase)], -1)
        if self.amplitude.shape[0] == 1:
            coef = jnp.zeros((w.shape[0], 2)).at[0].set(coef[0])
        axis = jnp.zeros(3).at[self._axis].set(1.0)
        return coef[:, :, None] * axis[None, None, :]

    def harmonic_lines(self) -> tuple[Array, Array]:
        r"""The rotation's lines. The offset is
        $(\cos\theta - 1)\,p_c + \sin\theta\,p_s$ (`_rotation_vectors`).
        For one sine, $\theta = a\sin\chi$, $\chi = \omega t + \phi$, the
        Jacobi-Anger expansions
        $\sin\theta = 2\sum_{j\,odd} J_j(a)\sin j\chi$ and
        $\cos\theta = J_0(a) + 2\sum_{j\,even} J_j(a)\cos j\chi$ make it
        lines at $j\omega$, $j = 1..6$ (`_ROTATION_HARMONICS`; exact: the first
        left out is $2J_{7}(a) \approx 2(a/2)^7/7!$: 1.2e-13 of the lever
        for a 5 deg roll, 3.3e-8 for 30 deg; it stays forcing) plus the
        constant $(J_0(a) - 1)p_c$.
        For a multi-sine angle the products of its sines make combination
        tones: only the first-order lines $\theta_k\sin\chi_k\,p_s$ are
        reported, and the rest, second order in the angle, stays forcing."""
        pc, ps = _rotation_vectors(self.lever, self._axis)
        a = jnp.deg2rad(self.amplitude)
        w = 2 * jnp.pi / self.period
        phi = self.phase
        if a.shape[0] != 1:
            P = jnp.stack(
                [
                    a[:, None] * jnp.sin(phi)[:, None] * ps[None, :],
                    a[:, None] * jnp.cos(phi)[:, None] * ps[None, :],
                ],
                axis=1,
            )
            return w, P
        j = np.arange(1, _ROTATION_HARMONICS + 1)
        Jj = 2 * _bessel_j(j, a[0])
        odd = jnp.asarray(j % 2 == 1)
        j = jnp.asarray(j, dtype=w.dtype)
        vec = jnp.where(odd[:, None], ps[None, :], pc[None, :]) * Jj[:, None]
        c = jnp.where(odd, jnp.sin(j * phi[0]), jnp.cos(j * phi[0]))
        s = jnp.where(odd, jnp.cos(j * phi[0]), -jnp.sin(j * phi[0]))
        P = jnp.stack([c[:, None] * vec, s[:, None] * vec], axis=1)
        return j * w[0], P


# Harmonics of a one-sine rotation carried as lines (`harmonic_lines`).
_ROTATION_HARMONICS = 6


def _bessel_j(j: np.ndarray, a):
    r"""$J_j(a)$ for integer orders `j` >= 0 (static) by the power series
    $\sum_m (-1)^m (a/2)^{2m+j}/(m!(m+j)!)$, 20 terms: to round-off (1e-15)
    for $|a| \le 3$ rad; differentiable in `a`."""
    m = np.arange(20)
    log_den = np.array(
        [[math.lgamma(mm + 1) + math.lgamma(mm + jj + 1) for mm in m] for jj in j]
    )
    sign = (-1.0) ** m
    half = a / 2
    powers = half ** jnp.asarray(2 * m[None, :] + j[:, None], dtype=float)
    return jnp.sum(sign[None, :] * powers * jnp.exp(-log_den), axis=1)


def _rotation_vectors(lever, axis: int):
    r"""`(p_c, p_s)` with $R(\theta)\,l - l = (\cos\theta - 1)p_c +
    \sin\theta\,p_s$ about body axis `axis` (0: forward, 1: left)."""
    f, left, u = lever[0], lever[1], lever[2]
    zero = 0.0 * f
    if axis == 0:
        return jnp.stack([zero, left, u]), jnp.stack([zero, -u, left])
    return jnp.stack([f, zero, u]), jnp.stack([u, zero, -f])


def _rotated(lever, th, axis: int):
    """$R(\\theta)\\,l - l$ for a rotation by `th` [rad] about body axis `axis`
    (0: forward, 1: left), exactly (not linearised) [m]."""
    pc, ps = _rotation_vectors(lever, axis)
    return (jnp.cos(th) - 1) * pc + jnp.sin(th) * ps


def _rotation_fields(amplitude, period, phase, lever):
    amplitude, period, phase = _multisine_arrays(
        amplitude, period, phase, "amplitude", "deg"
    )
    lever = as_float("lever", lever)
    if lever.shape != (3,):
        raise ValueError(f"`lever` must have shape (3,), got {lever.shape}.")
    lever = check("lever", lever, jnp.all(jnp.isfinite(lever)), "real [m]")
    return amplitude, period, phase, lever


class Roll(AbstractRotation):
    r"""Roll of the carrier about its forward axis, seen at a lever arm.

    $\theta(t) = \sum_k \theta_k \sin(2\pi t/T_k + \phi_k)$ (multi-sine with
    arrays); A at body position `lever` from the roll centre moves by
    $R_x(\theta)\,l - l$ (exact rotation, not linearised). A one-sine roll
    is also six harmonic lines (`harmonic_lines`, Jacobi-Anger), which
    `FastGyro` propagates exactly: its step need not resolve the roll.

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
        self.amplitude, self.period, self.phase, self.lever = _rotation_fields(
            amplitude, period, phase, lever
        )

    # Positive roll: port up (right-handed about forward), R_x(theta) l - l.
    _axis: ClassVar[int] = 0


class Pitch(AbstractRotation):
    """Pitch of the carrier about its left (athwartship) axis, seen at a lever
    arm: as `Roll`, rotating about the left axis (positive: bow down,
    right-handed). Arguments as `Roll`; `lever` default 20 m forward."""

    amplitude: Array
    period: Array
    phase: Array
    lever: Vector3

    def __init__(self, amplitude, period, phase=0.0, lever=(20.0, 0.0, 0.0)):
        self.amplitude, self.period, self.phase, self.lever = _rotation_fields(
            amplitude, period, phase, lever
        )

    # Positive pitch: bow down (right-handed about left), R_y(theta) l - l.
    _axis: ClassVar[int] = 1


class Heave(AbstractPerturbation):
    r"""Vertical oscillation of A: $h(t) = \sum_k h_k\sin(2\pi t/T_k + \phi_k)$
    along the radial (|R| varies, so the model sees $\dot v \cdot n \ne 0$).
    Its sines are harmonic lines of the motion (`harmonic_lines`), which
    `FastGyro` propagates exactly.

    **Arguments:** `amplitude` [m] >= 0, `period` [s] > 0, `phase` [rad]
    (scalars or equal-length arrays).
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "amplitude": ("m", "[0, inf)", "heave amplitude of each sine"),
        "period": ("s", "(0, inf)", "period of each sine"),
        "phase": ("rad", "(-inf, inf)", "phase of each sine"),
    }

    amplitude: Array
    period: Array
    phase: Array

    def __init__(self, amplitude, period, phase=0.0):
        self.amplitude, self.period, self.phase = _multisine_arrays(
            amplitude, period, phase, "amplitude", "m"
        )

    def is_zero(self) -> bool:
        return is_zero(self.amplitude)

    def offset(self, t):
        h = _sines(self.amplitude, self.period, self.phase, t)
        return jnp.stack([0.0 * h, 0.0 * h, h])

    def harmonic_lines(self) -> tuple[Array, Array]:
        """Every sine: $\\omega_k = 2\\pi/T_k$, along up, $h_k\\sin\\phi_k$ and
        $h_k\\cos\\phi_k$ the coefficients of $\\cos\\omega_k t$,
        $\\sin\\omega_k t$: the offset is all lines (the change of gravity
        with the radius, $2 h g/R$, stays in the rest)."""
        up = jnp.array([0.0, 0.0, 1.0])
        P = jnp.stack(
            [
                (self.amplitude * jnp.sin(self.phase))[:, None] * up[None, :],
                (self.amplitude * jnp.cos(self.phase))[:, None] * up[None, :],
            ],
            axis=1,
        )
        return 2 * jnp.pi / self.period, P


class Vibration(AbstractPerturbation):
    r"""Machinery vibration of A: $\sum_k a_k \sin(2\pi f_k t + \phi_k)$ with
    a displacement amplitude vector $a_k$ in body axes (acceleration amplitude
    $(2\pi f_k)^2 |a_k|$). Its lines are harmonic lines of the motion
    (`harmonic_lines`), which `FastGyro` propagates exactly: its step need
    not resolve them.

    **Arguments:**

    - `amplitude`: (k, 3) displacement amplitudes (forward, left, up) [m].
    - `frequency`: (k,) frequencies [Hz], > 0.
    - `phase`: (k,) phases [rad].
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "amplitude": ("m", "(-inf, inf)", "displacement amplitude vectors"),
        "frequency": ("Hz", "(0, inf)", "frequency of each line"),
        "phase": ("rad", "(-inf, inf)", "phase of each line"),
    }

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

    def is_zero(self) -> bool:
        return is_zero(self.amplitude)

    def offset(self, t):
        s = jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)
        return jnp.sum(self.amplitude * s[:, None], axis=0)

    def harmonic_lines(self) -> tuple[Array, Array]:
        """Every line: $\\omega_k = 2\\pi f_k$ and
        $a_k\\sin(\\omega_k t + \\phi_k) = a_k\\sin\\phi_k\\cos\\omega_k t +
        a_k\\cos\\phi_k\\sin\\omega_k t$: the offset is all lines."""
        P = jnp.stack(
            [
                self.amplitude * jnp.sin(self.phase)[:, None],
                self.amplitude * jnp.cos(self.phase)[:, None],
            ],
            axis=1,
        )
        return 2 * jnp.pi * self.frequency, P


class GeographicDisturbance(AbstractPerturbation):
    r"""A realised horizontal disturbance (e.g. `realise_lines(spectrum, key)`)
    as Earth-relative displacement of A in East/North: the displacement is the
    exact double integral of the multi-sine acceleration, $x = -\sum c_k
    e^{iW_kt}/W_k^2$ (East + i North).

    **Arguments:**

    - `multisine`: a `MultiSine` (complex acceleration [m/s^2], East + i North).
    """

    frame = "geographic"
    multisine: MultiSine

    def is_zero(self) -> bool:
        return is_zero(self.multisine.c)

    def offset(self, t):
        x = self.multisine.displacement(t)
        return jnp.stack([jnp.real(x), jnp.imag(x), jnp.zeros(())])


class Composite(AbstractMotion):
    r"""A carrier with short-period motions of A superposed: roll, pitch, heave,
    vibration, realised disturbances.

    The offsets are summed; the horizontal part is carried onto the sphere
    along a great circle from the carrier's point (exponential map) and the
    vertical part changes the radius, so without vertical offsets |R| stays
    the carrier's. Velocity and acceleration are exact derivatives.

    `psi` is the carrier's plus a closed-form first-order correction for the
    longitude offset, $-[\delta\lambda\sin\varphi]_0^t$; what it leaves is
    bounded by $\Omega |\delta|/R$ times the offset's period (~1e-11 rad for a
    10 m lever arm and 10 s roll) plus $O(|\delta|^2/R^2)$.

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

    def undisturbed_reason(self) -> str | None:
        inner = self.carrier.undisturbed_reason()
        if inner is None or not all(p.is_zero() for p in self.perturbations):
            return None
        return inner + " with only zero-amplitude perturbations"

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
        lat, lon_in = latlon(c)
        east, north = east_north(lon_in, lat)
        body, geo = self._offsets(t)
        tangent = body[0] * fwd + body[1] * left + geo[0] * east + geo[1] * north
        return (r + body[2] + geo[2]) * exp_map(nc, tangent, r)

    def forward(self, t: ScalarLike) -> Vector3:
        return self.carrier.forward(t)

    def breakpoints(self) -> Array:
        """The carrier's (the perturbations are smooth)."""
        return self.carrier.breakpoints()

    def case_angular_velocity(self, t: ScalarLike) -> Vector3:
        r"""The carrier's (`AbstractMotion.case_angular_velocity`) plus the
        perturbations' rotations, $\sum_p B\,\omega_p$ ($B$: the carrier's
        body axes at its point, `AbstractPerturbation.angular_velocity` in
        them) [rad/s]. Exact for one rotation (the case's attitude is
        $B(t)R(\theta(t))$ and $R(\theta)$ keeps its axis); for a roll and a
        pitch together the sum is first order in the angles, as the offsets'
        sum is."""
        t = jnp.asarray(t, dtype=float)
        w = self.carrier.case_angular_velocity(t)
        body = [p.angular_velocity(t) for p in self.perturbations if p.frame == "body"]
        if not body:
            return w
        return w + self._axes(t)[0] @ sum(body[1:], body[0])

    def _lined(self):
        """`(perturbation, omega, P)` of each perturbation with lines
        (`AbstractPerturbation.harmonic_lines`, evaluated once)."""
        out = [(p, *p.harmonic_lines()) for p in self.perturbations]
        return [(p, w, P) for p, w, P in out if w.shape[0] > 0]

    def harmonic_frequencies(self) -> Array:
        """The carrier's lines, then those of the perturbations
        (`AbstractPerturbation.harmonic_lines`; `Vibration` reports its own)."""
        ws = [self.carrier.harmonic_frequencies()]
        ws += [w for _, w, _ in self._lined()]
        return jnp.concatenate(ws)

    def _axes(self, t):
        """The carrier's body axes (forward, left, up) and geographic axes
        (east, north, up) at its point, as the columns of two 3x3 matrices:
        the maps from a perturbation's offset to A's displacement, to first
        order in the offset (`position`'s exponential map)."""
        c = self.carrier.position(t)
        nc = c / jnp.linalg.norm(c)
        fwd = self.carrier.forward(t)
        lat, lon_in = latlon(c)
        east, north = east_north(lon_in, lat)
        body = jnp.stack([fwd, jnp.cross(nc, fwd), nc], axis=1)
        return body, jnp.stack([east, north, nc], axis=1)

    def harmonic_kinematics(self, t: ScalarLike) -> tuple[Array, Array]:
        r"""The lines' velocity and acceleration coefficients (see
        `AbstractMotion.harmonic_kinematics`). A line $\delta = P_0\cos\omega t
        + P_1\sin\omega t$ in axes $B(t)$ (the carrier's, turning slowly)
        moves A by $B\delta$ to first order in $|\delta|/R$, so
        $V_0 = \dot B P_0 + \omega B P_1$, $V_1 = \dot B P_1 - \omega B P_0$,
        $A_0 = (\ddot B - \omega^2 B) P_0 + 2\omega\dot B P_1$,
        $A_1 = (\ddot B - \omega^2 B) P_1 - 2\omega\dot B P_0$. What the first
        order leaves (the exponential map's curvature, a roll offset's
        $|\delta_{roll}|/R$ times the line) stays in the rest: 1e-7 of the
        line for a 1 m lever arm."""
        V, A = self.carrier.harmonic_kinematics(t)
        lined = self._lined()
        if not lined:
            return V, A
        t = jnp.asarray(t, dtype=float)
        one = jnp.ones_like(t)

        def axes_rate(s):
            return jax.jvp(self._axes, (s,), (one,))

        (B, Bd), (_, Bdd) = jax.jvp(axes_rate, (t,), (one,))
        Vs, As = [V], [A]
        for p, w, P in lined:
            i = 1 if p.frame == "geographic" else 0
            b, bd, bdd = B[i], Bd[i], Bdd[i]
            P0, P1 = P[:, 0] @ b.T, P[:, 1] @ b.T  # B P, (k, 3)
            D0, D1 = P[:, 0] @ bd.T, P[:, 1] @ bd.T
            E0, E1 = P[:, 0] @ bdd.T, P[:, 1] @ bdd.T
            w_ = w[:, None]
            Vs.append(jnp.stack([D0 + w_ * P1, D1 - w_ * P0], axis=1))
            As.append(
                jnp.stack(
                    [
                        E0 - w_**2 * P0 + 2 * w_ * D1,
                        E1 - w_**2 * P1 - 2 * w_ * D0,
                    ],
                    axis=1,
                )
            )
        return jnp.concatenate(Vs), jnp.concatenate(As)

    def harmonic_case_rates(self, t: ScalarLike) -> Array:
        """The carrier's, then each lined perturbation's rate lines
        (`AbstractPerturbation.harmonic_rates`) through the carrier's body
        axes $B(t)$ (an angular velocity is not differentiated: $BQ$)."""
        rates = [self.carrier.harmonic_case_rates(t)]
        lined = self._lined()
        if lined:
            B = self._axes(jnp.asarray(t, dtype=float))
            for p, _, _ in lined:
                b = B[1] if p.frame == "geographic" else B[0]
                rates.append(p.harmonic_rates() @ b.T)
        return jnp.concatenate(rates)

    def _dlon_sinlat(self, t):
        lat_c, lon_c = latlon(self.carrier.position(t))
        _, lon_a = latlon(self.position(t))
        return wrap(lon_a - lon_c) * jnp.sin(lat_c)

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


class DisturbedRest(AbstractEarthFixedMotion):
    """A at rest on the rotating Earth plus a realised horizontal disturbance,
    in closed form: the cheap motion for realisation scenarios (a
    `Composite(AtRest, (GeographicDisturbance,))` is the same physics, but its
    general exponential map makes diffrax compile for minutes under `grad`).

    Earth-fixed position $p(t) = R n_0 + x_E(t) e_0 + x_N(t) u_0$ in the
    tangent plane at the start point ($x = x_E + i x_N$ the multi-sine's
    displacement, East/North unit vectors $e_0$, $u_0$), so $|R|$ rises by
    $|x|^2/(2R)$ (1e-7 m for 1 m: negligible). The inertial kinematics follow
    exactly (`AbstractEarthFixedMotion`).

    **Arguments:**

    - `lat`, `lon`: the point [deg] (geocentric latitude, |lat| < 90).
    - `multisine`: a `MultiSine` of the Earth-relative horizontal acceleration,
        East + i North [m/s^2] (e.g. `realise_lines(spectrum, key)`).
    - `earth`: the `Earth` (default `Earth()`).
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "lat_deg": ("deg", "[-90, 90]", "geocentric latitude, `lat`"),
        "lon_deg": ("deg", "(-inf, inf)", "longitude, `lon`"),
    }

    lat_deg: Array
    lon_deg: Array
    multisine: MultiSine
    earth: Earth

    def __init__(self, lat, multisine, lon=0.0, earth: Earth | None = None):
        rest = AtRest(lat, lon, earth)
        self.lat_deg, self.lon_deg, self.earth = rest.lat_deg, rest.lon_deg, rest.earth
        self.multisine = multisine

    def undisturbed(self) -> "DisturbedRest":
        """The same point without the disturbance (all amplitudes zero): the
        kinematics of `AtRest(lat, lon)`, with this motion's pytree structure
        (the natural `reference` of a `TimeScenario`, simulated in one batch
        with it)."""
        ms = self.multisine
        return eqx.tree_at(lambda m: m.multisine.c, self, jnp.zeros_like(ms.c))

    def undisturbed_reason(self) -> str | None:
        if is_zero(self.multisine.c):
            return "a DisturbedRest whose multi-sine has only zero amplitudes"
        return None

    def _fixed(self, t):
        lat, lon = jnp.deg2rad(self.lat_deg), jnp.deg2rad(self.lon_deg)
        n0 = geocentric_unit(lat, lon)
        e0, u0 = east_north(lon, lat)
        ms = self.multisine
        x, xd, xdd = ms.displacement(t), ms.velocity(t), ms.acceleration(t)

        def vec(z):
            return jnp.real(z) * e0 + jnp.imag(z) * u0

        return self.earth.R * n0 + vec(x), vec(xd), vec(xdd)
