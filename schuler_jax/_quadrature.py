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


def log_nodes(edges, n: int):
    """Angular frequencies w > 0 and weights (for dw) of the n-point
    Gauss-Legendre rule in ln w on each panel between consecutive `edges`
    (ln w): the spectra's band integrals and the objectives' band transforms.
    """
    x, wt = (jnp.asarray(a) for a in gauss_legendre(n))
    a, b = edges[:-1], edges[1:]
    half = 0.5 * (b - a)
    u = (0.5 * (a + b))[:, None] + half[:, None] * x[None, :]
    w = jnp.exp(u)
    # dw = w d(ln w)
    return w.ravel(), (half[:, None] * wt[None, :] * w).ravel()
