"""Axes of a parameter study: dotted paths to scalar fields of a scenario,
their values checked against the owning class's constraints before any work,
and the same constraints as a traced mask of every point.
"""

from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._constraints import check_changes, satisfied, unit_of


def _step(node, part):
    """One step of a dotted path: a dict key, a tuple index or an attribute.
    Properties are refused: `tree_at` can only replace stored fields."""
    if isinstance(node, Mapping):
        return node[part]
    if isinstance(node, (tuple, list)):
        return node[int(part)]
    if isinstance(node, eqx.Module):
        names = [f for f in type(node).__dataclass_fields__]
        if part not in names:
            raise KeyError(part)
        return getattr(node, part)
    raise KeyError(part)


def _fields_of(node) -> list[str]:
    if isinstance(node, Mapping):
        return [str(k) for k in node]
    if isinstance(node, (tuple, list)):
        return [str(i) for i in range(len(node))]
    if isinstance(node, eqx.Module):
        return list(type(node).__dataclass_fields__)
    return []


def resolve(scenario: dict, path: str):
    """(owner, field, leaf) of a dotted path, or a ValueError naming it."""
    if not isinstance(path, str) or not path:
        raise ValueError(f"axis names must be dotted paths (str), got {path!r}.")
    parts = path.split(".")
    node, owner = scenario, None
    for i, part in enumerate(parts):
        try:
            owner, node = node, _step(node, part)
        except (KeyError, IndexError, ValueError, TypeError):
            where = ".".join(parts[:i]) or "the scenario"
            raise ValueError(
                f"axis `{path}` names no field: `{where}` has no `{part}`; its "
                f"fields are {_fields_of(node)}."
            ) from None
    if not (isinstance(node, jax.Array) and node.shape == ()):
        raise ValueError(
            f"axis `{path}` must name a scalar array field; it names {node!r}."
        )
    if not jnp.issubdtype(node.dtype, jnp.floating):
        raise ValueError(f"axis `{path}` names a {node.dtype} field, not a real one.")
    return owner, parts[-1], node


def _getter(path: str):
    parts = path.split(".")

    def get(s):
        for part in parts:
            s = _step(s, part)
        return s

    return get


def set_point(scenario: dict, paths: tuple[str, ...], row) -> dict:
    """The scenario with the fields at `paths` replaced by `row` (one value
    each). `tree_at` bypasses constructors: values are validated up front."""
    getters = [_getter(p) for p in paths]
    return eqx.tree_at(
        lambda s: tuple(g(s) for g in getters),
        scenario,
        tuple(row[i] for i in range(len(paths))),
    )


def as_axis(path, values) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"axis `{path}` must be a 1-D array of numbers.") from None
    if arr.ndim != 1:
        raise ValueError(f"axis `{path}` must be 1-D, got shape {arr.shape}.")
    if arr.size == 0:
        raise ValueError(f"axis `{path}` is empty: give at least one value.")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr))[:5].tolist()
        raise ValueError(f"axis `{path}` has non-finite values at indices {bad}.")
    return arr


def check_values(scenario: dict, path: str, values: np.ndarray) -> None:
    """Validate an axis's values before any work, each value alone with the
    rest of the scenario, against the constraints of the field's class
    (`constraints_of`; its other constraints too, e.g. $C \\le 2A$ when `A`
    varies): a `ValueError` names the axis, the parameter, the first bad value
    and the allowed range."""
    owner, field, _ = resolve(scenario, path)
    why = check_changes(owner, field, values)
    if why is not None:
        raise ValueError(f"axis `{path}`: {why}")


def points_valid(scenario: dict, paths: tuple[str, ...]):
    """Traced: whether every object that an axis changes still satisfies all
    its constraints (axes checked one by one may still combine badly, e.g. `C`
    and `A` together)."""
    ok = jnp.asarray(True)
    for owner in {p.rpartition(".")[0] for p in paths}:
        ok = ok & satisfied(_getter(owner)(scenario))
    return ok


def unit_label(scenario: dict, path: str, units: Mapping[str, str]) -> str:
    """The unit of an axis: `units[path]` if given, else its constraint's."""
    if path in units:
        return units[path]
    owner, field, _ = resolve(scenario, path)
    return unit_of(owner, field) or ""


__all__ = [
    "as_axis",
    "check_values",
    "points_valid",
    "resolve",
    "set_point",
    "unit_label",
]
