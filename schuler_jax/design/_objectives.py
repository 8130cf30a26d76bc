"""Differentiable design objectives: the acceleration-induced deviation of a
gyro vertical under a disturbance spectrum, band by band.

Frequency domain, exact for Magnus (1966) eq. (17) with the torques of real
instruments (physics.md 1b). With the quasi-steady start (no free oscillation
at $t = 0$) the acceleration terms of (24) answer $\\dot v = e^{iWt}$ with
$a(t) = \\sum_\\nu c_\\nu (e^{iWt} - e^{i\\omega_\\nu t})/(W - \\omega_\\nu)$
(complex roots $\\omega_\\nu$ and residues $c_\\nu$: `modal_coefficients`), the
steady response $G_{acc}(W)$ plus the free nutation and precession the forcing
itself excites. Undamped, over an unbounded time a stationary spectrum with
energy at $\\omega_2$ drives an unbounded error unless the design is tuned
($c_2 = 0$). The objective is therefore the mean square with an exponential
memory of time constant $T$ (weight $e^{-t/T}/T$ from the quasi-steady start):
$\\overline{|a|^2} = \\int S(W) K(W; T)\\,dW$ with the rational kernel
`horizon_kernel`, finite, smooth and free of oscillating ripple for every
stable design (a boxcar window would add ripples
$\\mathrm{sinc}((\\omega_1 - \\omega_2)T)$ whose derivatives, of order
$T\\,\\partial\\omega_1/\\partial A$, swamp the gradient), so optimisers can
cross the narrow Schuler valley.

Two evaluations of the band integral (`horizon_mean_squares`): "exact" (the
default), the kernel's poles against each band's Cauchy transform
(`schuler_jax.design._kernel`, `_band_transforms`), exact to round-off at a
fixed cost whatever the resonances' sharpness; "quadrature", Gauss-Legendre
on nodes graded towards the poles (`pole_graded_nodes`), about 1e-5 relative
at n = 32, kept for comparison and for bands without an analytic
continuation.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Scalar, ScalarLike
from .._validate import check, is_concrete, positive
from .._x64 import ensure_x64
from ..carrier import Earth, VelocityErrorSpectrum, default_earth
from ..gyro import (
    GyroPendulum,
    band_acceleration_variances,
    complex_roots,
    transfer_function,
)
from ._base import AbstractObjective
from ._design_space import DesignSpace
from ._kernel import (
    _stable as stable_modes,
    exact_band_mean_squares,
    horizon_kernel,
    modal_coefficients,
)

# Default memory of four hours: about three Schuler periods.
DEFAULT_HORIZON = 4 * 3600.0
_METHODS = ("exact", "quadrature")


def _check_method(method):
    if method not in _METHODS:
        raise ValueError(f"`method` must be one of {_METHODS}, got {method!r}.")
    return method


def horizon_mean_squares(
    design: GyroPendulum,
    spectrum,
    earth: Earth | None = None,
    *,
    horizon: ScalarLike | None = DEFAULT_HORIZON,
    n: int = 32,
    method: str = "exact",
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
        reference quadrature to about 1e-10 relative; bands other than
        `LogNormalBand`, `WaveBand` and `TabulatedBand` fall back to the
        quadrature) or "quadrature".

    **Returns:** dict band name -> mean square [rad^2].
    """
    ensure_x64()
    _check_method(method)
    earth = default_earth(earth)
    T = None if horizon is None else jnp.asarray(horizon, dtype=jnp.float64)
    exact, usable = ({}, None)
    if method == "exact":
        exact, usable = exact_band_mean_squares(design, spectrum, earth, T)
    w1, w2, _, _ = modal_coefficients(design, earth)
    stable = stable_modes(w1, w2)
    need_quad = [k for k in spectrum.bands if exact.get(k) is None]
    if T is None:
        stationary = band_acceleration_variances(design, spectrum, earth, n=n)
        out = {}
        for k in spectrum.bands:
            q = jnp.where(stable, stationary[k], jnp.inf)
            e = exact.get(k)
            out[k] = q if (e is None or usable is None) else jnp.where(usable, e, q)
        return out
    out = {k: v for k, v in exact.items() if v is not None}
    if need_quad:
        poles = jnp.stack([w1.real, w2.real])
        for name in need_quad:
            band = spectrum.bands[name]
            W, w = pole_graded_nodes(band, poles, T, n)
            v = jnp.sum(w * band.psd(W) * horizon_kernel(design, W, T, earth))
            out[name] = jnp.where(stable, v, jnp.inf)
    return {k: out[k] for k in spectrum.bands}


VELOCITY_ERROR = "velocity error"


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
    w1, w2 = complex_roots(design, earth)
    T = None if horizon is None else jnp.asarray(horizon, dtype=jnp.float64)
    if T is None:
        G0 = transfer_function(design, jnp.zeros(()), earth).measurement
        total = velocity_error.bias**2 * (G0.real**2 + G0.imag**2)
    else:
        K0 = horizon_kernel(design, jnp.zeros(()), T, earth, forcing="measurement")
        total = velocity_error.bias**2 * K0
    if velocity_error.noise is not None:
        exact, usable = exact_band_mean_squares(
            design, velocity_error.noise, earth, T, forcing="measurement"
        )
        for name, v in exact.items():
            if v is None:
                if T is None:
                    raise ValueError(
                        f"velocity error band {name!r} has no Cauchy transform; "
                        "give a horizon, or a LogNormalBand, WaveBand or "
                        "TabulatedBand."
                    )
                band = velocity_error.noise.bands[name]
                W, w = pole_graded_nodes(band, jnp.stack([w1.real, w2.real]), T, 32)
                K = horizon_kernel(design, W, T, earth, forcing="measurement")
                v = jnp.sum(w * band.psd(W) * K)
            elif T is None:
                v = jnp.where(usable, v, jnp.inf)
            total = total + v
    return jnp.where(stable_modes(w1, w2), total, jnp.inf)


# The name before `horizon_mean_squares` (the integral of `horizon_kernel`).
band_mean_squares = horizon_mean_squares


# Breakpoints around a pole, in units of 1/T: the kernel varies on the scale
# Delta ~ 1/T near the pole and like 1/Delta^2 far from it.
_GRADING = (0.0, *(2.0**k for k in range(-1, 14)))
_GL_CACHE = {}


def _gl(n):
    if n not in _GL_CACHE:
        import numpy as np

        _GL_CACHE[n] = np.polynomial.legendre.leggauss(n)
    return tuple(jnp.asarray(a) for a in _GL_CACHE[n])


def pole_graded_nodes(band, poles, horizon, n: int = 64):
    """Quadrature nodes and weights in signed W [rad/s] for $\\int_{band} f\\,dW$
    when f has resonance peaks of width ~1/T at `poles` [rad/s].

    The band's own panels (Gauss-Legendre in ln|W|, both senses) are cut at
    $\\omega_\\nu \\pm g/T$ for a geometric grading g = 1/2 ... 8192, clipped to
    the band: a fixed number of panels (static shapes), placed where the design
    puts its poles, so the peaks are resolved wherever they fall.
    """
    x, wx = _gl(n)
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
        e = jnp.sort(jnp.clip(cuts, lo, hi))
        a, b = e[:-1], e[1:]
        # Gauss-Legendre in ln|W| on each panel: dW = W d(ln W).
        la, lb = jnp.log(a), jnp.log(b)
        half = (lb - la) / 2
        u = ((la + lb) / 2)[:, None] + half[:, None] * x[None, :]
        Wn = jnp.exp(u)
        Ws.append(sign * Wn.ravel())
        ws.append((half[:, None] * wx[None, :] * Wn).ravel())
    return jnp.concatenate(Ws), jnp.concatenate(ws)


class FrequencyObjective(AbstractObjective):
    """Weighted mean-square acceleration-induced deviation under a mixed
    spectrum, $J = \\sum_b w_b \\overline{|a|^2}_b$ [rad^2] (see
    `horizon_mean_squares`).

    **Arguments:**

    - `spectrum`: a `MixedSpectrum`.
    - `weights`: dict band -> weight >= 0 [-] (default 1 for every band); a band
        missing from the dict has weight 0.
    - `horizon`: averaging horizon $T$ [s] (default 4 h), or `None` (stationary).
    - `n`: quadrature nodes per panel of method "quadrature" (static).
    - `earth`: the Earth (default `Earth()`).
    - `method`: "exact" (default) or "quadrature" (`horizon_mean_squares`;
        static).
    - `velocity_error`: `None` (default), or the error of the corrector's
        measured velocity (`VelocityErrorSpectrum`), a term of its own named
        "velocity error" (`velocity_error_mean_square`; weight 1 unless
        `weights` names it). Only a velocity-corrected design
        (`velocity_correction` > 0) feels it; it is what an erection exists
        to bound on such a design.

    Calling it on a design returns $J$ ($+\\infty$ for an unstable design);
    `evaluate(design)` gives $J$ and the per-band mean squares, `bands(design)`
    these alone; `rms(design)` $\\sqrt{J}$ [rad] (`AbstractObjective`);
    `batch(designs)` $J$ (and its gradient) for a batch in bounded memory.
    """

    spectrum: eqx.Module
    weights: dict
    horizon: jax.Array | None
    earth: Earth
    velocity_error: VelocityErrorSpectrum | None
    n: int = eqx.field(static=True)
    method: str = eqx.field(static=True)

    def __init__(
        self,
        spectrum,
        weights: dict | None = None,
        horizon: ScalarLike | None = DEFAULT_HORIZON,
        n: int = 32,
        earth: Earth | None = None,
        method: str = "exact",
        velocity_error: VelocityErrorSpectrum | None = None,
    ):
        ensure_x64()
        self.method = _check_method(method)
        if velocity_error is not None and not isinstance(
            velocity_error, VelocityErrorSpectrum
        ):
            raise ValueError(
                "`velocity_error` must be a VelocityErrorSpectrum or None, got "
                f"{type(velocity_error).__name__}."
            )
        self.velocity_error = velocity_error
        names = list(spectrum.bands)
        if velocity_error is not None:
            if VELOCITY_ERROR in names:
                raise ValueError(
                    f"`spectrum` has a band named {VELOCITY_ERROR!r}, the name of "
                    "the velocity error's term; rename the band."
                )
            names.append(VELOCITY_ERROR)
        if weights is None:
            weights = {k: 1.0 for k in names}
        elif velocity_error is not None and VELOCITY_ERROR not in weights:
            weights = {**weights, VELOCITY_ERROR: 1.0}
        unknown = set(weights) - set(names)
        if unknown:
            raise ValueError(
                f"`weights` names bands {sorted(unknown)} that the spectrum does "
                f"not have; its bands are {names}."
            )
        ws = {}
        for k in names:
            w = jnp.asarray(weights.get(k, 0.0), dtype=jnp.float64)
            ws[k] = check(f"weights[{k!r}]", w, jnp.isfinite(w) & (w >= 0), ">= 0")
        if all(is_concrete(w) and float(w) == 0 for w in ws.values()):
            raise ValueError("`weights`: every band has weight 0; nothing to optimise.")
        # Checked only where every weight and band variance is concrete: built
        # under jit (a traced spectrum or weight), the check is skipped rather
        # than mistaken for zero energy.
        parts = [
            (
                w,
                velocity_error.variance()
                if velocity_error is not None and k == VELOCITY_ERROR
                else spectrum.bands[k].variance(),
            )
            for k, w in ws.items()
        ]
        concrete = all(is_concrete(w, v) for w, v in parts)
        if concrete and sum(float(w) * float(v) for w, v in parts) == 0:
            raise ValueError(
                "`spectrum`: the weighted bands carry no energy (all rms are 0); "
                "the objective would be identically zero."
            )
        self.spectrum = spectrum
        self.weights = ws
        self.horizon = None if horizon is None else positive("horizon", horizon, "s")
        self.n = int(n)
        self.earth = default_earth(earth)

    def bands(self, design: GyroPendulum) -> dict[str, Scalar]:
        """Mean square per band [rad^2] (unweighted), and the velocity error's
        term "velocity error" when the objective has one."""
        out = horizon_mean_squares(
            design,
            self.spectrum,
            self.earth,
            horizon=self.horizon,
            n=self.n,
            method=self.method,
        )
        if self.velocity_error is not None:
            out[VELOCITY_ERROR] = velocity_error_mean_square(
                design, self.velocity_error, self.earth, horizon=self.horizon
            )
        return out

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(J, bands(design))`: $J$ [rad^2] and the mean square per band."""
        b = self.bands(design)
        # A band of weight 0 adds 0, also where it is +inf (unstable).
        J = sum(
            (
                jnp.where(self.weights[k] > 0, self.weights[k] * v, 0.0)
                for k, v in b.items()
            ),
            jnp.zeros(()),
        )
        return J, b

    def batch(self, designs: GyroPendulum, *, chunk: int = 512, gradient=False):
        """$J$ [rad^2] for a batch of designs (a `GyroPendulum` whose fields
        have one leading batch axis, e.g. built under `jax.vmap`), jitted and
        evaluated `chunk` designs at a time (`jax.lax.map` with
        `batch_size`: vmapped within a chunk, sequential over chunks), so the
        peak memory is that of one chunk whatever the batch size.

        **Arguments:**

        - `designs`: the batch.
        - `chunk`: designs per vmapped chunk (static), >= 1.
        - `gradient`: also return $\\partial J/\\partial$ design (static).

        **Returns:** `J` of shape (batch,), or `(J, grads)` with `grads` a
        `GyroPendulum` of the batch's shape [rad^2 per unit of each field].
        """
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"`chunk` must be an integer >= 1, got {chunk!r}.")
        return _batched(self, designs, chunk, bool(gradient))


@eqx.filter_jit
def _batched(objective, designs, chunk, gradient):
    f = jax.value_and_grad(objective) if gradient else objective
    return jax.lax.map(f, designs, batch_size=chunk)


__all__ = [
    "DEFAULT_HORIZON",
    "DesignSpace",
    "FrequencyObjective",
    "band_mean_squares",
    "horizon_kernel",
    "horizon_mean_squares",
    "modal_coefficients",
    "pole_graded_nodes",
    "velocity_error_mean_square",
]
