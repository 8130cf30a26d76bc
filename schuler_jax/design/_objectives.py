"""The frequency-domain design objective: the weighted mean-square
acceleration-induced deviation of a gyro vertical under a disturbance
spectrum, band by band, and the error of the corrector's measured velocity.

The objective composes and computes nothing of its own: it asks the gyro
model for the instrument's response (`horizon_mean_squares`, with the modal
form, the horizon kernel and the exact band integrals in
`schuler_jax.gyro._response`), which in turn asks the spectrum for its
bands' Cauchy transforms (`MixedSpectrum.cauchy_transforms`, from what each
band declares: `AbstractBand.cauchy_parts`), and weights what comes back.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Scalar, ScalarLike
from .._validate import check, is_concrete, positive
from .._x64 import ensure_x64
from ..carrier import Earth, VelocityErrorSpectrum, default_earth
from ..gyro import (
    DEFAULT_HORIZON,
    VELOCITY_ERROR,
    GyroPendulum,
    horizon_mean_squares,
)
from ._base import AbstractObjective
from ._design_space import DesignSpace

_METHODS = ("exact", "quadrature")


class FrequencyObjective(AbstractObjective):
    """Weighted mean-square acceleration-induced deviation under a mixed
    spectrum, $J = \\sum_b w_b \\overline{|a|^2}_b$ [rad^2] (see
    `horizon_mean_squares`).

    **Arguments:**

    - `spectrum`: a `MixedSpectrum`.
    - `weights`: dict band -> weight >= 0 [-] (default 1 for every band); a band
        missing from the dict has weight 0.
    - `horizon`: averaging horizon $T$ [s] (default 4 h), or `None` (stationary).
    - `n`: quadrature nodes per panel of method "quadrature" (static).
    - `earth`: the Earth (default `Earth()`).
    - `method`: "exact" (default) or "quadrature" (`horizon_mean_squares`;
        static).
    - `velocity_error`: `None` (default), or the error of the corrector's
        measured velocity (`VelocityErrorSpectrum`), a term of its own named
        "velocity error" (`velocity_error_mean_square`; weight 1 unless
        `weights` names it). Only a velocity-corrected design
        (`velocity_correction` > 0) feels it; it is what an erection exists
        to bound on such a design.

    Calling it on a design returns $J$ ($+\\infty$ for an unstable design);
    `evaluate(design)` gives $J$ and the per-band mean squares, `bands(design)`
    these alone; `rms(design)` $\\sqrt{J}$ [rad] (`AbstractObjective`);
    `batch(designs)` $J$ (and its gradient) for a batch in bounded memory.
    """

    spectrum: eqx.Module
    weights: dict
    horizon: jax.Array | None
    earth: Earth
    velocity_error: VelocityErrorSpectrum | None
    n: int = eqx.field(static=True)
    method: str = eqx.field(static=True)

    def __init__(
        self,
        spectrum,
        weights: dict | None = None,
        horizon: ScalarLike | None = DEFAULT_HORIZON,
        n: int = 32,
        earth: Earth | None = None,
        method: str = "exact",
        velocity_error: VelocityErrorSpectrum | None = None,
    ):
        ensure_x64()
        if method not in _METHODS:
            raise ValueError(f"`method` must be one of {_METHODS}, got {method!r}.")
        self.method = method
        if velocity_error is not None and not isinstance(
            velocity_error, VelocityErrorSpectrum
        ):
            raise ValueError(
                "`velocity_error` must be a VelocityErrorSpectrum or None, got "
                f"{type(velocity_error).__name__}."
            )
        self.velocity_error = velocity_error
        names = list(spectrum.bands)
        if velocity_error is not None:
            if VELOCITY_ERROR in names:
                raise ValueError(
                    f"`spectrum` has a band named {VELOCITY_ERROR!r}, the name of "
                    "the velocity error's term; rename the band."
                )
            names.append(VELOCITY_ERROR)
        if weights is None:
            weights = {k: 1.0 for k in names}
        elif velocity_error is not None and VELOCITY_ERROR not in weights:
            weights = {**weights, VELOCITY_ERROR: 1.0}
        unknown = set(weights) - set(names)
        if unknown:
            raise ValueError(
                f"`weights` names bands {sorted(unknown)} that the spectrum does "
                f"not have; its bands are {names}."
            )
        ws = {}
        for k in names:
            w = jnp.asarray(weights.get(k, 0.0), dtype=jnp.float64)
            ws[k] = check(f"weights[{k!r}]", w, jnp.isfinite(w) & (w >= 0), ">= 0")
        if all(is_concrete(w) and float(w) == 0 for w in ws.values()):
            raise ValueError("`weights`: every band has weight 0; nothing to optimise.")
        # Checked only where every weight and band variance is concrete: built
        # under jit (a traced spectrum or weight), the check is skipped rather
        # than mistaken for zero energy.
        parts = [
            (
                w,
                velocity_error.variance()
                if velocity_error is not None and k == VELOCITY_ERROR
                else spectrum.bands[k].variance(),
            )
            for k, w in ws.items()
        ]
        concrete = all(is_concrete(w, v) for w, v in parts)
        if concrete and sum(float(w) * float(v) for w, v in parts) == 0:
            raise ValueError(
                "`spectrum`: the weighted bands carry no energy (all rms are 0); "
                "the objective would be identically zero."
            )
        self.spectrum = spectrum
        self.weights = ws
        self.horizon = None if horizon is None else positive("horizon", horizon, "s")
        self.n = int(n)
        self.earth = default_earth(earth)

    def bands(self, design: GyroPendulum) -> dict[str, Scalar]:
        """Mean square per band [rad^2] (unweighted), and the velocity error's
        term "velocity error" when the objective has one."""
        return horizon_mean_squares(
            design,
            self.spectrum,
            self.earth,
            horizon=self.horizon,
            n=self.n,
            method=self.method,
            velocity_error=self.velocity_error,
        )

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(J, bands(design))`: $J$ [rad^2] and the mean square per band."""
        b = self.bands(design)
        # A band of weight 0 adds 0, also where it is +inf (unstable).
        J = sum(
            (
                jnp.where(self.weights[k] > 0, self.weights[k] * v, 0.0)
                for k, v in b.items()
            ),
            jnp.zeros(()),
        )
        return J, b

    def batch(self, designs: GyroPendulum, *, chunk: int = 512, gradient=False):
        """$J$ [rad^2] for a batch of designs (a `GyroPendulum` whose fields
        have one leading batch axis, e.g. built under `jax.vmap`), jitted and
        evaluated `chunk` designs at a time (`jax.lax.map` with
        `batch_size`: vmapped within a chunk, sequential over chunks), so the
        peak memory is that of one chunk whatever the batch size.

        **Arguments:**

        - `designs`: the batch.
        - `chunk`: designs per vmapped chunk (static), >= 1.
        - `gradient`: also return $\\partial J/\\partial$ design (static).

        **Returns:** `J` of shape (batch,), or `(J, grads)` with `grads` a
        `GyroPendulum` of the batch's shape [rad^2 per unit of each field].
        """
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"`chunk` must be an integer >= 1, got {chunk!r}.")
        return _batched(self, designs, chunk, bool(gradient))


@eqx.filter_jit
def _batched(objective, designs, chunk, gradient):
    f = jax.value_and_grad(objective) if gradient else objective
    return jax.lax.map(f, designs, batch_size=chunk)


__all__ = ["DesignSpace", "FrequencyObjective"]
