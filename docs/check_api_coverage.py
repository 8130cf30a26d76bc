"""Check that the API pages document the public API, each name exactly once.

The public API is `schuler_jax.__all__` where the package defines it, else its
public names (no leading underscore, modules of other packages left out). A
public subpackage exported there (say `schuler_jax.freefall`) brings in its
own public names the same way. A name counts as documented by any
`::: schuler_jax...` directive in `docs/**/*.md` that resolves to the same
object, so `::: schuler_jax.X` and `::: schuler_jax.freefall.X` both cover `X`
(names can move into subpackages without this check changing).

Fails (exit 1) when a public name is on no page, or on more than one page or
more than once on a page, or when a directive names a private path (a part
with a leading underscore) or something that does not exist.

    python docs/check_api_coverage.py
"""

import importlib
import pathlib
import re
import sys
import types

PACKAGE = "schuler_jax"
DOCS = pathlib.Path(__file__).resolve().parent
DIRECTIVE = re.compile(r"^\s*:::\s+(\S+)")
FENCE = re.compile(r"^\s*(```|~~~)")


def public_names(module: types.ModuleType) -> list[str]:
    """The names `module` exports: its `__all__`, else its public attributes."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            name
            for name in dir(module)
            if not name.startswith("_")
            and not _foreign_module(getattr(module, name), module)
        ]
    return sorted(names)


def _foreign_module(obj, module: types.ModuleType) -> bool:
    # `import importlib` in `__init__.py` is no API; a subpackage of ours is.
    return isinstance(obj, types.ModuleType) and not obj.__name__.startswith(
        module.__name__ + "."
    )


def public_objects(module: types.ModuleType) -> dict[str, object]:
    """Dotted public path -> object, descending into public subpackages."""
    out = {}
    for name in public_names(module):
        obj = getattr(module, name)
        path = f"{module.__name__}.{name}"
        if isinstance(obj, types.ModuleType):
            out.update(public_objects(obj))
        else:
            out[path] = obj
    return out


def resolve(path: str):
    """Import the longest module prefix of `path`, then follow attributes."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for part in parts[i:]:
            obj = getattr(obj, part)
        return obj
    raise ImportError(path)


def directives(docs: pathlib.Path) -> list[tuple[str, str, int]]:
    """(identifier, page, line) of every `:::` directive outside code fences."""
    found = []
    for page in sorted(docs.rglob("*.md")):
        in_fence = False
        for lineno, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            if FENCE.match(line):
                in_fence = not in_fence
            elif not in_fence and (match := DIRECTIVE.match(line)):
                found.append((match.group(1), str(page.relative_to(docs)), lineno))
    return found


def main() -> int:
    package = importlib.import_module(PACKAGE)
    expected = public_objects(package)
    errors = []
    pages_of: dict[str, list[str]] = {path: [] for path in expected}
    for ident, page, lineno in directives(DOCS):
        where = f"docs/{page}:{lineno}: `::: {ident}`"
        parts = ident.split(".")
        if parts[0] != PACKAGE:
            errors.append(f"{where} is not part of {PACKAGE}")
            continue
        if any(part.startswith("_") for part in parts):
            errors.append(f"{where} names a private path; document the public name")
            continue
        try:
            obj = resolve(ident)
        except (ImportError, AttributeError):
            errors.append(f"{where} does not exist")
            continue
        matches = [path for path, exp in expected.items() if exp is obj]
        if not matches:
            errors.append(f"{where} is not exported by {PACKAGE}")
        for path in matches:
            pages_of[path].append(page)
    for path, pages in sorted(pages_of.items()):
        if not pages:
            errors.append(f"`{path}` is on no page under docs/")
        elif len(pages) > 1:
            errors.append(
                f"`{path}` is documented {len(pages)} times: {', '.join(pages)}"
            )
    if errors:
        print("API coverage check failed:", *errors, sep="\n  ")
        return 1
    n_pages = len({page for pages in pages_of.values() for page in pages})
    print(
        f"API coverage: all {len(expected)} public names, each on one of {n_pages} pages"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
