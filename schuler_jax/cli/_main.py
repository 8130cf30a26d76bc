"""The `schuler-jax` command line.

Each subcommand's handler returns a `CommandResult`: a flat dict (printed as one
JSON object with `--json`) and the rows of a human-readable table. Bad input
raises `ValueError`; `main` prints its message and exits with status 2.
"""

import argparse
import json
import sys
from collections.abc import Callable, Sequence

import jax

from ._common import CommandResult, to_json_value


def _print_result(res: CommandResult, as_json: bool) -> None:
    if as_json:
        print(json.dumps({k: to_json_value(v) for k, v in res.data.items()}))
        return
    if res.title:
        print(res.title)
        print("-" * len(res.title))
    w = max((len(r[0]) for r in res.rows), default=0)
    wv = max((len(r[1]) for r in res.rows), default=0)
    for label, value, unit in res.rows:
        print(f"  {label:<{w}}  {value:>{wv}}  {unit}".rstrip())


Registrar = Callable[[argparse._SubParsersAction], None]


def _registrars() -> list[Registrar]:
    from ._closed_forms import register_modes, register_response, register_tune
    from ._freefall import register_freefall

    return [register_modes, register_tune, register_response, register_freefall]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="schuler-jax",
        description=(
            "Closed forms and simulations of Schuler-tuned gyro-pendulums and body "
            "pendulums (Magnus 1966) and of free fall on the rotating Earth "
            "(Bucerius 1950). SI units throughout."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for register in _registrars():
        register(sub)
    return parser


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """`--z-M -1e-3` -> `--z-M=-1e-3`: argparse takes a negative number in
    scientific notation (`-1e-3`, `-inf`) for an option and stops with
    "expected one argument"; joined with `=` it is the option's value, then
    checked against its range like any other. A token is joined only where it
    is a number and follows an option without a value (`--x`, no `=`)."""
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if (
            tok.startswith("-")
            and prev.startswith("--")
            and "=" not in prev
            and _is_number(tok)
        ):
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `schuler-jax` and `python -m schuler_jax`."""
    # The command line computes physics: float64 always (see the README).
    jax.config.update("jax_enable_x64", True)
    # Its commands are closed forms: almost all of their time is compiling
    # small programs, which the persistent cache keeps between calls.
    from .._compilation import configure_compilation

    configure_compilation()
    parser = build_parser()
    args = parser.parse_args(
        join_negative_values(sys.argv[1:] if argv is None else argv)
    )
    try:
        res = args.handler(args)
    except ValueError as err:
        print(f"schuler-jax {args.command}: error: {err}", file=sys.stderr)
        return 2
    _print_result(res, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
