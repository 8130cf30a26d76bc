"""Failures of the free-fall solves: every one is a message that names what
failed and why (ValueError eagerly, a run-time error under jit and vmap), and
the optimistix solves give the numbers the hand-written Newton loops gave.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

from schuler_jax import FreeFall, aim_throw, landing, landing_sensitivity, landing_time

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
