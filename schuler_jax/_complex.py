"""Complex arithmetic for the damped modes, exact where the imaginary parts vanish.

With damping and erection the roots of the characteristic equation of (17)
are complex; without them they are real, and every number of the undamped
model must stay what it was, bit for bit. XLA's complex division
$(a + ib)/(p + iq) = [(ap + bq) + i(bp - aq)]/(p^2 + q^2)$ does not reduce to
$a/p$ in floating point when $b = q = 0$, and $e^{i\\omega t}$ with complex
$\\omega$ must reduce to $\\cos\\omega t + i\\sin\\omega t$. The helpers here are
written so that with zero imaginary parts they perform exactly the real
operations of the undamped formulas, and stay smooth (and correctly
differentiable) there: a derivative with respect to the damping at zero
damping is the true one.
"""

import jax
import jax.numpy as jnp


def cdiv(a, b):
    """$a/b$ for complex `a`, `b` by Smith's algorithm (scaled by the larger
    part of `b`): with $\\Im b = 0$ it is exactly $(\\Re a/\\Re b) +
    i(\\Im a/\\Re b)$. `b` must not be zero."""
    a = jnp.asarray(a, dtype=jnp.complex128)
    b = jnp.asarray(b, dtype=jnp.complex128)
    ar, ai, br, bi = a.real, a.imag, b.real, b.imag
    use_r = jnp.abs(bi) <= jnp.abs(br)
    # Branch 1 (|Re b| >= |Im b|): r = Im b / Re b.
    br_s = jnp.where(use_r, br, 1.0)
    r1 = jnp.where(use_r, bi, 0.0) / br_s
    den1 = br_s + bi * r1
    re1 = (ar + ai * r1) / den1
    im1 = (ai - ar * r1) / den1
    # Branch 2 (|Im b| > |Re b|): r = Re b / Im b.
    bi_s = jnp.where(use_r, 1.0, bi)
    r2 = jnp.where(use_r, 0.0, br) / bi_s
    den2 = bi_s + br * r2
    re2 = (ar * r2 + ai) / den2
    im2 = (ai * r2 - ar) / den2
    return jax.lax.complex(jnp.where(use_r, re1, re2), jnp.where(use_r, im1, im2))


def csqrt(z):
    """The principal square root of complex `z` ($\\Re \\ge 0$; the sign of
    $\\Im$ that of $\\Im z$, $+$ for $\\Im z = \\pm 0$): exactly $\\sqrt{\\Re z}$
    for $\\Im z = 0 \\le \\Re z$, with finite derivatives there (the usual half-angle
    formula has $\\sqrt{0}$ in its imaginary part)."""
    z = jnp.asarray(z, dtype=jnp.complex128)
    x, y = z.real, z.imag
    on_axis = y == 0
    zero = (x == 0) & on_axis
    pos = x >= 0
    mod = jnp.sqrt(x * x + jnp.where(on_axis, 0.0, y * y))
    t_pos = jnp.sqrt(jnp.where(pos & ~zero, (mod + x) / 2, 1.0))
    t_neg = jnp.sqrt(jnp.where(pos, 1.0, (mod - x) / 2))
    # x >= 0: Re = t, Im = y/(2t). x < 0: Im = +-t, Re = |y|/(2t). On the
    # real axis Re = sqrt(x) exactly (the derivative in y is 0 there anyway).
    re_pos = jnp.where(on_axis, jnp.sqrt(jnp.where(x >= 0, x, 1.0)), t_pos)
    im_pos = y / (2 * t_pos)
    im_neg = jnp.where(y >= 0, t_neg, -t_neg)
    re_neg = jnp.abs(y) / (2 * t_neg)
    re = jnp.where(zero, 0.0, jnp.where(pos, re_pos, re_neg))
    im = jnp.where(zero, 0.0, jnp.where(pos, im_pos, im_neg))
    return jax.lax.complex(re, im)


def cscale(z, f):
    """Complex `z` times real `f`, part by part (exact: no complex product
    with a zero imaginary part)."""
    z = jnp.asarray(z, dtype=jnp.complex128)
    return jax.lax.complex(z.real * f, z.imag * f)


def cexpi(w, t):
    """$e^{i w t}$ for complex `w` [rad/s] and real `t` [s]:
    $(\\cos \\Re w\\,t + i \\sin \\Re w\\,t)\\,e^{-\\Im w\\,t}$; for real `w` exactly
    the cosine and sine."""
    w = jnp.asarray(w, dtype=jnp.complex128)
    ph = w.real * t
    decay = jnp.exp(-w.imag * t)
    return jax.lax.complex(jnp.cos(ph) * decay, jnp.sin(ph) * decay)


def cmul_real_parts(a, b):
    """$a b$ for complex `a`, `b`: $(\\Re a\\Re b - \\Im a\\Im b) + i(\\Re a\\Im b +
    \\Im a\\Re b)$, written out so that with zero imaginary parts the real part
    is exactly $\\Re a\\,\\Re b$."""
    a = jnp.asarray(a, dtype=jnp.complex128)
    b = jnp.asarray(b, dtype=jnp.complex128)
    return jax.lax.complex(
        a.real * b.real - a.imag * b.imag, a.real * b.imag + a.imag * b.real
    )


__all__ = ["cdiv", "cexpi", "cmul_real_parts", "cscale", "csqrt"]
