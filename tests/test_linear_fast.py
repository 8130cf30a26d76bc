"""The linear model's fast time-domain path: `simulate_linear(...,
solver=FastGyro(project=False))` with the motion's breakpoints, whose step is
set by the forcing, not the nutation, checked against the closed form (22)
and against finite differences."""

import diffrax
import jax
import jax.numpy as jnp
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj

jax.config.update("jax_enable_x64", True)
FAST = sj.FastGyro(project=False)


def tuned_gyro(omega, m=2.0, A=4e-3, C=6e-3):
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, sj.Earth()).z_M_nu2)


@pytest.fixture(scope="module")
def aircraft():
    # 200 m/s, a standard-rate (3 deg/s) 180 deg turn from t = 60 s, 5 s ramps.
    return sj.Course(45.0, 0.0, 0.0, 200.0, turns=(sj.Turn(60.0, 180.0, 3.0, 5.0),))


def test_default_agrees_with_closed_form_through_a_sharp_turn(aircraft):
    # The roll-in (60-65 s) and 13 s of the turn, from the quasi-steady state
    # at 58 s; the closed form resolves the nutation by its panels.
    ts = jnp.linspace(58.0, 78.0, 21)
    steps = {}
    for omega in (30.0, 450.0):
        d = tuned_gyro(omega)
        sol = sj.simulate_linear(
            d, aircraft, ts[0], ts[-1], saveat=diffrax.SaveAt(ts=ts), solver=FAST
        )
        cf = sj.linear_closed_form(d, aircraft, ts)
        scale = float(jnp.max(jnp.abs(cf.d)))
        err = float(jnp.max(jnp.abs(sol.d - cf.d)))
        assert err < 1e-9 * scale, (omega, err, scale)
        steps[omega] = int(sol.stats["num_steps"])
    # The step is set by the turn, not by the nutation: 15x the nutation
    # rate costs less than 3x the steps (a resolving solver: 15x).
    assert steps[450.0] < 3 * steps[30.0], steps


def test_default_keeps_the_torques(aircraft):
    # Damping and erection (linear) and the velocity correction: the default
    # path agrees with the closed form's complex modes as well.
    d = tuned_gyro(125.0).replace(damping=2e-3, erection=1e-5, velocity_correction=0.5)
    ts = jnp.linspace(55.0, 85.0, 16)
    sol = sj.simulate_linear(
        d, aircraft, ts[0], ts[-1], saveat=diffrax.SaveAt(ts=ts), solver=FAST
    )
    cf = sj.linear_closed_form(d, aircraft, ts)
    scale = float(jnp.max(jnp.abs(cf.d)))
    assert float(jnp.max(jnp.abs(sol.d - cf.d))) < 1e-9 * scale


def test_gradient_through_the_fast_path_at_constant_steps(aircraft):
    # d|d(T)|/d z_M through FastGyro(project=False) at constant steps with the
    # turn's kinks inserted (ConstantStepsWithBreakpoints), against Ridders'
    # extrapolated central differences. (Through the adaptive default the
    # two differ by 2.5e-5 relative at rtol 1e-12: see the report.)
    base = tuned_gyro(125.0)
    z0 = float(base.z_M)

    @jax.jit
    def f(z):
        sol = sj.simulate_linear(
            base.replace(z_M=z),
            aircraft,
            58.0,
            66.0,
            solver=FAST,
            stepsize_controller=diffrax.ConstantStepSize(),
            dt0=0.25,
        )
        return jnp.abs(sol.d[-1])

    g = float(jax.grad(f)(jnp.asarray(z0)))
    assert_derivative_close(
        g, lambda z: float(f(jnp.asarray(z))), z0, h=1e-3 * z0, rtol=1e-6, levels=6
    )
