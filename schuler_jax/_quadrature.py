"""Gauss-Legendre quadrature, set up once for the whole library."""

import functools

import jax.numpy as jnp
import numpy as np


@functools.cache
def _nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def gauss_legendre(n: int, name: str = "n") -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the `n`-point Gauss-Legendre rule on [-1, 1]
    (exact for polynomials of degree 2n - 1), cached, as read-only float64
    numpy arrays (constants for jit).

    **Arguments:**

    - `n`: number of nodes, a Python int >= 1 (it sets array shapes, so it
        must be static).
    - `name`: the caller's name for `n`, for the error message.

    **Raises:** `ValueError` naming `name` unless `n` is an int >= 1.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(
            f"`{name}` (Gauss-Legendre nodes) must be an integer >= 1; got {n!r}."
        )
    return _nodes(int(n))


def panel_nodes(a, b, n: int):
    """Nodes and weights of the `n`-point Gauss-Legendre rule on each panel
    `[a[j], b[j]]`, both of shape `(panels, n)`, so that
    $\\sum_j\\sum_i w_{ji} f(x_{ji}) \\approx \\sum_j \\int_{a_j}^{b_j} f$:
    the motions' per-interval integrals, the closed form's panels, and (in
    $\\ln\\omega$, `log_nodes`) the spectra's bands."""
    x, wt = (jnp.asarray(v) for v in gauss_legendre(n))
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * x[None, :]
    return nodes, half[:, None] * wt[None, :]


def log_nodes(edges, n: int):
    """Angular frequencies w > 0 and weights (for dw) of the n-point
    Gauss-Legendre rule in ln w on each panel between consecutive `edges`
    (ln w): the spectra's band integrals, their Cauchy transforms and the
    response's pole-graded nodes.
    """
    u, q = panel_nodes(edges[:-1], edges[1:], n)
    w = jnp.exp(u)
    # dw = w d(ln w)
    return w.ravel(), (q * w).ravel()
