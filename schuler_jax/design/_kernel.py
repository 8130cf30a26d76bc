r"""The modal form of the acceleration-induced deviation and its exponentially
weighted mean square, for the damped, erected, velocity-corrected instrument
(physics.md 1b), and the exact band integral of that mean square.

**The deviation.** The complete linear equation
$A\ddot d + (c - iH_0)\dot d + (k - i\kappa)d = (m z_M - A/R - i\kappa/g)\dot v
+ i(1 - s)(H_0/R)v$ has the Green's function
$\sum_\nu e^{i\omega_\nu t}/(iA(\omega_\nu - \omega_{\nu'}))$ with the complex
roots $\omega_\nu$ of $A\omega^2 - (H_0 + ic)\omega - (k - i\kappa) = 0$.
Integrating the velocity forcing by parts splits $d$ into the velocity term
$i(1 - s)H_0v(t)/(R(k - i\kappa))$ (`velocity_term`), free modes set by the
initial state, and the two acceleration terms of Magnus (1966) eq. (24),
$iB_\nu/(A(\omega_{\nu'} - \omega_\nu))\,e^{i\omega_\nu t}\int_0^t \dot v\,
e^{-i\omega_\nu\tau}d\tau$ with $B_\nu = m z_M - A/R - i\kappa/g + (1 - s)
H_0/(R\omega_\nu)$ (`acceleration_brackets`). **The quasi-steady start**
($d(0)$ = the velocity term of $v(0)$, $\dot d(0) = 0$, `quasi_steady_state`)
is, with damping and erection as without, exactly the state whose free modes
cancel those of the by-parts boundary term at $t = 0$ (the homogeneous
solution through $(d(0), \dot d(0))$ is minus that boundary term: both start
at the velocity term with zero rate, because $\sum_\nu 1/(\omega_\nu(\omega_\nu
- \omega_{\nu'})) = -1/(\omega_1\omega_2)$ and $\sum_\nu 1/(\omega_\nu -
\omega_{\nu'}) = 0$). From it, for $\dot v = e^{iWt}$,

$$a(t) = \sum_\nu c_\nu \frac{e^{iWt} - e^{i\omega_\nu t}}{W - \omega_\nu},
\qquad c_\nu = \frac{N(\omega_\nu)}{D'(\omega_\nu)} = \frac{B_\nu}{A(\omega_{\nu'}
- \omega_\nu)},$$

$N(W) = m z_M - A/R + (1 - s)H_0/(RW) - i\kappa/g$, $D(W) = k - i\kappa + H_0W -
AW^2 + icW$: the residues of the transfer function, whose steady part
$\sum_\nu c_\nu/(W - \omega_\nu)$ is `transfer_function(...).acceleration`.

**Its mean square** with the weight $e^{-t/T}/T$ ($E[e^{i\beta t}] = 1/(1 -
i\beta T)$ for complex $\beta$ with $\Im\beta > -1/T$) is
$\sum_{\nu\mu} c_\nu\bar c_\mu M_{\nu\mu}$ with, in closed form and free of
cancellation ($Y_\nu = (W - \omega_\nu)T$),

$$M_{\nu\mu} = T^2\,\frac{1/(1 + iY_\nu) + 1/(1 - i\bar Y_\mu)}
{1 - i(\omega_\nu - \bar\omega_\mu)T}$$

(the bracket $1 - E[e^{i(W - \bar\omega_\mu)t}] - E[e^{i(\omega_\nu - W)t}] +
E[e^{i(\omega_\nu - \bar\omega_\mu)t}]$ over $(W - \omega_\nu)(W - \bar\omega_\mu)$,
simplified: the factors that vanish at the poles cancel exactly). Undamped,
$M_{\nu\nu} = 2T^2/(1 + \Delta_\nu^2T^2)$, Magnus's real Lorentzians.

**Band integral.** In $W$ the kernel is a sum of simple poles,
$\sum_{\nu\mu} c_\nu\bar c_\mu M_{\nu\mu} = 2\,\Re\sum_\nu \beta_\nu/(W - p_\nu)$,
$p_\nu = \omega_\nu + i/T$, $\beta_\nu = c_\nu\sum_\mu \bar c_\mu/(\omega_\nu -
\bar\omega_\mu + i/T)$, so a band's mean square is
$2\Re\sum_\nu\beta_\nu F_b(p_\nu)$ with the band's Cauchy transform $F_b$
(`_band_transforms`): exact, at a cost that does not depend on how sharp the
resonances are. $T \to \infty$ ($1/T = 0$) gives the stationary variance
$\int |G_{acc}|^2 S$, finite for a damped design.

**Unstable designs** (a mode with $\Im\omega_\nu < 0$: e.g. erection without
enough nutation damping): the deviation grows without bound and the objective
is $+\infty$ (never NaN; its gradient is then 0).
"""

import jax
import jax.numpy as jnp

from .._complex import cdiv, cscale
from .._custom_types import ScalarLike
from .._x64 import ensure_x64
from ..carrier import Earth, default_earth
from ..gyro import GyroPendulum, complex_roots
from ._band_transforms import spectrum_transform

_FORCINGS = ("acceleration", "measurement")


def _check_forcing(forcing):
    if forcing not in _FORCINGS:
        raise ValueError(f"`forcing` must be one of {_FORCINGS}, got {forcing!r}.")
    return forcing


def _residues(design: GyroPendulum, earth: Earth, w1, w2, forcing="acceleration"):
    """$(c_1, c_2)$ for the roots `w1`, `w2` (module docstring); with zero
    imaginary parts exactly Magnus's real arithmetic. `forcing="measurement"`:
    the residues of the response to the corrector's velocity error,
    $c_\nu = f/(A(\\omega_{\nu'} - \\omega_\nu))$ with the constant numerator
    $f = -isH_0/R$ per m/s (`TransferFunction.measurement`), whose response
    from rest has the same form $\\sum_\nu c_\nu(e^{iWt} - e^{i\\omega_\nu t})/
    (W - \\omega_\nu)$ as the acceleration terms from the quasi-steady start."""
    R = earth.R
    if forcing == "measurement":
        f = -design.velocity_correction * design.H0 / R
        fc = jax.lax.complex(jnp.zeros_like(f), f)
        return cdiv(fc, cscale(w2 - w1, design.A)), cdiv(fc, cscale(w1 - w2, design.A))
    pend = jax.lax.complex(
        design.m * design.z_M - design.A / R, -design.erection / earth.g
    )
    q = (1 - design.velocity_correction) * design.H0
    qc = jax.lax.complex(q, jnp.zeros_like(q))

    def bracket(w):
        return pend + cdiv(qc, cscale(w, R))

    return (
        cdiv(bracket(w1), cscale(w2 - w1, design.A)),
        cdiv(bracket(w2), cscale(w1 - w2, design.A)),
    )


def modal_coefficients(
    design: GyroPendulum, earth: Earth | None = None, forcing: str = "acceleration"
):
    """$(\\omega_1, \\omega_2, c_1, c_2)$ of the acceleration terms of Magnus
    (1966) eq. (24), generalised to damping, erection and velocity correction
    (physics.md 1b; module docstring of `schuler_jax.design._kernel`)
    [rad/s, rad/s, rad/(m/s^2) * rad/s], complex128: the roots of
    $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$ (`complex_roots`;
    nutation, precession) and the residues $c_\\nu = B_\\nu/(A(\\omega_{\\nu'} -
    \\omega_\\nu))$ with the brackets $B_\\nu = m z_M - A/R - i\\kappa/g + (1 -
    s)H_0/(R\\omega_\\nu)$. Undamped and uncorrected, Magnus's real values bit for
    bit (zero imaginary parts), and tuning condition (25) for $\\nu$ is $c_\\nu
    = 0$. `forcing="measurement"`: the residues of the response to the
    corrector's velocity error instead [rad/(m/s) * rad/s] (`_residues`).
    """
    earth = default_earth(earth)
    w1, w2 = complex_roots(design, earth)
    c1, c2 = _residues(design, earth, w1, w2, _check_forcing(forcing))
    return w1, w2, c1, c2


def _stable(w1, w2):
    ok = jnp.isfinite(w1) & jnp.isfinite(w2)
    return ok & (w1.imag >= 0) & (w2.imag >= 0)


def horizon_kernel(
    design: GyroPendulum,
    W,
    horizon: ScalarLike,
    earth=None,
    forcing: str = "acceleration",
):
    """Exponentially weighted mean of $|a|^2$ per unit circular acceleration at
    `W` [rad/s], $\\sum_{\\nu\\mu} c_\\nu\\bar c_\\mu M_{\\nu\\mu}(W; T)$ [rad^2
    per (m/s^2)^2], with memory `horizon` $T$ [s], from the quasi-steady start
    (module docstring of `schuler_jax.design._kernel`; damping, erection and
    velocity correction included). As $T \\to \\infty$ it tends to
    $|G_{acc}|^2 + \\sum_\\nu |c_\\nu/\\Delta_\\nu|^2$ away from undamped poles;
    as $T \\to 0$, to $2T^2|c_1 + c_2|^2$. $+\\infty$ for an unstable design.
    `forcing="measurement"`: the same per unit velocity error of the
    corrector [rad^2 per (m/s)^2], from rest.
    """
    with jax.numpy_dtype_promotion("standard"):  # real W against complex poles
        return _horizon_kernel(design, W, horizon, earth, forcing)


def _horizon_kernel(design, W, horizon, earth, forcing):
    ensure_x64()
    w1, w2, c1, c2 = modal_coefficients(design, earth, forcing)
    stable = _stable(w1, w2)
    w1 = jnp.where(stable, w1, 1j)
    w2 = jnp.where(stable, w2, 2j)
    c1, c2 = (jnp.where(stable, c, 0j) for c in (c1, c2))
    T = jnp.asarray(horizon, dtype=jnp.float64)
    W = jnp.asarray(W, dtype=jnp.float64)
    Y1, Y2 = (W - w1) * T, (W - w2) * T

    def M(Ya, Yb, wa, wb):
        num = 1 / (1 + 1j * Ya) + 1 / (1 - 1j * jnp.conj(Yb))
        return T**2 * num / (1 - 1j * (wa - jnp.conj(wb)) * T)

    def abs2(c):
        return c.real**2 + c.imag**2

    K = (
        abs2(c1) * M(Y1, Y1, w1, w1).real
        + abs2(c2) * M(Y2, Y2, w2, w2).real
        + 2 * (c1 * jnp.conj(c2) * M(Y1, Y2, w1, w2)).real
    )
    return jnp.where(stable, K, jnp.inf)


def exact_band_mean_squares(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None,
    horizon,
    forcing: str = "acceleration",
) -> tuple[dict, jax.Array]:
    """Per band, $2\\Re\\sum_\\nu \\beta_\\nu F_b(p_\\nu)$ (module docstring) for
    the bands that have a Cauchy transform (`spectrum_transform`), `+inf` for an
    unstable design; `horizon=None` is $1/T = 0$. Also returns whether the
    result is usable: False where `horizon` is None and a mode is undamped
    (the stationary variance of an undamped resonance is infinite; the caller
    falls back to quadrature there). `forcing="measurement"`: `spectrum` is
    that of the corrector's velocity error (`_residues`).

    **Returns:** `(dict band -> mean square or None, usable)`.
    """
    with jax.numpy_dtype_promotion("standard"):  # real nodes, complex poles
        return _exact(design, spectrum, earth, horizon, _check_forcing(forcing))


def _exact(design, spectrum, earth, horizon, forcing):
    earth = default_earth(earth)
    w1, w2 = complex_roots(design, earth)
    stable = _stable(w1, w2)
    eps = 0.0 if horizon is None else 1.0 / jnp.asarray(horizon, dtype=jnp.float64)
    usable = jnp.asarray(True)
    ok = stable
    if horizon is None:
        usable = (w1.imag > 0) & (w2.imag > 0)
        ok = stable & usable
    # Safe roots where the result is not used (finite values, zero gradients).
    w1 = jnp.where(ok, w1, 1j)
    w2 = jnp.where(ok, w2, 2j)
    c1, c2 = _residues(design, earth, w1, w2, forcing)
    ie = 1j * eps
    # Diagonal weights |c|^2 / (2 Im w + 1/T) (the beta of the module
    # docstring is -i times this), exactly real.
    d1 = (c1.real**2 + c1.imag**2) / (2 * w1.imag + eps)
    d2 = (c2.real**2 + c2.imag**2) / (2 * w2.imag + eps)
    x12 = c1 * jnp.conj(c2)
    b1 = x12 / (w1 - jnp.conj(w2) + ie)
    b2 = jnp.conj(x12) / (w2 - jnp.conj(w1) + ie)
    p = jnp.stack([w1 + ie, w2 + ie])
    Fs = spectrum_transform(spectrum)(p)
    out = {}
    for name in spectrum.bands:
        Fp = Fs.get(name)
        if Fp is None:
            out[name] = None
            continue
        v = 2 * (d1 * Fp[0].imag + d2 * Fp[1].imag + (b1 * Fp[0] + b2 * Fp[1]).real)
        out[name] = jnp.where(stable, v, jnp.inf)
    return out, usable


__all__ = ["exact_band_mean_squares", "horizon_kernel", "modal_coefficients"]
