"""Failures of the free-fall solves and the `freefall` command: every one is a
message that names what failed and why (ValueError eagerly, a run-time error
under jit and vmap; exit status 2 and no traceback on the command line), and
the optimistix solves give the numbers the hand-written Newton loops gave.
"""

import json
import math
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

from schuler_jax import FreeFall, aim_throw, landing, landing_sensitivity, landing_time
from schuler_jax.cli import main

LAT45 = math.radians(45.0)


# -- the optimistix root finds: convergence and its failure -------------------------


def test_results_are_those_of_the_hand_written_newton():
    # Recorded with the bracketed Newton loop + implicit step that the optimistix
    # solves replaced (commit 3bb6aa3): the same roots to round-off.
    ld = landing(FreeFall.from_degrees(100.0, 45.0))
    np.testing.assert_allclose(ld.t, 4.516007649345274, rtol=4e-16)
    np.testing.assert_allclose(ld.east, 0.015523938388818052, rtol=4e-16)
    np.testing.assert_allclose(ld.south, 4.066751361727825e-06, rtol=4e-16)
    aim = aim_throw(10.0, LAT45, 300.0, 2000.0, 4000.0)
    np.testing.assert_allclose(aim.elevation, 0.2513527478841118, rtol=1e-15)
    np.testing.assert_allclose(aim.azimuth, 1.1079721322797127, rtol=1e-15)


@pytest.mark.parametrize("fn", [landing_time, landing])
def test_landing_that_does_not_converge_says_so_and_why(fn):
    # One Newton step from the parabola's landing time is not enough.
    with pytest.raises(ValueError) as err:
        fn(FreeFall(100.0, 0.7), max_steps=1)
    msg = str(err.value)
    assert msg.startswith("the landing time did not converge")
    assert "Bucerius (18)/(20)" in msg and "1 step" in msg and "`max_steps`" in msg
    with pytest.raises(ValueError, match="`max_steps`"):
        landing(FreeFall(100.0, 0.7), max_steps=0)


def test_landing_failures_under_jit_and_vmap():
    f = eqx.filter_jit(jax.vmap(lambda h: landing_time(FreeFall(h, 0.7), max_steps=1)))
    with pytest.raises(Exception, match="did not converge") as err:
        f(jnp.array([10.0, 100.0])).block_until_ready()
    assert "`max_steps`" in str(err.value)
    # One design of a vmapped sweep that does not land: the horizon is named.
    g = eqx.filter_jit(
        jax.vmap(lambda h: landing(FreeFall(h, 0.7, horizon=5.0), "coriolis").east)
    )
    assert np.all(np.isfinite(g(jnp.array([10.0, 100.0]))))
    with pytest.raises(Exception, match="`horizon`"):
        g(jnp.array([10.0, 100.0, 1000.0])).block_until_ready()


def test_no_landing_names_horizon_and_the_flat_earth_flight_time():
    # issue 18: `--horizon 1` reported a "landing-time estimate" of 100 s for a
    # 4.5 s fall; the message now gives the parabola's flight time.
    with pytest.raises(ValueError) as err:
        landing(FreeFall(100.0, LAT45, horizon=1.0), "sommerfeld")
    msg = str(err.value)
    assert "`horizon` = 1 s" in msg and "4.51601 s" in msg
    assert "Sommerfeld's series (19a)" in msg and "'sommerfeld'" not in msg
    # landing_sensitivity says so eagerly too, not from inside its jit.
    with pytest.raises(ValueError, match="`horizon`"):
        landing_sensitivity(FreeFall(100.0, LAT45, horizon=1.0))


def test_aim_that_does_not_converge_says_so_and_why():
    with pytest.raises(ValueError) as err:
        aim_throw(10.0, LAT45, 300.0, 2000.0, 4000.0, max_steps=1)
    msg = str(err.value)
    assert msg.startswith("the aim did not converge")
    assert "(2000, 4000) m" in msg and "m from the target" in msg
    assert "`max_steps`" in msg
    # (Under jit the same run-time error mechanism as for the landing applies.)


@pytest.mark.slow  # ~20 s: compiles the JVP of two nested root finds
def test_aim_is_differentiable_through_the_implicit_adjoint():
    elevation = lambda x: aim_throw(10.0, LAT45, 300.0, x, 4000.0).elevation
    d = jax.grad(elevation)(2000.0)
    assert_derivative_close(float(d), elevation, 2000.0, 10.0, rtol=1e-6)


# -- the command line ------------------------------------------------------------------


def run_cli(capsys, *argv):
    rc = main(["freefall", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    "argv,pieces,absent",
    [
        # issue 18: 490 km east from a constant-gravity model
        (("--height", "1e7", "--lat", "45"), ["`height`", "1e+07", "31855"], []),
        # issue 18: blamed `horizon` and named the model 'sommerfeld'
        (
            ("--height", "1e12", "--lat", "45"),
            ["`height`", "1e+12", "31855"],
            ["horizon", "sommerfeld"],
        ),
        # issue 18: -3.1e8 m south
        (("--height", "100", "--lat", "45", "--v0", "1e5"), ["`v0`", "790.431"], []),
        (
            ("--height", "30000", "--lat", "45", "--v0", "300"),
            ["`v0` * `cos_gamma`", "apex", "190.742"],
            [],
        ),
        # issue 18: a landing-time estimate of 100 s for a 4.5 s fall
        (
            ("--height", "100", "--lat", "45", "--horizon", "1"),
            ["`horizon` = 1 s", "4.51601 s"],
            ["estimate", "100.0"],
        ),
        # issue 18: `RESULTS<>`
        (
            ("--height", "100", "--lat", "45", "--horizon", "1", "--method", "ode"),
            ["`horizon` = 1 s", "4.51601 s", "diffrax"],
            ["RESULTS"],
        ),
        # issue 18: called `latitude_deg`
        (("--height", "10", "--lat", "-91"), ["`--lat`", "-91", "[-90, 90]"], ["_deg"]),
    ],
)
def test_cli_bad_input_one_line_naming_parameter_value_range(
    capsys, argv, pieces, absent
):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("schuler-jax freefall: error: ")
    for piece in pieces:
        assert piece in err
    for piece in absent:
        assert piece not in err


def test_cli_bad_input_exits_2_without_traceback():
    # The installed entry point, in its own process.
    proc = subprocess.run(
        [sys.executable, "-m", "schuler_jax", "freefall", "--height", "100"]
        + ["--lat", "45", "--v0", "1e5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "`v0`" in proc.stderr
    assert proc.stdout == ""


def test_cli_throw_table_labels_the_fall_from_rest_row(capsys):
    argv = ("--height", "10", "--lat", "45", "--v0", "30", "--cos-beta", "0.6")
    rc, out, _ = run_cli(capsys, *argv, "--cos-gamma", "0.8")
    assert rc == 0
    assert "a fall from rest's, not this throw's" in out
    assert "landing point: east" in out and "deviation by the rotation: east" in out
    rc, out, _ = run_cli(capsys, *argv, "--cos-gamma", "0.8", "--json")
    data = json.loads(out)
    # The rotation's share of the landing point: the flat-Earth parabola lands
    # 30 m/s * 0.6 * t_p east; the rest is a few millimetres, not 95 m.
    flat_east = 18.0 * float(
        FreeFall.from_degrees(10.0, 45.0, 30.0, 0, 0.6, 0.8).parabola_time()
    )
    np.testing.assert_allclose(data["east_deviation"], data["east"] - flat_east)
    assert 1e-3 < data["east_deviation"] < 1e-2 < data["east"]
    assert data["from_rest"] is False
    # A fall from rest: the deviation is the landing point.
    rc, out, _ = run_cli(capsys, "--height", "100", "--lat", "45", "--json")
    data = json.loads(out)
    assert data["from_rest"] is True and data["east_deviation"] == data["east"]
