"""Robust design: tolerances of the design, an operating envelope, and the
statistics of an objective over both.

A real instrument is not the nominal design. Its centre-of-mass distance is
machined to a tolerance, its rotor speed drifts, its fluid damping changes
with temperature, and it serves many sea states. An `Uncertainty` declares
these as distributions about the nominal design (`NormalTolerance`,
`UniformTolerance`) and as ranges of the conditions the objective is computed
under (`OperatingRange`, on any array field of the objective, e.g. a band's
rms or peak period). A `RobustObjective` evaluates the objective at a fixed set
of points drawn once (common random numbers across optimiser steps, so the
robust objective is a smooth deterministic function of the design), and
returns its mean, a smooth high quantile (Harrell-Davis) or its worst case.
The points are Monte Carlo (seeded) or a tensor Gauss rule (Gauss-Hermite for
normal tolerances, Gauss-Legendre for uniform ones and for ranges), exact for
the mean of a polynomial of degree `2 order - 1` in each variable.
"""

import abc
import itertools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Scalar
from .._quadrature import gauss_legendre
from .._sharding import map_over_points, points_mesh
from .._validate import as_scalar, check, is_concrete
from .._x64 import ensure_x64
from ..gyro import GyroPendulum
from ._axes import _getter
from ._base import AbstractObjective

# The design fields a tolerance may be declared on.
DESIGN_FIELDS = (
    "m",
    "A",
    "C",
    "z_M",
    "H0",
    "damping",
    "erection",
    "erection_limit",
    "velocity_correction",
)


class AbstractDistribution(eqx.Module):
    """A one-dimensional distribution of a field about its nominal value.

    It maps a standard variate `xi` (of its `kind`: "normal" for N(0, 1),
    "uniform" for U(-1, 1)) to the field's value given the nominal one.
    """

    kind: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def value(self, nominal: jax.Array, xi: jax.Array) -> jax.Array:
        """The field's value at the standard variate `xi`."""

    @abc.abstractmethod
    def bound(self) -> float:
        """|xi| at the edge of the set the worst case is taken over."""


class NormalTolerance(AbstractDistribution):
    """A normal tolerance: value = nominal + sigma xi (or nominal (1 + sigma xi)
    with `relative=True`), xi ~ N(0, 1).

    **Arguments:**

    - `sigma`: the standard deviation, >= 0 [the field's unit, or -
        relative].
    - `relative`: `sigma` is a fraction of the nominal value.
    - `worst_sigmas`: the worst case is taken over +-`worst_sigmas` sigma
        (default 3).
    """

    kind = "normal"
    sigma: Scalar
    relative: bool = eqx.field(static=True)
    worst_sigmas: float = eqx.field(static=True)

    def __init__(self, sigma, relative: bool = False, worst_sigmas: float = 3.0):
        s = as_scalar("sigma", sigma)
        self.sigma = check("sigma", s, jnp.isfinite(s) & (s >= 0), ">= 0")
        self.relative = bool(relative)
        if not (math.isfinite(worst_sigmas) and worst_sigmas > 0):
            raise ValueError(f"`worst_sigmas` must be > 0, got {worst_sigmas}.")
        self.worst_sigmas = float(worst_sigmas)

    @property
    def scale(self):
        return self.sigma

    def value(self, nominal, xi):
        return (
            nominal * (1 + self.sigma * xi)
            if self.relative
            else nominal + self.sigma * xi
        )

    def bound(self):
        return self.worst_sigmas


class UniformTolerance(AbstractDistribution):
    """A uniform tolerance: value = nominal + h u (or nominal (1 + h u) with
    `relative=True`), u ~ U(-1, 1): a field machined or set to +-h.

    **Arguments:**

    - `half_width`: h, >= 0 [the field's unit, or - relative].
    - `relative`: `half_width` is a fraction of the nominal value.
    """

    kind = "uniform"
    half_width: Scalar
    relative: bool = eqx.field(static=True)

    def __init__(self, half_width, relative: bool = False):
        h = as_scalar("half_width", half_width)
        self.half_width = check("half_width", h, jnp.isfinite(h) & (h >= 0), ">= 0")
        self.relative = bool(relative)

    @property
    def scale(self):
        return self.half_width

    def value(self, nominal, xi):
        h = self.half_width
        return nominal * (1 + h * xi) if self.relative else nominal + h * xi

    def bound(self):
        return 1.0


class OperatingRange(AbstractDistribution):
    """An operating condition anywhere in [low, high], uniformly (the nominal
    value is not used): a sea state, a vibration level, a latitude.

    **Arguments:** `low` < `high` [the field's unit].
    """

    kind = "uniform"
    low: Scalar
    high: Scalar

    def __init__(self, low, high):
        lo, hi = as_scalar("low", low), as_scalar("high", high)
        self.low = check("low", lo, jnp.isfinite(lo), "finite")
        self.high = check("high", hi, jnp.isfinite(hi) & (hi > lo), "finite and > low")

    def value(self, nominal, xi):
        return self.low + (self.high - self.low) * (xi + 1) / 2

    def bound(self):
        return 1.0


def _check_path(tree, path: str, what: str):
    try:
        leaf = _getter(path)(tree)
    except (AttributeError, KeyError, IndexError, TypeError, ValueError):
        raise ValueError(
            f"`{what}`: {path!r} does not name a field (use attribute names and "
            "dict keys joined by '.', e.g. 'spectrum.bands.roll.rms')."
        ) from None
    if not (eqx.is_array(leaf) and jnp.issubdtype(leaf.dtype, jnp.floating)):
        raise ValueError(f"`{what}`: {path!r} is not a float array field.")
    if leaf.shape != ():
        raise ValueError(
            f"`{what}`: {path!r} has shape {leaf.shape}; a scalar is needed."
        )


class Uncertainty(eqx.Module):
    """Tolerances of a design and the operating envelope of its objective.

    **Arguments:**

    - `design`: dict design field -> `NormalTolerance` or `UniformTolerance`
        (any of `m`, `A`, `C`, `z_M`, `H0`, `damping`, `erection`,
        `erection_limit`, `velocity_correction`), e.g.
        `{"z_M": UniformTolerance(1e-7), "H0": NormalTolerance(0.003, relative=True)}`
        (z_M machined to +-0.1 um, rotor speed 0.3 % rms).
    - `conditions`: dict path -> distribution of the objective's own scalar
        fields, the path written with attribute names and dict keys joined by
        '.', e.g. `{"spectrum.bands.roll.rms": OperatingRange(0.1, 0.6),
        "spectrum.bands.roll.peak_period": OperatingRange(7.0, 14.0)}` (sea
        states from calm to rough; the band's rms is the acceleration level the
        sea state gives the instrument).

    The variables are independent. Their order is the design fields', then the
    conditions', as given.
    """

    # Tuples, not dicts: a pytree's dict is rebuilt with sorted keys, which
    # would reorder the variables against the drawn points.
    design_fields: tuple[str, ...] = eqx.field(static=True)
    condition_paths: tuple[str, ...] = eqx.field(static=True)
    design_distributions: tuple
    condition_distributions: tuple

    def __init__(self, design: dict | None = None, conditions: dict | None = None):
        design = dict(design or {})
        conditions = dict(conditions or {})
        for f, d in design.items():
            if f not in DESIGN_FIELDS:
                raise ValueError(
                    f"`design`: {f!r} is not a design field; use {DESIGN_FIELDS}."
                )
            if not isinstance(d, NormalTolerance | UniformTolerance):
                raise TypeError(
                    f"`design[{f!r}]` must be a NormalTolerance or UniformTolerance, "
                    f"got {type(d).__name__}."
                )
        for p, d in conditions.items():
            if not isinstance(d, AbstractDistribution):
                raise TypeError(
                    f"`conditions[{p!r}]` must be a distribution (OperatingRange, "
                    f"NormalTolerance, UniformTolerance), got {type(d).__name__}."
                )
        if not design and not conditions:
            raise ValueError("`Uncertainty`: declare at least one tolerance or range.")
        self.design_fields = tuple(design)
        self.design_distributions = tuple(design.values())
        self.condition_paths = tuple(conditions)
        self.condition_distributions = tuple(conditions.values())

    @property
    def design(self) -> dict:
        """Design field -> tolerance."""
        return dict(zip(self.design_fields, self.design_distributions, strict=True))

    @property
    def conditions(self) -> dict:
        """Condition path -> distribution."""
        return dict(
            zip(self.condition_paths, self.condition_distributions, strict=True)
        )

    @property
    def names(self) -> tuple[str, ...]:
        return (*self.design_fields, *self.condition_paths)

    @property
    def distributions(self) -> tuple[AbstractDistribution, ...]:
        return (*self.design_distributions, *self.condition_distributions)

    def apply(self, objective, design: GyroPendulum, xi: jax.Array):
        """(objective, design) at one point `xi` (shape `(len(names),)`) of the
        standard variates."""
        nd = len(self.design_fields)
        if nd:
            fields = self.design_fields
            vals = tuple(
                d.value(getattr(design, f), xi[i])
                for i, (f, d) in enumerate(
                    zip(fields, self.design_distributions, strict=True)
                )
            )
            design = eqx.tree_at(
                lambda g: tuple(getattr(g, f) for f in fields), design, vals
            )
        if self.condition_paths:
            getters = [_getter(p) for p in self.condition_paths]
            vals = tuple(
                d.value(get(objective), xi[nd + j])
                for j, (get, d) in enumerate(
                    zip(getters, self.condition_distributions, strict=True)
                )
            )
            objective = eqx.tree_at(
                lambda o: tuple(get(o) for get in getters), objective, vals
            )
        return objective, design


def _points(uncertainty: Uncertainty, method: str, n: int, seed: int, order: int):
    """Standard variates (N, d) and weights (N,) summing to 1."""
    kinds = [d.kind for d in uncertainty.distributions]
    dim = len(kinds)
    if method == "monte_carlo":
        key = jax.random.PRNGKey(seed)
        kn, ku = jax.random.split(key)
        normal = jax.random.normal(kn, (n, dim), dtype=jnp.float64)
        uniform = jax.random.uniform(
            ku, (n, dim), dtype=jnp.float64, minval=-1.0, maxval=1.0
        )
        is_normal = jnp.asarray([k == "normal" for k in kinds])
        xi = jnp.where(is_normal[None, :], normal, uniform)
        return xi, jnp.full((n,), 1.0 / n)
    # Tensor Gauss rule: probabilists' Gauss-Hermite (weight e^{-x^2/2}) and
    # Gauss-Legendre, each normalised to a probability.
    rules = []
    for k in kinds:
        if k == "normal":
            x, w = np.polynomial.hermite_e.hermegauss(order)
        else:
            x, w = gauss_legendre(order, "order")
        rules.append((x, w / w.sum()))
    xs = np.array(list(itertools.product(*[r[0] for r in rules])), dtype=np.float64)
    ws = np.array(
        [np.prod(c) for c in itertools.product(*[r[1] for r in rules])],
        dtype=np.float64,
    )
    return jnp.asarray(xs.reshape(-1, dim)), jnp.asarray(ws)


def _worst_points(uncertainty: Uncertainty, levels: int):
    bounds = [d.bound() for d in uncertainty.distributions]
    grids = [np.linspace(-b, b, levels) for b in bounds]
    xs = np.array(list(itertools.product(*grids)), dtype=np.float64)
    return jnp.asarray(xs.reshape(-1, len(bounds)))


def harrell_davis_weights(weights: jax.Array, q) -> jax.Array:
    """Weights of the sorted values in the Harrell-Davis estimate of the
    `q`-quantile, for sample `weights` (in sorted order, summing to 1): the
    increments of the regularised incomplete beta function
    $I_t((n+1)q, (n+1)(1-q))$ over the cumulative weights, with n the
    effective (Kish) sample size $1/\\sum w^2$. A smooth function of the
    values, unlike the order statistic it approximates.
    """
    n_eff = 1.0 / jnp.sum(weights**2)
    a, b = (n_eff + 1) * q, (n_eff + 1) * (1 - q)
    t = jnp.clip(jnp.concatenate([jnp.zeros(1), jnp.cumsum(weights)]), 0.0, 1.0)
    cdf = jax.scipy.special.betainc(a, b, t)
    return jnp.diff(cdf)


def _quantile(values, weights, q):
    order = jnp.argsort(values)
    v, w = values[order], jax.lax.stop_gradient(weights[order])
    return jnp.sum(harrell_davis_weights(w, q) * v)


@eqx.filter_jit
def _values(uncertainty, objective, design, xi, devices, chunk):
    """J at each row of `xi`, the rows shared over `devices` (shard_map) and
    evaluated `chunk` rows at a time: every chunk runs the same program
    whatever the number of devices, so the numbers do not depend on it."""
    mesh = points_mesh(devices)
    n = xi.shape[0]
    pad = (-n) % (len(devices) * chunk)
    # Padded rows repeat the first one; they are cut off again below.
    rows = jnp.concatenate([xi, jnp.broadcast_to(xi[:1], (pad, xi.shape[1]))])

    def local(tree, rows):
        objective, design = tree

        def one(x):
            o, d = uncertainty.apply(objective, design, x)
            return o(d)

        return jax.lax.map(one, rows, batch_size=chunk)

    return map_over_points(local, (objective, design), rows, mesh)[:n]


class RobustObjective(AbstractObjective):
    """A statistic of an objective over the tolerances and the operating
    envelope of an `Uncertainty` [rad^2].

    **Arguments:**

    - `objective`: the nominal objective (an `AbstractObjective`, e.g. the
        main job's `FrequencyObjective`).
    - `uncertainty`: an `Uncertainty`.
    - `statistic`: "mean" (the expected value $E[J]$), "quantile" (a smooth
        `q`-quantile of J, Harrell-Davis) or "worst" (max of J over a grid of
        `worst_levels` points per variable spanning the declared set: the
        uniform ranges and +-`worst_sigmas` of the normal ones; exact for
        objectives monotone or convex along each variable when
        `worst_levels` = 3).
    - `q`: the quantile, in (0, 1) (default 0.95).
    - `method`: "quadrature" (a tensor Gauss rule of `order` points per
        variable: deterministic, for a few variables; the default for the
        mean) or "monte_carlo" (`n` seeded points; the default for the
        quantile, which a Gauss rule's few weighted points estimate poorly).
    - `n`, `seed`, `order`, `worst_levels`: as above (static).
    - `devices`: the devices the points are shared over (default all of
        `jax.devices()`); the same numbers on 1 and on N devices: bit for
        bit for a `FrequencyObjective` (a test), to the last bit (measured:
        11 of 64 points 1 ulp apart, 4.6e-16 relative, notebook 08) for
        one of several terms such as `SettlingObjective`, whose sum XLA
        may fuse differently in the sharded program.
    - `chunk`: points evaluated at once on a device (vectorised; static).
        The points are padded to a multiple of `chunk` times the number of
        devices.

    The points are drawn once, at construction: every evaluation sees the same
    random numbers, so the robust objective is deterministic and smooth in the
    design. `evaluate(design)` gives the statistic and the terms `mean`,
    `quantile` and (with "worst") `worst`.
    """

    objective: AbstractObjective
    uncertainty: Uncertainty
    xi: jax.Array
    weights: jax.Array
    q: float = eqx.field(static=True)
    statistic: str = eqx.field(static=True)
    devices: tuple = eqx.field(static=True)
    chunk: int = eqx.field(static=True)
    worst_xi: jax.Array | None = None

    def __init__(
        self,
        objective: AbstractObjective,
        uncertainty: Uncertainty,
        statistic: str = "mean",
        *,
        q: float = 0.95,
        method: str | None = None,
        n: int = 256,
        seed: int = 0,
        order: int = 5,
        worst_levels: int = 3,
        devices=None,
        chunk: int = 8,
    ):
        ensure_x64()
        if not isinstance(objective, AbstractObjective):
            raise TypeError(
                f"`objective` must be an AbstractObjective, got {type(objective).__name__}."
            )
        if not isinstance(uncertainty, Uncertainty):
            raise TypeError(
                f"`uncertainty` must be an Uncertainty, got {type(uncertainty).__name__}."
            )
        if statistic not in ("mean", "quantile", "worst"):
            raise ValueError(
                f"`statistic` must be 'mean', 'quantile' or 'worst', got {statistic!r}."
            )
        if not 0 < q < 1:
            raise ValueError(f"`q` must be in (0, 1), got {q}.")
        if method is None:
            method = "quadrature" if statistic == "mean" else "monte_carlo"
        if method not in ("quadrature", "monte_carlo"):
            raise ValueError(
                f"`method` must be 'quadrature' or 'monte_carlo', got {method!r}."
            )
        for name, v, lo in (
            ("chunk", chunk, 1),
            ("n", n, 2),
            ("order", order, 1),
            ("worst_levels", worst_levels, 2),
        ):
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"`{name}` must be an integer >= {lo}, got {v!r}.")
        for p in uncertainty.conditions:
            _check_path(objective, p, "conditions")
        dim = len(uncertainty.names)
        if method == "quadrature" and order**dim > 100_000:
            raise ValueError(
                f"`method='quadrature'` with order {order} in {dim} variables needs "
                f"{order**dim} points; use method='monte_carlo' or a lower order."
            )
        self.objective = objective
        self.uncertainty = uncertainty
        self.xi, self.weights = _points(uncertainty, method, n, seed, order)
        self.q = float(q)
        self.statistic = statistic
        self.chunk = int(chunk)
        self.devices = tuple(jax.devices() if devices is None else devices)
        if not self.devices:
            raise ValueError("`devices` is empty.")
        self.worst_xi = (
            _worst_points(uncertainty, worst_levels) if statistic == "worst" else None
        )

    def values(self, design: GyroPendulum, xi: jax.Array | None = None) -> jax.Array:
        """J [rad^2] at each point (rows of `xi`, default the drawn points),
        shared over the devices (each device evaluates its own rows with the
        same program, so the numbers do not depend on the number of devices).
        """
        xi = self.xi if xi is None else xi
        v = _values(
            self.uncertainty, self.objective, design, xi, self.devices, self.chunk
        )
        if is_concrete(v):
            # Called eagerly: hand back an array with the default placement.
            # One tied to the points' mesh is a new input sharding to every
            # jitted function it is passed to, which then compiles again.
            v = jax.device_put(v, jax.devices()[0])
        return v

    def statistics(self, design: GyroPendulum) -> dict[str, Scalar]:
        """`mean` and `quantile` of J over the drawn points, and `worst` over
        the worst-case grid when the statistic is "worst" [rad^2]."""
        v = self.values(design)
        out = {
            "mean": jnp.sum(self.weights * v),
            "quantile": _quantile(v, self.weights, self.q),
        }
        if self.worst_xi is not None:
            out["worst"] = jnp.max(self.values(design, self.worst_xi))
        return out

    def evaluate(self, design: GyroPendulum) -> tuple[Scalar, dict[str, Scalar]]:
        """`(statistic, statistics(design))` [rad^2]."""
        s = self.statistics(design)
        return s[self.statistic], s

    def with_scales(self, scales: dict) -> "RobustObjective":
        """A copy with the design tolerances' sigma / half-width replaced by
        `scales` (dict field -> value); the drawn points are kept."""
        unc = self.uncertainty
        for f, s in scales.items():
            i = unc.design_fields.index(f)
            d = unc.design_distributions[i]
            attr = "sigma" if isinstance(d, NormalTolerance) else "half_width"
            unc = eqx.tree_at(
                lambda u, i=i, attr=attr: getattr(u.design_distributions[i], attr),
                unc,
                jnp.asarray(s, dtype=jnp.float64),
            )
        return eqx.tree_at(lambda r: r.uncertainty, self, unc)


__all__ = [
    "AbstractDistribution",
    "NormalTolerance",
    "OperatingRange",
    "RobustObjective",
    "Uncertainty",
    "UniformTolerance",
    "harrell_davis_weights",
]
