"""The interface of a design objective: what the optimiser, the programs and
the parameter studies call, whatever domain the objective is computed in."""

import abc

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Scalar
from ..gyro import GyroPendulum


class AbstractObjective(eqx.Module):
    """A design objective $J(\\text{design})$ [rad^2]: a weighted sum of mean
    squares of the acceleration-induced deviation, differentiable with respect
    to the design.

    A subclass (a final class) implements `evaluate`; calling the objective
    and `rms` follow from it. `FrequencyObjective` (spectral bands of (17))
    and `TimeObjective` (simulated scenarios of (17) or (8)) are the two of
    the library.
    """

    @abc.abstractmethod
    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """The objective and its terms, from one computation.

        **Arguments:** `design`: a `GyroPendulum`.

        **Returns:** `(J, terms)`: $J$ [rad^2], and dict name -> unweighted
        term [rad^2] (a band's or a scenario's mean square, a squared soft
        peak) of which $J$ is the weighted sum.
        """

    def __call__(self, design: GyroPendulum) -> Scalar:
        """$J$ [rad^2] (`evaluate`'s first value)."""
        return self.evaluate(design)[0]

    def rms(self, design: GyroPendulum) -> Scalar:
        """$\\sqrt{J}$ [rad]."""
        return jnp.sqrt(self(design))


__all__ = ["AbstractObjective"]
