"""The `schuler-jax` command line: `modes`, `tune`, `response`, `freefall`."""

from ._main import main as main
