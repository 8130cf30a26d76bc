"""Finite-difference references with a known error, for the gradient tests.

A plain central difference at one step is a reference of unknown quality: its
truncation error grows with the step, its round-off error as the step shrinks,
and where they balance depends on the function and on the CPU's last bits. The
tests compare automatic derivatives against Ridders' method instead (Richardson
extrapolation of central differences over a shrinking step, Press et al.,
*Numerical Recipes*, 3rd ed., sec. 5.7), which returns the derivative together
with an estimate of its own error; a test's tolerance is then never tighter
than its reference.
"""

import math
from collections.abc import Callable

import numpy as np

__all__ = [
    "assert_derivative_close",
    "assert_matches_reference",
    "central_steps",
    "ridders",
    "ridders_extrapolate",
]


def ridders(
    f: Callable[[float], float],
    x: float,
    h: float,
    *,
    shrink: float = 1.4,
    levels: int = 12,
) -> tuple[float, float]:
    """Derivative of a scalar function of one variable and its error estimate.

    **Arguments:**

    - `f`: the function, float -> float (any units).
    - `x`: the point.
    - `h`: the initial (largest) step, in the units of `x`; it should be large
        compared with the step where round-off dominates.
    - `shrink`: the factor by which the step shrinks per level.
    - `levels`: the number of steps tried.

    **Returns:** `(derivative, error)`: the extrapolated derivative and the
    estimate of its absolute error (the smallest disagreement of successive
    extrapolations, Ridders 1982).
    """
    f = _as_float(f)
    steps = h / shrink ** np.arange(levels)
    diffs = [(f(x + s) - f(x - s)) / (2.0 * s) for s in steps]
    return ridders_extrapolate(diffs, shrink)


def central_steps(h, *, shrink: float = 1.4, levels: int = 12):
    """The steps `h / shrink**k`, k < levels, that `ridders` uses (for a caller
    that evaluates its central differences in one batch)."""
    return np.asarray(h)[..., None] / shrink ** np.arange(levels)


def ridders_extrapolate(diffs, shrink: float = 1.4) -> tuple[float, float]:
    """Ridders' tableau over central differences `diffs[k]` taken at the steps
    `h / shrink**k`: `(derivative, error estimate)`."""
    diffs = np.asarray(diffs, dtype=float)
    levels = len(diffs)
    table = np.zeros((levels, levels))
    table[0, 0] = diffs[0]
    best, err = table[0, 0], math.inf
    for i in range(1, levels):
        table[0, i] = diffs[i]
        fac = shrink**2
        for j in range(1, i + 1):
            table[j, i] = (table[j - 1, i] * fac - table[j - 1, i - 1]) / (fac - 1.0)
            fac *= shrink**2
            e = max(
                abs(table[j, i] - table[j - 1, i]),
                abs(table[j, i] - table[j - 1, i - 1]),
            )
            if e <= err:
                best, err = table[j, i], e
        # Higher order got worse by a significant factor: round-off wins.
        if abs(table[i, i] - table[i - 1, i - 1]) >= 2.0 * err:
            break
    return float(best), float(err)


def assert_derivative_close(
    derivative: float,
    f: Callable[[float], float],
    x: float,
    h: float,
    *,
    rtol: float = 1e-6,
    max_reference_rtol: float = 1e-5,
    **kwargs,
) -> None:
    """Assert that `derivative` (from autodiff) matches Ridders' reference.

    The tolerance is `rtol` relative, widened to four times the reference's own
    error estimate where that is larger; the reference itself must be good to
    `max_reference_rtol` relative, or the test fails rather than compare
    against noise.
    """
    assert_matches_reference(
        derivative,
        *ridders(f, x, h, **kwargs),
        rtol=rtol,
        max_reference_rtol=max_reference_rtol,
    )


def assert_matches_reference(
    derivative: float,
    ref: float,
    err: float,
    *,
    rtol: float = 1e-6,
    max_reference_rtol: float = 1e-5,
) -> None:
    """`assert_derivative_close` for a reference `(ref, err)` computed already."""
    derivative = float(derivative)
    assert err <= max_reference_rtol * abs(ref), (
        f"finite-difference reference too poor: {ref} +- {err}"
    )
    tol = max(rtol * abs(ref), 4.0 * err)
    assert abs(derivative - ref) <= tol, (
        f"derivative {derivative} vs reference {ref} +- {err} (tolerance {tol})"
    )


def _as_float(f):
    return lambda x: float(f(x))
