r"""The instrument's response to a disturbance spectrum in modal form, and its
exponentially weighted mean square, band by band: the physics that the
frequency objectives ask for (physics.md 1b; Magnus (1966) eq. (24)).

**The deviation.** The complete linear equation
$A\ddot d + (c - iH_0)\dot d + (k - i\kappa)d = (m z_M - A/R - i\kappa/g)\dot v
+ i(1 - s)(H_0/R)v$ has the Green's function
$\sum_\nu e^{i\omega_\nu t}/(iA(\omega_\nu - \omega_{\nu'}))$ with the complex
roots $\omega_\nu$ of $A\omega^2 - (H_0 + ic)\omega - (k - i\kappa) = 0$
(`complex_roots`). Integrating the velocity forcing by parts splits $d$ into
the velocity term $i(1 - s)H_0v(t)/(R(k - i\kappa))$ (`velocity_term`), free
modes set by the initial state, and the two acceleration terms of (24),
$iB_\nu/(A(\omega_{\nu'} - \omega_\nu))\,e^{i\omega_\nu t}\int_0^t \dot v\,
e^{-i\omega_\nu\tau}d\tau$ with the brackets $B_\nu = m z_M - A/R - i\kappa/g +
(1 - s)H_0/(R\omega_\nu)$ (`acceleration_brackets`, written once here).
**The quasi-steady start** ($d(0)$ = the velocity term of $v(0)$, $\dot d(0) =
0$, `quasi_steady_state`) is, with damping and erection as without, exactly
the state whose free modes cancel those of the by-parts boundary term at
$t = 0$ (the homogeneous solution through $(d(0), \dot d(0))$ is minus that
boundary term: both start at the velocity term with zero rate, because
$\sum_\nu 1/(\omega_\nu(\omega_\nu - \omega_{\nu'})) = -1/(\omega_1\omega_2)$
and $\sum_\nu 1/(\omega_\nu - \omega_{\nu'}) = 0$). From it, for
$\dot v = e^{iWt}$,

$$a(t) = \sum_\nu c_\nu \frac{e^{iWt} - e^{i\omega_\nu t}}{W - \omega_\nu},
\qquad c_\nu = \frac{N(\omega_\nu)}{D'(\omega_\nu)} = \frac{B_\nu}{A(\omega_{\nu'}
- \omega_\nu)},$$

$N(W) = m z_M - A/R + (1 - s)H_0/(RW) - i\kappa/g$, $D(W) = k - i\kappa + H_0W -
AW^2 + icW$: the residues of the transfer function, whose steady part
$\sum_\nu c_\nu/(W - \omega_\nu)$ is `transfer_function(...).acceleration`:
the steady response $G_{acc}(W)$ plus the free nutation and precession the
forcing itself excites. Undamped, over an unbounded time a stationary
spectrum with energy at $\omega_2$ drives an unbounded error unless the
design is tuned ($c_2 = 0$).

**Its mean square** with an exponential memory of time constant $T$ (weight
$e^{-t/T}/T$ from the quasi-steady start; $E[e^{i\beta t}] = 1/(1 - i\beta T)$
for complex $\beta$ with $\Im\beta > -1/T$) is $\overline{|a|^2} = \int S(W)
K(W; T)\,dW$ with the rational kernel (`horizon_kernel`) $K = \sum_{\nu\mu}
c_\nu\bar c_\mu M_{\nu\mu}$, in closed form and free of cancellation
($Y_\nu = (W - \omega_\nu)T$),

$$M_{\nu\mu} = T^2\,\frac{1/(1 + iY_\nu) + 1/(1 - i\bar Y_\mu)}
{1 - i(\omega_\nu - \bar\omega_\mu)T}$$

(the bracket $1 - E[e^{i(W - \bar\omega_\mu)t}] - E[e^{i(\omega_\nu - W)t}] +
E[e^{i(\omega_\nu - \bar\omega_\mu)t}]$ over $(W - \omega_\nu)(W - \bar\omega_\mu)$,
simplified: the factors that vanish at the poles cancel exactly). Undamped,
$M_{\nu\nu} = 2T^2/(1 + \Delta_\nu^2T^2)$, Magnus's real Lorentzians. The
kernel is finite, smooth and free of oscillating ripple for every stable
design (a boxcar window would add ripples $\mathrm{sinc}((\omega_1 -
\omega_2)T)$ whose derivatives, of order $T\,\partial\omega_1/\partial A$,
swamp the gradient), so optimisers can cross the narrow Schuler valley.

**Band integral** (`horizon_mean_squares`), two ways. "exact" (the default):
in $W$ the kernel is a sum of simple poles, $\sum_{\nu\mu} c_\nu\bar c_\mu
M_{\nu\mu} = 2\,\Re\sum_\nu \beta_\nu/(W - p_\nu)$, $p_\nu = \omega_\nu + i/T$,
$\beta_\nu = c_\nu\sum_\mu \bar c_\mu/(\omega_\nu - \bar\omega_\mu + i/T)$, so a
band's mean square is $2\Re\sum_\nu\beta_\nu F_b(p_\nu)$ with the band's own
Cauchy transform $F_b$ (`MixedSpectrum.cauchy_transforms`, from what each
band declares, `AbstractBand.cauchy_parts`): exact to round-off,
at a cost that does not depend on how sharp the resonances are.
"quadrature": Gauss-Legendre on nodes graded towards the poles
(`pole_graded_nodes`), about 1e-5 relative at n = 32, kept for comparison and
for bands without an analytic continuation (`AbstractBand.analytic`).
$T \to \infty$ ($1/T = 0$) gives the stationary variance $\int |G_{acc}|^2
S$, finite for a damped design.

**The corrector's velocity error** $\delta v$ drives (17) with
$-is(H_0/R)\delta v$: from rest, the same modal form with the constant
numerator $f = -isH_0/R$ (`forcing="measurement"`,
`velocity_error_mean_square`).

**Unstable designs** (a mode with $\Im\omega_\nu < 0$: e.g. erection without
enough nutation damping): the deviation grows without bound and the mean
square is $+\infty$ (never NaN; its gradient is then 0).

The roots are computed once per call (`_Roots`) and passed on to every term.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex

from .._complex import cdiv, cscale
from .._custom_types import Scalar, ScalarLike
from .._frames import as_complex
from .._quadrature import log_nodes
from .._x64 import ensure_x64
from ..carrier import Earth, VelocityErrorSpectrum, default_earth
from ._arguments import check_arguments
from ._closed_forms import complex_roots
from ._design import GyroPendulum
from ._frequency import stationary_band_variances, transfer_function

DEFAULT_HORIZON = 4 * 3600.0
"""The default memory $T$ [s] of the mean squares (`horizon_mean_squares`,
the objectives and metrics that use it): four hours, about three Schuler
periods."""
VELOCITY_ERROR = "velocity error"
"""The key of the corrector's velocity error in `horizon_mean_squares` and
in `FrequencyObjective`'s bands and weights."""
_FORCINGS = ("acceleration", "measurement")
_METHODS = ("exact", "quadrature")
# Breakpoints around a pole, in units of 1/T: the kernel varies on the scale
# Delta ~ 1/T near the pole and like 1/Delta^2 far from it.
_GRADING = (0.0, *(2.0**k for k in range(-1, 14)))


def _check_forcing(forcing):
    if forcing not in _FORCINGS:
        raise ValueError(f"`forcing` must be one of {_FORCINGS}, got {forcing!r}.")
    return forcing


def _check_method(method):
    if method not in _METHODS:
        raise ValueError(f"`method` must be one of {_METHODS}, got {method!r}.")
    return method


class _Roots(NamedTuple):
    """The design's complex roots (nutation, precession) [rad/s] and whether
    neither grows: computed once per call, passed to every term."""

    w1: Array
    w2: Array
    stable: Array


def _roots(design: GyroPendulum, earth: Earth) -> _Roots:
    w1, w2 = complex_roots(design, earth)
    ok = jnp.isfinite(w1) & jnp.isfinite(w2)
    return _Roots(w1, w2, ok & (w1.imag >= 0) & (w2.imag >= 0))


def _brackets(design: GyroPendulum, earth: Earth, w1, w2):
    """$B_\\nu = m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_\\nu)$ [kg m] at
    the roots `w1`, `w2` (module docstring); with zero imaginary parts
    exactly Magnus's real arithmetic."""
    R = earth.R
    pend = jax.lax.complex(
        design.m * design.z_M - design.A / R, -design.erection / earth.g
    )
    qc = as_complex(design.uncorrected_H0)
    return pend + cdiv(qc, cscale(w1, R)), pend + cdiv(qc, cscale(w2, R))


def _residues(design: GyroPendulum, earth: Earth, w1, w2, forcing="acceleration"):
    """$(c_1, c_2)$ for the roots `w1`, `w2`: $c_\\nu = B_\\nu/(A(\\omega_{\\nu'} -
    \\omega_\\nu))$. `forcing="measurement"`: the residues of the response to
    the corrector's velocity error, $c_\\nu = f/(A(\\omega_{\\nu'} -
    \\omega_\\nu))$ with the constant numerator $f = -isH_0/R$ per m/s
    (`TransferFunction.measurement`), whose response from rest has the same
    form $\\sum_\\nu c_\\nu(e^{iWt} - e^{i\\omega_\\nu t})/(W - \\omega_\\nu)$ as
    the acceleration terms from the quasi-steady start."""
    if forcing == "measurement":
        f = -design.velocity_correction * design.H0 / earth.R
        fc = jax.lax.complex(jnp.zeros_like(f), f)
        num = fc, fc
    else:
        num = _brackets(design, earth, w1, w2)
    return (
        cdiv(num[0], cscale(w2 - w1, design.A)),
        cdiv(num[1], cscale(w1 - w2, design.A)),
    )


def acceleration_brackets(
    design: GyroPendulum, earth: Earth | None = None
) -> tuple[Complex[Array, ""], Complex[Array, ""]]:
    """The brackets of the two acceleration terms of (24), generalised to the
    damped, erected, corrected instrument (physics.md 1b):
    $B_\\nu = m z_M - A/R - i\\kappa/g + (1 - s)H_0/(R\\omega_\\nu)$ [kg m] with the
    complex roots $\\omega_\\nu$ (`complex_roots`). Undamped and uncorrected,
    Magnus's $m z_M - A/R + H_0/(R\\omega_\\nu)$, whose zero is the tuning
    condition (25) (pole-zero cancellation). With damping or erection no real
    $z_M$ makes a bracket vanish: the cancellation is no longer exact.

    The acceleration terms of (24) are
    $iB_\\nu/(A(\\omega_{\\nu'} - \\omega_\\nu))\\,e^{i\\omega_\\nu t}
    \\int_0^t \\dot v\\,e^{-i\\omega_\\nu\\tau}d\\tau$.

    **Returns:** `(B1, B2)`, complex128 [kg m].
    """
    check_arguments(design=design, earth=earth)
    earth = default_earth(earth)
    return _brackets(design, earth, *complex_roots(design, earth))


def modal_coefficients(
    design: GyroPendulum, earth: Earth | None = None, forcing: str = "acceleration"
):
    """$(\\omega_1, \\omega_2, c_1, c_2)$ of the acceleration terms of Magnus
    (1966) eq. (24), generalised to damping, erection and velocity correction
    (physics.md 1b; module docstring of `schuler_jax.gyro._response`)
    [rad/s, rad/s, rad/(m/s^2) * rad/s], complex128: the roots of
    $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$ (`complex_roots`;
    nutation, precession) and the residues $c_\\nu = B_\\nu/(A(\\omega_{\\nu'} -
    \\omega_\\nu))$ with the brackets $B_\\nu$ (`acceleration_brackets`).
    Undamped and uncorrected, Magnus's real values bit for bit (zero
    imaginary parts), and tuning condition (25) for $\\nu$ is $c_\\nu = 0$.
    `forcing="measurement"`: the residues of the response to the corrector's
    velocity error instead [rad/(m/s) * rad/s] (`_residues`).
    """
    earth = default_earth(earth)
    w1, w2 = complex_roots(design, earth)
    c1, c2 = _residues(design, earth, w1, w2, _check_forcing(forcing))
    return w1, w2, c1, c2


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
    (module docstring of `schuler_jax.gyro._response`; damping, erection and
    velocity correction included). As $T \\to \\infty$ it tends to
    $|G_{acc}|^2 + \\sum_\\nu |c_\\nu/\\Delta_\\nu|^2$ away from undamped poles;
    as $T \\to 0$, to $2T^2|c_1 + c_2|^2$. $+\\infty$ for an unstable design.
    `forcing="measurement"`: the same per unit velocity error of the
    corrector [rad^2 per (m/s)^2], from rest.
    """
    ensure_x64()
    earth = default_earth(earth)
    roots = _roots(design, earth)
    return _kernel(design, earth, roots, W, horizon, _check_forcing(forcing))


def _kernel(design, earth, roots: _Roots, W, horizon, forcing):
    # Real W against complex poles: mixed arithmetic is intended.
    with jax.numpy_dtype_promotion("standard"):
        stable = roots.stable
        c1, c2 = _residues(design, earth, roots.w1, roots.w2, forcing)
        w1 = jnp.where(stable, roots.w1, 1j)
        w2 = jnp.where(stable, roots.w2, 2j)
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


def _exact(design, earth, roots: _Roots, spectrum, horizon, forcing):
    """Per band, $2\\Re\\sum_\\nu \\beta_\\nu F_b(p_\\nu)$ (module docstring) for
    the analytic bands (`AbstractBand.analytic`; None for the others), `+inf`
    for an unstable design; `horizon=None` is $1/T = 0$. Also returns whether
    the result is usable: False where `horizon` is None and a mode is
    undamped (the stationary variance of an undamped resonance is infinite;
    the caller falls back to quadrature there).

    **Returns:** `(dict band -> mean square or None, usable)`.
    """
    # Real nodes against complex poles: mixed arithmetic is intended.
    with jax.numpy_dtype_promotion("standard"):
        w1, w2, stable = roots
        eps = 0.0 if horizon is None else 1.0 / jnp.asarray(horizon, jnp.float64)
        usable = jnp.asarray(True)
        ok = stable
        if horizon is None:
            usable = (w1.imag > 0) & (w2.imag > 0)
            ok = stable & usable
        # Safe roots where the result is not used (finite values, zero
        # gradients).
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
        # The bands' transforms at the poles: what each band declares.
        Fs = spectrum.cauchy_transforms(p)
        out = {}
        for name in spectrum.bands:
            Fp = Fs.get(name)
            if Fp is None:  # not analytic: the caller integrates it
                out[name] = None
                continue
            v = 2 * (d1 * Fp[0].imag + d2 * Fp[1].imag + (b1 * Fp[0] + b2 * Fp[1]).real)
            out[name] = jnp.where(stable, v, jnp.inf)
        return out, usable


def pole_graded_nodes(band, poles, horizon, n: int = 64):
    """Quadrature nodes and weights in signed W [rad/s] for $\\int_{band} f\\,dW$
    when f has resonance peaks of width ~1/T at `poles` [rad/s].

    The band's own panels (Gauss-Legendre in ln|W|, both senses) are cut at
    $\\omega_\\nu \\pm g/T$ for a geometric grading g = 1/2 ... 8192, clipped to
    the band: a fixed number of panels (static shapes), placed where the design
    puts its poles, so the peaks are resolved wherever they fall.
    """
    edges_ln = band._log_panels()
    lo, hi = jnp.exp(edges_ln[0]), jnp.exp(edges_ln[-1])
    offs = jnp.asarray(_GRADING) / horizon
    Ws, ws = [], []
    for sign in (1.0, -1.0):
        # Work on |W| of this sense; poles of the other sense are clipped away.
        p = sign * poles
        cuts = jnp.concatenate(
            [
                jnp.exp(edges_ln),
                (p[:, None] + offs[None, :]).ravel(),
                (p[:, None] - offs[None, :]).ravel(),
            ]
        )
        Wn, w = log_nodes(jnp.log(jnp.sort(jnp.clip(cuts, lo, hi))), n)
        Ws.append(sign * Wn)
        ws.append(w)
    return jnp.concatenate(Ws), jnp.concatenate(ws)


def _quadrature(design, earth, roots: _Roots, band, T, n, forcing):
    """A band's mean square on pole-graded nodes (for a band that is not
    analytic, or method "quadrature") [rad^2]."""
    poles = jnp.stack([roots.w1.real, roots.w2.real])
    W, w = pole_graded_nodes(band, poles, T, n)
    K = _kernel(design, earth, roots, W, T, forcing)
    return jnp.sum(w * band.psd(W) * K)


def _band_mean_squares(design, earth, roots: _Roots, spectrum, T, n, method):
    exact, usable = ({}, None)
    if method == "exact":
        exact, usable = _exact(design, earth, roots, spectrum, T, "acceleration")
    stable = roots.stable
    need_quad = [k for k in spectrum.bands if exact.get(k) is None]
    if T is None:
        stationary = stationary_band_variances(design, spectrum, earth, n=n)
        out = {}
        for k in spectrum.bands:
            q = jnp.where(stable, stationary[k], jnp.inf)
            e = exact.get(k)
            out[k] = q if (e is None or usable is None) else jnp.where(usable, e, q)
        return out
    out = {k: v for k, v in exact.items() if v is not None}
    for name in need_quad:
        band = spectrum.bands[name]
        v = _quadrature(design, earth, roots, band, T, n, "acceleration")
        out[name] = jnp.where(stable, v, jnp.inf)
    return {k: out[k] for k in spectrum.bands}


def _velocity_error(design, earth, roots: _Roots, velocity_error, T):
    if T is None:
        G0 = transfer_function(design, jnp.zeros(()), earth).measurement
        total = velocity_error.bias**2 * (G0.real**2 + G0.imag**2)
    else:
        K0 = _kernel(design, earth, roots, jnp.zeros(()), T, "measurement")
        total = velocity_error.bias**2 * K0
    if velocity_error.noise is not None:
        exact, usable = _exact(
            design, earth, roots, velocity_error.noise, T, "measurement"
        )
        for name, v in exact.items():
            if v is None:
                if T is None:
                    raise ValueError(
                        f"velocity error band {name!r} has no Cauchy transform "
                        "(its `analytic` is False); give a horizon, or a "
                        "LogNormalBand, WaveBand or TabulatedBand."
                    )
                band = velocity_error.noise.bands[name]
                v = _quadrature(design, earth, roots, band, T, 32, "measurement")
            elif T is None:
                v = jnp.where(usable, v, jnp.inf)
            total = total + v
    return jnp.where(roots.stable, total, jnp.inf)


def _horizon(horizon):
    return None if horizon is None else jnp.asarray(horizon, dtype=jnp.float64)


def horizon_mean_squares(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None = None,
    *,
    horizon: ScalarLike | None = DEFAULT_HORIZON,
    n: int = 32,
    method: str = "exact",
    velocity_error: VelocityErrorSpectrum | None = None,
) -> dict[str, Scalar]:
    """Mean-square acceleration-induced deviation per band [rad^2], with
    damping, erection and velocity correction (physics.md 1b).

    **Arguments:**

    - `design`: a gyro-pendulum. An unstable one (a mode that grows, e.g.
        erection without enough nutation damping) gives `+inf` in every band:
        its error grows without bound.
    - `spectrum`: a `MixedSpectrum` (integrated band by band, over each
        band's support in both senses).
    - `horizon`: $T$ [s], the memory of the exponential average from a
        quasi-steady start (module docstring); `None` gives the stationary
        variance $\\int |G_{acc}|^2 S$: finite and exact for a damped design;
        for an undamped one (infinite, in truth, when a band holds an
        uncancelled pole) the quadrature's large, node-dependent number.
    - `n`: Gauss-Legendre nodes per panel of method "quadrature" (static).
        Panels are graded towards the design's poles (`pole_graded_nodes`);
        n = 32 agrees with the exact value to about 1e-5 relative.
    - `method`: "exact" (default: the kernel's poles against each band's
        Cauchy transform, exact to round-off, agreeing with an adaptive
        reference quadrature to about 1e-10 relative; a band that is not
        `analytic` falls back to the quadrature) or "quadrature".
    - `velocity_error`: `None` (default), or the error of the corrector's
        measured velocity (`VelocityErrorSpectrum`): then the result also
        holds its mean square (`velocity_error_mean_square`, same horizon)
        under the key `"velocity error"`, which no band may be named.

    **Returns:** dict band name -> mean square [rad^2].
    """
    ensure_x64()
    _check_method(method)
    earth = default_earth(earth)
    T = _horizon(horizon)
    roots = _roots(design, earth)
    out = _band_mean_squares(design, earth, roots, spectrum, T, n, method)
    if velocity_error is not None:
        if VELOCITY_ERROR in out:
            raise ValueError(
                f"`spectrum` has a band named {VELOCITY_ERROR!r}, the key of the "
                "velocity error's term; rename the band."
            )
        out[VELOCITY_ERROR] = _velocity_error(design, earth, roots, velocity_error, T)
    return out


def velocity_error_mean_square(
    design: GyroPendulum,
    velocity_error,
    earth: Earth | None = None,
    *,
    horizon: ScalarLike | None = DEFAULT_HORIZON,
) -> Scalar:
    """Mean-square deviation [rad^2] caused by the error of the corrector's
    measured velocity (`VelocityErrorSpectrum`: bias and noise bands),
    physics.md 1b: (17) driven by $-is(H_0/R)\\delta v$, from rest, with the
    objectives' exponential memory `horizon` $T$ [s] (`horizon_kernel` with
    `forcing="measurement"`; the noise bands exactly, by their Cauchy
    transforms). The bias gives $|b|^2K(0; T)$: with erection $\\kappa$ and
    the pendulous stiffness $k$ it tends to the static offset
    $|sH_0b/(R(k - i\\kappa))|^2$; a free, unerected gyro drifts. Zero for
    $s = 0$. `horizon=None`: the stationary value ($+\\infty$ where a noise
    band meets an undamped mode). $+\\infty$ for an unstable design.
    """
    ensure_x64()
    earth = default_earth(earth)
    roots = _roots(design, earth)
    return _velocity_error(design, earth, roots, velocity_error, _horizon(horizon))


# The name before `horizon_mean_squares` (the integral of `horizon_kernel`).
band_mean_squares = horizon_mean_squares


__all__ = [
    "DEFAULT_HORIZON",
    "VELOCITY_ERROR",
    "acceleration_brackets",
    "band_mean_squares",
    "horizon_kernel",
    "horizon_mean_squares",
    "modal_coefficients",
    "pole_graded_nodes",
    "velocity_error_mean_square",
]
