"""The arguments every model function shares, checked once before any work.

`check_arguments(...)` is the one line at the top of the simulators, the closed
forms, the tuning functions and the frequency response: a wrong type (a dict
or a float for the design, a string for the motion) is a `ParameterTypeError`
(a `TypeError` that is also a `ValueError`) naming the argument and the type
expected, instead of an `AttributeError` deep inside; a time span or save-time
array that no solve can honour (NaN, infinite, running backwards) is a
`ValueError` naming the argument and its value, before any solve.

The times are checked where they are concrete. Traced times (a span under
`jit` or `vmap`) cannot be read on the host, and an `eqx.error_if` on them
would change the arrays that the callers pass on; there diffrax's own checks
and `result` stand (`throw=False` reports the failure as data).
"""

import math

import numpy as np
from jax.core import Tracer

from .._validate import ParameterTypeError
from ..carrier import AbstractMotion, Earth
from ._design import GyroPendulum

# Marks an argument the caller does not have (so None stays a value: the
# default Earth).
_ABSENT = object()


def _type_error(name: str, expected: str, value) -> ParameterTypeError:
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return ParameterTypeError(
        f"`{name}` must be {expected}, got {shown} ({type(value).__name__})."
    )


def _concrete_scalar(name: str, value) -> float | None:
    """The value as a float, None if traced; refuses non-numbers."""
    if isinstance(value, Tracer):
        return None
    if isinstance(value, str | bytes | bool | np.bool_) or value is None:
        raise _type_error(name, "a time [s], a real number", value)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _type_error(name, "a time [s], a real number", value) from None
    if arr.shape != ():
        raise ValueError(f"`{name}` must be a scalar time [s], got shape {arr.shape}.")
    return float(arr)


def _check_span(t0, t1) -> None:
    a, b = _concrete_scalar("t0", t0), _concrete_scalar("t1", t1)
    for name, x in (("t0", a), ("t1", b)):
        if x is not None and not math.isfinite(x):
            raise ValueError(f"`{name}` must be a finite time [s], got {x}.")
    if a is not None and b is not None and b < a:
        raise ValueError(
            f"`t1` = {b:g} s is before `t0` = {a:g} s: the models integrate "
            "forwards in time; give t1 >= t0 (to look back, shift the motion's "
            "time origin instead)."
        )


def _check_times(ts) -> None:
    if isinstance(ts, Tracer):
        return
    if isinstance(ts, str | bytes | bool | np.bool_) or ts is None:
        raise _type_error("ts", "a 1-D array of save times [s]", ts)
    try:
        arr = np.asarray(ts, dtype=np.float64)
    except (TypeError, ValueError):
        raise _type_error("ts", "a 1-D array of save times [s]", ts) from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(
            f"`ts` must be a 1-D array of save times [s], got shape {arr.shape}."
        )
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(
            f"`ts` must be finite times [s]; ts[{bad[0]}] = {arr[bad[0]]}."
        )
    back = np.flatnonzero(np.diff(arr) < 0)
    if back.size:
        i = back[0]
        raise ValueError(
            f"`ts` must be increasing (the models integrate forwards in time); "
            f"ts[{i + 1}] = {arr[i + 1]:g} s is before ts[{i}] = {arr[i]:g} s."
        )


def check_arguments(
    *,
    design=_ABSENT,
    motion=_ABSENT,
    earth=_ABSENT,
    t0=_ABSENT,
    t1=_ABSENT,
    ts=_ABSENT,
) -> None:
    """Check the shared arguments that are given (module docstring).

    **Arguments** (each optional, keyword-only):

    - `design`: must be a `GyroPendulum`.
    - `motion`: must be an `AbstractMotion`.
    - `earth`: `None` (the default Earth) or an `Earth`.
    - `t0`, `t1`: the time span [s]: finite, `t1 >= t0` (where concrete).
    - `ts`: save times [s]: 1-D, finite, increasing (where concrete).

    **Raises:** `ParameterTypeError` for a wrong type, `ValueError` for a bad
    time, each naming the argument.
    """
    if design is not _ABSENT and not isinstance(design, GyroPendulum):
        raise _type_error("design", "a GyroPendulum", design)
    if motion is not _ABSENT and not isinstance(motion, AbstractMotion):
        raise _type_error(
            "motion", "a carrier motion (an AbstractMotion, e.g. AtRest)", motion
        )
    if earth is not _ABSENT and earth is not None and not isinstance(earth, Earth):
        raise _type_error("earth", "an Earth or None (the default Earth)", earth)
    if t0 is not _ABSENT or t1 is not _ABSENT:
        _check_span(t0, t1)
    if ts is not _ABSENT:
        _check_times(ts)


__all__ = ["check_arguments"]
