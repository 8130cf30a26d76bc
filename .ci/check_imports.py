"""Check the package's import structure (an AST walk, nothing is imported).

Fails (exit 1) when
- a module imports a private name (leading underscore), or anything from a
  private module, of ANOTHER subpackage (`schuler_jax/carrier/`, `gyro/`, ...;
  the top-level private modules such as `_frames.py` are shared by all and
  may be imported from, public names only);
- the modules import each other in a cycle (module-level imports; an import
  of a package counts as an import of its `__init__.py`). Imports inside
  functions (deferred, e.g. matplotlib's) are listed apart: they cannot
  deadlock an import, but a deferred cycle is still reported.

    python .ci/check_imports.py [package_dir]
"""

import ast
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = "schuler_jax"


def module_name(path: pathlib.Path, base: pathlib.Path) -> str:
    parts = list(path.relative_to(base).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def subpackage(name: str) -> str | None:
    """`schuler_jax.carrier._x` -> `carrier`; a top-level module -> None."""
    parts = name.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and is_pkg(name)) else None


_PACKAGES: set[str] = set()


def is_pkg(name: str) -> bool:
    return name in _PACKAGES


def resolve(importer: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    if not is_pkg(importer):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def main(base_dir: pathlib.Path) -> int:
    base = base_dir.parent
    files = sorted(base_dir.rglob("*.py"))
    modules = {module_name(f, base): f for f in files}
    _PACKAGES.update(m for m, f in modules.items() if f.name == "__init__.py")
    errors, edges, deferred = [], {m: set() for m in modules}, []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        top_level = set(tree.body)
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.ImportFrom):
                target = resolve(name, node)
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    targets.append(sub if sub in modules else target)
                    if not target.startswith(PACKAGE):
                        continue
                    mine, theirs = subpackage(name), subpackage(target)
                    if theirs is None or theirs == mine:
                        continue
                    private_module = any(
                        p.startswith("_") for p in target.split(".")[2:]
                    )
                    if alias.name.startswith("_") or private_module:
                        errors.append(
                            f"{path.relative_to(base)}:{node.lineno}: imports "
                            f"`{alias.name}` from `{target}` (subpackage `{theirs}`)"
                        )
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                while t and t not in modules:
                    t = t.rpartition(".")[0]
                if t and t != name:
                    if node in top_level or _under_module_level(tree, node):
                        edges[name].add(t)
                    else:
                        deferred.append((name, t))
    cycles = _cycles(edges)
    for cycle in cycles:
        errors.append("import cycle: " + " -> ".join(cycle + [cycle[0]]))
    all_edges = {m: set(e) for m, e in edges.items()}
    for a, b in deferred:
        all_edges[a].add(b)
    deferred_cycles = [c for c in _cycles(all_edges) if c not in cycles]
    for cycle in deferred_cycles:
        print("note: cycle through a deferred import: " + " -> ".join(cycle))
    for e in errors:
        print(e)
    print(
        f"{len(modules)} modules, {sum(map(len, edges.values()))} module-level "
        f"imports, {len(deferred)} deferred; {len(errors)} problem(s)."
    )
    return 1 if errors else 0


def _under_module_level(tree: ast.Module, node: ast.AST) -> bool:
    """An import inside a module-level `if`/`try` (not a function or class)."""
    for stmt in tree.body:
        if isinstance(stmt, ast.If | ast.Try):
            if any(n is node for n in ast.walk(stmt)):
                return True
    return False


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


if __name__ == "__main__":
    arg = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / PACKAGE
    sys.exit(main(arg.resolve()))
