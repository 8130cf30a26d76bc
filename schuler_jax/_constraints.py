"""Allowed ranges and units of parameter fields, stated once by the class.

A parameter class states its constraints in a class attribute, plain data so
that the class needs no import from here:

    __constraints__ = {
        "m": ("kg", "(0, inf)", "total mass of rotor and housing"),
        "C": ("kg m^2", "[0, 2 A - 2 m z_M^2]", "axial moment of inertia"),
    }

field name -> (unit, interval, description). An interval is written as in
mathematics, `(` and `)` open, `[` and `]` closed, each end a number (`inf`,
`-inf` allowed) or a polynomial in other fields of the same object: a sum of
terms, each a number times fields with integer powers (`2 A`,
`2 A - 2 m z_M^2`). A value must be finite, unless an end is an infinity
closed by a bracket (`(0, inf]`: inf allowed). A `Constraint` (or a dict of its
fields) is accepted in place of the tuple. `constraints_of` reads them; the
constructors check their fields with them (`_validate.constrained`), the
command line quotes them, and `run_study` labels its axes, checks their values
and masks its points with them.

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
# The tokens of a polynomial end: a number, a field name, `^`, a sign or `*`.
_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_]\w*)"
    r"|(?P<op>[-+*^]))"
)


@dataclasses.dataclass(frozen=True)
class Constraint:
    """The allowed values of one field of a parameter class.

    **Fields:**

    - `name`: the field [str].
    - `unit`: its unit, as in the class's docstring (e.g. "kg m^2"; "1" or ""
        for a pure number).
    - `low`, `high`: the ends of the interval: a number (`-inf`, `inf`
        allowed), or a polynomial in other fields of the same object, written
        as a string (`"2 A"`, `"2 A - 2 m z_M^2"`).
    - `low_inclusive`, `high_inclusive`: whether the ends are allowed.
    - `description`: what the field is, in a few words.

    The value must also be finite, unless an infinite end is inclusive
    (`(0, inf]`: `inf` is allowed, NaN never).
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
    def words(self) -> str:
        """The range in words, as the constructors' messages say it: `> 0 kg`,
        `>= 0 N m s`, `> 0 rad, or inf`, `in [0, 2] `, `in [0, 2 A] kg m^2`,
        `real [m]`."""
        unit = "" if self.unit in ("", "1") else f" {self.unit}"
        lo, hi = self.low, self.high
        if lo == -math.inf and hi == math.inf:
            return f"real [{self.unit}]" if unit else "real"
        for end, far, inclusive, far_inclusive, op in (
            (lo, hi, self.low_inclusive, self.high_inclusive, ">"),
            (hi, lo, self.high_inclusive, self.low_inclusive, "<"),
        ):
            if isinstance(far, float) and math.isinf(far):
                text = f"{op}{'=' if inclusive else ''} {_show_end(end)}{unit}"
                return text + (f", or {_show_end(far)}" if far_inclusive else "")
        return f"in {self.interval}{unit}"

    @property
    def range(self) -> str:
        """The interval with its unit, e.g. `(0, inf) kg`."""
        if self.unit in ("", "1"):
            return self.interval
        return f"{self.interval} {self.unit}"

    def fields(self) -> tuple[str, ...]:
        """The other fields the ends refer to."""
        names = []
        for terms in map(_terms, (self.low, self.high)):
            for _, factors in terms or ():
                names += [f for f, _ in factors if f not in names]
        return tuple(names)

    def bounds(self, owner, changes: Mapping | None = None):
        """`(low, high)` for `owner`, the fields in `changes` taken from there."""
        return tuple(_resolve(b, owner, changes or {}) for b in (self.low, self.high))

    def holds(self, owner, changes: Mapping | None = None):
        """Whether the field of `owner` (or `changes[name]`) is allowed:
        elementwise, traceable (a boolean array under jit and vmap); true for
        an optional field that is `None` (absent)."""
        changes = changes or {}
        x = _value(self.name, owner, changes)
        if x is None:
            # An optional field left out (e.g. a design without a cut-off):
            # nothing to check.
            return jnp.asarray(True)
        lo, hi = self.bounds(owner, changes)
        above = x >= lo if self.low_inclusive else x > lo
        below = x <= hi if self.high_inclusive else x < hi
        finite = np.isfinite(x) if isinstance(x, np.ndarray) else jnp.isfinite(x)
        # An inclusive infinite end admits that infinity (NaN fails `above`).
        for end, inclusive in ((lo, self.low_inclusive), (hi, self.high_inclusive)):
            if inclusive and isinstance(end, float) and math.isinf(end):
                finite = finite | (x == end)
        return finite & above & below

    def __str__(self) -> str:
        what = f" ({self.description})" if self.description else ""
        return f"`{self.name}` in {self.range}{what}"


def _end(name, text) -> float | str:
    try:
        return float(text)
    except ValueError:
        pass
    terms = _parse_terms(text)
    if terms is None:
        raise ValueError(
            f"constraint `{name}`: the end {text!r} is neither a number nor a "
            "polynomial in fields ('2 A', '2 A - 2 m z_M^2')."
        )
    return " ".join(text.replace("*", " ").split())


def _parse_terms(text: str):
    """`"2 A - 2 m z_M^2"` -> `[(2.0, (("A", 1),)), (-2.0, (("m", 1), ("z_M", 2)))]`;
    None if `text` is not such a polynomial."""
    tokens, pos, text = [], 0, text.strip()
    while pos < len(text):
        t = _TOKEN.match(text, pos)
        if t is None or t.end() == pos or t.lastgroup is None:
            return None
        tokens.append((t.lastgroup, t[t.lastgroup]))
        pos = t.end()
    terms, i, sign = [], 0, 1.0
    while i < len(tokens):
        if tokens[i] in (("op", "+"), ("op", "-")):
            sign = -1.0 if tokens[i][1] == "-" else 1.0
            i += 1
        coef, factors, number = sign, [], False
        if i < len(tokens) and tokens[i][0] == "num":
            coef, number = coef * float(tokens[i][1]), True
            i += 1
        while i < len(tokens) and tokens[i] not in (("op", "+"), ("op", "-")):
            if tokens[i] == ("op", "*"):
                i += 1
            if i >= len(tokens) or tokens[i][0] != "name":
                return None
            power, name = 1, tokens[i][1]
            i += 1
            if i < len(tokens) and tokens[i] == ("op", "^"):
                if i + 1 >= len(tokens) or not tokens[i + 1][1].isdigit():
                    return None
                power, i = int(tokens[i + 1][1]), i + 2
            factors.append((name, power))
        if not factors and not number:
            return None  # a dangling sign
        terms.append((coef, tuple(factors)))
        sign = 1.0
    return terms if any(f for _, f in terms) else None


def _terms(bound):
    return _parse_terms(bound) if isinstance(bound, str) else None


def _show_end(bound) -> str:
    return bound if isinstance(bound, str) else f"{bound:g}"


def _value(name, owner, changes):
    if name in changes:
        return changes[name]
    return getattr(owner, name)


def _resolve(bound, owner, changes):
    terms = _terms(bound)
    if terms is None:
        return bound
    total = 0.0
    for coef, factors in terms:
        term = coef
        for name, power in factors:
            term = term * _value(name, owner, changes) ** power
        total = total + term
    return total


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
