"""Griffe extensions for the docs build. They change what the site shows,
never the library.

- `UnitBrackets`: the docstrings give units in brackets, and a range before a
    unit reads `in [-90, 90] [deg]`. Python-Markdown takes `[text] [label]`
    (one space allowed) as a reference link, mkdocs-autorefs then finds no
    target `deg` and warns, which fails `mkdocs build --strict`. The second
    bracket is written as the entity `&#91;`: it renders as `[` and opens no
    link. Code spans and `$...$` maths are left as they are.
- `EquinoxInit`: an equinox Module without its own `__init__` is a dataclass
    whose `__init__` equinox makes at import, so static analysis sees no
    signature. This gives such a class the `__init__` its fields make (the
    builtin `dataclasses` extension does the same for `@dataclass`), so that
    `FastGyro(project=True)` or `MultiSine(W, c)` show how they are built.
"""

import re

import griffe

_VERBATIM = re.compile(r"(`+).*?\1|\$[^$]*\$", re.DOTALL)
_REFERENCE = re.compile(r"\](\s)\[")


def _unlink_unit_brackets(text: str) -> str:
    out, end = [], 0
    for match in _VERBATIM.finditer(text):
        out.append(_REFERENCE.sub(r"]\1&#91;", text[end : match.start()]))
        out.append(match.group(0))
        end = match.end()
    out.append(_REFERENCE.sub(r"]\1&#91;", text[end:]))
    return "".join(out)


class UnitBrackets(griffe.Extension):
    """Write `] [` outside code and maths in every docstring as `] &#91;`."""

    def on_object(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _unlink_unit_brackets(obj.docstring.value)


# Bases outside the package that are equinox Modules (diffrax's solvers are).
_EQUINOX_ROOTS = ("equinox.", "diffrax.")
# Annotations that make a class variable, not a dataclass field.
_NOT_FIELDS = ("ClassVar", "AbstractVar", "AbstractClassVar")


def _path(expr) -> str:
    return getattr(expr, "canonical_path", None) or str(expr)


def _in_package_bases(cls: griffe.Class) -> list[griffe.Class]:
    try:
        return [base for base in cls.resolved_bases if isinstance(base, griffe.Class)]
    except griffe.AliasResolutionError:
        return []


def _is_equinox_module(cls: griffe.Class) -> bool:
    if any(_path(base).startswith(_EQUINOX_ROOTS) for base in cls.bases):
        return True
    return any(_is_equinox_module(base) for base in _in_package_bases(cls))


def _field_parameter(attr: griffe.Attribute) -> griffe.Parameter | None:
    annotation = attr.annotation
    if annotation is None or "property" in attr.labels:
        return None
    if "class-attribute" in attr.labels and "instance-attribute" not in attr.labels:
        return None  # `ClassVar[...]`, unwrapped by griffe
    head = _path(getattr(annotation, "left", annotation))
    if head.rsplit(".", 1)[-1] in _NOT_FIELDS:
        return None
    default = attr.value
    if isinstance(default, griffe.ExprCall) and _path(default.function) in (
        "equinox.field",
        "dataclasses.field",
    ):
        kwargs = {
            arg.name: arg.value
            for arg in default.arguments
            if isinstance(arg, griffe.ExprKeyword)
        }
        if str(kwargs.get("init")) == "False":
            return None
        if "default_factory" in kwargs:
            default = griffe.ExprCall(kwargs["default_factory"], [])
        else:
            default = kwargs.get("default")
    return griffe.Parameter(
        attr.name,
        annotation=annotation,
        kind=griffe.ParameterKind.positional_or_keyword,
        default=default,
    )


def _set_equinox_init(cls: griffe.Class) -> None:
    if "__init__" in cls.members or not _is_equinox_module(cls):
        return
    try:
        mro = cls.mro()
    except ValueError:
        mro = []
    if any("__init__" in parent.members for parent in mro):
        return  # equinox inherits a parent's own `__init__`
    fields: dict[str, griffe.Parameter] = {}
    for owner in [*reversed(mro), cls]:
        for member in owner.members.values():
            if member.is_attribute and not member.is_alias:
                parameter = _field_parameter(member)
                if parameter is not None:
                    fields[parameter.name] = parameter
    if not fields:
        return  # an enumeration or an abstract interface, nothing to build
    self_ = griffe.Parameter("self", kind=griffe.ParameterKind.positional_or_keyword)
    init = griffe.Function(
        "__init__",
        lineno=0,
        endlineno=0,
        parent=cls,
        parameters=griffe.Parameters(self_, *fields.values()),
        returns="None",
    )
    cls.set_member("__init__", init)


def _walk(obj: griffe.Module | griffe.Class, seen: set[str]) -> None:
    if obj.path in seen:
        return
    seen.add(obj.path)
    if isinstance(obj, griffe.Class):
        _set_equinox_init(obj)
    for member in obj.members.values():
        if not member.is_alias and (member.is_module or member.is_class):
            _walk(member, seen)


class EquinoxInit(griffe.Extension):
    """Give a fields-only equinox Module the `__init__` that equinox makes."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        _walk(pkg, set())
