"""The linear model, Magnus (1966) eq. (17), in three forms that agree.

$A\\ddot d - iH_0\\dot d + kd = (m z_M - A/R)\\dot v + i(H_0/R)v = f(t)$, with the
complex deviation $d$ and the inertial horizontal $v$, $\\dot v$ of the
suspension point in the non-twisting (parallel-transported) horizontal frame
(physics.md, section 1). With the torques of real instruments (physics.md
1b: damping $c$, erection $\\kappa$, velocity correction $s$; `_torques`)
the complete equation is

$A\\ddot d + (c - iH_0)\\dot d + (k - i\\kappa)d = (m z_M - A/R - i\\kappa/g)\\dot v
+ i(1 - s)(H_0/R)v - is(H_0/R)\\delta v$,

$\\delta v$ the corrector's velocity measurement error. The three forms:

- `simulate_linear`: time domain with diffrax, for any `AbstractMotion`
    (saturating erection included);
- `linear_closed_form`: the general solution (22), by quadrature of the
    forcing, with its decomposition (24) into free oscillation, velocity term
    and the two acceleration terms; with damping and erection the modes are
    complex and (22)/(24) hold with the complex roots (`complex_roots`);
- `transfer_function` / `acceleration_variance`: frequency domain.
"""

import math
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Complex, Float

from .._custom_types import Scalar, ScalarLike
from .._frames import as_complex, cis, east_north, latlon
from .._validate import is_concrete
from .._x64 import ensure_x64
from ..carrier import AbstractMotion, Earth
from ._closed_forms import acceleration_brackets, modes, stiffness
from ._complex import cdiv, cexpi, cscale
from ._design import GyroPendulum
from ._fast_gyro import AbstractSplitField
from ._initial import quasi_steady_state, velocity_term
from ._torques import VelocityMeasurementError, linear_torque

# Documented validity range of (17): |d| and |v|/sqrt(gR) must be small. Past
# these, terms of relative size |d|^2 and |v|^2/(gR) that (17) drops exceed
# 1 % of the result (physics.md: "What (17) drops").
MAX_LINEAR_DEVIATION = 0.1  # [rad]
MAX_SPEED_RATIO = 0.1  # |v| / sqrt(g R) [-]


class LinearModelWarning(UserWarning):
    """The linear model (17) was used outside its validity range."""


# --- frequency domain ------------------------------------------------------


class TransferFunction(eqx.Module):
    """Response of (17) to a circularly polarised acceleration
    $\\dot v = e^{iWt}$ (so $v = e^{iWt}/(iW)$) [rad per m/s^2], physics.md 1b.

    **Fields:**

    - `total`: $G(W) = [m z_M - A/R + (1 - s)H_0/(RW) - i\\kappa/g] /
        [k - i\\kappa + H_0 W - A W^2 + icW]$ (Magnus's
        $[m z_M - A/R + H_0/(RW)]/(k + H_0W - AW^2)$ without the torques).
    - `velocity`: the velocity part, $(1 - s)H_0/(R(k - i\\kappa)W)$ (the term
        $i(1 - s)H_0 v/(R(k - i\\kappa))$ of (24): Earth-rate and speed error).
    - `acceleration`: the rest, $G$ minus the velocity part, written without
        cancellation as $[(k - i\\kappa)(m z_M - A/R - i\\kappa/g) - (1 - s)
        (H_0/R)(H_0 - AW + ic)] / ((k - i\\kappa)\\,P(W))$ with $P$ the
        denominator of `total`; it is finite at $W = 0$ and vanishes
        identically for the tuned body pendulum (and, with a perfect corrector
        $s = 1$ and no erection, for $z_M = A/(mR)$ at any $H_0$).
    - `measurement`: the response to an error $\\delta v = e^{iWt}$ of the
        corrector's measured velocity, $-is(H_0/R)/P(W)$ [rad per m/s].
    """

    total: Complex[Array, "*W"]
    velocity: Complex[Array, "*W"]
    acceleration: Complex[Array, "*W"]
    measurement: Complex[Array, "*W"]


def transfer_function(
    design: GyroPendulum, W: Float[Array, "*W"] | ScalarLike, earth: Earth | None = None
) -> TransferFunction:
    """Frequency response of Magnus (1966) eq. (17) at signed angular frequency
    `W` [rad/s] (positive: anticlockwise circular polarisation, $e^{+iWt}$),
    with damping, erection (its linear gain: `erection_limit` is a
    time-domain effect) and velocity correction (physics.md 1b).

    Undamped, the numerator vanishes at $W = -(1 - s)H_0/(m z_M R - A)$:
    tuning condition (25) puts this zero on the pole $\\omega_\\nu$ (pole-zero
    cancellation). With damping or erection the poles are complex and no real
    $z_M$ puts the zero on one.

    **Returns:** a `TransferFunction` (real-valued for Magnus's undamped
    model, stored as complex128 for uniform use) [rad/(m/s^2)].
    """
    ensure_x64()
    earth = Earth() if earth is None else earth
    W = jnp.asarray(W, dtype=jnp.float64)
    A, H0, R, g = design.A, design.H0, earth.R, earth.g
    c, kappa = design.damping, design.erection
    sv = design.velocity_correction
    k = stiffness(design, earth)
    pend = design.m * design.z_M - A / R
    qH = (1 - sv) * H0
    zero = jnp.zeros_like(W)
    # Every real part below is, term for term, Magnus's undamped formula when
    # c = kappa = s = 0 (the added terms are exact zeros), so his numbers stay
    # bit for bit; `cdiv` divides exactly by a real denominator.
    P = k + H0 * W - A * W**2
    P_im = c * W - kappa
    W_safe = jnp.where(W != 0, W, 1.0)
    vel = cdiv(
        jax.lax.complex(qH + zero, zero),
        jax.lax.complex(R * k * W_safe, -(R * kappa) * W_safe),
    )
    at_zero = jnp.where(qH == 0, 0.0, jnp.inf) + zero
    vel = jnp.where(W != 0, vel, jax.lax.complex(at_zero, zero))
    num = jax.lax.complex(
        pend * k - kappa * kappa / g - qH * (H0 - A * W) / R,
        -k * kappa / g - kappa * pend - qH * c / R + zero,
    )
    den = jax.lax.complex(k * P + kappa * P_im, k * P_im - kappa * P)
    acc = cdiv(num, den)
    meas = cdiv(jax.lax.complex(zero, -sv * H0 / R + zero), jax.lax.complex(P, P_im))
    # The total directly, [m z_M - A/R - i kappa/g + (1 - s) H0/(RW)]/P(W):
    # vel + acc cancel to a relative accuracy eps |P|/|k|, lost where k is
    # small and |W| large (by 1e11 at z_M = A/(mR)). Magnus's undamped,
    # uncorrected total stays vel + acc, his numbers bit for bit.
    direct = cdiv(
        jax.lax.complex(pend + qH / (R * W_safe), -kappa / g + zero),
        jax.lax.complex(P, P_im),
    )
    direct = jnp.where(W != 0, direct, vel + acc)
    legacy = design.undamped & (sv == 0)
    total = jnp.where(legacy, vel + acc, direct)
    return TransferFunction(
        total=total, velocity=vel, acceleration=acc, measurement=meas
    )


def band_acceleration_variances(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None = None,
    *,
    n: int = 32,
) -> dict[str, Scalar]:
    """Variance of the acceleration-induced deviation under a stationary
    acceleration spectrum, band by band,
    $\\sigma_b^2 = \\int |G_{acc}(W)|^2 S_b(W)\\,dW$ [rad^2] (Magnus (1966),
    the acceleration terms of (24) in the frequency domain).

    **Arguments:**

    - `design`: the gyro-pendulum.
    - `spectrum`: an `AbstractSpectrum`; a `MixedSpectrum` is integrated band by
        band on each band's own Gauss-Legendre panels (in ln|W|, both senses).
    - `n`: Gauss-Legendre nodes per panel (static).

    **Returns:** dict band name -> variance [rad^2].

    Undamped, a pole of $G_{acc}$ (nutation $\\omega_1$ or precession
    $\\omega_2$, unless cancelled by tuning) inside a band's support makes its
    true integral infinite; the quadrature then returns a large,
    node-dependent number: use `band_mean_squares` (finite horizon) instead.
    With damping and erection the poles leave the real axis and the variance
    is finite (a stable design), with peaks of width $\\Im\\omega_\\nu$ that the
    panels must resolve (raise `n`).
    """
    nodes = spectrum.quadrature_nodes(n)
    bands = getattr(spectrum, "bands", None)
    out = {}
    for name, (W, w) in nodes.items():
        S = bands[name].psd(W) if bands is not None else spectrum.psd(W)
        G = transfer_function(design, W, earth).acceleration
        out[name] = jnp.sum(w * S * jnp.abs(G) ** 2)
    return out


def acceleration_variance(
    design: GyroPendulum, spectrum, earth: Earth | None = None, *, n: int = 32
) -> Scalar:
    """Total variance of the acceleration-induced deviation [rad^2]: the sum of
    `band_acceleration_variances` over the bands."""
    v = band_acceleration_variances(design, spectrum, earth, n=n)
    return sum(v.values(), jnp.zeros(()))


# --- time domain -----------------------------------------------------------


class LinearSolution(eqx.Module):
    """Solution of (17) at the save times.

    **Fields:**

    - `ts`: times [s].
    - `d`: complex deviation $d = e - n$ in the transported frame [rad].
    - `d_dot`: its rate [rad/s].
    - `deviation`: $d$ in geographic axes, $d_E + i d_N$ [rad]: the same name
        and meaning as `NonlinearSolution.deviation` (`d_east_north` is an
        alias).
    - `velocity_term`: $iH_0 v/(Rk)$ of (24) (Earth-rate and speed error) [rad].
    - `free_term`: the free nutation and precession set by the initial state,
        $d^*_{10}e^{i\\omega_1 t} + d^*_{20}e^{i\\omega_2 t}$, eq. (23)/(24) [rad].
    - `acceleration_term`: acceleration-induced deviation, the rest [rad].
    - `max_speed_ratio`: $\\max|v|/\\sqrt{gR}$ over the save times [-].
    - `max_deviation`: $\\max|d|$ [rad].
    - `result`: the diffrax result (success or why not).
    - `stats`: diffrax statistics (number of steps, ...).
    """

    ts: Float[Array, " times"]
    d: Complex[Array, " times"]
    d_dot: Complex[Array, " times"]
    deviation: Complex[Array, " times"]
    velocity_term: Complex[Array, " times"]
    free_term: Complex[Array, " times"]
    acceleration_term: Complex[Array, " times"]
    max_speed_ratio: Scalar
    max_deviation: Scalar
    result: diffrax.RESULTS
    stats: dict

    @property
    def d_east_north(self) -> Complex[Array, " times"]:
        """Alias of `deviation` ($d_E + i d_N$ [rad])."""
        return self.deviation

    @property
    def within_linear_range(self):
        """Whether $|d|$ and $|v|/\\sqrt{gR}$ stayed in the documented range."""
        return (self.max_deviation <= MAX_LINEAR_DEVIATION) & (
            self.max_speed_ratio <= MAX_SPEED_RATIO
        )


def _modal_amplitudes(d0, d0_dot, w1, w2):
    """$d_{10}$, $d_{20}$ of (20)-(22) from $d(0) = d_{10} + d_{20}$,
    $\\dot d(0) = i\\omega_1 d_{10} + i\\omega_2 d_{20}$ (complex roots; exact
    real arithmetic for real ones)."""
    inv = cdiv(jnp.ones((), jnp.complex128), w1 - w2)
    d10 = (-1j * d0_dot - w2 * d0) * inv
    d20 = (w1 * d0 + 1j * d0_dot) * inv
    return d10, d20


def _free_amplitudes(design, earth, d0, d0_dot, v0, w1, w2):
    """$d^*_{10}$, $d^*_{20}$ of eq. (23) from the initial state: the modal
    amplitudes less what the velocity term's integration by parts puts at
    $t_0$, with $(1 - s)H_0$ for the corrected velocity term."""
    A, R = design.A, earth.R
    q = (1 - design.velocity_correction) * design.H0
    d10, d20 = _modal_amplitudes(d0, d0_dot, w1, w2)
    qc = as_complex(q)
    AR = as_complex(A * R)
    s10 = d10 + 1j * cdiv(qc, AR * w1 * (w2 - w1)) * v0
    s20 = d20 + 1j * cdiv(qc, AR * w2 * (w1 - w2)) * v0
    return s10, s20


def _require_stable(design, earth, allow_unstable=False):
    """The modes, their complex roots, and whether (17) can be solved: a
    stable design (unless `allow_unstable`), with $\\omega_1 \\ne \\omega_2$ and
    $\\omega_1\\omega_2 \\ne 0$, which (22)/(23) need."""
    md = modes(design, earth)
    w1, w2 = md.root_nutation, md.root_precession
    # An unstable or neutral design has no bounded solution of (17); (23) needs
    # w1 != w2 and w1 w2 != 0.
    distinct = (w1.real != w2.real) | (w1.imag != w2.imag)
    nonzero = (md.k != 0) | (design.erection != 0)
    finite = jnp.isfinite(w1.real) & jnp.isfinite(w2.real)
    ok = (md.stable | allow_unstable) & distinct & nonzero & finite
    return md, ok


def _unstable_message(design, earth) -> str:
    return (
        "`design` is not stable (H0^2 + 4 A k < 0, or k <= 0 for H0 = 0, or a "
        "mode grows under damping and erection): the linear model (17) has no "
        "bounded solution. Check z_M and H0, damp the nutation "
        "(damping > erection/omega_1), or pass `allow_unstable=True` to watch "
        "it grow. Here: " + modes(design, earth).verdict()
    )


def _east_north_kinematics(motion: AbstractMotion, t):
    """Inertial horizontal $v$, $\\dot v$ of A as East + i North [m/s, m/s^2],
    and the twist rate $w_z$ of the East/North axes [rad/s].

    `motion.horizontal` gives the same in the transported frame, but through a
    quadrature of $w_z$ for the angle $\\psi$ at every call; the solvers here
    carry $\\psi$ along instead ($\\dot\\psi = -w_z$), which is exact and cheap.
    """
    r, v, a = motion.position(t), motion.velocity(t), motion.acceleration(t)
    lat, lon = latlon(r)
    east, north = east_north(lon, lat)
    return (
        jax.lax.complex(v @ east, v @ north),
        jax.lax.complex(a @ east, a @ north),
        motion.twist(t),
    )


def _has_own_horizontal(motion: AbstractMotion) -> bool:
    """Whether the motion gives its transported-frame kinematics itself (a
    closed form, e.g. `AtRest`, or user-supplied forcing): then use it."""
    return type(motion).closed_form_horizontal


def _transported(motion: AbstractMotion, t, psi):
    """$v$, $\\dot v$ in the transported frame, $\\dot\\psi$ and $\\psi$, given the
    solver's $\\psi(t)$ (a motion with its own `horizontal` gives its own psi)."""
    if _has_own_horizontal(motion):
        hk = motion.horizontal(t)
        return hk.v, hk.vdot, -hk.twist, hk.psi
    v_en, a_en, wz = _east_north_kinematics(motion, t)
    rot = cis(-psi)  # East/North -> transported frame
    return rot * v_en, rot * a_en, -wz, psi


def _initial_state(design, motion: AbstractMotion, t0, d0, d0_dot):
    """psi, v and psi' at `t0` (transported frame), and the initial state of
    (17) as complex128: by default `quasi_steady_state`, $d_0 = iH_0v_0/(Rk)$,
    $\\dot d_0 = 0$, from the v0 computed here (one psi evaluation)."""
    psi0 = motion.horizontal(t0).psi if _has_own_horizontal(motion) else motion.psi(t0)
    v0, _, psi_dot0, _ = _transported(motion, t0, psi0)
    if d0 is None:
        d0 = velocity_term(design, motion.earth, v0)
    d0 = jnp.asarray(d0, dtype=jnp.complex128)
    d0_dot = jnp.zeros_like(d0) if d0_dot is None else d0_dot
    return psi0, v0, psi_dot0, d0, jnp.asarray(d0_dot, dtype=jnp.complex128)


def _default_dt0(md):
    """Initial step [s]: a fraction of the fastest natural period of (18)."""
    return 0.05 / jnp.maximum(jnp.abs(md.omega_nutation), jnp.abs(md.omega_precession))


def _radial(motion: AbstractMotion, t):
    """$r = |R|$, $\\dot r$, $\\ddot r$ [m, m/s, m/s^2] and $|v_h|^2$ [m^2/s^2]."""
    R, V, a = motion.position(t), motion.velocity(t), motion.acceleration(t)
    r = jnp.linalg.norm(R)
    n = R / r
    rdot = V @ n
    vh2 = V @ V - rdot**2
    return r, rdot, a @ n + vh2 / r, vh2


class _Field(AbstractSplitField):
    """(17) as a real first-order system; state (Re d, Im d, Re d', Im d', psi).
    The one right-hand side of (17): `simulate_linear`, `linear_closed_form`'s
    checks and `compare_models` all use it.

    Split as $f(t, y) = \\mathrm{rate}(y, \\mathrm{kinematics}(t))$, the
    interface through which `FastGyro` evaluates the carrier's kinematics once
    per step, batched over its stage times, with their exact time derivative
    (a plain exponential Rosenbrock solver for (17) with `project=False`).

    The torques of real instruments (physics.md 1b; `_torques.linear_torque`)
    add $-c\\dot d + i\\kappa\\sigma(d - \\dot v/g) - is(H_0/R)(v + \\delta v)$ to the
    right-hand side of $A\\ddot d = \\ldots$ ($\\sigma$: the erection's saturation,
    1 below `erection_limit`); with the three zero they add exact zeros.

    With `switches` = (speed, heave, frame) (the model comparison,
    `compare_models`) the field is the first-order-in-d horizontal equation of
    (8) with exact kinematics (see `compare_models`): speed 1 adds the stiffness
    change $-(m z_M - A/r)|v|^2/r$ and the centripetal term; heave 1 puts $g$
    and $1/r$ at the actual radius and adds $m z_M\\ddot r$ and
    $2A\\dot r v/r^2$; frame 0 uses the East/North components of $v$, $\\dot v$
    as if they were transported-frame ones (the twist terms missing). In the
    torques the same switches set the radial specific force that the erection's
    apparent vertical divides by, $g(r) + \\dot v\\cdot n$ with
    $\\dot v\\cdot n = \\ddot r - |v|^2/r$ (speed: the $-|v|^2/r$; heave: $g(r)$,
    $\\ddot r$), and the corrector's $1/r$. Switches (0, 0, 1) are (17) itself,
    to round-off."""

    design: GyroPendulum
    motion: AbstractMotion
    switches: Float[Array, " 3"] | None = None
    measurement_error: VelocityMeasurementError | None = None

    def kinematics(self, t):
        """The forcing of (17) at `t`, packed real: Re, Im of the inertial
        horizontal $v$ [m/s] and $\\dot v$ [m/s^2] and the twist rate $w_z$
        [rad/s]; East/North axes (turned to the transported frame by the
        state's $\\psi$ in `rate`), or the transported frame for a motion with
        its own `horizontal`. With `switches`, also the motion's own $\\psi$
        (0 where the state carries it) and `_radial`; with a `measurement_error`,
        last, Re and Im of $\\delta v$ [m/s] in the same axes as $v$."""
        psi = jnp.zeros(())
        own = _has_own_horizontal(self.motion)
        if own:
            hk = self.motion.horizontal(t)
            v, vdot, wz, psi = hk.v, hk.vdot, hk.twist, hk.psi
        else:
            v, vdot, wz = _east_north_kinematics(self.motion, t)
        parts = [v.real, v.imag, vdot.real, vdot.imag, wz]
        if self.switches is not None:
            parts += [psi, *_radial(self.motion, t)]
        if self.measurement_error is not None:
            dv = self.measurement_error.east_north(t)
            if own:
                dv = cis(-psi) * dv
            parts += [dv.real, dv.imag]
        return jnp.stack(parts)

    def rate(self, y, kin):
        d = self.design
        earth = self.motion.earth
        A, H0, R = d.A, d.H0, earth.R
        v = jax.lax.complex(kin[0], kin[1])
        vdot = jax.lax.complex(kin[2], kin[3])
        if self.measurement_error is None:
            dv = jnp.zeros((), jnp.complex128)
        else:
            dv = jax.lax.complex(kin[-2], kin[-1])
        own = _has_own_horizontal(self.motion)
        psi = kin[5] if (own and self.switches is not None) else y[4]
        if not own:
            rot = cis(-psi)  # East/North -> transported frame
            v, vdot, dv = rot * v, rot * vdot, rot * dv
        psi_dot = -kin[4]
        dd = jax.lax.complex(y[0], y[1])
        ddot = jax.lax.complex(y[2], y[3])
        if self.switches is None:
            k = stiffness(d, earth)
            f = as_complex(d.m * d.z_M - A / R) * vdot + 1j * as_complex(H0 / R) * v
            torque = linear_torque(d, dd, ddot, v, vdot, dv, earth.g, R)
        else:
            k, f, torque = self._extended(v, vdot, dv, psi, dd, ddot, kin[6:10])
        # A d'' = f + i H0 d' - k d (+ the torques), eq. (17).
        dddot = (
            f + 1j * as_complex(H0) * ddot - as_complex(k) * dd + torque
        ) / as_complex(A)
        return jnp.stack([ddot.real, ddot.imag, dddot.real, dddot.imag, psi_dot])

    def _extended(self, v_tr, vdot_tr, dv_tr, psi, dd, ddot, radial):
        """Stiffness $k_0$, forcing and torques of the comparison's equation
        (see `compare_models`) for the state's `dd`, `ddot` and transported
        `v`, `vdot`, `dv`."""
        des, earth = self.design, self.motion.earth
        s_speed, s_heave, s_frame = self.switches
        m, z, A, C, H0 = des.m, des.z_M, des.A, des.C, des.H0
        rot = cis((1 - s_frame) * psi)  # 1: transported; cis(psi): East/North
        v, vdot, dv = rot * v_tr, rot * vdot_tr, rot * dv_tr
        r_true, rdot, rddot, vh2 = radial
        r = earth.R + s_heave * (r_true - earth.R)
        g = earth.mu / r**2
        k0 = (
            m * g * z
            - 3 * g / r * (C - A)
            - s_speed * (m * z - A / r) * vh2 / r
            + s_heave * m * z * rddot
        )
        centripetal = s_speed * (A / r**2) * jnp.real(jnp.conj(v) * dd)
        f = (
            as_complex(m * z - A / r) * vdot
            + as_complex(s_heave * 2 * A * rdot / r**2) * v
            + 1j * as_complex(H0 / r) * v
            + as_complex(centripetal) * v
        )
        # The specific force along n: g(r) + vdot . n, vdot . n = rddot - vh2/r.
        g_a = g + s_heave * rddot - s_speed * vh2 / r
        torque = linear_torque(des, dd, ddot, v, vdot, dv, g_a, r)
        return k0, f, torque


def simulate_linear(
    design: GyroPendulum,
    motion: AbstractMotion,
    t0: ScalarLike,
    t1: ScalarLike,
    *,
    saveat: diffrax.SaveAt | None = None,
    d0: complex | None = None,
    d0_dot: complex | None = None,
    solver: diffrax.AbstractSolver = diffrax.Tsit5(),
    stepsize_controller: diffrax.AbstractStepSizeController = diffrax.PIDController(
        rtol=1e-10, atol=1e-14
    ),
    dt0: ScalarLike | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    max_steps: int | None = 1_000_000,
    throw: bool = True,
    progress_meter: diffrax.AbstractProgressMeter = diffrax.NoProgressMeter(),
    measurement_error: VelocityMeasurementError | None = None,
    allow_unstable: bool = False,
) -> LinearSolution:
    """Solve Magnus (1966) eq. (17) with diffrax for the motion of the suspension
    point, in the non-twisting horizontal frame, with the design's damping,
    erection (saturation included) and velocity correction (physics.md 1b).

    The state is $(\\Re d, \\Im d, \\Re\\dot d, \\Im\\dot d)$ (diffrax's complex
    support is incomplete). Arguments after `t1` are diffrax's, with defaults
    suited to (17); a fast gyro's nutation (hundreds of rad/s) sets the step
    of any explicit solver.

    **Arguments:**

    - `design`: the gyro-pendulum; it must be stable (else an error naming
        the growing mode, `modes(design).verdict()`).
    - `motion`: the motion of the suspension point.
    - `t0`, `t1`: time span [s].
    - `saveat`: diffrax `SaveAt` (default: `t0` and `t1`).
    - `d0`, `d0_dot`: initial deviation [rad] and rate [rad/s] in the transported
        frame; default: `quasi_steady_state` (no free oscillation).
    - `max_steps`, `throw`: as in diffrax. With `throw=False` a failure is
        reported in `result` and the arrays are NaN; never a silent success.
    - `measurement_error`: the error of the velocity the corrector measures
        (`VelocityMeasurementError`), or `None` (exact).
    - `allow_unstable`: solve an unstable design anyway (a growing mode, e.g.
        the nutation under erection without damping, is then seen growing).

    **Returns:** a `LinearSolution`. Outside the linear range (see
    `MAX_LINEAR_DEVIATION`, `MAX_SPEED_RATIO`) a `LinearModelWarning` is issued
    when called eagerly, and `within_linear_range` is false.
    """
    ensure_x64()
    md, ok = _require_stable(design, motion.earth, allow_unstable)
    if is_concrete(ok) and not bool(ok):
        raise ValueError(_unstable_message(design, motion.earth))
    out = _simulate_linear(
        design,
        motion,
        t0,
        t1,
        saveat=saveat,
        d0=d0,
        d0_dot=d0_dot,
        solver=solver,
        stepsize_controller=stepsize_controller,
        dt0=dt0,
        adjoint=adjoint,
        max_steps=max_steps,
        throw=throw,
        progress_meter=progress_meter,
        measurement_error=measurement_error,
        allow_unstable=allow_unstable,
    )
    _warn_if_outside(out)
    return out


@eqx.filter_jit
def _simulate_linear(
    design,
    motion,
    t0,
    t1,
    *,
    saveat,
    d0,
    d0_dot,
    solver,
    stepsize_controller,
    dt0,
    adjoint,
    max_steps,
    throw,
    progress_meter,
    measurement_error,
    allow_unstable,
):
    earth = motion.earth
    md, ok = _require_stable(design, earth, allow_unstable)
    A = eqx.error_if(
        design.A,
        ~ok,
        "`design` is not stable (H0^2 + 4 A k < 0, or k <= 0 for H0 = 0, or a "
        "mode grows under damping and erection, see `modes(design).verdict()`): "
        "the linear model (17) has no bounded solution. Check z_M and H0.",
    )
    design = eqx.tree_at(lambda d: d.A, design, A)
    t0 = jnp.asarray(t0, dtype=jnp.float64)
    t1 = jnp.asarray(t1, dtype=jnp.float64)
    if saveat is None:
        saveat = diffrax.SaveAt(t0=True, t1=True)
    psi0, v0, _, d0, d0_dot = _initial_state(design, motion, t0, d0, d0_dot)
    y0 = jnp.stack([d0.real, d0.imag, d0_dot.real, d0_dot.imag, psi0])
    if dt0 is None:
        dt0 = _default_dt0(md)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_Field(design, motion, measurement_error=measurement_error)),
        solver,
        t0,
        t1,
        dt0,
        y0,
        saveat=saveat,
        stepsize_controller=stepsize_controller,
        adjoint=adjoint,
        max_steps=max_steps,
        throw=throw,
        progress_meter=progress_meter,
    )
    ys = jnp.where(sol.result == diffrax.RESULTS.successful, sol.ys, jnp.nan)
    d = jax.lax.complex(ys[:, 0], ys[:, 1])
    d_dot = jax.lax.complex(ys[:, 2], ys[:, 3])
    out = _assemble(design, motion, sol.ts, d, d_dot, ys[:, 4], d0, d0_dot, v0, t0, md)
    return eqx.tree_at(lambda s: (s.result, s.stats), out, (sol.result, sol.stats))


def _assemble(design, motion, ts, d, d_dot, psi, d0, d0_dot, v0, t0, md):
    earth = motion.earth
    # psi at the save times comes from the solver's state: no quadrature here.
    v, _, _, psi = jax.vmap(lambda t, p: _transported(motion, t, p))(ts, psi)
    vel = velocity_term(design, earth, v)
    w1, w2 = md.root_nutation, md.root_precession
    s10, s20 = _free_amplitudes(design, earth, d0, d0_dot, v0, w1, w2)
    tau = ts - t0
    free = s10 * cexpi(w1, tau) + s20 * cexpi(w2, tau)
    speed = jax.vmap(lambda t: jnp.linalg.norm(motion.velocity(t)))(ts)
    return LinearSolution(
        ts=ts,
        d=d,
        d_dot=d_dot,
        deviation=cis(psi) * d,
        velocity_term=vel,
        free_term=free,
        acceleration_term=d - vel - free,
        max_speed_ratio=jnp.max(speed) / earth.orbital_speed,
        max_deviation=jnp.max(jnp.abs(d)),
        result=diffrax.RESULTS.successful,
        stats={},
    )


def _warn_if_outside(sol: LinearSolution) -> None:
    """Warn (eagerly only: under jit the flags stay in the result)."""
    if isinstance(sol.max_deviation, jax.core.Tracer):
        return
    if bool(sol.max_deviation > MAX_LINEAR_DEVIATION):
        warnings.warn(
            f"the deviation reached {float(sol.max_deviation):.3g} rad, above "
            f"the linear model's validity range ({MAX_LINEAR_DEVIATION} rad): "
            "use the nonlinear model (8) (`simulate_nonlinear`).",
            LinearModelWarning,
            stacklevel=3,
        )
    if bool(sol.max_speed_ratio > MAX_SPEED_RATIO):
        warnings.warn(
            f"|v|/sqrt(gR) reached {float(sol.max_speed_ratio):.3g}, above "
            f"{MAX_SPEED_RATIO}: (17) assumes |v| << sqrt(gR); use the "
            "nonlinear model (8) (`simulate_nonlinear`).",
            LinearModelWarning,
            stacklevel=3,
        )


# --- closed form (22)/(24) --------------------------------------------------

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


class ClosedFormSolution(eqx.Module):
    """The general solution of (17) by quadrature, Magnus (1966), (22)-(24),
    with the complex modes of the damped, erected instrument (physics.md 1b).

    **Fields:** `ts` [s]; `d` (eq. (22)) [rad]; and the terms of (24), whose sum
    equals `d` when $v\\cdot n = 0$ (no heave): `free_term`, `velocity_term`
    ($i(1 - s)H_0v/(R(k - i\\kappa))$), `acceleration_term_1` (nutation bracket
    $m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_1)$), `acceleration_term_2`
    (precession bracket, zero at the $\\nu = 2$ tuning of an undamped design),
    `acceleration_term` = their sum, and `measurement_term`, the response to
    the corrector's velocity measurement error $\\delta v$ (zero without a
    `measurement_error`) [rad].
    """

    ts: Float[Array, " times"]
    d: Complex[Array, " times"]
    free_term: Complex[Array, " times"]
    velocity_term: Complex[Array, " times"]
    acceleration_term_1: Complex[Array, " times"]
    acceleration_term_2: Complex[Array, " times"]
    acceleration_term: Complex[Array, " times"]
    measurement_term: Complex[Array, " times"]


def default_panels(design, motion, ts, earth=None, resolution=math.pi / 2) -> int:
    """Gauss-Legendre panels per save interval so that each panel spans at most
    `resolution` rad of the fastest mode, its decay included (eager helper;
    needs concrete values)."""
    earth = motion.earth if earth is None else earth
    md = modes(design, earth)
    w = max(abs(complex(md.root_nutation)), abs(complex(md.root_precession)))
    dt = float(np.max(np.diff(np.asarray(ts))))
    return max(4, int(math.ceil(dt * w / resolution)))


def _psi_at_nodes(motion, t0, lo, hi, nodes):
    """$\\psi$ at the quadrature nodes, $\\psi(t_0) - \\int_{t_0}^{t} w_z$: panel
    integrals of $w_z$ by Gauss-Legendre, accumulated, plus a nested rule from
    each panel's start to each node (twist varies on the motion's time scale,
    far slower than the panels)."""
    x, w = jnp.asarray(_GL_X), jnp.asarray(_GL_W)
    twist = jax.vmap(motion.twist)
    lo_f, hi_f = lo.reshape(-1), hi.reshape(-1)
    half = (hi_f - lo_f) / 2
    mid = (hi_f + lo_f) / 2
    per_panel = half * jnp.sum(
        w[None, :]
        * twist((mid[:, None] + half[:, None] * x[None, :]).reshape(-1)).reshape(-1, 8),
        axis=1,
    )
    start = jnp.concatenate([jnp.zeros((1,)), jnp.cumsum(per_panel)[:-1]])
    tn = nodes.reshape(-1, 8)
    # Nested rule on [lo, t_node] for each of the 8 nodes of each panel.
    h2 = (tn - lo_f[:, None]) / 2
    sub = (lo_f[:, None] + h2)[..., None] + h2[..., None] * x[None, None, :]
    part = h2 * jnp.sum(
        w[None, None, :] * twist(sub.reshape(-1)).reshape(sub.shape), axis=-1
    )
    return motion.psi(t0) - (start[:, None] + part)


def linear_closed_form(
    design: GyroPendulum,
    motion: AbstractMotion,
    ts: Float[Array, " times"],
    *,
    d0: complex | None = None,
    d0_dot: complex | None = None,
    panels: int | None = None,
    measurement_error: VelocityMeasurementError | None = None,
    allow_unstable: bool = False,
) -> ClosedFormSolution:
    """The general solution (22) of Magnus (1966) eq. (17), and its split (24),
    by composite 8-point Gauss-Legendre quadrature of the forcing.

    $d = e^{i\\omega_1 t}[d_{10} + \\frac{i}{A(\\omega_2 - \\omega_1)}\\int_0^t f e^{-i\\omega_1\\tau}d\\tau]
    + e^{i\\omega_2 t}[d_{20} + \\frac{i}{A(\\omega_1 - \\omega_2)}\\int_0^t f e^{-i\\omega_2\\tau}d\\tau]$.

    With damping and erection (physics.md 1b) this holds as printed with the
    complex roots $\\omega_\\nu$ of $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$
    (variation of constants needs only $\\omega_1 \\ne \\omega_2$) and the
    forcing $f = (m z_M - A/R - i\\kappa/g)\\dot v + i(1 - s)(H_0/R)v -
    is(H_0/R)\\delta v$. The split (24) follows by integrating the velocity part
    by parts: its steady part is $-i(1 - s)(H_0/R)v/(A\\omega_1\\omega_2) =
    i(1 - s)H_0v/(R(k - i\\kappa))$ and the brackets become
    $m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_\\nu)$
    (`acceleration_brackets`). A decaying mode's integral is propagated from
    save time to save time ($e^{i\\omega(t_j - \\tau)}$, bounded), never as
    $e^{-i\\omega\\tau}$, which would overflow. The erection is linear here:
    a finite `erection_limit` is the time domain's (`simulate_linear`), and a
    `LinearModelWarning` says so if the tilt $|d - \\dot v/g|$ at the save
    times exceeds it.

    **Arguments:**

    - `ts`: increasing save times [s]; `ts[0]` is the initial time.
    - `d0`, `d0_dot`: initial state (default: `quasi_steady_state`).
    - `panels`: quadrature panels per save interval (static). Default: enough
        for a quarter period of the fastest mode per panel (`default_panels`),
        which needs concrete (not traced) design and times; pass it under
        `jit`/`vmap`. Also resolve the motion's own time scales (e.g. roll).
    - `measurement_error`: the corrector's velocity measurement error
        (`VelocityMeasurementError`), or `None`.
    - `allow_unstable`: evaluate an unstable design's solution anyway.

    **Returns:** a `ClosedFormSolution`.
    """
    ensure_x64()
    ts = jnp.asarray(ts, dtype=jnp.float64)
    _, ok = _require_stable(design, motion.earth, allow_unstable)
    if is_concrete(ok) and not bool(ok):
        raise ValueError(_unstable_message(design, motion.earth))
    if panels is None:
        panels = default_panels(design, motion, ts)
    out = _linear_closed_form(
        design, motion, ts, d0, d0_dot, panels, measurement_error, allow_unstable
    )
    _warn_if_saturated(design, motion, out)
    return out


def _warn_if_saturated(design, motion, cf: ClosedFormSolution) -> None:
    """Warn (eagerly) where the linear erection of the closed form exceeds a
    finite `erection_limit` at the save times."""
    lim = design.erection_limit
    if not is_concrete(lim, cf.d) or not np.isfinite(float(lim)):
        return
    if float(design.erection) == 0:
        return
    vdot = jax.vmap(motion.horizontal)(cf.ts).vdot
    tilt = float(jnp.max(jnp.abs(cf.d - vdot / as_complex(motion.earth.g))))
    if tilt > float(lim):
        warnings.warn(
            f"the erection's tilt |d - vdot/g| reached {tilt:.3g} rad, above "
            f"`erection_limit` = {float(lim):.3g} rad: the closed form uses the "
            "linear gain; `simulate_linear` or `simulate_nonlinear` carry the "
            "saturation.",
            LinearModelWarning,
            stacklevel=3,
        )


def _cumulative(wts, g, tau, w, T):
    """$e^{i\\omega T_j}\\int_0^{T_j} g(\\tau) e^{-i\\omega\\tau}d\\tau$ at the save
    times, as $(\\cos\\Re\\omega T_j + i\\sin\\Re\\omega T_j)\\,D_j$ with
    $D_j = \\int_0^{T_j} g\\,e^{-i\\Re\\omega\\tau}e^{-\\Im\\omega(T_j - \\tau)}d\\tau$: the
    phase relative to $t_0$ as in the undamped form, the decay relative to the
    save time, so nothing overflows. Returns $D_j$ (the caller applies the
    phase, as (22) does).

    $D_j = e^{-\\Im\\omega\\,\\Delta_j}D_{j-1} + p_j$ is a recursion; for a real
    $\\omega$ it is the cumulative sum of the undamped formula, whose values are
    taken there, bit for bit (the recursion is the same sum in another order),
    while derivatives always come from the recursion (a straight-through
    combination: exact at zero damping too).
    """
    Tn = T[1:]
    # Panel sums with the decay from each node to the end of its interval.
    decay = jnp.exp(-w.imag * (Tn[:, None, None] - tau))
    per = jnp.sum(as_complex(wts) * g * cscale(cis(-w.real * tau), decay), axis=(1, 2))
    legacy = jnp.concatenate([jnp.zeros((1,), per.dtype), jnp.cumsum(per)])
    step = jnp.exp(-w.imag * jnp.diff(T))

    def body(acc, x):
        p, r = x
        acc = cscale(acc, r) + p
        return acc, acc

    _, rec = jax.lax.scan(body, jnp.zeros((), per.dtype), (per, step))
    rec = jnp.concatenate([jnp.zeros((1,), per.dtype), rec])
    value = jnp.where(w.imag == 0, legacy, rec)
    return jax.lax.stop_gradient(value) + (rec - jax.lax.stop_gradient(rec))


@eqx.filter_jit
def _linear_closed_form(
    design, motion, ts, d0, d0_dot, panels, measurement_error, allow_unstable
):
    earth = motion.earth
    md, ok = _require_stable(design, earth, allow_unstable)
    A = eqx.error_if(
        design.A, ~ok, "`design` is not stable: (17) has no bounded solution."
    )
    design = eqx.tree_at(lambda d: d.A, design, A)
    w1, w2 = md.root_nutation, md.root_precession
    R, H0, g = earth.R, design.H0, earth.g
    sv = design.velocity_correction
    t0 = ts[0]
    qd0, qd0_dot = quasi_steady_state(design, motion, t0)
    d0 = qd0 if d0 is None else jnp.asarray(d0, dtype=jnp.complex128)
    d0_dot = qd0_dot if d0_dot is None else jnp.asarray(d0_dot, dtype=jnp.complex128)

    # Nodes: (intervals, panels, 8).
    a, b = ts[:-1], ts[1:]
    frac = jnp.arange(panels + 1, dtype=jnp.float64) / panels
    edges = a[:, None] + (b - a)[:, None] * frac[None, :]
    lo, hi = edges[:, :-1], edges[:, 1:]
    half = (hi - lo) / 2
    nodes = (lo + hi)[..., None] / 2 + half[..., None] * jnp.asarray(_GL_X)[
        None, None, :
    ]
    wts = half[..., None] * jnp.asarray(_GL_W)[None, None, :]
    flat = nodes.reshape(-1)
    own = _has_own_horizontal(motion)
    if own:
        hks = jax.vmap(motion.horizontal)(flat)
        v, vdot = hks.v.reshape(nodes.shape), hks.vdot.reshape(nodes.shape)
    else:
        v_en, a_en, _ = jax.vmap(lambda t: _east_north_kinematics(motion, t))(flat)
        rot = cis(-_psi_at_nodes(motion, t0, lo, hi, nodes).reshape(-1))
        vdot = (rot * a_en).reshape(nodes.shape)
        v = (rot * v_en).reshape(nodes.shape)
    pend = design.m * design.z_M - design.A / R
    q = (1 - sv) * H0
    # (m z_M - A/R - i kappa/g) vdot + i (1 - s)(H0/R) v; the erection's part
    # is added separately, so that without it f is the undamped one exactly.
    f = as_complex(pend) * vdot + 1j * as_complex(q / R) * v
    f_erect = -1j * as_complex(design.erection / g) * vdot
    if measurement_error is not None:
        dv_en = jax.vmap(measurement_error.east_north)(flat)
        if own:
            dv = (cis(-hks.psi) * dv_en).reshape(nodes.shape)
        else:
            dv = (rot * dv_en).reshape(nodes.shape)
        f_meas = -1j * as_complex(sv * H0 / R) * dv
    else:
        f_meas = jnp.zeros_like(f)
    tau = nodes - t0
    T = ts - t0
    Af = design.A

    def cumulative(g_, w):
        return _cumulative(wts, g_, tau, w, T)

    # e^{i w T} = cis(Re w T) e^{-Im w T}: phases as (22), decays applied to
    # the initial amplitudes here and inside `cumulative`.
    p1, p2 = cis(w1.real * T), cis(w2.real * T)
    dec1, dec2 = jnp.exp(-w1.imag * T), jnp.exp(-w2.imag * T)
    c1 = 1j * cdiv(jnp.ones((), jnp.complex128), as_complex(Af) * (w2 - w1))
    c2 = 1j * cdiv(jnp.ones((), jnp.complex128), as_complex(Af) * (w1 - w2))
    d10, d20 = _modal_amplitudes(d0, d0_dot, w1, w2)
    f_all = f + f_erect + f_meas
    d = p1 * (cscale(d10, dec1) + c1 * cumulative(f_all, w1)) + p2 * (
        cscale(d20, dec2) + c2 * cumulative(f_all, w2)
    )
    # (24): integrate the velocity part by parts (valid when d(v)/dt = vdot in
    # the transported frame, i.e. v.n = 0).
    hk_s = jax.vmap(motion.horizontal)(ts)
    v0 = hk_s.v[0]
    s10, s20 = _free_amplitudes(design, earth, d0, d0_dot, v0, w1, w2)
    free = s10 * cexpi(w1, T) + s20 * cexpi(w2, T)
    vel = -1j * cdiv(as_complex(q), as_complex(Af * R) * w1 * w2) * hk_s.v
    B1, B2 = acceleration_brackets(design, earth)
    acc1 = 1j * p1 * cdiv(B1, as_complex(Af) * (w2 - w1)) * cumulative(vdot, w1)
    acc2 = 1j * p2 * cdiv(B2, as_complex(Af) * (w1 - w2)) * cumulative(vdot, w2)
    meas = p1 * c1 * cumulative(f_meas, w1) + p2 * c2 * cumulative(f_meas, w2)
    return ClosedFormSolution(
        ts=ts,
        d=d,
        free_term=free,
        velocity_term=vel,
        acceleration_term_1=acc1,
        acceleration_term_2=acc2,
        acceleration_term=acc1 + acc2,
        measurement_term=meas,
    )


__all__ = [
    "ClosedFormSolution",
    "LinearModelWarning",
    "LinearSolution",
    "MAX_LINEAR_DEVIATION",
    "MAX_SPEED_RATIO",
    "TransferFunction",
    "acceleration_variance",
    "band_acceleration_variances",
    "default_panels",
    "linear_closed_form",
    "quasi_steady_state",
    "simulate_linear",
    "transfer_function",
]
