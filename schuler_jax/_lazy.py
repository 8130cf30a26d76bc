"""Lazy exports (PEP 562): a package's names are imported when first used.

`import schuler_jax` (and the command line, whose `modes` needs the closed
forms only) then loads nothing it does not use: not diffrax for a closed
form, not SciPy's interpolation for a model, not matplotlib for a number.
Each package states its exports once, as ordinary imports in an
`if TYPE_CHECKING:` block (what type checkers, the documentation and readers
see); at run time `attach` reads that block from the package's own source and
imports a name's module on first access:

    from typing import TYPE_CHECKING

    if TYPE_CHECKING:
        from ._earth import Earth as Earth
    else:
        from .._lazy import attach

        __getattr__, __dir__, __all__ = attach(__name__, __file__)

`from schuler_jax import X`, `schuler_jax.X` and `dir(schuler_jax)` behave as
with eager imports, and an attribute that is no export still raises
`AttributeError`.
"""

import ast
import importlib
import sys


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def exports(path: str) -> dict[str, tuple[str, str | None]]:
    """The exports stated in the `if TYPE_CHECKING:` block of the package
    source `path`: name -> (relative module, with its leading dots;
    attribute, None for a module)."""
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read(), path)
    table: dict[str, tuple[str, str | None]] = {}
    for node in tree.body:
        if not (isinstance(node, ast.If) and _is_type_checking(node.test)):
            continue
        for stmt in node.body:
            if not (isinstance(stmt, ast.ImportFrom) and stmt.level >= 1):
                continue
            dots = "." * stmt.level
            for alias in stmt.names:
                public = alias.asname or alias.name
                if stmt.module is None:  # from . import carrier as carrier
                    table[public] = (dots + alias.name, None)
                else:
                    table[public] = (dots + stmt.module, alias.name)
    return table


def attach(name: str, path: str):
    """`(__getattr__, __dir__, __all__)` for the package `name` whose source
    is `path` (pass `__name__, __file__`)."""
    table = exports(path)
    module = sys.modules[name]

    def __getattr__(attr: str):
        try:
            where, obj = table[attr]
        except KeyError:
            raise AttributeError(f"module {name!r} has no attribute {attr!r}") from None
        mod = importlib.import_module(where, name)
        value = mod if obj is None else getattr(mod, obj)
        setattr(module, attr, value)  # later accesses skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(module.__dict__) | set(table))

    return __getattr__, __dir__, sorted(table)
