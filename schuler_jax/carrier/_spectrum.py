"""Mixed-frequency disturbance spectra of the horizontal acceleration of A.

A spectrum here is the TWO-SIDED CIRCULAR power spectral density $S(W)$ of the
complex horizontal acceleration $a = \\dot v_1 + i\\,\\dot v_2$ (the forcing
variable of Magnus (1966) eq. (17)), at signed angular frequency W [rad/s]:
positive W is anticlockwise circular polarisation, $e^{+iWt}$, and

$$E|a|^2 = \\int_{-\\infty}^{\\infty} S(W)\\,dW \\quad [(m/s^2)^2].$$

A linearly polarised or isotropic disturbance has $S(W) = S(-W)$; a band's
`asymmetry` $\\in [-1, 1]$ moves power between the two senses, which a gyro
(H0 != 0) answers differently. Each band is a normalised one-sided shape
$p(\\omega)$ ($\\int_0^\\infty p = 1$) scaled by its variance:
$S(W) = \\sigma^2 p(|W|)(1 + \\alpha\\,\\mathrm{sign}\\,W)/2$.

Bands are narrow and spread over 1e-4 .. 1e3 rad/s, so every band carries its
own quadrature: Gauss-Legendre in $\\ln\\omega$ on a few panels that bracket its
peak (`quadrature_nodes`), which integrates smooth responses $|G(W)|^2 S(W)$ to
many digits with tens of nodes per band.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array, Scalar, ScalarLike
from .._quadrature import log_nodes as _log_nodes, panel_nodes
from .._validate import as_float, check, constrained
from ._cauchy import AnalyticPiece, CauchyParts, LinearTable, cauchy_transforms

# Number of Gauss-Legendre nodes per panel used to normalise band shapes that
# have no closed-form integral (JONSWAP); panels bracket the narrow peak.
_NORM_NODES = 64
# The Cauchy transforms' panels (`_cauchy.py`). Log-normal bands: 8 equal
# panels in ln w over +-7 standard deviations (the support of `_log_panels`);
# half-width 0.875 s, so the continuation grows at most by
# exp((2 * 0.875)^2 / 2) = 4.6 in a panel's region.
_LOGNORMAL_PANELS = 8
# JONSWAP panels in x = w / w_p over [0.4, 1000] (the support of
# `WaveBand._log_panels`), graded towards the peak x = 1, an edge, where the
# peak factor grows fastest off the axis.
_WAVE_EDGES_LOW = (0.4, 0.55, 0.68, 0.77, 0.84, 0.89, 0.93, 0.965, 1.0)
_WAVE_EDGES_HIGH = (
    *(1.0, 1.03, 1.065, 1.1, 1.15, 1.21, 1.29, 1.4, 1.55, 1.8, 2.2, 3.0),
    *(4.5, 7.5, 14.0, 30.0, 70.0, 170.0, 420.0, 1000.0),
)


class AbstractBand(eqx.Module):
    """A named component of a disturbance spectrum: a normalised one-sided shape
    $p(\\omega)$ scaled to variance `rms**2`.

    Subclasses implement `shape` (one-sided, $\\int_0^\\infty p\\,d\\omega = 1$
    [1/(rad/s)]), `_log_panels` (ln-frequency panel edges that contain all
    but a negligible fraction of the band's power, < 1e-8) and
    `cauchy_parts`, and declare `analytic`.
    """

    rms: eqx.AbstractVar[Scalar]
    asymmetry: eqx.AbstractVar[Scalar]
    # Whether the band's density continues analytically off the real axis,
    # so that its Cauchy transform is exact to round-off however close a pole
    # comes to the band. The response integrates a band without one (False)
    # on nodes graded towards the poles instead (`pole_graded_nodes`); its
    # `cauchy_parts` is never asked for.
    analytic: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def shape(self, w: Array) -> Array:
        """Normalised one-sided shape $p(\\omega)$ at $\\omega > 0$ [1/(rad/s)]."""

    @abc.abstractmethod
    def _log_panels(self) -> Array:
        """Panel edges in ln(w [rad/s])."""

    @abc.abstractmethod
    def cauchy_parts(self) -> CauchyParts:
        """What the band's Cauchy transform $F_b(z) = \\int S_b(W)/(W -
        z)\\,dW$ integrates (`_cauchy.py`): the analytic pieces of its
        density ($h = S/(1 + \\alpha\\,\\mathrm{sign}W)$ as a function of
        complex w, on panels in ln w) and/or a table linear on each interval.
        `MixedSpectrum.cauchy_transforms` evaluates them; the response's exact
        band mean squares need them at the design's poles. A band with
        `analytic = False` is not asked (it may raise).
        """

    def variance(self) -> Scalar:
        """Band variance $E|a|^2 = $ `rms**2` [(m/s^2)^2]."""
        return self.rms**2

    def psd(self, W: Array) -> Array:
        """Two-sided circular PSD $S(W)$ [(m/s^2)^2/(rad/s)] at signed W [rad/s]."""
        W = as_float("W", W)
        w = jnp.abs(W)
        pos = w > 0
        p = jnp.where(pos, self.shape(jnp.where(pos, w, 1.0)), 0.0)
        return 0.5 * self.rms**2 * p * (1 + self.asymmetry * jnp.sign(W))

    def quadrature_nodes(self, n: int = 32) -> tuple[Array, Array]:
        """Signed frequencies W [rad/s] and weights [rad/s] such that
        $\\sum_k w_k f(W_k) \\approx \\int_{band} f(W)\\,dW$ over both senses:
        n-point Gauss-Legendre in ln|W| per panel, mirrored to W < 0."""
        w, wt = _log_nodes(self._log_panels(), n)
        return jnp.concatenate([w, -w]), jnp.concatenate([wt, wt])


class LogNormalBand(AbstractBand):
    """A band Gaussian in log-frequency: manoeuvres (periods of minutes to an
    hour) or machinery vibration (tens to hundreds of Hz).

    $p(\\omega) = \\exp[-\\ln^2(\\omega/\\omega_0)/(2 s^2)] / (\\omega s\\sqrt{2\\pi})$.

    **Arguments:**

    - `rms`: root-mean-square horizontal acceleration $\\sqrt{E|a|^2}$ [m/s^2].
    - `period`: centre period $2\\pi/\\omega_0$ [s].
    - `width`: standard deviation s of $\\ln\\omega$ [-] (e.g. ln(12)/4 puts
        5-60 min within +-2 s around 17 min).
    - `asymmetry`: polarisation asymmetry in [-1, 1] (0: symmetric).
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "rms": ("m/s^2", "[0, inf)", "rms horizontal acceleration of the band"),
        "asymmetry": ("1", "[-1, 1]", "polarisation asymmetry"),
        "period": ("s", "(0, inf)", "centre period"),
        "width": ("1", "(0, inf)", "standard deviation of ln(omega)"),
    }

    rms: Scalar
    period: Scalar
    width: Scalar
    asymmetry: Scalar

    def __init__(
        self,
        rms: ScalarLike,
        period: ScalarLike,
        width: ScalarLike = 0.5,
        asymmetry: ScalarLike = 0.0,
    ):
        # Each field against its constraint (`__constraints__`, stated once).
        self.rms = constrained(LogNormalBand, "rms", rms)
        self.period = constrained(LogNormalBand, "period", period)
        self.width = constrained(LogNormalBand, "width", width)
        self.asymmetry = constrained(LogNormalBand, "asymmetry", asymmetry)

    def shape(self, w):
        w0 = 2 * jnp.pi / self.period
        z = jnp.log(w / w0) / self.width
        return jnp.exp(-0.5 * z**2) / (w * self.width * jnp.sqrt(2 * jnp.pi))

    def _log_panels(self):
        # +-7 s: the Gaussian tails beyond hold 2.6e-12 of the power.
        ln0 = jnp.log(2 * jnp.pi / self.period)
        return ln0 + self.width * jnp.asarray([-7.0, -2.5, -0.8, 0.8, 2.5, 7.0])

    # One entire function of ln z: the shape's formula is its continuation.
    analytic: ClassVar[bool] = True

    def cauchy_parts(self):
        w0 = 2 * jnp.pi / self.period
        s = self.width
        scale = 0.5 * self.rms**2 / (s * jnp.sqrt(2 * jnp.pi))
        edges = jnp.log(w0) + s * jnp.linspace(-7.0, 7.0, _LOGNORMAL_PANELS + 1)

        def h(w):
            return scale * jnp.exp(-0.5 * (jnp.log(w / w0) / s) ** 2) / w

        return CauchyParts(pieces=(AnalyticPiece(edges, h),))


class WaveBand(AbstractBand):
    """Ship roll/pitch band with the JONSWAP wave-spectrum shape (Pierson-Moskowitz
    for `gamma = 1`), used as the shape of the roll-induced horizontal
    acceleration at a point above the roll centre:

    $p(\\omega) \\propto \\omega^{-5}\\exp[-\\tfrac54(\\omega_p/\\omega)^4]\\,
    \\gamma^{\\exp[-(\\omega-\\omega_p)^2/(2\\sigma^2\\omega_p^2)]}$,
    $\\sigma = 0.07$ below and 0.09 above the peak, normalised numerically
    (closed form for PM: the CDF is $\\exp[-\\tfrac54(\\omega_p/\\omega)^4]$).

    **Arguments:**

    - `rms`: root-mean-square horizontal acceleration [m/s^2].
    - `peak_period`: $2\\pi/\\omega_p$ [s] (ship roll: 5-20 s).
    - `gamma`: JONSWAP peak enhancement, >= 1 (3.3 is the North-Sea mean).
    - `asymmetry`: polarisation asymmetry in [-1, 1].
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "rms": ("m/s^2", "[0, inf)", "rms horizontal acceleration of the band"),
        "asymmetry": ("1", "[-1, 1]", "polarisation asymmetry"),
        "peak_period": ("s", "(0, inf)", "peak period of the JONSWAP shape"),
        "gamma": ("1", "[1, inf)", "JONSWAP peak enhancement"),
    }

    rms: Scalar
    peak_period: Scalar
    gamma: Scalar
    asymmetry: Scalar

    def __init__(
        self,
        rms: ScalarLike,
        peak_period: ScalarLike = 10.0,
        gamma: ScalarLike = 3.3,
        asymmetry: ScalarLike = 0.0,
    ):
        # Each field against its constraint (`__constraints__`, stated once).
        self.rms = constrained(WaveBand, "rms", rms)
        self.peak_period = constrained(WaveBand, "peak_period", peak_period)
        self.gamma = constrained(WaveBand, "gamma", gamma)
        self.asymmetry = constrained(WaveBand, "asymmetry", asymmetry)

    def _raw(self, w):
        wp = 2 * jnp.pi / self.peak_period
        x = w / wp
        sigma = jnp.where(x <= 1, 0.07, 0.09)
        peak = jnp.exp(-((x - 1) ** 2) / (2 * sigma**2))
        return 5 * x**-5 * jnp.exp(-1.25 * x**-4) * self.gamma**peak / wp

    def _log_panels(self):
        # Tails: below 0.4 w_p the PM CDF is exp(-48.8); above 1000 w_p, 1.25e-12.
        wp = 2 * jnp.pi / self.peak_period
        edges = jnp.asarray([0.4, 0.85, 1.0, 1.2, 2.0, 10.0, 1000.0])
        return jnp.log(wp) + jnp.log(edges)

    def shape(self, w):
        return self._raw(w) / self._norm()

    def _norm(self):
        w_n, wt = _log_nodes(self._log_panels(), _NORM_NODES)
        return jnp.sum(wt * self._raw(w_n))

    # Two analytic functions, below and above the peak (the width switches
    # from 0.07 to 0.09 at w_p, a panel edge of both pieces).
    analytic: ClassVar[bool] = True

    def cauchy_parts(self):
        wp = 2 * jnp.pi / self.peak_period
        scale = 0.5 * self.rms**2 / (self._norm() * wp)
        log_gamma = jnp.log(self.gamma)

        def piece(sigma, edges_x):
            def h(w):
                # `_raw` with this piece's width, for real or complex w.
                x = w / wp
                peak = jnp.exp(-((x - 1) ** 2) / (2 * sigma**2))
                x4 = 1 / (x * x) ** 2
                return scale * 5 * x4 / x * jnp.exp(-1.25 * x4 + peak * log_gamma)

            edges = jnp.log(wp) + jnp.log(jnp.asarray(edges_x))
            return AnalyticPiece(edges, h)

        return CauchyParts(
            pieces=(piece(0.07, _WAVE_EDGES_LOW), piece(0.09, _WAVE_EDGES_HIGH))
        )


class TabulatedBand(AbstractBand):
    """A band given as samples of a one-sided density, interpolated linearly.

    **Arguments:**

    - `omega`: increasing angular frequencies > 0 [rad/s].
    - `density`: one-sided density $G(\\omega) \\ge 0$ [(m/s^2)^2/(rad/s)]; zero
        outside the table. `rms` is derived from it (trapezoid rule, exact for
        the linear interpolant).
    - `asymmetry`: polarisation asymmetry in [-1, 1].
    """

    # Allowed ranges and units (`constraints_of`; the study reads them).
    __constraints__ = {
        "omega": ("rad/s", "(0, inf)", "tabulated angular frequencies"),
        "density": ("(m/s^2)^2/(rad/s)", "[0, inf)", "one-sided density"),
        "rms": ("m/s^2", "[0, inf)", "rms horizontal acceleration of the band"),
        "asymmetry": ("1", "[-1, 1]", "polarisation asymmetry"),
    }

    omega: Array
    density: Array
    rms: Scalar
    asymmetry: Scalar

    def __init__(self, omega, density, asymmetry: ScalarLike = 0.0):
        omega = as_float("omega", omega)
        density = as_float("density", density)
        if omega.ndim != 1 or omega.shape != density.shape or omega.shape[0] < 2:
            raise ValueError(
                "`omega` and `density` must be 1-d arrays of the same length >= 2; "
                f"got shapes {omega.shape} and {density.shape}."
            )
        omega = check("omega", omega, jnp.all(omega > 0), "> 0 rad/s")
        self.omega = check(
            "omega", omega, jnp.all(jnp.diff(omega) > 0), "strictly increasing"
        )
        self.density = check(
            "density",
            density,
            jnp.all(jnp.isfinite(density) & (density >= 0)),
            ">= 0 (m/s^2)^2/(rad/s) (a power spectral density cannot be negative)",
        )
        var = jnp.sum(0.5 * (density[1:] + density[:-1]) * jnp.diff(omega))
        self.rms = jnp.sqrt(var)
        self.asymmetry = constrained(TabulatedBand, "asymmetry", asymmetry)

    def shape(self, w):
        g = jnp.interp(w, self.omega, self.density, left=0.0, right=0.0)
        return g / self.rms**2

    def _log_panels(self):
        return jnp.log(self.omega)

    # Linear on each table interval: its Cauchy integral is closed-form.
    analytic: ClassVar[bool] = True

    def cauchy_parts(self):
        return CauchyParts(table=LinearTable(self.omega, self.density))

    def quadrature_nodes(self, n: int = 2) -> tuple[Array, Array]:
        # Per table interval in omega itself: the interpolant is linear there,
        # so 2 nodes are exact for the variance.
        nodes = panel_nodes(self.omega[:-1], self.omega[1:], max(n, 2))
        w, ww = (v.ravel() for v in nodes)
        return jnp.concatenate([w, -w]), jnp.concatenate([ww, ww])


class AbstractSpectrum(eqx.Module):
    """A stationary disturbance spectrum: `psd(W)`, two-sided circular
    [(m/s^2)^2/(rad/s)] at signed W [rad/s], with $E|a|^2 = \\int S\\,dW$."""

    @abc.abstractmethod
    def psd(self, W: Array) -> Array:
        """Two-sided circular PSD at signed angular frequency W [rad/s]."""

    @abc.abstractmethod
    def band_variances(self) -> dict[str, Scalar]:
        """Variance $E|a|^2$ of each named band [(m/s^2)^2]."""

    @abc.abstractmethod
    def quadrature_nodes(self, n: int = 32) -> dict[str, tuple[Array, Array]]:
        """Per band: signed W [rad/s] and weights [rad/s] for $\\int f(W)dW$."""

    def variance(self) -> Scalar:
        """Total variance $E|a|^2 = \\int S(W)\\,dW$ [(m/s^2)^2]."""
        return sum(self.band_variances().values(), jnp.zeros(()))


class MixedSpectrum(AbstractSpectrum):
    """A spectrum made of named bands, added: $S = \\sum_b S_b$.

    **Arguments:**

    - `bands`: dict name -> band (`LogNormalBand`, `WaveBand`, `TabulatedBand`),
        e.g. `{"manoeuvre": ..., "roll": ..., "vibration": ...}`. Levels are
        each band's `rms` (differentiable); the dict is a pytree, so a batch of
        spectra vmaps.
    """

    bands: dict[str, AbstractBand]

    def __init__(self, bands: dict[str, AbstractBand]):
        if not isinstance(bands, dict) or not bands:
            raise ValueError("`bands` must be a non-empty dict of name -> band.")
        for name, band in bands.items():
            if not isinstance(band, AbstractBand):
                raise ValueError(f"`bands[{name!r}]` is not a band: {band!r}.")
        self.bands = dict(bands)

    def psd(self, W):
        W = as_float("W", W)
        return sum((b.psd(W) for b in self.bands.values()), jnp.zeros_like(W))

    def band_variances(self):
        return {k: b.variance() for k, b in self.bands.items()}

    def quadrature_nodes(self, n: int = 32):
        return {k: b.quadrature_nodes(n) for k, b in self.bands.items()}

    def cauchy_transforms(self, z: Array) -> dict[str, Array]:
        """Each analytic band's Cauchy transform $F_b(z) = \\int S_b(W)/(W -
        z)\\,dW$ at complex `z` of shape (P,), $\\Im z > 0$
        [(m/s^2)^2/(rad/s)], from what the band declares (`cauchy_parts`),
        exact to round-off however close `z` is to the band, all bands in one
        evaluation (`_cauchy.py`). Bands that are not `analytic` are left out.

        **Returns:** dict band name -> complex128 array of shape (P,).
        """
        return cauchy_transforms(self.bands, z)

    def scaled(self, **factors: ScalarLike) -> "MixedSpectrum":
        """A copy with named bands' rms multiplied by the given factors [-]."""
        bands = dict(self.bands)
        for k, f in factors.items():
            if k not in bands:
                raise ValueError(f"no band named {k!r}; bands are {list(bands)}.")
            bands[k] = eqx.tree_at(lambda b: b.rms, bands[k], bands[k].rms * f)
        return MixedSpectrum(bands)


class VelocityErrorSpectrum(eqx.Module):
    r"""The error $\delta v$ of the velocity that a corrector measures, as a
    random process for the frequency-domain objectives (physics.md 1b: the
    corrector's torque is computed from $v_c = s(v + \delta v)$, so the error
    drives (17) with $-is(H_0/R)\,\delta v$; `TransferFunction.measurement`
    is the response per unit error). The time-domain counterpart, one
    realisation, is `VelocityMeasurementError`.

    **Arguments:**

    - `bias`: magnitude $|b|$ of a constant error [m/s], >= 0 (a log's or a
        receiver's offset; only its magnitude enters a mean square).
    - `noise`: `None`, or a `MixedSpectrum` of the error's stationary part in
        velocity units: each band's `rms` in m/s, its PSD in (m/s)^2/(rad/s),
        East + i North at signed W as for accelerations (e.g. a
        `LogNormalBand` at the error's correlation period).

    With `velocity_correction` $s = 0$ (no corrector) it has no effect.
    """

    bias: Scalar
    noise: MixedSpectrum | None

    def __init__(self, bias: ScalarLike = 0.0, noise: MixedSpectrum | None = None):
        b = as_float("bias", bias)
        if b.shape != ():
            raise ValueError(f"`bias` must be a scalar [m/s], got shape {b.shape}.")
        self.bias = check("bias", b, jnp.isfinite(b) & (b >= 0), ">= 0 [m/s]")
        if noise is not None and not isinstance(noise, MixedSpectrum):
            raise ValueError(
                f"`noise` must be a MixedSpectrum or None, got {type(noise).__name__}."
            )
        self.noise = noise

    def variance(self) -> Scalar:
        """$E|\\delta v|^2 = |b|^2 + \\sum_b \\sigma_b^2$ [(m/s)^2]."""
        v = self.bias**2
        if self.noise is not None:
            v = v + sum(self.noise.band_variances().values(), jnp.zeros(()))
        return v


def default_ship_spectrum(
    manoeuvre_rms: ScalarLike = 0.05,
    roll_rms: ScalarLike = 0.3,
    vibration_rms: ScalarLike = 0.2,
) -> MixedSpectrum:
    """A representative ship: manoeuvres, roll and machinery vibration.

    - `manoeuvre`: `LogNormalBand` centred on 17 min, 5-60 min within +-2
      log-sd; 0.05 m/s^2 rms (course and speed keeping, yaw).
    - `roll`: `WaveBand`, JONSWAP gamma = 3.3 peaking at 10 s; 0.3 m/s^2 rms,
      about a 5 deg roll amplitude seen 10 m above the roll centre.
    - `vibration`: `LogNormalBand` centred on 50 Hz (0.02 s), width 0.5;
      0.2 m/s^2 rms (hull vibration from engine and propeller).

    **Arguments:** the three rms levels [m/s^2].

    **Returns:** a `MixedSpectrum`.
    """
    return MixedSpectrum(
        {
            "manoeuvre": LogNormalBand(manoeuvre_rms, 1040.0, float(np.log(12) / 4)),
            "roll": WaveBand(roll_rms, 10.0, 3.3),
            "vibration": LogNormalBand(vibration_rms, 0.02, 0.5),
        }
    )


def frequency_grid(spectrum: AbstractSpectrum, n: int = 32) -> tuple[Array, Array]:
    """All bands' quadrature nodes concatenated: signed W [rad/s] and weights
    [rad/s], so $\\int f(W) S(W) dW \\approx \\sum_k w_k f(W_k) S(W_k)$.

    Overlapping bands are each integrated on their own panels, and `psd` at a
    node sums all bands, so use this only with psd of the SAME band, or sum
    per band: `sum(w @ (f(W) * band.psd(W)))` over `spectrum.bands`.
    """
    nodes = spectrum.quadrature_nodes(n)
    W = jnp.concatenate([v[0] for v in nodes.values()])
    w = jnp.concatenate([v[1] for v in nodes.values()])
    return W, w


def band_integral(spectrum: MixedSpectrum, f, n: int = 32) -> Scalar:
    """$\\int f(W) S(W)\\,dW$ [units of f times (m/s^2)^2], band by band on each
    band's own panels (the accurate way to average a response over a mixed
    spectrum). `f` maps an array of signed W [rad/s] to an array."""
    total = jnp.zeros(())
    for band in spectrum.bands.values():
        W, w = band.quadrature_nodes(n)
        total = total + jnp.sum(w * f(W) * band.psd(W))
    return total


# --------------------------------------------------------------------------
# Realisations
# --------------------------------------------------------------------------


class MultiSine(eqx.Module):
    """A complex multi-sine $a(t) = \\sum_k c_k e^{i W_k t}$: one realisation of a
    spectrum, with its exact integrals (no numerical integration).

    **Arguments:**

    - `W`: signed angular frequencies [rad/s], none zero.
    - `c`: complex amplitudes [m/s^2].

    The velocity and displacement are the zero-mean (stationary) integrals
    $\\sum c_k e^{iW_kt}/(iW_k)$ and $-\\sum c_k e^{iW_kt}/W_k^2$.
    """

    W: Array
    c: Array

    def _phasors(self, t):
        t = jnp.asarray(t, dtype=float)
        ph = self.W * t
        return jax.lax.complex(jnp.cos(ph), jnp.sin(ph))

    def acceleration(self, t: ScalarLike) -> Array:
        """Complex horizontal acceleration $a(t)$ [m/s^2]."""
        return jnp.sum(self.c * self._phasors(t))

    def velocity(self, t: ScalarLike) -> Array:
        """Complex velocity $\\int a\\,dt$ (zero mean) [m/s]."""
        iw = jax.lax.complex(jnp.zeros_like(self.W), self.W)
        return jnp.sum(self.c * self._phasors(t) / iw)

    def displacement(self, t: ScalarLike) -> Array:
        """Complex displacement $\\iint a$ (zero mean) [m]."""
        return -jnp.sum(self.c * self._phasors(t) / (self.W**2).astype(complex))


def realise_lines(
    spectrum: MixedSpectrum,
    key,
    n_lines: int = 256,
    random_amplitudes: bool = True,
) -> MultiSine:
    """A random multi-sine realisation of `spectrum`, reproducible from `key`.

    For each band and each sense of polarisation, its ln-frequency support is
    cut into `n_lines` bins; each bin gets one line at a frequency drawn
    uniformly (in W) within it, with amplitude $\\sqrt{S(W_k)\\Delta W_k}$, so
    $E\\sum|c_k|^2 = \\int S\\,dW$ exactly (unbiased). With `random_amplitudes`
    the amplitudes are complex Gaussian (a Gaussian process: the sample variance
    fluctuates with relative sd $\\sqrt{\\sum|c|^4}/\\sum|c|^2$); without, only
    the phases are random (variance $\\sum S\\Delta W$ in every realisation).

    **Arguments:**

    - `spectrum`: a spectrum of named `bands`, a `MixedSpectrum`.
    - `key`: a `jax.random` key.
    - `n_lines`: lines per band and sense.
    - `random_amplitudes`: Gaussian amplitudes (default) or fixed ones.

    **Returns:** a `MultiSine`.
    """
    if (
        isinstance(n_lines, bool)
        or not isinstance(n_lines, int | np.integer)
        or n_lines < 1
    ):
        raise ValueError(f"`n_lines` must be an integer >= 1; got {n_lines!r}.")
    Ws, cs = [], []
    keys = jax.random.split(key, len(spectrum.bands))
    for k, band in zip(keys, spectrum.bands.values(), strict=True):
        edges = band._log_panels()
        lnw = jnp.linspace(edges[0], edges[-1], n_lines + 1)
        w_edges = jnp.exp(lnw)
        lo, width = w_edges[:-1], jnp.diff(w_edges)
        k_f, k_a = jax.random.split(k)
        u = jax.random.uniform(k_f, (2, n_lines), dtype=float)
        w = lo[None, :] + u * width[None, :]
        W = jnp.concatenate([w[0], -w[1]])
        dW = jnp.concatenate([width, width])
        amp = jnp.sqrt(band.psd(W) * dW)
        if random_amplitudes:
            z = jax.random.normal(k_a, (2, 2 * n_lines), dtype=float) / jnp.sqrt(2.0)
            xi = jax.lax.complex(z[0], z[1])
        else:
            phase = jax.random.uniform(k_a, (2 * n_lines,), dtype=float) * 2 * jnp.pi
            xi = jax.lax.complex(jnp.cos(phase), jnp.sin(phase))
        Ws.append(W)
        cs.append(amp.astype(complex) * xi)
    return MultiSine(jnp.concatenate(Ws), jnp.concatenate(cs))


def realise(
    spectrum: MixedSpectrum,
    key,
    times: Array,
    n_lines: int = 256,
    random_amplitudes: bool = True,
) -> Array:
    """Complex horizontal acceleration samples [m/s^2] of one realisation of
    `spectrum` at `times` [s] (see `realise_lines`); same key, same samples."""
    ms = realise_lines(spectrum, key, n_lines, random_amplitudes)
    return jax.vmap(ms.acceleration)(as_float("times", times))


__all__ = [
    "AbstractBand",
    "AbstractSpectrum",
    "LogNormalBand",
    "MixedSpectrum",
    "MultiSine",
    "TabulatedBand",
    "VelocityErrorSpectrum",
    "WaveBand",
    "band_integral",
    "default_ship_spectrum",
    "frequency_grid",
    "realise",
    "realise_lines",
]
