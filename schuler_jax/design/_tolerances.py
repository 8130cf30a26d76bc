"""Sensitivity and tolerance budget of a design, and the robust design
problem of the main job.

`sensitivity` gives the gradient and the Hessian's diagonal of an objective
with respect to design fields; `tolerance_budget` the largest tolerance of each
field that keeps a robust objective (`RobustObjective`) below a target, alone
and as a shared budget; `default_uncertainty` the tolerances and operating
envelope of the main job; `robust_summary` and `robust_table` its report.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._validate import positive
from ..gyro import GyroPendulum
from ._robust import (
    DESIGN_FIELDS,
    NormalTolerance,
    OperatingRange,
    RobustObjective,
    Uncertainty,
    UniformTolerance,
)
from ._settling import SettlingObjective

# rad per arc-second.
_ARCSEC = math.pi / (180 * 3600)


def sensitivity(objective, design: GyroPendulum, fields=None) -> dict[str, dict]:
    """Gradient and Hessian diagonal of `objective` at `design` with respect to
    design fields.

    **Arguments:**

    - `objective`: a callable design -> J [rad^2] (any `AbstractObjective`,
        a `RobustObjective` included).
    - `design`: a `GyroPendulum`.
    - `fields`: the fields (default `z_M`, `H0`, `damping`, `erection`,
        `velocity_correction`).

    **Returns:** dict field -> {"value", "gradient" [rad^2 per unit],
    "hessian" [rad^2 per unit^2], "relative" (x dJ/dx / J [-])}; the
    Hessian's diagonal from forward-over-reverse differentiation.
    """
    fields = tuple(
        fields or ("z_M", "H0", "damping", "erection", "velocity_correction")
    )
    for name in fields:
        if name not in DESIGN_FIELDS:
            raise ValueError(
                f"`fields`: {name!r} is not a design field; use {DESIGN_FIELDS}."
            )
    x0 = jnp.stack([jnp.asarray(getattr(design, f), dtype=jnp.float64) for f in fields])

    def f(x):
        d = eqx.tree_at(
            lambda g: tuple(getattr(g, k) for k in fields),
            design,
            tuple(x[i] for i in range(len(fields))),
        )
        return objective(d)

    J, g = jax.value_and_grad(f)(x0)
    basis = jnp.eye(len(fields), dtype=jnp.float64)
    h = jax.vmap(lambda e: jax.jvp(jax.grad(f), (x0,), (e,))[1] @ e)(basis)
    return {
        k: {
            "value": x0[i],
            "gradient": g[i],
            "hessian": h[i],
            "relative": x0[i] * g[i] / J,
        }
        for i, k in enumerate(fields)
    }


def _bisect_scale(fn, target, lo, hi, iterations):
    """Largest s in [lo, hi] (geometric bisection) with fn(s) <= target, for
    fn increasing in s; hi if fn(hi) <= target, lo if fn(lo) > target."""

    def body(_, bracket):
        a, b = bracket
        mid = jnp.sqrt(a * b)
        ok = fn(mid) <= target
        return jnp.where(ok, mid, a), jnp.where(ok, b, mid)

    a, b = jax.lax.fori_loop(0, iterations, body, (lo, hi))
    return jnp.where(fn(hi) <= target, hi, jnp.where(fn(lo) > target, lo, a))


@eqx.filter_jit
def _solve_scales(robust, design, index, levels, lo, hi, base, iterations):
    """For each budgeted field (`index` into the declared fields), the largest
    scale, the other fields at their `base` scales, whose statistic is <= its
    level; one compiled program for all fields (vmapped)."""
    names = robust.uncertainty.design_fields

    def one(i, level, a, b):
        def fn(s):
            scales = base.at[i].set(s)
            return robust.with_scales(dict(zip(names, scales, strict=True)))(design)

        return _bisect_scale(fn, level, a, b, iterations)

    return jax.vmap(one)(index, levels, lo, hi)


def tolerance_budget(
    robust: RobustObjective,
    design: GyroPendulum,
    target,
    *,
    fields=None,
    span: float = 1e4,
    iterations: int = 30,
) -> dict:
    """The largest tolerance of each design field that keeps the robust
    objective at or below `target`, alone and as a shared budget.

    **Arguments:**

    - `robust`: a `RobustObjective` whose `Uncertainty` declares the fields'
        tolerances (their kind and the declared scale, the starting point of
        the search); its operating conditions stay as declared.
    - `design`: the design.
    - `target`: the robust objective's allowed value [rad^2]; it must exceed
        its value with every field's tolerance at zero.
    - `fields`: the fields to budget (default all declared design fields).
    - `span`: the search runs over [declared / span, declared * span], and
        for a relative tolerance to at most 1 (100 %: the field keeps its
        sign).
    - `iterations`: geometric bisection steps (static; 30 resolve a span of
        1e8 to 2e-8 relative).

    **Returns:** dict with `alone` (field -> the largest scale with only that
    field toleranced [sigma or half-width, in the field's unit or relative]),
    `shared` (field -> the scale when the target's excess is shared equally
    among the limiting fields, each taking its share alone with the
    non-limiting fields held at their declared tolerance, which is also
    their entry), `floor` (the statistic with all tolerances zero),
    `combined` (the statistic with every field at its shared scale: close to
    `target` where the fields' contributions add, as they do to second order
    for independent tolerances), and `capped` (field -> whether the search
    reached its upper end: that tolerance does not limit the design).

    The statistic is assumed to grow with each tolerance (true near an
    optimum); the search reports the bracket's end when it does not cross.
    """
    unc = robust.uncertainty
    names = unc.design_fields
    fields = tuple(fields or names)
    for f in fields:
        if f not in names:
            raise ValueError(
                f"`fields`: {f!r} has no declared tolerance; declared: {list(names)}."
            )
    target = positive("target", target, "rad^2")
    declared = unc.design
    # Host values throughout (the budget reads `capped` on the host anyway):
    # the robust objective's results live on its device mesh, and a jitted
    # function given them instead of plain arrays compiles again (both
    # searches are one program only if their arguments are alike).
    floor = np.asarray(robust.with_scales({f: 0.0 for f in names})(design))
    if not float(target) > float(floor):
        raise ValueError(
            f"`target` = {float(target):.6g} rad^2 must exceed the robust "
            f"objective with zero tolerances, {float(floor):.6g} rad^2."
        )
    index = np.asarray([names.index(f) for f in fields])
    s0 = np.asarray(
        [float(declared[f].scale) if declared[f].scale > 0 else 1.0 for f in fields]
    )
    cap = np.asarray([1.0 if declared[f].relative else np.inf for f in fields])
    lo, hi = s0 / span, np.minimum(s0 * span, cap)
    ones = np.ones(len(fields))
    zeros = np.zeros(len(names))
    alone = np.asarray(
        _solve_scales(
            robust, design, index, float(target) * ones, lo, hi, zeros, iterations
        )
    )
    capped = alone >= hi
    # The fields that do not limit the design (their search reached its end)
    # keep their declared tolerance; the others share the rest of the target.
    held = {
        f: float(declared[f].scale) if c else 0.0
        for f, c in zip(fields, capped, strict=True)
    }
    base = {**{f: 0.0 for f in names}, **held}
    floor_held = float(robust.with_scales(base)(design))
    n_limiting = max(int(np.sum(~capped)), 1)
    share = floor_held + (float(target) - floor_held) / n_limiting
    base_vec = np.asarray([base[f] for f in names], dtype=np.float64)
    solved = np.asarray(
        _solve_scales(robust, design, index, share * ones, lo, hi, base_vec, iterations)
    )
    shared = np.where(capped, np.asarray([held[f] for f in fields]), solved)
    combined = robust.with_scales({**base, **dict(zip(fields, shared, strict=True))})(
        design
    )
    return {
        "alone": dict(zip(fields, alone, strict=True)),
        "shared": dict(zip(fields, shared, strict=True)),
        "floor": floor,
        "combined": combined,
        "capped": {f: bool(c) for f, c in zip(fields, capped, strict=True)},
    }


def default_uncertainty(objective) -> Uncertainty:
    """The tolerances and operating envelope of the main job's robust design
    (`optimise/tune_gyro.py`), for a `FrequencyObjective` with any of the
    bands of `default_ship_spectrum`:

    - z_M machined to +-0.1 um (uniform);
    - rotor speed, hence H0, 0.3 % rms (normal, relative);
    - fluid damping +-20 % (temperature; uniform, relative), erection gain
      +-10 % (uniform, relative);
    - the sea state: the roll band's rms acceleration anywhere in 0.15-0.45
      m/s^2 and its peak period in 8-12 s; the vibration level in 0.1-0.3
      m/s^2 (those of the objective's bands that exist).
    """
    design = {
        "z_M": UniformTolerance(1e-7),
        "H0": NormalTolerance(3e-3, relative=True),
        "damping": UniformTolerance(0.2, relative=True),
        "erection": UniformTolerance(0.1, relative=True),
    }
    # A SettlingObjective holds the frequency objective as `objective`.
    pre = "objective." if isinstance(objective, SettlingObjective) else ""
    bands = objective.spectrum.bands
    conditions = {}
    if "roll" in bands:
        conditions[pre + "spectrum.bands.roll.rms"] = OperatingRange(0.15, 0.45)
        if hasattr(bands["roll"], "peak_period"):
            conditions[pre + "spectrum.bands.roll.peak_period"] = OperatingRange(
                8.0, 12.0
            )
    if "vibration" in bands:
        conditions[pre + "spectrum.bands.vibration.rms"] = OperatingRange(0.1, 0.3)
    return Uncertainty(design, conditions)


def robust_summary(
    name: str, design: GyroPendulum, objective, robust: RobustObjective
) -> dict:
    """A design's fields and its deviation nominally and under the tolerances.

    **Arguments:** `name` (label), `design`, `objective` (the nominal
    objective), `robust` (a `RobustObjective` of it, whose points give the
    statistics: use points other than the optimiser's for an unbiased check).

    **Returns:** dict (JSON-able) with `design`, `z_M_m`, `H0_kgm2_s`,
    `damping_Nms`, `erection_Nm_rad`, and the rms deviation [arcsec]:
    `nominal_arcsec`, `mean_arcsec` (root of the mean square under the
    tolerances) and `q_arcsec` (root of the `robust.q` quantile).
    """
    s = eqx.filter_jit(robust.statistics)(design)
    J = eqx.filter_jit(objective)(design)
    return {
        "design": name,
        "z_M_m": float(design.z_M),
        "H0_kgm2_s": float(design.H0),
        "damping_Nms": float(design.damping),
        "erection_Nm_rad": float(design.erection),
        "nominal_arcsec": math.sqrt(float(J)) / _ARCSEC,
        "mean_arcsec": math.sqrt(float(s["mean"])) / _ARCSEC,
        "q_arcsec": math.sqrt(float(s["quantile"])) / _ARCSEC,
    }


def robust_table(rows: list[dict], q: float = 0.95) -> str:
    """The rows of `robust_summary` as a fixed-width table."""
    qs = f"q{round(100 * q)} [as]"
    head = (
        f"{'design':<24}{'z_M [um]':>12}{'H0 [kg m2/s]':>14}{'c [N m s]':>11}"
        f"{'kappa [N m/rad]':>16}{'nominal [as]':>14}{'mean [as]':>11}{qs:>11}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['design']:<24}{r['z_M_m'] * 1e6:>12.6f}{r['H0_kgm2_s']:>14.5f}"
            f"{r['damping_Nms']:>11.4g}{r['erection_Nm_rad']:>16.4g}"
            f"{r['nominal_arcsec']:>14.5g}{r['mean_arcsec']:>11.5g}"
            f"{r['q_arcsec']:>11.5g}"
        )
    lines.append(
        "(rms acceleration-induced deviation; mean and quantile over the "
        "tolerances and the operating envelope; 1 as = 4.85 urad)"
    )
    return "\n".join(lines)


def budget_table(budget: dict, declared: dict, target) -> str:
    """`tolerance_budget`'s result as a table: each field's declared
    tolerance, the largest alone and its share of the target."""
    head = f"{'field':<12}{'declared':>14}{'alone':>14}{'shared':>14}"
    lines = [
        f"tolerance budget for {math.sqrt(float(target)) / _ARCSEC:.4g} as "
        "(sigma or half-width; relative where declared so)",
        head,
        "-" * len(head),
    ]
    for f in budget["alone"]:
        mark = " (not limiting)" if budget.get("capped", {}).get(f) else ""
        lines.append(
            f"{f:<12}{float(declared[f]):>14.4g}{float(budget['alone'][f]):>14.4g}"
            f"{float(budget['shared'][f]):>14.4g}{mark}"
        )
    lines.append(
        f"all fields at their shared tolerance: "
        f"{math.sqrt(float(budget['combined'])) / _ARCSEC:.4g} as"
    )
    return "\n".join(lines)


__all__ = [
    "budget_table",
    "default_uncertainty",
    "robust_summary",
    "robust_table",
    "sensitivity",
    "tolerance_budget",
]
