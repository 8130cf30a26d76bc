r"""Cauchy transforms of disturbance bands, to round-off, in a fixed cost.

The exact frequency objective (`horizon_mean_squares`, method "exact") needs,
for each band $b$ and each of the design's two poles $p$, the integral

$$F_b(p) = \int_{\mathrm{band}} \frac{S_b(W)}{W - p}\,dW, \qquad \Im p > 0,$$

over the band's finite support (its `_log_panels`, both senses). With
$S_b(W) = (1 + \alpha\,\mathrm{sign}\,W)\,h(|W|)$, $h = \tfrac12\sigma^2 p$:
$F_b(p) = (1 + \alpha)H(p) - (1 - \alpha)H(-p)$, $H(z) = \int_a^b h(w)/(w - z)\,dw$.

For $z$ near the support (a lightly damped resonance inside a band) the
integrand has a peak of width $\Im z$, which no fixed grid resolves. The
peak is removed by subtracting the band's analytic continuation at $z$
(singularity subtraction):

$$H(z) = \int_a^b \frac{h(w) - h(z)}{w - z}\,dw + h(z)\,\ln\frac{b - z}{a - z},$$

where the remainder is analytic in $w$ (a difference quotient of an analytic
$h$), so a short, fixed Gauss-Legendre rule in $\ln w$ on the band's panels
integrates it to round-off whatever $\Im z$ is, and the logarithm is exact.
Far from the support the plain rule is already exact to round-off: each panel
is given a region, $|\Im\ln z| < \delta_j$ and $\Re\ln z$ within $\delta_j$ of
the panel, $\delta_j$ its half-width in $\ln w$; outside it, the panel's
Gauss-Legendre error is below $(1 + \sqrt2)^{-2n}$ (Bernstein ellipse), and
inside it $h(z)$ stays of the order of the band's own values (the regions are
chosen so: $h$ grows off the real axis, like any Gaussian).

Analytic continuations: `LogNormalBand` is one entire function of $\ln z$;
`WaveBand` (JONSWAP) two, below and above the peak (its width switches from
0.07 to 0.09 at $\omega_p$, a panel edge), with panels graded towards the
peak where the peak factor grows fastest off the axis; `TabulatedBand` is
linear on each table interval, integrated in closed form near the pole and
by Gauss-Legendre elsewhere. Other bands have no continuation here:
`band_transform` returns `None` and the objective integrates them on
pole-graded nodes (method "quadrature").
"""

import jax
import jax.numpy as jnp

from .._quadrature import gauss_legendre
from ..carrier import LogNormalBand, TabulatedBand, WaveBand
from ..carrier._spectrum import _log_nodes

# Gauss-Legendre nodes per panel: outside a panel's region the rule's error is
# below (1 + sqrt 2)^(-2n) = 6e-13 of the integrand's scale for n = 16.
NODES = 16
# Log-normal bands: 8 equal panels in ln w over +-7 standard deviations (the
# support of `LogNormalBand._log_panels`); half-width 0.875 s, so the
# continuation grows at most by exp(0.875^2 / 2) = 1.5 in a panel's region.
_LOGNORMAL_PANELS = 8
# JONSWAP panels in x = w / w_p over [0.4, 1000] (the support of
# `WaveBand._log_panels`), graded towards the peak x = 1, an edge.
_WAVE_EDGES_LOW = (0.4, 0.55, 0.7, 0.8, 0.87, 0.92, 0.96, 1.0)
_WAVE_EDGES_HIGH = (
    *(1.0, 1.04, 1.08, 1.13, 1.19, 1.27, 1.37, 1.5, 1.7, 2.0, 2.5),
    *(3.3, 4.5, 6.5, 10.0, 16.0, 27.0, 48.0, 90.0, 180.0, 400.0, 1000.0),
)


def _gl_log(edges_ln, n):
    """Nodes w, weights (for dw) and per-panel (ln a, ln b) of n-point
    Gauss-Legendre in ln w."""
    w, q = _log_nodes(edges_ln, n)
    return w, q, edges_ln[:-1], edges_ln[1:]


def _near(z, ua, ub):
    """Whether complex `z` (shape (P,)) lies in any panel's region (module
    docstring): |Im ln z| < delta, Re ln z within delta of [ua, ub]."""
    zeta = jnp.log(z)
    x, y = zeta.real[:, None], zeta.imag[:, None]
    d = (ub - ua)[None, :] / 2
    inside = (jnp.abs(y) < d) & (x > ua[None, :] - d) & (x < ub[None, :] + d)
    return jnp.any(inside, axis=1)


class _Piece:
    """One analytic piece of a band: Gauss-Legendre nodes `w`, weights `q`,
    values `h` of $h$ at the nodes, the piece's support [a, b], its panels'
    ln-edges and the continuation `hc` (complex z -> complex h(z))."""

    def __init__(self, edges_ln, h, hc, n):
        self.w, self.q, self.ua, self.ub = _gl_log(edges_ln, n)
        self.h = h(self.w)
        self.a, self.b = jnp.exp(edges_ln[0]), jnp.exp(edges_ln[-1])
        self.hc = hc

    def transform(self, z):
        """$H(z)$ over this piece, z of shape (P,)."""
        r = 1.0 / (self.w[None, :] - z[:, None])
        A = r @ (self.q * self.h).astype(r.dtype)
        near = _near(z, self.ua, self.ub)
        # Evaluated only where used; elsewhere at a harmless point on the
        # support (finite values and gradients through the `where`; off the
        # axis a JONSWAP continuation can overflow).
        z_s = jnp.where(near, z, jnp.sqrt(self.a * self.b) + 0j)
        B = r @ self.q.astype(r.dtype)
        L = jnp.log((self.b - z_s) / (self.a - z_s))
        sub = self.hc(z_s) * (L - B)
        return A + jnp.where(near, sub, 0.0)


def _lognormal_pieces(band: LogNormalBand, n):
    w0 = 2 * jnp.pi / band.period
    s = band.width
    scale = 0.5 * band.rms**2 / (s * jnp.sqrt(2 * jnp.pi))
    edges = jnp.log(w0) + s * jnp.linspace(-7.0, 7.0, _LOGNORMAL_PANELS + 1)

    def h(w):
        return scale * jnp.exp(-0.5 * (jnp.log(w / w0) / s) ** 2) / w

    def hc(z):
        lz = jnp.log(z / w0) / s
        return scale * jnp.exp(-0.5 * lz**2) / z

    return [_Piece(edges, h, hc, n)]


def _wave_pieces(band: WaveBand, n):
    wp = 2 * jnp.pi / band.peak_period
    # The normalisation of `WaveBand.shape`, as it computes it.
    w_n, wt = _log_nodes(band._log_panels(), 64)
    norm = jnp.sum(wt * band._raw(w_n))
    scale = 0.5 * band.rms**2 / norm

    def make(sigma, edges_x):
        def raw(x):
            # `WaveBand._raw` with this piece's width, for real or complex x.
            peak = jnp.exp(-((x - 1) ** 2) / (2 * sigma**2))
            x4 = 1 / (x * x) ** 2
            return 5 * x4 / x * jnp.exp(-1.25 * x4 + peak * jnp.log(band.gamma)) / wp

        def h(w):
            return scale * raw(w / wp)

        def hc(z):
            return scale * raw(z / wp)

        edges = jnp.log(wp) + jnp.log(jnp.asarray(edges_x))
        return _Piece(edges, h, hc, n)

    return [make(0.07, _WAVE_EDGES_LOW), make(0.09, _WAVE_EDGES_HIGH)]


class _TabulatedPieces:
    """A `TabulatedBand`: linear in w on each table interval [a_j, b_j]:
    $\\int_j h/(w - z) = m_j(b_j - a_j) + h_j(z)\\ln((b_j - z)/(a_j - z))$ near
    the pole (within two interval widths), n-point Gauss-Legendre in w
    elsewhere (where the closed form would cancel)."""

    def __init__(self, band: TabulatedBand, n):
        om, g = band.omega, band.density * 0.5
        self.a, self.b = om[:-1], om[1:]
        self.ha, self.slope = g[:-1], (g[1:] - g[:-1]) / (om[1:] - om[:-1])
        x, wt = (jnp.asarray(v) for v in gauss_legendre(n))
        half, mid = (self.b - self.a) / 2, (self.b + self.a) / 2
        self.w = mid[:, None] + half[:, None] * x[None, :]
        self.q = half[:, None] * wt[None, :]
        self.h = jnp.interp(self.w, om, g)

    def transform(self, z):
        zz = z[:, None, None]
        gl = jnp.sum((self.q * self.h)[None] / (self.w[None] - zz), axis=-1)
        zc = z[:, None]
        a, b = self.a[None], self.b[None]
        width = b - a
        near = jnp.abs(zc - (a + b) / 2) < 2 * width
        z_s = jnp.where(near, zc, b + width + 0j)
        hz = self.ha[None] + self.slope[None] * (z_s - a)
        closed = self.slope[None] * width + hz * jnp.log((b - z_s) / (a - z_s))
        return jnp.sum(jnp.where(near, closed, gl), axis=1)


def band_transform(band, n: int = NODES):
    """The Cauchy transform of a band, $z \\mapsto F_b(z) = \\int S_b(W)/(W -
    z)\\,dW$ for complex `z` with $\\Im z > 0$ (module docstring), as a function
    of an array of shape (P,); `None` for a band without a continuation here."""
    if isinstance(band, LogNormalBand):
        pieces = _lognormal_pieces(band, n)
    elif isinstance(band, WaveBand):
        pieces = _wave_pieces(band, n)
    elif isinstance(band, TabulatedBand):
        pieces = [_TabulatedPieces(band, n)]
    else:
        return None
    alpha = band.asymmetry

    def F(z):
        # Real nodes against complex poles: mixed arithmetic is intended.
        with jax.numpy_dtype_promotion("standard"):
            z = jnp.asarray(z, dtype=jnp.complex128)
            zz = jnp.concatenate([z, -z])
            H = sum(p.transform(zz) for p in pieces)
            P = z.shape[0]
            return (1 + alpha) * H[:P] - (1 - alpha) * H[P:]

    return F


__all__ = ["NODES", "band_transform"]
