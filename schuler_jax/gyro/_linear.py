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
- `transfer_function` / `stationary_variance`: frequency domain.
"""

import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._complex import cdiv, cexpi
from .._custom_types import Scalar, ScalarLike
from .._frames import as_complex, cis, east_north, latlon
from .._validate import is_concrete
from .._x64 import ensure_x64
from ..carrier import AbstractMotion, harmonic_phasors, harmonic_sum
from ._arguments import check_arguments
from ._closed_forms import modes, stiffness
from ._design import GyroPendulum
from ._drift import GyroDrift
from ._fast_gyro import AbstractSplitField, FastGyro
from ._initial import quasi_steady_state, velocity_term
from ._stepping import with_breakpoints
from ._torques import (
    VelocityMeasurementError,
    extras,
    linear_level_reading,
    linear_torque,
    unpack_extras,
)

# Documented validity range of (17): |d| and |v|/sqrt(gR) must be small. Past
# these, terms of relative size |d|^2 and |v|^2/(gR) that (17) drops exceed
# 1 % of the result (physics.md: "What (17) drops").
MAX_LINEAR_DEVIATION = 0.1  # [rad]
MAX_SPEED_RATIO = 0.1  # |v| / sqrt(g R) [-]


class LinearModelWarning(UserWarning):
    """The linear model (17) was used outside its validity range."""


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
    - `level`: the levels' filtered reading, forward + i left in the case's
        axes [rad], with a `level_lag`; else `None`.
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
    level: Complex[Array, " times"] | None = None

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
    q = design.uncorrected_H0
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


def _pva(motion: AbstractMotion, t):
    """A's inertial position, velocity and acceleration at `t`. Where the
    motion keeps the default derivatives (`velocity`, `acceleration` as
    forward-mode derivatives of `position`), all three from one nested JVP:
    the same values, traced once instead of three times (the compile time of
    a solver that differentiates them once more in time, `FastGyro`, is
    mostly these traces)."""
    cls = type(motion)
    if (
        cls.velocity is AbstractMotion.velocity
        and cls.acceleration is AbstractMotion.acceleration
    ):
        t = jnp.asarray(t, dtype=float)
        one = jnp.ones_like(t)

        def pv(s):
            return jax.jvp(motion.position, (s,), (one,))

        (r, v), (_, a) = jax.jvp(pv, (t,), (one,))
        return r, v, a
    return motion.position(t), motion.velocity(t), motion.acceleration(t)


def _east_north_kinematics(motion: AbstractMotion, t, rva=None):
    """Inertial horizontal $v$, $\\dot v$ of A as East + i North [m/s, m/s^2],
    and the twist rate $w_z$ of the East/North axes [rad/s].

    `motion.horizontal` gives the same in the transported frame, but through a
    quadrature of $w_z$ for the angle $\\psi$ at every call; the solvers here
    carry $\\psi$ along instead ($\\dot\\psi = -w_z$), which is exact and cheap.
    """
    r, v, a = _pva(motion, t) if rva is None else rva
    lat, lon = latlon(r)
    east, north = east_north(lon, lat)
    return (
        jax.lax.complex(v @ east, v @ north),
        jax.lax.complex(a @ east, a @ north),
        motion.twist(t),
    )


def linear_extra_kinematics(
    motion: AbstractMotion, t, names: tuple, drift: GyroDrift | None, pos=None
) -> Float[Array, " k"]:
    r"""The time-only inputs `names` (`_torques.extras`) that the built
    instrument's torques need in (17), packed real, in East/North axes: the
    time [s]; the case's angular velocity (East, North, up) [rad/s]
    (`AbstractMotion.case_angular_velocity`); its forward axis (East, North,
    normalised); the drift torque (East, North) [N m]. `pos`: A's inertial
    position if the caller has it."""
    t = jnp.asarray(t, dtype=float)
    r = motion.position(t) if pos is None else pos
    lat, lon = latlon(r)
    east, north = east_north(lon, lat)
    parts = []
    if "t" in names:
        parts.append(t[None])
    if "omega" in names:
        w = motion.case_angular_velocity(t)
        parts.append(jnp.stack([w @ east, w @ north, w @ jnp.cross(east, north)]))
    if "forward" in names or "drift" in names:
        f = motion.forward(t)
        fe, fn = f @ east, f @ north
        norm = jnp.sqrt(fe**2 + fn**2)
        fe, fn = fe / norm, fn / norm
        if "forward" in names:
            parts.append(jnp.stack([fe, fn]))
        if "drift" in names:
            assert drift is not None  # `extras` names it only with a drift
            m = drift.east_north(t, jax.lax.complex(fe, fn))
            parts.append(jnp.stack([m.real, m.imag]))
    return jnp.concatenate(parts) if parts else jnp.zeros((0,))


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
    to round-off.

    How the instrument is built (physics.md 1c; `_torques.extras`) adds the
    time-only inputs its torques need after the kinematics (the case's
    angular velocity and forward axis, the drift, the time), and a
    `level_lag` adds the levels' filtered reading (Re, Im, forward + i left)
    to the state, after $\\psi$."""

    design: GyroPendulum
    motion: AbstractMotion
    switches: Float[Array, " 3"] | None = None
    measurement_error: VelocityMeasurementError | None = None
    drift: GyroDrift | None = None

    def _extras(self) -> tuple:
        return extras(self.design, self.drift)

    def _extra_start(self) -> int:
        """Where the built instrument's extras start in `kinematics`."""
        n = 5 + (5 if self.switches is not None else 0)
        return n + (2 if self.measurement_error is not None else 0)

    def kinematics(self, t):
        """The forcing of (17) at `t`, packed real: Re, Im of the inertial
        horizontal $v$ [m/s] and $\\dot v$ [m/s^2] and the twist rate $w_z$
        [rad/s]; East/North axes (turned to the transported frame by the
        state's $\\psi$ in `rate`), or the transported frame for a motion with
        its own `horizontal`. With `switches`, also the motion's own $\\psi$
        (0 where the state carries it) and `_radial`; with a `measurement_error`,
        last, Re and Im of $\\delta v$ [m/s] in the same axes as $v$."""
        return self._kinematics(t)

    def _kinematics(self, t, rva=None):
        r"""`kinematics`, with A's inertial position, velocity and acceleration
        `rva` if the caller has them (traced once, not twice). Then the
        built instrument's extras (`linear_extra_kinematics`; turned to the
        transported frame for a motion with its own `horizontal`, as $\delta v$)."""
        psi = jnp.zeros(())
        own = _has_own_horizontal(self.motion)
        if own:
            hk = self.motion.horizontal(t)
            v, vdot, wz, psi = hk.v, hk.vdot, hk.twist, hk.psi
        else:
            v, vdot, wz = _east_north_kinematics(self.motion, t, rva)
        parts = [v.real, v.imag, vdot.real, vdot.imag, wz]
        if self.switches is not None:
            parts += [psi, *_radial(self.motion, t)]
        if self.measurement_error is not None:
            dv = self.measurement_error.east_north(t)
            if own:
                dv = cis(-psi) * dv
            parts += [dv.real, dv.imag]
        kin = jnp.stack(parts)
        names = self._extras()
        if not names:
            return kin
        pos = None if rva is None else rva[0]
        more = linear_extra_kinematics(self.motion, t, names, self.drift, pos)
        if own:
            more = _turn_extras(names, more, cis(-psi))
        return jnp.concatenate([kin, more])

    def harmonic_frequencies(self) -> Float[Array, " k"]:
        """The motion's harmonic lines [rad/s], which `FastGyro` propagates
        exactly; none with `switches` (the comparison's radial terms would
        hold the lines' vertical part too: there they stay forcing)."""
        if self.switches is not None:
            return jnp.zeros((0,))
        return self.motion.harmonic_frequencies()

    def harmonic_kinematics(self, t) -> Float[Array, " n"]:
        """`kinematics(t)` with the lines' horizontal $v$, $\\dot v$ taken out,
        then the lines' coefficients of $\\cos\\omega_k t$, $\\sin\\omega_k t$
        (`AbstractMotion.harmonic_kinematics`) in the same horizontal axes: Re
        and Im of $\\dot v$'s, then of $v$'s, `(k, 2)` each, flattened."""
        omega = self.harmonic_frequencies()
        if omega.shape[0] == 0:
            return self.kinematics(t)
        m = self.motion
        pos, vel, acc = _pva(m, t)
        kin = self._kinematics(t, (pos, vel, acc))
        V, Acc = m.harmonic_kinematics(t)

        def axes(r):
            lat, lon = latlon(r)
            return jnp.stack(east_north(lon, lat))

        en = axes(pos)
        # The East/North axes at A move with the lines' displacement X (the
        # carrier's 330 m/s of Earth rotation seen on axes turned by X/R: as
        # large as the lines' own velocity for a roll, 5e-5 m/s at 10 m):
        # v . De[X], to first order, with X from the velocity coefficients
        # (X_0 = -V_1/w, X_1 = V_0/w; the slow axes' rate leaves 1e-4 of it).
        X = jnp.stack([-V[:, 1], V[:, 0]], axis=1) / omega[:, None, None]
        dEN = jax.vmap(lambda x: jax.jvp(axes, (pos,), (x,))[1])(X.reshape(-1, 3))
        dEN = dEN.reshape(X.shape[:2] + (2, 3))
        # The slow velocity and acceleration (a line's own on its X is second
        # order: it stays in the rest).
        u = harmonic_phasors(omega, t)
        v = vel - harmonic_sum(V, u)
        a = acc - harmonic_sum(Acc, u)
        ve, vn = V @ en[0] + dEN[..., 0, :] @ v, V @ en[1] + dEN[..., 1, :] @ v
        ae, an = Acc @ en[0] + dEN[..., 0, :] @ a, Acc @ en[1] + dEN[..., 1, :] @ a
        parts = [ae, an, ve, vn]
        i = self._omega_index()
        if i is not None:
            # The case's rotation lines (East, North, up), the axes moved by
            # the lines' displacement as above.
            Q = m.harmonic_case_rates(t)
            w = m.case_angular_velocity(t) - harmonic_sum(Q, u)
            up = jnp.cross(en[0], en[1])
            parts += [
                Q @ en[0] + dEN[..., 0, :] @ w,
                Q @ en[1] + dEN[..., 1, :] @ w,
                Q @ up,
            ]
        own = _has_own_horizontal(self.motion)
        if own:
            # Its kinematics are in the transported frame: turn by -psi.
            psi = self.motion.horizontal(t).psi
            c, s = jnp.cos(psi), jnp.sin(psi)
            ae, an, ve, vn = parts[:4]
            turned = [
                c * ae + s * an,
                c * an - s * ae,
                c * ve + s * vn,
                c * vn - s * ve,
            ]
            if i is not None:
                we, wn = parts[4:6]
                turned += [c * we + s * wn, c * wn - s * we, parts[6]]
            parts = turned
        rest = kin.at[:4].add(
            -jnp.stack([jnp.sum(x * u) for x in parts[2:4] + parts[:2]])
        )
        if i is not None:
            rest = rest.at[i : i + 3].add(
                -jnp.stack([jnp.sum(x * u) for x in parts[4:]])
            )
        return jnp.concatenate([rest] + [x.reshape(-1) for x in parts])

    def _omega_index(self) -> int | None:
        """Where the case's angular velocity (East, North, up) sits in
        `kinematics`, if there (lines only without `switches`)."""
        names = self._extras()
        if "omega" not in names or self.switches is not None:
            return None
        return self._extra_start() + (1 if "t" in names else 0)

    def with_harmonics(self, hkin, u) -> Float[Array, " n"]:
        """The packed `kinematics` from `harmonic_kinematics` and the lines'
        oscillators `u`, shape `(k, 2)`: the lines' $v$ and $\\dot v$ added
        back, linear in `u`."""
        k = u.shape[0]
        if k == 0:
            return hkin
        i = self._omega_index()
        n_parts = 4 if i is None else 7
        n = hkin.shape[0] - 2 * n_parts * k
        parts = [
            hkin[n + 2 * k * j : n + 2 * k * (j + 1)].reshape(k, 2)
            for j in range(n_parts)
        ]
        ae, an, ve, vn = parts[:4]
        lines = jnp.stack([jnp.sum(x * u) for x in (ve, vn, ae, an)])
        kin = hkin[:n].at[:4].add(lines)
        if i is None:
            return kin
        return kin.at[i : i + 3].add(jnp.stack([jnp.sum(x * u) for x in parts[4:]]))

    def _inputs(self, y, kin):
        r"""$v$, $\dot v$, $\delta v$ and the extras (`linear_torque`'s
        `extra`) in the transported frame, $\psi$ and $\dot\psi$, from the
        state and the packed kinematics."""
        v = jax.lax.complex(kin[0], kin[1])
        vdot = jax.lax.complex(kin[2], kin[3])
        if self.measurement_error is None:
            dv = jnp.zeros((), jnp.complex128)
        else:
            i = self._extra_start() - 2
            dv = jax.lax.complex(kin[i], kin[i + 1])
        names = self._extras()
        raw = unpack_extras(names, "linear", kin[self._extra_start() :])
        own = _has_own_horizontal(self.motion)
        psi = kin[5] if (own and self.switches is not None) else y[4]
        rot = None if own else cis(-psi)  # East/North -> transported frame
        if rot is not None:
            v, vdot, dv = rot * v, rot * vdot, rot * dv
        extra = _complex_extras(raw, rot)
        return v, vdot, dv, extra, psi, -kin[4]

    def _level_state(self, y):
        if self.design.level_lag is None:
            return None
        return jax.lax.complex(y[5], y[6])

    def rate(self, y, kin):
        d = self.design
        earth = self.motion.earth
        A, H0, R = d.A, d.H0, earth.R
        v, vdot, dv, extra, psi, psi_dot = self._inputs(y, kin)
        dd = jax.lax.complex(y[0], y[1])
        ddot = jax.lax.complex(y[2], y[3])
        level = self._level_state(y)
        if self.switches is None:
            k = stiffness(d, earth)
            f = as_complex(d.m * d.z_M - A / R) * vdot + 1j * as_complex(H0 / R) * v
            torque = linear_torque(d, dd, ddot, v, vdot, dv, earth.g, R, extra, level)
            reading = (vdot, earth.g, extra.get("forward"))
        else:
            k, f, torque, reading = self._extended(
                v, vdot, dv, psi, dd, ddot, kin[6:10], extra, level
            )
        # A d'' = f + i H0 d' - k d (+ the torques), eq. (17).
        dddot = (
            f + 1j * as_complex(H0) * ddot - as_complex(k) * dd + torque
        ) / as_complex(A)
        out = [ddot.real, ddot.imag, dddot.real, dddot.imag, psi_dot]
        if level is not None:
            # T_L y' = tau - y, the levels' lag in the case's axes.
            tau = linear_level_reading(dd, *reading)
            lag = (tau - level) / as_complex(d.level_lag)
            out += [lag.real, lag.imag]
        return jnp.stack(out)

    def initial_level(self, t0, y0) -> Float[Array, " 2"]:
        """The levels' reading at `t0` for the state `y0` (its first five
        entries), as (Re, Im): where the lag's state starts, the levels
        settled on their reading; the same reading `rate` filters."""
        kin = self.kinematics(t0)
        v, vdot, dv, extra, psi, _ = self._inputs(y0, kin)
        dd = jax.lax.complex(y0[0], y0[1])
        if self.switches is None:
            reading = (vdot, self.motion.earth.g, extra["forward"])
        else:
            ddot = jax.lax.complex(y0[2], y0[3])
            reading = self._extended(
                v, vdot, dv, psi, dd, ddot, kin[6:10], extra, None
            )[3]
        tau = linear_level_reading(dd, *reading)
        return jnp.stack([tau.real, tau.imag])

    def _extended(self, v_tr, vdot_tr, dv_tr, psi, dd, ddot, radial, extra, level):
        """Stiffness $k_0$, forcing and torques of the comparison's equation
        (see `compare_models`) for the state's `dd`, `ddot` and transported
        `v`, `vdot`, `dv` and extras; and the levels' reading's inputs
        $(\\dot v, g_a, \varphi)$."""
        des, earth = self.design, self.motion.earth
        assert self.switches is not None  # called only with switches
        s_speed, s_heave, s_frame = self.switches
        m, z, A, C, H0 = des.m, des.z_M, des.A, des.C, des.H0
        rot = cis((1 - s_frame) * psi)  # 1: transported; cis(psi): East/North
        v, vdot, dv = rot * v_tr, rot * vdot_tr, rot * dv_tr
        extra = _complex_extras(extra, rot, turn_only=True)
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
        torque = linear_torque(des, dd, ddot, v, vdot, dv, g_a, r, extra, level)
        return k0, f, torque, (vdot, g_a, extra.get("forward"))


def _turn_extras(names: tuple, packed, rot):
    """The packed extras with their East/North vectors (the case's horizontal
    angular velocity, forward axis, drift torque) turned by `rot` (complex)."""
    out = []
    for k, part in unpack_extras(names, "linear", packed).items():
        if k == "t":
            out.append(part[None])
            continue
        z = rot * jax.lax.complex(part[0], part[1])
        out.append(jnp.concatenate([jnp.stack([z.real, z.imag]), part[2:]]))
    return jnp.concatenate(out)


def _complex_extras(raw: dict, rot, turn_only: bool = False) -> dict:
    """`linear_torque`'s `extra` from the unpacked real extras: the case's
    horizontal angular velocity `"omega"`, its yaw rate `"yaw"`, the forward
    axis and the drift as complex numbers, turned by `rot` (None: as they
    are). With `turn_only`, `raw` is such a dict already, and only turned."""
    out = dict(raw)
    for k in ("omega", "forward", "drift"):
        if k not in raw:
            continue
        z = raw[k] if turn_only else jax.lax.complex(raw[k][0], raw[k][1])
        out[k] = z if rot is None else rot * z
        if k == "omega" and not turn_only:
            out["yaw"] = raw[k][2]
    return out


def simulate_linear(
    design: GyroPendulum,
    motion: AbstractMotion,
    t0: ScalarLike,
    t1: ScalarLike,
    *,
    saveat: diffrax.SaveAt | None = None,
    d0: complex | None = None,
    d0_dot: complex | None = None,
    solver: diffrax.AbstractSolver | None = None,
    stepsize_controller: diffrax.AbstractStepSizeController | None = None,
    dt0: ScalarLike | None = None,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    max_steps: int | None = 1_000_000,
    throw: bool = True,
    progress_meter: diffrax.AbstractProgressMeter = diffrax.NoProgressMeter(),
    measurement_error: VelocityMeasurementError | None = None,
    allow_unstable: bool = False,
    drift: GyroDrift | None = None,
) -> LinearSolution:
    """Solve Magnus (1966) eq. (17) with diffrax for the motion of the suspension
    point, in the non-twisting horizontal frame, with the design's damping,
    erection (saturation included) and velocity correction (physics.md 1b).

    The state is $(\\Re d, \\Im d, \\Re\\dot d, \\Im\\dot d, \\psi)$ (diffrax's
    complex support is incomplete). Arguments after `t1` are diffrax's, with
    defaults suited to (17). The default solver, `FastGyro(project=False)`
    (exponential Rosenbrock 4(3)), propagates the linear part of (17), whose
    coefficients are constant (nutation, precession, damping, erection), and
    the motion's harmonic lines (a roll's or a vibration's,
    `AbstractMotion.harmonic_frequencies`) exactly by matrix exponentials at
    every step, so its adaptive step is set by the manoeuvres, not by the
    nutation. Measured against `linear_closed_form` with the defaults: one
    hour of `ship_scenario()` in 6579 steps at 30 rad/s and 6597 at 450 rad/s
    (1.8e-10 and 9.5e-11 relative); five minutes of a 200 m/s standard-rate
    180 deg turn at 450 rad/s in 957 steps (2.2e-12), where the former
    default, `diffrax.Tsit5()`, which resolves the nutation, stops at its
    1e6-step limit. Every step ends on the motion's `breakpoints()` (see
    `simulate_nonlinear`).

    **Arguments:**

    - `design`: the gyro-pendulum; it must be stable (else an error naming
        the growing mode, `modes(design).verdict()`).
    - `motion`: the motion of the suspension point.
    - `t0`, `t1`: time span [s].
    - `saveat`: diffrax `SaveAt` (default: `t0` and `t1`).
    - `solver`: default `FastGyro(project=False)`; `stepsize_controller`:
        default `PIDController(rtol=1e-8, atol=1e-10)` for `FastGyro` (its
        embedded estimate is pessimistic: the errors above are 50-5000 times
        below it), `PIDController(rtol=1e-10, atol=1e-14)` for another solver
        (e.g. `diffrax.Tsit5()`); `dt0`: default `None` (diffrax picks it) for
        `FastGyro`, a twentieth of the fastest natural period otherwise.
    - `d0`, `d0_dot`: initial deviation [rad] and rate [rad/s] in the transported
        frame; default: `quasi_steady_state` (no free oscillation).
    - `max_steps`, `throw`: as in diffrax. With `throw=False` a failure is
        reported in `result` and the arrays are NaN; never a silent success.
    - `measurement_error`: the error of the velocity the corrector measures
        (`VelocityMeasurementError`), or `None` (exact).
    - `allow_unstable`: solve an unstable design anyway (a growing mode, e.g.
        the nutation under erection without damping, is then seen growing).
    - `drift`: a disturbing torque on the gyro (`GyroDrift`; $-im_d$ on the
        right of (17)), or `None`.

    How the instrument is built (physics.md 1c; `GyroPendulum`) acts here as
    in (8): a case-referenced damper's forcing $-ic(\\omega_{case} - iv/R)$,
    the erection's axis limit, cut-offs and start-up gain (a time-varying
    gain: (17) stays linear in $d$), and the levels' lag, whose state
    (forward + i left) is started on their reading at `t0`. The free and
    velocity terms of the result are those of the running gain; the rest,
    drift and case forcing included, is `acceleration_term`.

    **Returns:** a `LinearSolution`. Outside the linear range (see
    `MAX_LINEAR_DEVIATION`, `MAX_SPEED_RATIO`) a `LinearModelWarning` is issued
    when called eagerly, and `within_linear_range` is false.
    """
    check_arguments(design=design, motion=motion, t0=t0, t1=t1)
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
        drift=drift,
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
    drift=None,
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
    field = _Field(design, motion, measurement_error=measurement_error, drift=drift)
    if design.level_lag is not None:
        y0 = jnp.concatenate([y0, field.initial_level(t0, y0)])
    if solver is None:
        solver = FastGyro(project=False)
    if stepsize_controller is None:
        stepsize_controller = (
            diffrax.PIDController(rtol=1e-8, atol=1e-10)
            if isinstance(solver, FastGyro)
            else diffrax.PIDController(rtol=1e-10, atol=1e-14)
        )
    if dt0 is None and not isinstance(solver, FastGyro):
        dt0 = _default_dt0(md)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        solver,
        t0,
        t1,
        dt0,
        y0,
        saveat=saveat,
        stepsize_controller=with_breakpoints(stepsize_controller, motion),
        adjoint=adjoint,
        max_steps=max_steps,
        throw=throw,
        progress_meter=progress_meter,
    )
    assert sol.ys is not None  # the `saveat` saves y
    ys = jnp.where(sol.result == diffrax.RESULTS.successful, sol.ys, jnp.nan)
    d = jax.lax.complex(ys[:, 0], ys[:, 1])
    d_dot = jax.lax.complex(ys[:, 2], ys[:, 3])
    out = _assemble(design, motion, sol.ts, d, d_dot, ys[:, 4], d0, d0_dot, v0, t0, md)
    out = eqx.tree_at(lambda s: (s.result, s.stats), out, (sol.result, sol.stats))
    if design.level_lag is None:
        return out
    level = jax.lax.complex(ys[:, 5], ys[:, 6])
    return eqx.tree_at(lambda s: s.level, out, level, is_leaf=lambda x: x is None)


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
    if not is_concrete(sol.max_deviation):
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


__all__ = [
    "linear_extra_kinematics",
    "LinearModelWarning",
    "LinearSolution",
    "MAX_LINEAR_DEVIATION",
    "MAX_SPEED_RATIO",
    "quasi_steady_state",
    "simulate_linear",
]
