"""The linear model (17) in the frequency domain: the transfer functions of
Magnus (1966) (24) (velocity and acceleration parts) and the stationary
variance of the deviation under a disturbance spectrum.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._complex import cdiv
from .._custom_types import Scalar, ScalarLike
from .._x64 import ensure_x64
from ..carrier import Earth
from ._arguments import check_arguments
from ._closed_forms import stiffness
from ._design import GyroPendulum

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
    check_arguments(design=design, earth=earth)
    ensure_x64()
    earth = Earth() if earth is None else earth
    W = jnp.asarray(W, dtype=jnp.float64)
    A, H0, R, g = design.A, design.H0, earth.R, earth.g
    c, kappa = design.damping, design.erection
    sv = design.velocity_correction
    k = stiffness(design, earth)
    pend = design.m * design.z_M - A / R
    qH = design.uncorrected_H0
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


def stationary_band_variances(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None = None,
    *,
    n: int = 32,
) -> dict[str, Scalar]:
    """STATIONARY variance of the acceleration-induced deviation under a
    stationary acceleration spectrum, band by band,
    $\\sigma_b^2 = \\int |G_{acc}(W)|^2 S_b(W)\\,dW$ [rad^2] (Magnus (1966),
    the acceleration terms of (24) in the frequency domain): the limit of
    infinite memory, after every free oscillation has died out.

    **Arguments:**

    - `design`: the gyro-pendulum.
    - `spectrum`: an `AbstractSpectrum`; a `MixedSpectrum` is integrated band by
        band on each band's own Gauss-Legendre panels (in ln|W|, both senses).
    - `earth`: the `Earth` (default: `Earth()`).
    - `n`: Gauss-Legendre nodes per panel (static).

    **Returns:** dict band name -> variance [rad^2].

    Not to be confused with `horizon_mean_squares` (formerly
    `band_mean_squares`): that is the mean square over a FINITE exponential
    memory $T$ from a quasi-steady start, free nutation and precession
    included, on nodes graded towards the poles; it equals this function
    with `horizon=None`. Undamped, a pole of $G_{acc}$ (nutation $\\omega_1$
    or precession $\\omega_2$, unless cancelled by tuning) inside a band's
    support makes the stationary integral infinite; the quadrature then
    returns a large, node-dependent number: use `horizon_mean_squares`
    instead. With damping and erection the poles leave the real axis and the
    variance is finite (a stable design), with peaks of width
    $\\Im\\omega_\\nu$ that the panels must resolve (raise `n`).

    `band_acceleration_variances` is its former name, kept as an alias.
    """
    check_arguments(design=design, earth=earth)
    nodes = spectrum.quadrature_nodes(n)
    bands = getattr(spectrum, "bands", None)
    out = {}
    for name, (W, w) in nodes.items():
        S = bands[name].psd(W) if bands is not None else spectrum.psd(W)
        G = transfer_function(design, W, earth).acceleration
        out[name] = jnp.sum(w * S * jnp.abs(G) ** 2)
    return out


def stationary_variance(
    design: GyroPendulum, spectrum, earth: Earth | None = None, *, n: int = 32
) -> Scalar:
    """Total STATIONARY variance of the acceleration-induced deviation
    [rad^2]: the sum of `stationary_band_variances` over the bands (Magnus
    (1966), the acceleration terms of (24); same arguments).

    Not to be confused with the metric `frequency_domain` (formerly
    `acceleration_deviation`), which returns the RMS [rad] per band and in
    total for a parameter study, from `horizon_mean_squares` (a finite memory,
    4 h by default; `horizon=None` gives the root of this variance).

    `acceleration_variance` is its former name, kept as an alias.
    """
    check_arguments(design=design, earth=earth)
    v = stationary_band_variances(design, spectrum, earth, n=n)
    return sum(v.values(), jnp.zeros(()))


# The names before `stationary_band_variances` and `stationary_variance`.
band_acceleration_variances = stationary_band_variances
acceleration_variance = stationary_variance


__all__ = [
    "TransferFunction",
    "acceleration_variance",
    "band_acceleration_variances",
    "stationary_band_variances",
    "stationary_variance",
    "transfer_function",
]
