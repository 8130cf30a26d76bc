"""Shared jaxtyping aliases."""

from jaxtyping import Array, ArrayLike, Bool, Float

Scalar = Float[Array, ""]
ScalarLike = float | ArrayLike
BoolScalar = Bool[Array, ""]
Vector3 = Float[Array, "3"]

__all__ = [
    "Array",
    "ArrayLike",
    "Bool",
    "BoolScalar",
    "Float",
    "Scalar",
    "ScalarLike",
    "Vector3",
]
