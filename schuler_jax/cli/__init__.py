"""The `schuler-jax` command line: `modes`, `tune`, `freefall`."""

from ._main import main as main
