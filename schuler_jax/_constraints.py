"""Allowed ranges and units of parameter fields, stated once by the class.

A parameter class states its constraints in a class attribute, plain data so
that the class needs no import from here:

    __constraints__ = {
        "m": ("kg", "(0, inf)", "total mass of rotor and housing"),
        "C": ("kg m^2", "[0, 2 A]", "axial moment of inertia of a rigid body"),
    }

field name -> (unit, interval, description). An interval is written as in
mathematics, `(` and `)` open, `[` and `]` closed, each end a number (`inf`,
`-inf` allowed) or a multiple of another field of the same object (`2 A`).
Every field must also be finite. A `Constraint` (or a dict of its fields) is
accepted in place of the tuple. `constraints_of` reads them; `run_study`
labels its axes, checks their values and masks its points with them.

Each parameter class of the package states its own (`GyroPendulum`, `Earth`,
the motions, perturbations and bands); a class without `__constraints__` has
none.
"""

import dataclasses
import functools
import math
import re
from collections.abc import Mapping

import jax.numpy as jnp
import numpy as np

_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,]+?)\s*,\s*([^,]+?)\s*([\])])\s*$")
_MULTIPLE = re.compile(
    r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)?\s*\*?\s*([A-Za-z_]\w*)$"
)


@dataclasses.dataclass(frozen=True)
class Constraint:
    """The allowed values of one field of a parameter class.

    **Fields:**

    - `name`: the field [str].
    - `unit`: its unit, as in the class's docstring (e.g. "kg m^2"; "1" or ""
        for a pure number).
    - `low`, `high`: the ends of the interval: a number (`-inf`, `inf`
        allowed), or a multiple of another field of the same object, written
        as a string (`"2 A"`).
    - `low_inclusive`, `high_inclusive`: whether the ends are allowed.
    - `description`: what the field is, in a few words.

    The value must also be finite (every end `inf` is open).
    """

    name: str
    unit: str
    low: float | str = -math.inf
    high: float | str = math.inf
    low_inclusive: bool = False
    high_inclusive: bool = False
    description: str = ""

    @classmethod
    def parse(cls, name: str, unit: str, interval: str, description: str = ""):
        """A `Constraint` from its interval as written in `__constraints__`
        (`"(0, inf)"`, `"[-90, 90]"`, `"[0, 2 A]"`)."""
        m = _INTERVAL.match(interval) if isinstance(interval, str) else None
        if m is None:
            raise ValueError(
                f"constraint `{name}`: interval {interval!r} is not of the form "
                "'[low, high]' with '(' or ')' for open ends."
            )
        lo, hi = (_end(name, x) for x in m.group(2, 3))
        return cls(name, unit, lo, hi, m[1] == "[", m[4] == "]", description)

    @property
    def interval(self) -> str:
        """The interval as written, e.g. `[0, 2 A]`."""
        ends = (_show_end(self.low), _show_end(self.high))
        return (
            f"{'[' if self.low_inclusive else '('}{ends[0]}, "
            f"{ends[1]}{']' if self.high_inclusive else ')'}"
        )

    @property
    def range(self) -> str:
        """The interval with its unit, e.g. `(0, inf) kg`."""
        if self.unit in ("", "1"):
            return self.interval
        return f"{self.interval} {self.unit}"

    def fields(self) -> tuple[str, ...]:
        """The other fields the ends refer to."""
        return tuple(b[1] for b in map(_multiple, (self.low, self.high)) if b)

    def bounds(self, owner, changes: Mapping | None = None):
        """`(low, high)` for `owner`, the fields in `changes` taken from there."""
        return tuple(_resolve(b, owner, changes or {}) for b in (self.low, self.high))

    def holds(self, owner, changes: Mapping | None = None):
        """Whether the field of `owner` (or `changes[name]`) is allowed:
        elementwise, traceable (a boolean array under jit and vmap)."""
        changes = changes or {}
        x = _value(self.name, owner, changes)
        lo, hi = self.bounds(owner, changes)
        above = x >= lo if self.low_inclusive else x > lo
        below = x <= hi if self.high_inclusive else x < hi
        finite = np.isfinite(x) if isinstance(x, np.ndarray) else jnp.isfinite(x)
        return finite & above & below

    def __str__(self) -> str:
        what = f" ({self.description})" if self.description else ""
        return f"`{self.name}` in {self.range}{what}"


def _end(name, text) -> float | str:
    try:
        return float(text)
    except ValueError:
        pass
    if _MULTIPLE.match(text.strip()) is None:
        raise ValueError(
            f"constraint `{name}`: the end {text!r} is neither a number nor a "
            "multiple of a field ('2 A')."
        )
    return " ".join(text.replace("*", " ").split())


def _multiple(bound) -> tuple[float, str] | None:
    if not isinstance(bound, str):
        return None
    m = _MULTIPLE.match(bound)
    if m is None:
        return None
    return (1.0 if m[1] is None else float(m[1])), m[2]


def _show_end(bound) -> str:
    return bound if isinstance(bound, str) else f"{bound:g}"


def _value(name, owner, changes):
    if name in changes:
        return changes[name]
    return getattr(owner, name)


def _resolve(bound, owner, changes):
    m = _multiple(bound)
    if m is None:
        return bound
    return m[0] * _value(m[1], owner, changes)


def _as_constraint(cls, name, spec) -> Constraint:
    if isinstance(spec, Constraint):
        if spec.name != name:
            raise ValueError(
                f"`{cls.__name__}.__constraints__[{name!r}]` is the constraint of "
                f"`{spec.name}`."
            )
        return spec
    if isinstance(spec, Mapping):
        return Constraint(name=name, **spec)
    try:
        unit, interval, *description = spec
        return Constraint.parse(name, unit, interval, *description)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"`{cls.__name__}.__constraints__[{name!r}]` must be (unit, interval, "
            f"description), a dict of `Constraint` fields or a `Constraint`: {err}"
        ) from None


def constraints_of(cls_or_obj) -> dict[str, Constraint]:
    """The constraints a parameter class states for its fields (its
    `__constraints__`; module docstring), by field name; `{}` for a class that
    states none.

    **Arguments:** `cls_or_obj`: a class, or an instance of one.

    **Returns:** dict field name -> `Constraint`.
    """
    cls = cls_or_obj if isinstance(cls_or_obj, type) else type(cls_or_obj)
    return dict(_constraints_of_class(cls))


@functools.cache
def _constraints_of_class(cls) -> dict[str, Constraint]:
    spec = getattr(cls, "__constraints__", {})
    return {name: _as_constraint(cls, name, s) for name, s in spec.items()}


def satisfied(obj):
    """Whether every field of `obj` with a constraint is allowed: one boolean
    (traceable), True for a class without constraints."""
    ok = jnp.asarray(True)
    for c in constraints_of(obj).values():
        if getattr(obj, c.name, None) is not None:
            ok = ok & jnp.all(c.holds(obj))
    return ok


def check_changes(obj, field: str, values: np.ndarray) -> str | None:
    """Why `obj` with `field` set to each of `values` (eagerly, each alone)
    breaks a constraint, naming the parameter, the first bad value and the
    range; None if every value is allowed."""
    changes = {field: np.asarray(values, dtype=np.float64)}
    owner = type(obj).__name__
    for c in constraints_of(obj).values():
        if c.name != field and field not in c.fields():
            continue
        ok = np.asarray(c.holds(obj, changes))
        if np.all(ok):
            continue
        i = np.flatnonzero(~np.broadcast_to(ok, changes[field].shape))[0]
        v = changes[field][i]
        what = f" ({c.description})" if c.description else ""
        if c.name == field:
            return (
                f"value {v:g} is outside the allowed range {c.range} of "
                f"`{owner}.{field}`{what}."
            )
        x = np.broadcast_to(np.asarray(_value(c.name, obj, changes)), ok.shape)[i]
        lo, hi = (
            np.broadcast_to(np.asarray(b, dtype=float), ok.shape)[i]
            for b in c.bounds(obj, changes)
        )
        here = dataclasses.replace(c, low=float(lo), high=float(hi))
        return (
            f"value {v:g} is not allowed: `{owner}.{c.name}` = {x:g} must lie in "
            f"{c.range}{what}, which is {here.interval} with `{field}` = {v:g}."
        )
    return None


def unit_of(obj, field: str) -> str | None:
    """The unit of `obj.field` from its class's constraints, or None."""
    c = constraints_of(obj).get(field)
    return None if c is None else c.unit


__all__ = ["Constraint", "check_changes", "constraints_of", "satisfied", "unit_of"]
