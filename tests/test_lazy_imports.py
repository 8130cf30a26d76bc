"""Lazy exports (schuler_jax/_lazy.py, issue 29): importing the package loads
none of its dependencies, a command loads what it computes with, and every
export resolves to the object its module defines."""

import importlib
import json
import subprocess
import sys

import pytest

import schuler_jax

PACKAGES = ("", ".carrier", ".gyro", ".design", ".voyage", ".plot", ".freefall")


def _modules_after(code: str) -> set[str]:
    """The modules loaded by `code` in a fresh interpreter."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_importing_the_package_loads_no_dependency():
    loaded = _modules_after("import schuler_jax")
    assert not {"jax", "equinox", "diffrax", "scipy", "matplotlib"} & loaded


def test_a_closed_form_command_loads_no_solver_no_plotting():
    loaded = _modules_after(
        "import contextlib, io\n"
        "from schuler_jax.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['modes', '--m', '2', '--A', '4e-3', '--C', '6e-3',"
        " '--z-M', '1e-4', '--H0', '0.4'])"
    )
    assert {"jax", "schuler_jax.gyro._closed_forms"} <= loaded
    unused = {"diffrax", "optax", "optimistix", "scipy", "matplotlib"}
    assert not unused & loaded, unused & loaded


@pytest.mark.parametrize("package", PACKAGES)
def test_every_export_resolves_to_its_modules_object(package):
    from schuler_jax._lazy import exports

    pkg = importlib.import_module("schuler_jax" + package)
    table = exports(pkg.__file__)
    assert table and sorted(table) == pkg.__all__
    for name, (where, attr) in table.items():
        module = importlib.import_module(where, pkg.__name__)
        expected = module if attr is None else getattr(module, attr)
        assert getattr(pkg, name) is expected, name
        assert name in dir(pkg)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        schuler_jax.no_such_name  # noqa: B018
    with pytest.raises(ImportError):
        from schuler_jax import no_such_name  # noqa: F401
