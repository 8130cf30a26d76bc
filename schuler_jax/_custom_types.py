"""Shared jaxtyping aliases."""

import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

Scalar = Float[Array, ""]
ScalarLike = float | ArrayLike
# A real scalar where diffrax wants one (its `RealScalarLike`): a time or step [s].
RealScalarLike = int | float | Array | np.ndarray
BoolScalar = Bool[Array, ""]
Vector3 = Float[Array, "3"]

__all__ = [
    "Array",
    "ArrayLike",
    "Bool",
    "BoolScalar",
    "Float",
    "Scalar",
    "RealScalarLike",
    "ScalarLike",
    "Vector3",
]
