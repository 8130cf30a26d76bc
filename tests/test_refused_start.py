"""A default start that (8) cannot be integrated from is refused before the
solve (issue 29, item 6), and a valid one is left as it was."""

import re
import time

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj
from schuler_jax import NonlinearResults, simulate_nonlinear


def _soft(H0, earth):
    """An uncorrected floated gyro vertical with z_M = A/(m R): the pendulum
    stiffness m g z_M is of the order of the gyroscopic terms, so k is tiny
    and the velocity term i H0 v/(R k) of (24) is large at rest (v = Omega R
    cos(lat), 329 m/s at 45 deg)."""
    d = sj.GyroPendulum.floated_gyro_vertical()
    return d.replace(z_M=d.A / (d.m * earth.R), H0=H0)


def test_a_start_off_the_sphere_is_refused_at_once(earth):
    motion = sj.AtRest(45.0, earth=earth)
    t = time.perf_counter()
    # The rotor's H0 = 2.5: |i H0 v/(R k)| = 7.3e3 rad, no axis has it.
    with pytest.raises(ValueError, match="is no state on the sphere") as err:
        simulate_nonlinear(_soft(2.51, earth), motion, 0.0, 600.0)
    assert time.perf_counter() - t < 60  # was a 130 s spin to `max_steps`
    msg = str(err.value)
    for alternative in ("vertical_initial_state", "`e0=`", "velocity correction"):
        assert alternative in msg, alternative
    assert re.search(r"\| of \(24\) is 7\.3.e\+03 rad here", msg), msg


def test_a_start_past_the_deviation_bound_is_refused_with_its_angle(earth):
    # A slower rotor: the quasi-steady axis is on the sphere, 1.29 rad off
    # the vertical (chord 1.20), past the default `max_deviation` of 1.
    motion = sj.AtRest(45.0, earth=earth)
    with pytest.raises(ValueError, match=r"is 1\.29 rad off the vertical"):
        simulate_nonlinear(_soft(3.3e-4, earth), motion, 0.0, 600.0)
    # The bound is the caller's: raised past the chord, the start is taken.
    e0, _ = sj.nonlinear_quasi_steady_state(_soft(3.3e-4, earth), motion, 0.0)
    n0, _ = sj.vertical_initial_state(_soft(3.3e-4, earth), motion, 0.0)
    np.testing.assert_allclose(float(jnp.linalg.norm(e0 - n0)), 1.2027, atol=1e-4)


def test_traced_the_start_is_marked_and_a_valid_design_is_unchanged(earth):
    motion = sj.AtRest(45.0, earth=earth)
    good = sj.GyroPendulum.floated_gyro_vertical(1.2e-4)
    bad = _soft(3.3e-4, earth)
    designs = jax.tree.map(lambda a, b: jnp.stack([a, b]), good, bad)

    @eqx.filter_jit
    @jax.vmap
    def run(d):
        sol = simulate_nonlinear(
            d,
            motion,
            0.0,
            2.0,
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=0.5,
            saveat=dfx.SaveAt(ts=jnp.linspace(0.0, 2.0, 3)),
            throw=False,
        )
        return (
            sol.result == NonlinearResults.successful,
            sol.result == (NonlinearResults.start_outside_validity),
            sol.e[0],
        )

    ok, refused, e_start = run(designs)
    assert bool(ok[0]) and not bool(refused[0])
    assert bool(refused[1]) and not bool(ok[1])
    # The valid design starts where it always did: its quasi-steady state
    # (computed eagerly here, jitted there: round-off apart).
    e0, _ = sj.nonlinear_quasi_steady_state(good, motion, 0.0)
    np.testing.assert_allclose(e_start[0], e0, rtol=0, atol=1e-15)
    # The refused one ran from the vertical (finite, quickly), not from NaN.
    n0, _ = sj.vertical_initial_state(bad, motion, 0.0)
    np.testing.assert_allclose(e_start[1], n0, rtol=0, atol=1e-15)
