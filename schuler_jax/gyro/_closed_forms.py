r"""Closed forms of Magnus (1966): stiffness, modes, body pendulum, tuning; and
their extension to the damped, erected, velocity-corrected instrument
(physics.md, section 1b).

Every function takes one design and one Earth and returns float64 scalars; all
are `jit`-, `vmap`- and `grad`-able. The tuning roots are differentiated
implicitly (through the cubic, not through the iteration that finds them).

**Modes with damping and erection.** With $d \sim e^{i\omega t}$ the complete
linear equation (physics.md 1b),
$A\ddot d + (c - iH_0)\dot d + (k - i\kappa)d = \ldots$, has the characteristic
equation $A\omega^2 - (H_0 + ic)\omega - (k - i\kappa) = 0$ (substitute
$\dot d = i\omega d$, $\ddot d = -\omega^2 d$ and multiply by $-1$). Its roots
are complex; $|e^{i\omega t}| = e^{-\Im\omega\,t}$, so $\Im\omega > 0$ is decay
with time constant $1/\Im\omega$ and $\Im\omega < 0$ growth. To first order in
$c$ and $\kappa$ (differentiate the equation: $(2A\omega - H_0)\,\delta\omega =
i\omega\,\delta c - i\,\delta\kappa$, and $2A\omega_{1,2} - H_0 = \pm A(\omega_1 -
\omega_2)$):

$$\Im\omega_1 = \frac{c\,\omega_1 - \kappa}{A(\omega_1 - \omega_2)}, \qquad
\Im\omega_2 = \frac{\kappa - c\,\omega_2}{A(\omega_1 - \omega_2)},$$

so for a gyro ($\omega_1 \approx H_0/A > 0 > \omega_2$) damping damps both modes,
erection damps the precession at $\approx \kappa/H_0$ and makes the nutation
GROW at $\approx \kappa/H_0$. A root is real only where both
$A\omega^2 - H_0\omega - k = 0$ and $c\,\omega = \kappa$: the nutation crosses
into stability exactly at $c = \kappa/\omega_1$ (undamped $\omega_1$), the
`damping_threshold` (for $k > 0$; the precession, $\omega_2 < 0$, never
crosses). For a top ($k < 0$, both roots of the sign of $H_0$) damping
destroys the gyroscopic stability (Kelvin-Tait-Chetaev): $\Im\omega_2 < 0$.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex

from .._complex import cdiv, csqrt
from .._constraints import constraints_of
from .._custom_types import BoolScalar, Scalar
from .._validate import is_concrete
from ..carrier import Earth, default_earth
from ._arguments import check_arguments
from ._design import GyroPendulum

_TWO_PI = 2 * jnp.pi


def stiffness(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """Restoring stiffness $k = m g z_M - (3g/R)(C - A)$ [N m/rad], Magnus (1966),
    eq. (12): the pendulum moment of gravity minus the gravity-gradient moment.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    d = design
    return d.m * earth.g * d.z_M - 3 * earth.g / earth.R * (d.C - d.A)


class Modes(eqx.Module):
    """Free oscillation modes of (17), Magnus (1966), eqs. (18), (19), with
    damping and erection (physics.md 1b; module docstring).

    **Fields:**

    - `k`: stiffness, eq. (12) [N m/rad].
    - `omega_nutation`, `omega_precession`: the frequencies $\\omega_1$,
        $\\omega_2$ [rad/s]; the sign is the sense of circular motion (positive:
        anticlockwise seen from above). Undamped: the real roots of
        $A\\omega^2 - H_0\\omega - k = 0$, NaN when `stable` is false (the roots
        are not real). Damped or erected: the real parts of the complex roots.
    - `period_nutation`, `period_precession`: $2\\pi/|\\omega|$ [s]; infinite for a
        zero frequency, NaN when an undamped design is unstable.
    - `stable`: undamped: gyroscopic stability $H_0^2 + 4Ak \\ge 0$ for
        $H_0 \\ne 0$, $k > 0$ for $H_0 = 0$ (neutral: the modes neither decay nor
        grow). Damped or erected: both modes decay ($\\Im\\omega > 0$).
    - `root_nutation`, `root_precession`: the complex roots of
        $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$ [rad/s]
        (complex128; real for an undamped stable design).
    - `decay_time_nutation`, `decay_time_precession`: $1/\\Im\\omega$ [s]: the
        time in which the mode's amplitude falls by $e$; `inf` where it is
        undamped, NEGATIVE where it grows ($-1/\\Im\\omega$ is then its
        e-folding time).
    - `nutation_stable`, `precession_stable`: whether each mode does not grow
        (undamped: `stable`).
    - `damping_threshold`: $\\kappa/\\omega_1$ with the undamped nutation
        $\\omega_1$ [N m s]: the least damping for which the erection does not
        make the nutation grow (exact, for $k > 0$ and $H_0 \\ge 0$; NaN where
        the undamped design is unstable).

    `verdict()` says it in words, naming the mode that grows.
    """

    k: Scalar
    omega_nutation: Scalar
    omega_precession: Scalar
    period_nutation: Scalar
    period_precession: Scalar
    stable: BoolScalar
    root_nutation: Complex[Array, ""]
    root_precession: Complex[Array, ""]
    decay_time_nutation: Scalar
    decay_time_precession: Scalar
    nutation_stable: BoolScalar
    precession_stable: BoolScalar
    damping_threshold: Scalar

    def verdict(self) -> str:
        """The stability verdict in words (eager: needs concrete values),
        e.g. "unstable: the nutation GROWS, e-folding time 12.5 s (...)"."""
        if not is_concrete(*jax.tree.leaves(self)):
            raise ValueError("`Modes.verdict()` needs concrete values (not traced).")

        def about(name, tau):
            tau = float(tau)
            if math.isinf(tau):
                return f"the {name} is undamped (neutral)"
            if tau > 0:
                return f"the {name} decays with time constant {tau:.4g} s"
            return f"the {name} GROWS, e-folding time {-tau:.4g} s"

        parts = [
            about("nutation", self.decay_time_nutation),
            about("precession", self.decay_time_precession),
        ]
        undamped = math.isinf(float(self.decay_time_nutation)) and math.isinf(
            float(self.decay_time_precession)
        )
        if bool(self.stable):
            return "stable: " + "; ".join(parts) + "."
        if undamped or math.isnan(float(self.omega_nutation)):
            return (
                "unstable: H0^2 + 4 A k < 0 (or k <= 0 for H0 = 0): no gyroscopic "
                "stability (Magnus (1966), eq. 18); " + "; ".join(parts) + "."
            )
        hints = []
        thr = float(self.damping_threshold)
        if not bool(self.nutation_stable) and math.isfinite(thr) and thr > 0:
            hints.append(
                "the erection makes the nutation grow unless the damping exceeds "
                f"kappa/omega_1 = {thr:.4g} N m s"
            )
        if not bool(self.precession_stable) and float(self.k) < 0:
            hints.append(
                "k < 0 (centre of mass above A): damping destroys the gyroscopic "
                "stability of a top"
            )
        hint = f" ({'; '.join(hints)})" if hints else ""
        return "unstable: " + "; ".join(parts) + hint + "."


def _periods(w: Scalar) -> Scalar:
    aw = jnp.abs(w)
    safe = jnp.where(aw > 0, aw, 1.0)
    return jnp.where(aw > 0, _TWO_PI / safe, jnp.where(jnp.isnan(w), jnp.nan, jnp.inf))


def _modes_of(k, r1, r2, w1, w2, nut_ok, prec_ok, threshold) -> Modes:
    """`Modes` from the complex roots `r1`, `r2` [rad/s] and their reported
    real parts `w1`, `w2`: the periods and decay times follow from them."""
    return Modes(
        k=k,
        omega_nutation=w1,
        omega_precession=w2,
        period_nutation=_periods(w1),
        period_precession=_periods(w2),
        stable=nut_ok & prec_ok,
        root_nutation=r1,
        root_precession=r2,
        decay_time_nutation=_decay_time(r1.imag),
        decay_time_precession=_decay_time(r2.imag),
        nutation_stable=nut_ok,
        precession_stable=prec_ok,
        damping_threshold=threshold,
    )


def modes(design: GyroPendulum, earth: Earth | None = None) -> Modes:
    """Nutation and precession frequencies, exact, Magnus (1966), eq. (18).

    $\\omega_{1,2} = \\frac{H_0}{2A}\\left[1 \\pm \\sqrt{1 + 4Ak/H_0^2}\\right]$, evaluated
    without cancellation: with $q = \\sqrt{H_0^2 + 4Ak}$ and $s = \\mathrm{sign}(H_0)$,
    $\\omega_1 = (H_0 + s q)/(2A)$ and $\\omega_2 = -2k/(H_0 + s q)$ (from
    $\\omega_1\\omega_2 = -k/A$). For $H_0 = 0$ this gives $\\pm\\sqrt{k/A}$.

    **Arguments:**

    - `design`: the gyro-pendulum.
    - `earth`: the Earth model (default `Earth()`).

    **Returns:** a `Modes`.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    A, H0 = design.A, design.H0
    k = stiffness(design, earth)
    disc = H0**2 + 4 * A * k
    stable = jnp.where(H0 == 0, k > 0, disc >= 0)
    q = jnp.sqrt(jnp.where(stable, disc, 0.0))
    s = jnp.where(H0 >= 0, 1.0, -1.0)
    den = H0 + s * q
    den_safe = jnp.where(den != 0, den, 1.0)
    w1 = jnp.where(stable, den / (2 * A), jnp.nan)
    w2 = jnp.where(stable & (den != 0), -2 * k / den_safe, jnp.nan)
    # k = 0 with H0 = 0 is neutral (both frequencies 0); flagged unstable above.
    r1, r2 = complex_roots(design, earth)
    undamped = design.undamped
    nut_ok = jnp.where(undamped, stable, r1.imag > 0)
    prec_ok = jnp.where(undamped, stable, r2.imag > 0)
    # Undamped, the old real roots, bit for bit; otherwise the real parts.
    w1 = jnp.where(undamped, w1, r1.real)
    w2 = jnp.where(undamped, w2, r2.real)
    w1_free = jnp.where(stable, den / (2 * A), jnp.nan)
    w1_safe = jnp.where(w1_free > 0, w1_free, 1.0)
    threshold = jnp.where(
        w1_free > 0, design.erection / w1_safe, jnp.where(stable, jnp.inf, jnp.nan)
    )
    return _modes_of(k, r1, r2, w1, w2, nut_ok, prec_ok, threshold)


def _decay_time(im: Scalar) -> Scalar:
    """$1/\\Im\\omega$ [s]; `inf` for an undamped mode."""
    safe = jnp.where(im != 0, im, 1.0)
    return jnp.where(im != 0, 1 / safe, jnp.inf)


def complex_roots(
    design: GyroPendulum, earth: Earth | None = None
) -> tuple[Complex[Array, ""], Complex[Array, ""]]:
    """The complex roots $(\\omega_1, \\omega_2)$ of the characteristic equation
    of the damped, erected (17), $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$
    [rad/s] (physics.md 1b; module docstring), as in (18) without
    cancellation: with the principal root $q = \\sqrt{(H_0 + ic)^2 + 4A(k -
    i\\kappa)}$ and $s = \\mathrm{sign}(H_0)$, $\\omega_1 = (H_0 + ic + sq)/(2A)$
    (nutation) and $\\omega_2 = -2(k - i\\kappa)/(H_0 + ic + sq)$ (precession).

    Without damping and erection they are the real roots of (18) exactly
    (zero imaginary parts), or the complex pair of a gyroscopically unstable
    design. Derivatives with respect to `damping` and `erection` are exact,
    also at zero. `damping` and `erection` are read from `design`.

    **Returns:** `(w1, w2)`, complex128.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    A, H0, c, kappa = design.A, design.H0, design.damping, design.erection
    k = stiffness(design, earth)
    # (H0 + ic)^2 + 4A(k - i kappa): the real part written as the undamped
    # discriminant H0^2 + 4Ak when c = 0, bit for bit.
    disc = jax.lax.complex(H0**2 - c**2 + 4 * A * k, 2 * H0 * c - 4 * A * kappa)
    q = csqrt(disc)
    sgn = jnp.where(H0 >= 0, 1.0, -1.0)
    den = jax.lax.complex(H0 + sgn * q.real, c + sgn * q.imag)
    nonzero = (den.real != 0) | (den.imag != 0)
    den_safe = jnp.where(nonzero, den, jnp.ones_like(den))
    w1 = jax.lax.complex(den.real / (2 * A), den.imag / (2 * A))
    w2 = cdiv(jax.lax.complex(-2 * k, 2 * kappa), den_safe)
    w2 = jnp.where(nonzero, w2, jnp.full_like(w2, jnp.nan))
    return w1, w2


def fast_gyro_modes(design: GyroPendulum, earth: Earth | None = None) -> Modes:
    """The fast-gyro approximations $\\omega_1 \\approx H_0/A$,
    $\\omega_2 \\approx -k/H_0$, Magnus (1966), eq. (19), valid for
    $4Ak/H_0^2 \\ll 1$ (NaN precession for $H_0 = 0$); with damping and
    erection the leading imaginary parts (module docstring),
    $\\Im\\omega_1 \\approx c/A - \\kappa/H_0$ and
    $\\Im\\omega_2 \\approx \\kappa/H_0 + ck/H_0^2$, and the damping threshold
    $\\kappa A/H_0$.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    k = stiffness(design, earth)
    H0, A, c, kappa = design.H0, design.A, design.damping, design.erection
    H0_safe = jnp.where(H0 != 0, H0, 1.0)
    w1 = H0 / A
    w2 = jnp.where(H0 != 0, -k / H0_safe, jnp.nan)
    stable = jnp.where(H0 == 0, k > 0, H0**2 + 4 * A * k >= 0)
    im1 = jnp.where(H0 != 0, c / A - kappa / H0_safe, jnp.nan)
    im2 = jnp.where(H0 != 0, kappa / H0_safe + c * k / H0_safe**2, jnp.nan)
    undamped = design.undamped
    im1 = jnp.where(undamped, 0.0, im1)
    im2 = jnp.where(undamped, 0.0, im2)
    nut_ok = jnp.where(undamped, stable, im1 > 0)
    prec_ok = jnp.where(undamped, stable, im2 > 0)
    r1, r2 = jax.lax.complex(w1, im1), jax.lax.complex(w2, im2)
    threshold = jnp.where(H0 != 0, kappa * A / H0_safe, jnp.nan)
    return _modes_of(k, r1, r2, w1, w2, nut_ok, prec_ok, threshold)


def body_pendulum_tuning(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """Schuler tuning of the body pendulum, $z_M = A/(mR)$ [m], Magnus (1966),
    eq. (11): the reduced pendulum length equals the Earth radius. Uses `m` and
    `A` of `design` (its `z_M` and `H0` are ignored).
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    return design.A / (design.m * earth.R)


def body_pendulum_period(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """Period of the Schuler-tuned body pendulum,
    $T = T_S\\sqrt{A/(4A - 3C)}$ [s], Magnus (1966), eq. (14).

    Rod ($C = 0$): $T_S/2$; $C = A$: $T_S$. For $C \\ge 4A/3$ the stiffness
    $k = g(4A - 3C)/R$ is not positive: the period is `inf` (no oscillation),
    and `body_pendulum_stable` is false for $C > 4A/3$ (the vertical is
    unstable) and for $C = 4A/3$ (neutral). Uses `A` and `C` only.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    den = 4 * design.A - 3 * design.C
    ok = den > 0
    return jnp.where(
        ok,
        earth.schuler_period * jnp.sqrt(design.A / jnp.where(ok, den, 1.0)),
        jnp.inf,
    )


def body_pendulum_stable(design: GyroPendulum) -> BoolScalar:
    """Whether the tuned body pendulum is stable on the vertical, $C < 4A/3$."""
    check_arguments(design=design)
    return 3 * design.C < 4 * design.A


def fast_gyro_tuning(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """The fast-gyro Schuler tuning $z_M \\approx |H_0|/(m\\sqrt{Rg})$ [m],
    Magnus (1966), eq. (26) (uses `m` and `H0` of `design`)."""
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    return jnp.abs(design.H0) / (design.m * earth.orbital_speed)


# --- Tuning conditions (25) -------------------------------------------------
#
# With x = m R z_M / A (z_M in units of the body-pendulum tuning A/(mR)),
# a = 3 (1 - C/A) and h = H0^2 R / (g A^2) = (H0/A)^2 / omega_S^2, the cubic of
# physics.md, k D^2 = H0^2 m z_M R with D = m z_M R - A, becomes
#     f(x) = (x + a)(x - 1)^2 - h x = x^3 + (a - 2) x^2 + (1 - 2a - h) x + a = 0.
# A real gyro has h ~ 1e10: the roots are ~ +sqrt(h) (nu = 2), ~ -a/h (nu = 1)
# and ~ -sqrt(h). Scaling keeps every coefficient O(1) or O(h) and the roots
# well separated; the small root is found through Vieta (q = -a / r_big), not
# by subtracting nearly equal numbers.
#
# With a velocity corrector of gain s the velocity term of (17) is
# i (1 - s)(H0/R) v, so the condition is m z_M - A/R + (1 - s) H0/(R w_nu) = 0
# while w_nu is still a root of A w^2 - H0 w - k = 0. With w_nu = -(1 - s) H0/D:
# (1 - s) H0^2 (m z_M R - s A) = k D^2, i.e. with h' = (1 - s) h
#     f(x) = (x + a)(x - 1)^2 - h' (x - s),
# the same cubic with h -> h' and the constant term a + h' s. At s = 1 it is
# (x + a)(x - 1)^2: z_M = A/(mR), the body pendulum's tuning, for any H0.


def _cubic(x, a, h, s):
    return ((x + (a - 2)) * x + (1 - 2 * a - h)) * x + (a + h * s)


def _cubic_dx(x, a, h):
    return (3 * x + 2 * (a - 2)) * x + (1 - 2 * a - h)


def _newton(x, a, h, s, n):
    def body(_, x):
        fp = _cubic_dx(x, a, h)
        step = jnp.where(fp != 0, _cubic(x, a, h, s) / jnp.where(fp != 0, fp, 1.0), 0.0)
        return jnp.where(jnp.isfinite(x), x - step, x)

    return jax.lax.fori_loop(0, n, body, x)


def _cubic_roots_scaled(a, h, s):
    """The real roots of f, as (largest, middle, smallest); NaN where complex."""
    # Largest root: Newton from above converges monotonically, since f is
    # convex and increasing to the right of its largest root. The start is an
    # upper bound: for x - 1 >= 2 sqrt(|h|) + 2|a| + 2 and x >= s,
    # (x + a)(x - 1)^2 > h (x - s).
    x0 = 3 + 2 * jnp.sqrt(jnp.abs(h)) + 2 * jnp.abs(a) + s
    # From x0 ~ 2 sqrt(h) Newton needs a few steps to reach quadratic
    # convergence; at h = 0 (a double root at 1) convergence is linear, and 80
    # halvings reach round-off.
    r1 = _newton(x0, a, h, s, 80)
    # Deflate: f(x) = (x - r1)(x^2 + p x + q), constant term -r1 q = a + h s.
    p = (a - 2) + r1
    q = -(a + h * s) / r1
    disc = p * p - 4 * q
    real = disc >= 0
    sq = jnp.sqrt(jnp.where(real, disc, 0.0))
    t = -(p + jnp.where(p >= 0, sq, -sq)) / 2
    t_safe = jnp.where(t != 0, t, 1.0)
    u = jnp.where(t != 0, q / t_safe, 0.0)
    lo, hi = jnp.minimum(t, u), jnp.maximum(t, u)
    lo, hi = _newton(lo, a, h, s, 3), _newton(hi, a, h, s, 3)
    return r1, jnp.where(real, hi, jnp.nan), jnp.where(real, lo, jnp.nan)


def _implicit(x, a, h, s):
    """One implicit-function step: the value stays `x` (a root to round-off),
    the derivative is $-f_\\theta / f_x$ exactly, without differentiating the
    iteration that found `x`.
    """
    x = jax.lax.stop_gradient(x)
    fx = jax.lax.stop_gradient(_cubic_dx(x, a, h))
    fx = jnp.where(fx != 0, fx, jnp.inf)
    return x - _cubic(x, a, h, s) / fx


class Tuning(eqx.Module):
    """Schuler tuning distances $z_M$ of a gyro-pendulum [m], Magnus (1966).

    **Fields:**

    - `z_M_body`: body-pendulum tuning $A/(mR)$, eq. (11).
    - `z_M_nu1`: exact root of (25) for $\\nu = 1$ (nutation zero-pole
        cancellation): $\\approx -3g(C - A)A^2/(m R^2 H_0^2)$, i.e. $\\approx 0$
        for a fast gyro. NaN where the cubic has no such real root.
    - `z_M_nu2`: exact root of (25) for $\\nu = 2$ (precession), the largest
        root of the cubic (positive): the Schuler tuning of a gyro-pendulum.
    - `z_M_third`: the third root of the cubic ($\\approx -H_0/(m\\sqrt{gR})$,
        centre of mass above A; only gyroscopically stable). NaN if not real.
    - `z_M_quadratic`: the paper's quadratic approximation to the $\\nu = 2$
        root (text after (25)): fast-gyro $\\omega_2 \\approx -k/H_0$ substituted.
    - `z_M_fast_gyro`: its leading term, eq. (26), $|H_0|/(m\\sqrt{Rg})$.
    - `omega_precession`: $\\omega_2$ at the exact $\\nu = 2$ tuning [rad/s].
    - `period_precession`: $2\\pi/|\\omega_2|$ there [s] (~84 min for a fast gyro).
    - `feasible`: whether a rigid body can have the $\\nu = 2$ tuning:
        $C \\le 2(A - m z_{M,\\nu=2}^2)$, the constraint of `GyroPendulum.C`
        (false, e.g., for $H_0$ = 1e6 kg m^2/s with $A$ = 4e-3 kg m^2: 63 m).
        The roots are computed regardless (the closed forms hold for any
        numbers); a design is built only from a feasible one.
    - `stable`: whether the design (its $H_0$ and torques) is stable at the
        $\\nu = 2$ tuning (`modes`).
    - `body_stable`: whether the body pendulum ($H_0 = 0$) at the tuning (11)
        is stable: $3C < 4A$ (eq. 14; `body_pendulum_stable`).
    - `exact`: whether the tuning cancels a pole exactly: true without damping
        and erection. With either, the poles are complex and the numerator's
        zero is not on them for any real $z_M$ (`acceleration_brackets`); the
        roots above are then those of the same design without damping and
        erection, where the remaining acceleration error is smallest to
        first order in $c$ and $\\kappa$, not zero.

    With a velocity corrector ($s$ = `velocity_correction`) every root is
    that of the corrected condition (module comment above `tuning`):
    $H_0 \\to (1 - s)H_0$ in the bracket, not in the modes. At $s = 1$ all
    tend to the body pendulum's $A/(mR)$, the external velocity doing what
    the spin did.
    """

    z_M_body: Scalar
    z_M_nu1: Scalar
    z_M_nu2: Scalar
    z_M_third: Scalar
    z_M_quadratic: Scalar
    z_M_fast_gyro: Scalar
    omega_precession: Scalar
    period_precession: Scalar
    exact: BoolScalar
    feasible: BoolScalar
    stable: BoolScalar
    body_stable: BoolScalar

    def verdict(self) -> str:
        """What is wrong with the tunings, in words (eager), or "" if
        nothing: a $\\nu = 2$ tuning no rigid body can have, an unstable
        design there, an unstable body pendulum."""
        if not is_concrete(self.feasible, self.stable, self.body_stable):
            raise ValueError("`Tuning.verdict()` needs concrete values (not traced).")
        z = float(self.z_M_nu2)
        parts = []
        if not bool(self.feasible):
            parts.append(
                f"infeasible: no rigid body has the nu = 2 tuning z_M = {z:.6g} m "
                "with this m, A and C (it needs C <= 2 (A - m z_M^2), so A >= "
                "m z_M^2: raise A or lower H0)"
            )
        if not bool(self.stable):
            parts.append(f"unstable at the nu = 2 tuning z_M = {z:.6g} m (`modes`)")
        if not bool(self.body_stable):
            parts.append(
                "the body pendulum (H0 = 0) at A/(mR) is unstable: C > 4A/3 makes "
                "k = g (4A - 3C)/R negative (eq. 14)"
            )
        return "; ".join(parts)


def tuning(design: GyroPendulum, earth: Earth | None = None) -> Tuning:
    """All tuning conditions of Magnus (1966) for the rotor, mass and inertias
    of `design` (its `z_M` is ignored: it is what is being solved for).

    The exact conditions (25), $m z_M - A/R + H_0/(R\\omega_\\nu) = 0$, reduce to
    one cubic in $z_M$ for both $\\nu$ (physics.md):
    $m^3 g R^2 z^3 - m^2 g R (3C - A) z^2 - m [H_0^2 R + g A (5A - 6C)] z
    - 3 g A^2 (C - A)/R = 0$. Its roots are found to round-off and assigned to
    $\\nu$ by which frequency of (18) equals $-H_0/(m z_M R - A)$; gradients
    with respect to the design come from implicit differentiation of the cubic.

    **Damping, erection, velocity correction** (physics.md 1b). The roots are
    those of the corrected condition with $(1 - s)H_0$ (see `Tuning`); damping
    and erection are set aside (the modes used are the undamped ones), since
    with them no $z_M$ cancels a pole exactly: `Tuning.exact` is then false,
    and `acceleration_brackets` gives what remains.

    **Returns:** a `Tuning`.
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    m, A, C, H0 = design.m, design.A, design.C, design.H0
    sv = design.velocity_correction
    g, R = earth.g, earth.R
    a = 3 * (1 - C / A)
    h = (1 - sv) * (H0**2 * R / (g * A**2))
    r_big, r_mid, r_small = _cubic_roots_scaled(
        jax.lax.stop_gradient(a), jax.lax.stop_gradient(h), jax.lax.stop_gradient(sv)
    )
    r_big, r_mid, r_small = (_implicit(r, a, h, sv) for r in (r_big, r_mid, r_small))
    scale = A / (m * R)
    free = design.replace(damping=0.0, erection=0.0)

    # nu assignment of the two lesser roots: whichever makes w1 = -(1-s)H0/D.
    def mismatch(x):
        dsg = _at_z(free, jnp.where(jnp.isfinite(x), x, 0.0) * scale)
        w1 = modes(dsg, earth).omega_nutation
        D = A * (x - 1)
        return jnp.abs(w1 * D + (1 - sv) * H0)

    mid_is_nu1 = ~(mismatch(r_small) < mismatch(r_mid))
    x_nu1 = jnp.where(mid_is_nu1, r_mid, r_small)
    x_third = jnp.where(mid_is_nu1, r_small, r_mid)

    # The paper's quadratic, in x: x^2 - (3c - 2) x - (h - 3(c - 1)) = 0, its
    # positive root written without cancellation.
    c = C / A
    bq = 3 * c - 2
    cq = h - 3 * (c - 1)
    sq = jnp.sqrt(bq * bq + 4 * cq)
    x_quad = jnp.where(bq >= 0, (bq + sq) / 2, 2 * cq / (sq - bq))

    z_nu2 = r_big * scale
    tuned = _at_z(design, z_nu2)
    w2 = modes(_at_z(free, z_nu2), earth).omega_precession
    return Tuning(
        z_M_body=scale,
        z_M_nu1=x_nu1 * scale,
        z_M_nu2=z_nu2,
        z_M_third=x_third * scale,
        z_M_quadratic=x_quad * scale,
        z_M_fast_gyro=jnp.sqrt(1 - sv) * fast_gyro_tuning(design, earth),
        omega_precession=w2,
        period_precession=_periods(w2),
        exact=design.undamped,
        feasible=constraints_of(GyroPendulum)["C"].holds(tuned),
        stable=modes(tuned, earth).stable,
        body_stable=body_pendulum_stable(design),
    )


def tuning_cubic(z_M: Scalar, design: GyroPendulum, earth: Earth | None = None):
    """The cubic of the exact tuning condition (physics.md, eq. (25)) at `z_M` [m],
    $k D^2 - H_0^2 m z_M R$ with $D = m z_M R - A$ [kg^3 m^6 / s^2]; with a
    velocity corrector of gain $s$, $k D^2 - (1 - s)H_0^2(m z_M R - sA)$."""
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    d = _at_z(design, jnp.asarray(z_M, dtype=float))
    sv = d.velocity_correction
    D = d.m * z_M * earth.R - d.A
    return (
        stiffness(d, earth) * D**2
        - (1 - sv) * d.H0**2 * d.m * z_M * earth.R
        + (1 - sv) * sv * d.H0**2 * d.A
    )


def tuning_residual(design: GyroPendulum, nu: int, earth: Earth | None = None):
    """Residual of Magnus (1966), eq. (25), at the design's own `z_M`:
    $m z_M - A/R + H_0/(R\\omega_\\nu)$ [kg m]; `nu` is 1 (nutation) or 2
    (precession). Zero at a tuned design.

    With a velocity corrector, $(1 - s)H_0$ in place of $H_0$ (the condition
    `tuning` solves). Damping and erection are set aside ($\\omega_\\nu$ of the
    undamped design): with them the bracket is complex and never zero, see
    `acceleration_brackets`.
    """
    check_arguments(design=design, earth=earth)
    if nu not in (1, 2):
        raise ValueError(f"`nu` must be 1 or 2, got {nu!r}.")
    earth = default_earth(earth)
    md = modes(design.replace(damping=0.0, erection=0.0), earth)
    w = md.omega_nutation if nu == 1 else md.omega_precession
    q = design.uncorrected_H0
    return design.m * design.z_M - design.A / earth.R + q / (earth.R * w)


def _at_z(design: GyroPendulum, z_M) -> GyroPendulum:
    """`design` with `z_M` set, not validated: a root of the tuning cubic may
    lie beyond what a rigid body allows (`Tuning.feasible` says so), and the
    closed forms hold for any numbers."""
    return eqx.tree_at(lambda d: d.z_M, design, z_M)


__all__ = [
    "Modes",
    "Tuning",
    "complex_roots",
    "body_pendulum_period",
    "body_pendulum_stable",
    "body_pendulum_tuning",
    "fast_gyro_modes",
    "fast_gyro_tuning",
    "modes",
    "stiffness",
    "tuning",
    "tuning_cubic",
    "tuning_residual",
]
