r"""Seeded, smooth realisations of random horizontal noise as multi-sines,
written once for the inputs that need them (`VelocityMeasurementError`,
`GyroDrift`).

A complex, isotropic noise $x(t) = \sum_k c_k e^{iW_kt}$ (East + i North, or
the two axes of whatever frame the input declares) with $n$ lines of equal
modulus $\sqrt{E|x|^2/n}$ and independent uniform phases: every realisation
has mean square exactly $E|x|^2$, and the expected autocorrelation is the
characteristic function of the frequencies' distribution, i.e. the complex
two-sided spectrum $S(W)$ ($E|x|^2 = \int S\,dW$) when the frequencies are
stratified draws from $S/E|x|^2$. Smooth in time, so every solver integrates
it (`FastGyro` differentiates its forcing in time).
"""

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._validate import as_float, check, positive


def line_fields(W, c, unit: str) -> tuple[Array, Array]:
    r"""The checked fields of a sum of lines $\sum_k c_k e^{iW_k t}$: `W`
    [rad/s] finite, 1-D; `c` [`unit`] finite complex of the same length,
    stored as real pairs (..., 2) (the modules travel inside the vector field
    that diffrax integrates, which warns on complex leaves)."""
    W = jnp.atleast_1d(as_float("W", W))
    c = jnp.atleast_1d(jnp.asarray(c, dtype=jnp.complex128))
    if W.ndim != 1 or W.shape != c.shape:
        raise ValueError(
            f"`W` and `c` must be 1-D of equal length (one entry per line); got "
            f"shapes {W.shape} and {c.shape}."
        )
    W = check("W", W, jnp.all(jnp.isfinite(W)), "real [rad/s]")
    c = jnp.stack([c.real, c.imag], axis=-1)
    return W, check("c", c, jnp.all(jnp.isfinite(c)), f"complex [{unit}]")


def _lines(u, rms, key_phase, n: int):
    """Lines at the frequencies `u` (already drawn) with modulus rms/sqrt(n)
    and random phases."""
    phase = 2 * jnp.pi * jax.random.uniform(key_phase, (n,))
    amp = rms / math.sqrt(n)
    return jax.lax.complex(amp * jnp.cos(phase), amp * jnp.sin(phase))


def _count(n_lines) -> int:
    n = int(n_lines)
    if n < 1:
        raise ValueError(f"`n_lines` must be >= 1, got {n_lines!r}.")
    return n


def gauss_markov_lines(
    rms, correlation_time, key, *, n_lines: int = 64, max_frequency=None
) -> tuple[Float[Array, " n"], Complex[Array, " n"]]:
    r"""Lines `(W, c)` of first-order Gauss-Markov noise: $E|x|^2$ = `rms`$^2$,
    autocorrelation $\mathrm{rms}^2e^{-|\tau|/T}$, spectrum
    $\mathrm{rms}^2T/(\pi(1 + W^2T^2))$; the `n_lines` frequencies are
    stratified draws from that (Cauchy) distribution, cut at `max_frequency`
    (default $20/T$) [rad/s]."""
    T = positive("correlation_time", correlation_time, "s")
    w_max = 20.0 / T if max_frequency is None else max_frequency
    w_max = positive("max_frequency", w_max, "rad/s")
    n = _count(n_lines)
    k_f, k_p = jax.random.split(key)
    lo = 0.5 - jnp.arctan(w_max * T) / jnp.pi
    hi = 1.0 - lo
    u = (
        lo
        + (hi - lo) * (jnp.arange(n, dtype=float) + jax.random.uniform(k_f, (n,))) / n
    )
    W = jnp.tan(jnp.pi * (u - 0.5)) / T
    return W, _lines(u, rms, k_p, n)


def white_lines(
    rms, max_frequency, key, *, n_lines: int = 64
) -> tuple[Float[Array, " n"], Complex[Array, " n"]]:
    r"""Lines `(W, c)` of band-limited white noise: a flat spectrum
    $S = \mathrm{rms}^2/(2W_{max})$ on $|W| \le W_{max}$ = `max_frequency`
    [rad/s], $E|x|^2$ = `rms`$^2$; the frequencies stratified uniform draws."""
    w_max = positive("max_frequency", max_frequency, "rad/s")
    n = _count(n_lines)
    k_f, k_p = jax.random.split(key)
    u = (jnp.arange(n, dtype=float) + jax.random.uniform(k_f, (n,))) / n
    W = w_max * (2.0 * u - 1.0)
    return W, _lines(u, rms, k_p, n)


__all__ = ["gauss_markov_lines", "white_lines"]
