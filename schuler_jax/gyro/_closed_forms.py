"""Closed forms of Magnus (1966): stiffness, modes, body pendulum, tuning.

Every function takes one design and one Earth and returns float64 scalars; all
are `jit`-, `vmap`- and `grad`-able. The tuning roots are differentiated
implicitly (through the cubic, not through the iteration that finds them).
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import BoolScalar, Scalar
from ..carrier import Earth, default_earth
from ._design import GyroPendulum

_TWO_PI = 2 * jnp.pi


def stiffness(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """Restoring stiffness $k = m g z_M - (3g/R)(C - A)$ [N m/rad], Magnus (1966),
    eq. (12): the pendulum moment of gravity minus the gravity-gradient moment.
    """
    earth = default_earth(earth)
    d = design
    return d.m * earth.g * d.z_M - 3 * earth.g / earth.R * (d.C - d.A)


class Modes(eqx.Module):
    """Free oscillation modes of (17), Magnus (1966), eqs. (18), (19).

    **Fields:**

    - `k`: stiffness, eq. (12) [N m/rad].
    - `omega_nutation`, `omega_precession`: the two roots $\\omega_1$, $\\omega_2$
        of $A\\omega^2 - H_0\\omega - k = 0$ [rad/s]; the sign is the sense of
        circular motion (positive: anticlockwise seen from above). NaN when
        `stable` is false (the roots are not real).
    - `period_nutation`, `period_precession`: $2\\pi/|\\omega|$ [s]; infinite for a
        zero frequency, NaN when unstable.
    - `stable`: gyroscopic stability $H_0^2 + 4Ak \\ge 0$ for $H_0 \\ne 0$;
        $k > 0$ for $H_0 = 0$.
    """

    k: Scalar
    omega_nutation: Scalar
    omega_precession: Scalar
    period_nutation: Scalar
    period_precession: Scalar
    stable: BoolScalar


def _periods(w: Scalar) -> Scalar:
    aw = jnp.abs(w)
    safe = jnp.where(aw > 0, aw, 1.0)
    return jnp.where(aw > 0, _TWO_PI / safe, jnp.where(jnp.isnan(w), jnp.nan, jnp.inf))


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
    return Modes(
        k=k,
        omega_nutation=w1,
        omega_precession=w2,
        period_nutation=_periods(w1),
        period_precession=_periods(w2),
        stable=stable,
    )


def fast_gyro_modes(design: GyroPendulum, earth: Earth | None = None) -> Modes:
    """The fast-gyro approximations $\\omega_1 \\approx H_0/A$,
    $\\omega_2 \\approx -k/H_0$, Magnus (1966), eq. (19), valid for
    $4Ak/H_0^2 \\ll 1$ (NaN precession for $H_0 = 0$).
    """
    earth = default_earth(earth)
    k = stiffness(design, earth)
    H0 = design.H0
    H0_safe = jnp.where(H0 != 0, H0, 1.0)
    w1 = H0 / design.A
    w2 = jnp.where(H0 != 0, -k / H0_safe, jnp.nan)
    stable = jnp.where(H0 == 0, k > 0, H0**2 + 4 * design.A * k >= 0)
    return Modes(k, w1, w2, _periods(w1), _periods(w2), stable)


def body_pendulum_tuning(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """Schuler tuning of the body pendulum, $z_M = A/(mR)$ [m], Magnus (1966),
    eq. (11): the reduced pendulum length equals the Earth radius. Uses `m` and
    `A` of `design` (its `z_M` and `H0` are ignored).
    """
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
    return 3 * design.C < 4 * design.A


def fast_gyro_tuning(design: GyroPendulum, earth: Earth | None = None) -> Scalar:
    """The fast-gyro Schuler tuning $z_M \\approx |H_0|/(m\\sqrt{Rg})$ [m],
    Magnus (1966), eq. (26) (uses `m` and `H0` of `design`)."""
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


def _cubic(x, a, h):
    return ((x + (a - 2)) * x + (1 - 2 * a - h)) * x + a


def _cubic_dx(x, a, h):
    return (3 * x + 2 * (a - 2)) * x + (1 - 2 * a - h)


def _newton(x, a, h, n):
    def body(_, x):
        fp = _cubic_dx(x, a, h)
        step = jnp.where(fp != 0, _cubic(x, a, h) / jnp.where(fp != 0, fp, 1.0), 0.0)
        return jnp.where(jnp.isfinite(x), x - step, x)

    return jax.lax.fori_loop(0, n, body, x)


def _cubic_roots_scaled(a, h):
    """The real roots of f, as (largest, middle, smallest); NaN where complex."""
    # Largest root: Newton from above converges monotonically, since f is
    # convex and increasing to the right of its largest root. The start is an
    # upper bound: for x - 1 >= 2 sqrt(h) + 2|a| + 2, (x + a)(x - 1)^2 > h x.
    x0 = 3 + 2 * jnp.sqrt(h) + 2 * jnp.abs(a)
    # From x0 ~ 2 sqrt(h) Newton needs a few steps to reach quadratic
    # convergence; at h = 0 (a double root at 1) convergence is linear, and 80
    # halvings reach round-off.
    r1 = _newton(x0, a, h, 80)
    # Deflate: f(x) = (x - r1)(x^2 + p x + q), constant term -r1 q = a.
    p = (a - 2) + r1
    q = -a / r1
    disc = p * p - 4 * q
    real = disc >= 0
    sq = jnp.sqrt(jnp.where(real, disc, 0.0))
    t = -(p + jnp.where(p >= 0, sq, -sq)) / 2
    t_safe = jnp.where(t != 0, t, 1.0)
    u = jnp.where(t != 0, q / t_safe, 0.0)
    lo, hi = jnp.minimum(t, u), jnp.maximum(t, u)
    lo, hi = _newton(lo, a, h, 3), _newton(hi, a, h, 3)
    return r1, jnp.where(real, hi, jnp.nan), jnp.where(real, lo, jnp.nan)


def _implicit(x, a, h):
    """One implicit-function step: the value stays `x` (a root to round-off),
    the derivative is $-f_\\theta / f_x$ exactly, without differentiating the
    iteration that found `x`.
    """
    x = jax.lax.stop_gradient(x)
    fx = jax.lax.stop_gradient(_cubic_dx(x, a, h))
    fx = jnp.where(fx != 0, fx, jnp.inf)
    return x - _cubic(x, a, h) / fx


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
    """

    z_M_body: Scalar
    z_M_nu1: Scalar
    z_M_nu2: Scalar
    z_M_third: Scalar
    z_M_quadratic: Scalar
    z_M_fast_gyro: Scalar
    omega_precession: Scalar
    period_precession: Scalar


def tuning(design: GyroPendulum, earth: Earth | None = None) -> Tuning:
    """All tuning conditions of Magnus (1966) for the rotor, mass and inertias
    of `design` (its `z_M` is ignored: it is what is being solved for).

    The exact conditions (25), $m z_M - A/R + H_0/(R\\omega_\\nu) = 0$, reduce to
    one cubic in $z_M$ for both $\\nu$ (physics.md):
    $m^3 g R^2 z^3 - m^2 g R (3C - A) z^2 - m [H_0^2 R + g A (5A - 6C)] z
    - 3 g A^2 (C - A)/R = 0$. Its roots are found to round-off and assigned to
    $\\nu$ by which frequency of (18) equals $-H_0/(m z_M R - A)$; gradients
    with respect to the design come from implicit differentiation of the cubic.

    **Returns:** a `Tuning`.
    """
    earth = default_earth(earth)
    m, A, C, H0 = design.m, design.A, design.C, design.H0
    g, R = earth.g, earth.R
    a = 3 * (1 - C / A)
    h = H0**2 * R / (g * A**2)
    r_big, r_mid, r_small = _cubic_roots_scaled(
        jax.lax.stop_gradient(a), jax.lax.stop_gradient(h)
    )
    r_big, r_mid, r_small = (_implicit(r, a, h) for r in (r_big, r_mid, r_small))
    scale = A / (m * R)

    # nu assignment of the two lesser roots: whichever makes w1 = -H0/D.
    def mismatch(x):
        dsg = design.replace(z_M=jnp.where(jnp.isfinite(x), x, 0.0) * scale)
        w1 = modes(dsg, earth).omega_nutation
        D = A * (x - 1)
        return jnp.abs(w1 * D + H0)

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
    w2 = modes(design.replace(z_M=z_nu2), earth).omega_precession
    return Tuning(
        z_M_body=scale,
        z_M_nu1=x_nu1 * scale,
        z_M_nu2=z_nu2,
        z_M_third=x_third * scale,
        z_M_quadratic=x_quad * scale,
        z_M_fast_gyro=fast_gyro_tuning(design, earth),
        omega_precession=w2,
        period_precession=_periods(w2),
    )


def tuning_cubic(z_M: Scalar, design: GyroPendulum, earth: Earth | None = None):
    """The cubic of the exact tuning condition (physics.md, eq. (25)) at `z_M` [m],
    $k D^2 - H_0^2 m z_M R$ with $D = m z_M R - A$ [kg^3 m^6 / s^2]."""
    earth = default_earth(earth)
    d = design.replace(z_M=z_M)
    D = d.m * z_M * earth.R - d.A
    return stiffness(d, earth) * D**2 - d.H0**2 * d.m * z_M * earth.R


def tuning_residual(design: GyroPendulum, nu: int, earth: Earth | None = None):
    """Residual of Magnus (1966), eq. (25), at the design's own `z_M`:
    $m z_M - A/R + H_0/(R\\omega_\\nu)$ [kg m]; `nu` is 1 (nutation) or 2
    (precession). Zero at a tuned design.
    """
    if nu not in (1, 2):
        raise ValueError(f"`nu` must be 1 or 2, got {nu!r}.")
    earth = default_earth(earth)
    md = modes(design, earth)
    w = md.omega_nutation if nu == 1 else md.omega_precession
    return design.m * design.z_M - design.A / earth.R + design.H0 / (earth.R * w)


__all__ = [
    "Modes",
    "Tuning",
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
