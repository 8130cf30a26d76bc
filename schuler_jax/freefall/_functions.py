"""Entire functions of $x = \\omega t$ in which the closed forms of Bucerius (1950)
are written without cancellation.

Every real fall has $\\omega t \\ll 1$, where the closed forms (18)-(20) are
differences of large, nearly equal terms ($\\bar g/\\omega^2$ times
$1 - \\cos\\omega t - \\dots$). Written as the flat-Earth parabola plus
$(\\omega t)^n$ times one of these functions, no component loses digits. Each
function is computed by its Taylor series for $|x| < 1$ (10 terms: the
truncation at $|x| = 1$ is below 3e-21, relative) and by its closed form
otherwise (which loses at most a factor ~10 to cancellation for $|x| \\ge 1$).
"""

import math

import jax.numpy as jnp

_SWITCH = 1.0
_NTERMS = 10


def _coeffs(term) -> tuple[float, ...]:
    return tuple(term(j) for j in range(_NTERMS))


# F(x) = (1 - cos x - x sin x + x^2/2)/x^4 = 1/8 - x^2/144 + ...; and
# G(x) = (x sin x - (1 - cos x))/x^2 = 1/2 - x^2 F(x).
_F_C = _coeffs(lambda j: (-1) ** j * (2 * j + 3) / math.factorial(2 * j + 4))
# H(x) = (sin x - x cos x)/x^3 = 1/3 - x^2/30 + ...
_H_C = _coeffs(lambda j: (-1) ** j * (2 * j + 2) / math.factorial(2 * j + 3))
# P2(x) = (cos x - 1 + x^2/2)/x^4 = 1/24 - ...; and P(x) = (1 - cos x)/x^2
# = 1/2 - x^2 P2(x).
_P2_C = _coeffs(lambda j: (-1) ** j / math.factorial(2 * j + 4))
# Q(x) = (x - sin x)/x^3 = 1/6 - x^2/120 + ...
_Q_C = _coeffs(lambda j: (-1) ** j / math.factorial(2 * j + 3))


def _even_series(x2, coeffs):
    acc = coeffs[-1] * jnp.ones_like(x2)
    for c in reversed(coeffs[:-1]):
        acc = acc * x2 + c
    return acc


def one_minus_cos(x):
    """$1 - \\cos x = 2\\sin^2(x/2)$, without cancellation for small $x$."""
    return 2 * jnp.sin(x / 2) ** 2


def exact_functions(x):
    """F, G, H of $x = \\omega t$ (see above) for the exact solution (18), (20):
    series for $|x| < 1$, closed form otherwise, both branches NaN-free.
    """
    small = jnp.abs(x) < _SWITCH
    xs = jnp.where(small, x, 0.0)
    xb = jnp.where(small, _SWITCH, x)
    sin, cos = jnp.sin(xb), jnp.cos(xb)
    g_closed = (xb * sin - one_minus_cos(xb)) / xb**2
    f = jnp.where(small, _even_series(xs**2, _F_C), (0.5 - g_closed) / xb**2)
    h = jnp.where(small, _even_series(xs**2, _H_C), (sin - xb * cos) / xb**3)
    return f, 0.5 - x**2 * f, h


def coriolis_functions(x):
    """P2, P, Q of $x = 2\\omega t$ (see above) for the Coriolis-only solution,
    as `exact_functions`.
    """
    small = jnp.abs(x) < _SWITCH
    xs = jnp.where(small, x, 0.0)
    xb = jnp.where(small, _SWITCH, x)
    p_closed = one_minus_cos(xb) / xb**2
    p2 = jnp.where(small, _even_series(xs**2, _P2_C), (0.5 - p_closed) / xb**2)
    q = jnp.where(small, _even_series(xs**2, _Q_C), (xb - jnp.sin(xb)) / xb**3)
    return p2, 0.5 - x**2 * p2, q
