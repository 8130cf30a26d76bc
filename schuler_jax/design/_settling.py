"""Settling: the free nutation and precession left by an initial tilt, the
error that damping and erection exist to remove.

An undamped gyro-pendulum (Magnus's assumption 4) keeps every free
oscillation for ever: a tilt left by start-up or a shock precesses about the
vertical with its initial amplitude. The acceleration-induced objectives
(`FrequencyObjective`) cannot see this, so on them damping and erection only
cost (their acceleration feed-back, physics.md 1b). `SettlingObjective` adds
the exponentially weighted mean square of the free response of (17) with
the torques to a random initial tilt $d_0$ of rms $\\sigma$ (at rest,
$d'(0) = 0$):

$$d(t) = a_1 e^{i\\omega_1 t} + a_2 e^{i\\omega_2 t},\\quad
a_1 = \\frac{-\\omega_2 d_0}{\\omega_1 - \\omega_2},\\;
a_2 = \\frac{\\omega_1 d_0}{\\omega_1 - \\omega_2},$$

with $\\omega_\\nu$ the complex roots of $A\\omega^2 - (H_0 + ic)\\omega - (k - i\\kappa) = 0$
(`modes`), and, with the weight $e^{-t/T}/T$ of the objectives' memory,

$$\\overline{|d|^2} = \\sigma^2 \\sum_{jk} \\hat a_j \\bar{\\hat a}_k
\\big/ \\big(1 - i(\\omega_j - \\bar\\omega_k)T\\big),$$

$\\hat a = a/d_0$: $\\sigma^2$ for an undamped design (the tilt stays), and
about $\\sigma^2/(1 + 2T\\,\\mathrm{Im}\\,\\omega_2)$ once the erection or the damping
makes the precession decay.
"""

import jax.numpy as jnp

from .._custom_types import Scalar, ScalarLike
from .._validate import positive
from .._x64 import ensure_x64
from ..carrier import Earth, default_earth
from ..gyro import DEFAULT_HORIZON, GyroPendulum, modes
from ._base import AbstractObjective


def settling_mean_square(
    design: GyroPendulum,
    tilt: ScalarLike,
    horizon: ScalarLike = DEFAULT_HORIZON,
    earth: Earth | None = None,
) -> Scalar:
    """Exponentially weighted mean square [rad^2] of the free response of
    (17) (with damping and erection) to an initial tilt of rms `tilt` [rad],
    at rest, over the memory `horizon` T [s] (module docstring); +inf for an
    unstable design.
    """
    md = modes(design, default_earth(earth))
    w = jnp.stack([md.root_nutation, md.root_precession])
    a = jnp.stack([-w[1], w[0]]) / (w[0] - w[1])
    T = jnp.asarray(horizon, dtype=jnp.float64)
    denom = 1 - 1j * (w[:, None] - jnp.conj(w)[None, :]) * T.astype(jnp.complex128)
    ms = jnp.real(jnp.sum(a[:, None] * jnp.conj(a)[None, :] / denom))
    # Stable or decaying slower than the memory: a finite mean square.
    ok = jnp.all(jnp.imag(w) > -0.5 / T)
    return jnp.where(ok & md.stable, jnp.asarray(tilt) ** 2 * ms, jnp.inf)


class SettlingObjective(AbstractObjective):
    """An objective plus the settling of an initial tilt [rad^2]:
    $J = J_{objective} + \\overline{|d_{free}|^2}$ (`settling_mean_square`),
    so that damping and erection are paid for what they remove as well as
    for what they add.

    **Arguments:**

    - `objective`: an `AbstractObjective` (e.g. `FrequencyObjective`).
    - `tilt`: rms initial tilt [rad], > 0 (a residual after start-up or a
        shock; the main job uses 1e-4 rad, 21 arc-seconds).
    - `horizon`: the memory T [s] (default the objective's `horizon`, else
        4 h).
    - `earth`: the Earth (default the objective's, else `Earth()`).

    `evaluate` gives $J$ and the objective's terms plus `settling`.
    """

    objective: AbstractObjective
    tilt: Scalar
    horizon: Scalar
    earth: Earth

    def __init__(
        self,
        objective: AbstractObjective,
        tilt: ScalarLike,
        horizon: ScalarLike | None = None,
        earth: Earth | None = None,
    ):
        ensure_x64()
        if not isinstance(objective, AbstractObjective):
            raise TypeError(
                "`objective` must be an AbstractObjective, got "
                f"{type(objective).__name__}."
            )
        self.objective = objective
        self.tilt = positive("tilt", tilt, "rad")
        if horizon is None:
            horizon = getattr(objective, "horizon", None) or DEFAULT_HORIZON
        self.horizon = positive("horizon", horizon, "s")
        self.earth = default_earth(earth or getattr(objective, "earth", None))

    @property
    def spectrum(self):
        """The inner objective's spectrum (for operating conditions)."""
        return self.objective.spectrum  # pyright: ignore[reportAttributeAccessIssue]

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(J, terms)`: the objective's terms and `settling` [rad^2]."""
        J, terms = self.objective.evaluate(design)
        s = settling_mean_square(design, self.tilt, self.horizon, self.earth)
        return J + s, {**terms, "settling": s}


__all__ = ["SettlingObjective", "settling_mean_square"]
