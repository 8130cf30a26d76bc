"""What every subcommand of the command line shares: its result type, the
common flags and the number formatting (imported by `_main` and by each
subcommand's module, so that none of them imports another).
"""

import argparse
import math
from dataclasses import dataclass, field


@dataclass
class CommandResult:
    """What a subcommand computed: `data` for `--json`, `rows` for the table.

    `rows` are `(label, value, unit)` strings; `title` heads the table.
    """

    data: dict
    rows: list[tuple[str, str, str]] = field(default_factory=list)
    title: str = ""


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print one JSON object instead of a table"
    )


def add_earth_args(parser: argparse.ArgumentParser) -> None:
    """`--R` and `--g` (defaults: Magnus's spherical Earth)."""
    from ..carrier import G_EARTH, R_EARTH

    g = parser.add_argument_group("Earth model")
    g.add_argument(
        "--R", type=float, default=R_EARTH, help="Earth radius [m] (%(default)s)"
    )
    g.add_argument(
        "--g",
        type=float,
        default=G_EARTH,
        help="gravity at radius R [m/s^2] (%(default)s)",
    )


def fmt(x, unit: str = "", digits: int = 10) -> str:
    """A number for the table: finite values to `digits` significant digits."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    x = float(x)
    if math.isnan(x):
        return "undefined"
    if math.isinf(x):
        return "infinite"
    return f"{x:.{digits}g}"


def to_json_value(x):
    """Python floats/bools for JSON; NaN (undefined) becomes null, inf stays Infinity."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    x = float(x)
    return None if math.isnan(x) else x


__all__ = [
    "CommandResult",
    "add_earth_args",
    "add_json_flag",
    "fmt",
    "to_json_value",
]
