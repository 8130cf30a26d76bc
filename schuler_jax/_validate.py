"""Validation of physical parameters, eager or traced.

A concrete bad value raises `ValueError` at once, naming the parameter and its
allowed range. A traced value (a design built inside `jit` or `vmap`) cannot be
inspected on the host, so it is wrapped in `eqx.error_if`, which raises the same
message at run time; the returned array must be stored, or the check is dropped.
"""

from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.core import Tracer

from ._constraints import constraints_of
from ._x64 import ensure_x64


class ParameterTypeError(TypeError, ValueError):
    """A parameter of the wrong type (a string, a bool, None, a complex array):
    a `TypeError`, and a `ValueError` like every other bad parameter, so one
    `except ValueError` catches all of them."""


def as_float(name: str, value) -> jax.Array:
    """Convert `value` to a float64 array, refusing float32 mode and non-numbers."""
    ensure_x64()
    if isinstance(value, Tracer):
        if not jnp.issubdtype(value.dtype, jnp.floating):
            value = value.astype(jnp.float64)
        return value
    if isinstance(value, str | bytes | bool | np.bool_) or value is None:
        # np.asarray would take '2' as 2.0, True as 1.0 and None as NaN.
        raise ParameterTypeError(
            f"`{name}` must be a real number [float or array], got {value!r} "
            f"({type(value).__name__})."
        )
    if hasattr(value, "dtype") and (
        np.issubdtype(value.dtype, np.bool_)
        or np.issubdtype(value.dtype, np.complexfloating)
        or not np.issubdtype(value.dtype, np.number)
    ):
        raise ParameterTypeError(
            f"`{name}` must be real numbers, got an array of dtype {value.dtype}."
        )
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"`{name}` must be a real number, got {value!r}.") from err
    return jnp.asarray(arr)


def as_scalar(name: str, value) -> jax.Array:
    """`as_float`, and require a scalar (shape `()`)."""
    arr = as_float(name, value)
    if arr.shape != ():
        raise ValueError(
            f"`{name}` must be a scalar, got shape {arr.shape}. To study a batch of "
            "designs, build them under `jax.vmap` (see the README)."
        )
    return arr


def check(
    name: str, value: jax.Array, ok: jax.Array | np.ndarray | bool, allowed: str
) -> jax.Array:
    """Return `value`, raising if `ok` is false (now if concrete, at run time if traced).

    `allowed` states the allowed range in words, e.g. "> 0 kg".
    """
    msg = f"`{name}` must be finite and {allowed}"
    if isinstance(value, Tracer) or isinstance(ok, Tracer):
        return eqx.error_if(value, jnp.logical_not(ok), msg + " (checked under jit).")
    if not bool(np.all(np.asarray(ok))):
        shown = np.asarray(value)
        shown = float(shown) if shown.ndim == 0 else shown
        raise ValueError(f"{msg}; got {shown}.")
    return value


def _host(value):
    """A concrete array as a NumPy array (its checks then run on the host and
    compile nothing); a traced one as it is."""
    return value if isinstance(value, Tracer) else np.asarray(value)


def positive(name: str, value, unit: str) -> jax.Array:
    """A finite scalar > 0."""
    arr = as_scalar(name, value)
    x = _host(arr)
    xp = jnp if isinstance(x, Tracer) else np
    return check(name, arr, xp.isfinite(x) & (x > 0), f"> 0 {unit}".rstrip())


def finite(name: str, value, unit: str = "") -> jax.Array:
    """A finite scalar of any sign."""
    arr = as_scalar(name, value)
    x = _host(arr)
    xp = jnp if isinstance(x, Tracer) else np
    return check(name, arr, xp.isfinite(x), f"real{' [' + unit + ']' if unit else ''}")


def constrained(owner, name: str, value, **fields) -> jax.Array:
    """A scalar field `name` of the class `owner` (or of a mapping name ->
    `Constraint`), checked against the class's own constraint
    (`__constraints__`, the one statement of its range). The message names
    the parameter, its range and unit, what it is, and, where the range's ends
    depend on other fields (given in `fields`, already checked), their values
    here. Traced, the check travels with the returned array (`check`).
    """
    c = (owner if isinstance(owner, Mapping) else constraints_of(owner))[name]
    arr = as_scalar(name, value)
    # Concrete values are checked in NumPy: building a model compiles nothing.
    changes = {k: _host(v) for k, v in {name: arr, **fields}.items()}
    allowed = c.words + (f" ({c.description})" if c.description else "")
    depends = c.fields()
    if depends and is_concrete(arr, *(fields[f] for f in depends)):
        lo, hi = (float(np.asarray(b)) for b in c.bounds(None, changes))
        ends = (
            f"{'[' if c.low_inclusive else '('}{lo:.6g}, "
            f"{hi:.6g}{']' if c.high_inclusive else ')'}"
        )
        given = ", ".join(f"{f} = {float(fields[f]):.6g}" for f in depends)
        allowed += f", which is {ends} for {given}"
    return check(name, arr, c.holds(None, changes), allowed)


def is_concrete(*values) -> bool:
    return not any(isinstance(v, Tracer) for v in values)


__all__ = [
    "ParameterTypeError",
    "as_float",
    "as_scalar",
    "check",
    "constrained",
    "finite",
    "is_concrete",
    "positive",
]
