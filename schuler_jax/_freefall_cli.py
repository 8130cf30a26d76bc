"""`schuler-jax freefall`: Bucerius (1950), free fall and throw (in progress)."""

import argparse

from ._cli import CommandResult, add_json_flag


def _freefall(args) -> CommandResult:
    raise ValueError("`freefall` is not implemented yet.")


def register_freefall(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("freefall", help="free fall on the rotating Earth")
    add_json_flag(parser)
    parser.set_defaults(handler=_freefall)
