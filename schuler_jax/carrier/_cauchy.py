r"""Cauchy transforms of disturbance bands, to round-off, in a fixed cost: the
numerical method behind `MixedSpectrum.cauchy_transforms` (each band declares
what its transform integrates in `_spectrum.py`; this module integrates it).

The response's exact band mean squares (`schuler_jax.gyro`,
`horizon_mean_squares`, method "exact") need, for each band $b$ and each of
the design's two poles $p$, the integral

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
the panel, $\delta_j$ twice its half-width in $\ln w$; outside it, the panel's
Gauss-Legendre error is below $(2 + \sqrt5)^{-2n}$ (Bernstein ellipse), and
inside it $h(z)$ stays of the order of the band's own values (the regions are
chosen so: $h$ grows off the real axis, like any Gaussian).

Each band declares what its transform integrates (`AbstractBand.cauchy_parts`,
a `CauchyParts`): the analytic pieces of its density (`AnalyticPiece`:
`LogNormalBand` one, `WaveBand` two, below and above the peak), or a table
linear on each interval (`LinearTable`: `TabulatedBand`), integrated in
closed form near the pole and by Gauss-Legendre elsewhere. `cauchy_transforms`
evaluates the transforms of all the analytic bands of a spectrum at once:
every piece's nodes against every pole in one matrix product (one product,
not one per band, keeps the objectives' compilation short).
"""

from collections.abc import Callable, Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._custom_types import Array
from .._quadrature import log_nodes, panel_nodes

# Gauss-Legendre nodes per panel: outside a panel's region the rule's error is
# below (2 + sqrt 5)^(-2n) = 1e-10 of the integrand's scale for n = 8. Measured
# over 48 designs (the test grid and random ones, the default ship spectrum),
# n = 8 and n = 10 both agree with n = 16 to 7e-11 relative; n = 6 gives 3e-9.
NODES = 8
# A panel's region reaches REGION half-widths from it (in ln z).
REGION = 2.0


class AnalyticPiece(NamedTuple):
    """One analytic piece of a band: its panels' edges in ln(w [rad/s]) and
    the half density $h$ there, $S(W) = (1 + \\alpha\\,\\mathrm{sign}W)h(|W|)$
    [(m/s^2)^2/(rad/s)], a function of real or complex w [rad/s] (its
    analytic continuation)."""

    edges_ln: Array
    h: Callable[[Array], Array]


class LinearTable(NamedTuple):
    """A one-sided density `density` [(m/s^2)^2/(rad/s)] at increasing
    `omega` [rad/s], linear in w on each interval, zero outside."""

    omega: Array
    density: Array


class CauchyParts(NamedTuple):
    """What a band's Cauchy transform integrates (`AbstractBand.cauchy_parts`):
    the analytic `pieces` of its density, and/or a `table` linear on each
    interval; the band's transform is the sum of both parts."""

    pieces: tuple[AnalyticPiece, ...] = ()
    table: LinearTable | None = None


class _Tabulated:
    """A `LinearTable`: $\\int_j h/(w - z) = m_j(b_j - a_j) + h_j(z)\\ln((b_j -
    z)/(a_j - z))$ on each interval $[a_j, b_j]$ near the pole (within two
    interval widths), `max(n, 12)`-point Gauss-Legendre in w elsewhere (where
    the closed form would cancel)."""

    def __init__(self, table: LinearTable, n):
        om, g = table.omega, table.density * 0.5
        self.a, self.b = om[:-1], om[1:]
        self.ha, self.slope = g[:-1], (g[1:] - g[:-1]) / (om[1:] - om[:-1])
        self.w, self.q = panel_nodes(self.a, self.b, max(n, 12))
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


def cauchy_transforms(bands: Mapping, z, n: int = NODES) -> dict[str, Array]:
    """The Cauchy transforms $F_b(z) = \\int S_b(W)/(W - z)\\,dW$ of the
    analytic bands (`AbstractBand.analytic`) among `bands` (name -> band), at
    complex `z` of shape (P,), $\\Im z > 0$ (module docstring).

    All pieces' Gauss-Legendre nodes are evaluated against all poles at once
    (one kernel array of shape (2P, nodes), in real arithmetic, and small
    matrix products per band and per piece); the bands' own values once per
    call, not per pole.

    **Returns:** dict band name -> $F_b(z)$ of shape (P,), complex128
    [(m/s^2)^2/(rad/s)]; a band that is not analytic is left out.
    """
    names, pieces, tabulated = [], [], {}
    for name, band in bands.items():
        if not band.analytic:
            continue
        parts = band.cauchy_parts()
        if parts.table is not None:
            tabulated[name] = (_Tabulated(parts.table, n), band.asymmetry)
        if parts.pieces:
            names.append(name)
            pieces += [(len(names) - 1, p) for p in parts.pieces]
    # Per piece: nodes, weights for dw, panel edges; stacked over all pieces.
    ws, qs, hs, piece_of, ua, ub, pan_piece = [], [], [], [], [], [], []
    for j, (_, p) in enumerate(pieces):
        e = p.edges_ln
        w, q = log_nodes(e, n)
        ws.append(w)
        qs.append(q)
        hs.append(p.h(w))
        piece_of += [j] * w.shape[0]
        ua.append(e[:-1])
        ub.append(e[1:])
        pan_piece += [j] * (e.shape[0] - 1)
    nb, npc = len(names), len(pieces)
    if npc:
        w, qh, q = (
            jnp.concatenate(v)
            for v in (ws, [a * b for a, b in zip(qs, hs, strict=True)], qs)
        )
        # The weight matrix of `_cauchy_sums`: per piece, a column of qh and
        # one of q, each zero off the piece's nodes.
        on = jnp.asarray(piece_of)[:, None] == jnp.arange(npc)[None, :]
        Q = jnp.concatenate(
            [jnp.where(on, qh[:, None], 0.0), jnp.where(on, q[:, None], 0.0)], axis=1
        )
        ua, ub = jnp.concatenate(ua), jnp.concatenate(ub)
        pan_1h = jnp.asarray(pan_piece)[:, None] == jnp.arange(npc)[None, :]
        a = jnp.stack([jnp.exp(p.edges_ln[0]) for _, p in pieces])
        b = jnp.stack([jnp.exp(p.edges_ln[-1]) for _, p in pieces])
        band_pc = [bi for bi, _ in pieces]
        alpha = jnp.stack([bands[k].asymmetry for k in names])
    # Real nodes against complex poles: mixed arithmetic is intended.
    with jax.numpy_dtype_promotion("standard"):
        z = jnp.asarray(z, dtype=jnp.complex128)
        P = z.shape[0]
        zz = jnp.concatenate([z, -z])
        out = {}
        if npc:
            H = _merged(zz, w, Q, ua, ub, pan_1h, a, b, band_pc, pieces, nb)
            al = alpha[None, :]
            Fz = (1 + al) * H[:P] - (1 - al) * H[P:]
            out = {k: Fz[:, i] for i, k in enumerate(names)}
        for k, (t, al) in tabulated.items():
            Ht = t.transform(zz)
            Ft = (1 + al) * Ht[:P] - (1 - al) * Ht[P:]
            out[k] = out[k] + Ft if k in out else Ft
        return out


@jax.custom_jvp
def _cauchy_sums(x, y, w, Q):
    """$S_k = \\sum_n Q_{nk}/(w_n - z)$ at $z = x + iy$ (shape (Z,)), for the
    weight columns of `Q` (nodes, K): complex, of shape (Z, K).

    One matrix product of the reciprocals against the weights (the nodes of
    all pieces at once; a piece's columns are zero off its nodes). Its
    derivative in $z$, $\\sum_n Q_{nk}/(w_n - z)^2$, is summed in the same
    product as the value (`_cauchy_sums_jvp`), so reverse mode keeps only
    these (Z, K) sums for its backward pass, not the (Z, nodes) reciprocals:
    a gradient then costs about twice its value, not five times."""
    return _sums(x, y, w, Q, False)[0]


def _sums(x, y, w, Q, derivative):
    x, y = x[:, None], y[:, None]
    dx = w[None, :] - x
    inv = 1 / (dx * dx + y * y)
    # 1/(w - z) = (dx + i y) / (dx^2 + y^2); its square, (dx + i y)^2 inv^2.
    rr, ri = dx * inv, y * inv
    parts = [rr, ri]
    if derivative:
        parts += [rr * rr - ri * ri, 2 * rr * ri]
    Z = x.shape[0]
    S = jnp.concatenate(parts, axis=0) @ Q
    return tuple(
        jax.lax.complex(
            S[2 * k * Z : (2 * k + 1) * Z], S[(2 * k + 1) * Z : (2 * k + 2) * Z]
        )
        for k in range(len(parts) // 2)
    )


def _is_zero(t):
    return isinstance(t, jax.custom_derivatives.SymbolicZero)


def _cauchy_sums_jvp(primals, tangents):
    x, y, w, Q = primals
    tx, ty, tw, tQ = tangents
    S, dS = _sums(x, y, w, Q, True)
    tS = jnp.zeros(S.shape, dtype=S.dtype)
    if not (_is_zero(tx) and _is_zero(ty)):
        # dz = dx + i dy; d/dz 1/(w - z) = 1/(w - z)^2.
        tz = jax.lax.complex(
            jnp.zeros_like(x) if _is_zero(tx) else tx,
            jnp.zeros_like(y) if _is_zero(ty) else ty,
        )
        tS = tS + dS * tz[:, None]
    if not (_is_zero(tw) and _is_zero(tQ)):
        # A traced spectrum's nodes and weights: plain autodiff of the sums.
        def f(w, Q):
            return _sums(x, y, w, Q, False)[0]

        ts = tuple(
            jnp.zeros_like(p) if _is_zero(t) else t for p, t in ((w, tw), (Q, tQ))
        )
        tS = tS + jax.jvp(f, (w, Q), ts)[1]
    return S, tS


_cauchy_sums.defjvp(_cauchy_sums_jvp, symbolic_zeros=True)


def _merged(zz, w, Q, ua, ub, pan_1h, a, b, band_pc, pieces, nb):
    """$H_b(z)$ for all bands at all `zz` (shape (2P,)): the plain rule, plus
    the subtraction on the pieces whose region holds z."""
    zeta = jnp.log(zz)
    zr, zi = zeta.real[:, None], zeta.imag[:, None]
    d = REGION * (ub - ua)[None, :] / 2
    inside = (jnp.abs(zi) < d) & (zr > ua[None, :] - d) & (zr < ub[None, :] + d)
    near = jnp.any(inside[:, :, None] & pan_1h[None], axis=1)
    # Evaluated only where used; elsewhere at a harmless point on the support
    # (finite values and gradients through the `where`; off the axis a
    # JONSWAP continuation can overflow).
    z_s = jnp.where(near, zz[:, None], jnp.sqrt(a * b)[None, :] + 0j)
    L = jnp.log((b[None, :] - z_s) / (a[None, :] - z_s))
    # Columns: the rule's sums A_j = sum qh/(w - z), B_j = sum q/(w - z).
    S = _cauchy_sums(zz.real, zz.imag, w, Q)
    A, B = S[:, : len(pieces)], S[:, len(pieces) :]
    H = [jnp.zeros(zz.shape, dtype=jnp.complex128) for _ in range(nb)]
    for j, (_, p) in enumerate(pieces):
        sub = p.h(z_s[:, j]) * (L[:, j] - B[:, j])
        H[band_pc[j]] = H[band_pc[j]] + A[:, j] + jnp.where(near[:, j], sub, 0.0)
    return jnp.stack(H, axis=1)


__all__ = [
    "NODES",
    "AnalyticPiece",
    "CauchyParts",
    "LinearTable",
    "cauchy_transforms",
]
