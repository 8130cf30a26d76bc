r"""The torques of real gyro verticals beyond Magnus (1966): damping, erection
and velocity correction (physics.md, section 1b), written once for the
nonlinear model (8) and linearised for (17).

Each is a torque $M$ about A perpendicular to $e$, so that $H\cdot e = H_0$
stays exact: $\frac{d}{dt}(H\cdot e) = \dot H\cdot e + H\cdot\dot e =
(e\times F + M)\cdot e + H\cdot(H\times e)/A = M\cdot e = 0$. In the
$(e, H)$ form of (8) it enters as $\dot H = e\times F + M$; in the
$(e, \dot e)$ form as $+M\times e$ on the right of (8) (since
$e\times(M\times e) = M$ for $M\perp e$), which leaves the constraint
multiplier $k = A|\dot e|^2 + F\cdot e$ as it is. With $P = I - ee^T$:

- **damping** against the float's angular velocity relative to the
  non-twisting level frame: $M_D = -c\,P[(e\times\dot e) - (n\times\dot n)]$,
  $\dot n = (v - (v\cdot n)n)/|R|$;
- **erection** towards the apparent vertical $n_a = f/|f|$, the direction of
  the specific force $f = \dot v + g(|R|)\,n$ (what a level on the float
  senses): $M_E = -\kappa\,\sigma\,P(e - n_a) = \kappa\,\sigma\,Pn_a$, with the
  saturation $\sigma = \min(1, \delta_0/|P(e - n_a)|)$, so
  $|M_E| = \kappa\min(|P(e - n_a)|, \delta_0)$ ($|P(e - n_a)| = \sin$ of the
  angle between $e$ and $n_a$, the level's reading; physics.md writes the
  chord $|e - n_a|$, equal to third order);
- **velocity correction** from a measured velocity $v_c = s(v + \delta v)$:
  $M_C = H_0 P\dot n_c$, $\dot n_c = (v_c - (v_c\cdot n)n)/|R|$.

**Linearisation** (physics.md 1b), with $e = n + \delta$, $d$ the complex
horizontal deviation in the transported frame and $i\,\cdot = n\times$: a
horizontal torque $M$ enters the horizontal part of (8) as $M\times n = -iM$.
$e\times\dot e - n\times\dot n = n\times\dot\delta + \delta\times\dot n +
O(\delta^2)$, whose horizontal part is $i\dot d$ ($\delta\times\dot n$ is
vertical and $P$ removes it to first order): $M_D \to -ic\dot d$, i.e.
$-c\dot d$ on the right of (17). For the erection, $Pn_a = u_h - (n\cdot n_a)\,
\delta + O(\delta^2)$ with $u_h$ the horizontal part of $n_a$, so
$M_E\times n \to i\kappa\sigma[(n\cdot n_a)d - u_h]$; to first order in the
apparent vertical's tilt, $n\cdot n_a = 1$ and $u_h = \dot v_h/g$:
$+i\kappa\sigma(d - \dot v/g)$ on the right, $-i\kappa d$ on the left and
$-i\kappa\dot v/g$ on the right of (17). $M_C \to -i s(H_0/R)(v + \delta v)$:
the velocity term $i(H_0/R)v$ of (17) becomes $i(1 - s)(H_0/R)v$, and the
measurement error adds $-is(H_0/R)\delta v$. Saturation keeps the same
direction in both models, with $|d - \dot v/g|$ for the linear tilt.

`VelocityMeasurementError` is the measurement error $\delta v$ of the corrector's velocity:
a constant bias and a seeded, smooth random noise in geographic axes.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from .._custom_types import ScalarLike, Vector3
from .._validate import as_float, check, positive
from ._design import GyroPendulum


class VelocityMeasurementError(eqx.Module):
    r"""The error of the velocity that the corrector measures (physics.md 1b):
    the corrector torque is computed from $v_c = s\,(v + \delta v)$, with $s$
    the design's `velocity_correction` and

    $$\delta v(t) = b + \sum_k c_k e^{iW_kt}\quad\text{(East + i North) [m/s]},$$

    a constant bias $b$ (a log's or GNSS receiver's offset) and a smooth
    multi-sine noise (build a seeded one with `VelocityMeasurementError.gauss_markov`).
    Smooth in time, so every solver (diffrax's, and `FastGyro`, which
    differentiates the forcing in time) integrates it exactly. Time domain
    only: `simulate_linear`, `linear_closed_form`, `simulate_nonlinear`,
    `compare_models` take it as `measurement_error=`; in the frequency domain
    `TransferFunction.measurement` is the response per unit error.

    **Arguments:**

    - `bias`: $b$, East + i North [m/s] (complex, or real for East only).
    - `W`: the noise lines' signed angular frequencies [rad/s], shape `(n,)`.
    - `c`: their complex amplitudes [m/s], shape `(n,)`.

    (Stored as real East/North pairs: `bias` shape `(2,)`, `c` `(n, 2)`.)
    """

    bias: Float[Array, " 2"]
    W: Float[Array, " lines"]
    c: Float[Array, "lines 2"]

    def __init__(self, bias: complex = 0.0, W=(), c=()):
        b = jnp.asarray(bias, dtype=jnp.complex128)
        if b.shape != ():
            raise ValueError(f"`bias` must be a complex scalar, got shape {b.shape}.")
        # Stored as real pairs (East, North): the module travels inside the
        # vector field that diffrax integrates, which warns on complex leaves.
        b = jnp.stack([b.real, b.imag])
        self.bias = check("bias", b, jnp.all(jnp.isfinite(b)), "complex [m/s]")
        W = jnp.atleast_1d(as_float("W", W))
        c = jnp.atleast_1d(jnp.asarray(c, dtype=jnp.complex128))
        if W.ndim != 1 or W.shape != c.shape:
            raise ValueError(
                f"`W` and `c` must be 1-D of equal length (one entry per line); got "
                f"shapes {W.shape} and {c.shape}."
            )
        self.W = check("W", W, jnp.all(jnp.isfinite(W)), "real [rad/s]")
        c = jnp.stack([c.real, c.imag], axis=-1)
        self.c = check("c", c, jnp.all(jnp.isfinite(c)), "complex [m/s]")

    @classmethod
    def gauss_markov(
        cls,
        rms: ScalarLike,
        correlation_time: ScalarLike,
        key,
        *,
        bias: complex = 0.0,
        n_lines: int = 64,
        max_frequency: ScalarLike | None = None,
    ) -> "VelocityMeasurementError":
        r"""A seeded realisation of first-order Gauss-Markov noise: isotropic,
        $E|\delta v|^2 = $ `rms`$^2$ and autocorrelation
        $\mathrm{rms}^2 e^{-|\tau|/T}$ (two-sided spectrum
        $\mathrm{rms}^2 T/(\pi(1 + W^2T^2))$).

        Random-frequency multi-sine: the `n_lines` frequencies are stratified
        draws from that (Cauchy) spectrum, cut at `max_frequency` (default
        $20/T$), each line of modulus rms$/\sqrt{n}$ and random phase, so
        every realisation has mean square exactly rms$^2$ and the expected
        autocorrelation is the spectrum's (truncated) characteristic function.

        **Arguments:**

        - `rms`: $\sqrt{E|\delta v|^2}$ [m/s], >= 0.
        - `correlation_time`: $T$ [s], > 0.
        - `key`: a `jax.random` key (the seed).
        - `bias`: the constant part, East + i North [m/s].
        - `n_lines`: number of lines (static).
        - `max_frequency`: the cut [rad/s] (default $20/T$).
        """
        T = positive("correlation_time", correlation_time, "s")
        rms = as_float("rms", rms)
        rms = check("rms", rms, jnp.isfinite(rms) & (rms >= 0), ">= 0 m/s")
        w_max = 20.0 / T if max_frequency is None else max_frequency
        w_max = positive("max_frequency", w_max, "rad/s")
        n = int(n_lines)
        if n < 1:
            raise ValueError(f"`n_lines` must be >= 1, got {n_lines!r}.")
        k_f, k_p = jax.random.split(key)
        lo = 0.5 - jnp.arctan(w_max * T) / jnp.pi
        hi = 1.0 - lo
        u = (
            lo
            + (hi - lo)
            * (jnp.arange(n, dtype=float) + jax.random.uniform(k_f, (n,)))
            / n
        )
        W = jnp.tan(jnp.pi * (u - 0.5)) / T
        phase = 2 * jnp.pi * jax.random.uniform(k_p, (n,))
        amp = rms / math.sqrt(n)
        c = jax.lax.complex(amp * jnp.cos(phase), amp * jnp.sin(phase))
        return cls(bias=bias, W=W, c=c)

    def is_zero(self) -> bool:
        """Whether the error is concretely zero (no bias, every line's
        amplitude zero); False where it cannot tell (traced values)."""
        try:
            return not (bool(jnp.any(self.bias != 0)) or bool(jnp.any(self.c != 0)))
        except jax.errors.ConcretizationTypeError:
            return False

    def zero(self) -> "VelocityMeasurementError":
        """The same error with bias and amplitudes zero (an exact measurement
        with this error's pytree structure, so that a run with it and a run
        with the error batch under one `jax.vmap`)."""
        return eqx.tree_at(
            lambda m: (m.bias, m.c),
            self,
            (jnp.zeros_like(self.bias), jnp.zeros_like(self.c)),
        )

    def east_north(self, t: ScalarLike) -> Complex[Array, ""]:
        r"""$\delta v(t)$, East + i North [m/s]."""
        t = jnp.asarray(t, dtype=float)
        ph = self.W * t
        c = jax.lax.complex(self.c[:, 0], self.c[:, 1])
        lines = jnp.sum(c * jax.lax.complex(jnp.cos(ph), jnp.sin(ph)))
        return jax.lax.complex(self.bias[0], self.bias[1]) + lines

    def inertial(self, t: ScalarLike, east: Vector3, north: Vector3) -> Vector3:
        """$\\delta v(t)$ as an inertial 3-vector [m/s], from the local East and
        North unit vectors at A."""
        z = self.east_north(t)
        return z.real * east + z.imag * north


def _saturation(t2, limit):
    """The factor $\\sigma = \\min(1, \\delta_0/|t|)$ from $|t|^2$ = `t2`,
    with finite derivatives everywhere (also at $t = 0$ and $\\delta_0 = \\infty$)."""
    sat = t2 > limit**2
    lim = jnp.where(sat, limit, 1.0)
    return jnp.where(sat, lim / jnp.sqrt(jnp.where(sat, t2, 1.0)), 1.0)


def torque_from(
    design: GyroPendulum, earth, kin: Float[Array, " 13"], e: Vector3, w: Vector3
) -> Vector3:
    r"""The torque of damping, erection and velocity correction about A
    (module docstring) [N m], perpendicular to `e`.

    **Arguments:**

    - `design`: the `GyroPendulum` (its `damping`, `erection`,
        `erection_limit`, `velocity_correction`, `H0`).
    - `earth`: the `Earth` (for $g(r) = \mu/r^2$).
    - `kin`: the packed kinematics of (8), $(n, |R|, \dot v, v, \delta v)$
        (`schuler_jax.gyro._nonlinear.kinematics`).
    - `e`: the unit axis.
    - `w`: the axis's angular velocity perpendicular to it, $e\times\dot e$
        [1/s].
    """
    n, r, vdot, v, dv = kin[:3], kin[3], kin[4:7], kin[7:10], kin[10:13]
    d = design

    def perp(x):  # (I - e e^T) x
        return x - jnp.dot(x, e) * e

    ndot = (v - jnp.dot(v, n) * n) / r
    M_D = -d.damping * perp(w - jnp.cross(n, ndot))
    # Apparent vertical: the specific force's direction (none in free fall).
    f = vdot + (earth.mu / r**2) * n
    ff = jnp.dot(f, f)
    n_a = f / jnp.sqrt(jnp.where(ff > 0, ff, 1.0))
    tilt = perp(e - n_a)
    sigma = _saturation(jnp.dot(tilt, tilt), d.erection_limit)
    M_E = -d.erection * sigma * tilt
    v_c = d.velocity_correction * (v + dv)
    M_C = d.H0 * perp((v_c - jnp.dot(v_c, n) * n) / r)
    return M_D + M_E + M_C


def linear_torque(
    design: GyroPendulum, d, d_dot, v, vdot, dv, g_a, r
) -> Complex[Array, ""]:
    r"""What the torques add to the right-hand side of (17), $A\ddot d = \ldots$
    (module docstring) [N m]:
    $-c\dot d + i\kappa\sigma(d - \dot v/g_a) - is(H_0/r)(v + \delta v)$, all
    complex in the transported frame; `g_a` [m/s^2] is the radial specific
    force ($g$ in (17)) and `r` [m] the radius ($R$ in (17)).
    """
    des = design
    tau = d - vdot / jax.lax.complex(g_a, jnp.zeros_like(g_a))
    sigma = _saturation(tau.real**2 + tau.imag**2, des.erection_limit)
    damping = jax.lax.complex(-des.damping, jnp.zeros_like(des.damping)) * d_dot
    erection = 1j * jax.lax.complex(des.erection * sigma, jnp.zeros_like(sigma)) * tau
    corr = -des.velocity_correction * des.H0 / r
    correction = 1j * jax.lax.complex(corr, jnp.zeros_like(corr)) * (v + dv)
    return damping + erection + correction


__all__ = ["VelocityMeasurementError", "linear_torque", "torque_from"]
