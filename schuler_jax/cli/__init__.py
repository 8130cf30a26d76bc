"""The `schuler-jax` command line: `modes`, `tune`, `response`, `freefall`."""

from ._main import join_negative_values as join_negative_values, main as main
