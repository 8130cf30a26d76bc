"""Host-side input checks for data that are smoothed or checked once, on the
host (NumPy), before any tracing: a bad value raises `ValueError` naming the
argument, its allowed range and, for arrays, the first bad index.
"""

from typing import Literal, overload

import numpy as np
from jax.core import Tracer


@overload
def _host(
    name: str,
    value,
    shape: tuple[int, ...] | None = None,
    allow_none: Literal[False] = False,
) -> np.ndarray: ...


@overload
def _host(
    name: str, value, shape: tuple[int, ...] | None = None, *, allow_none: bool
) -> np.ndarray | None: ...


def _host(name, value, shape=None, allow_none=False):
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"`{name}` is required.")
    if isinstance(value, Tracer):
        raise ValueError(
            f"`{name}` is traced: a `SmoothedTrack` smooths concrete data once, "
            "outside `jit`/`vmap` (evaluating it works under both)."
        )
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"`{name}` must be real numbers, got {value!r}.") from err
    if shape is not None and arr.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape}, got {arr.shape}.")
    return arr


def _in_range(name, arr, ok, allowed):
    bad = ~(np.isfinite(arr) & ok(np.where(np.isfinite(arr), arr, 0.0)))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"`{name}` must be finite and {allowed}; got {arr.flat[i]!r} at index {i}."
        )
    return arr


def _positive_scalar(name, value, unit):
    v = _host(name, value, ())
    _in_range(name, v, lambda a: a > 0, f"> 0 {unit}")
    return float(v)


__all__: list[str] = []
